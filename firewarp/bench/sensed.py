"""Sensed workspaces of a benchmark's `sensed: true` sets: each problem's point cloud (an input, set up
before any timing) and the voxel-backend checker that plans and validates against it.

A problem's cloud is its `scene_sensedNNNN.npy` (`firewarp generate --sensed`) where it has one.
Otherwise it is rendered from the problem's geometric scene as `firewarp generate --sensed` renders
it (`datasets.sensors.sense_scene`): the dataset's depth cameras, placed by its sensors.yaml from the
scene's look objects, then the grasp target's points where the robot at the goal touches them cut
out (`datasets.generate.remove_target`, the keyhole). The target is the object of the dataset's goal
query whose pose region holds the goal's tip pose (MBM's requests do not name it; the nearest
query's object if none holds it, and the workspace says so). Clouds are always rendered on the CPU,
whatever the benchmark's device: the CPU launch adds the hits of a voxel in a fixed order, so the
cloud is the same bytes on every run (CUDA's atomics would not fix the order). Rendered clouds are
kept in memory only (a few per process, for the problem check and the runs); the bench writes each
problem's cloud under its output directory as a record, never next to the problem.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..collision import Checker
from ..datasets.generate import load_sensed_scene, remove_target, sensed_cloud_path
from ..datasets.ik import link_matrices, pose_matrix
from ..datasets.spec import DatasetSpec, DatasetSpecError
from ..robot import RobotModel
from ..scene import Scene
from .experiment import BenchError

RENDER_DEVICE = "cpu"  # deterministic (see the module's docstring)
_CACHE_SIZE = 4
_cache: OrderedDict = OrderedDict()


@dataclasses.dataclass(frozen=True)
class SensedWorkspace:
    """A problem's sensed cloud and where it came from."""

    cloud: np.ndarray  # (N, 3) float32, base frame
    source: str  # "file" (scene_sensedNNNN.npy) or "rendered"
    description: str  # one line for logs: the file, or the dataset, cameras and keyhole target
    dataset: str | None = None
    cameras: int | None = None
    target: str | None = None

    @property
    def scene(self) -> Scene:
        return Scene.from_points(self.cloud, name="sensed")

    def checker(self, robot: RobotModel, device: str = "cpu") -> Checker:
        """The voxel-backend checker of the cloud (the benchmark plans and validates with it)."""
        return Checker(robot, self.scene, backend="voxels", device=device)


def cloud_file(files) -> Path:
    """The problem's own sensed cloud file (it may not exist)."""
    return sensed_cloud_path(files.scene.parent, files.id)


def sensed_workspace(files, problem, robot: RobotModel, dataset: str | None) -> SensedWorkspace:
    """The problem's sensed workspace: its cloud file, else rendered with `dataset`'s cameras
    (remembered for the next few calls of this process); BenchError if neither can be had."""
    path = cloud_file(files)
    key = (str(Path(files.scene).resolve()), str(Path(files.request).resolve()), dataset, path.exists())
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    if path.exists():
        try:
            scene = load_sensed_scene(files)
        except ValueError as exc:
            raise BenchError(str(exc)) from None
        ws = SensedWorkspace(np.asarray(scene.points, np.float32), "file", f"file {path}")
    elif dataset is None:
        raise BenchError(f"problem {files.id}: no {path.name} and no dataset to render it with "
                         f"(give the set a dataset: NAME)")
    else:
        ws = render_workspace(problem, robot, dataset)
    _cache[key] = ws
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return ws


@lru_cache(maxsize=None)
def dataset_spec(name: str) -> DatasetSpec:
    """A dataset's definition (one read per process); it must have cameras."""
    try:
        spec = DatasetSpec.load(name)
    except DatasetSpecError as exc:
        raise BenchError(f"dataset {name}: {exc}") from None
    if spec.sensors is None:
        raise BenchError(f"dataset {name} has no sensors.yaml: it cannot render sensed clouds")
    return spec


def object_poses(scene: Scene) -> dict[str, np.ndarray]:
    """{primitive name: 4x4 pose}: a problem scene's objects, keyed as `DatasetSpec.sample_scene` keys them."""
    return {p.name: pose_matrix(p.position, p.quaternion) for p in scene.primitives}


def grasp_target(spec: DatasetSpec, poses: dict[str, np.ndarray], goal_tip: np.ndarray) -> tuple[str, bool]:
    """(object, held): the object of the goal query whose region holds the goal's tip pose (held
    True), else of the query whose region centre is nearest to it (held False)."""
    best = None
    for query in spec.goal_queries:
        if query.object not in poses:
            continue
        region = query.region(poses[query.object], spec.ee_offset)
        if region.contains(goal_tip)[0]:
            return query.object, True
        dp, _ = region.errors(goal_tip)
        distance = float(np.linalg.norm(dp))
        if best is None or distance < best[0]:
            best = (distance, query.object)
    if best is None:
        raise BenchError(f"dataset {spec.name}: none of its goal queries' objects is in the scene")
    return best[1], False


def render_workspace(problem, robot: RobotModel, dataset: str) -> SensedWorkspace:
    """The problem's cloud as `firewarp generate --sensed` makes it: rendered by `dataset`'s cameras
    from the geometric scene, the goal's keyhole cut into the grasp target."""
    from ..datasets.sensors import sense_scene

    spec = dataset_spec(dataset)
    poses = object_poses(problem.scene)
    try:
        full, cameras = sense_scene(spec.sensors, problem.scene, poses, device=RENDER_DEVICE)
    except (DatasetSpecError, ValueError) as exc:
        raise BenchError(f"problem {problem.id}: cannot render {dataset}'s cameras: {exc}") from None
    goal = robot.prepare_state(problem.goal)
    target, held = grasp_target(spec, poses, link_matrices(robot, goal, spec.tip_link))
    exact = Checker(robot, problem.scene, device=RENDER_DEVICE)
    cloud = remove_target(full, problem.scene, target, spec.sensors.resolution, exact.sphere_centers(goal[None])[0],
                          robot.sphere_radius)
    how = "" if held else " (the nearest goal query: none holds the goal tip pose)"
    return SensedWorkspace(np.ascontiguousarray(cloud, np.float32), "rendered",
                           f"rendered by the {dataset} cameras ({len(cameras)}), keyhole in {target}{how}",
                           dataset=dataset, cameras=len(cameras), target=target)


def write_cloud(ws: SensedWorkspace, path: Path) -> None:
    """The cloud as an .npy record (written whole: a temporary file renamed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.save(f, ws.cloud)
    tmp.replace(path)
