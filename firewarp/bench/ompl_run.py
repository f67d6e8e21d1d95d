"""One problem benchmarked: an `ompl.tools.Benchmark` over its (planner, sampler) pairs and missing seeds.

Per problem: a `Checker`, an OMPL SpaceInformation over it, one `KernelPlanner` per planner spec
(set up before timing starts) and one `BenchKernelPlanner` per (planner, sampler) sharing it. Each
run's `on_solve` hook (`RetrievalHook`) calls `make_sampler` for the query (FIRE/FLAME/STATIC
retrieval, or uniform) and installs the result with `kernel.set_sampler`, inside the timed solve,
so OMPL's `time` includes retrieval as in the paper (a `concurrent` sampler instead starts the
retrieval on a worker thread and plans uniformly until it is ready; the post-run event waits for
it, outside the timing, and notes a retrieval that failed after the search succeeded). The
problem's occupancy grid (the sensed workspace, an input) and the experience files are loaded
before the runs. In a `sensed` set the checker is the voxel backend's over the problem's sensed
cloud (`sensed`: read or rendered before any run, written to OUT/sensed/<set>/ as a record), so
retrieval, planning and the planner's dense re-validation all see the cloud. Runs of one problem
use seeds derived from (experiment seed, set, problem, seed index), the same for every planner and
sampler. The kernel planners' solved paths are saved beside the log (`<log>.paths.jsonl`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import sys
import time
import zlib
from pathlib import Path

from ompl import base as ob
from ompl import geometric as og
from ompl import tools as ot

from ..collision import Checker
from ..datasets.mbm import load_problem
from ..fire.results import Retrieval
from ..fire.retrieval import ConcurrentRetrieval, make_sampler
from ..planning.factory import KERNEL_PLANNERS, resolve_range
from ..planning.kernel_planner import KernelPlanner, KernelPlannerConfig
from ..planning.ompl_kernel import KernelOMPLPlanner, space_information
from ..planning.ompl_planners import resolve_planner
from ..planning.samplers import Experience, Sampler
from ..planning.status import PlanResult, PlanStats, PlanStatus
from ..robot import RobotModel
from .experiment import BenchError, Experiment, PlannerSpec, SamplerSpec
from .inputs import pin_retrievers
from .logs import RunRow, augment_log, safe_name
from .sensed import SensedWorkspace, cloud_file, sensed_workspace, write_cloud


def kernel_seed(exp: Experiment, set_name: str, problem: int, seed_index: int) -> int:
    """The kernel planners' seed of a run: the same for every planner and sampler of the problem."""
    return zlib.crc32(f"{exp.seed}:{set_name}:{problem}:{seed_index}".encode()) & 0x7FFFFFFF or 1


@dataclasses.dataclass(frozen=True)
class PairSeeds:
    """A (planner, sampler) pair and the seed indices of its runs still missing."""

    planner: PlannerSpec
    sampler: SamplerSpec
    seeds: tuple[int, ...]


@dataclasses.dataclass
class ProblemTask:
    """One problem's missing runs (what a worker process is sent)."""

    exp: Experiment
    set_name: str
    files: object  # datasets.mbm.ProblemFiles
    todo: list[PairSeeds]
    out: str  # the output directory
    device: str


@dataclasses.dataclass
class ProblemResult:
    """A problem's runs (each row's log saved already) and the logs written, relative to the output."""

    rows: list[RunRow]
    logs: list[str]
    seconds: float
    error: str = ""  # why the problem stopped (its rows so far are dropped: the runs are redone)


@dataclasses.dataclass
class RunInfo:
    """What a kernel run's retrieval cost (None: no retrieval ended), and why the run crashed."""

    retrieval_s: float | None = None
    setup_s: float | None = None
    gmm_components: int | None = None
    note: str = ""

    def record(self, retrieved: Retrieval) -> None:
        self.retrieval_s, self.setup_s = retrieved.time_s, retrieved.setup_s
        self.gmm_components = retrieved.stats.gmm_components


class BenchKernelPlanner(KernelOMPLPlanner):
    """A KernelOMPLPlanner that also stops at its own deadline (OMPL's Benchmark checks its
    termination condition only every ~0.1 s) and turns exceptions into CRASH runs."""

    def __init__(self, si, kernel: KernelPlanner, name: str, on_solve, time_limit: float):
        super().__init__(si, kernel, name, on_solve=on_solve)
        self.time_limit = float(time_limit)
        self.run_info = RunInfo()
        self.pending_retrieval: ConcurrentRetrieval | None = None  # started by the run, waited for after it

    def start_run(self, seed: int) -> None:
        """Before a run: its kernel seed, and a fresh record."""
        self.kernel.config = dataclasses.replace(self.kernel.config, seed=seed)
        self.run_info, self.pending_retrieval = RunInfo(), None

    def solve(self, ptc):
        deadline = time.perf_counter() + self.time_limit
        self.last_result = None
        try:
            return super().solve(lambda: bool(ptc()) or time.perf_counter() >= deadline)
        except Exception as exc:  # recorded as a crashed run, never a traceback mid-benchmark
            self.run_info.note = f"{type(exc).__name__}: {exc}"
            return ob.PlannerStatus(ob.PlannerStatus.CRASH)

    def finish_run(self) -> RunInfo:
        """After a run (outside its timing): wait for a concurrent retrieval; the run's record."""
        if self.pending_retrieval is not None:
            try:
                self.run_info.record(self.pending_retrieval.wait())
            except Exception as exc:  # noted already if the solve saw it; else noted here
                self.run_info.note = self.run_info.note or f"{type(exc).__name__}: {exc}"
            self.pending_retrieval = None
        return self.run_info


class RetrievalHook:
    """A kernel run's `on_solve`: the query's sampler retrieved and installed inside the timed solve
    (a concurrent one: started, the kernel sampling uniformly until its poll yields it)."""

    def __init__(self, sampler: SamplerSpec, exp: Experiment, scene, start, goal, checker: Checker):
        db = None if sampler.db is None else str(exp.resolve(sampler.db))
        model = None if sampler.model is None else str(exp.resolve(sampler.model))
        self.concurrent = sampler.concurrent and sampler.kind != "uniform"
        self.dof = checker.robot.dof
        self.args = (sampler.kind, scene, start, goal, checker, db, model, sampler.config())

    def __call__(self, planner: BenchKernelPlanner):
        if self.concurrent:
            planner.pending_retrieval = ConcurrentRetrieval(*self.args)
            planner.kernel.set_sampler(Sampler.uniform(self.dof))  # until the retrieval is ready
            return planner.pending_retrieval.poll
        retrieved = make_sampler(*self.args)
        planner.kernel.set_sampler(retrieved.sampler)
        planner.run_info.record(retrieved)
        return None


@dataclasses.dataclass
class Contender:
    """One planner of a Benchmark: the OMPL planner and the pair it runs."""

    planner: ob.Planner  # a BenchKernelPlanner, or one of OMPL's
    spec: PlannerSpec
    sampler: SamplerSpec


class RunRecorder:
    """A Benchmark's pre- and post-run events: each run seeded, then recorded as a RunRow."""

    def __init__(self, bench: "ProblemBench", seeds: tuple[int, ...], contenders: dict[str, Contender]):
        self.bench, self.seeds, self.contenders = bench, seeds, contenders
        self.counts: dict[str, int] = {}  # runs begun per planner name
        self.current: tuple[int, int | None] = (0, None)  # (seed index, kernel seed) of the run under way
        self.rows: list[RunRow] = []
        self.extras: dict[str, list[RunRow]] = {}  # by the planner's name in the log
        self.paths: list[dict] = []  # the kernel planners' solved paths (the log's .paths.jsonl)

    def pre_run(self, planner) -> None:
        name = planner.getName()
        k = self.counts.get(name, 0)
        self.counts[name] = k + 1
        contender = self.contenders[name]
        b = self.bench
        seed_index = self.seeds[k]
        kseed = kernel_seed(b.exp, b.task.set_name, b.problem.id, seed_index)
        if isinstance(contender.planner, BenchKernelPlanner):
            contender.planner.start_run(kseed)
            self.current = (seed_index, kseed)
        else:
            self.current = (seed_index, None)

    def post_run(self, planner, props) -> None:
        name = planner.getName()
        contender = self.contenders[name]
        row = self._row(contender, props.to_dict())
        self.rows.append(row)
        self.extras.setdefault(f"geometric_{name}", []).append(row)

    def _row(self, contender: Contender, values: dict[str, str]) -> RunRow:
        b, spec, sampler = self.bench, contender.spec, contender.sampler
        info, result = RunInfo(), None
        if isinstance(contender.planner, BenchKernelPlanner):
            info, result = contender.planner.finish_run(), contender.planner.last_result
        stats = result.stats if result is not None else PlanStats()
        status = _status_name(values.get("status ENUM", "0"))
        seed_index, kseed = self.current
        if result is not None and result.solved and status == PlanStatus.EXACT_SOLUTION.value:
            self.paths.append({"planner": spec.name, "sampler": sampler.name, "seed": seed_index,
                               "kernel_seed": kseed, "path": result.path.tolist()})
        note = info.note
        if stats.full_restarts:
            note = (f"trees full ({spec.max_nodes} nodes): restarted {stats.full_restarts} time(s)"
                    + (f"; {note}" if note else ""))
        return RunRow(experiment=b.exp.name, set=b.task.set_name, problem=b.problem.id, planner=spec.name,
                      sampler=sampler.name, method=sampler.label, group=sampler.group or "", seed=seed_index,
                      kernel_seed=kseed, status=status, solved=status == PlanStatus.EXACT_SOLUTION.value,
                      time_s=_float(values.get("time REAL")), retrieval_s=info.retrieval_s, setup_s=info.setup_s,
                      path_length=_path_length(result, status, values),
                      waypoints=len(result.path) if result is not None and result.solved else None,
                      iterations=stats.iterations, collision_checks=stats.checks,
                      gmm_components=info.gmm_components, time_limit=b.exp.time_limit, device=b.checker.device,
                      note=note)


class ProblemBench:
    """One problem's set-up, shared by its Benchmarks: checker, SpaceInformation with start and goal,
    and the kernel planners (allocated once, before any timing)."""

    def __init__(self, task: ProblemTask):
        self.task, self.exp = task, task.exp
        robot = RobotModel.fetch_shared()
        self.problem = load_problem(task.files, robot)
        self.pset = self.exp.problem_set(task.set_name)
        self.backend = self.exp.set_backend(self.pset)
        self.workspace: SensedWorkspace | None = None
        self.cloud_record: Path | None = None  # OUT/sensed/<set>/scene_sensedNNNN.npy
        self.scene = self.problem.scene  # what the runs plan against
        if self.pset.sensed:  # the sensor input: read or rendered before any timing
            self.workspace = sensed_workspace(task.files, self.problem, robot, self.exp.sensed_dataset(self.pset))
            self.cloud_record = Path(task.out) / "sensed" / safe_name(task.set_name) / cloud_file(task.files).name
            write_cloud(self.workspace, self.cloud_record)
            self.scene = self.workspace.scene
        self.checker = Checker(robot, self.scene, backend=self.backend, device=task.device)
        self.start, self.goal = robot.prepare_state(self.problem.start), robot.prepare_state(self.problem.goal)
        if any(pair.sampler.kind != "uniform" for pair in task.todo):
            self.checker.packed_occupancy  # the sensed workspace: an input of the query, built before timing
            pin_retrievers(self.exp)
        self.si = space_information(robot, self.checker)
        self.setup = og.SimpleSetup(self.si)
        s_state, g_state = self.si.allocState(), self.si.allocState()
        for i in range(robot.dof):
            s_state[i], g_state[i] = float(self.start[i]), float(self.goal[i])
        self.setup.setStartAndGoalStates(s_state, g_state)
        self.kernels: dict[tuple, KernelPlanner] = {}  # by planner spec name and experience
        self.log_dir = Path(task.out) / "logs" / safe_name(task.set_name)
        self.log_dir.mkdir(parents=True, exist_ok=True)

    def kernel(self, spec: PlannerSpec, experience: Experience = Experience.GMM) -> KernelPlanner:
        key = (spec.name, experience)
        if key not in self.kernels:
            config = KernelPlannerConfig(algorithm=KERNEL_PLANNERS[spec.planner],
                                         range=resolve_range(spec.range, spec.planner), simplify=spec.simplify,
                                         dynamic_domain=spec.dynamic_domain, balance=spec.dynamic_domain,
                                         max_nodes=spec.max_nodes, experience=experience)
            self.kernels[key] = KernelPlanner(self.checker, None, config).setup()  # allocation is not timed
        return self.kernels[key]

    def contender(self, spec: PlannerSpec, sampler: SamplerSpec) -> Contender:
        name = f"{spec.name}:{sampler.name}"
        if spec.is_kernel:
            hook = RetrievalHook(sampler, self.exp, self.scene, self.start, self.goal, self.checker)
            return Contender(BenchKernelPlanner(self.si, self.kernel(spec, sampler.experience), name, hook,
                                                self.exp.time_limit),
                             spec, sampler)
        planner = resolve_planner(spec.planner)(self.si)
        planner.setName(name)
        rng = resolve_range(spec.range, spec.planner)
        if rng is not None and hasattr(planner, "setRange"):
            planner.setRange(rng)
        return Contender(planner, spec, sampler)

    def benchmark(self, seeds: tuple[int, ...],
                  pairs: list[tuple[PlannerSpec, SamplerSpec]]) -> tuple[list[RunRow], str]:
        """One Benchmark of `pairs` over `seeds`: its rows, and its log (relative to the output)."""
        exp, task = self.exp, self.task
        bench = ot.Benchmark(self.setup, f"{exp.name}/{task.set_name}/{self.problem.id:04d}")
        params = [("problem_set", "VARCHAR(128)", task.set_name), ("problem_id", "INTEGER", self.problem.id),
                  ("scene_file", "VARCHAR(1024)", str(task.files.scene)),
                  ("warp_device", "VARCHAR(32)", self.checker.device),
                  ("collision_backend", "VARCHAR(32)", self.backend),
                  ("workspace", "VARCHAR(32)", "sensed" if self.workspace else "geometric")]
        if self.workspace is not None:
            params += [("sensed_cloud", "VARCHAR(1024)", self.workspace.description),
                       ("sensed_points", "INTEGER", len(self.workspace.cloud)),
                       ("sensed_cloud_file", "VARCHAR(1024)", str(self.cloud_record.relative_to(task.out)))]
        for key, kind, value in params:
            bench.addExperimentParameter(key, kind, str(value))
        contenders, settings = {}, {}
        for spec, sampler in pairs:
            contender = self.contender(spec, sampler)
            name = contender.planner.getName()
            contenders[name] = contender
            if spec.is_kernel:
                settings[f"geometric_{name}"] = kernel_settings(contender.planner.kernel, sampler, exp, self.backend,
                                                                sensed=self.workspace is not None)
            bench.addPlanner(contender.planner)
        recorder = RunRecorder(self, seeds, contenders)
        bench.setPreRunEvent(recorder.pre_run)
        bench.setPostRunEvent(recorder.post_run)
        request = ot.Request(float(exp.time_limit), float(exp.memory_limit), len(seeds), 0.5, False, False, False)
        with _quiet_stdout():
            bench.benchmark(request)
        log_path = self._next_log_path()
        tmp = log_path.with_suffix(".log.tmp")
        if not bench.saveResultsToFile(str(tmp)):
            raise BenchError(f"OMPL could not write {tmp}")
        tmp.write_text(augment_log(tmp.read_text(), recorder.extras, settings))
        paths_file, paths_tmp = paths_path(log_path), log_path.with_suffix(".paths.jsonl.tmp")
        paths_tmp.write_text("".join(json.dumps(r) + "\n" for r in recorder.paths))
        paths_tmp.replace(paths_file)  # (before the log: a saved log always has its paths)
        tmp.replace(log_path)
        bench.clearPlanners()
        rel = str(log_path.relative_to(task.out))
        for row in recorder.rows:
            row.log = rel
        return recorder.rows, rel

    def _next_log_path(self) -> Path:
        """logs/<set>/<id>.log, or <id>.<n>.log after the problem's earlier benchmarks."""
        part = 0
        while True:
            path = self.log_dir / (f"{self.problem.id:04d}.log" if part == 0 else f"{self.problem.id:04d}.{part}.log")
            if not path.exists():
                return path
            part += 1


def run_problem(task: ProblemTask) -> ProblemResult:
    """Benchmark one problem: one Benchmark per distinct list of missing seeds (normally one)."""
    t_start = time.perf_counter()
    bench = ProblemBench(task)
    groups: dict[tuple[int, ...], list[tuple[PlannerSpec, SamplerSpec]]] = {}
    for pair in task.todo:
        groups.setdefault(pair.seeds, []).append((pair.planner, pair.sampler))
    rows, logs = [], []
    for seeds, pairs in groups.items():
        group_rows, log = bench.benchmark(seeds, pairs)
        rows.extend(group_rows)
        logs.append(log)
    return ProblemResult(rows, logs, time.perf_counter() - t_start)


def paths_path(log_path: Path) -> Path:
    """The solved paths of a log's runs: <id>.paths.jsonl beside <id>.log (one JSON line per solved
    kernel run: planner, sampler, seed, kernel_seed, path)."""
    return log_path.with_suffix(".paths.jsonl")


def kernel_settings(kernel: KernelPlanner, sampler: SamplerSpec, exp: Experiment, backend: str | None = None,
                    sensed: bool = False) -> list[str]:
    """The kernel planner's and sampler's settings as "key = value" lines (sorted)."""
    c = kernel.config
    items = {"firewarp.algorithm": c.algorithm.value, "firewarp.range": f"{kernel.range:g}",
             "firewarp.resolution": f"{c.resolution:g}", "firewarp.max_nodes": c.max_nodes,
             "firewarp.dynamic_domain": int(c.dynamic_domain), "firewarp.balance": int(c.balance),
             "firewarp.simplify": int(c.simplify), "firewarp.sampler": sampler.kind,
             "firewarp.collision_backend": backend or exp.backend}
    if sensed:
        items["firewarp.workspace"] = "sensed"
    if sampler.kind != "uniform":
        r = sampler.config()
        items.update({"firewarp.gmm_sigma2": r.sigma2, "firewarp.gmm_lambda": r.mix,
                      "firewarp.experience": sampler.experience.value})
        if r.goal_only:
            items["firewarp.query_targets"] = "goal"
        if r.near is not None and sampler.kind == "fire":
            items["firewarp.query_near"] = f"{r.near:g}"
        if sampler.db:  # (mpnet reads a model alone)
            items["firewarp.db"] = Path(str(exp.resolve(sampler.db))).name
        if sampler.model:
            items["firewarp.model"] = Path(str(exp.resolve(sampler.model))).name
        if sampler.concurrent:
            items["firewarp.concurrent_retrieval"] = 1
    return [f"{k} = {v}" for k, v in sorted(items.items())]


def _status_name(enum_value: str) -> str:
    """OMPL's logged status (an index of PlannerStatus) as a PlanStatus value."""
    try:
        return list(PlanStatus)[int(enum_value)].value
    except (ValueError, IndexError):
        return PlanStatus.UNKNOWN.value


def _path_length(result: PlanResult | None, status: str, values: dict[str, str]) -> float | None:
    """The kernel planner's path length, else OMPL's for an exact solution, else None."""
    if result is not None and result.solved:
        return result.path_length
    if status == PlanStatus.EXACT_SOLUTION.value:
        return _float(values.get("solution length REAL"))
    return None


def _float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


@contextlib.contextmanager
def _quiet_stdout():
    """OMPL's Benchmark prints progress to stdout from C++; keep it out of the command's output."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, io.UnsupportedOperation):
        yield
        return
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
