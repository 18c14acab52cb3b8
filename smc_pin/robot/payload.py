"""Payloads: `Payload`, a rigid body fixed to a joint, and `payload_past_last_joint`.

`Payload` is what `smc_pin.identification.identify_payload` returns and what
`Robot.with_payload` takes: a mass, its centre of mass and its rotational inertia in the frame
of the joint that carries it, with their standard deviations when they were identified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from smc_pin.errors import InputError

if TYPE_CHECKING:  # robot.py imports this module
    from smc_pin.robot.robot import Robot

__all__ = ["Payload", "PayloadStd", "payload_past_last_joint"]


def _vector3(x: npt.ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be a finite (3,) vector, got {arr.tolist()}")
    return arr.copy()


def _matrix3(x: npt.ArrayLike, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be a finite (3, 3) matrix, got shape {arr.shape}")
    return arr.copy()


@dataclass(frozen=True, eq=False)
class PayloadStd:
    """Standard deviations of an identified payload's fields (same units and shapes).

    Attributes:
        mass: σ of the mass [kg].
        com: σ of each coordinate of the centre of mass `(3,)` [m].
        inertia: σ of each entry of the rotational inertia about the centre `(3, 3)` [kg·m²].
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "com", _vector3(self.com, "payload com std"))
        object.__setattr__(self, "inertia", _matrix3(self.inertia, "payload inertia std"))


@dataclass(frozen=True, eq=False)
class Payload:
    """A rigid payload fixed to the body of `joint`.

    Attributes:
        mass: [kg], ≥ 0.
        com: centre of mass `(3,)` [m] in the frame of `joint` (the joint's frame in the
            model: Pinocchio's joint placement, LOCAL).
        inertia: rotational inertia `(3, 3)` about the centre of mass [kg·m²], in the same
            frame's axes.
        joint: the joint whose body carries it; None: the last joint.
        std: the standard deviations when identified, else None.

    Raises:
        InputError: a negative or non-finite mass, or a field of the wrong shape.
    """

    mass: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    joint: str | None = None
    std: PayloadStd | None = None

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not math.isfinite(mass) or mass < 0:
            raise InputError(f"payload mass must be a finite number >= 0 kg, got {self.mass!r}")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", _vector3(self.com, "payload com"))
        object.__setattr__(self, "inertia", _matrix3(self.inertia, "payload inertia"))

    def to_dict(self) -> dict[str, Any]:
        """The payload as JSON-friendly fields (`payload.json`); `from_dict` reads it back."""
        out: dict[str, Any] = {
            "mass_kg": self.mass,
            "com_m": self.com.tolist(),
            "inertia_kgm2": self.inertia.tolist(),
            "joint": self.joint,
        }
        if self.std is not None:
            out["std"] = {
                "mass_kg": self.std.mass,
                "com_m": self.std.com.tolist(),
                "inertia_kgm2": self.std.inertia.tolist(),
            }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Payload:
        """The payload of `to_dict`'s fields.

        Raises:
            InputError: a missing or malformed field.
        """
        try:
            std = data.get("std")
            return cls(
                mass=float(data["mass_kg"]),
                com=np.asarray(data["com_m"], dtype=float),
                inertia=np.asarray(data["inertia_kgm2"], dtype=float),
                joint=data.get("joint"),
                std=None
                if std is None
                else PayloadStd(float(std["mass_kg"]), std["com_m"], std["inertia_kgm2"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"a payload needs mass_kg, com_m (3,) and inertia_kgm2 (3, 3): {exc}"
            ) from None


def payload_past_last_joint(robot: Robot, mass: float, distance: float = 0.05) -> Robot:
    """A plant carrying a point mass `distance` [m] past the last joint.

    "Past" is along the direction from the last joint to the robot's tool frame
    (`end_effector_frame`) when that frame is away from the joint, else along the joint
    frame's z axis.
    """
    last = robot.model.njoints - 1
    frame = robot.model.frames[robot.frame_id(robot.end_effector_frame)]
    offset = frame.placement.translation if frame.parentJoint == last else np.zeros(3)
    norm = float(np.linalg.norm(offset))
    direction = offset / norm if norm > 1e-3 else np.array([0.0, 0.0, 1.0])
    return robot.with_payload(mass, distance * direction, joint=robot.joint_names[-1])
