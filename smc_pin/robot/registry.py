"""Where robots come from: the repo's `robots/` folder and example-robot-data's share folder.

example-robot-data 6 ships URDFs and meshes only, with no Python loader: they lie under
`<site-packages>/cmeel.prefix/share/example-robot-data/robots/`, and their mesh paths
(`package://example-robot-data/...`) resolve with
`package_dirs=[<site-packages>/cmeel.prefix/share]`.
"""

from __future__ import annotations

import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "EXAMPLE_ROBOTS",
    "RobotEntry",
    "example_robot_data_share",
    "known_robots",
    "repo_robots_dirs",
]


@dataclass(frozen=True)
class RobotEntry:
    """A robot known by name.

    Attributes:
        name: the name `load_robot` accepts.
        urdf: absolute path of the URDF file.
        package_dirs: folders against which `package://` mesh URIs resolve.
        locked_joints: joints locked by default, with their positions [rad or m].
        source: `"robots/"` (shipped with smc_pin) or `"example-robot-data"`.
        description: one line for `smc-pin robots`.
        home: a well-conditioned working configuration as joint angles `(nv,)` [rad] of the
            loaded (reduced) model, or None (then `Robot.home()` is the middle of the ranges).
    """

    name: str
    urdf: Path
    package_dirs: tuple[Path, ...]
    locked_joints: dict[str, float] = field(default_factory=dict)
    source: str = "robots/"
    description: str = ""
    home: tuple[float, ...] | None = None


_UR_HOME = (0.0, -1.2, 1.5, -1.9, -1.5708, 0.0)
_PANDA_HOME = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)

# name -> (path below example-robot-data/robots, default locked joints, description, home)
EXAMPLE_ROBOTS: dict[str, tuple[str, dict[str, float], str, tuple[float, ...] | None]] = {
    "panda": (
        "panda_description/urdf/panda.urdf",
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
        "Franka Emika Panda, 7 joints (fingers locked at 0)",
        _PANDA_HOME,
    ),
    "panda_fingers": (
        "panda_description/urdf/panda.urdf",
        {},
        "Franka Emika Panda with its 2 finger joints (independent, mimic ignored)",
        (*_PANDA_HOME, 0.02, 0.02),
    ),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", {}, "Universal Robots UR3, 6 joints", _UR_HOME),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", {}, "Universal Robots UR5, 6 joints", _UR_HOME),
    "ur10": (
        "ur_description/urdf/ur10_robot.urdf",
        {},
        "Universal Robots UR10, 6 joints",
        _UR_HOME,
    ),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", {}, "UFactory xArm 7, 7 joints", None),
    "z1": (
        "z1_description/urdf/z1.urdf",
        {"jointGripper": 0.0},
        "Unitree Z1, 6 joints (gripper locked at 0)",
        None,
    ),
    "z1_gripper": (
        "z1_description/urdf/z1.urdf",
        {},
        "Unitree Z1, 6 joints + its gripper joint",
        None,
    ),
    "so100": (
        "so_arm_description/urdf/so100.urdf",
        {},
        "SO-100 arm, 5 joints + gripper joint",
        None,
    ),
    "so101": (
        "so_arm_description/urdf/so101.urdf",
        {},
        "SO-101 arm, 5 joints + gripper joint",
        None,
    ),
    "double_pendulum": (
        "double_pendulum_description/urdf/double_pendulum.urdf",
        {},
        "double pendulum, 2 revolute joints",
        None,
    ),
    "double_pendulum_continuous": (
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        {},
        "double pendulum, 2 continuous joints (nq=4, nv=2)",
        None,
    ),
}


# homes of the URDFs in robots/: su_leung_2link bent, away from its singularity at φ = 0
_REPO_HOMES: dict[str, tuple[float, ...]] = {"su_leung_2link": (-1.2, 0.9)}


def example_robot_data_share() -> Path | None:
    """Return the `share` folder that holds `example-robot-data/robots`, or None if absent."""
    candidates = []
    for key in ("purelib", "platlib"):
        candidates.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share")
    for share in candidates:
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    return None


def repo_robots_dirs() -> list[Path]:
    """Folders holding the URDFs smc_pin ships.

    `smc_pin/_robots` in an installed wheel, the repo's `robots/` in a checkout.
    """
    here = Path(__file__).resolve().parent.parent
    dirs = [here / "_robots", here.parent / "robots"]
    return [d for d in dirs if d.is_dir()]


def known_robots() -> dict[str, RobotEntry]:
    """Every robot known by name: the repo's `robots/*.urdf` first, then example-robot-data's."""
    entries: dict[str, RobotEntry] = {}
    for folder in repo_robots_dirs():
        for urdf in sorted(folder.glob("*.urdf")):
            entries.setdefault(
                urdf.stem,
                RobotEntry(
                    name=urdf.stem,
                    urdf=urdf,
                    package_dirs=(folder,),
                    source="robots/",
                    description=_first_comment(urdf),
                    home=_REPO_HOMES.get(urdf.stem),
                ),
            )
    share = example_robot_data_share()
    if share is not None:
        base = share / "example-robot-data" / "robots"
        for name, (rel, locked, description, home) in EXAMPLE_ROBOTS.items():
            path = base / rel
            if path.is_file() and name not in entries:
                entries[name] = RobotEntry(
                    name=name,
                    urdf=path,
                    package_dirs=(share,),
                    locked_joints=dict(locked),
                    source="example-robot-data",
                    description=description,
                    home=home,
                )
    return entries


def _first_comment(path: Path) -> str:
    """The first XML comment of a URDF, as its one-line description."""
    text = path.read_text(encoding="utf-8", errors="replace")
    start = text.find("<!--")
    if start < 0:
        return ""
    end = text.find("-->", start)
    return " ".join(text[start + 4 : end].split())[:80]
