"""`Regressor`: the interface every regressor Φ of Property 1 (eq. 7) offers the controllers."""

from __future__ import annotations

import abc

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector
from smc_pin.robot import Robot

__all__ = ["Regressor"]


class Regressor(abc.ABC):
    """A linear parameterization `Φ(q, q̇, q̇_r, q̈_r)·α = M(q) q̈_r + C(q, q̇) q̇_r + g(q)`.

    Implements eq. (7). Subclasses fill `_compute`; `__call__` checks the inputs and returns a
    fresh array, or writes into `out` (the controllers pass a preallocated one).

    Attributes:
        robot: the robot the regressor was built for (its kinematics fix Φ).
        n_params: the number m of parameters (columns of Φ).
        basis: a short name of the parameter basis (`"standard"`, `"base"`, `"paper"`).
    """

    robot: Robot
    n_params: int
    basis: str

    @property
    def nq(self) -> int:
        """Size of a configuration."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of joints (rows of Φ)."""
        return self.robot.nv

    def __call__(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        v_r: npt.ArrayLike,
        a_r: npt.ArrayLike,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Evaluate Φ. Implements eq. (7).

        Args:
            q: configuration `(nq,)` [rad or m].
            v: measured joint velocity q̇ `(nv,)` [rad/s], the one inside `C(q, q̇)`.
            v_r: reference velocity q̇_r `(nv,)` [rad/s].
            a_r: reference acceleration q̈_r `(nv,)` [rad/s²].
            out: optional `(nv, n_params)` array to write Φ into (no allocation).

        Returns:
            Φ `(nv, n_params)`; `Φ·α` is in [N·m] (or [N] for prismatic joints).

        Raises:
            InputError: on a wrong shape or a non-finite value.
        """
        nv = self.nv
        qa = as_vector(q, self.nq, "q")
        va = as_vector(v, nv, "v")
        vra = as_vector(v_r, nv, "v_r")
        ara = as_vector(a_r, nv, "a_r")
        if out is None:
            out = np.empty((nv, self.n_params))
        elif out.shape != (nv, self.n_params):
            raise ValueError(f"out must have shape ({nv}, {self.n_params}), got {out.shape}")
        self.compute_into(qa, va, vra, ara, out)
        return out

    @abc.abstractmethod
    def compute_into(
        self, q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray, out: np.ndarray
    ) -> None:
        """Write Φ into `out` `(nv, n_params)`: the unchecked fast path of `__call__`.

        The inputs must already be finite float arrays of the right shapes (the controllers
        check them once per step).
        """

    def describe(self) -> dict[str, object]:
        """The regressor as JSON-friendly fields (what a gains file records to name it)."""
        return {"regressor": type(self).__name__, "basis": self.basis}

    @abc.abstractmethod
    def parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The parameter vector α `(n_params,)` of `robot` in this regressor's basis.

        Args:
            robot: a robot with the same kinematic structure (for instance the plant with a
                payload); default: `self.robot`.

        Raises:
            ConfigurationError: if `robot` does not have the structure of `self.robot`.
        """
