"""FIRE local primitives: projections, decomposition, CONTAINS and x_proj against numpy references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.fire.mining import MiningConfig, process_experience
from firewarp.fire.primitives import (LW_SIDE_VOXELS, Projector, bits_code, code_bits, contains, decompose,
                                      primitive_features, x_proj)
from firewarp.robot import RobotModel
from firewarp.scene import OccupancyGrid, VoxelGrid


@pytest.fixture(scope="module")
def robot():
    return RobotModel.fetch()


@pytest.fixture(scope="module")
def shelf(robot, shared_data):
    files = list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")
    problem = load_problem(files[0], robot)
    return problem, Checker(robot, problem.scene, device="cpu")


def test_projections_are_the_link_origins(robot, shelf):
    _, checker = shelf
    assert len(robot.projection_links) == 10
    q = robot.sample_uniform(16, np.random.default_rng(0))
    got = Projector(checker)(q)
    index = [robot.link_names.index(n) for n in robot.projection_links]
    expected = np.stack([robot._link_frames_at(x)[index, :3, 3] for x in q])
    np.testing.assert_allclose(got, expected, atol=2e-5)


def test_x_proj_matches_a_distance_loop():
    rng = np.random.default_rng(1)
    centers = rng.uniform(-1, 1, (200, 3))
    targets = rng.uniform(-1, 1, (2, 10, 3))
    index = rng.integers(0, 2, 200)
    got = x_proj(centers, targets, index)
    expected = [[math.dist(c, targets[t][p]) for p in range(10)] for c, t in zip(centers, index)]
    np.testing.assert_allclose(got, expected, atol=1e-5)
    np.testing.assert_allclose(x_proj(centers, targets[:1]), x_proj(centers, targets[[0, 0]], np.zeros(200, int)))
    assert x_proj(centers[:0], targets).shape == (0, 10)


def test_contains_matches_numpy_including_faces():
    rng = np.random.default_rng(2)
    side = 0.08
    keys = np.unique(rng.integers(-2, 2, (60, 3)), axis=0)
    centers = (keys + 0.5) * side
    # Points anywhere, on lattice faces and corners (the half-open rule puts each in one grid).
    points = np.concatenate([rng.uniform(-0.2, 0.2, (120, 3)),
                             rng.integers(-2, 3, (80, 3)) * side]).reshape(40, 5, 3)
    got = contains(centers, points, side, device="cpu")
    c32, p32, h = centers.astype(np.float32), points.astype(np.float32), np.float32(side / 2)
    d = p32[None] - c32[:, None, None]
    expected = np.all((d >= -h) & (d < h), axis=-1)
    assert got.shape == (len(keys), 40, 5)
    np.testing.assert_array_equal(got, expected)
    assert got.sum() > 50
    # A lattice of distinct grids never holds a point twice.
    full = (np.stack(np.meshgrid(*[np.arange(-3, 3)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5) * side
    assert contains(full, points, side, device="cpu").sum(0).max() <= 1


def test_code_bits_round_trip():
    rng = np.random.default_rng(3)
    bits = rng.integers(0, 2, (50, 64)).astype(np.uint8)
    np.testing.assert_array_equal(code_bits(bits_code(bits)), bits)


@pytest.mark.parametrize("case", ["random", "corners", "empty"])
def test_decompose_matches_a_voxel_loop(case):
    rng = np.random.default_rng(4)
    grid = VoxelGrid(origin=np.array([-0.46, -0.30, 0.14]), shape=(23, 17, 30))  # origin off the 8 cm lattice
    occupied = rng.random(grid.shape) < 0.02 if case == "random" else np.zeros(grid.shape, bool)
    if case == "corners":  # the bounding box is the whole grid; both ends of every axis in play
        occupied[0, 0, 0] = occupied[-1, -1, -1] = occupied[0, -1, 5] = True
    grids = decompose(OccupancyGrid(grid, occupied))
    expected: dict[tuple, int] = {}
    g0 = np.round(grid.origin / grid.size).astype(int)
    for i, j, k in zip(*np.nonzero(occupied)):
        g = g0 + (i, j, k)
        key = tuple(int(v) for v in np.floor_divide(g, LW_SIDE_VOXELS))
        local = g - np.array(key) * LW_SIDE_VOXELS
        expected[key] = expected.get(key, 0) | (1 << int(local[0] * 16 + local[1] * 4 + local[2]))
    got = {tuple(k): int(c) for k, c in zip(grids.keys.tolist(), grids.codes.tolist())}
    assert got == expected
    assert grids.side == pytest.approx(0.08)
    # Every occupied voxel centre lies in its grid's box.
    centers = grid.centers(np.argwhere(occupied))
    inside = contains(grids.centers, centers[:, None, :], grids.side, device="cpu")
    assert np.all(inside.sum(0) == 1)


def test_alg1_entries_on_a_shelf(robot, shelf):
    problem, checker = shelf
    # A hand-made path: start, the goal's neighbourhood, goal (Alg. 1 only needs waypoints).
    path = np.stack([problem.start, 0.5 * (problem.start + problem.goal), problem.goal])
    rng = np.random.default_rng(5)
    cfg = MiningConfig(target_samples=20)
    out = process_experience(checker, problem.start, problem.goal, path, cfg, rng)
    e = out["entries"]
    assert len(e["proj"]) > 0
    samples = out["samples"]
    points = Projector(checker)(samples)
    centers = (e["key"] + 0.5) * 0.08
    d = points[e["sample"], e["proj"]] - centers
    assert np.all(np.abs(d) <= 0.04 + 1e-6)
    target_points = Projector(checker)(out["target"][None])[0]
    np.testing.assert_allclose(e["x_proj"], np.linalg.norm(centers[:, None] - target_points[None], axis=2),
                               atol=1e-5)
    # x_prev, x_next: the neighbouring critical samples (the two around a mining-only path sample).
    rows = np.flatnonzero(out["critical"])
    np.testing.assert_allclose(samples[rows], path)  # the critical samples are the (already short) path
    assert not out["critical"].all() and np.all(np.linalg.norm(np.diff(samples, axis=0), axis=1) <= cfg.path_step + 1e-9)
    c = np.searchsorted(rows, e["sample"], side="right") - 1
    crit = out["critical"][e["sample"]]
    np.testing.assert_array_equal(e["prev"], np.where(crit, rows[np.maximum(c - 1, 0)], rows[c]))
    np.testing.assert_array_equal(e["next"], rows[np.minimum(c + 1, len(rows) - 1)])
    features = primitive_features(e["code"], centers, np.tile(out["target"], (len(centers), 1)), e["x_proj"])
    assert features.shape == (len(centers), 64 + 3 + 8 + 10)


def _random_scene(rng, n: int, grid: VoxelGrid):
    """Boxes, cylinders and spheres, upright or tilted, some on the voxel lattice, some leaving the grid."""
    from firewarp.scene import Primitive, Scene

    lo, hi = grid.origin, grid.origin + np.array(grid.shape) * grid.size
    prims = []
    for i in range(n):
        kind, turn = ("box", "cylinder", "sphere")[i % 3], (i // 3) % 5
        position = rng.uniform(lo - 0.1, hi + 0.1)
        if i % 4 == 0 or turn == 2:  # centre and sizes on the lattice: faces through voxel boundaries and centres
            position = grid.origin + np.round((position - grid.origin) / (grid.size / 2)) * (grid.size / 2)
        q = (0.0, 0.0, 0.0, 1.0)
        if turn == 1:  # turned about z only
            yaw = rng.uniform(0, np.pi)
            q = (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
        elif turn == 2:  # about x only, faces on the lattice
            roll = rng.uniform(0, np.pi)
            q = (np.sin(roll / 2), 0.0, 0.0, np.cos(roll / 2))
        elif turn >= 3:
            q = tuple(rng.normal(size=4))
        dims = {"box": 3, "cylinder": 2, "sphere": 1}[kind]
        size = rng.uniform(0.01, 0.4, dims)
        if i % 4 == 0 or turn == 2:
            size = np.round(rng.uniform(0.02, 0.4, dims) / grid.size) * grid.size
        if turn == 2 and kind == "box":
            size[1] = 0.6  # columns along y, across the world x axis: its slab meets voxel centres
        prims.append(Primitive(f"p{i}", kind, tuple(np.maximum(size, grid.size / 2)), position, np.asarray(q, float)))
    return Scene(primitives=prims)


def _assert_occupancy(scene, grid, err_msg="", region: bool = True):
    """Both voxelisers against testing every voxel (tests/reference.py): the dense grid voxel for voxel,
    the packed one block for block against `decompose` of the reference (and, with `region`, clipped to
    the inner blocks)."""
    from reference import occupancy_reference

    from firewarp.scene import PackedOccupancy

    want = occupancy_reference(scene, grid)
    got = OccupancyGrid.from_scene(scene, grid).occupied
    np.testing.assert_array_equal(got, want, err_msg=err_msg)
    packed, blocks = PackedOccupancy.from_scene(scene, grid), decompose(OccupancyGrid(grid, want))
    np.testing.assert_array_equal(packed.keys, blocks.keys, err_msg=err_msg)
    np.testing.assert_array_equal(packed.codes, blocks.codes, err_msg=err_msg)
    if region and len(blocks.keys):  # the voxeliser clipped to a box of blocks: those blocks, each as the whole grid's
        lo, hi = blocks.keys.min(0) + 1, blocks.keys.max(0)
        inside = np.all((blocks.keys >= lo) & (blocks.keys < hi), axis=1)
        part = PackedOccupancy.from_scene(scene, grid, blocks=(lo, hi))
        np.testing.assert_array_equal(part.keys, blocks.keys[inside], err_msg=err_msg)
        np.testing.assert_array_equal(part.codes, blocks.codes[inside], err_msg=err_msg)
    if region:  # one launch over the blocks near some points (those whose centre may lie within `near` of one)
        from firewarp import scene as scene_module

        rng = np.random.default_rng(len(scene.primitives))
        points = (grid.origin + rng.uniform(0.2, 0.8, (5, 3)) * np.asarray(grid.shape) * grid.size).astype(np.float32)
        near, side = 0.15, LW_SIDE_VOXELS * grid.size
        lo = np.ceil((points.min(0).astype(np.float64) - near) / side - 0.5)
        hi = np.floor((points.max(0).astype(np.float64) + near) / side - 0.5) + 1
        part = PackedOccupancy.near_points(scene, grid, points, near)
        NEAR_POINTS_ANSWERED.append(part is not None)
        if grid.key in scene_module._NEAR_RUNS:  # (blocks left all zero, answered or not)
            assert not scene_module._NEAR_RUNS[grid.key].model.occupied.numpy().any(), err_msg
        if part is not None:
            inside = np.all((blocks.keys >= lo) & (blocks.keys < hi), axis=1)
            np.testing.assert_array_equal(part.keys, blocks.keys[inside], err_msg=err_msg)
            np.testing.assert_array_equal(part.codes, blocks.codes[inside], err_msg=err_msg)
    return got


NEAR_POINTS_ANSWERED: list = []  # per `_assert_occupancy` region check: whether near_points answered (not the host)


def test_kernel_lists_the_blocks_the_host_set(monkeypatch):
    """The kernel lists only the blocks the primitives' index boxes and the host's voxels touch: a
    tilted cylinder (the host's test) and points, each far from the one upright box the kernel sets,
    are still listed, by the kernel (not the host's read of the whole array)."""
    from firewarp import scene as scene_module
    from firewarp.scene import Primitive, Scene

    listed = []
    blocks = scene_module._PackedTarget.blocks
    monkeypatch.setattr(scene_module._PackedTarget, "blocks", lambda t: (listed.append(t.listed), blocks(t))[1])
    grid = VoxelGrid(origin=np.array([-0.51, -0.3, 0.02]), shape=(40, 35, 30))
    box = Primitive("box", "box", (0.06, 0.05, 0.04), np.array([-0.4, -0.2, 0.1]))
    tilted = Primitive("tilted", "cylinder", (0.03, 0.08), np.array([0.2, 0.3, 0.5]),
                       np.array([0.3, 0.2, 0.0, 0.93]))
    for scene in (Scene(primitives=[box, tilted]),
                  Scene(primitives=[box], points=np.array([[0.25, 0.35, 0.55], [0.2, -0.25, 0.6]]))):
        _assert_occupancy(scene, grid, region=False)
        assert listed[-1] > 2  # the kernel listed them (the host's read leaves -1 here)


def test_occupancy_matches_testing_every_voxel(shared_data, monkeypatch):
    """OccupancyGrid.from_scene sets exactly the voxels that testing every voxel of each primitive's
    bounding box does (tests/reference.py), and PackedOccupancy.from_scene the same voxels in 4^3
    blocks, both where the kernel lists the blocks and where voxels left to the host test make the
    host read them: random scenes of every shape and orientation, lattice-aligned faces, primitives
    leaving the grid, points, and MBM scenes of every set."""
    from firewarp import scene as scene_module
    from firewarp.scene import Scene

    listed_by_kernel = []
    blocks = scene_module._PackedTarget.blocks

    def recording(target):
        listed_by_kernel.append(target.listed >= 0)
        return blocks(target)

    monkeypatch.setattr(scene_module._PackedTarget, "blocks", recording)

    grid = VoxelGrid(origin=np.array([-0.51, -0.3, 0.02]), shape=(40, 35, 30))
    rng = np.random.default_rng(7)
    for trial in range(8):
        _assert_occupancy(_random_scene(rng, 15, grid), grid)
    # Exact ties: binary fractions put faces and voxel faces on the same floats (a box face on a voxel
    # face overlaps it), upright (a half turn about z) and not (a half turn about x), with a sphere and
    # a cylinder touching voxel faces.
    from firewarp.scene import Primitive

    coarse = VoxelGrid(origin=np.zeros(3), shape=(16, 16, 16), size=0.25)
    tied = Scene(primitives=[
        Primitive("a", "box", (0.75, 1.25, 0.5), np.array([1.0, 2.0, 1.5])),
        Primitive("b", "box", (0.75, 0.5, 1.25), np.array([2.5, 1.0, 2.0]), np.array([0.0, 0.0, 1.0, 0.0])),
        Primitive("c", "box", (1.25, 0.75, 0.5), np.array([1.5, 3.0, 3.0]), np.array([1.0, 0.0, 0.0, 0.0])),
        Primitive("d", "sphere", (0.375,), np.array([3.0, 3.0, 1.0])),
        Primitive("e", "cylinder", (0.75, 0.375), np.array([3.0, 1.0, 3.0]))])
    _assert_occupancy(tied, coarse)
    # Upright boxes a hair off the world axes (an axis's y component below the row rule's 1e-6, or just
    # above it), faces on the lattice: rows the per-column test decides alone.
    nearly = []
    for i, yaw in enumerate((1e-9, 3e-7, 2e-6, np.pi / 2 - 1e-8, np.pi / 2 + 5e-7, np.pi - 1e-9)):
        nearly.append(Primitive(f"n{i}", "box", (0.5, 0.75 + 0.25 * (i % 2), 0.5),
                                np.array([0.5 + 0.5 * i, 1.0 + 0.5 * (i % 3), 1.0 + 0.25 * i]),
                                np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])))
    _assert_occupancy(Scene(primitives=nearly), coarse)
    _assert_occupancy(Scene.from_points(rng.uniform(-0.6, 0.4, (300, 3))), grid)
    robot = RobotModel.fetch()
    from firewarp.scene import workspace_bounds

    workspace = VoxelGrid.covering(*workspace_bounds(robot))
    checked = 0
    for path in sorted((shared_data / "mbm" / "problems").iterdir()):
        for f in list_problems(path)[:4]:
            scene = load_problem(f, robot).scene
            got = _assert_occupancy(scene, workspace, str(f))
            checked += got.any()
    assert checked >= 28
    assert any(listed_by_kernel) and not all(listed_by_kernel)  # both ways of reading the blocks
    assert any(NEAR_POINTS_ANSWERED) and not all(NEAR_POINTS_ANSWERED)  # one launch, and the host's steps


def test_occupancy_with_more_listed_voxels_than_the_buffer_holds(monkeypatch):
    """Voxels the kernel leaves to the host beyond its listing buffer: the launch runs again with room
    for them, and the grid is the reference's."""
    from firewarp import scene as scene_module

    monkeypatch.setattr(scene_module, "_EDGE_ROWS", 1)
    monkeypatch.setattr(scene_module, "_EDGES", [])  # (a fresh buffer of one row)
    grid = VoxelGrid(origin=np.array([-0.51, -0.3, 0.02]), shape=(40, 35, 30))
    rng = np.random.default_rng(3)
    for trial in range(3):
        _assert_occupancy(_random_scene(rng, 15, grid), grid)
    assert scene_module._EDGES[0][0].shape[0] > 1  # it grew
