"""The one-launch path shortcutter (kernels/shortcut.py) against a numpy reference and dense checks."""

from __future__ import annotations

import numpy as np
import pytest

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.planning.kernel_planner import KernelPlanner, KernelPlannerConfig
from firewarp.planning.shortcut import PathShortcutter
from firewarp.planning.status import PlanStatus
from firewarp.planning.validate import DEFAULT_MAX_STEP, densify, validate_path
from firewarp.robot import RobotModel

from toy import toy_robot, wall_with_gap


def greedy_reference(checker: Checker, path: np.ndarray) -> np.ndarray:
    """From each kept waypoint, jump to the farthest waypoint visible at the dense spacing."""
    kept, i = [path[0]], 0
    while i < len(path) - 1:
        nxt = i + 1
        for j in range(len(path) - 1, i + 1, -1):
            steps = checker.workspace_steps(path[i], path[j], DEFAULT_MAX_STEP)
            if checker.valid_edges(path[i], path[j], steps=np.atleast_1d(steps))[0]:
                nxt = j
                break
        kept.append(path[nxt])
        i = nxt
    return np.array(kept)


def length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toy_robot(tmp_path_factory.mktemp("toy"))


def _wiggly_path_through_gap(rng, n=40):
    """Start left of the wall, through the gap at (0, 0.5), to the right; noisy waypoints on each side."""
    left = np.c_[np.linspace(-0.8, -0.06, n // 2), np.linspace(-0.6, 0.5, n // 2)]
    right = np.c_[np.linspace(0.06, 0.8, n // 2), np.linspace(0.5, -0.4, n // 2)]
    path = np.vstack([left, right])
    path[1:-1] += rng.normal(0, 0.03, (len(path) - 2, 2)) * (np.abs(path[1:-1, :1]) > 0.15)
    return path


def test_greedy_matches_numpy_reference(toy):
    checker = Checker(toy, wall_with_gap(0.1))
    rng = np.random.default_rng(0)
    for _ in range(5):
        path = _wiggly_path_through_gap(rng)
        assert validate_path(path, path[0], path[-1], checker, toy).valid
        reference = greedy_reference(checker, path)
        shortened = PathShortcutter(checker, rounds=0)(path, seed=1)
        np.testing.assert_allclose(shortened, reference, atol=1e-6)
        assert 2 < len(shortened) < len(path)  # the wall forbids the straight line


def test_random_shortcuts_keep_the_path_valid_and_never_lengthen_it(toy):
    checker = Checker(toy, wall_with_gap(0.1))
    rng = np.random.default_rng(1)
    for seed in range(5):
        path = _wiggly_path_through_gap(rng)
        greedy = PathShortcutter(checker, rounds=0)(path, seed)
        shortcutter = PathShortcutter(checker, rounds=20)
        shortened = shortcutter(path, seed)
        assert shortcutter.verified
        assert validate_path(shortened, path[0], path[-1], checker, toy).valid
        np.testing.assert_array_equal(shortened[[0, -1]], path[[0, -1]])
        assert length(shortened) < length(greedy) - 1e-3  # the corner at the gap gets cut


def test_free_space_path_collapses_to_one_edge(toy):
    checker = Checker(toy, wall_with_gap(0.1))
    path = np.c_[np.linspace(0.2, 0.9, 30), np.linspace(-0.9, 0.9, 30) ** 3]
    shortened = PathShortcutter(checker)(path, seed=0)
    np.testing.assert_array_equal(shortened, path[[0, -1]])


def test_verification_flags_a_kept_edge_that_crosses_the_wall(toy):
    """A planner edge the greedy pass cannot replace is checked densely before the path is trusted."""
    checker = Checker(toy, wall_with_gap(0.1))
    through_wall = np.array([[-0.5, -0.5], [0.5, -0.5]])  # the wall spans x = 0 away from the gap
    assert not validate_path(through_wall, through_wall[0], through_wall[-1], checker, toy).valid
    verifying = PathShortcutter(checker, rounds=0)
    np.testing.assert_array_equal(verifying(through_wall, seed=0), through_wall)
    assert not verifying.verified and verifying.failure == (0, True)  # the input's edge, kept whole
    around = _wiggly_path_through_gap(np.random.default_rng(2))
    assert validate_path(around, around[0], around[-1], checker, toy).valid
    verifying(around, seed=0)
    assert verifying.verified
    unverified = PathShortcutter(checker, rounds=0, verify=False)
    unverified(around, seed=0)
    assert not unverified.verified  # nothing was checked, so nothing is claimed


def test_a_tree_edge_in_collision_ends_the_finish_without_a_second_pass(toy, monkeypatch):
    """An input edge the shortcuts keep fails verification once: no dense second pass (it would keep it
    too), and finish_path names the edge without re-validating the path."""
    from firewarp.planning import kernel_planner

    checker = Checker(toy, wall_with_gap(0.1))
    through_wall = np.array([[-0.5, -0.5], [0.3, -0.5], [0.5, -0.4]])  # the first edge crosses the wall
    assert checker.valid_states(through_wall).all()
    shortcutter = PathShortcutter(checker, rounds=0)
    shortcutter(through_wall, seed=0)
    once = shortcutter.checks
    assert not shortcutter.verified and shortcutter.failure == (0, True)
    monkeypatch.setattr(kernel_planner, "validate_path", lambda *a, **k: pytest.fail("validate_path ran"))
    path, reason = kernel_planner.finish_path(checker, through_wall.copy(), through_wall[0], through_wall[-1],
                                              shortcutter, seed=0)
    assert path is None and "an edge of the tree path" in reason
    assert shortcutter.checks == once  # the same single pass


def test_verification_checks_the_validators_configurations(toy):
    """Verified means `validate_path` passes: the kernel checks the edge at densify's points, not at a
    rounded-up count whose points can straddle a sub-centimetre collision the validator then finds."""
    checker = Checker(toy, wall_with_gap(0.1))
    rng = np.random.default_rng(3)
    for _ in range(10):
        edge = np.array([[0.2, -0.9], [0.2, -0.9]]) + np.c_[rng.uniform(0, 0.7, 2), rng.uniform(0, 1.8, 2)]
        configs, _, _ = densify(edge, toy.lever_arms())
        shortcutter = PathShortcutter(checker, rounds=0)
        shortcutter(edge, seed=0)
        assert shortcutter.verified
        assert shortcutter.checks == len(configs) - 1  # every point but the (trusted) start


def test_coarse_shortcut_is_verified_at_the_points_it_skipped(toy):
    """A shortcut tried coarsely (every 4th dense configuration and the far end) is verified at the
    others: each dense configuration is checked once, plus the one probe point tested before the edge."""
    checker = Checker(toy, wall_with_gap(0.1))
    rng = np.random.default_rng(4)
    for _ in range(5):  # free space right of the wall (random ends: no motion an exact multiple of 1 cm)
        path = np.array([[0.2, -0.9], [0.8, -0.2], [rng.uniform(0.3, 0.9), rng.uniform(0.2, 0.9)]])
        configs, _, _ = densify(path[[0, 2]], toy.lever_arms())
        assert len(configs) - 1 >= 8  # long enough to be tried at the coarse stride
        shortcutter = PathShortcutter(checker, rounds=0)
        np.testing.assert_array_equal(shortcutter(path, seed=0), path[[0, 2]])
        assert shortcutter.verified
        assert shortcutter.checks == (len(configs) - 1) + 1


def test_bad_path_shape_is_rejected(toy):
    with pytest.raises(ValueError, match="path must be"):
        PathShortcutter(Checker(toy, wall_with_gap()))(np.zeros((1, 2)), seed=0)


def test_fetch_greedy_matches_reference_and_rounds_stay_valid(shared_data):
    """The CPU SIMD edge checks on a real problem: a raw RRT-Connect path from bookshelf_small."""
    robot = RobotModel.fetch()
    problem = load_problem(list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")[0], robot)
    checker = Checker(robot, problem.scene)
    config = KernelPlannerConfig(range=1.0, dynamic_domain=True, balance=True, simplify=False)
    result = KernelPlanner(checker, config=config).solve(problem.start, problem.goal, time_limit=20)
    assert result.status is PlanStatus.EXACT_SOLUTION
    raw = result.path
    np.testing.assert_allclose(PathShortcutter(checker, rounds=0)(raw, seed=0), greedy_reference(checker, raw),
                               atol=1e-5)
    shortcutter = PathShortcutter(checker)
    shortened = shortcutter(raw, seed=3)
    assert shortcutter.verified == validate_path(shortened, problem.start, problem.goal, checker, robot).valid
    # Trying shortcuts coarsely first changes the cost, never the choice: any coarse acceptance that
    # the dense spacing would reject fails verification and the path is shortened again densely.
    np.testing.assert_array_equal(shortened, PathShortcutter(checker, verify=False)(raw, seed=3))
    assert length(shortened) < length(raw)
