"""Show the motion: meshcat scenes, live playback and self-contained HTML animations."""

from smc_pin.viz.html import build_scene, play_live, write_html
from smc_pin.viz.scene import RobotScene, primitive_geometry
from smc_pin.viz.server import MeshcatServer, running_servers, stop_all_servers

__all__ = [
    "MeshcatServer",
    "RobotScene",
    "build_scene",
    "play_live",
    "primitive_geometry",
    "running_servers",
    "stop_all_servers",
    "write_html",
]
