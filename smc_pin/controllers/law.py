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

import warnings
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin._jit import jit, jit_inline
from smc_pin._validation import as_gain_matrix, as_positive_vector
from smc_pin.controllers.law_gains import LawGains, LawOptions, LayerSpec, RobustGains
from smc_pin.controllers.torque_state import TorqueState, _apply_torque_state
from smc_pin.errors import ConfigurationError

__all__ = ["BoundEstimationLaw", "LawGains", "LawOptions", "LayerSpec", "RobustGains",
           "TorqueRateLimiter", "sat"]  # fmt: skip


def sat(x: npt.ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
    """The saturation of Sec. III-C with unit thickness: `clip(x, −1, 1)`."""
    return np.clip(x, -1.0, 1.0, out=out)


class BoundEstimationLaw:
    """Switching control with bound estimation. Implements eqs. (8)–(10), (17)–(21), (29)–(31).

    Args:
        n_joints: nv, the size of `s` and of the torque.
        n_params: m, the number of columns of Φ.
        gains: K_d, Γ, η̂(0), the boundary layer (`LayerSpec`), the robust gains and the
            nominal parameters α₀ (a vector: `"urdf"` needs the controller's regressor).
        options: what goes beyond the paper (`LawOptions`); None: the paper's law.
        torque_limit: `(nv,)` or scalar [N·m]: a torque beyond ±limit on any joint is scaled
            down as a whole vector until it fits, and the adaptation is frozen in that period
            (anti-windup). None: no limit.
        torque_state: beyond the paper, for real drives: the torque becomes this
            `TorqueState` (a lag and a rate limit per robot period, from the torque held:
            `hold`, `sync`), and the adaptation is frozen in a period where the rate limit
            acted (conditional integration: no windup against it). None: the demand as it is.

    Raises:
        ConfigurationError: on a gain of the wrong shape, a non-positive rate or thickness, a
            K_d that is not positive definite, or a layer bandwidth without an inertia.
    """

    def __init__(
        self,
        n_joints: int,
        n_params: int,
        gains: LawGains,
        options: LawOptions | None = None,
        *,
        torque_limit: npt.ArrayLike | None = None,
        torque_state: TorqueState | None = None,
    ) -> None:
        if not isinstance(gains, LawGains):
            raise ConfigurationError(f"gains must be LawGains, got {type(gains).__name__}")
        opts = LawOptions() if options is None else options
        if not isinstance(opts, LawOptions):
            raise ConfigurationError(f"options must be LawOptions, got {type(opts).__name__}")
        if torque_state is not None and torque_state.n_joints != n_joints:
            raise ConfigurationError(
                f"the torque state has {torque_state.n_joints} joints, the law {n_joints}"
            )
        self.n_joints, self.n_params = n, m = int(n_joints), int(n_params)
        self.gains, self.options = gains, opts
        self.torque_state = torque_state
        # the kernel's arrays; the attributes below are views of them
        self._mats = np.zeros((_N_MATS, n, n))
        self._per_param = np.zeros((_P_ROWS, m))
        self._per_joint = np.zeros((_J_ROWS, n))
        self._scalars = np.zeros(_N_SCALARS)
        self._flags = np.zeros(_N_FLAGS, dtype=np.int64)
        self._work = np.zeros((n, m))
        self._no_inertia = np.zeros((0, 0))
        self._state_arrays = (  # the kernel's view of the torque state (no rows: none)
            (np.zeros((0, n)), np.zeros(0))
            if torque_state is None
            else (torque_state.rows, torque_state.scalars)
        )
        self._set_gains(gains)
        self._set_layer(gains.layer, opts.inertia_scaled)
        self._set_options(opts, torque_limit)
        self.saturated = self.rate_limited = self.feedback_limited = False
        self.reset()

    def _set_gains(self, gains: LawGains) -> None:
        """K_d, Γ, η̂(0), α₀ and the robust gains into the kernel's arrays (shapes checked)."""
        n, m = self.n_joints, self.n_params
        kd = as_gain_matrix(gains.Kd, n, "Kd")
        self.Kd, self.Kd_relative = self._mats[_KD], self._mats[_KD_REL]
        self.Kd[:] = self.Kd_relative[:] = kd
        diag = float(kd[0, 0])
        self._kd_scalar = diag if np.array_equal(kd, diag * np.eye(n)) else None
        self.Gamma, self.eta0 = self._per_param[_GAMMA], self._per_param[_ETA0]
        self.Gamma[:] = as_positive_vector(gains.Gamma, m, "Gamma")
        self.eta0[:] = as_positive_vector(gains.eta0, m, "eta0", allow_zero=True)
        self.eta, self.Phi_T_s = self._per_param[_ETA], self._per_param[_Y]
        self.sigma = self._scalars[_SIGMA0 : _SIGMA1 + 1]
        self.alpha0: np.ndarray | None = None
        if isinstance(gains.nominal, str):
            raise ConfigurationError("nominal 'urdf' needs the regressor: give α₀ values")
        if gains.nominal is not None:
            a0 = np.asarray(gains.nominal, dtype=float)
            if a0.shape != (m,):
                raise ConfigurationError(f"nominal parameters must be finite with shape ({m},)")
            self.alpha0 = self._per_param[_ALPHA0]
            self.alpha0[:] = a0
        self.robust = gains.robust
        if self.robust is not None:
            self._scalars[_ZETA0], self._scalars[_ZETA1] = self.robust.zeta0, self.robust.zeta1
        self._flags[_ROBUST] = self.robust is not None
        self._flags[_NOMINAL] = self.alpha0 is not None
        self._flags[_KD_IS_SCALAR] = self._kd_scalar is not None
        self._scalars[_KD_SCALAR] = self._kd_scalar or 0.0

    def _set_layer(self, layer: LayerSpec | None, inertia_scaled: bool) -> None:
        """φ and the layer's bandwidth (with its inertia) into the kernel's arrays."""
        self.s_phi = self._per_joint[_S_PHI]
        self.boundary_layer: np.ndarray | None = None
        self.layer_bandwidth = None if layer is None else layer.bandwidth
        if layer is None:
            return
        self.boundary_layer = self._per_joint[_PHI]
        self.boundary_layer[:] = as_positive_vector(
            layer.thickness, self.n_joints, "boundary_layer"
        )
        self._flags[_HAS_LAYER] = 1
        if layer.bandwidth is None:
            return
        if layer.inertia is None and not inertia_scaled:
            raise ConfigurationError("layer_bandwidth needs layer_inertia or inertia_scaled")
        self._flags[_WIDEN] = 1
        self._scalars[_BANDWIDTH] = layer.bandwidth
        if layer.inertia is not None:
            self.set_inertia(as_gain_matrix(layer.inertia, self.n_joints, "layer_inertia"),
                             gains=False)  # fmt: skip

    def _set_options(self, opts: LawOptions, torque_limit: npt.ArrayLike | None) -> None:
        """The options beyond the paper and the torque limit into the kernel's arrays."""
        n, m = self.n_joints, self.n_params
        self.adaptive, self.leakage = opts.adaptive, opts.leakage
        self.inertia_scaled = opts.inertia_scaled
        self.eta_max: np.ndarray | None = None
        if opts.eta_max is not None:
            self.eta_max = self._per_param[_ETA_MAX]
            self.eta_max[:] = as_positive_vector(opts.eta_max, m, "eta_max")
        self.torque_limit: np.ndarray | None = None
        if torque_limit is not None:
            self.torque_limit = self._per_joint[_LIMIT]
            self.torque_limit[:] = as_positive_vector(torque_limit, n, "torque_limit")
        self.feedforward, self.feedback = self._per_joint[_FEED], self._per_joint[_FB]
        self.feedback_limit: np.ndarray | None = None
        if opts.feedback_limit is not None:
            self.feedback_limit = self._per_joint[_FB_LIMIT]
            self.feedback_limit[:] = as_positive_vector(opts.feedback_limit, n, "feedback_limit")
        flags = self._flags
        flags[_HAS_LIMIT] = self.torque_limit is not None
        flags[_ADAPTIVE] = self.adaptive
        flags[_HAS_ETA_MAX] = self.eta_max is not None
        flags[_SCALE_GAINS] = self.inertia_scaled
        flags[_HAS_FB_LIMIT] = self.feedback_limit is not None
        self._scalars[_LEAKAGE] = self.leakage

    # --- the torque state --------------------------------------------------------------------
    @property
    def torque_rate_limit(self) -> np.ndarray | None:
        """τ̇_max `(nv,)` [N·m/s] of the torque state (None: no rate limit)."""
        state = self.torque_state
        return None if state is None else state.torque_rate_limit

    @property
    def torque_bandwidth(self) -> float | None:
        """ω_τ [rad/s] of the torque state's lag (None: none)."""
        state = self.torque_state
        return None if state is None else state.torque_bandwidth

    @property
    def held(self) -> np.ndarray:
        """The torque held before the next period `(nv,)` [N·m] (zeros without a state)."""
        state = self.torque_state
        return np.zeros(self.n_joints) if state is None else state.held

    @property
    def held_known(self) -> bool:
        """Whether the torque held before the next period is known (`hold`, `sync`, a step)."""
        return self.torque_state is not None and self.torque_state.known

    def hold(self, u0: np.ndarray) -> np.ndarray:
        """The start torque `u0 (nv,)` [N·m]: the drive holds it before the first period.

        With a torque state, the next torque starts from it, and `reset` returns to it (the
        start of the next run). Returns it as the law takes it: clipped to the torque limit.
        """
        held = np.asarray(u0, dtype=float)
        if self.torque_limit is not None:
            held = np.clip(held, -self.torque_limit, self.torque_limit)
        if self.torque_state is not None:
            self.torque_state.hold(held)
        return held

    def sync(self, tau: np.ndarray) -> None:
        """The torque `tau (nv,)` [N·m] the joint received in the last period, mid-run.

        With a torque state, the next torque moves from it (a safety layer cut the last
        command, or a tick was missed). It never changes what `reset` restores (`hold`).
        """
        if self.torque_state is not None:
            self.torque_state.sync(tau)

    def reset(self) -> None:
        """Restore η̂(0), σ̂(0), the torque given to `hold` (if any); clear `Phi_T_s`, `s_phi`."""
        self.eta[:] = self.eta0
        robust = self.robust
        self.sigma[:] = (0.0, 0.0) if robust is None else (robust.sigma0, robust.sigma1)
        self.Phi_T_s[:] = 0.0
        self.s_phi[:] = 0.0
        self.saturated = self.rate_limited = False
        if self.torque_state is not None:
            self.torque_state.reset()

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
        rows, scalars = self._state_arrays
        status = _torque_kernel(
            Phi, s, dt, out, self._no_inertia if M is None else M, self._mats,
            self._per_param, self._per_joint, self._scalars, self._flags, self._work,
            rows, scalars,
        )  # fmt: skip
        if status < 0:
            raise ConfigurationError("the inertia matrix is not positive definite")
        self.saturated = (status & 1) == 1
        self.rate_limited = (status & 2) == 2
        self.feedback_limited = (status & 4) == 4
        if self.torque_state is not None:
            self.torque_state.rate_limited = self.rate_limited
        return out


class TorqueRateLimiter(TorqueState):
    """Deprecated: `smc_pin.controllers.TorqueState` (the same torque state, every law's)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        warnings.warn(
            "TorqueRateLimiter is deprecated: use smc_pin.controllers.TorqueState (the same "
            "arguments, period= added)",
            DeprecationWarning,
            stacklevel=2,
        )
        super().__init__(*args, **kwargs)


# --- the kernel's array layout -------------------------------------------------------------
# (6, nv, nv) matrices
_KD, _KD_REL, _L_INV, _CHOL, _GAIN, _TMP = range(6)
_N_MATS = 6
# (_P_ROWS, m) per-parameter rows: constants, state (η̂, y = Φᵀ s) and scratch
_GAMMA, _ETA0, _ALPHA0, _ETA_MAX, _ETA, _Y, _EPS, _W, _RATE = range(9)
_P_ROWS = 9
# (_J_ROWS, nv) per-joint rows: constants, state (s_φ) and scratch
_PHI, _LIMIT, _S_PHI, _SAT_S, _FB_LIMIT, _FEED, _FB = range(7)
_J_ROWS = 7
# scalars: constants and the robust state (σ̂0, σ̂1)
_LEAKAGE, _BANDWIDTH, _KD_SCALAR, _ZETA0, _ZETA1, _SIGMA0, _SIGMA1 = range(7)
_N_SCALARS = 7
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
    _HAS_FB_LIMIT,
) = range(10)
_N_FLAGS = 10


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
    state_rows: np.ndarray,
    state_scalars: np.ndarray,
) -> int:
    """One period of the law: the torque into `out`, then the adaptation over `dt`.

    Implements eqs. (8)–(10), (17)–(21), (29)–(31) (see the module docstring). `M` `(nv, nv)`
    is this step's inertia, or `(0, 0)` to keep the last; `state_rows`, `state_scalars` are a
    `TorqueState`'s arrays (no rows: none). Returns 0; or a sum of 1 when the torque was
    scaled down to the limits, 2 when it was rate-limited and 4 when the feedback was bounded
    (no adaptation then); or −1 when `M` is not positive definite (nothing changed).
    """
    n = Phi.shape[0]
    if M.shape[0] == n and not _set_inertia(M, mats, flags, scalars, True):
        return -1
    s_fb = _switching(Phi, s, mats, per_param, per_joint, scalars, flags, work)
    status = _feedback(Phi, s, s_fb, mats[_KD], per_param, per_joint, scalars, flags)
    feed, fb, alpha0 = per_joint[_FEED], per_joint[_FB], per_param[_ALPHA0]
    nominal, m = flags[_NOMINAL] == 1, Phi.shape[1]
    for j in range(n):  # u = Φ α₀ + feedforward − feedback
        acc = feed[j] - fb[j]
        if nominal:
            for i in range(m):
                acc += Phi[j, i] * alpha0[i]
        out[j] = acc
    if flags[_HAS_LIMIT] == 1 and _scale_to(out, per_joint[_LIMIT]):
        # the whole vector: clipping joint by joint would break the coupling the torque
        # compensates, and destabilise light distal joints
        status += 1  # anti-windup: no adaptation while the torque is saturated
    if state_rows.shape[0] > 0 and _apply_torque_state(out, state_rows, state_scalars, dt):
        status += 2  # conditional integration: no windup against the rate limit
    if status == 0 and flags[_ADAPTIVE] == 1:
        _adapt(Phi, s_fb, dt, per_param, scalars, flags)
    return status


@jit_inline
def _switching(
    Phi: np.ndarray,
    s: np.ndarray,
    mats: np.ndarray,
    per_param: np.ndarray,
    per_joint: np.ndarray,
    scalars: np.ndarray,
    flags: np.ndarray,
    work: np.ndarray,
) -> np.ndarray:
    """`y = Φᵀ s`, the switching term's `w` (`sgn y`, or `sat(y / ε)` in the layer), s_fb.

    Writes `y`, `w` (then ψ = −η̂ ⊙ w), `s_φ` and `sat(s/φ)`; returns the `s` the feedback
    and the adaptation act on: `s_φ` with a boundary layer, else `s`. Eqs. (9), (29)–(31).
    """
    n, m = Phi.shape
    eta, y, eps, w = per_param[_ETA], per_param[_Y], per_param[_EPS], per_param[_W]
    phi, s_phi, sat_s = per_joint[_PHI], per_joint[_S_PHI], per_joint[_SAT_S]
    # inner loops run along the rows of Φ (contiguous): they vectorize
    y[:] = 0.0
    for j in range(n):  # y = Φᵀ s
        for i in range(m):
            y[i] += Phi[j, i] * s[j]
    s_fb = s
    if flags[_HAS_LAYER] == 1:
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
    for i in range(m):
        w[i] = -eta[i] * w[i]  # w now holds ψ = −η̂ ⊙ w
    return s_fb


@jit_inline
def _feedback(
    Phi: np.ndarray,
    s: np.ndarray,
    s_fb: np.ndarray,
    kd: np.ndarray,
    per_param: np.ndarray,
    per_joint: np.ndarray,
    scalars: np.ndarray,
    flags: np.ndarray,
) -> int:
    """The feedback on s, `K_d s_fb − Φ ψ [+ σ̂0 s_fb + σ̂1 sgn(s) or sat(s/φ)]`, bounded.

    Into `per_joint[_FB]`; eqs. (8), (17). Returns 4 when the feedback limit scaled it down
    (as a whole vector), else 0.
    """
    n, m = Phi.shape
    psi, sat_s, fb = per_param[_W], per_joint[_SAT_S], per_joint[_FB]
    layer, robust = flags[_HAS_LAYER] == 1, flags[_ROBUST] == 1
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += kd[j, k] * s_fb[k]
        for i in range(m):
            acc -= Phi[j, i] * psi[i]
        if robust:
            switch = sat_s[j] if layer else np.sign(s[j])
            acc += scalars[_SIGMA0] * s_fb[j] + scalars[_SIGMA1] * switch
        fb[j] = acc
    if flags[_HAS_FB_LIMIT] == 1 and _scale_to(fb, per_joint[_FB_LIMIT]):
        return 4  # no adaptation while the feedback is bounded
    return 0


@jit_inline
def _scale_to(x: np.ndarray, limit: np.ndarray) -> bool:
    """Scale `x` as a whole vector so that `abs(x_j) <= limit_j`; True if it had to."""
    excess = 0.0
    for j in range(x.shape[0]):
        excess = max(excess, abs(x[j]) / limit[j])
    if excess <= 1.0:
        return False
    for j in range(x.shape[0]):
        x[j] /= excess
    return True


@jit_inline
def _adapt(
    Phi: np.ndarray,
    s_fb: np.ndarray,
    dt: float,
    per_param: np.ndarray,
    scalars: np.ndarray,
    flags: np.ndarray,
) -> None:
    """The adaptation over `dt` (explicit Euler). Implements eqs. (10), (20)–(21), (31).

    `η̂̇ = Γ abs(Φᵀ s_fb) [− leakage (η̂ − η̂0)]`, η̂ capped at `eta_max`; `σ̂̇0 = ζ0 ‖s_fb‖²`,
    `σ̂̇1 = ζ1 ‖s_fb‖`.
    """
    n, m = Phi.shape
    eta, gamma, eta0, rate = per_param[_ETA], per_param[_GAMMA], per_param[_ETA0], per_param[_RATE]
    leakage = scalars[_LEAKAGE]
    if flags[_HAS_LAYER] == 1:  # rate holds Φᵀ s_φ first
        rate[:] = 0.0
        for j in range(n):
            for i in range(m):
                rate[i] += Phi[j, i] * s_fb[j]
    else:
        rate[:] = per_param[_Y]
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
    if flags[_ROBUST] == 1:
        norm_sq = 0.0
        for j in range(n):
            norm_sq += s_fb[j] * s_fb[j]
        scalars[_SIGMA0] += dt * scalars[_ZETA0] * norm_sq
        scalars[_SIGMA1] += dt * scalars[_ZETA1] * np.sqrt(norm_sq)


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
