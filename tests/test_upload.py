"""The host uploader (firewarp.upload): table layouts and the errors bad input gets."""

from __future__ import annotations

import numpy as np
import pytest

from firewarp.planning.samplers import Sampler
from firewarp.robot import RobotModel
from firewarp.scene import Primitive, Scene, VoxelGrid
from firewarp.upload import put_robot, put_samplers, put_scenes


def _scenes():
    box = Primitive("box", "box", (0.4, 0.6, 0.3), np.array([1.2, 0.1, 0.8]))
    can = Primitive("can", "cylinder", (0.14, 0.03), np.array([1.0, 0.0, 1.0]))
    ball = Primitive("ball", "sphere", (0.05,), np.array([0.8, -0.2, 0.9]))
    return [Scene([box, can]), Scene([]), Scene([ball])]


def test_scenes_share_one_table_in_order():
    env = put_scenes(_scenes(), "cpu")
    assert env.prim_start.numpy().tolist() == [0, 2, 2, 3]
    assert env.prim_type.numpy().tolist() == [0, 1, 2]  # box, cylinder, sphere
    np.testing.assert_allclose(env.prim_size.numpy()[1], [0.03, 0.07, 0.0])  # radius, half height
    np.testing.assert_allclose(env.prim_bound_center.numpy()[2], [0.8, -0.2, 0.9], rtol=1e-6)
    empty = put_scenes([Scene([])], "cpu")
    assert empty.prim_start.numpy().tolist() == [0, 0] and empty.prim_type.shape == (1,)  # padded


def test_bounding_boxes_hold_their_primitives():
    """The culls' boxes: each primitive's world box, and each environment's box around all of its primitives
    (an environment without any: a box near nothing)."""
    scenes = _scenes()
    env = put_scenes(scenes, "cpu")
    half, centre = env.prim_bound_half.numpy()[:3], env.prim_bound_center.numpy()[:3]
    np.testing.assert_allclose(half[0], [0.2, 0.3, 0.15], atol=2e-4)  # an axis-aligned box: its half extents
    np.testing.assert_allclose(half[2], [0.05] * 3, atol=2e-4)
    env_c, env_h = env.env_bound_center.numpy(), env.env_bound_half.numpy()
    lo, hi = env_c[0] - env_h[0], env_c[0] + env_h[0]
    assert (lo <= (centre[:2] - half[:2]).min(0)).all() and (hi >= (centre[:2] + half[:2]).max(0)).all()
    assert (env_h[1] < 0).all() and np.allclose(env_c[2], centre[2], atol=1e-6)
    rng = np.random.default_rng(0)
    for prim in scenes[0].primitives:  # every corner of a primitive's world box lies inside its box
        lo, hi = prim.world_aabb()
        corners = lo + (hi - lo) * rng.integers(0, 2, (8, 3))
        assert (np.abs(corners - env_c[0]) <= env_h[0] + 1e-6).all()


def test_scene_and_sampler_uploads_name_bad_input():
    scenes = _scenes()
    with pytest.raises(ValueError, match="unknown collision backend 'mesh'"):
        put_scenes(scenes, "cpu", "mesh")
    with pytest.raises(ValueError, match="needs the grid"):
        put_scenes(scenes, "cpu", "voxels")
    with pytest.raises(ValueError, match="3 scenes but 1 distance fields"):
        put_scenes(scenes, "cpu", "voxels", grid=VoxelGrid.covering(np.zeros(3), np.ones(3)), fields=[None])
    with pytest.raises(ValueError, match="7-joint centres; the robot plans 8 joints"):
        put_samplers([Sampler.gmm(np.zeros((4, 7)))], 8, "cpu")
    with pytest.raises(ValueError, match="share sigma2, mix and wide"):
        put_samplers([Sampler.gmm(np.zeros((2, 8)), mix=0.5), Sampler.gmm(np.zeros((2, 8)), mix=0.3)], 8, "cpu")


def test_samplers_of_a_batch_concatenate_their_centres():
    a, b = np.arange(16.0).reshape(2, 8), -np.arange(24.0).reshape(3, 8)
    arrays = put_samplers([Sampler.gmm(a), Sampler.uniform(8), Sampler.gmm(b)], 8, "cpu", simd=True, capacity=10)
    assert arrays.center_start.numpy().tolist() == [0, 2, 2, 5]
    np.testing.assert_array_equal(arrays.centers.numpy()[:5], np.concatenate([a, b]))
    assert arrays.centers.shape == (10, 8) and arrays.center_columns.shape == (8, 18)
    np.testing.assert_array_equal(arrays.center_columns.numpy()[:, :5], np.concatenate([a, b]).T)
    assert arrays.sigma == pytest.approx(np.sqrt(0.2)) and arrays.mix == 0.5 and arrays.simd == 1


def test_robot_tables_sort_spheres_by_link():
    robot = RobotModel.fetch()
    arrays = put_robot(robot, "cpu")
    start = arrays.link_sphere_start.numpy()
    assert start[0] == 0 and start[-1] == robot.num_spheres and np.all(np.diff(start) >= 0)
    for link in range(len(robot.link_names)):
        assert np.all(robot.sphere_link[start[link]:start[link + 1]] == link)
    assert arrays.dof == robot.dof and arrays.num_links == len(robot.link_names)
    np.testing.assert_array_equal(arrays.link_joint_type.numpy(), robot.link_joint_type)


def test_robot_tables_are_made_once_per_robot_and_device():
    """Checkers of one robot share its tables; another robot object, even an equal one, gets its own, and
    a collected robot's tables are not handed to a new one."""
    import dataclasses
    import gc

    robot = RobotModel.fetch()
    arrays = put_robot(robot, "cpu")
    assert put_robot(robot, "cpu") is arrays
    other = dataclasses.replace(robot)
    assert put_robot(other, "cpu") is not arrays
    np.testing.assert_array_equal(put_robot(other, "cpu").link_sphere_start.numpy(), arrays.link_sphere_start.numpy())
    # A new robot at a collected one's address (id) is not given the collected one's tables.
    import weakref

    from firewarp import upload

    class Gone:
        pass

    gone = Gone()
    dead = weakref.ref(gone)
    del gone
    gc.collect()
    again = dataclasses.replace(robot)
    upload._ROBOTS[(id(again), "cpu")] = (dead, "stale")
    assert put_robot(again, "cpu") != "stale"


def test_primitive_table_follows_the_scenes_primitives():
    """A scene's table is made once and made again when its primitives change; its rows are each
    primitive's own values."""
    box = Primitive("b", "box", (0.2, 0.4, 0.6), np.array([1.0, 0.0, 0.5]), np.array([0.0, 0.0, 0.3826834, 0.9238795]))
    cyl = Primitive("c", "cylinder", (0.3, 0.05), np.array([0.5, 0.5, 0.8]), np.array([0.3826834, 0.0, 0.0, 0.9238795]))
    ball = Primitive("s", "sphere", (0.1,), np.array([0.0, 1.0, 1.0]))
    scene = Scene(primitives=[box, cyl])
    first = scene.primitive_table()
    assert scene.primitive_table() is first
    scene.primitives.append(ball)
    table = scene.primitive_table()
    assert table is not first and table.primitives == (box, cyl, ball)
    for i, p in enumerate(scene.primitives):
        lo, hi = p.world_aabb()
        np.testing.assert_allclose(table.position[i] - table.aabb_half[i], lo)
        np.testing.assert_allclose(table.position[i] + table.aabb_half[i], hi)
        np.testing.assert_allclose(table.half_extents[i], p.half_extents())
        assert table.bound_radius[i] == pytest.approx(p.bounding_radius())
    assert table.upright.tolist() == [True, False, True] and table.tilted_cylinders.tolist() == [1]
    scene.primitives[0] = Primitive("b2", "box", (0.2, 0.2, 0.2), np.zeros(3))
    assert scene.primitive_table() is not table
