"""`Episode`: one run of a campaign, fully determined by its spec and its index, and how to run it.

The scenario is the benchmarks' (docs/benchmarks.md): joint space, per-joint sinusoids of
0.4 rad at 0.25 Hz about the robot's `home()`; Cartesian space, a 5 cm-radius pose circle at
0.5 Hz from `home()`. The plant carries the drawn perturbations (and the spec's actuator);
metrics are over the second half of the episode.

`run_episode(ep, controller)` is the one runner campaigns and tuning share: `controller` is a
factory `EpisodeSetup -> (controller, estimator)`; the campaigns' default,
`campaign_controller`, builds the spec's law with `smc_pin.controllers.arm_controller` (under
non-exact sensing every law but the SMC, which builds its own, acts on the same
delay-compensating `StateObserver`). Tuning passes one that builds the trial's gains.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from smc_pin.campaign.spec import CONTROLLERS, PERTURBATION_KEYS, SPACES, CampaignSpec
from smc_pin.errors import SmcPinError

if TYPE_CHECKING:
    from smc_pin.controllers import Controller, StateEstimator
    from smc_pin.regressor import SlotineLiRegressor
    from smc_pin.robot import Robot
    from smc_pin.sensing import ActuatorModel, SensorModel
    from smc_pin.simulation import SimulationResult

__all__ = [
    "EPISODE_COLUMNS",
    "FAILURE_KINDS",
    "ControllerFactory",
    "Episode",
    "EpisodeSetup",
    "campaign_controller",
    "episodes_of",
    "failed_row",
    "nominal_regressor",
    "nominal_robot",
    "plant_robot",
    "run_batch",
    "run_episode",
]

#: why a run failed: the law (its controller diverged or raised) or the machinery around it
FAILURE_KINDS = ("controller", "infrastructure")

#: the columns of a campaign's episodes table, in order
EPISODE_COLUMNS = (
    "key",
    "campaign",
    "draw",
    "robot",
    "controller",
    "plant",
    "sensing",
    "space",
    *PERTURBATION_KEYS,
    "seed",
    "duration",
    "control_dt",
    "actuator",
    "friction_model",
    "robot_sha",
    "code",
    "identification",
    "status",
    "failure_kind",
    "message",
    "rms",
    "max",
    "unit",
    "peak_torque",
    "chattering",
    "saturation",
    "max_torque_rate",
    "rate_limit_share",
    "wall_s",
)
#: the metric columns, NaN in a failed row
METRIC_COLUMNS = (
    "rms",
    "max",
    "peak_torque",
    "chattering",
    "saturation",
    "max_torque_rate",
    "rate_limit_share",
)


@dataclass(frozen=True)
class Episode:
    """One episode: a combination and its drawn perturbations.

    Attributes:
        campaign: the spec's name.
        draw: the draw index `i` in `[0, episodes)` (shared by every combination).
        robot, controller, plant, sensing, space: the combination (short controller name).
        payload_kg, mass_scale, viscous, coulomb, delay_periods, initial_error_rad: the draws.
        seed: the sensor-noise seed of the run.
        duration: simulated time [s].
        control_dt: the control period [s].
        actuator: the drive on the plant side, `"none"` or `"franka"` (`ActuatorModel.named`).
        friction_model: the plant's Coulomb model (`smc_pin.plants.FRICTION_MODELS`).
        robot_sha: the fingerprint of the robot's files (`robot_fingerprint`).
        code: the fingerprint of the code (`code_fingerprint`).
        identification: the identification file the SMC takes θ₀ from, or "" (the URDF's).
    """

    campaign: str
    draw: int
    robot: str
    controller: str
    plant: str
    sensing: str
    space: str
    payload_kg: float
    mass_scale: float
    viscous: float
    coulomb: float
    delay_periods: int
    initial_error_rad: float
    seed: int
    duration: float
    control_dt: float
    actuator: str = "none"
    friction_model: str = "sign"
    robot_sha: str = ""
    code: str = ""
    identification: str = ""

    def _fields(self) -> dict[str, Any]:
        """The fields hashed: `identification` only when there is one.

        The keys of campaigns without one stay as they were.
        """
        fields = asdict(self)
        if not fields["identification"]:
            del fields["identification"]
        return fields

    @property
    def key(self) -> str:
        """The resume key: a hash of the full definition, the robot's files and the code."""
        text = json.dumps(self._fields(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    @property
    def definition_key(self) -> str:
        """A hash of the definition alone (what the spec says), without the fingerprints."""
        text = json.dumps({**self._fields(), "robot_sha": "", "code": ""}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


def _draw(spec: CampaignSpec, i: int) -> dict[str, Any]:
    """The perturbations of draw `i`: uniform in each range, seeded by `(seed, i)`."""
    rng = np.random.default_rng((spec.seed, i))
    p = spec.perturbations
    out: dict[str, Any] = {}
    for key in PERTURBATION_KEYS:
        if key == "delay_periods":
            continue
        lo, hi = getattr(p, key)
        out[key] = float(rng.uniform(lo, hi))
    lo_d, hi_d = p.delay_periods
    out["delay_periods"] = int(rng.integers(lo_d, hi_d, endpoint=True))
    out["seed"] = int(rng.integers(2**31))
    return out


def episodes_of(spec: CampaignSpec) -> list[Episode]:
    """Every episode of `spec`: combinations × draws, combination-major, fingerprinted."""
    from smc_pin.campaign.fingerprint import code_fingerprint, robot_fingerprint

    draws = [_draw(spec, i) for i in range(spec.episodes)]
    code = code_fingerprint()
    shas = {robot: robot_fingerprint(robot) for robot in spec.robots}
    files = dict(spec.identification)
    return [
        Episode(
            spec.name,
            i,
            robot,
            ctrl,
            plant,
            sensing,
            spec.space,
            duration=spec.duration,
            control_dt=spec.control_dt,
            actuator=spec.actuator,
            friction_model=spec.friction_model,
            robot_sha=shas[robot],
            code=code,
            identification=files.get(robot, "") if ctrl == "smc" else "",
            **draws[i],
        )
        for robot, ctrl, plant, sensing in spec.combinations
        for i in range(spec.episodes)
    ]


@functools.lru_cache(maxsize=8)
def nominal_robot(robot: str, robot_sha: str = "") -> Robot:
    """The robot as the controller knows it (cached per worker process).

    Args:
        robot: a robot name or URDF path.
        robot_sha: the fingerprint of its files (`Episode.robot_sha`): part of the cache key,
            so a worker that outlives an edit of the URDF loads the new file.
    """
    from smc_pin.robot import load_robot

    return load_robot(robot, load_geometry=False)


@functools.lru_cache(maxsize=16)
def _regressor(robot: str, robot_sha: str, thread: int) -> SlotineLiRegressor:
    from smc_pin.regressor import SlotineLiRegressor

    return SlotineLiRegressor(nominal_robot(robot, robot_sha), "base")


def nominal_regressor(robot: str, robot_sha: str = "") -> SlotineLiRegressor:
    """The nominal robot's base-basis regressor, cached per worker thread (buffers not shared).

    Finding the base parameters costs about a second on a 7-joint arm, more than a 1 s
    episode; the result depends on the kinematics only (seeded), so a cached one is the same.
    """
    return _regressor(robot, robot_sha, threading.get_ident())


@functools.lru_cache(maxsize=8)
def _identified(
    path: str, robot: str, robot_sha: str, velocity: str, thread: int
) -> tuple[Any, Any]:
    from smc_pin.controllers.gains import auto_regressor
    from smc_pin.identification import Identification
    from smc_pin.sensing import SensorModel

    nominal = Identification.load(path, nominal_robot(robot, robot_sha))
    sensor = SensorModel(velocity=velocity)  # auto_regressor reads its velocity only
    return nominal, auto_regressor(nominal.nominal, nominal, sensor)


def identified_nominal(
    path: str, robot: str, robot_sha: str = "", sensor: SensorModel | None = None
) -> tuple[Any, Any]:
    """The identification of `path` and the regressor with its extras (cached per thread).

    The regressor is `auto`'s for it (`auto_regressor`): the identified arm, without the
    Coulomb column when `sensor` differences positions for the velocity.
    """
    velocity = "measured" if sensor is None else sensor.velocity
    return _identified(path, robot, robot_sha, velocity, threading.get_ident())


def plant_robot(ep: Episode, robot: Robot) -> Robot:
    """The plant's robot: `robot` with the episode's mass scale and payload."""
    from smc_pin.robot import payload_past_last_joint

    out = robot if ep.mass_scale == 1.0 else robot.with_scaled_masses(ep.mass_scale)
    if ep.payload_kg > 0:
        if robot.name == "su_leung_2link":  # the paper's load: at the tip of link 2
            out = out.with_payload(ep.payload_kg, (0.8, 0.0, 0.0), joint="joint2")
        else:
            out = payload_past_last_joint(out, ep.payload_kg)
    return out


@dataclass(frozen=True)
class EpisodeSetup:
    """What a controller factory is given to build the episode's controller.

    Attributes:
        episode: the episode.
        robot: the nominal robot (what the controller may know).
        regressor: its base-basis regressor (shared within the worker thread).
        q_ref: the scenario's centre configuration `(nq,)` (`robot.home()`).
        sensor: the sensing the controller is fed (the episode's delay included).
        actuator: the drive on the plant side, or None.
        nominal: the episode's identification (`Episode.identification` loaded), or None;
            `regressor` then carries the extras it identified.
    """

    episode: Episode
    robot: Robot
    regressor: SlotineLiRegressor
    q_ref: np.ndarray
    sensor: SensorModel
    actuator: ActuatorModel | None
    nominal: Any = None


#: builds an episode's controller and the estimator in front of it (None: none or its own)
ControllerFactory = Callable[[EpisodeSetup], "tuple[Controller, StateEstimator | None]"]


def campaign_controller(setup: EpisodeSetup) -> tuple[Controller, StateEstimator | None]:
    """The spec's law (short name, `CONTROLLERS`) by `arm_controller`, and its estimator.

    Every law gets the episode's sensor and drive (`arm_controller`); the laws without an
    observer of their own act on a fresh copy of the SMC's (`arm_estimator`).
    """
    from smc_pin.controllers import arm_controller, arm_estimator

    ep, robot = setup.episode, setup.robot
    dt = ep.control_dt
    name = str(CONTROLLERS[ep.controller][SPACES.index(ep.space)])
    sensor = None if setup.sensor.is_exact else setup.sensor
    if setup.nominal is not None and ep.controller == "smc":  # θ₀ from the identification
        from smc_pin.controllers import CartesianSMC, JointSMC

        if ep.space == "cartesian":
            smc: Controller = CartesianSMC.auto(
                setup.regressor, robot.end_effector_frame, "pose", dt, q_ref=setup.q_ref,
                sensor=sensor, actuator=setup.actuator, nominal=setup.nominal,
            )  # fmt: skip
        else:
            smc = JointSMC.auto(
                setup.regressor, dt, q_ref=setup.q_ref, sensor=sensor, actuator=setup.actuator,
                nominal=setup.nominal,
            )  # fmt: skip
        return smc, None
    controller = arm_controller(
        name, robot, setup.q_ref, cartesian=ep.space == "cartesian", regressor=setup.regressor,
        control_dt=dt, sensor=sensor, actuator=setup.actuator,
    )  # fmt: skip
    estimator = arm_estimator(
        controller, setup.regressor, setup.q_ref, control_dt=dt, sensor=sensor,
        actuator=setup.actuator,
    )  # fmt: skip
    return controller, estimator


def _torque_limit(law: Any) -> Any:
    """The law's torque limit `(nv,)` [N·m] or None (the SMCs hold it on their `law`)."""
    limit = getattr(law, "torque_limit", None)
    if limit is None:
        limit = getattr(getattr(law, "law", None), "torque_limit", None)
    return limit


def _saturation(u: np.ndarray, limit: Any) -> float:
    """The share of samples where some joint's torque is at its limit (0.1 % of it)."""
    if limit is None or u.size == 0:
        return 0.0
    at = np.any(np.abs(u) >= 0.999 * np.asarray(limit, dtype=float), axis=1)
    return float(np.mean(at))


def _torque_rates(result: SimulationResult) -> tuple[float, float]:
    """`(max_torque_rate, rate_limit_share)` of the worst joint (`smc_pin.simulation.metrics`).

    The max |Δu_command| / T over the run [N·m/s], the start from the drive's held torque
    included; the share of periods at the drive's rate limit (0 without one: never at a
    limit, and rows stay comparable with ==).
    """
    from smc_pin.simulation import command_torque_rates, rate_limit_share

    rates = command_torque_rates(result)
    if rates.size == 0:
        return math.nan, math.nan
    share = rate_limit_share(result, rates=rates)
    return float(np.max(rates)), float(np.max(share)) if np.all(np.isfinite(share)) else 0.0


def run_episode(ep: Episode, controller: ControllerFactory | None = None) -> dict[str, Any]:
    """Run one episode; a diverged or failing run is a recorded outcome, never an exception.

    Args:
        ep: the episode.
        controller: the factory of its controller (default `campaign_controller`).

    Returns:
        A row with the columns `EPISODE_COLUMNS`: status `"ok"`, `"diverged"` (a
        `SimulationError`) or `"failed"` (any other error, its message kept), and for a
        failure its `failure_kind` (`"controller"`; `"infrastructure"` for a `MemoryError`);
        `rms`, `max`: worst-joint RMS and max error [deg] (Cartesian: position [mm]) over the
        second half; `peak_torque` [N·m]; `chattering`, the total variation of u per second
        summed over joints [N·m/s]; `saturation`, the share of the second half with some
        torque at the controller's `torque_limit`; `max_torque_rate` [N·m/s] and
        `rate_limit_share`, worst joint; `wall_s`, the episode's wall time [s].
    """
    import pinocchio as pin

    from smc_pin.plants import Friction, make_plant
    from smc_pin.sensing import ActuatorModel, SensorModel
    from smc_pin.simulation import simulate, task_metrics, tracking_metrics
    from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

    factory = campaign_controller if controller is None else controller
    start = time.perf_counter()
    row = failed_row(ep, "")
    row.update(status="ok", failure_kind="")
    t_after = ep.duration / 2
    try:
        robot = nominal_robot(ep.robot, ep.robot_sha)
        base = SensorModel.realistic() if ep.sensing == "realistic" else SensorModel()
        sensor = replace(base, delay_periods=base.delay_periods + ep.delay_periods)
        actuator = ActuatorModel.named(ep.actuator)
        q_ref = robot.home()
        if ep.space == "cartesian":
            pose = frame_pose(robot, q_ref, robot.end_effector_frame)
            reference: Any = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
        else:
            reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
        error = np.full(robot.nv, ep.initial_error_rad)
        q0 = np.asarray(pin.integrate(robot.model, q_ref, error))
        nominal, reg = (
            identified_nominal(ep.identification, ep.robot, ep.robot_sha, sensor)
            if ep.identification
            else (None, nominal_regressor(ep.robot, ep.robot_sha))
        )
        setup = EpisodeSetup(ep, robot, reg, q_ref, sensor, actuator, nominal)
        law, estimator = factory(setup)
        friction = (
            Friction(ep.viscous, ep.coulomb, ep.friction_model)
            if ep.viscous or ep.coulomb
            else None
        )
        plant = make_plant(plant_robot(ep, robot), ep.plant, friction=friction)
        try:
            result = simulate(
                plant, law, reference, ep.duration, control_dt=ep.control_dt, q0=q0,
                sensor=sensor, estimator=estimator, seed=ep.seed, progress=False,
                actuator=actuator,
            )  # fmt: skip
        finally:
            plant.close()
        if ep.space == "cartesian":
            tm = task_metrics(result, t_after)
            rms, mx = 1e3 * tm.position_rms, 1e3 * tm.position_max
            variation, peak = tm.torque_variation_per_s, tm.max_abs_torque
        else:
            jm = tracking_metrics(result, t_after)
            rms = math.degrees(float(np.max(jm.rms_error)))
            mx = math.degrees(float(np.max(jm.max_error)))
            variation, peak = jm.torque_variation_per_s, jm.max_abs_torque
        row.update(rms=float(rms), max=float(mx), peak_torque=float(np.max(peak)))
        row.update(chattering=float(np.sum(variation)))
        window = result.t >= t_after - 1e-12
        row["saturation"] = _saturation(result.u[window], _torque_limit(law))
        row["max_torque_rate"], row["rate_limit_share"] = _torque_rates(result)
    except SmcPinError as exc:
        diverged = type(exc).__name__ == "SimulationError"
        row.update(status="diverged" if diverged else "failed", message=_first_line(exc))
        row["failure_kind"] = "controller"
    except MemoryError as exc:  # the machine, not the law
        row.update(status="failed", failure_kind="infrastructure")
        row["message"] = f"MemoryError: {_first_line(exc)}"
    except Exception as exc:  # a failing episode is an outcome: keep the campaign going
        row.update(status="failed", message=f"{type(exc).__name__}: {_first_line(exc)}")
        row["failure_kind"] = "controller"
    row["wall_s"] = time.perf_counter() - start
    return {k: row[k] for k in EPISODE_COLUMNS}


def failed_row(ep: Episode, message: str, failure_kind: str = "controller") -> dict[str, Any]:
    """The row of an episode that failed with `message` (metrics NaN).

    Args:
        ep: the episode.
        message: what happened.
        failure_kind: one of `FAILURE_KINDS`.
    """
    row: dict[str, Any] = {"key": ep.key, **asdict(ep), "status": "failed", "message": message}
    row.update(dict.fromkeys(METRIC_COLUMNS, math.nan), failure_kind=failure_kind)
    row.update(unit="mm" if ep.space == "cartesian" else "deg", wall_s=0.0)
    return {k: row[k] for k in EPISODE_COLUMNS}


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:300] if text else type(exc).__name__


def run_batch(
    episodes: list[Episode], controller: ControllerFactory | None = None
) -> list[dict[str, Any]]:
    """Run episodes one after the other (one Dask task), warnings silenced."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [run_episode(ep, controller) for ep in episodes]
