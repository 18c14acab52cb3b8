"""The law's gains as frozen, validated records: `LawGains`, `LayerSpec`, `LawOptions`.

`BoundEstimationLaw` (and through it `JointSMC`, `CartesianSMC`) takes

- `LawGains`: the gains of eqs. (8)–(10), K_d, Γ, η̂(0), with the variants' (the boundary layer
  of eqs. 29–31, the robust law's `RobustGains` of eqs. 17–21, the nominal parameters α₀);
- `LayerSpec`: the boundary layer's thickness φ and, beyond the paper, its widening for
  sampled control (a bandwidth measured against an inertia);
- `LawOptions`: what goes beyond the paper (inertia-scaled gains, fixed bounds, a cap and a
  leakage on η̂, a bounded feedback, the disturbance feedforward).

Each record checks its values when built (finite, signs) and holds them as floats or tuples,
so that it compares, hashes and writes out as it reads in; shapes are checked against the arm
by the law that takes it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError

__all__ = ["LawGains", "LawOptions", "LayerSpec", "RobustGains", "frozen_values"]

Values = float | tuple[float, ...] | tuple[tuple[float, ...], ...]


def frozen_values(
    value: npt.ArrayLike, name: str, *, least: float | None = None, strict: bool = True
) -> Values:
    """`value` as a float or (nested) tuples of floats: finite, and above `least`.

    Shapes are the law's to check against the arm (its messages name the shape expected).

    Args:
        value: a scalar, a vector or a matrix.
        name: for the message.
        least: every entry must be above it (`strict`) or at least it; None: any.
        strict: see `least`.

    Raises:
        ConfigurationError: not numbers, a non-finite entry, an entry out of range, or more
            than two dimensions.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be numbers, got {value!r}") from None
    if arr.ndim > 2 or arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite numbers, got {value!r}")
    if least is not None and (np.any(arr <= least) if strict else np.any(arr < least)):
        sign = ">" if strict else ">="
        raise ConfigurationError(f"{name} must be {sign} {least:g}, got {value!r}")
    if arr.ndim == 0:
        return float(arr)
    if arr.ndim == 1:
        return tuple(float(x) for x in arr)
    return tuple(tuple(float(x) for x in row) for row in arr)


def _optional(value: Any, name: str, **kw: Any) -> Values | None:
    return None if value is None else frozen_values(value, name, **kw)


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

    @classmethod
    def of(cls, robust: RobustGains | Mapping[str, float] | None) -> RobustGains | None:
        """Accept `RobustGains`, a mapping of its fields (`zeta0`, `zeta1`, ...) or None.

        Raises:
            ConfigurationError: another type, or a mapping with unknown or missing fields.
        """
        if robust is None or isinstance(robust, RobustGains):
            return robust
        if isinstance(robust, Mapping):
            try:
                return cls(**robust)
            except TypeError as exc:
                raise ConfigurationError(
                    f"robust: {exc}; fields: zeta0, zeta1, sigma0, sigma1"
                ) from None
        raise ConfigurationError(f"robust must be RobustGains, a mapping or None, got {robust!r}")


@dataclass(frozen=True)
class LayerSpec:
    """The boundary layer of eqs. (29)–(31), and its widening (beyond the paper).

    Attributes:
        thickness: φ_j > 0 [rad/s], scalar or `(nv,)`.
        bandwidth: the largest bandwidth [1/s] the switching term may add inside the layer,
            which is widened online when needed (sampled control); None: ε as it is.
        inertia: the constant inertia `(nv, nv)` [kg·m²] that bandwidth is measured against,
            unless the gains are inertia-scaled (`LawOptions.inertia_scaled`: the model's
            `M(q)` every step).

    Raises:
        ConfigurationError: a thickness or bandwidth that is not > 0, an inertia that is not
            a finite matrix.
    """

    thickness: float | tuple[float, ...]
    bandwidth: float | None = None
    inertia: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "thickness", frozen_values(self.thickness, "boundary_layer", least=0.0)
        )
        if self.bandwidth is not None:
            b = self.bandwidth
            if isinstance(b, bool) or not (math.isfinite(b) and b > 0):
                raise ConfigurationError(f"layer_bandwidth must be > 0, got {b!r}")
            object.__setattr__(self, "bandwidth", float(b))
        inertia = _optional(self.inertia, "layer_inertia")
        if inertia is not None and np.ndim(inertia) != 2:
            raise ConfigurationError("layer_inertia must be a matrix (nv, nv) [kg·m²]")
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def of(cls, layer: npt.ArrayLike | LayerSpec | None) -> LayerSpec | None:
        """A `LayerSpec`, or one of thickness `layer` (a scalar or `(nv,)`), or None."""
        if layer is None or isinstance(layer, LayerSpec):
            return layer
        return cls(frozen_values(layer, "boundary_layer", least=0.0))  # type: ignore[arg-type]


@dataclass(frozen=True)
class LawOptions:
    """What the law does beyond the paper (docs/gains.md, docs/safety.md).

    Attributes:
        inertia_scaled: `Kd` is per unit inertia [1/s]: `K_d = L Kd Lᵀ` with the model's
            `M(q) = L Lᵀ` every step (the same bandwidth on every joint); the layer's
            bandwidth is then measured against the same `M(q)`.
        adaptive: False freezes η̂ and σ̂ at their initial values (classic SMC, fixed bounds).
        eta_max: an upper bound on each η̂_i (projection), scalar or `(m,)`; None: unbounded.
        leakage: σ-modification `η̂̇ = Γ abs(y) − leakage (η̂ − η̂(0))` [1/s]; 0: the paper's.
        feedback_limit: the largest feedback torque `K_d s` (with the robust terms) per joint
            [N·m], scalar or `(nv,)`, the vector scaled as a whole to fit; None: unbounded.
        disturbance_feedforward: add `− M(q) ŵ`, the estimator's disturbance estimate (a
            `StateObserver`'s ŵ [rad/s²]) as a torque.

    Raises:
        ConfigurationError: a negative leakage, a non-positive cap or feedback limit.
    """

    inertia_scaled: bool = False
    adaptive: bool = True
    eta_max: float | tuple[float, ...] | None = None
    leakage: float = 0.0
    feedback_limit: float | tuple[float, ...] | None = None
    disturbance_feedforward: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "eta_max", _optional(self.eta_max, "eta_max", least=0.0))
        object.__setattr__(
            self, "feedback_limit", _optional(self.feedback_limit, "feedback_limit", least=0.0)
        )
        leak = self.leakage
        if isinstance(leak, bool) or not (math.isfinite(leak) and leak >= 0):
            raise ConfigurationError(f"leakage must be finite and >= 0 [1/s], got {leak!r}")
        object.__setattr__(self, "leakage", float(leak))
        for name in ("inertia_scaled", "adaptive", "disturbance_feedforward"):
            object.__setattr__(self, name, bool(getattr(self, name)))


@dataclass(frozen=True)
class LawGains:
    """The gains of the law (8)–(10), and of its variants (17)–(21), (29)–(31).

    Attributes:
        Kd: the feedback gain K_d, positive definite: scalar, `(nv,)` or `(nv, nv)`
            [N·m·s/rad] (per unit inertia [1/s] with `LawOptions.inertia_scaled`).
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)` (units of α_i).
        boundary_layer: φ_j > 0 [rad/s] (scalar or `(nv,)`) or a `LayerSpec`; None for the
            discontinuous law.
        robust: `RobustGains` (or a mapping of its fields) for the law (17)–(21); None: (8).
        nominal: None (the paper, α₀ = 0), `"urdf"` (α₀ from the regressor's robot) or `(m,)`:
            η̂ then bounds `abs(α − α₀)`.

    Raises:
        ConfigurationError: a non-finite gain, a Γ that is not > 0, an η̂(0) below 0, an
            unknown `nominal` string.
    """

    Kd: Values
    Gamma: float | tuple[float, ...]
    eta0: float | tuple[float, ...]
    boundary_layer: float | tuple[float, ...] | LayerSpec | None = None
    robust: RobustGains | None = None
    nominal: str | tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kd", frozen_values(self.Kd, "Kd"))
        object.__setattr__(self, "Gamma", frozen_values(self.Gamma, "Gamma", least=0.0))
        object.__setattr__(self, "eta0", frozen_values(self.eta0, "eta0", least=0.0, strict=False))
        layer = self.boundary_layer
        if layer is not None and not isinstance(layer, LayerSpec):
            object.__setattr__(
                self, "boundary_layer", frozen_values(layer, "boundary_layer", least=0.0)
            )
        object.__setattr__(self, "robust", RobustGains.of(self.robust))
        nominal = self.nominal
        if isinstance(nominal, str):
            if nominal != "urdf":
                raise ConfigurationError(
                    f"nominal must be None, 'urdf' or a vector, got {nominal!r}"
                )
        elif nominal is not None:
            object.__setattr__(self, "nominal", frozen_values(nominal, "nominal parameters"))

    @property
    def layer(self) -> LayerSpec | None:
        """The boundary layer as a `LayerSpec` (None: the discontinuous law)."""
        return LayerSpec.of(self.boundary_layer)
