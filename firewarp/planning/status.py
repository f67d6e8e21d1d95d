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
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.status = PlanStatus.parse(self.status)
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
        if len(self.path) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())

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
            "stats": _jsonable(self.stats),
        }

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> "PlanResult":
        return cls(problem=data["problem"], status=data["status"], time_s=float(data.get("time_s", math.nan)),
                   joint_names=tuple(data.get("joint_names", ())), path=data.get("path", []),
                   planner=data.get("planner", ""), seed=data.get("seed"),
                   reason=_as_reason_list(data.get("reason")), stats=dict(data.get("stats") or {}))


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
