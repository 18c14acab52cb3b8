"""The paper's Sec. V arm: the discontinuous law and the boundary layer, with figures.

Run `python examples/paper_arm.py [--short] [--out DIR]`; `--short` simulates 2 s (for CI).
"""

import argparse
from pathlib import Path

from smc_pin import load_robot
from smc_pin.plots import paper_figures
from smc_pin.simulation.paper import paper_metrics, run_paper_case
from smc_pin.viz import play_live, write_html

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--short", action="store_true", help="2 s instead of the paper's 10 s")
parser.add_argument("--out", type=Path, default=Path("out/examples/paper_arm"))
parser.add_argument("--viewer", action="store_true", help="play the nominal case in meshcat")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

duration = 2.0 if args.short else 10.0
results = {case: run_paper_case(case, duration=duration) for case in ("nominal", "boundary")}
for case, result in results.items():
    m = paper_metrics(result, t_after=min(5.0, duration / 2))
    print(
        f"{case:>9}: t_converge_1deg = {m['t_converge_1deg']} s, "
        f"torque variation = {[round(x, 1) for x in m['torque_variation_per_s']]} N·m/s"
    )
figures = paper_figures(results, args.out)
html = write_html(load_robot("su_leung_2link"), results["nominal"], args.out / "paper_arm.html")
print(f"wrote {len(figures)} figures and {html.name} to {args.out}/")
if args.viewer:
    play_live(load_robot("su_leung_2link"), results["boundary"])
