"""The switching law with bound estimation, shared by the joint and Cartesian controllers.

Given the regressor Φ `(nv, m)` and the sliding variable `s` `(nv,)` of a control period, the law
returns the torque and integrates the adaptation laws over the period:

- plain (eqs. 8–10): `u = Φ (α₀ + ψ) − K_d s`, `ψ_i = −η̂_i sgn(y_i)`, `η̂̇_i = Γ_i abs(y_i)`,
  with `y = Φᵀ s` and `α₀ = 0` (the paper) or a nominal parameter vector;
- robust (eqs. 17–21): in addition `− σ̂0 s − σ̂1 sgn(s)`, `σ̂̇0 = ζ0 ‖s‖²`, `σ̂̇1 = ζ1 ‖s‖`;
- boundary layer (eqs. 29–31), `φ_j` per joint: `s_φ,j = s_j − φ_j sat(s_j / φ_j)` replaces `s` in
  the feedback and in the adaptation (which then stops inside the layer), and the sign of `y_i`
  becomes `sat(y_i / ε_i)` with `ε_i = Σ_j φ_j abs(Φ_ji)`: the layer in `y` that corresponds to
  `abs(s_j) ≤ φ_j` (a layer `sat(y_i / φ)` taken directly would be far thinner and would not
  remove the chattering). With the robust law, `sgn(s)` becomes `sat(s / φ)` and `σ̂0` acts on `s_φ`.

The adaptation is integrated by explicit Euler over the control period, after the torque has
been computed with the current estimates.

Beyond the paper, for sampled control on real arms: `inertia_scaled` gains (`K_d = L K Lᵀ` with
the model's `M(q) = L Lᵀ`), a `layer_bandwidth` that widens the layer in `y` when the switching
term's gain would exceed what the control rate supports, and torque limits with anti-windup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from smc_pin._validation import as_gain_matrix, as_positive_vector
from smc_pin.errors import ConfigurationError

_potrf, _trtri = scipy.linalg.lapack.dpotrf, scipy.linalg.lapack.dtrtri

__all__ = ["BoundEstimationLaw", "RobustGains", "sat"]


def sat(x: npt.ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
    """The saturation of Sec. III-C with unit thickness: `clip(x, −1, 1)`."""
    return np.clip(x, -1.0, 1.0, out=out)


@dataclass(frozen=True)
class RobustGains:
    """Gains of the robust law (17)–(21).

    Attributes:
        zeta0: adaptation rate ζ0 > 0 of σ̂0 (`σ̂̇0 = ζ0 ‖s‖²`).
        zeta1: adaptation rate ζ1 > 0 of σ̂1 (`σ̂̇1 = ζ1 ‖s‖`).
        sigma0: initial σ̂0 ≥ 0 [N·m·s/rad].
        sigma1: initial σ̂1 ≥ 0 [N·m].
    """

    zeta0: float
    zeta1: float
    sigma0: float = 0.0
    sigma1: float = 0.0

    def __post_init__(self) -> None:
        for name in ("zeta0", "zeta1"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ConfigurationError(f"robust {name} must be finite and > 0, got {value!r}")
        for name in ("sigma0", "sigma1"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ConfigurationError(f"robust {name} must be finite and >= 0, got {value!r}")


class BoundEstimationLaw:
    """Switching control with bound estimation. Implements eqs. (8)–(10), (17)–(21), (29)–(31).

    Args:
        n_joints: nv, the size of `s` and of the torque.
        n_params: m, the number of columns of Φ.
        Kd: the feedback gain K_d, positive definite: scalar, `(nv,)` or `(nv, nv)` [N·m·s/rad].
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)` (units of α_i).
        boundary_layer: φ_j > 0 [rad/s], scalar or `(nv,)`; None for the discontinuous law.
        robust: the gains of the robust law (17)–(21), or None.
        alpha0: nominal parameters `(m,)` (beyond the paper; η̂ then bounds `abs(α − α₀)`), or
            None for the paper's law (`α₀ = 0`).
        layer_bandwidth: beyond the paper, for sampled control: the largest bandwidth [1/s]
            the switching term may add inside the layer (`_widen_layer`); None to keep ε as is.
        layer_inertia: the constant inertia `(nv, nv)` [kg·m²] that bandwidth is measured
            against, unless `inertia_scaled` (then `set_inertia` gives it every step).
        inertia_scaled: `Kd` is per unit inertia [1/s]: `K_d = L Kd Lᵀ` with `M(q) = L Lᵀ`
            given by `set_inertia` each step (a time-varying positive definite K_d; the proof
            of Theorem 1 holds as it is).
        torque_limit: `(nv,)` or scalar [N·m]: a torque beyond ±limit on any joint is scaled
            down as a whole vector until it fits, and the adaptation is frozen in that period
            (anti-windup). None: no limit.
        adaptive: False for classic sliding mode control with fixed bounds `eta0` (no
            adaptation of η̂ or σ̂; `Gamma` is then unused).
        eta_max: beyond the paper: an upper bound `(m,)` or scalar on each η̂_i (projection);
            None: unbounded, as in the paper.
        leakage: beyond the paper: σ-modification `η̂̇ = Γ abs(y) − leakage (η̂ − η̂(0))`
            [1/s]; with noise the estimates then stay bounded (ultimate boundedness replaces
            the asymptotic result of Theorem 1). 0: the paper's law.

    Raises:
        ConfigurationError: on a gain of the wrong shape, a non-positive rate or thickness, or
            a K_d that is not positive definite.
    """

    def __init__(
        self,
        n_joints: int,
        n_params: int,
        Kd: npt.ArrayLike,
        Gamma: npt.ArrayLike,
        eta0: npt.ArrayLike,
        boundary_layer: npt.ArrayLike | None = None,
        robust: RobustGains | None = None,
        alpha0: npt.ArrayLike | None = None,
        layer_bandwidth: float | None = None,
        layer_inertia: npt.ArrayLike | None = None,
        inertia_scaled: bool = False,
        torque_limit: npt.ArrayLike | None = None,
        adaptive: bool = True,
        eta_max: npt.ArrayLike | None = None,
        leakage: float = 0.0,
    ) -> None:
        n, m = n_joints, n_params
        self.adaptive = bool(adaptive)
        self.eta_max = None if eta_max is None else as_positive_vector(eta_max, m, "eta_max")
        if not np.isfinite(leakage) or leakage < 0:
            raise ConfigurationError(f"leakage must be finite and >= 0 [1/s], got {leakage!r}")
        self.leakage = float(leakage)
        self.torque_limit = (
            None if torque_limit is None else as_positive_vector(torque_limit, n, "torque_limit")
        )
        self.saturated = False
        self.Kd = as_gain_matrix(Kd, n, "Kd")
        self.inertia_scaled = bool(inertia_scaled)
        self.Kd_relative = self.Kd.copy()
        diag = float(self.Kd[0, 0])
        self._kd_scalar = diag if np.array_equal(self.Kd, diag * np.eye(n)) else None
        self.Gamma = as_positive_vector(Gamma, m, "Gamma")
        self.eta0 = as_positive_vector(eta0, m, "eta0", allow_zero=True)
        self.boundary_layer = (
            None
            if boundary_layer is None
            else as_positive_vector(boundary_layer, n, "boundary_layer")
        )
        if robust is not None and not isinstance(robust, RobustGains):
            raise ConfigurationError(f"robust must be a RobustGains, got {type(robust).__name__}")
        self.robust = robust
        if alpha0 is None:
            self.alpha0: np.ndarray | None = None
        else:
            a0 = np.asarray(alpha0, dtype=float)
            if a0.shape != (m,) or not np.all(np.isfinite(a0)):
                raise ConfigurationError(f"nominal parameters must be finite with shape ({m},)")
            self.alpha0 = a0.copy()
        self.n_joints, self.n_params = n, m
        self.layer_bandwidth = None if layer_bandwidth is None else float(layer_bandwidth)
        self._l_inv: np.ndarray | None = None
        if self.layer_bandwidth is not None:
            if self.boundary_layer is None:
                raise ConfigurationError("layer_bandwidth needs a boundary_layer")
            if not np.isfinite(self.layer_bandwidth) or self.layer_bandwidth <= 0:
                raise ConfigurationError(f"layer_bandwidth must be > 0, got {layer_bandwidth!r}")
            if layer_inertia is None and not self.inertia_scaled:
                raise ConfigurationError("layer_bandwidth needs layer_inertia or inertia_scaled")
            self._w_phi = np.empty((n, m))
            self._w_scaled = np.empty((n, m))
            self._g_norm = np.empty((n, n))
            self._gain = np.empty(m)
        if layer_inertia is not None:
            self.set_inertia(as_gain_matrix(layer_inertia, n, "layer_inertia"), gains=False)
        # state
        self.eta = self.eta0.copy()
        self.sigma = np.zeros(2)
        self.Phi_T_s = np.zeros(m)
        self.s_phi = np.zeros(n)
        # work buffers
        self._abs_phi = np.empty((n, m))
        self._eps = np.empty(m)
        self._w = np.empty(m)
        self._coef = np.empty(m)
        self._rate = np.empty(m)
        self._sat_s = np.empty(n)
        self._tmp = np.empty(n)
        self.reset()

    def reset(self) -> None:
        """Restore η̂(0), σ̂(0) and clear `Phi_T_s` and `s_phi`."""
        self.eta[:] = self.eta0
        if self.robust is not None:
            self.sigma[:] = (self.robust.sigma0, self.robust.sigma1)
        else:
            self.sigma[:] = 0.0
        self.Phi_T_s[:] = 0.0
        self.s_phi[:] = 0.0

    def set_inertia(self, M: np.ndarray, *, gains: bool = True) -> None:
        """Take the model's inertia `M` `(nv, nv)` [kg·m²] at the current configuration.

        With `inertia_scaled`, `K_d = L K_rel Lᵀ` (`M = L Lᵀ`, `K_rel` the `Kd` given, per unit
        inertia [1/s]; `k M` when `K_rel = k I`): the same bandwidth on every joint whatever
        its inertia. The layer bandwidth (`layer_bandwidth`) is measured against the same `M`.

        Raises:
            ConfigurationError: if `M` is not positive definite.
        """
        if gains and self.inertia_scaled and self._kd_scalar is not None:
            np.multiply(M, self._kd_scalar, out=self.Kd)
            if self.layer_bandwidth is None:
                return
        chol, info = _potrf(M, lower=1, clean=1)
        if info != 0:
            raise ConfigurationError("the inertia matrix is not positive definite")
        if gains and self.inertia_scaled and self._kd_scalar is None:
            np.dot(chol, self.Kd_relative, out=self.Kd)
            self.Kd[:] = self.Kd @ chol.T
        if self.layer_bandwidth is not None:
            self._l_inv, info = _trtri(chol, lower=1)

    def _widen_layer(self, Phi: np.ndarray) -> None:
        """Widen ε so that the switching term's gain in s stays within the rate's bandwidth.

        Inside the layer the switching term is linear in s with gain
        `G = Σ_i (η̂_i / ε_i) Φ_i Φ_iᵀ`. With `M = L Lᵀ`, the Frobenius norm of
        `L⁻¹ G L⁻ᵀ = W diag(η̂ / ε) Wᵀ` (`W = L⁻¹ Φ`) bounds the largest eigenvalue of `M⁻¹ G`,
        the bandwidth the switching term adds [1/s]. When it exceeds `layer_bandwidth`, every
        ε_i is scaled up by the same factor so that it does not.
        """
        assert self._l_inv is not None and self.layer_bandwidth is not None
        w, scaled = self._w_phi, self._w_scaled
        np.dot(self._l_inv, Phi, out=w)
        np.divide(self.eta, self._eps, out=self._gain)
        np.multiply(w, self._gain, out=scaled)
        np.dot(scaled, w.T, out=self._g_norm)
        total = float(np.linalg.norm(self._g_norm))
        if total > self.layer_bandwidth:
            self._eps *= total / self.layer_bandwidth

    def torque(self, Phi: np.ndarray, s: np.ndarray, dt: float, out: np.ndarray) -> np.ndarray:
        """The torque of one control period, then the adaptation over it.

        Implements eqs. (8)–(10); (17)–(21) with `robust`; (29)–(31) with a boundary layer.

        Args:
            Phi: the regressor Φ `(nv, m)` at `(q, q̇, q̇_r, q̈_r)`.
            s: the sliding variable `(nv,)` [rad/s].
            dt: the control period [s] over which the adaptation laws are integrated.
            out: `(nv,)` array that receives the torque [N·m].

        Returns:
            `out`.
        """
        y, w, phi = self.Phi_T_s, self._w, self.boundary_layer
        np.dot(s, Phi, out=y)  # y = Φᵀ s
        if phi is None:
            np.sign(y, out=w)
            s_fb = s
        else:
            np.divide(s, phi, out=self._sat_s)
            sat(self._sat_s, out=self._sat_s)
            np.multiply(phi, self._sat_s, out=self.s_phi)
            np.subtract(s, self.s_phi, out=self.s_phi)  # s_φ = s − φ sat(s/φ)
            np.abs(Phi, out=self._abs_phi)
            np.dot(phi, self._abs_phi, out=self._eps)  # ε_i = Σ_j φ_j abs(Φ_ji)
            np.maximum(self._eps, 1e-300, out=self._eps)
            if self._l_inv is not None:
                self._widen_layer(Phi)
            np.divide(y, self._eps, out=w)
            sat(w, out=w)
            s_fb = self.s_phi
        # u = Φ (α₀ − η̂ ⊙ w) − K_d s_fb
        coef = self._coef
        np.multiply(self.eta, w, out=coef)
        np.negative(coef, out=coef)
        if self.alpha0 is not None:
            coef += self.alpha0
        np.dot(Phi, coef, out=out)
        np.dot(self.Kd, s_fb, out=self._tmp)
        out -= self._tmp
        if self.robust is not None:
            np.multiply(s_fb, self.sigma[0], out=self._tmp)
            out -= self._tmp
            if phi is None:
                np.sign(s, out=self._tmp)
            else:
                self._tmp[:] = self._sat_s
            self._tmp *= self.sigma[1]
            out -= self._tmp
        if self.torque_limit is not None:
            np.abs(out, out=self._tmp)
            np.divide(self._tmp, self.torque_limit, out=self._tmp)
            excess = float(np.max(self._tmp))
            self.saturated = excess > 1.0
            if self.saturated:
                # scale the whole vector: clipping joint by joint would break the coupling
                # the torque compensates, and destabilise light distal joints
                out /= excess
                return out  # anti-windup: no adaptation while the torque is saturated
        if not self.adaptive:
            return out
        # adaptation: η̂̇ = Γ abs(Φᵀ s_adapt), σ̂̇0 = ζ0 ‖s_adapt‖², σ̂̇1 = ζ1 ‖s_adapt‖
        if phi is None:
            np.abs(y, out=self._rate)
        else:
            np.dot(s_fb, Phi, out=self._rate)
            np.abs(self._rate, out=self._rate)
        self._rate *= self.Gamma
        if self.leakage:
            self._rate -= self.leakage * (self.eta - self.eta0)
        self._rate *= dt
        self.eta += self._rate
        if self.eta_max is not None:
            np.minimum(self.eta, self.eta_max, out=self.eta)
        if self.leakage:
            np.maximum(self.eta, 0.0, out=self.eta)
        if self.robust is not None:
            norm = float(np.linalg.norm(s_fb))
            self.sigma[0] += dt * self.robust.zeta0 * norm * norm
            self.sigma[1] += dt * self.robust.zeta1 * norm
        return out
