"""Host side of the robot-specialised CUDA kernels (`kernels/specialize.py`).

The generated source is imported as `firewarp.kernels.robot_<hash>` (`generated.import_generated`:
written once per robot table hash under Warp's kernel cache) and compiled by Warp like any module.
`SpecializedChecker` answers the validity queries of a `Checker` through the generated code, for
tests and benchmarks.
"""

from __future__ import annotations

import numpy as np

from ..collision import Checker
from ..generated import import_generated


def robot_module(robot_arrays):
    """The specialised module of an uploaded robot (`kernels.types.RobotArrays`), generated on first
    use and kept per process; its file is rewritten only when missing."""
    from ..kernels import specialize

    tables = specialize.tables_from_arrays(robot_arrays)
    return import_generated(f"robot_{tables.digest()}", lambda: specialize.generate_source(tables))


class SpecializedChecker:
    """State validity and sphere centres of a `Checker`'s robot and scene through the generated code."""

    def __init__(self, checker: Checker):
        self.checker, self.wp = checker, checker.wp
        self.module = robot_module(checker.robot_arrays)
        self.wp.load_module(self.module, device=checker.device)

    def _batch(self, q):
        q = np.asarray(q, np.float32)
        q = q[None] if q.ndim == 1 else q
        if q.ndim != 2 or q.shape[1] != self.checker.robot.dof:
            raise ValueError(f"expected states of shape (B, {self.checker.robot.dof}), got {q.shape}")
        return self.wp.array(q, dtype=float, device=self.checker.device)

    def valid_states(self, q) -> np.ndarray:
        """bool (B,), as `Checker.valid_states`."""
        wp, c, q = self.wp, self.checker, self._batch(q)
        if c.static_collisions or q.shape[0] == 0:
            return np.zeros(q.shape[0], bool)
        out = wp.empty(q.shape[0], dtype=wp.int32, device=c.device)
        wp.launch(self.module.valid_states_kernel, dim=q.shape[0], inputs=[c.robot_arrays, c.env_arrays, q],
                  outputs=[out], device=c.device)
        return out.numpy().astype(bool)

    def sphere_centers(self, q) -> np.ndarray:
        """(B, S, 3) world sphere centres, as `Checker.sphere_centers`."""
        wp, c, q = self.wp, self.checker, self._batch(q)
        out = wp.empty((q.shape[0], c.robot.num_spheres), dtype=wp.vec3, device=c.device)
        wp.launch(self.module.sphere_centers_kernel, dim=q.shape[0], inputs=[c.robot_arrays, q], outputs=[out],
                  device=c.device)
        return out.numpy()
