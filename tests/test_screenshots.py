"""The README's pictures meet their targets (issue 28), rendered as docs/screenshots.py does.

Each picture is rendered twice, with and without the part judged (the robot, or the paths),
so its pixels are what differs, whatever shades the software renderer picks:

- the robot spans at least half the view's height (and, on the iiwa figure-eight, at least
  6 % of the picture's pixels);
- the tracked path spans at least a quarter of its view's width, in strokes at least 2 px
  wide, the desired path and the actual one both visible.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from ._chromium import require_chromium

SCRIPT = Path(__file__).resolve().parent.parent / "docs" / "screenshots.py"
ROBOT_HEIGHT = 0.5  # the robot spans at least half the view's height
PATH_WIDTH = 0.25  # the path spans at least a quarter of its view's width
LINE_PX = 2.0  # in lines at least 2 px wide
IIWA_PIXELS = 0.06  # the iiwa covers at least 6 % of its picture


@pytest.fixture(scope="module")
def shots():
    require_chromium()
    spec = importlib.util.spec_from_file_location("screenshots", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def assert_path_legible(m: dict[str, float]) -> None:
    assert m["path_width_share"] >= PATH_WIDTH, m
    for part in ("desired", "actual"):  # both visible, each legible
        assert m[f"{part}_width_share"] >= PATH_WIDTH, (part, m)
        assert m[f"{part}_line_px"] >= LINE_PX, (part, m)


def test_paper_picture(shots):
    m = shots.measure(shots.paper_view(duration=1.2))
    assert m["robot_height_share"] >= ROBOT_HEIGHT, m


def test_track_picture(shots):
    robot, path = shots.track_views(duration=1.5)
    m = shots.measure(robot, path)
    assert m["robot_height_share"] >= ROBOT_HEIGHT, m
    assert_path_legible(m)


def test_iiwa_figure_eight_picture(shots):
    pytest.importorskip("pybullet_data")
    robot, path = shots.iiwa_views(duration=1.5)
    m = shots.measure(robot, path)
    assert m["robot_height_share"] >= ROBOT_HEIGHT, m
    # the picture is the two panels side by side: the robot's share of all its pixels
    pixels = robot.part.sum() / (robot.part.shape[0] * (robot.part.shape[1] + path.part.shape[1]))
    assert pixels >= IIWA_PIXELS, m
    assert_path_legible(m)


def test_stroke_width_and_span_measures():
    import numpy as np

    spec = importlib.util.spec_from_file_location("screenshots_measures", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    mask = np.zeros((100, 200), dtype=bool)
    mask[40:43, 20:180] = True  # a stroke 3 px wide, 160 px long
    assert module.line_width(mask) == pytest.approx(3.0, rel=0.05)
    assert module.span(mask, 1) == pytest.approx(0.8) and module.span(mask, 0) == 0.03
    mask[:, :] = False
    mask[10:90, 50] = True  # one pixel wide
    assert module.line_width(mask) == pytest.approx(1.0, rel=0.05)
