"""The CPU SIMD checks on kinematics the Fetch does not exercise: oblique joint axes, rotated joint
origins, negative axes and a prismatic joint (the Fetch's axes all lie along coordinate axes)."""

from __future__ import annotations

import numpy as np
import pytest

from firewarp.collision import Checker, CheckerConfig
from firewarp.robot import RobotModel
from firewarp.scene import Primitive, Scene

URDF = """<?xml version="1.0"?>
<robot name="oblique">
  <link name="base"><collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.06"/></geometry></collision></link>
  <link name="lift"><collision><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry></collision></link>
  <link name="upper">
    <collision><origin xyz="0.12 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
    <collision><origin xyz="0.24 0.01 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <link name="fore">
    <collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
    <collision><origin xyz="0.2 0 0.02"/><geometry><sphere radius="0.03"/></geometry></collision>
    <collision><origin xyz="0.3 0 0"/><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="base"/><child link="lift"/><origin xyz="0 0 0.15" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="lift"/><child link="upper"/><origin xyz="0 0 0.05" rpy="0.3 -0.2 0.5"/><axis xyz="0.3 0.5 0.8"/>
    <limit lower="-3.0" upper="3.0" effort="1" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="2.8" effort="1" velocity="1"/>
  </joint>
</robot>
"""
SRDF = """<?xml version="1.0"?>
<robot name="oblique">
  <group name="arm"><joint name="lift"/><joint name="shoulder"/><joint name="elbow"/></group>
</robot>
"""


@pytest.fixture(scope="module")
def oblique(tmp_path_factory):
    d = tmp_path_factory.mktemp("oblique")
    (d / "oblique.urdf").write_text(URDF)
    (d / "oblique.srdf").write_text(SRDF)
    return RobotModel.load(d / "oblique.urdf", d / "oblique.srdf", group="arm")


def _scene() -> Scene:
    q = np.array([0.2, -0.1, 0.3, 0.927])
    return Scene(primitives=[
        Primitive("box", "box", (0.2, 0.1, 0.3), np.array([0.35, 0.1, 0.2]), q / np.linalg.norm(q)),
        Primitive("post", "cylinder", (0.05, 0.4), np.array([-0.25, 0.2, 0.2])),
        Primitive("ball", "sphere", (0.08,), np.array([0.0, -0.35, 0.3])),
    ])


@pytest.mark.parametrize("backend", ["primitives", "voxels"])
def test_simd_matches_warp_path_on_oblique_arm(oblique, backend):
    scene = _scene()
    simd = Checker(oblique, scene, backend=backend, device="cpu", config=CheckerConfig(backend=backend))
    scalar = Checker(oblique, scene, backend=backend, device="cpu", config=CheckerConfig(backend=backend, simd=False))
    assert simd.simd and not scalar.simd
    rng = np.random.default_rng(3)
    q = rng.uniform(oblique.lower, oblique.upper, size=(5000, oblique.dof)).astype(np.float32)
    q[:50] += 0.5  # some outside the limits
    got, want = simd.valid_states(q), scalar.valid_states(q)
    assert 0.1 < want.mean() < 0.9  # both outcomes well represented
    np.testing.assert_array_equal(got, want)
    a, b = q[:1500], q[1500:3000]
    steps = rng.integers(1, 30, len(a)).astype(np.int32)
    np.testing.assert_array_equal(simd.valid_edges(a, b, steps=steps), scalar.valid_edges(a, b, steps=steps))


def _table_loop_checker(robot: RobotModel, scene: Scene, monkeypatch) -> Checker:
    """A checker over `robot` (a fresh copy: uploads are kept per robot) whose SIMD path's FK is the table loop."""
    with monkeypatch.context() as m:
        m.setenv("FIREWARP_SIMD_FK", "0")
        return Checker(robot, scene, device="cpu")


def test_generated_fk_answers_as_the_table_loop(oblique, monkeypatch, tmp_path):
    """The robot's generated SIMD forward kinematics (`RobotArrays.simd_fk`) against the table loop: the
    same states and edges, on the oblique arm (prismatic, oblique axes, rotated origins) and the Fetch."""
    d = tmp_path / "oblique"
    d.mkdir()
    (d / "oblique.urdf").write_text(URDF)
    (d / "oblique.srdf").write_text(SRDF)
    cases = [(oblique, lambda: RobotModel.load(d / "oblique.urdf", d / "oblique.srdf", group="arm"), _scene()),
             (RobotModel.fetch(), RobotModel.fetch, Scene(primitives=[
                 Primitive("shelf", "box", (0.3, 0.4, 0.02), np.array([0.7, 0.0, 0.8])),
                 Primitive("post", "cylinder", (0.05, 0.6), np.array([0.6, 0.4, 0.6]))]))]
    rng = np.random.default_rng(5)
    for robot, load, scene in cases:
        generated = Checker(robot, scene, device="cpu")
        generic = _table_loop_checker(load(), scene, monkeypatch)
        assert generated.robot_arrays.simd_fk != 0 and generic.robot_arrays.simd_fk == 0
        q = rng.uniform(robot.lower, robot.upper, size=(4000, robot.dof))
        want = generic.valid_states(q)
        assert 0.1 < want.mean() < 0.95
        np.testing.assert_array_equal(generated.valid_states(q), want)
        a, b = q[:1000], q[1000:2000]
        np.testing.assert_array_equal(generated.valid_edges(a, b), generic.valid_edges(a, b))
