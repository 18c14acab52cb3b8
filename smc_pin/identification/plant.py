"""The simulated arm the identification targets are measured on: franky-sim's FR3 drives.

MuJoCo (or another engine) built from the URDF, with what a URDF leaves out and the
identification is not told: rotor inertia (`FR3_ARMATURE`), joint damping (`FR3_DAMPING`) and
Coulomb friction (`FR3_COULOMB`; MuJoCo's stick-slip frictionloss, as franky-sim's `fr3.xml`).
Arms with more than seven joints repeat the seventh's values; a payload, when asked, sits at
`PAYLOAD_COM` in the last joint's frame (off its axis).
"""

from __future__ import annotations

import numpy as np

from smc_pin.plants import Friction, Plant, make_plant
from smc_pin.robot import Robot

__all__ = [
    "FR3_ARMATURE",
    "FR3_COULOMB",
    "FR3_DAMPING",
    "PAYLOAD_COM",
    "drive_plant",
    "drive_robot",
]

#: franky-sim's FR3 drives (its fr3.xml): rotor inertia [kg·m²] of joints 1–4 and 5–7
FR3_ARMATURE = (0.195, 0.195, 0.195, 0.195, 0.074, 0.074, 0.074)
#: franky-sim's FR3 Coulomb friction (frictionloss) per joint [N·m]
FR3_COULOMB = (1.137, 1.137, 1.137, 1.137, 0.763, 0.44, 0.248)
#: franky-sim's FR3 joint damping [N·m·s/rad]
FR3_DAMPING = 0.21
#: where a simulated payload's centre of mass sits in the last joint's frame [m]
PAYLOAD_COM = (0.03, 0.02, 0.05)


def drive_robot(robot: Robot, payload: float = 0.0) -> tuple[Robot, Friction]:
    """The true arm (rotor inertia, payload) and its joint friction (stick-slip Coulomb)."""
    pick = [min(j, len(FR3_ARMATURE) - 1) for j in range(robot.nv)]
    truth = robot.with_armature(np.array(FR3_ARMATURE)[pick])
    if payload > 0:
        truth = truth.with_payload(payload, PAYLOAD_COM, joint=robot.joint_names[-1])
    return truth, Friction(FR3_DAMPING, np.array(FR3_COULOMB)[pick], "stick_slip")


def drive_plant(robot: Robot, engine: str = "mujoco", payload: float = 0.0) -> Plant:
    """`drive_robot` as a plant on `engine` (off MuJoCo, the Coulomb friction is `sign`)."""
    truth, friction = drive_robot(robot, payload)
    if engine != "mujoco":
        friction = Friction(friction.viscous, friction.coulomb, "sign")
    return make_plant(truth, engine, friction=friction)
