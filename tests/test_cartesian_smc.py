"""Tests of CartesianSMC (eqs. 34–38): J̇, s, one step by hand, pose error, inputs, closed loops.

References are independent of the controller: finite differences of Pinocchio's frame Jacobian,
numpy's SVD / solve / pinv, SO(3) exponentials built by hand, and closed-loop convergence.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, InputError, PaperRegressor, SlotineLiRegressor
from smc_pin.controllers import CartesianSMC, LawGains, RobustGains, TaskOptions
from smc_pin.simulation import (
    MeasurementNoise,
    SimulationResult,
    periodic_drift,
    simulate,
    task_metrics,
)
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import CircleTrajectory, LineTrajectory, frame_pose

from .conftest import cached_robot

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
XZ = (0, 2)


# --- independent kinematics helpers ------------------------------------------------------
@functools.cache
def base_regressor(name: str) -> SlotineLiRegressor:
    return SlotineLiRegressor(cached_robot(name), "base")


def frame_jacobian(robot, q, fid):
    """The 6×nv LOCAL_WORLD_ALIGNED frame Jacobian at q (fresh data)."""
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return np.array(pin.getFrameJacobian(robot.model, data, fid, WORLD))


def frame_placement(robot, q, fid):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return pin.SE3(data.oMf[fid])


def jacobian_dot_fd(robot, q, v, fid, h=1e-6):
    """Central difference of J(q ⊕ t v) at t = 0."""
    plus = frame_jacobian(robot, pin.integrate(robot.model, q, h * v), fid)
    minus = frame_jacobian(robot, pin.integrate(robot.model, q, -h * v), fid)
    return (plus - minus) / (2.0 * h)


def jacobian_dot_pin(robot, q, v, fid):
    """The controller's convention: computeJointJacobiansTimeVariation + LWA time variation."""
    data = robot.model.createData()
    pin.computeJointJacobiansTimeVariation(robot.model, data, q, v)
    pin.updateFramePlacements(robot.model, data)
    return np.array(pin.getFrameJacobianTimeVariation(robot.model, data, fid, WORLD))


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rodrigues(w):
    """Exp(w) in SO(3) by Rodrigues' formula (not pin.exp3)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = skew(np.asarray(w) / angle)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def near(robot, q, rng, spread=0.3):
    return np.asarray(pin.integrate(robot.model, q, rng.uniform(-spread, spread, robot.nv)))


_LAW = ("Kd", "Gamma", "eta0", "boundary_layer", "robust", "nominal")


def plain_controller(name, frame, mode, **kwargs):
    """A CartesianSMC with plain fixed gains (no layer, no nominal, no limits).

    `kwargs`: `Lambda`, the fields of `LawGains` and of `TaskOptions`.
    """
    reg = base_regressor(name)
    lam = kwargs.pop("Lambda", 4.0)
    law = {"Kd": 3.0, "Gamma": 0.5, "eta0": 0.1 * np.ones(reg.n_params)}
    law.update({k: kwargs.pop(k) for k in _LAW if k in kwargs})
    return CartesianSMC(
        reg, frame, mode, Lambda=lam, gains=LawGains(**law), task=TaskOptions(**kwargs)
    )


# --- 1. J̇ convention -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ur5", "panda"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_time_variation_matches_finite_difference(name, seed):
    robot = cached_robot(name)
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.standard_normal(robot.nv)
    fid = robot.frame_id(robot.end_effector_frame)
    dJ = jacobian_dot_pin(robot, q, v, fid)
    dJ_fd = jacobian_dot_fd(robot, q, v, fid)
    assert np.max(np.abs(dJ_fd)) > 0.1  # a non-trivial check
    np.testing.assert_allclose(dJ, dJ_fd, rtol=0, atol=1e-7)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_classical_acceleration_identity(name):
    """d/dt (J q̇) = J q̈ + J̇ q̇ along q(t) = q0 ⊕ (t v0 + ½ t² a0)."""
    robot = cached_robot(name)
    rng = np.random.default_rng(7)
    q0 = robot.random_configuration(rng)
    v0, a0 = rng.standard_normal((2, robot.nv))
    fid = robot.frame_id(robot.end_effector_frame)

    def frame_velocity(t):
        q = pin.integrate(robot.model, q0, t * v0 + 0.5 * t * t * a0)
        return frame_jacobian(robot, q, fid) @ (v0 + t * a0)

    h = 1e-5
    fd = (frame_velocity(h) - frame_velocity(-h)) / (2.0 * h)
    J = frame_jacobian(robot, q0, fid)
    expected = J @ a0 + jacobian_dot_pin(robot, q0, v0, fid) @ v0
    np.testing.assert_allclose(expected, fd, rtol=0, atol=1e-6)
    # the trajectories' "classical acceleration" is the same quantity
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q0, v0, a0)
    pin.updateFramePlacements(robot.model, data)
    classical = pin.getFrameClassicalAcceleration(robot.model, data, fid, WORLD).vector
    np.testing.assert_allclose(classical, fd, rtol=0, atol=1e-6)


# --- 2. s at zero and small task error -------------------------------------------------------
def test_zero_task_error_gives_zero_s_ur5_pose():
    robot = cached_robot("ur5")
    rng = np.random.default_rng(3)
    ctrl = plain_controller("ur5", "tool0", "pose", Lambda=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    q = near(robot, robot.home(), rng)
    v = rng.standard_normal(6)
    fid = robot.frame_id("tool0")
    x_d = frame_placement(robot, q, fid)
    xdot_d = frame_jacobian(robot, q, fid) @ v
    ctrl.step(q, v, x_d, xdot_d, rng.standard_normal(6), 1e-3)
    assert ctrl.damping == 0.0
    np.testing.assert_allclose(ctrl.task_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(ctrl.v_r, v, atol=1e-10)
    np.testing.assert_allclose(ctrl.s, 0.0, atol=1e-10)


def test_zero_task_error_gives_zero_s_su_leung_position():
    robot = cached_robot("su_leung_2link")
    rng = np.random.default_rng(4)
    ctrl = plain_controller("su_leung_2link", "tip", "position", axes=XZ, Lambda=[2.0, 7.0])
    q = robot.home()
    v = rng.standard_normal(2)
    fid = robot.frame_id("tip")
    x_d = frame_placement(robot, q, fid).translation
    twist = frame_jacobian(robot, q, fid) @ v  # (6,): the linear part's x, z are used
    ctrl.step(q, v, x_d, twist, np.zeros(6), 1e-3)
    np.testing.assert_allclose(ctrl.task_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(ctrl.s, 0.0, atol=1e-10)


@pytest.mark.parametrize("seed", [10, 11])
def test_small_error_s_is_inverse_jacobian_of_sliding_surface_ur5(seed):
    """s = J⁻¹(ẋ̃ + Λ x̃), x̃ = (p − p_d, log3(R R_dᵀ)), on the square pose Jacobian."""
    robot = cached_robot("ur5")
    rng = np.random.default_rng(seed)
    lam = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    ctrl = plain_controller("ur5", "tool0", "pose", Lambda=lam)
    q = near(robot, robot.home(), rng)
    v = rng.standard_normal(6)
    fid = robot.frame_id("tool0")
    pose = frame_placement(robot, q, fid)
    dp, dth = rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.02, 3)
    R_d = rodrigues(-dth) @ pose.rotation
    p_d = pose.translation - dp
    J = frame_jacobian(robot, q, fid)
    xdot_d = J @ v + rng.normal(0.0, 0.05, 6)
    ctrl.step(q, v, pin.SE3(R_d, p_d), xdot_d, np.zeros(6), 1e-3)
    x_err = np.concatenate([pose.translation - p_d, pin.log3(pose.rotation @ R_d.T)])
    np.testing.assert_allclose(x_err[3:], dth, atol=1e-12)  # exact: log3(Exp(δ)) = δ
    np.testing.assert_allclose(ctrl.task_error, x_err, atol=1e-12)
    expected = np.linalg.solve(J, (J @ v - xdot_d) + lam @ x_err)
    np.testing.assert_allclose(ctrl.s, expected, atol=1e-9)


def test_small_error_s_su_leung_position_axes_xz():
    robot = cached_robot("su_leung_2link")
    rng = np.random.default_rng(5)
    lam = np.diag([3.0, 8.0])
    ctrl = plain_controller("su_leung_2link", "tip", "position", axes=XZ, Lambda=lam)
    q = robot.home()
    v = rng.standard_normal(2)
    fid = robot.frame_id("tip")
    p = frame_placement(robot, q, fid).translation[[0, 2]]
    J = frame_jacobian(robot, q, fid)[[0, 2]]
    p_d = p - np.array([0.01, -0.02])
    xdot_d = J @ v + np.array([0.03, 0.01])
    ctrl.step(q, v, p_d, xdot_d, np.zeros(2), 1e-3)
    np.testing.assert_allclose(ctrl.task_error, p - p_d, atol=1e-12)
    expected = np.linalg.solve(J, (J @ v - xdot_d) + lam @ (p - p_d))
    np.testing.assert_allclose(ctrl.s, expected, atol=1e-10)


def test_redundant_panda_s_satisfies_sliding_surface_and_null_space_term():
    robot = cached_robot("panda")
    rng = np.random.default_rng(6)
    lam = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    q = near(robot, robot.home(), rng, 0.2)
    posture = near(robot, q, rng, 0.1)
    k_n = 3.0
    ctrl = plain_controller(
        "panda", "panda_hand_tcp", "pose", Lambda=lam, posture=posture, posture_gain=k_n
    )
    v = rng.standard_normal(7)
    fid = robot.frame_id("panda_hand_tcp")
    pose = frame_placement(robot, q, fid)
    dp, dth = rng.normal(0.0, 0.01, 3), rng.normal(0.0, 0.02, 3)
    R_d, p_d = rodrigues(-dth) @ pose.rotation, pose.translation - dp
    J = frame_jacobian(robot, q, fid)
    xdot_d = J @ v + rng.normal(0.0, 0.05, 6)
    ctrl.step(q, v, pin.SE3(R_d, p_d), xdot_d, np.zeros(6), 1e-3)
    assert ctrl.redundant and ctrl.damping == 0.0
    x_err = np.concatenate([dp, dth])
    np.testing.assert_allclose(ctrl.task_error, x_err, atol=1e-12)
    # (38): J s = ẋ̃ + Λ x̃, whatever the null-space part
    np.testing.assert_allclose(J @ ctrl.s, (J @ v - xdot_d) + lam @ x_err, atol=1e-9)
    # full reference: q̇_r = J⁺ (ẋ_d − Λ x̃) − k_n N (q ⊖ q_p), N = I − J⁺ J
    pinv = np.linalg.pinv(J)
    null = np.eye(7) - pinv @ J
    q_err = pin.difference(robot.model, posture, q)
    np.testing.assert_allclose(ctrl.posture_error, q_err, atol=1e-12)
    v_r = pinv @ (xdot_d - lam @ x_err) - k_n * (null @ q_err)
    np.testing.assert_allclose(ctrl.v_r, v_r, atol=1e-9)
    np.testing.assert_allclose(ctrl.s, v - v_r, atol=1e-9)


# --- 3. one step by hand ---------------------------------------------------------------------
def test_one_step_by_hand_ur5_pose_plain_law():
    robot = cached_robot("ur5")
    reg = base_regressor("ur5")
    rng = np.random.default_rng(21)
    m = reg.n_params
    lam = np.diag([2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    kd = np.diag([1.0, 2.0, 3.0, 1.5, 2.5, 0.5])
    gamma = rng.uniform(0.5, 2.0, m)
    eta0 = rng.uniform(0.1, 1.0, m)
    dt = 2e-3
    ctrl = CartesianSMC(reg, "tool0", "pose", Lambda=lam, gains=LawGains(kd, gamma, eta0))
    q = near(robot, robot.home(), rng)
    v = rng.standard_normal(6)
    fid = robot.frame_id("tool0")
    pose = frame_placement(robot, q, fid)
    target = pin.SE3(rodrigues(rng.normal(0, 0.05, 3)) @ pose.rotation, pose.translation + 0.02)
    xdot_d, xddot_d = rng.standard_normal((2, 6))
    tau = ctrl.step(q, v, target, xdot_d, xddot_d, dt)

    # by hand, with J̇ from finite differences
    J = frame_jacobian(robot, q, fid)
    dJ = jacobian_dot_fd(robot, q, v, fid)
    x_err = np.concatenate(
        [pose.translation - target.translation, pin.log3(pose.rotation @ target.rotation.T)]
    )
    xdot_err = J @ v - xdot_d
    v_r = np.linalg.solve(J, xdot_d - lam @ x_err)
    a_r = np.linalg.solve(J, xddot_d - lam @ xdot_err - dJ @ v_r)
    s = v - v_r
    phi = reg(q, v, v_r, a_r)
    y = phi.T @ s
    assert np.min(np.abs(y)) > 1e-6  # the signs below are well defined
    psi = -eta0 * np.sign(y)
    u = phi @ psi - kd @ s

    np.testing.assert_allclose(ctrl.task_error, x_err, atol=1e-12)
    np.testing.assert_allclose(ctrl.v_r, v_r, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(ctrl.a_r, a_r, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ctrl.s, s, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(ctrl.Phi_T_s, y, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(tau, u, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ctrl.eta, eta0 + dt * gamma * np.abs(y), rtol=1e-9, atol=1e-9)


# --- 4. pose error ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5_state():
    robot = cached_robot("ur5")
    q = near(robot, robot.home(), np.random.default_rng(31))
    return robot, q, frame_placement(robot, q, robot.frame_id("tool0"))


def test_pose_error_zero_at_target(ur5_state):
    _, q, pose = ur5_state
    ctrl = plain_controller("ur5", "tool0", "pose")
    np.testing.assert_allclose(ctrl.task_error_at(q, pose), 0.0, atol=1e-12)
    ctrl.step(q, np.zeros(6), pose, np.zeros(6), np.zeros(6), 1e-3)
    np.testing.assert_allclose(ctrl.task_error, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "delta",
    [(0.1, 0.0, 0.0), (0.0, -0.2, 0.0), (0.0, 0.0, 0.3), (0.05, -0.04, 0.02), (1.0, 0.5, -1.2)],
)
def test_orientation_error_is_plus_world_rotation(ur5_state, delta):
    """Actual R = Exp(δ) R_d (δ in world axes) gives an orientation error of +δ."""
    _, q, pose = ur5_state
    ctrl = plain_controller("ur5", "tool0", "pose")
    delta = np.asarray(delta)
    R_d = rodrigues(delta).T @ pose.rotation  # so that pose.rotation = Exp(δ) R_d
    err = ctrl.task_error_at(q, pin.SE3(R_d, pose.translation.copy()))
    np.testing.assert_allclose(err[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(err[3:], delta, atol=1e-10)


def test_position_error_is_p_minus_p_d(ur5_state):
    _, q, pose = ur5_state
    offset = np.array([0.03, -0.01, 0.02])
    ctrl = plain_controller("ur5", "tool0", "pose")
    err = ctrl.task_error_at(q, pin.SE3(pose.rotation.copy(), pose.translation - offset))
    np.testing.assert_allclose(err, np.concatenate([offset, np.zeros(3)]), atol=1e-12)
    pos = plain_controller("ur5", "tool0", "position")
    np.testing.assert_allclose(pos.task_error_at(q, pose.translation - offset), offset, atol=1e-12)
    xz = plain_controller("ur5", "tool0", "position", axes=XZ)
    np.testing.assert_allclose(
        xz.task_error_at(q, (pose.translation - offset)[[0, 2]]), offset[[0, 2]], atol=1e-12
    )


def test_pose_error_rate_is_twist_difference(ur5_state):
    """At zero error, d/dt x̃ along q ⊕ t v equals the controller's ẋ̃ = J q̇ − ẋ_d (ẋ_d = 0)."""
    robot, q, pose = ur5_state
    rng = np.random.default_rng(32)
    v = rng.standard_normal(6)
    ctrl = plain_controller("ur5", "tool0", "pose")
    h = 1e-6
    plus = ctrl.task_error_at(pin.integrate(robot.model, q, h * v), pose)
    minus = ctrl.task_error_at(pin.integrate(robot.model, q, -h * v), pose)
    fd = (plus - minus) / (2.0 * h)
    np.testing.assert_allclose(fd, frame_jacobian(robot, q, robot.frame_id("tool0")) @ v, atol=1e-7)


# --- 5. inputs -------------------------------------------------------------------------------
def _snapshot(ctrl):
    return {
        "eta": ctrl.eta,
        "s": ctrl.s,
        "sigma": ctrl.sigma,
        "task_error": ctrl.task_error,
        "v_r": ctrl.v_r,
        "a_r": ctrl.a_r,
    }


def _step_outputs(ctrl, *args):
    ctrl.reset()
    tau = ctrl.step(*args)
    return tau, ctrl.task_error, ctrl.s, ctrl.eta


def _assert_same(a, b):
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_pose_mode_accepts_se3_and_homogeneous_matrix(ur5_state):
    _, q, pose = ur5_state
    rng = np.random.default_rng(41)
    ctrl = plain_controller("ur5", "tool0", "pose")
    target = pin.SE3(rodrigues([0.02, 0.01, -0.03]) @ pose.rotation, pose.translation + 0.01)
    v, xd, xdd = rng.standard_normal((3, 6))
    with_se3 = _step_outputs(ctrl, q, v, target, xd, xdd, 1e-3)
    with_mat = _step_outputs(ctrl, q, v, np.array(target.homogeneous), xd, xdd, 1e-3)
    with_list = _step_outputs(ctrl, q, v, np.array(target.homogeneous).tolist(), xd, xdd, 1e-3)
    _assert_same(with_se3, with_mat)
    _assert_same(with_se3, with_list)
    assert np.linalg.norm(with_se3[1]) > 0.01


def test_position_mode_accepts_point_pose_and_twist(ur5_state):
    _, q, pose = ur5_state
    rng = np.random.default_rng(42)
    ctrl = plain_controller("ur5", "tool0", "position")
    p_d = pose.translation + np.array([0.01, -0.02, 0.005])
    v = rng.standard_normal(6)
    twist, acc = rng.standard_normal((2, 6))
    ref = _step_outputs(ctrl, q, v, p_d, twist[:3], acc[:3], 1e-3)
    target = pin.SE3(rodrigues([0.3, 0.2, 0.1]), p_d)  # the rotation is ignored
    _assert_same(ref, _step_outputs(ctrl, q, v, target, twist[:3], acc[:3], 1e-3))
    _assert_same(ref, _step_outputs(ctrl, q, v, target.homogeneous, twist, acc, 1e-3))
    _assert_same(ref, _step_outputs(ctrl, q, v, p_d, twist, acc, 1e-3))
    np.testing.assert_allclose(ref[1], pose.translation - p_d, atol=1e-12)


def test_position_mode_axes_xz_accepts_2_and_3_vectors():
    robot = cached_robot("su_leung_2link")
    rng = np.random.default_rng(43)
    ctrl = plain_controller("su_leung_2link", "tip", "position", axes=XZ)
    assert ctrl.task_dim == 2 and not ctrl.redundant
    q = robot.home()
    v = rng.standard_normal(2)
    p3 = frame_pose(robot, q, "tip").translation + np.array([0.02, 0.5, -0.01])  # y ignored
    twist, acc = rng.standard_normal((2, 6))
    ref = _step_outputs(ctrl, q, v, p3[[0, 2]], twist[[0, 2]], acc[[0, 2]], 1e-3)
    _assert_same(ref, _step_outputs(ctrl, q, v, p3, twist[:3], acc[:3], 1e-3))
    _assert_same(ref, _step_outputs(ctrl, q, v, p3, twist, acc, 1e-3))
    _assert_same(ref, _step_outputs(ctrl, q, v, pin.SE3(np.eye(3), p3), twist, acc, 1e-3))
    np.testing.assert_allclose(ref[1], [-0.02, 0.01], atol=1e-12)


def test_unknown_frame_lists_frames():
    with pytest.raises(InputError, match="tool0") as info:
        plain_controller("ur5", "no_such_frame", "pose")
    assert "no_such_frame" in str(info.value)


def _bad_rotation(scale=1.1, reflect=False):
    mat = np.eye(4)
    mat[:3, :3] *= scale
    if reflect:
        mat[2, 2] = -1.0
    return mat


@pytest.mark.parametrize(
    ("index", "value"),
    [
        (0, np.zeros(5)),
        (0, np.full(6, np.nan)),
        (1, np.zeros(7)),
        (1, np.array([0, 0, np.inf, 0, 0, 0])),
        (2, np.eye(3)),
        (2, np.zeros(3)),
        (2, "pose"),
        (2, np.full((4, 4), np.nan)),
        (2, _bad_rotation(1.1)),
        (2, _bad_rotation(1.0, reflect=True)),
        (3, np.zeros(3)),
        (3, np.array([0, 0, 0, np.nan, 0, 0])),
        (4, np.zeros(5)),
        (4, np.full(6, np.inf)),
        (5, 0.0),
        (5, -1e-3),
        (5, math.nan),
        (5, "1ms"),
    ],
)
def test_bad_inputs_raise_and_leave_state(ur5_state, index, value):
    _, q, pose = ur5_state
    ctrl = plain_controller(
        "ur5", "tool0", "pose", robust=RobustGains(zeta0=1.0, zeta1=1.0, sigma0=0.1, sigma1=0.2)
    )
    rng = np.random.default_rng(44)
    target = pin.SE3(pose.rotation.copy(), pose.translation + 0.01)
    args = [q, rng.standard_normal(6), target, rng.standard_normal(6), np.zeros(6), 1e-3]
    ctrl.step(*args)
    before = _snapshot(ctrl)
    assert np.any(before["s"] != 0) and np.any(before["sigma"] > 0.1)
    args[index] = value
    with pytest.raises(InputError):
        ctrl.step(*args)
    after = _snapshot(ctrl)
    for key, val in before.items():
        np.testing.assert_array_equal(after[key], val, err_msg=key)


@pytest.mark.parametrize(
    ("index", "value"),
    [
        (2, np.zeros(4)),
        (2, np.zeros(6)),  # a point is 2 or 3 numbers, not a twist
        (2, np.array([np.nan, 0.0])),
        (2, _bad_rotation(0.5)),
        (3, np.zeros(4)),
        (4, np.zeros(1)),
    ],
)
def test_bad_position_inputs_raise_and_leave_state(index, value):
    robot = cached_robot("su_leung_2link")
    ctrl = plain_controller("su_leung_2link", "tip", "position", axes=XZ)
    q = robot.home()
    args = [q, np.array([0.3, -0.2]), np.array([1.1, -1.2]), np.zeros(2), np.zeros(2), 1e-3]
    ctrl.step(*args)
    before = _snapshot(ctrl)
    args[index] = value
    with pytest.raises(InputError):
        ctrl.step(*args)
    for key, val in before.items():
        np.testing.assert_array_equal(_snapshot(ctrl)[key], val, err_msg=key)


@pytest.mark.parametrize(
    ("mode", "kwargs"),
    [
        ("orientation", {}),
        ("position", {"axes": (0, 3)}),
        ("position", {"axes": (0, 0)}),
        ("position", {"axes": ()}),
        ("position", {"axes": (-1,)}),
        ("pose", {"axes": (0, 1, 2)}),
        ("pose", {"Lambda": [1.0, 1.0, 1.0, -1.0, 1.0, 1.0]}),
        ("pose", {"Lambda": 0.0}),
        ("position", {"Lambda": [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}),
        ("position", {"Lambda": np.ones(6)}),
        ("pose", {"Kd": -1.0}),
        ("pose", {"singular_threshold": 0.0}),
        ("pose", {"max_damping": -0.1}),
        ("pose", {"posture_gain": math.nan}),
    ],
)
def test_bad_configuration_raises(mode, kwargs):
    with pytest.raises(ConfigurationError):
        plain_controller("ur5", "tool0", mode, **kwargs)


# --- 6. closed loops -------------------------------------------------------------------------
@pytest.mark.parametrize("basis", ["paper", "base"])
def test_su_leung_static_target_converges(basis):
    """Plain fixed gains; the nominal parameters from the URDF (the plant is the model).

    Without a nominal the boundary layer leaves a steady error of order φ/Λ; with it the
    closed loop M ṡ + C s = −Φ η̂ sat(Φᵀs/ε) − K_d s_φ drives s, and so x̃, to zero.
    """
    robot = cached_robot("su_leung_2link")
    reg = PaperRegressor(robot) if basis == "paper" else base_regressor("su_leung_2link")
    ctrl = CartesianSMC(
        reg,
        "tip",
        "position",
        Lambda=5.0,
        gains=LawGains(5.0, 0.2, 0.2 * np.ones(reg.n_params), 0.05, nominal="urdf"),
        task=TaskOptions(axes=XZ),
    )
    q0 = robot.home()
    start = frame_pose(robot, q0, "tip").translation[[0, 2]]
    target = start + np.array([0.03, -0.04])  # 5 cm away

    def reference(t):
        return target, np.zeros(2), np.zeros(2)

    res = simulate(robot, ctrl, reference, 2.5, control_dt=1e-3, q0=q0, progress=False)
    err = np.linalg.norm(res.x_error, axis=1)
    assert err[0] == pytest.approx(0.05, rel=1e-9)
    assert np.max(err[res.t >= 1.5]) < 1e-3
    assert err[-1] < 1e-5
    assert np.all(np.isfinite(res.u))


@pytest.fixture(scope="module")
def ur5_circle_run():
    """CartesianSMC.auto, ur5 pose mode, 10 cm circle at 0.5 Hz, unknown 1 kg payload."""
    robot = cached_robot("ur5")
    q0 = robot.home()
    path = CircleTrajectory.from_pose(frame_pose(robot, q0, "tool0"), 0.05, 0.5, plane="xy")
    ctrl = CartesianSMC.auto(base_regressor("ur5"), "tool0", "pose", 1e-3, q_ref=q0)
    plant = payload_past_last_joint(robot, 1.0)
    res = simulate(plant, ctrl, path, 2.5, control_dt=1e-3, q0=q0, progress=False)
    return res, ctrl, path, plant


def test_ur5_auto_pose_circle_with_payload_converges(ur5_circle_run):
    res, _, _, plant = ur5_circle_run
    added = pin.computeTotalMass(plant.model) - pin.computeTotalMass(cached_robot("ur5").model)
    assert added == pytest.approx(1.0)
    late = res.t >= 1.5
    pos = np.linalg.norm(res.x_error[late, :3], axis=1)
    ang = np.linalg.norm(res.x_error[late, 3:], axis=1)
    assert np.max(pos) < 1e-3
    assert np.max(ang) < math.radians(0.5)
    # the path moves 10 cm: the error is small relative to the motion
    assert np.ptp(res.x[:, 0]) > 0.05


# --- 7. singularities ------------------------------------------------------------------------
def _recording(ctrl):
    """Wrap ctrl.step to record per step: ‖q̇_r‖, ‖ẋ_r‖, damping, σ_min."""
    rows = []
    step = ctrl.step

    def wrapped(q, v, x_d, xdot_d, xddot_d, dt):
        tau = step(q, v, x_d, xdot_d, xddot_d, dt)
        xdot_r = np.asarray(xdot_d) - ctrl.Lambda @ ctrl.task_error
        rows.append(
            (np.linalg.norm(ctrl.v_r), np.linalg.norm(xdot_r), ctrl.damping, ctrl.sigma_min)
        )
        return tau

    ctrl.step = wrapped
    return rows


def _wrist_pass(wrist_start, wrist_goal):
    robot = cached_robot("ur5")
    qa, qb = robot.home(), robot.home()
    qa[4], qb[4] = wrist_start, wrist_goal
    a, b = frame_pose(robot, qa, "tool0"), frame_pose(robot, qb, "tool0")
    path = LineTrajectory.from_pose(
        a, b.translation - a.translation, 1.0, goal_rotation=b.rotation, t_start=0.2
    )
    ctrl = CartesianSMC.auto(base_regressor("ur5"), "tool0", "pose", q_ref=qa, torque_limit=None)
    rows = _recording(ctrl)
    res = simulate(robot, ctrl, path, 1.5, control_dt=1e-3, q0=qa, progress=False)
    return res, ctrl, np.array(rows)


def test_ur5_wrist_singularity_pass_keeps_torque_bounded():
    res, ctrl, rows = _wrist_pass(0.15, -0.15)  # wrist_2 = 0 aligns joints 4 and 6
    assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.q))
    assert np.min(np.abs(res.q[:, 4])) < 0.01  # the wrist went through the singularity
    norm_vr, norm_xr, damping, sigma = rows.T
    assert np.max(damping) > 0.0 and np.min(sigma) < ctrl.singular_threshold
    bound = max(1.0 / ctrl.singular_threshold, 1.0 / (2.0 * ctrl.max_damping))
    assert np.all(norm_vr <= norm_xr * bound * (1 + 1e-9) + 1e-12)
    # the goal pose is reached again after the pass
    assert np.max(np.abs(res.x_error[-1])) < 1e-3
    away, _, rows_away = _wrist_pass(-math.pi / 2 + 0.15, -math.pi / 2 - 0.15)
    assert np.max(rows_away[:, 2]) == 0.0  # never damped away from the singularity
    assert np.max(np.abs(res.u)) < 20.0 * np.max(np.abs(away.u))


@pytest.mark.parametrize(
    ("name", "frame", "mode", "axes"),
    [("ur5", "tool0", "pose", None), ("su_leung_2link", "tip", "position", XZ)],
)
def test_step_at_exact_singularity_is_finite(name, frame, mode, axes):
    robot = cached_robot(name)
    q = robot.home()
    if name == "ur5":
        q[4] = 0.0  # wrist_2: joints 4 and 6 aligned
    else:
        q[1] = 0.0  # φ = 0: the arm stretched
    fid = robot.frame_id(frame)
    J = frame_jacobian(robot, q, fid)[slice(None) if axes is None else list(axes)]
    assert np.linalg.svd(J, compute_uv=False)[-1] < 1e-12
    ctrl = plain_controller(name, frame, mode, axes=axes)
    rng = np.random.default_rng(51)
    pose = frame_placement(robot, q, fid)
    k = ctrl.task_dim
    x_d = pose if mode == "pose" else pose.translation[list(axes)] + 0.01
    tau = ctrl.step(
        q, rng.standard_normal(robot.nv), x_d, rng.standard_normal(k), np.zeros(k), 1e-3
    )
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(ctrl.v_r))
    assert ctrl.sigma_min < 1e-9
    assert ctrl.damping == pytest.approx(ctrl.max_damping, rel=1e-9)


def _su_leung_at_sigma(target_sigma):
    """q = (−1.2, φ) with σ_min of the x–z Jacobian equal to target_sigma (bisection on φ)."""
    robot = cached_robot("su_leung_2link")
    fid = robot.frame_id("tip")

    def sigma_min(phi):
        return np.linalg.svd(frame_jacobian(robot, np.array([-1.2, phi]), fid)[[0, 2]])[1][-1]

    lo, hi = 0.0, 0.2
    assert sigma_min(hi) > target_sigma
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sigma_min(mid) < target_sigma else (lo, mid)
    q = np.array([-1.2, 0.5 * (lo + hi)])
    return robot, q, frame_jacobian(robot, q, fid)[[0, 2]]


def test_damped_inverse_formula_near_singularity():
    """J⁺ = V diag(σ/(σ² + λ²)) Uᵀ, λ² = λ_max² (1 − (σ_min/ε)²) when σ_min < ε."""
    eps, lam_max = 0.05, 0.03
    robot, q, J = _su_leung_at_sigma(0.02)
    ctrl = plain_controller(
        "su_leung_2link",
        "tip",
        "position",
        axes=XZ,
        Lambda=[2.0, 3.0],
        singular_threshold=eps,
        max_damping=lam_max,
    )
    u_, sv, vt = np.linalg.svd(J)
    damping_sq = lam_max**2 * (1.0 - (sv[-1] / eps) ** 2)
    pinv = vt.T @ np.diag(sv / (sv**2 + damping_sq)) @ u_.T
    p = frame_pose(robot, q, "tip").translation[[0, 2]]
    p_d, xdot_d = p - np.array([0.004, 0.003]), np.array([0.1, -0.2])
    ctrl.step(q, np.zeros(2), p_d, xdot_d, np.zeros(2), 1e-3)
    assert ctrl.sigma_min == pytest.approx(0.02, rel=1e-6)
    assert ctrl.damping == pytest.approx(math.sqrt(damping_sq), rel=1e-9)
    np.testing.assert_allclose(ctrl.v_r, pinv @ (xdot_d - np.diag([2.0, 3.0]) @ (p - p_d)))


def test_damped_inverse_gain_bound_holds_for_small_max_damping():
    eps, lam_max = 0.02, 0.01
    worst_sigma = lam_max / math.sqrt(1.0 - (lam_max / eps) ** 2)  # argmax of σ/(σ² + λ²)
    robot, q, J = _su_leung_at_sigma(worst_sigma)
    ctrl = plain_controller(
        "su_leung_2link",
        "tip",
        "position",
        axes=XZ,
        singular_threshold=eps,
        max_damping=lam_max,
    )
    u_min = np.linalg.svd(J)[0][:, -1]
    xdot_d = 0.01 * u_min
    p = frame_pose(robot, q, "tip").translation[[0, 2]]
    ctrl.step(q, np.zeros(2), p, xdot_d, np.zeros(2), 1e-3)
    assert ctrl.sigma_min == pytest.approx(worst_sigma, rel=1e-6)
    gain = np.linalg.norm(ctrl.v_r) / np.linalg.norm(xdot_d)
    # the closed-form peak of σ/(σ² + λ²(σ)) for λ_max < ε/√2 is reached, and is the bound
    peak = 1.0 / (2.0 * lam_max * math.sqrt(1.0 - (lam_max / eps) ** 2))
    assert gain == pytest.approx(peak, rel=1e-6)
    assert ctrl.task.inverse_gain_bound() == pytest.approx(peak, rel=1e-12)
    assert gain > max(1.0 / eps, 1.0 / (2.0 * lam_max))  # the bound first documented was wrong


# --- 8. redundant posture ----------------------------------------------------------------
def _panda_circle(**overrides):
    robot = cached_robot("panda")
    q0 = robot.home()
    frame = robot.end_effector_frame
    path = CircleTrajectory.from_pose(frame_pose(robot, q0, frame), 0.05, 0.5)
    ctrl = CartesianSMC.auto(base_regressor("panda"), frame, "pose", q_ref=q0, **overrides)
    res = simulate(robot, ctrl, path, 4.5, control_dt=1e-3, q0=q0, progress=False)
    fid = robot.frame_id(frame)
    null_err = []
    for q in res.q[::100]:
        J = frame_jacobian(robot, q, fid)
        null = np.eye(robot.nv) - np.linalg.pinv(J) @ J
        null_err.append(np.linalg.norm(null @ pin.difference(robot.model, q0, q)))
    return res, ctrl, np.array(null_err)


def test_panda_posture_holds_in_null_space():
    res, ctrl, null_err = _panda_circle()
    np.testing.assert_array_equal(ctrl.posture, cached_robot("panda").home())
    assert np.max(np.linalg.norm(res.x_error[res.t >= 1.5, :3], axis=1)) < 1e-3
    drift = periodic_drift(res, 2.0)
    assert drift < 1e-2
    assert np.max(null_err) < 0.05
    # contrast: a negligible posture gain lets the null space wander
    res_weak, _, null_weak = _panda_circle(posture_gain=1e-6)
    assert periodic_drift(res_weak, 2.0) > 3.0 * drift
    assert null_weak[-1] > 3.0 * np.max(null_err)


# --- 9. auto -------------------------------------------------------------------------------
def test_auto_gains_follow_control_period():
    reg = base_regressor("ur5")
    ctrl = CartesianSMC.auto(reg, "tool0", "pose", 1e-2)
    np.testing.assert_allclose(ctrl.Lambda, 10.0 * np.eye(6))  # min(100, 0.1 / dt)
    assert ctrl.posture_gain == pytest.approx(0.5)  # min(5, 0.005 / dt)
    assert ctrl.law.inertia_scaled
    np.testing.assert_allclose(ctrl.law.Kd_relative, 50.0 * np.eye(6))  # min(500, 0.5 / dt)
    np.testing.assert_allclose(ctrl.law.torque_limit, cached_robot("ur5").effort_limit)
    fast = CartesianSMC.auto(reg, "tool0", "position", 1e-4)
    np.testing.assert_allclose(fast.Lambda, 100.0 * np.eye(3))
    assert fast.posture_gain == pytest.approx(5.0)


def test_auto_overrides_win_and_unknown_override_raises():
    reg = base_regressor("ur5")
    ctrl = CartesianSMC.auto(
        reg,
        "tool0",
        "position",
        Lambda=3.0,
        posture_gain=2.0,
        torque_limit=None,
        boundary_layer=0.1,
        Gamma=0.25,
        axes=XZ,
    )
    np.testing.assert_allclose(ctrl.Lambda, 3.0 * np.eye(2))
    assert ctrl.posture_gain == 2.0 and ctrl.law.torque_limit is None and ctrl.task_dim == 2
    np.testing.assert_allclose(ctrl.law.boundary_layer, 0.1)
    np.testing.assert_allclose(ctrl.law.Gamma, 0.25)
    with pytest.raises(ConfigurationError, match="not_a_gain"):
        CartesianSMC.auto(reg, "tool0", "pose", not_a_gain=1.0)


def test_auto_accepts_robot():
    robot = cached_robot("ur5")
    from_robot = CartesianSMC.auto(robot, "tool0", "pose")
    from_reg = CartesianSMC.auto(base_regressor("ur5"), "tool0", "pose")
    assert isinstance(from_robot.regressor, SlotineLiRegressor)
    assert from_robot.regressor.basis == "base"
    assert from_robot.regressor.n_params == from_reg.regressor.n_params
    np.testing.assert_allclose(from_robot.law.Gamma, from_reg.law.Gamma)
    np.testing.assert_allclose(from_robot.eta, from_reg.eta)


# --- 10. simulator integration and metrics -------------------------------------------------
def test_cartesian_result_fields_are_true_task_state(ur5_circle_run, tmp_path):
    res, _, path, _ = ur5_circle_run
    robot = cached_robot("ur5")
    n = len(res.t)
    assert res.x.shape == (n, 3) and res.x_error.shape == (n, 6)
    fid = robot.frame_id("tool0")
    for k in (0, n // 3, n - 1):
        pose = frame_placement(robot, res.q[k], fid)
        ref = path(res.t[k]).pose
        np.testing.assert_allclose(res.x[k], pose.translation, atol=1e-12)
        expected = np.concatenate(
            [pose.translation - ref.translation, pin.log3(pose.rotation @ ref.rotation.T)]
        )
        np.testing.assert_allclose(res.x_error[k], expected, atol=1e-12)
    for key in ("q_d", "v_d", "q_error"):
        assert np.all(np.isnan(getattr(res, key))), key
    loaded = SimulationResult.load(res.save(tmp_path / "cartesian"))
    for key in ("t", "q", "u", "x", "x_error", "q_d", "v_d", "q_error", "eta"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(res, key), err_msg=key)
    assert loaded.info == res.info


def test_recorded_task_error_uses_true_state_not_measurement():
    robot = cached_robot("su_leung_2link")
    ctrl = plain_controller("su_leung_2link", "tip", "position", axes=XZ, boundary_layer=0.05)
    measured = []
    step = ctrl.step

    def wrapped(*args):
        tau = step(*args)
        measured.append(ctrl.task_error)
        return tau

    ctrl.step = wrapped
    q0 = robot.home()
    target = frame_pose(robot, q0, "tip").translation[[0, 2]] + 0.01

    def reference(t):
        return target, np.zeros(2), np.zeros(2)

    res = simulate(
        robot,
        ctrl,
        reference,
        0.05,
        q0=q0,
        noise=MeasurementNoise(q_std=1e-3, v_std=1e-2),
        seed=3,
        progress=False,
    )
    fid = robot.frame_id("tip")
    true = np.array([frame_placement(robot, q, fid).translation[[0, 2]] - target for q in res.q])
    np.testing.assert_allclose(res.x_error, true, atol=1e-12)
    gap = np.abs(np.array(measured) - true)
    assert np.max(gap) > 1e-4  # the controller saw noisy measurements


def _hand_result(t, x_error, u, eta):
    n = len(t)
    nan = np.full((n, u.shape[1]), np.nan)
    return SimulationResult(
        t=t,
        q=np.zeros((n, u.shape[1])),
        v=np.zeros((n, u.shape[1])),
        q_d=nan,
        v_d=nan,
        q_error=nan,
        u=u,
        s=np.zeros_like(u),
        eta=eta,
        sigma=np.zeros((n, 2)),
        control_dt=float(t[1] - t[0]),
        plant_dt=float(t[1] - t[0]) / 10,
        x=np.zeros((n, 3)),
        x_error=x_error,
    )


def test_task_metrics_closed_forms():
    t = np.arange(5) * 0.1
    pos = 1e-3 * np.array([[3, 4, 0], [0, 0, 0], [0, 0, 5], [6, 8, 0], [0, 0, 1]], dtype=float)
    rot = np.array([[0, 0, 0.1], [0.06, 0.08, 0], [0, 0, 0], [0, 0, -0.2], [0, 0, 0]])
    u = np.column_stack([2.0 * t, [0.0, 1.0, 0.0, 1.0, 0.0]])
    eta = np.column_stack([t, 3 * t])
    res = _hand_result(t, np.hstack([pos, rot]), u, eta)
    m = task_metrics(res)
    assert m.position_rms == pytest.approx(1e-3 * math.sqrt((25 + 0 + 25 + 100 + 1) / 5))
    assert m.position_max == pytest.approx(10e-3)
    assert m.orientation_rms == pytest.approx(math.sqrt((0.01 + 0.01 + 0 + 0.04 + 0) / 5))
    assert m.orientation_max == pytest.approx(0.2)
    np.testing.assert_allclose(m.max_abs_torque, [0.8, 1.0])
    np.testing.assert_allclose(m.torque_variation_per_s, [2.0, 4.0 / 0.4])
    np.testing.assert_allclose(m.eta_final, [0.4, 1.2])
    late = task_metrics(res, t_start=0.2)
    assert late.window == (0.2, pytest.approx(0.4))
    assert late.position_rms == pytest.approx(1e-3 * math.sqrt((25 + 100 + 1) / 3))
    assert late.orientation_max == pytest.approx(0.2)
    np.testing.assert_allclose(late.torque_variation_per_s, [2.0, 2.0 / 0.2])
    np.testing.assert_allclose(late.max_abs_torque, [0.8, 1.0])  # over the whole run
    # position mode: the columns are position axes, no orientation
    planar = task_metrics(_hand_result(t, pos[:, [0, 2]], u, eta))
    assert planar.position_max == pytest.approx(6e-3)
    assert planar.position_rms == pytest.approx(1e-3 * math.sqrt((9 + 0 + 25 + 36 + 1) / 5))
    assert math.isnan(planar.orientation_rms) and math.isnan(planar.orientation_max)
    with pytest.raises(InputError, match="two samples"):
        task_metrics(res, t_start=0.35)
    with pytest.raises(InputError, match="Cartesian"):
        task_metrics(_hand_result(t, np.zeros((5, 0)), u, eta))


def test_periodic_drift_of_synthetic_motions():
    dt, period = 0.01, 0.5
    t = np.arange(151) * dt  # three periods
    wave = np.column_stack([np.sin(2 * math.pi * t / period), 0.3 * np.cos(4 * math.pi * t)])
    zeros = np.zeros((len(t), 2))
    periodic = dataclasses.replace(_hand_result(t, zeros, zeros, zeros), q=wave)
    assert periodic_drift(periodic, period) < 1e-12
    slope = np.array([0.02, -0.05])
    drifting = dataclasses.replace(periodic, q=wave + np.outer(t, slope))
    assert periodic_drift(drifting, period) == pytest.approx(0.05 * period, rel=1e-9)
    short = dataclasses.replace(periodic, t=t[:100], q=wave[:100])
    with pytest.raises(InputError, match="two periods"):
        periodic_drift(short, period)


def test_posture_on_continuous_joints_and_rejected_step_keeps_it():
    """Off vector spaces the posture error is `pin.difference(q_p, q)`; a rejected step leaves
    it as it was (it is computed before the checks, written after them)."""
    robot = cached_robot("double_pendulum_continuous")
    frame = robot.end_effector_frame
    q_p = robot.configuration([3.0, -2.9])
    ctrl = CartesianSMC(
        SlotineLiRegressor(robot), frame, "position", Lambda=3.0, gains=LawGains(2.0, 0.1, 0.1),
        task=TaskOptions(axes=(0,), posture=q_p),
    )  # fmt: skip
    assert ctrl.redundant
    q = robot.configuration([-3.0, 2.8])  # across ±π from the posture
    x_d = frame_pose(robot, q, frame).translation[[0]]
    ctrl.step(q, np.zeros(2), x_d, np.zeros(1), np.zeros(1), 1e-3)
    expected = pin.difference(robot.model, q_p, q)
    np.testing.assert_allclose(ctrl.posture_error, expected, atol=1e-12)
    assert np.all(np.abs(expected) < math.pi)
    bad = q.copy()
    bad[0] = np.nan
    with pytest.raises(InputError, match="q must be finite"):
        ctrl.step(bad, np.zeros(2), x_d, np.zeros(1), np.zeros(1), 1e-3)
    np.testing.assert_allclose(ctrl.posture_error, expected, atol=1e-12)
