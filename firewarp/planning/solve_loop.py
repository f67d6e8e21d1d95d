"""The restart loop every kernel planner shares: reset the trees, search, finish each found path.

One loop serves one problem (`KernelPlanner.solve`, `ParallelPlanner.solve`) and P problems in one
launch (`plan_batch`, `plan_parallel_batch`). A problem whose trees fill up without meeting, or
whose found path fails the dense check, starts over with fresh trees and seeds within the time left.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, NamedTuple, Protocol, Sequence

import numpy as np

from .status import PlanStats


class AttemptCounters(NamedTuple):
    """One attempt's counters of one problem (`SearchEngine.problem_stats`)."""

    iterations: int
    mixture_samples: int
    uniform_samples: int
    checks: int
    tree_sizes: list[int]


class SearchEngine(Protocol):
    """The device side of one planner over P problems (`kernel_planner._Engine`, `parallel_planner._Engine`).

    Per-problem flags go in and out as sequences of bools (lists: the loop's bookkeeping runs on Python
    scalars, as numpy's calls on a few elements cost ~10 us each with the caches a search leaves)."""

    def start_attempt(self, starts: Sequence, goals: Sequence, seeds: Sequence[int],
                      active: Sequence[bool]) -> Sequence[bool]:
        """Fresh trees for the `active` problems; per problem, whether both ends are valid."""

    def search(self, stop: Callable[[], bool], active: Sequence[bool],
               between_chunks: Callable[[], int | None] | None) -> tuple[Sequence[bool], Sequence[float]]:
        """Chunks until every active problem is solved, none can grow, or stop(): per problem,
        solved, and the seconds into this call at which its solving chunk returned. `between_chunks()`
        runs before each chunk; an int it returns caps that chunk's iterations."""

    def raw_path(self, p: int) -> np.ndarray:
        """Problem p's tree path (start .. goal) after `search` solved it."""

    def problem_stats(self, p: int) -> AttemptCounters:
        """Problem p's counters of the last attempt."""


@dataclass
class LoopOutcome:
    paths: list[np.ndarray | None]  # per problem: the finished path, or None
    found_s: list[float]  # per problem: search seconds (all attempts) until its path was found; nan if none
    invalid: list[bool]  # per problem: the engine rejected an end (the caller says which, and why)
    stats: list[PlanStats]  # per problem, summed over its attempts
    attempts: int
    search_s: float  # resets and chunks
    finish_s: float  # shortcutting and dense re-validation


def _accumulate(total: PlanStats, new: AttemptCounters) -> None:
    total.iterations = (total.iterations or 0) + new.iterations
    total.mixture_samples = (total.mixture_samples or 0) + new.mixture_samples
    total.uniform_samples = (total.uniform_samples or 0) + new.uniform_samples
    total.checks = (total.checks or 0) + new.checks
    total.tree_sizes = new.tree_sizes


def solve_loop(engine: SearchEngine, starts: Sequence, goals: Sequence, active: Sequence[bool],
               stop: Callable[[], bool], seeds: Callable[[int], list[int]],
               finish: Callable[[int, np.ndarray, list[int]], tuple[np.ndarray | None, str | None]],
               stats: list[PlanStats] | None = None,
               between_chunks: Callable[[], int | None] | None = None) -> LoopOutcome:
    """Attempt the `active` problems until each has a finished path or stop() holds.

    `seeds(a)` gives attempt a's engine seeds; `finish(p, raw, seeds)` shortcuts and densely checks
    problem p's raw path, returning (path, None) or (None, why it failed). `stats` (one per problem,
    default fresh) receive each attempt's counters, restarts and dense failures.
    """
    P = len(starts)
    active = [bool(a) for a in active]
    stats = stats if stats is not None else [PlanStats(restarts=0) for _ in range(P)]
    paths: list[np.ndarray | None] = [None] * P
    found = [math.nan] * P
    invalid = [False] * P
    search_s = finish_s = 0.0
    attempt = 0
    while any(active) and not stop():
        attempt_seeds = seeds(attempt)
        attempt += 1
        searched_before, t_search = search_s, time.perf_counter()
        valid = engine.start_attempt(starts, goals, attempt_seeds, active)
        for p in range(P):
            if active[p] and not valid[p]:
                invalid[p], active[p] = True, False
        if not any(active):
            break
        t_run = time.perf_counter()
        solved, found_s = engine.search(stop, active, between_chunks)
        search_s += time.perf_counter() - t_search
        t_finish = time.perf_counter()
        for p in [p for p in range(P) if active[p]]:
            _accumulate(stats[p], engine.problem_stats(p))
            if not solved[p]:
                if not stop():  # every tree pair filled up without meeting: start over
                    stats[p].full_restarts = (stats[p].full_restarts or 0) + 1
                continue
            path, failure = finish(p, engine.raw_path(p), attempt_seeds)
            if path is None:  # a sub-resolution contact: search again with fresh trees
                stats[p].restarts = (stats[p].restarts or 0) + 1
                stats[p].dense_failures = [*(stats[p].dense_failures or []), failure]
                continue
            paths[p], active[p] = path, False
            found[p] = searched_before + (t_run - t_search) + float(found_s[p])
            stats[p].waypoints = len(path)
        finish_s += time.perf_counter() - t_finish
    return LoopOutcome(paths=paths, found_s=found, invalid=invalid, stats=stats, attempts=attempt,
                       search_s=search_s, finish_s=finish_s)
