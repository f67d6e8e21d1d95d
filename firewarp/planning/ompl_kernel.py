"""The Warp kernel planners as OMPL planners (`ob.Planner`), for SimpleSetup and ompl.tools.Benchmark.

OMPL's Python wheel cannot hand a Python sampler to its C++ planners, so firewarp's own kernel
planners (with any sampler) are wrapped instead. `solve(ptc)` runs the kernel in chunks and checks
the termination condition between them; the path goes into the problem definition as a
`PathGeometric`.
"""

from __future__ import annotations

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .kernel_planner import KernelPlanner
from .status import PlanStatus

_TO_OMPL = {
    PlanStatus.EXACT_SOLUTION: ob.PlannerStatus.EXACT_SOLUTION,
    PlanStatus.APPROXIMATE_SOLUTION: ob.PlannerStatus.APPROXIMATE_SOLUTION,
    PlanStatus.TIMEOUT: ob.PlannerStatus.TIMEOUT,
    PlanStatus.INVALID_START: ob.PlannerStatus.INVALID_START,
    PlanStatus.INVALID_GOAL: ob.PlannerStatus.INVALID_GOAL,
    PlanStatus.ABORT: ob.PlannerStatus.ABORT,
}


class KernelOMPLPlanner(ob.Planner):
    """An `ob.Planner` running a firewarp `KernelPlanner` (rrtc or biest, any sampler).

    `on_solve(planner)`, if given, runs before each query (FIRE uses it to retrieve experiences for
    the query's start and goal and install the resulting sampler); its time counts as planning time.
    It may instead return a poll function (a retrieval running concurrently), which the kernel
    planner calls between chunks until it yields the sampler (`KernelPlanner.solve`).
    """

    def __init__(self, si, planner: KernelPlanner, name: str | None = None, on_solve=None):
        super().__init__(si, name or planner.name)
        self.kernel = planner
        self.on_solve = on_solve
        self.last_result = None

    def _state(self, state) -> np.ndarray:
        return np.array([state[i] for i in range(self.kernel.robot.dof)], np.float64)

    def solve(self, ptc):
        pdef = self.getProblemDefinition()
        start = self.getPlannerInputStates().nextStart()
        goal = pdef.getGoal()
        if start is None:
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        if not hasattr(goal, "getState"):
            return ob.PlannerStatus(ob.PlannerStatus.UNRECOGNIZED_GOAL_TYPE)
        pending = self.on_solve(self) if self.on_solve is not None else None
        result = self.kernel.solve(self._state(start), self._state(goal.getState()), time_limit=float("inf"),
                                   terminate=lambda: bool(ptc()), pending_sampler=pending)
        self.last_result = result
        if result.status is PlanStatus.EXACT_SOLUTION:
            si = self.getSpaceInformation()
            path = og.PathGeometric(si)
            for q in result.path:
                s = si.allocState()
                for i, v in enumerate(q):
                    s[i] = float(v)
                path.append(s)
            pdef.addSolutionPath(path)
        return ob.PlannerStatus(_TO_OMPL.get(result.status, ob.PlannerStatus.UNKNOWN))

    def clear(self):
        super().clear()
        self.kernel.clear()


def space_information(robot, checker):
    """An OMPL SpaceInformation over the robot's joint box, validity and motions by `checker`
    (the same edge resolution as the kernel planners)."""
    from .ompl_planners import OMPLPlanner

    return OMPLPlanner(robot, checker, edge_resolution="default").setup().space_information
