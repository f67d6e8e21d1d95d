"""The Warp kernel planners: building blocks against numpy, and whole plans re-validated densely."""

from __future__ import annotations

import time

import numpy as np
import pytest
import warp as wp

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.kernels import planners, types
from firewarp.planning.kernel_planner import Algorithm, KernelPlanner, KernelPlannerConfig, plan_batch
from firewarp.planning.samplers import Experience, Sampler
from firewarp.planning.status import PlanStatus
from firewarp.planning.validate import validate_path
from firewarp.robot import RobotModel
from firewarp.scene import Scene

from toy import boxed_in, toy_robot, wall_with_gap


@wp.kernel
def nearest_and_steer_kernel(params: types.PlannerParams, trees: types.TreeArrays, max_len: float,
                             nearest_out: wp.array(dtype=wp.int32), dist_out: wp.array(dtype=float)):
    b = wp.tid()
    near = planners.nearest_node(params, trees, b, 0, 3 * b, 8)
    nearest_out[b] = near
    dist_out[b] = planners.steer(trees, near, 3 * b, 3 * b + 1, max_len, 8)


def test_nearest_neighbour_and_steering_match_numpy():
    rng = np.random.default_rng(0)
    batch, n, dof, max_len = 5, 50, 8, 0.7
    params = types.PlannerParams()
    params.max_nodes = n
    nodes = rng.normal(size=(2 * batch * n, dof)).astype(np.float32)
    work = rng.normal(size=(3 * batch, dof)).astype(np.float32)
    counts = rng.integers(1, n, size=(batch, 2)).astype(np.int32)
    trees = types.TreeArrays()
    trees.nodes = wp.array(nodes, dtype=float)
    trees.work = wp.array(work, dtype=float)
    trees.count = wp.array(counts, dtype=wp.int32)
    trees.nearest_d2 = wp.zeros(batch, dtype=float)
    nearest = wp.zeros(batch, dtype=wp.int32)
    dist = wp.zeros(batch, dtype=float)
    wp.launch(nearest_and_steer_kernel, dim=batch, inputs=[params, trees, max_len, nearest, dist])
    out = trees.work.numpy()
    for b in range(batch):
        rows = np.arange(2 * b * n, 2 * b * n + counts[b, 0])
        d = np.linalg.norm(nodes[rows] - work[3 * b], axis=1)
        expected = rows[np.argmin(d)]
        assert nearest.numpy()[b] == expected
        assert trees.nearest_d2.numpy()[b] == pytest.approx(d.min() ** 2, rel=1e-5)
        assert dist.numpy()[b] == pytest.approx(d.min(), rel=1e-5)
        step = work[3 * b] - nodes[expected]
        target = nodes[expected] + step * min(1.0, max_len / np.linalg.norm(step))
        np.testing.assert_allclose(out[3 * b + 1], target, rtol=1e-5, atol=1e-6)


@wp.kernel
def grow_and_query_kernel(params: types.PlannerParams, trees: types.TreeArrays, points: wp.array2d(dtype=float),
                          queries: wp.array2d(dtype=float), nearest_out: wp.array(dtype=wp.int32)):
    """Instance 0: insert `points` into tree 0 (BiEST bookkeeping on), then answer nearest queries."""
    for i in range(points.shape[0]):
        for j in range(8):
            trees.work[0, j] = points[i, j]
        row = planners.add_node(params, trees, 0, 0, 0, -1, 0.0, 8)
        planners.count_neighbors_and_update(params, trees, 0, 0, row, 0, 8)
    for q in range(queries.shape[0]):
        for j in range(8):
            trees.work[0, j] = queries[q, j]
        nearest_out[q] = planners.nearest_node(params, trees, 0, 0, 0, 8)


@pytest.mark.parametrize("simd_scan", [0, 1], ids=["kd-tree", "simd-scan"])
def test_nearest_and_neighbour_counts_match_numpy(simd_scan):
    """Both nearest-neighbour searches (kd-tree; the CPU's SIMD column scan) are exact."""
    rng = np.random.default_rng(1)
    n, dof = 3000, 8
    params = types.PlannerParams()
    params.max_nodes = n + 1
    params.neighbor_range = 1.2
    params.simd_scan = simd_scan
    trees = types.TreeArrays()
    rows = 2 * (n + 1)
    trees.nodes = wp.zeros((rows, dof), dtype=float)
    trees.parent, trees.node_value = wp.zeros(rows, dtype=wp.int32), wp.zeros(rows, dtype=float)
    trees.kd_left = wp.full(rows, -1, dtype=wp.int32)
    trees.kd_right = wp.full(rows, -1, dtype=wp.int32)
    trees.kd_dim = wp.zeros(rows, dtype=wp.int32)
    trees.kd_stack, trees.kd_bound = wp.zeros((1, 96), dtype=wp.int32), wp.zeros((1, 96), dtype=float)
    trees.kd_offset = wp.zeros((1, 96, dof), dtype=float)
    trees.node_columns = wp.zeros((2 * dof, -(-(n + 1) // 8) * 8), dtype=float)  # root column: zeros
    trees.count = wp.array(np.ones((1, 2), np.int32), dtype=wp.int32)  # the root (row 0) is all zeros
    trees.work = wp.zeros((3, dof), dtype=float)
    trees.nearest_d2 = wp.zeros(1, dtype=float)
    points = rng.uniform(-1, 1, size=(n, dof)).astype(np.float32)
    queries = rng.uniform(-1.2, 1.2, size=(500, dof)).astype(np.float32)
    nearest = wp.zeros(len(queries), dtype=wp.int32)
    wp.launch(grow_and_query_kernel, dim=1, inputs=[params, trees, wp.array(points, dtype=float),
                                                    wp.array(queries, dtype=float), nearest])
    all_nodes = np.vstack([np.zeros((1, dof), np.float32), points])
    d = np.linalg.norm(queries[:, None] - all_nodes[None], axis=2)
    np.testing.assert_array_equal(nearest.numpy(), d.argmin(axis=1))
    # Each node's neighbour count = nodes inserted after it within range + those before it.
    pair = np.linalg.norm(all_nodes[:, None] - all_nodes[None], axis=2) <= params.neighbor_range
    expected = pair.sum(1) - 1
    expected[0] = pair[0, 1:].sum()  # the root was never counted at insertion; later nodes count it
    np.testing.assert_array_equal(trees.node_value.numpy()[: n + 1].astype(int), expected)


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return toy_robot(tmp_path_factory.mktemp("toy"))


def test_edge_checks_match_dense_state_checks(toy):
    checker = Checker(toy, wall_with_gap(0.2))
    rng = np.random.default_rng(3)
    a, b = toy.sample_uniform(300, rng), toy.sample_uniform(300, rng)
    steps = checker.edge_steps(a, b)
    dense = np.array([checker.valid_states(a[i] + np.linspace(0, 1, steps[i] + 1)[:, None] * (b[i] - a[i])).all()
                      for i in range(len(a))])
    assert 0.1 < dense.mean() < 0.9  # both outcomes occur
    np.testing.assert_array_equal(checker.valid_edges(a, b), dense)


def _median_plan_time(checker, sampler, start, goal, seeds=20):
    """Median CPU time of the solves (the planner runs on this thread): other load does not count."""
    times = []
    for seed in range(seeds):
        planner = KernelPlanner(checker, sampler, KernelPlannerConfig(seed=seed, simplify=False)).setup()
        t0 = time.process_time()
        result = planner.solve(start, goal, time_limit=10)
        times.append(time.process_time() - t0)
        assert result.status is PlanStatus.EXACT_SOLUTION
        assert validate_path(result.path, start, goal, checker, checker.robot).valid
    return float(np.median(times))


def test_gmm_in_narrow_passage_beats_uniform(toy):
    checker = Checker(toy, wall_with_gap(0.045))  # 5 mm of free width for a 2 cm sphere
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    uniform = _median_plan_time(checker, Sampler.uniform(2), start, goal)
    gmm = _median_plan_time(checker, Sampler.gmm([[0.0, 0.5]], sigma2=0.001), start, goal)
    assert gmm * 5 <= uniform, f"GMM median {gmm * 1e3:.1f} ms vs uniform {uniform * 1e3:.1f} ms"


def test_goal_on_a_joint_limit_is_a_valid_root():
    """A goal exactly on a limit (prepare_state clamps to it): start + (goal - start) rounds an ulp past
    wrist_flex's lower limit in float32, so checking the roots as the edge start -> goal called it invalid."""
    robot = RobotModel.fetch()
    start = np.array([0.1, 1.32, 1.4, -0.2, 1.72, 0.0, 1.66, 0.0])
    goal = np.array([0.1397, 0.2603, 0.5946, 0.3194, -1.24, 2.8132, robot.lower[6], 2.9873])
    s32, g32 = start.astype(np.float32), goal.astype(np.float32)
    assert (s32 + (g32 - s32))[6] < np.float32(robot.lower[6])  # the rounding this guards against
    checker = Checker(robot, Scene())
    result = KernelPlanner(checker).solve(start, goal, time_limit=10)
    assert result.status is PlanStatus.EXACT_SOLUTION
    # Edge checks end at b itself too (SIMD and scalar interpolation): the edge's far end is valid.
    assert checker.valid_edges(start[None], goal[None], steps=np.array([1]))[0]


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_time_limit_is_honoured(toy, algorithm):
    checker = Checker(toy, boxed_in(center=(0.6, 0.0)))
    planner = KernelPlanner(checker, config=KernelPlannerConfig(algorithm=algorithm)).setup()
    t0 = time.perf_counter()
    result = planner.solve([-0.8, -0.8], [0.6, 0.0], time_limit=0.5)
    assert result.status is PlanStatus.TIMEOUT
    assert time.perf_counter() - t0 < 0.6


def test_invalid_endpoints_are_reported_not_planned(toy):
    checker = Checker(toy, wall_with_gap(0.2))
    planner = KernelPlanner(checker)
    bad = planner.solve([0.0, -0.5], [0.8, 0.8], time_limit=1)
    assert bad.status is PlanStatus.INVALID_START and "body-wall_low" in bad.reason
    assert planner.solve([-0.8, 0.8], [0.0, -0.5], time_limit=1).status is PlanStatus.INVALID_GOAL
    limit = planner.solve([-0.8, 0.8], [0.8, 1.5], time_limit=1)
    assert limit.status is PlanStatus.INVALID_GOAL and "y" in limit.reason[0]
    not_a_number = planner.solve([-0.8, float("nan")], [0.8, 0.8], time_limit=1)
    assert not_a_number.status is PlanStatus.INVALID_START and "non-finite" in not_a_number.reason[0]


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_toy_plans_are_valid_and_counted(toy, algorithm):
    checker = Checker(toy, wall_with_gap(0.1))
    config = KernelPlannerConfig(algorithm=algorithm, instances=3, seed=5)
    result = KernelPlanner(checker, Sampler.gmm([[0.0, 0.5]], sigma2=0.01), config).solve(
        [-0.8, -0.8], [0.8, -0.8], time_limit=5)
    assert result.status is PlanStatus.EXACT_SOLUTION
    assert validate_path(result.path, [-0.8, -0.8], [0.8, -0.8], checker, toy).valid
    stats = result.stats
    assert stats.iterations > 0 and stats.checks > 0
    assert stats.mixture_samples > 0 and stats.uniform_samples > 0


@pytest.mark.parametrize("algorithm,set_name", [(Algorithm.RRT_CONNECT, "bookshelf_small"),
                                                (Algorithm.BIEST, "table_under_pick")])
def test_mbm_problems_solve_and_revalidate(shared_data, algorithm, set_name):
    robot = RobotModel.fetch()
    files = list_problems(shared_data / "mbm" / "problems" / set_name)[:3]
    config = KernelPlannerConfig(algorithm=algorithm, range=1.0, dynamic_domain=algorithm is Algorithm.RRT_CONNECT,
                                 balance=algorithm is Algorithm.RRT_CONNECT)
    for f in files:
        problem = load_problem(f, robot)
        checker = Checker(robot, problem.scene)
        result = KernelPlanner(checker, config=config).solve(problem.start, problem.goal, time_limit=20)
        assert result.status is PlanStatus.EXACT_SOLUTION, (f.id, result.reason)
        assert validate_path(result.path, problem.start, problem.goal, checker, robot).valid


def test_batched_planning_solves_every_problem(toy):
    checkers = [Checker(toy, wall_with_gap(gap)) for gap in (0.1, 0.15, 0.2)]
    starts = [[-0.8, -0.8], [-0.8, 0.9], [-0.5, -0.2]]
    goals = [[0.8, -0.8], [0.7, 0.9], [0.9, 0.0]]
    config = KernelPlannerConfig(instances=2, seed=1)
    results, timing = plan_batch(toy, checkers, starts, goals, config=config, time_limit=10)
    assert timing["search_s"] <= timing["total_s"]
    for checker, result, s, g in zip(checkers, results, starts, goals):
        assert result.status is PlanStatus.EXACT_SOLUTION
        assert validate_path(result.path, s, g, checker, toy).valid


def _raw_plan(checker, start, goal, **config):
    config = KernelPlannerConfig(simplify=False, **config)
    result = KernelPlanner(checker, config=config).solve(start, goal, time_limit=20)
    assert result.status is PlanStatus.EXACT_SOLUTION
    return result


@pytest.mark.parametrize("dynamic_domain", [False, True], ids=["plain", "dynamic-domain"])
def test_cooperative_kernel_with_one_lane_takes_the_same_steps(toy, dynamic_domain):
    """The warp-per-tree-pair kernel, run on the CPU with one lane, makes the thread kernel's choices:
    same random stream, nearest neighbours, edge-check order and tree growth."""
    checker = Checker(toy, wall_with_gap(0.1))
    for seed in range(3):
        settings = dict(seed=seed, dynamic_domain=dynamic_domain, balance=dynamic_domain)
        thread = _raw_plan(checker, [-0.8, -0.8], [0.8, -0.8], **settings)
        lanes = _raw_plan(checker, [-0.8, -0.8], [0.8, -0.8], cooperative=True, **settings)
        np.testing.assert_array_equal(lanes.path, thread.path)
        # (collision-check counts differ: the CPU SIMD path checks an edge 8 configurations at a time)
        for key in ("iterations", "tree_sizes", "uniform_samples"):
            assert getattr(lanes.stats, key) == getattr(thread.stats, key), key


@pytest.mark.parametrize("set_name,problem_id,range_", [("table_under_pick", 1, 1.0), ("bookshelf_thin", 4, None)],
                         ids=["table", "thin-with-retreats"])
def test_cooperative_kernel_matches_on_a_fetch_problem(shared_data, set_name, problem_id, range_):
    robot = RobotModel.fetch()
    files = {f.id: f for f in list_problems(shared_data / "mbm" / "problems" / set_name)}
    problem = load_problem(files[problem_id], robot)
    checker = Checker(robot, problem.scene)
    settings = dict(range=range_, dynamic_domain=True, balance=True)
    thread = _raw_plan(checker, problem.start, problem.goal, **settings)
    lanes = _raw_plan(checker, problem.start, problem.goal, cooperative=True, **settings)
    np.testing.assert_allclose(lanes.path, thread.path)
    assert lanes.stats.iterations == thread.stats.iterations


def test_retreat_frees_a_goal_tree_stalled_in_a_thin_shelf(shared_data):
    """bookshelf_thin 4: every 2.65 rad (and, once the domain shrinks, 1 rad) step from the goal
    collides; with balanced trees the goal tree (a few nodes) is grown forever. Shorter retries escape."""
    robot = RobotModel.fetch()
    files = {f.id: f for f in list_problems(shared_data / "mbm" / "problems" / "bookshelf_thin")}
    problem = load_problem(files[4], robot)
    checker = Checker(robot, problem.scene)
    settings = dict(dynamic_domain=True, balance=True, seed=0, simplify=False)
    stalled = KernelPlanner(checker, config=KernelPlannerConfig(retreat=0.0, **settings)).solve(
        problem.start, problem.goal, time_limit=0.5)
    assert stalled.status is PlanStatus.TIMEOUT and stalled.stats.iterations > 100_000
    assert stalled.stats.tree_sizes[1] <= 8  # (how many of the rare sub-step escapes land depends on the clock)
    freed = KernelPlanner(checker, config=KernelPlannerConfig(**settings)).solve(problem.start, problem.goal,
                                                                                  time_limit=10)
    assert freed.status is PlanStatus.EXACT_SOLUTION
    assert validate_path(freed.path, problem.start, problem.goal, checker, robot).valid


def test_cooperative_kernel_is_rrt_connect_only(toy):
    with pytest.raises(ValueError, match="RRT-Connect only"):
        KernelPlanner(Checker(toy, wall_with_gap()), config=KernelPlannerConfig(
            algorithm=Algorithm.BIEST, cooperative=True)).setup()


def test_kernel_planner_runs_as_an_ompl_planner(toy):
    from ompl import geometric as og

    from firewarp.planning.ompl_kernel import KernelOMPLPlanner, space_information

    checker = Checker(toy, wall_with_gap(0.1))
    si = space_information(toy, checker)
    setup = og.SimpleSetup(si)
    start, goal = si.allocState(), si.allocState()
    for i, (s, g) in enumerate(zip([-0.8, -0.8], [0.8, -0.8])):
        start[i], goal[i] = s, g
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(KernelOMPLPlanner(si, KernelPlanner(checker, config=KernelPlannerConfig(seed=2))))
    assert setup.solve(5.0).asString() == "Exact solution"
    path = setup.getSolutionPath()
    waypoints = np.array([[path.getState(k)[i] for i in range(2)] for k in range(path.getStateCount())])
    assert validate_path(waypoints, [-0.8, -0.8], [0.8, -0.8], checker, toy).valid


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_samplers_written_in_place_plan_as_freshly_uploaded_ones(toy, algorithm):
    """set_sampler writes a GMM (and back to uniform) into the planner's arrays without a new upload;
    the planner then takes exactly the steps of a planner built with that sampler (BiEST also reads
    the centres' column layout)."""
    checker = Checker(toy, wall_with_gap(0.045 if algorithm is Algorithm.RRT_CONNECT else 0.15))  # BiEST: quicker
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    gmm, other = Sampler.gmm([[0.0, 0.5], [0.1, 0.4]], sigma2=0.001), Sampler.gmm([[0.0, 0.5]], sigma2=0.002)
    config = KernelPlannerConfig(algorithm=algorithm, seed=5, simplify=False)
    reused = KernelPlanner(checker, Sampler.gmm([[0.3, 0.3]], sigma2=0.001), config).setup()
    arrays = reused._engine.sampler_arrays
    for sampler in (Sampler.uniform(2), gmm, Sampler.uniform(2), gmm):
        reused.set_sampler(sampler)
        assert reused._engine.sampler_arrays is arrays  # in place: same mixture settings, room to spare
        fresh = KernelPlanner(checker, sampler, config).setup()
        a = reused.solve(start, goal, time_limit=10)
        b = fresh.solve(start, goal, time_limit=10)
        reused.clear()
        assert a.status is b.status is PlanStatus.EXACT_SOLUTION
        assert a.stats.iterations == b.stats.iterations and a.stats.mixture_samples == b.stats.mixture_samples
        np.testing.assert_array_equal(a.path, b.path)
        assert (a.stats.mixture_samples > 0) == (not sampler.is_uniform)
    reused.set_sampler(other)  # another sigma^2: new arrays, the old ones' host views let go
    assert reused._engine.sampler_arrays is not arrays and id(arrays.centers) not in reused._engine._views
    arrays = reused._engine.sampler_arrays
    reused.set_sampler(Sampler.gmm([[0.0, 0.5]], sigma2=0.002, wide=0.5))  # another wide share: new arrays too
    assert reused._engine.sampler_arrays is not arrays and reused._engine.sampler_arrays.wide == 0.5


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_one_tree_pair_on_scalars_takes_the_array_paths_steps(toy, algorithm):
    """KernelPlanner's scalar bookkeeping for one tree pair on the CPU (`_Engine._single`) gives the
    array path's result: the same path, counters and chunks, with a sampler installed mid-query and
    with an endpoint in collision."""
    checker = Checker(toy, wall_with_gap(0.06))
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    gmm = Sampler.gmm([[0.0, 0.5]], sigma2=0.002)
    outcomes = []
    for single in (True, False):
        planner = KernelPlanner(checker, Sampler.uniform(2), KernelPlannerConfig(algorithm=algorithm, seed=4)).setup()
        assert planner._engine._single
        planner._engine._single = single
        polls = []
        pending = lambda: (polls.append(1), gmm if len(polls) >= 2 else None)[1]  # noqa: E731
        r = planner.solve(start, goal, time_limit=10, pending_sampler=pending)
        bad = planner.solve([0.0, -0.2], goal, time_limit=1)  # (the wall's middle)
        s = r.stats
        outcomes.append((r.status, r.path.tolist(), s.iterations, s.checks, s.mixture_samples, s.tree_sizes,
                         s.iterations_before_sampler, len(polls), bad.status))
    assert outcomes[0][0] is PlanStatus.EXACT_SOLUTION and outcomes[0][-1] is PlanStatus.INVALID_START
    assert outcomes[0] == outcomes[1]


def test_a_pending_sampler_is_installed_between_chunks(toy):
    checker = Checker(toy, wall_with_gap(0.045))
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    gmm = Sampler.gmm([[0.0, 0.5]], sigma2=0.001)
    polls = []

    def pending():  # ready at the third chunk, as a retrieval running on another thread would be
        polls.append(1)
        return gmm if len(polls) >= 3 else None

    planner = KernelPlanner(checker, Sampler.uniform(2), KernelPlannerConfig(seed=2, simplify=False))
    result = planner.solve(start, goal, time_limit=10, pending_sampler=pending)
    assert result.status is PlanStatus.EXACT_SOLUTION
    assert len(polls) == 3 and planner.sampler is gmm  # polled until ready, then no more
    assert 0 < result.stats.iterations_before_sampler < result.stats.iterations
    assert result.stats.mixture_samples > 0 and result.stats.sampler_installed_s <= result.time_s
    assert validate_path(result.path, start, goal, checker, toy).valid

    def failing():
        raise RuntimeError("retrieval failed")

    with pytest.raises(RuntimeError, match="retrieval failed"):
        KernelPlanner(checker, Sampler.uniform(2)).solve(start, goal, time_limit=10, pending_sampler=failing)


def test_ranges_and_states_of_the_wrong_kind_are_value_errors():
    from firewarp.planning.factory import resolve_range

    for bad in (-1.0, 0.0, float("nan"), float("inf"), "-2", "wide"):
        with pytest.raises(ValueError, match="range must be"):
            resolve_range(bad, "rrtc")
    assert resolve_range(1.5, "rrtc") == 1.5 and resolve_range(None, "rrtc") is None
    with pytest.raises(ValueError, match="state has 1 value"):
        RobotModel.fetch().prepare_state(0.5)


def test_samplers_and_batches_of_the_wrong_shape_are_value_errors():
    from firewarp.collision import Checker
    from firewarp.planning.kernel_planner import KernelPlanner, plan_batch
    from firewarp.planning.samplers import Sampler
    from firewarp.scene import Scene

    robot = RobotModel.fetch()
    checker = Checker(robot, Scene([]), device="cpu")
    with pytest.raises(ValueError, match="7-joint centres; the robot plans 8 joints"):
        KernelPlanner(checker).setup().set_sampler(Sampler.gmm(np.zeros((5, 7))))
    q = np.zeros((1, robot.dof))
    with pytest.raises(ValueError, match="1 checkers but 1 starts, 2 goals"):
        plan_batch(robot, [checker], q, np.zeros((2, robot.dof)))
    with pytest.raises(ValueError, match="at least one problem"):
        plan_batch(robot, [], q[:0], q[:0])


def test_a_concurrently_installed_sampler_lasts_one_query():
    from firewarp.collision import Checker
    from firewarp.planning.kernel_planner import KernelPlanner
    from firewarp.planning.samplers import Sampler
    from firewarp.scene import Scene

    robot = RobotModel.fetch()
    planner = KernelPlanner(Checker(robot, Scene([]), device="cpu")).setup()
    start = (robot.lower + robot.upper) / 2
    goal = np.clip(start + 0.4, robot.lower, robot.upper)
    retrieved = Sampler.gmm(np.stack([start, goal]), mix=0.5)
    first = planner.solve(start, goal, 5.0, pending_sampler=lambda: retrieved)
    assert first.solved and first.stats.sampler_installed_s is not None and planner.sampler is retrieved
    assert planner.solve(start, goal, 5.0).solved and planner.sampler.is_uniform  # not inherited
    planner.set_sampler(retrieved)  # chosen by the caller: kept
    planner.solve(start, goal, 5.0, pending_sampler=lambda: Sampler.uniform(robot.dof))
    assert planner.solve(start, goal, 5.0).solved and planner.sampler is retrieved


def _connect_config(**settings) -> KernelPlannerConfig:
    return KernelPlannerConfig(experience=Experience.CONNECT, simplify=False, **settings)


@pytest.mark.parametrize("dynamic_domain", [False, True], ids=["plain", "dynamic-domain"])
def test_connect_experience_solves_and_the_lanes_kernel_takes_the_same_steps(toy, dynamic_domain):
    """Experience.CONNECT through a 5 mm gap (the mixture at the gap): exact, valid paths; the
    one-lane cooperative kernel grows the goal tree towards mixture samples as the thread kernel does."""
    checker = Checker(toy, wall_with_gap(0.045))
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    sampler = Sampler.gmm([[0.0, 0.5], [0.1, 0.5], [-0.9, 0.9]], sigma2=0.001, mix=0.8)
    for seed in range(3):
        settings = dict(seed=seed, dynamic_domain=dynamic_domain, balance=dynamic_domain)
        thread = KernelPlanner(checker, sampler, _connect_config(**settings)).solve(start, goal, time_limit=20)
        lanes = KernelPlanner(checker, sampler, _connect_config(cooperative=True, **settings)).solve(
            start, goal, time_limit=20)
        for result in (thread, lanes):
            assert result.status is PlanStatus.EXACT_SOLUTION and result.stats.mixture_samples > 0
            assert validate_path(result.path, start, goal, checker, toy).valid
        np.testing.assert_array_equal(lanes.path, thread.path)
        for key in ("iterations", "tree_sizes", "mixture_samples", "uniform_samples"):
            assert getattr(lanes.stats, key) == getattr(thread.stats, key), key


def test_connect_experience_samples_the_mixture_in_the_goal_tree_only(toy):
    """Plain RRT-Connect alternates the trees, one sample each: with lambda 1 the start tree's
    samples (even iterations) are all uniform and the goal tree's all from the mixture."""
    checker = Checker(toy, wall_with_gap(0.045))
    start, goal = np.array([-0.8, -0.8]), np.array([0.8, -0.8])
    sampler = Sampler.gmm([[0.0, 0.5]], sigma2=0.001, mix=1.0)
    for experience in Experience:
        config = KernelPlannerConfig(experience=experience, seed=1, simplify=False)
        result = KernelPlanner(checker, sampler, config).solve(start, goal, time_limit=20)
        assert result.status is PlanStatus.EXACT_SOLUTION
        n = result.stats.iterations
        if experience is Experience.GMM:
            assert (result.stats.mixture_samples, result.stats.uniform_samples) == (n, 0)
        else:
            assert (result.stats.mixture_samples, result.stats.uniform_samples) == (n // 2, n - n // 2)


@pytest.mark.parametrize("cooperative", [False, True], ids=["thread", "lanes"])
def test_connect_experience_selects_the_components_nearest_the_goal(toy, cooperative):
    """The kernel's selection (per query, at the first launch) is numpy's nearest centres; a sampler
    written in place mid-query is selected from afresh; fewer centres than components: all of them."""
    rng = np.random.default_rng(7)
    centers = rng.uniform(-1, 1, (50, 2))
    goal = np.array([0.8, -0.8])
    checker = Checker(toy, wall_with_gap(0.3))
    planner = KernelPlanner(checker, Sampler.gmm(centers, sigma2=0.01, mix=0.8),
                            _connect_config(experience_components=5, seed=3, cooperative=cooperative)).setup()
    assert planner.solve([-0.8, -0.8], goal, time_limit=10).status is PlanStatus.EXACT_SOLUTION
    trees = planner._engine.trees

    def selected():
        count = int(trees.component_count.numpy()[0])
        return count, set(trees.component.numpy()[0, :count].tolist())

    nearest = np.argsort(np.linalg.norm(centers - goal, axis=1))
    assert selected() == (5, set(nearest[:5].tolist()))
    others = rng.uniform(-1, 1, (3, 2))
    planner.set_sampler(Sampler.gmm(others, sigma2=0.01, mix=0.8))
    assert int(trees.component_count.numpy()[0]) == -1  # the old selection is void
    assert planner.solve([-0.8, -0.8], goal, time_limit=10).status is PlanStatus.EXACT_SOLUTION
    assert selected() == (3, {0, 1, 2})


def test_connect_experience_on_a_fetch_shelf_and_in_batches(shared_data):
    """A bookshelf goal with the waypoints of an earlier solution (critical samples of a solved
    problem) as experience: solved, densely valid; plan_batch selects per problem."""
    robot = RobotModel.fetch()
    files = {f.id: f for f in list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")}
    problem = load_problem(files[3], robot)
    checker = Checker(robot, problem.scene)
    settings = dict(range=1.0, dynamic_domain=True, balance=True)
    earlier = KernelPlanner(checker, config=KernelPlannerConfig(seed=9, simplify=False, **settings)).solve(
        problem.start, problem.goal, time_limit=20)
    experience = Sampler.gmm(earlier.path[1:-1], mix=0.8)
    config = KernelPlannerConfig(experience=Experience.CONNECT, **settings)
    result = KernelPlanner(checker, experience, config).solve(problem.start, problem.goal, time_limit=20)
    assert result.status is PlanStatus.EXACT_SOLUTION and result.stats.mixture_samples > 0
    assert validate_path(result.path, problem.start, problem.goal, checker, robot).valid
    results, _ = plan_batch(robot, [checker, checker], [problem.start] * 2, [problem.goal] * 2,
                            [experience, experience], config, time_limit=20)
    for r in results:
        assert r.status is PlanStatus.EXACT_SOLUTION
        assert validate_path(r.path, problem.start, problem.goal, checker, robot).valid


def test_connect_experience_is_rrt_connect_only_and_defaults_lambda():
    from firewarp.query import SamplerSpec, sampler_label

    with pytest.raises(ValueError, match="RRT-Connect's"):
        KernelPlannerConfig(algorithm=Algorithm.BIEST, experience=Experience.CONNECT)
    with pytest.raises(ValueError, match="at least 1"):
        KernelPlannerConfig(experience=Experience.CONNECT, experience_components=0)
    assert KernelPlannerConfig.from_dict({"experience": "connect"}).experience is Experience.CONNECT
    spec = SamplerSpec("static", "db.npz")
    assert spec.retrieval_config().mix == 0.5 and spec.retrieval_config(Experience.CONNECT).mix == 0.8
    assert SamplerSpec("static", "db.npz", mix=0.3).retrieval_config(Experience.CONNECT).mix == 0.3
    assert sampler_label("fire", Experience.CONNECT) == "fire-connect" and sampler_label("fire") == "fire"
    assert sampler_label("uniform", Experience.CONNECT) == "uniform"
