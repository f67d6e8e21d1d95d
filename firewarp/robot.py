"""Robot model: a URDF with sphere collision geometry plus an SRDF, flattened into kernel tables.

The tables are plain numpy arrays so that every consumer (Warp kernels, numpy references, torch
code) can read them without knowing about URDF parsing.
"""

from __future__ import annotations

import functools

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yourdfpy

from .kernels.types import JOINT_FIXED, JOINT_PRISMATIC, JOINT_REVOLUTE

# MBM's tuck state for the joints outside the planning group (robots/fetch.yaml).
FETCH_TUCK = {
    "torso_lift_joint": 0.1, "shoulder_pan_joint": 1.32, "shoulder_lift_joint": 1.4,
    "upperarm_roll_joint": -0.2, "elbow_flex_joint": 1.72, "forearm_roll_joint": 0.0,
    "wrist_flex_joint": 1.66, "wrist_roll_joint": 0.0, "head_pan_joint": 0.0, "head_tilt_joint": 0.0,
    "bellows_joint": 0.05, "l_gripper_finger_joint": 0.05, "r_gripper_finger_joint": 0.05,
    "l_wheel_joint": 0.0, "r_wheel_joint": 0.0,
}
# FIRE's projection frames: the arm and gripper link origins (seed paper, Sec. IV-A).
FETCH_PROJECTION_LINKS = (
    "shoulder_pan_link", "shoulder_lift_link", "upperarm_roll_link", "elbow_flex_link",
    "forearm_roll_link", "wrist_flex_link", "wrist_roll_link", "gripper_link",
    "l_gripper_finger_link", "r_gripper_finger_link",
)
FETCH_END_EFFECTOR = "gripper_link"  # the hand's frame (between the fingers)
LIMIT_TOLERANCE = 1e-4


class RobotModelError(ValueError):
    """The URDF/SRDF pair cannot be turned into a planning model."""


class UnknownJointError(KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0])


class JointLimitError(ValueError):
    pass


def _origin_matrix(origin) -> np.ndarray:
    return np.eye(4) if origin is None else np.asarray(origin, dtype=np.float64)


def _axis_transform(joint_type: int, axis: np.ndarray, value: float) -> np.ndarray:
    """Motion of a joint about/along its (unit) axis, as a 4x4 transform."""
    t = np.eye(4)
    if joint_type == JOINT_PRISMATIC:
        t[:3, 3] = axis * value
    elif joint_type == JOINT_REVOLUTE:
        x, y, z = axis
        c, s = np.cos(value), np.sin(value)
        k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
        t[:3, :3] = np.eye(3) + s * k + (1 - c) * (k @ k)
    return t


def read_srdf(path: str | Path) -> tuple[dict[str, list[str]], set[frozenset[str]]]:
    """Return the SRDF's joint groups and its disabled link pairs."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotModelError(f"cannot read SRDF {path}: {exc}") from exc
    groups = {g.get("name"): [j.get("name") for j in g.findall("joint")] for g in root.findall("group")}
    disabled = {frozenset((d.get("link1"), d.get("link2"))) for d in root.findall("disable_collisions")}
    return groups, disabled


@dataclass(frozen=True)
class RobotModel:
    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    link_names: tuple[str, ...]
    link_parent: np.ndarray
    link_origin: np.ndarray
    link_joint_type: np.ndarray
    link_axis: np.ndarray
    link_q_index: np.ndarray
    sphere_link: np.ndarray
    sphere_center: np.ndarray
    sphere_radius: np.ndarray
    self_pairs: np.ndarray
    projection_links: tuple[str, ...] = ()
    end_effector: str = ""  # the hand's link; "" : the last link the group's joints move (`hand_link`)
    source: dict = field(default_factory=dict, compare=False)

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def num_spheres(self) -> int:
        return len(self.sphere_radius)

    @property
    def hand_link(self) -> str:
        """`end_effector`, or else the last link (in chain order) that the group's joints move."""
        return self.end_effector or self.link_names[int(np.flatnonzero(self.link_q_index >= 0)[-1])]

    # ------------------------------------------------------------------ loading
    @classmethod
    def fetch(cls) -> "RobotModel":
        """The packaged Fetch model (`assets/fetch/`), group arm_with_torso, MBM tuck elsewhere."""
        base = resources.files("firewarp.assets") / "fetch"
        return cls.load(Path(str(base / "fetch_spheres.urdf")), Path(str(base / "fetch.srdf")),
                        group="arm_with_torso", fixed_joint_values=FETCH_TUCK,
                        projection_links=FETCH_PROJECTION_LINKS, end_effector=FETCH_END_EFFECTOR)

    @classmethod
    def fetch_shared(cls) -> "RobotModel":
        """One packaged Fetch model per process, for workers that plan many problems (read-only)."""
        return _shared_fetch()

    @classmethod
    def load(cls, urdf: str | Path, srdf: str | Path, group: str = "arm_with_torso",
             fixed_joint_values: dict[str, float] | None = None,
             projection_links: tuple[str, ...] = (), end_effector: str = "") -> "RobotModel":
        try:
            model = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=False,
                                       load_collision_meshes=False).robot
        except Exception as exc:  # yourdfpy raises assorted types for bad files
            raise RobotModelError(f"cannot read URDF {urdf}: {exc}") from exc
        groups, disabled = read_srdf(srdf)
        if group not in groups:
            raise RobotModelError(f"SRDF {srdf} has no group {group!r}; groups: {sorted(groups)}")
        active = groups[group]
        joints = {j.name: j for j in model.joints}
        for name in active:
            if name not in joints:
                raise RobotModelError(f"group {group!r} names joint {name!r}, which the URDF lacks")
        fixed_values = dict(fixed_joint_values or {})

        # Topological order: breadth-first from the root link.
        children: dict[str, list] = {}
        for j in model.joints:
            children.setdefault(j.parent, []).append(j)
        child_links = {j.child for j in model.joints}
        roots = [l.name for l in model.links if l.name not in child_links]
        if len(roots) != 1:
            raise RobotModelError(f"URDF must have exactly one root link, found {roots}")
        order, parent_joint = [roots[0]], {roots[0]: None}
        for link in order:
            for j in children.get(link, []):
                order.append(j.child)
                parent_joint[j.child] = j
        index = {name: i for i, name in enumerate(order)}

        n = len(order)
        link_parent = np.full(n, -1, np.int32)
        link_origin = np.tile(np.eye(4), (n, 1, 1))
        link_type = np.zeros(n, np.int32)
        link_axis = np.zeros((n, 3))
        link_q = np.full(n, -1, np.int32)
        lower, upper = np.zeros(len(active)), np.zeros(len(active))
        for i, link in enumerate(order):
            j = parent_joint[link]
            if j is None:
                continue
            link_parent[i] = index[j.parent]
            origin = _origin_matrix(j.origin)
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), np.float64)
            axis = axis / np.linalg.norm(axis)
            jtype = {"revolute": JOINT_REVOLUTE, "continuous": JOINT_REVOLUTE,
                     "prismatic": JOINT_PRISMATIC}.get(j.type, JOINT_FIXED)
            if j.name in active:
                if jtype == JOINT_FIXED:
                    raise RobotModelError(f"group joint {j.name!r} is {j.type} in the URDF")
                q = active.index(j.name)
                link_q[i], link_type[i], link_axis[i] = q, jtype, axis
                if j.type == "continuous" or j.limit is None:
                    lower[q], upper[q] = -np.pi, np.pi
                else:
                    lower[q], upper[q] = j.limit.lower, j.limit.upper
            elif jtype != JOINT_FIXED:
                # Non-group joints are frozen at their given value (MBM tuck) and folded in.
                origin = origin @ _axis_transform(jtype, axis, fixed_values.get(j.name, 0.0))
            link_origin[i] = origin

        sphere_link, centers, radii = [], [], []
        for link in model.links:
            for c in link.collisions:
                if c.geometry.sphere is None:
                    raise RobotModelError(
                        f"link {link.name!r} has non-sphere collision geometry; firewarp needs a "
                        "spherized URDF")
                sphere_link.append(index[link.name])
                centers.append(_origin_matrix(c.origin)[:3, 3])
                radii.append(c.geometry.sphere.radius)
        sphere_link = np.asarray(sphere_link, np.int32)
        order_by_link = np.argsort(sphere_link, kind="stable")
        sphere_link = sphere_link[order_by_link]
        centers = np.asarray(centers, np.float64)[order_by_link]
        radii = np.asarray(radii, np.float64)[order_by_link]

        self_pairs = _self_collision_pairs(order, link_parent, link_q, sphere_link, disabled)
        for name in (*projection_links, *([end_effector] if end_effector else [])):
            if name not in index:
                raise RobotModelError(f"link {name!r} (projection or end effector) is not in the URDF")
        return cls(name=model.name, joint_names=tuple(active), lower=lower, upper=upper,
                   link_names=tuple(order), link_parent=link_parent, link_origin=link_origin,
                   link_joint_type=link_type, link_axis=link_axis, link_q_index=link_q,
                   sphere_link=sphere_link, sphere_center=centers, sphere_radius=radii,
                   self_pairs=self_pairs, projection_links=tuple(projection_links), end_effector=end_effector,
                   source={"urdf": str(urdf), "srdf": str(srdf), "group": group})

    # ------------------------------------------------------------------ states
    def state_from_joint_map(self, mapping: dict[str, float]) -> np.ndarray:
        missing = [j for j in self.joint_names if j not in mapping]
        if missing:
            raise UnknownJointError(f"no value for joint(s) {', '.join(missing)}; the group has "
                                    f"{', '.join(self.joint_names)}")
        return np.array([float(mapping[j]) for j in self.joint_names])

    def prepare_state(self, q) -> np.ndarray:
        """Clamp values within 1e-4 of a limit (MBM stores roll goals at ±π); reject the rest. A new array."""
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.dof,):  # one state within limits:
            lower, upper = self._limit_lists()  # plain floats (a cold numpy call costs ~10 us inside a query)
            if all(lo <= v <= hi for v, lo, hi in zip(q.tolist(), lower, upper)):
                return q.copy()
        q = np.asarray(q, np.float64)
        if q.ndim == 0 or q.shape[-1] != self.dof:
            raise ValueError(f"state has {q.shape[-1] if q.ndim else 1} value(s), the group has {self.dof} joints")
        clamped = np.minimum(np.maximum(q, self.lower), self.upper)
        if (np.abs(clamped - q) <= LIMIT_TOLERANCE).all():  # false for NaN too
            return clamped
        rows = q.reshape(-1, self.dof)
        if not np.isfinite(rows).all():
            j = int(np.flatnonzero(~np.isfinite(rows).all(axis=0))[0])
            raise JointLimitError(f"joint {self.joint_names[j]} has a non-finite value")
        outside = (rows < self.lower - LIMIT_TOLERANCE) | (rows > self.upper + LIMIT_TOLERANCE)
        j = int(np.flatnonzero(outside.any(axis=0))[0])
        raise JointLimitError(f"joint {self.joint_names[j]} = {rows[outside[:, j], j][0]:.6f} "
                              f"is outside its limits [{self.lower[j]:.5f}, {self.upper[j]:.5f}]")

    def _limit_lists(self) -> tuple[list[float], list[float]]:
        cached = self.source.get("_limit_lists")
        if cached is None:
            cached = self.source["_limit_lists"] = (self.lower.tolist(), self.upper.tolist())
        return cached

    def sample_uniform(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lower, self.upper, size=(n, self.dof))

    def lever_arms(self) -> np.ndarray:
        """Cached `_compute_lever_arms` (read by every dense path check)."""
        cached = self.source.get("_lever_arms")
        if cached is None:
            cached = self.source["_lever_arms"] = self._compute_lever_arms()
        return cached.copy()

    def _compute_lever_arms(self) -> np.ndarray:
        """Upper bound on any sphere centre's speed per unit speed of each joint.

        A revolute joint moves a downstream point at its distance from the joint's axis. In the joint's
        link frame the point is the first offset down the chain (the next joint's origin, or the sphere's
        centre on that link) plus the rest, whose length the triangle inequality along the chain of link
        frames bounds whatever the other joints do (frame-to-frame offsets are fixed; prismatic joints
        add their travel): so the first offset's distance from the axis plus that bound (a roll joint's
        first offset lies along its axis). A prismatic joint moves every downstream point by exactly its
        displacement.
        """
        n = len(self.link_names)
        travel = np.zeros(n)
        for i, q in enumerate(self.link_q_index):
            if q >= 0 and self.link_joint_type[i] == JOINT_PRISMATIC:
                travel[i] = max(abs(self.lower[q]), abs(self.upper[q]))
        levers = np.zeros(self.dof)
        for s in range(self.num_spheres):
            first = np.asarray(self.sphere_center[s], np.float64)  # in the sphere's link frame
            rest = 0.0  # bound on the length of what lies below `first` on the chain
            link = self.sphere_link[s]
            while link >= 0:
                q = self.link_q_index[link]
                if q >= 0:
                    if self.link_joint_type[link] == JOINT_PRISMATIC:
                        lever = 1.0
                    else:
                        axis = self.link_axis[link] / np.linalg.norm(self.link_axis[link])
                        lever = np.linalg.norm(first - (first @ axis) * axis) + rest
                    levers[q] = max(levers[q], lever)
                rest += np.linalg.norm(first) + travel[link]
                first = np.asarray(self.link_origin[link][:3, 3], np.float64)
                link = self.link_parent[link]
        return levers

    def _descendant_mask(self) -> np.ndarray:
        n = len(self.link_names)
        mask = np.eye(n, dtype=bool)
        for i in range(n):  # topological order: parents come first
            p = self.link_parent[i]
            while p >= 0:
                mask[p, i] = True
                p = self.link_parent[p]
        return mask

    def _link_frames_at(self, q: np.ndarray) -> np.ndarray:
        frames = np.zeros((len(self.link_names), 4, 4))
        for i in range(len(self.link_names)):
            local = self.link_origin[i]
            if self.link_q_index[i] >= 0:
                local = local @ _axis_transform(self.link_joint_type[i], self.link_axis[i],
                                                q[self.link_q_index[i]])
            p = self.link_parent[i]
            frames[i] = local if p < 0 else frames[p] @ local
        return frames


def _self_collision_pairs(order, link_parent, link_q, sphere_link, disabled) -> np.ndarray:
    """Sphere pairs of links that can move relative to each other and that the SRDF allows."""
    n = len(order)
    # Links attached by fixed joints share a rigid body; links missing from the SRDF (spherization
    # helpers such as torso_lift_link_collision_2) use their rigid parent's name for SRDF look-ups.
    body = np.arange(n)
    for i in range(n):
        if link_parent[i] >= 0 and link_q[i] < 0:
            body[i] = body[link_parent[i]]
    srdf_links = {name for pair in disabled for name in pair}
    alias = []
    for i, name in enumerate(order):
        j = i
        while order[j] not in srdf_links and link_parent[j] >= 0 and link_q[j] < 0:
            j = link_parent[j]
        alias.append(order[j] if order[j] in srdf_links else name)

    spheres_of = {i: np.flatnonzero(sphere_link == i) for i in range(n)}
    pairs = []
    for a in range(n):
        for b in range(a + 1, n):
            if body[a] == body[b] or frozenset((alias[a], alias[b])) in disabled:
                continue
            if alias[a] == alias[b]:
                continue
            sa, sb = spheres_of[a], spheres_of[b]
            if len(sa) and len(sb):
                pairs.append(np.stack(np.meshgrid(sa, sb, indexing="ij"), -1).reshape(-1, 2))
    return np.concatenate(pairs).astype(np.int32) if pairs else np.zeros((0, 2), np.int32)


@functools.lru_cache(maxsize=1)
def _shared_fetch() -> RobotModel:
    return RobotModel.fetch()
