"""`MujocoPlant`: the arm integrated by MuJoCo, from its URDF through MuJoCo's own importer.

MuJoCo is an engine smc_pin did not write: its own URDF import, its own dynamics (a recursive
Newton–Euler and a sparse factorization of M), its own integrators. The plant is given what
the `Robot` says about the arm and nothing else:

- the URDF text of `engine_urdf` (dynamics only, locked joints fixed);
- every moving body's mass, centre of mass and inertia written into the MjModel from the
  `Robot`'s `model.inertias`, so `robot.with_payload(...)` and `with_scaled_masses` reach
  MuJoCo exactly as they reach Pinocchio; armature to `dof_armature`;
- `Friction`: viscous as joint `damping`; Coulomb as `F_c sgn(q̇)` through `qfrc_applied` at
  every MuJoCo step (the `sign` model, as the other engines), or as `frictionloss` (the
  `stick_slip` model, MuJoCo's own); the URDF's own `<dynamics>` values are replaced by these
  (zero without `friction`), as the Pinocchio plant ignores them too;
- gravity from the `Robot`'s model; contacts and joint-limit constraints off unless asked.

Joints are mapped by name both ways (MuJoCo's order may differ on a branching tree). The torque
is applied through `qfrc_applied`; one control period is one `mj_step(..., nstep=n)` call.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError, RobotLoadError, SimulationError
from smc_pin.plants.base import DEFAULT_TOLERANCE, Plant
from smc_pin.plants.engine_urdf import engine_urdf
from smc_pin.plants.friction import Friction
from smc_pin.robot import Robot

__all__ = ["MUJOCO_INTEGRATORS", "MujocoPlant"]

MUJOCO_INTEGRATORS = ("rk4", "implicitfast", "euler", "implicit")


class MujocoPlant(Plant):
    """The arm integrated by MuJoCo.

    Args:
        robot: the plant's model (true parameters); it must come from a URDF file.
        dt: a fixed MuJoCo timestep [s] (`1e-4` at 1 kHz control is the former default, a
            tenth of the period); default: chosen from `tolerance` with RK4, a tenth of the
            control period with MuJoCo's other integrators.
        tolerance: the error per control period [rad] the timestep is chosen from by step
            doubling (`Plant`); default `DEFAULT_TOLERANCE` with RK4 when `dt` is not given.
        integrator: `"rk4"` (default), `"implicitfast"`, `"euler"` or `"implicit"`.
        friction: viscous friction as MuJoCo's joint damping; Coulomb friction by its model
            (`sign`: `F_c sgn(q̇)` applied at every step, then the period runs step by step
            from Python; `stick_slip`: MuJoCo's frictionloss).
        disturbance: `t ↦ d(t)` `(nv,)` [N·m] added to the applied torque, once per MuJoCo
            step (then the period runs step by step from Python).
        contacts: keep MuJoCo's contacts (there are no collision geometries unless the
            URDF's are kept; default off).
        joint_limits: enforce the URDF's joint limits as MuJoCo constraints (default off, as
            in the Pinocchio plant, which only warns).

    Raises:
        ConfigurationError: an unknown integrator, a robot without a URDF file, or `mujoco`
            not installed.
        RobotLoadError: MuJoCo rejected the URDF (its message is given), or its joints do not
            match the robot's.

    `advance` raises `SimulationError` when MuJoCo meets an acceleration it cannot integrate
    (it would otherwise reset the arm silently).
    """

    engine = "mujoco"

    def __init__(
        self,
        robot: Robot,
        *,
        dt: float | None = None,
        tolerance: float | None = None,
        integrator: str = "rk4",
        friction: Friction | None = None,
        disturbance: Callable[[float], npt.ArrayLike] | None = None,
        contacts: bool = False,
        joint_limits: bool = False,
    ) -> None:
        if dt is None and tolerance is None and integrator == "rk4":
            tolerance = DEFAULT_TOLERANCE
        super().__init__(robot, dt, tolerance)
        try:
            import mujoco
        except ImportError as exc:  # pragma: no cover - mujoco is a dependency
            raise ConfigurationError(f"MujocoPlant needs the mujoco package: {exc}") from None
        if integrator not in MUJOCO_INTEGRATORS:
            raise ConfigurationError(
                f"MuJoCo integrator must be one of {MUJOCO_INTEGRATORS}, got {integrator!r}"
            )
        self._mj = mujoco
        extension = ET.Element("mujoco")
        ET.SubElement(
            extension,
            "compiler",
            {
                "discardvisual": "true",
                "fusestatic": "true",
                "balanceinertia": "true",
                "boundmass": "1e-9",  # the compile check only: the true values are written
                "boundinertia": "1e-12",
            },
        )
        text = engine_urdf(robot, extension=extension)
        try:
            model = mujoco.MjModel.from_xml_string(text)
        except ValueError as exc:
            raise RobotLoadError(f"MuJoCo rejected the URDF of {robot.name!r}: {exc}") from None
        self.model = model
        self.data = mujoco.MjData(model)
        self.integrator = integrator
        self.order = 4 if integrator == "rk4" else 1
        self.disturbance = disturbance
        self._map_joints()
        self._write_parameters(friction)
        flags = 0
        if not contacts:
            flags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if not joint_limits:
            flags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        model.opt.disableflags = int(model.opt.disableflags) | flags
        model.opt.integrator = int(getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}"))
        if self._dt is not None:
            model.opt.timestep = self._dt
        mujoco.mj_setConst(model, self.data)
        self._u = np.zeros(robot.nv)
        self._state_kind = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self._state_size = int(mujoco.mj_stateSize(model, self._state_kind))

    # --- construction ----------------------------------------------------------------------
    def _map_joints(self) -> None:
        """Pinocchio's joints to MuJoCo's, by name; index arrays for q and v."""
        mujoco, model, pmodel = self._mj, self.model, self.robot.model
        obj = mujoco.mjtObj.mjOBJ_JOINT
        mj_names = {mujoco.mj_id2name(model, obj, i): i for i in range(model.njnt)}
        pin_names = self.robot.joint_names
        matched = self._match_joints(mj_names, "MuJoCo")
        self._jnt: list[int] = []
        self._pin_q: list[tuple[int, int]] = []  # (idx_q, nq) per joint
        qadr, dadr, pin_v = [], [], []
        for jid in range(1, pmodel.njoints):
            joint = pmodel.joints[jid]
            if joint.nv != 1:
                raise RobotLoadError(
                    f"joint {pin_names[jid - 1]!r} has {joint.nv} dofs; MujocoPlant takes "
                    "1-dof joints (revolute, continuous, prismatic)"
                )
            mj = matched[jid - 1]
            self._jnt.append(mj)
            self._pin_q.append((int(joint.idx_q), int(joint.nq)))
            qadr.append(int(model.jnt_qposadr[mj]))
            dadr.append(int(model.jnt_dofadr[mj]))
            pin_v.append(int(joint.idx_v))
        self._qadr = np.array(qadr)
        self._dadr = np.array(dadr)
        self._pin_v = np.array(pin_v)
        self._continuous = np.array([nq == 2 for _, nq in self._pin_q])
        self._pin_iq = np.array([iq for iq, _ in self._pin_q])

    def _write_parameters(self, friction: Friction | None) -> None:
        """Inertias, armature, damping, frictionloss and gravity from the `Robot`."""
        mujoco, model, pmodel = self._mj, self.model, self.robot.model
        for k, jid in enumerate(range(1, pmodel.njoints)):
            body = int(model.jnt_bodyid[self._jnt[k]])
            inertia = pmodel.inertias[jid]
            moments, axes = np.linalg.eigh(np.asarray(inertia.inertia))
            if np.linalg.det(axes) < 0:
                axes[:, 0] *= -1.0
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
            model.body_mass[body] = float(inertia.mass)
            model.body_ipos[body] = np.asarray(inertia.lever)
            model.body_iquat[body] = quat
            model.body_inertia[body] = np.maximum(moments, 0.0)
        viscous, coulomb = (
            (np.zeros(self.nv), np.zeros(self.nv))
            if friction is None
            else friction.coefficients(self.nv)
        )
        armature = np.asarray(pmodel.armature, dtype=float)
        model.dof_damping[self._dadr] = viscous[self._pin_v]
        stick_slip = friction is not None and friction.model == "stick_slip"
        model.dof_frictionloss[self._dadr] = coulomb[self._pin_v] if stick_slip else 0.0
        # the sign model: F_c in MuJoCo's dof order, applied against qvel at each step
        self._coulomb: np.ndarray | None = (
            None if stick_slip or not np.any(coulomb) else np.zeros(model.nv)
        )
        if self._coulomb is not None:
            self._coulomb[self._dadr] = coulomb[self._pin_v]
        model.dof_armature[self._dadr] = armature[self._pin_v]
        model.opt.gravity[:] = np.asarray(pmodel.gravity.linear)

    # --- state -----------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """The true configuration `(nq,)`, Pinocchio's order and convention."""
        angles = self.data.qpos[self._qadr]
        q = np.empty(self.nq)
        for k, (iq, nq) in enumerate(self._pin_q):
            if nq == 2:
                q[iq], q[iq + 1] = np.cos(angles[k]), np.sin(angles[k])
            else:
                q[iq] = angles[k]
        return q

    @property
    def v(self) -> np.ndarray:
        """The true velocity `(nv,)` [rad/s], Pinocchio's order."""
        v = np.empty(self.nv)
        v[self._pin_v] = self.data.qvel[self._dadr]
        return v

    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        mujoco, data = self._mj, self.data
        mujoco.mj_resetData(self.model, data)
        angles = np.where(
            self._continuous,
            np.arctan2(q[np.minimum(self._pin_iq + 1, self.nq - 1)], q[self._pin_iq]),
            q[self._pin_iq],
        )
        data.qpos[self._qadr] = angles
        data.qvel[self._dadr] = v[self._pin_v]
        mujoco.mj_forward(self.model, data)

    def _snapshot(self) -> object:
        state = np.empty(self._state_size)
        self._mj.mj_getState(self.model, self.data, state, self._state_kind)
        return state

    def _restore(self, snapshot: object) -> None:
        self._mj.mj_setState(self.model, self.data, snapshot, self._state_kind)

    def _advance(self, u: np.ndarray, n: int, h: float) -> None:
        mujoco, model, data = self._mj, self.model, self.data
        if model.opt.timestep != h:
            model.opt.timestep = h
        applied = data.qfrc_applied
        warning = data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)]
        bad_before = int(warning.number)
        coulomb = self._coulomb
        if self.disturbance is None and coulomb is None:
            applied[self._dadr] = u[self._pin_v]
            mujoco.mj_step(model, data, nstep=n)
        else:
            tau = u
            for j in range(n):
                if self.disturbance is not None:
                    tau = u - np.asarray(self.disturbance(self._t + j * h), dtype=float)
                applied[self._dadr] = tau[self._pin_v]
                if coulomb is not None:  # F_c sgn(q̇), the sign model (friction.py)
                    applied -= coulomb * np.sign(data.qvel)
                mujoco.mj_step(model, data)
        if int(warning.number) > bad_before:  # MuJoCo resets the state it cannot integrate
            raise SimulationError(
                f"simulation diverged at t = {self._t + n * h:.4f} s: MuJoCo found the "
                "acceleration not finite or too large (mjWARN_BADQACC) and reset its state"
            )

    # --- checks ----------------------------------------------------------------------------
    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """MuJoCo's joint-space inertia `M(q)` `(nv, nv)` [kg·m²], Pinocchio's order.

        Sets the plant's configuration to `q` with zero velocity (a check, not for a run).
        """
        mujoco = self._mj
        self.reset(q)
        full = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, full)
        out = np.empty((self.nv, self.nv))
        out[np.ix_(self._pin_v, self._pin_v)] = full[np.ix_(self._dadr, self._dadr)]
        return out

    def bias_torque(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> np.ndarray:
        """MuJoCo's `C(q, v) v + g(q)` `(nv,)` [N·m] (`qfrc_bias`), Pinocchio's order.

        Sets the plant's state to `(q, v)` (a check, not for a run).
        """
        self.reset(q, v)
        out = np.empty(self.nv)
        out[self._pin_v] = self.data.qfrc_bias[self._dadr]
        return out
