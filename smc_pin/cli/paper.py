"""`smc-pin paper`: reproduce Sec. V of the paper (metrics.json, figures, a table)."""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from tqdm import tqdm

from smc_pin.cli.viewer import add_viewer_arguments, show_run
from smc_pin.plots import paper_figures
from smc_pin.robot import load_robot
from smc_pin.simulation import SimulationResult
from smc_pin.simulation.paper import (
    PAPER_CASES,
    PAPER_DURATION,
    PAPER_REGRESSORS,
    paper_metrics,
    run_paper_case,
)

__all__ = ["add_parser", "format_table", "run"]

_CHOICES = {
    "nominal": ["nominal"],
    "load": ["load"],
    "boundary": ["boundary"],
    "robust": ["robust", "plain_friction"],
    "all": list(PAPER_CASES),
}


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `paper`."""
    parser = subparsers.add_parser(
        "paper",
        help="reproduce the paper's Sec. V (two-link arm): metrics.json, figures, table",
        description=(
            "Reproduce Sec. V of Su & Leung (1993) on su_leung_2link: 10 s, control and "
            "integration step 1e-4 s, the paper's gains and initial conditions."
        ),
    )
    parser.add_argument("--case", choices=sorted(_CHOICES), default="all")
    parser.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder")
    parser.add_argument("--regressor", choices=PAPER_REGRESSORS, default="paper")
    parser.add_argument(
        "--duration", type=float, default=PAPER_DURATION, help="simulated time [s] (paper: 10)"
    )
    parser.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="cases run in parallel"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_viewer_arguments(parser, "paper.html")
    parser.set_defaults(func=run)


def _simulate_one(args: tuple[str, str, float, Path]) -> tuple[str, SimulationResult]:
    """Simulate one case and save its `.npz` (in a worker process)."""
    name, regressor, duration, out = args
    result = run_paper_case(name, regressor, duration=duration)
    result.save(out / f"{name}.npz")
    return name, result


def _draw(names: tuple[str, ...], out: Path) -> list[Path]:
    """The paper's figures of these cases, from their saved `.npz` (in a worker process)."""
    return paper_figures({name: SimulationResult.load(out / f"{name}.npz") for name in names}, out)


def format_table(metrics: dict[str, dict[str, Any]]) -> str:
    """A plain-text table of the metrics of each case."""

    def fmt(values: list[float], digits: int) -> str:
        return " ".join(f"{v:.{digits}g}" for v in values)

    header = f"{'case':<15} {'t_conv 1° [s]':>13}  {'RMS t≥5s [°]':<20} {'max|u| [N·m]':<16} "
    header += "TV(u) [N·m/s]"
    lines = [header, "-" * len(header)]
    for name, m in metrics.items():
        t_conv = m["t_converge_1deg"]
        lines.append(
            f"{name:<15} {('never' if t_conv is None else f'{t_conv:.3f}'):>13}  "
            f"{fmt(m['rms_deg_after_5s'], 3):<20} {fmt(m['max_abs_torque'], 4):<16} "
            f"{fmt(m['torque_variation_per_s'], 3)}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the chosen cases, write `metrics.json`, `<case>.npz` and the figures, print a table."""
    names = _CHOICES[args.case]
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    work = [(name, args.regressor, float(args.duration), out) for name in names]
    results: dict[str, SimulationResult] = {}
    figures: list[Path] = []
    bar = tqdm(total=len(work), desc="paper cases", unit="case", disable=args.quiet)
    jobs = max(1, min(int(args.jobs), len(work)))
    # figures are tasks of their own, queued as each case ends: the workers stay busy until
    # the last figure (a case's run and its figures in one task left one worker idle)
    drawings = [(name,) for name in names] + [("robust", "plain_friction")]
    shown = "nominal" if "nominal" in names else names[0]
    html_path = out / "paper.html"
    html: Path | None = None
    # the animation is written here, while the workers run the other cases and the figures
    # (not in a worker: meshcat's server and zmq do not survive a fork of a threaded process)
    html_only = argparse.Namespace(**dict(vars(args), viewer=False))
    try:
        if jobs == 1:
            for item in work:
                name, result = _simulate_one(item)
                results[name] = result
                bar.update(1)
            for group in drawings:
                if set(group) <= set(results):
                    figures += _draw(group, out)
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                pending = [pool.submit(_simulate_one, item) for item in work]
                drawn = []
                for done in as_completed(pending):
                    name, result = done.result()
                    results[name] = result
                    bar.update(1)
                    for group in drawings:
                        if name in group and set(group) <= set(results):
                            drawn.append(pool.submit(_draw, group, out))
                    if name == shown:
                        html = show_run(html_only, load_robot("su_leung_2link"), result, html_path)
                for future in drawn:
                    figures += future.result()
    finally:
        bar.close()
    results = {name: results[name] for name in names}  # in the order of the cases
    t_after = min(5.0, 0.5 * float(args.duration))  # shorter runs (CI) use their second half
    metrics = {name: paper_metrics(results[name], t_after) for name in names}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    viewer_args = argparse.Namespace(**dict(vars(args), no_html=args.no_html or html is not None))
    written = show_run(viewer_args, load_robot("su_leung_2link"), results[shown], html_path)
    html = written if html is None else html
    print(format_table(metrics))
    print(
        f"\nwrote {out / 'metrics.json'}, {len(results)} .npz and {len(figures)} figures to {out}/ "
        f"in {time.perf_counter() - start:.1f} s (regressor: {args.regressor})"
    )
    if html is not None:
        print(f"animation of the {shown!r} case: {html}")
    return 0
