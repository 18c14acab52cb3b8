"""Tracking metrics of a simulation: errors, convergence time, torque, chattering, torque rate."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin.errors import InputError
from smc_pin.simulation.result import SimulationResult

__all__ = [
    "TaskMetrics",
    "TrackingMetrics",
    "chattering_index",
    "command_torque_rates",
    "convergence_time",
    "periodic_drift",
    "rate_limit_share",
    "task_metrics",
    "torque_rate_limit_of",
    "tracking_metrics",
]

#: A rate within this relative distance of the limit counts as "at the limit".
RATE_LIMIT_RTOL = 1e-6


@dataclass(frozen=True)
class TrackingMetrics:
    """Metrics of one run over a time window.

    Attributes:
        window: `(t_start, t_end)` [s] over which RMS, max and torque variation are taken.
        rms_error: RMS of `q ⊖ q_d` per joint `(nv,)` [rad].
        max_error: max of `abs(q ⊖ q_d)` per joint `(nv,)` [rad].
        band: the band of `t_converge` [rad].
        t_converge: the time after which every joint stays within `band` [s] (inf if never).
        max_abs_torque: peak `abs(u)` per joint over the whole run `(nv,)` [N·m].
        torque_variation_per_s: chattering index, total variation of `u` per second over the
            window, per joint `(nv,)` [N·m/s].
        eta_final: the final bound estimates `(m,)`.
        max_torque_rate: `max_k abs(u_command[k] − u_command[k−1]) / T` of the controller's own
            output over the whole run, the start included when the drive's held torque is
            known, per joint `(nv,)` [N·m/s] (see `command_torque_rates`).
        rate_limit_share: the share of periods at which that rate is at (or above) the torque
            rate limit, per joint `(nv,)` in [0, 1]; NaN where no limit is known.
    """

    window: tuple[float, float]
    rms_error: np.ndarray
    max_error: np.ndarray
    band: float
    t_converge: float
    max_abs_torque: np.ndarray
    torque_variation_per_s: np.ndarray
    eta_final: np.ndarray
    max_torque_rate: np.ndarray
    rate_limit_share: np.ndarray


def convergence_time(t: np.ndarray, error: np.ndarray, band: float) -> float:
    """The first time after which `abs(error) <= band` on every joint until the end [s].

    Args:
        t: times `(N,)` [s].
        error: errors `(N, nv)`.
        band: the band [same unit as `error`].

    Returns:
        That time, or `inf` if the error is outside the band at the last sample.
    """
    outside = np.any(np.abs(error) > band, axis=1)
    if outside[-1]:
        return math.inf
    idx = np.flatnonzero(outside)
    return float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])


def chattering_index(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Total variation of `u` per second, per joint `(nv,)` [N·m/s].

    Args:
        t: times `(N,)` [s], N ≥ 2.
        u: torques `(N, nv)` [N·m].
    """
    span = float(t[-1] - t[0])
    if span <= 0:
        raise InputError("the chattering index needs at least two distinct times")
    return np.asarray(np.sum(np.abs(np.diff(u, axis=0)), axis=0) / span)


def command_torque_rates(result: SimulationResult) -> np.ndarray:
    """The rate of the controller's own output at every period of the run `(P, nv)` [N·m/s].

    Row k is `abs(u[k] − u[k−1]) / T` with `T = result.control_dt` and `u` the recorded
    command: `result.u_command`, or `result.u` for results saved before `u_command` existed.
    When the run had an actuator, its held torque (`info["actuator"]["held_torque"]`, the
    torque the drive holds before the first command) comes first, so the first command's jump
    counts: then `P = N`, else `P = N − 1`.
    """
    u = result.u_command if result.u_command.shape == result.u.shape else result.u
    u = np.asarray(u, dtype=float)
    nv = u.shape[1] if u.ndim == 2 else 0
    held = (result.info.get("actuator") or {}).get("held_torque")
    if held is not None and np.shape(held) == (nv,):
        u = np.vstack([np.asarray(held, dtype=float)[None, :], u])
    if len(u) < 2:
        return np.zeros((0, nv))
    return np.asarray(np.abs(np.diff(u, axis=0)) / float(result.control_dt))


def torque_rate_limit_of(result: SimulationResult) -> np.ndarray | None:
    """The actuator's torque rate limit of `result` per joint `(nv,)` [N·m/s], or None.

    Read from `info["actuator"]["torque_rate_limit"]` (a scalar or one value per joint);
    None when the run had no actuator or its actuator had no rate limit.
    """
    limit = (result.info.get("actuator") or {}).get("torque_rate_limit")
    if limit is None:
        return None
    return np.broadcast_to(np.asarray(limit, dtype=float), (result.u.shape[1],)).copy()


def rate_limit_share(
    result: SimulationResult,
    rate_limit: npt.ArrayLike | None = None,
    *,
    rates: np.ndarray | None = None,
) -> np.ndarray:
    """The share of periods at which the command's rate is at the rate limit, per joint `(nv,)`.

    A period counts when its rate (`command_torque_rates`) is at least `(1 − 1e-6)` times
    the limit (above it counts too).

    Args:
        result: the run.
        rate_limit: the limit [N·m/s], scalar or `(nv,)`; None takes the actuator's
            (`torque_rate_limit_of`).
        rates: `command_torque_rates(result)` when already computed.

    Returns:
        Shares in [0, 1]; NaN for every joint when no limit is known or the run has no period.

    Raises:
        InputError: if `rate_limit` is not positive, or has the wrong shape.
    """
    r = command_torque_rates(result) if rates is None else rates
    nv = result.u.shape[1]
    if rate_limit is None:
        limit = torque_rate_limit_of(result)
    else:
        arr = np.asarray(rate_limit, dtype=float)
        if arr.ndim not in (0, 1) or (arr.ndim == 1 and arr.shape != (nv,)):
            raise InputError(
                f"rate_limit must be a scalar or have nv = {nv} entries, got shape {arr.shape}"
            )
        if not np.all(arr > 0):
            raise InputError(f"rate_limit must be positive [N·m/s], got {arr.tolist()}")
        limit = np.broadcast_to(arr, (nv,)).copy()
    if limit is None or len(r) == 0:
        return np.full(nv, np.nan)
    at = r >= (1.0 - RATE_LIMIT_RTOL) * limit
    return np.asarray(np.mean(at, axis=0))


def _max_rate(rates: np.ndarray) -> np.ndarray:
    return np.max(rates, axis=0) if len(rates) else np.zeros(rates.shape[1])


def tracking_metrics(
    result: SimulationResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    band: float = math.radians(1.0),
    rate_limit: npt.ArrayLike | None = None,
) -> TrackingMetrics:
    """Metrics of `result` over `[t_start, t_end]`; convergence time and torque rate: whole run.

    Args:
        result: the run.
        t_start: start of the window [s].
        t_end: end of the window [s] (the last sample if None).
        band: the band of the convergence time [rad].
        rate_limit: the torque rate limit [N·m/s], scalar or `(nv,)`, for `rate_limit_share`;
            None takes the actuator's `torque_rate_limit` from `result.info["actuator"]`.

    Raises:
        InputError: if the window holds fewer than two samples, or `rate_limit` is not a
            positive scalar or `(nv,)`.
    """
    t = result.t
    end = float(t[-1]) if t_end is None else float(t_end)
    mask = (t >= t_start - 1e-12) & (t <= end + 1e-12)
    if np.count_nonzero(mask) < 2:
        raise InputError(f"window [{t_start}, {end}] s holds fewer than two samples")
    err = result.q_error[mask]
    rates = command_torque_rates(result)
    return TrackingMetrics(
        window=(float(t_start), end),
        rms_error=np.sqrt(np.mean(err**2, axis=0)),
        max_error=np.max(np.abs(err), axis=0),
        band=float(band),
        t_converge=convergence_time(t, result.q_error, band),
        max_abs_torque=np.max(np.abs(result.u), axis=0),
        torque_variation_per_s=chattering_index(t[mask], result.u[mask]),
        eta_final=result.eta[-1].copy() if result.eta.size else np.zeros(0),
        max_torque_rate=_max_rate(rates),
        rate_limit_share=rate_limit_share(result, rate_limit, rates=rates),
    )


@dataclass(frozen=True)
class TaskMetrics:
    """Task-space metrics of a Cartesian run over a time window.

    Attributes:
        window: `(t_start, t_end)` [s].
        position_rms: RMS of the position error norm [m].
        position_max: max of the position error norm [m].
        orientation_rms: RMS of the orientation error angle [rad] (NaN in position mode).
        orientation_max: max of the orientation error angle [rad] (NaN in position mode).
        max_abs_torque: peak `abs(u)` per joint over the whole run `(nv,)` [N·m].
        torque_variation_per_s: chattering index over the window, per joint `(nv,)` [N·m/s].
        eta_final: the final bound estimates `(m,)`.
        max_torque_rate: max rate of the controller's own output over the whole run, the start
            included when known, per joint `(nv,)` [N·m/s] (see `TrackingMetrics`).
        rate_limit_share: share of periods at the torque rate limit, per joint `(nv,)`; NaN
            where no limit is known.
    """

    window: tuple[float, float]
    position_rms: float
    position_max: float
    orientation_rms: float
    orientation_max: float
    max_abs_torque: np.ndarray
    torque_variation_per_s: np.ndarray
    eta_final: np.ndarray
    max_torque_rate: np.ndarray
    rate_limit_share: np.ndarray


def task_metrics(
    result: SimulationResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    rate_limit: npt.ArrayLike | None = None,
) -> TaskMetrics:
    """Task-space metrics of a Cartesian run (`result.x_error`) over `[t_start, t_end]`.

    A 6-column `x_error` is a pose error (position rows first, then the SO(3) log); fewer
    columns are position axes. The torque rate is taken over the whole run (`rate_limit` as
    in `tracking_metrics`).

    Raises:
        InputError: if the run has no task error, the window holds fewer than two samples, or
            `rate_limit` is not a positive scalar or `(nv,)`.
    """
    if result.x_error.shape[1] == 0:
        raise InputError("this run has no task error: it was not a Cartesian run")
    t = result.t
    end = float(t[-1]) if t_end is None else float(t_end)
    mask = (t >= t_start - 1e-12) & (t <= end + 1e-12)
    if np.count_nonzero(mask) < 2:
        raise InputError(f"window [{t_start}, {end}] s holds fewer than two samples")
    err = result.x_error[mask]
    pose = err.shape[1] == 6
    pos = np.linalg.norm(err[:, :3] if pose else err, axis=1)
    ang = np.linalg.norm(err[:, 3:], axis=1) if pose else np.full(len(err), np.nan)
    rates = command_torque_rates(result)
    return TaskMetrics(
        window=(float(t_start), end),
        position_rms=float(np.sqrt(np.mean(pos**2))),
        position_max=float(np.max(pos)),
        orientation_rms=float(np.sqrt(np.mean(ang**2))),
        orientation_max=float(np.max(ang)),
        max_abs_torque=np.max(np.abs(result.u), axis=0),
        torque_variation_per_s=chattering_index(t[mask], result.u[mask]),
        eta_final=result.eta[-1].copy() if result.eta.size else np.zeros(0),
        max_torque_rate=_max_rate(rates),
        rate_limit_share=rate_limit_share(result, rate_limit, rates=rates),
    )


def periodic_drift(result: SimulationResult, period: float) -> float:
    """Joint drift of a periodic motion: `max abs(q(t) ⊖ q(t − T))` over the last period [rad].

    A controller that holds its posture repeats the same joint motion every period `T` [s];
    a drifting null space does not.

    Raises:
        InputError: if the run is shorter than two periods.
    """
    t = result.t
    lag = round(period / result.control_dt)
    if lag <= 0 or len(t) < 2 * lag + 1:
        raise InputError(f"periodic_drift needs at least two periods of {period} s")
    q = result.q
    return float(np.max(np.abs(q[-lag:] - q[-2 * lag : -lag])))
