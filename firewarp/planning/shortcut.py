"""Path shortening with one kernel launch per path (`kernels/shortcut.py`)."""

from __future__ import annotations

import numpy as np

from ..collision import Checker
from .validate import DEFAULT_MAX_STEP

TYPICAL_WAYPOINTS = 48  # raw tree paths on the MBM sets have 5-40 waypoints


class PathShortcutter:
    """Greedy vertex shortcutting plus `rounds` random partial shortcuts, for one checker's scene.

    With `verify`, every edge of the returned path has been checked so that no sphere centre moves
    more than `max_motion` (the dense validation's spacing) between checked configurations, and
    `verified` says whether it passed: a planner then needs no separate dense re-validation. Without,
    new edges are checked at that spacing and the input's edges are trusted (mining's greedy pass).
    The loop is sequential (one thread): on a CUDA checker it runs on one GPU thread, slower than a
    CPU core, which is why `plan_batch` callers finish paths on CPU checkers (scripts/bench_batch.py).
    """

    def __init__(self, checker: Checker, rounds: int = 10, candidates: int = 16,
                 max_motion: float = DEFAULT_MAX_STEP, verify: bool = True):
        from ..kernels import shortcut

        self.checker, self._kernels = checker, shortcut
        self.rounds, self.candidates, self.max_motion = int(rounds), int(candidates), float(max_motion)
        self.verify = bool(verify)
        wp = checker.wp
        self._lever = wp.array(checker.robot.lever_arms().astype(np.float32), dtype=float, device=checker.device)
        wp.load_module(shortcut, device=checker.device)
        self._kept = self._run(TYPICAL_WAYPOINTS)  # recorded now (set-up, not planning time) and kept
        self.checks = 0  # configurations checked by the last call
        self.verified = False  # the last call's path has every edge checked densely and free
        # With verify, when not verified: (row of the returned path's edge found in collision, whether it
        # is an edge of the input path); else None.
        self.failure: tuple[int, bool] | None = None

    def __call__(self, path: np.ndarray, seed: int) -> np.ndarray:
        path = np.asarray(path, np.float64)
        if path.ndim != 2 or path.shape[1] != self.checker.robot.dof or len(path) < 2:
            raise ValueError(f"a path must be (N >= 2, {self.checker.robot.dof}), got {path.shape}")
        run = self._kept if self._kept.capacity >= self._rows(len(path)) else self._run(len(path))
        self._kept = run
        run.put("path_in", path.astype(np.float32))
        self.checks = 0
        # Verified shortcutting tries shortcuts coarsely (every 4th dense configuration) and checks only
        # the accepted edges densely: ~35% faster on the MBM sets. A path that then fails verification
        # on a shortcut (~5%) is shortened again densely, so the result is the one dense checking alone
        # gives; one that fails on an edge of the input path is not (a dense pass's jumps are ones the
        # coarse pass would have taken too, so it rarely replaces that edge: the caller plans again).
        self.failure = None
        for coarse in (True, False) if self.verify else (False,):
            run.put("meta", (len(path), self.rounds, self.candidates, seed % (2**31 - 1), self.verify, coarse))
            run.put("checks", (0,))
            run.launch()
            self.checks += run.item("checks")
            self.verified = self.verify and run.item("verified") != 0
            if self.verified or not self.verify:
                break
            row = run.item("failed")
            self.failure = (row, run.item("dense", row) == self._kernels.EDGE_INPUT)
            if self.failure[1]:
                break
        n = run.item("waypoints")
        out = run.get("path_out", n).astype(np.float64)
        out[0], out[-1] = path[0], path[-1]  # exact endpoints, not their float32 copies
        return out

    def _rows(self, waypoints: int) -> int:
        """Rows of the launch's arrays a path of `waypoints` needs."""
        return max(waypoints + self.rounds + 1, self.candidates, self._kernels.VERIFY_BATCH, 6)  # meta: 6

    def _run(self, waypoints: int):
        wp, c, dof = self.checker.wp, self.checker, self.checker.robot.dof
        rows = self._rows(waypoints)
        links, spheres = len(c.robot.link_names), c.robot.num_spheres
        columns = {"path_in": ((dof,), float), "meta": ((), wp.int32), "cum": ((), float),
                   "cand_s": ((2,), float), "cand_gain": ((), float), "probe": ((dof,), float),
                   "probe_cand": ((), wp.int32), "probe_valid": ((), wp.int32), "ends": ((dof,), float),
                   "q": ((dof,), float), "link_pose": ((links,), wp.transform),
                   "sphere_world": ((spheres + links,), wp.vec3), "path_out": ((dof,), float),
                   "dense": ((), wp.int32), "waypoints": ((), wp.int32), "verified": ((), wp.int32),
                   "failed": ((), wp.int32), "checks": ((), wp.int32)}
        return c.recorded_launch(
            f"shortcut-{self.max_motion}", self._kernels.shortcut_kernel, rows, columns,
            lambda io, n: [c.robot_arrays, c.env_arrays, self._lever, self.max_motion, io["path_in"], io["meta"],
                           io["cum"], io["cand_s"], io["cand_gain"], io["probe"], io["probe_cand"],
                           io["probe_valid"], io["ends"], io["q"], io["link_pose"],
                           io["sphere_world"], io["path_out"], io["dense"], io["waypoints"], io["verified"],
                           io["failed"], io["checks"]],
            threads=lambda n: 1)

