"""`firewarp plan` and `firewarp validate`.

Results files are JSON Lines, one planning query per line (see :class:`firewarp.planning.PlanResult`):
``problem``, ``status`` (snake_case), ``time_s``, ``joint_names``, ``path`` (list of joint vectors, start
first, goal last), ``planner``, ``seed``, ``reason`` (list of strings), ``stats``.
"""

from __future__ import annotations

import gc
import sys
from pathlib import Path
from typing import Any

import click

from ..planning.samplers import (CONNECT_COMPONENTS, CONNECT_MIX, CONNECT_NEAR, CONNECT_SIGMA2, CONNECT_WIDE,
                                 ENCLOSED_DIRECTIONS, ENCLOSURE_REACH)
from .options import (BACKENDS, DEFAULT_PLANNER, FiniteFloatRange, describe_label, device_callback, fail, fetch_robot,
                      hold_exclusive, ids_callback, latest_by_problem, load_problem_or_fail, make_checker,
                      planner_callback, planner_label, read_results, select_problems_or_fail, sensed_backend,
                      summary_lines)


@click.command()
@click.option("--problems", "problems_dir", required=True, type=click.Path(path_type=Path),
              help="Directory of MotionBenchMaker sceneNNNN.yaml/requestNNNN.yaml pairs.")
@click.option("--ids", callback=ids_callback, default=None, metavar="SPEC",
              help="Problem ids to plan: '1-50', '1,3,7' or mixed ('1-5,9'). Default: all.")
@click.option("--planner", default=DEFAULT_PLANNER, show_default=True, callback=planner_callback,
              help="rrtc or biest (firewarp's Warp kernel planners, any --sampler), prrtc (parallel-expansion "
                   "RRT-Connect: 512 samples per iteration, for --device cuda; range 0.5 by default), or "
                   "'ompl:<OMPL geometric planner>' (e.g. ompl:RRTConnect, ompl:KPIECE1, ompl:PRM).")
@click.option("--time-limit", type=FiniteFloatRange(min=0, min_open=True), default=10.0,
              show_default=True, help="Planning time per problem (s).")
@click.option("--range", "range_", default=None, metavar="R|tuned",
              help="Planner range (max. extension, joint-space units) for planners that have one, or "
                   "'tuned' (scripts/tune_range.py). Default: OMPL's rule (0.2 x the joint box diagonal, "
                   "~2.65) for rrtc/biest; 0.5 for ompl:* planners.")
@click.option("--sampler", type=click.Choice(["uniform", "fire", "flame", "static", "mpnet"]), default="uniform",
              show_default=True, help="Sampler of the kernel planners (fire/flame/static need --db; mpnet, the "
                                      "MPNet-SMP baseline, needs --model and no --db).")
@click.option("--db", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Experience database written by 'firewarp mine'.")
@click.option("--model", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Encoder checkpoint written by 'firewarp train' (for --sampler fire) or MPNet model written "
                   "by 'firewarp train-mpnet' (for --sampler mpnet).")
@click.option("--mix", type=FiniteFloatRange(0, 1, min_open=True, max_open=True), default=None,
              help="fire/flame/static: lambda, the probability of sampling the GMM (else uniform). "
                   f"Default: the paper's 0.5 ({CONNECT_MIX} with --experience connect).")
@click.option("--sigma2", type=FiniteFloatRange(min=0, min_open=True), default=None,
              help="fire/flame/static: the GMM's variance sigma^2. "
                   f"Default: the paper's 0.2 ({CONNECT_SIGMA2} with --experience connect).")
@click.option("--wide", type=FiniteFloatRange(0, 1), default=None,
              help="fire/flame/static with rrtc: the share of GMM samples drawn at twice the standard deviation "
                   f"(firewarp's). Default: the paper's 0 ({CONNECT_WIDE} with --experience connect).")
@click.option("--experience", type=click.Choice(["gmm", "connect"]), default="gmm", show_default=True,
              help="fire/flame/static with rrtc: how the retrieved critical samples are used. gmm: the paper's "
                   "(both trees sample the GMM with probability lambda). connect: firewarp's extension, not the "
                   f"paper's: only the goal tree samples a GMM of the {CONNECT_COMPONENTS} critical samples nearest "
                   f"the goal (lambda default {CONNECT_MIX}, sigma^2 {CONNECT_SIGMA2}, half of them at twice sigma) and grows on towards each such sample; the start tree "
                   "samples uniformly.")
@click.option("--query-targets", type=click.Choice(["both", "goal"]), default=None,
              help="fire: the query primitives' x_target: both start and goal (the paper's) or the goal alone. "
                   "Default: goal with --experience connect (it uses samples near the goal alone), else both.")
@click.option("--query-near", type=FiniteFloatRange(min=0, min_open=True, allow_inf=True), default=None,
              help="fire: a target's query primitives only from the local grids within this distance (m) of "
                   "one of its projection points (firewarp's, not the paper's; inf: every grid). "
                   f"Default: {CONNECT_NEAR} with --experience connect, else every grid.")
@click.option("--connect-components", type=click.IntRange(min=1), default=None,
              help=f"--experience connect: the critical samples nearest the goal kept as the goal tree's GMM "
                   f"components. Default: {CONNECT_COMPONENTS}.")
@click.option("--concurrent-retrieval", is_flag=True,
              help="fire/flame/static: retrieve on a second thread while the planner starts with uniform "
                   "samples, switching to the retrieved GMM when it is ready (not the paper's protocol; "
                   "wants a free core).")
@click.option("--retrieve-after", "retrieve_after", type=click.IntRange(min=0), default=0, show_default=True,
              help="fire/flame/static with rrtc/biest: run this many iterations with uniform samples first, then "
                   "build the workspace's local grids and retrieve (within the query's time; the trees are "
                   "kept). A problem solved before then retrieves nothing. 0: retrieve first, as the paper. "
                   "Not the paper's protocol.")
@click.option("--interim-sampler", type=click.Choice(["uniform", "static"]), default="uniform", show_default=True,
              help="With --retrieve-after: the sampler until the retrieval is due. static: every critical sample "
                   "of --db, as --sampler static (firewarp's, not the paper's): easy problems are solved before "
                   "the retrieval and pay none of it.")
@click.option("--retrieve-at-once-enclosed", "enclosed", type=click.IntRange(1, 26), default=None,
              help="With --retrieve-after: retrieve at once instead where at least this many of the 26 lattice "
                   f"directions from the goal's hand meet an obstacle within {ENCLOSURE_REACH} m (a goal in a shelf "
                   f"bin; firewarp's, not the paper's). {ENCLOSED_DIRECTIONS} separates MBM's shelf bins (21-24) "
                   "from its tables and Cage (12-20).")
@click.option("--dynamic-domain/--no-dynamic-domain", default=True, show_default=True,
              help="rrtc and prrtc: VAMP-style dynamic domain and balanced trees (VAMP's default; "
                   "--no-dynamic-domain is the paper's plain RRT-Connect).")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=0, show_default=True,
              help="rrtc/biest: the kernel planners' seed (every problem's run is reproducible). "
                   "ompl:*: a positive seed seeds OMPL's RNG once per process (a run is reproducible from a "
                   "fresh start with the same seed and problem list, not across resumed runs); 0 leaves it "
                   "unseeded (OMPL takes no seed 0).")
@click.option("--backend", type=click.Choice(BACKENDS), default="primitives", show_default=True,
              help="Collision backend.")
@click.option("--sensed", is_flag=True,
              help="Plan against the depth cameras' cloud of each problem (scene_sensedNNNN.npy, from "
                   "'firewarp generate --sensed'); needs --backend voxels.")
@click.option("--device", default=None, callback=device_callback,
              help="Warp device (cpu, cuda, cuda:N); default: CUDA if present.")
@click.option("--simplify/--no-simplify", default=True, show_default=True,
              help="Shorten solutions: the shortcut kernel (rrtc, biest; its result re-checked densely) or "
                   "OMPL's PathSimplifier (ompl:*).")
@click.option("--edge-step", type=FiniteFloatRange(min=0, min_open=True), default=0.01, show_default=True,
              help="ompl:* planners: largest sphere motion (m) between configurations checked along an edge "
                   "(rrtc and biest check at a joint-space resolution of 1/32 and re-check paths at 1 cm).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Results file (JSON Lines), written by one firewarp process at a time. Problems already "
                   "in it are skipped (resume). Each record names its planner: PLANNER:SAMPLER[:dd] for "
                   "rrtc/biest (e.g. rrtc:uniform:dd: rrtc, uniform sampler, dd = dynamic domain on), "
                   "ompl:NAME for OMPL's.")
@click.option("--overwrite", is_flag=True, help="Start the results file afresh instead of resuming.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: when on a terminal).")
def plan(problems_dir: Path, ids, planner: str, time_limit: float, range_, sampler, db, model, mix, sigma2,
         wide: float | None, experience: str, query_targets: str | None, query_near: float | None, connect_components: int | None,
         concurrent_retrieval: bool, retrieve_after: int, interim_sampler: str, enclosed: int | None, dynamic_domain,
         seed, backend: str, sensed: bool, device,
         simplify: bool, edge_step: float, out: Path, overwrite: bool, progress) -> None:
    """Plan MBM problems and append one JSON line per problem to --out."""
    from tqdm import tqdm

    from ..jsonl import JsonlAppender
    from ..planning.factory import is_kernel_planner, resolve_range
    from ..query import Experience, SamplerSpec, sampler_label
    from ..planning.ompl_planners import RECOMMENDED_RANGE, resolve_planner

    backend = sensed_backend(sensed, backend)
    try:
        range_ = resolve_range(range_, planner)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--range") from None
    if not is_kernel_planner(planner):
        if sampler != "uniform":
            raise click.BadParameter(f"--sampler {sampler} needs --planner rrtc or biest", param_hint="--sampler")
        if range_ is None and hasattr(resolve_planner(planner), "setRange"):
            range_ = RECOMMENDED_RANGE
        seed = seed or None  # OMPL's generator cannot be seeded with 0: left unseeded
    for path, what in ((db, "--db"), (model, "--model")):
        if path is not None and not path.is_file():
            raise fail(f"{what} {path} does not exist")
    if sampler in ("fire", "flame", "static") and db is None:
        raise click.BadParameter(f"--sampler {sampler} needs --db", param_hint="--db")
    if sampler in ("fire", "mpnet") and model is None:
        raise click.BadParameter(f"--sampler {sampler} needs --model", param_hint="--model")
    if sampler == "mpnet" and db is not None:
        raise click.BadParameter("--sampler mpnet reads no database (MPNet predicts its samples from --model); "
                                 "drop --db", param_hint="--db")
    if sampler == "uniform" and (mix is not None or sigma2 is not None or wide is not None or concurrent_retrieval
                                 or experience != "gmm" or retrieve_after):
        raise click.BadParameter("--mix, --sigma2, --wide, --experience, --concurrent-retrieval and --retrieve-after "
                                 "are for fire, flame or static (and mpnet)", param_hint="--sampler")
    for value, option in ((query_targets, "--query-targets"), (query_near, "--query-near")):
        if value is not None and sampler != "fire":
            raise click.BadParameter(f"{option} is for --sampler fire", param_hint=option)
    if concurrent_retrieval and retrieve_after:
        raise click.BadParameter("--retrieve-after defers a retrieval on the planner's thread; "
                                 "--concurrent-retrieval runs it on another: choose one", param_hint="--retrieve-after")
    if interim_sampler != "uniform" and not (retrieve_after and db is not None):
        raise click.BadParameter("--interim-sampler static needs --retrieve-after N and --db",
                                 param_hint="--interim-sampler")
    if enclosed is not None and not retrieve_after:
        raise click.BadParameter("--retrieve-at-once-enclosed needs --retrieve-after N (it decides when not to defer)",
                                 param_hint="--retrieve-at-once-enclosed")
    experience = Experience(experience)
    if connect_components is not None and experience is not Experience.CONNECT:
        raise click.BadParameter("--connect-components is for --experience connect", param_hint="--connect-components")
    if experience is Experience.CONNECT and planner != "rrtc":
        raise click.BadParameter(f"--experience connect is rrtc's, not {planner}'s", param_hint="--experience")
    if planner == "prrtc" and wide:
        raise click.BadParameter("prrtc's GMM has one spread: no --wide", param_hint="--planner")
    if planner == "prrtc" and (concurrent_retrieval or retrieve_after):
        raise click.BadParameter("prrtc takes its sampler before it starts: no --concurrent-retrieval or "
                                 "--retrieve-after", param_hint="--planner")
    spec = SamplerSpec(sampler, None if db is None else str(db), None if model is None else str(model), mix, sigma2,
                       concurrent_retrieval, retrieve_after, query_targets, query_near, connect_components,
                       interim_sampler, enclosed, wide)
    if sampler != "uniform":  # a damaged database or model stops here, before any problem is planned
        try:
            spec.preload(experience)
        except (OSError, ValueError) as exc:
            raise fail(f"cannot load the experience for --sampler {sampler}: {exc}") from None
    selected = select_problems_or_fail(problems_dir, ids)
    if out.exists() and out.is_dir():
        raise fail(f"--out {out} is a directory")
    hold_exclusive(out)  # from reading it to the summary: a second plan given this --out is refused
    from ..jsonl import NotJsonLinesError

    try:
        records, good_bytes, notes = ([], 0, []) if overwrite else read_results(out)
    except (OSError, NotJsonLinesError) as exc:
        raise fail(f"cannot use --out {out}: {exc}" + ("" if isinstance(exc, OSError) else
                                                          "; not appending to it (--overwrite replaces it)")) from None
    for note in notes:
        click.echo(f"warning: {note}", err=True)
    done = {k: r for k, r in latest_by_problem(records).items() if r["status"] != "crash"}
    label = planner_label(planner, sampler_label(sampler, experience), dynamic_domain)
    other = sorted({r.get("planner") for r in done.values()} - {label}, key=str)
    if other:
        click.echo(f"warning: {out} already holds results of {', '.join(map(describe_label, other))}; "
                   f"those problems are skipped, not re-planned with {describe_label(label)}", err=True)
    todo = [f for f in selected if f.id not in done]
    skipped = len(selected) - len(todo)

    robot = fetch_robot()
    problems = [load_problem_or_fail(f, robot, sensed) for f in todo]  # all inputs are read before any planning starts
    click.echo(f"planning {len(todo)} problem(s) from {problems_dir} with {planner}"
               + (f" ({skipped} already in {out})" if skipped else ""), err=True)

    try:  # with --overwrite the old file is emptied only now, once every input has been read
        writer = JsonlAppender(out, 0 if overwrite else good_bytes)  # (drops an unfinished last line)
    except OSError as exc:
        raise fail(f"cannot write {out}: {exc}") from None
    # What is loaded so far (the experience, torch, Warp's modules, the problems) lives through the
    # planning: the collector's full passes skip it meanwhile (one over it took ~0.2 s, inside a 5 ms query).
    gc.freeze()
    with writer:
        bar = tqdm(total=len(problems), desc="plan", unit="problem", file=sys.stderr,
                   disable=(not sys.stderr.isatty()) if progress is None else not progress)
        n_solved = 0
        try:
            for problem in problems:
                result = _plan_one(robot, problem, planner, time_limit, range_, seed, backend, device,
                                   simplify, edge_step, spec, dynamic_domain, experience)
                writer.append(result)
                n_solved += result["status"] == "exact_solution"
                bar.set_postfix(solved=n_solved, refresh=False)
                bar.update(1)
        finally:
            bar.close()
            gc.unfreeze()  # (collectable again: OMPL's bindings report objects left in cycles at exit)

    records, _, _ = read_results(out)
    wanted = {f.id for f in selected}
    final = [r for k, r in latest_by_problem(records).items() if k in wanted]
    click.echo("\n".join(summary_lines(final, len(selected))))


def _plan_one(robot, problem, planner: str, time_limit: float, range_, seed, backend, device, simplify,
              edge_step, sampler, dynamic_domain, experience) -> dict[str, Any]:
    from ..query import plan_query
    from ..planning.status import PlanResult, PlanStatus

    try:
        checker = make_checker(robot, problem.scene, backend, device)
        result = plan_query(planner, robot, checker, problem, time_limit, range_=range_, seed=seed,
                            simplify=simplify, dynamic_domain=dynamic_domain, sampler=sampler,
                            edge_step=edge_step, experience=experience)
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # recorded (and retried on resume), never a traceback mid-run
        result = PlanResult(problem=problem.id, status=PlanStatus.CRASH, time_s=0.0,
                            joint_names=robot.joint_names, path=[], planner=planner, seed=seed,
                            reason=[f"{type(exc).__name__}: {exc}"])
    result.stats.backend = backend
    record = result.to_json_dict()
    return record


@click.command()
@click.option("--problems", "problems_dir", required=True, type=click.Path(path_type=Path),
              help="Directory of the MBM problems the results were planned on.")
@click.option("--results", "results", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Results file written by 'firewarp plan'.")
@click.option("--ids", callback=ids_callback, default=None, metavar="SPEC",
              help="Only validate these problem ids (default: every result).")
@click.option("--backend", type=click.Choice(BACKENDS), default="primitives", show_default=True,
              help="Collision backend for the re-check.")
@click.option("--sensed", is_flag=True, help="Re-check against the sensed clouds (as 'plan --sensed').")
@click.option("--device", default=None, callback=device_callback, help="Warp device; default: CUDA if present.")
@click.option("--max-step", type=FiniteFloatRange(min=0, min_open=True), default=0.01, show_default=True,
              help="Largest sphere motion (m) between re-checked configurations.")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: when on a terminal).")
def validate(problems_dir: Path, results: Path, ids, backend: str, sensed: bool, device, max_step: float,
             progress) -> None:
    """Densely re-check every solved path in --results; exit code 1 if any is invalid."""
    import numpy as np
    from tqdm import tqdm

    from ..datasets.mbm import list_problems
    from ..planning.validate import validate_path

    backend = sensed_backend(sensed, backend)
    if not results.exists():
        raise fail(f"results file {results} does not exist")
    from ..jsonl import NotJsonLinesError

    try:
        records, _, notes = read_results(results)
    except (OSError, NotJsonLinesError) as exc:
        raise fail(f"cannot read --results {results}: {exc}") from None
    for note in notes:
        click.echo(f"warning: {note}", err=True)
    latest = latest_by_problem(records)
    if ids is not None:
        latest = {k: r for k, r in latest.items() if k in ids}
    if not latest:
        raise fail(f"no results to validate in {results}" + (" for the given --ids" if ids else ""))
    select_problems_or_fail(problems_dir, None)  # clear errors for a missing/empty directory
    files = {f.id: f for f in list_problems(problems_dir)}
    robot = fetch_robot()

    n_valid, n_unsolved, n_bad_input, failures = 0, 0, 0, []
    bar = tqdm(total=len(latest), desc="validate", unit="path", file=sys.stderr,
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    try:
        for key in sorted(latest, key=lambda k: (0, k, "") if isinstance(k, int) else (1, 0, str(k))):
            rec = latest[key]
            bar.update(1)
            if rec["status"] in ("invalid_start", "invalid_goal"):  # not attempted (as plan's summary)
                n_bad_input += 1
                continue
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
            problem = load_problem_or_fail(files[key], robot, sensed)
            checker = make_checker(robot, problem.scene, backend, device)
            check = validate_path(path, problem.start, problem.goal, checker, robot, max_step=max_step)
            if check.valid:
                n_valid += 1
            else:
                failures.append((key, check.describe()))
    finally:
        bar.close()

    for key, why in failures:
        click.echo(f"problem {key}: INVALID {why}")
    click.echo(f"{n_valid} valid, {len(failures)} invalid, {n_unsolved} unsolved, {n_bad_input} invalid start/goal")
    if failures:
        click.get_current_context().exit(1)


