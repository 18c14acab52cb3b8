"""Figures of Cartesian runs: task error, joint torques and the 3-D path of the frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from smc_pin.simulation import SimulationResult

__all__ = ["desired_positions", "plot_task_run"]


def desired_positions(result: SimulationResult) -> np.ndarray:
    """The desired frame positions `(N, 3)` [m] of a Cartesian run, from `x − x_error`.

    In position mode with a subset of axes (`result.info["axes"]`) the other axes are the
    actual ones (they are not controlled).
    """
    x, err = result.x, result.x_error
    desired = x.copy()
    if err.shape[1] == 6:
        desired -= err[:, :3]
        return desired
    axes = result.info.get("axes") or list(range(err.shape[1]))
    desired[:, axes] -= err
    return desired


def plot_task_run(
    result: SimulationResult,
    out_dir: str | Path,
    prefix: str = "track",
    joint_names: Sequence[str] | None = None,
) -> list[Path]:
    """Task error, joint torques and the 3-D path of a Cartesian run, as PNGs.

    Writes `<prefix>_task_error.png` (position error per axis [mm], and orientation error
    per axis [deg] in pose mode), `<prefix>_torques.png` and `<prefix>_path.png` (desired and
    actual frame positions, LOCAL_WORLD_ALIGNED = world axes).

    Raises:
        ValueError: if the run is not a Cartesian one.
    """
    if result.x_error.shape[1] == 0:
        raise ValueError("not a Cartesian run: no task error to plot")
    folder = Path(out_dir)
    written = []
    err = result.x_error
    pose = err.shape[1] == 6
    fig = Figure(figsize=(7.0, 5.5 if pose else 3.5), layout="constrained")
    axes = fig.subplots(2 if pose else 1, 1, sharex=True, squeeze=False)[:, 0]
    labels = (
        ["x", "y", "z"]
        if pose or err.shape[1] == 3
        else ["xyz"[a] for a in (result.info.get("axes") or range(err.shape[1]))]
    )
    for j in range(3 if pose else err.shape[1]):
        axes[0].plot(result.t, 1e3 * err[:, j], lw=0.8, label=labels[j])
    axes[0].set(ylabel="position error [mm]", title=f"{prefix}: task error")
    if pose:
        for j in range(3):
            axes[1].plot(result.t, np.degrees(err[:, 3 + j]), lw=0.8, label=f"rot {'xyz'[j]}")
        axes[1].set(ylabel="orientation error [deg]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    written.append(folder / f"{prefix}_task_error.png")
    fig.savefig(written[-1], dpi=110)

    nv = result.u.shape[1]
    names = list(joint_names) if joint_names is not None else [f"joint {j + 1}" for j in range(nv)]
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for j in range(nv):
        ax.plot(result.t, result.u[:, j], lw=0.8, label=names[j])
    ax.set(xlabel="t [s]", ylabel="torque [N·m]", title=f"{prefix}: joint torques")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    written.append(folder / f"{prefix}_torques.png")
    fig.savefig(written[-1], dpi=110)

    desired = desired_positions(result)
    fig = Figure(figsize=(6.0, 5.5), layout="constrained")
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot(*desired.T, lw=1.5, color="C1", label="desired")
    ax3.plot(*result.x.T, lw=0.8, color="C0", label="actual")
    ax3.scatter(*result.x[0], color="C0", s=12)
    both = np.vstack([desired, result.x])  # equal scales on the three axes
    middle = 0.5 * (both.max(axis=0) + both.min(axis=0))
    half = max(0.5 * float(np.max(both.max(axis=0) - both.min(axis=0))), 1e-3)
    ax3.set(xlim=(middle[0] - half, middle[0] + half), ylim=(middle[1] - half, middle[1] + half))
    ax3.set_zlim(middle[2] - half, middle[2] + half)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=f"{prefix}: frame path")
    ax3.legend(fontsize=8)
    written.append(folder / f"{prefix}_path.png")
    fig.savefig(written[-1], dpi=110)
    return written
