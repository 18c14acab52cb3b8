"""Pre-flight: the whole plan checked against the limits before the first torque is sent.

After the loop has read where the arm stands, and before torque control starts, the reference
it will track (shifted to the measured start, soft start and stop included; a task-space
reference as the joint motion it asks for, `ControlLoop._joint_plan`) is sampled at every tick
and checked:

- every position inside the safety envelope (`SafetyLimits.q_lower`, `q_upper`);
- every velocity within `SafetyLimits.v_max` and every acceleration within `max_acceleration`;
- the joint torque the model predicts for it (`pin.rnea`, with a payload margin: the larger of
  the model's and the model's with `payload` [kg] more at the tool) within the effort clip;
- that torque's rate, in the terms the robot is sent (gravity out when the robot adds it),
  within the safety layer's torque rate.

The first breach in time raises `PreflightError` naming the joint, the time and the limit;
nothing has been sent then. `PlanCheck` holds the plan and the predicted peaks
(`smc-pin run --dry-run` prints them and plots `plan.png`). The feedback law adds to the
predicted torque: the checks bound the plan, not the run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.hardware.safety import SafetyLimits
from smc_pin.robot import Robot

__all__ = [
    "DEFAULT_MAX_ACCELERATION",
    "DEFAULT_PAYLOAD",
    "PlanCheck",
    "PreflightError",
    "check_plan",
]

DEFAULT_MAX_ACCELERATION = 10.0
"""The plan's acceleration bound [rad/s²] when none is given."""

DEFAULT_PAYLOAD = 1.0
"""The payload margin [kg] at the tool for the predicted torque."""


class PreflightError(SmcPinError, ValueError):
    """The plan breaks a limit before anything moved; the message names the joint, time, limit."""


@dataclass(frozen=True)
class PlanCheck:
    """A checked plan and what the model predicts for it.

    Attributes:
        t: tick times `(N,)` [s].
        q: planned configurations `(N, nq)` [rad].
        v: planned velocities `(N, nv)` [rad/s].
        a: planned accelerations `(N, nv)` [rad/s²].
        tau: predicted joint torque `(N, nv)` [N·m] (payload margin included).
        rate: predicted rate of the torque sent `(N, nv)` [N·m/s] (0 at the first tick).
        torque_limit: the effort clip `(nv,)` [N·m].
        rate_limit: the safety layer's torque rate [N·m/s].
        max_acceleration: the acceleration bound `(nv,)` [rad/s²].
        joint_names: one name per velocity index.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    rate: np.ndarray
    torque_limit: np.ndarray
    rate_limit: float
    max_acceleration: np.ndarray
    joint_names: tuple[str, ...]

    @property
    def peak_torque(self) -> np.ndarray:
        """`max |τ|` per joint `(nv,)` [N·m]."""
        return np.asarray(np.max(np.abs(self.tau), axis=0))

    @property
    def peak_rate(self) -> np.ndarray:
        """`max |τ̇|` of the torque sent per joint `(nv,)` [N·m/s]."""
        return np.asarray(np.max(np.abs(self.rate), axis=0))

    def summary(self) -> dict[str, Any]:
        """The plan's peaks and limits per joint, JSON-friendly."""

        def r(x: np.ndarray) -> list[float]:
            return [round(float(y), 6) for y in x]

        return {
            "duration_s": round(float(self.t[-1]), 6) if len(self.t) else 0.0,
            "joints": list(self.joint_names),
            "peak_velocity": r(np.max(np.abs(self.v), axis=0)),
            "peak_acceleration": r(np.max(np.abs(self.a), axis=0)),
            "peak_torque": r(self.peak_torque),
            "torque_limit": r(self.torque_limit),
            "peak_torque_rate": r(self.peak_rate),
            "torque_rate_limit": round(self.rate_limit, 6),
        }

    def plot(self, path: str | Path) -> Path:
        """The predicted torque and its rate per joint against their limits, as a figure."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = Path(path)
        fig, (ax_t, ax_r) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for j, name in enumerate(self.joint_names):
            (line,) = ax_t.plot(self.t, self.tau[:, j], lw=1, label=name)
            ax_t.axhline(self.torque_limit[j], color=line.get_color(), lw=0.6, ls="--")
            ax_t.axhline(-self.torque_limit[j], color=line.get_color(), lw=0.6, ls="--")
            ax_r.plot(self.t, self.rate[:, j], lw=1, color=line.get_color())
        ax_r.axhline(self.rate_limit, color="k", lw=0.6, ls="--")
        ax_r.axhline(-self.rate_limit, color="k", lw=0.6, ls="--")
        ax_t.set_ylabel("predicted joint torque [N·m]")
        ax_r.set_ylabel("rate of the torque sent [N·m/s]")
        ax_r.set_xlabel("t [s]")
        ax_t.legend(fontsize=7, ncol=4)
        ax_t.set_title("pre-flight: the plan's torque (dashed: the clip) and its rate")
        fig.tight_layout()
        fig.savefig(out, dpi=110)
        plt.close(fig)
        return out


def _payload_model(robot: Robot, payload: float) -> pin.Model:
    """A copy of the model with `payload` [kg] (a 5 cm sphere) at the end-effector frame."""
    model = pin.Model(robot.model)
    frame = model.frames[model.getFrameId(robot.end_effector_frame)]
    extra = pin.Inertia.FromSphere(payload, 0.05).se3Action(frame.placement)
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + extra
    return model


def check_plan(
    robot: Robot,
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    v: npt.ArrayLike,
    a: npt.ArrayLike,
    limits: SafetyLimits,
    *,
    compensates_gravity: bool,
    max_acceleration: float | npt.ArrayLike = DEFAULT_MAX_ACCELERATION,
    payload: float = DEFAULT_PAYLOAD,
    check: bool = True,
) -> PlanCheck:
    """Check a sampled joint plan; the plan and its predicted torque.

    Args:
        robot: the controller's model.
        t: tick times `(N,)` [s], uniformly spaced.
        q: configurations `(N, nq)` [rad].
        v: velocities `(N, nv)` [rad/s].
        a: accelerations `(N, nv)` [rad/s²].
        limits: the safety limits (envelope, velocity bound, effort clip, torque rate).
        compensates_gravity: the robot adds `g(q)` itself: the rate is checked on `τ − g(q)`.
        max_acceleration: `|a|` bound, scalar or `(nv,)` [rad/s²].
        payload: the payload margin [kg] at the tool (≥ 0).
        check: raise on the first breach (False: only predict, for `--dry-run` of a bad plan).

    Raises:
        PreflightError: the first breach in time, naming the joint, the time and the limit.
        ConfigurationError: on shapes that do not fit the robot or a negative payload.
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    qq, vv, aa = (np.asarray(x, dtype=float) for x in (q, v, a))
    n = tt.shape[0]
    if n < 1 or qq.shape != (n, robot.nq) or vv.shape != (n, robot.nv) or aa.shape != vv.shape:
        raise ConfigurationError(
            f"a plan of {n} ticks needs q ({n}, {robot.nq}), v and a ({n}, {robot.nv}); got "
            f"{qq.shape}, {vv.shape}, {aa.shape}"
        )
    if not payload >= 0.0:
        raise ConfigurationError(f"payload must be >= 0 [kg], got {payload}")
    a_max = np.broadcast_to(np.asarray(max_acceleration, dtype=float), (robot.nv,)).copy()
    model, data = robot.model, robot.model.createData()
    heavy = _payload_model(robot, payload) if payload > 0 else None
    heavy_data = heavy.createData() if heavy is not None else None
    tau = np.empty((n, robot.nv))
    sent = np.empty((n, robot.nv))
    for k in range(n):
        nominal = np.asarray(pin.rnea(model, data, qq[k], vv[k], aa[k]))
        worst = nominal
        if heavy is not None:
            loaded = np.asarray(pin.rnea(heavy, heavy_data, qq[k], vv[k], aa[k]))
            worst = np.where(np.abs(loaded) > np.abs(nominal), loaded, nominal)
        tau[k] = worst
        sent[k] = (
            nominal - np.asarray(pin.computeGeneralizedGravity(model, data, qq[k]))
            if compensates_gravity
            else nominal
        )
    rate = np.zeros_like(sent)
    if n > 1:
        rate[1:] = np.diff(sent, axis=0) / np.diff(tt)[:, None]
    plan = PlanCheck(
        tt, qq, vv, aa, tau, rate, limits.torque_clip, limits.torque_rate, a_max,
        tuple(robot.joint_names),
    )  # fmt: skip
    if check:
        _raise_first_breach(robot, plan, limits)
    return plan


def _raise_first_breach(robot: Robot, plan: PlanCheck, limits: SafetyLimits) -> None:
    names = plan.joint_names
    breaches: list[tuple[int, int, str]] = []

    def first(mask: np.ndarray) -> tuple[int, int] | None:
        rows = np.flatnonzero(mask.any(axis=1))
        if rows.size == 0:
            return None
        k = int(rows[0])
        return k, int(np.flatnonzero(mask[k])[0])

    model = robot.model
    iq_of = [model.joints[model.getJointId(nm)].idx_q for nm in names]
    q_sel = plan.q[:, iq_of]
    lo, hi = limits.q_lower[iq_of], limits.q_upper[iq_of]
    hit = first((q_sel < lo) | (q_sel > hi))
    if hit is not None:
        k, j = hit
        x = q_sel[k, j]
        edge = lo[j] if x < lo[j] else hi[j]
        breaches.append(
            (k, j, f"q = {x:.4f} rad beyond the position envelope's edge {edge:.4f} rad")
        )
    checks: list[tuple[np.ndarray, Callable[[int, int], str]]] = [
        (
            np.abs(plan.v) > limits.v_max,
            lambda k, j: (
                f"|v| = {abs(plan.v[k, j]):.4f} rad/s above the velocity bound "
                f"{limits.v_max[j]:.4f} rad/s"
            ),
        ),
        (
            np.abs(plan.a) > plan.max_acceleration,
            lambda k, j: (
                f"|a| = {abs(plan.a[k, j]):.4f} rad/s² above the acceleration bound "
                f"{plan.max_acceleration[j]:.4f} rad/s²"
            ),
        ),
        (
            np.abs(plan.tau) > plan.torque_limit,
            lambda k, j: (
                f"the predicted torque |τ| = {abs(plan.tau[k, j]):.3f} N·m (payload "
                f"margin included) above the effort clip {plan.torque_limit[j]:.3f} N·m"
            ),
        ),
        (
            np.abs(plan.rate) > plan.rate_limit,
            lambda k, j: (
                f"the predicted torque rate {abs(plan.rate[k, j]):.1f} N·m/s above the "
                f"torque rate limit {plan.rate_limit:.1f} N·m/s"
            ),
        ),
    ]
    for mask, message in checks:
        hit = first(mask)
        if hit is not None:
            breaches.append((*hit, message(*hit)))
    if not breaches:
        return
    k, j, what = min(breaches, key=lambda b: b[0])
    raise PreflightError(
        f"pre-flight refused the plan: joint {names[j]!r} (index {j}) at t = {plan.t[k]:.3f} s: "
        f"{what}; nothing was sent. Lower the amplitude or frequency, lengthen the duration, or "
        "start from another pose (--dry-run shows the plan)"
    )
