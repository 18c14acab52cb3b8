"""`Episode`: one run of a campaign, fully determined by its spec and its index, and how to run it.

The scenario is the benchmarks' (docs/benchmarks.md): joint space, per-joint sinusoids of
0.4 rad at 0.25 Hz about the robot's `home()`; Cartesian space, a 5 cm-radius pose circle at
0.5 Hz from `home()`. The controllers are those of `smc_pin.benchmarks.validation` on the
nominal robot; the plant carries the drawn perturbations; under non-exact sensing every law
acts on the same delay-compensating `StateObserver` (which knows the delay). Metrics are over
the second half of the episode.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import threading
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from smc_pin._version import __version__
from smc_pin.campaign.spec import CONTROLLERS, PERTURBATION_KEYS, SPACES, CampaignSpec
from smc_pin.errors import SmcPinError

__all__ = [
    "EPISODE_COLUMNS",
    "Episode",
    "episodes_of",
    "failed_row",
    "run_batch",
    "run_episode",
]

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
    "status",
    "message",
    "rms",
    "max",
    "unit",
    "peak_torque",
    "chattering",
    "wall_s",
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

    @property
    def key(self) -> str:
        """A hash of the full definition and the package version (the resume key)."""
        text = json.dumps({"v": __version__, **asdict(self)}, sort_keys=True)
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
    """Every episode of `spec`: combinations × draws, combination-major."""
    draws = [_draw(spec, i) for i in range(spec.episodes)]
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
            **draws[i],
        )
        for robot, ctrl, plant, sensing in spec.combinations
        for i in range(spec.episodes)
    ]


@functools.lru_cache(maxsize=8)
def _nominal(robot: str) -> Any:
    """The robot as the controller knows it (cached per worker process)."""
    from smc_pin.robot import load_robot

    return load_robot(robot, load_geometry=False)


@functools.lru_cache(maxsize=16)
def _regressor(robot: str, thread: int) -> Any:
    """The nominal robot's base-basis regressor, per worker thread (its buffers are not shared).

    Finding the base parameters costs about a second on a 7-joint arm, more than a 1 s
    episode; the result depends on the kinematics only (seeded), so a cached one is the same.
    """
    from smc_pin.regressor import SlotineLiRegressor

    return SlotineLiRegressor(_nominal(robot), "base")


def _plant_robot(ep: Episode, robot: Any) -> Any:
    from smc_pin.simulation.tracking import payload_past_last_joint

    out = robot if ep.mass_scale == 1.0 else robot.with_scaled_masses(ep.mass_scale)
    if ep.payload_kg > 0:
        if robot.name == "su_leung_2link":  # the paper's load: at the tip of link 2
            out = out.with_payload(ep.payload_kg, (0.8, 0.0, 0.0), joint="joint2")
        else:
            out = payload_past_last_joint(out, ep.payload_kg)
    return out


def _controller(ep: Episode, robot: Any, q_ref: np.ndarray, sensor: Any) -> tuple[Any, Any]:
    """The controller and the estimator in front of it (None: the SMC's own)."""
    from smc_pin.benchmarks.quality import _arm_controllers
    from smc_pin.controllers import CartesianSMC, JointSMC
    from smc_pin.controllers.gains import observer_bandwidth
    from smc_pin.controllers.state_observer import StateObserver

    dt = ep.control_dt
    cartesian = ep.space == "cartesian"
    reg = _regressor(ep.robot, threading.get_ident())
    if ep.controller == "smc":
        if cartesian:
            frame = robot.end_effector_frame
            return CartesianSMC.auto(reg, frame, "pose", dt, q_ref=q_ref, sensor=sensor), None
        return JointSMC.auto(reg, dt, q_ref=q_ref, sensor=sensor), None
    shared = (
        None
        if sensor.is_exact
        else StateObserver(robot, dt, observer_bandwidth(dt), sensor.delay_periods)
    )
    name = CONTROLLERS[ep.controller][SPACES.index(ep.space)]
    return _arm_controllers(robot, q_ref, cartesian, reg)[str(name)], shared


def run_episode(ep: Episode) -> dict[str, Any]:
    """Run one episode; a diverged or failing run is a recorded outcome, never an exception.

    Returns:
        A row with the columns `EPISODE_COLUMNS`: status `"ok"`, `"diverged"` (a
        `SimulationError`) or `"failed"` (any other error, its message kept); `rms`, `max`:
        worst-joint RMS and max error [deg] (Cartesian: position [mm]) over the second half;
        `peak_torque` [N·m]; `chattering`, the total variation of u per second summed over
        joints [N·m/s]; `wall_s`, the episode's wall time [s].
    """
    import pinocchio as pin

    from smc_pin.plants import Friction, make_plant
    from smc_pin.sensing import SensorModel
    from smc_pin.simulation import simulate, task_metrics, tracking_metrics
    from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

    start = time.perf_counter()
    row = failed_row(ep, "")
    row["status"] = "ok"
    t_after = ep.duration / 2
    try:
        robot = _nominal(ep.robot)
        base = SensorModel.realistic() if ep.sensing == "realistic" else SensorModel()
        sensor = replace(base, delay_periods=base.delay_periods + ep.delay_periods)
        q_ref = robot.home()
        if ep.space == "cartesian":
            pose = frame_pose(robot, q_ref, robot.end_effector_frame)
            reference: Any = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
        else:
            reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
        error = np.full(robot.nv, ep.initial_error_rad)
        q0 = np.asarray(pin.integrate(robot.model, q_ref, error))
        controller, estimator = _controller(ep, robot, q_ref, sensor)
        friction = Friction(ep.viscous, ep.coulomb) if ep.viscous or ep.coulomb else None
        plant = make_plant(_plant_robot(ep, robot), ep.plant, friction=friction)
        try:
            result = simulate(
                plant, controller, reference, ep.duration, control_dt=ep.control_dt, q0=q0,
                sensor=sensor, estimator=estimator, seed=ep.seed, progress=False,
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
    except SmcPinError as exc:
        diverged = type(exc).__name__ == "SimulationError"
        row.update(status="diverged" if diverged else "failed", message=_first_line(exc))
    except Exception as exc:  # a failing episode is an outcome: keep the campaign going
        row.update(status="failed", message=f"{type(exc).__name__}: {_first_line(exc)}")
    row["wall_s"] = time.perf_counter() - start
    return {k: row[k] for k in EPISODE_COLUMNS}


def failed_row(ep: Episode, message: str) -> dict[str, Any]:
    """The row of an episode that failed with `message` (metrics NaN)."""
    row: dict[str, Any] = {"key": ep.key, **asdict(ep), "status": "failed", "message": message}
    row.update(rms=math.nan, max=math.nan, peak_torque=math.nan, chattering=math.nan)
    row.update(unit="mm" if ep.space == "cartesian" else "deg", wall_s=0.0)
    return {k: row[k] for k in EPISODE_COLUMNS}


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:300] if text else type(exc).__name__


def run_batch(episodes: list[Episode]) -> list[dict[str, Any]]:
    """Run episodes one after the other (one Dask task), warnings silenced."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [run_episode(ep) for ep in episodes]
