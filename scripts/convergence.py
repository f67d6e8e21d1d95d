#!/usr/bin/env python
"""The paper's convergence check: does doubling FIRE's training data still pay? (issue 22, item 5)

    python scripts/convergence.py --train data/small1000 --sizes 250,500,1000 \\
        --test ../shared/data/mbm/problems/bookshelf_small --ids 1-50 --seeds 3 --out data/convergence

For each size N (problems with the lowest ids of --train, whose `paths.jsonl` `firewarp solve`
wrote), the README's pipeline builds a database and an encoder from those N problems alone:
`firewarp mine --paths <first N paths> --neighbourhood cube`, then `firewarp train --epochs E`
(files under --out: a written database is reused and `train` resumes or keeps a finished encoder). Then every test problem is planned,
per seed, by uniform sampling and by FIRE with each size, in turn (`query.plan_query`, `firewarp
plan`'s default planner: rrtc, --range tuned, dynamic domain; --experience as given), so that other
load hits them alike. Reported: per size, the median total time (unsolved runs at the limit) and its
ratio to uniform, and per doubling the ratio of the larger database's median to the smaller's, each
with its 95% bootstrap interval over problems (`firewarp.bench.intervals`). The paper's claim holds
where the last doubling's interval contains 1 (no gain) while the smaller sizes' do not.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--train", type=Path, required=True, help="solved training problems (firewarp generate + solve)")
    ap.add_argument("--sizes", default="250,500,1000", help="training problems per database, increasing")
    ap.add_argument("--test", type=Path, required=True, help="test problems (an MBM-format folder)")
    ap.add_argument("--ids", default="1-50", help="test problem ids (default 1-50)")
    ap.add_argument("--seeds", type=int, default=3, help="runs per (problem, sampler), default 3")
    ap.add_argument("--epochs", type=int, default=20, help="encoder epochs (the README's pipeline: 20)")
    ap.add_argument("--experience", choices=("gmm", "connect"), default="connect",
                    help="how rrtc uses the experience (default connect, firewarp's; gmm: the paper's)")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--out", type=Path, required=True, help="folder for the databases, encoders and results")
    args = ap.parse_args(argv)
    try:
        args.sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--sizes must be whole numbers, got {args.sizes!r}")
    if not args.sizes or args.sizes != sorted(set(args.sizes)) or args.sizes[0] < 1:
        ap.error("--sizes must be increasing positive numbers")
    if args.seeds < 1 or args.epochs < 1:
        ap.error("--seeds and --epochs must be at least 1")
    return args


def firewarp(*argv) -> None:
    """One firewarp command; its failure stops the script with its own message."""
    done = subprocess.run([sys.executable, "-m", "firewarp", *map(str, argv)], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"convergence: firewarp {' '.join(map(str, argv[:2]))} failed:\n{done.stderr.strip()}")


def build(args) -> dict[int, tuple[Path, Path]]:
    """size -> (database, encoder), built by the README's pipeline from the first `size` solved problems."""
    from firewarp.fire.mining import read_paths
    from firewarp.jsonl import atomic_write

    records = sorted(read_paths(args.train / "paths.jsonl"), key=lambda r: int(r["problem"]))
    if len(records) < args.sizes[-1]:
        raise SystemExit(f"convergence: {args.train / 'paths.jsonl'} holds {len(records)} solved problems, "
                         f"fewer than --sizes' {args.sizes[-1]}")
    args.out.mkdir(parents=True, exist_ok=True)
    files = {}
    for n in args.sizes:
        paths, db, model = (args.out / f"paths_{n}.jsonl", args.out / f"db_{n}.npz", args.out / f"model_{n}.pt")
        if not paths.is_file():
            with atomic_write(paths) as f:
                f.write("".join(json.dumps(r) + "\n" for r in records[:n]).encode())
        if not db.is_file():
            print(f"mining {n} problems ...", file=sys.stderr, flush=True)
            firewarp("mine", args.train, "--paths", paths, "--neighbourhood", "cube", "--out", db, "--no-progress")
        print(f"training on {n} problems (resumed or finished where {model.name} exists) ...", file=sys.stderr,
              flush=True)
        firewarp("train", db, "--out", model, "--epochs", args.epochs, "--no-progress")
        files[n] = (db, model)
    return files


def main(argv=None) -> int:
    args = parse_args(argv)
    files = build(args)

    import numpy as np

    from firewarp.bench.intervals import median_ratio_interval
    from firewarp.collision import Checker
    from firewarp.datasets.mbm import list_problems, load_problem, parse_ids
    from firewarp.fire.retrieval import preload
    from firewarp.query import Experience, SamplerSpec, plan_query
    from firewarp.robot import RobotModel

    robot = RobotModel.fetch()
    experience = Experience(args.experience)
    specs = {"uniform": SamplerSpec()}
    for n, (db, model) in files.items():
        specs[f"fire-{n}"] = SamplerSpec("fire", str(db), str(model))
        preload("fire", str(db), str(model), specs[f"fire-{n}"].retrieval_config(experience))
    wanted = set(parse_ids(args.ids))
    problems = [load_problem(f, robot) for f in list_problems(args.test) if f.id in wanted]
    times = {name: defaultdict(list) for name in specs}
    skipped = []
    for p in problems:
        ends = robot.prepare_state(np.array([p.start, p.goal]))  # (the planners' +-pi clamp first)
        if not Checker(robot, p.scene, device="cpu").valid_states(ends).all():
            skipped.append(p.id)
            continue
        for seed in range(args.seeds):
            for name, spec in specs.items():
                checker = Checker(robot, p.scene, device="cpu")  # each run builds its own workspace
                r = plan_query("rrtc", robot, checker, p, args.time_limit, range_="tuned", seed=seed,
                               dynamic_domain=True, sampler=spec, experience=experience)
                times[name][p.id].append(r.time_s if r.status.solved else args.time_limit)
        print(f"problem {p.id} done", file=sys.stderr, flush=True)

    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    print(f"test set {args.test} ids {args.ids} ({len(problems) - len(skipped)} valid; skipped {skipped}), "
          f"{args.seeds} seed(s), experience {experience.value}, time limit {args.time_limit:g} s; load {load}")
    print("| sampler | median ms | ÷ uniform [95%] | verdict |")
    print("|---|---:|---|---|")
    for name in specs:
        runs = [t for v in times[name].values() for t in v]
        ci = None if name == "uniform" else median_ratio_interval(times[name], times["uniform"])
        cells = ["", ""] if ci is None else [str(ci), ci.verdict]
        print(f"| {name} | {1e3 * float(np.median(runs)):.2f} | {cells[0]} | {cells[1]} |")
    print("\n| doubling | larger ÷ smaller [95%] | verdict |")
    print("|---|---|---|")
    for small, large in zip(args.sizes, args.sizes[1:]):
        ci = median_ratio_interval(times[f"fire-{large}"], times[f"fire-{small}"])
        print(f"| {small} -> {large} | {ci} | {'no gain' if ci.verdict == 'unclear' else ci.verdict} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
