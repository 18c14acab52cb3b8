"""The target of `JointSMC.auto` on ur5, panda, xarm7 and z1, measured.

Per-joint sinusoids of 0.4 rad at 0.25 Hz from a 0.1 rad initial error, an unknown 2 kg payload
5 cm past the last joint in the plant only, control at 1 kHz, plant at 10 kHz (RK4): the RMS error
after 3 s must be at most 0.5° on every joint. Writes `auto_targets.json`.

Run `python examples/auto_targets.py [--short] [--out DIR] [--robots ur5 panda ...]`.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from smc_pin import load_robot
from smc_pin.simulation.tracking import run_joint_tracking

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--short", action="store_true", help="2 s runs, metrics after 1 s")
parser.add_argument("--out", type=Path, default=Path("out/examples/auto_targets"))
parser.add_argument("--robots", nargs="+", default=["ur5", "panda", "xarm7", "z1"])
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)
duration, t_after = (2.0, 1.0) if args.short else (7.0, 3.0)

table = {}
for name in args.robots:
    run = run_joint_tracking(
        load_robot(name, load_geometry=False), duration=duration, t_after=t_after
    )
    rms = np.degrees(run.metrics.rms_error)
    table[name] = {
        "rms_deg_after": rms.tolist(),
        "max_deg_after": np.degrees(run.metrics.max_error).tolist(),
        "max_abs_torque": run.metrics.max_abs_torque.tolist(),
        "meets_0.5deg": bool(np.all(rms <= 0.5)),
    }
    print(
        f"{name:>6}: worst RMS after {t_after:g} s = {rms.max():.3f} deg "
        f"({'ok' if rms.max() <= 0.5 else 'MISSED'}); per joint {np.round(rms, 3)}"
    )
(args.out / "auto_targets.json").write_text(json.dumps(table, indent=2) + "\n")
print(f"wrote {args.out / 'auto_targets.json'}")
