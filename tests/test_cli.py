"""`firewarp plan` / `firewarp validate` through click's CliRunner.

The problems are MBM-format files written in code (a plate in front of the robot), so the tests
run without the shared reference data; one test also plans shared MBM problems when present.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from firewarp.cli import main, read_results
from firewarp.datasets.mbm import write_problem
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
    recs = lines(out)
    assert [rec["problem"] for rec in recs] == [1, 2, 3]
    assert recs[2]["status"] == "invalid_start"
    assert any("blocker" in why for why in recs[2]["reason"]), recs[2]["reason"]
    assert "invalid_start: 3" in r.output

    r = invoke("validate", "--problems", problems, "--results", out, "--device", "cpu")
    assert r.exit_code == 0, r.output
    assert "2 valid, 0 invalid, 1 unsolved" in r.output

    # a path through the plate is caught: exit code 1, the failing segment and obstacle named
    recs[0]["path"] = [recs[0]["path"][0], recs[0]["path"][-1]]
    bad = tmp_path / "bad.jsonl"
    bad.write_text("".join(json.dumps(rec) + "\n" for rec in recs))
    r = invoke("validate", "--problems", problems, "--results", bad, "--device", "cpu")
    assert r.exit_code == 1
    assert "1 valid, 1 invalid, 1 unsolved" in r.output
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
    r = CliRunner().invoke(main, ["plan", "--problems", str(problems), "--out", str(tmp_path / "o.jsonl"),
                                  "--concurrent-retrieval"])
    assert r.exit_code != 0 and "--concurrent-retrieval are for fire, flame or static" in r.output, r.output
    assert not (tmp_path / "o.jsonl").exists()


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
