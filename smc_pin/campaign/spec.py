"""`CampaignSpec`: what a robustness campaign runs, read from TOML and checked before any work.

A spec names the combinations (robot × controller × plant × sensing) and the perturbation
ranges; every combination runs the same `episodes` draws of the perturbations (common random
numbers: the laws meet the same plants), draw `i` seeded by `(seed, i)`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smc_pin._toml import read_toml
from smc_pin.errors import ConfigurationError
from smc_pin.plants import ENGINES, FRICTION_MODELS

__all__ = [
    "ACTUATORS",
    "CAMPAIGN_KEYS",
    "CONTROLLERS",
    "PERTURBATION_KEYS",
    "SENSINGS",
    "SPACES",
    "CampaignSpec",
    "Perturbations",
]

#: the spec's short controller names → the names of the benchmarks (joint, Cartesian)
CONTROLLERS: dict[str, tuple[str, str | None]] = {
    "smc": ("SMC bound estimation", "SMC bound estimation"),
    "classic_smc": ("classic SMC", "classic SMC"),
    "adaptive": ("Slotine-Li adaptive", None),
    "computed_torque": ("computed torque", "task computed torque"),
}
SENSINGS = ("exact", "realistic")
SPACES = ("joint", "cartesian")
CAMPAIGN_KEYS = (
    "name",
    "episodes",
    "duration",
    "control_dt",
    "seed",
    "robots",
    "controllers",
    "plants",
    "sensing",
    "space",
    "actuator",
    "friction_model",
    "identification",
)
#: the drives a spec may put on the plant side (`smc_pin.sensing.ActuatorModel.named`)
ACTUATORS = ("none", "franka")
PERTURBATION_KEYS = (
    "payload_kg",
    "mass_scale",
    "viscous",
    "coulomb",
    "delay_periods",
    "initial_error_rad",
)
_NONNEGATIVE = ("payload_kg", "viscous", "coulomb", "delay_periods", "initial_error_rad")


@dataclass(frozen=True)
class Perturbations:
    """The ranges `[lo, hi]` each episode draws from, uniformly (`delay_periods`: integers).

    Attributes:
        payload_kg: an unknown point mass 5 cm past the last joint [kg] (the paper arm: at the
            tip of link 2, as in the benchmarks), ≥ 0.
        mass_scale: every link's inertial parameters scaled by this factor, > 0.
        viscous: joint viscous friction of the plant [N·m·s/rad], ≥ 0.
        coulomb: joint Coulomb friction of the plant [N·m], ≥ 0.
        delay_periods: whole control periods added to the sensing's actuation delay, ≥ 0.
        initial_error_rad: the initial error added to every joint [rad], ≥ 0.
    """

    payload_kg: tuple[float, float] = (0.0, 0.0)
    mass_scale: tuple[float, float] = (1.0, 1.0)
    viscous: tuple[float, float] = (0.0, 0.0)
    coulomb: tuple[float, float] = (0.0, 0.0)
    delay_periods: tuple[int, int] = (0, 0)
    initial_error_rad: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign: the `[campaign]` and `[perturbations]` tables of its TOML file.

    Attributes:
        name: a label written into every row.
        episodes: draws of the perturbations per combination, > 0.
        duration: simulated time of an episode [s], > 0.
        control_dt: the control period [s], > 0 and < duration.
        seed: draw `i` uses `numpy.random.default_rng((seed, i))`.
        robots: robot names (`smc-pin robots`) or URDF paths.
        controllers: among `smc`, `classic_smc`, `adaptive`, `computed_torque`.
        plants: engines among `pinocchio`, `mujoco`, `pybullet`.
        sensing: among `exact`, `realistic` (`SensorModel.realistic()`).
        space: `joint` (per-joint sinusoids) or `cartesian` (the pose circle).
        actuator: the drive on the plant side, `none` or `franka` (`ActuatorModel.named`),
            given to `simulate(actuator=)` and to the controllers' factory.
        friction_model: the plants' Coulomb model, `sign` (every engine alike, the default)
            or `stick_slip` (MuJoCo's frictionloss; MuJoCo plants only).
        perturbations: the ranges drawn per episode.
        identification: `(robot, file)` pairs: the SMC of that robot takes θ₀ from the
            identification file (`smc-pin identify`'s `identification.json`;
            `JointSMC.auto(..., nominal=...)`). In the TOML, `identification = "file"` (one
            robot) or a table `{robot = "file"}`; paths relative to the spec's folder.
    """

    name: str
    episodes: int
    duration: float = 1.0
    control_dt: float = 1e-3
    seed: int = 0
    robots: tuple[str, ...] = ("ur5",)
    controllers: tuple[str, ...] = tuple(CONTROLLERS)
    plants: tuple[str, ...] = ("pinocchio",)
    sensing: tuple[str, ...] = ("exact",)
    space: str = "joint"
    actuator: str = "none"
    friction_model: str = "sign"
    perturbations: Perturbations = field(default_factory=Perturbations)
    identification: tuple[tuple[str, str], ...] = ()

    @classmethod
    def from_toml(cls, path: str | Path) -> CampaignSpec:
        """Read and check a spec file.

        Raises:
            ConfigurationError: a missing or unreadable file, or a spec `from_dict` rejects.
        """
        return cls.from_dict(read_toml(path, "campaign spec"), source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "campaign spec") -> CampaignSpec:
        """Check the parsed TOML tables and build the spec (robots are loaded to check them).

        Raises:
            ConfigurationError: an unknown table or key (the message lists the valid ones), a
                wrong type, a range with lo > hi, a negative mass, friction, delay or error, a
                non-positive mass scale, an unknown controller, engine, sensing, space or
                robot, or episodes ≤ 0.
        """
        _only(data, ("campaign", "perturbations"), f"{source}: table")
        camp = data.get("campaign")
        if not isinstance(camp, dict):
            raise ConfigurationError(f"{source}: a [campaign] table is required")
        _only(camp, CAMPAIGN_KEYS, f"{source}: [campaign] key")
        if "name" not in camp or "episodes" not in camp:
            raise ConfigurationError(f"{source}: [campaign] needs at least 'name' and 'episodes'")
        pert = data.get("perturbations", {})
        if not isinstance(pert, dict):
            raise ConfigurationError(f"{source}: [perturbations] must be a table")
        _only(pert, PERTURBATION_KEYS, f"{source}: [perturbations] key")
        name = camp["name"]
        if not isinstance(name, str) or not name:
            raise ConfigurationError(f"campaign.name must be a non-empty string, got {name!r}")
        episodes = camp["episodes"]
        if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
            raise ConfigurationError(f"campaign.episodes must be an integer > 0, got {episodes!r}")
        duration = _positive(camp.get("duration", 1.0), "campaign.duration", "s")
        control_dt = _positive(camp.get("control_dt", 1e-3), "campaign.control_dt", "s")
        if control_dt >= duration:
            raise ConfigurationError(
                f"campaign.control_dt ({control_dt} s) must be below campaign.duration "
                f"({duration} s)"
            )
        seed = camp.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigurationError(f"campaign.seed must be an integer >= 0, got {seed!r}")
        space = camp.get("space", "joint")
        if space not in SPACES:
            raise ConfigurationError(f"campaign.space must be one of {SPACES}, got {space!r}")
        allowed = [k for k, v in CONTROLLERS.items() if v[SPACES.index(space)] is not None]
        controllers = _choices(camp, "controllers", tuple(allowed), allowed, space)
        plants = _choices(camp, "plants", ("pinocchio",), ENGINES, space)
        sensing = _choices(camp, "sensing", ("exact",), SENSINGS, space)
        robots = _robots(camp.get("robots", ["ur5"]))
        actuator = camp.get("actuator", "none")
        if actuator not in ACTUATORS:
            raise ConfigurationError(
                f"campaign.actuator must be one of {ACTUATORS}, got {actuator!r}"
            )
        _check_actuator(actuator, robots)
        friction_model = camp.get("friction_model", "sign")
        if friction_model not in FRICTION_MODELS:
            raise ConfigurationError(
                f"campaign.friction_model must be one of {FRICTION_MODELS}, got {friction_model!r}"
            )
        coulomb = pert.get("coulomb", [0.0, 0.0])
        others = [p for p in plants if p != "mujoco"]
        if friction_model == "stick_slip" and others and isinstance(coulomb, list) and any(coulomb):
            raise ConfigurationError(
                f"campaign.friction_model 'stick_slip' is MuJoCo's frictionloss; the plants "
                f"{others} have no such model: use 'sign' (every engine alike) or mujoco only"
            )
        identification = _identifications(camp.get("identification"), robots, source)
        ranges: dict[str, Any] = {}
        for key in PERTURBATION_KEYS:
            if key in pert:
                ranges[key] = _range(pert[key], key)
        return cls(
            name=name,
            episodes=episodes,
            duration=duration,
            control_dt=control_dt,
            seed=seed,
            robots=robots,
            controllers=controllers,
            plants=plants,
            sensing=sensing,
            space=space,
            actuator=str(actuator),
            friction_model=str(friction_model),
            perturbations=Perturbations(**ranges),
            identification=identification,
        )

    @property
    def combinations(self) -> list[tuple[str, str, str, str]]:
        """`(robot, controller, plant, sensing)` of every combination, in spec order."""
        return [
            (r, c, p, s)
            for r in self.robots
            for p in self.plants
            for s in self.sensing
            for c in self.controllers
        ]

    @property
    def n_episodes(self) -> int:
        """Episodes in the whole campaign: draws × combinations."""
        return self.episodes * len(self.combinations)


def _identifications(
    value: Any, robots: tuple[str, ...], source: str
) -> tuple[tuple[str, str], ...]:
    """`campaign.identification` as `(robot, resolved file)` pairs, each file checked."""
    import json

    if value is None:
        return ()
    if isinstance(value, str):
        if len(robots) != 1:
            raise ConfigurationError(
                "campaign.identification: a single file is for a single robot; give a table "
                f'{{robot = "file"}} for {list(robots)}'
            )
        value = {robots[0]: value}
    if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
        raise ConfigurationError(
            f'campaign.identification must be a file or a table {{robot = "file"}}, got {value!r}'
        )
    folder = Path(source).parent if Path(source).is_file() else Path(".")
    out = []
    for robot, name in value.items():
        if robot not in robots:
            raise ConfigurationError(
                f"campaign.identification: {robot!r} is not among campaign.robots {list(robots)}"
            )
        path = (folder / name).expanduser().resolve()
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            joints = data["model"]["robot"]["joints"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigurationError(
                f"campaign.identification: {path} is not a readable identification ({exc})"
            ) from None
        from smc_pin.robot import load_robot

        mine = load_robot(robot, load_geometry=False).joint_names
        if list(joints) != mine:
            raise ConfigurationError(
                f"campaign.identification: {path} identifies the joints {joints}, robot "
                f"{robot!r} has {mine}"
            )
        out.append((robot, str(path)))
    return tuple(out)


def _only(table: dict[str, Any], valid: tuple[str, ...], what: str) -> None:
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise ConfigurationError(
            f"{what} {', '.join(repr(k) for k in unknown)} unknown; valid: {', '.join(valid)}"
        )


def _positive(value: Any, key: str, unit: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:
        raise ConfigurationError(f"{key} must be a number > 0 [{unit}], got {value!r}")
    return float(value)


def _choices(
    camp: dict[str, Any], key: str, default: tuple[str, ...], allowed: Any, space: str
) -> tuple[str, ...]:
    values = camp.get(key, list(default))
    if isinstance(values, str):
        values = [values]
    if not isinstance(values, list) or not values:
        raise ConfigurationError(f"campaign.{key} must be a non-empty list, got {values!r}")
    bad = [v for v in values if v not in allowed]
    if bad:
        where = f" in {space} space" if key == "controllers" else ""
        raise ConfigurationError(
            f"campaign.{key}: {bad} unknown{where}; allowed: {', '.join(allowed)}"
        )
    if len(set(values)) != len(values):
        raise ConfigurationError(f"campaign.{key} lists a name twice: {values}")
    return tuple(str(v) for v in values)


def _robots(values: Any) -> tuple[str, ...]:
    from smc_pin.errors import RobotLoadError
    from smc_pin.robot import known_robots, load_robot

    if isinstance(values, str):
        values = [values]
    if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
        raise ConfigurationError("campaign.robots must be a non-empty list of names or paths")
    known = known_robots()
    for value in values:
        if value in known:
            continue
        if not value.endswith(".urdf"):
            raise ConfigurationError(
                f"campaign.robots: {value!r} is neither a known robot nor a .urdf path; known: "
                f"{', '.join(sorted(known))}"
            )
        try:
            load_robot(value, load_geometry=False)
        except RobotLoadError as exc:
            raise ConfigurationError(f"campaign.robots: {value!r}: {exc}") from None
    return tuple(values)


def _check_actuator(actuator: str, robots: tuple[str, ...]) -> None:
    """Raise unless the drive `actuator` fits every robot (a Franka drive has 7 joints).

    Raises:
        ConfigurationError: a robot with another number of joints than the drive's limits.
    """
    import warnings

    from smc_pin.robot import load_robot
    from smc_pin.sensing import ActuatorModel

    drive = ActuatorModel.named(actuator)
    if drive is None:
        return
    for name in robots:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nv = load_robot(name, load_geometry=False).nv
        try:
            drive.effort_vector(nv)
            drive.rate_vector(nv)
        except ConfigurationError as exc:
            raise ConfigurationError(
                f"campaign.actuator {actuator!r} does not fit robot {name!r}: {exc}"
            ) from None


def _range(value: Any, key: str) -> tuple[Any, Any]:
    name = f"perturbations.{key}"
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise ConfigurationError(f"{name} must be [lo, hi], two finite numbers, got {value!r}")
    lo, hi = value
    if lo > hi:
        raise ConfigurationError(f"{name} = {value}: lo > hi; a range must have lo <= hi")
    if key in _NONNEGATIVE and lo < 0:
        what = "mass" if key == "payload_kg" else "value"
        raise ConfigurationError(f"{name} = {value}: a negative {what}; allowed: lo >= 0")
    if key == "mass_scale" and lo <= 0:
        raise ConfigurationError(f"{name} = {value}: a scale must be > 0")
    if key == "delay_periods":
        if not all(isinstance(v, int) for v in value):
            raise ConfigurationError(f"{name} = {value}: whole periods (integers) only")
        return int(lo), int(hi)
    return float(lo), float(hi)
