"""Running an experiment: its missing runs, problem by problem (`ompl_run`), in this process, a pool
of processes or on a Ray cluster (`parallel`).

The experience databases and encoders are loaded once per process before any run (not timed, the
paper's offline set-up). Outputs under OUT: `logs/<set>/<id>.log` (OMPL benchmark logs, with
firewarp's per-run properties added in OMPL's log format: retrieval time, iterations, collision
checks, GMM components, seeds), `runs.csv` (one row per run, appended only after the problem's
log is saved, so the two agree), `problems.csv` (which problems have a valid start and goal),
`experiment.json` (the resolved settings). A rerun skips the (set, problem, planner, sampler,
seed) rows already in runs.csv.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Callable

from ..parallel import Executor, Processes, RayCluster, Throughput, WorkerError, local_executor, map_tasks
from .experiment import BenchError, Experiment, ExperimentError, ProblemSet, SamplerSpec
from .inputs import check_inputs, select_problems
from .logs import append_csv, read_csv, run_key
from .ompl_run import PairSeeds, ProblemResult, ProblemTask, paths_path, run_problem
from .quick import prepare_quick

__all__ = ["BenchError", "check_settings", "experiment_from_manifest", "run_experiment"]

# Settings that must not change between a run and its resumption (the times would not compare).
PINNED_SETTINGS = ("time_limit", "memory_limit", "seed", "backend")
SAMPLER_PINNED = ("kind", "mix", "sigma2", "concurrent", "experience")  # per sampler name
# What --overwrite removes: the files and folders a run and its report write.
OUTPUT_FILES = ("runs.csv", "problems.csv", "experiment.json", "benchmark.db", "summary.md")
OUTPUT_DIRS = ("logs", "plots", "sensed")
SET_PINNED = ("sensed", "dataset")  # per set name: what a set's runs plan against


def check_settings(exp: Experiment, out: Path) -> None:
    """Refuse to resume `out` with settings that change what its recorded times mean."""
    manifest = out / "experiment.json"
    if not manifest.exists():
        return
    old = json.loads(manifest.read_text())
    changed = [k for k in PINNED_SETTINGS if old.get(k) != getattr(exp, k)]
    if changed or old.get("is_quick") != exp.is_quick:
        what = ", ".join(f"{k} {old.get(k)} -> {getattr(exp, k)}" for k in changed) or "--quick differs"
        raise BenchError(f"{out} holds runs made with other settings ({what}); use another --out or --overwrite")
    _check_pinned(out, "set", old.get("sets", []), exp.sets, SET_PINNED, ProblemSet)
    _check_pinned(out, "sampler", old.get("samplers", []), exp.samplers, SAMPLER_PINNED, SamplerSpec)


def _check_pinned(out: Path, what: str, recorded: list, items, pinned: tuple, cls) -> None:
    """Refuse items (sets or samplers) whose `pinned` fields differ from the manifest's entry of the same
    name; a field the manifest lacks (added since) takes its default; enums compare by value."""
    def plain(v):
        return v.value if isinstance(v, enum.Enum) else v

    before = {r.get("name"): r for r in recorded}
    defaults = {f.name: plain(f.default) for f in dataclasses.fields(cls)}
    for item in items:
        was = before.get(item.name)
        if was is None:
            continue
        diff = [(k, was.get(k, defaults[k]), plain(getattr(item, k))) for k in pinned]
        diff = [(k, a, b) for k, a, b in diff if a != b]
        if diff:
            change = ", ".join(f"{k} {a} -> {b}" for k, a, b in diff)
            raise BenchError(f"{out} holds runs of {what} {item.name!r} with other settings ({change}); "
                             f"rename the {what}, use another --out or --overwrite")


def clear_outputs(out: Path) -> None:
    """--overwrite: remove what an earlier run and its report wrote under `out`."""
    for name in OUTPUT_FILES:
        (out / name).unlink(missing_ok=True)
    for name in OUTPUT_DIRS:
        shutil.rmtree(out / name, ignore_errors=True)


def remove_unrecorded_logs(out: Path, previous: list[dict], log: Callable[[str], None]) -> None:
    """Delete the logs no runs.csv row points to (and their solved paths).

    Rows are appended only after their log is saved: such a log is from an interrupted problem,
    whose runs are redone (the log would duplicate them in the database).
    """
    referenced = {r["log"] for r in previous}
    for path in sorted((out / "logs").rglob("*.log")) if (out / "logs").is_dir() else []:
        if str(path.relative_to(out)) not in referenced:
            log(f"note: {path} has no rows in runs.csv (interrupted); removed, its runs are redone")
            path.unlink()
            paths_path(path).unlink(missing_ok=True)


def missing_runs(exp: Experiment, chosen: dict[str, list], done: set[tuple], out: Path,
                 device: str) -> list[ProblemTask]:
    """One task per problem with runs not in `done` (run keys)."""
    tasks = []
    for set_name, files in chosen.items():
        for f in files:
            todo = []
            for pspec, sspec in exp.combos():
                seeds = tuple(k for k in range(1, exp.seeds + 1)
                              if (set_name, f.id, pspec.name, sspec.name, k) not in done)
                if seeds:
                    todo.append(PairSeeds(pspec, sspec, seeds))
            if todo:
                tasks.append(ProblemTask(exp, set_name, f, todo, str(out), device))
    return tasks


class ResultSink:
    """Appends each finished problem's rows to runs.csv and notes its error, as results arrive."""

    def __init__(self, runs_csv: Path, log: Callable[[str], None], bar):
        self.runs_csv, self.log, self.bar = runs_csv, log, bar
        self.errors: list[str] = []

    def record(self, task: ProblemTask, result: ProblemResult) -> None:
        if result.error:
            self.errors.append(f"{task.set_name}/{task.files.id}: {result.error}")
            self.log(f"error: {self.errors[-1]}")
        append_csv(self.runs_csv, result.rows)
        self.bar.update(1)


def run_tasks(tasks: list[ProblemTask], executor: Executor, sink: ResultSink) -> Throughput:
    """Every task on `executor` (`parallel`), each problem's rows appended as it finishes."""
    throughput = Throughput()
    try:
        for finished in map_tasks(_work, tasks, executor):
            sink.record(finished.task, finished.result)
            throughput.add(finished)
    except WorkerError as exc:
        hint = (" (a script calling run_experiment with workers > 1 needs an `if __name__ == '__main__':` guard)"
                if isinstance(executor, Processes) else "")
        raise BenchError(f"{exc}{hint}") from None
    return throughput


def _work(task: ProblemTask) -> ProblemResult:
    try:
        return run_problem(task)
    except Exception as exc:  # one broken problem must not stop the experiment
        return ProblemResult([], [], 0.0, error=f"{type(exc).__name__}: {exc}")


@dataclasses.dataclass
class ExperimentRun:
    """What `run_experiment` did."""

    runs: int  # runs the experiment has in all
    ran: int  # runs made now (the rest were recorded already)
    problems: int
    errors: list[str]  # problems that failed; retried on the next run
    notes: list[str]  # --quick's notes on the experience it built
    experiment: Experiment  # as run (--quick: its quick variant)


def run_experiment(exp: Experiment, out: Path, device: str = "cpu", workers: int = 1, overwrite: bool = False,
                   log: Callable[[str], None] = print, progress: bool = False,
                   executor: Executor | None = None) -> ExperimentRun:
    """Run every missing (set, problem, planner, sampler, seed) of `exp`, on `executor` (default:
    this process for one worker, else `workers` spawned processes)."""
    from tqdm import tqdm

    out = Path(out)
    if not overwrite:
        check_settings(exp, out)
    if not exp.is_quick:  # what can be checked is, before --overwrite removes anything
        check_inputs(exp)
    if overwrite and out.exists():
        clear_outputs(out)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    if exp.is_quick:
        exp, notes = prepare_quick(exp, out, device, log)
        check_inputs(exp)
    manifest = {**exp.to_dict(), "device": device, "notes": notes}
    (out / "experiment.json").write_text(json.dumps(manifest, indent=1, default=str))
    chosen = select_problems(exp, out, device, log)
    previous = read_csv(out / "runs.csv")
    remove_unrecorded_logs(out, previous, log)
    tasks = missing_runs(exp, chosen, {run_key(r) for r in previous}, out, device)
    n_problems = sum(len(f) for f in chosen.values())
    total = n_problems * len(exp.combos()) * exp.seeds
    n_todo = sum(len(pair.seeds) for t in tasks for pair in t.todo)
    log(f"{exp.name}: {total} runs over {n_problems} problems, "
        f"{len(exp.combos())} planner/sampler pairs, {exp.seeds} seed(s), {exp.time_limit:g} s limit; "
        f"{total - n_todo} already done, {n_todo} to run")
    executor = executor if executor is not None else local_executor(workers)
    concurrent = [s.name for s in exp.samplers if s.concurrent]
    if concurrent and executor.workers * 2 > (os.cpu_count() or 1) and not isinstance(executor, RayCluster):
        log(f"note: samplers {', '.join(concurrent)} retrieve on a second thread beside the planner; "
            f"{executor.workers} worker process(es) on {os.cpu_count()} cores leave them no free core, so their "
            "times include the competition (fewer --workers measure them as meant)")
    bar = tqdm(total=len(tasks), desc=exp.name, unit="problem", file=sys.stderr, disable=not progress)
    sink = ResultSink(out / "runs.csv", log, bar)
    try:
        throughput = run_tasks(tasks, executor, sink)
    finally:
        bar.close()
    for line in throughput.lines("problem") if tasks else []:
        log(line)
    return ExperimentRun(total, n_todo, n_problems, sink.errors, notes, exp)


def experiment_from_manifest(out: Path) -> dict:
    """The settings OUT's runs were made with (its experiment.json)."""
    path = Path(out) / "experiment.json"
    if not path.exists():
        raise ExperimentError(f"{out} holds no experiment.json (nothing was run there)")
    return json.loads(path.read_text())
