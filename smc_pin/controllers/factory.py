"""The laws the benchmarks, campaigns and tuning compare, built by name on an arm.

`arm_controller(name, robot, q_ref, ...)` builds one of `ARM_CONTROLLERS`; `arm_controllers`
builds every law of a space. The gains are those stated in the quality benchmark
(`smc_pin.benchmarks.quality.CONTROLLER_GAINS`, docs/benchmarks.md):

- `"SMC bound estimation"`: `JointSMC.auto` / `CartesianSMC.auto` (docs/gains.md), the sensor
  given to `auto` (a non-exact one builds its delay-compensating observer in);
- `"classic SMC"`: the same gains, adaptation off, fixed bounds `η = 1.5·abs(α(3 kg) − α₀)`;
- `"computed torque"` / `"task computed torque"`: PD + nominal inverse dynamics, ω = 20 rad/s;
- `"Slotine-Li adaptive"`: Λ and K_d as the SMC (K_d = 500 M(q_ref)), Γ = 0.05·diag(a_i²).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.controllers.adaptive import SlotineLiAdaptive
from smc_pin.controllers.base import Controller
from smc_pin.controllers.cartesian_smc import CartesianSMC
from smc_pin.controllers.classic_smc import ClassicSMC
from smc_pin.controllers.computed_torque import ComputedTorque
from smc_pin.controllers.gains import SensorSpec, auto_joint_gains, parameter_scales
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.task_computed_torque import TaskComputedTorque
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, payload_past_last_joint

__all__ = [
    "ARM_CLASSIC_SIZED_KG",
    "ARM_CONTROLLERS",
    "arm_controller",
    "arm_controllers",
]

#: the arms' classic SMC's fixed bounds are sized for this payload [kg]
ARM_CLASSIC_SIZED_KG = 3.0
#: the laws by space: joint, Cartesian
ARM_CONTROLLERS: dict[str, tuple[str, ...]] = {
    "joint": ("SMC bound estimation", "classic SMC", "computed torque", "Slotine-Li adaptive"),
    "cartesian": ("SMC bound estimation", "classic SMC", "task computed torque"),
}
_OMEGA = 20.0  # [rad/s], the computed-torque baselines' bandwidth


def _with_actuator(auto: Callable[..., Any], actuator: Any) -> dict[str, Any]:
    """`{"actuator": actuator}` when one is given and `auto` takes it, else nothing.

    The SMCs' `auto` constructors take the drive's model (an `smc_pin.sensing.ActuatorModel`)
    once they choose gains for it; until then the drive acts on the plant side only.
    """
    if actuator is None or "actuator" not in inspect.signature(auto).parameters:
        return {}
    return {"actuator": actuator}


def arm_controller(
    name: str,
    robot: Robot,
    q_ref: npt.ArrayLike,
    *,
    cartesian: bool = False,
    regressor: SlotineLiRegressor | None = None,
    control_dt: float = 1e-3,
    sensor: SensorSpec | None = None,
    actuator: Any = None,
) -> Controller:
    """One law of `ARM_CONTROLLERS` on `robot` (its nominal model), gains as stated above.

    Args:
        name: a name of `ARM_CONTROLLERS["cartesian" if cartesian else "joint"]`.
        robot: the controller's model of the arm.
        q_ref: the configuration `(nq,)` the inertia-scaled gains are taken at.
        cartesian: the Cartesian laws (pose mode on the robot's `end_effector_frame`).
        regressor: a base-basis `SlotineLiRegressor` of `robot` to reuse (built if None).
        control_dt: the control period [s] the SMC's `auto` gains are chosen for.
        sensor: what the SMC is fed (a `smc_pin.sensing.SensorModel`), given to its `auto`;
            the other laws take the true state or an estimator in front of them.
        actuator: the drive (an `smc_pin.sensing.ActuatorModel`) or None; given to the SMCs'
            `auto` only when not None (and when `auto` takes it).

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
    dt = float(control_dt)
    frame = robot.end_effector_frame
    if name == "SMC bound estimation":
        if cartesian:
            extra = _with_actuator(CartesianSMC.auto, actuator)
            return CartesianSMC.auto(reg, frame, "pose", dt, q_ref=q_home, sensor=sensor, **extra)
        extra = _with_actuator(JointSMC.auto, actuator)
        return JointSMC.auto(reg, dt, q_ref=q_home, sensor=sensor, **extra)
    if name == "computed torque":
        return ComputedTorque(robot, _OMEGA**2, 2 * _OMEGA, torque_limit="urdf")
    if name == "task computed torque":
        return TaskComputedTorque(
            robot, frame, "pose", Kp=_OMEGA**2, Kd=2 * _OMEGA, torque_limit="urdf"
        )
    alpha0 = reg.parameters()
    gains = auto_joint_gains(reg, dt, q_ref=q_home)
    if name == "classic SMC":
        worst = reg.parameters(payload_past_last_joint(robot, ARM_CLASSIC_SIZED_KG))
        eta = 1.5 * np.abs(worst - alpha0)
        if cartesian:
            posture = CartesianSMC.auto(reg, frame, "pose", dt, q_ref=q_home).posture_gain
            gains.update(eta0=eta, Gamma=1.0, posture_gain=posture)
            return CartesianSMC(reg, frame, "pose", adaptive=False, **gains)
        gains.pop("Gamma")
        gains.pop("eta0")
        return ClassicSMC(reg, eta=eta, **gains)
    scale = parameter_scales(alpha0)  # Slotine-Li adaptive
    return SlotineLiAdaptive(
        reg,
        gains["Lambda"],
        gains["Kd"] * ModelInertia(robot)(q_home),
        0.05 * scale**2,
        alpha0="urdf",
        torque_limit="urdf",
    )


def arm_controllers(
    robot: Robot,
    q_ref: npt.ArrayLike,
    cartesian: bool = False,
    regressor: SlotineLiRegressor | None = None,
    *,
    control_dt: float = 1e-3,
    sensor: SensorSpec | None = None,
    actuator: Any = None,
) -> dict[str, Controller]:
    """Every law of the space by name (`ARM_CONTROLLERS` order); see `arm_controller`."""
    reg = SlotineLiRegressor(robot, "base") if regressor is None else regressor
    space = "cartesian" if cartesian else "joint"
    kwargs: dict[str, Any] = {"control_dt": control_dt, "sensor": sensor, "actuator": actuator}
    return {
        name: arm_controller(name, robot, q_ref, cartesian=cartesian, regressor=reg, **kwargs)
        for name in ARM_CONTROLLERS[space]
    }
