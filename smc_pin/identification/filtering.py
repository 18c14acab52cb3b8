"""Zero-phase filtering and differentiation of recorded joint signals.

The measured velocity (or, when none is given, the position's derivative) is low-passed by a
Butterworth filter run forwards and backwards (`scipy.signal.sosfiltfilt`: zero phase, the
magnitude response squared) and differentiated by fourth-order central differences to give
the acceleration. The regressor is evaluated at every sample with them; then the torque and
every column of the regressor pass the same low-pass ("parallel filtering": `τ_k = W_k θ` at
each sample stays true of the filtered pair, the Coulomb column's kinks included). The ends,
where the derivatives' start-up lives, are cut, and the samples thinned to a few times the
cutoff.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from smc_pin.errors import InputError

__all__ = ["FilteredSamples", "central_derivative", "filter_samples", "kept_samples", "lowpass"]

#: the low-pass's order (the forward-backward pass doubles it)
FILTER_ORDER = 4


class FilteredSamples(NamedTuple):
    """Samples ready for the regressor, each row one instant.

    Attributes:
        t: times `(N,)` [s].
        q: configurations `(N, nq)` [rad] (as recorded, not filtered).
        v: velocities `(N, nv)` [rad/s] (low-passed).
        a: accelerations `(N, nv)` [rad/s²] (derivative of the low-passed velocity).
        tau: joint torques `(N, nv)` [N·m] (as recorded).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray


def lowpass(x: npt.ArrayLike, dt: float, cutoff: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass of `x` `(N, n)` sampled every `dt` [s], `cutoff` [Hz]."""
    from scipy.signal import butter, sosfiltfilt

    arr = np.asarray(x, dtype=float)
    nyquist = 0.5 / dt
    if cutoff >= nyquist:
        return arr.copy()
    sos = butter(FILTER_ORDER, cutoff / nyquist, output="sos")
    return np.asarray(sosfiltfilt(sos, arr, axis=0))


def central_derivative(x: npt.ArrayLike, dt: float) -> np.ndarray:
    """Time derivative of `x` `(N, n)` by fourth-order central differences [units of x / s].

    The two samples at each end take one-sided first differences.
    """
    arr = np.asarray(x, dtype=float)
    out = np.empty_like(arr)
    out[2:-2] = (arr[:-4] - 8.0 * arr[1:-3] + 8.0 * arr[3:-1] - arr[4:]) / (12.0 * dt)
    out[:2] = (arr[1:3] - arr[:2]) / dt
    out[-2:] = (arr[-2:] - arr[-3:-1]) / dt
    return out


def filter_samples(
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    tau: npt.ArrayLike,
    v: npt.ArrayLike | None,
    *,
    nv: int,
    cutoff: float,
    trim: float,
    rate: float | None,
) -> tuple[FilteredSamples, np.ndarray]:
    """Velocity and acceleration by the zero-phase filter, and the samples to keep.

    The torque is returned as recorded: the caller filters it together with the regressor's
    columns (`identify`), so that a nonlinear column (Coulomb's) sees the filter as the
    torque does.

    Args:
        t: uniformly spaced times `(N,)` [s].
        q: configurations `(N, nq)` [rad]; revolute and prismatic joints when `v` is None
            (`nq = nv`: the velocity is then the position's derivative).
        tau: the measured joint torques `(N, nv)` [N·m].
        v: the measured velocities `(N, nv)` [rad/s], or None.
        nv: the robot's number of joints.
        cutoff: the low-pass's cutoff [Hz].
        trim: the time cut at each end [s].
        rate: the rate the samples are thinned to [Hz] (None: all kept).

    Raises:
        InputError: shapes that do not agree, non-finite values, times not uniformly spaced,
            or too few samples.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    qq, torque = np.asarray(q, dtype=float), np.asarray(tau, dtype=float)
    n = tt.shape[0]
    if qq.ndim != 2 or qq.shape[0] != n or torque.shape != (n, nv):
        raise InputError(
            f"t ({n},), q ({n}, nq) and tau ({n}, {nv}) must agree; got {qq.shape}, {torque.shape}"
        )
    if v is None and qq.shape[1] != nv:
        raise InputError("without v, q must have nv columns (revolute and prismatic joints)")
    for name, arr in (("t", tt), ("q", qq), ("tau", torque)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} has NaN or infinite values")
    if n < 32:
        raise InputError(f"identification needs at least 32 samples, got {n}")
    steps = np.diff(tt)
    dt = float(np.mean(steps))
    if not dt > 0 or float(np.max(np.abs(steps - dt))) > 1e-3 * dt:
        raise InputError("t must be increasing and uniformly spaced (one sample per period)")
    if v is None:
        vel = central_derivative(qq, dt)
    else:
        vel = np.asarray(v, dtype=float)
        if vel.shape != (n, nv) or not np.all(np.isfinite(vel)):
            raise InputError(f"v must be finite with shape ({n}, {nv}), got {vel.shape}")
    vf = lowpass(vel, dt, cutoff)
    af = central_derivative(vf, dt)
    keep = kept_samples(n, dt, trim, rate)
    return FilteredSamples(tt, qq, vf, af, torque), keep


def kept_samples(n: int, dt: float, trim: float, rate: float | None) -> np.ndarray:
    """The indices kept of `n` samples every `dt` [s].

    `trim` [s] is cut at each end and the rest thinned to `rate` [Hz] (None: every sample).

    Raises:
        InputError: fewer than 8 samples remain.
    """
    cut = max(2, math.ceil(trim / dt))
    step = 1 if rate is None else max(1, round(1.0 / (rate * dt)))
    keep = np.arange(cut, n - cut, step)
    if keep.size < 8:
        raise InputError(f"the recording ({n * dt:.3g} s) is too short for a trim of {trim} s")
    return keep
