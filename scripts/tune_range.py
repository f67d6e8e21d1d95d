"""Find the "tuned" range of the kernel planners: a sweep over a diverse set of problems.

    python scripts/tune_range.py [--sets DIR ...] [--ids 41-50] [--time-limit 5] [--write]

For each planner (rrtc, biest) and candidate range, every problem is planned once per seed; the
score is the median planning time with failures counted at the time limit (ties: more solved).
`--write` stores the winners in assets/planners/tuned_ranges.yaml, which `--range tuned` reads.
Default problems: ids 41-50 of the five shared MBM sets (the tests and benchmarks use 1-40 too,
so prefer generated problems via --sets when they exist).
"""

from __future__ import annotations

import time
from pathlib import Path

import click
import numpy as np
import yaml

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem, parse_ids
from firewarp.planning.kernel_planner import Algorithm, KernelPlanner, KernelPlannerConfig, default_range
from firewarp.planning.status import PlanStatus
from firewarp.robot import RobotModel

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "mbm" / "problems"
FIVE_SETS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "table_under_pick", "cage")
TUNED_FILE = ROOT / "assets" / "planners" / "tuned_ranges.yaml"


@click.command()
@click.option("--sets", "set_dirs", multiple=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--ids", default="41-50", show_default=True)
@click.option("--ranges", default="0.25,0.5,0.75,1.0,1.5,2.0,default", show_default=True)
@click.option("--time-limit", default=5.0, show_default=True)
@click.option("--seeds", default=1, show_default=True)
@click.option("--write", is_flag=True, help=f"store the winners in {TUNED_FILE.relative_to(ROOT)}")
def main(set_dirs, ids, ranges, time_limit, seeds, write) -> None:
    robot = RobotModel.fetch()
    set_dirs = set_dirs or tuple(SHARED / s for s in FIVE_SETS)
    wanted = parse_ids(ids)
    problems = []
    for d in set_dirs:
        for f in list_problems(d):
            if wanted is None or f.id in wanted:
                p = load_problem(f, robot)
                c = Checker(robot, p.scene)
                if c.valid_states(np.stack([robot.prepare_state(p.start), robot.prepare_state(p.goal)])).all():
                    problems.append((d.name, p, c))
    candidates = [default_range(robot) if r == "default" else float(r) for r in ranges.split(",")]
    click.echo(f"{len(problems)} valid problems from {', '.join(d.name for d in set_dirs)}; "
               f"time limit {time_limit:g} s, {seeds} seed(s)")
    best = {}
    for algorithm in Algorithm:
        click.echo(f"\n{algorithm.value}: {'range':>7} {'median s':>9} {'mean s':>8} {'solved':>8}")
        scores = []
        for r in candidates:
            times, solved = [], 0
            t0 = time.perf_counter()
            for name, p, c in problems:
                for seed in range(seeds):
                    result = KernelPlanner(c, config=KernelPlannerConfig(algorithm=algorithm, range=r, seed=seed)).solve(
                        p.start, p.goal, time_limit=time_limit)
                    ok = result.status is PlanStatus.EXACT_SOLUTION
                    solved += ok
                    times.append(result.time_s if ok else time_limit)
            med = float(np.median(times))
            scores.append((med, -solved, r))
            click.echo(f"{'':6} {r:7.3f} {med:9.3f} {np.mean(times):8.3f} {solved:4d}/{len(times)}"
                       f"   ({time.perf_counter() - t0:.0f} s)")
        med, neg_solved, r = min(scores)
        best[algorithm.value] = {"range": round(r, 4), "median_s": round(med, 4), "solved": -neg_solved,
                                 "runs": len(problems) * seeds}
        click.echo(f"  tuned range for {algorithm.value}: {r:.3f}")
    if write:
        TUNED_FILE.parent.mkdir(parents=True, exist_ok=True)
        doc = {"source": f"scripts/tune_range.py over {', '.join(d.name for d in set_dirs)} ids {ids}, "
                         f"time limit {time_limit:g} s, {seeds} seed(s)", **best}
        tmp = TUNED_FILE.with_suffix(".tmp")
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
        tmp.replace(TUNED_FILE)
        click.echo(f"wrote {TUNED_FILE}")


if __name__ == "__main__":
    main()
