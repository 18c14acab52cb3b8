"""Plants: the arm being controlled, integrated by Pinocchio, MuJoCo or PyBullet.

Every engine is behind one interface, `Plant`: `reset(q0, v0)`, `advance(u, period)` under a
held torque, the true `q`, `v` and `t`. `make_plant(robot, "mujoco", ...)` builds one by name.
The Pinocchio and MuJoCo plants choose their step from an error tolerance unless given one.
"""

from smc_pin.plants.base import DEFAULT_TOLERANCE, MAX_SUBSTEPS, Plant
from smc_pin.plants.engine_urdf import engine_urdf
from smc_pin.plants.factory import ENGINES, make_plant
from smc_pin.plants.friction import FRICTION_MODELS, Friction
from smc_pin.plants.mujoco_plant import MUJOCO_INTEGRATORS, MujocoPlant
from smc_pin.plants.pinocchio_plant import INTEGRATORS, PinocchioPlant
from smc_pin.plants.pybullet_plant import PyBulletPlant

__all__ = [
    "DEFAULT_TOLERANCE",
    "ENGINES",
    "FRICTION_MODELS",
    "INTEGRATORS",
    "MAX_SUBSTEPS",
    "MUJOCO_INTEGRATORS",
    "Friction",
    "MujocoPlant",
    "PinocchioPlant",
    "Plant",
    "PyBulletPlant",
    "engine_urdf",
    "make_plant",
]
