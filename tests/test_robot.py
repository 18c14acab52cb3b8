from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from smc_pin import InputError, RobotLoadError, SmcPinError, load_robot, write_payload_urdf
from smc_pin.robot import example_robot_data_share, known_robots

from .conftest import cached_robot

REPO = Path(__file__).resolve().parent.parent


def su_leung_closed_form(q, v, a, m1=0.5, m2=0.5, r1=1.0, r2=0.8, g=9.81):
    """D, B, G of Sec. V (with the erratum g_1 = (m1+m2) r1 cos θ + m2 r2 cos(θ+φ))."""
    th, ph = q
    D = np.array(
        [
            [
                (m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * math.cos(ph),
                m2 * r2**2 + m2 * r1 * r2 * math.cos(ph),
            ],
            [m2 * r2**2 + m2 * r1 * r2 * math.cos(ph), m2 * r2**2],
        ]
    )
    F = m2 * r1 * r2 * math.sin(ph)
    B = np.array([[-F * v[1], -F * (v[0] + v[1])], [F * v[0], 0.0]])
    G = g * np.array(
        [(m1 + m2) * r1 * math.cos(th) + m2 * r2 * math.cos(th + ph), m2 * r2 * math.cos(th + ph)]
    )
    return D, B, G


def test_su_leung_rnea_matches_closed_form(rng):
    robot = load_robot("su_leung_2link")
    assert robot.urdf_path == REPO / "robots" / "su_leung_2link.urdf"
    robot.model.gravity.linear = np.array([0.0, 0.0, -9.81])
    for _ in range(20):
        q, v, a = rng.uniform(-3, 3, (3, 2))
        D, B, G = su_leung_closed_form(q, v, a)
        tau = pin.rnea(robot.model, robot.data, q, v, a)
        np.testing.assert_allclose(tau, D @ a + B @ v + G, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pin.crba(robot.model, robot.data, q), D, atol=1e-12)
    # hangs straight down at θ = −90°, φ = 0: zero gravity torque
    np.testing.assert_allclose(
        pin.computeGeneralizedGravity(robot.model, robot.data, np.array([-math.pi / 2, 0.0])),
        0,
        atol=1e-12,
    )


@pytest.mark.parametrize(
    "name", ["panda", "ur3", "ur5", "ur10", "xarm7", "z1", "so100", "double_pendulum"]
)
def test_example_robot_data_names_load_with_meshes(name):
    robot = cached_robot(name)
    assert robot.nv >= 2 and robot.visual_model is not None and robot.visual_model.ngeoms > 0
    assert robot.urdf_path is not None and robot.urdf_path.is_file()
    share = example_robot_data_share()
    assert share is not None and str(robot.urdf_path).startswith(str(share))


def test_panda_default_locks_fingers():
    panda = cached_robot("panda")
    full = cached_robot("panda_fingers")
    assert (panda.nq, panda.nv, full.nv) == (7, 7, 9)
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert "panda_finger_joint1" not in panda.joint_names
    # the locked fingers' mass stays on the hand body: total mass is unchanged
    mass = lambda r: sum(r.model.inertias[j].mass for j in range(1, r.model.njoints))  # noqa: E731
    assert mass(panda) == pytest.approx(mass(full), rel=1e-12)


def test_locking_by_name_and_position_matches_reduced_dynamics(rng):
    full = cached_robot("ur5")
    locked = load_robot("ur5", {"elbow_joint": 0.3})
    assert locked.nv == 5 and locked.locked_joints == {"elbow_joint": 0.3}
    q5 = rng.uniform(-1, 1, 5)
    q6 = np.insert(q5, 2, 0.3)
    g6 = pin.computeGeneralizedGravity(full.model, full.data, q6)
    g5 = pin.computeGeneralizedGravity(locked.model, locked.data, q5)
    np.testing.assert_allclose(g5, np.delete(g6, 2), atol=1e-10)
    by_name = load_robot("ur5", ["wrist_3_joint"], load_geometry=False)
    assert by_name.nv == 5 and by_name.locked_joints == {"wrist_3_joint": 0.0}


def test_lock_unknown_joint_lists_joints():
    with pytest.raises(RobotLoadError, match="shoulder_pan_joint"):
        load_robot("ur5", ["nope"])


def test_load_by_path_and_missing_meshes_warn(tmp_path):
    src = cached_robot("ur5").urdf_path
    dst = tmp_path / "ur5_copy.urdf"
    dst.write_text(src.read_text())
    with pytest.warns(UserWarning, match="meshes did not resolve"):
        robot = load_robot(dst)
    assert robot.visual_model is None and robot.nv == 6
    assert robot.name == "ur5_copy"
    ref = cached_robot("ur5")
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(
        pin.rnea(robot.model, robot.data, q, q, q),
        pin.rnea(ref.model, ref.data, q, q, q),
        atol=1e-12,
    )


def test_unknown_name_lists_known_robots():
    with pytest.raises(RobotLoadError) as info:
        load_robot("not_a_robot")
    assert "su_leung_2link" in str(info.value) and "panda" in str(info.value)
    assert isinstance(info.value, SmcPinError)


def test_missing_file_and_non_urdf(tmp_path):
    with pytest.raises(RobotLoadError, match="not found"):
        load_robot(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("this is not xml <")
    with pytest.raises(RobotLoadError):
        load_robot(bad)


def test_continuous_joints_have_nq_ne_nv():
    robot = cached_robot("double_pendulum_continuous")
    assert (robot.nq, robot.nv) == (4, 2)
    q = robot.configuration([0.3, -1.2])
    np.testing.assert_allclose(q, [math.cos(0.3), math.sin(0.3), math.cos(-1.2), math.sin(-1.2)])


def test_limits_names_and_frames():
    robot = cached_robot("ur5")
    assert robot.joint_names[0] == "shoulder_pan_joint"
    assert robot.effort_limit.shape == (6,) and np.all(robot.effort_limit > 0)
    assert robot.velocity_limit.shape == (6,)
    assert np.all(robot.lower_position_limit < robot.upper_position_limit)
    assert "tool0" in robot.frame_names and robot.nframes == len(robot.frame_names)
    with pytest.raises(InputError, match="tool0"):
        robot.frame_id("no_such_frame")


def _yourdfpy_fk_check(robot, rng, n=5):
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=True, load_meshes=False)
    model, data = robot.model, robot.data
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    for _ in range(n):
        q = robot.random_configuration(rng)
        cfg = {}
        for jid in range(1, model.njoints):
            j = model.joints[jid]
            if j.nq == 2:
                cfg[model.names[jid]] = math.atan2(q[j.idx_q + 1], q[j.idx_q])
            else:
                cfg[model.names[jid]] = q[j.idx_q]
        for name, value in robot.locked_joints.items():
            cfg[name] = value
        urdf.update_cfg(cfg)
        pin.framesForwardKinematics(model, data, q)
        for link in links:
            T_pin = data.oMf[model.getFrameId(link, pin.FrameType.BODY)].homogeneous
            T_ydf = urdf.get_transform(link)
            np.testing.assert_allclose(T_pin, T_ydf, atol=1e-10, err_msg=f"{robot.name}:{link}")
    return len(links)


@pytest.mark.parametrize(
    "name", ["su_leung_2link", "double_pendulum_continuous", "ur5", "panda", "xarm7", "z1"]
)
def test_pinocchio_fk_agrees_with_yourdfpy(name, rng):
    assert _yourdfpy_fk_check(cached_robot(name), rng) >= 3


def test_payload_pinocchio_equals_yourdfpy_urdf(tmp_path, rng):
    base = load_robot("su_leung_2link")
    via_pin = base.with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    path = write_payload_urdf(
        base.urdf_path, "link2", 0.5, (0.8, 0.0, 0.0), tmp_path / "plant.urdf"
    )
    via_urdf = load_robot(path)
    for _ in range(10):
        q, v, a = rng.uniform(-2, 2, (3, 2))
        np.testing.assert_allclose(
            pin.rnea(via_pin.model, via_pin.data, q, v, a),
            pin.rnea(via_urdf.model, via_urdf.data, q, v, a),
            atol=1e-12,
        )
    # the 0.5 kg at the tip of link 2 is the paper's load: m2 becomes 1 kg
    D, B, G = su_leung_closed_form(q, v, a, m2=1.0)
    np.testing.assert_allclose(
        pin.rnea(via_pin.model, via_pin.data, q, v, a), D @ a + B @ v + G, atol=1e-12
    )
    # the original is untouched
    np.testing.assert_allclose(base.model.inertias[2].mass, 0.5)


def test_payload_at_frame_and_scaled_masses(rng):
    ur5 = cached_robot("ur5")
    plant = ur5.with_payload(2.0, (0, 0, 0.05))
    m_before = sum(ur5.model.inertias[j].mass for j in range(1, 7))
    m_after = sum(plant.model.inertias[j].mass for j in range(1, 7))
    assert m_after - m_before == pytest.approx(2.0)
    # a point mass at the tool: extra gravity torque = J^T m g at that point
    q = ur5.random_configuration(rng)
    fid = ur5.frame_id("tool0")
    pin.framesForwardKinematics(ur5.model, ur5.data, q)
    pin.computeJointJacobians(ur5.model, ur5.data, q)
    placement = ur5.data.oMf[fid] * pin.SE3(np.eye(3), np.array([0, 0, 0.05]))
    J = pin.getFrameJacobian(ur5.model, ur5.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    # Jacobian of the offset point: v_p = v_f + w × (p - p_f)
    Jw = pin.getFrameJacobian(ur5.model, ur5.data, fid, pin.LOCAL_WORLD_ALIGNED)[3:]
    r = placement.translation - ur5.data.oMf[fid].translation
    Jp = J - pin.skew(r) @ Jw
    dg = pin.computeGeneralizedGravity(plant.model, plant.data, q) - pin.computeGeneralizedGravity(
        ur5.model, ur5.data, q
    )
    np.testing.assert_allclose(dg, Jp.T @ np.array([0, 0, 2.0 * 9.81]), atol=1e-9)
    heavy = ur5.with_scaled_masses(1.5)
    np.testing.assert_allclose(
        pin.computeGeneralizedGravity(heavy.model, heavy.data, q),
        1.5 * pin.computeGeneralizedGravity(ur5.model, ur5.data, q),
        atol=1e-9,
    )
    with pytest.raises(InputError):
        ur5.with_payload(-1.0)
    with pytest.raises(InputError):
        ur5.with_scaled_masses(0.0)


def test_known_robots_include_required_names():
    names = set(known_robots())
    assert {
        "su_leung_2link",
        "panda",
        "ur3",
        "ur5",
        "ur10",
        "xarm7",
        "z1",
        "so100",
        "double_pendulum",
    } <= names


def test_floating_joint_rejected(tmp_path):
    text = (
        (REPO / "robots" / "su_leung_2link.urdf")
        .read_text()
        .replace('type="revolute"', 'type="floating"', 1)
    )
    path = tmp_path / "floating.urdf"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(RobotLoadError):
            load_robot(path)
