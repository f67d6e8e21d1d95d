"""Dataset definitions in MotionBenchMaker's terms: nominal scene, variation, queries, sensors.

A definition is a folder with `dataset.yaml` naming its `scene.yaml` (MoveIt collision objects in
base_link), `variation.yaml`, `queries.yaml` and `sensors.yaml`, in MBM's own formats; firewarp's
are under `assets/scenes/<dataset>/` and `DatasetSpec.from_mbm_problem_config` reads MBM's
`configs/problems/<set>_fetch.yaml` directly (for side-by-side checks).

Semantics (MBM `SceneSampler::sample`, robowflex `TF::samplePoseUniform`):

* every object pose becomes  W * base_offset * nominal  with one "World" draw W per scene, then
  each object named in another variation is moved in its own frame: pose * V (one draw per object);
* a draw has position uniform in [-p, p] per axis and orientation Rx(a) Ry(b) Rz(c) with a, c
  uniform in [-o, o] and b = acos(uniform(cos(-o+pi/2), cos(o+pi/2))) - pi/2 (robowflex
  `RNG::uniformRPY`), angles clipped to (+-pi, +-pi/2, +-pi);
* a query asks the tip frame to reach  object_pose * offset * ee_offset^-1  within an axis-aligned
  box (base axes) of side lengths position_tol and XYZ-Euler orientation error within
  +-orientation_tol (MoveIt position/orientation constraints built by `ProblemGenerator`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from .. import yamlio
from ..scene import Scene
from .ik import PoseRegion, pose_matrix

DATASETS = ("bookshelf_small", "bookshelf_tall", "bookshelf_thin", "table_under_pick", "cage",
            "box", "table_pick")
WORLD = "World"


class DatasetSpecError(ValueError):
    """A dataset definition that cannot be read."""


def _read_yaml(path: Path):
    try:
        return yamlio.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise DatasetSpecError(f"{path}: cannot read YAML: {exc}") from exc


def _vec(value, n: int, what: str, path) -> np.ndarray:
    try:
        arr = np.asarray(value, np.float64).reshape(-1)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise DatasetSpecError(f"{path}: {what} must be {n} numbers, got {value!r}")
    return arr


def _pose(node, path, what: str) -> np.ndarray:
    if node is None:
        return np.eye(4)
    return pose_matrix(_vec(node.get("position", [0, 0, 0]), 3, f"{what} position", path),
                       _vec(node.get("orientation", [0, 0, 0, 1]), 4, f"{what} orientation", path))


def sample_rpy(bounds: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """robowflex RNG::uniformRPY(-bounds, bounds)."""
    lo = np.maximum([-np.pi, -np.pi / 2, -np.pi], -bounds)
    hi = np.minimum([np.pi, np.pi / 2, np.pi], bounds)
    a = rng.uniform(lo[0], hi[0])
    b = np.arccos(rng.uniform(np.cos(lo[1] + np.pi / 2), np.cos(hi[1] + np.pi / 2))) - np.pi / 2
    c = rng.uniform(lo[2], hi[2])
    return np.array([a, b, c])


@dataclass(frozen=True)
class Variation:
    names: tuple[str, ...]
    position: np.ndarray  # per-axis bound (uniform) or standard deviation (gaussian)
    orientation: np.ndarray  # per-axis RPY bound
    type: str = "uniform"

    @property
    def is_world(self) -> bool:
        return WORLD in self.names

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One 4x4 perturbation."""
        if self.type == "gaussian":
            pos = rng.normal(0.0, 1.0, 3) * self.position
        else:
            pos = rng.uniform(-1.0, 1.0, 3) * self.position
        rpy = sample_rpy(self.orientation, rng)
        m = np.eye(4)
        m[:3, :3] = Rotation.from_euler("XYZ", rpy).as_matrix()
        m[:3, 3] = pos
        return m


@dataclass(frozen=True)
class ObjectQuery:
    object: str
    tag: str
    offset: np.ndarray  # 4x4 in the object frame
    position_tol: np.ndarray  # full side lengths of the position box
    orientation_tol: np.ndarray
    attached: bool = False

    @property
    def name(self) -> str:
        return f"{self.object}_{self.tag}"

    def region(self, object_pose: np.ndarray, ee_offset: np.ndarray | None = None) -> PoseRegion:
        target = object_pose @ self.offset
        if ee_offset is not None:
            target = target @ np.linalg.inv(ee_offset)
        return PoseRegion.from_pose(target, self.position_tol, self.orientation_tol, name=self.name)


@dataclass(frozen=True)
class CameraModel:
    fx: float = 550.0
    fy: float = 550.0
    width: int = 640
    height: int = 480
    z_near: float = 0.01
    z_far: float = 10.0

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0


@dataclass(frozen=True)
class SensorSpec:
    camera: CameraModel
    look_objects: tuple[tuple[str, np.ndarray], ...]  # (object, point in the object frame)
    cam_points: np.ndarray  # (K, 3) camera positions in the base frame
    resolution: float = 0.02

    def camera_poses(self, object_poses: dict[str, np.ndarray]) -> np.ndarray:
        """(C, 4, 4) camera-to-base transforms, +z along the view direction (MBM `lookat`)."""
        poses = []
        for name, point in self.look_objects:
            if name not in object_poses:
                raise DatasetSpecError(f"sensor look object {name!r} is not in the scene")
            look = object_poses[name][:3, :3] @ point + object_poses[name][:3, 3]
            for eye in self.cam_points:
                poses.append(look_at(eye, look))
        return np.array(poses).reshape(-1, 4, 4)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MBM OctomapGenerator::lookat: camera at `eye`, z towards `target`, x = z x up, y = z x x."""
    z = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:  # looking straight up/down: any horizontal x
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    y /= np.linalg.norm(y)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


@dataclass
class SampledScene:
    scene: Scene
    object_poses: dict[str, np.ndarray]
    world: np.ndarray  # the World draw (4x4)
    object_offsets: dict[str, np.ndarray]  # each varied object's local draw (4x4)


@dataclass
class DatasetSpec:
    name: str
    nominal: Scene
    variations: tuple[Variation, ...]
    goal_queries: tuple[ObjectQuery, ...]
    start_queries: tuple[ObjectQuery, ...] = ()
    sensors: SensorSpec | None = None
    default_state: dict[str, float] = field(default_factory=dict)
    tip_link: str = "wrist_roll_link"
    group: str = "arm_with_torso"
    base_offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    ee_offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    samples: int = 100
    fire_name: str | None = None
    source: str = ""

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name_or_path: str | Path) -> "DatasetSpec":
        """A packaged dataset by name (`bookshelf_small`, ...) or a folder holding dataset.yaml."""
        path = Path(name_or_path)
        if not path.exists():
            base = Path(str(resources.files("firewarp.assets") / "scenes"))
            path = base / str(name_or_path)
            if not (path / "dataset.yaml").exists():
                known = sorted(p.name for p in base.iterdir() if (p / "dataset.yaml").exists())
                raise DatasetSpecError(f"unknown dataset {name_or_path!r}; known: {', '.join(known)}")
        if path.is_dir():
            path = path / "dataset.yaml"
        doc = _read_yaml(path) or {}
        root = path.parent

        def ref(key):
            if key not in doc:
                raise DatasetSpecError(f"{path}: missing entry {key!r}")
            return root / str(doc[key])

        robot_doc = _read_yaml(ref("robot")) if "robot" in doc else None
        start = doc.get("start", "tuck")
        spec = cls._build(name=str(doc.get("name", root.name)), scene_path=ref("scene"),
                          variation_path=ref("variation"), queries_path=ref("queries"),
                          sensors_path=ref("sensors") if "sensors" in doc else None,
                          robot_doc=robot_doc, doc=doc, source=str(path))
        if start == "tuck":
            spec.start_queries = ()
        elif start != "queries":
            raise DatasetSpecError(f"{path}: start must be 'tuck' or 'queries', got {start!r}")
        elif not spec.start_queries:
            raise DatasetSpecError(f"{path}: start is 'queries' but {doc['queries']} has no start_queries")
        return spec

    @classmethod
    def from_mbm_problem_config(cls, config: str | Path, mbm_configs: str | Path | None = None) -> "DatasetSpec":
        """Read MBM's `configs/problems/<set>_<robot>.yaml` (package:// paths resolved under configs/)."""
        config = Path(config)
        mbm_configs = Path(mbm_configs) if mbm_configs else config.parent.parent
        doc = _read_yaml(config) or {}

        def resolve(value: str) -> Path:
            prefix = "package://motion_bench_maker/configs/"
            return mbm_configs / value[len(prefix):] if value.startswith(prefix) else Path(value)

        robot_doc = _read_yaml(resolve(doc["robot_description"])) if "robot_description" in doc else None
        name = config.stem.rsplit("_", 1)[0]
        return cls._build(name=name, scene_path=resolve(doc["scene"]), variation_path=resolve(doc["variation"]),
                          queries_path=resolve(doc["queries"]), sensors_path=resolve(doc["sensors"]),
                          robot_doc=robot_doc, doc=doc, source=str(config), resolve=resolve)

    @classmethod
    def _build(cls, name, scene_path, variation_path, queries_path, sensors_path, robot_doc, doc, source,
               resolve=None) -> "DatasetSpec":
        try:
            return cls._assemble(name, scene_path, variation_path, queries_path, sensors_path, robot_doc, doc,
                                 source, resolve)
        except DatasetSpecError:
            raise
        except (KeyError, TypeError, ValueError) as exc:  # a value of the wrong type or shape, a bad scene
            raise DatasetSpecError(f"{source}: {type(exc).__name__}: {exc}") from None

    @classmethod
    def _assemble(cls, name, scene_path, variation_path, queries_path, sensors_path, robot_doc, doc, source,
                  resolve) -> "DatasetSpec":
        nominal = Scene.from_mbm_yaml(scene_path)
        nominal.name = name
        names = {p.name for p in nominal.primitives}
        variations = tuple(_read_variations(variation_path, names))
        starts, goals = _read_queries(queries_path, names)
        sensors = _read_sensors(sensors_path, resolve) if sensors_path else None
        default_state = {}
        if robot_doc:
            js = (robot_doc.get("robot_state") or {}).get("joint_state") or {}
            default_state = {str(k): float(v) for k, v in zip(js.get("name", []), js.get("position", []))}
        return cls(name=name, nominal=nominal, variations=variations, goal_queries=goals,
                   start_queries=starts, sensors=sensors, default_state=default_state,
                   tip_link=str(doc.get("tip_link", "wrist_roll_link")),
                   group=str(doc.get("planning_group", "arm_with_torso")),
                   base_offset=_pose(doc.get("base_offset"), source, "base_offset"),
                   ee_offset=_pose(doc.get("ee_offset"), source, "ee_offset"),
                   samples=int(doc.get("samples", 100)), fire_name=doc.get("fire_name"), source=source)

    # ------------------------------------------------------------------ properties
    @property
    def object_names(self) -> list[str]:
        return [p.name for p in self.nominal.primitives]

    @property
    def world_variation(self) -> Variation | None:
        found = [v for v in self.variations if v.is_world]
        return found[-1] if found else None

    @property
    def object_variations(self) -> list[Variation]:
        return [v for v in self.variations if not v.is_world]

    def varied_objects(self) -> list[str]:
        return [n for v in self.object_variations for n in v.names]

    def reference_object(self) -> str:
        """An object only the World variation moves (its pose reveals the World draw)."""
        varied = set(self.varied_objects())
        for name in self.object_names:
            if name not in varied:
                return name
        raise DatasetSpecError(f"{self.name}: every object is varied; no reference object")

    def fingerprint(self) -> str:
        """Hash of everything that decides what the generator draws."""
        def enc(x):
            if isinstance(x, np.ndarray):
                return np.round(x, 12).tolist()
            if isinstance(x, (list, tuple)):
                return [enc(v) for v in x]
            if isinstance(x, dict):
                return {k: enc(v) for k, v in sorted(x.items())}
            if hasattr(x, "__dataclass_fields__"):
                return {k: enc(getattr(x, k)) for k in x.__dataclass_fields__}
            return x
        doc = {"prims": [(p.name, p.kind, list(p.dims), enc(p.position), enc(p.quaternion)) for p in self.nominal.primitives],
               "var": enc(list(self.variations)), "goal": enc(list(self.goal_queries)),
               "start": enc(list(self.start_queries)), "sensors": enc(self.sensors),
               "tip": self.tip_link, "base": enc(self.base_offset), "ee": enc(self.ee_offset)}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]

    # ------------------------------------------------------------------ sampling
    def nominal_poses(self) -> dict[str, np.ndarray]:
        return {p.name: pose_matrix(p.position, p.quaternion) for p in self.nominal.primitives}

    def sample_scene(self, rng: np.random.Generator, name: str = "") -> SampledScene:
        poses = {k: self.base_offset @ v for k, v in self.nominal_poses().items()}
        world = np.eye(4)
        wv = self.world_variation
        if wv is not None:
            world = wv.sample(rng)
            poses = {k: world @ v for k, v in poses.items()}
        offsets = {}
        for var in self.object_variations:
            for obj in var.names:
                local = var.sample(rng)
                offsets[obj] = local
                poses[obj] = poses[obj] @ local
        return SampledScene(scene=self.scene_with_poses(poses, name), object_poses=poses, world=world,
                            object_offsets=offsets)

    def scene_with_poses(self, poses: dict[str, np.ndarray], name: str = "") -> Scene:
        prims = []
        for p in self.nominal.primitives:
            m = poses[p.name]
            prims.append(replace(p, position=m[:3, 3].copy(), quaternion=Rotation.from_matrix(m[:3, :3]).as_quat()))
        return Scene(primitives=prims, name=name or self.name)

    def query_pairs(self) -> list[tuple[ObjectQuery | None, ObjectQuery]]:
        """Start/goal query pairs MBM draws from (start None = the default state)."""
        if not self.start_queries:
            return [(None, g) for g in self.goal_queries]
        return [(s, g) for g in self.goal_queries for s in self.start_queries if s.name != g.name]


def _read_variations(path: Path, names: set[str]) -> list[Variation]:
    doc = _read_yaml(path)
    if not isinstance(doc, list):
        raise DatasetSpecError(f"{path}: a variation file is a list of {{names, position, orientation, type}}")
    out = []
    for entry in doc:
        try:
            var = Variation(names=tuple(str(n) for n in entry["names"]),
                            position=_vec(entry.get("position", [0, 0, 0]), 3, "position", path),
                            orientation=_vec(entry.get("orientation", [0, 0, 0]), 3, "orientation", path),
                            type=str(entry.get("type", "uniform")))
        except (KeyError, TypeError) as exc:
            raise DatasetSpecError(f"{path}: malformed variation {entry!r}: {exc}") from exc
        if var.type not in ("uniform", "gaussian"):
            raise DatasetSpecError(f"{path}: variation type {var.type!r}; choose uniform or gaussian")
        unknown = [n for n in var.names if n != WORLD and n not in names]
        if unknown:
            raise DatasetSpecError(f"{path}: variation names unknown object(s) {', '.join(unknown)}")
        out.append(var)
    return out


def _read_query_list(entries, path, names) -> tuple[ObjectQuery, ...]:
    out = []
    for entry in entries or []:
        try:
            off = entry.get("offset") or {}
            for obj in entry["objects"]:
                if obj not in names:
                    raise DatasetSpecError(f"{path}: query object {obj!r} is not in the scene")
                attached = entry.get("attached", False)
                out.append(ObjectQuery(
                    object=str(obj), tag=str(entry.get("tag", "")), offset=_pose(off, path, "query offset"),
                    position_tol=_vec(off.get("position_tol", [0.01] * 3), 3, "position_tol", path),
                    orientation_tol=_vec(off.get("orientation_tol", [0.01] * 3), 3, "orientation_tol", path),
                    attached=str(attached).lower() == "true"))
        except (KeyError, TypeError, AttributeError) as exc:
            raise DatasetSpecError(f"{path}: malformed query {entry!r}: {exc}") from exc
    return tuple(out)


def _read_queries(path: Path, names) -> tuple[tuple[ObjectQuery, ...], tuple[ObjectQuery, ...]]:
    doc = _read_yaml(path) or {}
    goals = _read_query_list(doc.get("goal_queries"), path, names)
    if not goals:
        raise DatasetSpecError(f"{path}: no goal_queries")
    return _read_query_list(doc.get("start_queries"), path, names), goals


def _read_sensors(path: Path, resolve=None) -> SensorSpec:
    doc = _read_yaml(path) or {}
    cam_path = doc.get("camera_config")
    camera = CameraModel()
    if cam_path:
        p = resolve(cam_path) if resolve else (path.parent / cam_path)
        c = _read_yaml(p) or {}
        camera = CameraModel(fx=float(c.get("focal_length_x", 550.0)), fy=float(c.get("focal_length_y", 550.0)),
                             width=int(c.get("width", 640)), height=int(c.get("height", 480)),
                             z_near=float(c.get("z_near", 0.01)), z_far=float(c.get("z_far", 10.0)))
    looks = tuple((str(e["name"]), _vec(e.get("position", [0, 0, 0]), 3, "look position", path))
                  for e in doc.get("look_objects") or [])
    points = np.asarray(doc.get("cam_points") or [], np.float64).reshape(-1, 3)
    if not looks or not len(points):
        raise DatasetSpecError(f"{path}: sensors need look_objects and cam_points")
    return SensorSpec(camera=camera, look_objects=looks, cam_points=points,
                      resolution=float(doc.get("resolution", 0.02)))
