"""CUDA kernels agree with the CPU kernels (skipped where Warp finds no CUDA device)."""

from __future__ import annotations

import numpy as np
import pytest

from firewarp.collision import Checker
from firewarp.device import init_warp
from firewarp.planning.kernel_planner import KernelPlanner, KernelPlannerConfig
from firewarp.planning.status import PlanStatus
from firewarp.planning.validate import validate_path
from firewarp.robot import RobotModel
from firewarp.scene import Scene

pytestmark = pytest.mark.skipif(not init_warp().is_cuda_available(), reason="no CUDA device")


@pytest.mark.parametrize("backend", ["primitives", "voxels"])
def test_cuda_states_and_edges_match_cpu(shared_data, backend):
    robot = RobotModel.fetch()
    rng = np.random.default_rng(0)
    for set_name in ("bookshelf_thin", "cage", "table_under_pick"):
        scene = Scene.from_mbm_yaml(shared_data / "mbm" / "problems" / set_name / "scene0001.yaml")
        cpu, gpu = Checker(robot, scene, backend, "cpu"), Checker(robot, scene, backend, "cuda")
        q = robot.sample_uniform(10000, rng)
        np.testing.assert_array_equal(cpu.valid_states(q), gpu.valid_states(q))
        a, b = q[:500], np.clip(q[:500] + rng.normal(scale=0.3, size=(500, 8)), robot.lower, robot.upper)
        np.testing.assert_array_equal(cpu.valid_edges(a, b), gpu.valid_edges(a, b))


@pytest.mark.parametrize("cooperative", [True, False], ids=["warp-per-tree-pair", "thread-per-tree-pair"])
def test_cuda_planner_solves_and_revalidates(shared_data, cooperative):
    from firewarp.datasets.mbm import list_problems, load_problem

    robot = RobotModel.fetch()
    config = KernelPlannerConfig(range=1.0, dynamic_domain=True, balance=True, instances=8, cooperative=cooperative)
    for f in list_problems(shared_data / "mbm" / "problems" / "table_under_pick")[:3]:
        problem = load_problem(f, robot)
        checker = Checker(robot, problem.scene, device="cuda")
        result = KernelPlanner(checker, config=config).solve(problem.start, problem.goal, time_limit=30)
        assert result.status is PlanStatus.EXACT_SOLUTION
        assert validate_path(result.path, problem.start, problem.goal, Checker(robot, problem.scene, device="cpu"),
                             robot).valid
