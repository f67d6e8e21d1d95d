#!/usr/bin/env python
"""VAMP's RRT-Connect and firewarp's planner on the same MBM problems, side by side in one process.

VAMP (KavrakiLab's SIMD planner) is a baseline here, never a dependency of firewarp: when `import
vamp` fails the script prints one line saying so and exits 0. Build it, in a venv that also sees
the system site-packages (firewarp is installed editable there, with warp, ompl and torch):

    python3 -m venv --system-site-packages /tmp/vamp-venv     # before the build: it reuses this venv
    ROBOTS=fetch STRUCTS=Fetch bash /work/shared/tools/build-vamp.sh
    /tmp/vamp-venv/bin/python scripts/compare_vamp.py --ids 1-50 [--sets box,cage] [--seeds 1]
    /tmp/vamp-venv/bin/python scripts/compare_vamp.py --range default --range tuned   # two firewarp columns
    /tmp/vamp-venv/bin/python scripts/compare_vamp.py --sampler uniform --sampler fire --db db.npz --model model.pt

Per problem of each set (the MBM problems in --ids whose start and goal firewarp's checker accepts,
after its +-pi clamp) and per seed, in turn: VAMP's `rrtc` with VAMP's defaults
(`configure_robot_and_planner_with_kwargs("fetch", "rrtc")`: range 1.0, dynamic domain, balanced
trees, Halton samples, reset per problem; seeds 2.. continue its stream, as VAMP's own
`evaluate_mbm.py --trials`), then `simplify`; then each firewarp configuration (in an order shuffled per
run, seeded by the run's index: a column that always ran right after uniform measured 2-5% slower than
the same configuration run after another FIRE column, the caches left by the run before) through `plan_query`
as `firewarp plan` runs it (default: `--planner rrtc`, its range rule (--range, default the CLI's),
dynamic domain on, shortcutting on; seed k-1 for run k, so run 1 is the CLI's seed 0).

Reported per set (medians over each planner's own solved runs, in ms):
  VAMP search = `r.nanoseconds`; search+simp = `r.nanoseconds + s.nanoseconds`;
  firewarp search = `stats["search_s"]` (the kernel loop, as VAMP counts it; with --sampler fire
  the retrieval adds to it, as it is planning time) and total = `result.time_s` (search,
  shortcutting, the dense 1 cm re-check of the result, fixed costs, retrieval);
  ratios firewarp/VAMP of search (search vs search) and of total (total vs search+simp);
  then a second table: the median joint-space length of the solved runs' final paths (VAMP's simplified).
A firewarp run counts as solved when exact and densely re-validated (`validate_path`). VAMP has no
time limit (it stops at max_iterations): solved = `r.solved`; its simplified paths are also
re-checked with firewarp's checker (column "VAMP fw-valid": information, not a condition).

Scenes: MBM boxes -> VAMP cuboids (half extents, Euler angles from the quaternion as extrinsic xyz,
i.e. R = Rz(c) Ry(b) Rx(a), VAMP's `cuboid::flat`), cylinders -> VAMP capsules (its
`problem_dict_to_vamp`; in the `box` set VAMP's own rule makes them boxes, so VAMP's geometry is
slightly larger than firewarp's exact cylinders). Start/goal states VAMP's `validate` judges
differently from firewarp's checker are listed (`validity disagreements`).

Seen on the seven sets, ids 1-50 (commit 7e8aab6): no start/goal disagreements (and on 200 more
configurations per problem near the start, goal and their segment, extrinsic xyz agreed with
firewarp on all but a few capsule-inflated ones; intrinsic XYZ disagreed on 1.2% in `box`). VAMP
gives up (1 M iterations, ~0.1 s, trees of 2-4 nodes) on a few bookshelf problems firewarp solves;
~15% of VAMP's simplified paths fail firewarp's 1 cm re-check at configurations VAMP's own
`validate` also rejects (its edges are checked at 1/32 only; firewarp re-checks and re-plans).
Both planners' wall times suffer alike from other load; the header prints the load average.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import random
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ALL_SETS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick")
REPO = Path(__file__).resolve().parent.parent


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=Path, default=None,
                    help="folder holding the MBM sets (default: $FIREWARP_SHARED or ../shared/data, + mbm/problems)")
    ap.add_argument("--sets", default=",".join(ALL_SETS), help="comma-separated sets (default: all seven)")
    ap.add_argument("--ids", default="1-50", help="problem ids, e.g. 1-50 or 1,3,7 (default 1-50)")
    ap.add_argument("--seeds", type=int, default=1, help="runs per problem and planner (default 1)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="firewarp's planning time limit, s (default 10)")
    ap.add_argument("--planner", choices=("rrtc", "biest"), default="rrtc", help="firewarp's planner (default rrtc)")
    ap.add_argument("--range", dest="ranges", action="append", default=None, metavar="R|tuned",
                    help="firewarp's range: a number, 'tuned' or 'default' (the CLI's: OMPL's rule); repeat for "
                         "several columns (default: default)")
    ap.add_argument("--dynamic-domain", action=argparse.BooleanOptionalAction, default=True,
                    help="firewarp rrtc's dynamic domain (default on, as the CLI)")
    ap.add_argument("--sampler", dest="samplers", action="append", default=None, metavar="KIND[-connect][/N][:both|:goal][~S][^M][%K][+static][=E]",
                    help="firewarp sampler: uniform, fire, flame, static or mpnet (--mpnet-model); '-connect' for firewarp's CONNECT "
                         "experience (`plan --experience connect`) instead of the paper's GMM; '/N' to retrieve "
                         "only after N uniform iterations (`plan --retrieve-after N`); ':both' / ':goal' for FIRE's "
                         "query targets (`plan --query-targets`); '~S' for the GMM's sigma^2 (`plan --sigma2 S`); '^M' for the "
                         "distance of FIRE's query grids from a target (`plan --query-near M`, 'inf': every grid); '%%K' for "
                         "CONNECT's components (`plan --connect-components K`); '+static' (with /N) for STATIC's mixture until "
                         "the retrieval is due (`plan --interim-sampler static`); '=E' (with /N) to retrieve at once where "
                         "the goal's hand is enclosed, E of 26 directions blocked (`plan --retrieve-at-once-enclosed E`); repeat for "
                         "side-by-side columns (default uniform)")
    ap.add_argument("--db", default=None, help="experience database (firewarp mine) for fire/flame/static")
    ap.add_argument("--model", default=None, help="encoder checkpoint (firewarp train) for fire")
    ap.add_argument("--mpnet-model", default=None, help="MPNet-SMP model (firewarp train-mpnet) for mpnet")
    ap.add_argument("--device", default="cpu", help="Warp device of firewarp (default cpu, as VAMP)")
    args = ap.parse_args(argv)
    args.samplers = args.samplers or ["uniform"]
    args.ranges = args.ranges or [None]
    if args.seeds < 1 or not args.time_limit > 0:
        ap.error("--seeds must be >= 1 and --time-limit > 0")
    for s in args.samplers:
        if s != "uniform" and args.db is None:
            ap.error(f"--sampler {s} needs --db")
        if s.startswith("fire") and args.model is None:
            ap.error("--sampler fire needs --model")
    return args


def machine_line() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"machine: {model}, nproc {cores}, {platform.system()} {platform.release()}, Python "
            f"{platform.python_version()}; {load_line()}")


def load_line() -> str:
    """The 1-minute load average: other work on the machine inflates both planners' wall times."""
    return f"load average {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "load average unknown"


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def vamp_problem_dict(scene, name: str) -> dict:
    """An MBM scene (firewarp `Scene` of boxes, cylinders, spheres) as `vamp.problem_dict_to_vamp`'s input.

    VAMP builds a rotation as Rz(e[2]) Ry(e[1]) Rx(e[0]) from `orientation_euler_xyz` e (collision/
    factory.hh), which is scipy's extrinsic "xyz"; `name` is the problem's name (VAMP turns the
    `box` set's cylinders into boxes).
    """
    from scipy.spatial.transform import Rotation

    out = {"sphere": [], "cylinder": [], "box": [], "problem": name}
    for p in scene.primitives:
        position = [float(v) for v in p.position]
        euler = [float(v) for v in Rotation.from_quat(p.quaternion).as_euler("xyz")]  # quaternion xyzw
        if p.kind == "box":
            out["box"].append({"name": p.name, "position": position, "orientation_euler_xyz": euler,
                               "half_extents": [float(v) / 2 for v in p.dims]})
        elif p.kind == "cylinder":
            out["cylinder"].append({"name": p.name, "position": position, "orientation_euler_xyz": euler,
                                    "length": float(p.dims[0]), "radius": float(p.dims[1])})
        elif p.kind == "sphere":
            out["sphere"].append({"name": p.name, "position": position, "radius": float(p.dims[0])})
        else:
            raise ValueError(f"{p.name}: no VAMP shape for primitive kind {p.kind!r}")
    return out


@dataclass
class Column:
    """Runs of one planner configuration on one set."""

    search: list[float] = field(default_factory=list)  # s, solved runs
    total: list[float] = field(default_factory=list)  # s, solved runs
    solved: int = 0
    runs: int = 0
    checked_valid: int = 0  # VAMP only: simplified paths firewarp's dense check accepts
    failures: list[str] = field(default_factory=list)
    retrieval: list[float] = field(default_factory=list)  # s, solved runs (firewarp)
    occupancy: list[float] = field(default_factory=list)  # s, solved runs (firewarp)
    length: list[float] = field(default_factory=list)  # joint-space length (rad) of the solved runs' paths


@dataclass
class Config:
    label: str
    sampler: object  # SamplerSpec
    range_: object
    experience: object  # planning.samplers.Experience


def median_ms(values) -> float | None:
    return 1e3 * statistics.median(values) if values else None


def fmt_ms(value) -> str:
    if value is None:
        return "-"
    return f"{value:.3f}" if value < 1 else f"{value:.2f}" if value < 100 else f"{value:.0f}"


def ratio(a, b) -> str:
    return "-" if a is None or not b else f"{a / b:.2f}"


def main(argv=None, require_vamp: bool = True) -> int:
    """The comparison; without VAMP it skips (require_vamp) or runs firewarp's columns alone."""
    args = parse_args(argv)
    try:
        import vamp
    except ImportError as exc:
        if require_vamp:
            print(f"compare_vamp: skipped, VAMP is not importable ({type(exc).__name__}: {exc}); build it with "
                  f"/work/shared/tools/build-vamp.sh and run this script with that venv's python (see its docstring)")
            return 0
        vamp = None

    import numpy as np

    from firewarp.bench.experiment import find_root, shared_dir
    from firewarp.collision import Checker
    from firewarp.datasets.mbm import load_problem, parse_ids, select_problems
    from firewarp.planning.factory import resolve_range
    from firewarp.planning.status import PlanStatus, path_length  # (joint-space: the torso's metres as radians)
    from firewarp.planning.validate import validate_path
    from firewarp.query import SamplerSpec, plan_query
    from firewarp.robot import JointLimitError, RobotModel

    root = args.problems or shared_dir(find_root(Path(__file__))) / "mbm" / "problems"
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    ids = parse_ids(args.ids)
    from firewarp.planning.samplers import Experience

    configs = []
    for name in args.samplers:
        rest, _, enclosed = name.partition("=")
        rest, _, interim = rest.partition("+")
        rest, _, components = rest.partition("%")
        rest, _, near = rest.partition("^")
        spec, _, sigma2 = rest.partition("~")
        name_, _, targets = spec.partition(":")
        kind, _, after = name_.partition("/")
        sampler, _, how = kind.partition("-")
        try:
            defer = int(after) if after else 0
            experience = Experience(how or "gmm")
            sigma2 = float(sigma2) if sigma2 else None
            near = float(near) if near else None
            components = int(components) if components else None
            enclosed = int(enclosed) if enclosed else None
            if interim not in ("", "static") or (interim and not defer) or \
                    (enclosed is not None and not (defer and 1 <= enclosed <= 26)):
                raise ValueError
            if sampler not in ("uniform", "fire", "flame", "static", "mpnet") or not defer >= 0 or \
                    (sampler == "uniform" and (how or after or sigma2)) or targets not in ("", "both", "goal") or \
                    (sigma2 is not None and not 0 < sigma2 < float("inf")) or (near is not None and not near > 0) or \
                    (components is not None and (components < 1 or experience is not Experience.CONNECT)):
                raise ValueError
        except ValueError:
            raise SystemExit(f"compare_vamp: bad --sampler {name!r} (KIND[-connect][/N][:both|:goal][~S][^M][%K][+static][=E], "
                             "KIND one of uniform, fire, flame, static, mpnet; S, M > 0; K >= 1 with -connect; "
                             "+static and =E (1-26) with /N)") from None
        for range_ in args.ranges:
            range_ = None if range_ is None or range_.lower() == "default" else range_
            label = f"{args.planner}:{name}" + ("" if range_ is None else f"@{range_}")
            resolved = resolve_range(range_, args.planner)  # a bad --range stops here
            model = {"fire": args.model, "mpnet": args.mpnet_model}.get(sampler)
            configs.append(Config(label, SamplerSpec(sampler, None if sampler == "mpnet" else args.db, model,
                                                     sigma2=sigma2, defer=defer, targets=targets or None,
                                                     near=near, components=components, interim=interim or "uniform",
                                                     enclosed=enclosed),
                                  resolved, experience))
    if len({c.label for c in configs}) < len(configs):
        raise SystemExit("compare_vamp: the same --sampler/--range given twice")
    for c in configs:
        c.sampler.preload(c.experience)
    gc.freeze()  # as `firewarp plan` does: the collector's full passes skip what is loaded for good

    robot = RobotModel.fetch()
    if vamp is not None:
        vm, vamp_planner, plan_settings, simp_settings = vamp.configure_robot_and_planner_with_kwargs("fetch", "rrtc")
        halton = vm.halton()
        lower, upper = np.asarray(vm.lower_bounds()), np.asarray(vm.upper_bounds())
        if list(vm.joint_names()) != list(robot.joint_names) or not (
                np.allclose(lower, robot.lower, atol=1e-5) and np.allclose(upper, robot.upper, atol=1e-5)):
            raise SystemExit(f"compare_vamp: VAMP's fetch ({list(vm.joint_names())}) does not plan firewarp's "
                             f"group {list(robot.joint_names)} with the same limits")
        vamp_settings = (f"VAMP fetch rrtc range {plan_settings.range:g}, dynamic domain "
                         f"{plan_settings.dynamic_domain}, max iterations {plan_settings.max_iterations}")
    else:
        vamp_settings = "VAMP not importable: firewarp's columns only"

    ranges = ", ".join(f"{c.label}={robot_default_range(robot) if c.range_ is None else c.range_}" for c in configs)
    print(machine_line())
    print(f"firewarp {git_commit()}, Warp device {args.device}; {vamp_settings}; "
          f"firewarp {args.planner} dynamic domain {args.dynamic_domain}, time limit {args.time_limit:g} s, "
          f"ranges {ranges}; "
          f"seeds {args.seeds}; sets from {root}", flush=True)

    def vamp_run(start32, goal32, env):
        r = vamp_planner(start32, [goal32], env, plan_settings, halton)
        if not r.solved:
            return r, None
        return r, vm.simplify(r.path, env, simp_settings, halton)

    def firewarp_run(c: Config, checker, problem, seed: int):
        return plan_query(args.planner, robot, checker, problem, args.time_limit, range_=c.range_, seed=seed,
                          simplify=True, dynamic_domain=args.dynamic_domain, sampler=c.sampler,
                          experience=c.experience)

    table, disagreements, warmed, run_index = [], [], False, -1
    t_begin = time.perf_counter()
    for set_name in sets:
        files = select_problems(root / set_name, ids)
        columns = {**({"vamp": Column()} if vamp else {}), **{c.label: Column() for c in configs}}
        n_valid, invalid_ids = 0, []
        for f in files:
            problem = load_problem(f, robot)
            checker = Checker(robot, problem.scene, device=args.device)
            try:
                start, goal = robot.prepare_state(problem.start), robot.prepare_state(problem.goal)
            except JointLimitError:
                invalid_ids.append(f.id)
                continue
            start32, goal32 = start.astype(np.float32), goal.astype(np.float32)
            fw_ok = checker.valid_states(np.stack([start, goal]))
            if vamp is not None:
                env = vamp.problem_dict_to_vamp(vamp_problem_dict(problem.scene, set_name))
                vamp_ok = [vm.validate(start32, env), vm.validate(goal32, env)]
                for which, a, b in (("start", fw_ok[0], vamp_ok[0]), ("goal", fw_ok[1], vamp_ok[1])):
                    if bool(a) != bool(b):
                        disagreements.append(f"{set_name} {f.id} {which}: firewarp {'valid' if a else 'invalid'}, "
                                             f"VAMP {'valid' if b else 'invalid'}")
            if not fw_ok.all():
                invalid_ids.append(f.id)
                continue
            n_valid += 1
            if not warmed:  # kernel loading and first-call costs outside the timed runs
                if vamp is not None:
                    vamp_run(start32, goal32, env)
                for c in configs:
                    firewarp_run(c, checker, problem, 0)
                warmed = True
            if vamp is not None:
                halton.reset()
            for seed in range(args.seeds):
                run_index += 1
                if vamp is not None:
                    col = columns["vamp"]
                    col.runs += 1
                    r, s = vamp_run(start32, goal32, env)
                    if s is not None:
                        col.solved += 1
                        col.search.append(r.nanoseconds * 1e-9)
                        col.total.append((r.nanoseconds + s.nanoseconds) * 1e-9)
                        simplified = np.asarray(s.path.numpy(), np.float64)
                        col.checked_valid += validate_path(simplified, start, goal, checker, robot).valid
                        col.length.append(path_length(simplified))
                    else:
                        col.failures.append(f"{f.id}")
                # The firewarp columns in an order shuffled per run (seeded by the run's index): a column
                # follows each of the others (or VAMP) alike, not always the same one's caches.
                order = list(configs)
                random.Random(run_index).shuffle(order)
                for c in order:
                    col = columns[c.label]
                    col.runs += 1
                    # Each run gets a checker of its own, as one `firewarp plan` of the problem does: it builds the
                    # workspace's occupancy grid anew (`occupancy_s`, in its total) and no column plans over
                    # tables another column (or the validation) has just brought into the caches.
                    fresh = Checker(robot, problem.scene, device=args.device)
                    result = firewarp_run(c, fresh, problem, seed)
                    ok = result.status is PlanStatus.EXACT_SOLUTION and validate_path(
                        result.path, problem.start, problem.goal, checker, robot).valid
                    if ok:
                        col.solved += 1
                        col.total.append(result.time_s)
                        search = result.stats.search_s
                        col.search.append((result.time_s if search is None else search)
                                          + (result.stats.retrieval_s or 0.0))
                        col.retrieval.append(result.stats.retrieval_s or 0.0)
                        col.occupancy.append(result.stats.occupancy_s or 0.0)
                        col.length.append(path_length(result.path))
                    else:
                        col.failures.append(f"{f.id}:{result.status.value}")
        table.append((set_name, n_valid, len(files), columns))
        summary = ", ".join(f"{k} {v.solved}/{v.runs} search {fmt_ms(median_ms(v.search))} ms "
                            f"total {fmt_ms(median_ms(v.total))} ms" for k, v in columns.items())
        print(f"{set_name}: {n_valid}/{len(files)} valid (invalid: {', '.join(map(str, invalid_ids)) or 'none'}); "
              f"{summary} [{time.perf_counter() - t_begin:.0f} s]", file=sys.stderr, flush=True)
        for k, v in columns.items():
            if v.failures:
                print(f"  {set_name} {k} unsolved: {', '.join(v.failures)}", file=sys.stderr, flush=True)
    gc.unfreeze()

    pooled = {k: Column() for k in table[0][3]} if table else {}
    for _, _, _, columns in table:
        for k, v in columns.items():
            p = pooled[k]
            p.search += v.search
            p.total += v.total
            p.solved += v.solved
            p.runs += v.runs
            p.checked_valid += v.checked_valid
            p.retrieval += v.retrieval
            p.occupancy += v.occupancy
            p.length += v.length
    rows = table + ([("all", sum(t[1] for t in table), sum(t[2] for t in table), pooled)] if len(table) > 1 else [])

    head = ["set", "n"] + (["VAMP solved", "VAMP search ms", "VAMP search+simp ms", "VAMP fw-valid"] if vamp else [])
    base = configs[0]
    for c in configs:
        head += [f"{c.label} solved", f"{c.label} search ms", f"{c.label} total ms"]
        if c is not base:
            head += [f"{c.label} retrieval ms", f"{c.label} occupancy ms", f"{c.label}/{base.label} total"]
        if vamp:
            head += [f"{c.label}/VAMP search", f"{c.label}/VAMP total"]
    print()
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for set_name, n_valid, n_files, columns in rows:
        cells = [set_name, f"{n_valid}/{n_files}"]
        if vamp:
            v = columns["vamp"]
            vs, vt = median_ms(v.search), median_ms(v.total)
            cells += [f"{v.solved}/{v.runs}", fmt_ms(vs), fmt_ms(vt), f"{v.checked_valid}/{v.solved}"]
        bt = median_ms(columns[base.label].total)
        for c in configs:
            col = columns[c.label]
            fs, ft = median_ms(col.search), median_ms(col.total)
            cells += [f"{col.solved}/{col.runs}", fmt_ms(fs), fmt_ms(ft)]
            if c is not base:
                cells += [fmt_ms(median_ms(col.retrieval)), fmt_ms(median_ms(col.occupancy)), ratio(ft, bt)]
            if vamp:
                cells += [ratio(fs, vs), ratio(ft, vt)]
        print("| " + " | ".join(cells) + " |")
    print()
    # Path quality beside the times: a faster finish that left longer paths would not be a like-for-like total.
    names = (["vamp"] if vamp else []) + [c.label for c in configs]
    print("| set | " + " | ".join(f"{'VAMP' if k == 'vamp' else k} length rad" for k in names) + " |")
    print("|" + "---|" * (len(names) + 1))
    for set_name, _, _, columns in rows:
        print(f"| {set_name} | " + " | ".join(
            f"{statistics.median(columns[k].length):.2f}" if columns[k].length else "-" for k in names) + " |")
    print()
    print(f"n: problems with a valid start and goal (firewarp's checker) / problems in --ids. Medians over each "
          f"planner's solved runs; firewarp solved = exact and densely re-validated; VAMP fw-valid: VAMP's "
          f"simplified paths firewarp's 1 cm re-check accepts. Wall time {time.perf_counter() - t_begin:.0f} s; "
          f"{load_line()} at the end.")
    if vamp:
        print(f"validity disagreements (start/goal, VAMP validate vs firewarp Checker): {len(disagreements)}"
              + "".join(f"\n  {d}" for d in disagreements))
    return 0


def robot_default_range(robot) -> str:
    from firewarp.planning.kernel_planner import default_range

    return f"{default_range(robot):.3g} (OMPL's rule)"


if __name__ == "__main__":
    sys.exit(main())
