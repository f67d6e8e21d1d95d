"""The Warp structs and enums the kernel modules share; the host fills the structs (`firewarp.upload`)."""

import warp as wp

# Joint types of `RobotArrays.link_joint_type` (`firewarp.robot` derives its host codes from these).
JOINT_FIXED = wp.constant(0)
JOINT_REVOLUTE = wp.constant(1)
JOINT_PRISMATIC = wp.constant(2)

# Primitive shapes of `EnvArrays.prim_type`.
PRIM_BOX = wp.constant(0)
PRIM_CYLINDER = wp.constant(1)
PRIM_SPHERE = wp.constant(2)
PRIM_CODES = {"box": PRIM_BOX, "cylinder": PRIM_CYLINDER, "sphere": PRIM_SPHERE}  # (Primitive.kind -> code)

# Collision backends of `EnvArrays.backend`.
BACKEND_PRIMITIVES = wp.constant(0)
BACKEND_VOXELS = wp.constant(1)

# How RRT-Connect uses a mixture (`PlannerParams.experience`; `firewarp.planning.samplers.Experience`).
EXPERIENCE_GMM = wp.constant(0)  # both trees sample the mixture with probability lambda (the paper's)
EXPERIENCE_CONNECT = wp.constant(1)  # only the goal tree does, and grows on towards each mixture sample


@wp.struct
class RobotArrays:
    """Flat kinematic and collision tables of a `firewarp.robot.RobotModel`."""

    link_parent: wp.array(dtype=wp.int32)
    link_origin: wp.array(dtype=wp.transform)
    link_joint_type: wp.array(dtype=wp.int32)
    link_axis: wp.array(dtype=wp.vec3)  # unit joint axes
    # For the CPU SIMD path: rotation of each joint origin, and which coordinate axis the joint axis
    # lies along (0, 1, 2; -1: a general axis), so that a check does not derive them per call.
    link_origin_rot: wp.array(dtype=wp.mat33)
    link_axis_index: wp.array(dtype=wp.int32)
    link_has_geometry: wp.array(dtype=wp.int32)  # 1: the link or a descendant has spheres (else no FK needed)
    link_q_index: wp.array(dtype=wp.int32)
    # Spheres are sorted by link: link l owns spheres [link_sphere_start[l], link_sphere_start[l+1]).
    link_sphere_start: wp.array(dtype=wp.int32)
    link_bound_center: wp.array(dtype=wp.vec3)  # bounding sphere of the link's spheres (link frame)
    link_bound_radius: wp.array(dtype=float)
    sphere_center: wp.array(dtype=wp.vec3)
    sphere_radius: wp.array(dtype=float)
    # Self-collision: link pairs whose spheres are tested against each other.
    self_link_a: wp.array(dtype=wp.int32)
    self_link_b: wp.array(dtype=wp.int32)
    # Links tested against the environment, tip first; links that never move are tested once on the host.
    env_links: wp.array(dtype=wp.int32)
    lower: wp.array(dtype=float)
    upper: wp.array(dtype=float)
    num_links: int
    dof: int
    # CPU SIMD path: address of the robot's generated forward kinematics (`SimdFk` in simd_collide.inc,
    # made by `upload.put_robot`); 0: the tables' loop (CUDA, or a robot the generator does not cover).
    simd_fk: wp.uint64


@wp.struct
class EnvArrays:
    """E environments: primitives (world->local poses, shape parameters) or distance fields.

    Environment e owns primitives [prim_start[e], prim_start[e+1]) and distance field field[e], so a
    batched planner can serve many problems in one launch.
    """

    backend: int
    prim_start: wp.array(dtype=wp.int32)
    prim_type: wp.array(dtype=wp.int32)
    prim_world_to_local: wp.array(dtype=wp.transform)
    prim_rot: wp.array(dtype=wp.mat33)  # rotation of prim_world_to_local (for the CPU SIMD path)
    # box: half extents; cylinder: (radius, half height, 0); sphere: (radius, 0, 0)
    prim_size: wp.array(dtype=wp.vec3)
    prim_bound_center: wp.array(dtype=wp.vec3)  # world bounding sphere of each primitive
    prim_bound_radius: wp.array(dtype=float)
    prim_bound_half: wp.array(dtype=wp.vec3)  # its world bounding box: prim_bound_center -/+ this
    env_bound_center: wp.array(dtype=wp.vec3)  # per environment: the world bounding box of its primitives
    env_bound_half: wp.array(dtype=wp.vec3)
    # Signed distance (m) to the occupied voxels, sampled at voxel centres.
    field: wp.array4d(dtype=float)
    field_origin: wp.vec3  # centre of voxel (0, 0, 0)
    field_inv_voxel: float
    field_margin: float  # subtracted from interpolated distances (covers interpolation error)
    native: int  # 1: check on the CPU with the SIMD snippets of kernels/collide.py (never set on CUDA devices)


@wp.struct
class BlockGrid:
    """A voxel grid as the packed-block voxeliser reads it (`voxelize.near_blocks`; `scene.NearBlocksModel`)."""

    origin: wp.vec3d  # the grid's corner (m)
    size: wp.float64  # voxel side (m)
    half: wp.float64  # size / 2
    offset: wp.vec3i  # grid voxel 0's index within its packed block array
    edge_tol: wp.float64  # the voxeliser's tolerance at voxel boundaries
    first: wp.vec3i  # the lattice index of packed block 0
    voxel0: wp.vec3i  # the world voxel index of grid voxel 0
    shape: wp.vec3i  # the grid's voxels


@wp.struct
class EncoderArrays:
    """FIRE's inference encoder as the near query's kernels read it (`kernels.latent.near_embed`): the occupancy branch
    (`code_part`: convolution by nibble, its bias, the first layer's weights on the pooled cells) and the layers after
    it with the retriever's basis (`embed_queries`)."""

    conv_w: wp.array2d(dtype=float)
    conv_b: wp.array(dtype=float)
    code_w: wp.array2d(dtype=float)
    first_w: wp.array2d(dtype=float)  # the first layer's weights on [v, x_proj] (the standardisation folded in)
    target_w: wp.array2d(dtype=float)  # its weights on x_target
    first_b: wp.array(dtype=float)
    layer_w: wp.array(dtype=float)  # the later layers' weights and biases, row-major
    layer_dims: wp.array2d(dtype=wp.int32)  # per layer: inputs, outputs, weight offset, bias offset
    output_relu: int
    basis_mean: wp.array(dtype=float)
    basis: wp.array2d(dtype=float)


@wp.struct
class SamplerArrays:
    centers: wp.array2d(dtype=float)  # (K, D): all environments' mixture centres
    center_start: wp.array(dtype=wp.int32)  # environment e owns centres [start[e], start[e+1])
    sigma: float
    mix: float
    wide: float  # the share of mixture samples drawn at twice sigma (0: one spread, the paper's GMM)
    # CPU: the centres by coordinate (row j = coordinate j of every centre, 8 columns of padding), so
    # BiEST's search for centres near a node tests 8 centres per vector operation; simd = 0 on CUDA.
    center_columns: wp.array2d(dtype=float)
    simd: int


@wp.struct
class PlannerParams:
    range: float  # maximum extension length (joint-space L2)
    resolution: float  # joint-space distance between checked configurations along an edge
    max_nodes: int  # per tree
    dynamic_domain: int  # RRT-Connect: restrict samples to each node's domain radius (VAMP)
    balance: int  # RRT-Connect: always grow the smaller tree (VAMP) instead of alternating (OMPL)
    dd_radius: float
    dd_alpha: float
    dd_min_radius: float
    neighbor_range: float  # BiEST: density neighbourhood and connection radius (OMPL: range / 3 and range)
    simd_scan: int  # CPU: nearest neighbours by a SIMD scan of `node_columns` instead of the kd-tree
    kd_tree: int  # 1: the kd-tree arrays are in use (thread kernels without the SIMD scan); else 1-row stubs
    retreat: float  # RRT-Connect + dynamic domain: step fraction a stuck node retries (0: off)
    experience: int  # RRT-Connect: EXPERIENCE_GMM or EXPERIENCE_CONNECT
    experience_components: int  # EXPERIENCE_CONNECT: the goal tree's components, those nearest the goal
    # The reset's goal probe (0: off): rays from link probe_link's origin at the goal along the probe's
    # directions, counted where they meet a primitive within probe_reach (`Checker.blocked_directions`).
    probe: int
    probe_link: int
    probe_reach: float


@wp.struct
class TreeArrays:
    """Every instance's two trees and scratch rows (layout: kernels/planners.py)."""

    nodes: wp.array2d(dtype=float)
    # The same nodes by column: row (2 b + t) dof + j holds coordinate j of tree t's nodes (for SIMD scans).
    node_columns: wp.array2d(dtype=float)
    parent: wp.array(dtype=wp.int32)
    node_value: wp.array(dtype=float)  # RRT-Connect: domain radius; BiEST: neighbour count
    count: wp.array2d(dtype=wp.int32)  # (B, 2)
    weight_sum: wp.array2d(dtype=float)  # BiEST: sum of 1/(1+neighbours) per tree
    # Scratch rows per instance: 0 sample/target, 1 candidate, 2 edge interpolation.
    work: wp.array2d(dtype=float)
    # Insert-only kd-tree per tree (child rows, split dimension) and a per-instance search stack.
    kd_left: wp.array(dtype=wp.int32)
    kd_right: wp.array(dtype=wp.int32)
    kd_dim: wp.array(dtype=wp.int32)
    kd_stack: wp.array2d(dtype=wp.int32)
    kd_bound: wp.array2d(dtype=float)
    kd_offset: wp.array3d(dtype=float)  # per stack entry: the query's offset from the cell, per dimension
    link_pose: wp.array2d(dtype=wp.transform)
    sphere_world: wp.array2d(dtype=wp.vec3)
    nearest_d2: wp.array(dtype=float)  # per instance: squared distance of the last nearest-node answer
    # EXPERIENCE_CONNECT (else a 1 x 1 stub): per instance, its environment's mixture components (offsets
    # from the first) ordered so that the first component_count[b] are those nearest the goal.
    component: wp.array2d(dtype=wp.int32)
    component_count: wp.array(dtype=wp.int32)  # -1: to be selected at the next launch
    component_key: wp.array2d(dtype=float)  # EXPERIENCE_CONNECT: the selection's scratch (B x components)
