"""The README's headline figures, derived from one benchmark report (`docs/headline.json`).

`smc-pin bench` writes `headline.json` beside `bench.json`: every number the README states
about results (tracking errors, ratios, timings with their spread, the table `smc-pin paper`
prints) and every condition it quotes next to them (payloads, rates, run counts), each under a
key with the exact text the README shows. `tests/test_headline.py` checks the README against
this file, this file against `bench.json`, and reruns the runs behind the figures, each within
a margin in the direction that would make the README's claim wrong (`Figure.better`).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from smc_pin.benchmarks.quality import (
    ARM_CLASSIC_SIZED_KG,
    PAPER_CLASSIC_SIZED_KG,
    PAPER_LOAD_PER_KG,
)

__all__ = [
    "ARMS_CASES",
    "AUTO_ARMS",
    "GUARD_MARGIN",
    "PAPER_CASE",
    "RATIO_FLOOR",
    "Figure",
    "fmt3",
    "headline",
    "quality_row",
]

PAPER_CASE = "su_leung_2link, paper trajectory"
ARMS_CASES = (
    "ur5, joint sinusoids",
    "panda, joint sinusoids",
    "ur5, Cartesian circle (pose)",
    "panda, Cartesian circle (pose)",
)
SMC, CLASSIC, CT, SL, TCT = (
    "SMC bound estimation",
    "classic SMC",
    "computed torque",
    "Slotine-Li adaptive",
    "task computed torque",
)
RATIO_FLOOR = {"deg": 0.001, "mm": 0.01}
"""Below these RMS values [deg, mm] all laws sit at the integrator's level; ratios are split."""

GUARD_MARGIN = 1.5
"""A rerun may be this factor worse than the documented figure before a test fails."""

AUTO_ARMS = ("ur5", "panda", "xarm7", "z1")


@dataclass(frozen=True)
class Figure:
    """One number of the README.

    Attributes:
        value: the number (in the unit the README uses); None for text (the machine, a table).
        text: exactly what the README shows.
        better: "lower" or "higher" if a rerun is guarded (a rerun fails when it is worse than
            `value` by more than `GUARD_MARGIN` in that direction); None for conditions
            (inputs quoted beside the results) and timings (benchmark targets, never tests).
        what: where the number comes from.
        source: for a quality figure, the row of `bench.json` it is (`case`, `payload_kg`,
            `friction`, `controller`, `field`): the tests rerun that row.
    """

    value: float | None
    text: str
    better: str | None
    what: str
    source: dict[str, Any] | None = None


def fmt3(x: float) -> str:
    """Three significant digits as the benchmark table prints them (`1198` -> `1200`)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "diverged"
    if 1e3 <= abs(x) < 1e6:
        digits = 2 - math.floor(math.log10(abs(x)))
        return str(int(round(x, digits)))
    return f"{x:.3g}"


def _sig2_int(x: float) -> str:
    """Two significant digits, written as an integer (`52327.1` -> `52000`)."""
    return str(int(float(f"{x:.2g}")))


def quality_row(
    rows: Iterable[Mapping[str, Any]], case: str, payload: float, friction: bool, controller: str
) -> Mapping[str, Any]:
    """The row of `bench.json`'s quality table for this case, payload, friction and controller."""
    for r in rows:
        if (r["case"], r["payload_kg"], r["friction"], r["controller"]) == (
            case,
            payload,
            friction,
            controller,
        ):
            return r
    raise KeyError(f"no quality row {case!r}, {payload} kg, friction {friction}, {controller!r}")


def _timing(rows: Iterable[Mapping[str, Any]], robot: str, operation: str) -> Mapping[str, Any]:
    for r in rows:
        if r["robot"] == robot and r["operation"] == operation:
            return r
    raise KeyError(f"no timing row {robot!r} {operation!r}")


def headline(report: Mapping[str, Any]) -> dict[str, Any]:
    """The README's figures from a `run_bench` report (as written to `bench.json`).

    Figures whose runs a report lacks (a `--quick` run has no paper runs or full cases) are
    left out. Returns a JSON-friendly dict: `machine`, `figures` (key -> `Figure` fields in the
    order the README quotes them), `details` (the per-robot values behind the aggregates).
    """
    figures: dict[str, Figure] = {}
    details: dict[str, Any] = {}

    def add(key: str, value: float | None, text: str, better: str | None, what: str) -> None:
        figures[key] = Figure(None if value is None else float(value), text, better, what)

    def cond(key: str, value: float, what: str) -> None:
        add(key, value, f"{value:g}", None, what)

    add("machine", None, report["machine"], None, "the machine of the run")
    rows = report["quality"]
    timing = report["timing"]
    cores = float(report.get("cores") or 0)
    paper = report.get("paper")
    if paper is not None:
        walls = paper["wall_s"]
        add(
            "paper_wall_median_s",
            statistics.median(walls),
            f"{statistics.median(walls):.1f}",
            None,
            "smc-pin paper: median wall time [s]",
        )
        add("paper_wall_min_s", min(walls), f"{min(walls):.1f}", None, "fastest run [s]")
        add("paper_wall_max_s", max(walls), f"{max(walls):.1f}", None, "slowest run [s]")
        cond("paper_runs", len(walls), "runs of smc-pin paper timed")
        cond("cores", cores, "cores of the machine")
        conditions = report.get("conditions")
        if conditions:
            before, after = conditions["load_before"][0], (conditions["load_after"] or [None])[0]
            add("load_before", before, f"{before:.2f}", None, "1-minute load average at the start")
            if after is not None:
                add("load_after", after, f"{after:.2f}", None, "1-minute load average at the end")
        add("paper_table", None, paper["table"], None, "the table smc-pin paper prints")
        metrics = paper["metrics"]
        details["paper_metrics"] = metrics
        for j in range(2):
            ratio = (
                metrics["nominal"]["torque_variation_per_s"][j]
                / metrics["boundary"]["torque_variation_per_s"][j]
            )
            add(
                f"paper_tv_ratio_joint{j + 1}",
                ratio,
                _sig2_int(ratio),
                "higher",
                f"TV(u) nominal ÷ boundary, joint {j + 1}",
            )
        mb = paper["html_bytes"] / 1e6
        add("paper_html_mb", mb, f"{mb:.1f}", None, "size of paper.html [MB]")
    auto = report.get("auto_rms_deg")
    if auto is not None:
        details["auto_rms_deg"] = auto
        cond("auto_target_deg", 0.5, "the auto gains' target, worst joint RMS [deg]")
        cond("auto_payload_kg", 2.0, "unknown payload of the auto runs [kg]")
        cond("control_khz", 1.0, "control rate [kHz]")
        worst = max(max(v) for v in auto.values())
        add(
            "auto_worst_rms_deg",
            worst,
            fmt3(worst),
            "lower",
            "JointSMC.auto, 7 s runs, worst joint RMS after 3 s over ur5, panda, xarm7, z1",
        )
    track = report.get("track_panda_pose")
    if track is not None:
        for key in ("position_rms_mm", "orientation_rms_deg"):
            add(
                f"track_{key}",
                track[key],
                fmt3(track[key]),
                "lower",
                f"smc-pin track --robot panda --space cartesian --mode pose --payload 1: {key}",
            )
    figures.update(_quality_figures(rows, report.get("quick", False)))
    ops = {
        "joint": "JointSMC step (base)",
        "auto": "JointSMC.auto step",
        "cart": "CartesianSMC.auto step (pose)",
    }
    for tag, op in ops.items():
        try:
            row = _timing(timing, "panda", op)
        except KeyError:
            continue
        add(
            f"panda_{tag}_median_us",
            row["median_us"],
            f"{row['median_us']:.1f}",
            None,
            f"panda {op}: median [µs]",
        )
        add(
            f"panda_{tag}_p99_us",
            row["p99_us"],
            f"{row['p99_us']:.1f}",
            None,
            f"panda {op}: 99th percentile [µs]",
        )
        add(
            f"panda_{tag}_ratio",
            row["ratio"],
            f"{row['ratio']:.2f}",
            None,
            f"panda {op} ÷ 3 x computeJointTorqueRegressor",
        )
    rtf = report.get("simulator_real_time_factor_runs")
    if rtf:
        med = statistics.median(rtf)
        add("rtf_median", med, f"{med:.2f}", None, "simulator real-time factor, median run")
        add("rtf_min", min(rtf), f"{min(rtf):.2f}", None, "slowest run")
        add("rtf_max", max(rtf), f"{max(rtf):.2f}", None, "fastest run")
        cond("rtf_runs", len(rtf), "runs of the real-time factor")
        plant_dt = report.get("simulator_plant_dt", 1e-4)  # reports before the chosen step
        cond("plant_khz", round(1e-3 / plant_dt, 6), "plant integration rate [kHz]")
    targets = report["targets"]
    cond("targets_met", sum(1 for t in targets if t["met"]), "timing targets met")
    cond("targets_total", len(targets), "timing targets")
    missed = [t for t in targets if not t["met"]]
    add(
        "targets_missed",
        None,
        "; ".join(f"{t['target']}: {t['measured']}" for t in missed) or "none",
        None,
        "the timing targets missed, with what was measured",
    )
    return {
        "machine": report["machine"],
        "figures": {key: asdict(fig) for key, fig in figures.items()},
        "details": details,
    }


def _quality_figures(rows: list[Mapping[str, Any]], quick: bool) -> dict[str, Figure]:
    """The benchmark bullets of the README: wins, the rest, torque and energy."""
    out: dict[str, Figure] = {}
    if quick:
        return out
    cases = {r["case"] for r in rows}
    if not {PAPER_CASE, *ARMS_CASES} <= cases:
        return out

    def rms(case: str, kg: float, friction: bool, ctrl: str) -> float:
        return float(quality_row(rows, case, kg, friction, ctrl)["rms"])

    def fig(key: str, value: float, better: str | None, what: str) -> None:
        out[key] = Figure(value, fmt3(value), better, what)

    def row(
        key: str,
        case: str,
        kg: float,
        friction: bool,
        ctrl: str,
        better: str | None,
        field: str = "rms",
    ) -> None:
        value = float(quality_row(rows, case, kg, friction, ctrl)[field])
        what = f"{case}, {kg:g} kg, friction {friction}, {ctrl}: {field}"
        source = {
            "case": case,
            "payload_kg": kg,
            "friction": friction,
            "controller": ctrl,
            "field": field,
        }
        out[key] = Figure(value, fmt3(value), better, what, source)

    def cond(key: str, value: float, what: str) -> None:
        out[key] = Figure(value, f"{value:g}", None, what)

    # every case with a payload or friction: does bound estimation beat computed torque?
    groups = {(r["case"], r["payload_kg"], r["friction"]) for r in rows}
    hard = [g for g in groups if g[1] > 0 or g[2]]
    wins = 0
    for case, kg, friction in hard:
        ct = TCT if "Cartesian" in case else CT
        wins += rms(case, kg, friction, SMC) < rms(case, kg, friction, ct)
    cond("ct_wins", wins, "cases with payload or friction where SMC beats computed torque")
    cond("ct_cases", len(hard), "cases with payload or friction")
    top = 3.0
    cond("paper_load_kg", PAPER_LOAD_PER_KG * top, "the paper arm's largest load [kg]")
    for key, ctrl in (("smc", SMC), ("classic", CLASSIC), ("sl", SL), ("ct", CT)):
        row(
            f"paper_load_{key}_rms_deg",
            PAPER_CASE,
            top,
            False,
            ctrl,
            "lower" if ctrl == SMC else "higher",
        )
    cond("paper_classic_sized_kg", PAPER_CLASSIC_SIZED_KG, "paper arm classic SMC sized for [kg]")
    cond("arm_payload_kg", top, "the arms' largest payload [kg]")
    panda, ur5c = "panda, joint sinusoids", "ur5, Cartesian circle (pose)"
    row("panda_3kg_ct_rms_deg", panda, top, False, CT, "higher")
    row("panda_3kg_fric_ct_rms_deg", panda, top, True, CT, "higher")
    row("panda_3kg_smc_rms_deg", panda, top, False, SMC, "lower")
    row("panda_3kg_fric_smc_rms_deg", panda, top, True, SMC, "lower")
    row("ur5_cart_3kg_tct_rms_mm", ur5c, top, False, TCT, "higher")
    row("ur5_cart_3kg_smc_rms_mm", ur5c, top, False, SMC, "lower")
    # the rest: bound estimation against the better of classic SMC and Slotine-Li on the arms
    cond("arm_classic_sized_kg", ARM_CLASSIC_SIZED_KG, "the arms' classic SMC sized for [kg]")
    above: list[float] = []
    below: list[float] = []
    for case, kg, friction in groups:
        if case == PAPER_CASE:
            continue
        others = [
            r
            for r in rows
            if (r["case"], r["payload_kg"], r["friction"]) == (case, kg, friction)
            and r["controller"] in (CLASSIC, SL)
        ]
        best = min(float(r["rms"]) for r in others)
        ratio = rms(case, kg, friction, SMC) / best
        (above if best >= RATIO_FLOOR[others[0]["unit"]] else below).append(ratio)
    fig("ratio_min", min(above), None, "SMC ÷ better of classic and Slotine-Li, min above floor")
    fig("ratio_max_above", max(above), None, "the same, max where the better one is above floor")
    cond("floor_deg", RATIO_FLOOR["deg"], "floor [deg]")
    cond("floor_mm", RATIO_FLOOR["mm"], "floor [mm]")
    fig("ratio_max_below", max(below), None, "the same, max below the floor")
    cond("example_payload_kg", 1.0, "the example's payload [kg]")
    row("panda_1kg_smc_rms_deg", panda, 1.0, False, SMC, "lower")
    row("panda_1kg_sl_rms_deg", panda, 1.0, False, SL, None)
    # control effort on the paper arm with the largest load
    row("paper_load_smc_peak_nm", PAPER_CASE, top, False, SMC, "lower", "peak_torque")
    row("paper_load_smc_energy_j", PAPER_CASE, top, False, SMC, "lower", "energy")
    row("paper_load_classic_peak_nm", PAPER_CASE, top, False, CLASSIC, None, "peak_torque")
    row("paper_load_classic_energy_j", PAPER_CASE, top, False, CLASSIC, None, "energy")
    return out
