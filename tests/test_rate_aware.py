"""Rate-aware laws: every controller's own output respects the drive, by design.

The property: for random plants (the paper arm and ur5, a random payload and mass scale),
random sensor draws and every law built with `actuator=`, the controller's own output
`u_command` never moves faster than the drive's rate limit, the first period included (from
the torque the drive held), and never exceeds its effort limit. Plus the parts: the torque
state, conditional integration, the reaching governor against its closed form, the observer's
per-joint bandwidth and its noise gains against a Monte Carlo run, and the reaching behaviour.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smc_pin.controllers import (
    CartesianSMC,
    JointSMC,
    LawGains,
    StateObserver,
    TorqueState,
    arm_controllers,
)
from smc_pin.controllers.gains import observer_noise_gains, rate_aware_design
from smc_pin.controllers.law import BoundEstimationLaw
from smc_pin.controllers.reaching import ReachingGovernor
from smc_pin.errors import ConfigurationError, InputError
from smc_pin.plants import PinocchioPlant
from smc_pin.sensing import ActuatorModel, SensorModel
from smc_pin.simulation import command_torque_rates, simulate
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose
from tests.conftest import cached_robot

RATE = 1000.0
TOL = 1e-9

_LAWS = ("JointSMC", "classic SMC", "Slotine-Li adaptive", "computed torque", "CartesianSMC")


def _drive(arm: str, nv: int, rate: float) -> ActuatorModel:
    effort = 40.0 if arm == "su_leung_2link" else None  # ur5: the URDF's limits
    return ActuatorModel(effort_limit=effort, torque_rate_limit=rate)


def _build(law: str, robot, q_ref, sensor, drive):
    if law == "JointSMC":
        return JointSMC.auto(robot, 1e-3, q_ref=q_ref, sensor=sensor, actuator=drive)
    if law == "CartesianSMC":
        frame = robot.end_effector_frame
        return CartesianSMC.auto(robot, frame, "pose", 1e-3, q_ref=q_ref, sensor=sensor,
                                 actuator=drive)  # fmt: skip
    known = None if sensor.is_exact else sensor
    built = arm_controllers(robot, q_ref, False, actuator=drive, sensor=known)
    return built[law]


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    arm=st.sampled_from(["su_leung_2link", "ur5"]),
    law=st.sampled_from(_LAWS),
    payload=st.floats(0.0, 2.0),
    scale=st.floats(0.8, 1.25),
    realistic=st.booleans(),
    seed=st.integers(0, 1000),
    rate=st.sampled_from([500.0, RATE]),
)
def test_every_law_respects_the_drive_at_every_period(
    arm, law, payload, scale, realistic, seed, rate
):
    robot = cached_robot(arm)
    if law == "CartesianSMC" and arm != "ur5":
        law = "JointSMC"  # the paper arm is planar: no pose task
    sensor = SensorModel.realistic() if realistic else SensorModel()
    drive = _drive(arm, robot.nv, rate)
    truth = payload_past_last_joint(robot.with_scaled_masses(scale), payload)
    if law == "CartesianSMC":
        q_ref = q0 = robot.home()
        pose = frame_pose(robot, q_ref, robot.end_effector_frame)
        reference = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
    else:
        q_ref = robot.range_center()
        reference = SinusoidTrajectory(q_ref, 0.3, 0.5, model=robot.model)
        q0 = np.asarray(pin.integrate(robot.model, q_ref, np.full(robot.nv, 0.1)))
    controller = _build(law, robot, q_ref, sensor, drive)
    plant = PinocchioPlant(truth, dt=2e-4)
    controller.hold(plant.bias_torque(q0, np.zeros(robot.nv)))
    result = simulate(plant, controller, reference, 0.15, q0=q0, sensor=sensor,
                      actuator=drive, seed=seed, progress=False)  # fmt: skip
    rates = command_torque_rates(result)
    assert rates.shape[0] == len(result.t)  # the first period counts, from the held torque
    assert np.max(rates) <= rate * (1 + TOL)
    effort = drive.effort_vector(robot.nv)
    limit = robot.effort_limit if effort is None else effort
    if np.all(np.isfinite(limit)) and np.all(limit > 0):
        assert np.all(np.abs(result.u_command) <= limit * (1 + TOL))
    if not realistic:  # the drive never had to act: the law already respected it (with a
        # delay, the sensor's pipeline hands the drive zero before the first command lands)
        assert sum(result.info["actuator"]["rate_limited"]) == 0


def test_the_reaching_phase_is_bounded_and_closed():
    """ur5 starts at rest at home, up to 0.29 rad off sinusoids with phases 0.9·i."""
    robot = cached_robot("ur5")
    home = robot.home()
    reference = SinusoidTrajectory(home, 0.3, 0.25, phase=0.9 * np.arange(robot.nv),
                                   model=robot.model)  # fmt: skip
    drive = ActuatorModel(torque_rate_limit=RATE)
    controller = JointSMC.auto(robot, 1e-3, q_ref=home, actuator=drive)
    plant = PinocchioPlant(payload_past_last_joint(robot, 2.0), dt=2e-4)
    controller.hold(plant.bias_torque(home, np.zeros(robot.nv)))
    result = simulate(plant, controller, reference, 2.0, q0=home, actuator=drive,
                      progress=False)  # fmt: skip
    initial = np.max(np.abs(result.q_error[0]))
    assert initial > 0.25
    assert np.max(np.abs(result.q_error)) <= 1.1 * initial
    assert np.max(np.abs(result.q_error[-1])) < 0.1 * initial  # closed within 2 s
    assert np.max(command_torque_rates(result)) <= RATE * (1 + TOL)


# --- the parts --------------------------------------------------------------------------


def test_the_torque_state_moves_by_the_rate_budget_along_the_demand():
    limiter = TorqueState(3, (1000.0, 1000.0, 500.0))
    limiter.hold(np.zeros(3))
    u = np.array([10.0, -2.0, 1.0])
    assert limiter.apply(u, 1e-3)
    # scaled as a whole: the largest ratio (joint 0: 10 N·m for 1 N·m) sets the factor
    np.testing.assert_allclose(u, np.array([10.0, -2.0, 1.0]) / 10.0)
    small = np.array([0.1, 0.0, 0.0]) + u
    assert not limiter.apply(small.copy(), 1e-3)
    limiter.reset()  # back to the held torque
    np.testing.assert_array_equal(limiter.held, np.zeros(3))


def test_the_first_order_torque_state_follows_a_share_per_period():
    limiter = TorqueState(1, 1e6, torque_bandwidth=100.0)
    limiter.hold([0.0])
    u = np.array([1.0])
    limiter.apply(u, 1e-3)
    assert u[0] == pytest.approx(1.0 - math.exp(-0.1))


def test_a_law_does_not_adapt_in_a_rate_limited_period():
    law = BoundEstimationLaw(2, 3, LawGains(10.0, 1.0, 0.1), torque_state=TorqueState(2, 1000.0))
    law.hold(np.zeros(2))
    Phi = np.ascontiguousarray(np.arange(6.0).reshape(2, 3))
    out = np.empty(2)
    law.torque(Phi, np.array([5.0, -3.0]), 1e-3, out)  # demands far more than 1 N·m
    assert law.rate_limited
    assert np.max(np.abs(out)) == pytest.approx(1.0)
    np.testing.assert_array_equal(law.eta, np.full(3, 0.1))
    small = np.array([1e-4, 0.0])
    free = BoundEstimationLaw(2, 3, LawGains(10.0, 1.0, 0.1))
    demand = free.torque(Phi, small, 1e-3, np.empty(2)).copy()
    law.sync(demand + 0.5)  # within 1 N·m of what it will demand
    law.torque(Phi, small, 1e-3, out)  # within the budget: adapts
    assert not law.rate_limited
    np.testing.assert_allclose(out, demand)
    assert np.all(law.eta >= 0.1) and np.any(law.eta > 0.1)


def test_the_governor_follows_its_closed_form():
    governor = ReachingGovernor(2, 4.0)
    e0 = np.array([0.3, -0.1])
    governor.start(e0, np.zeros(2))
    for _ in range(500):
        governor.advance(1e-3)
    t, w = 0.5, 4.0
    expected = e0 * (1 + w * t + 0.5 * (w * t) ** 2) * math.exp(-w * t)
    np.testing.assert_allclose(governor.offset[0], expected, rtol=1e-9)
    # the bandwidth is lowered so that the initial jerk asks at most the torque rate given
    capped = ReachingGovernor(1, 4.0, jerk_torque_rate=10.0)
    assert capped.bandwidth_for(np.array([0.3]), np.array([2.0])) == pytest.approx(
        (10.0 / 0.6) ** (1 / 3)
    )


def test_the_observer_takes_one_bandwidth_per_joint():
    robot = cached_robot("su_leung_2link")
    both = StateObserver(robot, 1e-3, [100.0, 300.0])
    for j, w in enumerate((100.0, 300.0)):
        np.testing.assert_allclose(both.gains[:, j], StateObserver(robot, 1e-3, w).gains)
    with pytest.raises(ConfigurationError):
        StateObserver(robot, 1e-3, [100.0, 300.0, 50.0])
    with pytest.raises(ConfigurationError):
        StateObserver(robot, 1e-3, [100.0, 900.0])


def test_observer_noise_gains_match_a_monte_carlo_run():
    """Encoder-like noise through the real observer: the std of v̂'s change per period."""
    robot = cached_robot("su_leung_2link")
    w, T, sigma = 150.0, 1e-3, 1e-5
    obs = StateObserver(robot, T, w)
    q = robot.neutral()
    z = np.zeros(robot.nv)
    hold = np.asarray(pin.rnea(robot.model, robot.model.createData(), q, z, z))
    obs.hold(hold)
    rng = np.random.default_rng(0)
    vs = []
    for _ in range(6000):
        _, v = obs.update(q + sigma * rng.standard_normal(robot.nv), z)
        obs.commanded(hold)
        vs.append(v)
    dv = np.diff(np.array(vs[500:]), axis=0)
    g_v = observer_noise_gains(w, T)[0]
    assert np.std(dv) / sigma == pytest.approx(g_v, rel=0.1)


def test_the_rate_aware_design_keeps_the_noise_within_its_share():
    design = rate_aware_design([4.0, 0.5, 0.01], 1e-3, [1000.0] * 3, 2 * math.pi / 2**18)
    assert np.all(design.noise_torque <= 0.2 * design.budget + 1e-12)
    # heavy joints get less bandwidth than light ones; the lightest the cap
    assert design.bandwidth[0] < design.bandwidth[1] <= design.bandwidth[2] == 450.0


def test_hold_checks_its_input_and_armature_reaches_the_dynamics():
    robot = cached_robot("ur5")
    controller = JointSMC.auto(robot, 1e-3, actuator=ActuatorModel(torque_rate_limit=RATE))
    with pytest.raises(InputError):
        controller.hold(np.full(robot.nv + 1, 1.0))
    geared = robot.with_armature(0.1)
    q = robot.range_center()
    diff = np.diag(pin.crba(geared.model, geared.model.createData(), q)) - np.diag(
        pin.crba(robot.model, robot.model.createData(), q)
    )
    np.testing.assert_allclose(diff, 0.1)
    with pytest.raises(InputError):
        robot.with_armature(-1.0)


def test_track_with_the_franka_drive_respects_it(tmp_path):
    import json

    from smc_pin.cli import main

    out = tmp_path / "trk"
    code = main(
        ["track", "--robot", "panda", "--payload", "1", "--actuator", "franka", "--duration",
         "0.4", "--no-html", "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["actuator"] == "franka"
    assert max(metrics["max_torque_rate"]) <= RATE * (1 + TOL)
    assert max(metrics["rms_deg"]) < 5.0
