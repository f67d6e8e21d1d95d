"""Planners by name for one query: the kernel planners (`rrtc`, `biest`, with any sampler) and OMPL's.

Names: `rrtc`, `biest`, `ompl:<Planner>`. Ranges: a number, `None` (OMPL's SelfConfig default,
0.2 x the joint box diagonal), or `"tuned"` (what scripts/tune_range.py found, stored in
assets/planners/tuned_ranges.yaml).
"""

from __future__ import annotations

import time
from importlib import resources

import yaml

from .kernel_planner import Algorithm, KernelPlanner, KernelPlannerConfig
from .samplers import SamplerSpec
from .status import PlanResult

KERNEL_PLANNERS = {"rrtc": Algorithm.RRT_CONNECT, "biest": Algorithm.BIEST}


def tuned_range(planner: str) -> float:
    """The tuned range of a kernel planner (ompl:RRTConnect shares rrtc's)."""
    key = "rrtc" if planner in ("rrtc", "ompl:RRTConnect") else planner
    text = (resources.files("firewarp.assets") / "planners" / "tuned_ranges.yaml").read_text()
    table = yaml.safe_load(text)
    if key not in table:
        raise ValueError(f"no tuned range for {planner!r}; tuned: {', '.join(k for k in table if k != 'source')}")
    return float(table[key]["range"])


def resolve_range(value, planner: str) -> float | None:
    """None (the planner's default rule), "tuned" or a positive number -> the range, or ValueError."""
    if value is None:
        return value
    if str(value).lower() == "tuned":
        return tuned_range(planner)
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f"range must be a positive number or 'tuned', got {value!r}") from None
    if not (number > 0 and number != float("inf")):
        raise ValueError(f"range must be positive and finite, got {number}")
    return number


def is_kernel_planner(name: str) -> bool:
    return name in KERNEL_PLANNERS


def plan_query(name: str, robot, checker, problem, time_limit: float, *, range_=None, seed: int | None = None,
               simplify: bool = True, dynamic_domain: bool = False, sampler: SamplerSpec = SamplerSpec(),
               edge_step: float | None = None) -> PlanResult:
    """Plan one `firewarp.datasets.mbm.Problem`; retrieval time counts as planning time.

    Retrieval time is the retrieval proper (decomposition, projections, embedding, queries, GMM), as
    in the paper; loading and embedding the database (once per process, `setup_s`) and building the
    problem's occupancy grid (the sensed workspace, an input; `occupancy_s`) are reported apart.
    With `sampler.concurrent` the retrieval overlaps the search and the query's wall time is its
    time; a retrieval that fails after the search succeeded leaves the path and says why in
    `stats["retrieval_error"]`.
    """
    range_ = resolve_range(range_, name)
    if is_kernel_planner(name):
        from .samplers import Sampler

        info, retrieval_s, pending = {}, 0.0, None
        config = KernelPlannerConfig(algorithm=KERNEL_PLANNERS[name], range=range_, seed=seed or 0,
                                     simplify=simplify, dynamic_domain=dynamic_domain, balance=dynamic_domain)
        # Uniform until told otherwise (a concurrent retrieval: until it is ready); allocation untimed.
        planner = KernelPlanner(checker, Sampler.uniform(robot.dof), config).setup()
        if sampler.kind != "uniform":
            from ..fire.retrieval import ConcurrentRetrieval, make_sampler

            retrieval = sampler.retrieval_config()
            args = (sampler.kind, problem.scene, problem.start, problem.goal, checker, sampler.db, sampler.model,
                    retrieval)
            if sampler.concurrent:
                pending = ConcurrentRetrieval(*args)  # started after the set-up: the query's time counts from here
            else:
                chosen, retrieval_s, info = make_sampler(*args)
                planner.set_sampler(chosen)
            info.update(gmm_lambda=retrieval.mix, gmm_sigma2=retrieval.sigma2)
        if pending is None:
            result = planner.solve(problem.start, problem.goal, time_limit=max(time_limit - retrieval_s, 1e-3),
                                   problem=problem.id)
            result.time_s += retrieval_s
        else:  # the solve's wall time already covers the retrieval it overlapped
            try:
                result = planner.solve(problem.start, problem.goal, time_limit=time_limit, problem=problem.id,
                                       pending_sampler=pending.poll)
                result.time_s = time.perf_counter() - pending.started
            finally:  # never leave the worker busy into the next query's timing
                try:
                    _, retrieval_s, retrieved = pending.wait()
                    info.update(retrieved)
                except Exception as exc:
                    info["retrieval_error"] = f"{type(exc).__name__}: {exc}"
            info["concurrent"] = 1
        result.planner = f"{name}:{sampler.kind}" + (":dd" if dynamic_domain else "")
        result.stats.update(retrieval_s=retrieval_s, sampler=sampler.kind,
                            **{k: v for k, v in info.items() if isinstance(v, (int, float, str))})
        return result
    if sampler.kind != "uniform":
        raise ValueError(f"--sampler {sampler.kind} needs a kernel planner (rrtc or biest), not {name}")
    from .ompl_planners import OMPLPlanner

    kwargs = {} if edge_step is None else {"edge_step": edge_step}
    planner = OMPLPlanner(robot, checker, name, range=range_, simplify=simplify, seed=seed, **kwargs)
    try:
        return planner.solve(problem.start, problem.goal, time_limit=time_limit, problem=problem.id)
    finally:
        planner.close()
