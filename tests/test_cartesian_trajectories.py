"""Tests of smc_pin.trajectories.cartesian: analytic twists against finite differences, shapes
of the curves, starting at a robot frame, and errors."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import Robot, load_robot
from smc_pin.errors import ConfigurationError, InputError, SmcPinError
from smc_pin.trajectories import (
    CartesianReference,
    CartesianTrajectory,
    CircleTrajectory,
    FigureEightTrajectory,
    HeldOrientation,
    LineTrajectory,
    SlerpOrientation,
    frame_pose,
    start_at_frame,
)

H = 1e-5
RTOL = 1e-6
ATOL = 1e-9
PERTURBATION = 1e-4

Reference = Callable[[float], CartesianReference]


def _rng() -> np.random.Generator:
    return np.random.default_rng(0)


def _random_rotation(rng: np.random.Generator, max_angle: float = 2.5) -> np.ndarray:
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    return np.asarray(pin.exp3(rng.uniform(0.3, max_angle) * axis))


def _random_axes(rng: np.random.Generator) -> np.ndarray:
    R = _random_rotation(rng)
    return np.array([R[:, 0], R[:, 1]])


def _finite_differences(traj: Reference, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Twist from central differences of the pose, acceleration from those of the twist."""
    plus, minus = traj(t + H), traj(t - H)
    linear = (plus.pose.translation - minus.pose.translation) / (2.0 * H)
    angular = pin.log3(plus.pose.rotation @ minus.pose.rotation.T) / (2.0 * H)
    acceleration = (plus.twist - minus.twist) / (2.0 * H)
    return np.concatenate([linear, angular]), acceleration


def _assert_block(name: str, analytic: np.ndarray, numeric: np.ndarray) -> None:
    err = float(np.linalg.norm(analytic - numeric))
    tol = RTOL * float(np.linalg.norm(numeric)) + ATOL
    assert err <= tol, f"{name}: |analytic - finite difference| = {err:.3g} > {tol:.3g}"


def check_derivatives(traj: Reference, times: np.ndarray) -> None:
    """Twist and acceleration agree with central finite differences, block by block."""
    for t in times:
        ref = traj(float(t))
        twist_fd, acc_fd = _finite_differences(traj, float(t))
        _assert_block(f"linear velocity at t={t}", ref.twist[:3], twist_fd[:3])
        _assert_block(f"angular velocity at t={t}", ref.twist[3:], twist_fd[3:])
        _assert_block(f"linear acceleration at t={t}", ref.acceleration[:3], acc_fd[:3])
        _assert_block(f"angular acceleration at t={t}", ref.acceleration[3:], acc_fd[3:])


# --- trajectories under test -----------------------------------------------------------------
def _line() -> LineTrajectory:
    rng = _rng()
    R0, R1 = _random_rotation(rng), _random_rotation(rng)
    return LineTrajectory(
        rng.uniform(-1, 1, 3),
        rng.uniform(-1, 1, 3),
        2.0,
        SlerpOrientation(R0, R1, 2.0, t_start=0.5),
        t_start=0.5,
    )


def _line_other_timing() -> LineTrajectory:
    rng = _rng()
    R0, R1 = _random_rotation(rng), _random_rotation(rng)
    return LineTrajectory(
        (0.4, -0.1, 0.6), (0.1, 0.3, 0.2), 1.5, SlerpOrientation(R0, R1, 3.0, t_start=-0.5)
    )


def _circle() -> CircleTrajectory:
    rng = _rng()
    R0, R1 = _random_rotation(rng), _random_rotation(rng)
    return CircleTrajectory(
        (0.3, 0.1, 0.5),
        0.12,
        0.7,
        SlerpOrientation(R0, R1, 2.5, t_start=-0.2),
        axes=_random_axes(rng),
        phase=0.4,
    )


def _figure_eight() -> FigureEightTrajectory:
    rng = _rng()
    R0, R1 = _random_rotation(rng), _random_rotation(rng)
    return FigureEightTrajectory(
        (0.4, -0.2, 0.3),
        0.15,
        0.4,
        SlerpOrientation(R0, R1, 2.0, t_start=0.1),
        axes=_random_axes(rng),
        phase=-0.3,
    )


def _figure_eight_held() -> FigureEightTrajectory:
    return FigureEightTrajectory((0.0, 0.0, 0.8), 0.2, 1.3, _random_rotation(_rng()))


# each with sample times inside its motion and rotation windows, away from their ends
TRAJECTORIES: dict[str, tuple[Callable[[], CartesianTrajectory], np.ndarray]] = {
    "line": (_line, np.linspace(0.7, 2.3, 9)),
    "line_other_timing": (_line_other_timing, np.linspace(0.2, 1.3, 9)),
    "circle": (_circle, np.linspace(0.0, 2.1, 9)),
    "figure_eight": (_figure_eight, np.linspace(0.3, 1.9, 9)),
    "figure_eight_held": (_figure_eight_held, np.linspace(0.0, 1.0, 9)),
}
TIMES = np.linspace(0.25, 2.15, 9)
BLOCKS = {
    "linear velocity": ("twist", slice(0, 3)),
    "angular velocity": ("twist", slice(3, 6)),
    "linear acceleration": ("acceleration", slice(0, 3)),
    "angular acceleration": ("acceleration", slice(3, 6)),
}


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_derivatives_match_finite_differences(name: str) -> None:
    make, times = TRAJECTORIES[name]
    check_derivatives(make(), times)


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_reference_types_and_shapes(name: str) -> None:
    ref = TRAJECTORIES[name][0]()(0.7)
    assert isinstance(ref, CartesianReference)
    assert isinstance(ref.pose, pin.SE3)
    assert ref.twist.shape == (6,) and ref.acceleration.shape == (6,)
    R = ref.pose.rotation
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


ZERO_BLOCKS = {
    ("figure_eight_held", "angular velocity"),
    ("figure_eight_held", "angular acceleration"),
}


@pytest.mark.parametrize(
    ("name", "block"),
    [(n, b) for n in TRAJECTORIES for b in BLOCKS if (n, b) not in ZERO_BLOCKS],
)
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_tolerances_detect_a_small_error(name: str, block: str, sign: float) -> None:
    """A relative error of 1e-4 in any non-zero block of the twist or acceleration is caught."""
    make, times = TRAJECTORIES[name]
    traj = make()
    field, part = BLOCKS[block]
    assert not all(np.all(getattr(traj(float(t)), field)[part] == 0.0) for t in times)

    def perturbed(t: float) -> CartesianReference:
        ref = traj(t)
        twist, acc = np.array(ref.twist), np.array(ref.acceleration)
        target = twist if field == "twist" else acc
        target[part] *= 1.0 + sign * PERTURBATION
        return CartesianReference(ref.pose, twist, acc)

    check_derivatives(traj, times)
    with pytest.raises(AssertionError, match=block):
        check_derivatives(perturbed, times)


def test_base_is_abstract_and_custom_subclass() -> None:
    with pytest.raises(TypeError):
        CartesianTrajectory()  # type: ignore[abstract]

    class Parabola(CartesianTrajectory):
        @property
        def duration(self) -> float:
            return math.inf

        def position(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return np.array([t, t * t, 0.0]), np.array([1.0, 2 * t, 0.0]), np.array([0, 2.0, 0])

    traj = Parabola()
    ref = traj(1.5)
    np.testing.assert_allclose(ref.pose.rotation, np.eye(3))
    np.testing.assert_allclose(ref.twist, [1, 3, 0, 0, 0, 0])
    np.testing.assert_allclose(ref.acceleration, [0, 2, 0, 0, 0, 0])
    check_derivatives(traj, TIMES)


# --- circle ----------------------------------------------------------------------------------
def test_circle_geometry_and_period() -> None:
    traj = _circle()
    c, r, f = traj.center, traj.radius, traj.frequency
    assert traj.duration == math.inf and traj.period == pytest.approx(1.0 / f)
    n = traj.normal
    speed = 2 * math.pi * f * r
    for t in np.linspace(-1.0, 3.0, 41):
        ref = traj(float(t))
        d = ref.pose.translation - c
        assert np.linalg.norm(d) == pytest.approx(r, rel=1e-12)
        assert abs(d @ n) < 1e-12
        assert np.linalg.norm(ref.twist[:3]) == pytest.approx(speed, rel=1e-12)
        assert abs(ref.twist[:3] @ d) < 1e-12
        np.testing.assert_allclose(ref.acceleration[:3], -((2 * math.pi * f) ** 2) * d, atol=1e-12)
        later = traj(float(t) + traj.period)
        np.testing.assert_allclose(later.pose.translation, ref.pose.translation, atol=1e-12)
        np.testing.assert_allclose(later.twist[:3], ref.twist[:3], atol=1e-12)
    # half a period later the point is diametrically opposite
    half = traj(0.3 + traj.period / 2).pose.translation
    np.testing.assert_allclose(half - c, -(traj(0.3).pose.translation - c), atol=1e-12)


@pytest.mark.parametrize(("plane", "u", "w"), [("xy", 0, 1), ("xz", 0, 2), ("yz", 1, 2)])
def test_circle_from_pose(plane: str, u: int, w: int) -> None:
    rng = _rng()
    pose = pin.SE3(_random_rotation(rng), rng.uniform(-1, 1, 3))
    traj = CircleTrajectory.from_pose(pose, radius=0.05, frequency=0.5, plane=plane)
    start = traj(0.0)
    assert start.pose.isApprox(pose, 1e-12)
    expected = np.zeros(3)
    expected[w] = 2 * math.pi * 0.5 * 0.05  # starts moving along +w
    np.testing.assert_allclose(start.twist[:3], expected, atol=1e-12)
    np.testing.assert_allclose(start.twist[3:], 0.0)
    normal_axis = 3 - u - w
    for t in np.linspace(0.0, 2.0, 17):
        ref = traj(float(t))
        p = ref.pose.translation
        assert p[normal_axis] == pytest.approx(pose.translation[normal_axis], abs=1e-12)
        np.testing.assert_allclose(ref.pose.rotation, pose.rotation, atol=1e-12)
        assert np.linalg.norm(p - traj.center) == pytest.approx(0.05, rel=1e-12)
    np.testing.assert_allclose(traj(2.0).pose.translation, pose.translation, atol=1e-12)
    check_derivatives(traj, TIMES)


def test_circle_axes_are_reorthonormalized() -> None:
    axes = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    axes[1, 0] = 4e-10
    axes[0, 0] += 3e-10
    traj = CircleTrajectory(np.zeros(3), 1.0, 1.0, None, axes=axes)
    a = traj.axes
    np.testing.assert_allclose(a @ a.T, np.eye(2), atol=1e-15)


# --- figure eight ----------------------------------------------------------------------------
def test_figure_eight_shape() -> None:
    traj = _figure_eight_held()
    traj0 = FigureEightTrajectory(traj.center, traj.size, traj.frequency, None, axes=traj.axes)
    c, a, T = traj0.center, traj0.size, traj0.period
    u, w = traj0.axes
    # crosses the center at θ = 0 and θ = π, heading along (u + w) and (−u + w)
    speed = 2 * math.pi * traj0.frequency * a
    for t, heading in ((0.0, u + w), (T / 2, -u + w)):
        ref = traj0(t)
        np.testing.assert_allclose(ref.pose.translation, c, atol=1e-12)
        np.testing.assert_allclose(ref.twist[:3], speed * heading, atol=1e-12)
    coords = []
    for t in np.linspace(0.0, T, 201):
        p = traj0(float(t)).pose.translation - c
        coords.append((p @ u, p @ w))
        assert abs(p @ traj0.normal) < 1e-12
        # point symmetric about the center, mirror symmetric about both axes
        np.testing.assert_allclose(traj0(-float(t)).pose.translation - c, -p, atol=1e-12)
        mirrored_w = traj0(T / 2 - float(t)).pose.translation - c
        np.testing.assert_allclose(mirrored_w @ u, p @ u, atol=1e-12)
        np.testing.assert_allclose(mirrored_w @ w, -(p @ w), atol=1e-12)
        np.testing.assert_allclose(traj0(float(t) + T).pose.translation - c, p, atol=1e-12)
    xy = np.array(coords)
    assert np.max(np.abs(xy[:, 0])) == pytest.approx(a, rel=1e-4)
    assert np.max(np.abs(xy[:, 1])) == pytest.approx(a / 2, rel=1e-3)
    # lemniscate of Gerono: y² = x² (1 − x²) with x, y in units of a
    x, y = xy[:, 0] / a, xy[:, 1] / a
    np.testing.assert_allclose(y**2, x**2 * (1 - x**2), atol=1e-12)


@pytest.mark.parametrize("plane", ["xy", "xz", "yz"])
def test_figure_eight_from_pose(plane: str) -> None:
    rng = _rng()
    pose = pin.SE3(_random_rotation(rng), rng.uniform(-1, 1, 3))
    traj = FigureEightTrajectory.from_pose(pose, size=0.1, frequency=0.25, plane=plane)
    assert traj(0.0).pose.isApprox(pose, 1e-12)
    np.testing.assert_allclose(traj.center, pose.translation)
    normal_axis = {"xy": 2, "xz": 1, "yz": 0}[plane]
    for t in np.linspace(0.0, 4.0, 9):
        p = traj(float(t)).pose.translation
        assert p[normal_axis] == pytest.approx(pose.translation[normal_axis], abs=1e-12)
    check_derivatives(traj, TIMES)


# --- line ------------------------------------------------------------------------------------
def test_line_ends_rest_and_straightness() -> None:
    traj = _line()
    t0, t1 = traj.t_start, traj.t_end
    assert traj.duration == pytest.approx(2.0) and t1 == pytest.approx(t0 + 2.0)
    for t, point in (
        (t0 - 1.0, traj.start),
        (t0, traj.start),
        (t1, traj.goal),
        (t1 + 5, traj.goal),
    ):
        ref = traj(t)
        np.testing.assert_allclose(ref.pose.translation, point, atol=1e-14)
        np.testing.assert_allclose(ref.twist, 0.0, atol=1e-14)
        np.testing.assert_allclose(ref.acceleration, 0.0, atol=1e-14)
    d = traj.goal - traj.start
    progress = []
    for t in np.linspace(t0, t1, 51):
        p = traj(float(t)).pose.translation - traj.start
        assert np.linalg.norm(np.cross(p, d)) < 1e-12
        progress.append(p @ d / (d @ d))
    assert np.all(np.diff(progress) > 0) and progress[25] == pytest.approx(0.5)


def test_line_from_pose() -> None:
    rng = _rng()
    pose = pin.SE3(_random_rotation(rng), rng.uniform(-1, 1, 3))
    held = LineTrajectory.from_pose(pose, (0.1, -0.2, 0.05), 1.5)
    assert held(0.0).pose.isApprox(pose, 1e-14)
    end = held(1.5)
    np.testing.assert_allclose(end.pose.translation, pose.translation + np.array([0.1, -0.2, 0.05]))
    np.testing.assert_allclose(end.pose.rotation, pose.rotation, atol=1e-14)
    np.testing.assert_allclose(held(0.7).twist[3:], 0.0)

    goal = _random_rotation(rng)
    turning = LineTrajectory.from_pose(pose, (0.0, 0.0, 0.3), 2.0, goal_rotation=goal, t_start=1)
    assert turning(1.0).pose.isApprox(pose, 1e-12)
    np.testing.assert_allclose(turning(3.0).pose.rotation, goal, atol=1e-12)
    np.testing.assert_allclose(turning(3.0).twist, 0.0, atol=1e-14)
    check_derivatives(turning, TIMES + 0.5)


def test_default_orientation_is_identity() -> None:
    ref = LineTrajectory(np.zeros(3), np.ones(3), 1.0)(0.5)
    np.testing.assert_allclose(ref.pose.rotation, np.eye(3))
    np.testing.assert_allclose(ref.twist[3:], 0.0)


# --- orientation profiles --------------------------------------------------------------------
def test_held_orientation() -> None:
    R = _random_rotation(_rng())
    held = HeldOrientation(R)
    for t in (-3.0, 0.0, 12.5):
        Rt, w, dw = held(t)
        np.testing.assert_allclose(Rt, R, atol=1e-15)
        np.testing.assert_array_equal(w, 0.0)
        np.testing.assert_array_equal(dw, 0.0)
    Rt[0, 0] = 5.0  # returns a copy
    np.testing.assert_allclose(held(0.0)[0], R, atol=1e-15)


def test_slerp_endpoints_and_geodesic() -> None:
    rng = _rng()
    R0, R1 = _random_rotation(rng), _random_rotation(rng)
    slerp = SlerpOrientation(R0, R1, 2.0, t_start=0.5)
    full = pin.log3(R0.T @ R1)
    assert slerp.angle == pytest.approx(np.linalg.norm(full))
    assert slerp.angle > 0.5
    for t, R in ((-1.0, R0), (0.5, R0), (2.5, R1), (9.0, R1)):
        Rt, w, dw = slerp(t)
        np.testing.assert_allclose(Rt, R, atol=1e-12)
        np.testing.assert_array_equal(w, 0.0)
        np.testing.assert_array_equal(dw, 0.0)
    angles = []
    axis = full / np.linalg.norm(full)
    for t in np.linspace(0.5, 2.5, 41):
        Rt, w, _ = slerp(float(t))
        rel = pin.log3(R0.T @ Rt)
        angle = float(np.linalg.norm(rel))
        angles.append(angle)
        if angle > 1e-9:  # rotates about the fixed axis
            np.testing.assert_allclose(rel / angle, axis, atol=1e-9)
        np.testing.assert_allclose(np.cross(w, R0 @ axis), 0.0, atol=1e-12)
    assert np.all(np.diff(angles) > 0)
    assert angles[0] == pytest.approx(0.0, abs=1e-12)
    assert angles[-1] == pytest.approx(slerp.angle, rel=1e-12)
    assert angles[20] == pytest.approx(slerp.angle / 2, rel=1e-12)  # symmetric quintic


def test_slerp_identical_rotations() -> None:
    R = _random_rotation(_rng())
    Rt, w, dw = SlerpOrientation(R, R, 1.0)(0.5)
    np.testing.assert_allclose(Rt, R, atol=1e-12)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    np.testing.assert_allclose(dw, 0.0, atol=1e-12)


def test_nearly_orthonormal_rotation_is_projected() -> None:
    R = _random_rotation(_rng()) + 1e-8
    held = HeldOrientation(R)
    np.testing.assert_allclose(held.rotation.T @ held.rotation, np.eye(3), atol=1e-14)


# --- robot frames ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_robot("ur5", load_geometry=False)


def _independent_pose(robot: Robot, q: np.ndarray, frame: str) -> pin.SE3:
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.SE3(data.oMf[model.getFrameId(frame)])


def test_frame_pose_matches_forward_kinematics(ur5: Robot) -> None:
    q = ur5.random_configuration(np.random.default_rng(0))
    before = np.array(ur5.data.oMf[ur5.frame_id("tool0")].homogeneous)
    pose = frame_pose(ur5, q, "tool0")
    expected = _independent_pose(ur5, q, "tool0")
    np.testing.assert_allclose(pose.homogeneous, expected.homogeneous, atol=1e-14)
    assert not pose.isApprox(pin.SE3.Identity())
    # the robot's own data is not touched, and the result is a copy
    np.testing.assert_array_equal(ur5.data.oMf[ur5.frame_id("tool0")].homogeneous, before)
    pose.translation = np.zeros(3)
    assert frame_pose(ur5, q, "tool0").isApprox(expected, 1e-14)


def test_start_at_frame_circle(ur5: Robot) -> None:
    q = ur5.random_configuration(np.random.default_rng(0))
    expected = _independent_pose(ur5, q, "tool0")
    traj = start_at_frame(ur5, q, "tool0", "circle", radius=0.05, frequency=0.5)
    assert isinstance(traj, CircleTrajectory)
    start = traj(0.0)
    assert start.pose.isApprox(expected, 1e-12)
    np.testing.assert_allclose(start.twist, [0, 2 * math.pi * 0.5 * 0.05, 0, 0, 0, 0], atol=1e-14)
    np.testing.assert_allclose(traj(2.0).pose.homogeneous, expected.homogeneous, atol=1e-12)


def test_start_at_frame_other_kinds(ur5: Robot) -> None:
    q = ur5.random_configuration(np.random.default_rng(0))
    expected = _independent_pose(ur5, q, "tool0")
    line = start_at_frame(ur5, q, "tool0", "line", displacement=(0, 0, 0.1), duration=1.0)
    eight = start_at_frame(ur5, q, "tool0", "figure8", size=0.1, frequency=0.2, plane="yz")
    assert isinstance(line, LineTrajectory) and isinstance(eight, FigureEightTrajectory)
    for traj in (line, eight):
        assert traj(0.0).pose.isApprox(expected, 1e-12)
    np.testing.assert_allclose(
        line(1.0).pose.translation, expected.translation + np.array([0, 0, 0.1])
    )


def test_start_at_frame_errors(ur5: Robot) -> None:
    q = ur5.neutral()
    with pytest.raises(ConfigurationError, match="line, circle, figure8"):
        start_at_frame(ur5, q, "tool0", "spiral", radius=0.1)
    with pytest.raises(InputError, match="no frame"):
        start_at_frame(ur5, q, "no_such_frame", "circle", radius=0.1, frequency=1.0)
    with pytest.raises(InputError, match=r"shape \(6,\)"):
        frame_pose(ur5, np.zeros(5), "tool0")
    with pytest.raises(InputError):
        frame_pose(ur5, np.full(6, np.nan), "tool0")
    with pytest.raises(ConfigurationError, match="radius"):
        start_at_frame(ur5, q, "tool0", "circle", radius=-0.1, frequency=1.0)
    with pytest.raises(ConfigurationError, match="plane"):
        start_at_frame(ur5, q, "tool0", "circle", radius=0.1, frequency=1.0, plane="xw")


# --- errors ----------------------------------------------------------------------------------
CALLABLES: dict[str, Callable[[], Callable[[float], object]]] = {
    **{name: make for name, (make, _) in TRAJECTORIES.items()},
    "held": lambda: HeldOrientation(np.eye(3)),
    "slerp": lambda: SlerpOrientation(np.eye(3), pin.exp3(np.array([0.0, 0.0, 1.0])), 1.0),
}


@pytest.mark.parametrize("name", list(CALLABLES))
@pytest.mark.parametrize("bad_t", [math.nan, math.inf, -math.inf, "soon", None])
def test_bad_time_raises(name: str, bad_t: object) -> None:
    f = CALLABLES[name]()
    with pytest.raises(InputError, match="finite number of seconds"):
        f(bad_t)  # type: ignore[arg-type]
    if isinstance(f, CartesianTrajectory):
        with pytest.raises(InputError):
            f.position(bad_t)  # type: ignore[arg-type]


ROT = np.eye(3)
SKEWED = np.array([[1.0, 0.0, 0.0], [0.1, 1.0, 0.0]])
REFLECTION = np.diag([1.0, 1.0, -1.0])


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: HeldOrientation(np.ones((3, 3))), "rotation matrix"),
        (lambda: HeldOrientation(REFLECTION), "det"),
        (lambda: HeldOrientation(np.eye(4)), r"\(3, 3\)"),
        (lambda: HeldOrientation(np.full((3, 3), np.nan)), "finite"),
        (lambda: SlerpOrientation(ROT, 2 * ROT, 1.0), "rotation matrix"),
        (lambda: SlerpOrientation(ROT, ROT, 0.0), "positive"),
        (lambda: SlerpOrientation(ROT, ROT, 1.0, t_start=math.nan), "t_start"),
        (lambda: LineTrajectory((0, 0), (1, 1, 1), 1.0), r"shape \(3,\)"),
        (lambda: LineTrajectory((0, 0, 0), (1, 1, math.inf), 1.0), "finite"),
        (lambda: LineTrajectory((0, 0, 0), (1, 1, 1), -1.0), "positive"),
        (lambda: LineTrajectory((0, 0, 0), (1, 1, 1), "long"), "duration"),  # type: ignore[arg-type]
        (lambda: LineTrajectory((0, 0, 0), (1, 1, 1), 1.0, orientation="up"), "orientation"),
        (lambda: LineTrajectory((0, 0, 0), (1, 1, 1), 1.0, np.ones((3, 3))), "rotation"),
        (lambda: CircleTrajectory((0, 0, 0), 0.0, 1.0, ROT), "radius"),
        (lambda: CircleTrajectory((0, 0, 0), 1.0, -1.0, ROT), "frequency"),
        (lambda: CircleTrajectory((0, 0, 0), 1.0, 1.0, ROT, axes=SKEWED), "orthonormal"),
        (lambda: CircleTrajectory((0, 0, 0), 1.0, 1.0, ROT, axes=2 * SKEWED[:1]), r"\(2, 3\)"),
        (
            lambda: CircleTrajectory(
                (0, 0, 0), 1.0, 1.0, ROT, axes=np.array([[1, 0, 0], [1e-8, 1, 0]])
            ),
            "orthonormal",
        ),
        (lambda: CircleTrajectory((0, 0, 0), 1.0, 1.0, ROT, phase=math.nan), "phase"),
        (lambda: FigureEightTrajectory((0, 0, 0), -0.1, 1.0, ROT), "size"),
        (lambda: FigureEightTrajectory((0, 0, 0), 0.1, 0.0, ROT), "frequency"),
        (lambda: CircleTrajectory.from_pose(pin.SE3.Identity(), 0.1, 1.0, plane="zx"), "plane"),
        (lambda: CircleTrajectory.from_pose(np.eye(4), 0.1, 1.0), "SE3"),
        (
            lambda: CircleTrajectory.from_pose(pin.SE3.Identity(), 0.1, 1.0, orientation="free"),
            "hold",
        ),
        (lambda: FigureEightTrajectory.from_pose(pin.SE3.Identity(), 0.1, 1.0, "x"), "plane"),
        (lambda: LineTrajectory.from_pose(pin.SE3.Identity(), (1, 0), 1.0), "displacement"),
        (
            lambda: LineTrajectory.from_pose(pin.SE3.Identity(), (1, 0, 0), 1.0, np.zeros((3, 3))),
            "rotation",
        ),
    ],
)
def test_bad_arguments(build: Callable[[], object], match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        build()


def test_errors_are_rooted() -> None:
    with pytest.raises(SmcPinError):
        CircleTrajectory((0, 0, 0), -1.0, 1.0, None)
    with pytest.raises(ValueError):
        _circle()(math.nan)
