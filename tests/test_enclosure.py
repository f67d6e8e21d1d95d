"""`Checker.blocked_directions` (the ray kernel) against a numpy reference, and the deferred retrieval
that retrieves at once where the goal's hand is enclosed (`SamplerSpec.enclosed`)."""

from __future__ import annotations

import numpy as np
import pytest

import reference as ref
from conftest import MBM_SETS
from firewarp.collision import LATTICE_DIRECTIONS, Checker
from firewarp.robot import RobotModel


def reference_blocked(robot: ref.RefRobot, q, link: str, prims, reach: float, step: float = 5e-4) -> np.ndarray:
    """bool (26,): whether the ray from `link`'s origin along each lattice direction meets a primitive
    within `reach`, by marching the exact signed distances every `step` metres."""
    origin = robot.link_transform(np.asarray(q, np.float64)[None], link)[0, :3, 3]
    s = np.arange(0.0, reach + step / 2, step)
    points = origin + LATTICE_DIRECTIONS[:, None, :] * s[:, None]
    inside = np.zeros(points.shape[:2], bool)
    for p in prims:
        inside |= ref.signed_distance_points(points, p) <= 0
    return inside.any(axis=1)


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_blocked_directions_match_the_reference(set_name, fetch_files, mbm_scene_file):
    """The count at MBM goals and random hand positions (outside the obstacles) equals the marched reference's, except
    where a ray's hit lies within a march step of the reach (recomputed there with the reach moved)."""
    from firewarp.datasets.mbm import list_problems, load_problem

    robot, ref_robot = RobotModel.fetch(), ref.RefRobot.load(*fetch_files)
    path = mbm_scene_file(set_name)
    prims = ref.load_mbm_scene(path)
    checker = Checker(robot, load_problem(list_problems(path.parent)[0], robot).scene)
    rng = np.random.default_rng(7)
    qs = [load_problem(f, robot).goal for f in list_problems(path.parent)[:5]]
    qs += list(rng.uniform(robot.lower, robot.upper, (15, robot.dof)))
    counts = []
    for q in qs:
        q = np.asarray(q, np.float32).astype(np.float64)  # the kernel's float32 state, exactly
        hand = ref_robot.link_transform(q[None], robot.hand_link)[0, :3, 3]
        if min(ref.signed_distance_points(hand[None], p)[0] for p in prims) < 5e-3:
            continue  # a hand inside (or on) an obstacle: a ray's first hit is its way out (no goal's hand is)
        got = checker.blocked_directions(q, robot.hand_link, 0.4)
        want = reference_blocked(ref_robot, q, robot.hand_link, prims, 0.4)
        # a hit within the march's step of the reach may go either way: bound the count by moving the reach
        low = reference_blocked(ref_robot, q, robot.hand_link, prims, 0.4 - 2e-3).sum()
        high = reference_blocked(ref_robot, q, robot.hand_link, prims, 0.4 + 2e-3).sum()
        assert low <= got <= high and low <= want.sum() <= high, (set_name, q, got, want.sum())
        counts.append(got)
    assert max(counts) > 0  # the scenes' obstacles are met at all


@pytest.mark.parametrize("set_name", ["bookshelf_tall", "table_pick"])
def test_the_planners_reset_counts_as_the_checker(set_name, fetch_files, mbm_scene_file):
    """`KernelPlanner.goal_blocked_directions` (the reset kernel's probe) equals `Checker.blocked_directions` at
    MBM goals and random goals (in collision too: the probe runs before the ends are judged)."""
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.planning.kernel_planner import KernelPlanner, KernelPlannerConfig

    robot = RobotModel.fetch()
    path = mbm_scene_file(set_name)
    problems = [load_problem(f, robot) for f in list_problems(path.parent)[:4]]
    checker = Checker(robot, problems[0].scene)
    planner = KernelPlanner(checker, config=KernelPlannerConfig(range=1.0, goal_probe_link=robot.hand_link))
    assert planner.goal_blocked_directions() is None  # (no reset yet)
    rng = np.random.default_rng(3)
    goals = [p.goal for p in problems] + list(rng.uniform(robot.lower, robot.upper, (6, robot.dof)))
    counts = []
    for goal in goals:
        planner.solve(problems[0].start, goal, time_limit=0.05)
        counts.append(planner.goal_blocked_directions())
        assert counts[-1] == checker.blocked_directions(goal, robot.hand_link, 0.4), (set_name, goal)
    assert len(set(counts)) > 1
    assert KernelPlanner(checker, config=KernelPlannerConfig(range=1.0)).goal_blocked_directions() is None


def test_blocked_directions_on_a_hand_made_enclosure():
    """A hand between a floor and a wall: the rays into the floor's half-space and the wall's are blocked,
    the rest open; the voxel backend counts at least as many (occupied voxels overlap the solids)."""
    from firewarp.scene import Primitive, Scene

    robot = RobotModel.fetch()
    q = np.clip(np.zeros(robot.dof), robot.lower, robot.upper)
    empty = Checker(robot, Scene([]))
    hand = empty.link_poses(q[None])[0, robot.link_names.index(robot.hand_link), :3].astype(np.float64)
    assert empty.blocked_directions(q, robot.hand_link, 0.4) == 0
    floor = Primitive("floor", "box", (0.6, 0.6, 0.02), hand + (0.0, 0.0, -0.1))  # 9 rays with dz < 0 meet it
    wall = Primitive("wall", "box", (0.02, 0.6, 0.6), hand + (0.1, 0.0, 0.0))  # 9 rays with dx > 0
    both = Checker(robot, Scene([floor, wall]))
    d = LATTICE_DIRECTIONS
    # floor: z reaches -0.09 within 0.4 m along the ray iff dz < 0 and 0.09 / |dz| <= 0.4 (all lattice dz < 0 do)
    want = int(((d[:, 2] < 0) | (d[:, 0] > 0)).sum())
    assert both.blocked_directions(q, robot.hand_link, 0.4) == want == 9 + 9 - 3
    assert both.blocked_directions(q, robot.hand_link, 0.05) == 0  # beyond a short reach
    voxels = Checker(robot, Scene([floor, wall]), backend="voxels")
    assert want <= voxels.blocked_directions(q, robot.hand_link, 0.4) <= 26
    with pytest.raises(ValueError, match="unknown link"):
        both.blocked_directions(q, "no_such_link", 0.4)


def test_hand_link():
    robot = RobotModel.fetch()
    assert robot.hand_link == "gripper_link" == robot.end_effector
    from dataclasses import replace

    assert replace(robot, end_effector="").hand_link == "wrist_roll_link"  # the last link a group joint moves
