"""`Robot`: a fixed-base arm as Pinocchio sees it, and `load_robot` that builds one from a URDF.

Pinocchio merges every fixed joint of a URDF into its parent body: the dynamic parameters are
then per *moving body* (per joint), not per URDF link. Panda's joint 7, for instance, carries
link 7 together with the hand.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.errors import InputError, RobotLoadError
from smc_pin.robot.payload import Payload
from smc_pin.robot.registry import known_robots
from smc_pin.robot.urdf_tools import check_urdf, repaired_urdf_text

__all__ = ["Robot", "load_robot"]

_UNSUPPORTED_ROOT_JOINTS = ("JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical")


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base robot arm: Pinocchio's model and data, and its geometry when meshes resolve.

    Build one with `load_robot`. The Pinocchio objects are not modified after construction;
    derived data (limits, names) is computed here, never attached to them.

    Attributes:
        model: the Pinocchio model (dynamics, kinematics).
        data: a Pinocchio data for `model`, free for the user's calls. The regressor and
            simulator make their own.
        visual_model: the visual geometry, or None when the meshes did not resolve.
        collision_model: the collision geometry, or None when the meshes did not resolve.
        name: the robot's name (the spec it was loaded from, or the URDF's file stem).
        urdf_path: the URDF it was read from, if any.
        package_dirs: folders against which `package://` URIs were resolved.
        locked_joints: joints removed by `pin.buildReducedModel`, with their positions.
        home_angles: a working configuration as joint angles `(nv,)` [rad], or None.
        viscous_friction: the joints' viscous friction F_v `(nv,)` [N·m·s/rad] when known
            (an identified model: `with_friction`), else None. A URDF's `<dynamics>` is not
            read into it (Pinocchio keeps that in `model.damping`, which no plant uses).
        coulomb_friction: the joints' Coulomb friction F_c `(nv,)` [N·m] when known, else
            None.
    """

    model: pin.Model
    data: pin.Data
    visual_model: pin.GeometryModel | None = None
    collision_model: pin.GeometryModel | None = None
    name: str = "robot"
    urdf_path: Path | None = None
    package_dirs: tuple[Path, ...] = ()
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    home_angles: tuple[float, ...] | None = None
    viscous_friction: tuple[float, ...] | None = None
    coulomb_friction: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for jid in range(1, self.model.njoints):
            shortname = self.model.joints[jid].shortname()
            if shortname in _UNSUPPORTED_ROOT_JOINTS:
                raise RobotLoadError(
                    f"joint {self.model.names[jid]!r} is a {shortname}: smc_pin is for fixed-base "
                    "arms; allowed are revolute, continuous and prismatic joints"
                )
        if self.model.nv == 0:
            raise RobotLoadError(f"robot {self.name!r} has no movable joint")
        if self.home_angles is not None and len(self.home_angles) != self.model.nv:
            raise RobotLoadError(
                f"home of {self.name!r} has {len(self.home_angles)} angles, the model "
                f"{self.model.nv} joints"
            )
        for name in ("viscous_friction", "coulomb_friction"):
            values = getattr(self, name)
            if values is not None and (
                len(values) != self.model.nv or not all(math.isfinite(x) and x >= 0 for x in values)
            ):
                raise RobotLoadError(
                    f"{name} of {self.name!r} must have nv = {self.model.nv} finite values "
                    f">= 0, got {values}"
                )

    # --- sizes and names -------------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Size of a configuration `q` (continuous joints take 2: cos, sin)."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of a velocity `v`, an acceleration or a torque."""
        return int(self.model.nv)

    @property
    def n_bodies(self) -> int:
        """Number of moving bodies (one per joint; fixed joints are merged)."""
        return int(self.model.njoints) - 1

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in model order (universe excluded)."""
        return [str(n) for n in list(self.model.names)[1:]]

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model (links, joints, fixed frames)."""
        return [str(f.name) for f in self.model.frames]

    @property
    def nframes(self) -> int:
        """Number of frames of the model."""
        return int(self.model.nframes)

    # --- limits ----------------------------------------------------------------------------
    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limits `(nv,)` [N·m or N] from the URDF (0 where the URDF gives none)."""
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits `(nv,)` [rad/s or m/s] from the URDF (0 where the URDF gives none)."""
        return np.array(self.model.velocityLimit, dtype=float)

    @property
    def lower_position_limit(self) -> np.ndarray:
        """Lower position limits `(nq,)` [rad or m] (large or -inf where unbounded)."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper_position_limit(self) -> np.ndarray:
        """Upper position limits `(nq,)` [rad or m] (large or +inf where unbounded)."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @cached_property
    def vector_space(self) -> bool:
        """Whether every joint has nq = nv = 1 (revolute, prismatic).

        Then `q ⊕ dq = q + dq` and `q ⊖ q_d = q − q_d` exactly, and the hot paths skip
        `pin.integrate` and `pin.difference`.
        """
        joints = self.model.joints
        return all(joints[j].nq == 1 and joints[j].nv == 1 for j in range(1, self.model.njoints))

    # --- configurations --------------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """The neutral configuration `(nq,)` (zero angles; (1, 0) for continuous joints)."""
        return np.asarray(pin.neutral(self.model), dtype=float)

    def home(self) -> np.ndarray:
        """A working configuration `(nq,)`.

        The name's documented home (`smc-pin robots` names), else `range_center()`.
        """
        if self.home_angles is not None:
            return self.configuration(self.home_angles)
        return self.range_center()

    def range_center(self) -> np.ndarray:
        """The middle of each joint's range `(nq,)`, limits clipped to [−π, π] [rad]."""
        lower = np.clip(self.model.lowerPositionLimit, -math.pi, math.pi)
        upper = np.clip(self.model.upperPositionLimit, -math.pi, math.pi)
        angles = np.zeros(self.nv)
        for jid in range(1, self.model.njoints):
            joint = self.model.joints[jid]
            if joint.nq == 1:
                angles[joint.idx_v] = 0.5 * (lower[joint.idx_q] + upper[joint.idx_q])
        return self.configuration(angles)

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration `(nq,)`: uniform within the limits, clipped to [-π, π].

        Args:
            rng: the random generator (seed it).
        """
        delta = np.empty(self.nv)
        lower, upper = self.model.lowerPositionLimit, self.model.upperPositionLimit
        for jid in range(1, self.model.njoints):
            joint = self.model.joints[jid]
            iq, iv = joint.idx_q, joint.idx_v
            if joint.nq == 1 and joint.nv == 1:
                lo = max(float(lower[iq]), -math.pi)
                hi = min(float(upper[iq]), math.pi)
                if not lo < hi:
                    lo, hi = -math.pi, math.pi
                delta[iv] = rng.uniform(lo, hi)
            else:
                delta[iv : iv + joint.nv] = rng.uniform(-math.pi, math.pi, joint.nv)
        return np.asarray(pin.integrate(self.model, pin.neutral(self.model), delta), dtype=float)

    def configuration(self, angles: npt.ArrayLike) -> np.ndarray:
        """Map joint coordinates `(nv,)` [rad or m] to a configuration `(nq,)`.

        For revolute and prismatic joints this is the identity; a continuous joint's angle
        becomes (cos, sin). Implemented as `pin.integrate(model, neutral, angles)`.
        """
        delta = as_vector(angles, self.nv, "angles")
        return np.asarray(pin.integrate(self.model, pin.neutral(self.model), delta), dtype=float)

    def check_configuration(self, q: npt.ArrayLike, name: str = "q") -> np.ndarray:
        """Return `q` as a finite `(nq,)` vector, or raise `InputError` with the expected shape."""
        return as_vector(q, self.nq, name)

    # --- frames ----------------------------------------------------------------------------
    def frame_id(self, frame: str) -> int:
        """Index of the frame called `frame` (its BODY frame when a joint has the same name).

        Raises:
            InputError: if there is no such frame; the message lists the frames.
        """
        matches = [i for i, f in enumerate(self.model.frames) if f.name == frame]
        if not matches:
            raise InputError(
                f"robot {self.name!r} has no frame {frame!r}; frames: {', '.join(self.frame_names)}"
            )
        # a link and a joint may share a name (z1): prefer the link's BODY frame
        bodies = [i for i in matches if self.model.frames[i].type == pin.FrameType.BODY]
        return (bodies or matches)[0]

    def joint_id(self, joint: str) -> int:
        """Index of the joint called `joint` (1-based as in Pinocchio; 0 is the universe).

        Raises:
            InputError: if there is no such joint; the message lists the joints.
        """
        if joint not in self.joint_names:
            raise InputError(
                f"robot {self.name!r} has no joint {joint!r}; joints: {', '.join(self.joint_names)}"
            )
        return int(self.model.getJointId(joint))

    @property
    def end_effector_frame(self) -> str:
        """A sensible default tool frame: the last frame attached to the last joint."""
        last = self.model.njoints - 1
        names = [f.name for f in self.model.frames if f.parentJoint == last]
        return str(names[-1])

    # --- parameters ------------------------------------------------------------------------
    def standard_parameters(self) -> np.ndarray:
        """The standard dynamic parameters `(10·n_bodies,)`, stacked per body.

        Per body `[m, m·c_x, m·c_y, m·c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` in the joint frame,
        the inertia taken about the joint origin [kg, kg·m, kg·m²] (`toDynamicParameters`).
        """
        return np.concatenate(
            [
                np.asarray(self.model.inertias[j].toDynamicParameters())
                for j in range(1, self.model.njoints)
            ]
        )

    # --- variants (plants with other parameters) -------------------------------------------
    def copy(self, name: str | None = None) -> Robot:
        """A deep copy with its own model and data (geometry models are copied too)."""
        model = pin.Model(self.model)
        return Robot(
            model=model,
            data=model.createData(),
            visual_model=None if self.visual_model is None else self.visual_model.copy(),
            collision_model=None if self.collision_model is None else self.collision_model.copy(),
            name=self.name if name is None else name,
            urdf_path=self.urdf_path,
            package_dirs=self.package_dirs,
            locked_joints=dict(self.locked_joints),
            home_angles=self.home_angles,
            viscous_friction=self.viscous_friction,
            coulomb_friction=self.coulomb_friction,
        )

    def with_payload(
        self,
        mass: float | Payload,
        offset: npt.ArrayLike = (0.0, 0.0, 0.0),
        *,
        frame: str | None = None,
        joint: str | None = None,
        rotational_inertia: npt.ArrayLike | None = None,
    ) -> Robot:
        """A copy of this robot carrying a rigid payload (a point mass by default).

        Args:
            mass: payload mass [kg], ≥ 0; or a `Payload` (an identified one), which brings
                its centre of mass, inertia and joint (then give neither `offset`, `frame`,
                `joint` nor `rotational_inertia`).
            offset: payload centre of mass `(3,)` [m], in the frame (or joint frame) given.
            frame: the frame the payload is fixed to; default `end_effector_frame`.
            joint: alternatively, the joint whose body carries the payload (offset in the
                joint frame). Give `frame` or `joint`, not both.
            rotational_inertia: `(3, 3)` inertia about the payload's centre [kg·m²]; default 0.

        Raises:
            InputError: on a negative or non-finite mass, a wrong shape, or an unknown frame
                or joint.
        """
        if isinstance(mass, Payload):
            if frame is not None or joint is not None or rotational_inertia is not None:
                raise InputError(
                    "a Payload carries its centre of mass, inertia and joint: give no frame, "
                    "joint or rotational_inertia with it"
                )
            payload_ = mass
            return self.with_payload(
                payload_.mass,
                payload_.com,
                joint=payload_.joint or self.joint_names[-1],
                rotational_inertia=payload_.inertia,
            )
        if not math.isfinite(mass) or mass < 0:
            raise InputError(f"payload mass must be a finite number >= 0 kg, got {mass!r}")
        if frame is not None and joint is not None:
            raise InputError("give the payload's frame or its joint, not both")
        lever = as_vector(offset, 3, "payload offset")
        inertia = (
            np.zeros((3, 3))
            if rotational_inertia is None
            else np.asarray(rotational_inertia, dtype=float)
        )
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise InputError(
                f"rotational_inertia must be a finite (3, 3) matrix, got {inertia.shape}"
            )
        if joint is not None:
            jid = self.joint_id(joint)
            placement = pin.SE3.Identity()
        else:
            fid = self.frame_id(frame if frame is not None else self.end_effector_frame)
            jid = int(self.model.frames[fid].parentJoint)
            placement = self.model.frames[fid].placement
        out = self.copy(name=f"{self.name}+{mass:g}kg")
        payload = placement.act(pin.Inertia(float(mass), lever, inertia))
        out.model.inertias[jid] = out.model.inertias[jid] + payload
        return out

    def with_armature(self, armature: float | npt.ArrayLike) -> Robot:
        """A copy whose joints carry rotor inertia (`model.armature`), as real drives do.

        Every plant reads it: Pinocchio's dynamics add it to the diagonal of `M(q)`, MuJoCo
        receives it as `dof_armature`. URDFs leave it out, so a controller built from the URDF
        does not know it.

        Args:
            armature: [kg·m²] reflected rotor inertia, one value or one per joint `(nv,)`,
                each ≥ 0.

        Raises:
            InputError: on a wrong shape or a negative or non-finite value.
        """
        values = np.asarray(armature, dtype=float)
        if values.ndim > 1 or (values.ndim == 1 and values.shape != (self.nv,)):
            raise InputError(
                f"armature must be a scalar or have nv = {self.nv} entries, got {values.shape}"
            )
        values = np.broadcast_to(values, (self.nv,))
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise InputError(f"armature must be finite and >= 0 kg·m², got {values.tolist()}")
        out = self.copy(name=f"{self.name}+armature")
        out.model.armature = values.copy()
        return out

    def with_friction(
        self, viscous: float | npt.ArrayLike, coulomb: float | npt.ArrayLike
    ) -> Robot:
        """A copy that knows its joints' friction `F_v q̇ + F_c sgn(q̇)` (an identified model).

        `SlotineLiRegressor.parameters` reads it as the nominal of its `viscous` and `coulomb`
        extras. Plants do not: they take friction as a `smc_pin.plants.Friction`.

        Args:
            viscous: F_v, one value or `(nv,)`, each ≥ 0 [N·m·s/rad].
            coulomb: F_c, one value or `(nv,)`, each ≥ 0 [N·m].

        Raises:
            InputError: on a wrong shape or a negative or non-finite value.
        """
        fields: dict[str, tuple[float, ...]] = {}
        for name, value in (("viscous", viscous), ("coulomb", coulomb)):
            arr = np.asarray(value, dtype=float)
            if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (self.nv,)):
                raise InputError(
                    f"{name} friction must be a scalar or have nv = {self.nv} entries, "
                    f"got {arr.shape}"
                )
            arr = np.broadcast_to(arr, (self.nv,))
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise InputError(f"{name} friction must be finite and >= 0, got {arr.tolist()}")
            fields[f"{name}_friction"] = tuple(float(x) for x in arr)
        out = self.copy(name=f"{self.name}+friction")
        return dataclasses.replace(
            out,
            viscous_friction=fields["viscous_friction"],
            coulomb_friction=fields["coulomb_friction"],
        )

    def with_scaled_masses(self, scale: float | npt.ArrayLike) -> Robot:
        """A copy whose bodies' inertias (mass, first and second moments) are scaled.

        Args:
            scale: one factor, or one per body `(n_bodies,)`, each > 0.

        Raises:
            InputError: on a wrong shape or a non-positive factor.
        """
        factors = np.broadcast_to(np.asarray(scale, dtype=float), (self.n_bodies,)).copy()
        if not np.all(np.isfinite(factors)) or np.any(factors <= 0):
            raise InputError(f"mass scale factors must be finite and > 0, got {factors}")
        out = self.copy(name=f"{self.name}*mass")
        for k, jid in enumerate(range(1, self.model.njoints)):
            params = np.asarray(out.model.inertias[jid].toDynamicParameters()) * factors[k]
            out.model.inertias[jid] = pin.Inertia.FromDynamicParameters(params)
        return out


def _lock_positions(
    model: pin.Model, locked: Mapping[str, float | None]
) -> tuple[list[int], np.ndarray]:
    """Joint ids to lock and the reference configuration to lock them at."""
    q_ref = np.asarray(pin.neutral(model), dtype=float).copy()
    ids = []
    movable = [str(n) for n in list(model.names)[1:]]
    for name, value in locked.items():
        if not model.existJointName(name):
            raise RobotLoadError(
                f"cannot lock {name!r}: no such joint; joints: {', '.join(movable)}"
            )
        jid = int(model.getJointId(name))
        joint = model.joints[jid]
        ids.append(jid)
        if value is None:
            continue
        if not math.isfinite(float(value)):
            raise RobotLoadError(f"lock position of {name!r} must be finite, got {value!r}")
        if joint.nq == 1:
            q_ref[joint.idx_q] = float(value)
        elif joint.nq == 2 and joint.nv == 1:
            q_ref[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            raise RobotLoadError(f"cannot lock multi-dof joint {name!r} at a scalar position")
    return sorted(ids), q_ref


def _resolve(
    spec: str | Path,
) -> tuple[Path, str, tuple[Path, ...], dict[str, float], tuple[float, ...] | None]:
    """Resolve a spec into (urdf path, name, package dirs, default locked joints, home)."""
    path = Path(spec).expanduser()
    if path.suffix == ".urdf" or path.is_file() or path.is_absolute() or "/" in str(spec):
        if not path.is_file():
            raise RobotLoadError(f"URDF file not found: {path}")
        path = path.resolve()
        dirs = tuple(p for p in (path.parent, path.parent.parent, path.parent.parent.parent))
        return path, path.stem, dirs, {}, None
    entries = known_robots()
    entry = entries.get(str(spec))
    if entry is None:
        raise RobotLoadError(
            f"unknown robot {str(spec)!r}: give a path to a .urdf file or one of: "
            f"{', '.join(sorted(entries))}"
        )
    return entry.urdf, entry.name, entry.package_dirs, dict(entry.locked_joints), entry.home


def load_robot(
    spec: str | Path,
    locked_joints: Iterable[str] | Mapping[str, float] = (),
    *,
    package_dirs: Iterable[str | Path] = (),
    load_geometry: bool = True,
    inertia: str = "strict",
) -> Robot:
    """Load a fixed-base arm from a URDF path, a `robots/` name or an example-robot-data name.

    Name defaults: `panda` locks its two finger joints at 0 (use `panda_fingers` to keep them).
    Mimic joints (Panda's second finger) are loaded as independent joints: Pinocchio's torque
    regressor does not support the mimic joint type. Lock them if they must not move.

    Args:
        spec: a path to a `.urdf` file, or a name listed by `smc-pin robots`.
        locked_joints: joint names to lock at their neutral position, or a mapping from joint
            name to lock position [rad or m]. Added to the name's defaults.
        package_dirs: extra folders for `package://` mesh URIs.
        load_geometry: also build the visual and collision models (skipped with a warning
            when a mesh does not resolve: the dynamics do not need them).
        inertia: a link whose rotational inertia is not physical (not positive semi-definite,
            or principal moments breaking the triangle inequality `λ₃ ≤ λ₁ + λ₂`):
            `"strict"` (default) refuses the file; `"warn"` loads it as it is, with a
            warning; `"repair"` loads it with the smallest change to the principal moments
            that makes them physical (`repair_inertia`; axes, mass and centre of mass kept)
            and warns with the change per link.

    Raises:
        RobotLoadError: unknown name, missing file, invalid URDF, unphysical inertia (with
            `inertia="strict"`), unknown locked joint, floating base, or no movable joint.
        InputError: an unknown `inertia` mode.
    """
    path, name, default_dirs, locked, home = _resolve(spec)
    if isinstance(locked_joints, Mapping):
        locked.update({str(k): float(v) for k, v in locked_joints.items()})
    else:
        if isinstance(locked_joints, str):
            raise RobotLoadError("locked_joints must be a list of names or a mapping, not a string")
        locked.update({str(k): None for k in locked_joints})  # type: ignore[misc]
    dirs = tuple(Path(d) for d in package_dirs) + default_dirs
    repairs = check_urdf(path, locked=locked, inertia=inertia)
    try:
        if repairs:
            model = pin.buildModelFromXML(repaired_urdf_text(path, repairs))
        else:
            model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotLoadError(f"Pinocchio could not read {path}: {exc}") from None
    visual = collision = None
    if load_geometry:
        try:
            dir_strings = [str(d) for d in dirs]
            visual = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.VISUAL, package_dirs=dir_strings
            )
            collision = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.COLLISION, package_dirs=dir_strings
            )
        except (RuntimeError, ValueError, OSError) as exc:
            warnings.warn(
                f"{name}: meshes did not resolve ({str(exc).splitlines()[0]}); loaded without "
                "visual and collision geometry (the dynamics do not need them)",
                stacklevel=2,
            )
            visual = collision = None
    lock_values: dict[str, float] = {}
    if locked:
        ids, q_ref = _lock_positions(model, locked)
        for jname in locked:
            joint = model.joints[model.getJointId(jname)]
            lock_values[jname] = float(q_ref[joint.idx_q])
        if visual is not None and collision is not None:
            model, (visual, collision) = pin.buildReducedModel(
                model, [visual, collision], ids, q_ref
            )
        else:
            model = pin.buildReducedModel(model, ids, q_ref)
    return Robot(
        model=model,
        data=model.createData(),
        visual_model=visual,
        collision_model=collision,
        name=name,
        urdf_path=path,
        package_dirs=dirs,
        locked_joints=lock_values,
        home_angles=home if home is not None and len(home) == model.nv else None,
    )
