"""Dense, planner-independent re-check of a joint-space path.

Between consecutive waypoints ``a -> b`` the straight segment is subdivided so that no robot sphere
centre moves more than ``max_step`` (1 cm) between checked configurations, using the bound

    sphere motion(a, b) <= sum_j lever[j] * |b_j - a_j|,   lever = robot.lever_arms() * margin

All configurations of the path are checked with ``Checker.valid_states`` in large batches (never one
launch per state). The path's endpoints must equal the problem's start and goal (after
``robot.prepare_state`` clamping) within ``tol``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

DEFAULT_MAX_STEP = 0.01     # metres of sphere-centre motion between checked configurations
DEFAULT_BATCH = 8192        # configurations per valid_states call
DEFAULT_TOL = 1e-6          # endpoint tolerance (joint units)
# robot.lever_arms() is a rigorous bound (triangle inequality along the chain); a margin > 1
# checks denser still.
DEFAULT_LEVER_MARGIN = 1.0


@dataclass
class PathValidation:
    """Outcome of :func:`validate_path`.

    ``failed_segment`` is the index i of the first colliding segment (waypoint i -> i+1; for a
    single-waypoint path, 0), ``failed_t`` the fraction along it and ``failed_config`` the first
    invalid configuration; ``reason`` explains it (``Checker.explain``) or names the endpoint /
    shape problem. ``invalid_segments`` lists every segment with an invalid configuration.
    """

    valid: bool
    n_waypoints: int = 0
    n_checked: int = 0
    failed_segment: int | None = None
    failed_t: float | None = None
    failed_config: np.ndarray | None = None
    invalid_segments: list[int] = field(default_factory=list)
    reason: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return self.valid

    def describe(self) -> str:
        if self.valid:
            return f"valid ({self.n_waypoints} waypoints, {self.n_checked} configurations checked)"
        where = ""
        if self.failed_segment is not None:
            where = f"segment {self.failed_segment}"
            if self.failed_t is not None:
                where += f" at t={self.failed_t:.3f}"
            if len(self.invalid_segments) > 1:
                where += f" ({len(self.invalid_segments)} invalid segments)"
            where += ": "
        return where + ("; ".join(self.reason) or "invalid")

    def to_json_dict(self) -> dict[str, Any]:
        return {"valid": self.valid, "n_waypoints": self.n_waypoints, "n_checked": self.n_checked,
                "failed_segment": self.failed_segment, "failed_t": self.failed_t,
                "failed_config": None if self.failed_config is None else self.failed_config.tolist(),
                "invalid_segments": list(self.invalid_segments), "reason": list(self.reason)}


def densify(path: np.ndarray, lever: np.ndarray, max_step: float = DEFAULT_MAX_STEP
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolate ``path`` (N, D) so consecutive configurations move no sphere more than max_step.

    Returns (configs (M, D), segment index (M,), fraction along the segment (M,)); the final
    waypoint is attributed to the last segment with t = 1.
    """
    path = np.asarray(path, np.float64)
    if len(path) == 1:
        return path.copy(), np.zeros(1, np.int64), np.zeros(1)
    delta = np.diff(path, axis=0)                                   # (N-1, D)
    motion = np.abs(delta) @ np.asarray(lever, np.float64)          # bound per segment (m)
    counts = np.maximum(1, np.ceil(motion / max_step - 1e-12).astype(np.int64))
    seg = np.repeat(np.arange(len(delta)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    t = (np.arange(counts.sum()) - np.repeat(starts, counts)) / np.repeat(counts, counts)
    configs = path[seg] + delta[seg] * t[:, None]
    configs = np.vstack([configs, path[-1]])
    seg = np.concatenate([seg, [len(delta) - 1]])
    t = np.concatenate([t, [1.0]])
    return configs, seg, t


def validate_path(path, start, goal, checker, robot, *, max_step: float = DEFAULT_MAX_STEP,
                  batch_size: int = DEFAULT_BATCH, tol: float = DEFAULT_TOL,
                  lever_margin: float = DEFAULT_LEVER_MARGIN) -> PathValidation:
    """Densely re-check ``path`` against ``checker`` and the problem's ``start``/``goal``."""
    dof = len(robot.joint_names)
    try:
        path = np.asarray(path, np.float64)
    except (TypeError, ValueError) as exc:
        return PathValidation(False, reason=[f"path is not numeric: {exc}"])
    if path.ndim != 2 or path.shape[1] != dof or len(path) == 0:
        return PathValidation(False, reason=[f"path must have shape (N>=1, {dof}), got {path.shape}"])
    result = PathValidation(False, n_waypoints=len(path))
    if not np.all(np.isfinite(path)):
        result.reason = ["path has non-finite values"]
        return result

    for which, ref, q in (("start", start, path[0]), ("goal", goal, path[-1])):
        try:
            ref = np.asarray(robot.prepare_state(np.asarray(ref, np.float64)), np.float64)
        except ValueError as exc:
            result.reason = [f"problem {which} is outside the joint limits: {exc}"]
            return result
        err = float(np.max(np.abs(q - ref)))
        if not err <= tol:
            result.reason = [f"path {which} differs from the problem {which} by {err:.3g} (> {tol:g})"]
            result.failed_segment = 0 if which == "start" else max(len(path) - 2, 0)
            result.failed_t = 0.0 if which == "start" else 1.0
            result.failed_config = q.copy()
            return result

    lever = np.asarray(robot.lever_arms(), np.float64) * float(lever_margin)
    configs, seg, t = densify(path, lever, max_step)
    result.n_checked = len(configs)
    ok = np.empty(len(configs), dtype=bool)
    for lo in range(0, len(configs), batch_size):
        hi = min(lo + batch_size, len(configs))
        ok[lo:hi] = np.asarray(checker.valid_states(configs[lo:hi])).reshape(-1).astype(bool)
    if ok.all():
        result.valid = True
        return result
    bad = np.flatnonzero(~ok)
    first = int(bad[0])
    result.failed_segment = int(seg[first])
    result.failed_t = float(t[first])
    result.failed_config = configs[first].copy()
    result.invalid_segments = sorted({int(s) for s in seg[bad]})
    try:
        result.reason = list(checker.explain(configs[first])) or ["invalid (checker gave no reason)"]
    except Exception as exc:
        result.reason = [f"invalid (explain failed: {type(exc).__name__}: {exc})"]
    return result
