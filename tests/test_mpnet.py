"""MPNet-SMP (`firewarp.fire.mpnet`): training, numpy inference against torch, the bidirectional
rollout, the sampler in `plan_query`, and `firewarp train-mpnet` / `plan --sampler mpnet`.

The problems are MBM-format files written in code (a plate in front of the robot, as tests/test_cli.py),
solved by the kernel RRT-Connect here; a tiny model trains on them on the CPU in about a second.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from firewarp.cli import main
from firewarp.collision import Checker
from firewarp.datasets.mbm import list_problems, load_problem, write_problem
from firewarp.fire.mining import read_paths, record_path
from firewarp.fire.mpnet import (InferenceMpnet, Mpnet, MpnetConfig, MpnetRetriever, MpnetTrainConfig, build_path_data,
                                 load_mpnet, path_pairs, predict_path, scale_points, train_mpnet, workspace_points)
from firewarp.robot import FETCH_TUCK, RobotModel
from firewarp.scene import Primitive, Scene

torch.set_num_threads(1)

GOALS = {  # under the plate (tests/test_cli.py's)
    1: [0.252, -0.372, 1.259, 1.842, 0.409, 0.999, 0.919, 1.011],
    2: [0.055, 0.202, 1.043, -1.322, 0.249, 2.195, -1.326, 0.09],
}
SMALL = MpnetConfig(points=64, point_hidden=(16, 32), latent=8, hidden=(64, 32))  # a tiny network


def plate_scene() -> Scene:
    return Scene([Primitive("plate", "box", (0.5, 0.8, 0.04), np.array([0.8, 0.0, 0.6])),
                  Primitive("leg", "box", (0.04, 0.04, 0.6), np.array([1.03, 0.35, 0.3]))], name="plate")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.fetch()


@pytest.fixture(scope="module")
def solved(tmp_path_factory, robot):
    """(problem directory, paths file): problems 1 and 2 solved by `firewarp plan` (uniform rrtc)."""
    d = tmp_path_factory.mktemp("mpnet-problems")
    for pid, goal in GOALS.items():
        write_problem(d, pid, plate_scene(), dict(FETCH_TUCK), dict(zip(robot.joint_names, goal)))
    paths = d / "paths.jsonl"
    r = invoke("plan", "--problems", d, "--out", paths, "--time-limit", 5, "--seed", 3, "--device", "cpu")
    assert r.exit_code == 0 and "solved 2/2" in r.output, r.output
    return d, paths


@pytest.fixture(scope="module")
def data(solved, robot):
    d, paths = solved
    files = {f.id: f for f in list_problems(d)}
    records = sorted(read_paths(paths), key=lambda r: int(r["problem"]))
    problems = [load_problem(files[int(r["problem"])], robot) for r in records]
    return problems, build_path_data(problems, [record_path(r, robot) for r in records], robot, SMALL)


@pytest.fixture(scope="module")
def model_file(data, robot, tmp_path_factory):
    out = tmp_path_factory.mktemp("mpnet-model") / "mpnet.pt"
    metrics = train_mpnet(data[1], out, robot, MpnetTrainConfig(epochs=20, val_fraction=0.0, model=SMALL),
                          resume=False, log=lambda m: None)
    assert metrics["epoch"] == 20 and np.isfinite(metrics["train_loss"])
    return out


def test_path_pairs_run_both_ways():
    path = np.arange(12.0).reshape(3, 4)
    x, target, nxt = path_pairs(path)
    np.testing.assert_array_equal(x, path[[0, 1, 2, 1]])
    np.testing.assert_array_equal(nxt, path[[1, 2, 1, 0]])
    np.testing.assert_array_equal(target, path[[2, 2, 0, 0]])


def test_workspace_points_cover_the_occupied_blocks(robot):
    checker = Checker(robot, plate_scene(), device="cpu")
    occ = checker.packed_occupancy
    g = len(occ.keys)
    assert g > 0
    for n in (g // 3, g, 3 * g):  # subsampled, all, repeated
        pts = workspace_points(occ, n)
        assert pts.shape == (n, 4) and (pts[:, 3] > 0).all() and (pts[:, 3] <= 1).all()
        centres = (occ.keys * 4 + 2) * occ.grid.size
        assert np.isin(pts[:, :3].round(6), centres.round(6)).all(axis=1).all()
        assert len(np.unique(pts[:, :3], axis=0)) == min(n, g)
    # centres lie on the plate or the leg
    pts = workspace_points(occ, g)
    assert (np.abs(pts[:, 2] - 0.6) < 0.08).sum() > g / 2
    assert not workspace_points(type(occ)(occ.grid, occ.keys[:0], occ.codes[:0]), 8).any()


def test_training_is_deterministic_and_resumable(data, robot, tmp_path):
    cfg = MpnetTrainConfig(epochs=4, val_fraction=0.5, model=SMALL, seed=7)
    full = train_mpnet(data[1], tmp_path / "a.pt", robot, cfg, resume=False, log=lambda m: None)
    train_mpnet(data[1], tmp_path / "b.pt", robot, MpnetTrainConfig(epochs=2, val_fraction=0.5, model=SMALL, seed=7),
                resume=False, log=lambda m: None)
    resumed = train_mpnet(data[1], tmp_path / "b.pt", robot, cfg, log=lambda m: None)  # epochs 3-4
    assert resumed["train_loss"] == full["train_loss"] and resumed["val_loss"] == full["val_loss"]
    a, b = load_mpnet(tmp_path / "a.pt")[0].state_dict(), load_mpnet(tmp_path / "b.pt")[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    payload = torch.load(tmp_path / "a.pt", weights_only=True)
    assert payload["pairs"] == len(data[1].x) and payload["problems"] == 2 and payload["connect_distance"] > 0


def test_numpy_inference_equals_torch(data, model_file):
    model, payload = load_mpnet(model_file)
    fast = InferenceMpnet(model, payload["connect_distance"])
    rng = np.random.default_rng(0)
    points = data[1].points[0]
    with torch.no_grad():
        scaled = scale_points(points, model.box_mid.numpy(), model.box_half.numpy())
        z_ref = model.encode(torch.as_tensor(scaled, dtype=torch.float32)[None])[0].numpy()
        np.testing.assert_allclose(fast.encode(points), z_ref, rtol=1e-5, atol=1e-5)
        for _ in range(5):
            x, target = rng.uniform(-1, 1, (2, 8))
            mid, half = model.joint_mid.numpy(), model.joint_half.numpy()
            ref = model.step(torch.as_tensor(z_ref)[None], torch.as_tensor((x - mid) / half, dtype=torch.float32)[None],
                             torch.as_tensor((target - mid) / half, dtype=torch.float32)[None])[0].numpy()
            np.testing.assert_allclose(fast.step(z_ref, x, target), ref * half + mid, rtol=1e-5, atol=1e-5)


def test_rollout_runs_from_start_to_goal(data, model_file, robot):
    problems = data[0]
    model, payload = load_mpnet(model_file)
    for problem in problems:
        checker = Checker(robot, problem.scene, device="cpu")
        for steps in (0, 1, 6, 40):
            path = predict_path(checker, problem.start, problem.goal, steps=steps, model_path=model_file)
            assert path.ndim == 2 and path.shape[1] == robot.dof and 2 <= len(path) <= steps + 2
            assert np.array_equal(path[0], problem.start) and np.array_equal(path[-1], problem.goal)
            assert (path >= robot.lower - 1e-9).all() and (path <= robot.upper + 1e-9).all()
        # a model given directly predicts the same
        np.testing.assert_array_equal(predict_path(checker, problem.start, problem.goal, 6,
                                                   model=InferenceMpnet(model, payload["connect_distance"])),
                                      predict_path(checker, problem.start, problem.goal, 6, model_path=model_file))
    # The ends join as soon as they are close and the segment between them is free: a start next to
    # the goal is a two-waypoint path.
    checker = Checker(robot, problems[0].scene, device="cpu")
    goal = problems[0].goal
    near = goal + 0.01
    path = predict_path(checker, near, goal, steps=40, model_path=model_file)
    assert len(path) == 2


def test_the_sampler_plans_and_the_path_revalidates(data, model_file, robot):
    from firewarp.fire.retrieval import make_sampler
    from firewarp.planning.validate import validate_path
    from firewarp.query import SamplerSpec, plan_query

    problem = data[0][0]
    checker = Checker(robot, problem.scene, device="cpu")
    retrieved = make_sampler("mpnet", problem.scene, problem.start, problem.goal, checker, None, str(model_file))
    s = retrieved.sampler
    assert s.name == "mpnet" and s.mix == 0.5 and s.sigma2 == 0.2 and len(s.centers) >= 2
    assert retrieved.time_s > 0 and retrieved.stats.gmm_components == len(s.centers)
    assert retrieved.stats.retrieved_entries >= 2
    assert retrieved.stats.query_primitives == len(checker.packed_occupancy.keys)
    steps = np.linalg.norm(np.diff(s.centers, axis=0), axis=1)
    assert steps.max() <= 0.2 + 1e-9  # waypoints and points every <= 0.2 between them
    np.testing.assert_array_equal(s.centers[0], problem.start)
    np.testing.assert_array_equal(s.centers[-1], problem.goal)

    result = plan_query("rrtc", robot, checker, problem, 5.0, seed=1,
                        sampler=SamplerSpec("mpnet", None, str(model_file)))
    assert result.status.value == "exact_solution", result.reason
    assert result.planner == "rrtc:mpnet" and result.stats.sampler == "mpnet"
    assert result.stats.retrieval_s > 0 and result.stats.gmm_components > 0
    check = validate_path(np.asarray(result.path), problem.start, problem.goal, checker, robot)
    assert check.valid, check.describe()


def test_the_retriever_refuses_a_fire_model_and_other_robots(tmp_path, model_file, data, robot):
    from firewarp.fire.encoder import FireEncoder, save_model
    from firewarp.fire.mpnet import MpnetFormatError

    save_model(tmp_path / "fire.pt", FireEncoder())
    with pytest.raises(MpnetFormatError, match="is a FIRE encoder"):
        MpnetRetriever.from_file(tmp_path / "fire.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(MpnetFormatError, match="not a readable MPNet model"):
        MpnetRetriever.from_file(tmp_path / "junk.pt")
    retriever = MpnetRetriever.from_file(model_file)
    checker = Checker(robot, data[0][0].scene, device="cpu")
    with pytest.raises(ValueError, match="plans 8 joints"):
        retriever.retrieve(checker, np.zeros(7), np.zeros(8))
    assert Mpnet(SMALL).num_parameters() < Mpnet().num_parameters()


def test_cli_train_mpnet_then_plan(solved, tmp_path):
    d, paths = solved
    model = tmp_path / "mpnet.pt"
    r = invoke("train-mpnet", d, "--out", model, "--epochs", 3, "--paths", paths, "--seed", 1)
    assert r.exit_code == 0, r.output
    assert "MPNet: 2 problems" in r.output and "waypoint pairs" in r.output
    assert "trained 3 epochs in" in r.output and "final train loss" in r.output
    again = invoke("train-mpnet", d, "--out", model, "--epochs", 3, "--paths", paths, "--seed", 2)
    assert again.exit_code != 0 and "other settings" in again.output  # resume refuses other settings
    out = tmp_path / "plan.jsonl"
    r = invoke("plan", "--problems", d, "--out", out, "--time-limit", 5, "--seed", 4, "--device", "cpu",
               "--sampler", "mpnet", "--model", model)
    assert r.exit_code == 0 and "solved 2/2" in r.output, r.output
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert {rec["planner"] for rec in records} == {"rrtc:mpnet:dd"}
    assert all(rec["stats"]["sampler"] == "mpnet" and rec["stats"]["gmm_components"] > 0 for rec in records)
    r = invoke("validate", "--problems", d, "--results", out, "--device", "cpu")
    assert r.exit_code == 0 and "2 valid, 0 invalid" in r.output, r.output


@pytest.mark.parametrize("extra,needle", [
    (("--sampler", "mpnet"), "--sampler mpnet needs --model"),
    (("--sampler", "mpnet", "--model", "/nonexistent/m.pt"), "does not exist"),
    (("--sampler", "mpnet", "--model", "{fire}"), "is a FIRE encoder ('firewarp train'), not an MPNet model"),
    (("--sampler", "mpnet", "--model", "{junk}"), "not a readable MPNet model"),
    (("--sampler", "mpnet", "--model", "{mpnet}", "--db", "{mpnet}"), "--sampler mpnet reads no database"),
    (("--sampler", "fire", "--db", "{fire}", "--model", "{mpnet}"), "cannot load the experience for --sampler fire"),
])
def test_plan_bad_mpnet_input_is_one_line(solved, model_file, tmp_path, extra, needle):
    from firewarp.fire.encoder import FireEncoder, save_model

    save_model(tmp_path / "fire.pt", FireEncoder())
    (tmp_path / "junk.pt").write_bytes(b"junk")
    files = {"{fire}": tmp_path / "fire.pt", "{junk}": tmp_path / "junk.pt", "{mpnet}": model_file}
    out = tmp_path / "o.jsonl"
    r = CliRunner().invoke(main, ["plan", "--problems", str(solved[0]), "--out", str(out), "--device", "cpu",
                                  *[str(files.get(a, a)) for a in extra]])
    assert r.exit_code != 0 and needle in r.output, r.output
    error = [line for line in r.output.splitlines() if line.startswith("Error")]
    assert "Traceback" not in r.output and len(error) == 1 and needle in error[0], r.output
    assert not out.exists() or out.read_text() == ""


def test_cli_train_mpnet_bad_input(solved, tmp_path):
    d, paths = solved
    r = invoke("train-mpnet", d, d, "--paths", paths, "--out", tmp_path / "m.pt")
    assert r.exit_code != 0 and "one per DIRECTORY" in r.output
    r = invoke("train-mpnet", tmp_path, "--out", tmp_path / "m.pt")
    assert r.exit_code != 0 and "does not exist (solve the problems first" in r.output
    r = invoke("train-mpnet", d, "--paths", paths, "--out", paths)
    assert r.exit_code != 0 and "is the paths file" in r.output


def test_experiment_files_take_an_mpnet_sampler(tmp_path):
    from firewarp.bench.experiment import Experiment, ExperimentError

    base = {"name": "e", "planners": [{"name": "rrtc", "planner": "rrtc"}], "sets": [{"name": "s", "path": "p"}]}
    exp = Experiment.from_dict({**base, "samplers": ["uniform", {"name": "m", "kind": "mpnet", "model": "m.pt"}]},
                               source="e.yaml", root=str(tmp_path))
    assert exp.samplers[1].files() == [("model", "m.pt")]
    assert [(s, what) for s, what, _ in exp.missing_files()] == [("m", "model")]
    with pytest.raises(ExperimentError, match="needs 'model'"):
        Experiment.from_dict({**base, "samplers": [{"name": "m", "kind": "mpnet"}]}, source="e.yaml")
    with pytest.raises(ExperimentError, match="reads no database"):
        Experiment.from_dict({**base, "samplers": [{"name": "m", "kind": "mpnet", "model": "m.pt", "db": "d.npz"}]},
                             source="e.yaml")
    for name in ("small", "transfer", "cage", "small-sensed"):
        exp = Experiment.load(Path(__file__).resolve().parents[1] / "scripts" / "experiments" / f"{name}.yaml")
        assert [s.model for s in exp.samplers if s.kind == "mpnet"] == ["data/mpnet_small.pt"], name
