"""Acceptance tests: Warp collision kernels vs the independent numpy reference (tests/reference.py).

Tests whose name contains ``reference`` only exercise the numpy reference itself (against yourdfpy,
scipy and closed-form geometry) and run without firewarp's robot/scene/collision modules:
    pytest -q tests/test_collision_reference.py -k reference
The rest compare ``firewarp.collision.Checker`` against it on 10,000 uniform random configurations
(fixed seed) in the first scene of each of the 7 MotionBenchMaker sets.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import reference as ref
from conftest import MBM_SETS, REPO_ROOT, SUMMARY

N_CONFIGS = 10_000
SEEDS = {name: 1000 + i for i, name in enumerate(MBM_SETS)}
TUCK = np.array([0.1, 1.32, 1.4, -0.2, 1.72, 0.0, 1.66, 0.0])
BOUNDARY = 1e-3  # (b): configurations with |env clearance| <= 1 mm are not compared
FREE_MARGIN = 0.03  # (b): voxels must call >= 90 % of configs with >= 3 cm clearance free
CLEARANCE_TOL = 1e-4
MAX_SHOWN = 5



def _note(line: str) -> None:
    print(line)
    SUMMARY.append(line)


# ----------------------------------------------------------------------------------------------
# reference fixtures
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ref_robot(fetch_files) -> ref.RefRobot:
    return ref.RefRobot.load(*fetch_files)


@pytest.fixture(scope="module")
def ref_case(ref_robot, mbm_scene_file):
    """ref_case(set_name) -> SimpleNamespace(q (N,8), prims, res: RefResult, path); cached."""
    cache: dict[str, SimpleNamespace] = {}

    def get(set_name: str) -> SimpleNamespace:
        if set_name not in cache:
            path = mbm_scene_file(set_name)
            prims = ref.load_mbm_scene(path)
            q = ref.sample_uniform(ref_robot, N_CONFIGS, SEEDS[set_name])
            cache[set_name] = SimpleNamespace(
                name=set_name, path=path, q=q, prims=prims, res=ref.evaluate(ref_robot, q, prims)
            )
        return cache[set_name]

    return get


# ----------------------------------------------------------------------------------------------
# reference self-tests
# ----------------------------------------------------------------------------------------------
def _yourdfpy(urdf: Path):
    yourdfpy = pytest.importorskip("yourdfpy")
    return yourdfpy.URDF.load(
        str(urdf), load_meshes=False, build_collision_scene_graph=False, load_collision_meshes=False
    )


def test_reference_fk_matches_yourdfpy(ref_robot, fetch_files):
    u = _yourdfpy(fetch_files[0])
    assert tuple(u.actuated_joint_names) == ref.ARM_WITH_TORSO
    qs = np.vstack([TUCK, np.zeros(8), ref_robot.lower, ref_robot.upper, ref.sample_uniform(ref_robot, 6, 7)])
    R, t = ref_robot.link_poses(qs)
    centres = ref_robot.fk_spheres(qs)
    for b, q in enumerate(qs):
        u.update_cfg(dict(zip(ref.ARM_WITH_TORSO, q)))
        for li, link in enumerate(ref_robot.link_names):
            T = u.get_transform(link)  # link in base_link
            np.testing.assert_allclose(R[b, li], T[:3, :3], atol=1e-12, err_msg=link)
            np.testing.assert_allclose(t[b, li], T[:3, 3], atol=1e-12, err_msg=link)
        # sphere centres from yourdfpy's own collision origins
        expect = []
        for link in ref_robot.link_names:
            T = u.get_transform(link)
            for col in u.link_map[link].collisions:
                assert col.geometry.sphere is not None
                o = col.origin if col.origin is not None else np.eye(4)
                expect.append((T @ o)[:3, 3])
        np.testing.assert_allclose(centres[b], np.asarray(expect), atol=1e-12)
    radii = [c.geometry.sphere.radius for l in ref_robot.link_names for c in u.link_map[l].collisions]
    np.testing.assert_allclose(ref_robot.sphere_radius, radii)
    np.testing.assert_allclose(ref_robot.lower, [u.joint_map[j].limit.lower for j in ref.ARM_WITH_TORSO])
    np.testing.assert_allclose(ref_robot.upper, [u.joint_map[j].limit.upper for j in ref.ARM_WITH_TORSO])


def test_reference_quaternion_is_xyzw():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for quat in rng.normal(size=(20, 4)):
        np.testing.assert_allclose(ref.quat_xyzw_matrix(quat), Rotation.from_quat(quat).as_matrix(), atol=1e-12)
    # 90 deg about z, xyzw
    np.testing.assert_allclose(
        ref.quat_xyzw_matrix([0, 0, np.sqrt(0.5), np.sqrt(0.5)]) @ [1, 0, 0], [0, 1, 0], atol=1e-12
    )


def _random_prim(rng, kind):
    from scipy.spatial.transform import Rotation

    dims = {"box": rng.uniform(0.02, 0.8, 3), "cylinder": rng.uniform([0.02, 0.01], [0.6, 0.3]),
            "sphere": rng.uniform(0.01, 0.3, 1)}[kind]
    return ref.RefPrimitive("p", kind, dims, rng.normal(size=3) * 0.3, Rotation.random(random_state=rng).as_quat())


def test_reference_box_and_cylinder_distances_closed_form():
    """Signed distances vs an independent closest-point construction (outside) and the
    distance to the nearest face (inside)."""
    rng = np.random.default_rng(11)
    for kind in ("box", "cylinder", "sphere"):
        for _ in range(30):
            prim = _random_prim(rng, kind)
            pts = prim.position + rng.normal(size=(400, 3)) * 0.4
            sd = ref.signed_distance_points(pts, prim)
            local = (pts - prim.position) @ prim.rotation
            if kind == "box":
                h = prim.dims / 2
                closest = np.clip(local, -h, h)
                inside = np.all(np.abs(local) <= h, axis=1)
                depth = np.min(h - np.abs(local), axis=1)
            elif kind == "cylinder":
                hh, r = prim.dims[0] / 2, prim.dims[1]
                rho = np.linalg.norm(local[:, :2], axis=1)
                scale = np.minimum(1.0, r / np.maximum(rho, 1e-300))
                closest = np.column_stack([local[:, :2] * scale[:, None], np.clip(local[:, 2], -hh, hh)])
                inside = (rho <= r) & (np.abs(local[:, 2]) <= hh)
                depth = np.minimum(r - rho, hh - np.abs(local[:, 2]))
            else:
                r = prim.dims[0]
                n = np.linalg.norm(local, axis=1)
                closest = local * np.minimum(1.0, r / n)[:, None]
                inside = n <= r
                depth = r - n
            expect = np.where(inside, -depth, np.linalg.norm(local - closest, axis=1))
            np.testing.assert_allclose(sd, expect, atol=1e-12)
    # the cylinder rim: a point diagonally off the edge is at hypot distance, not max
    cyl = ref.RefPrimitive("c", "cylinder", np.array([0.2, 0.1]), np.zeros(3), np.array([0, 0, 0, 1.0]))
    assert ref.signed_distance_points(np.array([0.13, 0.0, 0.14]), cyl) == pytest.approx(np.hypot(0.03, 0.04))
    # sphere-vs-primitive = centre distance - radius
    assert ref.sphere_signed_distance(np.array([[0.13, 0.0, 0.14]]), np.array([0.05]), cyl)[0] == pytest.approx(0.0)


def test_reference_self_pairs_rules(ref_robot):
    r = ref_robot
    names = r.link_names
    lid = {n: i for i, n in enumerate(names)}
    pairs = {frozenset(p) for p in r.self_link_pairs}
    for a, b in r.self_link_pairs:
        assert r.body[lid[a]] != r.body[lid[b]], (a, b)
        assert frozenset((r.srdf_name[lid[a]], r.srdf_name[lid[b]])) not in r.disabled
    # links with spheres rigidly attached to the same body are never paired
    assert frozenset(("gripper_link", "wrist_roll_link")) not in pairs
    assert frozenset(("head_pan_link", "torso_lift_link")) not in pairs
    assert frozenset(("torso_fixed_link", "base_link")) not in pairs
    # disabled in the SRDF
    assert frozenset(("base_link", "upperarm_roll_link")) not in pairs
    assert frozenset(("elbow_flex_link", "wrist_flex_link")) not in pairs
    # enabled
    assert frozenset(("base_link", "gripper_link")) in pairs
    assert frozenset(("head_pan_link", "upperarm_roll_link")) in pairs
    # every sphere pair belongs to a checked link pair
    sp = {frozenset((names[r.sphere_link[i]], names[r.sphere_link[j]])) for i, j in r.self_pairs}
    assert sp == pairs
    # the MBM tuck start state is self-collision free
    assert not r.self_collision(TUCK)[0]
    assert r.self_margin(TUCK)[0] > 0.005


def test_reference_scene_parse(mbm_scene_file):
    yaml = pytest.importorskip("yaml")
    for set_name in MBM_SETS:
        path = mbm_scene_file(set_name)
        prims = ref.load_mbm_scene(path)
        objs = yaml.safe_load(path.read_text())["world"]["collision_objects"]
        assert len(prims) == sum(len(o["primitives"]) for o in objs)
        assert {p.kind for p in prims} <= {"box", "cylinder", "sphere"}
        for p in prims:
            assert p.dims.shape == {"box": (3,), "cylinder": (2,), "sphere": (1,)}[p.kind]
            assert abs(np.linalg.norm(p.quaternion) - 1) < 1e-6


def test_reference_tuck_valid_in_first_scenes(ref_robot, mbm_scene_file):
    for set_name in MBM_SETS:
        prims = ref.load_mbm_scene(mbm_scene_file(set_name))
        assert ref.valid(ref_robot, TUCK, prims)[0], (set_name, ref.env_contacts(ref_robot, TUCK, prims))


def test_reference_assets_match_shared(ref_robot):
    """The project's packaged Fetch files describe the same spheres, limits and self pairs."""
    urdf = REPO_ROOT / "assets" / "fetch" / "fetch_spheres.urdf"
    srdf = REPO_ROOT / "assets" / "fetch" / "fetch.srdf"
    if not (urdf.is_file() and srdf.is_file()):
        pytest.skip("assets/fetch/fetch_spheres.urdf / fetch.srdf not present yet")
    mine = ref.RefRobot.load(urdf, srdf)
    assert _sphere_keys(mine) == _sphere_keys(ref_robot)
    np.testing.assert_allclose(mine.lower, ref_robot.lower)
    np.testing.assert_allclose(mine.upper, ref_robot.upper)
    assert _pair_keys(mine, mine.self_pairs) == _pair_keys(ref_robot, ref_robot.self_pairs)
    qs = ref.sample_uniform(ref_robot, 50, 5)
    assert np.allclose(np.sort(mine.fk_spheres(qs).reshape(50, -1)), np.sort(ref_robot.fk_spheres(qs).reshape(50, -1)))


# ----------------------------------------------------------------------------------------------
# helpers shared by the comparison tests
# ----------------------------------------------------------------------------------------------
def _sphere_key(link: str, centre, radius) -> tuple:
    return (link, *np.round(np.asarray(centre, dtype=float), 6).tolist(), round(float(radius), 6))


def _sphere_keys(r: ref.RefRobot) -> list:
    return sorted(_sphere_key(r.link_names[l], c, rad) for l, c, rad in zip(r.sphere_link, r.sphere_center, r.sphere_radius))


def _pair_keys(r, pairs) -> set:
    ks = []
    for i, j in pairs:
        a = _sphere_key(r.link_names[r.sphere_link[i]], r.sphere_center[i], r.sphere_radius[i])
        b = _sphere_key(r.link_names[r.sphere_link[j]], r.sphere_center[j], r.sphere_radius[j])
        ks.append(frozenset((a, b)))
    return set(ks)


def _describe(ref_robot, case, checker, idx, got) -> str:
    lines = []
    for k in idx[:MAX_SHOWN]:
        q = case.q[k]
        res = case.res
        try:
            why = checker.explain(q)
        except Exception as e:  # noqa: BLE001 - evidence only
            why = f"<explain failed: {e!r}>"
        lines.append(
            f"  [{case.name} #{k}] q={np.array2string(q, precision=6, separator=',', max_line_width=300)}\n"
            f"      firewarp={bool(got[k])} reference={bool(res.valid[k])} "
            f"ref env clearance={res.env_clearance[k] * 1e3:+.3f} mm, ref self margin={res.self_margin[k] * 1e3:+.3f} mm\n"
            f"      ref env contacts={ref.env_contacts(ref_robot, q, case.prims, margin=1e-3)[:4]} "
            f"ref self pairs={ref_robot.self_collision_pairs(q)[:4]}\n"
            f"      checker.explain={why}"
        )
    if len(idx) > MAX_SHOWN:
        lines.append(f"  ... and {len(idx) - MAX_SHOWN} more")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# firewarp fixtures
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fw():
    robot_mod = pytest.importorskip("firewarp.robot", reason="firewarp.robot not available yet")
    scene_mod = pytest.importorskip("firewarp.scene", reason="firewarp.scene not available yet")
    coll_mod = pytest.importorskip("firewarp.collision", reason="firewarp.collision not available yet")
    robot = robot_mod.RobotModel.fetch()
    return SimpleNamespace(robot=robot, Scene=scene_mod.Scene, Primitive=scene_mod.Primitive, Checker=coll_mod.Checker)


@pytest.fixture(scope="module")
def fw_case(fw, ref_case):
    """fw_case(set_name, backend) -> SimpleNamespace(checker, valid (N,) bool, case); cached."""
    cache: dict = {}

    def get(set_name: str, backend: str) -> SimpleNamespace:
        key = (set_name, backend)
        if key not in cache:
            case = ref_case(set_name)
            scene = fw.Scene.from_mbm_yaml(case.path)
            checker = fw.Checker(fw.robot, scene, backend=backend)
            got = np.asarray(checker.valid_states(case.q), dtype=bool).reshape(-1)
            assert got.shape == (N_CONFIGS,)
            cache[key] = SimpleNamespace(checker=checker, valid=got, case=case, scene=scene)
        return cache[key]

    return get


def test_model_matches_reference(fw, ref_robot):
    m = fw.robot
    assert tuple(m.joint_names) == ref.ARM_WITH_TORSO
    np.testing.assert_allclose(m.lower, ref_robot.lower)
    np.testing.assert_allclose(m.upper, ref_robot.upper)
    fw_sph = sorted(
        _sphere_key(m.link_names[l], c, r) for l, c, r in zip(m.sphere_link, m.sphere_center, m.sphere_radius)
    )
    assert fw_sph == _sphere_keys(ref_robot)
    fw_pairs = _pair_keys(m, np.asarray(m.self_pairs))
    ref_pairs = _pair_keys(ref_robot, ref_robot.self_pairs)

    def links(ps):
        return sorted({tuple(sorted((a[0], b[0]))) for a, b in (tuple(p) for p in ps)})

    extra, missing = fw_pairs - ref_pairs, ref_pairs - fw_pairs
    assert not extra and not missing, (
        f"self pairs differ: firewarp has {len(fw_pairs)}, reference {len(ref_pairs)}; "
        f"extra link pairs {links(extra)}, missing link pairs {links(missing)}"
    )


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_scene_matches_reference(fw, ref_case, set_name):
    case = ref_case(set_name)
    scene = fw.Scene.from_mbm_yaml(case.path)
    assert len(scene.primitives) == len(case.prims)
    from scipy.spatial.transform import Rotation

    for p, r in zip(scene.primitives, case.prims):
        assert p.name == r.name
        assert p.kind == r.kind
        np.testing.assert_allclose(np.asarray(p.dims, float), r.dims, atol=1e-9, err_msg=r.name)
        np.testing.assert_allclose(np.asarray(p.position, float), r.position, atol=1e-9, err_msg=r.name)
        np.testing.assert_allclose(
            Rotation.from_quat(np.asarray(p.quaternion, float)).as_matrix(), r.rotation, atol=1e-9, err_msg=r.name
        )


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_primitives_valid_states_identical(fw, ref_robot, fw_case, set_name):
    """(a) identical validity on 10,000 uniform random configurations."""
    fc = fw_case(set_name, "primitives")
    refv = fc.case.res.valid
    bad = np.nonzero(fc.valid != refv)[0]
    _note(
        f"[a] {set_name:17s} primitives: {N_CONFIGS - len(bad)}/{N_CONFIGS} identical "
        f"(ref valid {refv.mean():.1%}, firewarp valid {fc.valid.mean():.1%})"
    )
    assert len(bad) == 0, f"{len(bad)} disagreements:\n" + _describe(ref_robot, fc.case, fc.checker, bad, fc.valid)


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_primitives_agree_away_from_boundary(fw, ref_robot, fw_case, set_name):
    """(b) primitives backend agrees wherever |env clearance| > 1 mm."""
    fc = fw_case(set_name, "primitives")
    res = fc.case.res
    far = np.abs(res.env_clearance) > BOUNDARY
    bad = np.nonzero(far & (fc.valid != res.valid))[0]
    _note(
        f"[b] {set_name:17s} primitives: {far.sum() - len(bad)}/{far.sum()} agree away from the boundary "
        f"({(~far).sum()} within 1 mm skipped)"
    )
    assert len(bad) == 0, f"{len(bad)} disagreements:\n" + _describe(ref_robot, fc.case, fc.checker, bad, fc.valid)


def test_self_collision_agrees(fw, ref_robot, ref_case):
    """(b) self-collision alone, on all 7 x 10,000 configurations, in a scene whose only obstacle is
    a tiny sphere 50 m away."""
    far = fw.Primitive(
        name="far", kind="sphere", dims=np.array([0.01]), position=np.array([50.0, 50.0, 50.0]),
        quaternion=np.array([0.0, 0.0, 0.0, 1.0]),
    )
    checker = fw.Checker(fw.robot, fw.Scene(primitives=[far], points=None), backend="primitives")
    total = agree = 0
    msgs = []
    for set_name in MBM_SETS:
        case = ref_case(set_name)
        got = np.asarray(checker.valid_states(case.q), dtype=bool).reshape(-1)
        expect = ~case.res.self_collision
        bad = np.nonzero(got != expect)[0]
        total += len(got)
        agree += len(got) - len(bad)
        if len(bad):
            shown = SimpleNamespace(**{**vars(case), "res": ref.RefResult(case.res.within_limits, case.res.self_margin,
                                                                          np.full(len(got), np.inf))})
            msgs.append(_describe(ref_robot, shown, checker, bad, got))
    _note(f"[b] self-collision (all sets): {agree}/{total} agree")
    assert agree == total, "\n".join(msgs)


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_voxels_conservative_and_useful(fw, ref_robot, fw_case, set_name):
    """(b) voxels: never free where a sphere penetrates by > 1 mm; >= 90 % of configs with >= 3 cm
    clearance and no self-collision reported free."""
    fc = fw_case(set_name, "voxels")
    res = fc.case.res
    deep = res.env_clearance < -BOUNDARY
    false_free = np.nonzero(deep & fc.valid)[0]
    roomy = (res.env_clearance >= FREE_MARGIN) & ~res.self_collision & res.within_limits
    free_rate = fc.valid[roomy].mean() if roomy.any() else float("nan")
    _note(
        f"[b] {set_name:17s} voxels: false-free {len(false_free)}/{deep.sum()} penetrating > 1 mm; "
        f"free {fc.valid[roomy].sum()}/{roomy.sum()} = {free_rate:.1%} of configs with >= 3 cm clearance"
    )
    assert len(false_free) == 0, (
        f"voxels report {len(false_free)} penetrating configurations free:\n"
        + _describe(ref_robot, fc.case, fc.checker, false_free, fc.valid)
    )
    assert free_rate >= 0.90, f"only {free_rate:.1%} of {roomy.sum()} configs with >= 3 cm clearance are free"


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_clearance_matches_reference(fw, ref_robot, fw_case, set_name):
    fc = fw_case(set_name, "primitives")
    res = fc.case.res
    got = np.asarray(fc.checker.clearance(fc.case.q), dtype=float).reshape(-1)
    err = np.abs(got - res.env_clearance)
    _note(f"[c] {set_name:17s} clearance: max |firewarp - reference| = {err.max() * 1e3:.4f} mm")
    bad = np.argsort(-err)[: int((err > CLEARANCE_TOL).sum())]
    if len(bad):
        # diagnosis: same comparison restricted to the spheres of links that move with q
        best, _ = ref.sphere_env_distance(ref_robot, fc.case.q, fc.case.prims)
        moving = ref_robot.body[ref_robot.sphere_link] != ref_robot.body[0]
        err_moving = np.abs(got - best[:, moving].min(axis=1)).max()
        static_links = sorted({ref_robot.link_names[l] for l in ref_robot.sphere_link[~moving]})
    assert len(bad) == 0, (
        f"{len(bad)} configurations differ by > {CLEARANCE_TOL} m; worst:\n"
        + "\n".join(
            f"  #{k}: firewarp {got[k]:+.6f} reference {res.env_clearance[k]:+.6f} q={fc.case.q[k].round(6).tolist()}"
            for k in bad[:MAX_SHOWN]
        )
        + f"\n  against the reference restricted to moving links' spheres the max error is {err_moving:.2e} m "
        f"(static spheres on {static_links} are left out of firewarp's clearance)"
    )


@pytest.mark.parametrize("set_name", MBM_SETS)
def test_primitives_valid_edges_match_reference(fw, ref_robot, fw_case, set_name):
    """valid_edges == all of the reference's states at k/n, n = max(1, ceil(|b - a| / (1/32)))."""
    fc = fw_case(set_name, "primitives")
    rng = np.random.default_rng(SEEDS[set_name] + 77)
    n_edges, res_edge = 250, 1.0 / 32.0
    a = ref.sample_uniform(ref_robot, n_edges, SEEDS[set_name] + 78)
    d = rng.normal(size=a.shape)
    d *= (rng.uniform(0.05, 0.6, n_edges) / np.linalg.norm(d, axis=1))[:, None]
    # clipped 1e-6 inside the limits so that rounding to float32 cannot push an endpoint out
    b = np.clip(a + d, ref_robot.lower + 1e-6, ref_robot.upper - 1e-6)
    # endpoints as float32 (what the kernels see), the reference in float64 on the same numbers
    a, b = a.astype(np.float32).astype(np.float64), b.astype(np.float32).astype(np.float64)
    steps = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / res_edge)).astype(int)
    owner = np.repeat(np.arange(n_edges), steps + 1)
    t = np.concatenate([np.arange(n + 1) / n for n in steps])
    qs = a[owner] + t[:, None] * (b - a)[owner]
    r = ref.evaluate(ref_robot, qs, fc.case.prims)
    expect = np.ones(n_edges, bool)
    np.logical_and.at(expect, owner, r.valid)
    near = np.zeros(n_edges, bool)
    np.logical_or.at(near, owner, (np.abs(r.env_clearance) < 1e-5) | (np.abs(r.self_margin) < 1e-5))
    got = np.asarray(fc.checker.valid_edges(a, b), dtype=bool).reshape(-1)
    bad = np.nonzero((got != expect) & ~near)[0]
    _note(
        f"[e] {set_name:17s} valid_edges: {n_edges - len(bad) - near.sum()}/{n_edges - near.sum()} agree "
        f"({near.sum()} edges within 10 um of a boundary skipped; ref valid {expect.mean():.1%}, {len(qs)} states)"
    )
    assert len(bad) == 0, "\n".join(
        f"  edge #{k}: firewarp {bool(got[k])} reference {bool(expect[k])}, steps {steps[k]}, "
        f"a={a[k].round(6).tolist()} b={b[k].round(6).tolist()}"
        for k in bad[:MAX_SHOWN]
    )


@pytest.mark.parametrize("set_name", ["box", "cage"])
def test_explain_names_reference_contacts(fw, ref_robot, fw_case, set_name):
    """explain(q) is empty for valid states and names the reference's contacts for invalid ones."""
    fc = fw_case(set_name, "primitives")
    res = fc.case.res
    rng = np.random.default_rng(SEEDS[set_name] + 99)
    deep_env = np.nonzero(res.env_clearance < -BOUNDARY)[0]
    deep_self = np.nonzero(res.self_margin < -BOUNDARY)[0]
    free = np.nonzero(res.valid & (res.env_clearance > BOUNDARY) & (res.self_margin > BOUNDARY))[0]
    problems = []
    for k in rng.choice(free, 10, replace=False):
        if fc.checker.explain(fc.case.q[k]):
            problems.append(f"#{k} valid but explain={fc.checker.explain(fc.case.q[k])}")
    for k in rng.choice(deep_env, 15, replace=False):
        why = fc.checker.explain(fc.case.q[k])
        expect = {c.split(" (")[0] for c in ref.env_contacts(ref_robot, fc.case.q[k], fc.case.prims)}
        if not expect & set(why):
            problems.append(f"#{k} env contacts {sorted(expect)} but explain={why}")
    for k in rng.choice(deep_self, 15, replace=False):
        why = {w.removeprefix("self: ") for w in fc.checker.explain(fc.case.q[k]) if w.startswith("self: ")}
        why |= {"-".join(reversed(w.split("-"))) for w in why}
        expect = set(ref_robot.self_collision_pairs(fc.case.q[k]))
        if not expect <= why:
            problems.append(f"#{k} self pairs {sorted(expect)} but explain self entries={sorted(why)}")
    assert not problems, "\n".join(problems[:MAX_SHOWN])


def test_out_of_limits_is_invalid(fw, ref_robot, mbm_scene_file):
    far = fw.Primitive(
        name="far", kind="sphere", dims=np.array([0.01]), position=np.array([50.0, 50.0, 50.0]),
        quaternion=np.array([0.0, 0.0, 0.0, 1.0]),
    )
    checker = fw.Checker(fw.robot, fw.Scene(primitives=[far], points=None), backend="primitives")
    qs = []
    for j in range(8):
        for side, lim in ((-1, ref_robot.lower[j]), (1, ref_robot.upper[j])):
            q = TUCK.copy()
            q[j] = lim + side * 0.01
            qs.append(q)
    got = np.asarray(checker.valid_states(np.asarray(qs)), dtype=bool)
    assert not got.any(), [ref.ARM_WITH_TORSO[i // 2] for i in np.nonzero(got)[0]]
    assert checker.valid_states(TUCK[None])[0]


@pytest.mark.parametrize("backend", ["primitives", "voxels"])
@pytest.mark.parametrize("set_name", ["box", "cage", "table_under_pick"])
def test_simd_path_matches_warp_path(fw, fw_case, set_name, backend):
    """The CPU SIMD checks (8 configurations per block) give the scalar Warp path's answers."""
    from firewarp.collision import CheckerConfig

    fc = fw_case(set_name, backend)
    scalar = fw.Checker(fw.robot, fc.scene, backend=backend, config=CheckerConfig(backend=backend, simd=False))
    assert fc.checker.simd and not scalar.simd
    q = fc.case.q.astype(np.float32)
    n_bad = int((scalar.valid_states(q) != fc.valid).sum())
    rng = np.random.default_rng(SEEDS[set_name] + 5)
    a = q[:2000]
    b = np.clip(a + rng.normal(scale=0.3, size=a.shape), fw.robot.lower, fw.robot.upper).astype(np.float32)
    steps = rng.integers(1, 40, len(a)).astype(np.int32)  # odd block fills and bit-reversal lengths
    edges_simd = fc.checker.valid_edges(a, b, steps=steps)
    edges_scalar = scalar.valid_edges(a, b, steps=steps)
    _note(f"[simd] {set_name:17s} {backend}: states {len(q) - n_bad}/{len(q)} identical, edges "
          f"{int((edges_simd == edges_scalar).sum())}/{len(a)} (valid {edges_simd.mean():.1%})")
    assert n_bad == 0
    assert np.array_equal(edges_simd, edges_scalar)


def test_recorded_launches_without_the_packed_entry_point(fw, fw_case, monkeypatch):
    """Where Warp's internals differ (no packed CPU entry point), launches fall back to Warp's own."""
    import firewarp.device as device

    fc = fw_case("cage", "primitives")
    monkeypatch.setattr(device.RecordedLaunch, "_bind_cpu_entry", lambda self: None)
    checker = fw.Checker(fw.robot, fc.scene, backend="primitives")
    q = fc.case.q[:3000].astype(np.float32)
    np.testing.assert_array_equal(checker.valid_states(q), fc.valid[:3000])
    one = checker.one_at_a_time()
    assert [one.state(x) for x in q[:50]] == list(fc.valid[:50])
