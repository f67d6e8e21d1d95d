"""`firewarp plan` / `firewarp validate` through click's CliRunner.

The problems are MBM-format files written in code (a plate in front of the robot), so the tests
run without the shared reference data; one test also plans shared MBM problems when present.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from firewarp.cli import main, read_results
from firewarp.datasets.mbm import write_problem
from firewarp.fire.database import FireDatabase
from firewarp.robot import FETCH_TUCK, RobotModel
from firewarp.scene import Primitive, Scene

GOALS = {  # under the plate (RRTConnect: ~0.1 s each)
    1: [0.252, -0.372, 1.259, 1.842, 0.409, 0.999, 0.919, 1.011],
    2: [0.055, 0.202, 1.043, -1.322, 0.249, 2.195, -1.326, 0.09],
}


def plate_scene(blocker: bool = False) -> Scene:
    prims = [Primitive("plate", "box", (0.5, 0.8, 0.04), np.array([0.8, 0.0, 0.6])),
             Primitive("leg", "box", (0.04, 0.04, 0.6), np.array([1.03, 0.35, 0.3]))]
    if blocker:  # at the tuck pose's gripper: the start state collides
        prims.append(Primitive("blocker", "sphere", (0.04,), np.array([0.05, -0.13, 0.84])))
    return Scene(prims, name="plate")


@pytest.fixture(scope="module")
def problems(tmp_path_factory) -> Path:
    """Problems 1, 2 (solvable) and 3 (start in collision) in MBM format."""
    robot = RobotModel.fetch()
    d = tmp_path_factory.mktemp("problems")
    start = dict(FETCH_TUCK)
    for pid, goal in GOALS.items():
        write_problem(d, pid, plate_scene(), start, dict(zip(robot.joint_names, goal)))
    write_problem(d, 3, plate_scene(blocker=True), start, dict(zip(robot.joint_names, GOALS[1])))
    return d


def invoke(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def plan(problems: Path, out: Path, *extra: str):
    return invoke("plan", "--problems", problems, "--out", out, "--time-limit", 5, "--seed", 5,
                  "--device", "cpu", *extra)


def test_plan_validate_and_resume(problems, tmp_path):
    out = tmp_path / "results.jsonl"
    r = plan(problems, out, "--ids", "1-2")
    assert r.exit_code == 0, r.output
    recs = lines(out)
    assert [rec["problem"] for rec in recs] == [1, 2]
    for rec in recs:
        assert rec["status"] == "exact_solution", rec["reason"]
        assert rec["planner"] == "rrtc:uniform:dd" and rec["seed"] == 5  # the default planner
        assert len(rec["joint_names"]) == 8 and rec["joint_names"][0] == "torso_lift_joint"
        path = np.array(rec["path"])
        assert path.shape[1] == 8 and len(path) >= 2 and rec["time_s"] > 0
        assert np.allclose(path[-1], GOALS[rec["problem"]])
    assert "solved 2/2" in r.output and "median" in r.output

    # resume: 1 and 2 are skipped, 3 (invalid start) is added; an unfinished last line is dropped
    with open(out, "a") as fh:
        fh.write('{"problem": 9, "status": "exa')
    r = plan(problems, out, "--ids", "1,2,3")
    assert r.exit_code == 0, r.output
    assert "1 problem(s)" in r.output and "2 already" in r.output and "unfinished" in r.output
    assert "already holds results of" not in r.output  # the same planner, sampler and dynamic domain
    recs = lines(out)
    assert [rec["problem"] for rec in recs] == [1, 2, 3]
    assert recs[2]["status"] == "invalid_start"
    assert any("blocker" in why for why in recs[2]["reason"]), recs[2]["reason"]
    assert "invalid_start: 3" in r.output

    r = invoke("validate", "--problems", problems, "--results", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    assert "2 valid, 0 invalid, 0 unsolved, 1 invalid start/goal" in r.output

    # a path through the plate is caught: exit code 1, the failing segment and obstacle named
    recs[0]["path"] = [recs[0]["path"][0], recs[0]["path"][-1]]
    bad = tmp_path / "bad.jsonl"
    bad.write_text("".join(json.dumps(rec) + "\n" for rec in recs))
    r = invoke("validate", "--problems", problems, "--results", bad, "--device", "cpu")
    assert r.exit_code == 1
    assert "1 valid, 1 invalid, 0 unsolved, 1 invalid start/goal" in r.output
    assert "problem 1: INVALID segment 0 at t=" in r.output


def test_read_results_tolerates_garbage(tmp_path):
    f = tmp_path / "r.jsonl"
    f.write_text('{"problem": 1, "status": "timeout"}\nnot json\n{"problem": 2, "stat')
    records, good, notes = read_results(f)
    assert [r["problem"] for r in records] == [1]
    assert good == len('{"problem": 1, "status": "timeout"}\nnot json\n') and len(notes) == 2


@pytest.mark.parametrize("args,needle", [
    (("--problems", "/nonexistent/problems"), "does not exist"),
    (("--ids", "5-1"), "5 > 1"),
    (("--ids", "abc"), "bad id range"),
    (("--ids", "7"), "not in"),
    (("--planner", "ompl:Nope"), "ompl:RRTConnect"),
    (("--planner", "ompl:Nope"), "unknown planner"),
    (("--planner", "rrt-connect"), "kernel planners rrtc, biest"),
    (("--time-limit", "nan"), "not a finite number"),
    (("--ids", "1-100000000"), "spans more than 1,000,000 ids"),
    (("--mix", "0.9"), "are for fire, flame or static"),
    (("--sampler", "static", "--db", __file__, "--mix", "1"), "0<x<1"),
])
def test_bad_input(problems, tmp_path, args, needle):
    base = {"--problems": str(problems), "--out": str(tmp_path / "o.jsonl")}
    argv = ["plan"]
    given = dict(zip(args[::2], args[1::2]))
    for k, v in {**base, **given}.items():
        argv += [k, v]
    r = CliRunner().invoke(main, argv)
    assert r.exit_code != 0
    assert needle in r.output, r.output
    assert "Traceback" not in r.output and not isinstance(r.exception, (TypeError, KeyError, AttributeError))
    assert not (tmp_path / "o.jsonl").exists() or (tmp_path / "o.jsonl").read_text() == ""


def test_malformed_yaml(problems, tmp_path):
    d = tmp_path / "broken"
    d.mkdir()
    for f in problems.glob("*0001.yaml"):
        (d / f.name).write_text(f.read_text())
    (d / "request0001.yaml").write_text("start_state: [unclosed\n")
    r = CliRunner().invoke(main, ["plan", "--problems", str(d), "--out", str(tmp_path / "o.jsonl")])
    assert r.exit_code != 0 and "malformed problem 1" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["plan", "--problems", str(tmp_path / "empty_dir_missing"),
                                  "--out", str(tmp_path / "o.jsonl")])
    assert r.exit_code != 0


def test_validate_bad_input(problems, tmp_path):
    r = CliRunner().invoke(main, ["validate", "--problems", str(problems), "--results", str(tmp_path / "nope.jsonl")])
    assert r.exit_code != 0 and "does not exist" in r.output
    (tmp_path / "empty.jsonl").write_text("")
    r = CliRunner().invoke(main, ["validate", "--problems", str(problems), "--results", str(tmp_path / "empty.jsonl")])
    assert r.exit_code != 0 and "no results" in r.output


def test_plan_shared_mbm(shared_data, tmp_path):
    directory = shared_data / "mbm" / "problems" / "bookshelf_small"
    if not directory.is_dir():
        pytest.skip(f"{directory} not found")
    out = tmp_path / "bs.jsonl"
    r = invoke("plan", "--problems", directory, "--ids", "29,43", "--time-limit", 10, "--out", out,
               "--device", "cpu")
    assert r.exit_code == 0, r.output
    recs = lines(out)
    assert [rec["problem"] for rec in recs] == [29, 43]
    assert all(rec["status"] in ("exact_solution", "timeout", "approximate_solution") for rec in recs)
    assert any(rec["status"] == "exact_solution" for rec in recs), [rec["status"] for rec in recs]
    r = invoke("validate", "--problems", directory, "--results", out, "--device", "cpu")
    assert r.exit_code == 0 and " 0 invalid" in r.output, r.output


def test_group_lists_commands_and_survives_broken_ones(monkeypatch):
    r = CliRunner().invoke(main, ["--help"])
    assert r.exit_code == 0 and "plan" in r.output and "validate" in r.output
    monkeypatch.setitem(main.lazy_commands, "broken", "firewarp.no_such_module:cmd")
    r = CliRunner().invoke(main, ["broken", "--x"])
    assert r.exit_code != 0 and "unavailable" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["plan", "--help"])
    assert r.exit_code == 0 and "--time-limit" in r.output


def test_plan_and_validate_against_sensed_clouds(problems, tmp_path):
    """--sensed swaps each problem's scene for its point cloud (voxel backend); clear errors otherwise."""
    import shutil

    d = tmp_path / "sensed"
    d.mkdir()
    for name in ("scene0001.yaml", "request0001.yaml", "scene0002.yaml", "request0002.yaml"):
        shutil.copy(problems / name, d / name)
    # Problem 1's cloud: points on the plate's top face only, as a camera above it would see them.
    xs, ys = np.meshgrid(np.linspace(0.55, 1.05, 26), np.linspace(-0.4, 0.4, 41))
    np.save(d / "scene_sensed0001.npy", np.c_[xs.ravel(), ys.ravel(), np.full(xs.size, 0.62)].astype(np.float32))
    out = tmp_path / "sensed.jsonl"
    r = invoke("plan", "--problems", d, "--ids", "1", "--planner", "rrtc", "--range", "tuned", "--sensed",
               "--backend", "voxels", "--time-limit", 10, "--device", "cpu", "--out", out)
    assert r.exit_code == 0, r.output
    rec = lines(out)[0]
    assert rec["status"] == "exact_solution", rec["reason"]
    assert rec["stats"]["backend"] == "voxels"
    r = invoke("validate", "--problems", d, "--results", out, "--sensed", "--backend", "voxels", "--device", "cpu")
    assert r.exit_code == 0 and "1 valid, 0 invalid" in r.output, r.output
    # the wrong backend, and a problem without a cloud, are refused before planning
    r = invoke("plan", "--problems", d, "--ids", "1", "--sensed", "--out", tmp_path / "x.jsonl")
    assert r.exit_code != 0 and "--backend voxels" in r.output
    r = invoke("plan", "--problems", d, "--ids", "2", "--sensed", "--backend", "voxels", "--out", tmp_path / "y.jsonl")
    assert r.exit_code != 0 and "no sensed cloud" in r.output
    assert not (tmp_path / "y.jsonl").exists()


def test_concurrent_retrieval_needs_an_experience_sampler(problems, tmp_path):
    for flags in (["--concurrent-retrieval"], ["--retrieve-after", "100"]):
        r = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "o.jsonl"),
                                      *flags])
        assert r.exit_code != 0 and "--retrieve-after are for fire, flame or static" in r.output, r.output
        assert not (tmp_path / "o.jsonl").exists()
    (tmp_path / "db.npz").write_bytes(b"")
    r = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "o.jsonl"),
                                  "--sampler", "static", "--db", str(tmp_path / "db.npz"), "--concurrent-retrieval",
                                  "--retrieve-after", "100"])
    assert r.exit_code != 0 and "choose one" in r.output and not (tmp_path / "o.jsonl").exists(), r.output
    # FIRE's query options are FIRE's; a distance is positive (inf: every grid) and a number
    for flags, why in ((["--sampler", "static", "--query-near", "0.2"], "--query-near is for --sampler fire"),
                       (["--sampler", "static", "--query-targets", "goal"], "--query-targets is for --sampler fire"),
                       (["--sampler", "static", "--connect-components", "50"], "is for --experience connect"),
                       (["--sampler", "static", "--interim-sampler", "static"], "needs --retrieve-after N and --db"),
                       (["--sampler", "static", "--retrieve-at-once-enclosed", "21"], "needs --retrieve-after N"),
                       (["--sampler", "static", "--retrieve-after", "9", "--retrieve-at-once-enclosed", "27"],
                        "not in the range 1<=x<=26"),
                       (["--sampler", "fire", "--query-near", "0"], "not in the range x>0"), (["--sampler", "fire", "--query-near", "nan"],
                                                                          "not a finite number")):
        r = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "o.jsonl"),
                                      "--db", str(tmp_path / "db.npz"), *flags])
        assert r.exit_code != 0 and why in r.output and not (tmp_path / "o.jsonl").exists(), r.output


def test_damaged_experience_files_stop_plan_before_planning(problems, tmp_path):
    (tmp_path / "db.npz").write_bytes(b"not a database")
    (tmp_path / "model.pt").write_bytes(b"not a model")
    for argv in (["--sampler", "static", "--db", tmp_path / "db.npz"],
                 ["--sampler", "fire", "--db", tmp_path / "db.npz", "--model", tmp_path / "model.pt"]):
        r = invoke("plan", "--problems", problems, "--out", tmp_path / "o.jsonl", *argv)
        assert r.exit_code != 0 and "cannot load the experience" in r.output and "not a FIRE database" in r.output
        assert "Traceback" not in r.output and not (tmp_path / "o.jsonl").exists()


def test_plan_keeps_its_results_file_when_inputs_are_bad(problems, tmp_path):
    out = tmp_path / "keep.jsonl"
    assert plan(problems, out, "--ids", "1").exit_code == 0
    kept = out.read_bytes()
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in problems.glob("*000[12].yaml"):
        (broken / f.name).write_text(f.read_text())
    (broken / "scene0002.yaml").write_text("world:\n  collision_objects: [\n")
    r = CliRunner().invoke(main, ["plan", "--problems", str(broken), "--out", str(out), "--overwrite"])
    assert r.exit_code != 0 and "malformed problem 2" in r.output
    assert out.read_bytes() == kept  # --overwrite replaces it only once every input has been read
    # A file that is not a results file is never appended to (nor read as one by validate).
    other = tmp_path / "db.npz"
    other.write_bytes(b"PK\x03\x04 binary\n\x00\xff\n")
    for argv in (["plan", "--problems", str(problems), "--out", str(other)],
                 ["validate", "--problems", str(problems), "--results", str(other)]):
        r = CliRunner().invoke(main, argv)
        assert r.exit_code != 0 and "holds no plan results" in r.output and "Traceback" not in r.output
        assert r.output.count("warning") == 0
    assert other.read_bytes() == b"PK\x03\x04 binary\n\x00\xff\n"


def test_scene_without_world_and_unknown_device_are_refused(problems, tmp_path):
    cut = tmp_path / "cut"
    cut.mkdir()
    for f in problems.glob("*0001.yaml"):
        (cut / f.name).write_text(f.read_text())
    (cut / "scene0001.yaml").write_text("name: plate\nrobot_state: {}\n")  # cut before its world
    r = CliRunner().invoke(main, ["plan", "--problems", str(cut), "--out", str(tmp_path / "o.jsonl")])
    assert r.exit_code != 0 and "no 'world' mapping" in r.output
    text = (problems / "scene0001.yaml").read_text()
    at = text.index("position:")
    (cut / "scene0001.yaml").write_text(text[:at] + text[at:].replace("- ", "- .nan #", 1))  # an obstacle nowhere
    r = CliRunner().invoke(main, ["plan", "--problems", str(cut), "--out", str(tmp_path / "o.jsonl")])
    assert r.exit_code != 0 and "must be 3 finite numbers" in r.output, r.output
    for device, needle in (("foo", "unknown device 'foo'"), ("cuda:7", "requested but Warp found")):
        r = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "o.jsonl"),
                                      "--device", device])
        assert r.exit_code == 2 and needle in r.output and not (tmp_path / "o.jsonl").exists()


def test_validate_reports_a_malformed_path_as_invalid(problems, tmp_path):
    robot = RobotModel.fetch()
    results = tmp_path / "r.jsonl"
    good = {"status": "exact_solution", "joint_names": robot.joint_names}
    results.write_text("\n".join(json.dumps({**good, "problem": i, "path": path}) for i, path in (
        (1, [[0.1] * 5, [0.2] * 5]), (2, [[0.1] * 8, ["abc"] * 8]))) + "\n")
    r = CliRunner().invoke(main, ["validate", "--problems", str(problems), "--results", str(results)])
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert r.output.count("the path is not an N x 8 array of joint values") == 2


def test_a_damaged_sensed_cloud_is_a_clear_error(problems, tmp_path):
    d = tmp_path / "sensed"
    d.mkdir()
    for f in problems.glob("*0001.yaml"):
        (d / f.name).write_text(f.read_text())
    from firewarp.datasets.generate import sensed_cloud_path

    for content in (b"\x93NUMPY garbage", None):
        path = sensed_cloud_path(d, 1)
        if content is None:
            np.save(path, np.zeros((5, 2)))
        else:
            path.write_bytes(content)
        r = CliRunner().invoke(main, ["plan", "--problems", str(d), "--sensed", "--backend", "voxels",
                                      "--out", str(tmp_path / "o.jsonl")])
        assert r.exit_code != 0 and "unreadable sensed cloud" in r.output and "Traceback" not in r.output


# ---------------------------------------------------------------------------------- one writer per file
def test_exclusive_refuses_a_second_holder_and_cleans_up(tmp_path):
    from firewarp.jsonl import FileLockedError, exclusive

    target = tmp_path / "new" / "r.jsonl"
    with exclusive(target):
        assert (tmp_path / "new" / "r.jsonl.lock").exists()
        with pytest.raises(FileLockedError, match="another firewarp process is writing it"):
            with exclusive(target):
                pass
    assert not (tmp_path / "new").exists()  # lock file and the folder made for it removed
    with exclusive(target):  # free again
        pass


def test_a_second_writer_of_a_results_file_is_refused(problems, tmp_path):
    from firewarp.jsonl import exclusive

    out = tmp_path / "r.jsonl"
    out.write_text('{"problem": 1, "status": "timeout"}\n')
    before = out.read_bytes()
    paths = tmp_path / "paths.jsonl"
    paths.write_text('{"id": 1, "problem": 1, "status": "abort"}\n')
    experiment = tmp_path / "e.yaml"
    experiment.write_text("name: e\n")
    db = tmp_path / "db.npz"
    commands = {  # (the file each writes) -> its command line
        out: ["plan", "--problems", problems, "--out", out, "--device", "cpu"],
        paths: ["solve", problems, "--out", paths, "--workers", "1", "--no-progress"],
        db: ["mine", problems, "--paths", paths, "--out", db, "--device", "cpu"],
        tmp_path / "bench": ["bench", experiment, "--out", tmp_path / "bench"],
    }
    for written, argv in commands.items():
        lock = written / ".lock" if written.name == "bench" else None
        with exclusive(written, lock):
            r = CliRunner().invoke(main, [str(a) for a in argv])
        assert r.exit_code == 1, (argv[0], r.output)
        assert f"{written}: another firewarp process is writing it" in r.output, r.output
        assert r.output.count("\n") == 1 and "Traceback" not in r.output
    assert out.read_bytes() == before and paths.read_text().count("\n") == 1 and not db.exists()


# ---------------------------------------------------------------------------------- options and reports
def test_seed_zero_is_the_default(problems, tmp_path):
    default, zero = tmp_path / "default.jsonl", tmp_path / "zero.jsonl"
    for out, extra in ((default, ()), (zero, ("--seed", "0"))):
        r = invoke("plan", "--problems", problems, "--ids", "1", "--out", out, "--device", "cpu", *extra)
        assert r.exit_code == 0, r.output
    a, b = lines(default)[0], lines(zero)[0]
    assert a["seed"] == b["seed"] == 0 and a["path"] == b["path"]
    assert "[default: 0" in invoke("plan", "--help").output


def test_a_results_file_of_another_planner_is_explained(problems, tmp_path):
    out = tmp_path / "r.jsonl"
    r = invoke("plan", "--problems", problems, "--ids", "1", "--out", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    r = invoke("plan", "--problems", problems, "--ids", "1", "--out", out, "--device", "cpu", "--no-dynamic-domain")
    assert r.exit_code == 0, r.output
    assert ("already holds results of rrtc:uniform:dd (rrtc, uniform sampler, dynamic domain); those problems "
            "are skipped, not re-planned with rrtc:uniform (rrtc, uniform sampler, no dynamic domain)") in r.output
    assert "dd = dynamic domain" in " ".join(invoke("plan", "--help").output.split())


def test_mine_says_which_problems_it_skips(problems, tmp_path):
    out = tmp_path / "r.jsonl"
    r = invoke("plan", "--problems", problems, "--ids", "1", "--out", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    paths = tmp_path / "paths.jsonl"
    solved = lines(out)[0]
    paths.write_text(json.dumps(solved) + "\n"
                     + json.dumps({**solved, "problem": 2, "valid": False}) + "\n"
                     + json.dumps({"problem": 3, "status": "abort", "path": []}) + "\n")
    r = invoke("mine", problems, "--paths", paths, "--out", tmp_path / "db.npz", "--pair-problems", "0",
               "--device", "cpu", "--no-progress")
    assert r.exit_code == 0, r.output
    assert (f"skipping 2 problem(s) of {paths} without a valid solved path (1 abort, 1 failed solve's re-check)"
            in r.output)
    assert "1 problem(s) added" in r.output


def test_mine_reads_several_directories(problems, tmp_path):
    """One database from two problem directories (one per scene type): both directories' problems and
    sources, mined once; a --paths list that does not match the directories is refused."""
    out = tmp_path / "r.jsonl"
    r = invoke("plan", "--problems", problems, "--ids", "1,2", "--out", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    first, second = tmp_path / "one.jsonl", tmp_path / "two.jsonl"
    first.write_text(json.dumps(lines(out)[0]) + "\n")
    second.write_text(json.dumps(lines(out)[1]) + "\n")
    other = tmp_path / "other"
    shutil.copytree(problems, other)
    db_path = tmp_path / "db.npz"
    r = invoke("mine", problems, other, "--paths", first, "--paths", second, "--out", db_path,
               "--pair-problems", "0", "--device", "cpu", "--no-progress")
    assert r.exit_code == 0, r.output
    assert "2 problem(s) added" in r.output
    db = FireDatabase.load(db_path)
    assert sorted(int(i) for i in db.problem_ids) == [1, 2]
    assert db.meta["sources"] == [str(problems.resolve()), str(other.resolve())]
    assert {Path(s).parent for s in db.problem_sources} == {problems.resolve(), other.resolve()}
    r = invoke("mine", problems, other, "--paths", first, "--out", tmp_path / "x.npz", "--device", "cpu")
    assert r.exit_code != 0 and "--paths names 1 file(s) for 2 directories" in r.output
    assert not (tmp_path / "x.npz").exists()


def test_solve_help_describes_every_option():
    text = " ".join(invoke("solve", "--help").output.split())
    for needle in ("Planning time per problem", "longest extension of a tree step", "Base seed"):
        assert needle in text


def test_python_dash_m_firewarp(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "firewarp", "--help"], capture_output=True, text=True, cwd=tmp_path,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("Usage: firewarp") and "plan" in r.stdout and "bench" in r.stdout


# ---------------------------------------------------------------------------------- files and devices
def test_databases_and_models_get_an_ordinary_files_mode(tmp_path):
    import os
    import stat

    from firewarp.fire.database import FireDatabase
    from firewarp.fire.encoder import FireEncoder, save_model
    from firewarp.jsonl import atomic_write

    old = os.umask(0o022)
    try:
        FireDatabase(dof=8, num_projections=10, side=0.08).save(tmp_path / "db.npz")
        save_model(tmp_path / "model.pt", FireEncoder())
        kept = tmp_path / "kept.bin"
        kept.write_bytes(b"old")
        kept.chmod(0o600)
        with atomic_write(kept) as fh:
            fh.write(b"new")
        with pytest.raises(RuntimeError), atomic_write(kept) as fh:
            fh.write(b"half")
            raise RuntimeError("interrupted")
    finally:
        os.umask(old)
    mode = lambda p: stat.S_IMODE(p.stat().st_mode)  # noqa: E731
    assert mode(tmp_path / "db.npz") == mode(tmp_path / "model.pt") == 0o644
    assert mode(kept) == 0o600 and kept.read_bytes() == b"new"  # an existing file keeps its mode
    assert FireDatabase.load(tmp_path / "db.npz").num_problems == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db.npz", "kept.bin", "model.pt"]  # no temporaries


def test_kernel_compilation_is_announced_once(tmp_path, monkeypatch):
    """A firewarp kernel module missing from Warp's cache is announced before it is built, once."""
    import importlib.util
    import uuid

    from firewarp.device import compile_notice, init_warp

    wp = init_warp()
    source = tmp_path / "probe.py"
    source.write_text("import warp as wp\n\n\n@wp.kernel\ndef probe(a: wp.array(dtype=float)):\n"
                      f"    a[wp.tid()] = {uuid.uuid4().int % 1000}.0\n")
    name = f"firewarp.probe_{uuid.uuid4().hex[:8]}"
    spec = importlib.util.spec_from_file_location(name, source)
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path / "cache"))
    calls = []
    with compile_notice(lambda: calls.append(1)):
        wp.load_module(probe, device="cpu")  # not cached: announced
        wp.launch(probe.probe, dim=2, inputs=[wp.zeros(2, dtype=float, device="cpu")], device="cpu")
    assert calls == [1]
    fresh = importlib.util.module_from_spec(importlib.util.spec_from_file_location(name, source))
    with compile_notice(lambda: calls.append(2)):
        wp.load_module(fresh, device="cpu")  # the same source: in the cache now, so no notice
    assert calls == [1]


def test_the_missing_cuda_driver_warning_only_when_cuda_is_asked_for(tmp_path):
    import subprocess
    import sys

    def run(code):
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300).stderr

    if "NVIDIA CUDA driver" not in run("import warp; warp.init()"):
        pytest.skip("Warp finds a CUDA driver here: it prints no warning")
    assert "NVIDIA CUDA driver" not in run("from firewarp.device import resolve_device; resolve_device('cpu')")
    asked = run("from firewarp.device import resolve_device\ntry:\n    resolve_device('cuda')\n"
                "except RuntimeError as exc:\n    print(exc)\n")
    assert "NVIDIA CUDA driver" in asked
    late = run("from firewarp.device import init_warp, resolve_device\ninit_warp()\ntry:\n"
               "    resolve_device('cuda')\nexcept RuntimeError as exc:\n    import sys; print(exc, file=sys.stderr)\n")
    assert "no CUDA device (Warp CUDA warning: Could not find or load the NVIDIA CUDA driver" in late


def test_quick_experience_paths_mean_the_working_directory(tmp_path, monkeypatch):
    """`bench --quick --out q` from outside the experiment's checkout finds the tiny DB/model it built."""
    from firewarp.bench import quick as quick_mode
    from firewarp.bench.experiment import Experiment

    exp = Experiment.from_dict({
        "name": "e", "planners": [{"name": "rrtc", "planner": "rrtc"}],
        "samplers": ["uniform", {"name": "fire", "kind": "fire", "db": "data/db.npz", "model": "data/model.pt"}],
        "sets": [{"name": "s", "path": "problems"}], "quick": {"experience": {"path": "problems"}}},
        source="e.yaml", root=str(tmp_path / "checkout")).quick_variant()

    def build(exp, out, device, log):  # what build_tiny_experience leaves (its solve/mine/train: slow)
        out.mkdir(parents=True)
        for name in ("db.npz", "model.pt", "flame.npz"):
            (out / name).write_bytes(b"")
        return out / "db.npz", out / "model.pt", out / "flame.npz"

    monkeypatch.setattr(quick_mode, "build_tiny_experience", build)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    quick, notes = quick_mode.prepare_quick(exp, Path("q"), "cpu", lambda message: None)
    assert notes and quick.missing_files() == []
    assert quick.resolve(quick.samplers[1].db) == tmp_path / "elsewhere" / "q" / "quick-experience" / "db.npz"


def test_plan_with_the_parallel_planner(problems, tmp_path):
    """--planner prrtc (parallel-expansion RRT-Connect) plans and records like rrtc; its paths pass
    validate; settings it cannot take stop before planning."""
    out = tmp_path / "p.jsonl"
    r = plan(problems, out, "--planner", "prrtc", "--ids", "1,2,3")
    assert r.exit_code == 0, r.output
    recs = {rec["problem"]: rec for rec in lines(out)}
    assert {recs[1]["status"], recs[2]["status"], recs[3]["status"]} == {"exact_solution", "invalid_start"}
    assert recs[1]["planner"] == "prrtc:uniform:dd" and recs[1]["stats"]["range"] == 0.5
    v = invoke("validate", "--problems", problems, "--results", out)
    assert v.exit_code == 0 and "2 valid, 0 invalid" in v.output, v.output
    for flags, why in ((["--experience", "connect"], "rrtc's, not prrtc's"),
                       (["--retrieve-after", "10"], "no --concurrent-retrieval or --retrieve-after")):
        bad = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "x.jsonl"),
                                        "--planner", "prrtc", "--sampler", "static", "--db", str(out), *flags])
        assert bad.exit_code != 0 and why in bad.output and not (tmp_path / "x.jsonl").exists(), bad.output
