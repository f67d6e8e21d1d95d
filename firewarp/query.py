"""One planning query end to end: which sampler (`SamplerSpec`), its retrieval, and the planner.

Shared by the command line and the benchmarks; above `planning` and `fire`, which it composes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .fire.retrieval import ConcurrentRetrieval, DeferredRetrieval, RetrievalConfig, check_near, make_sampler, preload
from .planning.factory import KERNEL_PLANNERS, PARALLEL_PLANNER, is_kernel_planner, resolve_range
from .planning.kernel_planner import KernelPlanner, KernelPlannerConfig
from .planning.samplers import (CONNECT_COMPONENTS, CONNECT_MIX, CONNECT_NEAR, CONNECT_SIGMA2, CONNECT_WIDE,
                                ENCLOSURE_REACH, SAMPLER_KINDS, Experience, Sampler)
from .planning.status import PlanResult

__all__ = ["SAMPLER_KINDS", "Experience", "SamplerSpec", "plan_query", "sampler_label"]


@dataclass(frozen=True)
class SamplerSpec:
    """Which sampler a kernel planner uses, the experience files it needs and the mixture made of
    them (`firewarp plan`'s options; experiment files add a name and plot labels)."""

    kind: str = "uniform"  # one of SAMPLER_KINDS
    db: str | None = None  # experience database ('firewarp mine')
    model: str | None = None  # encoder checkpoint ('firewarp train'), fire only
    mix: float | None = None  # lambda, the GMM's share of samples; None: the paper's 0.5 (Experience.CONNECT: 0.8)
    sigma2: float | None = None  # the GMM's variance; None: the paper's 0.2 (Experience.CONNECT: 0.4)
    concurrent: bool = False  # retrieve on a worker thread while planning starts uniformly (not the paper's)
    defer: int = 0  # retrieve only after this many uniform iterations (not the paper's protocol)
    # FIRE's query primitives: "both" (start and goal, the paper's), "goal", or None: the experience's
    # (goal for Experience.CONNECT, which uses samples near the goal alone; both for the paper's GMM)
    targets: str | None = None
    # FIRE's query primitives from the local grids within `near` m of a target's projection points; None: the
    # experience's (CONNECT_NEAR for Experience.CONNECT, every grid for the paper's GMM); inf: every grid
    near: float | None = None
    # Experience.CONNECT: the critical samples nearest the goal kept as the goal tree's components;
    # None: CONNECT_COMPONENTS
    components: int | None = None
    # with `defer`: the sampler until the retrieval is due: "uniform", or "static" (every critical sample of
    # `db`, STATIC's mixture; firewarp's: easy problems solved early then pay no retrieval)
    interim: str = "uniform"
    # with `defer`: retrieve at once instead where at least this many of the 26 lattice directions from the
    # goal's hand meet an obstacle within ENCLOSURE_REACH (`Checker.blocked_directions`: a goal in a shelf
    # bin, where experience pays at once; firewarp's); None: always defer
    enclosed: int | None = None
    wide: float | None = None  # the share of mixture samples at twice sigma; None: the paper's 0 (CONNECT: CONNECT_WIDE)

    def __post_init__(self):
        if self.targets not in (None, "both", "goal"):
            raise ValueError(f"query targets are 'both' or 'goal', not {self.targets!r}")
        check_near(self.near)
        if self.components is not None and not (int(self.components) == self.components and self.components >= 1):
            raise ValueError(f"CONNECT keeps a whole number >= 1 of components, not {self.components!r}")
        if self.wide is not None and not 0 <= self.wide <= 1:
            raise ValueError(f"the wide share is a probability in [0, 1], not {self.wide!r}")
        if self.interim not in ("uniform", "static"):
            raise ValueError(f"the interim sampler is 'uniform' or 'static', not {self.interim!r}")
        if self.interim == "static" and not (self.defer > 0 and self.db is not None):
            raise ValueError("an interim static sampler needs a deferred retrieval (defer > 0) and its database (db)")
        if self.enclosed is not None and not (int(self.enclosed) == self.enclosed and 1 <= self.enclosed <= 26
                                              and self.defer > 0):
            raise ValueError(f"an enclosed goal is 1-26 blocked directions, with a deferred retrieval (defer > 0); "
                             f"got {self.enclosed!r} with defer {self.defer}")

    def retrieval_config(self, experience: Experience = Experience.GMM) -> RetrievalConfig:
        """What is retrieved and the mixture made of it; lambda, sigma^2, the query targets and the grids they
        come from default to the experience's."""
        connect = experience is Experience.CONNECT
        mix = self.mix if self.mix is not None or not connect else CONNECT_MIX
        sigma2 = self.sigma2 if self.sigma2 is not None or not connect else CONNECT_SIGMA2
        targets = self.targets or ("goal" if connect else "both")
        near = self.near if self.near is not None or not connect else CONNECT_NEAR
        wide = self.wide if self.wide is not None else CONNECT_WIDE if connect else 0.0
        return RetrievalConfig.with_mixture(mix, sigma2, goal_only=targets == "goal", near=near, wide=wide)

    def preload(self, experience: Experience = Experience.GMM) -> float:
        """Load what this sampler (and its interim sampler) reads, once per process -> seconds; a damaged
        database or encoder raises here (OSError, ValueError), before any query."""
        if self.kind == "uniform":
            return 0.0
        config = self.retrieval_config(experience)
        seconds = preload(self.kind, self.db, self.model, config)
        return seconds + (preload("static", self.db, None, config) if self.interim == "static" else 0.0)


def sampler_label(kind: str, experience: Experience = Experience.GMM) -> str:
    """The sampler part of a kernel planner's recorded label: the kind, "-connect" added for
    Experience.CONNECT (e.g. rrtc:fire-connect:dd)."""
    return kind if experience is Experience.GMM or kind == "uniform" else f"{kind}-{experience.value}"


def plan_query(name: str, robot, checker, problem, time_limit: float, *, range_=None, seed: int | None = None,
               simplify: bool = True, dynamic_domain: bool = False, sampler: SamplerSpec = SamplerSpec(),
               edge_step: float | None = None, experience: Experience = Experience.GMM) -> PlanResult:
    """Plan one `firewarp.datasets.mbm.Problem`; retrieval time counts as planning time.

    `experience`: how rrtc uses the retrieved samples (`planning.samplers.Experience`; the paper's GMM
    or firewarp's CONNECT).

    Retrieval time is the retrieval proper (decomposition, projections, embedding, queries, GMM), as
    in the paper; loading and embedding the database (once per process, `setup_s`) is reported apart.
    Building the problem's occupancy grid when the query had to (`occupancy_s`) is reported and counted.
    With `sampler.concurrent` the retrieval overlaps the search and the query's wall time is its
    time; a retrieval that fails after the search succeeded leaves the path and says why in
    `stats.retrieval_error`. With `sampler.defer` > 0 the query runs that many iterations uniformly
    (`sampler.interim` "static": with every critical sample of the database, its cost counted) first and
    then retrieves (workspace included) within its time; solved before, it retrieves nothing. With
    `sampler.enclosed` as well, a goal whose hand is enclosed (`SamplerSpec.enclosed`) retrieves at once instead.
    """
    range_ = resolve_range(range_, name)
    if name == PARALLEL_PLANNER:
        return _plan_parallel(robot, checker, problem, time_limit, range_, seed, simplify, dynamic_domain, sampler,
                              experience)
    if is_kernel_planner(name):
        info, retrieval_s, pending = {}, 0.0, None  # info: PlanStats fields of the retrieval
        experience = experience if sampler.kind != "uniform" else Experience.GMM  # nothing retrieved to use
        # Where an enclosed goal retrieves at once, the planner's reset counts the blocked directions (exact rays,
        # primitives backend) and the deferred retrieval's first poll decides: no launch and Python of their own.
        enclosure = sampler.kind != "uniform" and sampler.enclosed is not None
        probe = enclosure and not sampler.concurrent and checker.backend == "primitives"
        config = KernelPlannerConfig(algorithm=KERNEL_PLANNERS[name], range=range_, seed=seed or 0,
                                     simplify=simplify, dynamic_domain=dynamic_domain, balance=dynamic_domain,
                                     experience=experience,
                                     experience_components=int(sampler.components or CONNECT_COMPONENTS),
                                     goal_probe_link=robot.hand_link if probe else None,
                                     goal_probe_reach=ENCLOSURE_REACH)
        # Uniform (or a deferred retrieval's STATIC interim) until told otherwise (a concurrent retrieval: until it
        # is ready); allocation untimed. The start sampler carries the mixture's sigma^2 and lambda, so the
        # retrieved GMM is written in place.
        retrieval = sampler.retrieval_config(experience)
        start = Sampler(np.zeros((0, robot.dof)), retrieval.sigma2, retrieval.mix, "uniform", retrieval.wide)
        args = (sampler.kind, problem.scene, problem.start, problem.goal, checker, sampler.db, sampler.model, retrieval)
        enclosed = False
        if enclosure and not probe:  # (the voxel backend: the checker counts the directions before the solve)
            checker.prepare_blocked_directions()  # (set-up, untimed, as the planner's recorded launches)
            t_enc = time.perf_counter()  # (counted in the query's time, as what it decides)
            blocked = checker.blocked_directions(problem.goal, robot.hand_link, ENCLOSURE_REACH)
            enclosed = blocked >= sampler.enclosed
            info.update(goal_blocked_directions=blocked, enclosure_s=time.perf_counter() - t_enc)
        deferred = sampler.kind != "uniform" and not sampler.concurrent and sampler.defer > 0 and not enclosed
        if deferred and sampler.interim == "static":  # every stored critical sample until the retrieval is due
            interim = make_sampler("static", problem.scene, problem.start, problem.goal, checker, sampler.db, None,
                                   retrieval)
            info.update(interim_sampler="static", interim_s=interim.time_s)
            start = interim.sampler  # uploaded by the planner's set-up: the same samples for every query
        planner = KernelPlanner(checker, start, config).setup()
        if sampler.kind != "uniform":
            if sampler.concurrent:
                pending = ConcurrentRetrieval(*args)  # started after the set-up: the query's time counts from here
            elif deferred:
                at_once = (lambda: planner.goal_blocked_directions() >= sampler.enclosed) if probe else None
                pending = DeferredRetrieval(*args, after=sampler.defer, at_once=at_once)
            else:
                retrieved = make_sampler(*args)
                t_set = time.perf_counter()
                planner.set_sampler(retrieved.sampler)
                retrieval_s = retrieved.time_s + time.perf_counter() - t_set
                info.update(retrieved.plan_stats())
            info.update(gmm_lambda=retrieval.mix, gmm_sigma2=retrieval.sigma2, gmm_wide=retrieval.wide)
        if pending is None:
            before = retrieval_s + info.get("enclosure_s", 0.0)
            result = planner.solve(problem.start, problem.goal, time_limit=max(time_limit - before, 1e-3),
                                   problem=problem.id)
            result.time_s += before + info.get("occupancy_s", 0.0)  # the workspace built for it counts too
        else:
            try:
                result = planner.solve(problem.start, problem.goal, time_limit=time_limit, problem=problem.id,
                                       pending_sampler=pending.poll,
                                       pending_due=getattr(pending, "due_in", None))
                # A concurrent retrieval's worker started before the solve: the query's time is the wall time
                # since then. A deferred one retrieves between the solve's chunks: inside the solve's own
                # clock, the one a uniform query reports.
                since = time.perf_counter() - pending.started if sampler.concurrent else result.time_s
                result.time_s = (since + pending.occupancy_s + info.get("interim_s", 0.0)
                                 + info.get("enclosure_s", 0.0))  # (made before the solve started)
            finally:  # never leave the worker busy into the next query's timing
                try:
                    retrieved = pending.wait()
                    if retrieved is not None:  # (a deferred retrieval that was not yet due: None)
                        retrieval_s = retrieved.time_s
                        info.update(retrieved.plan_stats())
                except Exception as exc:
                    info["retrieval_error"] = f"{type(exc).__name__}: {exc}"
            if sampler.concurrent:
                info["concurrent"] = 1
            else:
                info["deferred_iterations"] = sampler.defer
            if probe:
                info["goal_blocked_directions"] = planner.goal_blocked_directions()
        result.planner = f"{name}:{sampler_label(sampler.kind, experience)}" + (":dd" if dynamic_domain else "")
        if sampler.kind != "uniform":
            info["experience"] = experience.value
        result.stats.add(**{**info, "retrieval_s": retrieval_s, "sampler": sampler.kind})
        return result
    if sampler.kind != "uniform":
        raise ValueError(f"--sampler {sampler.kind} needs a kernel planner (rrtc or biest), not {name}")
    from .planning.ompl_planners import OMPLPlanner

    kwargs = {} if edge_step is None else {"edge_step": edge_step}
    planner = OMPLPlanner(robot, checker, name, range=range_, simplify=simplify, seed=seed, **kwargs)
    try:
        return planner.solve(problem.start, problem.goal, time_limit=time_limit, problem=problem.id)
    finally:
        planner.close()


def _plan_parallel(robot, checker, problem, time_limit: float, range_, seed, simplify: bool, dynamic_domain: bool,
                   sampler: SamplerSpec, experience: Experience) -> PlanResult:
    """`plan_query` for prrtc: the retrieval (if any) first, then the planner built for its sampler
    (set-up untimed: kernel loading and, on CUDA, graph recording)."""
    from .planning.parallel_planner import ParallelPlanner, ParallelPlannerConfig

    if experience is not Experience.GMM:
        raise ValueError(f"--experience {experience.value} is rrtc's, not prrtc's")
    if sampler.concurrent or sampler.defer:
        raise ValueError("prrtc takes its sampler before it starts: no concurrent or deferred retrieval")
    kwargs = {} if range_ is None else {"range": range_}  # None: pRRTC's 0.5
    config = ParallelPlannerConfig(seed=seed or 0, simplify=simplify, dynamic_domain=dynamic_domain, **kwargs)
    retrieval_s, info, planned_with = 0.0, {}, None
    if sampler.kind != "uniform":
        retrieval = sampler.retrieval_config(experience)
        if retrieval.wide:
            raise ValueError("prrtc's GMM has one spread: no wide share")
        retrieved = make_sampler(sampler.kind, problem.scene, problem.start, problem.goal, checker, sampler.db,
                                 sampler.model, retrieval)
        retrieval_s, info, planned_with = retrieved.time_s, retrieved.plan_stats(), retrieved.sampler
        info.update(gmm_lambda=retrieval.mix, gmm_sigma2=retrieval.sigma2)
    planner = ParallelPlanner(checker, planned_with, config).setup()
    result = planner.solve(problem.start, problem.goal, time_limit=max(time_limit - retrieval_s, 1e-3),
                           problem=problem.id)
    result.time_s += retrieval_s + info.get("occupancy_s", 0.0)
    result.planner = f"{PARALLEL_PLANNER}:{sampler.kind}" + (":dd" if dynamic_domain else "")
    result.stats.add(**{**info, "retrieval_s": retrieval_s, "sampler": sampler.kind})
    return result
