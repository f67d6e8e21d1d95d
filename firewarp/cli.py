"""The ``firewarp`` command line: ``plan`` and ``validate`` here; ``generate``/``solve``
(:mod:`firewarp.datasets.commands`) and ``mine``/``train``/``db`` (:mod:`firewarp.fire.commands`)
are registered lazily (see ``LAZY_COMMANDS``).

Results files are JSON Lines, one planning query per line (see :class:`firewarp.planning.PlanResult`):
``problem``, ``status`` (snake_case), ``time_s``, ``joint_names``, ``path`` (list of joint vectors, start
first, goal last), ``planner``, ``seed``, ``reason`` (list of strings), ``stats``.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import sys
import warnings
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

import click

DEFAULT_PLANNER = "rrtc"  # firewarp's kernel RRT-Connect: every valid MBM problem solved, ~30x OMPL's speed
BACKENDS = ("primitives", "voxels")


# ---------------------------------------------------------------------------------------- helpers
class FiniteFloatRange(click.FloatRange):
    """click.FloatRange that also refuses nan and inf (nan passes every range comparison)."""

    def convert(self, value, param, ctx):
        import math

        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


def _fail(message: str) -> click.ClickException:
    return click.ClickException(message)


@contextlib.contextmanager
def _plain_warnings():
    """Show Python warnings as 'warning: ...' lines on stderr (restored afterwards)."""
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        click.echo(f"warning: {message}", err=True)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def _ids_callback(ctx, param, value):
    """``"1-50"``, ``"1,3,7"``, ``"1-5,9"`` -> ids; None/``"all"`` -> None (every problem)."""
    from .datasets.mbm import parse_ids

    try:
        return parse_ids(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None


def _device_callback(ctx, param, value):
    from .device import device_option_callback  # (numpy and Warp load only when a command runs)

    return device_option_callback(ctx, param, value)


def _planner_callback(ctx, param, value):
    from .planning.factory import is_kernel_planner
    from .planning.ompl_planners import UnknownPlannerError, canonical_name

    if is_kernel_planner(value):
        return value
    try:
        return canonical_name(value)
    except UnknownPlannerError as exc:
        raise click.BadParameter(f"{exc} (or firewarp's kernel planners rrtc, biest)", ctx=ctx,
                                 param=param) from None


def read_results(path: Path) -> tuple[list[dict[str, Any]], int, list[str]]:
    """Parse a results file written by ``firewarp plan``: (records, good_bytes, notes), as
    `jsonl.read_jsonl`; a file holding no results raises `NotJsonLinesError`."""
    from .jsonl import read_jsonl

    return read_jsonl(path, ("problem", "status"), "plan results")


def _latest_by_problem(records: Iterable[dict[str, Any]]) -> dict[Any, dict[str, Any]]:
    latest: dict[Any, dict[str, Any]] = {}
    for rec in records:
        latest[_problem_key(rec["problem"])] = rec
    return latest


def _problem_key(value: Any) -> Any:
    try:
        return int(value)
    except (TypeError, ValueError):
        return value


def _select_problems(problems_dir: Path, ids: set[int] | None):
    from .datasets.mbm import select_problems

    try:
        return select_problems(problems_dir, ids)
    except (FileNotFoundError, ValueError) as exc:
        raise _fail(str(exc)) from None


def _load(files, robot, sensed: bool = False):
    """The problem of `files`; with `sensed`, its scene is the depth cameras' cloud scene_sensedNNNN.npy."""
    from .datasets.mbm import ProblemFormatError, load_problem

    try:
        problem = load_problem(files, robot)
    except ProblemFormatError as exc:
        raise _fail(f"malformed problem {files.id}: {exc}") from None
    except (OSError, ValueError, KeyError) as exc:
        raise _fail(f"cannot read problem {files.id} ({files.scene.name}, {files.request.name}): {exc}") from None
    if sensed:
        from .datasets.generate import load_sensed_scene, sensed_cloud_path

        try:
            sensed_scene = load_sensed_scene(files)
        except ValueError as exc:
            raise _fail(f"problem {files.id}: {exc}") from None
        if sensed_scene is None:
            raise _fail(f"problem {files.id} has no sensed cloud {sensed_cloud_path(files.scene.parent, files.id)} "
                        f"(make one with 'firewarp generate --sensed')")
        problem.scene = sensed_scene
    return problem


def _sensed_backend(sensed: bool, backend: str) -> str:
    if sensed and backend != "voxels":
        raise click.BadParameter("--sensed plans against a point cloud: use --backend voxels", param_hint="--backend")
    return backend


def _robot():
    from .robot import RobotModel

    try:
        return RobotModel.fetch()
    except Exception as exc:  # a broken install is a user-facing error, not a traceback
        raise _fail(f"cannot load the Fetch robot model: {exc}") from None


def _checker(robot, scene, backend: str, device: str | None):
    from .collision import Checker

    return Checker(robot, scene, backend=backend, device=device)


def _summary(records: list[dict[str, Any]], total: int) -> list[str]:
    counts = Counter(r["status"] for r in records)
    solved = [r for r in records if r["status"] == "exact_solution"]
    bad_input = counts.get("invalid_start", 0) + counts.get("invalid_goal", 0)
    lines = [f"{'status':<24}{'count':>6}"]
    for status, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])):
        lines.append(f"{status:<24}{n:>6}")
    if total > len(records):
        lines.append(f"{'(not planned)':<24}{total - len(records):>6}")
    attempted = total - bad_input
    rate = f" ({100.0 * len(solved) / attempted:.1f}%)" if attempted else ""
    lines.append(f"solved {len(solved)}/{attempted} with valid start and goal{rate}; "
                 f"{len(solved)}/{total} total")
    if solved:
        times = [float(r["time_s"]) for r in solved]
        lines.append(f"time (solved): median {statistics.median(times):.3f} s, "
                     f"mean {statistics.fmean(times):.3f} s, max {max(times):.3f} s")
    for status in ("invalid_start", "invalid_goal"):
        ids = sorted(_problem_key(r["problem"]) for r in records if r["status"] == status)
        if ids:
            lines.append(f"{status}: {', '.join(map(str, ids))}")
    return lines


# ---------------------------------------------------------------------------------------- commands
# Commands defined in other modules, imported only when used (or listed by --help), so that a
# problem in one of them never breaks the others: name -> "module:attribute".
LAZY_COMMANDS = {
    "generate": "firewarp.datasets.commands:generate",
    "solve": "firewarp.datasets.commands:solve",
    "mine": "firewarp.fire.commands:mine",
    "train": "firewarp.fire.commands:train",
    "db": "firewarp.fire.commands:db",
    "bench": "firewarp.bench.commands:bench",
}


class LazyGroup(click.Group):
    """A click group whose commands may live in other modules (see ``LAZY_COMMANDS``)."""

    def __init__(self, *args, lazy_commands: dict[str, str] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy_commands = dict(lazy_commands or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(self.lazy_commands))

    def get_command(self, ctx: click.Context, name: str):
        command = super().get_command(ctx, name)
        if command is not None or name not in self.lazy_commands:
            return command
        module_name, attr = self.lazy_commands[name].split(":")
        try:
            import importlib

            command = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            return _unavailable_command(name, f"{self.lazy_commands[name]}: {exc}")
        if not isinstance(command, click.Command):
            return _unavailable_command(name, f"{self.lazy_commands[name]} is not a click command")
        return command


def _unavailable_command(name: str, why: str) -> click.Command:
    def run():
        raise _fail(f"command {name!r} is unavailable ({why})")

    return click.Command(name, callback=run, help=f"(unavailable: {why})",
                         context_settings={"ignore_unknown_options": True, "allow_extra_args": True})


@click.group(cls=LazyGroup, lazy_commands=LAZY_COMMANDS,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="firewarp")
@click.pass_context
def main(ctx: click.Context) -> None:
    """FIRE experience-based motion planning for the Fetch robot."""
    ctx.with_resource(_plain_warnings())


@main.command()
@click.option("--problems", "problems_dir", required=True, type=click.Path(path_type=Path),
              help="Directory of MotionBenchMaker sceneNNNN.yaml/requestNNNN.yaml pairs.")
@click.option("--ids", callback=_ids_callback, default=None, metavar="SPEC",
              help="Problem ids to plan: '1-50', '1,3,7' or mixed ('1-5,9'). Default: all.")
@click.option("--planner", default=DEFAULT_PLANNER, show_default=True, callback=_planner_callback,
              help="rrtc or biest (firewarp's Warp kernel planners, any --sampler), or "
                   "'ompl:<OMPL geometric planner>' (e.g. ompl:RRTConnect, ompl:KPIECE1, ompl:PRM).")
@click.option("--time-limit", type=FiniteFloatRange(min=0, min_open=True), default=10.0,
              show_default=True, help="Planning time per problem (s).")
@click.option("--range", "range_", default=None, metavar="R|tuned",
              help="Planner range (max. extension, joint-space units) for planners that have one, or "
                   "'tuned' (scripts/tune_range.py). Default: OMPL's rule (0.2 x the joint box diagonal, "
                   "~2.65) for rrtc/biest; 0.5 for ompl:* planners.")
@click.option("--sampler", type=click.Choice(["uniform", "fire", "flame", "static"]), default="uniform",
              show_default=True, help="Sampler of the kernel planners (fire/flame/static need --db).")
@click.option("--db", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Experience database written by 'firewarp mine'.")
@click.option("--model", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Encoder checkpoint written by 'firewarp train' (for --sampler fire).")
@click.option("--mix", type=FiniteFloatRange(0, 1, min_open=True, max_open=True), default=None,
              help="fire/flame/static: lambda, the probability of sampling the GMM (else uniform). "
                   "Default: the paper's 0.5.")
@click.option("--sigma2", type=FiniteFloatRange(min=0, min_open=True), default=None,
              help="fire/flame/static: the GMM's variance sigma^2. Default: the paper's 0.2.")
@click.option("--concurrent-retrieval", is_flag=True,
              help="fire/flame/static: retrieve on a second thread while the planner starts with uniform "
                   "samples, switching to the retrieved GMM when it is ready (not the paper's protocol; "
                   "wants a free core).")
@click.option("--dynamic-domain/--no-dynamic-domain", default=True, show_default=True,
              help="rrtc only: VAMP-style dynamic domain and balanced trees (VAMP's default; "
                   "--no-dynamic-domain is the paper's plain RRT-Connect).")
@click.option("--seed", type=click.IntRange(1, 2**32 - 1), default=None,
              help="rrtc/biest: the kernel planners' seed (default 0; every problem's run is reproducible). "
                   "ompl:*: seeds OMPL's RNG once per process (a run is reproducible from a fresh start with "
                   "the same seed and problem list, not across resumed runs).")
@click.option("--backend", type=click.Choice(BACKENDS), default="primitives", show_default=True,
              help="Collision backend.")
@click.option("--sensed", is_flag=True,
              help="Plan against the depth cameras' cloud of each problem (scene_sensedNNNN.npy, from "
                   "'firewarp generate --sensed'); needs --backend voxels.")
@click.option("--device", default=None, callback=_device_callback,
              help="Warp device (cpu, cuda, cuda:N); default: CUDA if present.")
@click.option("--simplify/--no-simplify", default=True, show_default=True,
              help="Shorten solutions: the shortcut kernel (rrtc, biest; its result re-checked densely) or "
                   "OMPL's PathSimplifier (ompl:*).")
@click.option("--edge-step", type=FiniteFloatRange(min=0, min_open=True), default=0.01, show_default=True,
              help="ompl:* planners: largest sphere motion (m) between configurations checked along an edge "
                   "(rrtc and biest check at a joint-space resolution of 1/32 and re-check paths at 1 cm).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Results file (JSON Lines). Problems already in it are skipped (resume).")
@click.option("--overwrite", is_flag=True, help="Start the results file afresh instead of resuming.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: when on a terminal).")
def plan(problems_dir: Path, ids, planner: str, time_limit: float, range_, sampler, db, model, mix, sigma2,
         concurrent_retrieval: bool, dynamic_domain, seed, backend: str, sensed: bool, device, simplify: bool,
         edge_step: float, out: Path, overwrite: bool, progress) -> None:
    """Plan MBM problems and append one JSON line per problem to --out."""
    from tqdm import tqdm

    from .planning.factory import SamplerSpec, is_kernel_planner, resolve_range
    from .planning.ompl_planners import RECOMMENDED_RANGE, resolve_planner

    backend = _sensed_backend(sensed, backend)
    try:
        range_ = resolve_range(range_, planner)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--range") from None
    if not is_kernel_planner(planner):
        if sampler != "uniform":
            raise click.BadParameter(f"--sampler {sampler} needs --planner rrtc or biest", param_hint="--sampler")
        if range_ is None and hasattr(resolve_planner(planner), "setRange"):
            range_ = RECOMMENDED_RANGE
    for path, what in ((db, "--db"), (model, "--model")):
        if path is not None and not path.is_file():
            raise _fail(f"{what} {path} does not exist")
    if sampler in ("fire", "flame", "static") and db is None:
        raise click.BadParameter(f"--sampler {sampler} needs --db", param_hint="--db")
    if sampler == "fire" and model is None:
        raise click.BadParameter("--sampler fire needs --model", param_hint="--model")
    if sampler == "uniform" and (mix is not None or sigma2 is not None or concurrent_retrieval):
        raise click.BadParameter("--mix, --sigma2 and --concurrent-retrieval are for fire, flame or static",
                                 param_hint="--sampler")
    spec = SamplerSpec(sampler, None if db is None else str(db), None if model is None else str(model), mix, sigma2,
                       concurrent_retrieval)
    if sampler != "uniform":  # a damaged database or model stops here, before any problem is planned
        from .fire.retrieval import preload

        try:
            preload(sampler, spec.db, spec.model, spec.retrieval_config())
        except (OSError, ValueError) as exc:
            raise _fail(f"cannot load the experience for --sampler {sampler}: {exc}") from None
    selected = _select_problems(problems_dir, ids)
    if out.exists() and out.is_dir():
        raise _fail(f"--out {out} is a directory")
    from .jsonl import NotJsonLinesError

    try:
        records, good_bytes, notes = ([], 0, []) if overwrite else read_results(out)
    except (OSError, NotJsonLinesError) as exc:
        raise _fail(f"cannot use --out {out}: {exc}" + ("" if isinstance(exc, OSError) else
                                                          "; not appending to it (--overwrite replaces it)")) from None
    for note in notes:
        click.echo(f"warning: {note}", err=True)
    done = {k: r for k, r in _latest_by_problem(records).items() if r["status"] != "crash"}
    other = sorted({r.get("planner") for r in done.values()} - {planner}, key=str)
    if other:
        click.echo(f"warning: {out} already holds results of {', '.join(map(str, other))}; "
                   f"those problems are skipped, not re-planned with {planner}", err=True)
    todo = [f for f in selected if f.id not in done]
    skipped = len(selected) - len(todo)

    robot = _robot()
    problems = [_load(f, robot, sensed) for f in todo]  # all inputs are read before any planning starts
    click.echo(f"planning {len(todo)} problem(s) from {problems_dir} with {planner}"
               + (f" ({skipped} already in {out})" if skipped else ""), err=True)

    try:  # with --overwrite the old file is replaced only now, once every input has been read
        out.parent.mkdir(parents=True, exist_ok=True)
        fh = open(out, "r+b" if out.exists() and not overwrite else "wb")
    except OSError as exc:
        raise _fail(f"cannot write {out}: {exc}") from None
    with fh:
        fh.truncate(good_bytes)  # drop an unfinished last line before appending
        fh.seek(good_bytes)
        bar = tqdm(total=len(problems), desc="plan", unit="problem", file=sys.stderr,
                   disable=(not sys.stderr.isatty()) if progress is None else not progress)
        n_solved = 0
        try:
            for problem in problems:
                result = _plan_one(robot, problem, planner, time_limit, range_, seed, backend, device,
                                   simplify, edge_step, spec, dynamic_domain)
                line = json.dumps(result, separators=(",", ":")) + "\n"
                fh.write(line.encode())
                fh.flush()
                os.fsync(fh.fileno())
                n_solved += result["status"] == "exact_solution"
                bar.set_postfix(solved=n_solved, refresh=False)
                bar.update(1)
        finally:
            bar.close()

    records, _, _ = read_results(out)
    wanted = {f.id for f in selected}
    final = [r for k, r in _latest_by_problem(records).items() if k in wanted]
    click.echo("\n".join(_summary(final, len(selected))))


def _plan_one(robot, problem, planner: str, time_limit: float, range_, seed, backend, device, simplify,
              edge_step, sampler, dynamic_domain) -> dict[str, Any]:
    from .planning.factory import plan_query
    from .planning.status import PlanResult, PlanStatus

    try:
        checker = _checker(robot, problem.scene, backend, device)
        result = plan_query(planner, robot, checker, problem, time_limit, range_=range_, seed=seed,
                            simplify=simplify, dynamic_domain=dynamic_domain, sampler=sampler,
                            edge_step=edge_step)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # recorded (and retried on resume), never a traceback mid-run
        result = PlanResult(problem=problem.id, status=PlanStatus.CRASH, time_s=0.0,
                            joint_names=robot.joint_names, path=[], planner=planner, seed=seed,
                            reason=[f"{type(exc).__name__}: {exc}"])
    record = result.to_json_dict()
    record["stats"]["backend"] = backend
    return record


@main.command()
@click.option("--problems", "problems_dir", required=True, type=click.Path(path_type=Path),
              help="Directory of the MBM problems the results were planned on.")
@click.option("--results", "results", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Results file written by 'firewarp plan'.")
@click.option("--ids", callback=_ids_callback, default=None, metavar="SPEC",
              help="Only validate these problem ids (default: every result).")
@click.option("--backend", type=click.Choice(BACKENDS), default="primitives", show_default=True,
              help="Collision backend for the re-check.")
@click.option("--sensed", is_flag=True, help="Re-check against the sensed clouds (as 'plan --sensed').")
@click.option("--device", default=None, callback=_device_callback, help="Warp device; default: CUDA if present.")
@click.option("--max-step", type=FiniteFloatRange(min=0, min_open=True), default=0.01, show_default=True,
              help="Largest sphere motion (m) between re-checked configurations.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: when on a terminal).")
def validate(problems_dir: Path, results: Path, ids, backend: str, sensed: bool, device, max_step: float,
             progress) -> None:
    """Densely re-check every solved path in --results; exit code 1 if any is invalid."""
    import numpy as np
    from tqdm import tqdm

    from .datasets.mbm import list_problems
    from .planning.validate import validate_path

    backend = _sensed_backend(sensed, backend)
    if not results.exists():
        raise _fail(f"results file {results} does not exist")
    from .jsonl import NotJsonLinesError

    try:
        records, _, notes = read_results(results)
    except (OSError, NotJsonLinesError) as exc:
        raise _fail(f"cannot read --results {results}: {exc}") from None
    for note in notes:
        click.echo(f"warning: {note}", err=True)
    latest = _latest_by_problem(records)
    if ids is not None:
        latest = {k: r for k, r in latest.items() if k in ids}
    if not latest:
        raise _fail(f"no results to validate in {results}" + (" for the given --ids" if ids else ""))
    _select_problems(problems_dir, None)  # clear errors for a missing/empty directory
    files = {f.id: f for f in list_problems(problems_dir)}
    robot = _robot()

    n_valid, n_unsolved, failures = 0, 0, []
    bar = tqdm(total=len(latest), desc="validate", unit="path", file=sys.stderr,
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    try:
        for key in sorted(latest, key=lambda k: (0, k, "") if isinstance(k, int) else (1, 0, str(k))):
            rec = latest[key]
            bar.update(1)
            if rec["status"] != "exact_solution":
                n_unsolved += 1
                continue
            if key not in files:
                failures.append((key, f"problem {key} is not in {problems_dir}"))
                continue
            try:
                path = np.asarray(rec.get("path") or [], dtype=np.float64)
            except (TypeError, ValueError):
                path = None
            names = tuple(rec.get("joint_names") or robot.joint_names)
            if path is None or path.ndim != 2 or path.shape[1] != len(names):
                failures.append((key, f"the path is not an N x {len(names)} array of joint values"))
                continue
            if names != tuple(robot.joint_names):
                if sorted(names) != sorted(robot.joint_names):
                    failures.append((key, f"joint_names {list(names)} do not match the robot's group"))
                    continue
                path = path[:, [names.index(j) for j in robot.joint_names]]
            problem = _load(files[key], robot, sensed)
            checker = _checker(robot, problem.scene, backend, device)
            check = validate_path(path, problem.start, problem.goal, checker, robot, max_step=max_step)
            if check.valid:
                n_valid += 1
            else:
                failures.append((key, check.describe()))
    finally:
        bar.close()

    for key, why in failures:
        click.echo(f"problem {key}: INVALID {why}")
    click.echo(f"{n_valid} valid, {len(failures)} invalid, {n_unsolved} unsolved")
    if failures:
        click.get_current_context().exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
