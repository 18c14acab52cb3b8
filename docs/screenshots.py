"""Regenerate the README's pictures and the sample report pages (needs headless chromium).

    python docs/screenshots.py

Each picture is the scene `build_scene` draws for `track.html` / `paper.html` (the robot,
its ghost, the desired and actual paths as tubes), with the robot held at one instant of the
run and the camera framed on what the picture is about, rendered by headless Chromium:

- docs/img/paper_html.png (800 x 600): `smc-pin paper`'s nominal case 1 s after the start,
  framed on the arm and its ghost at that instant;
- docs/img/track_html.png: the README's `smc-pin track --robot panda --space cartesian` circle
  1 s after the start, two panels of 400 x 600: the robot framed on itself, and the 10 cm
  circle framed on its own bounding box, seen from above;
- docs/img/iiwa_figure8_html.png: PyBullet's KUKA iiwa on the 5 cm pose figure-eight of
  docs/cartesian.md, the same two panels (560 and 240 px wide: the arm reaches sideways);
- docs/img/report_campaign.png: the campaign's report page at its distributions;

and the sample pages docs/reports/*.html (`smc-pin report` of docs/campaign_panda-1000,
docs/validation.json, docs/tuning_xarm7_study.json, a track run and a 10 s
`smc-pin identify --interface sim` of ur5). `measure` says what
tests/test_screenshots.py checks: the robot's share of the view height and of its pixels,
the path's share of the view width and the width of its lines.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from smc_pin import load_robot  # noqa: E402
from smc_pin.robot import Robot  # noqa: E402
from smc_pin.simulation import SimulationResult  # noqa: E402
from smc_pin.viz import MeshcatServer, build_scene  # noqa: E402
from tests._chromium import find_chromium, load_page, screenshot  # noqa: E402

IMG = ROOT / "docs" / "img"
REPORTS = ROOT / "docs" / "reports"
PANEL = (400, 600)  # a panel of a two-panel picture [px]: width, height
WIDE = (800, 600)
PATH_VIEW = (0.35, -1.0, 1.6)  # the path panel's eye direction: from above, to see a circle
IIWA_VIEW = (-1.0, -1.0, 0.3)  # the iiwa's: its links side by side, not one behind the other
# meshcat's "Open Controls" bar is the page's, not the scene's: hidden in the pictures
NO_CONTROLS = "<style>.dg { display: none !important; }</style>"


@dataclass(frozen=True)
class View:
    """One rendered view and what differs from it without a part of the scene.

    Attributes:
        image: the picture `(H, W, 3)` in [0, 1].
        part: pixels drawn by the part judged (the robot, or the paths) `(H, W)` bool.
    """

    image: np.ndarray
    part: np.ndarray


def _chromium() -> str:
    chromium = find_chromium()
    if chromium is None:
        raise SystemExit("headless chromium is needed (apt-get install chromium)")
    return chromium


def robot_points(robot: Robot, q: np.ndarray) -> np.ndarray:
    """World positions `(nframes, 3)` [m] of every frame of `robot` at `q`."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[f].translation for f in range(robot.model.nframes)])


def render(
    robot: Robot,
    result: SimulationResult,
    t: float,
    size: tuple[int, int],
    frame: np.ndarray,
    *,
    fill: float,
    margin: float,
    judged: str,
    direction: tuple[float, float, float] | None = None,
) -> View:
    """The scene of `result` at time `t` [s], the camera framed on `frame` `(N, 3)` [m].

    `judged` names the part whose pixels `View.part` holds: `"robot"` (the scene rendered
    again without the robot) or `"paths"` (without the paths; the robot is left out of both
    renders, so that it hides no part of a path inside its hand).
    """
    chromium = _chromium()
    k = int(np.searchsorted(result.t, t))
    pages = []
    for keep in (True, False):
        with MeshcatServer() as server:
            viewer = server.visualizer()
            scene = build_scene(robot, result, viewer)
            joint_run = bool(np.all(np.isfinite(result.q_d)))
            scene.display(result.q[k], result.q_d[k] if joint_run else None)
            scene.frame_motion(
                frame, fill=fill, aspect=size[0] / size[1], margin=margin, direction=direction
            )
            if judged == "paths":
                viewer["smc_pin/robot"].delete()
            if not keep:
                viewer[f"smc_pin/{judged}"].delete()
            pages.append(viewer.static_html().replace("</head>", NO_CONTROLS + "</head>", 1))
    images = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, html in enumerate(pages):
            page = Path(tmp) / f"page{i}.html"
            page.write_text(html, encoding="utf-8")
            images.append(screenshot(chromium, page, page.with_suffix(".png"), size=size))
    part = np.abs(images[0] - images[1]).max(axis=-1) > 0.1
    return View(images[0], part)


def span(mask: np.ndarray, axis: int) -> float:
    """The share of the view's height (`axis=0`) or width (1) the mask's pixels span."""
    lines = np.nonzero(mask.sum(axis=1 - axis) >= 2)[0]  # rows (or columns) with 2+ pixels
    return 0.0 if not len(lines) else float(lines[-1] - lines[0] + 1) / mask.shape[axis]


def line_width(mask: np.ndarray) -> float:
    """The mean width [px] of the strokes of `mask`: twice its area over its perimeter.

    A stroke `w` pixels wide and `L` long has an area `w L` and a perimeter `2 (L + w)`.
    """
    m = mask.astype(np.int8)
    perimeter = np.abs(np.diff(m, axis=0)).sum() + np.abs(np.diff(m, axis=1)).sum()
    perimeter += m[0].sum() + m[-1].sum() + m[:, 0].sum() + m[:, -1].sum()
    return 0.0 if not perimeter else 2.0 * float(m.sum()) / float(perimeter)


def path_colours(view: View) -> tuple[np.ndarray, np.ndarray]:
    """The desired (orange) and actual (blue) path pixels of a paths view."""
    r, b = view.image[..., 0], view.image[..., 2]
    desired = view.part & (r > b + 0.3) & (r > 0.6)
    actual = view.part & (b > r + 0.3) & (b > 0.6)
    return desired, actual


def measure(robot_view: View, path_view: View | None = None) -> dict[str, float]:
    """The figures the README pictures are held to (tests/test_screenshots.py)."""
    out = {
        "robot_height_share": span(robot_view.part, 0),
        "robot_pixel_share": float(robot_view.part.mean()),
    }
    if path_view is not None:
        desired, actual = path_colours(path_view)
        out.update(
            path_width_share=span(desired | actual, 1),
            desired_width_share=span(desired, 1),
            actual_width_share=span(actual, 1),
            desired_line_px=line_width(desired),
            actual_line_px=line_width(actual),
        )
    return out


def two_panels(
    robot: Robot,
    result: SimulationResult,
    t: float,
    desired: np.ndarray,
    widths: tuple[int, int] = (PANEL[0], PANEL[0]),
    direction: tuple[float, float, float] | None = None,
) -> tuple[View, View]:
    """The robot framed on itself (seen along `direction`), and the path on its own bounds.

    `widths`: the panels' widths [px], both `PANEL[1]` tall (800 in all, the README's width).
    """
    k = int(np.searchsorted(result.t, t))
    robot_view = render(
        robot, result, t, (widths[0], PANEL[1]), robot_points(robot, result.q[k]), fill=0.85,
        margin=0.15, judged="robot", direction=direction,
    )  # fmt: skip
    finite = desired[np.all(np.isfinite(desired), axis=1)]
    path_view = render(
        robot, result, t, (widths[1], PANEL[1]), finite, fill=0.75, margin=0.0, judged="paths",
        direction=PATH_VIEW,
    )  # fmt: skip
    return robot_view, path_view


def save(png: Path, *views: View) -> None:
    """Write the views side by side into `png`."""
    from PIL import Image

    image = np.concatenate([v.image for v in views], axis=1)
    Image.fromarray(np.round(255 * image).astype(np.uint8)).save(png, optimize=True)
    print(f"wrote {png}")


def paper_view(duration: float = 10.0, t: float = 1.0) -> View:
    """`smc-pin paper`'s nominal case at `t` [s], framed on the arm and its ghost."""
    from smc_pin.simulation.paper import run_paper_case

    robot = load_robot("su_leung_2link")
    result = run_paper_case("nominal", duration=duration)
    k = int(np.searchsorted(result.t, t))
    points = np.vstack([robot_points(robot, result.q[k]), robot_points(robot, result.q_d[k])])
    return render(robot, result, t, WIDE, points, fill=0.8, margin=0.1, judged="robot")


def track_views(duration: float = 6.0, t: float = 1.0) -> tuple[View, View]:
    """The README's Panda circle (`smc-pin track --space cartesian --payload 1`)."""
    from smc_pin.plots import desired_positions
    from smc_pin.simulation.tracking import run_cartesian_tracking

    panda = load_robot("panda", load_geometry=False)
    run = run_cartesian_tracking(
        panda,
        mode="pose",
        trajectory="circle",
        payload_kg=1.0,
        duration=duration,
        t_after=min(2.0, 0.5 * duration),
    )
    robot = load_robot("panda")
    return two_panels(robot, run.result, t, desired_positions(run.result))


def iiwa_urdf() -> Path:
    """PyBullet's KUKA iiwa (docs/cartesian.md)."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"


def iiwa_views(duration: float = 6.0, t: float = 1.0) -> tuple[View, View]:
    """PyBullet's iiwa on the 5 cm pose figure-eight of docs/cartesian.md."""
    from smc_pin.plots import desired_positions
    from smc_pin.simulation.tracking import run_cartesian_tracking

    robot = load_robot(str(iiwa_urdf()))
    run = run_cartesian_tracking(
        load_robot(str(iiwa_urdf()), load_geometry=False), mode="pose", trajectory="figure8",
        radius=0.05, duration=duration, t_after=min(2.0, 0.5 * duration),
    )  # fmt: skip
    # the searched start holds the arm out sideways: seen from its front-left, wider than tall
    return two_panels(
        robot, run.result, t, desired_positions(run.result), widths=(560, 240),
        direction=IIWA_VIEW,
    )  # fmt: skip


def sample_reports() -> list[Path]:
    """docs/reports/*.html: a page of each kind the repository has results for.

    Made from the repository's root with relative folders, so that the commands a page shows
    (a replay, a rerun) name `docs/...` and `out/...`, as a reader would type them.
    """
    from smc_pin.cli import main
    from smc_pin.report import write_report

    REPORTS.mkdir(exist_ok=True)
    here = Path.cwd()
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        try:
            os.chdir(ROOT)
            written.append(write_report("docs/campaign_panda-1000", out=REPORTS / "campaign.html"))
            written.append(write_report("docs", kind="validation", out=REPORTS / "validation.html"))
            os.chdir(tmp)
            study = Path("out/tune-xarm7")
            study.mkdir(parents=True)
            shutil.copy(ROOT / "docs" / "tuning_xarm7_study.json", study / "study.json")
            written.append(write_report(study, out=REPORTS / "study.html"))
            argv = ["track", "--robot", "panda", "--space", "cartesian", "--mode", "pose"]
            argv += ["--trajectory", "circle", "--payload", "1", "--quiet", "--no-html"]
            main([*argv, "--out", "out/track"])
            written.append(write_report("out/track", out=REPORTS / "run.html"))
            argv = ["identify", "--robot", "ur5", "--interface", "sim", "--plant", "mujoco"]
            argv += ["--sim-pace", "free", "--duration", "10", "--quiet", "--no-report"]
            main([*argv, "--out", "out/identify-ur5"])
            written.append(write_report("out/identify-ur5", out=REPORTS / "identification.html"))
        finally:
            os.chdir(here)
    for page in written:
        print(f"wrote {page} ({page.stat().st_size / 1e6:.2f} MB)")
    return written


def report_picture(page: Path, png: Path, selector: str = "#s1", width: int = 1000) -> None:
    """A section of a report page (`selector`: its id), as the README shows it."""
    load = load_page(_chromium(), page, size=(width, 900), screenshot=True, selector=selector)
    assert load.png is not None
    png.write_bytes(load.png)
    print(f"wrote {png}")


def main() -> None:
    """Write every picture and sample page, and print their measurements."""
    paper = paper_view()
    save(IMG / "paper_html.png", paper)
    print("paper_html.png", measure(paper))
    for name, views in (("track_html.png", track_views()), ("iiwa_figure8_html.png", iiwa_views())):
        save(IMG / name, *views)
        print(name, measure(*views))
    pages = sample_reports()
    report_picture(pages[0], IMG / "report_campaign.png")


if __name__ == "__main__":
    main()
