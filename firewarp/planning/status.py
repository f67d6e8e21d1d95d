"""Planner outcomes: a status enum mirroring OMPL's ``PlannerStatus`` and a result record."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class PlanStatus(enum.Enum):
    """Outcome of one planning query; ``.value`` is the snake_case name used in JSON output.

    Mirrors ``ompl.base.PlannerStatus.StatusType`` member for member.
    """

    UNKNOWN = "unknown"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    UNRECOGNIZED_GOAL_TYPE = "unrecognized_goal_type"
    TIMEOUT = "timeout"
    APPROXIMATE_SOLUTION = "approximate_solution"
    EXACT_SOLUTION = "exact_solution"
    CRASH = "crash"
    ABORT = "abort"
    INFEASIBLE = "infeasible"

    def __str__(self) -> str:
        return self.value

    @property
    def solved(self) -> bool:
        """True only for an exact solution (an approximate one does not reach the goal)."""
        return self is PlanStatus.EXACT_SOLUTION

    @classmethod
    def parse(cls, value: "str | PlanStatus") -> "PlanStatus":
        """From a snake_case string (or a member name, any case)."""
        if isinstance(value, PlanStatus):
            return value
        text = str(value).strip()
        try:
            return cls(text.lower())
        except ValueError:
            try:
                return cls[text.upper()]
            except KeyError:
                raise ValueError(f"unknown plan status {value!r}; expected one of "
                                 f"{', '.join(s.value for s in cls)}") from None

    @classmethod
    def from_ompl(cls, status: Any) -> "PlanStatus":
        """From an ``ompl.base.PlannerStatus`` (or its ``StatusType``), matched by member name."""
        kind = status.getStatus() if hasattr(status, "getStatus") else status
        name = getattr(kind, "name", None) or str(kind).rsplit(".", 1)[-1]
        try:
            return cls[name.upper()]
        except KeyError:
            return cls.UNKNOWN


@dataclass
class PlanStats:
    """What one query measured; a field is None where the planner that ran does not report it.

    Written flat into a results record's ``stats`` (None fields left out); keys this version does
    not know (records of other versions) are kept in ``extra`` and written back unchanged.
    """

    # kernel planners (rrtc, biest)
    iterations: int | None = None
    mixture_samples: int | None = None  # samples drawn from the GMM
    uniform_samples: int | None = None
    checks: int | None = None  # configurations collision-checked
    tree_sizes: list[int] | None = None
    restarts: int | None = None  # searches begun again after a dense-check failure
    full_restarts: int | None = None  # searches begun again because every tree pair filled up
    dense_failures: list[str] | None = None
    range: float | None = None
    search_s: float | None = None  # the kernel loop, without shortcutting and a pending sampler's polls
    sampler_installed_s: float | None = None  # a concurrent retrieval's sampler took over at this time
    iterations_before_sampler: int | None = None
    waypoints: int | None = None
    # sampler and retrieval (firewarp.query)
    sampler: str | None = None
    retrieval_s: float | None = None
    setup_s: float | None = None  # loading/embedding the database, once per process
    occupancy_s: float | None = None  # building the workspace's occupancy grid (and FIRE's occupancy part per local grid)
    primitives_s: float | None = None
    embed_s: float | None = None
    query_s: float | None = None
    query_primitives: int | None = None
    retrieved_entries: int | None = None
    matched_primitives: int | None = None
    gmm_components: int | None = None
    fallback_uniform: bool | None = None
    gmm_lambda: float | None = None
    gmm_sigma2: float | None = None
    gmm_wide: float | None = None  # the share of mixture samples drawn at twice sigma
    concurrent: int | None = None
    deferred_iterations: int | None = None  # the retrieval was due after these iterations (interim sampler's)
    interim_sampler: str | None = None  # a deferred retrieval's sampler until it is due ("static"; absent: uniform)
    interim_s: float | None = None  # making that sampler (inside the query's time; the planner's set-up uploads it)
    # with SamplerSpec.enclosed: `Checker.blocked_directions`' count at the goal (the planner's reset casts the rays)
    goal_blocked_directions: int | None = None
    enclosure_s: float | None = None  # the checker counting them before the solve (voxel backend; in the query's time)
    retrieval_error: str | None = None
    # OMPL planners
    time_limit_s: float | None = None
    seed_applied: bool | None = None
    rng_seed: int | None = None
    edge_check: str | None = None
    state_checks: int | None = None
    motion_checks: int | None = None
    plan_time_s: float | None = None
    ompl_status: str | None = None
    raw_waypoints: int | None = None
    simplify_time_s: float | None = None
    path_length: float | None = None
    # the command line
    backend: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def add(self, **values) -> None:
        """Set fields by name (a key no field has is kept in `extra`)."""
        for key, value in values.items():
            if key in _STAT_FIELDS:
                setattr(self, key, value)
            else:
                self.extra[key] = value

    def to_json_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in _STAT_FIELDS if getattr(self, k) is not None}
        return _jsonable({**self.extra, **out})

    @classmethod
    def from_json_dict(cls, data: dict[str, Any] | None) -> "PlanStats":
        stats = cls()
        stats.add(**dict(data or {}))
        return stats


@dataclass
class PlanResult:
    """One planning query's outcome.

    ``path`` is an (N, D) array, start first and goal last, empty (0, D) when there is none.
    ``reason`` lists why the query failed: for ``invalid_start``/``invalid_goal`` the collision
    checker's explanation (e.g. ``"gripper_link-Can1"``, ``"limit: wrist_roll_joint"``); empty
    for an exact solution.
    """

    problem: Any
    status: PlanStatus
    time_s: float
    joint_names: tuple[str, ...]
    path: np.ndarray
    planner: str
    seed: int | None = None
    reason: list[str] = field(default_factory=list)
    stats: PlanStats = field(default_factory=PlanStats)

    def __post_init__(self) -> None:
        self.status = PlanStatus.parse(self.status)
        if not isinstance(self.stats, PlanStats):
            self.stats = PlanStats.from_json_dict(self.stats)
        self.joint_names = tuple(self.joint_names)
        d = len(self.joint_names)
        path = np.asarray(self.path, dtype=np.float64)
        if path.size == 0:
            path = np.zeros((0, d))
        self.path = path.reshape(-1, d) if d else path
        self.reason = [str(r) for r in (self.reason or [])]

    @property
    def solved(self) -> bool:
        return self.status.solved

    @property
    def path_length(self) -> float:
        """Joint-space (Euclidean) length of the path, 0 for none."""
        return path_length(self.path)

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "problem": _jsonable(self.problem),
            "status": self.status.value,
            "time_s": float(self.time_s),
            "joint_names": list(self.joint_names),
            "path": self.path.tolist(),
            "planner": self.planner,
            "seed": None if self.seed is None else int(self.seed),
            "reason": list(self.reason),
            "stats": self.stats.to_json_dict(),
        }

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> "PlanResult":
        return cls(problem=data["problem"], status=data["status"], time_s=float(data.get("time_s", math.nan)),
                   joint_names=tuple(data.get("joint_names", ())), path=data.get("path", []),
                   planner=data.get("planner", ""), seed=data.get("seed"),
                   reason=_as_reason_list(data.get("reason")), stats=PlanStats.from_json_dict(data.get("stats")))


_STAT_FIELDS = tuple(f for f in PlanStats.__dataclass_fields__ if f != "extra")


def path_length(path) -> float:
    """Joint-space (Euclidean) length of a (N, D) path, 0 below two waypoints."""
    path = np.asarray(path, np.float64)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _as_reason_list(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value] if value else []
    return [str(v) for v in value]


def _jsonable(value: Any) -> Any:
    """Numpy scalars/arrays and tuples to plain JSON types (recursively)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, enum.Enum):
        return value.value
    return value
