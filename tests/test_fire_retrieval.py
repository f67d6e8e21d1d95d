"""FIRE retrieval and the FLAME / STATIC / uniform samplers (make_sampler)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.fire.database import FireDatabase
from firewarp.fire.encoder import FireEncoder, save_model
from firewarp.fire.mining import MiningConfig, process_experience
from firewarp.fire.primitives import code_bits, decompose
from firewarp.fire.retrieval import RetrievalConfig, make_sampler
from firewarp.robot import RobotModel
from firewarp.scene import Primitive, Scene


@pytest.fixture(scope="module")
def setup(shared_data, tmp_path_factory):
    robot = RobotModel.fetch()
    files = list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")[:3]
    problems = [load_problem(f, robot) for f in files]
    db = FireDatabase(dof=8, num_projections=10, side=0.08)
    cfg = MiningConfig(target_samples=20)
    for p in problems:
        checker = Checker(robot, p.scene, device="cpu")
        path = np.stack([p.start, 0.3 * p.start + 0.7 * p.goal, p.goal])
        out = process_experience(checker, p.start, p.goal, path, cfg, np.random.default_rng(p.id))
        db.add_problem(p.id, str(p.files.scene), out["target"], out["target_is_goal"], out["samples"], out["entries"],
                       critical=out["critical"])
    d = tmp_path_factory.mktemp("fire")
    db.save(d / "db.npz")
    torch.manual_seed(0)
    model = FireEncoder()
    model.set_normalization(db.entry_features())
    save_model(d / "model.pt", model, {"radius": 0.1})
    return robot, problems, db, d / "db.npz", d / "model.pt", model


@pytest.fixture(scope="module")
def flame_path(setup, tmp_path_factory):
    """FLAME's database (`mine --flame`) of the same problems and paths."""
    from firewarp.fire.flame import FlameConfig, flame_experience, new_flame_database

    robot, problems = setup[0], setup[1]
    db = new_flame_database(robot)
    db.meta["flame"] = FlameConfig().meta()
    for p in problems:
        checker = Checker(robot, p.scene, device="cpu")
        path = np.stack([p.start, 0.3 * p.start + 0.7 * p.goal, p.goal])
        out = flame_experience(checker, p.start, p.goal, path, FlameConfig(), np.random.default_rng(p.id))
        db.add_problem(p.id, str(p.files.scene), p.goal, True, out["samples"], out["entries"])
    path = tmp_path_factory.mktemp("flame") / "flame.npz"
    db.save(path)
    return path


def test_uniform_and_static(setup):
    robot, problems, db, db_path, _, _ = setup
    p = problems[0]
    checker = Checker(robot, p.scene, device="cpu")
    r = make_sampler("uniform", p.scene, p.start, p.goal, checker, None, None)
    assert r.sampler.is_uniform and r.time_s == 0.0 and r.fallback_uniform
    r = make_sampler("static", p.scene, p.start, p.goal, checker, db_path, None)
    sampler, t = r.sampler, r.time_s
    expected = db.samples[np.unique(db.entry_sample[db.retrieval_entries])]  # no mining-only path samples
    assert db.sample_critical[db.entry_sample].sum() < db.num_entries
    np.testing.assert_array_equal(sampler.centers, expected)
    assert sampler.sigma2 == 0.2 and sampler.mix == 0.5 and t >= 0
    # Another mixture over the same retrieval: the retriever is shared, not loaded again.
    again = make_sampler("static", p.scene, p.start, p.goal, checker, db_path, None,
                         RetrievalConfig.with_mixture(mix=0.9, sigma2=0.1))
    tuned = again.sampler
    np.testing.assert_array_equal(tuned.centers, expected)
    assert (tuned.mix, tuned.sigma2, again.setup_s) == (0.9, 0.1, 0.0)
    assert again.stats.gmm_components == len(expected) and not again.fallback_uniform
    # The same mixture again: the sampler made for the first query (one per sigma^2 and lambda), not a new one.
    assert make_sampler("static", p.scene, p.start, p.goal, checker, db_path, None).sampler is sampler
    assert make_sampler("static", p.scene, p.start, p.goal, checker, db_path, None,
                        RetrievalConfig.with_mixture(mix=0.9, sigma2=0.1)).sampler is tuned is not sampler
    with pytest.raises(ValueError, match="mix"):
        RetrievalConfig(mix=1.5)
    with pytest.raises(ValueError):
        make_sampler("nope", p.scene, p.start, p.goal, checker, db_path, None)


def test_flame_retrieves_the_same_grids_within_pyres_radius(setup, flame_path):
    """FLAME (pyre's nearestR): a database grid with the same occupancy code whose centre is within
    0.2 m of one of the workspace's grids; FIRE's Alg. 1 database is refused."""
    from firewarp.fire.flame import FLAME_MATCH_RADIUS

    robot, problems, _, db_path, _, _ = setup
    db = FireDatabase.load(flame_path)
    p = problems[1]
    checker = Checker(robot, p.scene, device="cpu")
    sampler = make_sampler("flame", p.scene, p.start, p.goal, checker, flame_path, None).sampler
    grids = decompose(checker.occupancy)
    near = np.linalg.norm(grids.centers[:, None] - db.entry_center[None], axis=2) <= FLAME_MATCH_RADIUS + 1e-9
    hit = np.nonzero(near & (grids.codes[:, None] == db.entry_code[None]))[1]
    expected = db.samples[np.unique(db.entry_sample[hit])]
    assert len(expected) > 0  # the problem's own experiences are in the database
    np.testing.assert_array_equal(sampler.centers, expected)
    # An empty workspace has no local grids: nothing retrieved, uniform sampling.
    empty = Scene(primitives=[])
    r = make_sampler("flame", empty, p.start, p.goal, Checker(robot, empty, device="cpu"), flame_path, None)
    assert r.sampler.is_uniform and r.stats.gmm_components == 0 and r.fallback_uniform
    with pytest.raises(ValueError, match="mine DIRECTORY --out FILE --flame"):
        make_sampler("flame", p.scene, p.start, p.goal, checker, db_path, None)


def test_fire_retrieves_the_latent_radius_neighbours(setup):
    robot, problems, db, db_path, model_path, model = setup
    p = problems[2]
    checker = Checker(robot, p.scene, device="cpu")
    r = make_sampler("fire", p.scene, p.start, p.goal, checker, db_path, model_path)
    sampler = r.sampler
    assert 0 < r.time_s < 1.0
    # Reference: the new problem's primitives in numpy, squared latent distance < R.
    grids = decompose(checker.occupancy)
    index = [robot.link_names.index(n) for n in robot.projection_links]
    rows, nearest = [], []
    for target in (p.start, p.goal):
        pts = robot._link_frames_at(target)[index, :3, 3]
        xp = np.linalg.norm(grids.centers[:, None] - pts[None], axis=2)
        nearest.append(xp.min(1))
        rows.append(np.concatenate([code_bits(grids.codes), grids.centers, np.tile(target, (len(grids), 1)), xp], 1))
    zq = model.embed(np.concatenate(rows).astype(np.float32))
    usable = db.retrieval_entries  # not the mining-only path samples
    zdb = model.embed(db.entry_features(usable))
    d2 = ((zq[:, None, :] - zdb[None, :, :]) ** 2).sum(-1)
    hit = np.unique(db.entry_sample[usable][np.nonzero(d2 < 0.1)[1]])
    assert r.stats.query_primitives == 2 * len(grids)
    if len(hit):
        np.testing.assert_array_equal(sampler.centers, db.samples[hit])
        assert sampler.name == "fire"
    else:
        assert sampler.is_uniform
    # goal_only (CONNECT's default): the goal's primitives alone, the second half of the reference's rows.
    goal = make_sampler("fire", p.scene, p.start, p.goal, checker, db_path, model_path,
                        RetrievalConfig(goal_only=True))
    hit = np.unique(db.entry_sample[usable][np.nonzero(d2[len(grids):] < 0.1)[1]])
    assert goal.stats.query_primitives == len(grids) and goal.sampler.is_uniform == (len(hit) == 0)
    if len(hit):
        np.testing.assert_array_equal(goal.sampler.centers, db.samples[hit])
    # near (CONNECT's): the goal's primitives of the grids within 0.25 m of its projection points alone.
    keep = nearest[1] <= 0.25
    close = make_sampler("fire", p.scene, p.start, p.goal, checker, db_path, model_path,
                         RetrievalConfig(goal_only=True, near=0.25))
    hit = np.unique(db.entry_sample[usable][np.nonzero(d2[len(grids):][keep] < 0.1)[1]])
    assert 0 < close.stats.query_primitives == keep.sum() < len(grids)
    assert close.sampler.is_uniform == (len(hit) == 0)
    if len(hit):
        np.testing.assert_array_equal(close.sampler.centers, db.samples[hit])
    # A checker that has not built its workspace: the blocks around the goal alone are voxelised (the
    # query's occupancy, reported apart), and the same samples come back.
    fresh = Checker(robot, p.scene, device="cpu")
    region = make_sampler("fire", p.scene, p.start, p.goal, fresh, db_path, model_path,
                          RetrievalConfig(goal_only=True, near=0.25))
    assert fresh.packed_occupancy_if_built is None and region.occupancy_s > 0 and region.stats.occupancy_s > 0
    assert region.stats.query_primitives == close.stats.query_primitives
    np.testing.assert_array_equal(region.sampler.centers, close.sampler.centers)
    with pytest.raises(ValueError, match="positive distance"):
        RetrievalConfig(near=0.0)
    assert RetrievalConfig(near=float("inf")).near is None  # no limit: every grid, the paper's
    from firewarp.query import Experience, SamplerSpec

    spec = SamplerSpec("fire", str(db_path), str(model_path))
    assert spec.retrieval_config(Experience.CONNECT).goal_only and not spec.retrieval_config().goal_only
    assert not SamplerSpec("fire", targets="both").retrieval_config(Experience.CONNECT).goal_only
    with pytest.raises(ValueError, match="query targets"):
        SamplerSpec("fire", targets="start")
    # The problem's own primitives are in the database: FIRE must retrieve at least those.
    own = make_sampler("fire", problems[0].scene, problems[0].start, problems[0].goal,
                       Checker(robot, problems[0].scene, device="cpu"), db_path, model_path).sampler
    assert not own.is_uniform


def brute_union(z, zq, r2):
    """Rows of z within squared distance r2 of any row of zq, exhaustively."""
    d2 = ((np.asarray(zq, np.float32)[:, None, :] - np.asarray(z, np.float32)[None]) ** 2).sum(-1)
    return np.flatnonzero((d2 < r2).any(0))


def test_radius_union_matches_brute_force(setup):
    from firewarp.fire.retrieval import FireRetriever

    _, _, db, db_path, model_path, _ = setup
    retriever = FireRetriever.from_files(db_path, model_path)
    z = retriever.z
    rng = np.random.default_rng(0)
    zq = z[rng.integers(0, len(z), 3)] + rng.normal(0, 0.3 * z.std(), (3, z.shape[1]))
    r2 = float(np.quantile(((zq[:, None] - z[None]) ** 2).sum(-1), 0.3))  # the database's few primitives: some in
    expected = brute_union(z, zq, r2)
    assert 0 < len(expected) < len(z)
    np.testing.assert_array_equal(retriever.radius_union(zq, np.sqrt(r2)), expected)


def test_prepare_leaves_the_first_query_nothing_to_record(setup):
    """`prepare` (untimed) runs one retrieval in a scene of its own, once per robot and device: the recorded
    launches a query uses exist before the first timed one, and its answer is the same as without it."""
    from firewarp.fire.retrieval import FireRetriever, RetrievalConfig

    robot, problems, _, db_path, model_path, _ = setup
    p = problems[0]
    config = RetrievalConfig(goal_only=True, near=0.2)
    cold, warm = (FireRetriever.from_files(db_path, model_path, config) for _ in range(2))
    warm.prepare(Checker(robot, p.scene, device="cpu"))
    assert not cold._goal_blocks and [b.retrieve is not None for _, b in warm._goal_blocks.values()] == [True]
    assert warm._fused is not None and cold._fused is None  # (the steps' launches too)
    a, _ = cold.retrieve(Checker(robot, p.scene, device="cpu"), p.start, p.goal)
    b, _ = warm.retrieve(Checker(robot, p.scene, device="cpu"), p.start, p.goal)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("goal_only", [True, False])
def test_one_launch_near_query_matches_its_three_steps(setup, goal_only):
    """A near query's grids, code rows and embedding in one launch (`_near_embed`) write the query rows the
    three launches write (`_near_workspace`, then `embed_queries`), over several scenes; where the code
    table could pass its limit it declines (None) and the three steps, which can start it afresh, run."""
    from firewarp.fire.retrieval import FireRetriever, RetrievalConfig

    robot, problems, _, db_path, model_path, _ = setup
    config = RetrievalConfig(goal_only=goal_only, near=0.3)
    one, three = (FireRetriever.from_files(db_path, model_path, config) for _ in range(2))
    for p in problems:
        checker = Checker(robot, p.scene, device="cpu")
        targets = np.array([p.goal] if goal_only else [p.start, p.goal])
        points = one.projector(checker)(targets)
        p32 = np.asarray(points, np.float32).reshape(-1, 3)
        occupancy = one._near_occupancy(checker, p32)
        n = one._near_embed(occupancy, targets, p32)
        workspace = three._near_workspace(occupancy, p32)
        m = three.embed_queries(workspace, targets, points) if workspace.num_grids else 0
        assert n == m and n > 0
        np.testing.assert_array_equal(one.index.query_host[:n], three.index.query_host[:m])
        a, _ = one.retrieve(checker, p.start, p.goal)
        b, _ = three.retrieve(checker, p.start, p.goal)
        np.testing.assert_array_equal(a, b)
    full = one.encoder.kept_codes  # a table at its limit: declined, and the query answered the same
    one.encoder.kept_codes = lambda n: None
    try:
        c, _ = one.retrieve(checker, p.start, p.goal)
    finally:
        one.encoder.kept_codes = full
    np.testing.assert_array_equal(c, b)


def test_goal_query_in_two_launches_matches_its_steps(setup):
    """A near query of the goal alone in two launches (`_near_goal`: the projections and the blocks near them,
    then the embedding and the union) retrieves what its steps (`_near_occupancy`, `_near_embed`,
    `LatentIndex.run`) do, over several scenes; it declines (None: the steps run) where the checker built its
    workspace, a tilted cylinder leaves voxels to the host, or the code table could pass its limit."""
    from firewarp.fire.retrieval import FireRetriever, RetrievalConfig

    robot, problems, _, db_path, model_path, _ = setup
    config = RetrievalConfig(goal_only=True, near=0.3)
    fused, steps = (FireRetriever.from_files(db_path, model_path, config) for _ in range(2))
    steps._near_goal = lambda checker, goal: None
    for p in problems:
        checker = Checker(robot, p.scene, device="cpu")
        assert fused._near_goal(checker, p.goal)[2] > 0
        a, one = fused.retrieve(checker, p.start, p.goal)
        b, four = steps.retrieve(checker, p.start, p.goal)
        np.testing.assert_array_equal(a, b)
        assert (one.query_primitives, one.retrieved_entries) == (four.query_primitives, four.retrieved_entries)
        assert one.occupancy_s > 0 and one.primitives_s == one.embed_s == 0.0  # (two launches: two times)
    built = Checker(robot, p.scene, device="cpu")
    built.packed_occupancy
    tilted = Primitive("tilted", "cylinder", (0.03, 0.08), np.array([0.5, 0.5, 0.5]),
                       np.array([0.3826834, 0.0, 0.0, 0.9238795]))
    host = Checker(robot, Scene(primitives=[*p.scene.primitives, tilted]), device="cpu")
    full = fused.encoder.kept_codes
    fused.encoder.kept_codes = lambda n: None
    try:
        assert fused._near_goal(checker, p.goal) is None
    finally:
        fused.encoder.kept_codes = full
    assert fused._near_goal(built, p.goal) is None and fused._near_goal(host, p.goal) is None
    for c in (built, host, checker):  # (and the steps answer those)
        np.testing.assert_array_equal(fused.retrieve(c, p.start, p.goal)[0], steps.retrieve(c, p.start, p.goal)[0])
    assert not any(b.model.occupied.numpy().any() for _, b in fused._goal_blocks.values())  # (left all zero)


@pytest.mark.parametrize("latent", [3, 8, 12, 20])
def test_latent_index_matches_brute_force(latent):
    """Database and query clouds of several spreads (an anisotropic cloud, tight clusters, duplicates):
    the union kernel's rows are an exhaustive search's, for every row width."""
    from firewarp.fire.retrieval import LatentIndex

    rng = np.random.default_rng(latent)
    scale = np.geomspace(0.8, 0.01, latent)
    cloud = rng.normal(0, 1, (2500, latent)) * scale
    clusters = rng.normal(0, 0.4, (20, latent))[rng.integers(0, 20, 1500)] + rng.normal(0, 0.03, (1500, latent))
    z = np.concatenate([cloud, clusters, cloud[:50]]).astype(np.float32)  # 50 duplicates
    index = LatentIndex(z)
    for zq in (rng.normal(0, 1, (700, latent)) * scale, clusters[rng.integers(0, 1500, 300)] + 0.2,
               np.repeat(z[:5], 40, axis=0), z[7:8]):
        for r2 in (0.1, 0.01):
            expected = brute_union(z, zq, r2)
            np.testing.assert_array_equal(index.union(zq, np.sqrt(r2)), expected)
    assert 0 < len(brute_union(z, cloud[:700], 0.1)) < len(z)


def test_latent_index_edges_and_entries():
    from firewarp.fire.retrieval import LatentIndex

    # A point at exactly the radius is out (||z_i - z_j||^2 < R); one just inside is in.
    z = np.zeros((3, 8), np.float32)
    z[1, 0], z[2, 0] = 0.5, 0.4999
    index = LatentIndex(z)
    np.testing.assert_array_equal(index.union(np.zeros((1, 8)), 0.5), [0, 2])
    assert len(index.union(np.zeros((0, 8)), 0.5)) == 0
    assert len(LatentIndex(np.zeros((0, 8), np.float32)).union(np.zeros((2, 8)), 1.0)) == 0
    # Entries map to primitives (several to one) and to sample rows (shared): the view reports the
    # entries of hit primitives in order and their distinct sample rows, ascending.
    rng = np.random.default_rng(2)
    z = rng.normal(0, 0.5, (900, 8)).astype(np.float32)
    index = LatentIndex(z)
    primitive = rng.integers(0, 900, 4000)
    sample = rng.integers(0, 700, 4000)
    view = index.view(primitive, sample, 700)
    zq = rng.normal(0, 0.5, (120, 8))
    hit = np.zeros(900, bool)
    hit[brute_union(z, zq, 0.4)] = True
    queries = index.queries(len(zq))
    queries[:120] = 0.0
    queries[:120, :8] = zq
    rows, entries, _ = index.run(view, 120, 0.4)
    assert entries == hit[primitive].sum() > 0
    np.testing.assert_array_equal(view.entries_host[:entries], np.flatnonzero(hit[primitive]))
    np.testing.assert_array_equal(rows, np.unique(sample[hit[primitive]]))
    with pytest.raises(ValueError, match="at most 32 latent dimensions"):
        LatentIndex(np.zeros((4, 40), np.float32))


def test_query_embedding_matches_the_encoder(setup):
    """The embedding kernel's rows: the encoder's latent points of the workspace's primitives (numpy
    float32, as `model.embed`), in the retriever's basis."""
    from firewarp.fire.primitives import Projector, local_grids, primitive_features
    from firewarp.fire.retrieval import FireRetriever

    robot, problems, _, db_path, model_path, model = setup
    retriever = FireRetriever.from_files(db_path, model_path)
    p = problems[1]
    checker = Checker(robot, p.scene, device="cpu")
    grids = local_grids(checker.occupancy)
    targets = np.stack([p.start, p.goal])
    points = Projector(checker)(targets)
    workspace = retriever._workspace(checker.occupancy)
    retriever.embed_queries(workspace, targets, points)
    got = retriever.index.query_host[:2 * len(grids), :8]
    rows = [primitive_features(grids.codes, grids.centers, np.tile(t, (len(grids), 1)),
                               np.linalg.norm(grids.centers[:, None] - pts[None], axis=2))
            for t, pts in zip(targets, points)]
    expected = (model.embed(np.concatenate(rows)) - retriever.basis_mean) @ retriever.basis
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=2e-5)
    # With `near`, each target's primitives only from the grids within 0.3 m of one of its projection
    # points: the matching rows of the same reference, target after target.
    from firewarp.fire.retrieval import RetrievalConfig

    near = FireRetriever.from_files(db_path, model_path, RetrievalConfig(near=0.3))
    keep = np.concatenate([np.linalg.norm(grids.centers[:, None] - pts[None], axis=2).min(1) <= 0.3 for pts in points])
    n = near.embed_queries(near._workspace(checker.occupancy), targets, points)
    assert n == keep.sum() and 0 < n < len(keep)
    np.testing.assert_allclose(near.index.query_host[:n, :8], expected[keep], rtol=1e-4, atol=2e-5)


def test_a_workspace_is_prepared_once(setup):
    """The second retrieval at a workspace reuses its code rows and finds what a fresh retriever does."""
    from firewarp.fire.retrieval import FireRetriever

    robot, problems, _, db_path, model_path, _ = setup
    retriever = FireRetriever.from_files(db_path, model_path)
    a, b = problems[0], problems[2]
    checker = Checker(robot, a.scene, device="cpu")
    first, stats = retriever.retrieve(checker, a.start, a.goal)
    assert len(retriever._workspaces) == 1 and stats.query_primitives > 0
    again, _ = retriever.retrieve(checker, b.start, b.goal)  # other targets, same workspace
    assert len(retriever._workspaces) == 1
    fresh, _ = FireRetriever.from_files(db_path, model_path).retrieve(checker, b.start, b.goal)
    np.testing.assert_array_equal(again, fresh)
    np.testing.assert_array_equal(retriever.retrieve(checker, a.start, a.goal)[0], first)


def test_plan_query_takes_the_samplers_mixture(setup):
    from firewarp.query import SamplerSpec, plan_query

    robot, problems, _, db_path, _, _ = setup
    p = problems[0]
    checker = Checker(robot, p.scene, device="cpu")
    result = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=SamplerSpec("static", str(db_path), mix=0.8))
    assert result.stats.gmm_lambda == 0.8 and result.stats.gmm_sigma2 == 0.2
    assert result.status.value == "exact_solution"


def test_a_query_that_builds_its_workspace_counts_it(setup, flame_path):
    """plan_query's time holds the occupancy grid when the retrieval had to build it (a built one costs
    nothing more)."""
    from firewarp.query import SamplerSpec, plan_query

    robot, problems, _, db_path, _, _ = setup
    p = problems[0]
    checker = Checker(robot, p.scene, device="cpu")
    static = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=SamplerSpec("static", str(db_path)))
    assert static.stats.occupancy_s < 1e-4 and checker._packed is None  # STATIC reads no workspace
    spec = SamplerSpec("flame", str(flame_path))
    for concurrent in (False, True):
        checker = Checker(robot, p.scene, device="cpu")  # primitives backend: no occupancy grid yet
        assert checker._occupancy is None and checker._packed is None
        result = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=SamplerSpec(spec.kind, spec.db,
                                                                                        concurrent=concurrent))
        assert result.stats.occupancy_s > 0 and result.time_s > result.stats.occupancy_s
        again = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=SamplerSpec(spec.kind, spec.db,
                                                                                       concurrent=concurrent))
        assert again.stats.occupancy_s < min(1e-3, result.stats.occupancy_s)


def test_a_deferred_retrieval_waits_for_its_iterations(setup):
    """--retrieve-after N: the query runs N uniform iterations, then builds its workspace and retrieves
    within its time; a query that ends before then builds and retrieves nothing."""
    from firewarp.fire.retrieval import DeferredRetrieval
    from firewarp.planning.validate import validate_path
    from firewarp.query import Experience, SamplerSpec, plan_query

    robot, problems, _, db_path, model_path, _ = setup
    p = problems[1]
    for experience in (Experience.GMM, Experience.CONNECT):
        checker = Checker(robot, p.scene, device="cpu")
        spec = SamplerSpec("fire", str(db_path), str(model_path), defer=1)  # the first chunk is cut to 1
        result = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=spec, dynamic_domain=True,
                            experience=experience)
        assert result.status.solved and validate_path(result.path, p.start, p.goal, checker, robot).valid
        s = result.stats
        assert s.iterations_before_sampler == 1 and s.deferred_iterations == 1 and s.gmm_components > 0
        assert s.retrieval_s > 0 and s.occupancy_s > 0
        # the paper's GMM: the whole workspace; CONNECT: the grids near the goal alone (not kept)
        assert (checker.packed_occupancy_if_built is not None) == (experience is Experience.GMM)
        assert result.time_s > s.retrieval_s + s.occupancy_s  # both inside the query's time
    checker = Checker(robot, p.scene, device="cpu")
    never = plan_query("rrtc", robot, checker, p, 5.0, seed=3, dynamic_domain=True,
                       sampler=SamplerSpec("fire", str(db_path), str(model_path), defer=10**9))
    assert never.status.solved and never.stats.sampler_installed_s is None and never.stats.retrieval_s == 0
    assert checker._packed is None and never.stats.gmm_components is None
    # Until the retrieval is due, every stored critical sample (STATIC's mixture; its cost inside the time).
    checker = Checker(robot, p.scene, device="cpu")
    interim = plan_query("rrtc", robot, checker, p, 5.0, seed=3, dynamic_domain=True, experience=Experience.CONNECT,
                         sampler=SamplerSpec("fire", str(db_path), str(model_path), defer=10**9, interim="static"))
    s = interim.stats
    assert interim.status.solved and validate_path(interim.path, p.start, p.goal, checker, robot).valid
    assert s.interim_sampler == "static" and 0 < s.interim_s < interim.time_s and s.mixture_samples > 0
    assert s.sampler_installed_s is None and s.retrieval_s == 0 and checker.packed_occupancy_if_built is None
    # With `enclosed`, a goal whose hand is that enclosed retrieves at once, before the first chunk; else it defers.
    # The planner's reset counts the blocked directions (exact rays); the voxel backend's checker counts them first.
    blocked = Checker(robot, p.scene, device="cpu").blocked_directions(p.goal, robot.hand_link, 0.4)
    assert 1 <= blocked < 26  # (a shelf bin)
    for enclosed, at_once in ((blocked, True), (blocked + 1, False)):
        checker = Checker(robot, p.scene, device="cpu")
        r = plan_query("rrtc", robot, checker, p, 5.0, seed=3, dynamic_domain=True, experience=Experience.CONNECT,
                       sampler=SamplerSpec("fire", str(db_path), str(model_path), defer=10**9, interim="static",
                                           enclosed=enclosed))
        s = r.stats
        assert r.status.solved and validate_path(r.path, p.start, p.goal, checker, robot).valid
        assert s.goal_blocked_directions == blocked and s.enclosure_s is None
        assert (s.retrieval_s > 0 and s.gmm_components > 0 and s.iterations_before_sampler == 0) == at_once
        assert s.deferred_iterations == 10**9 and s.interim_sampler == "static"
        assert s.search_s + s.retrieval_s < r.time_s  # (the retrieval inside the solve is not search time)
    voxels = Checker(robot, p.scene, backend="voxels", device="cpu")
    count = voxels.blocked_directions(p.goal, robot.hand_link, 0.4)
    r = plan_query("rrtc", robot, voxels, p, 5.0, seed=3, dynamic_domain=True, experience=Experience.CONNECT,
                   sampler=SamplerSpec("fire", str(db_path), str(model_path), defer=10**9, interim="static",
                                       enclosed=count))
    s = r.stats  # (its conservative voxels may put the goal in collision: the query still counted and retrieved)
    assert s.goal_blocked_directions == count and s.enclosure_s > 0
    assert s.retrieval_s > 0 and s.deferred_iterations is None and s.interim_sampler is None
    for bad in ({"enclosed": 0, "defer": 10}, {"enclosed": 27, "defer": 10}, {"enclosed": 21}):
        with pytest.raises(ValueError, match="enclosed goal"):
            SamplerSpec(**{"kind": "fire", "db": str(db_path), "model": str(model_path), **bad})
    for bad in ({"interim": "flame", "defer": 10}, {"interim": "static"}, {"interim": "static", "defer": 10, "db": None}):
        with pytest.raises(ValueError, match="interim"):
            SamplerSpec(**{"kind": "fire", "db": str(db_path), "model": str(model_path), **bad})
    with pytest.raises(ValueError, match="whole number of iterations"):
        DeferredRetrieval("fire", p.scene, p.start, p.goal, checker, db_path, model_path, after=0.5)


def test_retrievers_stay_loaded_across_samplers(setup, flame_path):
    from firewarp.fire import retrieval

    robot, problems, _, db_path, model_path, _ = setup
    p = problems[0]
    checker = Checker(robot, p.scene, device="cpu")
    retrieval._CACHE.clear()
    assert retrieval.preload("fire", db_path, model_path) > 0 and retrieval.preload("fire", db_path, model_path) == 0
    dbs = {"fire": db_path, "static": db_path, "flame": flame_path}
    for kind in ("static", "flame", "static", "fire", "flame"):  # alternating, as a benchmark's runs do
        make_sampler(kind, p.scene, p.start, p.goal, checker, dbs[kind], model_path if kind == "fire" else None)
    again = [make_sampler(k, p.scene, p.start, p.goal, checker, dbs[k], model_path if k == "fire" else None)
             for k in ("fire", "static", "flame")]
    assert [r.setup_s for r in again] == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="nothing to load"):
        retrieval.preload("uniform", db_path)
    # A sampler's spec loads its interim sampler's database too (STATIC's retriever, a cache entry of its own).
    from firewarp.query import Experience, SamplerSpec

    retrieval._CACHE.clear()
    spec = SamplerSpec("fire", str(db_path), str(model_path), defer=10, interim="static")
    assert spec.preload(Experience.CONNECT) > 0 and len(retrieval._CACHE) == 2 and spec.preload(Experience.CONNECT) == 0
    assert SamplerSpec().preload() == 0.0


def test_concurrent_retrieval_returns_make_samplers_result(setup):
    from firewarp.fire.retrieval import ConcurrentRetrieval
    from firewarp.query import SamplerSpec, plan_query

    robot, problems, _, db_path, model_path, _ = setup
    p = problems[1]
    checker = Checker(robot, p.scene, device="cpu")
    expected = make_sampler("fire", p.scene, p.start, p.goal, checker, db_path, model_path).sampler
    background = ConcurrentRetrieval("fire", p.scene, p.start, p.goal, checker, db_path, model_path)
    done = background.wait()
    np.testing.assert_array_equal(done.sampler.centers, expected.centers)
    assert background.poll() is done.sampler and done.time_s > 0 and done.stats.gmm_components == len(expected.centers)
    built_here = ConcurrentRetrieval("fire", p.scene, p.start, p.goal, None, db_path, model_path)  # its own checker
    np.testing.assert_array_equal(built_here.wait().sampler.centers, expected.centers)
    with pytest.raises(ValueError, match="retrieves nothing"):
        ConcurrentRetrieval("uniform", p.scene, p.start, p.goal, checker)
    with pytest.raises(ValueError, match="needs --model"):  # bad settings fail before anything starts
        ConcurrentRetrieval("fire", p.scene, p.start, p.goal, checker, db_path, None)
    failing = ConcurrentRetrieval("fire", p.scene, p.start[:3], p.goal, checker, db_path, model_path)
    with pytest.raises(ValueError):  # an error on the worker reaches the caller
        failing.wait()
    with pytest.raises(ValueError):
        failing.poll()

    spec = SamplerSpec("fire", str(db_path), str(model_path), mix=0.7, concurrent=True)
    result = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=spec, dynamic_domain=True)
    assert result.status.value == "exact_solution" and result.stats.concurrent == 1
    assert result.stats.gmm_lambda == 0.7 and result.stats.retrieval_s > 0
    assert result.stats.gmm_components == len(expected.centers)


def test_a_retrieval_failing_after_the_search_keeps_the_path(setup, monkeypatch):
    import time

    from firewarp.fire import retrieval
    from firewarp.query import SamplerSpec, plan_query

    robot, problems, _, db_path, model_path, _ = setup
    p = problems[0]
    checker = Checker(robot, p.scene, device="cpu")

    def late_failure(*args):
        time.sleep(0.5)
        raise RuntimeError("database vanished")

    monkeypatch.setattr(retrieval, "_retrieve", late_failure)  # what the worker runs
    spec = SamplerSpec("fire", str(db_path), str(model_path), concurrent=True)
    result = plan_query("rrtc", robot, checker, p, 5.0, seed=3, sampler=spec, dynamic_domain=True)
    assert result.status.value == "exact_solution" and result.time_s < 0.5  # solved with uniform samples
    assert result.stats.retrieval_error == "RuntimeError: database vanished"
    assert retrieval._worker().submit(lambda: 1).result(timeout=0.05) == 1  # the worker is free again


def test_a_damaged_model_is_refused_when_loaded(setup, tmp_path):
    from firewarp.fire.encoder import ModelFormatError
    from firewarp.fire.retrieval import preload

    _, _, _, db_path, model_path, _ = setup
    damaged = tmp_path / "model.pt"
    damaged.write_bytes(model_path.read_bytes()[:500])
    with pytest.raises(ModelFormatError, match="not a readable FIRE model checkpoint"):
        preload("fire", db_path, damaged)
