"""URDF checks and edits with yourdfpy.

Validate a URDF before Pinocchio reads it, and write the URDF of a plant that carries a payload.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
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


def check_urdf(path: str | Path, locked: Iterable[str] = ()) -> yourdfpy.URDF:
    """Parse and validate a URDF with yourdfpy before Pinocchio reads it.

    Besides yourdfpy's validation: at least one movable joint, no floating or planar joint, no
    kinematic loop, physical inertials (finite mass in [0, 1e6] kg, a positive semi-definite
    inertia obeying the triangle inequality, a centre of mass within 1 km), finite joint
    origins, non-zero axes and consistent limits. Warns about moving links without
    <inertial> and about mimic joints (loaded as independent joints) not in `locked`.

    Raises:
        RobotLoadError: if the file cannot be parsed or any check fails; the message lists the
            problems.
    """
    _check_tree(Path(path))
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
    problems = [p for link in urdf.robot.links for p in _link_problems(link)]
    problems += [p for joint in urdf.robot.joints for p in _joint_problems(joint)]
    if problems:
        raise RobotLoadError(f"{path} is not a physical arm: " + "; ".join(problems))
    bare = [link.name for link in urdf.robot.links if link.inertial is None]
    children = {j.child for j in urdf.robot.joints if j.type != "fixed"}
    moving_bare = [name for name in bare if name in children]
    if moving_bare:
        warnings.warn(
            f"{path}: links {moving_bare} have no <inertial>; if a moving body has no mass and "
            "no inertia, its joint-space inertia is singular and the arm cannot be simulated",
            stacklevel=3,
        )
    locked_names = set(locked)
    mimic = [
        j.name for j in urdf.robot.joints if j.mimic is not None and j.name not in locked_names
    ]
    if mimic:
        warnings.warn(
            f"{path}: mimic joints {mimic} are loaded as independent joints (Pinocchio's torque "
            "regressor does not support mimic joints); lock them with locked_joints if needed",
            stacklevel=3,
        )
    return urdf


def _check_tree(path: Path) -> None:
    """A URDF's joints must form a tree: one root link, one parent joint per other link."""
    import xml.etree.ElementTree as ET

    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotLoadError(f"{path} is not XML: {exc}") from None
    if root.tag != "robot":
        raise RobotLoadError(f"{path} is not a URDF: its root element is <{root.tag}>, not <robot>")
    links = {link.get("name") for link in root.findall("link")}
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        name = joint.get("name")
        if parent is None or child is None:
            raise RobotLoadError(f"{path}: joint {name!r} lacks a <parent> or <child>")
        p_link, c_link = parent.get("link"), child.get("link")
        if p_link not in links or c_link not in links:
            raise RobotLoadError(
                f"{path}: joint {name!r} connects unknown links {p_link!r} -> {c_link!r}"
            )
        if c_link in parent_of:
            raise RobotLoadError(
                f"{path}: kinematic loop: link {c_link!r} has two parent joints; a URDF arm "
                "must be a tree"
            )
        parent_of[str(c_link)] = str(p_link)
    for start in parent_of:
        seen, link = {start}, start
        while link in parent_of:
            link = parent_of[link]
            if link in seen:
                raise RobotLoadError(f"{path}: kinematic loop through link {link!r}")
            seen.add(link)


MAX_MASS = 1e6  # [kg]
MAX_LENGTH = 1e3  # [m]


def _finite(values: object) -> bool:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return False
    return bool(np.all(np.isfinite(arr)))


def _link_problems(link: yourdfpy.Link) -> list[str]:
    """What is unphysical in a link's <inertial>: mass, inertia, origin."""
    inertial = link.inertial
    if inertial is None:
        return []
    name = link.name
    mass = inertial.mass if inertial.mass is not None else 0.0
    out = []
    if not _finite(mass) or not 0.0 <= float(mass) <= MAX_MASS:
        out.append(f"link {name!r} has mass {mass!r} (allowed: 0 to {MAX_MASS:g} kg)")
    inertia = np.zeros((3, 3)) if inertial.inertia is None else inertial.inertia
    if not _finite(inertia) or np.shape(inertia) != (3, 3):
        out.append(f"link {name!r} has a non-finite inertia")
    else:
        mat = np.asarray(inertia, dtype=float)
        scale = max(1.0, float(np.max(np.abs(mat))))
        if scale > MAX_MASS * MAX_LENGTH:  # before eigvalsh, which overflows on huge values
            out.append(f"link {name!r} has an inertia above {MAX_MASS * MAX_LENGTH:g} kg·m²")
        else:
            eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
            if eig.min() < -1e-9 * scale:
                out.append(f"link {name!r} has an inertia that is not positive semi-definite")
            elif eig.sum() > 0 and 2.0 * eig.max() > eig.sum() * (1 + 1e-6) + 1e-12:
                out.append(f"link {name!r} violates the triangle inequality of principal inertias")
    origin = np.eye(4) if inertial.origin is None else inertial.origin
    if not _finite(origin) or float(np.max(np.abs(np.asarray(origin)[:3, 3]))) > MAX_LENGTH:
        out.append(f"link {name!r} has its centre of mass farther than {MAX_LENGTH:g} m or NaN")
    return out


def _joint_problems(joint: yourdfpy.Joint) -> list[str]:
    """What is unphysical in a joint: axis, origin, limits."""
    out = []
    name = joint.name
    origin = np.eye(4) if joint.origin is None else joint.origin
    if not _finite(origin) or float(np.max(np.abs(np.asarray(origin)[:3, 3]))) > MAX_LENGTH:
        out.append(f"joint {name!r} has an origin farther than {MAX_LENGTH:g} m or NaN")
    if joint.type in ("revolute", "continuous", "prismatic"):
        axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else joint.axis
        if not _finite(axis) or float(np.linalg.norm(axis)) < 1e-9:
            out.append(f"joint {name!r} has a zero or non-finite axis {axis}")
    limit = joint.limit
    if limit is not None:
        for field in ("effort", "velocity"):
            value = getattr(limit, field)
            if value is not None and (not _finite(value) or float(value) < 0):
                out.append(f"joint {name!r} has {field} limit {value!r} (allowed: finite, >= 0)")
        lower, upper = limit.lower, limit.upper
        if lower is not None and upper is not None:
            if not (_finite(lower) and _finite(upper)) or float(lower) > float(upper):
                out.append(f"joint {name!r} has limits [{lower}, {upper}] (need lower <= upper)")
    return out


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
