"""Planner names and ranges: the kernel planners (`rrtc`, `biest`, with any sampler) and OMPL's.

Names: `rrtc`, `biest`, `prrtc` (the parallel-expansion RRT-Connect, `planning.parallel_planner`:
many samples per iteration, for a GPU), `ompl:<Planner>`. Ranges: a number, `None` (OMPL's SelfConfig default,
0.2 x the joint box diagonal), or `"tuned"` (what scripts/tune_range.py found, stored in
assets/planners/tuned_ranges.yaml).
"""

from __future__ import annotations

import functools
from importlib import resources

from .. import yamlio
from .kernel_planner import Algorithm

KERNEL_PLANNERS = {"rrtc": Algorithm.RRT_CONNECT, "biest": Algorithm.BIEST}
PARALLEL_PLANNER = "prrtc"


@functools.lru_cache(maxsize=1)
def _tuned_table() -> dict:
    """assets/planners/tuned_ranges.yaml, read once (a query's set-up parsed it every time: ~5 ms)."""
    return yamlio.safe_load((resources.files("firewarp.assets") / "planners" / "tuned_ranges.yaml").read_text())


def tuned_range(planner: str) -> float:
    """The tuned range of a kernel planner (ompl:RRTConnect shares rrtc's)."""
    key = "rrtc" if planner in ("rrtc", "ompl:RRTConnect") else planner
    table = _tuned_table()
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
    """firewarp's own planners (any sampler): rrtc, biest, prrtc."""
    return name in KERNEL_PLANNERS or name == PARALLEL_PLANNER
