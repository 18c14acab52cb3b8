"""URDF checks and edits with yourdfpy.

Validate a URDF before Pinocchio reads it, and write the URDF of a plant that carries a payload.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yourdfpy

from smc_pin._validation import as_vector
from smc_pin.errors import InputError, RobotLoadError

__all__ = ["check_urdf", "read_urdf", "write_payload_urdf"]


def read_urdf(path: str | Path) -> yourdfpy.URDF:
    """Parse a URDF with yourdfpy (no meshes loaded).

    Raises:
        RobotLoadError: if the file is missing, is not XML, or is not a URDF.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return yourdfpy.URDF.load(
                str(path),
                build_scene_graph=True,
                load_meshes=False,
                build_collision_scene_graph=False,
            )
    except Exception as exc:  # yourdfpy and lxml raise many kinds; report them as one
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RobotLoadError(f"{path} is not a readable URDF: {first}") from None


def check_urdf(path: str | Path) -> yourdfpy.URDF:
    """Parse and validate a URDF with yourdfpy before Pinocchio reads it.

    Raises:
        RobotLoadError: if the file cannot be parsed, fails yourdfpy's validation, or has no
            movable joint; the message lists the problems.
    """
    urdf = read_urdf(path)
    if not urdf.validate():
        raise RobotLoadError(f"{path} is not a valid URDF: {'; '.join(map(str, urdf.errors))}")
    movable = [j.name for j in urdf.robot.joints if j.type != "fixed"]
    if not movable:
        raise RobotLoadError(f"{path} has no movable joint: smc_pin controls arms")
    floating = [j.name for j in urdf.robot.joints if j.type in ("floating", "planar")]
    if floating:
        raise RobotLoadError(
            f"{path}: joints {floating} are floating or planar; smc_pin is for fixed-base arms"
        )
    return urdf


def write_payload_urdf(
    urdf_path: str | Path,
    link: str,
    mass: float,
    offset: npt.ArrayLike,
    out_path: str | Path,
    *,
    payload_name: str = "payload",
) -> Path:
    """Write a copy of a URDF with a point-mass payload fixed to `link`.

    The payload is a new link joined to `link` by a fixed joint at `offset`; Pinocchio merges
    it into the moving body that carries `link`.

    Args:
        urdf_path: the URDF to copy.
        link: the link that carries the payload.
        mass: payload mass [kg], > 0 (a zero mass makes no inertial).
        offset: `(3,)` position of the payload in `link`'s frame [m].
        out_path: where to write the new URDF; mesh paths are kept as they are.
        payload_name: name of the new link (its joint is `<payload_name>_joint`).

    Returns:
        `out_path` as a `Path`.

    Raises:
        InputError: on a non-positive mass, a wrong offset shape or an unknown link (the
            message lists the links).
    """
    if not np.isfinite(mass) or mass <= 0:
        raise InputError(f"payload mass must be > 0 kg, got {mass!r}")
    lever = as_vector(offset, 3, "payload offset")
    urdf = read_urdf(urdf_path)
    if link not in urdf.link_map:
        raise InputError(f"no link {link!r}; links: {', '.join(urdf.link_map)}")
    origin = np.eye(4)
    origin[:3, 3] = lever
    robot = urdf.robot
    robot.links.append(
        yourdfpy.Link(
            name=payload_name,
            inertial=yourdfpy.Inertial(
                origin=np.eye(4), mass=float(mass), inertia=np.zeros((3, 3))
            ),
        )
    )
    robot.joints.append(
        yourdfpy.Joint(
            name=f"{payload_name}_joint",
            type="fixed",
            parent=link,
            child=payload_name,
            origin=origin,
        )
    )
    out = Path(out_path)
    yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml_file(str(out))
    return out
