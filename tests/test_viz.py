"""smc_pin.viz: meshcat scenes, animations, HTML export, the browser view and server lifetimes."""

from __future__ import annotations

import base64
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from smc_pin.cli import main
from smc_pin.simulation.paper import run_paper_case
from smc_pin.simulation.tracking import run_joint_tracking
from smc_pin.viz import (
    MeshcatServer,
    RobotScene,
    build_scene,
    primitive_geometry,
    running_servers,
    stop_all_servers,
    write_html,
)

from ._chromium import require_chromium, screenshot
from .conftest import cached_robot

ZMQSERVER = "meshcat.servers.zmqserver"

# every meshcat server pid started during this module: in this process (recorded by wrapping
# MeshcatServer.start) and in the child processes of the lifetime tests
STARTED_PIDS: set[int] = set()


# ------------------------------------------------------------------------------------------
# /proc helpers


def _proc_state(pid: int) -> str | None:
    """The state letter of `/proc/<pid>/stat` (R, S, Z, ...), or None without the process."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return text.rsplit(")", 1)[1].split()[0]


def _cmdline(pid: int) -> str:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (FileNotFoundError, ProcessLookupError):
        return ""
    return raw.replace(b"\0", b" ").decode("utf-8", "replace")


def _ppid(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("PPid:"):
                return int(line.split()[1])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return None


def _is_live_server(pid: int) -> bool:
    """Whether `pid` is a running (not zombie) meshcat zmqserver."""
    return _proc_state(pid) not in (None, "Z", "X") and ZMQSERVER in _cmdline(pid)


def _wait_gone(pid: int, timeout: float = 10.0) -> bool:
    """Poll until `pid` is no live meshcat server (missing, or a zombie nobody reaped)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _is_live_server(pid):
            return True
        time.sleep(0.05)
    return not _is_live_server(pid)


def _zmqserver_children(ppid: int) -> list[int]:
    """Live meshcat zmqserver processes whose parent is `ppid`."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            pid = int(entry.name)
            if _ppid(pid) == ppid and _is_live_server(pid):
                pids.append(pid)
    return pids


def _kill_if_server(pid: int) -> None:
    """Clean up after a failed test: SIGKILL `pid` if it still is a meshcat server."""
    if _is_live_server(pid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


# ------------------------------------------------------------------------------------------
# decoding meshcat's static HTML: the scene is a series of base64 msgpack commands


def scene_commands(html: str) -> list[dict]:
    """The meshcat commands (set_object, set_transform, ...) embedded in a static page."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]*)", html)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def set_objects(commands: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def set_transforms(commands: list[dict]) -> dict[str, np.ndarray]:
    # meshcat sends 4x4 matrices column-major
    return {
        c["path"]: np.asarray(c["matrix"], dtype=float).reshape(4, 4).T
        for c in commands
        if c["type"] == "set_transform"
    }


def geometry_type(obj: dict) -> str:
    geometries = obj.get("geometries") or []
    return geometries[0]["type"] if geometries else obj["object"]["type"]


def material(obj: dict) -> dict | None:
    materials = obj.get("materials") or []
    return materials[0] if materials else None


def line_points(obj: dict) -> np.ndarray:
    array = obj["geometries"][0]["data"]["attributes"]["position"]["array"]
    data = array.data if isinstance(array, umsgpack.Ext) else bytes(array)
    return np.frombuffer(data, dtype="<f4").reshape(-1, 3).astype(float)


def rgb_int(rgba) -> int:
    return int(rgba[0] * 255) * 256**2 + int(rgba[1] * 255) * 256 + int(rgba[2] * 255)


# ------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module", autouse=True)
def _server_audit():
    """Record every server pid of this module; at the end none may be left running."""
    original = MeshcatServer.start

    def recording_start(self, *args, **kwargs):
        try:
            return original(self, *args, **kwargs)
        finally:
            if self.pid is not None:
                STARTED_PIDS.add(self.pid)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(MeshcatServer, "start", recording_start)
        yield
    time.sleep(0.2)
    leftover_objects = running_servers()
    leftover_pids = sorted(p for p in STARTED_PIDS if _is_live_server(p))
    children = _zmqserver_children(os.getpid())
    stop_all_servers()
    for pid in leftover_pids:
        _kill_if_server(pid)
    assert not leftover_objects, f"servers still running at the end: {leftover_objects}"
    assert not leftover_pids, f"meshcat server processes left running: {leftover_pids}"
    assert not children, f"zmqserver children of the test process left: {children}"


@pytest.fixture(autouse=True)
def _no_server_left_by_the_test():
    yield
    leftover = running_servers()
    stop_all_servers()
    assert not leftover, f"the test left servers running: {leftover}"


@pytest.fixture(scope="module")
def su_leung():
    return cached_robot("su_leung_2link")


@pytest.fixture(scope="module")
def ur5():
    return cached_robot("ur5")


@pytest.fixture(scope="module")
def paper_result():
    return run_paper_case("nominal", duration=1.0)


@pytest.fixture(scope="module")
def ur5_result(ur5):
    return run_joint_tracking(ur5, duration=0.5, t_after=0.25).result


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("viz")


@pytest.fixture(scope="module")
def su_html(su_leung, paper_result, out_dir):
    return write_html(su_leung, paper_result, out_dir / "su_leung.html")


@pytest.fixture(scope="module")
def ur5_html(ur5, ur5_result, out_dir):
    return write_html(ur5, ur5_result, out_dir / "ur5.html")


@pytest.fixture(scope="module")
def paper_cli_dir(out_dir):
    """`smc-pin paper --case nominal --duration 1` (writes paper.html)."""
    out = out_dir / "paper"
    args = ["paper", "--case", "nominal", "--duration", "1"]
    assert main([*args, "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    return out


def _world_points(robot, q):
    """Joint origins, body CoMs and the tip frame of `robot` at `q`, in the world frame."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    joints = [data.oMi[j].translation.copy() for j in range(model.njoints)]
    coms = [data.oMi[j].act(model.inertias[j].lever) for j in range(model.njoints)]
    tip = data.oMf[model.getFrameId("tip")].translation.copy()
    return joints, coms, tip


# ------------------------------------------------------------------------------------------
# 1. scene content


def _cylinders_and_spheres(geometry):
    cylinders = [o for o in geometry.geometryObjects if isinstance(o.geometry, coal.Cylinder)]
    spheres = [o for o in geometry.geometryObjects if isinstance(o.geometry, coal.Sphere)]
    return cylinders, spheres


def test_su_leung_primitives_sit_on_the_links_and_the_masses(su_leung, rng):
    robot = su_leung
    assert robot.visual_model is None or robot.visual_model.ngeoms == 0
    geometry = primitive_geometry(robot)
    cylinders, spheres = _cylinders_and_spheres(geometry)
    assert len(cylinders) + len(spheres) == geometry.ngeoms
    assert len(spheres) == 2
    assert sorted(o.parentJoint for o in spheres) == [1, 2]
    assert spheres[0].geometry.radius == pytest.approx(spheres[1].geometry.radius)  # m1 = m2

    model = robot.model
    for q in (robot.home(), rng.uniform(-3.0, 3.0, model.nq)):
        data = model.createData()
        gdata = pin.GeometryData(geometry)
        pin.updateGeometryPlacements(model, data, geometry, gdata, q)
        joints, coms, tip = _world_points(robot, q)
        # the URDF's point masses: m1 at the end of link 1 (joint 2), m2 at the tip
        expected_centres = {1: joints[2], 2: tip}
        for obj in spheres:
            centre = gdata.oMg[geometry.getGeometryId(obj.name)].translation
            np.testing.assert_allclose(centre, expected_centres[obj.parentJoint], atol=1e-12)
            np.testing.assert_allclose(centre, coms[obj.parentJoint], atol=1e-12)
        links = {1: (joints[1], joints[2]), 2: (joints[2], tip)}
        spanned = set()
        for obj in cylinders:
            placement = gdata.oMg[geometry.getGeometryId(obj.name)]
            half = obj.geometry.halfLength
            start = placement.act(np.array([0.0, 0.0, -half]))
            end = placement.act(np.array([0.0, 0.0, half]))
            a, b = links[obj.parentJoint]
            np.testing.assert_allclose(start, a, atol=1e-12)
            np.testing.assert_allclose(end, b, atol=1e-12)
            spanned.add(obj.parentJoint)
        assert spanned == {1, 2}  # both links drawn


def test_su_leung_primitives_one_cylinder_per_link(su_leung):
    cylinders, _ = _cylinders_and_spheres(primitive_geometry(su_leung))
    assert sorted(o.parentJoint for o in cylinders) == [1, 2]


def test_su_leung_scene_on_the_server(su_leung):
    robot = su_leung
    geometry = primitive_geometry(robot)
    cylinders, spheres = _cylinders_and_spheres(geometry)
    with MeshcatServer() as server:
        scene = RobotScene(robot, server.visualizer())
        html = scene.viewer.static_html()
    assert scene.uses_primitives
    commands = scene_commands(html)
    objects = set_objects(commands)
    transforms = set_transforms(commands)

    names = scene.node_names
    assert len(names) == geometry.ngeoms
    assert all(name.startswith("smc_pin/robot/") for name in names)
    for name in names:
        assert f"/meshcat/{name}" in objects, name
    robot_nodes = {p: o for p, o in objects.items() if p.startswith("/meshcat/smc_pin/robot/")}
    ghost_nodes = {p: o for p, o in objects.items() if p.startswith("/meshcat/smc_pin/ghost/")}
    assert sorted(robot_nodes) == sorted(f"/meshcat/{n}" for n in names)
    assert sorted(p.replace("/ghost/", "/robot/") for p in ghost_nodes) == sorted(robot_nodes)

    kinds = [geometry_type(o) for o in robot_nodes.values()]
    assert kinds.count("SphereGeometry") == len(spheres) == 2
    assert kinds.count("CylinderGeometry") == len(cylinders) >= 2

    # colours: orange links, dark masses, a translucent blue ghost
    for path, obj in robot_nodes.items():
        mat = material(obj)
        assert mat is not None and not mat["transparent"], path
        if geometry_type(obj) == "CylinderGeometry":
            assert mat["color"] == rgb_int((0.85, 0.55, 0.15)), path
    for path, obj in ghost_nodes.items():
        mat = material(obj)
        assert mat["transparent"] and mat["opacity"] == pytest.approx(0.35), path
        assert mat["color"] == rgb_int((0.2, 0.55, 1.0)), path

    # the nodes are placed at the home configuration
    joints, _, tip = _world_points(robot, robot.home())
    centres = {"mass1": joints[2], "mass2": tip}
    for leaf, centre in centres.items():
        for root in ("robot", "ghost"):
            matrix = transforms[f"/meshcat/smc_pin/{root}/visuals/{leaf}"]
            np.testing.assert_allclose(matrix[:3, 3], centre, atol=1e-9)
    for path, obj in robot_nodes.items():
        if geometry_type(obj) == "CylinderGeometry":
            matrix = transforms[path]
            half = 0.5 * obj["geometries"][0]["height"]
            ends = [matrix[:3, 3] - half * matrix[:3, 2], matrix[:3, 3] + half * matrix[:3, 2]]
            segments = [(joints[1], joints[2]), (joints[2], tip)]
            assert any(
                np.allclose(ends[0], a, atol=1e-9) and np.allclose(ends[1], b, atol=1e-9)
                for a, b in segments
            ), path

    camera = [c for c in commands if c["path"] == "/Cameras/default/rotated/<object>"]
    assert camera and camera[0]["property"] == "position"
    x, y, z = RobotScene.default_eye(robot)
    np.testing.assert_allclose(camera[0]["value"], [x, z, -y])  # meshcat's y-up camera frame


def test_ur5_scene_on_the_server_has_its_meshes(ur5):
    robot = ur5
    assert robot.visual_model is not None and robot.visual_model.ngeoms > 0
    with MeshcatServer() as server:
        scene = RobotScene(robot, server.visualizer())
        html = scene.viewer.static_html()
    assert not scene.uses_primitives
    objects = set_objects(scene_commands(html))
    names = scene.node_names
    assert len(names) == robot.visual_model.ngeoms
    for name in names:
        obj = objects[f"/meshcat/{name}"]
        assert obj["object"]["type"] == "_meshfile_object", name
        assert len(obj["object"]["data"]) > 1000, name  # the mesh file itself is embedded
        # the ghost is drawn from the triangles coal loaded (so that it can be translucent)
        ghost = objects[f"/meshcat/{name.replace('smc_pin/robot/', 'smc_pin/ghost/')}"]
        assert geometry_type(ghost) != "_meshfile_object", name
    assert any(p.startswith("/meshcat/smc_pin/ghost/") for p in objects)


def test_ur5_ghost_is_translucent(ur5):
    with MeshcatServer() as server:
        scene = RobotScene(ur5, server.visualizer())
        objects = set_objects(scene_commands(scene.viewer.static_html()))
    ghosts = [o for p, o in objects.items() if p.startswith("/meshcat/smc_pin/ghost/")]
    assert ghosts
    for obj in ghosts:
        mat = material(obj)
        assert mat is not None and mat["transparent"] and mat["opacity"] < 1.0


# ------------------------------------------------------------------------------------------
# 2. animation frames


@pytest.mark.parametrize(("fps", "speed"), [(30.0, 1.0), (12.0, 0.5)])
def test_animation_has_one_frame_per_displayed_sample(su_leung, paper_result, fps, speed):
    result = paper_result
    n = len(result.t)
    step = round(speed / (fps * result.control_dt))
    indices = RobotScene.sample_indices(result, fps, speed)
    assert len(indices) == math.ceil(n / step)
    np.testing.assert_array_equal(indices, np.arange(0, n, step))

    with MeshcatServer() as server:
        scene = build_scene(su_leung, result, server.visualizer())
        anim = scene.animation(result, fps=fps, speed=speed)
    clips = {path.lower(): clip for path, clip in anim.clips.items()}
    assert len(clips) == 2 * len(scene.node_names)  # the robot and the ghost
    for path, clip in clips.items():
        assert clip.fps == fps, path
        assert set(clip.tracks) == {"position", "quaternion"}, path
        for track in clip.tracks.values():
            assert track.frames == list(range(len(indices))), path
            assert len(track.values) == len(indices), path

    # frame f shows sample indices[f]: the tip mass follows q, the ghost's follows q_d
    for root, qs in (("robot", result.q), ("ghost", result.q_d)):
        track = clips[f"/meshcat/smc_pin/{root}/visuals/mass2"].tracks["position"]
        for frame, k in enumerate(indices):
            _, _, tip = _world_points(su_leung, qs[k])
            np.testing.assert_allclose(track.values[frame], tip, atol=1e-9)


# ------------------------------------------------------------------------------------------
# 3. HTML export


def test_write_html_is_self_contained_and_stops_its_server(su_leung, paper_result, su_html):
    assert su_html.is_file()
    size = su_html.stat().st_size
    assert 100_000 < size < 3_000_000, size
    html = su_html.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html
    assert re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE) is None
    assert '<script src="http' not in html
    assert re.search(r"<link[^>]*\bhref\s*=\s*[\"']?https?:", html, re.IGNORECASE) is None

    commands = scene_commands(html)
    objects = set_objects(commands)
    assert any(p.startswith("/meshcat/smc_pin/robot/visuals/") for p in objects)
    assert any(p.startswith("/meshcat/smc_pin/ghost/visuals/") for p in objects)
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    assert animations[0]["options"]["play"] is True
    frames = len(RobotScene.sample_indices(paper_result))
    assert len(animations[0]["animations"]) == 2 * primitive_geometry(su_leung).ngeoms
    for entry in animations[0]["animations"]:
        for track in entry["clip"]["tracks"]:
            assert [key["time"] for key in track["keys"]] == list(range(frames))

    assert running_servers() == []
    assert STARTED_PIDS
    assert not [p for p in STARTED_PIDS if _is_live_server(p)]
    assert _zmqserver_children(os.getpid()) == []


def test_write_html_of_a_meshed_arm(ur5_html):
    html = ur5_html.read_text(encoding="utf-8")
    objects = set_objects(scene_commands(html))
    assert sum(p.startswith("/meshcat/smc_pin/robot/visuals/") for p in objects) == 7
    assert running_servers() == []


# ------------------------------------------------------------------------------------------
# 4. the page in a browser


# What is judged is independent of the shades a software renderer picks: the pixels that differ
# from the page with the same camera and no robot, where they lie against the robot's points
# projected with the page's own camera (read back from its scene commands), and their share.

WINDOW = (800, 600)  # the screenshot's width, height [px]


def _diff_pixels(a: np.ndarray, b: np.ndarray, threshold: float = 0.1) -> np.ndarray:
    return np.abs(a - b).max(axis=-1) > threshold


def page_camera(commands: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The eye `(3,)` [m, page frame] and the shift world -> page `(3,)` the page sets."""
    eye = [c["value"] for c in commands if c.get("path") == "/Cameras/default/rotated/<object>"]
    x, y_up, minus_y = eye[-1]  # meshcat's y-up camera frame: (x, z, -y)
    shift = set_transforms(commands).get("/meshcat", np.eye(4))[:3, 3]
    return np.array([x, -minus_y, y_up]), shift


def project(points: np.ndarray, eye: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Pixels `(N, 2)` (column, row) of world points seen by meshcat's camera (fov 75°, z up)."""
    view = -eye / np.linalg.norm(eye)  # the camera looks at the page origin
    right = np.cross(view, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, view)
    rel = np.asarray(points, dtype=float) + shift - eye
    depth = rel @ view
    focal = 0.5 * WINDOW[1] / math.tan(math.radians(37.5))
    column = 0.5 * WINDOW[0] + focal * (rel @ right) / depth
    row = 0.5 * WINDOW[1] - focal * (rel @ up) / depth
    return np.column_stack([column, row])


@pytest.fixture(scope="module")
def chromium():
    return require_chromium()


@pytest.fixture(scope="module")
def render(chromium, out_dir):
    """Screenshots (cached per page) of pages in out_dir."""
    cache: dict[Path, np.ndarray] = {}

    def _render(html: Path) -> np.ndarray:
        if html not in cache:
            cache[html] = screenshot(chromium, html, html.with_suffix(".png"), size=WINDOW)
        return cache[html]

    return _render


@pytest.fixture(scope="module")
def empty_page(out_dir):
    """A meshcat page with nothing added (meshcat's default camera)."""
    path = out_dir / "empty.html"
    with MeshcatServer() as server:
        path.write_text(server.visualizer().static_html(), encoding="utf-8")
    return path


def _pages(robot, result, path: Path) -> tuple[Path, Path]:
    """Static pages of `build_scene` (the robot at the run's first sample), and the same with
    the robot deleted: the same camera and grid, no robot."""
    pages = []
    for suffix, keep in (("", True), ("_camera", False)):
        with MeshcatServer() as server:
            viewer = server.visualizer()
            build_scene(robot, result, viewer)
            if not keep:
                viewer["smc_pin"].delete()
            html = viewer.static_html()
        has_robot = any(
            p.startswith("/meshcat/smc_pin/robot") for p in set_objects(scene_commands(html))
        )
        assert has_robot == keep
        page = path.with_name(f"{path.stem}{suffix}.html")
        page.write_text(html, encoding="utf-8")
        pages.append(page)
    return pages[0], pages[1]


def _assert_robot_drawn_where_projected(render, robot, result, path: Path) -> float:
    """The robot at `result.q[0]` is drawn where the page's camera projects it; its share."""
    robot_page, camera_page = _pages(robot, result, path)
    robot_image, camera_image = render(robot_page), render(camera_page)
    assert robot_image.shape == (WINDOW[1], WINDOW[0], 3)
    assert robot_image.std() > 0.02  # a picture, not a blank page
    changed = _diff_pixels(robot_image, camera_image)
    share = float(changed.mean())
    assert 2e-3 < share < 0.6, share
    eye, shift = page_camera(scene_commands(robot_page.read_text(encoding="utf-8")))
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, result.q[0])
    joints = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
    pixels = project(joints, eye, shift)
    rows, cols = np.nonzero(changed)
    for column, row in pixels:  # every joint has drawn pixels within 12 px
        assert np.min(np.hypot(cols - column, rows - row)) < 12.0, (column, row)
    # the drawn pixels lie around the projected arm (margin: 15 % of the view for the meshes)
    low, high = pixels.min(axis=0) - 0.15 * WINDOW[1], pixels.max(axis=0) + 0.15 * WINDOW[1]
    inside = (cols >= low[0]) & (cols <= high[0]) & (rows >= low[1]) & (rows <= high[1])
    assert inside.mean() > 0.95, inside.mean()
    return share


def _swept_fraction(robot, result, commands) -> float:
    """The projected swept volume's extent as a fraction of the view (height, or width at 4:3)."""
    with MeshcatServer() as server:
        points = RobotScene(robot, server.visualizer(), ghost=False).swept_points(result)
    pixels = project(points, *page_camera(commands))
    extent = np.ptp(pixels, axis=0)
    return float(max(extent[0] / WINDOW[0], extent[1] / WINDOW[1]))


def test_browser_shows_the_su_leung_arm_where_its_camera_looks(
    render, su_leung, paper_result, out_dir
):
    _assert_robot_drawn_where_projected(render, su_leung, paper_result, out_dir / "su_static.html")


def test_browser_shows_the_ur5_meshes_where_its_camera_looks(render, ur5, ur5_result, out_dir):
    share = _assert_robot_drawn_where_projected(
        render, ur5, ur5_result, out_dir / "ur5_static.html"
    )
    assert share > 0.02, share  # meshes, not lines


def test_browser_plays_the_su_leung_paper_animation(render, paper_cli_dir, empty_page):
    page = paper_cli_dir / "paper.html"
    commands = scene_commands(page.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_animation" for c in commands)
    robot_image, empty_image = render(page), render(empty_page)
    assert robot_image.shape == empty_image.shape == (WINDOW[1], WINDOW[0], 3)
    assert robot_image.std() > 0.02
    assert _diff_pixels(robot_image, empty_image).sum() > 500


def test_html_frames_the_motion(su_leung, paper_result, ur5, ur5_result, out_dir):
    """The camera looks at the centre of the swept volume, which fills about half the view;
    the grid is below the lowest point, or hidden for the planar paper arm."""
    for robot, result, planar in ((su_leung, paper_result, True), (ur5, ur5_result, False)):
        robot_page, _ = _pages(robot, result, out_dir / f"{robot.name}_framing.html")
        commands = scene_commands(robot_page.read_text(encoding="utf-8"))
        with MeshcatServer() as server:
            points = RobotScene(robot, server.visualizer(), ghost=False).swept_points(result)
        _, shift = page_camera(commands)
        np.testing.assert_allclose(-shift, 0.5 * (points.min(axis=0) + points.max(axis=0)))
        fraction = _swept_fraction(robot, result, commands)
        assert 0.35 < fraction < 0.65, (robot.name, fraction)
        grid = [c for c in commands if c.get("path") == "/Grid"]
        if planar:
            assert grid and grid[-1]["type"] == "set_property" and grid[-1]["value"] is False
        else:
            floor = set_transforms(commands)["/Grid"][2, 3] - shift[2]
            assert floor < points[:, 2].min()


# ------------------------------------------------------------------------------------------
# 5. CLI


def test_cli_paper_writes_paper_html(paper_cli_dir):
    page = paper_cli_dir / "paper.html"
    assert page.is_file()
    assert (paper_cli_dir / "metrics.json").is_file()
    commands = scene_commands(page.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_animation" for c in commands)
    assert any(p.startswith("/meshcat/smc_pin/robot/visuals/") for p in set_objects(commands))
    assert running_servers() == []


def test_cli_paper_no_html(tmp_path, capsys):
    args = ["paper", "--case", "nominal", "--duration", "1", "--out", str(tmp_path)]
    assert main([*args, "--quiet", "--jobs", "1", "--no-html"]) == 0
    assert (tmp_path / "metrics.json").is_file()
    assert not (tmp_path / "paper.html").exists()
    assert "animation" not in capsys.readouterr().out


def test_cli_track_cartesian_writes_the_paths(tmp_path):
    args = ["track", "--robot", "su_leung_2link", "--space", "cartesian", "--mode", "position"]
    args += ["--axes", "xz", "--plane", "xz", "--radius", "0.1", "--duration", "1.5"]
    assert main([*args, "--quiet", "--out", str(tmp_path)]) == 0
    page = tmp_path / "track.html"
    assert page.is_file()
    commands = scene_commands(page.read_text(encoding="utf-8"))
    objects = set_objects(commands)
    desired = objects["/meshcat/smc_pin/paths/desired"]
    actual = objects["/meshcat/smc_pin/paths/actual"]
    for obj in (desired, actual):  # tubes: a width in metres, legible at any zoom
        assert obj["object"]["type"] == "Mesh"
        assert obj["materials"][0]["type"] == "MeshBasicMaterial"
    points = line_points(desired)
    assert len(points) > 800  # 8 vertices a ring
    indices = [o["geometries"][0]["data"]["index"]["array"] for o in (desired, actual)]
    faces = [len(a.data if isinstance(a, umsgpack.Ext) else bytes(a)) for a in indices]
    assert faces[1] < 0.7 * faces[0]  # the actual path is dashed
    width = 0.03 * 0.2  # PATH_WIDTH_SHARE of the circle's extent
    rings = points.reshape(-1, 8, 3).mean(axis=1)  # each ring's centre: a point of the path
    np.testing.assert_allclose(rings[:, 1], rings[0, 1], atol=1e-6)  # in the x-z plane
    extent = points.max(axis=0) - points.min(axis=0)
    # a circle of radius 0.1 in the x-z plane, widened by the tube
    np.testing.assert_allclose(extent[[0, 2]], [0.2 + width, 0.2 + width], atol=5e-3)
    np.testing.assert_allclose(extent[1], width, rtol=0.05)
    inner = line_points(actual)
    np.testing.assert_allclose(np.ptp(inner, axis=0)[1], 1.6 * width, rtol=0.05)
    inner_rings = inner.reshape(-1, 8, 3).mean(axis=1)
    n = min(len(inner_rings), len(rings))
    np.testing.assert_allclose(inner_rings[:n], rings[:n], atol=5e-3)  # tracked closely
    assert not any(p.startswith("/meshcat/smc_pin/ghost/") for p in objects)  # Cartesian run
    assert any(c["type"] == "set_animation" for c in commands)
    assert running_servers() == []


# ------------------------------------------------------------------------------------------
# 6. no orphan servers


CHILD = r"""
import sys, time
from smc_pin.viz import MeshcatServer
server = MeshcatServer().start()
print(server.pid, flush=True)
mode = sys.argv[1]
if mode in ("exit", "raise"):
    sys.stdin.readline()          # the parent has checked the server pid
    if mode == "raise":
        raise RuntimeError("uncaught on purpose")
else:
    time.sleep(60)
"""


@pytest.mark.parametrize("mode", ["exit", "raise", "sigint", "sigterm", "sigkill"])
def test_no_orphan_server_when_the_parent_process_ends(mode):
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, mode],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    server_pid = None
    try:
        line = child.stdout.readline()
        assert line.strip().isdigit(), (line, child.stderr.read() if child.poll() else "")
        server_pid = int(line)
        STARTED_PIDS.add(server_pid)
        assert ZMQSERVER in _cmdline(server_pid)
        assert _ppid(server_pid) == child.pid
        assert _is_live_server(server_pid)
        if mode in ("exit", "raise"):
            child.stdin.write("go\n")
            child.stdin.flush()
        else:
            time.sleep(0.3)  # let the child reach its sleep
            sig = {"sigint": signal.SIGINT, "sigterm": signal.SIGTERM, "sigkill": signal.SIGKILL}
            child.send_signal(sig[mode])
        _, stderr = child.communicate(timeout=30)
        expected_rc = {
            "exit": 0,
            "raise": 1,
            "sigint": -signal.SIGINT,  # KeyboardInterrupt, re-raised as the signal
            "sigterm": 128 + signal.SIGTERM,
            "sigkill": -signal.SIGKILL,
        }[mode]
        assert child.returncode == expected_rc, stderr
        if mode == "raise":
            assert "RuntimeError: uncaught on purpose" in stderr
        if mode == "sigint":
            assert "KeyboardInterrupt" in stderr
        assert _wait_gone(server_pid, timeout=10.0), (
            f"server {server_pid} outlived its parent ({mode}): state {_proc_state(server_pid)}"
        )
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
        if server_pid is not None:
            _kill_if_server(server_pid)


def test_server_started_in_a_thread_survives_the_thread():
    box: list[MeshcatServer] = []
    worker = threading.Thread(target=lambda: box.append(MeshcatServer().start()))
    worker.start()
    worker.join()
    server = box[0]
    try:
        time.sleep(1.0)
        assert server.running
        assert _is_live_server(server.pid)
    finally:
        server.stop()


# ------------------------------------------------------------------------------------------
# 7. MeshcatServer's own lifetime


def test_server_context_manager_urls_and_stop():
    with MeshcatServer() as server:
        assert server.running
        pid = server.pid
        assert pid is not None and _is_live_server(pid)
        assert server in running_servers()
        web = urllib.parse.urlsplit(server.web_url)
        assert web.scheme == "http" and web.hostname == "127.0.0.1" and web.port
        zmq = urllib.parse.urlsplit(server.zmq_url)
        assert zmq.scheme == "tcp" and zmq.hostname == "127.0.0.1" and zmq.port
        with urllib.request.urlopen(server.web_url, timeout=10) as response:
            assert response.status == 200
            assert b"meshcat" in response.read().lower()
        assert server.start() is server and server.pid == pid  # start is idempotent
    assert not server.running
    assert server.pid is None
    assert server not in running_servers()
    assert _wait_gone(pid, timeout=5.0)


def test_server_context_manager_stops_when_the_body_raises():
    pid = None
    with pytest.raises(RuntimeError, match="inside"), MeshcatServer() as server:
        pid = server.pid
        assert _is_live_server(pid)
        raise RuntimeError("inside the with block")
    assert pid is not None
    assert not server.running
    assert _wait_gone(pid, timeout=5.0)


def test_server_stop_is_idempotent():
    MeshcatServer().stop()  # never started
    server = MeshcatServer().start()
    pid = server.pid
    server.stop()
    server.stop()
    assert not server.running and server.pid is None
    assert _wait_gone(pid, timeout=5.0)
    restarted = server.start()  # a stopped server can start again
    assert restarted.running and restarted.pid != pid
    stop_all_servers()
    stop_all_servers()
    assert not server.running
    assert running_servers() == []
