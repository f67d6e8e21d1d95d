"""MotionBenchMaker problem sets: `sceneNNNN.yaml` (MoveIt planning scene) + `requestNNNN.yaml`.

The request holds the full start joint state and the goal as joint constraints of group
`arm_with_torso`; firewarp keeps the group's joints and holds the rest at the robot's tuck.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .. import yamlio
from ..robot import RobotModel
from ..scene import Scene, SceneFormatError


class ProblemFormatError(ValueError):
    """An MBM request/scene pair that cannot be read."""


@dataclass(frozen=True)
class ProblemFiles:
    id: int
    scene: Path
    request: Path


@dataclass
class Problem:
    id: int
    scene: Scene
    start: np.ndarray
    goal: np.ndarray
    joint_names: tuple[str, ...]
    files: ProblemFiles | None = None


_SCENE = re.compile(r"scene(\d+)\.yaml$")


def list_problems(directory: str | Path) -> list[ProblemFiles]:
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"problem directory {directory} does not exist")
    found = []
    for scene in sorted(directory.glob("scene*.yaml")):
        m = _SCENE.search(scene.name)
        if not m:
            continue
        request = directory / f"request{m.group(1)}.yaml"
        if request.exists():
            found.append(ProblemFiles(int(m.group(1)), scene, request))
    if not found:
        raise FileNotFoundError(f"{directory} holds no sceneNNNN.yaml/requestNNNN.yaml pairs")
    return found


def read_request(path: Path, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of an MBM motion-plan request, in the robot's group order (unclamped)."""
    try:
        data = yamlio.safe_load(Path(path).read_text())
        joint_state = data["start_state"]["joint_state"]
        start_map = dict(zip(joint_state["name"], joint_state["position"], strict=True))
        constraints = data["goal_constraints"][0]["joint_constraints"]
        goal_map = {c["joint_name"]: float(c["position"]) for c in constraints}
    except (OSError, yaml.YAMLError) as exc:
        raise ProblemFormatError(f"{path}: cannot read request YAML: {exc}") from exc
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise ProblemFormatError(f"{path}: not an MBM motion plan request ({exc!r})") from exc
    unknown = [name for name in goal_map if name not in robot.joint_names]
    if unknown:
        raise ProblemFormatError(f"{path}: goal names joint(s) {', '.join(unknown)} outside group "
                                 f"{robot.source.get('group', '')} ({', '.join(robot.joint_names)})")
    try:
        return robot.state_from_joint_map(start_map), robot.state_from_joint_map(goal_map)
    except KeyError as exc:
        raise ProblemFormatError(f"{path}: {exc}") from exc


def load_problem(files: ProblemFiles, robot: RobotModel) -> Problem:
    try:
        scene = Scene.from_mbm_yaml(files.scene)
    except SceneFormatError as exc:
        raise ProblemFormatError(str(exc)) from exc
    start, goal = read_request(files.request, robot)
    return Problem(id=files.id, scene=scene, start=start, goal=goal,
                   joint_names=robot.joint_names, files=files)


def select_problems(directory: str | Path, ids: set[int] | None = None) -> list[ProblemFiles]:
    """The problems of `directory` with these ids (all when None); an id it lacks is an error."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise FileNotFoundError(f"{directory} is not a directory")
    files = list_problems(directory)
    if ids is None:
        return files
    by_id = {f.id: f for f in files}
    missing = sorted(ids - set(by_id))
    if missing:
        raise ValueError(f"problem id(s) {format_ids(missing)} not in {directory} "
                         f"(it has {format_ids(sorted(by_id))})")
    return [by_id[i] for i in sorted(ids)]


def format_ids(ids: list[int]) -> str:
    """[1, 2, 3, 7] -> '1-3,7' (the inverse of `parse_ids`)."""
    parts, i = [], 0
    while i < len(ids):
        j = i
        while j + 1 < len(ids) and ids[j + 1] == ids[j] + 1:
            j += 1
        parts.append(str(ids[i]) if i == j else f"{ids[i]}-{ids[j]}")
        i = j + 1
    return ",".join(parts)


MAX_ID_SPAN = 1_000_000  # ids one range may name (a set of them is built)


def parse_ids(spec: str | None) -> set[int] | None:
    """'1-50', '1,3,7' or '1-5,9' -> a set of ids; None -> all."""
    if spec is None or spec.strip() in ("", "all"):
        return None
    ids: set[int] = set()
    for part in spec.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)|(\d+)", part)
        if not m:
            raise ValueError(f"bad id range {part!r}; use forms like 1-50 or 1,3,7")
        if m.group(3):
            ids.add(int(m.group(3)))
        else:
            lo, hi = int(m.group(1)), int(m.group(2))
            if lo > hi:
                raise ValueError(f"bad id range {part!r}: {lo} > {hi}")
            if hi - lo >= MAX_ID_SPAN:
                raise ValueError(f"id range {part!r} spans more than {MAX_ID_SPAN:,} ids")
            ids.update(range(lo, hi + 1))
    return ids


def write_problem(directory: str | Path, problem_id: int, scene: Scene, start_state: dict[str, float],
                  goal: dict[str, float], group: str = "arm_with_torso") -> ProblemFiles:
    """Write an MBM-format scene/request pair (atomically), readable by MBM tools and firewarp."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    objects = [{"header": {"frame_id": "base_link"}, "id": p.name,
                "primitives": [{"type": p.kind, "dimensions": [float(v) for v in p.dims]}],
                "primitive_poses": [{"position": [float(v) for v in p.position],
                                     "orientation": [float(v) for v in p.quaternion]}]}
               for p in scene.primitives]
    scene_doc = {"name": scene.name, "robot_model_name": "fetch",
                 "world": {"collision_objects": objects}}
    request_doc = {
        "group_name": group, "planner_id": "", "num_planning_attempts": 1, "allowed_planning_time": 60,
        "start_state": {"joint_state": {"header": {"frame_id": "base_link"},
                                        "name": list(start_state), "position": [float(v) for v in start_state.values()]}},
        "goal_constraints": [{"joint_constraints": [
            {"joint_name": k, "position": float(v), "tolerance_above": 0.001, "tolerance_below": 0.001,
             "weight": 1.0} for k, v in goal.items()]}],
    }
    files = ProblemFiles(problem_id, directory / f"scene{problem_id:04d}.yaml",
                         directory / f"request{problem_id:04d}.yaml")
    for path, doc in ((files.scene, scene_doc), (files.request, request_doc)):
        tmp = path.with_suffix(".yaml.tmp")
        tmp.write_text(yamlio.safe_dump(doc, sort_keys=False))
        tmp.replace(path)
    return files
