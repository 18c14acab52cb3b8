"""The laws the benchmarks, campaigns and tuning compare, built by name on an arm.

`arm_controller(name, robot, q_ref, ...)` builds one of `ARM_CONTROLLERS`; `arm_controllers`
builds every law of a space. The gains are those stated in the quality benchmark
(`smc_pin.benchmarks.quality.CONTROLLER_GAINS`, docs/benchmarks.md):

- `"SMC bound estimation"`: `JointSMC.auto` / `CartesianSMC.auto` (docs/gains.md), the sensor
  given to `auto` (a non-exact one builds its delay-compensating observer in);
- `"classic SMC"`: the same gains, adaptation off, fixed bounds `η = 1.5·abs(α(3 kg) − α₀)`;
- `"computed torque"` / `"task computed torque"`: PD + nominal inverse dynamics, ω = 20 rad/s;
- `"Slotine-Li adaptive"`: Λ and K_d as the SMC (K_d = √k M(q_ref) √k, k the SMC's gain per
  joint), Γ = 0.05·diag(a_i²), the SMC's reaching velocity bound.

`arm_estimator` gives the laws without an observer of their own the SMC's, so that under
realistic sensing every law acts on the same estimate.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.controllers.adaptive import SlotineLiAdaptive
from smc_pin.controllers.base import Controller
from smc_pin.controllers.cartesian_smc import CartesianSMC
from smc_pin.controllers.classic_smc import ClassicSMC
from smc_pin.controllers.computed_torque import ComputedTorque
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.gains import TORQUE_BANDWIDTH, AutoGains, SensorSpec, parameter_scales
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.reaching import ReachingSpec
from smc_pin.controllers.task_computed_torque import TaskComputedTorque
from smc_pin.controllers.torque_state import ActuatorSpec, DriveSpec
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, payload_past_last_joint

__all__ = [
    "ARM_CLASSIC_SIZED_KG",
    "ARM_CONTROLLERS",
    "arm_controller",
    "arm_controllers",
    "arm_estimator",
]

#: the arms' classic SMC's fixed bounds are sized for this payload [kg]
ARM_CLASSIC_SIZED_KG = 3.0
#: the laws by space: joint, Cartesian
ARM_CONTROLLERS: dict[str, tuple[str, ...]] = {
    "joint": ("SMC bound estimation", "classic SMC", "computed torque", "Slotine-Li adaptive"),
    "cartesian": ("SMC bound estimation", "classic SMC", "task computed torque"),
}
_OMEGA = 20.0  # [rad/s], the computed-torque baselines' bandwidth


def _drive(actuator: ActuatorSpec | None, nv: int) -> DriveSpec:
    """The baselines' drive: the URDF's limits, the actuator, the torque state's lag."""
    rated = actuator is not None and actuator.rate_vector(nv) is not None
    return DriveSpec(
        torque_limit="urdf", actuator=actuator, torque_bandwidth=TORQUE_BANDWIDTH if rated else None
    )


def arm_controller(
    name: str,
    robot: Robot,
    q_ref: npt.ArrayLike,
    *,
    cartesian: bool = False,
    regressor: SlotineLiRegressor | None = None,
    control_dt: float = 1e-3,
    sensor: SensorSpec | None = None,
    actuator: ActuatorSpec | None = None,
) -> Controller:
    """One law of `ARM_CONTROLLERS` on `robot` (its nominal model), gains as stated above.

    Every law gets the same drive: with `actuator`, the SMCs' rate-aware `auto` gains (the
    classic SMC shares them, its observer included), and the `TorqueState` for the computed
    torques and Slotine–Li (docs/gains.md).

    Args:
        name: a name of `ARM_CONTROLLERS["cartesian" if cartesian else "joint"]`.
        robot: the controller's model of the arm.
        q_ref: the configuration `(nq,)` the inertia-scaled gains are taken at.
        cartesian: the Cartesian laws (pose mode on the robot's `end_effector_frame`).
        regressor: a base-basis `SlotineLiRegressor` of `robot` to reuse (built if None).
        control_dt: the control period [s] the gains are chosen for.
        sensor: what the laws are fed (a `smc_pin.sensing.SensorModel`): the SMCs' gains (and
            the classic SMC's) are chosen for it and build their observer in; the computed
            torques and Slotine–Li take an estimator in front (`arm_estimator`).
        actuator: the drive (an `smc_pin.sensing.ActuatorModel`) or None.

    Raises:
        ConfigurationError: an unknown name for the space (the message lists the known ones).
    """
    space = "cartesian" if cartesian else "joint"
    if name not in ARM_CONTROLLERS[space]:
        raise ConfigurationError(
            f"unknown {space}-space controller {name!r}; known: {', '.join(ARM_CONTROLLERS[space])}"
        )
    reg = SlotineLiRegressor(robot, "base") if regressor is None else regressor
    q_home = np.asarray(q_ref, dtype=float)
    frame = robot.end_effector_frame
    if name == "computed torque":
        return ComputedTorque(robot, _OMEGA**2, 2 * _OMEGA, drive=_drive(actuator, robot.nv))
    if name == "task computed torque":
        return TaskComputedTorque(robot, frame, "pose", Kp=_OMEGA**2, Kd=2 * _OMEGA,
                                  drive=_drive(actuator, robot.nv))  # fmt: skip
    gains = AutoGains.design(reg, float(control_dt), q_ref=q_home, sensor=sensor, actuator=actuator)
    if name == "SMC bound estimation":
        if cartesian:
            return CartesianSMC.from_auto_gains(reg, frame, "pose", gains.for_task_space())
        return JointSMC.from_auto_gains(reg, gains)
    if name == "classic SMC":
        return _classic(reg, gains, cartesian)
    return _slotine_li(reg, gains, q_home, actuator)


def _classic(reg: SlotineLiRegressor, gains: AutoGains, cartesian: bool) -> Controller:
    """The SMC's gains, adaptation off, fixed bounds `1.5·abs(α(3 kg) − α₀)`."""
    robot = reg.robot
    worst = reg.parameters(payload_past_last_joint(robot, ARM_CLASSIC_SIZED_KG))
    eta = 1.5 * np.abs(worst - reg.parameters())
    if cartesian:
        fixed = dataclasses.replace(
            gains.for_task_space(), eta0=tuple(eta), Gamma=1.0, adaptive=False
        )
        return CartesianSMC.from_auto_gains(reg, robot.end_effector_frame, "pose", fixed)
    return ClassicSMC(
        reg, gains.Lambda, gains.Kd, eta, gains.layer(), gains.nominal,
        estimator=gains.estimator(robot), options=gains.options(), drive=gains.drive(),
        reaching=gains.reaching(),
    )  # fmt: skip


def _slotine_li(
    reg: SlotineLiRegressor, gains: AutoGains, q_home: np.ndarray, actuator: ActuatorSpec | None
) -> SlotineLiAdaptive:
    """Slotine–Li with the SMC's Λ and K_d, and its reaching velocity bound.

    K_d = √k M(q_ref) √k (symmetric with per-joint gains k), Γ = 0.05·diag(a_i²).
    """
    robot = reg.robot
    scale = parameter_scales(reg.parameters())
    root_k = np.sqrt(np.broadcast_to(np.asarray(gains.Kd, dtype=float), (robot.nv,)))
    return SlotineLiAdaptive(
        reg,
        gains.Lambda,
        root_k[:, None] * ModelInertia(robot)(q_home) * root_k[None, :],
        0.05 * scale**2,
        alpha0="urdf",
        drive=_drive(actuator, robot.nv),
        reaching=ReachingSpec(gains.max_reaching_velocity),
    )


def arm_estimator(
    controller: Controller,
    regressor: SlotineLiRegressor,
    q_ref: npt.ArrayLike,
    *,
    control_dt: float = 1e-3,
    sensor: SensorSpec | None = None,
    actuator: ActuatorSpec | None = None,
) -> StateEstimator | None:
    """The estimator to run in front of `controller` under `sensor`, or None.

    None when the sensor is exact (or None) or the law has its own estimator (the SMCs, the
    classic SMC); else a fresh copy of the SMC's own delay-compensating observer for the same
    sensor and drive (`AutoGains.design(...).estimator`), so that every law acts on the same
    estimate.
    """
    if sensor is None or getattr(controller, "estimator", None) is not None:
        return None
    gains = AutoGains.design(regressor, control_dt, q_ref=q_ref, sensor=sensor, actuator=actuator)
    return gains.estimator(regressor.robot)


def arm_controllers(
    robot: Robot,
    q_ref: npt.ArrayLike,
    cartesian: bool = False,
    regressor: SlotineLiRegressor | None = None,
    *,
    control_dt: float = 1e-3,
    sensor: SensorSpec | None = None,
    actuator: ActuatorSpec | None = None,
) -> dict[str, Controller]:
    """Every law of the space by name (`ARM_CONTROLLERS` order); see `arm_controller`."""
    reg = SlotineLiRegressor(robot, "base") if regressor is None else regressor
    space = "cartesian" if cartesian else "joint"
    kwargs: dict[str, Any] = {"control_dt": control_dt, "sensor": sensor, "actuator": actuator}
    return {
        name: arm_controller(name, robot, q_ref, cartesian=cartesian, regressor=reg, **kwargs)
        for name in ARM_CONTROLLERS[space]
    }
