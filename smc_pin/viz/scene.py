"""`RobotScene`: a robot, its desired "ghost" and task paths in meshcat, animated from a run.

The robot is drawn through `pinocchio.visualize.MeshcatVisualizer` with its visual meshes; a
URDF with none (su_leung_2link) gets primitives instead: cylinders along the links and spheres
at the bodies' centres of mass, so the paper's point-mass arm is visible.
"""

from __future__ import annotations

import contextlib
import io
import math
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.robot import Robot
from smc_pin.simulation import SimulationResult

__all__ = ["RobotScene", "primitive_geometry", "tube_mesh"]

_LINK_COLOR = np.array([0.85, 0.55, 0.15, 1.0])
_MASS_COLOR = np.array([0.25, 0.25, 0.3, 1.0])
_GHOST_COLOR = [0.2, 0.55, 1.0, 0.35]
_FOV_DEG = 75.0  # meshcat's default camera: vertical field of view
_ASPECT = 4.0 / 3.0  # the page's width / height assumed for framing
TUBE_POINTS = 600  # the most points a tube path keeps


def _segment(a: np.ndarray, b: np.ndarray) -> pin.SE3:
    """The placement of a z-axis cylinder centred between `a` and `b`, pointing from a to b."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    return pin.SE3(rotation, 0.5 * (a + b))


def _is_primitive(obj: pin.GeometryObject) -> bool:
    import coal

    return isinstance(obj.geometry, coal.ShapeBase)


def primitive_geometry(robot: Robot, radius: float = 0.025) -> pin.GeometryModel:
    """Cylinders for the links and spheres for the masses, for a URDF without meshes.

    Each body gets a cylinder from its joint to every child joint and to every frame fixed on
    it (a tool tip), and a sphere at its centre of mass, of volume proportional to its mass.
    """
    import coal

    model = robot.model
    geometry = pin.GeometryModel()
    max_mass = max(model.inertias[j].mass for j in range(1, model.njoints)) or 1.0
    for jid in range(1, model.njoints):
        children = [c for c in range(1, model.njoints) if model.parents[c] == jid]
        ends = [model.jointPlacements[c].translation for c in children]
        if not ends:  # a last body: draw it to its farthest fixed frame (the tool), once
            tips = [
                f.placement.translation
                for f in model.frames
                if f.parentJoint == jid and f.type != pin.FrameType.JOINT
            ]
            if tips:
                ends = [max(tips, key=lambda p: float(np.linalg.norm(p)))]
        for k, end in enumerate(ends):
            if np.linalg.norm(end) < 1e-6:
                continue
            length = float(np.linalg.norm(end))
            obj = pin.GeometryObject(
                f"link{jid}_{k}",
                jid,
                _segment(np.zeros(3), np.asarray(end)),
                coal.Cylinder(radius, length),
            )
            obj.meshColor = _LINK_COLOR
            geometry.addGeometryObject(obj)
        inertia = model.inertias[jid]
        if inertia.mass > 0:
            r = 2.5 * radius * (inertia.mass / max_mass) ** (1.0 / 3.0)
            obj = pin.GeometryObject(
                f"mass{jid}", jid, pin.SE3(np.eye(3), inertia.lever), coal.Sphere(max(r, radius))
            )
            obj.meshColor = _MASS_COLOR
            geometry.addGeometryObject(obj)
    return geometry


def tube_mesh(
    points: npt.ArrayLike, radius: float, sides: int = 8, dash: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A tube of `radius` [m] around the polyline `points` `(N, 3)`: its vertices and faces.

    A line drawn by WebGL is one pixel wide whatever its material asks; a tube has a width
    in metres, so a path stays legible at any zoom. Each point gets a ring of `sides`
    vertices in the plane normal to the path, the frame carried along by parallel transport
    (no twist); consecutive rings are joined by two triangles per side. With `dash`, only
    every other run of `dash` segments is closed: a dashed tube.

    Returns:
        `(vertices (N·sides, 3) [m], faces (2·(N−1)·sides, 3) vertex indices)`.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    tangents = np.gradient(pts, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-12)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0, 0])
    normal = np.cross(tangents[0], helper)
    normal /= np.linalg.norm(normal)
    angles = 2.0 * np.pi * np.arange(sides) / sides
    rings = []
    for k in range(len(pts)):
        if k:  # parallel transport: remove the new tangent's component
            normal = normal - (normal @ tangents[k]) * tangents[k]
            normal /= max(float(np.linalg.norm(normal)), 1e-12)
        binormal = np.cross(tangents[k], normal)
        ring = np.cos(angles)[:, None] * normal + np.sin(angles)[:, None] * binormal
        rings.append(pts[k] + radius * ring)
    vertices = np.concatenate(rings)
    faces = []
    for k in range(len(pts) - 1):
        if dash is not None and (k // dash) % 2:
            continue
        a, b = k * sides, (k + 1) * sides
        for j in range(sides):
            j1 = (j + 1) % sides
            faces += [(a + j, b + j, b + j1), (a + j, b + j1, a + j1)]
    return vertices, np.asarray(faces, dtype=np.int64).reshape(-1, 3)


class RobotScene:
    """A robot (and optionally its translucent desired ghost) in a meshcat viewer.

    Args:
        robot: the robot to draw (its visual meshes, or primitives when it has none).
        viewer: a `meshcat.Visualizer` (e.g. `MeshcatServer().visualizer()`).
        ghost: also draw a translucent ghost for the desired configuration.
        root: the scene node under which everything is drawn.
    """

    def __init__(
        self, robot: Robot, viewer: Any, *, ghost: bool = True, root: str = "smc_pin"
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.robot = robot
        self.viewer = viewer
        self.root = root
        meshes = robot.visual_model
        has_meshes = meshes is not None and meshes.ngeoms > 0
        visual: pin.GeometryModel = meshes if has_meshes else primitive_geometry(robot)
        self.uses_primitives = not has_meshes
        self._actual = MeshcatVisualizer(robot.model, None, visual)
        self._actual.initViewer(viewer=viewer, loadModel=False)
        with contextlib.redirect_stdout(io.StringIO()):
            self._actual.loadViewerModel(rootNodeName=f"{root}/robot")
        self._ghost = None
        if ghost:
            # a translucent copy. Mesh files (.dae) would keep their own opaque materials
            # (pinocchio 4.1 puts an override material where meshcat does not read it), so
            # the ghost is drawn from the meshes coal already loaded (triangles, scale applied)
            ghost_visual = pin.GeometryModel()
            for source in visual.geometryObjects:
                obj = source.copy()
                if obj.meshPath and not _is_primitive(obj):
                    obj.meshPath = ""
                    obj.meshScale = np.ones(3)
                obj.meshColor = np.array(_GHOST_COLOR)
                ghost_visual.addGeometryObject(obj)
            self._ghost = MeshcatVisualizer(robot.model, None, ghost_visual)
            self._ghost.initViewer(viewer=viewer, loadModel=False)
            with contextlib.redirect_stdout(io.StringIO()):
                self._ghost.loadViewerModel(rootNodeName=f"{root}/ghost")
        self.display(robot.home())
        self.set_camera(self.default_eye(robot))

    @staticmethod
    def default_eye(robot: Robot) -> np.ndarray:
        """A camera position `(3,)` [m, world] that frames the whole arm, seen from the side.

        The reach is the sum of the joint offsets and the tool offset; the eye is 2.2 reaches
        away along (0.35, −1, 0.3), looking at the origin (so a planar arm in the x–z plane
        is seen face on).
        """
        model = robot.model
        reach = sum(
            float(np.linalg.norm(model.jointPlacements[j].translation))
            for j in range(1, model.njoints)
        )
        reach += max(float(np.linalg.norm(f.placement.translation)) for f in model.frames)
        direction = np.array([0.35, -1.0, 0.3])
        return 2.2 * max(reach, 0.3) * direction / np.linalg.norm(direction)

    def swept_points(self, result: SimulationResult, samples: int = 60) -> np.ndarray:
        """World positions `(N, 3)` [m] of every frame at `samples` instants of `result`."""
        model = self.robot.model
        data = model.createData()
        indices = np.unique(np.linspace(0, len(result.t) - 1, samples).round().astype(int))
        points: list[np.ndarray] = []
        for k in indices:
            pin.framesForwardKinematics(model, data, result.q[k])
            points.extend(data.oMf[f].translation.copy() for f in range(model.nframes))
        return np.asarray(points, dtype=float)

    def frame_motion(
        self,
        points: npt.ArrayLike,
        fill: float = 0.5,
        aspect: float = _ASPECT,
        margin: float = 0.1,
        direction: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """Centre the view on `points` `(N, 3)` [m] and fit them to `fill` of it.

        meshcat's orbit controls always look at the world origin of the page (moving
        `/Cameras/default` moves the eye, not what it looks at), so the scene is shifted
        instead: `/meshcat` (everything drawn here) and `/Axes` by minus the centre of the
        points' bounding box. The eye goes along `default_eye`'s direction, at the distance
        where the points' extent across the view (plus `margin`, 10 cm by default, for the
        links' thickness) is `fill` of the view's height (vertical field of view 75°) or of
        its width (`aspect`: width ÷ height of the page, 4:3 by default):
        `d = extent / (2 · fill · tan 37.5°)`. The floor grid goes 1 cm below the
        lowest point; for a planar motion (all points in one plane, the paper's arm) it is
        hidden, so that the arm is not drawn through it. `direction` `(3,)` puts the eye
        along another direction from the centre (a path seen from above).

        Returns:
            The centre `(3,)` [m, world], now at the middle of the view.
        """
        import meshcat.transformations as tf

        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        low, high = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (low + high)
        view = self.default_eye(self.robot) if direction is None else np.asarray(direction, float)
        view = view / np.linalg.norm(view)
        right = np.cross(np.array([0.0, 0.0, 1.0]), view)
        right /= np.linalg.norm(right)
        up = np.cross(view, right)
        offsets = pts - centre
        height = float(np.ptp(offsets @ up)) + margin
        width = float(np.ptp(offsets @ right)) + margin
        half_tan = math.tan(math.radians(_FOV_DEG / 2.0))
        distance = max(height, width / aspect) / (2.0 * fill * half_tan)
        distance += 0.5 * float(np.ptp(offsets @ view))  # the near side of the volume
        self.set_camera(distance * view)
        shift = tf.translation_matrix(-centre)
        self.viewer["/meshcat"].set_transform(shift)
        self.viewer["/Axes"].set_transform(shift)
        spread = pts - pts.mean(axis=0)
        normal = np.linalg.svd(spread, full_matrices=False)[2][-1]
        if float(np.max(np.abs(spread @ normal))) < 1e-6 * max(height, width):
            self.viewer["/Grid"].set_property("visible", False)
        else:
            floor = np.array([0.0, 0.0, low[2] - 0.01]) - centre
            self.viewer["/Grid"].set_transform(tf.translation_matrix(floor))
        return np.asarray(centre, dtype=float)

    def set_camera(self, eye: npt.ArrayLike) -> None:
        """Put meshcat's default camera at `eye` `(3,)` [m, page frame], looking at the origin.

        The page frame is the world frame, shifted by `frame_motion` when it centres a motion.
        """
        x, y, z = (float(c) for c in np.asarray(eye, dtype=float))
        # the camera object lives in meshcat's y-up frame: world (x, y, z) -> (x, z, -y)
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])

    @property
    def node_names(self) -> list[str]:
        """The scene paths of the robot's geometry nodes."""
        names = []
        for obj in self._actual.visual_model.geometryObjects:
            names.append(self._actual.getViewerNodeName(obj, pin.GeometryType.VISUAL))
        return names

    def display(self, q: npt.ArrayLike, q_ghost: npt.ArrayLike | None = None) -> None:
        """Show configuration `q` `(nq,)` (and the ghost at `q_ghost`, default `q`)."""
        qa = np.asarray(q, dtype=float)
        self._actual.display(qa)
        if self._ghost is not None:
            qg = qa if q_ghost is None else np.asarray(q_ghost, dtype=float)
            self._ghost.display(qg if np.all(np.isfinite(qg)) else qa)

    def add_path(
        self,
        name: str,
        points: npt.ArrayLike,
        color: int = 0xFF8800,
        width: float | None = None,
        opacity: float = 1.0,
        dashes: int | None = None,
    ) -> None:
        """A path through `points` `(N, 3)` [m] (world frame), e.g. a frame's path.

        Args:
            name: the node's name under `root/paths`.
            points: the path; rows that are not finite are skipped.
            color: its colour (0xRRGGBB).
            width: a tube of this diameter [m] (`tube_mesh`, unlit so its colour is exact),
                legible at any zoom; None: a WebGL line, one pixel wide.
            opacity: below 1, the tube is translucent.
            dashes: a dashed tube of about this many dashes (None: solid).

        A tube keeps at most `TUBE_POINTS` of the points, evenly spaced in index (a 6 s run
        at 1 kHz has 6,000).
        """
        import meshcat.geometry as g

        pts = np.asarray(points, dtype=float)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) < 2:
            return
        node = self.viewer[f"{self.root}/paths/{name}"]
        if width is None:
            points32 = pts.T.astype(np.float32)
            node.set_object(g.Line(g.PointsGeometry(points32), g.LineBasicMaterial(color=color)))
            return
        keep = np.unique(np.linspace(0, len(pts) - 1, min(len(pts), TUBE_POINTS)).round())
        pts = pts[keep.astype(int)]
        dash = None if dashes is None else max(1, len(pts) // (2 * dashes))
        vertices, faces = tube_mesh(pts, 0.5 * float(width), dash=dash)
        material = g.MeshBasicMaterial(
            color=color, opacity=opacity, transparent=opacity < 1.0, depthWrite=opacity >= 1.0
        )
        node.set_object(g.TriangularMeshGeometry(vertices, faces), material)

    def animation(self, result: SimulationResult, fps: float = 30.0, speed: float = 1.0) -> Any:
        """A meshcat `Animation` of `result`, subsampled to `fps` frames per second of play.

        Args:
            result: the run (its `q`, and `q_d` for the ghost).
            fps: displayed frames per second; one frame per `speed / fps` seconds of the run.
            speed: playback speed (1 = real time).

        Returns:
            The animation; its frame count is `len(sample_indices(result, fps, speed))`.
        """
        from meshcat.animation import Animation

        anim = Animation(default_framerate=fps)
        for frame_number, k in enumerate(self.sample_indices(result, fps, speed)):
            with anim.at_frame(self.viewer, frame_number) as frame:
                self._with_viewer(frame, result.q[k], result.q_d[k])
        return anim

    @staticmethod
    def sample_indices(
        result: SimulationResult, fps: float = 30.0, speed: float = 1.0
    ) -> np.ndarray:
        """The samples of `result` shown, one per displayed frame."""
        step = max(1, round(speed / (fps * result.control_dt)))
        return np.arange(0, len(result.t), step)

    def _with_viewer(self, viewer: Any, q: np.ndarray, q_ghost: np.ndarray) -> None:
        """Display through another viewer object (an animation frame)."""
        visualizers = [self._actual] + ([self._ghost] if self._ghost is not None else [])
        saved = [v.viewer for v in visualizers]
        try:
            for v in visualizers:
                v.viewer = viewer
            self.display(q, q_ghost)
        finally:
            for v, old in zip(visualizers, saved, strict=True):
                v.viewer = old

    def play(self, anim: Any, repetitions: int = 1) -> None:
        """Send `anim` to the viewer and play it."""
        self.viewer.set_animation(anim, play=True, repetitions=repetitions)
