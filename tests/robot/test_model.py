"""The numpy robot model: URDF parsing, FK/Jacobian against PyBullet, link capsules."""

from __future__ import annotations

import contextlib
import struct
from pathlib import Path

import numpy as np
import pytest

from safeshield_env.assets import DATA_DIR
from safeshield_env.errors import ConfigError
from safeshield_env.geometry import point_segment_distance
from safeshield_env.robot import RobotModel
from safeshield_env.robot.capsules import (
    PYBULLET_MARGIN,
    capsule_surface,
    fit_capsule,
    fit_report,
    geometry_balls,
    load_mesh_vertices,
)
from safeshield_env.robot.model import ROBOT_SPECS
from safeshield_env.robot.urdf import UrdfError, parse_urdf, serial_chain

ROBOTS = sorted(ROBOT_SPECS)


@contextlib.contextmanager
def pybullet_arm(name: str):
    """The arm in a PyBullet DIRECT client: ``(client, body, {link name: link index})``."""
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

    client = BulletClient(pybullet.DIRECT)
    try:
        client.setAdditionalSearchPath(str(DATA_DIR))
        body = client.loadURDF(ROBOT_SPECS[name].urdf, useFixedBase=True)
        links = {
            client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))
        }
        links[client.getBodyInfo(body)[0].decode()] = -1
        yield client, body, links
    finally:
        client.disconnect()


def set_arm(client, body, q) -> None:
    for j, qj in enumerate(q):
        client.resetJointState(body, j, float(qj))


def random_q(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(model.chain.lower, model.chain.upper)


# -- URDF parsing -----------------------------------------------------------------------------

GOOD_LINKS = '<link name="a"/><link name="b"/>'
GOOD_JOINT = (
    '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2"/></joint>'
)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("<robot", "not valid XML"),
        ("<notrobot/>", "must be <robot>"),
        ("<robot></robot>", "has no <link>"),
        ('<robot><link name="a"/><link name="a"/></robot>', "link 'a'"),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="revolute"><parent link="a"/>'
            '<child link="zz"/><limit lower="0" upper="1"/></joint></robot>',
            "names no link",
        ),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/></joint></robot>',
            "needs a <limit>",
        ),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="hinge"><parent link="a"/>'
            '<child link="b"/></joint></robot>',
            "type must be one of",
        ),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="fixed"><parent link="a"/>'
            '<child link="b"/><origin xyz="0 0"/></joint></robot>',
            "xyz must be 3",
        ),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/><axis xyz="0 0 0"/><limit lower="0" upper="1"/></joint></robot>',
            "must be non-zero",
        ),
        (
            f'<robot>{GOOD_LINKS}<joint name="j" type="revolute"><parent link="a"/>'
            '<child link="b"/><limit lower="1" upper="0"/></joint></robot>',
            "lower 1.0 > upper 0.0",
        ),
        (f"<robot>{GOOD_LINKS}</robot>", "one tree"),
        (
            '<robot><link name="a"><collision><geometry><mesh filename="package://nope.obj"/>'
            "</geometry></collision></link></robot>",
            "mesh file 'package://nope.obj' not found",
        ),
        (
            '<robot><link name="a"><collision><geometry><cone/></geometry></collision></link>'
            "</robot>",
            "unknown geometry <cone>",
        ),
        (
            '<robot><link name="a"><collision><geometry><sphere radius="x"/></geometry>'
            "</collision></link></robot>",
            "is not a number",
        ),
    ],
)
def test_malformed_urdf_names_file_and_element(tmp_path, text, fragment):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match="bad.urdf") as err:
        parse_urdf(path)
    assert fragment in str(err.value)


def test_missing_urdf_names_the_file(tmp_path):
    with pytest.raises(UrdfError, match="nothere.urdf"):
        parse_urdf(tmp_path / "nothere.urdf")


def test_chain_errors_name_links_and_joints(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(
        f'<robot>{GOOD_LINKS}<link name="c"/>{GOOD_JOINT}'
        '<joint name="slide" type="prismatic"><parent link="a"/><child link="c"/>'
        '<limit lower="0" upper="1"/></joint></robot>'
    )
    urdf = parse_urdf(path)
    with pytest.raises(UrdfError, match="EE link 'zz' not found"):
        serial_chain(urdf, "zz")
    with pytest.raises(UrdfError, match="'slide' moves link 'c'.*freeze it"):
        serial_chain(urdf, "b")
    with pytest.raises(UrdfError, match=r"frozen joints \['nope'\]"):
        serial_chain(urdf, "b", {"nope": 0.0})
    with pytest.raises(UrdfError, match="type 'prismatic' is not supported"):
        serial_chain(urdf, "c")
    chain = serial_chain(urdf, "b", {"slide": 0.25})
    assert chain.dof == 1
    frame, pose = chain.attached["c"]
    assert frame == 0
    np.testing.assert_allclose(pose[:3, 3], [0.25, 0.0, 0.0])  # default axis x, frozen at 0.25


def test_panda_chain_from_the_urdf():
    model = RobotModel.load("panda")
    c = model.chain
    assert [j.name for j in c.joints] == [f"panda_joint{i}" for i in range(1, 8)]
    assert c.ee_link == "panda_grasptarget"
    assert c.attached["panda_leftfinger"][0] == 7  # fingers frozen, riding on joint 7's frame
    np.testing.assert_allclose(model.velocity_limits, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(c.lower[3], -3.1416)
    # the EE 0.107 + 0.105 m beyond joint 7's frame along its z axis
    np.testing.assert_allclose(c.ee_offset[:3, 3], [0.0, 0.0, 0.212], atol=1e-12)


def test_unknown_robot_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"unknown robot 'ur5'; known: \['iiwa', 'panda'\]"):
        RobotModel.load("ur5")


# -- forward kinematics against PyBullet ------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_pybullet(name):
    """Every link's pose at random configurations: PyBullet's centre-of-mass frame (its double
    precision output) to 1e-9; its URDF link frame (rounded to float inside PyBullet) to 1e-6."""
    model = RobotModel.load(name)
    rng = np.random.default_rng(1)
    with pybullet_arm(name) as (p, body, links):
        for _ in range(25):
            q = random_q(model, rng)
            set_arm(p, body, q)
            poses = model.kinematics.link_poses(q)
            assert set(poses) == set(links)
            for link, idx in links.items():
                if idx < 0:
                    continue
                s = p.getLinkState(body, idx, computeForwardKinematics=True)
                local_com, local_orn = p.getDynamicsInfo(body, idx)[3:5]
                rot = poses[link][:3, :3]
                com = rot @ np.asarray(local_com) + poses[link][:3, 3]
                com_rot = rot @ np.reshape(p.getMatrixFromQuaternion(local_orn), (3, 3))
                np.testing.assert_allclose(com, s[0], rtol=0, atol=1e-9)
                np.testing.assert_allclose(
                    com_rot, np.reshape(p.getMatrixFromQuaternion(s[1]), (3, 3)), atol=1e-9
                )
                np.testing.assert_allclose(poses[link][:3, 3], s[4], atol=1e-6)
            pos, _ = model.kinematics.ee_pose(q)
            np.testing.assert_allclose(pos, poses[model.ee_link][:3, 3], atol=1e-15)


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_pybullet(name):
    model = RobotModel.load(name)
    rng = np.random.default_rng(2)
    with pybullet_arm(name) as (p, body, links):
        movable = [j for j in range(p.getNumJoints(body)) if p.getJointInfo(body, j)[2] != 4]
        for _ in range(10):
            q = random_q(model, rng)
            set_arm(p, body, q)
            qq = [p.getJointState(body, j)[0] for j in movable]
            zeros = [0.0] * len(qq)
            lin, ang = p.calculateJacobian(body, links[model.ee_link], [0, 0, 0], qq, zeros, zeros)
            ref = np.vstack([np.asarray(lin)[:, :7], np.asarray(ang)[:, :7]])
            np.testing.assert_allclose(model.kinematics.jacobian(q), ref, atol=1e-9)


# -- meshes and capsules ----------------------------------------------------------------------


def test_ascii_and_binary_stl_agree(tmp_path):
    binary = DATA_DIR / "kuka_iiwa/meshes/link_7.stl"
    verts = load_mesh_vertices(binary)
    lines = ["solid t"]
    for tri in verts.reshape(-1, 3, 3):
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in tri]
        lines += ["endloop", "endfacet"]
    (tmp_path / "a.stl").write_text("\n".join(lines + ["endsolid t"]))
    np.testing.assert_array_equal(load_mesh_vertices(tmp_path / "a.stl"), verts)
    data = binary.read_bytes()
    assert len(verts) == 3 * struct.unpack_from("<I", data, 80)[0]


def test_bad_meshes_name_the_file(tmp_path):
    (tmp_path / "m.obj").write_text("v 1 2 x\n")
    with pytest.raises(UrdfError, match=r"m.obj line 1: bad vertex"):
        load_mesh_vertices(tmp_path / "m.obj")
    (tmp_path / "e.obj").write_text("# nothing\n")
    with pytest.raises(UrdfError, match="e.obj has no vertices"):
        load_mesh_vertices(tmp_path / "e.obj")
    (tmp_path / "m.ply").write_text("")
    with pytest.raises(UrdfError, match="unsupported format"):
        load_mesh_vertices(tmp_path / "m.ply")


@pytest.mark.parametrize("name", ROBOTS)
def test_capsules_enclose_every_collision_vertex(name):
    """Exact: every vertex of every collision mesh, read again from the URDF, lies inside its
    capsule with PyBullet's margin to spare; one capsule per link (or group) with geometry."""
    model = RobotModel.load(name)
    covered = set()
    for cap in model.capsules:
        for link in cap.links:
            frame, pose = model.chain.attached[link]
            assert frame == cap.frame
            for geo in model.chain.urdf.links[link].collisions:
                pts, radii = geometry_balls(geo)
                pts = pts @ pose[:3, :3].T + pose[:3, 3]
                d = point_segment_distance(pts, cap.a, cap.b) + radii
                assert np.all(d <= cap.radius - PYBULLET_MARGIN + 1e-12), (cap.name, link)
            covered.add(link)
    with_geometry = {n for n, link in model.chain.urdf.links.items() if link.collisions}
    assert covered == with_geometry


@pytest.mark.parametrize("name", ROBOTS)
def test_no_capsule_surface_point_is_inside_pybullets_shapes(name):
    """PyBullet's own collision shapes (mesh hulls plus its margin) stay inside the capsules: at
    a random configuration, probes on each capsule's surface are never inside a shape (to
    PyBullet's closest-point accuracy, 1e-4 m). The same probes on capsules 3 mm thinner do
    penetrate (the test can fail)."""
    import pybullet

    model = RobotModel.load(name)
    q = random_q(model, np.random.default_rng(3))
    world = model.capsules_at(q)
    probe_r = 1e-3
    with pybullet_arm(name) as (p, body, links):
        set_arm(p, body, q)
        probe = p.createMultiBody(0, p.createCollisionShape(pybullet.GEOM_SPHERE, radius=probe_r))
        for j, cap in enumerate(model.capsules):
            for shrink, expect_inside in ((0.0, False), (0.003, True)):
                worst = np.inf
                pts = capsule_surface(world.a[j], world.b[j], float(world.radius[j]) - shrink, 32)
                for x in pts:
                    p.resetBasePositionAndOrientation(probe, x.tolist(), [0, 0, 0, 1])
                    for link in cap.links:
                        for c in p.getClosestPoints(body, probe, 0.01, linkIndexA=links[link]):
                            worst = min(worst, c[8] + probe_r)
                if expect_inside:
                    assert worst < -1e-3, cap.name
                else:
                    assert worst >= -1e-4, (cap.name, worst)


def test_fit_capsule_encloses_exactly_and_is_deterministic():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(300, 3)) * [0.2, 0.05, 0.03] + [1.0, 2.0, 3.0]
    radii = np.zeros(300)
    radii[:5] = 0.01
    a, b, r = fit_capsule(pts, radii, margin=0.002)
    a2, b2, r2 = fit_capsule(pts, radii, margin=0.002)
    assert np.array_equal(a, a2) and np.array_equal(b, b2) and r == r2
    assert np.all(point_segment_distance(pts, a, b) + radii <= r - 0.002 + 1e-12)
    # and it is small: the long axis of the cloud is the segment's direction
    u = (b - a) / np.linalg.norm(b - a)
    assert abs(u[0]) > 0.95


def test_capsule_fit_report():
    model = RobotModel.load("panda")
    rep = fit_report(model.capsules[3])
    assert rep.volume_ratio > 1.0
    assert rep.max_gap >= PYBULLET_MARGIN
    np.testing.assert_allclose(rep.min_clearance, PYBULLET_MARGIN, atol=1e-12)


def test_model_arrays_are_read_only():
    model = RobotModel.load("panda")
    for arr in (*model.chain_arrays, *model.capsule_arrays, model.home, model.controller.limits):
        assert not arr.flags.writeable
    assert Path(model.chain.urdf.path).name == "panda.urdf"
