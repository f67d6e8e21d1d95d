"""Batched planning: P problems in one launch per chunk vs one problem at a time, same run.

    python scripts/bench_batch.py --problems DIR [--count 100] [--device cuda] [--instances 128,256]
                                  [--kernels warp,thread]

Problems beyond those in DIR are repeated with other seeds (say so in reports). Prints total wall time,
solved problems per second of wall time and the per-problem median time (sequential: planning time;
batch: search time until the problem's chunk returned solved; unsolved count at the limit). `warp`
is the RRT-Connect kernel with a warp of 32 threads per tree pair (CUDA's default), `thread` the one
with one thread per tree pair. The batch searches on `--device`; found paths are shortcut and
densely re-validated on the CPU (SIMD path), where those short, launch-bound jobs are fastest. More
tree pairs per problem cut the batch's tail: a problem is done when its first instance succeeds.
"""

from __future__ import annotations

import time
from pathlib import Path

import click
import numpy as np

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.planning.kernel_planner import KernelPlanner, KernelPlannerConfig, plan_batch
from firewarp.planning.status import PlanStatus
from firewarp.robot import RobotModel


@click.command()
@click.option("--problems", type=click.Path(exists=True, file_okay=False, path_type=Path), required=True)
@click.option("--count", default=100, show_default=True)
@click.option("--device", default="cuda", show_default=True)
@click.option("--instances", default="128", show_default=True,
              help="tree pairs per problem in the batch; a comma list runs one batch per value")
@click.option("--time-limit", default=30.0, show_default=True)
@click.option("--kernels", default="warp,thread", show_default=True,
              help="batch kernels: warp (32 threads per tree pair), thread (one)")
@click.option("--sequential/--no-sequential", default=True, help="also plan one at a time on the CPU")
def main(problems: Path, count: int, device: str, instances: str, kernels: str, time_limit: float,
         sequential: bool) -> None:
    robot = RobotModel.fetch()
    files = list_problems(problems)
    loaded = [load_problem(f, robot) for f in files]
    valid = []  # (problem, its CPU checker: also the batch's, for shortcutting and validation)
    for p in loaded:
        c = Checker(robot, p.scene, device="cpu")
        if c.valid_states(np.stack([robot.prepare_state(p.start), robot.prepare_state(p.goal)])).all():
            valid.append((p, c))
    chosen = [valid[i % len(valid)][0] for i in range(count)]
    checkers = [valid[i % len(valid)][1] for i in range(count)]
    click.echo(f"{problems.name}: {len(valid)} valid problems, planning {count} "
               f"({'repeats included' if count > len(valid) else 'no repeats'})")
    base = dict(range=1.0, dynamic_domain=True, balance=True, max_nodes=8192)

    rows = []
    if sequential:
        times, solved = [], 0
        t0 = time.perf_counter()
        for i, p in enumerate(chosen):
            planner = KernelPlanner(Checker(robot, p.scene, device="cpu"), config=KernelPlannerConfig(seed=i, **base))
            r = planner.solve(p.start, p.goal, time_limit=time_limit)
            solved += r.status is PlanStatus.EXACT_SOLUTION
            times.append(r.time_s)
        wall = time.perf_counter() - t0
        rows.append(("cpu, one at a time", wall, solved / wall, float(np.median(times)), solved))

    timings = []
    for kernel in kernels.split(","):
        if kernel not in ("warp", "thread"):
            raise click.BadParameter(f"unknown kernel {kernel!r} (warp, thread)", param_hint="--kernels")
        for n in (int(v) for v in instances.split(",")):
            config = KernelPlannerConfig(instances=n, cooperative=kernel == "warp", **base)
            plan_batch(robot, checkers[:2], [p.start for p in chosen[:2]], [p.goal for p in chosen[:2]],
                       config=config, time_limit=time_limit, device=device)  # compile and warm up
            t0 = time.perf_counter()
            results, timing = plan_batch(robot, checkers, [p.start for p in chosen], [p.goal for p in chosen],
                                         config=config, time_limit=time_limit, device=device)
            wall = time.perf_counter() - t0
            solved = sum(r.status is PlanStatus.EXACT_SOLUTION for r in results)
            times = [r.time_s if r.status is PlanStatus.EXACT_SOLUTION else time_limit for r in results]
            label = f"{device}, {count} x {n}, {kernel}"
            rows.append((label, wall, solved / wall, float(np.median(times)), solved))
            timings.append((label, timing))

    click.echo(f"{'mode':32} {'wall s':>8} {'solved/s':>11} {'median s':>9} {'solved':>7}")
    for mode, w, rate, med, ok in rows:
        click.echo(f"{mode:32} {w:8.2f} {rate:11.2f} {med:9.4f} {ok:4d}/{count}")
    for label, timing in timings:
        click.echo(f"{label}: search {timing['search_s']:.2f} s of {timing['total_s']:.2f} s (rest: set-up, "
                   "paths, shortcutting and dense validation)")


if __name__ == "__main__":
    main()
