"""The run page (`smc-pin track`, `smc-pin run`): accuracy, torques against limits, timing.

Read from `metrics.json` and `result.npz` (and `timing.npz`, `track.html` when present). The
tracking error is drawn on a log scale over the whole run with the metrics window shaded, so
the start transient and the steady state are both legible; the torques are drawn as a share
of each joint's limit, so every joint shares one axis and the limit is the line at 1.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from matplotlib.figure import Figure

from smc_pin.campaign.result import SUCCESS_LIMITS
from smc_pin.plots import envelope
from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.page import ReportPage, Section, Target, code, figure_html, table_html
from smc_pin.simulation import SimulationResult, command_torque_rates, torque_rate_limit_of

__all__ = ["RunReport"]

#: the run's own facts shown as cards, when metrics.json has them
_FACTS = {
    "robot": "robot",
    "interface": "interface",
    "space": "space",
    "trajectory": "trajectory",
    "mode": "mode",
    "plant": "engine",
    "sensor": "sensing",
    "actuator": "drive",
    "payload_kg": "payload [kg]",
    "sim_payload_kg": "payload [kg]",
    "duration_s": "duration [s]",
    "control_dt_s": "control period [s]",
}


def _names(metrics: dict[str, Any], nv: int) -> list[str]:
    names = metrics.get("joint_names")
    return list(names) if names and len(names) == nv else [f"joint {j + 1}" for j in range(nv)]


class RunReport(ReportKind):
    """A run's folder (`smc-pin track`, `smc-pin run`): `metrics.json`, `result.npz`."""

    name: ClassVar[str] = "run"
    files: ClassVar[tuple[str, ...]] = ("metrics.json", "result.npz")
    description: ClassVar[str] = "a run (smc-pin track, smc-pin run): metrics.json, result.npz"

    def build(self, folder: Path) -> ReportPage:
        """The page of the run in `folder`."""
        metrics: dict[str, Any] = read_json(folder / "metrics.json")
        result = SimulationResult.load(folder / "result.npz")
        robot_run = "interface" in metrics
        command = "smc-pin run" if robot_run else "smc-pin track"
        space = str(metrics.get("space", "joint"))
        page = ReportPage(
            self.name,
            f"{metrics.get('robot', '?')}: {space} {metrics.get('trajectory', '')} "
            f"({command.split()[1]})",
            f"{command}; metrics over t ≥ {metrics.get('window_start_s', 0):g} s",
            facts={
                label: metrics[key]
                for key, label in _FACTS.items()
                if metrics.get(key) not in (None, "")
            },
        )
        page.targets.extend(self._targets(metrics, result))
        if metrics.get("command"):
            page.section("Command").add(
                "<p>This run again (the same options, into the same folder):</p>"
                f"<p>{code(str(metrics['command']))}</p>"
            )
        window = float(metrics.get("window_start_s", 0.0))
        if len(result.t) > 1:
            names = _names(metrics, result.u.shape[1])
            page.sections.append(self._tracking(result, window, names))
            limit = metrics.get("effort_limit")
            page.sections.append(self._torques(result, limit, names, metrics))
        if (folder / "timing.npz").is_file():
            page.sections.append(self._timing(folder / "timing.npz", metrics))
        if (folder / "track.html").is_file():
            size = (folder / "track.html").stat().st_size / 1e6
            page.section("Animation").add(
                f'<p><a href="track.html">track.html</a> ({size:.1f} MB, beside this page) '
                "plays the run in any browser, with no server: the robot, and the desired "
                "motion as a ghost (joint runs) or the desired and actual paths (Cartesian "
                "runs). It is linked, not embedded, to keep this page small and quick.</p>"
            )
        page.section("Metrics").add(
            table_html(
                ("key", "value"),
                [(k, _short(v)) for k, v in metrics.items() if k != "command"],
                sortable=False,
                compact=True,
            )
        )
        return page

    @staticmethod
    def _targets(metrics: dict[str, Any], result: SimulationResult) -> list[Target]:
        out = []
        if "rms_deg" in metrics:
            worst = max(metrics["rms_deg"])
            limit = SUCCESS_LIMITS["deg"]
            out.append(Target("worst-joint RMS", worst, limit, "deg", worst <= limit))
        if metrics.get("position_rms_mm") is not None:
            rms = float(metrics["position_rms_mm"])
            limit = SUCCESS_LIMITS["mm"]
            out.append(Target("position RMS", rms, limit, "mm", rms <= limit))
        peak, limit_u = metrics.get("max_abs_torque"), metrics.get("effort_limit")
        if peak is not None and limit_u is not None and len(peak) == len(limit_u):
            share = max(p / lim for p, lim in zip(peak, limit_u, strict=True) if lim > 0)
            out.append(
                Target("peak torque / effort limit (worst joint)", share, 1.0, "", share <= 1)
            )
        rate_limit = _rate_limit(metrics, result)
        rate = metrics.get("max_torque_rate")
        if rate_limit is not None and rate is not None:
            peak_rate = max(rate) if isinstance(rate, list) else float(rate)
            out.append(
                Target(
                    "max torque rate of the command", peak_rate, rate_limit, "N·m/s",
                    peak_rate <= rate_limit * (1 + 1e-9),
                )
            )  # fmt: skip
        stop = metrics.get("stop")
        if stop:
            out.append(Target("the run completed", stop["kind"], "completed", "",
                              stop["kind"] == "completed"))  # fmt: skip
        timing = metrics.get("timing") or {}
        if "missed_ticks" in timing:
            out.append(Target("missed ticks", timing["missed_ticks"], 0, "",
                              timing["missed_ticks"] == 0))  # fmt: skip
        if timing.get("compute_us_p99") is not None and metrics.get("control_dt_s"):
            period = 1e6 * float(metrics["control_dt_s"])
            p99 = float(timing["compute_us_p99"])
            out.append(
                Target("compute time p99 within the period", p99, period, "µs", p99 <= period)
            )
        return out

    @staticmethod
    def _tracking(result: SimulationResult, window: float, names: list[str]) -> Section:
        cartesian = result.x_error.shape[1] > 0
        fig = Figure(figsize=(10, 3.6), layout="constrained")
        ax = fig.subplots()
        if cartesian:
            position = 1e3 * np.linalg.norm(result.x_error[:, :3], axis=1)
            ax.plot(*envelope(result.t, np.maximum(position, 1e-6)), lw=1.2, label="position [mm]")
            if result.x_error.shape[1] == 6:
                angle = np.degrees(np.linalg.norm(result.x_error[:, 3:], axis=1))
                ax.plot(*envelope(result.t, np.maximum(angle, 1e-6)), lw=1.2,
                        label="orientation [deg]")  # fmt: skip
            ax.set_ylabel("task error")
        else:
            error = np.degrees(np.abs(result.q_error))
            for j in range(error.shape[1]):
                ax.plot(*envelope(result.t, np.maximum(error[:, j], 1e-6)), lw=1.0,
                        label=names[j])  # fmt: skip
            ax.set_ylabel("|tracking error| [deg]")
        ax.set_yscale("log")
        top = max((float(np.max(line.get_ydata())) for line in ax.get_lines()), default=1.0)
        ax.set_ylim(bottom=max(ax.get_ylim()[0], 1e-4 * top))  # four decades below the peak
        ax.axvspan(window, float(result.t[-1]), color="0.9", zorder=0, label="metrics window")
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7.5, ncols=4, loc="upper right")
        sec = Section(
            "Tracking error",
            note="log scale, four decades below the peak: the start and the steady state both show",
        )
        return sec.add(figure_html(fig, "tracking error", dpi=90))

    @staticmethod
    def _torques(
        result: SimulationResult, limit: Any, names: list[str], metrics: dict[str, Any]
    ) -> Section:
        u = result.u
        has_limit = limit is not None and len(limit) == u.shape[1] and min(limit) > 0
        fig = Figure(figsize=(10, 5.6), layout="constrained")
        ax_u, ax_r = fig.subplots(2, 1, sharex=True)
        for j in range(u.shape[1]):
            y = u[:, j] / limit[j] if has_limit else u[:, j]
            ax_u.plot(*envelope(result.t, y), lw=0.9, label=names[j])
        if has_limit:
            for level in (-1.0, 1.0):
                ax_u.axhline(level, color="r", lw=1, ls="--")
            ax_u.set_ylabel("torque / effort limit")
        else:
            ax_u.set_ylabel("torque [N·m]")
        ax_u.grid(True, alpha=0.3)
        ax_u.legend(fontsize=7.5, ncols=4, loc="upper right")
        rates = command_torque_rates(result)
        t = result.t[-len(rates) :] if len(rates) else result.t[:0]
        for j in range(rates.shape[1]):
            ax_r.plot(*envelope(t, np.maximum(rates[:, j], 1e-3)), lw=0.8)
        rate_limit = _rate_limit(metrics, result)
        if rate_limit is not None:
            ax_r.axhline(rate_limit, color="r", lw=1, ls="--", label="the drive's rate limit")
            ax_r.legend(fontsize=7.5, loc="upper right")
        ax_r.set_yscale("log")
        ax_r.set_ylabel("|torque rate| [N·m/s]")
        ax_r.set_xlabel("t [s]")
        ax_r.grid(True, which="both", alpha=0.3)
        sec = Section(
            "Torques against their limits",
            note="the torque that acted, as a share of each joint's effort limit (red: the "
            "limit); below, the rate of the controller's own command per period",
        )
        return sec.add(figure_html(fig, "torques and torque rates", dpi=90))

    @staticmethod
    def _timing(path: Path, metrics: dict[str, Any]) -> Section:
        with np.load(path, allow_pickle=False) as data:
            counts = np.asarray(data["compute_hist_counts"], dtype=float)
            edges = np.asarray(data["compute_hist_edges_us"], dtype=float)
            period = float(data["period"])
            robot_dt = np.asarray(data["robot_dt"], dtype=float)
        fig = Figure(figsize=(10, 3.2), layout="constrained")
        ax_h, ax_p = fig.subplots(1, 2)
        ax_h.stairs(np.maximum(counts, 0.5), edges, fill=True, alpha=0.7)
        ax_h.set_xscale("log")
        ax_h.set_yscale("log")
        ax_h.axvline(1e6 * period, color="r", lw=1, ls="--", label="the period")
        ax_h.set_xlabel("compute per cycle [µs] (read to write)")
        ax_h.set_ylabel("cycles")
        ax_h.legend(fontsize=8)
        ticks = np.rint(robot_dt[1:] / period) if len(robot_dt) > 1 else np.zeros(0)
        ax_p.plot(ticks, ".", ms=2)
        ax_p.set_xlabel("cycle")
        ax_p.set_ylabel("robot period / control period")
        timing = metrics.get("timing") or {}
        rows = [(k, v) for k, v in timing.items()]
        sec = Section("Timing", note="the compute time of every cycle, and the robot's own period")
        sec.add(figure_html(fig, "timing histogram", svg=True))
        return sec.add(table_html(("timing", "value"), rows, sortable=False, compact=True))


def _rate_limit(metrics: dict[str, Any], result: SimulationResult | None = None) -> float | None:
    """The drive's torque rate limit [N·m/s] of the run (the largest joint's), or None.

    From metrics.json (`torque_rate_limit`, or the safety layer's of `smc-pin run`), else
    from the actuator the result's `info` records.
    """
    safety = metrics.get("safety") or {}
    limit = metrics.get("torque_rate_limit") or safety.get("torque_rate_limit")
    if limit is None and result is not None:
        limit = torque_rate_limit_of(result)
    if limit is None:
        return None
    value = float(np.max(np.asarray(limit, dtype=float)))
    return value if math.isfinite(value) else None


def _short(value: Any) -> Any:
    """A metrics.json value for the table: lists of numbers rounded, dicts flattened."""
    if isinstance(value, list):
        return ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, dict):
        return "; ".join(f"{k} {_short(v)}" for k, v in value.items())
    return value
