"""OMPL planning wrapper, plan status/results and dense path validation.

Most tests use a small scene built in code (a plate over the floor in front of the robot, the goal
under it), so they run without the shared reference data; two MBM problems are planned when it is
present.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from firewarp.collision import Checker
from firewarp.robot import FETCH_TUCK, RobotModel
from firewarp.scene import Primitive, Scene

from firewarp.planning import PlanResult, PlanStatus, densify, validate_path
from firewarp.planning.ompl_planners import (OMPLPlanner, UnknownPlannerError, available_planners,
                                             canonical_name, plan_problem, resolve_planner)

# Under the plate; the straight motion from tuck goes through it. RRTConnect: ~0.1 s.
GOAL = np.array([0.252, -0.372, 1.259, 1.842, 0.409, 0.999, 0.919, 1.011])


def plate_scene() -> Scene:
    return Scene([Primitive("plate", "box", (0.5, 0.8, 0.04), np.array([0.8, 0.0, 0.6])),
                  Primitive("leg", "box", (0.04, 0.04, 0.6), np.array([1.03, 0.35, 0.3]))])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.fetch()


@pytest.fixture(scope="module")
def start(robot) -> np.ndarray:
    return robot.state_from_joint_map(FETCH_TUCK)


@pytest.fixture(scope="module")
def checker(robot) -> Checker:
    return Checker(robot, plate_scene(), device="cpu")


def gripper_position(checker: Checker, q: np.ndarray) -> np.ndarray:
    return checker.link_poses(q[None])[0, checker.robot.link_names.index("gripper_link"), :3]


# ------------------------------------------------------------------------------- status / names
def test_status_mirrors_ompl():
    from ompl import base as ob

    kinds = ob.PlannerStatus.PlannerStatusType
    expected = {"INVALID_START", "INVALID_GOAL", "UNRECOGNIZED_GOAL_TYPE", "TIMEOUT",
                "APPROXIMATE_SOLUTION", "EXACT_SOLUTION", "CRASH", "ABORT", "INFEASIBLE"}
    for name in expected:
        status = PlanStatus.from_ompl(getattr(kinds, name))
        assert status.name == name and status.value == name.lower()
    assert PlanStatus.parse("exact_solution") is PlanStatus.EXACT_SOLUTION
    assert PlanStatus.EXACT_SOLUTION.solved and not PlanStatus.APPROXIMATE_SOLUTION.solved
    with pytest.raises(ValueError, match="unknown plan status"):
        PlanStatus.parse("solved-ish")


def test_planner_names():
    names = available_planners()
    for n in ("RRTConnect", "KPIECE1", "PRM", "RRT", "BKPIECE1", "LBKPIECE1", "RRTstar"):
        assert f"ompl:{n}" in names
    assert canonical_name("rrtconnect") == "ompl:RRTConnect"
    assert resolve_planner("ompl:KPIECE1").__name__ == "KPIECE1"
    with pytest.raises(UnknownPlannerError, match=r"choices: .*ompl:RRTConnect"):
        resolve_planner("ompl:NoSuchPlanner")
    with pytest.raises(UnknownPlannerError):
        resolve_planner("fire:RRTConnect")


def test_result_json_round_trip():
    r = PlanResult(problem=7, status=PlanStatus.EXACT_SOLUTION, time_s=np.float64(0.5),
                   joint_names=("a", "b"), path=np.zeros((3, 2)), planner="ompl:RRT", seed=3,
                   stats={"n": np.int64(4), "ok": np.bool_(True)})
    d = json.loads(json.dumps(r.to_json_dict()))
    assert d["status"] == "exact_solution" and d["path"] == [[0.0, 0.0]] * 3
    back = PlanResult.from_json_dict(d)
    assert back.status is PlanStatus.EXACT_SOLUTION and back.path.shape == (3, 2) and back.stats.extra["n"] == 4
    # Known fields are typed; None fields are left out of the record and unknown keys kept.
    r.stats.add(iterations=np.int64(12), search_s=0.25)
    d = json.loads(json.dumps(r.to_json_dict()))
    assert d["stats"] == {"n": 4, "ok": True, "iterations": 12, "search_s": 0.25}
    back = PlanResult.from_json_dict(d)
    assert back.stats.iterations == 12 and back.stats.search_s == 0.25 and back.stats.waypoints is None


# ------------------------------------------------------------------------------- planning
def test_plan_code_scene_and_validate(robot, checker, start):
    assert not checker.valid_edges(start[None], GOAL[None])[0], "the scene must block the direct motion"
    planner = OMPLPlanner(robot, checker, "ompl:RRTConnect", seed=11, range=1.0)
    result = planner.solve(start, GOAL, time_limit=10.0, problem="plate")
    planner.close()
    assert result.status is PlanStatus.EXACT_SOLUTION, result.reason
    assert result.path.shape[1] == 8 and len(result.path) >= 3
    assert np.array_equal(result.path[0], robot.prepare_state(start))
    assert np.array_equal(result.path[-1], robot.prepare_state(GOAL))
    assert result.joint_names == robot.joint_names and result.problem == "plate"
    assert result.stats.range == pytest.approx(1.0)
    assert result.stats.motion_checks > 0
    check = validate_path(result.path, start, GOAL, checker, robot)
    assert check.valid, check.describe()
    assert check.n_checked > len(result.path)


@pytest.mark.parametrize("name", ["ompl:KPIECE1", "ompl:LBKPIECE1", "ompl:PRM"])
def test_other_planners(robot, checker, start, name):
    planner = OMPLPlanner(robot, checker, name, simplify=True)
    result = planner.solve(start, GOAL, time_limit=10.0)
    planner.close()
    assert result.status is PlanStatus.EXACT_SOLUTION, (name, result.reason)
    assert result.planner == name
    assert validate_path(result.path, start, GOAL, checker, robot).valid


def test_no_simplify_keeps_raw_path(robot, checker, start):
    result = OMPLPlanner(robot, checker, "ompl:RRTConnect", simplify=False).solve(start, GOAL, 10.0)
    assert result.solved and result.stats.waypoints == result.stats.raw_waypoints
    assert result.stats.simplify_time_s is None


def test_invalid_start_and_goal(robot, start):
    blocked = Scene(plate_scene().primitives + [
        Primitive("blocker", "sphere", (0.04,), np.array([0.05, -0.13, 0.84]))])  # at the tuck gripper
    checker = Checker(robot, blocked, device="cpu")
    planner = OMPLPlanner(robot, checker, "ompl:RRTConnect")
    r = planner.solve(start, GOAL, time_limit=1.0, problem=1)
    assert r.status is PlanStatus.INVALID_START and r.status.value == "invalid_start"
    assert r.reason and any("blocker" in why for why in r.reason), r.reason
    assert len(r.path) == 0 and r.time_s < 1.0
    r = planner.solve(GOAL, start, time_limit=1.0)
    assert r.status is PlanStatus.INVALID_GOAL and any("blocker" in why for why in r.reason)
    far = GOAL.copy()
    far[0] = 1.0  # torso beyond its 0.386 m limit
    r = planner.solve(GOAL, far, time_limit=1.0)
    assert r.status is PlanStatus.INVALID_GOAL and "torso_lift_joint" in r.reason[0]


def test_roll_goal_at_pi_is_clamped(robot, checker, start):
    goal = GOAL.copy()
    goal[7] = np.pi  # MBM stores roll goals at ±π, a hair outside ±3.14159
    r = OMPLPlanner(robot, checker, "ompl:RRTConnect").solve(start, goal, 10.0)
    assert r.solved and r.path[-1, 7] == robot.upper[7]
    assert validate_path(r.path, start, goal, checker, robot).valid


def test_unknown_planner_and_bad_range(robot, checker):
    with pytest.raises(UnknownPlannerError):
        OMPLPlanner(robot, checker, "ompl:Nope")
    with pytest.raises(ValueError, match="range"):
        OMPLPlanner(robot, checker, "ompl:RRT", range=-1.0)


# ------------------------------------------------------------------------------- validation
def test_validate_catches_collision_and_endpoints(robot, checker, start):
    direct = np.stack([start, GOAL])
    check = validate_path(direct, start, GOAL, checker, robot)
    assert not check.valid and check.failed_segment == 0 and 0 < check.failed_t < 1 and check.reason
    lifted = GOAL.copy()
    lifted[0] = robot.upper[0]  # raise the torso: the arm under the plate goes up through it
    check = validate_path(np.stack([GOAL, GOAL, lifted]), GOAL, lifted, checker, robot)
    assert not check.valid and check.failed_segment == 1 and check.invalid_segments == [1]
    assert any("plate" in why for why in check.reason), check.reason
    off = np.stack([start + 1e-3, start])
    check = validate_path(off, start, start, checker, robot)
    assert not check.valid and "start" in check.reason[0]
    assert not validate_path(np.zeros((2, 7)), start, GOAL, checker, robot).valid


def test_lever_arms_bound_every_sphere_centre_speed(robot):
    """No sphere centre moves faster than lever_arms()[j] per unit speed of joint j (finite differences
    of the numpy forward kinematics at random configurations), and the bound is not loose everywhere."""
    lever = robot.lever_arms()
    rng = np.random.default_rng(3)

    def centres(q):
        frames = robot._link_frames_at(q)[robot.sphere_link]  # (S, 4, 4)
        return np.einsum("sij,sj->si", frames[:, :3, :3], robot.sphere_center) + frames[:, :3, 3]

    h, fastest = 1e-5, np.zeros(robot.dof)
    for q in robot.sample_uniform(200, rng):
        base = centres(q)
        for j in range(robot.dof):
            step = np.zeros(robot.dof)
            step[j] = h if q[j] + h <= robot.upper[j] else -h
            speed = np.linalg.norm(centres(q + step) - base, axis=1).max() / h
            fastest[j] = max(fastest[j], speed)
    assert np.all(fastest <= lever * (1 + 1e-4)), (fastest, lever)
    assert np.all(fastest >= 0.5 * lever), (fastest, lever)


def test_densify_respects_step(robot):
    lever = robot.lever_arms()
    rng = np.random.default_rng(0)
    path = robot.sample_uniform(4, rng)
    configs, seg, t = densify(path, lever, 0.01)
    assert np.allclose(configs[0], path[0]) and np.allclose(configs[-1], path[-1])
    moves = np.abs(np.diff(configs, axis=0)) @ lever
    assert moves.max() <= 0.01 + 1e-12
    assert set(seg) == {0, 1, 2} and t.min() == 0.0 and t.max() == 1.0


# ------------------------------------------------------------------------------- MBM problems
# Problems RRTConnect solves in ~1 s (measured: bookshelf_small 43 took 0.7-0.9 s in three runs).
@pytest.mark.parametrize("set_name,pid", [("bookshelf_small", 43), ("table_pick", 1)])
def test_plan_mbm_problem(robot, shared_data, set_name, pid):
    from firewarp.datasets.mbm import list_problems, load_problem

    directory = shared_data / "mbm" / "problems" / set_name
    if not directory.is_dir():
        pytest.skip(f"{directory} not found")
    files = {f.id: f for f in list_problems(directory)}
    problem = load_problem(files[pid], robot)
    checker = Checker(robot, problem.scene, device="cpu")
    result = plan_problem(problem, robot, checker, "ompl:RRTConnect", time_limit=20.0, range=0.5)
    assert result.problem == pid
    assert result.status is PlanStatus.EXACT_SOLUTION, (result.status, result.reason, result.stats)
    check = validate_path(result.path, problem.start, problem.goal, checker, robot)
    assert check.valid, check.describe()
