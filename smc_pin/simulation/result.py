"""`SimulationResult`: the sampled closed loop, savable to `.npz`."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimulationResult"]


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run sampled at the control period.

    Attributes:
        t: sample times `(N,)` [s].
        q: plant configurations `(N, nq)`.
        v: plant velocities `(N, nv)` [rad/s].
        q_d: desired configurations `(N, nq)`.
        v_d: desired velocities `(N, nv)` [rad/s].
        q_error: tracking error `q ⊖ q_d` `(N, nv)` [rad] (`pin.difference`).
        u: applied torques `(N, nv)` [N·m], held over each control period.
        s: sliding variables `(N, nv)` [rad/s].
        eta: bound estimates η̂ `(N, m)` (m = 0 for controllers without).
        sigma: robust gains (σ̂0, σ̂1) `(N, 2)`.
        control_dt: the control period [s].
        plant_dt: the plant's integration step [s].
        x: Cartesian runs: the controlled frame's world position `(N, 3)` [m]; `(N, 0)` else.
        x_error: Cartesian runs: the plant's true task error `(N, k)` (`p − p_d` [m], and
            `log3(R R_dᵀ)` [rad] in pose mode, LOCAL_WORLD_ALIGNED); `(N, 0)` else. Joint
            fields `q_d`, `v_d`, `q_error` are NaN in Cartesian runs.
        u_command: the controller's own output at each sample `(N, nv)` [N·m], before the
            sensor's delay and the actuator (`u` is what acted); `(N, 0)` in results saved
            before it existed.
        info: free-form description (robot, controller, case), JSON-friendly.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    q_error: np.ndarray
    u: np.ndarray
    s: np.ndarray
    eta: np.ndarray
    sigma: np.ndarray
    control_dt: float
    plant_dt: float
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    x_error: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    u_command: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the run [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def save(self, path: str | Path) -> Path:
        """Write every field to an `.npz` file (uncompressed: fast); `info` is stored as JSON."""
        import json

        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "info"}
        out = Path(path)
        np.savez(out, info=np.array(json.dumps(self.info)), **arrays)
        return out if out.suffix == ".npz" else out.with_name(out.name + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by `save`."""
        import json

        with np.load(Path(path), allow_pickle=False) as data:
            kwargs: dict[str, Any] = {}
            for f in fields(cls):
                if f.name == "info":
                    kwargs["info"] = json.loads(str(data["info"]))
                elif f.name in ("control_dt", "plant_dt"):
                    kwargs[f.name] = float(data[f.name])
                elif f.name not in data:
                    continue  # a field added after the file was written: its default
                else:
                    kwargs[f.name] = np.array(data[f.name])
        return cls(**kwargs)
