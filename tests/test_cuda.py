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


def test_cuda_planner_takes_a_concurrent_retrieval(shared_data, tmp_path):
    """FIRE's retrieval on the worker thread (its projection kernel on CUDA) while the CUDA planner
    runs; the sampler it installs is the one a CPU retrieval makes."""
    import torch

    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.fire.database import FireDatabase
    from firewarp.fire.encoder import FireEncoder, save_model
    from firewarp.fire.mining import MiningConfig, process_experience
    from firewarp.fire.retrieval import ConcurrentRetrieval, make_sampler
    from firewarp.planning.samplers import Sampler

    robot = RobotModel.fetch()
    problems = [load_problem(f, robot) for f in list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")[:3]]
    db = FireDatabase(dof=8, num_projections=10, side=0.08)
    for p in problems:
        path = np.stack([p.start, 0.3 * p.start + 0.7 * p.goal, p.goal])
        out = process_experience(Checker(robot, p.scene, device="cpu"), p.start, p.goal, path,
                                 MiningConfig(target_samples=20), np.random.default_rng(p.id))
        db.add_problem(p.id, str(p.files.scene), out["target"], out["target_is_goal"], out["samples"], out["entries"],
                      critical=out["critical"])
    db.save(tmp_path / "db.npz")
    torch.manual_seed(0)
    model = FireEncoder()
    model.set_normalization(db.entry_features())
    save_model(tmp_path / "model.pt", model, {"radius": 0.1})
    files = (str(tmp_path / "db.npz"), str(tmp_path / "model.pt"))
    p = problems[0]
    expected = make_sampler("fire", p.scene, p.start, p.goal, Checker(robot, p.scene, device="cpu"), *files).sampler
    checker = Checker(robot, p.scene, device="cuda")
    background = ConcurrentRetrieval("fire", p.scene, p.start, p.goal, checker, *files)
    config = KernelPlannerConfig(range=1.0, dynamic_domain=True, balance=True, instances=8)
    result = KernelPlanner(checker, Sampler.uniform(8), config).solve(p.start, p.goal, time_limit=30,
                                                                      pending_sampler=background.poll)
    sampler = background.wait().sampler
    np.testing.assert_allclose(sampler.centers, expected.centers)
    assert result.status is PlanStatus.EXACT_SOLUTION
    assert validate_path(result.path, p.start, p.goal, Checker(robot, p.scene, device="cpu"), robot).valid
    # Installed between chunks on CUDA (an upload and a re-recorded launch: no in-place writes there).
    installed = KernelPlanner(checker, Sampler.uniform(8), config).solve(p.start, p.goal, time_limit=30,
                                                                         pending_sampler=lambda: expected)
    assert installed.status is PlanStatus.EXACT_SOLUTION and installed.stats.mixture_samples > 0


# --------------------------------------------------------------------------- robot-specialised kernels
SPECIALIZED_SETS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "cage", "table_under_pick")


def test_cuda_specialized_checks_match_reference(shared_data):
    """The generated checks (kernels/specialize.py) answer as the reference kernels, on CUDA, for
    10,000 configurations per MBM scene of the five sets (plus configurations on both sides of a
    contact on the first scene of each, and both backends there)."""
    from firewarp.datasets.mbm import list_problems
    from firewarp.planning.specialized import SpecializedChecker

    from test_specialize import near_boundary_states

    robot = RobotModel.fetch()
    rng = np.random.default_rng(2)
    for set_name in SPECIALIZED_SETS:
        for k, f in enumerate(list_problems(shared_data / "mbm" / "problems" / set_name)):
            scene = Scene.from_mbm_yaml(f.scene)
            for backend in ("primitives", "voxels") if k == 0 else ("primitives",):
                reference = Checker(robot, scene, backend, "cuda")
                q = robot.sample_uniform(10000, rng)
                if k == 0:
                    q = np.concatenate([q, near_boundary_states(reference, rng, 500)])
                expected = reference.valid_states(q)
                got = SpecializedChecker(reference).valid_states(q)
                np.testing.assert_array_equal(got, expected, err_msg=f"{set_name} {f.scene.name} {backend}")
                if k == 0:
                    np.testing.assert_allclose(SpecializedChecker(reference).sphere_centers(q[:500]),
                                               reference.sphere_centers(q[:500]), atol=2e-6)


def test_cuda_parallel_planner_solves_and_revalidates(shared_data):
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.planning.parallel_planner import ParallelPlanner

    robot = RobotModel.fetch()
    for set_name in SPECIALIZED_SETS:
        for f in list_problems(shared_data / "mbm" / "problems" / set_name)[:3]:
            problem = load_problem(f, robot)
            cpu = Checker(robot, problem.scene, device="cpu")
            if not cpu.valid_states(np.stack([robot.prepare_state(problem.start),
                                              robot.prepare_state(problem.goal)])).all():
                continue
            planner = ParallelPlanner(Checker(robot, problem.scene, device="cuda"), finish_checker=cpu)
            result = planner.solve(problem.start, problem.goal, time_limit=30)
            assert result.status is PlanStatus.EXACT_SOLUTION, (set_name, f.id, result.reason)
            assert result.stats.iterations >= 0 and result.stats.search_s > 0
            assert validate_path(result.path, problem.start, problem.goal, cpu, robot).valid


def test_cuda_parallel_batch_solves_and_revalidates(shared_data):
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.planning.parallel_planner import ParallelPlannerConfig, plan_parallel_batch

    robot = RobotModel.fetch()
    problems = [load_problem(f, robot) for s in SPECIALIZED_SETS
                for f in list_problems(shared_data / "mbm" / "problems" / s)[3:7]]
    checkers = [Checker(robot, p.scene, device="cpu") for p in problems]
    results, timings = plan_parallel_batch(robot, checkers, [p.start for p in problems], [p.goal for p in problems],
                                           config=ParallelPlannerConfig(samples=128), time_limit=30, device="cuda")
    assert timings.search_s > 0
    for p, c, r in zip(problems, checkers, results):
        if r.status in (PlanStatus.INVALID_START, PlanStatus.INVALID_GOAL):
            assert not c.valid_states(np.stack([robot.prepare_state(p.start), robot.prepare_state(p.goal)])).all()
            continue
        assert r.status is PlanStatus.EXACT_SOLUTION, (p.id, r.reason)
        assert validate_path(r.path, p.start, p.goal, c, robot).valid
