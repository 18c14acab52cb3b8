"""Start configurations for task-space runs: away from singularities, joint limits and saturation.

A URDF found in the wild has no known working pose, and its neutral configuration is often the
worst one: a KUKA iiwa stands fully stretched, where its Jacobian loses rank and gravity loads
joint 2 to its torque limit. `start_configuration` picks a named robot's home, else searches.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import InputError
from smc_pin.robot.robot import Robot

__all__ = ["StartPose", "joint_limit_margin", "manipulability", "start_configuration"]


class StartPose(NamedTuple):
    """A start configuration and how it was chosen.

    Attributes:
        q: the configuration `(nq,)`.
        manipulability: `manipulability(robot, q, frame, rows)` at `q`.
        limit_margin: `joint_limit_margin(robot, q)`: 0 at a limit, 0.5 mid-range.
        source: `"home"` (the name's documented home), `"search"` (this module's search) or
            `"user"` (given).
    """

    q: np.ndarray
    manipulability: float
    limit_margin: float
    source: str


def _rows(rows: str | tuple[int, ...]) -> np.ndarray:
    if rows == "pose":
        return np.arange(6)
    if rows == "position":
        return np.arange(3)
    index = np.asarray(rows, dtype=int).reshape(-1)
    if index.size == 0 or index.min() < 0 or index.max() > 5:
        raise InputError(f"rows must be 'pose', 'position' or indices in 0-5, got {rows!r}")
    return index


def manipulability(
    robot: Robot, q: npt.ArrayLike, frame: str, rows: str | tuple[int, ...] = "pose"
) -> float:
    """Yoshikawa's manipulability of `frame` at `q`: the product of the Jacobian's singular values.

    The Jacobian is the frame's in LOCAL_WORLD_ALIGNED (`(6, nv)`: linear [m/rad] over angular
    [rad/rad]), restricted to `rows` (`"pose"`, `"position"` or world-axis indices 0-5). With
    `r = min(len(rows), nv)`, the product of its `r` largest singular values is `√det(J Jᵀ)`
    for a redundant arm and `√det(Jᵀ J)` otherwise; 0 at a singularity.
    """
    model = robot.model
    data = model.createData()
    qv = robot.check_configuration(q)
    jac = pin.computeFrameJacobian(
        model, data, qv, robot.frame_id(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )[_rows(rows)]
    values = np.linalg.svd(jac, compute_uv=False)
    return float(np.prod(values[: min(jac.shape)]))


def _bounded(robot: Robot) -> list[tuple[int, float, float]]:
    """(q index, lower, upper) of the one-coordinate joints, limits clipped to [−π, π]."""
    out = []
    model = robot.model
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq == 1 and joint.nv == 1:
            lo = max(float(model.lowerPositionLimit[joint.idx_q]), -math.pi)
            hi = min(float(model.upperPositionLimit[joint.idx_q]), math.pi)
            if lo < hi:
                out.append((joint.idx_q, lo, hi))
    return out


def joint_limit_margin(robot: Robot, q: npt.ArrayLike) -> float:
    """The smallest distance of a joint to its nearer limit, as a fraction of its range.

    Over the revolute and prismatic joints (limits clipped to [−π, π]): 0 at a limit, 0.5 in
    the middle; 0.5 for an arm with only continuous joints.
    """
    qv = robot.check_configuration(q)
    margins = [min(qv[i] - lo, hi - qv[i]) / (hi - lo) for i, lo, hi in _bounded(robot)]
    return float(min(margins, default=0.5))


def start_configuration(
    robot: Robot,
    frame: str | None = None,
    rows: str | tuple[int, ...] = "pose",
    *,
    margin: float = 0.15,
    torque_fraction: float = 0.5,
    samples: int = 2000,
    seed: int = 0,
) -> StartPose:
    """A start for a task-space run of `frame`: the robot's named home, else a seeded search.

    The search draws `samples` configurations uniformly within the joint ranges shrunk by
    `margin` of each range at both ends (seeded: the same start every time), keeps those where
    gravity needs at most `torque_fraction` of each joint's effort limit and no joint nor the
    frame is lower than the first joint (the arm stays above its mount; if none is, the
    nearest to that), and returns the one of largest `manipulability` (of `rows`), refined
    by a seeded random local search (steps of 0.2 rad, halved after each round without gain,
    down to 0.0125 rad) under the same constraints.

    Args:
        robot: the arm.
        frame: the controlled frame; default `robot.end_effector_frame`.
        rows: the task's rows for the manipulability (`"pose"`, `"position"`, indices 0-5).
        margin: joint-limit margin as a fraction of each range, in [0, 0.5).
        torque_fraction: the largest allowed `abs(g(q)) / effort_limit` per joint (> 0).
        samples: random configurations drawn (> 0).
        seed: the random generator's seed.

    Raises:
        InputError: on a margin, torque fraction or sample count out of range.
    """
    frame = robot.end_effector_frame if frame is None else frame
    if robot.home_angles is not None:
        q = robot.home()
        return StartPose(
            q, manipulability(robot, q, frame, rows), joint_limit_margin(robot, q), "home"
        )
    if not 0.0 <= margin < 0.5:
        raise InputError(f"margin must be in [0, 0.5), got {margin!r}")
    if not torque_fraction > 0.0:
        raise InputError(f"torque_fraction must be > 0, got {torque_fraction!r}")
    if samples < 1:
        raise InputError(f"samples must be >= 1, got {samples!r}")
    rng = np.random.default_rng(seed)
    model = robot.model
    data = model.createData()
    fid = robot.frame_id(frame)
    index = _rows(rows)
    bounded = _bounded(robot)
    lows = np.array([lo + margin * (hi - lo) for _, lo, hi in bounded])
    highs = np.array([hi - margin * (hi - lo) for _, lo, hi in bounded])
    q_index = np.array([i for i, _, _ in bounded], dtype=int)
    effort = np.asarray(robot.effort_limit, dtype=float)
    limited = effort > 0

    def score(q: np.ndarray) -> float:
        gravity = pin.computeGeneralizedGravity(model, data, q)
        load = float(np.max(np.abs(gravity[limited]) / effort[limited], initial=0.0))
        pin.framesForwardKinematics(model, data, q)
        lowest = min(
            min((float(data.oMi[j].translation[2]) for j in range(2, model.njoints)), default=0.0),
            float(data.oMf[fid].translation[2]),
        )
        deficit = max(0.0, float(data.oMi[1].translation[2]) - lowest)
        if load > torque_fraction or deficit > 0.0:  # infeasible: the nearer, the better
            return -1e-12 - max(0.0, load - torque_fraction) - deficit
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        values = np.linalg.svd(jac[index], compute_uv=False)
        return float(np.prod(values[: min(len(index), model.nv)]))

    def clip(q: np.ndarray) -> np.ndarray:
        q = q.copy()
        q[q_index] = np.clip(q[q_index], lows, highs)
        return q

    best_q = robot.range_center()
    best = score(best_q)
    for _ in range(samples):
        q = robot.random_configuration(rng)
        q[q_index] = rng.uniform(lows, highs)
        value = score(q)
        if value > best:
            best_q, best = q, value
    step = 0.2
    for _ in range(40):  # rounds of 10·nv trials; the step halves after a round without gain
        improved = False
        for _ in range(10 * model.nv):
            trial = clip(pin.integrate(model, best_q, rng.normal(0.0, step, model.nv)))
            value = score(trial)
            if value > best:
                best_q, best, improved = trial, value, True
        if not improved:
            step *= 0.5
            if step < 0.01:
                break
    q = np.asarray(best_q, dtype=float)
    return StartPose(
        q, manipulability(robot, q, frame, rows), joint_limit_margin(robot, q), "search"
    )
