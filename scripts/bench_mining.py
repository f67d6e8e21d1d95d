#!/usr/bin/env python
"""Throughput of FIRE's pair mining (Alg. 2): candidate generation and VALID edge checks.

    python scripts/bench_mining.py --db DB [--problems DIR] [--devices cpu,cuda]

- candidate pairs/s: the sort-and-look-up candidate generation (SAME_PROJ, ||v_i - v_j||_1 <=
  lw_side, ||x_i - x_j|| < 10 sigma^2) over the database's pair-mining entries and over a crowded
  synthetic set (`--synthetic-entries`, many candidates per entry);
- VALID edge checks/s: x_prev_i -> x_near -> x_next_i for the database's candidates x draws, all in
  Warp launches over every pair-mining workspace at once, per device (CUDA when present).

Scenes come from `--problems DIR` (by problem id) or the scene files recorded in the database.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def _timed(fn, repeat: int):
    fn()  # warm-up (kernel load, caches)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def synthetic(db, n: int, seed: int = 0):
    """A crowded copy of the database: n entries on a 6x6x6 patch of the lattice, 10 projections,
    critical samples drawn from the database's samples."""
    from firewarp.fire.database import FireDatabase

    rng = np.random.default_rng(seed)
    out = FireDatabase(dof=db.dof, num_projections=db.num_projections, side=db.side)
    w = rng.integers(0, len(db.samples), n)
    entries = {"key": rng.integers(0, 6, (n, 3)), "code": rng.integers(1, 2**63, n).astype(np.uint64),
               "proj": rng.integers(0, db.num_projections, n), "x_proj": np.zeros((n, db.num_projections)),
               "sample": w, "prev": w, "next": w}
    out.add_problem(0, "synthetic", db.samples[0], True, db.samples, entries)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, type=Path, help="FIRE database (firewarp mine).")
    ap.add_argument("--problems", type=Path, default=None, help="Problem directory holding the DB's scenes.")
    ap.add_argument("--devices", default=None, help="Comma-separated Warp devices (default: cpu and cuda if present).")
    ap.add_argument("--draws", type=int, default=10, help="Draws per candidate pair (Alg. 2's N).")
    ap.add_argument("--min-work", type=int, default=20000,
                    help="Replicate candidate x draw rows to at least this many per VALID measurement.")
    ap.add_argument("--synthetic-entries", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None, help="Also write the numbers here.")
    args = ap.parse_args()

    from firewarp.datasets.mbm import list_problems
    from firewarp.device import init_warp
    from firewarp.fire.database import FireDatabase
    from firewarp.fire.mining import MiningConfig, MiningStats, ValidChecker, _edge_steps, candidate_pairs, near_draws
    from firewarp.robot import RobotModel
    from firewarp.scene import Scene

    wp = init_warp()
    robot = RobotModel.fetch()
    db = FireDatabase.load(args.db)
    cfg = MiningConfig.from_dict(db.meta.get("mining", {}))
    pair_rows = db.pair_problems if len(db.pair_problems) else np.arange(db.num_problems)
    rows = np.flatnonzero(np.isin(db.entry_problem, pair_rows))
    results = {"db": str(args.db), "entries": int(db.num_entries), "pair_entries": int(len(rows)),
               "pair_problems": int(len(pair_rows))}

    # ---------------------------------------------------------------- candidate generation
    for name, source, r in (("db", db, rows), ("synthetic", synthetic(db, args.synthetic_entries), None)):
        r = np.arange(source.num_entries) if r is None else r
        stats = MiningStats()
        t, pairs = _timed(lambda: candidate_pairs(source, r, cfg, stats=stats), args.repeat)
        results[f"candidates_{name}"] = {"entries": int(len(r)), "lattice_candidates": stats.lattice_candidates,
                                         "candidates": stats.candidates, "seconds": t,
                                         "candidate_pairs_per_s": stats.lattice_candidates / t}
        print(f"candidates ({name}, {len(r)} entries): {stats.lattice_candidates} lattice candidates "
              f"-> {stats.candidates} in {t * 1e3:.2f} ms = {stats.lattice_candidates / t:,.0f} candidate pairs/s")

    # ---------------------------------------------------------------- VALID
    if args.problems is not None:
        by_id = {f.id: f.scene for f in list_problems(args.problems)}
        scene_files = [by_id[int(db.problem_ids[r])] for r in pair_rows]
    else:
        scene_files = [Path(db.problem_sources[r]) for r in pair_rows]
    scenes = [Scene.from_mbm_yaml(f) for f in scene_files]
    env_of_problem = np.full(db.num_problems, -1, np.int32)
    env_of_problem[pair_rows] = np.arange(len(pair_rows), dtype=np.int32)
    cand = candidate_pairs(db, rows, cfg)
    if len(cand) == 0:
        print("no candidate pairs in the database: nothing to check")
        return
    i = np.repeat(cand[:, 0], args.draws)
    j = np.repeat(cand[:, 1], args.draws)
    k = np.tile(np.arange(args.draws), len(cand))
    near = np.concatenate([near_draws(db, robot, i[k == d], j[k == d], d, cfg) for d in range(args.draws)])
    i = np.concatenate([i[k == d] for d in range(args.draws)])
    reps = max(1, -(-args.min_work // len(i)))
    i, near = np.tile(i, reps), np.tile(near, (reps, 1))
    env = env_of_problem[db.entry_problem[i]]
    devices = args.devices.split(",") if args.devices else ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
    first = _edge_steps(db.samples[db.entry_prev[i]].astype(np.float32), near.astype(np.float32), cfg.resolution) + 1
    for device in devices:
        valid = ValidChecker(robot, scenes, device=device, resolution=cfg.resolution, batch=cfg.batch)
        t, (ok, checks) = _timed(lambda: valid(env, db.samples, db.entry_prev[i], db.entry_next[i], near), args.repeat)
        edges = len(i) + int(np.sum(ok | (checks > first)))
        name = wp.get_device(device).name if device != "cpu" else "cpu"
        results[f"valid_{device}"] = {"device": name, "candidate_draws": int(len(i)), "valid": int(ok.sum()),
                                      "edge_checks": edges, "config_checks": int(checks.sum()), "seconds": t,
                                      "candidate_draws_per_s": len(i) / t, "edge_checks_per_s": edges / t,
                                      "config_checks_per_s": float(checks.sum()) / t}
        print(f"VALID on {device} ({name}): {len(i)} candidate draws over {len(scenes)} workspaces, "
              f"{edges} edges, {int(checks.sum())} configurations in {t * 1e3:.1f} ms = "
              f"{edges / t:,.0f} edge checks/s, {checks.sum() / t:,.0f} configuration checks/s "
              f"({int(ok.sum())} valid)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
