"""Simulated depth cameras: exact ray casts against the boxes, cylinders and spheres of environment 0
of an `EnvArrays` (`firewarp.upload.put_scenes`).

`depth_image_kernel` renders z-depth images (pinhole, principal point cx, cy; pixel centres at
u + 0.5, v + 0.5); `sense_voxels_kernel` casts the same rays and accumulates hit points into a voxel
grid (count and sum per voxel, so the cloud is one mean surface point per occupied voxel, as an
octomap of the sensed scene keeps one cell per hit voxel); `first_hit_kernel` casts arbitrary rays
(visibility tests); `blocked_directions_kernel` counts the directions in which a robot link's
origin meets an obstacle within a reach (how enclosed the link is).
"""

import warp as wp

from .fk import fk_links
from .types import PRIM_BOX, PRIM_CYLINDER, EnvArrays, RobotArrays

wp.set_module_options({"enable_backward": False})

NO_HIT = wp.constant(1.0e30)
SURFACE_DEPTH = wp.constant(1.0e-4)
# Bounding spheres are widened by this fraction and margin (m) for the cull, so that rounding never
# culls a ray that grazes a primitive.
CULL_SCALE = wp.constant(1.0001)
CULL_MARGIN = wp.constant(1.0e-6)


@wp.func
def ray_box(o: wp.vec3, d: wp.vec3, h: wp.vec3) -> float:
    """Smallest t >= 0 with o + t d on the surface of the box |x_i| <= h_i (NO_HIT if none)."""
    t0 = float(-1.0e30)
    t1 = float(1.0e30)
    for i in range(3):
        if wp.abs(d[i]) < 1.0e-12:
            if wp.abs(o[i]) > h[i]:
                return NO_HIT
        else:
            inv = 1.0 / d[i]
            a = (-h[i] - o[i]) * inv
            b = (h[i] - o[i]) * inv
            t0 = wp.max(t0, wp.min(a, b))
            t1 = wp.min(t1, wp.max(a, b))
    if t1 < t0 or t1 < 0.0:
        return NO_HIT
    if t0 >= 0.0:
        return t0
    return t1  # origin inside: the exit point


@wp.func
def ray_cylinder(o: wp.vec3, d: wp.vec3, radius: float, half: float) -> float:
    """Cylinder about local z, |z| <= half, x^2 + y^2 <= radius^2."""
    best = float(NO_HIT)
    a = d[0] * d[0] + d[1] * d[1]
    if a > 1.0e-18:
        b = o[0] * d[0] + o[1] * d[1]
        c = o[0] * o[0] + o[1] * o[1] - radius * radius
        disc = b * b - a * c
        if disc >= 0.0:
            s = wp.sqrt(disc)
            for k in range(2):
                t = (-b - s) / a
                if k == 1:
                    t = (-b + s) / a
                if t >= 0.0 and t < best and wp.abs(o[2] + t * d[2]) <= half:
                    best = t
    if wp.abs(d[2]) > 1.0e-12:
        for k in range(2):
            zc = -half
            if k == 1:
                zc = half
            t = (zc - o[2]) / d[2]
            if t >= 0.0 and t < best:
                x = o[0] + t * d[0]
                y = o[1] + t * d[1]
                if x * x + y * y <= radius * radius:
                    best = t
    return best


@wp.func
def ray_sphere(o: wp.vec3, d: wp.vec3, radius: float) -> float:
    a = wp.dot(d, d)
    b = wp.dot(o, d)
    c = wp.dot(o, o) - radius * radius
    disc = b * b - a * c
    if disc < 0.0:
        return NO_HIT
    s = wp.sqrt(disc)
    t = (-b - s) / a
    if t >= 0.0:
        return t
    t = (-b + s) / a
    if t >= 0.0:
        return t
    return NO_HIT


@wp.func
def cast_ray(
    # Model
    env: EnvArrays,
    # In
    e: int,
    origin: wp.vec3,
    direction: wp.vec3,
) -> float:
    """Parameter t of the first hit of origin + t direction (t >= 0) over environment e's primitives."""
    best = float(NO_HIT)
    dd = wp.dot(direction, direction)
    for k in range(env.prim_start[e], env.prim_start[e + 1]):
        # Bounding-sphere cull: distance from the centre to the ray's line.
        oc = env.prim_bound_center[k] - origin
        along = wp.dot(oc, direction)
        r = env.prim_bound_radius[k] * CULL_SCALE + CULL_MARGIN
        if along < 0.0 and wp.dot(oc, oc) > r * r:
            continue
        if wp.dot(oc, oc) - along * along / dd > r * r:
            continue
        xf = env.prim_world_to_local[k]
        o = wp.transform_point(xf, origin)
        d = wp.transform_vector(xf, direction)
        size = env.prim_size[k]
        kind = env.prim_type[k]
        t = float(NO_HIT)
        if kind == PRIM_BOX:
            t = ray_box(o, d, size)
        elif kind == PRIM_CYLINDER:
            t = ray_cylinder(o, d, size[0], size[1])
        else:
            t = ray_sphere(o, d, size[0])
        if t < best:
            best = t
    return best


@wp.func
def pixel_ray(camera: wp.transform, u: int, v: int, fx: float, fy: float, cx: float, cy: float) -> wp.vec3:
    """World direction of pixel (u, v) scaled so that its camera-frame z component is 1."""
    local = wp.vec3((float(u) + 0.5 - cx) / fx, (float(v) + 0.5 - cy) / fy, 1.0)
    return wp.transform_vector(camera, local)


@wp.kernel
def depth_image_kernel(
    # Model
    env: EnvArrays,  # environment 0 is cast against
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    z_near: float,
    z_far: float,
    # In
    camera_in: wp.array(dtype=wp.transform),
    # Out
    depth_out: wp.array3d(dtype=float),
):
    """depth_out[c, v, u]: z-depth of the first surface along pixel (u, v) of camera c; 0 = no return."""
    c, v, u = wp.tid()
    cam = camera_in[c]
    d = pixel_ray(cam, u, v, fx, fy, cx, cy)
    t = cast_ray(env, 0, wp.transform_get_translation(cam), d)
    depth = float(0.0)
    if t >= z_near and t <= z_far:
        depth = t
    depth_out[c, v, u] = depth


@wp.kernel
def sense_voxels_kernel(
    # Model
    env: EnvArrays,  # environment 0 is cast against
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    z_near: float,
    z_far: float,
    grid_origin: wp.vec3,
    inv_voxel: float,
    # In
    camera_in: wp.array(dtype=wp.transform),
    # In/Out
    count_inout: wp.array3d(dtype=wp.int32),
    sum_inout: wp.array3d(dtype=wp.vec3),
):
    """Every pixel's hit point (within [z_near, z_far)) is added to its voxel of the grid."""
    c, v, u = wp.tid()
    cam = camera_in[c]
    d = pixel_ray(cam, u, v, fx, fy, cx, cy)
    o = wp.transform_get_translation(cam)
    t = cast_ray(env, 0, o, d)
    if t >= z_near and t < z_far * 0.999:
        # 0.1 mm beyond the surface, so a face lying on a voxel boundary bins into the solid's voxel.
        p = o + t * d + d * (SURFACE_DEPTH / wp.length(d))
        g = (p - grid_origin) * inv_voxel
        i = int(wp.floor(g[0]))
        j = int(wp.floor(g[1]))
        k = int(wp.floor(g[2]))
        if (i >= 0 and j >= 0 and k >= 0 and i < count_inout.shape[0] and j < count_inout.shape[1]
                and k < count_inout.shape[2]):
            wp.atomic_add(count_inout, i, j, k, 1)
            wp.atomic_add(sum_inout, i, j, k, p)


@wp.kernel
def first_hit_kernel(
    # Model
    env: EnvArrays,  # environment 0 is cast against
    # In
    origin_in: wp.array(dtype=wp.vec3),
    direction_in: wp.array(dtype=wp.vec3),
    # Out
    t_out: wp.array(dtype=float),
):
    tid = wp.tid()
    t_out[tid] = cast_ray(env, 0, origin_in[tid], direction_in[tid])


@wp.func
def blocked_count(
    # Model
    env: EnvArrays,
    # In
    e: int,
    origin: wp.vec3,
    reach: float,
    direction_in: wp.array(dtype=wp.vec3),  # unit vectors
) -> int:
    """The rays from origin along direction_in that meet one of environment e's primitives within reach."""
    n = int(0)
    for i in range(direction_in.shape[0]):
        if cast_ray(env, e, origin, direction_in[i]) <= reach:
            n += 1
    return n


@wp.kernel
def blocked_directions_kernel(
    # Model
    robot: RobotArrays,
    env: EnvArrays,  # environment 0 is cast against
    # In
    q_in: wp.array2d(dtype=float),  # row 0
    link: int,
    reach: float,
    direction_in: wp.array(dtype=wp.vec3),  # unit vectors
    # Out
    link_pose_out: wp.array2d(dtype=wp.transform),  # row 0: scratch
    count_out: wp.array(dtype=wp.int32),
):
    """count_out[0] = the rays from link `link`'s origin at q_in[0] along direction_in that hit a
    primitive within `reach` (one thread: a query is a few dozen rays)."""
    fk_links(robot, q_in, 0, 0, link_pose_out)
    count_out[0] = blocked_count(env, 0, wp.transform_get_translation(link_pose_out[0, link]), reach, direction_in)
