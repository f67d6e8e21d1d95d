"""FIRE pair mining (Alg. 2) against a brute-force O(n^2) reference; database files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem
from firewarp.fire.database import DatabaseFormatError, FireDatabase
from firewarp.fire.mining import (MiningConfig, ValidChecker, candidate_pairs, gaussian_draws, mine_pairs,
                                  near_draws, path_samples, primitive_ids, primitive_pairs, sample_dissimilar)
from firewarp.robot import RobotModel


@pytest.fixture(scope="module")
def robot():
    return RobotModel.fetch()


@pytest.fixture(scope="module")
def problems(robot, shared_data):
    files = list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")
    return [load_problem(f, robot) for f in files[:2]]


def synthetic_db(robot, problems, n_entries=140, seed=0) -> FireDatabase:
    """Entries crowded onto a 3x3x3 patch of the lattice with 2 projections, samples along start -> goal."""
    rng = np.random.default_rng(seed)
    db = FireDatabase(dof=robot.dof, num_projections=10, side=0.08)
    per = n_entries // len(problems)
    for p in problems:
        t = np.linspace(0, 1, 12)[:, None]
        samples = np.clip(p.start + t * (p.goal - p.start) + rng.normal(0, 0.08, (12, robot.dof)),
                          robot.lower, robot.upper)
        w = rng.integers(0, len(samples), per)
        entries = {"key": rng.integers(0, 3, (per, 3)), "code": rng.integers(1, 2**63, per).astype(np.uint64),
                   "proj": rng.integers(0, 2, per), "x_proj": rng.uniform(0, 1, (per, 10)), "sample": w,
                   "prev": np.maximum(w - 1, 0), "next": np.minimum(w + 1, len(samples) - 1)}
        db.add_problem(p.id, f"synthetic-{p.id}", p.goal, True, samples, entries)
    return db


def brute_force_similar(db: FireDatabase, robot, scenes, cfg: MiningConfig) -> set[tuple[int, int]]:
    """Alg. 2 as written: every ordered pair, then up to N draws checked with `Checker.valid_edges`."""
    v = db.entry_center
    x = db.samples[db.entry_sample]
    candidates = []
    for i in range(db.num_entries):
        for j in range(db.num_entries):
            if i == j or db.entry_proj[i] != db.entry_proj[j]:
                continue
            if np.abs(v[i] - v[j]).sum() > db.side * (1 + 1e-9):
                continue
            if np.linalg.norm(x[i] - x[j]) >= cfg.distance_factor * cfg.sigma2:
                continue
            candidates.append((i, j))
    checkers = [Checker(robot, s, device="cpu") for s in scenes]
    similar, active = set(), list(candidates)
    for k in range(cfg.near_draws):
        i = np.array([c[0] for c in active], np.int64)
        j = np.array([c[1] for c in active], np.int64)
        if len(i) == 0:
            break
        near = np.clip(db.samples[db.entry_sample[j]] + cfg.draw_sigma * gaussian_draws(cfg.seed, i, j, k, 8),
                       robot.lower, robot.upper)
        ok = np.zeros(len(i), bool)
        for r, checker in enumerate(checkers):
            m = db.entry_problem[i] == r
            if m.any():
                prev, nxt = db.samples[db.entry_prev[i[m]]], db.samples[db.entry_next[i[m]]]
                ok[m] = checker.valid_edges(prev, near[m]) & checker.valid_edges(near[m], nxt)
        similar |= {c for c, good in zip(active, ok) if good}
        active = [c for c, good in zip(active, ok) if not good]
    return similar, candidates


def test_pair_miner_matches_brute_force(robot, problems):
    db = synthetic_db(robot, problems)
    cfg = MiningConfig(near_draws=4, seed=7)
    scenes = {r: p.scene for r, p in enumerate(problems)}
    stats = mine_pairs(db, scenes, robot, cfg, device="cpu")
    expected, candidates = brute_force_similar(db, robot, [p.scene for p in problems], cfg)
    assert stats.candidates == len(candidates) > 100
    assert stats.similar_entry_pairs == len(expected)
    assert 0 < len(expected) < len(candidates)  # a mix of valid and invalid substitutes
    # Stored: the distinct unordered pairs of two different primitives (features) behind them.
    pid = primitive_ids(db)
    want = {tuple(sorted((int(pid[a]), int(pid[b])))) for a, b in expected if pid[a] != pid[b]}
    got = {tuple(map(int, p)) for p in db.similar}
    assert len(got) == len(db.similar) == stats.similar == len(want) > 0  # no duplicates
    assert {tuple(sorted((int(pid[a]), int(pid[b])))) for a, b in got} == want
    assert all(a < b for a, b in got)
    assert len(db.dissimilar) == len(db.similar)
    dis = {tuple(map(int, p)) for p in db.dissimilar}
    dis_primitives = {tuple(sorted((int(pid[a]), int(pid[b])))) for a, b in dis}
    assert len(dis_primitives) == len(dis) and not (dis_primitives & want) and all(a < b for a, b in dis)
    assert stats.valid_edge_checks >= stats.candidates


def test_candidates_do_not_depend_on_chunking(robot, problems):
    db = synthetic_db(robot, problems, seed=1)
    cfg = MiningConfig()
    rows = np.arange(db.num_entries)
    a = candidate_pairs(db, rows, cfg)
    b = candidate_pairs(db, rows, cfg, chunk=7)
    np.testing.assert_array_equal(a, b)
    # Restricting to a subset keeps exactly the pairs inside it.
    sub = rows[rows % 2 == 0]
    c = candidate_pairs(db, sub, cfg)
    inside = np.isin(a[:, 0], sub) & np.isin(a[:, 1], sub)
    np.testing.assert_array_equal(c, a[inside])


def test_draws_are_a_function_of_the_pair():
    i, j = np.array([3, 5, 9]), np.array([4, 4, 1])
    a = gaussian_draws(11, i, j, 2, 8)
    b = gaussian_draws(11, i[::-1], j[::-1], 2, 8)[::-1]
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, gaussian_draws(11, i, j, 3, 8))
    big = gaussian_draws(0, np.arange(20000), np.zeros(20000, np.int64), 0, 8)
    assert abs(big.mean()) < 0.02 and abs(big.std() - 1) < 0.02


def test_valid_checker_agrees_with_valid_edges(robot, problems):
    db = synthetic_db(robot, problems, seed=2)
    valid = ValidChecker(robot, [p.scene for p in problems], device="cpu", batch=17)
    rng = np.random.default_rng(3)
    n = 60
    i = rng.integers(0, db.num_entries, n)
    near = near_draws(db, robot, i, rng.integers(0, db.num_entries, n), 0, MiningConfig())
    env = db.entry_problem[i]
    ok, checks = valid(env, db.samples, db.entry_prev[i], db.entry_next[i], near)
    for r, p in enumerate(problems):
        c = Checker(robot, p.scene, device="cpu")
        m = env == r
        ref = c.valid_edges(db.samples[db.entry_prev[i[m]]], near[m]) & c.valid_edges(near[m], db.samples[db.entry_next[i[m]]])
        np.testing.assert_array_equal(ok[m], ref)
    assert np.all(checks >= 1)


def test_primitive_pairs_merge_entries_of_one_primitive(robot, problems):
    db = synthetic_db(robot, problems[:1], n_entries=6)
    db.entry_key[:] = [[0, 0, 0]] * 3 + [[1, 0, 0]] * 3
    db.entry_code[:] = [5] * 3 + [6] * 3
    db.entry_x_proj[:] = np.r_[np.zeros((3, 10)), np.ones((3, 10))]
    ids = primitive_ids(db)
    assert len(set(ids[:3])) == len(set(ids[3:])) == 1 and ids[0] != ids[3]
    pairs = np.array([[0, 1], [1, 4], [4, 2], [5, 0], [3, 3]])
    np.testing.assert_array_equal(primitive_pairs(db, pairs), [[0, 3]])


def test_path_samples():
    critical = np.array([[0.0, 0], [1, 0], [1, 0.25]])
    s, c, seg = path_samples(critical, 0.3)
    np.testing.assert_allclose(s[c], critical)
    np.testing.assert_array_equal(seg, [0, 0, 0, 0, 1, 2])
    np.testing.assert_array_equal(c, [1, 0, 0, 0, 1, 1])
    assert np.all(np.linalg.norm(np.diff(s, axis=0), axis=1) <= 0.3 + 1e-12)
    s0, c0, _ = path_samples(critical, 0.0)
    np.testing.assert_array_equal(s0, critical)
    assert c0.all()
    # A config stored before these settings existed keeps what it was mined with.
    old = MiningConfig.from_dict({"sigma2": 0.2, "near_draws": 5})
    assert old.path_step == 0 and old.neighbourhood == "face" and math.isclose(old.draw_sigma, math.sqrt(0.2))
    with pytest.raises(ValueError):
        MiningConfig(neighbourhood="ball")


def test_dissimilar_sampling():
    similar = np.array([[0, 1], [2, 3]])
    d = sample_dissimilar(np.arange(10), 30, similar, seed=0, num_entries=10)
    assert len(d) == 30
    keys = {tuple(p) for p in d.tolist()}
    assert len(keys) == 30 and not keys & {(0, 1), (2, 3)} and all(a != b for a, b in keys)
    np.testing.assert_array_equal(d, sample_dissimilar(np.arange(10), 30, similar, seed=0, num_entries=10))
    u = sample_dissimilar(np.arange(10), 40, similar[:, ::-1], seed=0, num_entries=10, unordered=True)
    keys = {tuple(p) for p in u.tolist()}
    assert len(keys) == 40 and all(a < b for a, b in keys) and not keys & {(0, 1), (2, 3)}
    assert len(sample_dissimilar(np.arange(4), 10, similar, seed=0, num_entries=10, unordered=True)) == 4


def test_database_round_trip_and_append(robot, problems, tmp_path):
    db = synthetic_db(robot, problems[:1], n_entries=20)
    db.similar = np.array([[0, 1]])
    db.dissimilar = np.array([[1, 2]])
    db.pair_problems = np.array([0])
    path = tmp_path / "db.npz"
    db.save(path)
    back = FireDatabase.load(path)
    db.sample_critical[1::2] = False  # mining-only path samples: kept, and never retrieved
    db.save(path)
    back = FireDatabase.load(path)
    for name in ("entry_key", "entry_code", "entry_proj", "entry_x_proj", "samples", "sample_critical", "similar",
                 "dissimilar"):
        np.testing.assert_array_equal(getattr(back, name), getattr(db, name))
    np.testing.assert_array_equal(back.retrieval_entries, np.flatnonzero(db.entry_sample % 2 == 0))
    # A version-1 file (no sample_critical): every sample is critical.
    with np.load(path) as data:
        v1 = {k: v for k, v in data.items() if k != "sample_critical"}
    np.savez(tmp_path / "v1.npz", **v1)
    assert FireDatabase.load(tmp_path / "v1.npz").sample_critical.all()
    assert back.problem_sources == db.problem_sources
    assert back.digest() == db.digest()
    assert any("entries" in line for line in back.info_lines())
    # Appending keeps earlier rows and pairs.
    other = synthetic_db(robot, problems[1:], n_entries=10, seed=5)
    e = {k: getattr(other, f"entry_{k}") for k in ("key", "code", "proj", "x_proj", "sample", "prev", "next")}
    back.add_problem(99, "synthetic-99", other.problem_target[0], False, other.samples, e)
    assert back.num_entries == db.num_entries + other.num_entries
    np.testing.assert_array_equal(back.entry_sample[db.num_entries:], other.entry_sample + len(db.samples))
    np.testing.assert_array_equal(back.similar, db.similar)
    # Not a database.
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(DatabaseFormatError):
        FireDatabase.load(bad)
    whole = (tmp_path / "db.npz").read_bytes()
    for name, content in (("truncated.npz", whole[: len(whole) // 2]), ("empty.npz", b"")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(DatabaseFormatError, match="not a FIRE database"):
            FireDatabase.load(tmp_path / name)
    # Arrays that do not fit together (samples dropped, an index out of range): refused on loading.
    with np.load(tmp_path / "db.npz") as data:
        arrays = dict(data)
    np.savez(tmp_path / "nosamples.npz", **{k: v for k, v in arrays.items() if k != "samples"})
    arrays["entry_sample"] = arrays["entry_sample"] + len(arrays["samples"])
    np.savez(tmp_path / "badindex.npz", **arrays)
    with pytest.raises(DatabaseFormatError, match="not a valid FIRE database .sample_problem has shape"):
        FireDatabase.load(tmp_path / "nosamples.npz")
    with pytest.raises(DatabaseFormatError, match="entry_sample holds indices outside"):
        FireDatabase.load(tmp_path / "badindex.npz")
    assert not list(tmp_path.glob("*.tmp"))


def test_problem_without_entries_is_stored(tmp_path):
    """A path none of whose projections falls in an occupied local grid adds samples but no entries."""
    db = FireDatabase(dof=8, num_projections=10, side=0.08)
    none = {"proj": [], "key": [], "code": [], "x_proj": [], "sample": [], "prev": [], "next": []}
    db.add_problem(7, "empty-workspace", np.zeros(8), True, np.zeros((3, 8)), none)
    assert db.num_problems == 1 and len(db.samples) == 3 and db.entry_x_proj.shape == (0, 10)
    db.save(tmp_path / "db.npz")
    assert FireDatabase.load(tmp_path / "db.npz").num_problems == 1


def test_mine_names_bad_paths_and_keeps_its_inputs(tmp_path):
    """`firewarp mine` on a paths file with a malformed record: a one-line error naming it."""
    import json
    import shutil

    from click.testing import CliRunner

    from firewarp.cli.fire import mine

    problems = tmp_path / "problems"
    shutil.copytree(Path(__file__).resolve().parents[1] / "assets" / "scenes" / "demo", problems)
    paths = problems / "paths.jsonl"
    good = {"problem": 1, "status": "exact_solution", "valid": True}
    for record, needle in (({**good, "path": [[0.1] * 5] * 3}, "not N >= 2 waypoints of 8"),
                           ({**good, "path": [[0.1] * 8]}, "not N >= 2 waypoints"),
                           ({**good, "problem": "x", "path": [[0.1] * 8] * 2}, "problem must be a problem id")):
        paths.write_text(json.dumps(record) + "\n")
        r = CliRunner().invoke(mine, [str(problems), "--out", str(tmp_path / "db.npz"), "--device", "cpu"])
        assert r.exit_code == 1 and needle in r.output, r.output
        assert isinstance(r.exception, SystemExit)  # a ClickException, not a crash
        assert not (tmp_path / "db.npz").exists()
    before = paths.read_bytes()
    r = CliRunner().invoke(mine, [str(problems), "--out", str(paths), "--overwrite"])
    assert r.exit_code != 0 and "is the paths file" in r.output and paths.read_bytes() == before
