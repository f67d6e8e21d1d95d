"""Collision-checking throughput: configurations/s per batch size and edges/s, per device and backend.

    python scripts/bench_collision.py [--problems DIR] [--devices cpu,cuda] [--repeat 5]

Uses the first scene of an MBM set when one is given (default: ../shared/data/mbm/problems/
bookshelf_small if present), else the bundled demo shelf. Every row is measured in this run; on the
CPU the SIMD path (the default, with the robot's generated forward kinematics), the SIMD path with the
table loop's FK (`FIREWARP_SIMD_FK=0`) and Warp's scalar path are measured, with the ratios.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import click
import numpy as np

from firewarp.collision import Checker, CheckerConfig
from firewarp.device import init_warp
from firewarp.robot import RobotModel
from firewarp.scene import Scene

DEFAULT_SET = Path(__file__).resolve().parents[2] / "shared" / "data" / "mbm" / "problems" / "bookshelf_small"
DEMO_SCENE = Path(__file__).resolve().parents[1] / "assets" / "scenes" / "demo" / "scene0001.yaml"
BATCHES = (1, 64, 1024, 16384)


def _best_of(repeat: int, fn) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


@click.command()
@click.option("--problems", type=click.Path(path_type=Path), default=DEFAULT_SET, show_default=True)
@click.option("--devices", default="cpu,cuda", show_default=True, help="comma-separated; missing ones are skipped")
@click.option("--repeat", default=5, show_default=True)
@click.option("--edges", "num_edges", default=1024, show_default=True)
def main(problems: Path, devices: str, repeat: int, num_edges: int) -> None:
    wp = init_warp()
    robot = RobotModel.fetch()
    scene_file = problems / "scene0001.yaml" if problems.is_dir() else DEMO_SCENE
    scene = Scene.from_mbm_yaml(scene_file)
    rng = np.random.default_rng(0)
    q = robot.sample_uniform(max(BATCHES), rng)
    a, b = robot.sample_uniform(num_edges, rng), robot.sample_uniform(num_edges, rng)
    # Edges of planner-like length (range 1.0) from valid configurations.
    b = a + (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    b = np.clip(b, robot.lower, robot.upper)
    click.echo(f"scene: {scene_file} ({len(scene.primitives)} primitives), {robot.num_spheres} spheres, "
               f"{len(robot.self_pairs)} self sphere pairs")
    header = (f"{'device':8} {'backend':10} {'path':9} " + " ".join(f"{'B=' + str(n):>10}" for n in BATCHES)
              + f" {'edges/s':>10} {'cfg/edge':>9}")
    click.echo("configurations per second (best of %d)" % repeat)
    click.echo(header)
    for device in devices.split(","):
        if device.startswith("cuda") and not wp.is_cuda_available():
            click.echo(f"{device:8} (no CUDA device: skipped)")
            continue
        for backend in ("primitives", "voxels"):
            # (name, SIMD path, generated FK); the table loop's FK needs a fresh robot (uploads are kept per robot).
            paths = ([("simd", True, True), ("simd-tab", True, False), ("warp", False, True)] if device == "cpu"
                     else [("warp", False, True)])
            measured = {}
            for name, simd, generated in paths:
                kept = os.environ.get("FIREWARP_SIMD_FK")
                os.environ["FIREWARP_SIMD_FK"] = "1" if generated else "0"
                checker = Checker(robot if generated else RobotModel.fetch(), scene, backend=backend, device=device,
                                  config=CheckerConfig(backend=backend, simd=simd))
                if kept is None:  # (the caller's setting back)
                    os.environ.pop("FIREWARP_SIMD_FK")
                else:
                    os.environ["FIREWARP_SIMD_FK"] = kept
                rates = []
                for n in BATCHES:
                    checker.valid_states(q[:n])  # warm-up (allocations)
                    rates.append(n / _best_of(repeat, lambda: checker.valid_states(q[:n])))
                checker.valid_edges(a, b)
                rates.append(num_edges / _best_of(repeat, lambda: checker.valid_edges(a, b)))
                measured[name] = np.array(rates)
                steps = checker.edge_steps(a, b).mean() + 1
                click.echo(f"{device:8} {backend:10} {name:9} "
                           + " ".join(f"{r:10.3g}" for r in rates[:-1]) + f" {rates[-1]:10.3g} {steps:9.1f}")
            for label, num, den in (("simd/warp", "simd", "warp"), ("gen/tab", "simd", "simd-tab")):
                if num in measured and den in measured:
                    ratio = measured[num] / measured[den]
                    click.echo(f"{device:8} {backend:10} {label:9} " + " ".join(f"{r:9.2f}x" for r in ratio))


if __name__ == "__main__":
    main()
