"""`SimulationSetup`: what `simulate` runs, checked once before anything moves.

A setup names the plant, the controller and its reference, the run's length and period, what
the controller reads (`SensorModel`) and what the drive does with its torque (`ActuatorModel`),
the start state and the estimator in front of the law. `SimulationSetup.build` makes one from
`simulate`'s keywords (a `Robot` becomes a `PinocchioPlant`, `noise` a sensor); `simulate`
takes either.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers import Controller, JointController
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import ConfigurationError
from smc_pin.plants import Friction, PinocchioPlant, Plant
from smc_pin.robot import Robot
from smc_pin.sensing import ActuatorModel, MeasurementNoise, SensorModel

__all__ = ["Reference", "SimulationSetup"]

Reference = Callable[[float], Sequence[Any]]
"""`t ↦ (q_d, v_d, a_d)` (joint) or `t ↦ (x_d, ẋ_d, ẍ_d)` (task space)."""


@dataclass(frozen=True, eq=False)
class SimulationSetup:
    """A checked simulation: `simulate(setup)` runs it.

    Attributes:
        plant: the simulated arm (`PinocchioPlant`, `MujocoPlant`, `PyBulletPlant`). Its
            parameters may differ from the controller's (payload, scaled masses), its
            structure may not.
        controller: a joint or task controller, called once per control period.
        reference: `t ↦ (q_d, v_d, a_d)` for a joint controller (e.g. a `JointTrajectory`), or
            `t ↦ (x_d, ẋ_d, ẍ_d)` for a Cartesian one (e.g. a `CartesianTrajectory`).
        duration: simulated time [s].
        control_dt: the control period [s] (torque held in between: zero-order hold).
        q0: initial configuration `(nq,)`; None: the joint reference at t = 0 (given with a
            Cartesian controller). Held as given after the check.
        v0: initial velocity `(nv,)`; None: zero.
        sensor: what the controller reads and when its torque lands (default exact).
        estimator: turns the sensor's output into the controller's input (reset first, as
            the controller is: every run starts from the initial estimates).
        actuator: the drive, on the plant's side: what it does to each torque that lands
            (`ActuatorModel`); None: none. It starts from the torque that holds the arm at
            `q0` (the plant's `bias_torque(q0, v0)`), as a robot holds itself before the
            first command; the sensor's torque pipeline is filled with it and the controller
            and the estimator told it (`hold`), so that a rate-aware law starts from it.
        seed: seed of the measurement noise.
        progress: show a progress bar when the run lasts more than two seconds of wall time.
        max_velocity: a joint speed above this [rad/s] counts as divergence.
        info: free-form description stored in the result.

    Raises:
        ConfigurationError: a plant or sensor of the wrong kind, mismatched sizes, a plant step
            that does not divide the control period, a non-positive period or duration, or no
            `q0` for a Cartesian controller.
    """

    plant: Plant
    controller: Controller
    reference: Reference
    duration: float
    control_dt: float = 1e-3
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    sensor: SensorModel = field(default_factory=SensorModel)
    estimator: StateEstimator | None = None
    actuator: ActuatorModel | None = None
    seed: int = 0
    progress: bool = True
    max_velocity: float = 1e3
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ConfigurationError(
                f"plant must be a Robot or a Plant, got {type(self.plant).__name__}"
            )
        robot, controller = self.plant.robot, self.controller
        if robot.nq != controller.nq or robot.nv != controller.nv:
            raise ConfigurationError(
                f"plant (nq={robot.nq}, nv={robot.nv}) and controller (nq={controller.nq}, "
                f"nv={controller.nv}) differ in size"
            )
        if not isinstance(self.sensor, SensorModel):
            raise ConfigurationError(
                f"sensor must be a SensorModel, got {type(self.sensor).__name__}"
            )
        if self.actuator is not None and not isinstance(self.actuator, ActuatorModel):
            raise ConfigurationError(
                f"actuator must be an ActuatorModel or None, got {type(self.actuator).__name__}"
            )
        estimator = self.estimator
        if estimator is not None and (estimator.nq != robot.nq or estimator.nv != robot.nv):
            raise ConfigurationError(
                f"estimator (nq={estimator.nq}, nv={estimator.nv}) does not fit the plant "
                f"(nq={robot.nq}, nv={robot.nv})"
            )
        dt = check_dt(self.control_dt, "control_dt")
        self.plant.substeps(dt)  # a fixed step that does not divide the period fails here
        object.__setattr__(self, "control_dt", dt)
        object.__setattr__(self, "duration", check_dt(self.duration, "duration"))
        if not (math.isfinite(self.max_velocity) and self.max_velocity > 0):
            raise ConfigurationError(f"max_velocity must be > 0 [rad/s], got {self.max_velocity}")
        if self.q0 is None and not isinstance(controller, JointController):
            raise ConfigurationError("q0 is required when the reference is not a joint reference")
        object.__setattr__(self, "info", dict(self.info))

    @classmethod
    def build(
        cls,
        plant: Robot | Plant,
        controller: Controller,
        reference: Reference,
        duration: float,
        *,
        plant_dt: float | None = None,
        integrator: str = "rk4",
        friction: Friction | None = None,
        disturbance: Callable[[float], npt.ArrayLike] | None = None,
        noise: MeasurementNoise | None = None,
        sensor: SensorModel | None = None,
        **fields: Any,
    ) -> SimulationSetup:
        """A setup from `simulate`'s keywords.

        A `Robot` becomes a `PinocchioPlant` of it (`integrator`, `plant_dt`, `friction` and
        `disturbance` are its options, refused with a `Plant`); `noise` is short for
        `sensor=SensorModel(noise=noise)`; `fields` are the other attributes.

        Raises:
            ConfigurationError: plant options given with a `Plant`, both `noise` and `sensor`,
                or anything the setup's check refuses.
        """
        if isinstance(plant, Plant):
            given = {
                "plant_dt": plant_dt is not None,
                "integrator": integrator != "rk4",
                "friction": friction is not None,
                "disturbance": disturbance is not None,
            }
            if any(given.values()):
                raise ConfigurationError(
                    f"{[k for k, v in given.items() if v]} are options of the plant built from "
                    f"a Robot; give them to the {type(plant).__name__} constructor instead"
                )
            engine = plant
        elif isinstance(plant, Robot):
            engine = PinocchioPlant(
                plant, integrator, plant_dt, friction=friction, disturbance=disturbance
            )
        else:
            raise ConfigurationError(
                f"plant must be a Robot or a Plant, got {type(plant).__name__}"
            )
        if noise is not None and sensor is not None:
            raise ConfigurationError("give noise or sensor (SensorModel(noise=...)), not both")
        sensing = SensorModel(noise=noise) if sensor is None and noise is not None else sensor
        fields["info"] = dict(fields.get("info") or {})
        return cls(engine, controller, reference, duration,
                   sensor=SensorModel() if sensing is None else sensing, **fields)  # fmt: skip

    @property
    def robot(self) -> Robot:
        """The plant's robot."""
        return self.plant.robot

    @property
    def n_steps(self) -> int:
        """Control periods in the run (`round(duration / control_dt)`)."""
        return round(self.duration / self.control_dt)

    def start_state(self) -> tuple[np.ndarray, np.ndarray]:
        """`(q0, v0)` `(nq,)`, `(nv,)`: as given, or the joint reference at 0 and rest.

        Raises:
            InputError: a start of the wrong shape or not finite.
        """
        robot = self.robot
        q = as_vector(self.reference(0.0)[0] if self.q0 is None else self.q0, robot.nq, "q0")
        v = np.zeros(robot.nv) if self.v0 is None else as_vector(self.v0, robot.nv, "v0")
        return q.copy(), v.copy()
