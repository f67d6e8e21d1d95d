"""MotionBenchMaker-style problem generation: sample a scene, find start and goal by IK, write files.

For problem i (1-based) with seed s, every random draw comes from `numpy.random.default_rng([s, i])`,
so a problem's content depends only on (dataset, seed, i): generation is deterministic whatever
the number of worker processes and resumable (problems already on disk are skipped).

One attempt (MBM `generate.cpp` + `ProblemGenerator`):
1. sample the variation (`DatasetSpec.sample_scene`);
2. draw a start/goal query pair at random (MBM `createRandomRequest*`);
3. start: the default (tuck) state, or an IK solution of the start query; rejected if invalid;
4. goal: an IK solution of the goal query within its tolerances, joint limits and collision-free
   (`IKSolver`, batched random restarts); rejected if no restart yields one;
5. with `sensed`, the scene is also rendered by the dataset's depth cameras (`sensors`); the cloud
   less the grasp target's points where the gripper at the goal touches them (`remove_target`, a
   keyhole) is the sensed scene, against which start and goal must be valid too (voxel backend);
6. MBM keeps only problems its planner solves (60 s, 2 attempts): a uniform RRT-Connect run
   (seeded by the problem) must connect start and goal within `check_iterations` iterations
   (capped at `check_solvable` seconds; 0 turns the check off).
A rejected attempt draws a new scene. Output per problem: `sceneNNNN.yaml`, `requestNNNN.yaml`
(MBM format, base_link frame) and with `sensed` `scene_sensedNNNN.npy` (N x 3 float32 cloud, the
planning scene, with a keyhole for the gripper cut into the grasp target) and
`scene_sensed_fullNNNN.npy` (every point the cameras saw);
`generate.json` records the set-up and `generate_log.jsonl` one line of statistics per problem.
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..parallel import Executor, Serial, Throughput, local_executor, map_tasks
from ..robot import RobotModel
from ..scene import Scene
from .ik import IKResult, IKSolver
from .mbm import ProblemFiles, list_problems, write_problem
from .spec import DatasetSpec

MANIFEST = "generate.json"
LOG = "generate_log.jsonl"


class GenerationError(RuntimeError):
    pass


def sensed_cloud_path(directory: str | Path, problem_id: int, full: bool = False) -> Path:
    """Where `firewarp generate --sensed` keeps problem `problem_id`'s point cloud: the sensed
    planning scene (keyhole cut into the grasp target), or with `full` every point the cameras saw."""
    return Path(directory) / f"scene_sensed{'_full' if full else ''}{problem_id:04d}.npy"


def load_sensed_scene(files: ProblemFiles) -> Scene | None:
    """The problem's sensed planning scene (its cloud as points), None where it has no cloud; a
    damaged file (not an .npy of N x 3 finite values) raises ValueError naming it."""
    path = sensed_cloud_path(files.scene.parent, files.id)
    if not path.exists():
        return None
    try:
        return Scene.from_points(np.load(path))
    except (OSError, ValueError) as exc:
        raise ValueError(f"unreadable sensed cloud {path}: {type(exc).__name__}: {exc}") from None


def pose_params(m: np.ndarray) -> list[float]:
    """x, y, z, roll, pitch, yaw (intrinsic XYZ, as MBM's variation draws)."""
    return [float(v) for v in np.r_[m[:3, 3], Rotation.from_matrix(m[:3, :3]).as_euler("XYZ")]]


KEYHOLE_MARGIN = 0.045  # m: a voxel's reach from its point (2 cm * sqrt(3)) + the voxel backend's margin


def remove_target(cloud: np.ndarray, scene: Scene, target: str, resolution: float,
                  spheres: np.ndarray | None = None, radii: np.ndarray | None = None,
                  margin: float = KEYHOLE_MARGIN) -> np.ndarray:
    """The sensed cloud less the grasp target's points where the grasping robot would touch them.

    A grasp touches its object and every voxelised obstacle is inflated by up to a voxel, so no
    grasp is collision-free against the full cloud (a pick pipeline likewise segments the target
    out for the grasp planner). Target points (within one voxel of its surface) are dropped where
    they lie within radius + `margin` of a robot sphere at the goal (`spheres` (S,3), `radii` (S,)),
    a keyhole for the gripper: the rest of the target stays an obstacle. Without `spheres` every
    target point is dropped.
    """
    cloud = np.asarray(cloud)
    pts = cloud.astype(np.float64)
    prims = [p for p in scene.primitives if p.name == target or p.name.startswith(target + "#")]
    on_target = np.zeros(len(cloud), bool)
    for prim in prims:
        on_target |= prim.signed_distance(pts) <= resolution
    if spheres is not None and on_target.any():
        from scipy.spatial import cKDTree

        idx = np.flatnonzero(on_target)
        tree = cKDTree(pts[idx])
        near = np.zeros(len(idx), bool)
        for c, r in zip(np.asarray(spheres, np.float64), np.asarray(radii, np.float64)):
            near[tree.query_ball_point(c, r + margin)] = True
        on_target[idx[~near]] = False
    return cloud[~on_target]


@dataclass
class GeneratedProblem:
    index: int
    scene: Scene
    start: np.ndarray
    goal: np.ndarray
    cloud: np.ndarray | None = None  # sensed planning scene (grasp target removed)
    meta: dict = field(default_factory=dict)
    cloud_full: np.ndarray | None = None  # everything the cameras saw


@dataclass(frozen=True)
class GeneratorOptions:
    seed: int = 0
    sensed: bool = False
    ik_restarts: int = 64
    ik_rounds: int = 8
    max_attempts: int = 2000
    # Uniform RRT-Connect must connect start and goal within `check_iterations` iterations (the
    # budget keeps the outcome independent of machine speed); `check_solvable` seconds caps the
    # run; 0 turns the check off.
    check_solvable: float = 30.0
    check_iterations: int = 2_000_000
    device: str = "cpu"


class ProblemGenerator:
    """Generates problem i of a dataset (see the module docstring)."""

    def __init__(self, spec: DatasetSpec, robot: RobotModel | None = None,
                 options: GeneratorOptions = GeneratorOptions()):
        self.spec, self.options = spec, options
        self.robot = robot or RobotModel.fetch()
        if spec.sensors is None and options.sensed:
            raise GenerationError(f"dataset {spec.name} has no sensor set-up; cannot generate --sensed")
        self.ik = IKSolver(self.robot, tip_link=spec.tip_link, device=options.device,
                           restarts=options.ik_restarts, max_rounds=options.ik_rounds)
        self.pairs = spec.query_pairs()
        missing = [j for j in self.robot.joint_names if j not in spec.default_state]
        if missing and any(s is None for s, _ in self.pairs):
            raise GenerationError(f"dataset {spec.name}: default state lacks joint(s) {', '.join(missing)}")
        self.default_state = dict(spec.default_state)
        self.tuck = np.array([self.default_state.get(j, 0.0) for j in self.robot.joint_names])

    def _checker(self, scene: Scene, backend: str = "primitives"):
        from ..collision import Checker

        return Checker(self.robot, scene, backend=backend, device=self.options.device)

    def _ik(self, query, poses, rng, checker, extra=None) -> IKResult:
        region = query.region(poses[query.object], self.spec.ee_offset)
        return self.ik.solve(region, rng, checker=checker, extra_valid=extra)

    def generate(self, index: int) -> GeneratedProblem:
        from .sensors import sense_scene

        spec, opt = self.spec, self.options
        rng = np.random.default_rng([int(opt.seed), int(index)])
        rejects: Counter = Counter()
        ik_stats = {"start": [], "goal": []}
        t0 = time.perf_counter()
        sense_time = 0.0
        for attempt in range(1, opt.max_attempts + 1):
            sampled = spec.sample_scene(rng, name=f"{spec.name}{index:04d}")
            poses = sampled.object_poses
            start_query, goal_query = self.pairs[int(rng.integers(len(self.pairs)))]
            checker = self._checker(sampled.scene)
            if checker.static_collisions:
                rejects["base_collision"] += 1
                continue
            # Start.
            start_ik = None
            if start_query is None:
                start = self.tuck.copy()
                if not checker.valid_states(start[None])[0]:
                    rejects["start_invalid"] += 1
                    continue
            else:
                start_ik = self._ik(start_query, poses, rng, checker)
                ik_stats["start"].append(start_ik.summary())
                if not start_ik.success:
                    rejects["start_ik"] += 1
                    continue
                start = start_ik.q
            # Goal.
            goal_ik = self._ik(goal_query, poses, rng, checker)
            ik_stats["goal"].append(goal_ik.summary())
            if not goal_ik.success:
                rejects["goal_ik"] += 1
                continue
            goal = goal_ik.q
            # Sensed scene: start and goal must be valid against the cloud too.
            cloud, full, cameras, sensed_checker = None, None, None, None
            if opt.sensed:
                ts = time.perf_counter()
                full, cameras = sense_scene(spec.sensors, sampled.scene, poses, device=opt.device)
                sense_time += time.perf_counter() - ts
                found = self._sensed_scene(full, sampled.scene, goal_query.object, goal_ik, goal, start,
                                           start_ik, rng, checker, start_query, poses)
                if isinstance(found, str):
                    rejects[found] += 1
                    continue
                cloud, sensed_checker, start, goal = found
            if opt.check_solvable > 0:
                plan_checker = sensed_checker or checker
                if not self._solvable(plan_checker, start, goal, index, attempt):
                    rejects["unsolved"] += 1
                    continue
            meta = {
                "id": int(index), "dataset": spec.name, "seed": int(opt.seed), "attempts": attempt,
                "rejects": dict(rejects), "start_query": start_query.name if start_query else "default",
                "goal_query": goal_query.name, "world": pose_params(sampled.world),
                "object_offsets": {k: pose_params(v) for k, v in sampled.object_offsets.items()},
                "ik": ik_stats, "time_s": round(time.perf_counter() - t0, 4),
                "sense_time_s": round(sense_time, 4),
                "cloud_points": int(len(cloud)) if cloud is not None else None,
                "target_points_removed": int(len(full) - len(cloud)) if cloud is not None else None,
                "cameras": int(len(cameras)) if cameras is not None else None,
            }
            return GeneratedProblem(index=index, scene=sampled.scene, start=start, goal=goal, cloud=cloud,
                                    cloud_full=full if opt.sensed else None, meta=meta)
        raise GenerationError(f"{spec.name} problem {index}: no valid problem in {opt.max_attempts} attempts "
                              f"(rejections: {dict(rejects)})")

    def _sensed_scene(self, full, scene, target, goal_ik, goal, start, start_ik, rng, checker, start_query, poses,
                      tries: int = 3):
        """(cloud, checker, start, goal) of the sensed scene, or the reason it has none.

        Up to `tries` goal solutions are tried (the keyhole cut into the target depends on the goal).
        """
        res = self.spec.sensors.resolution
        order = [goal] + [q for q in goal_ik.solutions[rng.permutation(len(goal_ik.solutions))]
                          if not np.array_equal(q, goal)][: tries - 1]
        spheres = checker.sphere_centers(np.asarray(order))
        reason = "sensed_goal_invalid"
        for q, centers in zip(order, spheres):
            cloud = remove_target(full, scene, target, res, centers, self.robot.sphere_radius)
            sensed = self._checker(Scene.from_points(cloud), backend="voxels")
            if sensed.static_collisions:
                return "sensed_base_collision"
            if not sensed.valid_states(q[None])[0]:
                continue
            s = start
            if start_ik is not None:
                ok = start_ik.solutions[sensed.valid_states(start_ik.solutions)]
                s = ok[int(rng.integers(len(ok)))].copy() if len(ok) else None
            if s is None or not sensed.valid_states(s[None])[0]:
                reason = "sensed_start_invalid"
                continue
            return cloud, sensed, s, q.copy()
        return reason

    def _solvable(self, checker, start, goal, index, attempt) -> bool:
        from ..planning.kernel_planner import KernelPlanner, KernelPlannerConfig
        from ..planning.samplers import Sampler

        planner = KernelPlanner(checker, Sampler.uniform(self.robot.dof),
                                KernelPlannerConfig(range=1.0, dynamic_domain=True, balance=True,
                                                    seed=(int(self.options.seed) * 100003 + index) * 101 + attempt))
        budget = self.options.check_iterations

        def over_budget() -> bool:  # between chunks: the attempt alone past the budget fails the sum's test below
            return planner.iterations() > budget

        result = planner.solve(start, goal, self.options.check_solvable, terminate=over_budget)
        return result.solved and (result.stats.iterations if result.stats.iterations is not None else budget + 1) <= budget

    def write(self, directory: str | Path, problem: GeneratedProblem) -> ProblemFiles:
        return write_generated(directory, problem, self.spec, self.robot)


def start_state_map(spec: DatasetSpec, robot: RobotModel, start: np.ndarray) -> dict[str, float]:
    """The full joint state MBM requests carry: the default state with the group's joints set."""
    state = dict(spec.default_state)
    for j, v in zip(robot.joint_names, start):
        state[j] = float(v)
    return state


def write_generated(directory: str | Path, problem: GeneratedProblem, spec: DatasetSpec,
                    robot: RobotModel) -> ProblemFiles:
    """Cloud first, then scene and request (each atomically): a request on disk means complete."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for cloud, path in ((problem.cloud_full, sensed_cloud_path(directory, problem.index, full=True)),
                        (problem.cloud, sensed_cloud_path(directory, problem.index))):
        if cloud is not None:
            tmp = path.with_name(path.stem + ".tmp.npy")
            np.save(tmp, np.asarray(cloud, np.float32))
            os.replace(tmp, path)
    goal = {j: float(v) for j, v in zip(robot.joint_names, problem.goal)}
    return write_problem(directory, problem.index, problem.scene, start_state_map(spec, robot, problem.start),
                         goal, group=spec.group)


# ---------------------------------------------------------------------------------------- driver
def _done_ids(directory: Path, sensed: bool) -> set[int]:
    try:
        files = list_problems(directory)
    except FileNotFoundError:
        return set()
    return {f.id for f in files if not sensed or sensed_cloud_path(directory, f.id).exists()}


def _check_manifest(directory: Path, manifest: dict) -> None:
    path = directory / MANIFEST
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise GenerationError(f"{path}: unreadable ({exc}); use another --out directory") from None
        keys = ("dataset", "fingerprint", "seed", "sensed")
        diff = [k for k in keys if old.get(k) != manifest.get(k)]
        if diff:
            raise GenerationError(f"{directory} was generated with different settings "
                                  f"({', '.join(f'{k}: {old.get(k)!r} != {manifest.get(k)!r}' for k in diff)}); "
                                  "use another --out directory")
        return  # resuming: keep the record of the first run's settings
    if any(directory.glob("scene*.yaml")):
        raise GenerationError(f"{directory} holds problems that 'firewarp generate' did not make (no {MANIFEST}); "
                              "use another --out directory")
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, path)


_GENERATOR: tuple[tuple, ProblemGenerator] | None = None  # this worker process's generator


@dataclass(frozen=True)
class GenerateTask:
    """Generates problem `index` (what `map_tasks` sends a worker): one generator per process,
    built on its first task and kept while the dataset and options stay the same."""

    spec: DatasetSpec
    options: GeneratorOptions

    def __call__(self, index: int) -> GeneratedProblem:
        global _GENERATOR
        key = (self.spec.name, self.spec.fingerprint(), self.options)
        if _GENERATOR is None or _GENERATOR[0] != key:
            _GENERATOR = (key, ProblemGenerator(self.spec, options=self.options))
        return _GENERATOR[1].generate(index)


def generate_dataset(dataset: str | Path | DatasetSpec, out: str | Path, count: int,
                     options: GeneratorOptions = GeneratorOptions(), workers: int = 1,
                     progress: bool = True, first_id: int = 1, executor: Executor | None = None) -> dict:
    """Generate problems first_id .. first_id+count-1 into `out` (skipping those present), on
    `executor` (default: this process for one worker, else `workers` spawned processes).

    Each problem is written by this process as it arrives (its files, then its log line), so a
    worker that dies loses no finished problem and a rerun generates only the missing ones.
    """
    from tqdm import tqdm

    from ..jsonl import JsonlAppender, NotJsonLinesError, read_jsonl

    spec = dataset if isinstance(dataset, DatasetSpec) else DatasetSpec.load(dataset)
    executor = executor if executor is not None else local_executor(workers)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"dataset": spec.name, "fingerprint": spec.fingerprint(), "seed": int(options.seed),
                "sensed": bool(options.sensed), "source": spec.source,
                "options": {k: getattr(options, k) for k in options.__dataclass_fields__}}
    _check_manifest(out, manifest)
    wanted = list(range(first_id, first_id + count))
    done = _done_ids(out, options.sensed)
    todo = [i for i in wanted if i not in done]
    t0 = time.perf_counter()
    metas = []
    if isinstance(executor, Serial):
        generator = ProblemGenerator(spec, options=options)
        robot, work = generator.robot, generator.generate
    else:  # (each worker builds its own generator)
        robot, work = RobotModel.fetch(), GenerateTask(spec, options)
    try:
        log_end = read_jsonl(out / LOG, ("id",), "generation statistics")[1]  # (a torn last line is cut)
    except NotJsonLinesError as exc:
        raise GenerationError(f"{exc}; use another --out directory") from None
    log = JsonlAppender(out / LOG, log_end)
    bar = tqdm(total=len(wanted), initial=len(wanted) - len(todo), desc=f"generate {spec.name}",
               disable=not progress, unit="problem")
    throughput = Throughput()
    try:
        for finished in map_tasks(work, todo, executor):
            problem = finished.result
            write_generated(out, problem, spec, robot)
            log.append_text(json.dumps(problem.meta) + "\n")
            metas.append(problem.meta)
            throughput.add(finished)
            bar.update(1)
    finally:
        bar.close()
        log.close()
    elapsed = time.perf_counter() - t0
    return {**summarize(metas, elapsed, skipped=len(wanted) - len(todo)), "workers": throughput.as_dicts()}


def summarize(metas: list[dict], elapsed: float, skipped: int = 0) -> dict:
    """Generation statistics, IK success rate and time included."""
    goal_ik = [s for m in metas for s in m["ik"]["goal"]]
    start_ik = [s for m in metas for s in m["ik"]["start"]]
    rejects: Counter = Counter()
    for m in metas:
        rejects.update(m["rejects"])

    def ik_summary(stats):
        if not stats:
            return None
        return {"queries": len(stats), "success_rate": float(np.mean([s["success"] for s in stats])),
                "median_time_s": float(np.median([s["time_s"] for s in stats])),
                "mean_time_s": float(np.mean([s["time_s"] for s in stats])),
                "restart_convergence": float(sum(s["converged"] for s in stats) / max(1, sum(s["restarts"] for s in stats))),
                "restarts": int(sum(s["restarts"] for s in stats))}

    return {"generated": len(metas), "skipped_existing": skipped, "time_s": round(elapsed, 2),
            "attempts": int(sum(m["attempts"] for m in metas)), "rejects": dict(rejects),
            "goal_ik": ik_summary(goal_ik), "start_ik": ik_summary(start_ik)}
