"""Robot-specialised collision checking: a robot's tables unrolled into straight-line Warp source.

`generate_source(tables)` writes a Warp module in which one configuration's check is a single
function, `config_valid(env, e, q)`, with the kinematic chain, the sphere offsets, the per-link
bounding spheres and the self-collision pairs as constants: the link poses and sphere centres are
locals (registers on CUDA) instead of the global-memory scratch rows of `collide.config_valid`.
The tests are those of `collide.config_valid` (joint limits, environment per moving link with a
bounding-sphere cull, self-collision pairs with a bounding-sphere cull), so the answers agree up
to float rounding; the environment stays data (`EnvArrays`), so one module serves every scene.

Rigid chains are folded: a link on a fixed joint shares its parent's pose variables (its offset
is a constant), and products with constant 0 or 1 are left out, so a joint costs its sin/cos and
one 3x3 product. `tables_from_arrays` reads the tables from the uploaded `RobotArrays`, so the
generated constants are the float32 values the reference kernels read.

`simd_fk_source` writes the same chain as C++ over 8 lanes for the CPU SIMD check
(simd_collide.inc): its module hands back the function's address, which `upload.put_robot` stores
in `RobotArrays.simd_fk`; every CPU kernel's check then runs it instead of the table loop.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, fields

import numpy as np
import warp as wp

from .collide import PRIM_BOX, PRIM_CYLINDER
from .types import JOINT_PRISMATIC, RobotArrays

wp.set_module_options({"enable_backward": False})

GENERATOR_VERSION = 1  # part of the source hash: bump when the generated code changes


@functools.lru_cache(maxsize=None)
def config_vector(dof: int):
    """The Warp vector type of one configuration (one type object per width, shared by all modules)."""
    return wp.types.vector(length=dof, dtype=wp.float32)


@wp.func
def prim_distance_local(kind: int, size: wp.vec3, x: wp.vec3) -> float:
    """Signed distance from a point in a primitive's frame to its box, cylinder or sphere."""
    if kind == PRIM_BOX:
        dx = wp.abs(x[0]) - size[0]
        dy = wp.abs(x[1]) - size[1]
        dz = wp.abs(x[2]) - size[2]
        mx = wp.max(dx, 0.0)
        my = wp.max(dy, 0.0)
        mz = wp.max(dz, 0.0)
        return wp.sqrt(mx * mx + my * my + mz * mz) + wp.min(wp.max(dx, wp.max(dy, dz)), 0.0)
    if kind == PRIM_CYLINDER:
        dr = wp.sqrt(x[0] * x[0] + x[1] * x[1]) - size[0]
        dz = wp.abs(x[2]) - size[1]
        mr = wp.max(dr, 0.0)
        mz = wp.max(dz, 0.0)
        return wp.sqrt(mr * mr + mz * mz) + wp.min(wp.max(dr, dz), 0.0)
    return wp.length(x) - size[0]


@dataclass(frozen=True, eq=False)
class RobotTables:
    """The robot tables the generator reads (the fields of `RobotArrays`, as numpy arrays)."""

    link_parent: np.ndarray
    link_origin: np.ndarray  # (L, 7): position, quaternion xyzw
    link_origin_rot: np.ndarray  # (L, 3, 3)
    link_joint_type: np.ndarray
    link_axis: np.ndarray
    link_has_geometry: np.ndarray
    link_q_index: np.ndarray
    link_sphere_start: np.ndarray
    link_bound_center: np.ndarray
    link_bound_radius: np.ndarray
    sphere_center: np.ndarray
    sphere_radius: np.ndarray
    self_link_a: np.ndarray
    self_link_b: np.ndarray
    env_links: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def dof(self) -> int:
        return len(self.lower)

    @property
    def num_links(self) -> int:
        return len(self.link_parent)

    @property
    def num_spheres(self) -> int:
        return len(self.sphere_radius)

    def digest(self) -> str:
        """Hash of every table and of the generator version: the name of the generated module."""
        h = hashlib.sha256(f"firewarp-specialize-{GENERATOR_VERSION}".encode())
        for f in fields(self):
            a = np.ascontiguousarray(getattr(self, f.name))
            h.update(f"{f.name}:{a.dtype}:{a.shape}".encode())
            h.update(a.tobytes())
        return h.hexdigest()[:16]


def tables_from_arrays(robot: RobotArrays) -> RobotTables:
    """The tables of an uploaded robot (any device), as the reference kernels read them."""
    return RobotTables(**{f.name: np.array(getattr(robot, f.name).numpy()) for f in fields(RobotTables)})


# --------------------------------------------------------------------------- source generation
# A scalar of the generated code is a Python float (a constant, folded here) or a string (an
# expression or a local's name).
def _lit(x: float) -> str:
    x = float(np.float32(x))
    return "0.0" if x == 0.0 else repr(x)


def _mul(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return a * b
    if isinstance(a, str) and isinstance(b, float):
        a, b = b, a
    if isinstance(a, float):
        if a == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if a == -1.0:
            return f"(-{b})"
        return f"{_lit(a)} * {b}"
    return f"{a} * {b}"


def _add(*terms):
    const = sum(float(np.float32(t)) for t in terms if isinstance(t, float))
    symbolic = [t for t in terms if isinstance(t, str)]
    if not symbolic:
        return const
    if const != 0.0:
        symbolic.append(_lit(const))
    return symbolic[0] if len(symbolic) == 1 else "(" + " + ".join(symbolic) + ")"


def _dot(row, column):
    return _add(*[_mul(a, b) for a, b in zip(row, column)])


class _Code:
    def __init__(self):
        self.lines: list[str] = []
        self.depth = 1

    def line(self, text: str) -> None:
        self.lines.append("    " * self.depth + text)

    def let(self, name: str, value):
        """A local holding `value` (constants and plain names are passed through)."""
        if isinstance(value, float) or value.isidentifier():
            return value
        self.line(f"{name} = {value}")
        return name

    def vec(self, values) -> str:
        return "wp.vec3(" + ", ".join(v if isinstance(v, str) else _lit(v) for v in values) + ")"

    def sincos(self, link: int, q: str) -> tuple[str, str]:
        """Locals holding cos(q) and sin(q)."""
        return self.let(f"c{link}", f"wp.cos({q})"), self.let(f"s{link}", f"wp.sin({q})")


class _SimdCode(_Code):
    """The same scalars as C++ over 8 lanes (`vf`, simd_collide.inc) for the CPU SIMD path."""

    def line(self, text: str) -> None:
        self.lines.append("    " + text)

    def let(self, name: str, value):
        if isinstance(value, float) or value.isidentifier():
            return value
        self.line(f"const vf {name} = {value};")
        return name

    def sincos(self, link: int, q: str) -> tuple[str, str]:
        self.line(f"vf c{link}, s{link};")
        self.line(f"vsincos({q}, s{link}, c{link});")
        return f"c{link}", f"s{link}"


@dataclass
class _Frame:
    """A link's pose: the pose of the moving body it is rigidly attached to (R: 3x3, t: 3 scalars)
    times a constant offset (4x4)."""

    R: list
    t: list
    offset: np.ndarray


def _origin(tables: RobotTables, link: int) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = tables.link_origin_rot[link].astype(np.float64)
    m[:3, 3] = tables.link_origin[link, :3].astype(np.float64)
    return m


def _joint_motion(code: _Code, tables: RobotTables, link: int, q: str):
    """(R, t) of the joint's motion at value q, as scalars (a unit coordinate axis gets exact c, s)."""
    axis = tables.link_axis[link].astype(np.float64)
    if tables.link_joint_type[link] == JOINT_PRISMATIC:
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [_mul(float(a), q) for a in axis]
    c, s = code.sincos(link, q)
    nonzero = np.flatnonzero(axis)
    if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1.0:
        k, sign = int(nonzero[0]), float(np.sign(axis[nonzero[0]]))
        i, j = (k + 1) % 3, (k + 2) % 3
        R = [[0.0] * 3 for _ in range(3)]
        R[k][k] = 1.0
        R[i][i], R[j][j] = c, c
        R[j][i], R[i][j] = _mul(sign, s), _mul(-sign, s)
        return R, [0.0, 0.0, 0.0]
    # Rodrigues: I + s K + (1 - c) K^2
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    K2 = K @ K
    omc = code.let(f"omc{link}", f"(1.0 - {c})")
    R = [[_add(float(i == j), _mul(float(K[i, j]), s), _mul(float(K2[i, j]), omc)) for j in range(3)]
         for i in range(3)]
    return R, [0.0, 0.0, 0.0]


def _forward_kinematics(code: _Code, tables: RobotTables) -> dict[int, _Frame]:
    frames: dict[int, _Frame] = {}
    identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    for link in range(tables.num_links):
        if not tables.link_has_geometry[link]:
            continue  # neither it nor a descendant has spheres
        parent = int(tables.link_parent[link])
        if parent >= 0 and parent >= link:
            raise ValueError(f"link {link} comes before its parent {parent}: the tables need parents first")
        base = frames[parent] if parent >= 0 else _Frame(identity, [0.0, 0.0, 0.0], np.eye(4))
        const = base.offset @ _origin(tables, link)
        qi = int(tables.link_q_index[link])
        if qi < 0:
            frames[link] = _Frame(base.R, base.t, const)
            continue
        JR, Jt = _joint_motion(code, tables, link, f"q[{qi}]")
        CR = [[float(v) for v in row] for row in const[:3, :3]]
        A = [[_dot(CR[i], [JR[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]
        u = [_add(_dot(CR[i], Jt), float(const[i, 3])) for i in range(3)]
        A = [[code.let(f"a{link}_{i}{j}", A[i][j]) for j in range(3)] for i in range(3)]
        R = [[code.let(f"R{link}_{i}{j}", _dot(base.R[i], [A[k][j] for k in range(3)])) for j in range(3)]
             for i in range(3)]
        t = [code.let(f"t{link}_{i}", _add(_dot(base.R[i], u), base.t[i])) for i in range(3)]
        frames[link] = _Frame(R, t, np.eye(4))
    return frames


def _point(frame: _Frame, local) -> list:
    """World coordinates (scalars) of a point given in a link's frame."""
    p = frame.offset @ np.r_[np.asarray(local, np.float64), 1.0]
    return [_add(_dot(frame.R[i], [float(v) for v in p[:3]]), frame.t[i]) for i in range(3)]


def _link_poses(code: _Code, tables: RobotTables) -> dict[int, tuple[str, str]]:
    """FK, then each link with spheres as locals M<l> (rotation, mat33) and T<l> (translation)."""
    frames = _forward_kinematics(code, tables)
    start = tables.link_sphere_start
    poses = {}
    for l in range(tables.num_links):
        if int(start[l + 1]) == int(start[l]):
            continue
        f = frames[l]
        R = [[_dot(f.R[i], [float(f.offset[k, j]) for k in range(3)]) for j in range(3)] for i in range(3)]
        entries = ", ".join(_lit(v) if isinstance(v, float) else v for row in R for v in row)
        code.line(f"M{l} = wp.mat33({entries})")
        code.line(f"T{l} = {code.vec(_point(f, np.zeros(3)))}")
        poses[l] = (f"M{l}", f"T{l}")
    return poses


def generate_source(tables: RobotTables) -> str:
    """Python source of the specialised Warp module for these tables (see the module docstring)."""
    dof, start = tables.dof, tables.link_sphere_start
    code = _Code()
    for j in range(dof):
        code.line(f"if q[{j}] < {_lit(tables.lower[j])} or q[{j}] > {_lit(tables.upper[j])}:")
        code.line("    return False")
    poses = _link_poses(code, tables)
    for l, (M, T) in poses.items():
        code.line(f"b{l} = {M} * {code.vec(tables.link_bound_center[l])} + {T}")
    env_links = [int(l) for l in tables.env_links]

    def each_sphere(l: int, var: str) -> str:
        return f"for {var} in range({int(start[l])}, {int(start[l + 1])}):"

    def center(l: int, var: str) -> str:
        return f"{poses[l][0]} * robot.sphere_center[{var}] + {poses[l][1]}"

    # Environment: a voxel distance field or primitives (each primitive's data loaded once).
    code.line("if env.backend == BACKEND_VOXELS:")
    field = "field_distance(env.field, e, env.field_origin, env.field_inv_voxel, {}) - env.field_margin"
    for l in env_links:
        code.line(f"    if {field.format(f'b{l}')} <= {_lit(tables.link_bound_radius[l])}:")
        code.line(f"        {each_sphere(l, 's')}")
        code.line(f"            if {field.format(center(l, 's'))} <= robot.sphere_radius[s]:")
        code.line("                return False")
    code.line("else:")
    code.line("    ec = env.env_bound_center[e]")
    code.line("    eh = env.env_bound_half[e]")
    for l in env_links:  # the environment's bounding box first: a link far from every primitive skips them all
        code.line(f"    n{l} = box_near(b{l} - ec, eh, {_lit(tables.link_bound_radius[l])})")
    code.line("    for k in range(env.prim_start[e], env.prim_start[e + 1]):")
    code.depth += 2
    code.line("pc = env.prim_bound_center[k]")
    code.line("pr = env.prim_bound_radius[k]")
    code.line("ph = env.prim_bound_half[k]")
    code.line("kind = env.prim_type[k]")
    code.line("rot = env.prim_rot[k]")
    code.line("off = wp.transform_get_translation(env.prim_world_to_local[k])")
    code.line("size = env.prim_size[k]")
    for l in env_links:
        bound = _lit(tables.link_bound_radius[l])
        code.line(f"reach = {bound} + pr")
        code.line(f"if n{l} and wp.length_sq(b{l} - pc) < reach * reach and box_near(b{l} - pc, ph, {bound}):")
        code.line(f"    if prim_distance_local(kind, size, rot * b{l} + off) <= {bound}:")
        code.line(f"        {each_sphere(l, 's')}")
        code.line(f"            if prim_distance_local(kind, size, rot * ({center(l, 's')}) + off) "
                  "<= robot.sphere_radius[s]:")
        code.line("                return False")
    code.depth -= 2
    # Self-collision: link pairs, bounding spheres first, then each sphere of a against b's bound.
    for a, b in zip(tables.self_link_a, tables.self_link_b):
        a, b = int(a), int(b)
        rb = float(tables.link_bound_radius[b])
        code.line(f"if wp.length_sq(b{a} - b{b}) < {_lit((float(tables.link_bound_radius[a]) + rb) ** 2)}:")
        code.line(f"    {each_sphere(a, 's')}")
        code.line(f"        ps = {center(a, 's')}")
        code.line("        rs = robot.sphere_radius[s]")
        code.line(f"        if wp.length_sq(ps - b{b}) < (rs + {_lit(rb)}) * (rs + {_lit(rb)}):")
        code.line(f"            {each_sphere(b, 't')}")
        code.line("                touch = rs + robot.sphere_radius[t]")
        code.line(f"                if wp.length_sq(ps - ({center(b, 't')})) < touch * touch:")
        code.line("                    return False")
    code.line("return True")
    valid_body = "\n".join(code.lines)

    centers = _Code()
    for l, (M, T) in _link_poses(centers, tables).items():
        centers.line(f"{each_sphere(l, 's')}")
        centers.line(f"    center_out[row, s] = {center(l, 's')}")
    centers_body = "\n".join(centers.lines) if centers.lines else "    pass"
    load = ", ".join(f"q_in[row, {j}]" for j in range(dof))
    return _TEMPLATE.format(digest=tables.digest(), dof=dof, valid_body=valid_body, centers_body=centers_body,
                            load=load)


_TEMPLATE = '''"""Generated by firewarp.kernels.specialize for one robot (tables {digest}); do not edit."""

import warp as wp

from firewarp.kernels.collide import box_near, field_distance
from firewarp.kernels.specialize import config_vector, prim_distance_local
from firewarp.kernels.types import BACKEND_VOXELS, EnvArrays, RobotArrays

# Sphere loops stay loops: unrolling them (Warp unrolls constant ranges up to 16) multiplies the
# code ~30x for little gain, the chain and the pairs being unrolled already.
wp.set_module_options({{"enable_backward": False, "max_unroll": 0}})

DOF = {dof}
Config = config_vector(DOF)


@wp.func
def config_valid(robot: RobotArrays, env: EnvArrays, e: int, q: Config) -> bool:
    """Whether q is inside the joint limits and free of collision in environment e."""
{valid_body}


@wp.func
def sphere_centers(robot: RobotArrays, q: Config, center_out: wp.array2d(dtype=wp.vec3), row: int):
    """World centres of every sphere for configuration q, into center_out[row]."""
{centers_body}


@wp.func
def load_config(q_in: wp.array2d(dtype=float), row: int) -> Config:
    return Config({load})


@wp.kernel
def valid_states_kernel(robot: RobotArrays, env: EnvArrays, q_in: wp.array2d(dtype=float),
                        valid_out: wp.array(dtype=wp.int32)):
    tid = wp.tid()
    valid_out[tid] = wp.where(config_valid(robot, env, 0, load_config(q_in, tid)), 1, 0)


@wp.kernel
def sphere_centers_kernel(robot: RobotArrays, q_in: wp.array2d(dtype=float), center_out: wp.array2d(dtype=wp.vec3)):
    tid = wp.tid()
    sphere_centers(robot, load_config(q_in, tid), center_out, tid)
'''


# --------------------------------------------------------------------------- CPU SIMD forward kinematics
def simd_fk_source(tables: RobotTables) -> str | None:
    """Python source of a Warp module whose kernel `simd_fk_address_kernel` writes the address of this
    robot's forward kinematics over 8 lanes (`SimdFk` in simd_collide.inc: the chain unrolled, its
    constants folded) for `RobotArrays.simd_fk`; None where the CPU SIMD path does not take the robot."""
    from .collide import SIMD_MAX_DOF, SIMD_MAX_LINKS, SIMD_MAX_SPHERES, SIMD_SINCOS

    if tables.num_links > SIMD_MAX_LINKS or tables.dof > SIMD_MAX_DOF or tables.num_spheres > SIMD_MAX_SPHERES:
        return None
    if any(int(p) >= l for l, p in enumerate(tables.link_parent)):
        return None  # (the chain needs parents first; the table loop has the same order)
    code = _SimdCode()
    frames = _forward_kinematics(code, tables)
    start = tables.link_sphere_start
    splat = lambda v: v if isinstance(v, str) else f"(vf){_lit(v)}"  # noqa: E731
    for l, f in frames.items():
        code.line(f"placed[{l}] = false;")
        if int(start[l + 1]) == int(start[l]):
            continue  # (only its descendants have spheres: nothing reads its pose)
        R = [[_dot(f.R[i], [float(f.offset[k, j]) for k in range(3)]) for j in range(3)] for i in range(3)]
        for i, (t, b) in enumerate(zip(_point(f, np.zeros(3)), _point(f, tables.link_bound_center[l]))):
            for j in range(3):
                code.line(f"link_rot[{l}][{3 * i + j}] = {splat(R[i][j])};")
            code.line(f"link_pos[{l}][{i}] = {splat(t)};")
            code.line(f"bound_world[{l}][{i}] = {splat(b)};")
    body = ("typedef float vf __attribute__((ext_vector_type(8)));\n"
            "typedef int vi __attribute__((ext_vector_type(8)));\n"
            "typedef void (*SimdFk)(const vf*, vf (*)[9], vf (*)[3], vf (*)[3], bool*);\n"
            "SimdFk fk = +[](const vf* q, vf (*link_rot)[9], vf (*link_pos)[3], vf (*bound_world)[3], bool* placed) {\n"
            "#pragma clang fp contract(fast)\n" + SIMD_SINCOS + "\n".join(code.lines) + "\n};\n"
            "wp::index(address_out, 0) = reinterpret_cast<unsigned long long>(fk);\n")
    return _SIMD_FK_TEMPLATE.format(digest=tables.digest(), body=body)


_SIMD_FK_TEMPLATE = '''"""Generated by firewarp.kernels.specialize: one robot's forward kinematics for the CPU SIMD check
(tables {digest}); do not edit."""

import warp as wp

from firewarp.kernels.collide import CUDA_GUARD

wp.set_module_options({{"enable_backward": False}})

BODY = {body!r}


@wp.func_native(CUDA_GUARD.format(cuda="", cpu=BODY))
def simd_fk_address(address_out: wp.array(dtype=wp.uint64)):
    """address_out[0] = the address of the robot's `SimdFk` (valid while this module is loaded)."""
    ...


@wp.kernel
def simd_fk_address_kernel(address_out: wp.array(dtype=wp.uint64)):
    simd_fk_address(address_out)
'''
