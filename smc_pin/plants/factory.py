"""`make_plant`: a plant by engine name, as the command line and campaigns name them."""

from __future__ import annotations

from collections.abc import Callable

import numpy.typing as npt

from smc_pin.errors import ConfigurationError
from smc_pin.plants.base import Plant
from smc_pin.plants.friction import Friction
from smc_pin.plants.mujoco_plant import MujocoPlant
from smc_pin.plants.pinocchio_plant import PinocchioPlant
from smc_pin.plants.pybullet_plant import PyBulletPlant
from smc_pin.robot import Robot

__all__ = ["ENGINES", "make_plant"]

ENGINES = ("pinocchio", "mujoco", "pybullet")


def make_plant(
    robot: Robot,
    engine: str = "pinocchio",
    *,
    dt: float | None = None,
    tolerance: float | None = None,
    friction: Friction | None = None,
    disturbance: Callable[[float], npt.ArrayLike] | None = None,
) -> Plant:
    """The plant of `robot` on `engine` (`"pinocchio"`, `"mujoco"` or `"pybullet"`).

    Each engine runs at its default integrator (RK4 for Pinocchio and MuJoCo; Bullet's own
    semi-implicit Euler). Pinocchio and MuJoCo take a fixed step `dt` [s] or choose it from
    an error `tolerance` per control period [rad] (the default, `DEFAULT_TOLERANCE`); Bullet's
    step is fixed (`dt`, default a tenth of the control period).

    Raises:
        ConfigurationError: an unknown engine (the message lists them) or one not installed;
            `dt` and `tolerance` both given, or a tolerance for Bullet.
        RobotLoadError: the engine rejected the robot's URDF (its message is given).
    """
    if engine == "pinocchio":
        return PinocchioPlant(
            robot, dt=dt, tolerance=tolerance, friction=friction, disturbance=disturbance
        )
    if engine == "mujoco":
        return MujocoPlant(
            robot, dt=dt, tolerance=tolerance, friction=friction, disturbance=disturbance
        )
    if engine == "pybullet":
        if tolerance is not None:
            raise ConfigurationError("the pybullet plant has a fixed step dt, not a tolerance")
        return PyBulletPlant(robot, dt=dt, friction=friction, disturbance=disturbance)
    raise ConfigurationError(f"unknown engine {engine!r}; engines: {', '.join(ENGINES)}")
