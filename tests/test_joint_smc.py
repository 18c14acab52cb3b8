"""Tests of JointSMC: the law by hand, error conventions, gains, Lyapunov decrease, convergence."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import (
    ConfigurationError,
    InputError,
    PaperRegressor,
    SlotineLiRegressor,
)
from smc_pin.controllers import DriveSpec, JointSMC, LawOptions, LayerSpec, RobustGains
from smc_pin.simulation import (
    Friction,
    chattering_index,
    simulate,
    sinusoidal_disturbance,
)
from smc_pin.trajectories import PaperTrajectory, SinusoidTrajectory

from .conftest import cached_robot

# --- the paper's Sec. V example (see /work/shared/seed/NOTES.md) --------------------------
ALPHA = np.array([1.0, 0.32, 0.4])  # ((m1+m2) r1², m2 r2², m2 r1 r2)
E_PAPER = 9.81 / 1.0  # e = g / r1
LAMBDA, KD = 4.0, 8.0
GAMMA = np.array([0.2, 0.15, 0.1])
ETA0 = np.array([0.8, 0.2, 0.2])
Q_START = np.radians([80.0, 70.0])
PHI_LAYER = 0.05
DT_FINE = 1e-4  # control_dt = plant_dt of the closed-loop runs


def _paper_arm():
    return cached_robot("su_leung_2link")


def _paper_controller(**kwargs):
    gains = {"Lambda": LAMBDA, "Kd": KD, "Gamma": GAMMA, "eta0": ETA0}
    gains.update(kwargs)
    return JointSMC(PaperRegressor(_paper_arm()), **gains)


def _paper_phi(q, v, v_r, a_r):
    """Sec. V's Φ (with the erratum Φ_11 = q̈_1r + e cos θ), written out by hand."""
    th, ph = q
    thd, phd = v
    v1, v2 = v_r
    a1, a2 = a_r
    e = E_PAPER
    c12 = e * math.cos(th + ph)
    return np.array(
        [
            [
                a1 + e * math.cos(th),
                a1 + a2,
                (2 * a1 + a2) * math.cos(ph) - (phd * v1 + (thd + phd) * v2) * math.sin(ph) + c12,
            ],
            [0.0, a1 + a2, thd * v1 * math.sin(ph) + a1 * math.cos(ph) + c12],
        ]
    )


def _full_inertia(robot, q):
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def _random_paper_state(rng):
    q = rng.uniform(-math.pi, math.pi, 2)
    q_d = rng.uniform(-math.pi, math.pi, 2)
    v, v_d, a_d = rng.standard_normal((3, 2)) * 2.0
    return q, v, q_d, v_d, a_d


def _as_matrix(gain, n):
    arr = np.asarray(gain, dtype=float)
    if arr.ndim == 0:
        return float(arr) * np.eye(n)
    if arr.ndim == 1:
        return np.diag(arr)
    return arr


def _hand_kinematics(q, v, q_d, v_d, a_d, Lam):
    """q̃, s, q̇_r, q̈_r of eqs. (4) and (6) on revolute joints (q̃ = q − q_d)."""
    q_err = q - q_d
    v_err = v - v_d
    s = v_err + Lam @ q_err
    v_r = v_d - Lam @ q_err
    a_r = a_d - Lam @ v_err
    return q_err, s, v_r, a_r


def _snapshot(ctrl):
    return {
        "eta": ctrl.eta,
        "sigma": ctrl.sigma,
        "s": ctrl.s,
        "q_error": ctrl.q_error,
        "Phi_T_s": ctrl.Phi_T_s,
    }


# --- 1. zero tracking error --------------------------------------------------------------
LAWS = {
    "plain": {},
    "boundary_layer": {"boundary_layer": 0.05},
    "robust": {"robust": RobustGains(zeta0=5.0, zeta1=3.0, sigma0=0.7, sigma1=0.4)},
}


def _zero_error_setup(name):
    robot = cached_robot(name)
    if name == "su_leung_2link":
        return robot, PaperRegressor(robot), GAMMA, ETA0
    reg = SlotineLiRegressor(robot)
    return robot, reg, 0.1, np.linspace(0.1, 0.5, reg.n_params)


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("name", ["su_leung_2link", "double_pendulum_continuous"])
def test_zero_tracking_error_gives_zero_s_and_no_adaptation(name, law):
    robot, reg, gamma, eta0 = _zero_error_setup(name)
    ctrl = JointSMC(reg, Lambda=LAMBDA, Kd=KD, Gamma=gamma, eta0=eta0, **LAWS[law])
    sigma0 = ctrl.sigma.copy()
    rng = np.random.default_rng(7)
    for _ in range(3):
        q_d = robot.configuration(rng.uniform(-math.pi, math.pi, robot.nv))
        v_d, a_d = rng.standard_normal((2, robot.nv))
        u = ctrl.step(q_d.copy(), v_d.copy(), q_d, v_d, a_d, 1e-3)
        np.testing.assert_allclose(ctrl.q_error, 0.0, atol=1e-14)
        np.testing.assert_allclose(ctrl.s, 0.0, atol=1e-13)
        np.testing.assert_allclose(ctrl.Phi_T_s, 0.0, atol=1e-12)
        # α₀ = 0 and s = 0: no torque at all from the paper's law
        np.testing.assert_allclose(u, 0.0, atol=1e-12)
    np.testing.assert_allclose(ctrl.eta, eta0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ctrl.sigma, sigma0, rtol=0, atol=1e-14)
    if law == "robust":
        assert np.all(ctrl.sigma == [0.7, 0.4])


@pytest.mark.parametrize("name", ["su_leung_2link", "double_pendulum_continuous"])
def test_zero_error_with_nominal_is_computed_torque(name):
    """With α₀ from the URDF and s = 0, u = Φ α = M q̈_d + C q̇_d + g (RNEA)."""
    robot, reg, gamma, eta0 = _zero_error_setup(name)
    ctrl = JointSMC(reg, Lambda=LAMBDA, Kd=KD, Gamma=gamma, eta0=eta0, nominal="urdf")
    rng = np.random.default_rng(8)
    data = robot.model.createData()
    for _ in range(3):
        q_d = robot.configuration(rng.uniform(-math.pi, math.pi, robot.nv))
        v_d, a_d = rng.standard_normal((2, robot.nv))
        u = ctrl.step(q_d, v_d, q_d, v_d, a_d, 1e-3)
        np.testing.assert_allclose(u, pin.rnea(robot.model, data, q_d, v_d, a_d), atol=1e-10)
    np.testing.assert_allclose(ctrl.eta, eta0, atol=1e-14)


# --- 2. one step by hand -------------------------------------------------------------------
GAIN_SETS = {
    "paper": (LAMBDA, KD),
    "matrix": (np.array([[4.0, 1.0], [1.0, 3.0]]), np.array([[8.0, 2.0], [2.0, 5.0]])),
}


@pytest.mark.parametrize("gains", sorted(GAIN_SETS))
def test_paper_regressor_hand_formula_matches_dynamics(gains):
    """The hand Φ is the true dynamics: Φ α = M q̈_r + C(q, q̇) q̇_r + g (Pinocchio)."""
    robot = _paper_arm()
    rng = np.random.default_rng(11)
    data = robot.model.createData()
    Lam = _as_matrix(GAIN_SETS[gains][0], 2)
    for _ in range(5):
        q, v, q_d, v_d, a_d = _random_paper_state(rng)
        _, _, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
        M = _full_inertia(robot, q)
        C = pin.computeCoriolisMatrix(robot.model, data, q, v)
        g = pin.computeGeneralizedGravity(robot.model, data, q)
        np.testing.assert_allclose(
            _paper_phi(q, v, v_r, a_r) @ ALPHA, M @ a_r + C @ v_r + g, atol=1e-10
        )


@pytest.mark.parametrize("gains", sorted(GAIN_SETS))
def test_plain_step_by_hand(gains):
    Lambda, Kd = GAIN_SETS[gains]
    Lam, K = _as_matrix(Lambda, 2), _as_matrix(Kd, 2)
    ctrl = _paper_controller(Lambda=Lambda, Kd=Kd)
    rng = np.random.default_rng(21)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    dt = 1e-3
    u = ctrl.step(q, v, q_d, v_d, a_d, dt)

    q_err, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
    Phi = _paper_phi(q, v, v_r, a_r)
    y = Phi.T @ s
    psi = -ETA0 * np.sign(y)
    np.testing.assert_allclose(ctrl.q_error, q_err, atol=1e-14)
    np.testing.assert_allclose(ctrl.s, s, atol=1e-12)
    np.testing.assert_allclose(ctrl.Phi_T_s, y, atol=1e-10)
    np.testing.assert_allclose(u, Phi @ psi - K @ s, atol=1e-10)
    np.testing.assert_allclose(ctrl.eta, ETA0 + dt * GAMMA * np.abs(y), atol=1e-12)
    np.testing.assert_array_equal(ctrl.sigma, [0.0, 0.0])


def test_plain_adaptation_accumulates_over_steps():
    ctrl = _paper_controller()
    rng = np.random.default_rng(22)
    expected = ETA0.copy()
    for dt in (1e-3, 5e-4, 2e-3):
        q, v, q_d, v_d, a_d = _random_paper_state(rng)
        ctrl.step(q, v, q_d, v_d, a_d, dt)
        _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
        expected = expected + dt * GAMMA * np.abs(_paper_phi(q, v, v_r, a_r).T @ s)
        np.testing.assert_allclose(ctrl.eta, expected, atol=1e-12)


@pytest.mark.parametrize("scale", [1.0, 0.02, 0.004])
def test_boundary_layer_step_by_hand(scale):
    """Random states whose s is scaled down so that some y_i fall inside their layer ε_i."""
    phi = np.array([0.05, 0.08])
    ctrl = _paper_controller(boundary_layer=phi)
    rng = np.random.default_rng(31)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    Lam = LAMBDA * np.eye(2)
    # shrink s by moving v towards q̇_r: s = scale · s_random
    _, s_rand, v_r, _ = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
    v = v_r + scale * s_rand
    dt = 1e-3
    u = ctrl.step(q, v, q_d, v_d, a_d, dt)

    _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
    Phi = _paper_phi(q, v, v_r, a_r)
    s_phi = s - phi * np.clip(s / phi, -1.0, 1.0)
    eps = np.abs(Phi).T @ phi  # ε_i = Σ_j φ_j |Φ_ji|
    y = Phi.T @ s
    psi = -ETA0 * np.clip(y / eps, -1.0, 1.0)
    np.testing.assert_allclose(ctrl.s, s, atol=1e-12)
    np.testing.assert_allclose(ctrl.Phi_T_s, y, atol=1e-10)
    np.testing.assert_allclose(u, Phi @ psi - KD * s_phi, atol=1e-10)
    np.testing.assert_allclose(ctrl.eta, ETA0 + dt * GAMMA * np.abs(Phi.T @ s_phi), atol=1e-12)


def test_state_inside_boundary_layer_freezes_adaptation():
    phi = np.array([0.05, 0.08])
    ctrl = _paper_controller(boundary_layer=phi)
    rng = np.random.default_rng(32)
    Lam = LAMBDA * np.eye(2)
    for _ in range(5):
        q, v, q_d, v_d, a_d = _random_paper_state(rng)
        _, _, v_r, _ = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
        s_target = rng.uniform(-0.9, 0.9, 2) * phi  # |s_j| < φ_j
        u = ctrl.step(q, v_r + s_target, q_d, v_d, a_d, 1e-3)
        np.testing.assert_allclose(ctrl.s, s_target, atol=1e-12)
        np.testing.assert_array_equal(ctrl.eta, ETA0)
        # inside the layer the switching term is linear: ψ_i = −η̂_i y_i / ε_i, and s_φ = 0
        Phi = _paper_phi(q, v_r + s_target, v_r, a_d - Lam @ (v_r + s_target - v_d))
        y = Phi.T @ s_target
        eps = np.abs(Phi).T @ phi
        assert np.all(np.abs(y) < eps)
        np.testing.assert_allclose(u, Phi @ (-ETA0 * y / eps), atol=1e-10)


def test_robust_step_by_hand():
    robust = RobustGains(zeta0=5.0, zeta1=3.0, sigma0=0.7, sigma1=0.4)
    ctrl = _paper_controller(robust=robust)
    rng = np.random.default_rng(41)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    dt = 2e-3
    u = ctrl.step(q, v, q_d, v_d, a_d, dt)

    _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
    Phi = _paper_phi(q, v, v_r, a_r)
    y = Phi.T @ s
    expected = Phi @ (-ETA0 * np.sign(y)) - KD * s - 0.7 * s - 0.4 * np.sign(s)
    np.testing.assert_allclose(u, expected, atol=1e-10)
    np.testing.assert_allclose(ctrl.eta, ETA0 + dt * GAMMA * np.abs(y), atol=1e-12)
    norm = np.linalg.norm(s)
    np.testing.assert_allclose(
        ctrl.sigma, [0.7 + dt * 5.0 * norm**2, 0.4 + dt * 3.0 * norm], atol=1e-12
    )


def test_robust_with_boundary_layer_step_by_hand():
    phi = np.array([0.05, 0.08])
    robust = RobustGains(zeta0=5.0, zeta1=3.0, sigma0=0.7, sigma1=0.4)
    ctrl = _paper_controller(robust=robust, boundary_layer=phi)
    rng = np.random.default_rng(42)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    Lam = LAMBDA * np.eye(2)
    _, _, v_r, _ = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
    v = v_r + np.array([0.2, -0.04])  # joint 1 outside its layer, joint 2 inside
    dt = 1e-3
    u = ctrl.step(q, v, q_d, v_d, a_d, dt)

    _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, Lam)
    Phi = _paper_phi(q, v, v_r, a_r)
    sat_s = np.clip(s / phi, -1.0, 1.0)
    s_phi = s - phi * sat_s
    eps = np.abs(Phi).T @ phi
    psi = -ETA0 * np.clip(Phi.T @ s / eps, -1.0, 1.0)
    expected = Phi @ psi - KD * s_phi - 0.7 * s_phi - 0.4 * sat_s
    np.testing.assert_allclose(u, expected, atol=1e-10)
    norm = np.linalg.norm(s_phi)
    np.testing.assert_allclose(
        ctrl.sigma, [0.7 + dt * 5.0 * norm**2, 0.4 + dt * 3.0 * norm], atol=1e-12
    )


def test_nominal_urdf_step_by_hand():
    ctrl = _paper_controller(nominal="urdf")
    np.testing.assert_allclose(ctrl.regressor.parameters(), ALPHA, atol=1e-9)
    rng = np.random.default_rng(51)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    dt = 1e-3
    u = ctrl.step(q, v, q_d, v_d, a_d, dt)

    _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
    Phi = _paper_phi(q, v, v_r, a_r)
    y = Phi.T @ s
    np.testing.assert_allclose(u, Phi @ (ALPHA - ETA0 * np.sign(y)) - KD * s, atol=1e-9)
    np.testing.assert_allclose(ctrl.eta, ETA0 + dt * GAMMA * np.abs(y), atol=1e-12)


def test_explicit_nominal_vector_and_bad_nominal():
    alpha0 = np.array([0.5, 0.1, -0.2])
    ctrl = _paper_controller(nominal=alpha0)
    rng = np.random.default_rng(52)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    u = ctrl.step(q, v, q_d, v_d, a_d, 1e-3)
    _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
    Phi = _paper_phi(q, v, v_r, a_r)
    np.testing.assert_allclose(u, Phi @ (alpha0 - ETA0 * np.sign(Phi.T @ s)) - KD * s, atol=1e-10)
    with pytest.raises(ConfigurationError, match=r"\(3,\)"):
        _paper_controller(nominal=[1.0, 2.0])
    with pytest.raises(ConfigurationError, match="urdf"):
        _paper_controller(nominal="cad")


def test_torque_limit_scales_whole_vector_and_freezes_adaptation():
    limit = np.array([0.5, 0.2])
    ctrl = _paper_controller(drive=DriveSpec(torque_limit=limit))
    free = _paper_controller()
    rng = np.random.default_rng(53)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    u = ctrl.step(q, v, q_d, v_d, a_d, 1e-3)
    u_free = free.step(q, v, q_d, v_d, a_d, 1e-3)
    excess = np.max(np.abs(u_free) / limit)
    assert excess > 1.0 and ctrl.saturated
    np.testing.assert_allclose(u, u_free / excess, atol=1e-12)  # same direction, on the limit
    np.testing.assert_array_equal(ctrl.eta, ETA0)  # anti-windup
    # a small error: no saturation, the plain law and its adaptation
    _, _, v_r, _ = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
    big = _paper_controller(drive=DriveSpec(torque_limit=1e6))
    u = big.step(q, v_r + 1e-3, q_d, v_d, a_d, 1e-3)
    free = _paper_controller()
    np.testing.assert_allclose(u, free.step(q, v_r + 1e-3, q_d, v_d, a_d, 1e-3), atol=1e-12)
    assert not big.saturated
    np.testing.assert_allclose(big.eta, free.eta, atol=1e-15)


def test_inertia_scaled_kd_is_k_times_model_inertia():
    robot = _paper_arm()
    ctrl = _paper_controller(Kd=5.0, options=LawOptions(inertia_scaled=True))
    rng = np.random.default_rng(54)
    for _ in range(3):
        q, v, q_d, v_d, a_d = _random_paper_state(rng)
        u = ctrl.step(q, v, q_d, v_d, a_d, 1e-3)
        M = _full_inertia(robot, q)
        np.testing.assert_allclose(ctrl.Kd, 5.0 * M, atol=1e-12)
        _, s, v_r, a_r = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
        Phi = _paper_phi(q, v, v_r, a_r)
        expected = Phi @ (-ctrl.law.eta0 * np.sign(Phi.T @ s)) - 5.0 * M @ s
        np.testing.assert_allclose(u, expected, atol=1e-9)
        ctrl.reset()


def test_layer_bandwidth_widens_the_layer_by_hand():
    robot = _paper_arm()
    phi = np.array([0.05, 0.08])
    M_ref = _full_inertia(robot, np.array([-1.0, 0.5]))
    bandwidth = 20.0
    ctrl = _paper_controller(boundary_layer=LayerSpec(phi, bandwidth, M_ref), eta0=[5.0, 3.0, 4.0])
    L_inv = np.linalg.inv(np.linalg.cholesky(M_ref))
    rng = np.random.default_rng(55)
    widened = 0
    for _ in range(5):
        q, v, q_d, v_d, a_d = _random_paper_state(rng)
        _, _, v_r, _ = _hand_kinematics(q, v, q_d, v_d, a_d, LAMBDA * np.eye(2))
        s = rng.uniform(-0.5, 0.5, 2) * phi  # inside the layer: no adaptation
        u = ctrl.step(q, v_r + s, q_d, v_d, a_d, 1e-3)
        Phi = _paper_phi(q, v_r + s, v_r, a_d - LAMBDA * (v_r + s - v_d))
        eps = np.abs(Phi).T @ phi
        eta = np.array([5.0, 3.0, 4.0])
        W = L_inv @ Phi
        norm = np.linalg.norm((W * (eta / eps)) @ W.T)
        if norm > bandwidth:
            eps = eps * norm / bandwidth
            widened += 1
        W_gain = np.linalg.norm((W * (eta / eps)) @ W.T)
        assert W_gain <= bandwidth * (1 + 1e-9)
        np.testing.assert_allclose(u, Phi @ (-eta * np.clip(Phi.T @ s / eps, -1, 1)), atol=1e-10)
    assert widened > 0


# --- 3. error sign and continuous joints --------------------------------------------------
def _wrap(x):
    return (np.asarray(x) + math.pi) % (2.0 * math.pi) - math.pi


def test_error_sign_on_revolute_joints():
    ctrl = _paper_controller()
    q_d = np.array([0.3, -0.2])
    delta = np.array([0.1, -0.25])
    v_d = np.array([0.5, -0.5])
    ctrl.step(q_d + delta, v_d, q_d, v_d, np.zeros(2), 1e-3)
    np.testing.assert_allclose(ctrl.q_error, delta, atol=1e-15)  # q̃ = q − q_d
    np.testing.assert_allclose(ctrl.s, LAMBDA * delta, atol=1e-14)
    # bounded revolute joints are not angles on a circle: no wrap-around
    ctrl.step(np.array([3.0, -3.0]), v_d, np.array([-3.0, 3.0]), v_d, np.zeros(2), 1e-3)
    np.testing.assert_allclose(ctrl.q_error, [6.0, -6.0], atol=1e-14)


def test_error_on_continuous_joints_wraps_around_pi():
    robot = cached_robot("double_pendulum_continuous")
    assert (robot.nq, robot.nv) == (4, 2)
    ctrl = JointSMC(SlotineLiRegressor(robot), Lambda=LAMBDA, Kd=KD, Gamma=0.1, eta0=0.1)
    cases = [
        ([3.0, -2.9], [-3.0, 2.8]),  # across ±π: the short way round
        ([0.4, -1.2], [0.1, 0.3]),
        ([-3.1, 3.1], [3.1, -3.1]),
    ]
    v_d = np.array([0.2, -0.1])
    v = np.array([0.5, 0.4])
    for angles, angles_d in cases:
        q, q_d = robot.configuration(angles), robot.configuration(angles_d)
        ctrl.step(q, v, q_d, v_d, np.zeros(2), 1e-3)
        expected = _wrap(np.subtract(angles, angles_d))
        assert np.all(np.abs(expected) < math.pi)
        np.testing.assert_allclose(ctrl.q_error, expected, atol=1e-12)
        np.testing.assert_allclose(ctrl.s, v - v_d + LAMBDA * expected, atol=1e-12)
    # the first case by hand: 6.0 − 2π and −5.7 + 2π
    q, q_d = robot.configuration(cases[0][0]), robot.configuration(cases[0][1])
    ctrl.step(q, v, q_d, v_d, np.zeros(2), 1e-3)
    np.testing.assert_allclose(ctrl.q_error, [6.0 - 2 * math.pi, 2 * math.pi - 5.7], atol=1e-12)


# --- 4. gains and input checks ------------------------------------------------------------
@pytest.mark.parametrize(
    ("gain", "expected"),
    [
        (4.0, 4.0 * np.eye(2)),
        ([4.0, 2.5], np.diag([4.0, 2.5])),
        ([[4.0, 1.0], [1.0, 3.0]], np.array([[4.0, 1.0], [1.0, 3.0]])),
    ],
)
def test_gain_forms_accepted(gain, expected):
    ctrl = _paper_controller(Lambda=gain, Kd=gain)
    np.testing.assert_array_equal(ctrl.Lambda, expected)
    np.testing.assert_array_equal(ctrl.Kd, expected)


NOT_PD = [0.0, -1.0, [4.0, 0.0], [4.0, -1.0], [[1.0, 2.0], [2.0, 1.0]], [[1.0, 0.5], [0.0, 1.0]]]


@pytest.mark.parametrize("bad", NOT_PD, ids=lambda b: str(b))
@pytest.mark.parametrize("which", ["Lambda", "Kd"])
def test_non_positive_definite_gain_names_itself(which, bad):
    other = "Kd" if which == "Lambda" else "Lambda"
    with pytest.raises(ConfigurationError) as info:
        _paper_controller(**{which: bad})
    assert which in str(info.value)
    assert other not in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "shape"),
    [
        ({"Lambda": np.ones(3)}, r"\(2,\)"),
        ({"Kd": np.eye(3)}, r"\(2, 2\)"),
        ({"Gamma": [0.2, 0.1]}, r"\(3,\)"),
        ({"Gamma": np.ones((3, 1))}, r"\(3,\)"),
        ({"eta0": [0.8, 0.2, 0.2, 0.1]}, r"\(3,\)"),
        ({"boundary_layer": [0.05, 0.05, 0.05]}, r"\(2,\)"),
    ],
)
def test_wrong_gain_shapes_raise_with_expected_shape(kwargs, shape):
    name = next(iter(kwargs))
    with pytest.raises(ConfigurationError, match=shape) as info:
        _paper_controller(**kwargs)
    assert name in str(info.value)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"Gamma": [0.2, 0.0, 0.1]},
        {"Gamma": -0.1},
        {"eta0": [0.8, -0.2, 0.2]},
        {"boundary_layer": 0.0},
        {"boundary_layer": [0.05, np.nan]},
    ],
)
def test_non_positive_rates_and_layers_rejected(kwargs):
    with pytest.raises(ConfigurationError, match=next(iter(kwargs))):
        _paper_controller(**kwargs)


def test_zero_initial_bounds_allowed():
    ctrl = _paper_controller(eta0=0.0)
    np.testing.assert_array_equal(ctrl.eta, np.zeros(3))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"zeta0": 0.0, "zeta1": 1.0},
        {"zeta0": 1.0, "zeta1": -1.0},
        {"zeta0": 1, "zeta1": 1, "sigma0": -1},
    ],
)
def test_bad_robust_gains_rejected(kwargs):
    with pytest.raises(ConfigurationError):
        RobustGains(**kwargs)
    with pytest.raises(ConfigurationError):
        _paper_controller(robust=kwargs)


def test_robust_gains_from_mapping():
    ctrl = _paper_controller(robust={"zeta0": 5.0, "zeta1": 3.0, "sigma1": 0.4})
    np.testing.assert_array_equal(ctrl.sigma, [0.0, 0.4])
    with pytest.raises(ConfigurationError, match="zeta0"):
        _paper_controller(robust={"zeta": 5.0})


def _bad_inputs(robot):
    """(argument index, bad value, expected text) for `step(q, v, q_d, v_d, a_d, dt)`."""
    nq, nv = robot.nq, robot.nv
    return [
        (0, np.zeros(nq + 1), rf"\({nq},\)"),
        (1, np.zeros(nv + 1), rf"\({nv},\)"),
        (2, np.zeros((nq, 1)), rf"\({nq},\)"),
        (3, np.zeros(nv - 1), rf"\({nv},\)"),
        (4, np.zeros((1, nv)), rf"\({nv},\)"),
        (0, np.full(nq, np.nan), "finite"),
        (1, np.array([np.inf] + [0.0] * (nv - 1)), "finite"),
        (4, np.full(nv, np.nan), "finite"),
        (5, 0.0, "dt"),
        (5, -1e-3, "dt"),
        (5, np.nan, "dt"),
    ]


NAMES = ("q", "v", "q_d", "v_d", "a_d", "dt")


@pytest.mark.parametrize("name", ["su_leung_2link", "double_pendulum_continuous"])
def test_rejected_step_raises_and_changes_no_state(name):
    robot, reg, gamma, eta0 = _zero_error_setup(name)
    ctrl = JointSMC(
        reg,
        Lambda=LAMBDA,
        Kd=KD,
        Gamma=gamma,
        eta0=eta0,
        robust=RobustGains(zeta0=5.0, zeta1=3.0),
    )
    rng = np.random.default_rng(61)
    good = [
        robot.configuration(rng.uniform(-3, 3, robot.nv)),
        rng.standard_normal(robot.nv),
        robot.configuration(rng.uniform(-3, 3, robot.nv)),
        rng.standard_normal(robot.nv),
        rng.standard_normal(robot.nv),
        1e-3,
    ]
    ctrl.step(*good)
    before = _snapshot(ctrl)
    assert np.any(before["s"] != 0) and np.any(before["sigma"] != 0)
    for index, bad, text in _bad_inputs(robot):
        args = list(good)
        args[index] = bad
        with pytest.raises(InputError, match=text) as info:
            ctrl.step(*args)
        assert NAMES[index] in str(info.value)
        after = _snapshot(ctrl)
        for key, value in before.items():
            np.testing.assert_array_equal(after[key], value, err_msg=key)


def test_reset_restores_initial_estimates():
    robust = RobustGains(zeta0=5.0, zeta1=3.0, sigma0=0.7, sigma1=0.4)
    ctrl = _paper_controller(robust=robust)
    rng = np.random.default_rng(71)
    for _ in range(5):
        ctrl.step(*_random_paper_state(rng), 1e-2)
    assert np.all(ctrl.eta > ETA0) and np.all(ctrl.sigma > [0.7, 0.4])
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.eta, ETA0)
    np.testing.assert_array_equal(ctrl.sigma, [0.7, 0.4])
    np.testing.assert_array_equal(ctrl.s, np.zeros(2))
    np.testing.assert_array_equal(ctrl.q_error, np.zeros(2))
    np.testing.assert_array_equal(ctrl.Phi_T_s, np.zeros(3))
    # after a reset the same steps give the same torques as a fresh controller
    fresh = _paper_controller(robust=robust)
    state = _random_paper_state(np.random.default_rng(72))
    np.testing.assert_array_equal(ctrl.step(*state, 1e-3), fresh.step(*state, 1e-3))
    np.testing.assert_array_equal(ctrl.eta, fresh.eta)


# --- 5. Lyapunov function (12) --------------------------------------------------------------
def _lyapunov_along(result, robot, eta_true):
    """V(t_k) = ½ s_kᵀ M(q_k) s_k + ½ Σ (η − η̂(t_k))² / Γ, η̂(t_k) = eta[k−1] (η̂(0) at k=0)."""
    eta_hat = np.vstack([ETA0, result.eta[:-1]])
    data = robot.model.createData()
    V = np.empty(len(result.t))
    for k, (q, s) in enumerate(zip(result.q, result.s, strict=True)):
        M = pin.crba(robot.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        V[k] = 0.5 * s @ M @ s + 0.5 * np.sum((eta_true - eta_hat[k]) ** 2 / GAMMA)
    return V


def _paper_run(dt, duration, integrator="rk4", plant=None, **ctrl_kwargs):
    robot = _paper_arm()
    ctrl = _paper_controller(**ctrl_kwargs)
    res = simulate(
        robot if plant is None else plant,
        ctrl,
        PaperTrajectory(),
        duration,
        control_dt=dt,
        plant_dt=dt,
        integrator=integrator,
        q0=Q_START,
        progress=False,
    )
    return ctrl, res


@pytest.fixture(scope="module")
def lyapunov_runs():
    eta_true = np.abs(PaperRegressor(_paper_arm()).parameters())
    coarse = _paper_run(1e-4, 1.5)
    fine = _paper_run(1e-5, 0.2)
    return eta_true, coarse, fine


def test_lyapunov_decreases_along_closed_loop(lyapunov_runs):
    eta_true, (_, res), _ = lyapunov_runs
    np.testing.assert_allclose(eta_true, ALPHA, atol=1e-9)
    robot = _paper_arm()
    V = _lyapunov_along(res, robot, eta_true)
    dV = np.diff(V)
    # non-increasing up to the sampling error of the switching law, per step
    assert dV.max() < 3e-4 * V[0]
    # the reaching phase takes V down fast, and V ends far below where it started
    assert V.min() < 0.5 * V[0]
    assert V[-1] < 0.6 * V[0]
    assert np.all(V < V[0] + 1e-12)


def test_lyapunov_rise_after_reaching_is_a_sampling_artefact(lyapunov_runs):
    """In continuous time V̇ ≤ −sᵀK_d s (Theorem 1).

    At 1e-5 s the reaching phase obeys the discrete form of that bound and the slow rise of V
    once sliding (η̂ keeps growing on the chattering s) shrinks with the period, about 10x.
    """
    eta_true, (_, coarse), (_, fine) = lyapunov_runs
    robot = _paper_arm()
    drifts = []
    for res in (coarse, fine):
        dt = res.control_dt
        V = _lyapunov_along(res, robot, eta_true)
        drifts.append(V[round(0.2 / dt)] - V[round(0.1 / dt)])
    assert drifts[1] < 0.2 * abs(drifts[0])
    V = _lyapunov_along(fine, robot, eta_true)
    dV = np.diff(V)
    s = fine.s[:-1]
    reaching = np.linalg.norm(s, axis=1) > 0.5
    assert np.count_nonzero(reaching) > 1000
    bound = -fine.control_dt * KD * np.sum(s * s, axis=1)
    assert np.all(dV[reaching] <= 0.9 * bound[reaching])


def test_lyapunov_method_matches_formula(lyapunov_runs):
    eta_true, (ctrl, res), _ = lyapunov_runs
    robot = _paper_arm()
    M = _full_inertia(robot, res.q[-1])
    s, eta = res.s[-1], res.eta[-1]
    expected = 0.5 * s @ M @ s + 0.5 * np.sum((eta_true - eta) ** 2 / GAMMA)
    assert ctrl.lyapunov(M, eta_true) == pytest.approx(expected, rel=1e-12)


def test_lyapunov_method_uses_s_phi_with_boundary_layer():
    phi = np.array([0.05, 0.08])
    ctrl = _paper_controller(boundary_layer=phi)
    rng = np.random.default_rng(81)
    q, v, q_d, v_d, a_d = _random_paper_state(rng)
    ctrl.step(q, v, q_d, v_d, a_d, 1e-3)
    s = ctrl.s
    s_phi = s - phi * np.clip(s / phi, -1, 1)
    A = rng.standard_normal((2, 2))
    M = A @ A.T + np.eye(2)
    eta_true = np.array([1.0, 0.5, 0.25])
    expected = 0.5 * s_phi @ M @ s_phi + 0.5 * np.sum((eta_true - ctrl.eta) ** 2 / GAMMA)
    assert ctrl.lyapunov(M, eta_true) == pytest.approx(expected, rel=1e-12)
    plain = _paper_controller()
    plain.step(q, v, q_d, v_d, a_d, 1e-3)
    expected = 0.5 * s @ M @ s + 0.5 * np.sum((eta_true - plain.eta) ** 2 / GAMMA)
    assert plain.lyapunov(M, eta_true) == pytest.approx(expected, rel=1e-12)


# --- 6./7. convergence on the paper arm, boundary layer ----------------------------------------
@pytest.fixture(scope="module")
def paper_runs():
    """The paper's setup, 4 s at control_dt = plant_dt = 1e-4: without and with the layer."""
    runs = {}
    for key, layer in (("plain", None), ("layer", PHI_LAYER)):
        _, runs[key] = _paper_run(DT_FINE, 4.0, "semi_implicit_euler", boundary_layer=layer)
    return runs


def _after(result, t):
    return slice(round(t / result.control_dt), None)


def _check_converged(result, s_max=0.1):
    # the run starts 170° and 160° off
    np.testing.assert_allclose(np.degrees(result.q_error[0]), [170.0, 160.0], atol=1e-9)
    late = _after(result, 2.0)
    assert np.degrees(np.abs(result.q_error[late])).max() < 1.0
    assert np.abs(result.s[late]).max() < s_max
    assert np.abs(result.s[0]).min() > 10.0


def test_paper_setup_converges(paper_runs):
    res = paper_runs["plain"]
    _check_converged(res)
    last = _after(res, 3.0)
    assert np.degrees(np.abs(res.q_error[last])).max() < 0.2
    assert np.all(res.eta[-1] >= ETA0)


def test_paper_setup_with_load_converges():
    plant = _paper_arm().with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    ctrl, res = _paper_run(DT_FINE, 3.0, "semi_implicit_euler", plant=plant)
    assert ctrl.robot is _paper_arm()  # the controller does not know the load
    _check_converged(res)


def test_slotine_li_base_regressor_converges():
    robot = _paper_arm()
    reg = SlotineLiRegressor(robot, "base")
    ctrl = JointSMC(reg, Lambda=LAMBDA, Kd=KD, Gamma=0.15, eta0=0.3)
    res = simulate(
        robot,
        ctrl,
        PaperTrajectory(),
        3.0,
        control_dt=DT_FINE,
        plant_dt=DT_FINE,
        integrator="semi_implicit_euler",
        q0=Q_START,
        progress=False,
    )
    _check_converged(res)


def test_boundary_layer_removes_chattering_and_stops_adaptation(paper_runs):
    plain, layer = paper_runs["plain"], paper_runs["layer"]
    _check_converged(layer)
    last = _after(plain, 3.0)
    chat_plain = chattering_index(plain.t[last], plain.u[last])
    chat_layer = chattering_index(layer.t[last], layer.u[last])
    assert np.all(chat_layer * 100.0 < chat_plain)
    # s stays inside the layer over the last second, and η̂ stops growing there
    assert np.abs(layer.s[last]).max() < PHI_LAYER
    growth_plain = plain.eta[-1] - plain.eta[last][0]
    growth_layer = layer.eta[-1] - layer.eta[last][0]
    assert np.all(growth_plain > 0)
    assert np.all(growth_layer <= 0.01 * growth_plain)
    # every step whose s is inside the layer leaves η̂ exactly unchanged
    inside = np.all(np.abs(layer.s[1:]) < PHI_LAYER, axis=1)
    assert np.count_nonzero(inside) > 0.5 * len(inside)
    np.testing.assert_array_equal(layer.eta[1:][inside], layer.eta[:-1][inside])


# --- 8. robust law under friction ------------------------------------------------------------
def test_robust_law_beats_plain_under_friction():
    friction = Friction(viscous=3.0, coulomb=2.0)
    disturbance = sinusoidal_disturbance(2.0, 5.0, 2)
    rms, peak = {}, {}
    for key, robust in (("plain", None), ("robust", RobustGains(zeta0=5.0, zeta1=5.0))):
        ctrl = _paper_controller(robust=robust)
        res = simulate(
            _paper_arm(),
            ctrl,
            PaperTrajectory(),
            4.0,
            control_dt=DT_FINE,
            plant_dt=DT_FINE,
            integrator="semi_implicit_euler",
            q0=Q_START,
            friction=friction,
            disturbance=disturbance,
            progress=False,
        )
        # both have converged after 2 s; the plain law loses the sliding mode on joint 2 as
        # Coulomb friction and the disturbance outgrow its switching gain Σ η̂_i abs(Φ_2i)
        assert np.degrees(np.abs(res.q_error[_after(res, 2.0)])).max() < 2.0
        err = res.q_error[_after(res, 3.0)]
        rms[key] = float(np.sqrt(np.mean(err**2)))
        peak[key] = float(np.abs(err).max())
        if robust is not None:
            assert np.all(res.sigma[-1] > 0)
    assert rms["robust"] < 0.5 * rms["plain"]
    assert peak["robust"] < 0.5 * peak["plain"]


# --- 9. JointSMC.auto on 6/7-joint arms ---------------------------------------------------------
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_auto_gains_track_with_payload(name):
    robot = cached_robot(name)
    plant = robot.with_payload(2.0, (0.0, 0.0, 0.05), joint=robot.joint_names[-1])
    lower = np.clip(robot.lower_position_limit, -math.pi, math.pi)
    upper = np.clip(robot.upper_position_limit, -math.pi, math.pi)
    traj = SinusoidTrajectory(0.5 * (lower + upper), 0.4, 0.25, model=robot.model)
    q0 = pin.integrate(robot.model, traj(0.0).q, np.full(robot.nv, 0.1))
    ctrl = JointSMC.auto(SlotineLiRegressor(robot, "base"), 1e-3)
    res = simulate(plant, ctrl, traj, 1.5, control_dt=1e-3, q0=q0, progress=False)
    np.testing.assert_allclose(res.q_error[0], 0.1, atol=1e-12)
    assert np.all(np.isfinite(res.u))
    assert np.degrees(np.abs(res.q_error[_after(res, 1.0)])).max() < 0.5
    assert np.all(np.abs(res.u) <= robot.effort_limit * (1.0 + 1e-9))


def test_auto_overrides_and_robot_argument():
    robot = _paper_arm()
    reg = SlotineLiRegressor(robot, "base")
    ctrl = JointSMC.auto(reg, 1e-3, Lambda=5.0)
    np.testing.assert_array_equal(ctrl.Lambda, 5.0 * np.eye(2))
    default = JointSMC.auto(reg, 1e-3)
    np.testing.assert_array_equal(default.Lambda, 100.0 * np.eye(2))
    ctrl = JointSMC.auto(reg, 1e-3, eta0=0.25, Gamma=0.5)
    np.testing.assert_array_equal(ctrl.eta, np.full(reg.n_params, 0.25))
    np.testing.assert_array_equal(ctrl.law.Gamma, np.full(reg.n_params, 0.5))
    with pytest.raises(ConfigurationError, match="Lamda"):
        JointSMC.auto(reg, 1e-3, Lamda=5.0)
    from_robot = JointSMC.auto(robot, 1e-3)
    assert isinstance(from_robot.regressor, SlotineLiRegressor)
    assert from_robot.regressor.basis == "base"
    assert from_robot.regressor.n_params == reg.n_params
