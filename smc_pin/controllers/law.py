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

The arithmetic of a period is one compiled kernel (`_torque_kernel`, see `smc_pin._jit`); the
class validates the gains, owns the state and hands the kernel its arrays, grouped by size:
`(6, nv, nv)` matrices, `(_P_ROWS, m)` per-parameter rows, `(_J_ROWS, nv)` per-joint rows and
scalars, each row named by an index constant below. The public attributes are views of them.
(Named records were measured instead: numba takes NamedTuples of arrays and scalars, but types
and unboxes them on every call, about 3.5 µs here, which made a `JointSMC.auto` step on Panda
29 % slower in one interleaved run of the bench's timing code. The index constants stay.)

Beyond the paper, for sampled control on real arms: `inertia_scaled` gains (`K_d = L K Lᵀ` with
the model's `M(q) = L Lᵀ`), a `layer_bandwidth` that widens the layer in `y` when the switching
term's gain would exceed what the control rate supports, and torque limits with anti-windup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin._jit import jit
from smc_pin._validation import as_gain_matrix, as_positive_vector
from smc_pin.errors import ConfigurationError

__all__ = ["BoundEstimationLaw", "RobustGains", "TorqueRateLimiter", "sat"]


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
        torque_rate_limit: beyond the paper, for real drives: τ̇_max `(nv,)` or scalar
            [N·m/s]. The torque is then a state that moves toward the law's demand by at most
            `τ̇_max T` per robot period T from the torque held (`hold`, `sync`), whatever
            period a step is given (after a missed tick, the robot still allows `τ̇_max T`
            from the torque it last received); T is the first step's period. The adaptation
            is frozen in a period where it had to (conditional integration: no windup against
            the rate limit). None: no limit.
        feedback_limit: beyond the paper: `(nv,)` or scalar [N·m], the largest feedback torque
            `K_d s` (with the robust terms) per joint, the vector scaled down as a whole to fit:
            with a rate-limited torque, the feedback must not ask for changes the torque state
            cannot follow (the loop `s → K_d s → τ̇` would otherwise lose stability through
            the rate limit's lag). None: unbounded.
        torque_bandwidth: beyond the paper, with `torque_rate_limit`: the torque state moves
            toward the demand by the share `1 − exp(−ω_τ dt)` per period (a first-order lag
            of bandwidth ω_τ [rad/s], which filters what noise the demand carries), then by at
            most `τ̇_max dt`. None: the whole way (rate limit only).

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
        torque_rate_limit: npt.ArrayLike | None = None,
        feedback_limit: npt.ArrayLike | None = None,
        torque_bandwidth: float | None = None,
    ) -> None:
        n, m = n_joints, n_params
        self.n_joints, self.n_params = n, m
        if robust is not None and not isinstance(robust, RobustGains):
            raise ConfigurationError(f"robust must be a RobustGains, got {type(robust).__name__}")
        if not np.isfinite(leakage) or leakage < 0:
            raise ConfigurationError(f"leakage must be finite and >= 0 [1/s], got {leakage!r}")
        if layer_bandwidth is not None:
            if boundary_layer is None:
                raise ConfigurationError("layer_bandwidth needs a boundary_layer")
            if not np.isfinite(layer_bandwidth) or layer_bandwidth <= 0:
                raise ConfigurationError(f"layer_bandwidth must be > 0, got {layer_bandwidth!r}")
            if layer_inertia is None and not inertia_scaled:
                raise ConfigurationError("layer_bandwidth needs layer_inertia or inertia_scaled")
        kd = as_gain_matrix(Kd, n, "Kd")
        gamma = as_positive_vector(Gamma, m, "Gamma")
        eta_init = as_positive_vector(eta0, m, "eta0", allow_zero=True)
        cap = None if eta_max is None else as_positive_vector(eta_max, m, "eta_max")
        layer = (
            None
            if boundary_layer is None
            else as_positive_vector(boundary_layer, n, "boundary_layer")
        )
        limit = (
            None if torque_limit is None else as_positive_vector(torque_limit, n, "torque_limit")
        )
        rate_limit = (
            None
            if torque_rate_limit is None
            else as_positive_vector(torque_rate_limit, n, "torque_rate_limit")
        )
        if alpha0 is not None:
            a0 = np.asarray(alpha0, dtype=float)
            if a0.shape != (m,) or not np.all(np.isfinite(a0)):
                raise ConfigurationError(f"nominal parameters must be finite with shape ({m},)")
        inertia = (
            None if layer_inertia is None else as_gain_matrix(layer_inertia, n, "layer_inertia")
        )

        # the kernel's arrays; the attributes below are views of them
        self._mats = np.zeros((_N_MATS, n, n))
        self._per_param = np.zeros((_P_ROWS, m))
        self._per_joint = np.zeros((_J_ROWS, n))
        self._scalars = np.zeros(_N_SCALARS)
        self._flags = np.zeros(_N_FLAGS, dtype=np.int64)
        self._work = np.zeros((n, m))
        self._no_inertia = np.zeros((0, 0))
        self.Kd = self._mats[_KD]
        self.Kd_relative = self._mats[_KD_REL]
        self.Kd[:] = kd
        self.Kd_relative[:] = kd
        self.Gamma = self._per_param[_GAMMA]
        self.Gamma[:] = gamma
        self.eta0 = self._per_param[_ETA0]
        self.eta0[:] = eta_init
        self.eta = self._per_param[_ETA]
        self.Phi_T_s = self._per_param[_Y]
        self.s_phi = self._per_joint[_S_PHI]
        self.sigma = self._scalars[_SIGMA0 : _SIGMA1 + 1]
        self.alpha0: np.ndarray | None = None
        if alpha0 is not None:
            self.alpha0 = self._per_param[_ALPHA0]
            self.alpha0[:] = a0
        self.eta_max: np.ndarray | None = None
        if cap is not None:
            self.eta_max = self._per_param[_ETA_MAX]
            self.eta_max[:] = cap
        self.boundary_layer: np.ndarray | None = None
        if layer is not None:
            self.boundary_layer = self._per_joint[_PHI]
            self.boundary_layer[:] = layer
        self.torque_limit: np.ndarray | None = None
        if limit is not None:
            self.torque_limit = self._per_joint[_LIMIT]
            self.torque_limit[:] = limit
        self.torque_rate_limit: np.ndarray | None = None
        if rate_limit is not None:
            self.torque_rate_limit = self._per_joint[_RATE_LIMIT]
            self.torque_rate_limit[:] = rate_limit
        self.held = self._per_joint[_HELD]
        self._held0: np.ndarray | None = None
        self.feedforward = self._per_joint[_FEED]
        self.feedback = self._per_joint[_FB]
        self.feedback_limit: np.ndarray | None = None
        if feedback_limit is not None:
            self.feedback_limit = self._per_joint[_FB_LIMIT]
            self.feedback_limit[:] = as_positive_vector(feedback_limit, n, "feedback_limit")
        self.robust = robust
        self.adaptive = bool(adaptive)
        self.leakage = float(leakage)
        self.layer_bandwidth = None if layer_bandwidth is None else float(layer_bandwidth)
        self.inertia_scaled = bool(inertia_scaled)
        diag = float(kd[0, 0])
        self._kd_scalar = diag if np.array_equal(kd, diag * np.eye(n)) else None
        self.saturated = False
        self.rate_limited = False
        self.feedback_limited = False

        flags, scalars = self._flags, self._scalars
        flags[_HAS_LAYER] = layer is not None
        flags[_ROBUST] = robust is not None
        flags[_NOMINAL] = alpha0 is not None
        flags[_HAS_LIMIT] = limit is not None
        flags[_ADAPTIVE] = self.adaptive
        flags[_HAS_ETA_MAX] = cap is not None
        flags[_WIDEN] = self.layer_bandwidth is not None
        flags[_SCALE_GAINS] = self.inertia_scaled
        flags[_KD_IS_SCALAR] = self._kd_scalar is not None
        flags[_HAS_RATE] = rate_limit is not None
        flags[_HAS_FB_LIMIT] = feedback_limit is not None
        scalars[_LEAKAGE] = self.leakage
        if torque_bandwidth is not None and not (
            np.isfinite(torque_bandwidth) and torque_bandwidth > 0
        ):
            raise ConfigurationError(
                f"torque_bandwidth must be None or > 0 [rad/s], got {torque_bandwidth!r}"
            )
        if torque_bandwidth is not None and rate_limit is None:
            raise ConfigurationError("torque_bandwidth needs a torque_rate_limit")
        self.torque_bandwidth = None if torque_bandwidth is None else float(torque_bandwidth)
        scalars[_TORQUE_BW] = self.torque_bandwidth or 0.0
        scalars[_BANDWIDTH] = self.layer_bandwidth or 0.0
        scalars[_KD_SCALAR] = self._kd_scalar or 0.0
        if robust is not None:
            scalars[_ZETA0], scalars[_ZETA1] = robust.zeta0, robust.zeta1
        if inertia is not None:
            self.set_inertia(inertia, gains=False)
        self.reset()

    def reset(self) -> None:
        """Restore η̂(0), σ̂(0), the torque given to `hold` (if any); clear `Phi_T_s`, `s_phi`."""
        self.eta[:] = self.eta0
        if self.robust is not None:
            self.sigma[:] = (self.robust.sigma0, self.robust.sigma1)
        else:
            self.sigma[:] = 0.0
        self.Phi_T_s[:] = 0.0
        self.s_phi[:] = 0.0
        self.saturated = False
        self.rate_limited = False
        self._scalars[_PERIOD] = 0.0  # the next run's first step gives the robot's period
        if self._held0 is None:
            self.held[:] = 0.0
            self._flags[_HELD_KNOWN] = 0
        else:
            self.held[:] = self._held0
            self._flags[_HELD_KNOWN] = 1

    @property
    def held_known(self) -> bool:
        """Whether the torque held before the next period is known (`hold` or a past period)."""
        return bool(self._flags[_HELD_KNOWN])

    def hold(self, u0: np.ndarray, *, keep: bool = True) -> None:
        """The start torque `u0 (nv,)` [N·m]: the drive holds it before the first period.

        With a `torque_rate_limit`, the next torque starts from it, and `reset` returns to it
        (the start of the next run). `keep=False` is `sync`.
        """
        if not keep:
            self.sync(u0)
            return
        self.sync(u0)
        self._held0 = self.held.copy()

    def sync(self, tau: np.ndarray) -> None:
        """The torque `tau (nv,)` [N·m] the joint received in the last period, mid-run.

        With a `torque_rate_limit`, the next torque moves from it (a safety layer cut the last
        command, or a tick was missed). It never changes what `reset` restores (`hold`).
        """
        held = np.asarray(tau, dtype=float)
        if self.torque_limit is not None:
            held = np.clip(held, -self.torque_limit, self.torque_limit)
        self.held[:] = held
        self._flags[_HELD_KNOWN] = 1

    def set_inertia(self, M: np.ndarray, *, gains: bool = True) -> None:
        """Take the model's inertia `M` `(nv, nv)` [kg·m²] at the current configuration.

        With `inertia_scaled`, `K_d = L K_rel Lᵀ` (`M = L Lᵀ`, `K_rel` the `Kd` given, per unit
        inertia [1/s]; `k M` when `K_rel = k I`): the same bandwidth on every joint whatever
        its inertia. The layer bandwidth (`layer_bandwidth`) is measured against the same `M`.
        `gains=False` takes `M` for the layer bandwidth only. Only the upper triangle of `M` is
        read (what `pin.crba` fills).

        Raises:
            ConfigurationError: if `M` is not positive definite.
        """
        mat = np.ascontiguousarray(M, dtype=float)
        if not _set_inertia(mat, self._mats, self._flags, self._scalars, gains):
            raise ConfigurationError("the inertia matrix is not positive definite")

    def torque(
        self,
        Phi: np.ndarray,
        s: np.ndarray,
        dt: float,
        out: np.ndarray,
        M: np.ndarray | None = None,
    ) -> np.ndarray:
        """The torque of one control period, then the adaptation over it.

        Implements eqs. (8)–(10); (17)–(21) with `robust`; (29)–(31) with a boundary layer.

        Args:
            Phi: the regressor Φ `(nv, m)` at `(q, q̇, q̇_r, q̈_r)`, float64, C-contiguous.
            s: the sliding variable `(nv,)` [rad/s].
            dt: the control period [s] over which the adaptation laws are integrated.
            out: `(nv,)` array that receives the torque [N·m].
            M: the model's inertia `(nv, nv)` [kg·m²] at this step (`set_inertia` first), or
                None to keep the last one.

        Returns:
            `out`.

        Raises:
            ConfigurationError: if `M` is not positive definite (nothing is changed).
        """
        status = _torque_kernel(
            Phi,
            s,
            dt,
            out,
            self._no_inertia if M is None else M,
            self._mats,
            self._per_param,
            self._per_joint,
            self._scalars,
            self._flags,
            self._work,
        )
        if status < 0:
            raise ConfigurationError("the inertia matrix is not positive definite")
        self.saturated = (status & 1) == 1
        self.rate_limited = (status & 2) == 2
        self.feedback_limited = (status & 4) == 4
        return out


# --- the kernel's array layout -------------------------------------------------------------
# (6, nv, nv) matrices
_KD, _KD_REL, _L_INV, _CHOL, _GAIN, _TMP = range(6)
_N_MATS = 6
# (_P_ROWS, m) per-parameter rows: constants, state (η̂, y = Φᵀ s) and scratch
_GAMMA, _ETA0, _ALPHA0, _ETA_MAX, _ETA, _Y, _EPS, _W, _RATE = range(9)
_P_ROWS = 9
# (_J_ROWS, nv) per-joint rows: constants, state (s_φ, the held torque) and scratch
_PHI, _LIMIT, _S_PHI, _SAT_S, _RATE_LIMIT, _HELD, _FB_LIMIT, _FEED, _FB = range(9)
_J_ROWS = 9
# scalars: constants and the robust state (σ̂0, σ̂1)
_LEAKAGE, _BANDWIDTH, _KD_SCALAR, _ZETA0, _ZETA1, _SIGMA0, _SIGMA1, _TORQUE_BW, _PERIOD = range(9)
_N_SCALARS = 9
# flags (0 or 1)
(
    _HAS_LAYER,
    _ROBUST,
    _NOMINAL,
    _HAS_LIMIT,
    _ADAPTIVE,
    _HAS_ETA_MAX,
    _WIDEN,
    _SCALE_GAINS,
    _KD_IS_SCALAR,
    _HAS_RATE,
    _HELD_KNOWN,
    _HAS_FB_LIMIT,
) = range(12)
_N_FLAGS = 12


@jit
def _cholesky(M: np.ndarray, L: np.ndarray) -> bool:
    """`M = L Lᵀ` into the lower triangle of `L` (upper zeroed); False if M is not PD.

    Reads the upper triangle of `M` only.
    """
    n = M.shape[0]
    L[:] = 0.0
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:  # also catches NaN
            return False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            acc = M[j, i]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@jit
def _set_inertia(
    M: np.ndarray, mats: np.ndarray, flags: np.ndarray, scalars: np.ndarray, gains: bool
) -> bool:
    """`K_d` from `M` (inertia-scaled gains) and `L⁻¹` (layer bandwidth); False if M not PD.

    Reads the upper triangle of `M` only (`pin.crba` fills no more). Nothing is written when
    `M` is not positive definite.
    """
    n = M.shape[0]
    scale = gains and flags[_SCALE_GAINS] == 1
    chol = mats[_CHOL]
    # K_d = k M needs no factor (M is the caller's, trusted PD) unless L⁻¹ is wanted
    if (not scale or flags[_KD_IS_SCALAR] == 0 or flags[_WIDEN] == 1) and not _cholesky(M, chol):
        return False
    if scale:
        kd = mats[_KD]
        if flags[_KD_IS_SCALAR] == 1:
            for i in range(n):
                for j in range(i, n):
                    kd[i, j] = scalars[_KD_SCALAR] * M[i, j]
                    kd[j, i] = kd[i, j]
        else:
            kd[:] = chol @ mats[_KD_REL] @ chol.T
    if flags[_WIDEN] == 1:  # L⁻¹ by forward substitution, column by column
        l_inv = mats[_L_INV]
        l_inv[:] = 0.0
        for c in range(n):
            l_inv[c, c] = 1.0 / chol[c, c]
            for i in range(c + 1, n):
                acc = 0.0
                for k in range(c, i):
                    acc -= chol[i, k] * l_inv[k, c]
                l_inv[i, c] = acc / chol[i, i]
    return True


@jit
def _torque_kernel(
    Phi: np.ndarray,
    s: np.ndarray,
    dt: float,
    out: np.ndarray,
    M: np.ndarray,
    mats: np.ndarray,
    per_param: np.ndarray,
    per_joint: np.ndarray,
    scalars: np.ndarray,
    flags: np.ndarray,
    work: np.ndarray,
) -> int:
    """One period of the law: the torque into `out`, then the adaptation over `dt`.

    Implements eqs. (8)–(10), (17)–(21), (29)–(31) (see the module docstring). `M` `(nv, nv)`
    is this step's inertia, or `(0, 0)` to keep the last. Returns 0; or a sum of 1 when the
    torque was scaled down to the limits and 2 when it was rate-limited (no adaptation then);
    or −1 when `M` is not positive definite (nothing changed).
    """
    n, m = Phi.shape
    if M.shape[0] == n and not _set_inertia(M, mats, flags, scalars, True):
        return -1
    kd = mats[_KD]
    eta, y, eps, w = per_param[_ETA], per_param[_Y], per_param[_EPS], per_param[_W]
    phi, s_phi, sat_s = per_joint[_PHI], per_joint[_S_PHI], per_joint[_SAT_S]
    layer = flags[_HAS_LAYER] == 1
    robust = flags[_ROBUST] == 1

    # inner loops run along the rows of Φ (contiguous): they vectorize
    y[:] = 0.0
    for j in range(n):  # y = Φᵀ s
        for i in range(m):
            y[i] += Phi[j, i] * s[j]
    if layer:
        for j in range(n):  # s_φ = s − φ sat(s/φ)
            sat_s[j] = min(1.0, max(-1.0, s[j] / phi[j]))
            s_phi[j] = s[j] - phi[j] * sat_s[j]
        eps[:] = 0.0
        for j in range(n):  # ε_i = Σ_j φ_j abs(Φ_ji)
            for i in range(m):
                eps[i] += phi[j] * abs(Phi[j, i])
        for i in range(m):
            eps[i] = max(eps[i], 1e-300)
        if flags[_WIDEN] == 1:
            _widen_layer(Phi, eta, eps, mats[_L_INV], mats[_GAIN:], work, scalars[_BANDWIDTH], w)
        for i in range(m):
            w[i] = min(1.0, max(-1.0, y[i] / eps[i]))
        s_fb = s_phi
    else:
        for i in range(m):
            w[i] = np.sign(y[i])
        s_fb = s

    # u = Φ α₀ − (K_d s_fb − Φ ψ [+ σ̂0 s_fb + σ̂1 sgn(s) or sat(s/φ)]), ψ = −η̂ ⊙ w
    nominal = flags[_NOMINAL] == 1
    alpha0 = per_param[_ALPHA0]
    for i in range(m):
        w[i] = -eta[i] * w[i]  # w now holds ψ
    fb = per_joint[_FB]
    for j in range(n):  # the feedback on s: K_d s_fb − Φ ψ [+ σ̂0 s_fb + σ̂1 sgn(s)]
        acc = 0.0
        for k in range(n):
            acc += kd[j, k] * s_fb[k]
        for i in range(m):
            acc -= Phi[j, i] * w[i]
        if robust:
            switch = sat_s[j] if layer else np.sign(s[j])
            acc += scalars[_SIGMA0] * s_fb[j] + scalars[_SIGMA1] * switch
        fb[j] = acc
    status = 0
    if flags[_HAS_FB_LIMIT] == 1:  # a bounded reaching torque, scaled as a whole vector
        fb_limit = per_joint[_FB_LIMIT]
        over = 0.0
        for j in range(n):
            over = max(over, abs(fb[j]) / fb_limit[j])
        if over > 1.0:
            for j in range(n):
                fb[j] /= over
            status = 4  # no adaptation while the feedback is bounded
    feed = per_joint[_FEED]  # a feedforward torque (zeros unless given)
    for j in range(n):
        acc = feed[j] - fb[j]
        if nominal:
            for i in range(m):
                acc += Phi[j, i] * alpha0[i]
        out[j] = acc

    if flags[_HAS_LIMIT] == 1:
        limit = per_joint[_LIMIT]
        excess = 0.0
        for j in range(n):
            excess = max(excess, abs(out[j]) / limit[j])
        if excess > 1.0:
            # scale the whole vector: clipping joint by joint would break the coupling
            # the torque compensates, and destabilise light distal joints
            for j in range(n):
                out[j] /= excess
            status += 1  # anti-windup: no adaptation while the torque is saturated
    if flags[_HAS_RATE] == 1:
        if flags[_HELD_KNOWN] == 0:  # no held torque known: start from the demand
            per_joint[_HELD][:] = out
            flags[_HELD_KNOWN] = 1
        bw = scalars[_TORQUE_BW]
        if bw > 0.0:  # a first-order torque state: τ moves a share of the way per period
            share = 1.0 - np.exp(-bw * dt)
            held = per_joint[_HELD]
            for j in range(n):
                out[j] = held[j] + share * (out[j] - held[j])
        if scalars[_PERIOD] <= 0.0:  # the robot's period: the first step's
            scalars[_PERIOD] = dt
        if _slew(out, per_joint[_HELD], per_joint[_RATE_LIMIT], scalars[_PERIOD]):
            status += 2  # conditional integration: no windup against the rate limit
    if status != 0 or flags[_ADAPTIVE] == 0:
        return status

    # adaptation: η̂̇ = Γ abs(Φᵀ s_fb) [− leakage (η̂ − η̂0)], σ̂̇0 = ζ0 ‖s_fb‖², σ̂̇1 = ζ1 ‖s_fb‖
    gamma, eta0, rate = per_param[_GAMMA], per_param[_ETA0], per_param[_RATE]
    leakage = scalars[_LEAKAGE]
    if layer:  # rate holds Φᵀ s_φ first
        rate[:] = 0.0
        for j in range(n):
            for i in range(m):
                rate[i] += Phi[j, i] * s_fb[j]
    else:
        rate[:] = y
    for i in range(m):
        rate[i] = gamma[i] * abs(rate[i]) - leakage * (eta[i] - eta0[i])
    cap = flags[_HAS_ETA_MAX] == 1
    eta_max = per_param[_ETA_MAX]
    for i in range(m):
        eta[i] += dt * rate[i]
        if cap:
            eta[i] = min(eta[i], eta_max[i])
        if leakage > 0.0:
            eta[i] = max(eta[i], 0.0)
    if robust:
        norm_sq = 0.0
        for j in range(n):
            norm_sq += s_fb[j] * s_fb[j]
        scalars[_SIGMA0] += dt * scalars[_ZETA0] * norm_sq
        scalars[_SIGMA1] += dt * scalars[_ZETA1] * np.sqrt(norm_sq)
    return 0


@jit
def _slew(out: np.ndarray, held: np.ndarray, rate: np.ndarray, dt: float) -> bool:
    """Move `held` toward `out` by at most `rate dt` per joint, and copy it into `out`.

    The torque state of a rate-aware law: `τ_k = τ_{k−1} + Δ / max(1, max_j abs(Δ_j) /
    (τ̇_max,j T))`, `Δ = u − τ_{k−1}`: the change is scaled as a whole vector, as the effort
    limit scales the torque (clipping joint by joint would turn the change's direction, and
    with it the coupling the torque compensates). Returns True when it was scaled.
    """
    excess = 0.0
    for j in range(out.shape[0]):
        excess = max(excess, abs(out[j] - held[j]) / (rate[j] * dt))
    limited = excess > 1.0
    for j in range(out.shape[0]):
        change = out[j] - held[j]
        if limited:
            change /= excess
        held[j] += change
        out[j] = held[j]
    return limited


class TorqueRateLimiter:
    """The torque state of a rate-aware controller: the baselines' share of the law above.

    Per period, from the torque held `τ`: `τ ← τ + c (u − τ)` with `c = 1 − exp(−ω_τ h)`
    (`torque_bandwidth`, h the step's period; `c = 1` without), then the change scaled as a
    whole vector to at most `τ̇_max T` per joint (`_slew`), T the robot's period (the first
    step's: a missed tick does not widen the budget). The computed torque, the task-space
    computed torque and Slotine–Li use it, so that every law meets the drive as the SMC does.

    Args:
        n_joints: nv.
        torque_rate_limit: τ̇_max > 0 `(nv,)` or scalar [N·m/s].
        torque_limit: τ_max > 0 `(nv,)` [N·m] the held torque is clipped to, or None.
        torque_bandwidth: ω_τ > 0 [rad/s], or None.

    Raises:
        ConfigurationError: a non-positive limit or bandwidth, or a wrong shape.
    """

    def __init__(
        self,
        n_joints: int,
        torque_rate_limit: npt.ArrayLike,
        torque_limit: npt.ArrayLike | None = None,
        torque_bandwidth: float | None = None,
    ) -> None:
        self.n_joints = int(n_joints)
        self.torque_rate_limit = as_positive_vector(
            torque_rate_limit, self.n_joints, "torque_rate_limit"
        )
        self.torque_limit = (
            None
            if torque_limit is None
            else as_positive_vector(torque_limit, self.n_joints, "torque_limit")
        )
        if torque_bandwidth is not None and not (
            np.isfinite(torque_bandwidth) and torque_bandwidth > 0
        ):
            raise ConfigurationError(
                f"torque_bandwidth must be None or > 0 [rad/s], got {torque_bandwidth!r}"
            )
        self.torque_bandwidth = None if torque_bandwidth is None else float(torque_bandwidth)
        self.held = np.zeros(self.n_joints)
        self._held0: np.ndarray | None = None
        self.period: float | None = None
        self.known = False
        self.rate_limited = False

    def hold(self, u0: npt.ArrayLike, *, keep: bool = True) -> None:
        """The start torque `(nv,)` [N·m], restored by `reset` (`keep=False`: `sync`)."""
        self.sync(u0)
        if keep:
            self._held0 = self.held.copy()

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received mid-run; `reset` does not return to it."""
        held = np.asarray(tau, dtype=float).reshape(self.n_joints)
        if self.torque_limit is not None:
            held = np.clip(held, -self.torque_limit, self.torque_limit)
        self.held[:] = held
        self.known = True

    def reset(self) -> None:
        """Back to the torque given to `hold` (unknown if none); the period is taken again."""
        self.rate_limited = False
        self.period = None
        if self._held0 is None:
            self.held[:] = 0.0
            self.known = False
        else:
            self.held[:] = self._held0
            self.known = True

    def apply(self, u: np.ndarray, dt: float, start: npt.ArrayLike | None = None) -> bool:
        """Turn the demand `u (nv,)` [N·m] in place into the torque the state moves to.

        Args:
            u: the law's demand, overwritten with the torque to command.
            dt: the step's period h [s] (the lag's); the rate budget is per robot period.
            start: the torque to start from when none is held yet (`hold`): the model's bias
                torque at the first state; None: the demand itself.

        Returns:
            True when the rate limit acted on any joint.
        """
        if not self.known:
            self.sync(u if start is None else start)
        if self.period is None:
            self.period = float(dt)
        held = self.held
        if self.torque_bandwidth is not None:
            u -= held
            u *= 1.0 - math.exp(-self.torque_bandwidth * float(dt))
            u += held
        self.rate_limited = bool(_slew(u, held, self.torque_rate_limit, self.period))
        return self.rate_limited


@jit
def _widen_layer(
    Phi: np.ndarray,
    eta: np.ndarray,
    eps: np.ndarray,
    l_inv: np.ndarray,
    square: np.ndarray,
    scratch: np.ndarray,
    bandwidth: float,
    ratio: np.ndarray,
) -> None:
    """Widen ε so that the switching term's gain in s stays within the rate's bandwidth.

    Inside the layer the switching term is linear in s with gain
    `G = Σ_i (η̂_i / ε_i) Φ_i Φ_iᵀ` (Φ_i the columns of Φ). With `M = L Lᵀ`, the Frobenius norm
    of `L⁻¹ G L⁻ᵀ` bounds the largest eigenvalue of `M⁻¹ G`, the bandwidth the switching term
    adds [1/s]. When it exceeds `bandwidth`, every ε_i is scaled up by the same factor so that
    it does not. `square (2, nv, nv)`, `scratch (nv, m)` and `ratio (m,)` are scratch.
    """
    n, m = Phi.shape
    gain, half = square[0], square[1]
    for i in range(m):
        ratio[i] = eta[i] / eps[i]
    for a in range(n):  # rows of Φ diag(η̂/ε), contiguous
        for i in range(m):
            scratch[a, i] = Phi[a, i] * ratio[i]
    for a in range(n):  # G = Φ diag(η̂/ε) Φᵀ, symmetric (nv² m / 2 products)
        for b in range(a, n):
            acc = 0.0
            for i in range(m):
                acc += scratch[a, i] * Phi[b, i]
            gain[a, b] = acc
            gain[b, a] = acc
    for a in range(n):  # half = L⁻¹ G (L⁻¹ lower triangular)
        for b in range(n):
            acc = 0.0
            for c in range(a + 1):
                acc += l_inv[a, c] * gain[c, b]
            half[a, b] = acc
    total_sq = 0.0
    for a in range(n):  # ‖(L⁻¹ G) L⁻ᵀ‖_F², symmetric: each pair once
        for b in range(a, n):
            acc = 0.0
            for d in range(b + 1):
                acc += half[a, d] * l_inv[b, d]
            total_sq += acc * acc if a == b else 2.0 * acc * acc
    total = np.sqrt(total_sq)
    if total > bandwidth:
        factor = total / bandwidth
        for i in range(m):
            eps[i] *= factor
