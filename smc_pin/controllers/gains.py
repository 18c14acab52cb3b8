"""Gains from the model and the control period, for `JointSMC.auto` (see docs/gains.md)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.controllers.smc_base import ActuatorSpec, resolve_actuator
from smc_pin.controllers.state_observer import StateObserver, observer_gains
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = [
    "NOISE_SHARE",
    "REACHING_BANDWIDTH",
    "REACHING_VELOCITY",
    "TORQUE_BANDWIDTH",
    "NominalModel",
    "RateAwareDesign",
    "SensorSpec",
    "auto_estimator",
    "auto_joint_gains",
    "auto_regressor",
    "extra_parameter_scales",
    "observer_bandwidth",
    "observer_noise_gains",
    "parameter_scales",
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


def auto_regressor(
    regressor: Regressor | Robot, nominal: object = None, sensor: SensorSpec | None = None
) -> tuple[Regressor, np.ndarray | None]:
    """The regressor `auto` builds and θ₀ from an identified `nominal` (None otherwise).

    With `nominal` a `Robot` or a `NominalModel` (an `Identification`), θ₀ is
    `regressor.parameters(identified)`, the extras included. A `Robot` given as `regressor`
    (of the identified arm's structure) is then replaced by the identified arm itself, with a
    base-basis `SlotineLiRegressor` carrying the extras it knows (armature where it has some,
    viscous and Coulomb friction where it knows them): the whole design of `auto` (`K_d =
    k M(q)`, the observer, the rate-aware gains) then takes the identified inertia, rotor
    inertia included (with the URDF's inertia under the identified θ₀, xarm7 and z1 went
    unstable against a rate-limited drive; with the identified one they track to 0.01°,
    docs/identification.md). A `Regressor` given as `regressor` is kept (θ₀ only). Except
    the Coulomb column when `sensor` measures no velocity (`velocity="difference"`): its
    `tanh(v̂/ε)` of a velocity differenced from encoder steps flips `±F_c` on noise, a limit
    cycle against a rate-limited drive (docs/identification.md). Any other `nominal` (None,
    `"urdf"`, a vector) is left to the constructor.

    Raises:
        ConfigurationError: the identified arm is not the regressor's in structure, or has
            armature the regressor has no column for.
    """
    identified = nominal.robot() if isinstance(nominal, NominalModel) else nominal
    if not isinstance(identified, Robot):
        if isinstance(regressor, Robot):
            regressor = SlotineLiRegressor(regressor, "base")
        return regressor, None
    if isinstance(regressor, Robot):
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
        # the same arm (joints, placements), or ConfigurationError
        SlotineLiRegressor(regressor, "standard", ("armature",)).standard_parameters(identified)
        regressor = SlotineLiRegressor(identified, "base", extras)
    return regressor, np.asarray(regressor.parameters(identified), dtype=float)


def observer_bandwidth(control_dt: float) -> float:
    """ω_o = min(450, 0.45 / T) [rad/s]: the observer's poles at `exp(−0.45) ≈ 0.64` at 1 kHz."""
    return min(450.0, 0.45 / float(control_dt))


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
    if sensor is None:
        return None
    try:
        delay = int(sensor.delay_periods)
        exact = (
            sensor.position_resolution is None
            and sensor.velocity == "measured"
            and sensor.velocity_cutoff_hz is None
            and sensor.noise is None
            and delay == 0
        )
    except (AttributeError, TypeError, ValueError):
        raise ConfigurationError(
            "sensor must be a smc_pin.sensing.SensorModel (position_resolution, velocity, "
            f"velocity_cutoff_hz, noise, delay_periods), got {sensor!r}"
        ) from None
    if exact:
        return None
    return StateObserver(robot, control_dt, observer_bandwidth(control_dt), delay)


def observer_noise_gains(bandwidth: float, control_dt: float) -> tuple[float, float]:
    """How much position noise the observer passes into its estimates, period to period.

    For white position noise of standard deviation σ [rad] on the measurement, the standard
    deviation of the change of `v̂` over a period is `g_v σ` [rad/s] and that of `ŵ` is `g_w σ`
    [rad/s²]; returns `(g_v, g_w)`. From the impulse response of the observer's linear error
    dynamics (`observer_gains`), 4000 periods long (the poles are inside `exp(−0.005)`).

    Args:
        bandwidth: ω_o > 0 [rad/s].
        control_dt: T > 0 [s].
    """
    T = float(control_dt)
    l1, l2, l3 = observer_gains(bandwidth, T)
    A = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    gain = np.array([l1, l2, l3])
    x = gain.copy()  # the scaled estimate (q̂, T v̂, T² ŵ) after a unit noise sample
    prev = np.zeros(3)
    acc_v = acc_w = 0.0
    for _ in range(4000):
        dv, dw = x[1] - prev[1], x[2] - prev[2]
        acc_v += dv * dv
        acc_w += dw * dw
        prev = x
        pred = A @ x
        x = pred - gain * pred[0]
    return math.sqrt(acc_v) / T, math.sqrt(acc_w) / (T * T)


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
    `M_jj (r/√12) (k_j g_v(ω_j) + g_w(ω_j))` (`observer_noise_gains`). The largest `ω_j`
    (capped at `observer_bandwidth(T)`), with `k_j = min(ω_j, 0.5 / T)`, for which that stays
    below `noise_share · τ̇_max,j T` is chosen; `Λ_j = 0.3 k_j` (at most `0.1 / T`). Light
    distal joints get the full bandwidth, heavy proximal ones what their rate budget allows.

    Args:
        inertia_diagonal: `M_jj` of the controller's model at the reference pose `(nv,)`
            [kg·m²].
        control_dt: T [s].
        rate_limit: τ̇_max `(nv,)` [N·m/s].
        position_resolution: the encoder step r [rad], or None (exact positions: the cap).
        noise_share: the budget's share the noise may take (std per period).
    """
    T = float(control_dt)
    m_diag = np.asarray(inertia_diagonal, dtype=float)
    budget = np.asarray(rate_limit, dtype=float) * T
    sigma = 0.0 if position_resolution is None else float(position_resolution) / math.sqrt(12.0)
    top = observer_bandwidth(T)
    grid = np.unique(np.concatenate([np.geomspace(20.0, top, 40), [top]]))
    table = [(w, *observer_noise_gains(w, T)) for w in grid]
    nv = m_diag.shape[0]
    k, band, noise = np.empty(nv), np.empty(nv), np.empty(nv)
    for j in range(nv):
        chosen = table[0]
        for entry in table:
            w, gv, gw = entry
            kj = min(w, 0.5 / T)
            if m_diag[j] * sigma * (kj * gv + gw) <= noise_share * budget[j]:
                chosen = entry
        w, gv, gw = chosen
        band[j], k[j] = w, min(w, 0.5 / T)
        noise[j] = m_diag[j] * sigma * (k[j] * gv + gw)
    lam = np.minimum(0.3 * k, 0.1 / T)
    return RateAwareDesign(k, lam, band, noise, budget)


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


def auto_joint_gains(
    regressor: Regressor,
    control_dt: float,
    *,
    q_ref: npt.ArrayLike | None = None,
    sensor: SensorSpec | None = None,
    actuator: ActuatorSpec | None = None,
    nominal: npt.ArrayLike | None = None,
) -> dict[str, Any]:
    """Every gain of `JointSMC` from the model and the control period `dt` [s].

    The reasoning is in docs/gains.md. In short, with the rates capped at their 1 kHz values:

    - `Λ = λ I`, `λ = min(100, 0.1 / dt)` [1/s];
    - `K_d = k M(q)` (inertia-scaled, the model's inertia at the current configuration),
      `k = min(500, 0.5 / dt)` [1/s]: the same bandwidth on every joint, whatever its inertia;
    - boundary layer `φ = 0.02` [rad/s] on every joint, widened online so that the switching
      term adds at most `min(400, 0.4 / dt)` [1/s] of bandwidth (`layer_bandwidth`);
    - nominal parameters from the controller's URDF (or `nominal` `(m,)`, an identified
      model's, `auto_regressor`); η̂ bounds `abs(α − α₀)`;
    - `η̂(0)_i = 0.02 a_i` and `Γ_i = a_i / (c_i φ)`, `a_i = max(abs(α₀_i), 1e-3 max abs(α₀))`
      the parameter's scale (the extras of a `SlotineLiRegressor`: `extra_parameter_scales`)
      and `c_i` the RMS of column i of Φ near `q_ref`;
    - torque limits from the URDF's effort limits when every joint has one;
    - with a `sensor` that is not exact, the `StateObserver` of `auto_estimator` as the
      controller's `estimator` (the gains above stay: the observer gives the law the state
      they were chosen for).

    With an `actuator` that limits the torque rate (`ActuatorModel.franka()`), the law is made
    rate-aware (docs/gains.md, "Rate-aware gains"): the torque is a state that moves by at most
    `τ̇_max T` per period from the torque held; per joint, the observer bandwidth and `K_d`
    are those of `rate_aware_design` (the encoder noise kept to `NOISE_SHARE`, a fifth, of the
    rate budget),
    with `Λ_j = 0.3 k_j` and the layer bandwidth at the smallest `k_j`; the observer is always
    built (exact sensing included: it supplies the disturbance estimate) and its disturbance
    estimate fed forward (`− M(q) ŵ`); the reaching velocity is bounded at
    `REACHING_VELOCITY`; the effort limit is the smaller of the URDF's and the drive's.
    """
    dt = float(control_dt)
    robot = regressor.robot
    alpha0 = regressor.parameters() if nominal is None else np.asarray(nominal, dtype=float)
    scale = extra_parameter_scales(regressor, parameter_scales(alpha0), q_ref)
    cols = np.maximum(regressor_column_scales(regressor, q_ref), 1e-9)
    phi = 0.02
    effort = robot.effort_limit
    has_limits = bool(np.all(effort > 0) and np.all(np.isfinite(effort)))
    gains: dict[str, Any] = {
        "Lambda": min(100.0, 0.1 / dt),
        "Kd": min(500.0, 0.5 / dt),
        "inertia_scaled": True,
        "Gamma": scale / (cols * phi),
        "eta0": 0.02 * scale,
        "boundary_layer": phi,
        "layer_bandwidth": min(400.0, 0.4 / dt),
        "robust": None,
        "nominal": alpha0,
        "torque_limit": effort if has_limits else None,
        "estimator": auto_estimator(robot, dt, sensor),
    }
    if actuator is None:
        return gains
    rate = resolve_actuator(robot, gains["torque_limit"], actuator)[1]
    gains["actuator"] = actuator
    if rate is None:  # an effort limit only: the law clips, the gains stay
        return gains
    q0 = robot.neutral() if q_ref is None else as_vector(q_ref, robot.nq, "q_ref")
    inertia = np.asarray(pin.crba(robot.model, robot.model.createData(), q0))
    resolution = None if sensor is None else sensor.position_resolution
    delay = 0 if sensor is None else int(sensor.delay_periods)
    design = rate_aware_design(np.diag(inertia), dt, rate, resolution)
    gains.update(
        Lambda=design.Lambda,
        Kd=design.k,
        layer_bandwidth=float(np.min(design.k)),
        estimator=StateObserver(robot, dt, design.bandwidth, delay),
        disturbance_feedforward=True,
        max_reaching_velocity=REACHING_VELOCITY,
        reaching_bandwidth=REACHING_BANDWIDTH,
        torque_bandwidth=TORQUE_BANDWIDTH,
    )
    return gains
