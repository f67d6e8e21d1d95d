#!/usr/bin/env python
"""FIRE retrieval's cost per MBM set: the occupancy grid, and a first and a repeated query at a workspace.

    python scripts/bench_retrieval.py --db DB --model MODEL [--sets a,b] [--count 50] [--grow K]
                                      [--query-targets both|goal]

Per set (problems 1..count of <problems>/<set>), the medians of

- occupancy: the problem's workspace in local grids (`Checker.packed_occupancy`: FIRE's input, voxelised
  from the primitives; cold: once per scene);
- codes: the encoder's occupancy part of each local grid (`FireRetriever.workspace`: the grids' rows of
  its code table, new codes computed; once per scene, before a query's retrieval as `make_sampler`
  does it, and counted with the occupancy in a query's total);
- first: the first retrieval at that workspace, split as `RetrievalStats` reports it (primitives: the
  targets' projections; embed; query: the latent radius union, the entries and their distinct sample
  rows), and its total with the GMM;
- repeat: a second retrieval at the same workspace, with the next problem's start and goal (nothing of
  the first query's targets is reused);
- components: GMM components per query; share: the share of the database's entries (those retrieval
  uses) retrieved.

The database and the encoder are loaded and embedded once, before any timing (the paper's offline
step). `--grow K` times a database K times larger: K copies of every problem, each copy's x_target
moved by N(0, 0.05^2) per joint and its entries' x_proj recomputed, the same model (a synthetic
workload for timing; the retrieved share is not the real one's). `--query-targets goal` queries the
goal's primitives alone (`plan --query-targets goal`, the default for `--experience connect`), and
`--query-near 0.2` only those of the grids within 0.2 m of its projection points (that default's too):
then the retrieval voxelises the blocks near the target itself, and "occupancy" is that (each query builds
its own: the repeat's is not shown). With both, the query is two launches: "occupancy" holds the target's
projections, "query" the grids' code rows, the embedding and the union (prim and embed read 0).
The machine is named first: run it with nothing else running. Problem i of every set runs before problem i + 1 of any (the machine's speed drifts).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mbm" / "problems"
SETS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")


def machine() -> str:
    """CPU model, cores and Python/numpy versions."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = ", load %.1f %.1f %.1f" % os.getloadavg() if hasattr(os, "getloadavg") else ""
    return (f"{model}, {os.cpu_count()} cores{load}; Python {platform.python_version()}, "
            f"numpy {np.__version__}")


def grow(db, factor: int, robot, rng):
    """The database with `factor` copies of every problem: x_target moved by N(0, 0.05^2) per joint
    (the copy 0 too), x_proj recomputed from the moved target's projection points."""
    from firewarp.fire.database import FireDatabase

    index = [robot.link_names.index(n) for n in robot.projection_links]
    p, s = db.num_problems, len(db.samples)
    targets = np.concatenate([db.problem_target + rng.normal(0, 0.05, db.problem_target.shape)
                              for _ in range(factor)])
    points = np.stack([robot._link_frames_at(t)[index, :3, 3] for t in targets])  # (P * factor, P_proj, 3)
    copy = np.repeat(np.arange(factor), db.num_entries)
    entry_problem = np.tile(db.entry_problem, factor) + copy * p
    centres = np.tile(db.entry_center, (factor, 1))
    x_proj = np.linalg.norm(centres[:, None, :] - points[entry_problem], axis=2)
    rows = {name: np.tile(getattr(db, f"entry_{name}"), factor) + copy * s for name in ("sample", "prev", "next")}
    return FireDatabase(
        dof=db.dof, num_projections=db.num_projections, side=db.side,
        problem_ids=np.arange(p * factor), problem_sources=[f"grown:{i}" for i in range(p * factor)],
        problem_target=targets, problem_target_is_goal=np.tile(db.problem_target_is_goal, factor),
        samples=np.tile(db.samples, (factor, 1)), sample_critical=np.tile(db.sample_critical, factor),
        sample_problem=np.tile(db.sample_problem, factor) + np.repeat(np.arange(factor), s) * p,
        sample_waypoint=np.tile(db.sample_waypoint, factor), entry_problem=entry_problem,
        entry_key=np.tile(db.entry_key, (factor, 1)), entry_code=np.tile(db.entry_code, factor),
        entry_proj=np.tile(db.entry_proj, factor), entry_x_proj=x_proj, entry_sample=rows["sample"],
        entry_prev=rows["prev"], entry_next=rows["next"])


def timed_retrieval(retriever, checker, start, goal, config):
    """One retrieval as make_sampler times it: (stats, total seconds with the GMM; the occupancy a
    `--query-near` retrieval builds itself left out, as make_sampler reports it apart)."""
    from firewarp.planning.samplers import Sampler

    t0 = time.perf_counter()
    centres, stats = retriever.retrieve(checker, start, goal)
    if len(centres):
        Sampler.gmm(centres, sigma2=config.sigma2, mix=config.mix, name="fire")
    return stats, time.perf_counter() - t0 - stats.occupancy_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, type=Path, help="FIRE database (firewarp mine).")
    ap.add_argument("--model", required=True, type=Path, help="FIRE encoder (firewarp train).")
    ap.add_argument("--problems", type=Path, default=SHARED, help=f"MBM problem sets (default {SHARED}).")
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--count", type=int, default=50, help="Problems per set (ids 1..count).")
    ap.add_argument("--grow", type=int, default=1, help="Time a database this many times larger (synthetic).")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--query-targets", choices=("both", "goal"), default="both",
                    help="Query primitives of the start and the goal (the paper's), or of the goal alone.")
    ap.add_argument("--query-near", type=float, default=None, metavar="M",
                    help="Query primitives only from the grids within M m of a target's projection points "
                         "(`plan --query-near`; --experience connect's default: 0.2). Default: every grid.")
    args = ap.parse_args()

    from firewarp.collision import Checker
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.fire.database import FireDatabase
    from firewarp.fire.encoder import load_model
    from firewarp.fire.retrieval import FireRetriever, RetrievalConfig
    from firewarp.robot import RobotModel

    print(f"machine: {machine()}")
    robot = RobotModel.fetch()
    config = RetrievalConfig(goal_only=args.query_targets == "goal", near=args.query_near)
    t0 = time.perf_counter()
    db = FireDatabase.load(args.db)
    if args.grow > 1:
        db = grow(db, args.grow, robot, np.random.default_rng(args.seed))
    model, payload = load_model(args.model)
    retriever = FireRetriever(db, model, float(payload.get("radius", 0.1)), config)
    print(f"database: {args.db}{f' grown x{args.grow} (synthetic)' if args.grow > 1 else ''}: "
          f"{len(retriever.entry_sample)} entries retrieval uses, {len(retriever.z)} distinct primitives, "
          f"{int(db.sample_critical.sum())} critical samples; model {args.model} "
          f"(R = {retriever.radius}); loaded, embedded and indexed in {time.perf_counter() - t0:.2f} s")
    print(f"query primitives of: {args.query_targets}"
          f"{'' if args.query_near is None else f', from the grids within {args.query_near:g} m'}; medians, ms (first = the workspace's first retrieval; "
          f"repeat = the next at it, other targets):")
    head = (f"{'set':17s} {'n':>3s} {'occupancy':>9s} {'codes':>6s} | {'first: prim':>11s} {'embed':>6s} {'query':>6s} "
            f"{'total':>6s} | {'repeat: prim':>12s} {'embed':>6s} {'query':>6s} {'total':>6s} | "
            f"{'queries':>7s} {'comps':>6s} {'share':>6s}")
    print(head)
    names = args.sets.split(",")
    problems = {name: [load_problem(f, robot) for f in list_problems(args.problems / name)[:args.count]]
                for name in names}
    rows = {name: {"occ": [], "codes": [], "first": [], "repeat": [], "first_total": [], "repeat_total": []}
            for name in names}
    first = problems[names[0]][0]  # the process's first retrieval loads kernels: not timed (a checker of its own)
    retriever.retrieve(Checker(robot, first.scene, device="cpu"), first.start, first.goal)
    # Problem i of every set before problem i + 1 of any: the machine's speed drifts over a run, and
    # set by set it would favour some sets.
    for i in range(max(len(p) for p in problems.values())):
        for name in names:
            if i >= len(problems[name]):
                continue
            problem, row = problems[name][i], rows[name]
            checker = Checker(robot, problem.scene, device="cpu")
            if config.near is None:
                t = time.perf_counter()
                checker.packed_occupancy  # built here (the primitives backend has no use for it before)
                row["occ"].append(time.perf_counter() - t)
                t = time.perf_counter()
                retriever.workspace(checker.packed_occupancy)  # as make_sampler prepares it, before the retrieval
                row["codes"].append(time.perf_counter() - t)
            stats, total = timed_retrieval(retriever, checker, problem.start, problem.goal, config)
            if config.near is not None:  # the retrieval voxelised and coded the blocks near its targets itself
                row["occ"].append(stats.occupancy_s)
            row["first"].append(stats)
            row["first_total"].append(total)
            other = problems[name][(i + 1) % len(problems[name])]
            stats, total = timed_retrieval(retriever, checker, other.start, other.goal, config)
            row["repeat"].append(stats)
            row["repeat_total"].append(total)

    def ms(values):
        return 1e3 * float(np.median(values))

    for name in names:
        row = rows[name]

        def split(kind):
            st = row[kind]
            return (ms([s.primitives_s for s in st]), ms([s.embed_s for s in st]), ms([s.query_s for s in st]),
                    ms(row[f"{kind}_total"]))

        f, r = split("first"), split("repeat")
        every = row["first"] + row["repeat"]
        codes = f"{ms(row['codes']):6.3f}" if row["codes"] else f"{'incl.':>6s}"
        print(f"{name:17s} {len(problems[name]):3d} {ms(row['occ']):9.2f} {codes} | {f[0]:11.3f} "
              f"{f[1]:6.3f} {f[2]:6.3f} {f[3]:6.3f} | {r[0]:12.3f} {r[1]:6.3f} {r[2]:6.3f} {r[3]:6.3f} | "
              f"{np.median([s.query_primitives for s in every]):7.0f} "
              f"{np.median([s.gmm_components for s in every]):6.0f} "
              f"{np.median([s.retrieved_entries for s in every]) / max(len(retriever.entry_sample), 1):6.1%}",
              flush=True)

if __name__ == "__main__":
    main()
