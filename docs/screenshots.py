"""Regenerate the README's pictures of the HTML animations (needs headless chromium).

    python docs/screenshots.py

Each picture is the scene `write_html` builds (the same camera, grid and ghost or paths), with
the robot held at one instant of the run, rendered by headless Chromium at 800 x 600:
docs/img/paper_html.png (`smc-pin paper`'s nominal case, 1 s after the start) and
docs/img/track_html.png (the README's `smc-pin track --robot panda --space cartesian` circle,
1 s after the start).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from smc_pin import load_robot  # noqa: E402
from smc_pin.simulation import SimulationResult  # noqa: E402
from smc_pin.simulation.paper import run_paper_case  # noqa: E402
from smc_pin.simulation.tracking import run_cartesian_tracking  # noqa: E402
from smc_pin.viz import MeshcatServer, build_scene  # noqa: E402
from tests._chromium import find_chromium, screenshot  # noqa: E402


def snapshot(robot_name: str, result: SimulationResult, t: float, png: Path) -> None:
    """Render `result`'s scene with the robot (and ghost) at time `t` [s] into `png`."""
    chromium = find_chromium()
    if chromium is None:
        raise SystemExit("headless chromium is needed (apt-get install chromium)")
    robot = load_robot(robot_name)
    k = int(np.searchsorted(result.t, t))
    with MeshcatServer() as server:
        viewer = server.visualizer()
        scene = build_scene(robot, result, viewer)
        joint_run = bool(np.all(np.isfinite(result.q_d)))
        scene.display(result.q[k], result.q_d[k] if joint_run else None)
        html = viewer.static_html()
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "page.html"
        page.write_text(html, encoding="utf-8")
        screenshot(chromium, page, png)
    print(f"wrote {png}")


def main() -> None:
    """Write both pictures."""
    img = ROOT / "docs" / "img"
    snapshot("su_leung_2link", run_paper_case("nominal"), 1.0, img / "paper_html.png")
    panda = load_robot("panda", load_geometry=False)
    run = run_cartesian_tracking(panda, mode="pose", trajectory="circle", payload_kg=1.0)
    snapshot("panda", run.result, 1.0, img / "track_html.png")


if __name__ == "__main__":
    main()
