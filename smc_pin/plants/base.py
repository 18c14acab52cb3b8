"""`Plant`: the arm being controlled, behind one interface whatever engine integrates it.

A plant is reset to `(q0, v0)`, then advanced one control period at a time under a torque held
over that period (zero-order hold); in between, its true state and time can be read. Every
engine speaks Pinocchio's conventions: `q (nq,)` in Pinocchio's joint order (continuous joints
as `(cos θ, sin θ)`), `v (nv,)` [rad/s or m/s], torques `(nv,)` [N·m or N].

The integration step is fixed (`dt`) or chosen from an error `tolerance` by step doubling: on
the first `PROBE_PERIODS` periods after a reset, and again every `RECHECK_PERIODS` periods, the
period is integrated with `n` and with `2n` steps (from `n = 1`, the whole period in one step);
the difference, scaled by Richardson's factor `2^p / (2^p − 1)` of an order-`p` method, estimates
the error of an `n`-step period, `max(‖δq‖∞, T·‖δv‖∞)` [rad]. While it exceeds the tolerance `n`
doubles, unless halving the step shrank the gap less than fourfold: the dynamics then have a kink
within the period (the sign of Coulomb friction at a velocity reversal), which a finer step
does not integrate much better, and the coarser `n` is kept. The plant keeps the finest state
of a checked period and runs the next periods with `n` steps; `n` never decreases before the
next reset, so a run's step is the finest any of its checks asked for.
"""

from __future__ import annotations

import abc
import math

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector, check_dt
from smc_pin.errors import ConfigurationError, RobotLoadError
from smc_pin.robot import Robot

__all__ = ["DEFAULT_TOLERANCE", "MAX_SUBSTEPS", "PROBE_PERIODS", "RECHECK_PERIODS", "Plant"]

DEFAULT_TOLERANCE = 1e-9
"""Default error per control period [rad] of a plant that chooses its own step."""
PROBE_PERIODS = 3
"""Periods checked by step doubling after a reset."""
RECHECK_PERIODS = 100
"""Periods between two later checks."""
MAX_SUBSTEPS = 64
"""The finest step a tolerance may ask for: the period over this many steps."""


class Plant(abc.ABC):
    """A simulated arm: reset, advance under a held torque, read the true state.

    Attributes:
        robot: the plant's own model of the arm (its true parameters: payload, scaled masses);
            the controller's model may differ in parameters, not in structure.
        engine: the engine's name (`"pinocchio"`, `"mujoco"`, `"pybullet"`).
    """

    robot: Robot
    engine: str = "plant"
    order: int = 1
    """The order of the engine's integrator (4 for RK4), for the step-doubling estimate."""

    def __init__(self, robot: Robot, dt: float | None, tolerance: float | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"a plant needs a smc_pin Robot, got {type(robot).__name__}")
        if dt is not None and tolerance is not None:
            raise ConfigurationError(
                "give the plant a fixed step dt or an error tolerance to choose it, not both"
            )
        tol = None if tolerance is None else _as_float(tolerance)
        if tol is not None and not (math.isfinite(tol) and tol > 0.0):
            raise ConfigurationError(
                f"tolerance must be a positive number [rad], got {tolerance!r}"
            )
        self.robot = robot
        self._dt = None if dt is None else check_dt(dt, "dt")
        self._tolerance = tol
        self._t = 0.0
        self._period: tuple[float, int, float] | None = None  # the last period's substeps
        self._n_chosen = 1  # substeps per period the tolerance asked for since the reset
        self._periods = 0  # periods advanced since the reset

    @property
    def nq(self) -> int:
        """Size of a configuration."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of joints (size of a torque)."""
        return self.robot.nv

    @property
    def t(self) -> float:
        """The plant's time [s] since the last `reset`."""
        return self._t

    @property
    def dt(self) -> float | None:
        """The integration step [s]; None until the first `advance` when left to the plant."""
        return self._dt

    @property
    def tolerance(self) -> float | None:
        """The error per period [rad] the step is chosen from, or None for a fixed step."""
        return self._tolerance

    def _match_joints(self, engine_joints: dict[str, int], engine: str) -> list[int]:
        """The engine's index of each of the robot's joints, in Pinocchio's order, by name.

        Raises:
            RobotLoadError: the engine's movable joints are not the robot's (it lists both).
        """
        names = self.robot.joint_names
        missing = [n for n in names if n not in engine_joints]
        extra = [n for n in engine_joints if n not in names]
        if missing or extra:
            raise RobotLoadError(
                f"{engine}'s joints of {self.robot.name!r} do not match the robot's: missing "
                f"{missing}, extra {extra}; the robot's joints: {names}"
            )
        return [engine_joints[n] for n in names]

    def substeps(self, period: float) -> tuple[int, float]:
        """Integration steps per control `period` [s] and the step [s] that divides it exactly.

        A fixed step defaults to a tenth of the period (fixed at the first call); with a
        tolerance, the step the checks since the last reset chose (the whole period before the
        first `advance`).

        Raises:
            ConfigurationError: if the plant's step does not divide `period`.
        """
        last = self._period
        if last is not None and last[0] == period:  # the same period every control step
            return last[1], last[2]
        period = check_dt(period, "control period")
        if self._tolerance is not None:
            self._period = (period, self._n_chosen, period / self._n_chosen)
            return self._n_chosen, period / self._n_chosen
        if self._dt is None:
            self._dt = period / 10.0
        n = round(period / self._dt)
        if n < 1 or abs(n * self._dt - period) > 1e-9 * period:
            raise ConfigurationError(
                f"the plant step dt={self._dt} must divide the control period {period}"
            )
        self._period = (period, n, period / n)
        return n, period / n

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The true `(q (nq,), v (nv,))`, for the caller to read, not to modify.

        The simulator's per-period read: engines that can hand their own arrays without a
        copy do (`q` and `v` are the copying versions).
        """
        return self.q, self.v

    def reset(self, q0: npt.ArrayLike, v0: npt.ArrayLike | None = None) -> None:
        """Put the arm at `q0 (nq,)` with velocity `v0 (nv,)` [rad/s] (default zero); t = 0.

        Raises:
            InputError: on a wrong shape or a non-finite value (the state is left as it was).
        """
        q = self.robot.check_configuration(q0, "q0")
        v = np.zeros(self.nv) if v0 is None else as_vector(v0, self.nv, "v0").copy()
        self._set_state(q, v)
        self._t = 0.0
        self._n_chosen, self._periods, self._period = 1, 0, None

    def advance(self, u: npt.ArrayLike, period: float) -> None:
        """Advance by `period` [s] under the torque `u (nv,)` [N·m], held over the period.

        Raises:
            InputError: on a wrong shape or a non-finite torque (nothing is advanced).
            ConfigurationError: if the plant step does not divide `period`.
        """
        tau = as_vector(u, self.nv, "torque")
        n, h = self.substeps(period)
        if self._tolerance is None:
            self._advance(tau, n, h)
            self._t += n * h
            return
        periods = self._periods
        self._periods = periods + 1
        if periods < PROBE_PERIODS or periods % RECHECK_PERIODS == 0:
            self._choose_substeps(tau, period, self._tolerance)
        else:
            self._advance(tau, n, h)
        self._t += period

    def _choose_substeps(self, u: np.ndarray, period: float, tol: float) -> None:
        """Step doubling over one period from the chosen substeps (the module's docstring).

        Leaves the plant at the end of the period integrated with the finest step tried.
        """
        start = self._snapshot()
        richardson = 2.0**self.order / (2.0**self.order - 1.0)
        n = self._n_chosen
        self._advance(u, n, period / n)
        q_n, v_n = (x.copy() for x in self.read())
        gap_coarser = math.inf  # the gap between the n/2- and the n-step runs
        while True:
            self._restore(start)
            self._advance(u, 2 * n, period / (2 * n))
            q_2n, v_2n = self.read()
            gap = max(float(np.max(np.abs(q_2n - q_n))), period * float(np.max(np.abs(v_2n - v_n))))
            if richardson * gap <= tol or not math.isfinite(gap):  # diverged: simulate says
                break
            if gap > gap_coarser / 4.0:  # halving the step does not pay: a kink in the
                n //= 2  # dynamics within the period (Coulomb friction's sign), not smoothness
                break
            n *= 2
            if n >= MAX_SUBSTEPS:
                break
            q_n, v_n, gap_coarser = q_2n.copy(), v_2n.copy(), gap
        if n != self._n_chosen:
            self._n_chosen, self._period = n, None

    @property
    @abc.abstractmethod
    def q(self) -> np.ndarray:
        """The true configuration `(nq,)`, Pinocchio's order and convention (a copy)."""

    @property
    @abc.abstractmethod
    def v(self) -> np.ndarray:
        """The true velocity `(nv,)` [rad/s], Pinocchio's order (a copy)."""

    @abc.abstractmethod
    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """The engine's joint-space inertia `M(q)` `(nv, nv)` [kg·m²], Pinocchio's order.

        For checks against the controller's model; it may move the plant's state.
        """

    @abc.abstractmethod
    def bias_torque(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> np.ndarray:
        """The engine's `C(q, v) v + g(q)` `(nv,)` [N·m] (gravity alone with `v` None).

        For checks against the controller's model; it may move the plant's state.
        """

    @abc.abstractmethod
    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the engine's state from a checked `q (nq,)` and `v (nv,)`."""

    @abc.abstractmethod
    def _advance(self, u: np.ndarray, n: int, h: float) -> None:
        """`n` engine steps of `h` [s] under the checked torque `u (nv,)`, starting at `self.t`."""

    def _snapshot(self) -> object:
        """The engine's integration state, for `_restore` (plants that take a tolerance)."""
        raise ConfigurationError(f"the {self.engine} plant has a fixed step only")

    def _restore(self, snapshot: object) -> None:
        """Put the engine back at a `_snapshot` (plants that take a tolerance)."""
        raise ConfigurationError(f"the {self.engine} plant has a fixed step only")

    def close(self) -> None:  # noqa: B027 - engines without resources need nothing
        """Release the engine's resources (a PyBullet client); the plant is unusable after."""


def _as_float(value: object) -> float:
    """`float(value)`, NaN for what is not a number (the caller's check words the error)."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan
