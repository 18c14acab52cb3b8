"""`max_torque_rate` and `rate_limit_share` of the metrics, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_pin.errors import InputError
from smc_pin.simulation import (
    SimulationResult,
    command_torque_rates,
    rate_limit_share,
    task_metrics,
    torque_rate_limit_of,
    tracking_metrics,
)

DT = 1e-3
N = 201  # 0.2 s


def _result(u_command, u=None, info=None, x_error_cols=0):
    n, nv = (u_command if u is None else u).shape
    t = np.arange(n) * DT
    return SimulationResult(
        t=t,
        q=np.zeros((n, nv)),
        v=np.zeros((n, nv)),
        q_d=np.zeros((n, nv)),
        v_d=np.zeros((n, nv)),
        q_error=np.zeros((n, nv)),
        u=u_command.copy() if u is None else u,
        s=np.zeros((n, nv)),
        eta=np.zeros((n, 0)),
        sigma=np.zeros((n, 2)),
        control_dt=DT,
        plant_dt=DT / 4,
        x=np.zeros((n, 3 if x_error_cols else 0)),
        x_error=np.zeros((n, x_error_cols)),
        u_command=u_command,
        info={} if info is None else info,
    )


def _ramp_and_step():
    """Joint 0: 2 + 300 t [N·m] (300 N·m/s); joint 1: −1 N·m, stepping to +4 N·m at k = 120."""
    k = np.arange(N)
    ramp = 2.0 + 300.0 * k * DT
    step = np.where(k < 120, -1.0, 4.0)
    return np.column_stack([ramp, step])


def test_rates_without_actuator_start_at_the_second_sample():
    res = _result(_ramp_and_step())
    rates = command_torque_rates(res)
    assert rates.shape == (N - 1, 2)
    np.testing.assert_allclose(rates[:, 0], 300.0, rtol=1e-9)
    expected_step = np.zeros(N - 1)
    expected_step[119] = 5.0 / DT  # the period [t_119, t_120]
    np.testing.assert_allclose(rates[:, 1], expected_step, atol=1e-9)
    m = tracking_metrics(res, t_start=0.1)
    np.testing.assert_allclose(m.max_torque_rate, [300.0, 5000.0], rtol=1e-9)
    assert np.all(np.isnan(m.rate_limit_share))  # no limit known


def test_the_held_torque_makes_the_first_command_count():
    held = [0.5, -1.0]  # joint 0 jumps 1.5 N·m at the start, joint 1 not at all
    res = _result(
        _ramp_and_step(),
        info={"actuator": {"torque_rate_limit": 300.0, "held_torque": held, "periods": N}},
    )
    rates = command_torque_rates(res)
    assert rates.shape == (N, 2)
    np.testing.assert_allclose(rates[0], [1.5 / DT, 0.0])
    m = tracking_metrics(res, t_start=0.15)  # the window does not restrict the rate
    np.testing.assert_allclose(m.max_torque_rate, [1500.0, 5000.0], rtol=1e-9)
    # the ramp runs exactly at the 300 N·m/s limit after the start: all N periods are "at"
    # (the start is above); the step is at it once out of N
    np.testing.assert_allclose(m.rate_limit_share, [1.0, 1.0 / N])
    np.testing.assert_allclose(torque_rate_limit_of(res), [300.0, 300.0])


def test_a_rate_just_below_the_limit_is_at_it_and_a_clearly_lower_one_is_not():
    res = _result(_ramp_and_step())
    # 300 N·m/s against (1 − 1e-7) above it and 1 % above it
    np.testing.assert_allclose(rate_limit_share(res, 300.0 * (1 + 1e-7))[0], 1.0)
    np.testing.assert_allclose(rate_limit_share(res, 303.0)[0], 0.0)
    # per-joint limits: the step joint's limit just above its 5000 N·m/s jump
    share = rate_limit_share(res, [1000.0, 5001.0])
    np.testing.assert_allclose(share, [0.0, 0.0])
    share = rate_limit_share(res, [200.0, 4999.0])
    np.testing.assert_allclose(share, [1.0, 1.0 / (N - 1)])


def test_the_argument_overrides_the_actuator_and_a_per_joint_actuator_limit_is_read():
    info = {"actuator": {"torque_rate_limit": [1e9, 1000.0], "held_torque": [2.0, -1.0]}}
    res = _result(_ramp_and_step(), info=info)
    np.testing.assert_allclose(rate_limit_share(res), [0.0, 1.0 / N])
    np.testing.assert_allclose(rate_limit_share(res, 100.0), [(N - 1) / N, 1.0 / N])  # start: 0
    no_limit = _result(_ramp_and_step(), info={"actuator": {"torque_rate_limit": None}})
    assert torque_rate_limit_of(no_limit) is None
    assert np.all(np.isnan(rate_limit_share(no_limit)))


def test_u_command_is_the_signal_not_the_applied_torque():
    u_cmd = _ramp_and_step()
    applied = np.zeros_like(u_cmd)  # what acted: nothing moves
    m = tracking_metrics(_result(u_cmd, u=applied))
    np.testing.assert_allclose(m.max_torque_rate, [300.0, 5000.0], rtol=1e-9)
    np.testing.assert_allclose(m.max_abs_torque, [0.0, 0.0])  # the applied torque's peak


def test_results_saved_before_u_command_fall_back_to_u(tmp_path):
    u = _ramp_and_step()
    res = _result(np.zeros((0, 0)), u=u)
    assert res.u_command.shape == (0, 0)
    np.testing.assert_allclose(tracking_metrics(res).max_torque_rate, [300.0, 5000.0])
    back = SimulationResult.load(res.save(tmp_path / "old"))
    np.testing.assert_allclose(tracking_metrics(back).max_torque_rate, [300.0, 5000.0])


def test_task_metrics_carry_the_rate_too():
    res = _result(_ramp_and_step(), x_error_cols=3, info={"actuator": {"torque_rate_limit": 250.0}})
    m = task_metrics(res, t_start=0.1)
    np.testing.assert_allclose(m.max_torque_rate, [300.0, 5000.0], rtol=1e-9)
    np.testing.assert_allclose(m.rate_limit_share, [1.0, 1.0 / (N - 1)])
    assert math.isfinite(m.position_rms)


@pytest.mark.parametrize("bad", [0.0, -5.0, [1.0, 2.0, 3.0], [[1.0, 2.0]]])
def test_bad_rate_limit_is_refused(bad):
    res = _result(_ramp_and_step())
    with pytest.raises(InputError, match="rate_limit"):
        tracking_metrics(res, rate_limit=bad)
