"""`run_bench`: both benchmarks, written as JSON, a markdown report and figures."""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from smc_pin._version import __version__
from smc_pin.benchmarks.conditions import RunConditions, check_quiet, cpu_model
from smc_pin.benchmarks.headline import AUTO_ARMS, fmt3, headline
from smc_pin.benchmarks.quality import CONTROLLER_GAINS, QualityRow, run_quality
from smc_pin.benchmarks.speed import (
    AccuracyRow,
    SpeedRow,
    ThroughputRow,
    campaign_throughput,
    simulate_profile,
    simulate_speed,
    speed_targets,
    step_accuracy,
)
from smc_pin.benchmarks.timing import (
    TimingRow,
    paper_command_runs,
    serial_chain,
    simulator_plant_dt,
    simulator_real_time_factor,
    time_robot,
    timing_targets,
)
from smc_pin.robot import load_robot
from smc_pin.simulation import SimulationResult
from smc_pin.simulation.tracking import run_cartesian_tracking, run_joint_tracking

__all__ = ["machine_description", "run_bench", "write_headline"]

ARMS = ("ur5", "panda", "xarm7", "z1")
CHAINS = (2, 4, 8, 16, 30)


def machine_description() -> str:
    """CPU model, core count, Python and numpy versions."""
    cpu = cpu_model()
    import pinocchio as pin

    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, pinocchio {pin.__version__}"
    )


def run_bench(
    out_dir: str | Path,
    quick: bool = False,
    log: Callable[[str], None] = print,
    baseline: str | Path | None = None,
    require_quiet: bool = False,
) -> dict[str, Any]:
    """Run the quality and timing benchmarks; write `bench.json`, `benchmarks.md`, figures.

    Also writes `headline.json`, the README's figures (`smc_pin.benchmarks.headline`); a full
    run adds the runs behind the README's other figures: `smc-pin paper` three times (wall
    times, its table, the size of its HTML), `JointSMC.auto` on four arms with 2 kg and
    `CartesianSMC.auto` on Panda with 1 kg (what `smc-pin track` runs).

    Args:
        out_dir: the folder to write to (`docs` regenerates docs/benchmarks.md).
        quick: a short smoke run (CI).
        log: progress messages.
        baseline: a source tree of another commit (e.g. a `git worktree` of it): the campaign
            throughput is measured there too, side by side (full runs only).
        require_quiet: refuse to start on a loaded machine, and to write `headline.json`
            after a run the load disturbed (`check_quiet`); the report records the
            conditions (`RunConditions`) either way.

    Raises:
        ConfigurationError: with `require_quiet`, when the machine is loaded at the start
            (nothing is run); when it was loaded at the end, `bench.json` and
            `benchmarks.md` are written first (their conditions say so), `headline.json`
            is not.
    """
    out = Path(out_dir)
    conditions = RunConditions.now()
    if require_quiet:
        check_quiet(conditions, f"smc-pin bench --out {out}")
    (out / "img").mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows, kept = run_quality(quick, progress=lambda msg: log(f"quality: {msg}"))
    repeats = 200 if quick else 2000
    timing: list[TimingRow] = []
    for name in ARMS[:1] if quick else ARMS:
        log(f"timing: {name}")
        timing += time_robot(load_robot(name, load_geometry=False), repeats)
    for n in CHAINS[:2] if quick else CHAINS:
        log(f"timing: chain of {n}")
        timing += time_robot(serial_chain(n), repeats)
    log("timing: simulator real-time factor")
    rtf = simulator_real_time_factor(0.5 if quick else 2.0, runs=2 if quick else 5)
    speed = _speed_runs(quick, log, baseline)
    paper: dict[str, Any] | None = None
    if not quick:
        log("timing: smc-pin paper, 3 runs")
        runs = paper_command_runs(3)
        paper = runs._asdict()
    report: dict[str, Any] = {
        "version": __version__,
        "quick": quick,
        "machine": machine_description(),
        "cores": os.cpu_count(),
        "quality": [r.as_dict() for r in rows],
        "timing": [t.as_dict() for t in timing],
        "simulator_real_time_factor": statistics.median(rtf),
        "simulator_real_time_factor_runs": rtf,
        "simulator_plant_dt": simulator_plant_dt(),
        "paper_all_wall_s": None if paper is None else statistics.median(paper["wall_s"]),
        "paper": paper,
        "targets": [],
        "gains": CONTROLLER_GAINS,
    }
    if not quick:
        report.update(_readme_runs(log))
    report["targets"] = timing_targets(timing, report["paper_all_wall_s"])
    report.update(speed)
    report["speed_targets"] = speed_targets(
        [SpeedRow(**r) for r in speed["speed"]],
        [AccuracyRow(**r) for r in speed["step_accuracy"]],
        [ThroughputRow(**r) for r in speed["campaign_throughput"]],
        report["paper_all_wall_s"],
    )
    report["elapsed_s"] = time.perf_counter() - start
    conditions = conditions.finished()
    report["conditions"] = conditions.as_dict()
    (out / "bench.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    figures = _figures(rows, timing, kept, out / "img")
    (out / "benchmarks.md").write_text(
        _markdown(report, rows, timing, figures, out), encoding="utf-8"
    )
    if require_quiet:
        check_quiet(conditions, f"headline.json from this run ({out / 'bench.json'})")
    write_headline(report, out)
    return report


def _speed_runs(
    quick: bool, log: Callable[[str], None], baseline: str | Path | None
) -> dict[str, Any]:
    """The rows of `smc_pin.benchmarks.speed`, JSON-friendly."""
    log("speed: simulate and MujocoPlant against their bare loops")
    duration, rounds = (0.5, 1) if quick else (4.0, 3)
    rows = [simulate_speed("ur5", engine, duration, rounds) for engine in ("pinocchio", "mujoco")]
    log("speed: the chosen plant step against RK4 at 10 kHz")
    if quick:
        accuracy = step_accuracy(("ur5",), ("pinocchio",), ("exact",), 1.0, 1.0)
    else:
        accuracy = step_accuracy()
    log("speed: a profile of simulate")
    profile = simulate_profile(duration=0.5 if quick else 2.0)
    throughput = []
    if not quick:
        log("speed: campaign episodes per core-second, campaigns/scaling.toml")
        spec = Path(__file__).resolve().parents[2] / "campaigns" / "scaling.toml"
        throughput = campaign_throughput(spec, baseline, rounds=1, label="commit before")
    return {
        "speed": [r._asdict() for r in rows],
        "step_accuracy": [r._asdict() for r in accuracy],
        "simulate_profile": [r._asdict() for r in profile],
        "campaign_throughput": [r._asdict() for r in throughput],
    }


def _conditions_text(report: dict[str, Any]) -> str:
    """The run's load, for benchmarks.md (reports before conditions were kept say so)."""
    c = report.get("conditions")
    if not c:
        return "Load average not recorded (a run before the conditions were kept)."
    cond = RunConditions.from_dict(c)
    quiet = cond.quiet_before and cond.quiet_after
    return f"Conditions: {cond.describe()} ({'quiet' if quiet else 'loaded: timings are noisy'})."


def write_headline(report: dict[str, Any], out_dir: str | Path) -> Path:
    """Write `headline.json` (the README's figures, `headline(report)`) into `out_dir`."""
    path = Path(out_dir) / "headline.json"
    text = json.dumps(headline(report), indent=2, ensure_ascii=False) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def _readme_runs(log: Callable[[str], None]) -> dict[str, Any]:
    """The runs behind the README's `JointSMC.auto` and `smc-pin track` sentences."""
    auto = {}
    for name in AUTO_ARMS:
        log(f"readme: JointSMC.auto on {name}, 2 kg")
        run = run_joint_tracking(load_robot(name, load_geometry=False), payload_kg=2.0)
        auto[name] = [math.degrees(x) for x in run.metrics.rms_error]
    log("readme: CartesianSMC.auto on panda, pose circle, 1 kg")
    cart = run_cartesian_tracking(load_robot("panda", load_geometry=False), payload_kg=1.0)
    track = {
        "position_rms_mm": 1e3 * cart.metrics.position_rms,
        "orientation_rms_deg": math.degrees(cart.metrics.orientation_rms),
        "joint_drift_rad": cart.joint_drift,
    }
    return {"auto_rms_deg": auto, "track_panda_pose": track}


def _figures(
    rows: list[QualityRow],
    timing: list[TimingRow],
    kept: dict[str, SimulationResult],
    folder: Path,
) -> list[Path]:
    written = []
    chains = [t for t in timing if t.robot.startswith("chain")]
    if chains:
        fig = Figure(figsize=(6.4, 4.0), layout="constrained")
        ax = fig.add_subplot()
        for op in (
            "3 x computeJointTorqueRegressor",
            "JointSMC.auto step",
            "CartesianSMC.auto step (pose)",
            "aba",
        ):
            pts = sorted((t.nv, t.median_us) for t in chains if t.operation == op)
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=op)
        ax.set(
            xlabel="joints", ylabel="median time per call [µs]", title="cost vs number of joints"
        )
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        written.append(folder / "bench_timing_chains.png")
        fig.savefig(written[-1], dpi=110)
    cases = sorted({key.split("/")[0] for key in kept})
    for case in cases:
        fig = Figure(figsize=(6.4, 3.6), layout="constrained")
        ax = fig.add_subplot()
        for key, result in kept.items():
            if not key.startswith(case + "/"):
                continue
            if result.x_error.shape[1]:
                err = 1e3 * np.linalg.norm(result.x_error[:, :3], axis=1)
                ylabel = "position error [mm]"
            else:
                err = np.degrees(np.max(np.abs(result.q_error), axis=1))
                ylabel = "worst joint error [deg]"
            ax.plot(result.t, err, lw=0.8, label=key.split("/", 1)[1])
        ax.set(xlabel="t [s]", ylabel=ylabel, title=case, yscale="log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        slug = "".join(c if c.isalnum() else "_" for c in case).strip("_")
        written.append(folder / f"bench_{slug}.png")
        fig.savefig(written[-1], dpi=110)
    return written


def _markdown(
    report: dict[str, Any],
    rows: list[QualityRow],
    timing: list[TimingRow],
    figures: list[Path],
    out: Path,
) -> str:
    lines = [
        "# Benchmarks",
        "",
        "Regenerated by `smc-pin bench --out docs` "
        + ("(this is a `--quick` run)." if report["quick"] else "(full run)."),
        f"Machine: {report['machine']}. Total time {report['elapsed_s']:.0f} s. "
        + _conditions_text(report),
        "",
        "## Quality",
        "",
        "Each controller on the same plant: an unknown payload (0, 1, 3 kg; on the paper arm "
        "0.5 kg per benchmark kg at the tip of link 2) and, in the `friction` rows, viscous and "
        "Coulomb joint friction (paper arm 3 N·m·s/rad and 2 N·m; arms 1 N·m·s/rad and 0.5 N·m). "
        "Control at 1 kHz, plant RK4 at 10 kHz (the paper arm: 1e-4 s, the paper's step, in full "
        "runs). RMS and max after the transient (joint: worst "
        "joint; Cartesian: position), chattering = total variation of u per second summed over "
        "joints, energy = ∫ abs(u·v) dt.",
        "",
        "| case | payload [kg] | friction | controller | RMS | max | peak abs(u) [N·m] "
        "| chattering [N·m/s] | energy [J] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r.case} | {r.payload_kg:g} | {'yes' if r.friction else 'no'} | {r.controller} | "
            f"{fmt3(r.rms)} {r.unit} | {fmt3(r.max)} {r.unit} | {fmt3(r.peak_torque)} | "
            f"{fmt3(r.chattering)} | {fmt3(r.energy)} |"
        )
    lines += ["", "Gains:", ""]
    lines += [f"- **{name}**: {text}" for name, text in report["gains"].items()]
    lines += [
        "",
        "## Timing",
        "",
        "Per call, in one process, in 20 interleaved rounds; ratio = step ÷ three "
        "`computeJointTorqueRegressor` calls (the polarization's count, the reference of the "
        "targets), the median over the rounds of the ratio of the two medians in each round "
        "(a slow spell of the shared machine then cancels); the step itself makes two "
        "(docs/regressor.md), timed as "
        "`2 x computeJointTorqueRegressor`. Steps include input checks. The arithmetic of a "
        "step is compiled (numba, `smc_pin/_jit.py`); the rest is Pinocchio and the Python "
        "calls between.",
        "",
        "Targets:",
        "",
        "| target | measured | met |",
        "| --- | --- | --- |",
    ]
    lines += [
        f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'no'} |"
        for t in report["targets"]
    ]
    lines += [
        "",
        "| robot | nv | operation | median [µs] | p99 [µs] | ratio |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for t in timing:
        lines.append(
            f"| {t.robot} | {t.nv} | {t.operation} | {t.median_us:.1f} | {t.p99_us:.1f} "
            f"| {t.ratio:.2f} |"
        )
    rtf = report["simulator_real_time_factor_runs"]
    plant_khz = 1e-3 / report["simulator_plant_dt"]
    lines += [
        "",
        f"Simulator real-time factor (ur5, JointSMC.auto, 1 kHz control, the default plant: "
        f"RK4, its step chosen from the tolerance, {plant_khz:g} kHz here): "
        f"{statistics.median(rtf):.2f} (median of {len(rtf)} runs, "
        f"{min(rtf):.2f}–{max(rtf):.2f}).",
    ]
    if report["paper"] is not None:
        walls = report["paper"]["wall_s"]
        lines.append(
            "`smc-pin paper` (all cases, with the HTML) wall time: "
            f"{statistics.median(walls):.1f} s (median of {len(walls)} runs in fresh processes, "
            f"{min(walls):.1f}–{max(walls):.1f} s)."
        )
    lines += _speed_markdown(report)
    lines += ["", "## Figures", ""]
    lines += [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in figures]
    return "\n".join(lines) + "\n"


def _speed_markdown(report: dict[str, Any]) -> list[str]:
    """The speed section: targets, bare loops, the chosen step, the profile, throughput."""
    lines = [
        "",
        "## Speed: simulate, the plants, campaigns",
        "",
        "`smc_pin.benchmarks.speed`. Ratios in one process, interleaved rounds, best round each "
        "(the machine may be shared with other work: absolute times are noisy, ratios less so). "
        "Scenario: the joint scenario of `smc-pin validate` on ur5 (sinusoids of 0.4 rad at "
        "0.25 Hz from a 0.1 rad error, an unknown 2 kg past the last joint), `JointSMC.auto`, "
        "1 kHz control. The bare loops are written in the benchmark with the same controller: "
        "RK4 at 10 kHz on `pin.aba` in plain numpy; `mj_step(model, data, nstep=10)` at a "
        "1e-4 s timestep. `simulate` and `MujocoPlant` run their defaults: the plant's step "
        "chosen from an error tolerance per period (`smc_pin.plants.DEFAULT_TOLERANCE`) by step "
        "doubling on the first periods, rechecked every 100.",
        "",
        "| target | measured | met |",
        "| --- | --- | --- |",
    ]
    lines += [
        f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'no'} |"
        for t in report["speed_targets"]
    ]
    lines += [
        "",
        "| engine | simulated [s] | simulate [s] | bare loop [s] | speed-up | plant step [s] "
        "| RMS simulate [deg] | RMS bare loop [deg] | RMS difference |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in report["speed"]:
        lines.append(
            f"| {r['engine']} | {r['duration']:g} | {r['simulate_s']:.2f} | {r['loop_s']:.2f} | "
            f"{r['speedup']:.2f}x | {r['plant_dt']:g} | {r['rms_simulate_deg']:.5f} | "
            f"{r['rms_loop_deg']:.5f} | {100 * r['rms_rel']:+.4f} % |"
        )
    lines += [
        "",
        "The chosen step against RK4 at 10 kHz (worst-joint RMS over the second half; every "
        "arm of `smc-pin validate`, the SMC with bound estimation, 6 s; the paper arm's "
        "discontinuous law (8)–(10) with the paper's gains, sampled at 1 kHz, 10 s; at the "
        "paper's own 1e-4 s control period the chosen step is the period, as before):",
        "",
        "| case | chosen step [s] | RMS 10 kHz [deg] | RMS chosen [deg] | difference |",
        "| --- | --- | --- | --- | --- |",
    ]
    for a in report["step_accuracy"]:
        lines.append(
            f"| {a['case']} | {a['plant_dt']:g} | {a['rms_fixed_deg']:.5f} | "
            f"{a['rms_chosen_deg']:.5f} | {100 * a['rms_rel']:+.4f} % |"
        )
    lines += [
        "",
        "Profile of `simulate` (cProfile, own time per function; `pin.aba` and the other "
        "Pinocchio calls are counted in their caller's own time; the profiler inflates every "
        "time alike):",
        "",
        "| plant | function | calls per period | µs per period | share |",
        "| --- | --- | --- | --- | --- |",
    ]
    for p in report["simulate_profile"]:
        lines.append(
            f"| {p['plant']} | `{p['function']}` | {p['calls']:.1f} | {p['us_per_period']:.1f} "
            f"| {100 * p['share']:.1f} % |"
        )
    if report["campaign_throughput"]:
        lines += [
            "",
            "Campaign throughput, `campaigns/scaling.toml` (100 episodes of 1 s, panda, the "
            "Pinocchio and MuJoCo plants), each tree in a fresh process running every episode "
            "one after the other (CPU time of that process; the first episode, which loads "
            "the robot and the compiled kernels, not counted):",
            "",
            "| tree | episodes | CPU [s] | episodes per core-second | mean RMS [deg] |",
            "| --- | --- | --- | --- | --- |",
        ]
        for c in report["campaign_throughput"]:
            lines.append(
                f"| {c['source']} | {c['episodes']} | {c['cpu_s']:.1f} | "
                f"{c['episodes_per_core_s']:.2f} | {c['mean_rms_deg']:.4f} |"
            )
    return lines
