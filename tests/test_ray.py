"""generate -> solve -> mine on a local Ray cluster give what one process gives; a dead worker's task
is retried and no finished record is lost (`firewarp.parallel`)."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # (read on import: a loopback-only instance)
import ray  # noqa: E402  (the test extra installs Ray: these tests must not skip)

from firewarp.cli import main  # noqa: E402
from firewarp.datasets.mbm import list_problems  # noqa: E402
from firewarp.datasets.solve import SolveOptions, SolveTask, read_records  # noqa: E402
from firewarp.fire.database import FireDatabase  # noqa: E402
from firewarp.fire.mining import MiningStats  # noqa: E402
from firewarp.jsonl import JsonlAppender  # noqa: E402
from firewarp.parallel import (Processes, RayCluster, Serial, Throughput, WorkerError,  # noqa: E402
                               map_tasks)

COUNT = 6
TIMING = ("time_s", "wall_s")  # record fields that differ between any two runs


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # (workers do not see tests/)
    assert all(n["NodeManagerAddress"] == "127.0.0.1" for n in ray.nodes())
    yield RayCluster()  # (joins the instance above)
    ray.shutdown()


def invoke(*args):
    r = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r


def comparable(record: dict) -> dict:
    """A paths.jsonl record less what timing decides."""
    out = {k: v for k, v in record.items() if k not in TIMING}
    out["stats"] = {k: v for k, v in record.get("stats", {}).items() if not k.endswith("_s")}
    return out


@pytest.fixture(scope="module")
def pipelines(cluster, tmp_path_factory):
    """The same generate -> solve -> mine twice: one process, and on Ray (--ray)."""
    out = {}
    for name, where in (("one", ["--workers", "1"]), ("ray", ["--ray"])):
        d = tmp_path_factory.mktemp(name)
        problems = d / "problems"
        gen = invoke("generate", "bookshelf_small", "--count", COUNT, "--out", problems, "--seed", 7,
                     "--check-solvable", 0, "--no-progress", *where)
        solve = invoke("solve", problems, "--time-limit", 10, "--no-progress", *where)
        mine = invoke("mine", problems, "--out", d / "db.npz", "--near-draws", 8, "--device", "cpu",
                      "--no-progress", *(where if name == "ray" else []))
        out[name] = (problems, d / "db.npz", json.loads(gen.stdout), json.loads(solve.stdout), mine.output)
    return out


def test_generate_and_solve_on_ray_equal_one_process(pipelines):
    (one, _, gen_one, solve_one, _), (on_ray, _, gen_ray, solve_ray, _) = pipelines["one"], pipelines["ray"]
    names = sorted(p.name for p in one.glob("*.yaml"))
    assert len(names) == 2 * COUNT and names == sorted(p.name for p in on_ray.glob("*.yaml"))
    for name in names:
        assert (one / name).read_bytes() == (on_ray / name).read_bytes(), name
    a = {r["id"]: comparable(r) for r in read_records(one / "paths.jsonl")}
    b = {r["id"]: comparable(r) for r in read_records(on_ray / "paths.jsonl")}
    assert sorted(a) == sorted(b) == list(range(1, COUNT + 1))
    for pid in a:
        assert {**a[pid], "scene": None, "request": None} == {**b[pid], "scene": None, "request": None}, pid
    assert all(r["status"] == "exact_solution" and r["path"] for r in a.values())
    # Throughput per worker: every task counted once, on the driver alone or on Ray's workers.
    for summary in (gen_one, solve_one):
        assert [w["tasks"] for w in summary["workers"]] == [COUNT]
    pid = f":{os.getpid()}"
    for summary in (gen_ray, solve_ray):
        assert sum(w["tasks"] for w in summary["workers"]) == COUNT
        assert not any(w["worker"].endswith(pid) for w in summary["workers"])


def test_mine_on_ray_equals_one_process(pipelines):
    one, on_ray = FireDatabase.load(pipelines["one"][1]), FireDatabase.load(pipelines["ray"][1])
    assert len(one.similar) > 0 and len(one.dissimilar) > 0
    for name in ("samples", "entry_problem", "entry_sample", "entry_prev", "entry_next", "entry_proj",
                 "similar", "dissimilar", "pair_problems"):
        np.testing.assert_array_equal(getattr(one, name), getattr(on_ray, name), err_msg=name)
    stats_one, stats_ray = (MiningStats.from_dict(d.meta["pair_stats"]) for d in (one, on_ray))
    for key in ("candidates", "similar", "valid_config_checks", "valid_edge_checks"):
        assert getattr(stats_one, key) == getattr(stats_ray, key), key
    assert stats_ray.partitions >= 2 and "partition(s) by problem" in pipelines["ray"][4]


def test_partitioned_mining_equals_one_launch(shared_data):
    """Many small partitions (here, without Ray) give the pairs of one launch over every workspace."""
    import copy

    from test_fire_mining import synthetic_db

    from firewarp.datasets.mbm import load_problem
    from firewarp.fire.mining import MiningConfig, mine_pairs
    from firewarp.robot import RobotModel

    robot = RobotModel.fetch()
    problems = [load_problem(f, robot) for f in list_problems(shared_data / "mbm" / "problems" / "bookshelf_small")[:5]]
    one = synthetic_db(robot, problems, n_entries=200, seed=4)
    parted = copy.deepcopy(one)
    cfg, scenes = MiningConfig(near_draws=4, seed=3), {r: p.scene for r, p in enumerate(problems)}
    a = mine_pairs(one, scenes, robot, cfg, device="cpu")
    b = mine_pairs(parted, scenes, robot, cfg, device="cpu", executor=Serial())
    assert 0 < a.similar < a.candidates and 1 < b.partitions <= len(problems)
    for name in ("similar", "dissimilar", "pair_problems"):
        np.testing.assert_array_equal(getattr(one, name), getattr(parted, name), err_msg=name)
    assert (a.valid_config_checks, a.valid_edge_checks) == (b.valid_config_checks, b.valid_edge_checks)


@dataclass(frozen=True)
class DiesOnce:
    """`fn`, except that the first attempt at task `victim` kills its worker process (os._exit)."""

    fn: object
    victim: int
    marker: str

    def __call__(self, files):
        if files.id == self.victim and not os.path.exists(self.marker):
            Path(self.marker).write_text(str(os.getpid()))
            os._exit(1)
        return self.fn(files)


def test_a_dead_ray_worker_is_retried_and_no_record_lost(cluster, pipelines, tmp_path):
    problems = pipelines["one"][0]
    files = list_problems(problems)
    marker, out = tmp_path / "died", tmp_path / "paths.jsonl"
    work = DiesOnce(SolveTask(SolveOptions(time_limit=10)), victim=files[-2].id, marker=str(marker))
    seen, throughput = [], Throughput()
    with JsonlAppender(out, 0) as writer:  # (as solve writes: each record as it arrives)
        for finished in map_tasks(work, files, cluster):
            writer.append(finished.result)
            seen.append((finished.task.id, finished.worker))
            throughput.add(finished)
    dead = marker.read_text()
    assert marker.exists() and sorted(i for i, _ in seen) == [f.id for f in files]
    assert not any(w.endswith(f":{dead}") for i, w in seen if i == work.victim)  # another worker redid it
    expected = {r["id"]: comparable(r) for r in read_records(problems / "paths.jsonl")}
    got = {r["id"]: comparable(r) for r in read_records(out)}
    assert got == expected
    assert sum(w.tasks for w in throughput.workers()) == len(files)


def _exit_on_3(x: int) -> int:
    if x == 3:
        os._exit(1)
    return x * x


def test_executors_agree_and_a_dead_process_is_named(cluster):
    serial = [f.result for f in map_tasks(_exit_on_3, [1, 2, 4], Serial())]
    assert serial == [1, 4, 16]
    assert sorted(f.result for f in map_tasks(_exit_on_3, [1, 2, 4], cluster)) == serial
    with pytest.raises(WorkerError, match="worker process died"):
        list(map_tasks(_exit_on_3, [1, 3, 2], Processes(2)))
    with pytest.raises(ZeroDivisionError):  # an exception in a task is that exception, not Ray's wrapper
        list(map_tasks(lambda x: 1 / x, [1, 0], cluster))


def test_ray_option_refuses_what_is_not_an_address(tmp_path):
    r = CliRunner().invoke(main, ["solve", "--ray", str(tmp_path)])
    assert r.exit_code == 2 and "is not a Ray address" in r.output and "--ray=ADDRESS" in r.output
