"""`PyBulletPlant`: the arm integrated by Bullet's Featherstone multibody, through PyBullet.

PyBullet loads the robot's URDF in DIRECT mode (no window, no server) with
`URDF_USE_INERTIA_FROM_FILE`, the base fixed, and fixed links merged
(`URDF_MERGE_FIXED_LINKS`). The file it reads is `engine_urdf`'s, with the `Robot`'s inertias
written into it, so payloads and scaled masses reach PyBullet as they reach Pinocchio. Its
default velocity motors are disabled (zero force), its link damping set to zero, and the torque
is applied by `TORQUE_CONTROL` at every step (Bullet's semi-implicit Euler). Friction is
subtracted from the torque at every step, as the Pinocchio plant does. Joint limits are not
enforced unless asked (revolute joints are given to PyBullet as continuous).

PyBullet has no rotor armature: a `Robot` with armature is refused.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError, RobotLoadError
from smc_pin.plants.base import Plant
from smc_pin.plants.engine_urdf import engine_urdf
from smc_pin.plants.friction import Friction
from smc_pin.robot import Robot

__all__ = ["PyBulletPlant"]


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Send file descriptors 1 and 2 to /dev/null for the block (C code's prints included).

    Bullet prints its build time and importer warnings there; its errors still raise.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).fflush(None)  # C's buffered prints go to /dev/null too
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


class PyBulletPlant(Plant):
    """The arm integrated by PyBullet (DIRECT mode).

    Args:
        robot: the plant's model (true parameters); it must come from a URDF file.
        dt: Bullet's timestep [s]; default a tenth of the control period.
        friction: viscous and Coulomb friction, subtracted from the torque at every step.
        disturbance: `t ↦ d(t)` `(nv,)` [N·m] subtracted from the torque at every step.
        joint_limits: enforce the URDF's joint limits (default off, as the Pinocchio plant).

    Raises:
        ConfigurationError: `pybullet` is not installed (`pip install "smc-pin[pybullet]"`),
            the robot has no URDF file, or it has rotor armature.
        RobotLoadError: PyBullet rejected the URDF (its message is given), or its joints do not
            match the robot's.
    """

    engine = "pybullet"

    def __init__(
        self,
        robot: Robot,
        *,
        dt: float | None = None,
        friction: Friction | None = None,
        disturbance: Callable[[float], npt.ArrayLike] | None = None,
        joint_limits: bool = False,
    ) -> None:
        super().__init__(robot, dt)
        try:
            with _quiet():  # its import prints the build time
                import pybullet
        except ImportError as exc:
            raise ConfigurationError(
                f'PyBulletPlant needs pybullet (pip install "smc-pin[pybullet]"): {exc}'
            ) from None
        if np.any(np.asarray(robot.model.armature) != 0.0):
            raise ConfigurationError(
                f"robot {robot.name!r} has rotor armature, which PyBullet does not model; use "
                "the pinocchio or mujoco plant"
            )
        self._pb: Any = pybullet
        self.disturbance = disturbance
        if friction is not None:
            friction.check_engine(self.engine)
        self._friction = (
            None if friction is None else np.stack(friction.coefficients(robot.nv), axis=0)
        )
        text = engine_urdf(robot, inertias=True, limits=joint_limits)
        with _quiet():  # connect prints the build time
            self._client = int(pybullet.connect(pybullet.DIRECT))
        try:
            with tempfile.TemporaryDirectory(prefix="smc_pin_pybullet_") as folder:
                path = Path(folder) / f"{robot.name.replace('/', '_')}.urdf"
                path.write_text(text)
                flags = pybullet.URDF_USE_INERTIA_FROM_FILE
                try:
                    with _quiet():  # Bullet's importer prints warnings on stdout
                        self._body = int(
                            pybullet.loadURDF(
                                str(path),
                                useFixedBase=True,
                                flags=flags,
                                physicsClientId=self._client,
                            )
                        )
                except pybullet.error as exc:
                    raise RobotLoadError(
                        f"PyBullet rejected the URDF of {robot.name!r}: {exc}"
                    ) from None
            self._map_joints()
        except BaseException:
            self.close()
            raise
        pb, c, body = pybullet, self._client, self._body
        gravity = np.asarray(robot.model.gravity.linear, dtype=float)
        pb.setGravity(*gravity, physicsClientId=c)
        for link in range(-1, pb.getNumJoints(body, physicsClientId=c)):
            pb.changeDynamics(
                body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                physicsClientId=c,
            )  # fmt: skip
        pb.setJointMotorControlArray(
            body, self._index, pb.VELOCITY_CONTROL, forces=[0.0] * self.nv, physicsClientId=c
        )
        self._tau = np.zeros(robot.nv)

    def _map_joints(self) -> None:
        pb, c, body = self._pb, self._client, self._body
        movable = {}
        for j in range(pb.getNumJoints(body, physicsClientId=c)):
            info = pb.getJointInfo(body, j, physicsClientId=c)
            if info[2] != pb.JOINT_FIXED:
                movable[info[1].decode()] = j
        names = self.robot.joint_names
        model = self.robot.model
        self._index = self._match_joints(movable, "PyBullet")  # Pinocchio's joint order
        # Pinocchio's joint indices sorted by Bullet's: Bullet's k-th movable joint
        self._bullet_order = sorted(range(len(names)), key=lambda k: self._index[k])
        self._pin_q = [
            (int(model.joints[j].idx_q), int(model.joints[j].nq)) for j in range(1, model.njoints)
        ]
        if any(model.joints[j].nv != 1 for j in range(1, model.njoints)):
            raise RobotLoadError(
                "PyBulletPlant takes 1-dof joints (revolute, continuous, prismatic)"
            )

    @property
    def q(self) -> np.ndarray:
        """The true configuration `(nq,)`, Pinocchio's order and convention."""
        states = self._pb.getJointStates(self._body, self._index, physicsClientId=self._client)
        q = np.empty(self.nq)
        for (iq, nq), state in zip(self._pin_q, states, strict=True):
            if nq == 2:
                q[iq], q[iq + 1] = np.cos(state[0]), np.sin(state[0])
            else:
                q[iq] = state[0]
        return q

    @property
    def v(self) -> np.ndarray:
        """The true velocity `(nv,)` [rad/s], Pinocchio's order (v index = joint order)."""
        states = self._pb.getJointStates(self._body, self._index, physicsClientId=self._client)
        return np.array([state[1] for state in states], dtype=float)

    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        pb, c = self._pb, self._client
        for k, ((iq, nq), j) in enumerate(zip(self._pin_q, self._index, strict=True)):
            angle = float(np.arctan2(q[iq + 1], q[iq])) if nq == 2 else float(q[iq])
            pb.resetJointState(self._body, j, angle, float(v[k]), physicsClientId=c)

    def _advance(self, u: np.ndarray, n: int, h: float) -> None:
        pb, c, body, tau = self._pb, self._client, self._body, self._tau
        pb.setTimeStep(h, physicsClientId=c)
        for j in range(n):
            tau[:] = u
            if self._friction is not None:
                v = self.v
                tau -= self._friction[0] * v + self._friction[1] * np.sign(v)
            if self.disturbance is not None:
                tau -= np.asarray(self.disturbance(self._t + j * h), dtype=float)
            pb.setJointMotorControlArray(
                body, self._index, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=c
            )
            pb.stepSimulation(physicsClientId=c)

    def _bullet_angles(self, q: npt.ArrayLike) -> list[float]:
        """Joint coordinates in Bullet's own order of its movable joints."""
        qa = self.robot.check_configuration(q)
        angles = [
            float(np.arctan2(qa[iq + 1], qa[iq])) if nq == 2 else float(qa[iq])
            for iq, nq in self._pin_q
        ]
        return [angles[k] for k in self._bullet_order]

    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """Bullet's joint-space inertia `M(q)` `(nv, nv)` [kg·m²] (`calculateMassMatrix`)."""
        M = self._pb.calculateMassMatrix(
            self._body, self._bullet_angles(q), physicsClientId=self._client
        )
        out = np.empty((self.nv, self.nv))
        order = self._bullet_order
        out[np.ix_(order, order)] = np.array(M, dtype=float)
        return out

    def bias_torque(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> np.ndarray:
        """Bullet's `C(q, v) v + g(q)` `(nv,)` [N·m] (`calculateInverseDynamics`, zero q̈)."""
        va = np.zeros(self.nv) if v is None else np.asarray(v, dtype=float)
        order = self._bullet_order
        tau = self._pb.calculateInverseDynamics(
            self._body,
            self._bullet_angles(q),
            [float(va[k]) for k in order],
            [0.0] * self.nv,
            physicsClientId=self._client,
        )
        out = np.empty(self.nv)
        out[order] = np.array(tau, dtype=float)
        return out

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        client = getattr(self, "_client", None)
        if client is not None and self._pb.isConnected(physicsClientId=client):
            self._pb.disconnect(physicsClientId=client)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
