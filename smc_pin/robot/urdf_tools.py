"""URDF checks (ElementTree) and edits (yourdfpy).

Validate a URDF before Pinocchio reads it, and write the URDF of a plant that carries a payload.
The checks read the XML with the standard library: yourdfpy (which imports trimesh, scipy and
networkx, most of a second) is imported only by `read_urdf` and `write_payload_urdf`.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector
from smc_pin.errors import InputError, RobotLoadError
from smc_pin.robot.inertia_repair import INERTIA_MODES, InertiaRepair, repair_inertia

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["check_urdf", "read_urdf", "repaired_urdf_text", "write_payload_urdf"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def read_urdf(path: str | Path) -> yourdfpy.URDF:
    """Parse a URDF with yourdfpy (no meshes loaded).

    Raises:
        RobotLoadError: if the file is missing, is not XML, or is not a URDF.
    """
    import yourdfpy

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


@dataclass(frozen=True)
class _Inertial:
    mass: float
    inertia: np.ndarray  # (3, 3) [kg·m²]
    com: np.ndarray  # (3,) [m]


@dataclass(frozen=True)
class _Link:
    name: str
    inertial: _Inertial | None


@dataclass(frozen=True)
class _Limit:
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # (6,): xyz [m], rpy [rad]
    axis: np.ndarray  # (3,)
    limit: _Limit | None
    mimic: bool


class _UnreadableError(Exception):
    """A URDF element that cannot be read; the message says which."""


def _tag(element: ET.Element | None) -> str:
    return "?" if element is None else element.tag


def _numbers(element: ET.Element | None, key: str, count: int, default: str) -> np.ndarray:
    """`count` floats from an attribute (the default when the element or attribute is absent)."""
    text = default if element is None else element.get(key, default)
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        raise _UnreadableError(f"<{_tag(element)} {key}={text!r}> is not numeric") from None
    if values.shape != (count,):
        raise _UnreadableError(f"<{_tag(element)} {key}={text!r}> needs {count} numbers")
    return values


def _number(element: ET.Element | None, key: str, default: str | None) -> float | None:
    """One float from an attribute, or None when absent without a default."""
    text = default if element is None else element.get(key, default)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise _UnreadableError(f"<{_tag(element)} {key}={text!r}> is not a number") from None


def _required(element: ET.Element, key: str, what: str) -> str:
    value = element.get(key)
    if not value:
        raise _UnreadableError(f"{what} misses its {key!r} attribute")
    return value


# yourdfpy's defaults for attributes missing from <inertia>
_INERTIA_DEFAULTS = (
    ("ixx", "1"),
    ("ixy", "0"),
    ("ixz", "0"),
    ("iyy", "1"),
    ("iyz", "0"),
    ("izz", "1"),
)
_INERTIA_KEYS = {
    "ixx": (0, 0),
    "ixy": (0, 1),
    "ixz": (0, 2),
    "iyy": (1, 1),
    "iyz": (1, 2),
    "izz": (2, 2),
}
_SHAPE_FIELDS = {
    "box": (("size", 3),),
    "cylinder": (("radius", 1), ("length", 1)),
    "sphere": (("radius", 1),),
    "capsule": (("radius", 1), ("length", 1)),
}


def _read_link(xml: ET.Element) -> _Link:
    """A link's name, <inertial> and geometry, read and checked for completeness."""
    name = _required(xml, "name", "a <link>")
    node = xml.find("inertial")
    inertial = None
    if node is not None:
        origin = node.find("origin")
        mass_node, inertia_node = node.find("mass"), node.find("inertia")
        mass = _number(mass_node, "value", "0") if mass_node is not None else 0.0
        i = {key: _number(inertia_node, key, default) for key, default in _INERTIA_DEFAULTS}
        inertia = (
            np.zeros((3, 3))
            if inertia_node is None
            else np.array(
                [
                    [i["ixx"], i["ixy"], i["ixz"]],
                    [i["ixy"], i["iyy"], i["iyz"]],
                    [i["ixz"], i["iyz"], i["izz"]],
                ],
                dtype=float,
            )
        )
        inertial = _Inertial(float(mass or 0.0), inertia, _numbers(origin, "xyz", 3, "0 0 0"))
        _numbers(origin, "rpy", 3, "0 0 0")
    for tag in ("visual", "collision"):
        for shape in xml.findall(f"{tag}/geometry/*"):
            _check_geometry(shape, name)
    return _Link(name, inertial)


def _check_geometry(shape: ET.Element, link: str) -> None:
    """A <visual>/<collision> shape must carry its numbers (a mesh, its file name)."""
    if shape.tag == "mesh":
        _required(shape, "filename", f"a <mesh> of link {link!r}")
        if shape.get("scale") is not None:
            _numbers(shape, "scale", 3, "1 1 1")
        return
    for key, count in _SHAPE_FIELDS.get(shape.tag, ()):
        if shape.get(key) is None:
            raise _UnreadableError(f"a <{shape.tag}> of link {link!r} misses its {key!r} attribute")
        _numbers(shape, key, count, "")


def _read_joint(xml: ET.Element) -> _Joint:
    """A joint's name, type, parent, child, origin, axis, limits and mimic, read and checked."""
    name = _required(xml, "name", "a <joint>")
    kind = xml.get("type", "")
    if kind not in JOINT_TYPES:
        allowed = ", ".join(JOINT_TYPES)
        raise _UnreadableError(f"joint {name!r} has type {kind!r} (allowed: {allowed})")
    parent, child = xml.find("parent"), xml.find("child")
    if parent is None or child is None:
        raise _UnreadableError(f"joint {name!r} lacks a <parent> or <child>")
    origin = xml.find("origin")
    limit_node = xml.find("limit")
    limit = None
    if limit_node is not None:
        limit = _Limit(
            _number(limit_node, "lower", None),
            _number(limit_node, "upper", None),
            _number(limit_node, "effort", None),
            _number(limit_node, "velocity", None),
        )
        if limit.effort is None or limit.velocity is None:
            raise _UnreadableError(f"the <limit> of joint {name!r} needs 'effort' and 'velocity'")
    if kind in ("revolute", "prismatic") and (
        limit is None or limit.lower is None or limit.upper is None
    ):
        raise _UnreadableError(f"{kind} joint {name!r} needs a <limit> with 'lower' and 'upper'")
    return _Joint(
        name,
        kind,
        _required(parent, "link", f"the <parent> of joint {name!r}"),
        _required(child, "link", f"the <child> of joint {name!r}"),
        np.concatenate([_numbers(origin, "xyz", 3, "0 0 0"), _numbers(origin, "rpy", 3, "0 0 0")]),
        _numbers(xml.find("axis"), "xyz", 3, "1 0 0"),
        limit,
        xml.find("mimic") is not None,
    )


def check_urdf(
    path: str | Path, locked: Iterable[str] = (), *, inertia: str = "strict"
) -> dict[str, InertiaRepair]:
    """Parse and validate a URDF before Pinocchio reads it.

    The structure: XML with a named <robot> root, named links and joints of the URDF types,
    parents and children, numeric attributes of the right length, limits where revolute and
    prismatic joints need them, complete geometry; and: at least one movable joint, no
    floating or planar joint, no kinematic loop, physical inertials (finite mass in [0, 1e6]
    kg, a positive semi-definite inertia obeying the triangle inequality, a centre of mass
    within 1 km), finite joint origins, non-zero axes and consistent limits. Warns about moving
    links without <inertial> and about mimic joints (loaded as independent joints) not in
    `locked`.

    Args:
        path: the URDF.
        locked: joints that will be locked (no mimic warning for them).
        inertia: what to do with an unphysical rotational inertia (not positive semi-definite,
            or breaking the triangle inequality): `"strict"` refuses the file, `"warn"` warns
            and leaves it, `"repair"` warns with the change `repair_inertia` makes per link.

    Returns:
        The repairs by link name (empty unless `inertia="repair"` found something to fix).

    Raises:
        RobotLoadError: if the file cannot be parsed or any check fails; the message lists the
            problems (and, for inertias, names the `inertia` option).
        InputError: on an unknown `inertia` mode.
    """
    if inertia not in INERTIA_MODES:
        raise InputError(f"inertia must be one of {INERTIA_MODES}, got {inertia!r}")
    path = Path(path)
    root = _check_tree(path)
    try:
        _required(root, "name", "the <robot> tag")
        links = [_read_link(x) for x in root.findall("link")]
        joints = [_read_joint(x) for x in root.findall("joint")]
    except _UnreadableError as exc:
        raise RobotLoadError(f"{path} is not a valid URDF: {exc}") from None
    movable = [j.name for j in joints if j.type != "fixed"]
    if not movable:
        raise RobotLoadError(f"{path} has no movable joint: smc_pin controls arms")
    floating = [j.name for j in joints if j.type in ("floating", "planar")]
    if floating:
        raise RobotLoadError(
            f"{path}: joints {floating} are floating or planar; smc_pin is for fixed-base arms"
        )
    problems = [p for link in links for p in _link_problems(link)]
    problems += [p for joint in joints for p in _joint_problems(joint)]
    if problems:
        raise RobotLoadError(f"{path} is not a physical arm: " + "; ".join(problems))
    unphysical = {link.name: p for link in links if (p := _inertia_problem(link)) is not None}
    repairs: dict[str, InertiaRepair] = {}
    if unphysical and inertia == "strict":
        raise RobotLoadError(
            f"{path} is not a physical arm: "
            + "; ".join(unphysical.values())
            + ". Load it with inertia='repair' (the smallest change to the principal moments "
            "that makes them physical) or inertia='warn' (as it is); --inertia on the CLI"
        )
    if unphysical and inertia == "warn":
        warnings.warn(
            f"{path}: loaded as it is (inertia='warn'): " + "; ".join(unphysical.values()),
            stacklevel=3,
        )
    if unphysical and inertia == "repair":
        by_name = {link.name: link for link in links}
        for name in unphysical:
            inertial = by_name[name].inertial
            assert inertial is not None
            repairs[name] = repair_inertia(inertial.inertia)
        warnings.warn(
            f"{path}: repaired unphysical inertias (inertia='repair'): "
            + "; ".join(_repair_message(n, fix) for n, fix in repairs.items()),
            stacklevel=3,
        )
    children = {j.child for j in joints if j.type != "fixed"}
    moving_bare = [link.name for link in links if link.inertial is None and link.name in children]
    if moving_bare:
        warnings.warn(
            f"{path}: links {moving_bare} have no <inertial>; if a moving body has no mass and "
            "no inertia, its joint-space inertia is singular and the arm cannot be simulated",
            stacklevel=3,
        )
    locked_names = set(locked)
    mimic = [j.name for j in joints if j.mimic and j.name not in locked_names]
    if mimic:
        warnings.warn(
            f"{path}: mimic joints {mimic} are loaded as independent joints (Pinocchio's torque "
            "regressor does not support mimic joints); lock them with locked_joints if needed",
            stacklevel=3,
        )
    return repairs


def repaired_urdf_text(path: str | Path, repairs: dict[str, InertiaRepair]) -> str:
    """The URDF text of `path` with the `<inertia>` of each link in `repairs` replaced."""
    tree = ET.parse(path)
    for link in tree.getroot().findall("link"):
        fix = repairs.get(str(link.get("name")))
        node = None if fix is None else link.find("inertial/inertia")
        if fix is None or node is None:
            continue
        for key, (i, j) in _INERTIA_KEYS.items():
            node.set(key, repr(float(fix.inertia[i, j])))
    return ET.tostring(tree.getroot(), encoding="unicode")


def _check_tree(path: Path) -> ET.Element:
    """Parse the XML; the joints must form a tree: one root link, one parent joint per link."""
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
    return root


MAX_MASS = 1e6  # [kg]
MAX_LENGTH = 1e3  # [m]


def _finite(values: object) -> bool:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        return False
    return bool(np.all(np.isfinite(arr)))


def _link_problems(link: _Link) -> list[str]:
    """What is unphysical in a link's <inertial>: mass, inertia, origin."""
    inertial = link.inertial
    if inertial is None:
        return []
    name, mass = link.name, inertial.mass
    out = []
    if not _finite(mass) or not 0.0 <= float(mass) <= MAX_MASS:
        out.append(f"link {name!r} has mass {mass!r} (allowed: 0 to {MAX_MASS:g} kg)")
    mat = inertial.inertia
    if not _finite(mat):
        out.append(f"link {name!r} has a non-finite inertia")
    else:
        scale = max(1.0, float(np.max(np.abs(mat))))
        if scale > MAX_MASS * MAX_LENGTH:  # before eigvalsh, which overflows on huge values
            out.append(f"link {name!r} has an inertia above {MAX_MASS * MAX_LENGTH:g} kg·m²")
    if not _finite(inertial.com) or float(np.max(np.abs(inertial.com))) > MAX_LENGTH:
        out.append(f"link {name!r} has its centre of mass farther than {MAX_LENGTH:g} m or NaN")
    return out


def _inertia_problem(link: _Link) -> str | None:
    """Whether a link's finite, bounded inertia is unphysical: not PSD, or not a triangle."""
    inertial = link.inertial
    if inertial is None or not _finite(inertial.inertia):
        return None
    mat = inertial.inertia
    scale = max(1.0, float(np.max(np.abs(mat))))
    if scale > MAX_MASS * MAX_LENGTH:
        return None  # reported by _link_problems
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    if eig.min() < -1e-9 * scale:
        return f"link {link.name!r} has an inertia that is not positive semi-definite"
    if eig.sum() > 0 and 2.0 * eig.max() > eig.sum() * (1 + 1e-6) + 1e-12:
        excess = 100.0 * (eig[2] - eig[0] - eig[1]) / eig[2]
        return (
            f"link {link.name!r} violates the triangle inequality of principal inertias "
            f"(λ₃ exceeds λ₁ + λ₂ by {excess:.3g} % of λ₃)"
        )
    return None


def _repair_message(link: str, fix: InertiaRepair) -> str:
    before = ", ".join(f"{m:.6g}" for m in fix.moments_before)
    after = ", ".join(f"{m:.6g}" for m in fix.moments_after)
    change = float(np.max(np.abs(fix.moments_after - fix.moments_before)))
    return (
        f"link {link!r}: principal moments ({before}) -> ({after}) kg·m² (largest change "
        f"{change:.3g} kg·m²; principal axes, mass and centre of mass kept)"
    )


def _joint_problems(joint: _Joint) -> list[str]:
    """What is unphysical in a joint: axis, origin, limits."""
    out = []
    name = joint.name
    if not _finite(joint.origin) or float(np.max(np.abs(joint.origin[:3]))) > MAX_LENGTH:
        out.append(f"joint {name!r} has an origin farther than {MAX_LENGTH:g} m or NaN")
    if joint.type in ("revolute", "continuous", "prismatic"):
        axis = joint.axis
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
    import yourdfpy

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
