"""`identify_payload`: a payload's mass, centre of mass and inertia from the torque it adds.

A payload fixed to the body of `joint` adds its ten standard parameters `π_p` to that body's:
`τ_with = Φ θ + Y_joint π_p`, `Y_joint` the ten columns of that body in the standard
regressor. With `reference` the recording of the same excitation without it (the difference
method), `θ` and `π_p` are found together by least squares over both recordings; with
`reference` an `Identification` of the arm, `π_p` from the torque left over by its prediction.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError, InputError
from smc_pin.identification.identification import (
    DEFAULT_CUTOFF,
    Identification,
    _base_map,
    _filtered_system,
    identification_regressor,
    trim_for,
)
from smc_pin.regressor.slotine_li import EXTRAS
from smc_pin.robot import Payload, PayloadStd, Robot

__all__ = ["identify_payload"]


def _body_columns(robot: Robot, joint: str) -> np.ndarray:
    k = robot.joint_id(joint) - 1
    return np.arange(10 * k, 10 * k + 10)


def _payload_of(params: np.ndarray, cov: np.ndarray, joint: str) -> Payload:
    """The payload of its standard parameters `(10,)` and their covariance `(10, 10)`."""
    inertia = pin.Inertia.FromDynamicParameters(params)
    mass = float(inertia.mass)
    com = np.asarray(inertia.lever)
    rot = np.asarray(inertia.inertia)

    # first-order propagation: c = h/m, I_c = I_o − m S(c)ᵀ S(c) (numerical Jacobian)
    def fields(p: np.ndarray) -> np.ndarray:
        i = pin.Inertia.FromDynamicParameters(p)
        return np.concatenate([[i.mass], np.asarray(i.lever), np.asarray(i.inertia).ravel()])

    base = fields(params)
    jac = np.empty((base.size, 10))
    for j in range(10):
        step = 1e-7 * max(1.0, abs(float(params[j])))
        dp = params.copy()
        dp[j] += step
        jac[:, j] = (fields(dp) - base) / step
    var = np.einsum("ij,jk,ik->i", jac, cov, jac)
    sd = np.sqrt(np.maximum(var, 0.0))
    std = PayloadStd(float(sd[0]), sd[1:4], sd[4:].reshape(3, 3))
    return Payload(max(mass, 0.0), com, rot, joint=joint, std=std)


def identify_payload(
    robot: Robot,
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    tau: npt.ArrayLike,
    v: npt.ArrayLike | None = None,
    joint: str | None = None,
    reference: Identification | Sequence[npt.ArrayLike | None] | None = None,
    *,
    extras: tuple[str, ...] = EXTRAS,
    cutoff: float = DEFAULT_CUTOFF,
) -> Payload:
    """Identify a payload carried by the body of `joint` (default: the last joint).

    Args:
        robot: the arm's nominal model.
        t: the times of the recording with the payload `(N,)` [s].
        q: its configurations `(N, nq)` [rad].
        tau: its measured joint torques `(N, nv)` [N·m].
        v: its measured velocities `(N, nv)` [rad/s], or None.
        joint: the joint whose body carries it; the `Payload`'s frame is that joint's.
        reference: an `Identification` of the arm without the payload, or `(t, q, tau, v)`
            of the same excitation recorded without it (the difference method).
        extras: the extras of the arm's model (difference method).
        cutoff: the low-pass's cutoff [Hz].

    Raises:
        ConfigurationError: no reference.
        InputError: recordings of the wrong shape or too short.
    """
    if reference is None:
        raise ConfigurationError(
            "identify_payload needs a reference: an Identification of the arm without the "
            "payload, or the (t, q, tau, v) of the same excitation recorded without it"
        )
    name = robot.joint_names[-1] if joint is None else joint
    cols = _body_columns(robot, name)
    nv = robot.nv
    if isinstance(reference, Identification):
        reg = reference.regressor
        W, y, _ = _filtered_system(
            reg, reference.base, t, q, tau, v, cutoff, trim_for(cutoff), 100.0
        )
        std_cols = _standard_system(reg, t, q, tau, v, cutoff)
        y = y - W @ reference.base_parameters
        Y = std_cols[:, cols]
        X, rhs = Y, y
        n_arm = 0
    else:
        if len(reference) != 4:
            raise InputError("reference must be (t, q, tau, v) of the run without the payload")
        t0, q0, tau0, v0 = reference
        reg = identification_regressor(robot, extras)
        base = _base_map(reg)
        W0, y0, _ = _filtered_system(reg, base, t0, q0, tau0, v0, cutoff, trim_for(cutoff), 100.0)  # type: ignore[arg-type]
        W1, y1, _ = _filtered_system(reg, base, t, q, tau, v, cutoff, trim_for(cutoff), 100.0)
        Y1 = _standard_system(reg, t, q, tau, v, cutoff)[:, cols]
        n_arm = W0.shape[1]
        X = np.block([[W0, np.zeros((W0.shape[0], 10))], [W1, Y1]])
        rhs = np.concatenate([y0, y1])
    sol, *_ = np.linalg.lstsq(X, rhs, rcond=None)
    residual = (rhs - X @ sol).reshape(-1, nv)
    sigma = np.maximum(np.sqrt(np.mean(residual**2, axis=0)), 1e-12)
    w = np.tile(1.0 / sigma, rhs.size // nv)
    sol, *_ = np.linalg.lstsq(X * w[:, None], rhs * w, rcond=None)
    residual = ((rhs - X @ sol) * w).reshape(-1)
    scale = float(residual @ residual) / max(rhs.size - X.shape[1], 1)
    R = np.linalg.qr(X * w[:, None], mode="r")
    R_inv = np.linalg.inv(R)
    cov = scale * (R_inv @ R_inv.T)
    block = slice(n_arm, n_arm + 10)
    return _payload_of(sol[block], cov[block, block], name)


def _standard_system(
    reg: object,
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    tau: npt.ArrayLike,
    v: npt.ArrayLike | None,
    cutoff: float,
) -> np.ndarray:
    """The standard (all columns) regressor of a recording, filtered as `identify` does."""
    from smc_pin.regressor import BaseParameters

    n_std = reg.n_params  # type: ignore[attr-defined]
    every = BaseParameters(np.arange(n_std), np.eye(n_std), n_std, 0.0, 0, 0.0)
    return _filtered_system(reg, every, t, q, tau, v, cutoff, trim_for(cutoff), 100.0)[0]  # type: ignore[arg-type]
