"""Sensing, actuation delay, the estimators, and `auto(sensor=...)`.

References: closed forms (the quantization grid, a k-period shift, the first-order filter's
step response), the true state of a plant integrated with the observer's own model, and the
trajectory itself for the reference lead.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import CartesianSMC, ConfigurationError, InputError, JointSMC
from smc_pin.controllers.estimator import lead_joint_reference, lead_task_reference
from smc_pin.plants import MujocoPlant, PinocchioPlant
from smc_pin.sensing import (
    MeasurementNoise,
    SensorModel,
    StateObserver,
    VelocityFilter,
    observer_gains,
)
from smc_pin.simulation import simulate, task_metrics, tracking_metrics
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

from .conftest import cached_robot

STEP = 2 * math.pi / 2**18


# --- SensorModel ----------------------------------------------------------------------------
def test_quantization_rounds_to_the_encoder_grid(rng):
    robot = cached_robot("ur5")
    sensor = SensorModel(position_resolution=STEP).make(robot, 1e-3)
    q = rng.uniform(-3, 3, robot.nq)
    qm = sensor.quantize(q)
    np.testing.assert_allclose(qm / STEP, np.round(qm / STEP), atol=1e-6)
    assert np.all(np.abs(qm - q) <= STEP / 2 + 1e-15)
    assert np.any(qm != q)
    assert np.array_equal(SensorModel().make(robot, 1e-3).quantize(q), q)


def test_continuous_joints_are_quantized_on_their_angle():
    robot = cached_robot("double_pendulum_continuous")
    sensor = SensorModel(position_resolution=0.1).make(robot, 1e-3)
    angles = np.array([0.27, -1.04])
    q = robot.configuration(angles)
    qm = sensor.quantize(q)
    got = [math.atan2(qm[1], qm[0]), math.atan2(qm[3], qm[2])]
    np.testing.assert_allclose(got, [0.3, -1.0], atol=1e-12)
    np.testing.assert_allclose(qm[0] ** 2 + qm[1] ** 2, 1.0)


def test_torque_lands_exactly_k_periods_late():
    robot = cached_robot("su_leung_2link")
    for k in (0, 1, 3):
        sensor = SensorModel(delay_periods=k).make(robot, 1e-3)
        out = [sensor.actuate(np.array([i, -i], dtype=float)) for i in range(1, 8)]
        for i, u in enumerate(out, start=1):
            expected = 0.0 if i <= k else float(i - k)
            np.testing.assert_array_equal(u, [expected, -expected])


def test_velocity_filter_has_the_first_order_step_response():
    robot = cached_robot("su_leung_2link")
    dt, fc = 1e-3, 60.0
    sensor = SensorModel(velocity_cutoff_hz=fc).make(robot, dt)
    alone = VelocityFilter(robot.nq, robot.nv, fc, dt)
    alpha = 1 - math.exp(-2 * math.pi * fc * dt)
    q = robot.neutral()
    sensor.measure(q, np.zeros(2))
    alone.update(q, np.zeros(2))
    for k in range(1, 40):
        v = sensor.measure(q, np.ones(2))[1]
        expected = 1 - (1 - alpha) ** k
        np.testing.assert_allclose(v, expected, rtol=1e-12)
        np.testing.assert_allclose(alone.update(q, np.ones(2))[1], expected, rtol=1e-12)
    # the sampled step response follows 1 − exp(−2π f_c t)
    assert abs((1 - (1 - alpha) ** 10) - (1 - math.exp(-2 * math.pi * fc * 10 * dt))) < 1e-12


def test_differenced_velocity_of_a_constant_motion():
    robot = cached_robot("ur5")
    dt = 1e-3
    v_true = np.linspace(-0.5, 0.5, robot.nv)
    exact = SensorModel(velocity="difference").make(robot, dt)
    coarse = SensorModel(position_resolution=STEP, velocity="difference").make(robot, dt)
    q0 = robot.neutral()
    got, got_coarse = [], []
    for k in range(200):
        q = q0 + k * dt * v_true
        got.append(exact.measure(q, np.zeros(robot.nv))[1])
        got_coarse.append(coarse.measure(q, np.zeros(robot.nv))[1])
    np.testing.assert_allclose(got[1:], np.tile(v_true, (199, 1)), atol=1e-9)
    # quantized: each sample is off by at most one step per period, the mean is right
    assert np.abs(np.array(got_coarse[1:]) - v_true).max() <= STEP / dt + 1e-9
    np.testing.assert_allclose(np.mean(got_coarse[1:], axis=0), v_true, atol=2 * STEP / dt / 199)


def test_noise_is_seeded():
    robot = cached_robot("ur5")
    model = SensorModel(noise=MeasurementNoise(1e-3, 1e-2))
    q, v = robot.neutral(), np.zeros(robot.nv)
    a = [model.make(robot, 1e-3, seed=3).measure(q, v) for _ in range(2)]
    np.testing.assert_array_equal(a[0][0], a[1][0])
    b = model.make(robot, 1e-3, seed=4).measure(q, v)
    assert not np.array_equal(a[0][0], b[0])


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"delay_periods": -1}, "delay_periods must be an integer >= 0"),
        ({"delay_periods": 1.5}, "delay_periods must be an integer >= 0"),
        ({"position_resolution": 0.0}, "position_resolution must be None"),
        ({"position_resolution": -1e-3}, "position_resolution must be None"),
        ({"velocity": "filtered"}, r"velocity must be one of \('measured', 'difference'\)"),
        ({"velocity_cutoff_hz": 0.0}, "velocity_cutoff_hz must be None"),
    ],
)
def test_bad_sensor_model_is_refused(kwargs, text):
    with pytest.raises(ConfigurationError, match=text):
        SensorModel(**kwargs)


def test_realistic_sensor_is_the_studied_one():
    s = SensorModel.realistic()
    assert s.position_resolution == pytest.approx(2 * math.pi / 2**18)
    assert (s.velocity, s.velocity_cutoff_hz, s.delay_periods) == ("difference", 60.0, 1)
    assert SensorModel().is_exact and not s.is_exact


# --- StateObserver --------------------------------------------------------------------------
def test_observer_gains_place_the_three_poles():
    T, w = 1e-3, 450.0
    l1, l2, l3 = observer_gains(w, T)
    A = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    closed = (np.eye(3) - np.outer([l1, l2, l3], [1.0, 0.0, 0.0])) @ A
    p = math.exp(-w * T)
    np.testing.assert_allclose(np.poly(closed), np.poly([p, p, p]), atol=1e-12)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_observer_predicts_the_state_at_landing(delay):
    """Open loop on a plant with the observer's own model: after the transient the lead
    estimate matches the plant's true state `delay` periods later, far better than the
    differenced, filtered velocity does."""
    robot = cached_robot("panda")
    dt = 1e-3
    plant = PinocchioPlant(robot)
    sensing = SensorModel.realistic()
    sensing = SensorModel(
        position_resolution=sensing.position_resolution,
        velocity="difference",
        velocity_cutoff_hz=60.0,
        delay_periods=delay,
    )
    sensor = sensing.make(robot, dt)
    observer = StateObserver(robot, dt, 450.0, delay)
    q0 = robot.range_center()
    plant.reset(q0)
    g0 = plant.bias_torque(q0)
    states, leads, filtered = [], [], []
    for k in range(600):
        q, v = plant.q, plant.v
        states.append((q, v))
        qm, vm = sensor.measure(q, v)
        filtered.append(vm)
        leads.append(observer.update(qm, vm))
        u = g0 + 2.0 * math.sin(2 * math.pi * 2 * k * dt)
        observer.commanded(u)
        plant.advance(sensor.actuate(u), dt)
    v_err, q_err, f_err = [], [], []
    for k in range(200, 600 - delay):
        q_true, v_true = states[k + delay]
        q_err.append(np.abs(pin.difference(robot.model, q_true, leads[k][0])).max())
        v_err.append(np.abs(leads[k][1] - v_true).max())
        f_err.append(np.abs(filtered[k] - states[k][1]).max())
    speed = max(np.abs(v).max() for _, v in states)
    assert speed > 0.1
    assert max(q_err) < 5 * STEP
    assert max(v_err) < 0.02 * speed
    assert max(v_err) < 0.25 * max(f_err)


def test_observer_learns_an_unknown_payload_as_a_disturbance():
    robot = cached_robot("ur5")
    plant = PinocchioPlant(payload_past_last_joint(robot, 2.0))
    observer = StateObserver(robot, 1e-3, 300.0, 1)
    q0 = robot.range_center()
    plant.reset(q0)
    u = PinocchioPlant(robot).bias_torque(q0)  # holds the nominal arm, not the loaded one
    pending = np.zeros(robot.nv)
    for _ in range(150):
        observer.update(plant.q, plant.v)
        observer.commanded(u)
        plant.advance(pending, 1e-3)
        pending = u
    _q_hat, v_hat = observer.estimate
    assert np.abs(v_hat - plant.v).max() < 0.02 * max(np.abs(plant.v).max(), 1e-3) + 1e-3
    # ŵ is the acceleration the nominal model misses: the loaded plant's q̈ minus the model's
    a_true = pin.aba(plant.robot.model, plant.robot.data, plant.q, plant.v, u)
    a_model = pin.aba(robot.model, robot.data, plant.q, plant.v, u)
    missed = a_true - a_model
    assert np.linalg.norm(missed) > 1.0  # the payload is felt
    # it varies as the arm sags, so ŵ lags it a little: within 5 % of its size
    assert np.linalg.norm(observer.disturbance - missed) < 0.05 * np.linalg.norm(missed)


def test_observer_and_estimators_reject_bad_input():
    robot = cached_robot("ur5")
    with pytest.raises(ConfigurationError, match="bandwidth"):
        StateObserver(robot, 1e-3, 5000.0)
    with pytest.raises(ConfigurationError, match="delay_periods"):
        StateObserver(robot, 1e-3, 300.0, -1)
    with pytest.raises(ConfigurationError, match="cutoff_hz"):
        VelocityFilter(robot.nq, robot.nv, -5.0, 1e-3)
    obs = StateObserver(robot, 1e-3)
    q = robot.neutral()
    obs.update(q, np.zeros(robot.nv))
    before = obs.estimate
    with pytest.raises(InputError):
        obs.update(np.full(robot.nq, np.nan), np.zeros(robot.nv))
    np.testing.assert_array_equal(obs.estimate[0], before[0])
    with pytest.raises(ConfigurationError, match="estimator"):
        JointSMC.auto(robot, 1e-3, estimator=StateObserver(cached_robot("panda"), 1e-3))


# --- the reference lead ---------------------------------------------------------------------
def test_joint_reference_lead_matches_the_trajectory():
    robot = cached_robot("double_pendulum_continuous")
    traj = SinusoidTrajectory(robot.neutral(), 0.4, 0.5, model=robot.model)
    tau = 2e-3
    for t in (0.1, 0.7):
        q, v, _a = lead_joint_reference(robot, *traj(t), tau)
        q_ref, v_ref, _ = traj(t + tau)
        assert np.abs(pin.difference(robot.model, q_ref, q)).max() < 1e-7
        assert np.abs(v - v_ref).max() < 1e-4


def test_task_reference_lead_matches_the_circle():
    robot = cached_robot("panda")
    pose = frame_pose(robot, robot.home(), robot.end_effector_frame)
    circle = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
    tau = 2e-3
    for t in (0.3, 1.1):
        x, xd, xdd = circle(t)
        target = x if isinstance(x, pin.SE3) else pin.SE3(np.asarray(x))
        lead, rates, _ = lead_task_reference(target, np.asarray(xd), np.asarray(xdd), tau)
        expected = circle(t + tau)[0]
        expected = expected if isinstance(expected, pin.SE3) else pin.SE3(np.asarray(expected))
        assert np.linalg.norm(lead.translation - expected.translation) < 1e-8
        assert np.linalg.norm(pin.log3(lead.rotation @ expected.rotation.T)) < 1e-8
        assert np.abs(rates - np.asarray(circle(t + tau)[1])).max() < 1e-5


# --- auto(sensor=...) -----------------------------------------------------------------------
def _xarm7_joint_run(sensor: SensorModel, with_sensor_in_auto: bool, seconds=3.0):
    """xarm7 under a 2 kg payload it does not know: its 20-50 N·m limits saturate for the
    first 1.5 s even with the exact state (a 60° transient), so metrics start at 2 s."""
    robot = cached_robot("xarm7")
    center = robot.range_center()
    plant = MujocoPlant(payload_past_last_joint(robot, 2.0))
    reference = SinusoidTrajectory(center, 0.4, 0.25, model=robot.model)
    q0 = np.asarray(pin.integrate(robot.model, center, np.full(robot.nv, 0.1)))
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=center, sensor=sensor if with_sensor_in_auto else None)
    res = simulate(plant, ctrl, reference, seconds, q0=q0, sensor=sensor, progress=False)
    return float(np.degrees(tracking_metrics(res, t_start=2.0).rms_error).max()), ctrl


def test_auto_with_the_sensor_is_stable_where_plain_auto_is_not():
    sensor = SensorModel.realistic()
    plain, plain_ctrl = _xarm7_joint_run(sensor, False)
    aware, aware_ctrl = _xarm7_joint_run(sensor, True)
    exact, _ = _xarm7_joint_run(SensorModel(), False)
    assert plain_ctrl.estimator is None
    assert isinstance(aware_ctrl.estimator, StateObserver)
    assert aware_ctrl.estimator.delay_periods == 1
    assert plain > 5.0  # the lag of the realistic sensor breaks the loop
    assert aware < 1.0  # the target of the reality-gap study
    assert aware < 1.5 * exact + 0.05  # and about as good as with the exact state


def test_auto_with_an_exact_sensor_is_plain_auto():
    robot = cached_robot("ur5")
    assert JointSMC.auto(robot, 1e-3, sensor=SensorModel()).estimator is None
    frame = robot.end_effector_frame
    ctrl = CartesianSMC.auto(robot, frame, "pose", 1e-3, sensor=SensorModel.realistic())
    assert isinstance(ctrl.estimator, StateObserver)
    with pytest.raises(ConfigurationError, match="SensorModel"):
        JointSMC.auto(robot, 1e-3, sensor="realistic")


def test_cartesian_auto_with_the_sensor_tracks_the_circle():
    robot = cached_robot("ur5")
    start, frame = robot.home(), robot.end_effector_frame
    path = CircleTrajectory.from_pose(frame_pose(robot, start, frame), 0.05, 0.5, plane="xy")
    sensor = SensorModel.realistic()
    ctrl = CartesianSMC.auto(robot, frame, "pose", 1e-3, q_ref=start, sensor=sensor)
    plant = MujocoPlant(payload_past_last_joint(robot, 1.0))
    res = simulate(plant, ctrl, path, 2.5, q0=start, sensor=sensor, progress=False)
    metrics = task_metrics(res, t_start=1.5)
    assert metrics.position_rms < 0.3e-3
    assert res.info["sensor"]["delay_periods"] == 1


def test_simulate_with_an_estimator_leads_the_reference_exactly():
    """The observer given to `simulate` (the reference evaluated at t + lead) and the one built
    in by `auto(sensor=...)` (the reference extrapolated to second order) give the same run, up
    to what the switching law makes of a 1e-9 rad difference in the reference."""
    robot = cached_robot("panda")
    center = robot.range_center()
    reference = SinusoidTrajectory(center, 0.4, 0.25, model=robot.model)
    sensor = SensorModel.realistic()
    q0 = np.asarray(pin.integrate(robot.model, center, np.full(robot.nv, 0.1)))
    plant = payload_past_last_joint(robot, 2.0)
    built_in = JointSMC.auto(robot, 1e-3, q_ref=center, sensor=sensor)
    outside = JointSMC.auto(robot, 1e-3, q_ref=center)
    a = simulate(plant, built_in, reference, 1.0, q0=q0, sensor=sensor, progress=False)
    b = simulate(
        plant,
        outside,
        reference,
        1.0,
        q0=q0,
        sensor=sensor,
        estimator=StateObserver(robot, 1e-3, 450.0, 1),
        progress=False,
    )
    np.testing.assert_allclose(a.q, b.q, atol=1e-3)
    rms = [tracking_metrics(r, t_start=0.5).rms_error.max() for r in (a, b)]
    assert rms[0] == pytest.approx(rms[1], rel=0.1)
    with pytest.raises(ConfigurationError, match="not both"):
        simulate(plant, outside, reference, 0.01, sensor=sensor, noise=MeasurementNoise(1e-3))
