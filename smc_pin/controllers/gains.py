"""The gain design of `JointSMC.auto` and `CartesianSMC.auto`, in one place (docs/gains.md).

`AutoGains.design(regressor, control_dt, q_ref=..., sensor=..., actuator=...)` picks every gain
from the controller's model, the control period, the sensor and the drive, and returns them as
one frozen record: the joint design (Λ, K_d per unit inertia, Γ, η̂(0), the boundary layer and
its bandwidth, the nominal parameters, the torque limit), the drive's (the torque state's rate
limit and lag, the reaching bound and governor, the disturbance feedforward) and the observer's
(`ObserverGains`). `.for_task_space()` makes it fit `CartesianSMC`, `.scaled(factors)` applies
a tuning trial's factors; `JointSMC.from_auto_gains` / `CartesianSMC.from_auto_gains` build the
controller it describes, and `smc_pin.controllers.gains_file` writes and reads exactly it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.controllers.law_gains import (
    LawGains,
    LawOptions,
    LayerSpec,
    RobustGains,
    frozen_values,
)
from smc_pin.controllers.reaching import ReachingSpec
from smc_pin.controllers.state_observer import StateObserver, observer_gains
from smc_pin.controllers.torque_state import ActuatorSpec, DriveSpec, resolve_actuator
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = [
    "EXTRA_FRICTION_SHARE",
    "FACTORS",
    "JOINT_FACTORS",
    "NOISE_SHARE",
    "REACHING_BANDWIDTH",
    "REACHING_VELOCITY",
    "TORQUE_BANDWIDTH",
    "AutoGains",
    "NominalModel",
    "ObserverGains",
    "RateAwareDesign",
    "SensorSpec",
    "auto_estimator",
    "auto_joint_gains",
    "auto_nominal",
    "auto_regressor",
    "extra_parameter_scales",
    "identified_arm",
    "nominal_parameters",
    "observer_bandwidth",
    "observer_noise_gains",
    "parameter_scales",
    "posture_gain",
    "rate_aware_design",
    "regressor_column_scales",
]

NOISE_SHARE = 0.2
"""The share of the rate budget `τ̇_max T` the encoder noise may take, per joint and period (std)."""

REACHING_VELOCITY = 0.05
"""v̄ [rad/s]: the largest velocity `Λ q̃` asks for in a rate-aware `auto` (after the governor)."""

TORQUE_BANDWIDTH = 300.0
"""The rate-aware law's torque state follows its demand through a first-order lag of this
bandwidth [rad/s] (and by at most `τ̇_max T` per period)."""

REACHING_BANDWIDTH = 4.0
"""ω [rad/s] of the rate-aware `auto`'s `ReachingGovernor` (lowered for large errors)."""

NOISE_PERIODS = 4000
"""The length of the observer's impulse response its noise gains sum over [periods]."""


class SensorSpec(Protocol):
    """What `auto` reads of a sensor: `smc_pin.sensing.SensorModel` has these fields."""

    @property
    def position_resolution(self) -> float | None:
        """Encoder step [rad], or None for exact positions."""

    @property
    def velocity(self) -> str:
        """`"measured"` or `"difference"`."""

    @property
    def velocity_cutoff_hz(self) -> float | None:
        """Low-pass cutoff on the velocity [Hz], or None."""

    @property
    def noise(self) -> object:
        """Measurement noise, or None."""

    @property
    def delay_periods(self) -> int:
        """Control periods between a torque's computation and its landing."""


@runtime_checkable
class NominalModel(Protocol):
    """What `auto(..., nominal=...)` reads of an identified model (`Identification` has it)."""

    def robot(self) -> Robot:
        """The identified arm: its inertias, armature and friction (`Robot.with_friction`)."""
        ...


def identified_arm(nominal: object, robot: Robot | None = None) -> Robot | None:
    """The arm an identified `nominal` stands for: a `NominalModel`'s `.robot()`, a `Robot`.

    None for anything else (None, `"urdf"`, a vector: the nominal parameters themselves).

    Raises:
        ConfigurationError: with `robot`, an identified arm that is not `robot`'s (its joints
            and their placements).
    """
    if isinstance(nominal, NominalModel) and callable(nominal.robot):
        nominal = nominal.robot()
    if not isinstance(nominal, Robot):
        return None
    if robot is not None:  # the same arm, or ConfigurationError
        SlotineLiRegressor(robot, "standard", ("armature",)).standard_parameters(nominal)
    return nominal


def auto_regressor(
    regressor: Regressor | Robot,
    nominal: NominalModel | Robot | None = None,
    sensor: SensorSpec | None = None,
) -> Regressor:
    """The regressor `auto` builds, for an identified `nominal` the identified arm's.

    A `Robot` given as `regressor` gets a base-basis `SlotineLiRegressor`. With `nominal` a
    `Robot` or a `NominalModel` (an `Identification`), that `Robot` (of the identified arm's
    structure) is replaced by the identified arm itself, with the extras it knows (armature
    where it has some, viscous and Coulomb friction where it knows them): the whole design of
    `auto` (`K_d = k M(q)`, the observer, the rate-aware gains) then takes the identified
    inertia, rotor inertia included (with the URDF's inertia under the identified θ₀, xarm7 and
    z1 went unstable against a rate-limited drive; with the identified one they track to
    0.01°, docs/identification.md), and θ₀ (`AutoGains.design(..., nominal=...)`) is the
    regressor's parameters of it. A `Regressor` given as `regressor` is kept (θ₀ only). Except
    the Coulomb column when `sensor` measures no velocity (`velocity="difference"`): its
    `tanh(v̂/ε)` of a velocity differenced from encoder steps flips `±F_c` on noise, a limit
    cycle against a rate-limited drive (docs/identification.md).

    Raises:
        ConfigurationError: the identified arm is not the `Robot`'s in structure.
    """
    if not isinstance(regressor, Robot):
        return regressor
    identified = identified_arm(nominal, regressor)
    if identified is None:
        return SlotineLiRegressor(regressor, "base")
    extras = [
        name
        for name, known in (
            ("armature", bool(np.any(np.asarray(identified.model.armature) != 0.0))),
            ("viscous", identified.viscous_friction is not None),
            (
                "coulomb",
                identified.coulomb_friction is not None
                and getattr(sensor, "velocity", "measured") != "difference",
            ),
        )
        if known
    ]
    return SlotineLiRegressor(identified, "base", extras)


def auto_nominal(
    regressor: Regressor | Robot, overrides: dict[str, Any], sensor: SensorSpec | None
) -> tuple[Regressor, Robot | None]:
    """`auto`'s regressor and identified arm, from the `nominal` among its `overrides`.

    An identified `nominal` (`identified_arm`) is taken out of `overrides` (in place): it is
    `AutoGains.design`'s `nominal`, the arm `auto_regressor` builds on; a vector stays an
    override of the design's `nominal` field.
    """
    arm = identified_arm(overrides.get("nominal"))
    if arm is not None:
        del overrides["nominal"]
    return auto_regressor(regressor, arm, sensor), arm


def nominal_parameters(regressor: Regressor, nominal: NominalModel | Robot | None) -> np.ndarray:
    """α₀ `(m,)`: the regressor's parameters of its own arm, or of an identified `nominal`.

    Raises:
        ConfigurationError: a `nominal` that is not an identified model (a vector is an
            override of `AutoGains.nominal`), or an arm of another structure.
    """
    arm = identified_arm(nominal)
    if nominal is not None and arm is None:
        raise ConfigurationError(
            "nominal must be an identified model (an Identification, a NominalModel, or the "
            f"identified Robot), got {type(nominal).__name__}; a vector is AutoGains.nominal"
        )
    return np.asarray(regressor.parameters(arm), dtype=float)


def observer_bandwidth(control_dt: float) -> float:
    """ω_o = min(450, 0.45 / T) [rad/s]: the observer's poles at `exp(−0.45) ≈ 0.64` at 1 kHz."""
    return min(450.0, 0.45 / float(control_dt))


def posture_gain(control_dt: float) -> float:
    """`CartesianSMC.auto`'s null-space gain `min(5, 0.005 / T)` [1/s]."""
    return min(5.0, 0.005 / float(control_dt))


def _is_exact(sensor: SensorSpec) -> bool:
    """Whether `sensor` delivers the true state at once (no observer needed).

    Raises:
        ConfigurationError: `sensor` lacks the `SensorModel` fields.
    """
    try:
        return (
            sensor.position_resolution is None
            and sensor.velocity == "measured"
            and sensor.velocity_cutoff_hz is None
            and sensor.noise is None
            and int(sensor.delay_periods) == 0
        )
    except (AttributeError, TypeError, ValueError):
        raise ConfigurationError(
            "sensor must be a smc_pin.sensing.SensorModel (position_resolution, velocity, "
            f"velocity_cutoff_hz, noise, delay_periods), got {sensor!r}"
        ) from None


@dataclass(frozen=True)
class ObserverGains:
    """The `StateObserver` a design builds in front of the law.

    Attributes:
        bandwidth: ω_o [rad/s], one for every joint or one per joint `(nv,)`.
        delay_periods: the periods it predicts over (the sensor's torque delay).

    Raises:
        ConfigurationError: a bandwidth that is not > 0 or a negative delay.
    """

    bandwidth: float | tuple[float, ...]
    delay_periods: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "bandwidth", frozen_values(self.bandwidth, "observer bandwidth", least=0.0)
        )
        d = self.delay_periods
        if isinstance(d, bool) or int(d) != d or d < 0:
            raise ConfigurationError(f"delay_periods must be an integer >= 0, got {d!r}")
        object.__setattr__(self, "delay_periods", int(d))

    @classmethod
    def for_sensor(cls, sensor: SensorSpec | None, control_dt: float) -> ObserverGains | None:
        """`auto`'s observer for `sensor`.

        None when the sensor is exact (or None), else ω_o of `observer_bandwidth(T)`
        predicting `sensor.delay_periods` ahead.
        """
        if sensor is None or _is_exact(sensor):
            return None
        return cls(observer_bandwidth(control_dt), int(sensor.delay_periods))

    def build(self, robot: Robot, control_dt: float) -> StateObserver:
        """The observer on `robot` at the period `control_dt` [s]."""
        band = self.bandwidth
        return StateObserver(
            robot, control_dt, band if isinstance(band, float) else np.asarray(band),
            self.delay_periods,
        )  # fmt: skip

    def scaled(self, factor: float) -> ObserverGains:
        """The bandwidth(s) times `factor`."""
        if factor == 1.0:
            return self
        band = np.asarray(self.bandwidth, dtype=float) * float(factor)
        return ObserverGains(band, self.delay_periods)  # type: ignore[arg-type]


def auto_estimator(
    robot: Robot, control_dt: float, sensor: SensorSpec | None
) -> StateObserver | None:
    """The estimator `auto` builds into the controller for `sensor` (docs/gains.md).

    None for an exact sensor (the true state, the torque applied at once) or no sensor; else a
    `StateObserver` on the controller's model with bandwidth `observer_bandwidth(T)` that
    predicts `sensor.delay_periods` periods ahead: it reads only the (quantized) positions, so
    neither the velocity filter's lag nor the torque's delay reaches the law.

    Raises:
        ConfigurationError: `sensor` lacks the `SensorModel` fields.
    """
    gains = ObserverGains.for_sensor(sensor, control_dt)
    return None if gains is None else gains.build(robot, control_dt)


# --- the observer's noise and the rate budget ------------------------------------------------
_A = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])


def _gram_sum(F: np.ndarray, Y: np.ndarray, n: int) -> np.ndarray:
    """`Σ_{j=0}^{n−1} F^j Y F^jᵀ` for stacks `F, Y (k, 3, 3)`, by doubling (log₂ n products)."""
    block, power = Y.copy(), F.copy()  # the sum of 2^i terms, and F^(2^i)
    total = np.zeros_like(Y)
    offset = np.broadcast_to(np.eye(3), F.shape).copy()  # F^r, r the terms in `total`
    while n:
        if n & 1:
            total += offset @ block @ np.swapaxes(offset, 1, 2)
            offset = offset @ power
        n >>= 1
        if n:
            block = block + power @ block @ np.swapaxes(power, 1, 2)
            power = power @ power
    return total


def _noise_gains(bandwidth: np.ndarray, control_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """`observer_noise_gains` for every bandwidth of `bandwidth (k,)` at once: `(g_v, g_w)`."""
    T = float(control_dt)
    gains = np.stack([observer_gains(float(w), T) for w in np.atleast_1d(bandwidth)])
    # the scaled estimate (q̂, T v̂, T² ŵ) after a unit noise sample is x₀ = l; then
    # x_{k+1} = F x_k, F = (I − l e₁ᵀ) A; its changes are x₀ and F^(k−1) (F − I) x₀
    F = _A[None, :, :] - gains[:, :, None] * _A[None, 0:1, :]
    y = np.einsum("kij,kj->ki", F, gains) - gains
    later = _gram_sum(F, y[:, :, None] * y[:, None, :], NOISE_PERIODS - 1)
    acc_v = gains[:, 1] ** 2 + later[:, 1, 1]
    acc_w = gains[:, 2] ** 2 + later[:, 2, 2]
    return np.sqrt(acc_v) / T, np.sqrt(acc_w) / (T * T)


def observer_noise_gains(bandwidth: float, control_dt: float) -> tuple[float, float]:
    """How much position noise the observer passes into its estimates, period to period.

    For white position noise of standard deviation σ [rad] on the measurement, the standard
    deviation of the change of `v̂` over a period is `g_v σ` [rad/s] and that of `ŵ` is `g_w σ`
    [rad/s²]; returns `(g_v, g_w)`. From the impulse response of the observer's linear error
    dynamics (`observer_gains`), `NOISE_PERIODS` long, summed in closed form (the Gram sum of
    its transition matrix, by doubling).

    Args:
        bandwidth: ω_o > 0 [rad/s].
        control_dt: T > 0 [s].
    """
    g_v, g_w = _noise_gains(np.array([float(bandwidth)]), control_dt)
    return float(g_v[0]), float(g_w[0])


class RateAwareDesign(NamedTuple):
    """Per-joint gains that keep the encoder noise within a drive's rate budget.

    Attributes:
        k: feedback bandwidth per unit inertia `(nv,)` [1/s] (`K_d = L diag(k) Lᵀ`).
        Lambda: Λ `(nv,)` [1/s].
        bandwidth: the observer's bandwidth per joint `(nv,)` [rad/s].
        noise_torque: the predicted standard deviation of the torque's change over a period
            from the encoder noise `(nv,)` [N·m].
        budget: the rate budget per period `τ̇_max T` `(nv,)` [N·m].
    """

    k: np.ndarray
    Lambda: np.ndarray
    bandwidth: np.ndarray
    noise_torque: np.ndarray
    budget: np.ndarray


def rate_aware_design(
    inertia_diagonal: npt.ArrayLike,
    control_dt: float,
    rate_limit: npt.ArrayLike,
    position_resolution: float | None,
    *,
    noise_share: float = NOISE_SHARE,
) -> RateAwareDesign:
    """Observer bandwidth and feedback gain per joint from the encoder, the gains and the drive.

    The encoder's quantization (step r, noise `r/√12`) reaches the torque through the
    observer's `v̂` (times `K_d`) and its disturbance estimate `ŵ` (the feedforward `M ŵ`):
    per joint j, the torque changes over a period by about
    `M_jj (r/√12) (k_j g_v(ω_j) + g_w(ω_j))` (`observer_noise_gains`). The largest `ω_j` of a
    grid from 20 rad/s to `observer_bandwidth(T)`, with `k_j = min(ω_j, 0.5 / T)`, for which that
    stays within `noise_share · τ̇_max,j T` is chosen; `Λ_j = 0.3 k_j` (at most `0.1 / T`).
    Light distal joints get the full bandwidth, heavy proximal ones what their rate budget
    allows. The grid's noise gains are computed together (`_noise_gains`), the choice per
    joint as one comparison of arrays.

    Args:
        inertia_diagonal: `M_jj` of the controller's model at the reference pose `(nv,)`
            [kg·m²].
        control_dt: T [s].
        rate_limit: τ̇_max `(nv,)` [N·m/s].
        position_resolution: the encoder step r [rad], or None (exact positions: the cap).
        noise_share: the budget's share the noise may take (std per period).

    Raises:
        ConfigurationError: a joint for which even the grid's lowest bandwidth passes more
            noise than its share of the budget (the message names the joint and the figures).
    """
    T = float(control_dt)
    m_diag = np.asarray(inertia_diagonal, dtype=float)
    budget = np.asarray(rate_limit, dtype=float) * T
    sigma = 0.0 if position_resolution is None else float(position_resolution) / math.sqrt(12.0)
    top = observer_bandwidth(T)
    grid = np.unique(np.concatenate([np.geomspace(20.0, top, 40), [top]]))
    g_v, g_w = _noise_gains(grid, T)
    k_grid = np.minimum(grid, 0.5 / T)
    noise = m_diag[:, None] * sigma * (k_grid[None, :] * g_v[None, :] + g_w[None, :])
    fits = noise <= noise_share * budget[:, None]  # (nv, grid)
    if not np.all(np.any(fits, axis=1)):
        j = int(np.flatnonzero(~np.any(fits, axis=1))[0])
        raise ConfigurationError(
            f"no rate-aware design fits joint {j}: at the lowest observer bandwidth "
            f"({grid[0]:.4g} rad/s) its encoder noise moves the torque by {noise[j, 0]:.3g} N·m "
            f"a period, above {noise_share:g} of its rate budget τ̇_max T = {budget[j]:.3g} N·m "
            f"(M_jj = {m_diag[j]:.3g} kg·m², encoder step {position_resolution!r} rad); a finer "
            "encoder, a faster drive, a shorter period or a larger noise_share would"
        )
    last = fits.shape[1] - 1 - np.argmax(fits[:, ::-1], axis=1)  # the largest ω that fits
    band, k = grid[last], k_grid[last]
    chosen = noise[np.arange(len(last)), last]
    lam = np.minimum(0.3 * k, 0.1 / T)
    return RateAwareDesign(k, lam, band, chosen, budget)


# --- the scales of Γ and η̂(0) ---------------------------------------------------------------
def regressor_column_scales(
    regressor: Regressor,
    q_ref: npt.ArrayLike | None = None,
    *,
    spread: float = 0.5,
    speed: float = 1.0,
    n_samples: int = 32,
    seed: int = 0,
) -> np.ndarray:
    """RMS of each column of Φ `(m,)` over states near `q_ref`.

    States: `q = q_ref ⊕ U(−spread, spread)`, `q̇`, `q̇_r` and `q̈_r` normal with standard
    deviation `speed` [rad/s, rad/s²]; seeded.
    """
    robot = regressor.robot
    rng = np.random.default_rng(seed)
    q0 = robot.neutral() if q_ref is None else as_vector(q_ref, robot.nq, "q_ref")
    phi = np.empty((robot.nv, regressor.n_params))
    acc = np.zeros(regressor.n_params)
    for _ in range(n_samples):
        q = np.asarray(pin.integrate(robot.model, q0, rng.uniform(-spread, spread, robot.nv)))
        v, v_r, a_r = speed * rng.standard_normal((3, robot.nv))
        regressor.compute_into(q, v, v_r, a_r, phi)
        acc += np.sum(phi * phi, axis=0)
    return np.sqrt(acc / (n_samples * robot.nv))


def parameter_scales(alpha0: npt.ArrayLike) -> np.ndarray:
    """Per-parameter scales `a_i = max(abs(α₀_i), 1e-3 max abs(α₀))` `(m,)` (units of α_i)."""
    magnitude = np.abs(np.asarray(alpha0, dtype=float))
    return np.asarray(np.maximum(magnitude, 1e-3 * float(np.max(magnitude))))


#: Friction scale of a joint as a share of its effort limit (viscous per rad/s, Coulomb) [1].
EXTRA_FRICTION_SHARE = 0.01


def extra_parameter_scales(
    regressor: Regressor, scale: npt.ArrayLike, q_ref: npt.ArrayLike | None = None
) -> np.ndarray:
    """`scale` `(m,)` with the scales of a `SlotineLiRegressor`'s extras put in.

    The extras' nominal is 0 (the URDF has none), so `parameter_scales` alone would give them
    its floor. They get the size the term can be expected to reach instead:

    - armature of joint i: `M_ii(q_ref)`, the joint's own inertia in the model [kg·m²] (a
      rotor's reflected inertia is tens of percent of a wrist joint's on real arms);
    - viscous and Coulomb friction of joint i: `0.01 τ_i` [N·m·s/rad] and [N·m], `τ_i` the
      joint's effort limit, or where it has none the RMS of the rigid model's torque `Φ α₀`
      at joint i over the states of `regressor_column_scales`.

    A scale never drops below the one given. Other regressors: `scale` unchanged.
    """
    out = np.array(scale, dtype=float)
    if not isinstance(regressor, SlotineLiRegressor) or not regressor.extras:
        return out
    robot = regressor.robot
    q0 = robot.neutral() if q_ref is None else as_vector(q_ref, robot.nq, "q_ref")
    if "armature" in regressor.extras:
        mass = pin.crba(robot.model, robot.model.createData(), q0)
        cols = regressor.extra_columns("armature")
        out[cols] = np.maximum(out[cols], np.diag(mass))
    friction = [name for name in ("viscous", "coulomb") if name in regressor.extras]
    if friction:
        torque = np.array(robot.effort_limit, dtype=float)
        missing = ~(np.isfinite(torque) & (torque > 0))
        if np.any(missing):
            torque[missing] = _rigid_torque_rms(regressor, q0)[missing]
        for name in friction:
            cols = regressor.extra_columns(name)
            out[cols] = np.maximum(out[cols], EXTRA_FRICTION_SHARE * torque)
    return out


def _rigid_torque_rms(regressor: Regressor, q0: np.ndarray, n_samples: int = 32) -> np.ndarray:
    """RMS of `Φ α₀` per joint `(nv,)` [N·m] over the states of `regressor_column_scales`."""
    robot = regressor.robot
    rng = np.random.default_rng(0)
    alpha0 = regressor.parameters()
    phi = np.empty((robot.nv, regressor.n_params))
    acc = np.zeros(robot.nv)
    for _ in range(n_samples):
        q = np.asarray(pin.integrate(robot.model, q0, rng.uniform(-0.5, 0.5, robot.nv)))
        v, v_r, a_r = rng.standard_normal((3, robot.nv))
        regressor.compute_into(q, v, v_r, a_r, phi)
        acc += (phi @ alpha0) ** 2
    return np.sqrt(acc / n_samples)


# --- the design ----------------------------------------------------------------------------
_Vector = float | tuple[float, ...]
JOINT_FACTORS = (
    "Lambda",
    "Kd_scale",
    "boundary_layer",
    "layer_bandwidth",
    "Gamma_scale",
    "eta0_scale",
)
"""The factors of `AutoGains.scaled` on the joint design (`Gamma_scale`, `eta0_scale`: the
vectors Γ and η̂(0); `Kd_scale`: K_d)."""

FACTORS = (
    *JOINT_FACTORS,
    "observer_bandwidth",
    "torque_bandwidth",
    "max_reaching_velocity",
    "posture_gain",
)
"""Every factor `AutoGains.scaled` takes: the joint design's, the observer's bandwidth, the
drive's knobs and the task-space posture gain."""


def _scale(value: Any, factor: float) -> Any:
    """`value` (a float, a tuple or None) times `factor`, frozen again; None stays None."""
    if value is None:
        return None
    return frozen_values(np.asarray(value, dtype=float) * float(factor), "gain")


@dataclass(frozen=True)
class AutoGains:
    """Every gain of `JointSMC.auto` / `CartesianSMC.auto`: the design of docs/gains.md.

    Built by `AutoGains.design`; any field may be replaced (`dataclasses.replace`, or the
    overrides of `auto`). `JointSMC.from_auto_gains` / `CartesianSMC.from_auto_gains` build the
    controller it describes; `smc_pin.controllers.gains_file` writes and reads it exactly.

    Attributes:
        control_dt: the control period T the gains are for [s].
        Lambda: Λ [1/s], one (the same on every joint, or the task space's) or per joint.
        Kd: K_d per unit inertia [1/s] with `inertia_scaled` (`K_d = L diag(k) Lᵀ`), one or per
            joint; [N·m·s/rad] without.
        Gamma: adaptation rates Γ_i > 0 `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0 `(m,)`.
        boundary_layer: φ [rad/s].
        layer_bandwidth: the largest bandwidth [1/s] the switching term may add in the layer.
        nominal: α₀ `(m,)` (from the URDF), or None.
        torque_limit: τ_max `(nv,)` [N·m] (the URDF's, the drive's where smaller), or None.
        torque_rate_limit: τ̇_max `(nv,)` [N·m/s] of the drive: the torque a rate-aware
            `TorqueState` (per robot period T = `control_dt`), or None.
        torque_bandwidth: ω_τ [rad/s] of that state's lag, or None.
        inertia_scaled: whether `Kd` is per unit inertia.
        robust: `RobustGains` of the robust law, or None.
        observer: the `StateObserver` in front of the law (`ObserverGains`), or None.
        disturbance_feedforward: add `− M(q) ŵ`, the observer's disturbance estimate.
        max_reaching_velocity: v̄ [rad/s] of a bounded reaching, or None.
        reaching_bandwidth: ω [rad/s] of the `ReachingGovernor`, or None.
        feedback_limit: the largest feedback torque per joint `(nv,)` [N·m], or None.
        posture_gain: k_n [1/s] of a task-space law's null space (None: joint space).
        adaptive, eta_max, leakage: as `LawOptions` (`auto` leaves them at the paper's).

    Raises:
        ConfigurationError: a value out of range (as the records it fills check them).
    """

    control_dt: float
    Lambda: _Vector
    Kd: _Vector
    Gamma: _Vector
    eta0: _Vector
    boundary_layer: _Vector
    layer_bandwidth: float | None = None
    nominal: tuple[float, ...] | None = None
    torque_limit: _Vector | None = None
    torque_rate_limit: _Vector | None = None
    torque_bandwidth: float | None = None
    inertia_scaled: bool = True
    robust: RobustGains | None = None
    observer: ObserverGains | None = None
    disturbance_feedforward: bool = False
    max_reaching_velocity: _Vector | None = None
    reaching_bandwidth: float | None = None
    feedback_limit: _Vector | None = None
    posture_gain: float | None = None
    adaptive: bool = True
    eta_max: _Vector | None = None
    leakage: float = 0.0

    def __post_init__(self) -> None:
        for name in ("Lambda", "Kd", "boundary_layer", "torque_limit", "torque_rate_limit",
                     "max_reaching_velocity", "feedback_limit", "eta_max"):  # fmt: skip
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, frozen_values(value, name, least=0.0))
        object.__setattr__(self, "Gamma", frozen_values(self.Gamma, "Gamma", least=0.0))
        object.__setattr__(self, "eta0", frozen_values(self.eta0, "eta0", least=0.0, strict=False))
        if self.nominal is not None:
            object.__setattr__(self, "nominal", frozen_values(self.nominal, "nominal parameters"))
        for name in ("control_dt", "layer_bandwidth", "torque_bandwidth", "reaching_bandwidth",
                     "posture_gain"):  # fmt: skip
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
            if value is not None:
                object.__setattr__(self, name, float(value))
        object.__setattr__(self, "robust", RobustGains.of(self.robust))
        if self.observer is not None and not isinstance(self.observer, ObserverGains):
            raise ConfigurationError(f"observer must be ObserverGains, got {self.observer!r}")
        if self.torque_bandwidth is not None and self.torque_rate_limit is None:
            raise ConfigurationError("torque_bandwidth needs a torque_rate_limit")
        self.options()  # the records check the rest (the leakage, the reaching bound, ...)
        self.reaching()

    # --- the design --------------------------------------------------------------------------
    @classmethod
    def design(
        cls,
        regressor: Regressor,
        control_dt: float,
        *,
        q_ref: npt.ArrayLike | None = None,
        sensor: SensorSpec | None = None,
        actuator: ActuatorSpec | None = None,
        nominal: NominalModel | Robot | None = None,
    ) -> AutoGains:
        """Every gain from the model, the control period `T` [s], the sensor and the drive.

        The reasoning is in docs/gains.md. In short, the rates capped at their 1 kHz values:

        - `Λ = λ I`, `λ = min(100, 0.1 / T)` [1/s];
        - `K_d = k M(q)` (inertia-scaled, the model's inertia at the current configuration),
          `k = min(500, 0.5 / T)` [1/s]: the same bandwidth on every joint, whatever its inertia;
        - boundary layer `φ = 0.02` [rad/s] on every joint, widened online so that the
          switching term adds at most `min(400, 0.4 / T)` [1/s] of bandwidth;
        - α₀ of the URDF or of an identified `nominal` (an arm); η̂ bounds `abs(α − α₀)`;
        - `η̂(0)_i = 0.02 a_i` and `Γ_i = a_i / (c_i φ)`, `a_i = max(abs(α₀_i), 1e-3 max abs(α₀))`
          the parameter's scale (the extras of a `SlotineLiRegressor`: `extra_parameter_scales`)
          and `c_i` the RMS of column i of Φ near `q_ref`;
        - torque limits from the URDF's effort limits when every joint has one, the drive's
          where smaller;
        - with a `sensor` that is not exact, the `StateObserver` of `auto_estimator` (the gains
          above stay: the observer gives the law the state they were chosen for).

        With an `actuator` that limits the torque rate (`ActuatorModel.franka()`), the law is
        made rate-aware (docs/gains.md, "Rate-aware gains"): the torque is a state that moves
        by at most `τ̇_max T` per period from the torque held; per joint, the observer
        bandwidth and `K_d` are those of `rate_aware_design`, with `Λ_j = 0.3 k_j` and the
        layer bandwidth at the smallest `k_j`; the observer is always built (exact sensing
        included: it supplies the disturbance estimate) and its disturbance estimate fed
        forward (`− M(q) ŵ`); the reaching velocity is bounded at `REACHING_VELOCITY` and the
        error found at the first step closed by a `ReachingGovernor` (`REACHING_BANDWIDTH`).

        Raises:
            ConfigurationError: a sensor or drive of the wrong kind, or no rate-aware design
                that fits the drive (`rate_aware_design`).
        """
        dt, robot = float(control_dt), regressor.robot
        alpha0 = nominal_parameters(regressor, nominal)
        scale = extra_parameter_scales(regressor, parameter_scales(alpha0), q_ref)
        cols = np.maximum(regressor_column_scales(regressor, q_ref), 1e-9)
        phi = 0.02
        effort = robot.effort_limit
        has_limits = bool(np.all(effort > 0) and np.all(np.isfinite(effort)))
        limit, rate = resolve_actuator(robot, effort if has_limits else None, actuator)
        plain = cls(
            control_dt=dt,
            Lambda=min(100.0, 0.1 / dt),
            Kd=min(500.0, 0.5 / dt),
            Gamma=tuple(scale / (cols * phi)),
            eta0=tuple(0.02 * scale),
            boundary_layer=phi,
            layer_bandwidth=min(400.0, 0.4 / dt),
            nominal=tuple(alpha0),
            torque_limit=None if limit is None else tuple(limit),
            observer=ObserverGains.for_sensor(sensor, dt),
        )
        if rate is None:  # an effort limit at most: the law clips, the gains stay
            return plain
        q0 = robot.neutral() if q_ref is None else as_vector(q_ref, robot.nq, "q_ref")
        inertia = np.asarray(pin.crba(robot.model, robot.model.createData(), q0))
        resolution = None if sensor is None else sensor.position_resolution
        delay = 0 if sensor is None else int(sensor.delay_periods)
        rated = rate_aware_design(np.diag(inertia), dt, rate, resolution)
        return dataclasses.replace(
            plain,
            Lambda=tuple(rated.Lambda),
            Kd=tuple(rated.k),
            layer_bandwidth=float(np.min(rated.k)),
            observer=ObserverGains(tuple(rated.bandwidth), delay),
            torque_rate_limit=tuple(rate),
            torque_bandwidth=TORQUE_BANDWIDTH,
            disturbance_feedforward=True,
            max_reaching_velocity=REACHING_VELOCITY,
            reaching_bandwidth=REACHING_BANDWIDTH,
        )

    @property
    def rate_aware(self) -> bool:
        """Whether the torque is a rate-limited state (the design for a drive's rate limit)."""
        return self.torque_rate_limit is not None

    def for_task_space(self) -> AutoGains:
        """The gains made fit for `CartesianSMC` (docs/gains.md).

        The joint reaching governor and velocity bound are dropped; rate-aware gains (a Λ per
        joint) get one Λ in task space, the smallest, and, in place of the governor, the
        feedback torque bounded at `τ̇_max,j / (2 k_j)` per joint (what the torque state can
        follow); the null-space gain is `posture_gain(T)` unless set.
        """
        out = dataclasses.replace(
            self,
            max_reaching_velocity=None,
            reaching_bandwidth=None,
            posture_gain=(
                posture_gain(self.control_dt) if self.posture_gain is None else self.posture_gain
            ),
        )
        if np.ndim(self.Lambda) > 0:
            out = dataclasses.replace(out, Lambda=float(np.min(self.Lambda)))
            if self.torque_rate_limit is not None:
                rate = np.broadcast_to(np.asarray(self.torque_rate_limit), np.shape(self.Kd))
                feedback = rate / (2.0 * np.asarray(self.Kd, dtype=float))
                out = dataclasses.replace(out, feedback_limit=tuple(feedback))
        return out

    def scaled(self, factors: Mapping[str, float]) -> AutoGains:
        """The gains with a tuning trial's factors applied (missing factors are 1).

        `Lambda`, `Kd_scale`, `boundary_layer`, `layer_bandwidth`, `Gamma_scale`,
        `eta0_scale`, `observer_bandwidth` (the observer's bandwidth), `torque_bandwidth`,
        `max_reaching_velocity` and `posture_gain` (where set) multiply their gain; all 1 is
        the design itself.

        Raises:
            ConfigurationError: an unknown factor (the message lists them).
        """
        unknown = set(factors) - set(FACTORS)
        if unknown:
            raise ConfigurationError(
                f"unknown factors {sorted(unknown)}; known: {', '.join(FACTORS)}"
            )
        f = {k: float(v) for k, v in factors.items()}
        observer = self.observer
        if observer is not None:
            observer = observer.scaled(f.get("observer_bandwidth", 1.0))
        return dataclasses.replace(
            self,
            Lambda=_scale(self.Lambda, f.get("Lambda", 1.0)),
            Kd=_scale(self.Kd, f.get("Kd_scale", 1.0)),
            boundary_layer=_scale(self.boundary_layer, f.get("boundary_layer", 1.0)),
            layer_bandwidth=_scale(self.layer_bandwidth, f.get("layer_bandwidth", 1.0)),
            Gamma=_scale(self.Gamma, f.get("Gamma_scale", 1.0)),
            eta0=_scale(self.eta0, f.get("eta0_scale", 1.0)),
            observer=observer,
            torque_bandwidth=_scale(self.torque_bandwidth, f.get("torque_bandwidth", 1.0)),
            max_reaching_velocity=_scale(
                self.max_reaching_velocity, f.get("max_reaching_velocity", 1.0)
            ),
            posture_gain=_scale(self.posture_gain, f.get("posture_gain", 1.0)),
        )

    def overridden(self, overrides: Mapping[str, Any], also: tuple[str, ...] = ()) -> AutoGains:
        """The gains with `overrides` (fields by name) replaced: `auto`'s overrides.

        Args:
            overrides: field names and their values.
            also: other names the caller accepts beside the fields (for the message).

        Raises:
            ConfigurationError: a name that is not a field (the message lists the allowed).
        """
        names = {f.name for f in dataclasses.fields(self)}
        unknown = set(overrides) - names
        if unknown:
            raise ConfigurationError(
                f"unknown overrides {sorted(unknown)}; allowed: {sorted(names | set(also))}"
            )
        return dataclasses.replace(self, **overrides) if overrides else self

    # --- the records the controllers take ----------------------------------------------------
    def layer(self) -> LayerSpec:
        """The boundary layer and its bandwidth."""
        return LayerSpec(self.boundary_layer, self.layer_bandwidth)

    def law_gains(self) -> LawGains:
        """K_d, Γ, η̂(0), the layer, the robust gains, α₀ (`LawGains`)."""
        return LawGains(self.Kd, self.Gamma, self.eta0, self.layer(), self.robust, self.nominal)

    def options(self) -> LawOptions:
        """What the law does beyond the paper (`LawOptions`)."""
        return LawOptions(
            inertia_scaled=self.inertia_scaled,
            adaptive=self.adaptive,
            eta_max=self.eta_max,
            leakage=self.leakage,
            feedback_limit=self.feedback_limit,
            disturbance_feedforward=self.disturbance_feedforward,
        )

    def drive(self) -> DriveSpec:
        """The torque limit and the rate-limited torque state (`DriveSpec`, per T)."""
        return DriveSpec(
            torque_limit=self.torque_limit,
            torque_rate_limit=self.torque_rate_limit,
            torque_bandwidth=self.torque_bandwidth,
            period=self.control_dt if self.rate_aware else None,
        )

    def reaching(self) -> ReachingSpec:
        """The reaching bound and governor (`ReachingSpec`)."""
        return ReachingSpec(self.max_reaching_velocity, self.reaching_bandwidth)

    def estimator(self, robot: Robot) -> StateObserver | None:
        """A new `StateObserver` of `observer` on `robot` (None without one)."""
        return None if self.observer is None else self.observer.build(robot, self.control_dt)


def auto_joint_gains(
    regressor: Regressor,
    control_dt: float,
    *,
    q_ref: npt.ArrayLike | None = None,
    sensor: SensorSpec | None = None,
    actuator: ActuatorSpec | None = None,
) -> dict[str, Any]:
    """Deprecated: `AutoGains.design(...)` (the same gains, as one frozen record).

    Returns the design's values by the names of the constructors' keyword arguments of
    before (the estimator built), as it did.
    """
    warnings.warn(
        "auto_joint_gains is deprecated: use AutoGains.design (smc_pin.controllers.gains)",
        DeprecationWarning,
        stacklevel=2,
    )
    gains = AutoGains.design(regressor, control_dt, q_ref=q_ref, sensor=sensor, actuator=actuator)
    out: dict[str, Any] = {
        f.name: getattr(gains, f.name)
        for f in dataclasses.fields(gains)
        if f.name not in ("control_dt", "observer", "torque_rate_limit", "posture_gain")
    }
    out = {k: np.asarray(v) if isinstance(v, tuple) else v for k, v in out.items()}
    out["estimator"] = gains.estimator(regressor.robot)
    if actuator is not None:
        out["actuator"] = actuator
    return out
