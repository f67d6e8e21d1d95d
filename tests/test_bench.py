"""`firewarp bench`: experiment files, OMPL log augmentation, and the quick Small-Shelf experiment
end to end (OMPL log, Planner Arena database, CSV, box plot, markdown, resume)."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
import sqlite3
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from firewarp.bench.experiment import BenchError, Experiment, ExperimentError
from firewarp.bench.logs import ROW_FIELDS, RunRow, append_csv, augment_log, read_csv, run_key
from firewarp.bench.ompl_run import kernel_seed
from firewarp.bench.runner import check_settings, run_experiment

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "scripts" / "experiments"
PLANNER_ARENA_TABLES = {"experiments", "plannerConfigs", "runs", "progress", "enums"}


def invoke(*args):
    """`firewarp bench ...` through the CLI group when it registers bench, else the command itself."""
    from firewarp import cli
    from firewarp.cli.bench import bench

    if "bench" in cli.LAZY_COMMANDS:
        return CliRunner().invoke(cli.main, ["bench", *map(str, args)], catch_exceptions=False)
    return CliRunner().invoke(bench, list(map(str, args)), catch_exceptions=False)


# ---------------------------------------------------------------------------------- experiments
@pytest.mark.parametrize("name", ["small", "small-sensed", "transfer", "transfer-sensed", "cage", "cage-sensed", "mbm",
                                  "mbm-transfer", "mbm-cage"])
def test_experiment_files_load(name):
    exp = Experiment.load(EXPERIMENTS / f"{name}.yaml")
    quick = Experiment.load(EXPERIMENTS / f"{name}.yaml", quick=True)
    assert exp.paper_time_limit in (180, 60) and exp.time_limit < exp.paper_time_limit
    assert quick.is_quick and quick.time_limit <= 2 and quick.seeds == 1
    assert {p.name for p in quick.planners} <= {p.name for p in exp.planners}
    assert all(s.count is not None or s.ids for s in quick.sets)
    assert exp.baseline == "uniform" and exp.combos()
    if "cage" not in name:
        assert [p.name for p in exp.planners] == ["rrtc-default", "rrtc-tuned", "biest-default", "biest-tuned"]
        mpnet = set() if name.startswith("mbm") else {"mpnet"}  # MPNet-SMP in the paper's three experiments
        assert {s.kind for s in exp.samplers} == {"uniform", "flame", "static", "fire"} | mpnet
    else:
        assert [p.name for p in exp.planners] == ["rrtc-tuned"]
        mixes = {"cage": {"500/0", "500/500", "500/1500", "500/4500"}, "mbm-cage": {"500/0", "500/499"}}
        assert {s.group for s in exp.samplers if s.kind not in ("uniform", "mpnet")} == mixes[name.split("-sensed")[0]]
        assert [s.kind for s in exp.samplers].count("mpnet") == name.startswith("cage")


@pytest.mark.parametrize("name", ["mbm-seeds", "mbm-seeds-sensed", "mbm-cage-seeds", "gen-seeds"])
def test_seeded_experiment_files_load(name):
    """The three-seed claim runs: the paper's planner and the default one, FIRE both ways."""
    exp = Experiment.load(EXPERIMENTS / f"{name}.yaml")
    quick = Experiment.load(EXPERIMENTS / f"{name}.yaml", quick=True)
    assert exp.seeds >= 3 and exp.baseline == "uniform" and quick.is_quick and quick.seeds == 1
    assert [(p.name, p.dynamic_domain) for p in exp.planners][:2] == [("rrtc-tuned", False), ("rrtc-dd", True)]
    experiences = {(s.kind, s.experience.value) for s in exp.samplers}
    assert {("fire", "gmm"), ("fire", "connect"), ("static", "gmm")} <= experiences
    assert ("mpnet", "gmm") in experiences  # MPNet-SMP in every claim run


@pytest.mark.parametrize("name", ["mbm-seeds", "mbm-cage-seeds"])
def test_default_range_experiment_is_the_seeded_one_at_ompls_range(name):
    """<name>-default.yaml: <name>.yaml's samplers, seeds and sets, its planners at OMPL's default range."""
    seeds, default = (Experiment.load(EXPERIMENTS / f"{n}.yaml") for n in (name, f"{name}-default"))
    assert default.samplers == seeds.samplers and default.seeds == seeds.seeds >= 3
    assert default.time_limit == seeds.time_limit
    assert sorted(s.name for s in default.sets) == sorted(s.name for s in seeds.sets)
    assert all(p.range == "tuned" for p in seeds.planners)
    expected = [("rrtc-default", "rrtc", None, False), ("rrtc-dd-default", "rrtc", None, True),
                ("biest-default", "biest", None, False)]
    assert [(p.name, p.planner, p.range, p.dynamic_domain) for p in default.planners] == \
        expected[:len(seeds.planners)]
    assert [p.name.removesuffix("-default") for p in default.planners] == \
        [p.name.removesuffix("-tuned") for p in seeds.planners]


@pytest.mark.parametrize("name", ["target", "target-cage", "target-thin", "target-validation", "target-cage-validation"])
def test_target_experiment_files_load(name):
    exp = Experiment.load(EXPERIMENTS / f"{name}.yaml")
    quick = Experiment.load(EXPERIMENTS / f"{name}.yaml", quick=True)
    assert [p.name for p in exp.planners] == ["rrtc-tuned"] and exp.baseline == "uniform"
    assert {s.kind for s in exp.samplers} == {"uniform", "fire"}
    assert all(s.mix is None or 0.5 < s.mix < 1 for s in exp.samplers)
    assert quick.is_quick and quick.time_limit <= 2
    assert {s.name for s in quick.samplers} <= {s.name for s in exp.samplers}


@pytest.mark.parametrize("name, datasets", [
    ("small", ["bookshelf_small"] * 2),
    ("transfer", ["bookshelf_tall"] * 2 + ["bookshelf_thin"] * 2 + ["table_under_pick"] * 2),
    ("cage", ["cage"] * 2),
    ("mbm-cage-seeds", ["cage"])])
def test_sensed_experiment_is_the_geometric_one_in_sensed_workspaces(name, datasets):
    """<name>-sensed.yaml: <name>.yaml's planners, samplers and sets (quick ones too), every set sensed,
    each rendered by its dataset's cameras (named for generated sets, the folder's for MBM's)."""
    small, sensed = (Experiment.load(EXPERIMENTS / f"{n}.yaml") for n in (name, f"{name}-sensed"))
    assert sensed.planners == small.planners and sensed.samplers == small.samplers
    assert [(s.name, s.path, s.ids) for s in sensed.sets] == [(s.name, s.path, s.ids) for s in small.sets]
    assert all(s.sensed for s in sensed.sets) and not any(s.sensed for s in small.sets)
    assert [sensed.sensed_dataset(s) for s in sensed.sets] == datasets
    assert {sensed.set_backend(s) for s in sensed.sets} == {"voxels"}
    assert sensed.time_limit == small.time_limit and sensed.seeds == small.seeds
    q_small, q_sensed = (Experiment.load(EXPERIMENTS / f"{n}.yaml", quick=True) for n in (name, f"{name}-sensed"))
    assert q_sensed.planners == q_small.planners and q_sensed.samplers == q_small.samplers
    assert [dataclasses.replace(s, sensed=False) for s in q_sensed.sets] == list(q_small.sets)
    assert all(s.sensed for s in q_sensed.sets) and q_sensed.quick.experience == q_small.quick.experience


def test_sensed_set_errors(shared_data, tmp_path):
    import numpy as np

    from firewarp.bench.inputs import check_sensed_set
    from firewarp.bench.sensed import sensed_workspace
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.robot import RobotModel

    base = {"name": "x", "planners": [{"name": "r", "planner": "rrtc"}], "samplers": ["uniform"]}
    for item, message in (({"sensed": "yes"}, "sensed must be true or false"),
                          ({"dataset": "bookshelf_small"}, "dataset .* is for sensed sets"),
                          ({"sensed": True, "dataset": "shelf"}, "unknown dataset 'shelf'; known: bookshelf_small")):
        with pytest.raises(ExperimentError, match=message):
            Experiment.from_dict({**base, "sets": [{"name": "s", "path": "p", **item}]})
    # A sensed set in a folder not named after a dataset, whose problems have no cloud: one clear line.
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("scene0010.yaml", "request0010.yaml"):
        shutil.copy(shared_data / "mbm" / "problems" / "bookshelf_small" / name, mine / name)
    exp = Experiment.from_dict({**base, "sets": [{"name": "s", "path": str(mine), "sensed": True}]})
    with pytest.raises(ExperimentError, match=r"^set s: sensed, but 1 problem\(s\) .* add dataset: NAME") as err:
        check_sensed_set(exp, exp.sets[0])
    assert "\n" not in str(err.value)
    # A problem's own cloud file is used as it is (nothing rendered).
    cloud = np.array([[0.8, 0.0, 0.5], [0.8, 0.02, 0.5]], np.float32)
    np.save(mine / "scene_sensed0010.npy", cloud)
    check_sensed_set(exp, exp.sets[0])
    robot = RobotModel.fetch_shared()
    (files,) = list_problems(mine)
    ws = sensed_workspace(files, load_problem(files, robot), robot, None)
    assert ws.source == "file" and np.array_equal(ws.cloud, cloud) and "scene_sensed0010.npy" in ws.description


def test_experiment_subset():
    exp = Experiment.load(EXPERIMENTS / "transfer.yaml")
    only = exp.subset(planners=["biest-tuned", "biest-default"])
    assert [p.name for p in only.planners] == ["biest-default", "biest-tuned"]  # the experiment's order
    assert only.samplers == exp.samplers and only.sets == exp.sets
    two = exp.subset(sets=["thin-mbm", "tall-mbm"])
    assert [s.name for s in two.sets] == ["tall-mbm", "thin-mbm"] and two.planners == exp.planners
    with pytest.raises(ExperimentError, match="unknown planners rrt-tuned"):
        exp.subset(planners=["rrt-tuned"])
    with pytest.raises(ExperimentError, match="unknown sets thin"):
        exp.subset(sets=["thin"])
    fire = exp.subset(samplers=["fire"], seed=7)
    assert [s.name for s in fire.samplers] == ["uniform", "fire"]  # the baseline stays
    assert fire.seed == 7 and exp.seed == 1 and fire.planners == exp.planners
    assert kernel_seed(fire, "thin-mbm", 3, 0) != kernel_seed(exp, "thin-mbm", 3, 0)
    with pytest.raises(ExperimentError, match="unknown samplers fire2"):
        exp.subset(samplers=["fire2"])


def test_experiment_errors(tmp_path):
    base = {"name": "x", "planners": [{"name": "r", "planner": "rrtc"}], "samplers": ["uniform"],
            "sets": [{"name": "s", "path": "somewhere"}]}
    assert Experiment.from_dict(base).combos()[0][0].name == "r"
    connect = Experiment.from_dict({**base, "planners": [{"name": "r", "planner": "rrtc"}, {"name": "b", "planner": "biest"}],
                                    "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d", "experience": "connect"}]})
    pairs = [(p.name, s.name) for p, s in connect.combos()]
    assert pairs == [("r", "uniform"), ("b", "uniform"), ("r", "s")]  # CONNECT with rrtc alone
    assert connect.samplers[1].config().goal_only and connect.samplers[1].config().mix == 0.8
    assert connect.samplers[1].config().sigma2 == 0.4 and base["samplers"] == ["uniform"]  # (CONNECT's own default)
    bad = [({**base, "time_limit": -1}, "time_limit"), ({**base, "colour": 1}, "unknown key"),
           ({**base, "planners": [{"name": "r", "planner": "prm"}]}, "rrtc, biest or ompl"),
           ({**base, "samplers": [{"name": "f", "kind": "fire", "db": "a.npz"}]}, "needs 'model'"),
           ({**base, "baseline": "fire"}, "baseline"),
           ({**base, "sets": [{"name": "s", "path": "p"}, {"name": "s", "path": "q"}]}, "duplicate set"),
           ({**base, "samplers": [{"name": "uniform", "mix": 0.9}]}, "mix is for fire"),
           ({**base, "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d", "mix": 1.0}]}, "below 1"),
           ({**base, "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d", "sigma2": 0}]},
            "sigma2 must be positive"),
           ({**base, "samplers": [{"name": "uniform", "concurrent": True}]}, "concurrent is for fire"),
           ({**base, "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d", "concurrent": "yes"}]},
            "concurrent must be true or false"),
           ({**base, "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d", "experience": "pull"}]},
            "experience must be one of gmm, connect"),
           ({**base, "samplers": [{"name": "uniform", "experience": "connect"}]}, "experience is for fire"),
           ({**base, "samplers": ["uniform", {"name": "f", "kind": "fire", "db": "d", "model": "m", "near": 0.3}]},
            "unknown key.s. near"),  # (plan's query options an experiment's runs do not take)
           ({**base, "seed": "one"}, "seed must be a whole number"), ({**base, "seed": 1.5}, "whole number"),
           ({**base, "plot_x": "group"}, "unknown key.s. plot_x"), ({**base, "plot": {"y": 1}}, "plot must be"),
           ({**base, "quick": {"experience": {"path": "p", "epoch": 2}}}, "quick.experience: unknown key.s. epoch"),
           ({**base, "quick": {"experience": {"path": "p", "ids": "1-x"}}}, "quick.experience.ids"),
           ({**base, "quick": {"experience": {"path": "p", "epochs": "many"}}}, "epochs must be a whole number"),
           ({**base, "seeds": 1.5}, "seeds must be a whole number"), ({**base, "seeds": 0}, "seeds must be at least 1")]
    for data, message in bad:
        with pytest.raises(ExperimentError, match=message):
            Experiment.from_dict(data)
    def with_static(**mixture):
        return Experiment.from_dict({**base, "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d",
                                                                      **mixture}]})

    static = with_static(mix=0.9)
    assert static.samplers[1].retrieval_config().mix == 0.9 and static.samplers[1].retrieval_config().sigma2 == 0.2
    # A resumed output directory refuses a sampler whose mixture changed under the same name.
    check_settings(static, tmp_path)
    (tmp_path / "experiment.json").write_text(json.dumps(static.to_dict()))
    check_settings(static, tmp_path)
    with pytest.raises(BenchError, match="sampler 's' with other settings .mix 0.9 -> 0.7"):
        check_settings(with_static(mix=0.7), tmp_path)
    with pytest.raises(BenchError, match="concurrent False -> True"):
        check_settings(with_static(mix=0.9, concurrent=True), tmp_path)
    with pytest.raises(BenchError, match="experience gmm -> connect"):
        check_settings(with_static(mix=0.9, experience="connect"), tmp_path)
    assert with_static(concurrent=True).samplers[1].label == "static, concurrent"  # its own legend entry
    # Output of a version without the setting: its samplers ran sequentially (the default).
    old = static.to_dict()
    for sampler in old["samplers"]:
        del sampler["concurrent"]
    (tmp_path / "experiment.json").write_text(json.dumps(old))
    check_settings(static, tmp_path)
    # OMPL's planners run with the uniform sampler only.
    exp = Experiment.from_dict({**base, "planners": [{"name": "o", "planner": "ompl:rrtconnect"}],
                                "samplers": ["uniform", {"name": "s", "kind": "static", "db": "d.npz"}]})
    assert exp.planners[0].planner == "ompl:RRTConnect" and [s.name for _, s in exp.combos()] == ["uniform"]
    # A damaged database stops the run before anything is planned or written.
    (tmp_path / "bad.npz").write_bytes(b"not a database")
    damaged = Experiment.from_dict({**base, "sets": [{"name": "s", "path": str(tmp_path)}],
                                    "samplers": ["uniform", {"name": "s", "kind": "static",
                                                             "db": str(tmp_path / "bad.npz")}]})
    with pytest.raises(BenchError, match="cannot load the experiment's experience files.*not a FIRE database"):
        run_experiment(damaged, tmp_path / "out", log=lambda m: None)
    assert not (tmp_path / "out" / "experiment.json").exists()
    # --overwrite removes an earlier run only once the new one's inputs have been checked.
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "runs.csv").write_text("earlier runs\n")
    missing_set = Experiment.from_dict({**base, "sets": [{"name": "s", "path": str(tmp_path / "nowhere")}]})
    with pytest.raises(BenchError, match="problem directory .* does not exist"):
        run_experiment(missing_set, tmp_path / "out", overwrite=True, log=lambda m: None)
    assert (tmp_path / "out" / "runs.csv").read_text() == "earlier runs\n"
    problems = tmp_path / "problems"
    problems.mkdir()
    for name in ("scene0001.yaml", "request0001.yaml"):
        shutil.copy(REPO / "assets" / "scenes" / "demo" / name, problems / name)
    (problems / "scene0002.yaml").write_text("world: [unclosed\n")
    shutil.copy(problems / "request0001.yaml", problems / "request0002.yaml")
    for sets, needle in (([{"name": "s", "path": str(problems), "ids": "7"}], "problem id.s. 7 not in"),
                         ([{"name": "s", "path": str(problems)}], "1 malformed problem")):
        with pytest.raises(BenchError, match=needle):
            run_experiment(Experiment.from_dict({**base, "sets": sets}), tmp_path / "out", overwrite=True,
                           log=lambda m: None)
        assert (tmp_path / "out" / "runs.csv").read_text() == "earlier runs\n"
    # A row that is not one of runs.csv's (a hand edit gone wrong) is named, not a traceback.
    (tmp_path / "out" / "runs.csv").write_text("set,problem\nthin,1\ngarbage\n")
    with pytest.raises(BenchError, match="runs.csv:3 is not a row of this file"):
        read_csv(tmp_path / "out" / "runs.csv")


def test_paths_resolve_against_the_repository(monkeypatch, tmp_path):
    exp = Experiment.load(EXPERIMENTS / "small.yaml")
    assert Path(exp.root) == REPO
    assert exp.resolve("data/small_test") == REPO / "data" / "small_test"
    monkeypatch.setenv("FIREWARP_SHARED", str(tmp_path))
    assert exp.resolve("${SHARED}/mbm/problems/cage") == tmp_path / "mbm" / "problems" / "cage"


LOG = """OMPL version 2.0.1
Experiment e
Running on h
Starting at 2026-01-01 00:00:00
<<<|
setup
|>>>
<<<|
cpu
|>>>
1 is the random seed
1 seconds per run
8192 MB per run
2 runs per planner
0.5 seconds spent to collect the data
1 enum type
status|Unknown status|Invalid start|Invalid goal|Unrecognized goal type|Timeout|Approximate solution|Exact solution|Crash|Abort|Infeasible
1 planners
geometric_rrtc:fire
2 common properties
longest_valid_segment_fraction = 0.01
projection.cellsize.0 = 0.07
2 properties for each run
solved BOOLEAN
time REAL
2 runs
1; 0.25; 
0; 1.02; 
.
"""


def test_augment_log_round_trips_through_ompl(tmp_path):
    from ompl.tools import readBenchmarkLog

    def run(**measured):
        return RunRow(experiment="e", set="s", problem=1, planner="rrtc", sampler="fire", method="fire", group="",
                      status="exact_solution", solved=True, time_limit=1.0, device="cpu", gmm_components=7,
                      **measured)

    extras = {"geometric_rrtc:fire": [run(retrieval_s=0.012, iterations=40, collision_checks=900, seed=1,
                                          kernel_seed=11),
                                      run(retrieval_s=0.010, iterations=400, collision_checks=9000, seed=2,
                                          kernel_seed=12)]}
    text = augment_log(LOG, extras, {"geometric_rrtc:fire": ["firewarp.range = 1"]})
    assert "projection.cellsize.0" not in text and "firewarp.range = 1" in text
    log = tmp_path / "a.log"
    log.write_text(text)
    db = tmp_path / "a.db"
    readBenchmarkLog(str(db), [str(log)], False)
    with sqlite3.connect(db) as c:
        rows = c.execute("SELECT solved, time, retrieval_time, iterations, collision_checks, seed_index "
                         "FROM runs ORDER BY id").fetchall()
        settings = c.execute("SELECT settings FROM plannerConfigs").fetchone()[0]
    assert rows == [(1, 0.25, 0.012, 40, 900, 1), (0, 1.02, 0.01, 400, 9000, 2)]
    assert "firewarp.range = 1" in settings


def test_run_rows_keep_the_csv_format(tmp_path):
    row = RunRow(experiment="e", set="s", problem=3, planner="rrtc", sampler="fire", method="fire, concurrent",
                 group="", seed=1, kernel_seed=12, status="exact_solution", solved=True, time_s=0.123456789,
                 retrieval_s=0.0, iterations=40, time_limit=1.0, device="cpu", log="logs/s/0003.log")
    path = tmp_path / "runs.csv"
    append_csv(path, [row])
    with open(path, "a") as f:
        f.write("e,s,3,rrtc")  # a write cut short: cut before the next append
    append_csv(path, [dataclasses.replace(row, seed=2, kernel_seed=None, solved=False, time_s=None, note="a; b")])
    assert path.read_text() == (",".join(ROW_FIELDS) + "\n"
                                'e,s,3,rrtc,fire,"fire, concurrent",,1,12,exact_solution,1,0.123457,0,,,,40,,,1,cpu,'
                                "logs/s/0003.log,\n"
                                'e,s,3,rrtc,fire,"fire, concurrent",,2,,exact_solution,0,,0,,,,40,,,1,cpu,'
                                "logs/s/0003.log,a; b\n")
    assert [run_key(r) for r in read_csv(path)] == [("s", 3, "rrtc", "fire", 1), ("s", 3, "rrtc", "fire", 2)]


# ---------------------------------------------------------------------------------- end to end
def test_quick_small_experiment(shared_data, tmp_path, monkeypatch):
    """`firewarp bench scripts/experiments/small.yaml --quick` on the CPU (builds its tiny DB/model)."""
    monkeypatch.setenv("FIREWARP_SHARED", str(shared_data))
    # A copy outside the checkout: its data/ files are missing, whatever the checkout holds.
    experiment = tmp_path / "small.yaml"
    shutil.copy(EXPERIMENTS / "small.yaml", experiment)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "bench"
    result = invoke(experiment, "--quick", "--device", "cpu", "--out", out, "--no-progress")
    assert result.exit_code == 0, result.output
    exp = Experiment.load(experiment, quick=True)
    n_pairs = len(exp.combos())
    problems = [10, 12]
    n_runs = n_pairs * len(problems) * exp.seeds

    # OMPL benchmark logs, one per problem, with firewarp's run properties.
    logs = sorted((out / "logs" / "small-mbm").glob("*.log"))
    assert [p.stem for p in logs] == [f"{i:04d}" for i in problems]
    text = logs[0].read_text()
    assert text.startswith("OMPL version") and f"{n_pairs} planners" in text
    assert "retrieval time REAL" in text and "collision checks INTEGER" in text

    # Planner Arena database.
    with sqlite3.connect(out / "benchmark.db") as c:
        tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert PLANNER_ARENA_TABLES <= tables
        assert c.execute("SELECT COUNT(*) FROM experiments").fetchone()[0] == len(problems)
        assert c.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == n_runs
        names = {r[0] for r in c.execute("SELECT name FROM plannerConfigs")}
        assert names == {f"geometric_{p.name}:{s.name}" for p, s in exp.combos()}
        assert c.execute("SELECT COUNT(*) FROM enums WHERE name='status'").fetchone()[0] == 10
        for time_s, status, retrieval in c.execute("SELECT time, status, retrieval_time FROM runs"):
            assert 0 < time_s < exp.time_limit + 0.5 and 0 <= status <= 9 and retrieval >= 0

    # Tidy CSV: one row per run.
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n_runs and tuple(rows[0]) == ROW_FIELDS
    assert {(r["planner"], r["sampler"]) for r in rows} == {(p.name, s.name) for p, s in exp.combos()}
    assert {int(r["problem"]) for r in rows} == set(problems)
    for r in rows:
        assert r["solved"] in ("0", "1") and float(r["time_s"]) > 0
        assert int(r["iterations"]) > 0 and int(r["collision_checks"]) > 0
        if r["solved"] == "1":
            assert r["status"] == "exact_solution" and float(r["path_length"]) > 0
        if r["sampler"] != "uniform":
            assert float(r["retrieval_s"]) >= 0 and float(r["setup_s"]) == 0  # databases loaded before timing
    assert sum(r["solved"] == "1" for r in rows) >= n_runs // 2  # easy problems, 1 s each

    # Box plot and summary.
    png = out / "plots" / "small-mbm.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    summary = (out / "summary.md").read_text()
    assert "## small-mbm (2 problems)" in summary and "median ÷ uniform" in summary
    for p, s in exp.combos():
        assert f"| {p.name} | {s.name} |" in summary
    assert "tiny database" in summary  # --quick says that it did not use the trained files

    # Resume: nothing is run again.
    again = invoke(experiment, "--quick", "--device", "cpu", "--out", out, "--no-progress")
    assert again.exit_code == 0, again.output
    assert f"{n_runs} already done, 0 to run" in again.output
    with open(out / "runs.csv") as f:
        assert len(list(csv.DictReader(f))) == n_runs

    # A full run into the same directory is refused (other time limit).
    refused = invoke(experiment, "--device", "cpu", "--out", out)
    assert refused.exit_code != 0 and ("other settings" in refused.output or "missing" in refused.output)

    # FIRE with its retrieval on a second thread, on the tiny experience built above.
    tiny = out / "quick-experience"
    concurrent = tmp_path / "concurrent.yaml"
    concurrent.write_text(yaml.safe_dump({
        "name": "concurrent", "time_limit": 2.0, "planners": [{"name": "rrtc-tuned", "planner": "rrtc",
                                                               "range": "tuned"}],
        "samplers": ["uniform", {"name": "fire-c", "kind": "fire", "db": str(tiny / "db.npz"),
                                 "model": str(tiny / "model.pt"), "concurrent": True}],
        "sets": [{"name": "small-mbm", "path": str(shared_data / "mbm" / "problems" / "bookshelf_small"),
                  "ids": "10,12"}]}))
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # no core to spare: the run says so
    result = invoke(concurrent, "--device", "cpu", "--out", tmp_path / "bench-c", "--no-progress")
    assert result.exit_code == 0, result.output
    assert "fire-c retrieve on a second thread" in result.output and "no free core" in result.output
    with open(tmp_path / "bench-c" / "runs.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["sampler"] == "fire-c"]
    assert len(rows) == 2 and all(r["note"] == "" and float(r["retrieval_s"]) > 0 for r in rows)
    assert all(int(r["gmm_components"]) > 0 for r in rows)  # recorded after the solve, even when it was faster
    assert "(concurrent)" in (tmp_path / "bench-c" / "summary.md").read_text()
    log = next((tmp_path / "bench-c" / "logs" / "small-mbm").glob("*.log")).read_text()
    assert "firewarp.concurrent_retrieval = 1" in log

    # Trees too small for the problem: the search restarts with fresh trees, and the run says so.
    full = tmp_path / "full.yaml"
    full.write_text(yaml.safe_dump({
        "name": "full", "time_limit": 0.3, "samplers": ["uniform"],
        "planners": [{"name": "rrtc-8", "planner": "rrtc", "range": "tuned", "max_nodes": 8}],
        "sets": [{"name": "thin-mbm", "path": str(shared_data / "mbm" / "problems" / "bookshelf_thin"), "ids": "1"}]}))
    result = invoke(full, "--device", "cpu", "--out", tmp_path / "bench-full", "--no-progress")
    assert result.exit_code == 0, result.output
    with open(tmp_path / "bench-full" / "runs.csv") as f:
        (row,) = list(csv.DictReader(f))
    # (a restart may still get lucky within the limit: the note is what must be there)
    assert row["note"].startswith("trees full (8 nodes): restarted ") and row["status"] in ("timeout", "exact_solution")


def test_quick_small_sensed_experiment(shared_data, tmp_path, monkeypatch):
    """`firewarp bench scripts/experiments/small-sensed.yaml --quick`: every run plans against the problem's
    sensed cloud (rendered by the Small-Shelf cameras: the shared problems have none) with the voxel
    backend, the logs say so, and every solved path re-validates against the recorded cloud."""
    import numpy as np

    from firewarp.bench.sensed import render_workspace
    from firewarp.collision import Checker
    from firewarp.datasets.mbm import list_problems, load_problem
    from firewarp.planning.validate import validate_path
    from firewarp.robot import RobotModel
    from firewarp.scene import Scene

    monkeypatch.setenv("FIREWARP_SHARED", str(shared_data))
    experiment = tmp_path / "small-sensed.yaml"  # (outside the checkout: its data/ files are missing)
    shutil.copy(EXPERIMENTS / "small-sensed.yaml", experiment)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "bench"
    result = invoke(experiment, "--quick", "--device", "cpu", "--out", out, "--no-progress")
    assert result.exit_code == 0, result.output
    exp = Experiment.load(experiment, quick=True)
    problems = [10, 12]
    n_runs = len(exp.combos()) * len(problems) * exp.seeds
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n_runs and {(r["planner"], r["sampler"]) for r in rows} == {(p.name, s.name)
                                                                                   for p, s in exp.combos()}
    assert {int(r["problem"]) for r in rows} == set(problems)
    assert all(int(r["iterations"]) > 0 and int(r["collision_checks"]) > 0 for r in rows)
    assert sum(r["solved"] == "1" for r in rows) >= n_runs // 2

    # The runs' record: each problem's log names the sensed workspace and the voxel backend.
    for i in problems:
        log = (out / "logs" / "small-mbm" / f"{i:04d}.log").read_text()
        assert "workspace VARCHAR(32) = sensed" in log and "collision_backend VARCHAR(32) = voxels" in log
        assert "sensed_cloud VARCHAR(1024) = rendered by the bookshelf_small cameras (27), keyhole in Can1" in log
        assert f"sensed_cloud_file VARCHAR(1024) = sensed/small-mbm/scene_sensed{i:04d}.npy" in log
        assert log.count("firewarp.workspace = sensed") == log.count("firewarp.collision_backend = voxels") \
            == len(exp.combos())
    with sqlite3.connect(out / "benchmark.db") as c:
        assert set(c.execute("SELECT workspace, collision_backend FROM experiments")) == {("sensed", "voxels")}
        points = dict(c.execute("SELECT problem_id, sensed_points FROM experiments"))
    assert "Sensed workspace" in (out / "summary.md").read_text()

    # The recorded clouds are the renderer's (deterministic), and every solved path is valid in them.
    robot = RobotModel.fetch_shared()
    files = {f.id: f for f in list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")}
    solved = {(int(r["problem"]), r["planner"], r["sampler"], int(r["seed"])) for r in rows if r["solved"] == "1"}
    checked = set()
    for i in problems:
        problem = load_problem(files[i], robot)
        cloud = np.load(out / "sensed" / "small-mbm" / f"scene_sensed{i:04d}.npy")
        assert cloud.dtype == np.float32 and len(cloud) == points[i] > 1000
        assert render_workspace(problem, robot, "bookshelf_small").cloud.tobytes() == cloud.tobytes()
        sensed = Checker(robot, Scene.from_points(cloud), backend="voxels")
        for line in (out / "logs" / "small-mbm" / f"{i:04d}.paths.jsonl").read_text().splitlines():
            record = json.loads(line)
            check = validate_path(np.array(record["path"]), problem.start, problem.goal, sensed, robot)
            assert check.valid, (i, record["planner"], record["sampler"], check.describe())
            checked.add((i, record["planner"], record["sampler"], record["seed"]))
    assert checked == solved

    # Resumed: nothing reruns; the same OUT refuses the set with its workspace changed.
    again = invoke(experiment, "--quick", "--device", "cpu", "--out", out, "--no-progress")
    assert again.exit_code == 0 and f"{n_runs} already done, 0 to run" in again.output
    geometric = dataclasses.replace(exp, sets=tuple(dataclasses.replace(s, sensed=False) for s in exp.sets))
    with pytest.raises(BenchError, match="set 'small-mbm' with other settings .sensed True -> False"):
        check_settings(geometric, out)
