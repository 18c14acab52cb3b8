"""Self-contained HTML animations of runs, and live playback in a meshcat viewer."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from smc_pin.robot import Robot
from smc_pin.simulation import SimulationResult
from smc_pin.viz.scene import RobotScene
from smc_pin.viz.server import MeshcatServer

__all__ = ["build_scene", "play_live", "write_html"]


#: the desired path's tube diameter, as a share of the path's extent
PATH_WIDTH_SHARE = 0.03


def build_scene(robot: Robot, result: SimulationResult, viewer: object) -> RobotScene:
    """A scene of `robot` with the ghost (joint runs) or the task paths (Cartesian runs).

    The paths are tubes (`RobotScene.add_path` with a width): the desired one orange,
    `PATH_WIDTH_SHARE` of the path's extent across, the actual one blue, dashed and 1.6 times
    as wide around it, so both show even where they coincide. The camera is aimed at
    the centre of the motion and frames it (`RobotScene.frame_motion`).
    """
    joint_run = bool(np.all(np.isfinite(result.q_d)))
    scene = RobotScene(robot, viewer, ghost=joint_run)
    if result.x.shape[1] == 3 and result.x_error.shape[1] > 0:
        from smc_pin.plots import desired_positions

        desired = desired_positions(result)
        finite = desired[np.all(np.isfinite(desired), axis=1)]
        extent = float(np.max(np.ptp(finite, axis=0))) if len(finite) else 0.0
        width = max(PATH_WIDTH_SHARE * extent, 1e-3)
        scene.add_path("desired", desired, color=0xFF8800, width=width)
        scene.add_path("actual", result.x, color=0x2266FF, width=1.6 * width, dashes=30)
    scene.display(result.q[0], result.q_d[0] if joint_run else None)
    scene.frame_motion(scene.swept_points(result))
    return scene


def write_html(
    robot: Robot,
    result: SimulationResult,
    path: str | Path,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    zmq_url: str | None = None,
) -> Path:
    """Write a self-contained HTML page that plays `result` in any browser, with no server.

    A meshcat server is needed to assemble the page (`Visualizer.static_html()`): one is
    started and stopped here unless `zmq_url` names a running one. Frames are subsampled to
    `fps` (30 by default: a 10 s run is 300 frames); the page holds the robot's meshes once
    (about 50 kB for su_leung_2link's primitives, several MB for a meshed arm) and one
    transform per geometry per frame.

    Args:
        robot: the robot of the run (for its geometry).
        result: the run.
        path: the `.html` file to write.
        fps: displayed frames per second.
        speed: playback speed (1 = real time).
        zmq_url: an existing meshcat server to use instead of starting one.

    Returns:
        The file written.
    """
    out = Path(path)
    server = None if zmq_url is not None else MeshcatServer().start()
    try:
        if server is not None:
            viewer = server.visualizer()
        else:
            import meshcat

            viewer = meshcat.Visualizer(zmq_url=zmq_url)
        scene = build_scene(robot, result, viewer)
        scene.play(scene.animation(result, fps=fps, speed=speed), repetitions=0)
        out.write_text(viewer.static_html(), encoding="utf-8")
    finally:
        if server is not None:
            server.stop()
    return out


def play_live(
    robot: Robot,
    result: SimulationResult,
    *,
    zmq_url: str | None = None,
    speed: float = 1.0,
    fps: float = 30.0,
    hold: float = 0.0,
) -> None:
    """Play `result` in a live meshcat viewer, printing the URL to open.

    Starts a local server (stopped on return, Ctrl-C or SIGTERM) unless `zmq_url` names one.

    Args:
        robot: the robot of the run.
        result: the run.
        zmq_url: connect to this server instead of starting one.
        speed: playback speed (1 = real time).
        fps: frames per second sent to the viewer.
        hold: seconds to keep the server up after the playback (to look around).
    """
    server = None if zmq_url is not None else MeshcatServer().start()
    try:
        if server is not None:
            viewer = server.visualizer()
            print(f"meshcat viewer: {server.web_url}")
        else:
            import meshcat

            viewer = meshcat.Visualizer(zmq_url=zmq_url)
            print(f"meshcat viewer: {viewer.url()}")
        scene = build_scene(robot, result, viewer)
        start = time.perf_counter()
        for k in RobotScene.sample_indices(result, fps, speed):
            delay = result.t[k] / speed - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)
            q_ghost = result.q_d[k] if scene._ghost is not None else None
            scene.display(result.q[k], q_ghost)
        if hold > 0:
            time.sleep(hold)
    finally:
        if server is not None:
            server.stop()
