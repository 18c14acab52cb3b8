"""The URDF text an external engine is given: dynamics only, as smc_pin's `Robot` sees the arm.

MuJoCo and PyBullet read a URDF themselves. What they are handed is the robot's file with:

- `<visual>` and `<collision>` removed (dynamics only: no mesh has to resolve);
- the joints the `Robot` locked made fixed, their lock position folded into the joint origin;
- `<mimic>` removed (smc_pin loads a mimicking joint as an independent one);
- optionally, every moving body's inertial replaced by the `Robot`'s own (payload and scaled
  masses included), and the links Pinocchio merged into it massless, so the engine's merged
  body equals Pinocchio's exactly;
- optionally, revolute joints turned continuous (no limits enforced by the engine).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from smc_pin.errors import ConfigurationError
from smc_pin.robot import Robot
from smc_pin.robot.urdf_tools import _INERTIA_KEYS  # the URDF's names of the inertia's entries

__all__ = ["engine_urdf", "joint_coordinate", "moving_body_links"]


def _xyz_rpy(origin: ET.Element | None) -> pin.SE3:
    xyz = np.zeros(3)
    rpy = np.zeros(3)
    if origin is not None:
        xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _set_origin(element: ET.Element, placement: pin.SE3) -> None:
    origin = element.find("origin")
    if origin is None:
        origin = ET.SubElement(element, "origin")
    rpy = pin.rpy.matrixToRpy(placement.rotation)
    origin.set("xyz", " ".join(f"{x:.17g}" for x in placement.translation))
    origin.set("rpy", " ".join(f"{x:.17g}" for x in rpy))


def _lock(joint: ET.Element, value: float) -> None:
    """Make `joint` fixed at `value` [rad or m], folding the motion into its origin."""
    kind = joint.get("type")
    axis_el = joint.find("axis")
    axis = np.array([1.0, 0.0, 0.0])
    if axis_el is not None:
        axis = np.array([float(x) for x in axis_el.get("xyz", "1 0 0").split()])
        axis = axis / np.linalg.norm(axis)
    motion = pin.SE3.Identity()
    if kind in ("revolute", "continuous"):
        motion = pin.SE3(pin.AngleAxis(value, axis).matrix(), np.zeros(3))
    elif kind == "prismatic":
        motion = pin.SE3(np.eye(3), value * axis)
    if value != 0.0:
        _set_origin(joint, _xyz_rpy(joint.find("origin")) * motion)
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "mimic", "calibration", "safety_controller"):
        for element in joint.findall(tag):
            joint.remove(element)


def moving_body_links(robot: Robot, root: ET.Element) -> dict[str, list[str]]:
    """Per moving joint of `robot`, its child link and the links fixed below it (merged).

    Returns:
        `{joint name: [child link, links reached from it through fixed joints...]}`; the
        joints locked by the `Robot` count as fixed.
    """
    children: dict[str, list[tuple[str, str]]] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        kind = "fixed" if joint.get("name") in robot.locked_joints else joint.get("type", "")
        children.setdefault(parent.get("link", ""), []).append((child.get("link", ""), kind))
    out: dict[str, list[str]] = {}
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        child = joint.find("child")
        if name not in robot.joint_names or child is None:
            continue
        links, stack = [], [child.get("link", "")]
        while stack:
            link = stack.pop()
            links.append(link)
            stack.extend(c for c, kind in children.get(link, []) if kind == "fixed")
        out[name] = links
    return out


def _write_inertial(link: ET.Element, inertia: pin.Inertia | None) -> None:
    for element in link.findall("inertial"):
        link.remove(element)
    inertial = ET.SubElement(link, "inertial")
    if inertia is None:
        ET.SubElement(inertial, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
        ET.SubElement(inertial, "mass", {"value": "0"})
        ET.SubElement(
            inertial, "inertia", dict.fromkeys(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), "0")
        )
        return
    c = np.asarray(inertia.lever)
    m = np.asarray(inertia.inertia)
    ET.SubElement(inertial, "origin", {"xyz": " ".join(f"{x:.17g}" for x in c), "rpy": "0 0 0"})
    ET.SubElement(inertial, "mass", {"value": f"{float(inertia.mass):.17g}"})
    ET.SubElement(
        inertial, "inertia", {k: f"{m[i, j]:.17g}" for k, (i, j) in _INERTIA_KEYS.items()}
    )


def engine_urdf(
    robot: Robot,
    *,
    inertias: bool = False,
    limits: bool = True,
    extension: ET.Element | None = None,
) -> str:
    """The URDF text of `robot` for another engine (see the module's docstring).

    Args:
        robot: a `Robot` loaded from a URDF file (`robot.urdf_path`).
        inertias: write the `Robot`'s inertias (`model.inertias`, joint frame) into the
            moving bodies' child links, and make the links merged into them massless.
        limits: keep revolute joints revolute; False turns them continuous.
        extension: an element appended to `<robot>` (MuJoCo's `<mujoco>` compiler block).

    Raises:
        ConfigurationError: the robot has no URDF file.
    """
    if robot.urdf_path is None:
        raise ConfigurationError(
            f"robot {robot.name!r} was not loaded from a URDF file: an external engine needs one"
        )
    root = ET.parse(robot.urdf_path).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if name in robot.locked_joints:
            _lock(joint, float(robot.locked_joints[name]))
        for element in joint.findall("mimic"):
            joint.remove(element)
        if not limits and joint.get("type") == "revolute":
            joint.set("type", "continuous")
    if inertias:
        links = {link.get("name", ""): link for link in root.findall("link")}
        for jname, body_links in moving_body_links(robot, root).items():
            jid = robot.joint_id(jname)
            _write_inertial(links[body_links[0]], robot.model.inertias[jid])
            for other in body_links[1:]:
                _write_inertial(links[other], None)
    if extension is not None:
        root.append(extension)
    return ET.tostring(root, encoding="unicode")


def joint_coordinate(q: np.ndarray, idx_q: int, nq: int) -> float:
    """The joint coordinate of a 1-dof joint: `q[idx_q]`, or `atan2(sin, cos)` if continuous."""
    if nq == 2:
        return math.atan2(float(q[idx_q + 1]), float(q[idx_q]))
    return float(q[idx_q])
