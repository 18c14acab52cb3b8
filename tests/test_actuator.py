"""`ActuatorModel`: the effort clip, the rate limit and the lag, alone and inside `simulate`.

References: closed forms (a ramp of slope τ̇_max T per period, the first-order step response
1 − (1 − α)^k, the clip), and the plant's own bias torque for the drive's initial hold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_pin import ConfigurationError, InputError, JointSMC
from smc_pin.plants import PinocchioPlant
from smc_pin.sensing import ActuatorModel
from smc_pin.simulation import simulate
from smc_pin.trajectories import SinusoidTrajectory

from .conftest import cached_robot


def test_rate_limit_turns_a_step_into_a_ramp():
    drive = ActuatorModel(torque_rate_limit=1000.0).make(2, 1e-3)
    drive.reset()
    out = [drive.apply([5.0, -0.4]).copy() for _ in range(7)]
    # 1 N·m per period until the 5 N·m step is reached; the small step passes at once
    np.testing.assert_allclose([o[0] for o in out], [1, 2, 3, 4, 5, 5, 5], atol=1e-12)
    np.testing.assert_allclose([o[1] for o in out], [-0.4] * 7, atol=1e-12)
    assert drive.activity.rate_limited.tolist() == [4, 0]
    assert drive.activity.periods == 7
    np.testing.assert_allclose(drive.activity.rate_limited_share, [4 / 7, 0])


def test_effort_clip_is_per_joint_and_counted():
    drive = ActuatorModel.franka().make(7, 1e-3)
    drive.reset()
    u = np.array([100.0, -100.0, 50.0, 0.0, 20.0, -20.0, 5.0])
    drive = ActuatorModel(effort_limit=ActuatorModel.franka().effort_limit).make(7, 1e-3)
    drive.reset()
    np.testing.assert_allclose(drive.apply(u), [87, -87, 50, 0, 12, -12, 5])
    assert drive.activity.clipped.tolist() == [1, 1, 0, 0, 1, 1, 0]


def test_lag_follows_the_first_order_step_response():
    f, dt = 50.0, 1e-3
    drive = ActuatorModel(bandwidth_hz=f).make(1, dt)
    drive.reset()
    alpha = 1 - math.exp(-2 * math.pi * f * dt)
    got = [float(drive.apply([1.0])[0]) for _ in range(20)]
    np.testing.assert_allclose(got, [1 - (1 - alpha) ** k for k in range(1, 21)], rtol=1e-12)


def test_drive_starts_from_the_held_torque():
    drive = ActuatorModel(torque_rate_limit=100.0).make(1, 1e-2)
    drive.reset([10.0])
    assert float(drive.apply([0.0])[0]) == pytest.approx(9.0)


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"effort_limit": 0.0}, "effort_limit"),
        ({"effort_limit": [1.0, -2.0]}, "effort_limit"),
        ({"torque_rate_limit": math.inf}, "torque_rate_limit"),
        ({"bandwidth_hz": -1.0}, "bandwidth_hz"),
    ],
)
def test_bad_actuator_model_is_refused(kwargs, text):
    with pytest.raises(ConfigurationError, match=text):
        ActuatorModel(**kwargs)


def test_wrong_joint_count_and_bad_command_are_refused():
    with pytest.raises(ConfigurationError, match="nv = 6"):
        ActuatorModel.franka().make(6, 1e-3)
    drive = ActuatorModel(torque_rate_limit=1.0).make(2, 1e-3)
    drive.reset([1.0, 2.0])
    with pytest.raises(InputError):
        drive.apply([np.nan, 0.0])
    np.testing.assert_allclose(drive.applied, [1.0, 2.0])  # nothing changed


def test_named_models():
    assert ActuatorModel.named("none") is None
    assert ActuatorModel.named("franka") == ActuatorModel.franka()
    with pytest.raises(ConfigurationError, match="franka"):
        ActuatorModel.named("kuka")


def test_simulate_applies_the_drive_on_the_plant_side():
    robot = cached_robot("ur5")
    ref = SinusoidTrajectory(robot.neutral(), amplitude=0.3, frequency=0.5)
    ctrl = JointSMC.auto(robot, 1e-3)
    limit = 200.0
    plant = PinocchioPlant(robot)
    hold = plant.bias_torque(ref(0.0)[0])
    res = simulate(
        plant, ctrl, ref, 0.3, actuator=ActuatorModel(torque_rate_limit=limit), progress=False
    )
    # the applied torque never moves faster than the drive allows, from the held torque on
    applied = np.vstack([hold, res.u[:-1]])
    rate = np.abs(np.diff(applied, axis=0)) / res.control_dt
    assert np.max(rate) <= limit * (1 + 1e-9)
    # the controller asked for more: its own output is recorded beside what acted
    assert np.max(np.abs(np.diff(res.u_command, axis=0))) / res.control_dt > limit
    info = res.info["actuator"]
    assert info["periods"] == len(res.t)
    np.testing.assert_allclose(info["held_torque"], hold)
    assert sum(info["rate_limited"]) > 0


def test_simulate_starts_a_rate_aware_law_from_the_held_torque():
    """No `hold` by the caller: simulate tells the law, the sensor and the drive the same
    torque, so the law's own output respects the drive from its first period, and the drive
    never has to act (the sensor's delay pipeline starts from it too)."""
    from smc_pin.sensing import SensorModel
    from smc_pin.simulation import command_torque_rates

    robot = cached_robot("ur5")
    ref = SinusoidTrajectory(robot.neutral(), amplitude=0.3, frequency=0.5)
    drive = ActuatorModel(torque_rate_limit=1000.0)
    sensor = SensorModel.realistic()
    ctrl = JointSMC.auto(robot, 1e-3, sensor=sensor, actuator=drive)
    res = simulate(robot, ctrl, ref, 0.3, sensor=sensor, actuator=drive, progress=False)
    rates = command_torque_rates(res)  # the first row from the held torque
    assert len(rates) == len(res.t)
    assert np.max(rates) <= 1000.0 * (1 + 1e-9)
    assert sum(res.info["actuator"]["rate_limited"]) == 0
