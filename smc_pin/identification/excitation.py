"""`excitation`: a periodic finite Fourier series per joint, optimised for the condition number.

Swevers, Ganseman, Tükel, De Schutter & Van Brussel (1997): each joint follows

    δ_j(t) = Σ_l  a_jl/(ω l) sin(ω l t) − b_jl/(ω l) cos(ω l t) + c_j,     l = 1..L,

periodic with period `2π/ω`, so that periods can be averaged. Here `Σ_l a_jl = 0` and
`Σ_l l b_jl = 0` and `c_j` puts `δ_j(0) = 0`: every period starts and ends at rest (zero
velocity and acceleration) at the start configuration. The coefficients minimise the condition
number of the base regressor stacked along one period, extras included, each joint's
amplitude scaled to the most its position room, velocity and acceleration bounds allow; the
torque and its rate are then checked by the pre-flight's `check_plan` (the amplitude lowered
until it passes).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError
from smc_pin.hardware.preflight import DEFAULT_MAX_ACCELERATION, DEFAULT_PAYLOAD, check_plan
from smc_pin.hardware.safety import SafetyLimits
from smc_pin.identification.identification import _base_map, _stack, identification_regressor
from smc_pin.regressor.slotine_li import EXTRAS
from smc_pin.robot import Robot
from smc_pin.trajectories import JointTrajectory

__all__ = [
    "RANDOM_BASELINE_DRAWS",
    "Excitation",
    "FourierTrajectory",
    "excitation",
    "stacked_condition_number",
]

#: random multi-sines drawn for the baseline condition number (its median is reported)
RANDOM_BASELINE_DRAWS = 25
RANDOM_BASELINE_SEED = 12345


class FourierTrajectory(JointTrajectory):
    """A finite Fourier series per joint about `q0`, at rest at `q0` at each period's ends.

    Args:
        q0: the start `(nq,)` (revolute and prismatic joints).
        a: sine coefficients `(nv, L)` [rad/s]; each row is made to sum to 0.
        b: cosine coefficients `(nv, L)` [rad/s]; each row's `Σ l b_l` is made 0.
        frequency: the base frequency `ω/2π` [Hz].
        periods: how many periods the motion lasts.
        model: the Pinocchio model.

    Raises:
        ConfigurationError: shapes that disagree, a non-positive frequency or period count.
    """

    def __init__(
        self,
        q0: npt.ArrayLike,
        a: npt.ArrayLike,
        b: npt.ArrayLike,
        frequency: float,
        periods: int = 1,
        model: pin.Model | None = None,
    ) -> None:
        super().__init__(q0, model)
        aa, bb = np.array(a, dtype=float), np.array(b, dtype=float)
        if aa.ndim != 2 or aa.shape[0] != self.nv or aa.shape != bb.shape or aa.shape[1] < 2:
            raise ConfigurationError(
                f"a and b must both be (nv={self.nv}, L >= 2), got {aa.shape}, {bb.shape}"
            )
        if not (math.isfinite(frequency) and frequency > 0) or int(periods) < 1:
            raise ConfigurationError("frequency must be > 0 [Hz] and periods >= 1")
        harmonics = np.arange(1, aa.shape[1] + 1, dtype=float)
        aa[:, -1] -= aa.sum(axis=1)  # δ̇(0) = Σ a_l = 0
        bb[:, -1] -= (bb * harmonics).sum(axis=1) / harmonics[-1]  # δ̈(0) ∝ Σ l b_l = 0
        self.a, self.b = aa, bb
        self.frequency = float(frequency)
        self.periods = int(periods)
        self._w = 2.0 * math.pi * self.frequency * harmonics
        self._c = (bb / self._w).sum(axis=1)  # δ(0) = 0

    @property
    def period(self) -> float:
        """One period [s]."""
        return 1.0 / self.frequency

    @property
    def duration(self) -> float:
        """`periods` periods [s]."""
        return self.periods * self.period

    def sample(self, t: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`(δ, δ̇, δ̈)` at the times `t` `(N,)`, each `(N, nv)`."""
        tt = np.clip(np.asarray(t, dtype=float).reshape(-1), 0.0, self.duration)
        phase = np.outer(tt, self._w)  # (N, L)
        s, c = np.sin(phase), np.cos(phase)
        delta = s @ (self.a / self._w).T - c @ (self.b / self._w).T + self._c
        rate = c @ self.a.T + s @ self.b.T
        accel = -s @ (self.a * self._w).T + c @ (self.b * self._w).T
        return delta, rate, accel

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`(δ, δ̇, δ̈)` `(nv,)` each at `t` (at rest at `q0` outside the motion)."""
        d, v, a = self.sample([float(t)])
        return d[0], v[0], a[0]

    def scaled(self, factor: npt.ArrayLike) -> FourierTrajectory:
        """The same motion with each joint's amplitude times `factor` (scalar or `(nv,)`)."""
        f = np.broadcast_to(np.asarray(factor, dtype=float), (self.nv,))[:, None]
        return FourierTrajectory(
            self.q0, self.a * f, self.b * f, self.frequency, self.periods, self.model
        )


class Excitation(NamedTuple):
    """An optimised excitation and how well it conditions the identification.

    Attributes:
        trajectory: the motion (`FourierTrajectory`, `duration` long).
        condition_number: of the base regressor (extras included) stacked along one period.
        random_condition_number: the median of the same for `RANDOM_BASELINE_DRAWS` random
            multi-sines (the same draws for every call) with the same harmonics, each joint
            scaled to the same peak amplitude.
        plan_peaks: the pre-flight's summary of the motion (peaks against limits).
    """

    trajectory: FourierTrajectory
    condition_number: float
    random_condition_number: float
    plan_peaks: dict[str, object]


def stacked_condition_number(
    robot: Robot, trajectory: FourierTrajectory, extras: tuple[str, ...] = EXTRAS, n: int = 100
) -> float:
    """The condition number of the base regressor stacked at `n` instants of one period."""
    reg = identification_regressor(robot, extras)
    base = _base_map(reg)
    return _condition(reg, base.columns, trajectory, n)


def _condition(reg: object, columns: np.ndarray, traj: FourierTrajectory, n: int) -> float:
    t = np.linspace(0.0, traj.period, n, endpoint=False)
    d, v, a = traj.sample(t)
    q = traj.q0 + d
    W = _stack(reg, q, v, a)[:, columns]  # type: ignore[arg-type]
    eig = np.linalg.eigvalsh(W.T @ W)
    return float(math.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else math.inf


def excitation(
    robot: Robot,
    duration: float = 30.0,
    *,
    harmonics: int = 5,
    periods: int = 3,
    q0: npt.ArrayLike | None = None,
    limits: SafetyLimits | None = None,
    max_acceleration: float | npt.ArrayLike = DEFAULT_MAX_ACCELERATION,
    payload: float = DEFAULT_PAYLOAD,
    compensates_gravity: bool = False,
    max_amplitude: float = 1.0,
    share: float = 0.8,
    extras: tuple[str, ...] = EXTRAS,
    candidates: int = 32,
    iterations: int = 600,
    n_points: int = 60,
    seed: int = 0,
) -> Excitation:
    """An excitation trajectory for `identify`, within the limits the pre-flight checks.

    Args:
        robot: the controller's model (its URDF limits and predicted torque).
        duration: the motion's length [s] (whole periods: `periods` of them).
        harmonics: L, harmonics per joint (the base frequency is `periods / duration`).
        periods: the periods in `duration`.
        q0: the start and centre `(nq,)` (default: the robot's home).
        limits: the safety limits (default `SafetyLimits.for_robot(robot)`): the position
            envelope, the velocity bound, the effort clip and the torque rate.
        max_acceleration: the acceleration bound [rad/s²] (the pre-flight's).
        payload: the pre-flight's payload margin [kg].
        compensates_gravity: the robot adds gravity (Franka): the rate is of `τ − g`.
        max_amplitude: the largest excursion of a joint from `q0` [rad].
        share: the share of each bound the motion may use (the controller's feedback adds).
        extras: the extras the regressor carries.
        candidates: random starts of the search.
        iterations: the local search's steps.
        n_points: instants per period in the condition number.
        seed: the random generator's seed.

    Raises:
        ConfigurationError: bad arguments, or no amplitude passes the pre-flight.
    """
    if not (math.isfinite(duration) and duration > 0) or harmonics < 2 or periods < 1:
        raise ConfigurationError("duration must be > 0 [s], harmonics >= 2 and periods >= 1")
    if not robot.vector_space:
        raise ConfigurationError("excitation needs revolute or prismatic joints (nq = nv)")
    limits = SafetyLimits.for_robot(robot) if limits is None else limits
    start = robot.home() if q0 is None else np.asarray(q0, dtype=float)
    nv = robot.nv
    frequency = periods / float(duration)
    room = np.minimum(start - limits.q_lower, limits.q_upper - start)
    room = np.clip(share * np.where(np.isfinite(room), room, max_amplitude), 0.0, max_amplitude)
    v_max = share * limits.v_max
    a_max = share * np.broadcast_to(np.asarray(max_acceleration, dtype=float), (nv,))
    grid = np.linspace(0.0, 1.0 / frequency, 400, endpoint=False)
    reg = identification_regressor(robot, extras)
    columns = _base_map(reg).columns
    rng = np.random.default_rng(seed)

    def fitted(x: np.ndarray) -> FourierTrajectory:
        raw = FourierTrajectory(start, x[:, :harmonics], x[:, harmonics:], frequency, periods,
                                robot.model)  # fmt: skip
        d, v, a = raw.sample(grid)
        peak = np.maximum.reduce(
            [
                np.max(np.abs(d), axis=0) / np.maximum(room, 1e-9),
                np.max(np.abs(v), axis=0) / v_max,
                np.max(np.abs(a), axis=0) / a_max,
            ]
        )
        return raw.scaled(1.0 / np.maximum(peak, 1e-12))

    def cost(x: np.ndarray) -> float:
        return _condition(reg, columns, fitted(x), n_points)

    best_x = rng.standard_normal((nv, 2 * harmonics))
    best = cost(best_x)
    for _ in range(candidates - 1):
        x = rng.standard_normal((nv, 2 * harmonics))
        c = cost(x)
        if c < best:
            best, best_x = c, x
    step = 0.3
    for _ in range(iterations):  # a (1+1) evolution strategy with the one-fifth rule
        x = best_x + step * rng.standard_normal(best_x.shape)
        c = cost(x)
        if c < best:
            best, best_x, step = c, x, step * 1.5
        else:
            step *= 0.9
    trajectory = fitted(best_x)
    # the torque and its rate: lower the amplitude until the pre-flight passes
    t = np.arange(0.0, trajectory.duration + 0.5e-3, 1e-3)
    plan = None
    for _ in range(20):
        d, v, a = trajectory.sample(t)
        plan = check_plan(
            robot, t, start + d, v, a, limits, compensates_gravity=compensates_gravity,
            max_acceleration=max_acceleration, payload=payload, check=False,
        )  # fmt: skip
        over = max(
            float(np.max(plan.peak_torque / (share * plan.torque_limit))),
            float(np.max(plan.peak_rate) / (share * plan.rate_limit)),
        )
        if over <= 1.0:
            break
        trajectory = trajectory.scaled(min(0.95, 1.0 / over))
    else:
        raise ConfigurationError(
            f"no excitation amplitude of {robot.name} passes the pre-flight's torque limits"
        )
    assert plan is not None
    cond = _condition(reg, columns, trajectory, n_points)
    d_best = np.max(np.abs(trajectory.sample(grid)[0]), axis=0)
    randoms = []
    baseline = np.random.default_rng(RANDOM_BASELINE_SEED)  # the same draws whatever `seed`
    for _ in range(RANDOM_BASELINE_DRAWS):
        x = baseline.standard_normal((nv, 2 * harmonics))
        raw = FourierTrajectory(start, x[:, :harmonics], x[:, harmonics:], frequency, periods,
                                robot.model)  # fmt: skip
        peak = np.max(np.abs(raw.sample(grid)[0]), axis=0)
        randoms.append(_condition(reg, columns, raw.scaled(d_best / peak), n_points))
    return Excitation(trajectory, cond, float(np.median(randoms)), plan.summary())
