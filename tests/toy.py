"""A toy robot for planner tests: one sphere moved by two prismatic joints (x, y) in a plane.

Small enough that narrow passages and infeasible queries are easy to build exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from firewarp.robot import RobotModel
from firewarp.scene import Primitive, Scene

TOY_URDF = """<?xml version="1.0"?>
<robot name="toy">
  <link name="base"/>
  <link name="slider_x"/>
  <link name="body">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="{radius}"/></geometry></collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="slider_x"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="slider_x"/><child link="body"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""
TOY_SRDF = """<?xml version="1.0"?>
<robot name="toy"><group name="plane"><joint name="x"/><joint name="y"/></group></robot>
"""


def toy_robot(directory: Path, radius: float = 0.02) -> RobotModel:
    (directory / "toy.urdf").write_text(TOY_URDF.format(radius=radius))
    (directory / "toy.srdf").write_text(TOY_SRDF)
    return RobotModel.load(directory / "toy.urdf", directory / "toy.srdf", group="plane")


def wall_with_gap(gap: float = 0.06, thickness: float = 0.1) -> Scene:
    """A wall at x = 0 spanning y in [-1.5, 1.5] except one gap of width `gap` centred at y = 0.5."""
    low, high = 0.5 - gap / 2, 0.5 + gap / 2
    return Scene(primitives=[
        Primitive("wall_low", "box", (thickness, low + 1.5, 0.2), np.array([0.0, (low - 1.5) / 2, 0.0])),
        Primitive("wall_high", "box", (thickness, 1.5 - high, 0.2), np.array([0.0, (high + 1.5) / 2, 0.0])),
    ])


def boxed_in(center=(0.6, 0.0), size: float = 0.3) -> Scene:
    """Four walls enclosing a square around `center`: queries into it are infeasible."""
    cx, cy = center
    h, t = size / 2, 0.05
    return Scene(primitives=[
        Primitive("n", "box", (size + 2 * t, t, 0.2), np.array([cx, cy + h + t / 2, 0.0])),
        Primitive("s", "box", (size + 2 * t, t, 0.2), np.array([cx, cy - h - t / 2, 0.0])),
        Primitive("e", "box", (t, size, 0.2), np.array([cx + h + t / 2, cy, 0.0])),
        Primitive("w", "box", (t, size, 0.2), np.array([cx - h - t / 2, cy, 0.0])),
    ])
