"""Options, callbacks and helpers shared by firewarp's commands (click lives only in `firewarp.cli`)."""

from __future__ import annotations

import contextlib
import math
import re
import statistics
import warnings
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

import click

DEFAULT_PLANNER = "rrtc"  # firewarp's kernel RRT-Connect: every valid MBM problem solved, ~30x OMPL's speed
BACKENDS = ("primitives", "voxels")


class FiniteFloatRange(click.FloatRange):
    """click.FloatRange that also refuses nan and inf (nan passes every range comparison); `allow_inf`
    lets inf through where it means "no limit"."""

    def __init__(self, *args, allow_inf: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        self.allow_inf = allow_inf

    def convert(self, value, param, ctx):
        number = super().convert(value, param, ctx)
        if math.isnan(number) or (math.isinf(number) and not self.allow_inf):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


def fail(message: str) -> click.ClickException:
    return click.ClickException(message)


@contextlib.contextmanager
def plain_warnings():
    """Show Python warnings as 'warning: ...' lines on stderr (restored afterwards)."""
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        click.echo(f"warning: {message}", err=True)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def hold_exclusive(path: Path, lock: Path | None = None) -> None:
    """Hold `path`'s writer lock (`jsonl.exclusive`) until the command ends, or fail naming the file
    when another firewarp process writes it."""
    from ..jsonl import FileLockedError, exclusive

    try:
        click.get_current_context().with_resource(exclusive(path, lock))
    except FileLockedError as exc:
        raise fail(str(exc)) from None
    except OSError as exc:
        raise fail(f"cannot write {path}: {exc}") from None


def planner_label(planner: str, sampler: str, dynamic_domain: bool) -> str:
    """The `planner` field `plan` records: PLANNER:SAMPLER[:dd] for the kernel planners (as
    `query.plan_query` writes it), the OMPL planner's name otherwise."""
    from ..planning.factory import is_kernel_planner

    return f"{planner}:{sampler}" + (":dd" if dynamic_domain else "") if is_kernel_planner(planner) else planner


def describe_label(label: Any) -> str:
    """A recorded planner label spelt out: "rrtc:uniform:dd" -> "rrtc:uniform:dd (rrtc, uniform
    sampler, dynamic domain)"."""
    from ..planning.factory import is_kernel_planner

    parts = str(label).split(":")
    if len(parts) < 2 or not is_kernel_planner(parts[0]):
        return str(label)
    domain = "dynamic domain" if parts[2:] == ["dd"] else "no dynamic domain"
    return f"{label} ({parts[0]}, {parts[1]} sampler, {domain})"


def ids_callback(ctx, param, value):
    """``"1-50"``, ``"1,3,7"``, ``"1-5,9"`` -> ids; None/``"all"`` -> None (every problem)."""
    from ..datasets.mbm import parse_ids

    try:
        return parse_ids(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None


def device_callback(ctx, param, value):
    """A --device option: the resolved device, or a usage error naming why."""
    from ..device import resolve_device  # (numpy and Warp load only when a command runs)

    try:
        return resolve_device(value)
    except (RuntimeError, ValueError) as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None


def planner_callback(ctx, param, value):
    from ..planning.factory import is_kernel_planner
    from ..planning.ompl_planners import UnknownPlannerError, canonical_name

    if is_kernel_planner(value):
        return value
    try:
        return canonical_name(value)
    except UnknownPlannerError as exc:
        raise click.BadParameter(f"{exc} (or firewarp's kernel planners rrtc, biest, prrtc)", ctx=ctx,
                                 param=param) from None


def read_results(path: Path) -> tuple[list[dict[str, Any]], int, list[str]]:
    """Parse a results file written by ``firewarp plan``: (records, good_bytes, notes), as
    `jsonl.read_jsonl`; a file holding no results raises `NotJsonLinesError`."""
    from ..jsonl import read_jsonl

    return read_jsonl(path, ("problem", "status"), "plan results")


def latest_by_problem(records: Iterable[dict[str, Any]]) -> dict[Any, dict[str, Any]]:
    latest: dict[Any, dict[str, Any]] = {}
    for rec in records:
        latest[problem_key(rec["problem"])] = rec
    return latest


def problem_key(value: Any) -> Any:
    try:
        return int(value)
    except (TypeError, ValueError):
        return value


def select_problems_or_fail(problems_dir: Path, ids: set[int] | None):
    from ..datasets.mbm import select_problems

    try:
        return select_problems(problems_dir, ids)
    except (FileNotFoundError, ValueError) as exc:
        raise fail(str(exc)) from None


def load_problem_or_fail(files, robot, sensed: bool = False):
    """The problem of `files`; with `sensed`, its scene is the depth cameras' cloud scene_sensedNNNN.npy."""
    from ..datasets.mbm import ProblemFormatError, load_problem

    try:
        problem = load_problem(files, robot)
    except ProblemFormatError as exc:
        raise fail(f"malformed problem {files.id}: {exc}") from None
    except (OSError, ValueError, KeyError) as exc:
        raise fail(f"cannot read problem {files.id} ({files.scene.name}, {files.request.name}): {exc}") from None
    if sensed:
        from ..datasets.generate import load_sensed_scene, sensed_cloud_path

        try:
            sensed_scene = load_sensed_scene(files)
        except ValueError as exc:
            raise fail(f"problem {files.id}: {exc}") from None
        if sensed_scene is None:
            raise fail(f"problem {files.id} has no sensed cloud {sensed_cloud_path(files.scene.parent, files.id)} "
                        f"(make one with 'firewarp generate --sensed')")
        problem.scene = sensed_scene
    return problem


def sensed_backend(sensed: bool, backend: str) -> str:
    if sensed and backend != "voxels":
        raise click.BadParameter("--sensed plans against a point cloud: use --backend voxels", param_hint="--backend")
    return backend


def fetch_robot():
    from ..robot import RobotModel

    try:
        return RobotModel.fetch()
    except Exception as exc:  # a broken install is a user-facing error, not a traceback
        raise fail(f"cannot load the Fetch robot model: {exc}") from None


def make_checker(robot, scene, backend: str, device: str | None):
    from ..collision import Checker

    return Checker(robot, scene, backend=backend, device=device)


def summary_lines(records: list[dict[str, Any]], total: int) -> list[str]:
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
        ids = sorted(problem_key(r["problem"]) for r in records if r["status"] == status)
        if ids:
            lines.append(f"{status}: {', '.join(map(str, ids))}")
    return lines




# ------------------------------------------------------------------------------ --ray [ADDRESS]
_RAY_ADDRESS = re.compile(r"^(local|auto|(ray://)?([A-Za-z0-9][A-Za-z0-9.\-]*|\[[0-9A-Fa-f:.]+\]):\d{1,5})$")


def _ray_callback(ctx, param, value):
    if value is None or _RAY_ADDRESS.match(value):
        return value
    raise click.BadParameter(f"{value!r} is not a Ray address (host:port, ray://host:port or auto; --ray alone "
                             "starts a local instance); put a bare --ray after the arguments or write "
                             "--ray=ADDRESS", ctx=ctx, param=param)


def ray_option(local_cpus: str = "--workers CPUs"):
    """`--ray [ADDRESS]`: run the command's tasks on Ray (click: an option whose value is optional,
    `is_flag=False, flag_value="local"`). A bare --ray starts a local instance; "auto",
    "host:port" (`ray start --head`) or "ray://host:port" join a running cluster."""
    return click.option(
        "--ray", "ray_address", is_flag=False, flag_value="local", default=None, metavar="[ADDRESS]",
        callback=_ray_callback,
        help=f"Run the tasks on Ray (the 'ray' extra): bare, a local instance of {local_cpus}; auto, HOST:PORT or "
             "ray://HOST:PORT, that cluster (its nodes need firewarp and these paths). A dead worker's task is "
             "retried; results are written here as they arrive.")


def make_executor(ray_address: str | None, workers: int | None):
    """The command's executor (`firewarp.parallel`): a Ray cluster for --ray (a local instance gets
    `workers` CPUs; None: every core), else this process or `workers` spawned processes; a Ray
    connection made here is closed when the command ends."""
    from ..parallel import RayCluster, local_executor

    if ray_address is None:
        return local_executor(workers)
    local = ray_address == "local"
    try:
        cluster = RayCluster(None if local else ray_address, num_cpus=workers if local else None)
    except ImportError as exc:
        raise fail(f"--ray: {exc}") from None
    except Exception as exc:  # (Ray raises ConnectionError, RuntimeError, ValueError ... for a bad cluster)
        where = "start a local Ray instance" if local else f"connect to the Ray cluster at {ray_address}"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise fail(f"--ray: cannot {where} ({type(exc).__name__}: {first})") from None
    click.get_current_context().call_on_close(cluster.close)
    return cluster

