"""Tests of smc_pin.simulation: integrators, zero-order hold, eq. (15), noise, errors, results."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, InputError, PaperRegressor, SimulationError
from smc_pin.controllers import JointController, JointSMC
from smc_pin.simulation import (
    INTEGRATORS,
    Friction,
    MeasurementNoise,
    SimulationResult,
    chattering_index,
    convergence_time,
    simulate,
    sinusoidal_disturbance,
    tracking_metrics,
)

from .conftest import cached_robot

HANGING = np.array([-math.pi / 2.0, 0.0])  # su_leung_2link hangs straight down here


class ZeroTorque(JointController):
    """Applies no torque; records what it is given."""

    def __init__(self, robot):
        self.robot = robot
        self.calls = []

    def step(self, q, v, q_d, v_d, a_d, dt):
        self.calls.append((np.array(q, dtype=float), np.array(v, dtype=float), float(dt)))
        return self.torque(np.asarray(q, dtype=float), np.asarray(v, dtype=float), dt)

    def torque(self, q, v, dt):
        return np.zeros(self.nv)

    def reset(self):
        self.calls.clear()


class GravityCompensation(ZeroTorque):
    def __init__(self, robot):
        super().__init__(robot)
        self._data = robot.model.createData()

    def torque(self, q, v, dt):
        return np.array(pin.computeGeneralizedGravity(self.robot.model, self._data, q))


class Damping(ZeroTorque):
    def __init__(self, robot, gain):
        super().__init__(robot)
        self.gain = np.asarray(gain, dtype=float)

    def torque(self, q, v, dt):
        return -self.gain * v


class ClockTorque(ZeroTorque):
    """Torque τ(t) of the time of the call, t = (number of earlier calls) · dt."""

    def __init__(self, robot, hold=None):
        super().__init__(robot)
        self.hold = hold  # if given, hold τ by hand over periods of `hold` seconds

    @staticmethod
    def tau(t):
        return np.array([0.3 * math.sin(7.0 * t), 0.2 * math.cos(11.0 * t)])

    def torque(self, q, v, dt):
        t = (len(self.calls) - 1) * dt
        if self.hold is not None:
            t = math.floor(t / self.hold + 1e-9) * self.hold
        return self.tau(t)


def _still(robot, q):
    q = np.asarray(q, dtype=float)
    zero = np.zeros(robot.nv)
    return lambda t: (q, zero, zero)


def _full_inertia(robot, q):
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def _energy(robot, q, v):
    data = robot.model.createData()
    kinetic = 0.5 * v @ _full_inertia(robot, q) @ v
    return kinetic + pin.computePotentialEnergy(robot.model, data, q)


def _kinetic(robot, qs, vs):
    return np.array([0.5 * v @ _full_inertia(robot, q) @ v for q, v in zip(qs, vs, strict=True)])


def _energies(robot, result):
    return np.array([_energy(robot, q, v) for q, v in zip(result.q, result.v, strict=True)])


# --- 1. free motion: energy and order of RK4 ---------------------------------------------------
@pytest.fixture(scope="module")
def free_fall_runs():
    robot = cached_robot("double_pendulum")
    q0, v0 = np.array([1.0, -0.5]), np.array([0.5, -1.0])
    runs = {}
    for integrator in INTEGRATORS:
        runs[integrator] = simulate(
            robot,
            ZeroTorque(robot),
            _still(robot, q0),
            1.0,
            control_dt=1e-2,
            plant_dt=1e-4,
            integrator=integrator,
            q0=q0,
            v0=v0,
            progress=False,
        )
    return robot, runs


def test_rk4_conserves_energy_tightly(free_fall_runs):
    robot, runs = free_fall_runs
    res = runs["rk4"]
    E = _energies(robot, res)
    kinetic_swing = np.ptp(_kinetic(robot, res.q, res.v))
    assert kinetic_swing > 0.1  # the pendulum really swings
    assert np.abs(E - E[0]).max() < 1e-9
    assert res.info["integrator"] == "rk4"


def test_semi_implicit_euler_conserves_energy_loosely(free_fall_runs):
    robot, runs = free_fall_runs
    err_rk4 = np.abs(_energies(robot, runs["rk4"]) - _energies(robot, runs["rk4"])[0]).max()
    E = _energies(robot, runs["semi_implicit_euler"])
    err = np.abs(E - E[0]).max()
    kinetic = _kinetic(robot, runs["rk4"].q, runs["rk4"].v)
    assert err < 0.05 * np.ptp(kinetic)
    assert err > 100.0 * err_rk4
    # the two integrators agree on the motion to first order in the step
    gap = np.abs(runs["semi_implicit_euler"].q - runs["rk4"].q).max()
    assert 1e-5 < gap < 5e-2


def test_semi_implicit_euler_energy_error_is_first_order():
    robot = cached_robot("double_pendulum")
    q0 = np.array([2.5, 0.3])
    errors = []
    for h in (4e-4, 2e-4):
        res = simulate(
            robot,
            ZeroTorque(robot),
            _still(robot, q0),
            0.5,
            control_dt=1e-2,
            plant_dt=h,
            integrator="semi_implicit_euler",
            q0=q0,
            progress=False,
        )
        E = _energies(robot, res)
        errors.append(np.abs(E - E[0]).max())
    assert 1.5 < errors[0] / errors[1] < 2.7


def test_rk4_converges_at_fourth_order():
    robot = cached_robot("double_pendulum")
    q0 = np.array([2.5, 0.3])
    finals = {}
    for h in (1e-3, 5e-4, 1e-3 / 16):
        res = simulate(
            robot,
            ZeroTorque(robot),
            _still(robot, q0),
            1.0,
            control_dt=0.1,
            plant_dt=h,
            integrator="rk4",
            q0=q0,
            progress=False,
        )
        assert res.plant_dt == pytest.approx(h, rel=1e-12)
        finals[h] = np.hstack([res.q, res.v])
    ref = finals[1e-3 / 16]
    e1 = np.abs(finals[1e-3] - ref).max()
    e2 = np.abs(finals[5e-4] - ref).max()
    assert e1 > 1e-9  # well above round-off
    assert 8.0 < e1 / e2 < 32.0


# --- 2. gravity compensation ----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["double_pendulum", "su_leung_2link"])
def test_gravity_compensation_holds_still(name):
    robot = cached_robot(name)
    q0 = np.array([1.0, -0.5])
    assert (
        np.abs(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)).max()
        > 1e-2
    )
    held = simulate(
        robot,
        GravityCompensation(robot),
        _still(robot, q0),
        1.0,
        control_dt=1e-3,
        progress=False,
    )
    assert np.abs(held.v).max() < 1e-9
    assert np.abs(held.q - q0).max() < 1e-9
    np.testing.assert_allclose(held.q_error, 0.0, atol=1e-9)
    free = simulate(
        robot, ZeroTorque(robot), _still(robot, q0), 1.0, control_dt=1e-3, progress=False
    )
    assert np.abs(free.q - q0).max() > 0.1


# --- 3. continuous joints -------------------------------------------------------------------------
def test_continuous_joints_match_revolute_model():
    revolute = cached_robot("double_pendulum")
    continuous = cached_robot("double_pendulum_continuous")
    assert (continuous.nq, continuous.nv) == (4, 2)
    angles0, v0 = np.array([0.3, 3.0]), np.array([0.0, 5.0])
    q0_c = continuous.configuration(angles0)
    runs = []
    for robot, q0 in ((revolute, angles0), (continuous, q0_c)):
        runs.append(
            simulate(
                robot,
                Damping(robot, 0.01),
                _still(robot, q0),
                1.0,
                control_dt=1e-3,
                plant_dt=1e-4,
                q0=q0,
                v0=v0,
                progress=False,
            )
        )
    rev, cont = runs
    assert cont.q.shape == (len(cont.t), 4)
    np.testing.assert_allclose(np.hypot(cont.q[:, 0::2], cont.q[:, 1::2]), 1.0, atol=1e-12)
    assert np.abs(rev.q[:, 1]).max() > math.pi  # joint 2 passes ±π
    angles = np.arctan2(cont.q[:, 1::2], cont.q[:, 0::2])
    gap = (rev.q - angles + math.pi) % (2.0 * math.pi) - math.pi
    assert np.abs(gap).max() < 1e-8
    np.testing.assert_allclose(cont.v, rev.v, atol=1e-8)
    np.testing.assert_allclose(cont.u, rev.u, atol=1e-8)


# --- 4. zero-order hold ---------------------------------------------------------------------------
def test_zero_order_hold_and_sample_count():
    robot = cached_robot("su_leung_2link")
    q0 = np.array([0.2, 0.4])
    duration, dt = 0.304, 1e-2
    held_ctrl = ClockTorque(robot)
    held = simulate(
        robot,
        held_ctrl,
        _still(robot, q0),
        duration,
        control_dt=dt,
        plant_dt=1e-3,
        progress=False,
    )
    n = round(duration / dt) + 1
    assert len(held.t) == n == len(held_ctrl.calls)
    np.testing.assert_allclose(held.t, np.arange(n) * dt, atol=1e-15)
    assert all(call[2] == dt for call in held_ctrl.calls)
    for k in range(n):
        np.testing.assert_allclose(held.u[k], ClockTorque.tau(k * dt), atol=1e-15)
    # the same torque held by hand and applied at every plant step: the same motion
    by_hand = simulate(
        robot,
        ClockTorque(robot, hold=dt),
        _still(robot, q0),
        duration,
        control_dt=1e-3,
        plant_dt=1e-3,
        progress=False,
    )
    np.testing.assert_allclose(by_hand.q[::10], held.q, atol=1e-12)
    np.testing.assert_allclose(by_hand.v[::10], held.v, atol=1e-12)
    # within each control period the torque applied at the plant rate is constant
    blocks = by_hand.u[:300].reshape(-1, 10, 2)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], 10, axis=1))
    # a torque that is not held (sampled every plant step) moves the arm differently
    unheld = simulate(
        robot,
        ClockTorque(robot),
        _still(robot, q0),
        duration,
        control_dt=1e-3,
        plant_dt=1e-3,
        progress=False,
    )
    assert np.abs(unheld.q[::10] - held.q).max() > 1e-5


@pytest.mark.parametrize(("duration", "dt"), [(1.0, 0.1), (0.26, 0.1), (0.5, 0.03)])
def test_number_of_samples(duration, dt):
    robot = cached_robot("su_leung_2link")
    ctrl = ZeroTorque(robot)
    res = simulate(robot, ctrl, _still(robot, HANGING), duration, control_dt=dt, progress=False)
    n = round(duration / dt) + 1
    assert len(res.t) == len(ctrl.calls) == n
    for name in ("q", "v", "q_d", "v_d", "q_error", "u", "s", "eta", "sigma"):
        assert getattr(res, name).shape[0] == n, name
    assert res.eta.shape == (n, 0)
    assert res.duration == pytest.approx((n - 1) * dt)


# --- 5. friction and disturbance enter as in eq. (15) ---------------------------------------------
def test_constant_disturbance_initial_acceleration():
    robot = cached_robot("su_leung_2link")
    d = np.array([0.3, -0.2])
    dt = 1e-3
    res = simulate(
        robot,
        ZeroTorque(robot),
        _still(robot, HANGING),
        10 * dt,
        control_dt=dt,
        plant_dt=1e-4,
        q0=HANGING,
        disturbance=lambda t: d,
        progress=False,
    )
    expected = -np.linalg.solve(_full_inertia(robot, HANGING), d)
    np.testing.assert_allclose((res.v[1] - res.v[0]) / dt, expected, rtol=1e-3)
    np.testing.assert_allclose(res.u, 0.0)


def test_disturbance_time_is_passed_and_sinusoid_formula():
    dist = sinusoidal_disturbance([2.0, -1.0], 5.0, 2)
    for t in (0.0, 0.1, 0.37, 2.0):
        np.testing.assert_allclose(dist(t), [2.0 * math.sin(5 * t), -math.sin(5 * t)], atol=1e-15)
    robot = cached_robot("su_leung_2link")
    seen = []

    def disturbance(t):
        seen.append(t)
        return np.zeros(2)

    simulate(
        robot,
        ZeroTorque(robot),
        _still(robot, HANGING),
        0.01,
        control_dt=1e-2,
        plant_dt=1e-3,
        disturbance=disturbance,
        progress=False,
    )
    # RK4 evaluates at t, t + h/2 (twice) and t + h for each of the 10 plant steps
    expected = [t + c for t in np.arange(10) * 1e-3 for c in (0.0, 5e-4, 5e-4, 1e-3)]
    np.testing.assert_allclose(seen, expected, atol=1e-15)


def test_friction_dissipates_energy_at_its_power():
    """dE/dt = −q̇ᵀ(F_v q̇ + F_c sgn q̇): integrate the power of the recorded velocities."""
    robot = cached_robot("su_leung_2link")
    fv, fc = np.array([0.3, 0.1]), np.array([0.2, 0.05])
    v0 = np.array([4.0, -2.0])
    runs = {}
    for key, friction in (("none", None), ("friction", Friction(viscous=fv, coulomb=fc))):
        runs[key] = simulate(
            robot,
            ZeroTorque(robot),
            _still(robot, HANGING),
            1.0,
            control_dt=1e-3,
            plant_dt=1e-4,
            q0=HANGING,
            v0=v0,
            friction=friction,
            progress=False,
        )
    E_free = _energies(robot, runs["none"])
    E = _energies(robot, runs["friction"])
    assert np.abs(E_free - E_free[0]).max() < 1e-9
    v = runs["friction"].v
    power = np.sum(fv * v**2 + fc * np.abs(v), axis=1)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * 1e-3)])
    assert dissipated[-1] > 0.5
    np.testing.assert_allclose(E[0] - E, dissipated, atol=1e-4 * dissipated[-1])
    # the spinning arm slows down faster with friction
    kinetic = _kinetic(robot, runs["friction"].q, v)
    assert E[-1] < E_free[-1] - 0.5
    assert np.max(kinetic[-100:]) < np.max(kinetic[:100])


def test_viscous_friction_decay_matches_linear_closed_form():
    """Without gravity and at small speed, q̈ = −M⁻¹ F_v q̇: v(t) = exp(−M⁻¹ F_v t) v(0)."""
    plant = cached_robot("su_leung_2link").copy()
    plant.model.gravity = pin.Motion.Zero()
    fv = np.diag([0.2, 0.5])
    v0 = np.array([-1e-3, 2e-3])  # small: the Coriolis terms (quadratic in v) are negligible
    runs = {}
    for key, friction in (("none", None), ("viscous", Friction(viscous=np.diag(fv)))):
        runs[key] = simulate(
            plant,
            ZeroTorque(plant),
            _still(plant, HANGING),
            0.3,
            control_dt=1e-2,
            plant_dt=1e-3,
            q0=HANGING,
            v0=v0,
            friction=friction,
            progress=False,
        )
    A = -np.linalg.solve(_full_inertia(plant, HANGING), fv)
    w, V = np.linalg.eig(A)
    assert np.all(w.real < 0)
    res = runs["viscous"]
    for k in (10, 20, 30):
        t = res.t[k]
        expected = np.real(V @ np.diag(np.exp(w * t)) @ np.linalg.solve(V, v0))
        np.testing.assert_allclose(res.v[k], expected, rtol=0, atol=1e-3 * np.abs(v0).max())
    # without friction the free arm keeps spinning: its kinetic energy is constant
    kinetic = {key: _kinetic(plant, r.q, r.v) for key, r in runs.items()}
    np.testing.assert_allclose(kinetic["none"], kinetic["none"][0], rtol=1e-9)
    assert kinetic["viscous"][-1] < 0.5 * kinetic["none"][-1]


# --- 6. measurement noise -------------------------------------------------------------------------
def _noisy_run(seed, noise):
    robot = cached_robot("su_leung_2link")
    ctrl = ZeroTorque(robot)
    res = simulate(
        robot,
        ctrl,
        _still(robot, HANGING),
        2.0,
        control_dt=1e-3,
        plant_dt=1e-3,
        integrator="semi_implicit_euler",
        q0=np.array([-1.2, 0.4]),
        noise=noise,
        seed=seed,
        progress=False,
    )
    q_meas = np.array([c[0] for c in ctrl.calls])
    v_meas = np.array([c[1] for c in ctrl.calls])
    return res, q_meas, v_meas


def test_measurement_noise_statistics_and_seed():
    q_std, v_std = np.array([0.01, 0.02]), np.array([0.05, 0.1])
    noise = MeasurementNoise(q_std=q_std, v_std=v_std)
    res, q_meas, v_meas = _noisy_run(3, noise)
    n = len(res.t)
    dq = q_meas - res.q  # revolute joints: the tangent noise is a plain difference
    dv = v_meas - res.v
    np.testing.assert_allclose(dq.std(axis=0), q_std, rtol=0.1)
    np.testing.assert_allclose(dv.std(axis=0), v_std, rtol=0.1)
    assert np.all(np.abs(dq.mean(axis=0)) < 4 * q_std / math.sqrt(n))
    assert np.all(np.abs(dv.mean(axis=0)) < 4 * v_std / math.sqrt(n))
    assert abs(np.corrcoef(dq[:, 0], dq[:, 1])[0, 1]) < 0.1
    assert abs(np.corrcoef(dq[:-1, 0], dq[1:, 0])[0, 1]) < 0.1  # white
    # the same seed reproduces the run; another seed changes the noise but not the plant
    _, q_again, v_again = _noisy_run(3, noise)
    np.testing.assert_array_equal(q_again, q_meas)
    np.testing.assert_array_equal(v_again, v_meas)
    other, q_other, v_other = _noisy_run(4, noise)
    assert np.abs(q_other - q_meas).max() > 1e-3
    assert np.abs(v_other - v_meas).max() > 1e-3
    np.testing.assert_array_equal(other.q, res.q)  # zero torque: the plant ignores the noise
    # without noise the controller sees the plant's state exactly
    clean, q_clean, v_clean = _noisy_run(3, None)
    np.testing.assert_array_equal(q_clean, clean.q)
    np.testing.assert_array_equal(v_clean, clean.v)


def test_noise_on_continuous_joints_stays_normalized():
    robot = cached_robot("double_pendulum_continuous")
    ctrl = ZeroTorque(robot)
    q0 = robot.configuration([0.5, -2.0])
    res = simulate(
        robot,
        ctrl,
        _still(robot, q0),
        0.2,
        control_dt=1e-3,
        plant_dt=1e-3,
        noise=MeasurementNoise(q_std=0.05),
        seed=1,
        progress=False,
    )
    q_meas = np.array([c[0] for c in ctrl.calls])
    np.testing.assert_allclose(np.hypot(q_meas[:, 0::2], q_meas[:, 1::2]), 1.0, atol=1e-12)
    dq = np.array([pin.difference(robot.model, q, qm) for q, qm in zip(res.q, q_meas, strict=True)])
    np.testing.assert_allclose(dq.std(axis=0), 0.05, rtol=0.2)


# --- 7. divergence --------------------------------------------------------------------------------
class PositiveFeedback(ZeroTorque):
    def torque(self, q, v, dt):
        return np.array([0.0, 20.0 * v[1]])


def test_divergence_names_time_and_joint():
    robot = cached_robot("su_leung_2link")
    v0 = np.array([0.0, 0.1])
    with pytest.raises(SimulationError) as info:
        simulate(
            robot,
            PositiveFeedback(robot),
            _still(robot, HANGING),
            5.0,
            control_dt=1e-3,
            q0=HANGING,
            v0=v0,
            progress=False,
        )
    message = str(info.value)
    assert "'joint2'" in message
    t_stop = float(re.search(r"t = ([0-9.]+) s", message).group(1))
    assert 0.0 < t_stop < 5.0
    # the same run up to that time, with a higher limit: the speed first exceeds 1e3 rad/s then
    res = simulate(
        robot,
        PositiveFeedback(robot),
        _still(robot, HANGING),
        t_stop,
        control_dt=1e-3,
        q0=HANGING,
        v0=v0,
        max_velocity=1e9,
        progress=False,
    )
    speed = np.abs(res.v)
    assert speed[-1, 1] > 1e3
    assert np.all(speed[:-1] <= 1e3)
    assert speed[-1, 0] <= 1e3


class NaNTorque(ZeroTorque):
    def torque(self, q, v, dt):
        return np.full(self.nv, np.nan)


def test_nan_torque_is_reported_as_divergence():
    robot = cached_robot("su_leung_2link")
    with pytest.raises(SimulationError, match=r"t = 0\.0000 s.*'joint1'.*not finite"):
        simulate(
            robot,
            NaNTorque(robot),
            _still(robot, HANGING),
            1.0,
            control_dt=1e-3,
            progress=False,
        )


# --- 8. bad configuration -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"plant_dt": 3e-4}, "divide"),
        ({"plant_dt": 2e-3}, "divide"),
        ({"plant_dt": 7e-4}, "divide"),
        ({"integrator": "euler"}, "integrator"),
        ({"integrator": "RK4"}, "integrator"),
    ],
)
def test_bad_simulation_configuration(kwargs, text):
    robot = cached_robot("su_leung_2link")
    with pytest.raises(ConfigurationError, match=text):
        simulate(
            robot,
            ZeroTorque(robot),
            _still(robot, HANGING),
            0.01,
            control_dt=1e-3,
            progress=False,
            **kwargs,
        )


def test_plant_step_that_divides_the_period_is_accepted():
    robot = cached_robot("su_leung_2link")
    res = simulate(
        robot,
        ZeroTorque(robot),
        _still(robot, HANGING),
        0.01,
        control_dt=1e-3,
        plant_dt=1e-3 / 3,
        progress=False,
    )
    assert res.plant_dt == pytest.approx(1e-3 / 3, rel=1e-12)
    # by default the step comes from the plant's error tolerance: at rest, one step a period
    default = simulate(
        robot, ZeroTorque(robot), _still(robot, HANGING), 0.01, control_dt=1e-3, progress=False
    )
    assert default.plant_dt == pytest.approx(1e-3, rel=1e-12)
    euler = simulate(
        robot,
        ZeroTorque(robot),
        _still(robot, HANGING),
        0.01,
        control_dt=1e-3,
        integrator="semi_implicit_euler",
        progress=False,
    )
    assert euler.plant_dt == pytest.approx(1e-4, rel=1e-12)  # Euler: a tenth of the period


@pytest.mark.parametrize("plant_name", ["ur5", "double_pendulum_continuous"])
def test_mismatched_robot_sizes(plant_name):
    controller_robot = cached_robot("su_leung_2link")
    plant = cached_robot(plant_name)
    ctrl = JointSMC(PaperRegressor(controller_robot), 4.0, 8.0, 0.1, 0.1)
    with pytest.raises(ConfigurationError, match="differ in size"):
        simulate(plant, ctrl, _still(plant, plant.neutral()), 0.01, progress=False)


@pytest.mark.parametrize(
    "kwargs",
    [{"control_dt": 0.0}, {"control_dt": -1e-3}, {"plant_dt": -1e-4}, {"duration": 0.0}],
)
def test_non_positive_times_rejected(kwargs):
    robot = cached_robot("su_leung_2link")
    args = {"duration": 0.01, "control_dt": 1e-3} | kwargs
    with pytest.raises(InputError):
        simulate(robot, ZeroTorque(robot), _still(robot, HANGING), progress=False, **args)


# --- 9. results and metrics -----------------------------------------------------------------------
def _synthetic_result(t, q_error, u, eta=None, nq=None):
    n, nv = q_error.shape
    nq = nv if nq is None else nq
    return SimulationResult(
        t=t,
        q=np.zeros((n, nq)),
        v=np.zeros((n, nv)),
        q_d=np.zeros((n, nq)),
        v_d=np.zeros((n, nv)),
        q_error=q_error,
        u=u,
        s=np.zeros((n, nv)),
        eta=np.zeros((n, 0)) if eta is None else eta,
        sigma=np.zeros((n, 2)),
        control_dt=float(t[1] - t[0]),
        plant_dt=float(t[1] - t[0]) / 10,
    )


@pytest.mark.parametrize("controller", ["auto", "zero"])
def test_save_load_round_trip(tmp_path, controller):
    robot = cached_robot("double_pendulum_continuous")
    ctrl = JointSMC.auto(robot, 1e-3) if controller == "auto" else ZeroTorque(robot)
    q0 = robot.configuration([0.2, -0.4])
    res = simulate(
        robot,
        ctrl,
        _still(robot, q0),
        0.02,
        control_dt=1e-3,
        info={"case": "round trip", "gains": [1.0, 2.5], "nested": {"a": 1, "b": None}},
        progress=False,
    )
    assert res.info == {
        "case": "round trip",
        "gains": [1.0, 2.5],
        "nested": {"a": 1, "b": None},
        "integrator": "rk4",
        "plant": "pinocchio",
    }
    for name in ("run", "run.npz", "run.v1"):
        path = res.save(tmp_path / name)
        assert path.suffix == ".npz" and path.is_file()
        assert path.name == (name if name.endswith(".npz") else name + ".npz")
        loaded = SimulationResult.load(path)
        for field in ("t", "q", "v", "q_d", "v_d", "q_error", "u", "s", "eta", "sigma"):
            original, back = getattr(res, field), getattr(loaded, field)
            assert back.shape == original.shape and back.dtype == original.dtype, field
            np.testing.assert_array_equal(back, original, err_msg=field)
        assert loaded.control_dt == res.control_dt and loaded.plant_dt == res.plant_dt
        assert loaded.info == res.info
        json.dumps(loaded.info)
    assert res.eta.shape == (len(res.t), ctrl.eta.shape[0])
    assert np.any(res.u != 0) == (controller == "auto")


def test_tracking_metrics_on_synthetic_result():
    dt = 0.01
    t = np.arange(101) * dt
    e0 = 0.1 * np.sin(2 * math.pi * t)  # one full period over 100 samples
    e1 = np.where(t < 0.5, 0.2, -0.005)  # a step into a band of 0.01
    u = np.column_stack([3.0 * t, -2.0 * t**2])
    eta = np.column_stack([t, 2 * t])
    res = _synthetic_result(t, np.column_stack([e0, e1]), u, eta=eta)
    m = tracking_metrics(res, band=0.01)
    # Σ_{k=0}^{100} sin²(2πk/100) = 50
    np.testing.assert_allclose(
        m.rms_error, [0.1 * math.sqrt(50 / 101), math.sqrt((50 * 0.04 + 51 * 0.005**2) / 101)]
    )
    np.testing.assert_allclose(m.max_error, [0.1, 0.2])
    np.testing.assert_allclose(m.max_abs_torque, [3.0, 2.0])
    np.testing.assert_allclose(m.torque_variation_per_s, [3.0, 2.0])  # monotone: |Δu| / Δt
    np.testing.assert_array_equal(m.eta_final, [1.0, 2.0])
    assert m.window == (0.0, 1.0) and m.band == 0.01
    # |0.1 sin(2πk/100)| ≤ 0.01 for good from k* = ceil(100 − 100 asin(0.1) / 2π) = 99
    k_star = math.ceil(100 - 100 * math.asin(0.1) / (2 * math.pi))
    assert m.t_converge == pytest.approx(t[k_star]) and k_star == 99
    # on the second half: samples k = 50..100
    half = tracking_metrics(res, t_start=0.5, t_end=1.0, band=0.2)
    k = np.arange(50, 101)
    np.testing.assert_allclose(
        half.rms_error,
        [0.1 * math.sqrt(np.sum(np.sin(2 * math.pi * k / 100) ** 2) / 51), 0.005],
    )
    np.testing.assert_allclose(half.max_error, [0.1, 0.005])
    # ∫ over [0.5, 1] of |d(−2t²)/dt| = 2 (1 − 0.25), per 0.5 s
    np.testing.assert_allclose(half.torque_variation_per_s, [3.0, 1.5 / 0.5])
    assert half.t_converge == 0.0  # within 0.2 everywhere
    with pytest.raises(InputError, match="two samples"):
        tracking_metrics(res, t_start=0.995, t_end=1.0)


def test_convergence_time_closed_form():
    dt = 1e-3
    t = np.arange(3001) * dt
    tau, a, band = 0.2, 1.0, 0.01
    error = np.column_stack([a * np.exp(-t / tau), -0.5 * a * np.exp(-t / (0.5 * tau))])
    # |e0| ≤ band from t* = τ ln(a / band); the other joint gets there earlier
    t_star = tau * math.log(a / band)
    expected = math.ceil(t_star / dt) * dt
    assert convergence_time(t, error, band) == pytest.approx(expected, abs=1e-12)
    # a late excursion outside the band moves the convergence time after it
    error[2000, 1] = 2 * band
    assert convergence_time(t, error, band) == pytest.approx(t[2001])
    # never converged: outside at the end
    error[-1, 0] = -2 * band
    assert math.isinf(convergence_time(t, error, band))
    # always inside: the start time
    assert convergence_time(t + 1.0, np.zeros((3001, 2)), band) == 1.0


def test_chattering_index_of_known_signals():
    dt = 1e-3
    n = 1001
    t = np.arange(n) * dt
    amp = 2.5
    square = amp * (-1.0) ** np.arange(n)  # switches every sample: variation 2A per sample
    ramp = 4.0 * t
    sine = np.sin(2 * math.pi * 3 * t)  # three periods in 1 s: variation 4 per period
    index = chattering_index(t, np.column_stack([square, ramp, sine]))
    np.testing.assert_allclose(index[0], 2 * amp / dt)
    np.testing.assert_allclose(index[1], 4.0)
    np.testing.assert_allclose(index[2], 12.0, rtol=1e-3)
    with pytest.raises(InputError):
        chattering_index(t[:1], np.zeros((1, 2)))


def test_simulate_takes_a_checked_setup():
    from smc_pin.plants import PinocchioPlant
    from smc_pin.sensing import SensorModel
    from smc_pin.simulation import SimulationSetup
    from smc_pin.trajectories import PaperTrajectory

    robot = cached_robot("su_leung_2link")
    ctrl = JointSMC(PaperRegressor(robot), 4.0, 8.0, (0.2, 0.15, 0.1), (0.8, 0.2, 0.2), 0.05)
    q0 = np.radians([80.0, 70.0])
    kwargs = {"q0": q0, "sensor": SensorModel(position_resolution=1e-5), "progress": False}
    by_keywords = simulate(robot, ctrl, PaperTrajectory(), 0.2, **kwargs)
    setup = SimulationSetup.build(robot, ctrl, PaperTrajectory(), 0.2, **kwargs)
    assert isinstance(setup.plant, PinocchioPlant) and setup.n_steps == 200
    by_setup = simulate(setup)
    for name in ("q", "u", "u_command", "eta"):
        np.testing.assert_array_equal(getattr(by_setup, name), getattr(by_keywords, name))
    with pytest.raises(ConfigurationError, match="sensor must be a SensorModel"):
        SimulationSetup(PinocchioPlant(robot), ctrl, PaperTrajectory(), 0.2, sensor="exact")
    with pytest.raises(ConfigurationError, match="integrator"):
        SimulationSetup.build(PinocchioPlant(robot), ctrl, PaperTrajectory(), 0.2, integrator="x")
    with pytest.raises(TypeError, match="alone"):
        simulate(setup, ctrl)
