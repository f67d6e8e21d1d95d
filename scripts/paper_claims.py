#!/usr/bin/env python
"""The paper's claims as verdicts on a `firewarp bench` run: FIRE against each other sampler.

    python scripts/paper_claims.py results/mbm-seeds [--fire fire,fire-connect] [--against uniform,flame,...]

Reads the run's runs.csv. For every (set, planner) and FIRE sampler, and every sampler it is held
against, prints FIRE's median time over that sampler's (unsolved runs at the limit, as the bench's
summary), its 95% paired cluster-bootstrap interval (`firewarp.bench.intervals`: problems drawn with
replacement, each with all its seeds' runs of both samplers) and the verdict: "holds" where the whole
interval lies below 1 (FIRE faster), "reversed" where it lies above 1, else "unclear". The paper's
claims (Sec. V-A, V-B): FIRE plans faster than uniform sampling and than FLAME, STATIC and MPNet-SMP.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

from firewarp.bench.intervals import median_ratio_interval


def load_runs(path: Path) -> dict:
    """{(set, planner, sampler): {problem: [times (s), unsolved at the limit]}}."""
    cells: dict = defaultdict(lambda: defaultdict(list))
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            solved = row["solved"].strip().lower() in ("1", "true")
            time_s = float(row["time_s"]) if solved and row["time_s"] else float(row["time_limit"])
            cells[(row["set"], row["planner"], row["sampler"])][row["problem"]].append(time_s)
    return cells


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="A firewarp bench output directory (its runs.csv).")
    ap.add_argument("--fire", default="fire", help="FIRE's samplers (comma-separated names in the run; any "
                    "sampler may be held against the others, e.g. STATIC with a larger database).")
    ap.add_argument("--against", default="uniform,flame,static,mpnet",
                    help="The samplers FIRE is held against (those the run has).")
    args = ap.parse_args()
    runs = args.run / "runs.csv"
    if not runs.is_file():
        sys.exit(f"error: {runs} does not exist (a firewarp bench output directory holds it)")
    cells = load_runs(runs)
    fires, against = args.fire.split(","), args.against.split(",")
    samplers = {s for _, _, s in cells}
    missing = sorted(set(fires) - samplers)
    if missing:
        sys.exit(f"error: {runs} has no runs of {', '.join(missing)}; it has {', '.join(sorted(samplers))}")
    print(f"{runs}: the sampler's median time / the other's, 95% paired bootstrap interval, verdict")
    print("| set | planner | sampler | against | problems | ratio | 95% interval | verdict |")
    print("|---|---|---|---|---:|---:|---|---|")
    for set_name, planner in sorted({(s, p) for s, p, _ in cells}):
        for fire in fires:
            mine = cells.get((set_name, planner, fire))
            if not mine:
                continue
            for other in against:
                theirs = cells.get((set_name, planner, other))
                if not theirs or other == fire:
                    continue
                iv = median_ratio_interval(mine, theirs)
                if iv is None:
                    continue
                verdict = "holds" if iv.high < 1 else "reversed" if iv.low > 1 else "unclear"
                print(f"| {set_name} | {planner} | {fire} | {other} | {iv.problems} | {iv.ratio:.2f}x | "
                      f"[{iv.low:.2f}, {iv.high:.2f}] | {verdict} |")


if __name__ == "__main__":
    main()
