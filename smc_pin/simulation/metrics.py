"""Tracking metrics of a simulation: RMS and max error, convergence time, torque, chattering."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smc_pin.errors import InputError
from smc_pin.simulation.result import SimulationResult

__all__ = [
    "TaskMetrics",
    "TrackingMetrics",
    "chattering_index",
    "convergence_time",
    "periodic_drift",
    "task_metrics",
    "tracking_metrics",
]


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
    """

    window: tuple[float, float]
    rms_error: np.ndarray
    max_error: np.ndarray
    band: float
    t_converge: float
    max_abs_torque: np.ndarray
    torque_variation_per_s: np.ndarray
    eta_final: np.ndarray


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


def tracking_metrics(
    result: SimulationResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    band: float = math.radians(1.0),
) -> TrackingMetrics:
    """Metrics of `result` over `[t_start, t_end]`; the convergence time over the whole run.

    Raises:
        InputError: if the window holds fewer than two samples.
    """
    t = result.t
    end = float(t[-1]) if t_end is None else float(t_end)
    mask = (t >= t_start - 1e-12) & (t <= end + 1e-12)
    if np.count_nonzero(mask) < 2:
        raise InputError(f"window [{t_start}, {end}] s holds fewer than two samples")
    err = result.q_error[mask]
    return TrackingMetrics(
        window=(float(t_start), end),
        rms_error=np.sqrt(np.mean(err**2, axis=0)),
        max_error=np.max(np.abs(err), axis=0),
        band=float(band),
        t_converge=convergence_time(t, result.q_error, band),
        max_abs_torque=np.max(np.abs(result.u), axis=0),
        torque_variation_per_s=chattering_index(t[mask], result.u[mask]),
        eta_final=result.eta[-1].copy() if result.eta.size else np.zeros(0),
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
    """

    window: tuple[float, float]
    position_rms: float
    position_max: float
    orientation_rms: float
    orientation_max: float
    max_abs_torque: np.ndarray
    torque_variation_per_s: np.ndarray
    eta_final: np.ndarray


def task_metrics(
    result: SimulationResult, t_start: float = 0.0, t_end: float | None = None
) -> TaskMetrics:
    """Task-space metrics of a Cartesian run (`result.x_error`) over `[t_start, t_end]`.

    A 6-column `x_error` is a pose error (position rows first, then the SO(3) log); fewer
    columns are position axes.

    Raises:
        InputError: if the run has no task error or the window holds fewer than two samples.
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
    return TaskMetrics(
        window=(float(t_start), end),
        position_rms=float(np.sqrt(np.mean(pos**2))),
        position_max=float(np.max(pos)),
        orientation_rms=float(np.sqrt(np.mean(ang**2))),
        orientation_max=float(np.max(ang)),
        max_abs_torque=np.max(np.abs(result.u), axis=0),
        torque_variation_per_s=chattering_index(t[mask], result.u[mask]),
        eta_final=result.eta[-1].copy() if result.eta.size else np.zeros(0),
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
