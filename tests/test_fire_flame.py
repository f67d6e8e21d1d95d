"""FLAME's database as KavrakiLab/pyre builds it (firewarp.fire.flame) and its retrieval (--sampler flame).

A hand-made workspace: one small box between the tucked Fetch's gripper and its head. Which local
grids a waypoint is tied to is checked against a plain numpy reference: the distance from every
collision sphere to every cell's cube, over all cells around the robot, kept where the cell is occupied.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from firewarp.collision import Checker
from firewarp.fire.database import DatabaseFormatError, FireDatabase
from firewarp.fire.flame import (FLAME_MATCH_RADIUS, FlameConfig, body_grids, flame_experience, is_flame_database,
                                 match_offsets, new_flame_database)
from firewarp.fire.primitives import decompose, local_grids
from firewarp.fire.retrieval import RetrievalConfig, make_sampler
from firewarp.robot import FETCH_TUCK, RobotModel
from firewarp.scene import Primitive, Scene

BOX = {"dims": (0.1, 0.1, 0.03), "center": (0.055, -0.125, 0.92)}  # faces 5 mm off the 2 cm voxel faces


def box_scene(shift=(0.0, 0.0, 0.0)) -> Scene:
    center = np.asarray(BOX["center"]) + np.asarray(shift)
    return Scene([Primitive("box", "box", BOX["dims"], center)], name="one-box")


@pytest.fixture(scope="module")
def robot():
    return RobotModel.fetch()


@pytest.fixture(scope="module")
def waypoints(robot):
    """The tuck state and the tuck with the torso 2 cm higher: both free, the box within centimetres."""
    tuck = robot.state_from_joint_map(FETCH_TUCK)
    raised = tuck.copy()
    raised[robot.joint_names.index("torso_lift_joint")] += 0.02
    return np.stack([tuck, raised])


def reference_grids(checker, robot, q) -> tuple[set, set]:
    """(occupied grids the body touches, empty grids it touches), as {(key, code)} / {key}: every sphere
    against every cell of the lattice box around the robot's spheres, in plain numpy."""
    side = 0.08
    centers = checker.sphere_centers(q[None])[0].astype(np.float64)
    radii = robot.sphere_radius
    lo = np.floor((centers - radii[:, None]).min(0) / side).astype(int)
    hi = np.floor((centers + radii[:, None]).max(0) / side).astype(int)
    cells = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
    touched = np.zeros(len(cells), bool)
    for c, r in zip(centers, radii):  # (a reference: one sphere at a time)
        nearest = np.clip(c, cells * side, (cells + 1) * side)
        touched |= np.linalg.norm(nearest - c, axis=1) <= r
    occupied = decompose(checker.occupancy)  # the dense grid's decomposition, not the packed blocks
    code = {tuple(k): int(c) for k, c in zip(occupied.keys.tolist(), occupied.codes.tolist())}
    hit = [tuple(k) for k in cells[touched].tolist()]
    return {(k, code[k]) for k in hit if k in code}, {k for k in hit if k not in code}


def test_a_waypoint_is_tied_to_the_occupied_grids_its_body_touches(robot, waypoints):
    scene = box_scene()
    checker = Checker(robot, scene, device="cpu")
    assert (checker.clearance(waypoints) > 0.005).all()  # free, and near the box
    grids = local_grids(checker.packed_occupancy)
    assert len(grids) == 6 and len(np.unique(grids.codes)) == 6  # 2 x 3 x 1 grids, all different
    w, g = body_grids(checker, waypoints)
    for i, q in enumerate(waypoints):
        got = {(tuple(k), int(c)) for k, c in zip(grids.keys[g[w == i]].tolist(), grids.codes[g[w == i]].tolist())}
        occupied, empty = reference_grids(checker, robot, q)
        assert got == occupied and len(occupied) > 0
        # pyre's primitives are the occupied grids only: the many empty grids the body touches store nothing,
        # and the box's grids out of the body's reach neither.
        assert len(empty) > 20 and not {k for k, _ in got} & empty
        assert len(got) < len(grids)
    # Exactly these grids (the reference's answer, written out): at the tuck state the shoulder pan link's
    # spheres reach into the box's two grids at y index -1 (the gripper, 3.7 cm below the box, into none);
    # 2 cm higher the gripper's fingers reach the two grids at y index -2 as well (by 2 and 8 mm).
    tied = [sorted(tuple(k) for k in grids.keys[g[w == i]].tolist()) for i in range(2)]
    assert tied[0] == [(0, -1, 11), (1, -1, 11)]
    assert tied[1] == [(0, -2, 11), (0, -1, 11), (1, -2, 11), (1, -1, 11)]


def test_body_grids_handles_empty_input(robot, waypoints):
    empty = Checker(robot, Scene([]), device="cpu")
    w, g = body_grids(empty, waypoints)
    assert len(w) == len(g) == 0
    w, g = body_grids(Checker(robot, box_scene(), device="cpu"), np.zeros((0, robot.dof)))
    assert len(w) == len(g) == 0


def test_match_offsets_are_pyres_radius():
    d = match_offsets(0.08)  # |d| * 8 cm <= 0.2 m: |d|^2 <= 6
    assert len(d) == 81 and (np.einsum("ij,ij->i", d, d) <= 6).all() and [0, 0, 0] in d.tolist()
    assert match_offsets(0.08, 0.0).tolist() == [[0, 0, 0]]
    with pytest.raises(ValueError):
        match_offsets(0.08, -1.0)


def test_matching_equals_brute_force(robot):
    """FlameRetriever.matches against every (query grid, database grid) pair: the same code and centres
    within the radius (random grids on a small lattice, a few codes, so that codes repeat)."""
    from firewarp.fire.baselines import FlameRetriever
    from firewarp.fire.primitives import LocalGrids

    rng = np.random.default_rng(4)
    db = new_flame_database(robot)
    db.meta["flame"] = FlameConfig().meta()
    codes = np.array([1, 2, 0xFFFFFFFFFFFFFFFF, 1 << 63], np.uint64)
    for pid in range(3):
        n = 150
        entries = {"key": rng.integers(-6, 7, (n, 3)), "code": codes[rng.integers(0, len(codes), n)],
                   "proj": np.zeros(n), "x_proj": np.zeros((n, 1)), "sample": rng.integers(0, 5, n),
                   "prev": np.zeros(n, int), "next": np.zeros(n, int)}
        db.add_problem(pid, f"p{pid}", np.zeros(robot.dof), True, rng.normal(size=(5, robot.dof)), entries)
    query = LocalGrids(keys=rng.integers(-9, 10, (400, 3)), codes=codes[rng.integers(0, len(codes), 400)], side=0.08)
    for radius, least in ((0.0, 5), (0.1, 30), (FLAME_MATCH_RADIUS, 300)):
        retriever = FlameRetriever(db, RetrievalConfig(), match_radius=radius)
        q, g = retriever.matches(query)
        got = {(a, tuple(retriever.grid_key[b]), int(retriever.grid_code[b])) for a, b in zip(q.tolist(), g.tolist())}
        assert len(got) == len(q)  # each (query grid, database grid) once
        dist = np.linalg.norm(query.centers[:, None] - db.entry_center[None], axis=2)
        qi, e = np.nonzero((query.codes[:, None] == db.entry_code[None]) & (dist <= radius + 1e-9))
        expected = {(a, tuple(db.entry_key[b]), int(db.entry_code[b])) for a, b in zip(qi.tolist(), e.tolist())}
        assert got == expected and len(expected) >= least


@pytest.fixture(scope="module")
def flame_db(robot, waypoints, tmp_path_factory):
    """A FLAME database of one problem: the path tuck -> raised (shortcutting keeps both ends)."""
    checker = Checker(robot, box_scene(), device="cpu")
    out = flame_experience(checker, waypoints[0], waypoints[1], waypoints, FlameConfig(), np.random.default_rng(0))
    np.testing.assert_allclose(out["samples"], waypoints, atol=1e-6)
    db = new_flame_database(robot)
    db.meta["flame"] = FlameConfig().meta()
    db.add_problem(1, "one-box", waypoints[1], True, out["samples"], out["entries"])
    path = tmp_path_factory.mktemp("flame") / "flame.npz"
    db.save(path)
    return FireDatabase.load(path), path, checker


def test_the_database_holds_one_entry_per_waypoint_and_touched_grid(flame_db, waypoints):
    db, _, checker = flame_db
    assert is_flame_database(db) and db.meta["flame"]["grids"] == "body" and db.meta["flame"]["occupied_only"]
    grids = local_grids(checker.packed_occupancy)
    w, g = body_grids(checker, db.samples)
    assert db.num_entries == len(w) == 6
    np.testing.assert_array_equal(db.entry_sample, w)
    np.testing.assert_array_equal(db.entry_key, grids.keys[g])
    np.testing.assert_array_equal(db.entry_code, grids.codes[g])
    assert (db.entry_proj == 0).all() and db.entry_x_proj.shape == (6, 1) and not db.entry_x_proj.any()
    assert any("flame" in line for line in db.info_lines())


def test_retrieval_returns_the_waypoint_on_the_same_workspace(flame_db, robot, waypoints):
    db, path, checker = flame_db
    r = make_sampler("flame", checker.scene, waypoints[0], waypoints[1], checker, path, None)
    np.testing.assert_array_equal(r.sampler.centers, db.samples)  # both waypoints, once each
    assert r.stats.query_primitives == 6 and r.stats.matched_primitives == 4  # the grids some waypoint touched
    assert r.stats.retrieved_entries > r.stats.gmm_components == 2  # (a grid of 2 waypoints, several matches)
    many = make_sampler("flame", checker.scene, waypoints[0], waypoints[1], checker, path, None,
                        RetrievalConfig(unique=False))
    assert many.stats.gmm_components == many.stats.retrieved_entries == r.stats.retrieved_entries
    static = make_sampler("static", checker.scene, waypoints[0], waypoints[1], checker, path, None)  # reads it too
    np.testing.assert_array_equal(static.sampler.centers, db.samples)


def test_retrieval_matches_pyres_radius(flame_db, robot, waypoints):
    """The same occupancy within 0.2 m (pyre's nearestR 0.1 over 0.5 |dt|) matches; further, nothing."""
    _, path, _ = flame_db
    base = local_grids(Checker(robot, box_scene(), device="cpu").packed_occupancy)
    for cells, found in ((1, True), (2, True), (3, False)):
        scene = box_scene((0.0, 0.08 * cells, 0.0))
        checker = Checker(robot, scene, device="cpu")
        shifted = local_grids(checker.packed_occupancy)
        np.testing.assert_array_equal(shifted.codes, base.codes)  # the same grids, moved by `cells` cells
        np.testing.assert_array_equal(shifted.keys, base.keys + [0, cells, 0])
        assert (0.08 * cells <= FLAME_MATCH_RADIUS) == found
        r = make_sampler("flame", scene, waypoints[0], waypoints[1], checker, path, None)
        assert r.sampler.is_uniform != found and (r.stats.gmm_components > 0) == found


def test_a_fire_database_is_refused(robot, waypoints, tmp_path):
    from firewarp.fire.mining import MiningConfig, config_dict, process_experience

    checker = Checker(robot, box_scene(), device="cpu")
    cfg = MiningConfig(target_samples=10, path_step=0)
    out = process_experience(checker, waypoints[0], waypoints[1], waypoints, cfg, np.random.default_rng(0))
    db = FireDatabase(dof=robot.dof, num_projections=len(robot.projection_links), side=0.08)
    db.add_problem(1, "one-box", out["target"], out["target_is_goal"], out["samples"], out["entries"])
    db.meta["mining"] = config_dict(cfg)
    db.save(tmp_path / "fire.npz")
    with pytest.raises(DatabaseFormatError, match="FIRE's Alg. 1.*mine DIRECTORY --out FILE --flame") as info:
        make_sampler("flame", checker.scene, waypoints[0], waypoints[1], checker, tmp_path / "fire.npz", None)
    assert "\n" not in str(info.value) and str(tmp_path / "fire.npz") in str(info.value)
    # The difference here: no link origin (FIRE's projections) lies in the box's grids, which the body touches.
    assert len(out["entries"]["proj"]) == 0 and len(body_grids(checker, waypoints)[0]) == 6


# ---------------------------------------------------------------------------------- command line
def test_mine_flame_writes_a_database_plan_sampler_flame_accepts(robot, tmp_path):
    from firewarp.cli import main
    from firewarp.datasets.mbm import write_problem

    def invoke(*args):
        return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)

    problems = tmp_path / "problems"
    for pid, lift in ((1, 0.02), (2, 0.015)):  # from the tuck, the torso raised towards the box
        goal = dict(zip(robot.joint_names, robot.state_from_joint_map(FETCH_TUCK)), torso_lift_joint=0.1 + lift)
        write_problem(problems, pid, box_scene(), dict(FETCH_TUCK), goal)
    solved = tmp_path / "solved.jsonl"
    r = invoke("plan", "--problems", problems, "--out", solved, "--time-limit", 5, "--seed", 5, "--device", "cpu")
    assert r.exit_code == 0, r.output
    records = [json.loads(line) for line in solved.read_text().splitlines()]
    assert all(rec["status"] == "exact_solution" for rec in records)
    first, second = tmp_path / "paths1.jsonl", tmp_path / "paths2.jsonl"
    first.write_text(json.dumps(records[0]) + "\n")
    second.write_text(json.dumps(records[1]) + "\n")
    flame = tmp_path / "flame.npz"
    r = invoke("mine", problems, "--paths", first, "--out", flame, "--flame", "--device", "cpu", "--no-progress")
    assert r.exit_code == 0, r.output
    assert "FLAME's Alg. 1: 1 problem(s) added" in r.output and '"grids": "body"' in r.output
    db = FireDatabase.load(flame)
    assert is_flame_database(db) and db.num_entries > 0 and len(db.similar) == 0
    r = invoke("mine", problems, "--paths", second, "--out", flame, "--flame", "--append", "--device", "cpu",
               "--no-progress")
    assert r.exit_code == 0, r.output
    appended = FireDatabase.load(flame)
    assert appended.num_problems == 2 and appended.num_entries > db.num_entries
    np.testing.assert_array_equal(appended.entry_code[:db.num_entries], db.entry_code)  # appended, not reordered
    out = tmp_path / "flame-runs.jsonl"
    r = invoke("plan", "--problems", problems, "--ids", "1", "--sampler", "flame", "--db", flame, "--out", out,
               "--time-limit", 5, "--seed", 5, "--device", "cpu")
    assert r.exit_code == 0, r.output
    run = json.loads(out.read_text().splitlines()[0])
    assert run["status"] == "exact_solution" and run["stats"]["sampler"] == "flame"
    assert run["stats"]["gmm_components"] > 0 and not run["stats"]["fallback_uniform"]  # its own waypoints
    # FIRE's database under --sampler flame, FIRE's options with --flame, and mixed appends: one-line errors.
    fire = tmp_path / "fire.npz"
    r = invoke("mine", problems, "--paths", first, "--out", fire, "--pair-problems", "0", "--device", "cpu",
               "--no-progress")
    assert r.exit_code == 0, r.output
    for argv, message in (
            (("plan", "--problems", problems, "--ids", "1", "--sampler", "flame", "--db", fire, "--out",
              tmp_path / "x.jsonl", "--device", "cpu"), "FLAME needs a database of the grids the robot's body"),
            (("mine", problems, "--paths", first, "--out", tmp_path / "y.npz", "--flame", "--pair-problems", "0"),
             "--pair-problems is for FIRE's database"),
            (("mine", problems, "--paths", second, "--out", fire, "--flame", "--append", "--device", "cpu"),
             "is a FIRE database"),
            (("mine", problems, "--paths", second, "--out", flame, "--append", "--device", "cpu"),
             "is a FLAME database; pass --flame")):
        r = CliRunner().invoke(main, [str(a) for a in argv])
        assert r.exit_code == 1 and message in r.output, (argv, r.output)
        assert r.output.strip().count("\n") == 0 and "Traceback" not in r.output
    assert not (tmp_path / "x.jsonl").exists() and not (tmp_path / "y.npz").exists()
