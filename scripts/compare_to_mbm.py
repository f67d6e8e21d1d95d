#!/usr/bin/env python
"""Side-by-side check of firewarp's generator against the shared MotionBenchMaker problems.

For one dataset: generate (or read) problems, recover from every scene file the World draw (from an
object only the World variation moves) and each varied object's own draw, and print per dimension
the mean and range of generated vs MBM problems, the variation bound from the dataset definition,
and the two-sample Kolmogorov-Smirnov statistic; goal (and IK start) configurations likewise. A
quantity "within range" lies inside the config's bound (0 for quantities the config does not vary).
With --solve N, uniform RRT-Connect (firewarp solve's planner) runs on the first N problems of
both sets and the success rates and median times are compared (acceptance: within a factor of 2).

    python scripts/compare_to_mbm.py bookshelf_small --count 100 --seed 1
    python scripts/compare_to_mbm.py cage --count 50 --solve 50 --time-limit 30
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import ks_2samp

REPO = Path(__file__).resolve().parent.parent
DIMS = ("x", "y", "z", "roll", "pitch", "yaw")


def pose_params(m: np.ndarray) -> np.ndarray:
    return np.r_[m[:3, 3], Rotation.from_matrix(m[:3, :3]).as_euler("XYZ")]


def scene_features(spec, files, robot) -> dict[str, float]:
    """World draw, varied objects' local draws and base-frame positions, start/goal joints."""
    from firewarp.datasets.ik import pose_matrix
    from firewarp.datasets.mbm import load_problem

    problem = load_problem(files, robot)
    actual = {p.name: pose_matrix(p.position, p.quaternion) for p in problem.scene.primitives}
    nominal = {k: spec.base_offset @ v for k, v in spec.nominal_poses().items()}
    ref = spec.reference_object()
    world = actual[ref] @ np.linalg.inv(nominal[ref])
    out = {}
    for d, v in zip(DIMS, pose_params(world)):
        out[f"World.{d}"] = v
    for name in spec.varied_objects():
        local = np.linalg.inv(world @ nominal[name]) @ actual[name]
        for d, v in zip(DIMS, pose_params(local)):
            out[f"{name}.{d}"] = v
    for q in {q.object for q in spec.goal_queries}:
        for d, v in zip(DIMS[:3], actual[q][:3, 3]):
            out[f"{q}.base_{d}"] = v
    for j, v in zip(robot.joint_names, problem.goal):
        out[f"goal.{j}"] = v
    if spec.start_queries:
        for j, v in zip(robot.joint_names, problem.start):
            out[f"start.{j}"] = v
    return out


def goal_query_of(spec, files, robot) -> str:
    """Which goal query the problem's goal answers (its tip pose lies in that query's region)."""
    from firewarp.datasets.ik import link_matrices, pose_matrix
    from firewarp.datasets.mbm import load_problem

    problem = load_problem(files, robot)
    poses = {p.name: pose_matrix(p.position, p.quaternion) for p in problem.scene.primitives}
    tip = link_matrices(robot, problem.goal, spec.tip_link)
    errors = []
    for q in spec.goal_queries:
        region = q.region(poses[q.object], spec.ee_offset)
        if region.contains(tip)[0]:
            return q.name
        errors.append(float(np.linalg.norm(region.errors(tip)[0])))
    return spec.goal_queries[int(np.argmin(errors))].name + "?"  # nearest, outside every region


def bounds(spec) -> dict[str, float | None]:
    """Config bound per variation quantity (None: not a variation quantity)."""
    out = {}
    wv = spec.world_variation
    for i, d in enumerate(DIMS):
        out[f"World.{d}"] = 0.0 if wv is None else float((wv.position if i < 3 else wv.orientation)[i % 3])
    for var in spec.object_variations:
        for name in var.names:
            for i, d in enumerate(DIMS):
                out[f"{name}.{d}"] = float((var.position if i < 3 else var.orientation)[i % 3])
    return out


def features(spec, directory: Path, robot, limit: int | None) -> dict[str, np.ndarray]:
    from firewarp.datasets.mbm import list_problems

    rows = [scene_features(spec, f, robot) for f in list_problems(directory)[:limit]]
    keys = rows[0].keys()
    return {k: np.array([r.get(k, np.nan) for r in rows]) for k in keys}


def compare(spec, gen: dict, mbm: dict, tol: float = 1e-6) -> tuple[list[str], bool, list[dict]]:
    b = bounds(spec)
    lines = [f"{'quantity':34s} {'bound':>7s} | {'generated mean [min, max]':>29s} | "
             f"{'MBM mean [min, max]':>29s} | {'KS':>5s} {'p':>6s}  range"]
    ok_all, rows = True, []
    for k in gen:
        if k not in mbm:
            continue
        g, m = gen[k][np.isfinite(gen[k])], mbm[k][np.isfinite(mbm[k])]
        bound = b.get(k)
        if bound is not None and bound == 0 and np.all(np.abs(g) < tol) and np.all(np.abs(m) < tol):
            continue  # not varied, and not varied in either set: nothing to show
        ks = ks_2samp(g, m)
        status = ""
        if bound is not None:
            if k.endswith(("roll", "yaw")) and bound >= np.pi - 1e-9:
                bound = np.pi
            g_ok = bool(np.all(np.abs(g) <= bound + tol))
            m_ok = bool(np.all(np.abs(m) <= bound + tol))
            status = ("ok" if g_ok else "GEN OUT") + ("" if m_ok else " (MBM out)")
            ok_all &= g_ok
        btxt = f"{bound:7.3f}" if bound is not None else "      -"
        lines.append(f"{k:34s} {btxt} | {g.mean():8.3f} [{g.min():8.3f}, {g.max():8.3f}] | "
                     f"{m.mean():8.3f} [{m.min():8.3f}, {m.max():8.3f}] | {ks.statistic:5.3f} {ks.pvalue:6.3f}  {status}")
        rows.append({"quantity": k, "bound": bound, "gen_mean": float(g.mean()), "gen_min": float(g.min()),
                     "gen_max": float(g.max()), "mbm_mean": float(m.mean()), "mbm_min": float(m.min()),
                     "mbm_max": float(m.max()), "ks": float(ks.statistic), "ks_p": float(ks.pvalue),
                     "within_bound": status.startswith("ok") if status else None})
    return lines, ok_all, rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("--generated", type=Path, default=None, help="Generated problems (default: generate into "
                    "--work/<dataset>_gen).")
    ap.add_argument("--count", type=int, default=100, help="Problems to generate/compare.")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--mbm", type=Path, default=None, help="MBM problems (default ../shared/data/mbm/problems/<dataset>).")
    ap.add_argument("--work", type=Path, default=REPO / "data" / "compare")
    ap.add_argument("--solve", type=int, default=0, help="Solve the first N problems of both sets.")
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="Write the comparison here.")
    args = ap.parse_args(argv)

    from firewarp.datasets.generate import GeneratorOptions, generate_dataset
    from firewarp.datasets.mbm import list_problems
    from firewarp.datasets.solve import SolveOptions, solve_directory, summarize
    from firewarp.datasets.spec import DatasetSpec
    from firewarp.robot import RobotModel

    spec = DatasetSpec.load(args.dataset)
    robot = RobotModel.fetch()
    mbm_dir = args.mbm or REPO.parent / "shared" / "data" / "mbm" / "problems" / spec.name
    gen_dir = args.generated or args.work / f"{spec.name}_gen"
    report = {"dataset": spec.name, "generated_dir": str(gen_dir), "mbm_dir": str(mbm_dir)}
    if args.generated is None:
        summary = generate_dataset(spec, gen_dir, args.count, GeneratorOptions(seed=args.seed),
                                   workers=args.workers, progress=sys.stderr.isatty())
        report["generation"] = summary
        print(f"generated {summary['generated']} new problems in {summary['time_s']} s "
              f"(goal IK success {summary['goal_ik'] and round(summary['goal_ik']['success_rate'], 3)}, "
              f"median {summary['goal_ik'] and round(1000 * summary['goal_ik']['median_time_s'], 1)} ms)")
    gen = features(spec, gen_dir, robot, args.count)
    mbm = features(spec, mbm_dir, robot, None)
    n_gen, n_mbm = len(next(iter(gen.values()))), len(next(iter(mbm.values())))
    print(f"\n{spec.name}: {n_gen} generated ({gen_dir}) vs {n_mbm} MBM ({mbm_dir})")
    lines, ok, rows = compare(spec, gen, mbm)
    print("\n".join(lines))
    print(f"every varied quantity within the config bounds: {'yes' if ok else 'NO'}")
    report.update({"n_generated": n_gen, "n_mbm": n_mbm, "within_bounds": ok, "quantities": rows})
    if len(spec.goal_queries) > 1:
        from collections import Counter

        counts = {label: Counter(goal_query_of(spec, f, robot) for f in list_problems(d)[:limit])
                  for label, d, limit in (("generated", gen_dir, args.count), ("mbm", mbm_dir, None))}
        print("goal queries:", "; ".join(f"{label} " + ", ".join(f"{k} {v}" for k, v in sorted(c.items()))
                                         for label, c in counts.items()))
        report["goal_queries"] = {k: dict(v) for k, v in counts.items()}

    if args.solve:
        options = SolveOptions(time_limit=args.time_limit)
        res = {}
        for label, directory in (("generated", gen_dir), ("mbm", mbm_dir)):
            ids = {f.id for f in list_problems(directory)[: args.solve]}
            out = args.work / f"{spec.name}_{label}_paths_{args.time_limit:g}s.jsonl"
            solve_directory(directory, out, options, workers=args.workers, ids=ids, progress=sys.stderr.isatty())
            from firewarp.datasets.solve import read_records

            recs = [r for r in read_records(out) if int(r["id"]) in ids]
            res[label] = summarize(recs, total=len(ids), time_limit=args.time_limit)
        g, m = res["generated"], res["mbm"]

        def ratio(a, b):
            return a / b if a and b else float("nan")

        sr, mt = ratio(g["success_rate"], m["success_rate"]), ratio(g["median_time_s"], m["median_time_s"])
        print(f"\nuniform rrtc, {args.time_limit:g} s limit, first {args.solve} problems:")
        for label in ("generated", "mbm"):
            r = res[label]
            print(f"  {label:9s}: success {r['valid']}/{r['problems']} = {r['success_rate']:.2f}, median time "
                  f"(solved) {r['median_time_s'] if r['median_time_s'] is None else round(r['median_time_s'], 3)} s, "
                  f"median incl. failures {round(r.get('median_time_all_s', float('nan')), 3)} s, statuses {r['statuses']}")
        within = bool(0.5 <= sr <= 2 and 0.5 <= mt <= 2)
        print(f"  ratios generated/MBM: success {sr:.2f}, median time {mt:.2f} -> "
              f"{'within' if within else 'NOT within'} a factor of 2")
        report["solve"] = {"time_limit": args.time_limit, "generated": g, "mbm": m, "success_ratio": sr,
                           "median_time_ratio": mt, "within_factor_2": within}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
