"""Tests of smc_pin.trajectories: analytic derivatives, closed forms, continuous joints, errors."""

from __future__ import annotations

import math
import pathlib
import sysconfig
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from smc_pin.errors import ConfigurationError, InputError, SmcPinError
from smc_pin.trajectories import (
    JointReference,
    JointTrajectory,
    PaperTrajectory,
    QuinticTrajectory,
    SinusoidTrajectory,
    WaypointTrajectory,
)

H = 1e-5
RTOL = 1e-6
URDF_SUBDIR = "share/example-robot-data/robots/double_pendulum_description/urdf"


def _urdf(name: str) -> pathlib.Path:
    candidates = [pathlib.Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"]
    candidates += [p for p in pathlib.Path(pin.__file__).parents if p.name == "cmeel.prefix"]
    for prefix in candidates:
        path = prefix / URDF_SUBDIR / name
        if path.is_file():
            return path
    pytest.skip(f"example-robot-data URDF {name} not found")


@pytest.fixture(scope="module")
def continuous_model() -> pin.Model:
    model = pin.buildModelFromUrdf(str(_urdf("double_pendulum_continuous.urdf")))
    assert (model.nq, model.nv) == (4, 2)
    return model


@pytest.fixture(scope="module")
def revolute_model() -> pin.Model:
    model = pin.buildModelFromUrdf(str(_urdf("double_pendulum.urdf")))
    assert (model.nq, model.nv) == (2, 2)
    return model


def _config_from_angles(model: pin.Model, angles: list[float] | np.ndarray) -> np.ndarray:
    return np.asarray(pin.integrate(model, pin.neutral(model), np.asarray(angles, dtype=float)))


def _angles(q: np.ndarray) -> np.ndarray:
    """Joint angles [rad] of a configuration of the continuous double pendulum (cos, sin)."""
    return np.asarray(np.arctan2(q[1::2], q[0::2]), dtype=float)


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def _assert_close(actual: np.ndarray, expected: np.ndarray, scale: float = 1.0) -> None:
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale)


def check_derivatives(traj: JointTrajectory, times: np.ndarray) -> None:
    """v and a agree with central finite differences of q and v."""
    model = traj.model
    for t in times:
        ref = traj(float(t))
        qp, qm = traj(t + H).q, traj(t - H).q
        if model is None:
            dq = qp - qm
        else:
            dq = pin.difference(model, qm, qp)
        scale = max(1.0, float(np.max(np.abs(ref.v))), float(np.max(np.abs(ref.a))))
        _assert_close(ref.v, dq / (2.0 * H), scale)
        _assert_close(ref.a, (traj(t + H).v - traj(t - H).v) / (2.0 * H), scale)


def check_shapes(traj: JointTrajectory, t: float) -> None:
    ref = traj(t)
    assert isinstance(ref, JointReference)
    assert ref.q.shape == (traj.nq,)
    assert ref.v.shape == (traj.nv,)
    assert ref.a.shape == (traj.nv,)
    delta, ddelta, dddelta = traj.offset(t)
    assert delta.shape == ddelta.shape == dddelta.shape == (traj.nv,)


RNG_TIMES = np.random.default_rng(0).uniform(-1.0, 6.0, size=6)


# --------------------------------------------------------------------------- base class


def test_base_is_abstract() -> None:
    with pytest.raises(TypeError):
        JointTrajectory([0.0])  # type: ignore[abstract]


def test_custom_subclass_uses_offset() -> None:
    class Ramp(JointTrajectory):
        @property
        def duration(self) -> float:
            return math.inf

        def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return np.full(2, t), np.ones(2), np.zeros(2)

    traj = Ramp([1.0, 2.0])
    ref = traj(0.5)
    np.testing.assert_array_equal(ref.q, [1.5, 2.5])
    np.testing.assert_array_equal(ref.v, [1.0, 1.0])
    assert (traj.nq, traj.nv) == (2, 2)
    assert traj.model is None
    q0 = traj.q0
    q0[0] = 99.0
    np.testing.assert_array_equal(traj.q0, [1.0, 2.0])  # a copy


def test_errors_are_rooted() -> None:
    assert issubclass(ConfigurationError, SmcPinError)
    assert issubclass(InputError, SmcPinError)


# --------------------------------------------------------------------------- paper


def test_paper_closed_form() -> None:
    traj = PaperTrajectory()
    c, w = np.deg2rad(52.5), 1.26
    ref0 = traj(0.0)
    np.testing.assert_allclose(ref0.q, [-np.pi / 2, -np.pi / 2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(ref0.v, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(ref0.a, [c * w * w] * 2, rtol=1e-14)
    ref_half = traj(np.pi / 1.26)
    np.testing.assert_allclose(ref_half.q, np.deg2rad([-90.0 + 105.0] * 2), rtol=1e-12)
    np.testing.assert_allclose(ref_half.v, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ref_half.a, [-c * w * w] * 2, rtol=1e-12)
    # q(t) = -90 deg + 52.5 deg (1 - cos 1.26 t) everywhere
    for t in RNG_TIMES:
        expected = np.deg2rad(-90.0 + 52.5 * (1.0 - np.cos(1.26 * t)))
        np.testing.assert_allclose(traj(t).q, [expected] * 2, rtol=1e-12)
    assert traj.duration == math.inf
    assert traj.period == pytest.approx(2 * np.pi / 1.26)
    check_shapes(traj, 0.3)


def test_paper_derivatives() -> None:
    check_derivatives(PaperTrajectory(), RNG_TIMES)


def test_paper_with_models(revolute_model: pin.Model, continuous_model: pin.Model) -> None:
    plain = PaperTrajectory()
    rev = PaperTrajectory(revolute_model)
    cont = PaperTrajectory(continuous_model)
    assert cont.nq == 4 and cont.nv == 2
    for t in RNG_TIMES:
        np.testing.assert_allclose(rev(t).q, plain(t).q, rtol=1e-12)
        np.testing.assert_allclose(_angles(cont(t).q), _wrap(plain(t).q), atol=1e-12)
        np.testing.assert_allclose(cont(t).v, plain(t).v, rtol=1e-12)
    check_derivatives(cont, RNG_TIMES[:3])


def test_paper_rejects_wrong_model() -> None:
    model = pin.buildSampleModelManipulator()
    with pytest.raises(ConfigurationError):
        PaperTrajectory(model)


# --------------------------------------------------------------------------- sinusoid


def test_sinusoid_values_and_derivatives() -> None:
    q0 = np.array([0.1, -0.2, 0.3])
    traj = SinusoidTrajectory(q0, [0.5, 1.0, -0.3], [0.5, 0.25, 1.0], phase=[0.0, 1.0, -2.0])
    assert traj.duration == math.inf
    t = 0.7
    arg = 2 * np.pi * np.array([0.5, 0.25, 1.0]) * t + np.array([0.0, 1.0, -2.0])
    np.testing.assert_allclose(traj(t).q, q0 + np.array([0.5, 1.0, -0.3]) * np.sin(arg))
    check_shapes(traj, t)
    check_derivatives(traj, RNG_TIMES)


def test_sinusoid_scalar_broadcast() -> None:
    traj = SinusoidTrajectory([0.0, 0.0], 0.2, 2.0)
    np.testing.assert_array_equal(traj.amplitude, [0.2, 0.2])
    np.testing.assert_array_equal(traj.frequency, [2.0, 2.0])
    np.testing.assert_array_equal(traj.phase, [0.0, 0.0])
    np.testing.assert_allclose(traj(0.125).q, [0.2, 0.2])  # sin(pi/2)


def test_sinusoid_continuous_joints(continuous_model: pin.Model) -> None:
    theta0 = np.array([0.3, -1.0])
    q0 = _config_from_angles(continuous_model, theta0)
    amp, freq, phase = np.array([2.5, 3.0]), np.array([0.4, 0.3]), np.array([0.2, -0.5])
    traj = SinusoidTrajectory(q0, amp, freq, phase, model=continuous_model)
    assert (traj.nq, traj.nv) == (4, 2)
    for t in np.linspace(0.0, 5.0, 21):
        q = traj(t).q
        np.testing.assert_allclose(q[0::2] ** 2 + q[1::2] ** 2, 1.0, atol=1e-12)
        theta = theta0 + amp * np.sin(2 * np.pi * freq * t + phase)
        np.testing.assert_allclose(_wrap(_angles(q) - theta), 0.0, atol=1e-12)
    check_derivatives(traj, RNG_TIMES)


# --------------------------------------------------------------------------- quintic


def test_quintic_endpoints_and_hold() -> None:
    qs, qg = np.array([0.0, 1.0]), np.array([1.0, -1.0])
    traj = QuinticTrajectory(qs, qg, duration=2.0, t_start=0.5)
    assert traj.duration == 2.0 and traj.t_start == 0.5 and traj.t_end == 2.5
    for t in (-1.0, 0.0, 0.5):
        ref = traj(t)
        np.testing.assert_array_equal(ref.q, qs)
        np.testing.assert_array_equal(ref.v, 0.0)
        np.testing.assert_array_equal(ref.a, 0.0)
    for t in (2.5, 3.0, 100.0):
        ref = traj(t)
        np.testing.assert_allclose(ref.q, qg, atol=1e-15)
        np.testing.assert_array_equal(ref.v, 0.0)
        np.testing.assert_array_equal(ref.a, 0.0)
    mid = traj(1.5)
    np.testing.assert_allclose(mid.q, (qs + qg) / 2)
    np.testing.assert_allclose(mid.v, 1.875 * (qg - qs) / 2.0)
    np.testing.assert_allclose(mid.a, 0.0, atol=1e-14)
    np.testing.assert_array_equal(traj.q_goal, qg)


def test_quintic_continuity_at_ends() -> None:
    traj = QuinticTrajectory([0.0, 1.0], [1.0, -1.0], duration=2.0, t_start=0.5)
    eps = 1e-6
    for t_edge in (0.5, 2.5):
        before, after = traj(t_edge - eps), traj(t_edge + eps)
        np.testing.assert_allclose(before.q, after.q, atol=1e-12)
        np.testing.assert_allclose(before.v, after.v, atol=1e-10)
        np.testing.assert_allclose(before.a, after.a, atol=1e-4)


def test_quintic_derivatives() -> None:
    traj = QuinticTrajectory([0.0, 1.0, -0.5], [1.0, -1.0, 2.0], duration=3.0, t_start=1.0)
    check_derivatives(traj, np.random.default_rng(0).uniform(1.0, 4.0, size=6))


def test_quintic_continuous_joints(continuous_model: pin.Model) -> None:
    qs = _config_from_angles(continuous_model, [3.0, 0.0])
    qg = _config_from_angles(continuous_model, [-3.0, 1.0])  # shortest way: +2pi-6 on joint 1
    traj = QuinticTrajectory(qs, qg, duration=1.0, model=continuous_model)
    np.testing.assert_allclose(traj(1.0).q, qg, atol=1e-12)
    np.testing.assert_allclose(traj.offset(2.0)[0], [2 * np.pi - 6.0, 1.0], atol=1e-12)
    check_derivatives(traj, np.random.default_rng(0).uniform(0.0, 1.0, size=4))


# --------------------------------------------------------------------------- waypoints


WPS = np.array([[0.0, 0.0, 1.0], [1.0, -0.5, 0.0], [0.5, 0.5, 0.5], [-1.0, 2.0, 0.0]])
TIMES = np.array([0.5, 1.5, 2.0, 4.0])


def test_waypoint_passes_through_and_holds() -> None:
    traj = WaypointTrajectory(WPS, TIMES)
    assert traj.t_start == 0.5 and traj.duration == 3.5 and traj.t_end == 4.0
    for wp, t in zip(WPS, TIMES, strict=True):
        np.testing.assert_allclose(traj(t).q, wp, atol=1e-12)
    for t, wp in ((0.5, WPS[0]), (0.0, WPS[0]), (-3.0, WPS[0]), (4.0, WPS[-1]), (9.0, WPS[-1])):
        ref = traj(t)
        np.testing.assert_allclose(ref.q, wp, atol=1e-12)
        np.testing.assert_allclose(ref.v, 0.0, atol=1e-12)
    np.testing.assert_array_equal(traj(9.0).a, 0.0)
    check_shapes(traj, 1.0)


def test_waypoint_derivatives() -> None:
    traj = WaypointTrajectory(WPS, TIMES)
    check_derivatives(traj, np.random.default_rng(0).uniform(0.6, 3.9, size=6))


def test_waypoint_c2_across_knots() -> None:
    traj = WaypointTrajectory(WPS, TIMES)
    for t in TIMES[1:-1]:
        # finite differences straddling the knot: q' and q'' are continuous there
        ref = traj(t)
        np.testing.assert_allclose((traj(t + H).q - traj(t - H).q) / (2 * H), ref.v, rtol=1e-6)
        np.testing.assert_allclose(
            (traj(t + H).q - 2 * ref.q + traj(t - H).q) / H**2, ref.a, rtol=1e-4, atol=1e-4
        )
        eps = 1e-7
        np.testing.assert_allclose(traj(t - eps).a, traj(t + eps).a, atol=1e-5)
        np.testing.assert_allclose(traj(t + eps).v - traj(t - eps).v, 2 * eps * ref.a, atol=1e-10)


def test_waypoint_two_points_is_rest_to_rest() -> None:
    traj = WaypointTrajectory([[0.0], [1.0]], [0.0, 2.0])
    np.testing.assert_allclose(traj(1.0).q, [0.5])
    np.testing.assert_allclose(traj(0.0).v, [0.0], atol=1e-14)
    np.testing.assert_allclose(traj(2.0).v, [0.0], atol=1e-14)


def test_waypoint_continuous_joints(continuous_model: pin.Model) -> None:
    angles = np.array([[0.0, 0.0], [2.5, -1.0], [-2.5, 1.0], [1.0, 3.0]])
    wps = np.stack([_config_from_angles(continuous_model, a) for a in angles])
    times = np.array([0.0, 1.0, 2.0, 3.5])
    traj = WaypointTrajectory(wps, times, model=continuous_model)
    assert (traj.nq, traj.nv) == (4, 2)
    for wp, t in zip(wps, times, strict=True):
        np.testing.assert_allclose(traj(t).q, wp, atol=1e-12)
    # 2.5 -> -2.5 on joint 1 is unwrapped: the short way, +(2pi - 5), not -5
    np.testing.assert_allclose(traj.offset(2.0)[0][0], 2.5 + 2 * np.pi - 5.0, atol=1e-12)
    for t in np.linspace(-0.5, 4.0, 19):
        q = traj(t).q
        np.testing.assert_allclose(q[0::2] ** 2 + q[1::2] ** 2, 1.0, atol=1e-12)
    check_derivatives(traj, np.random.default_rng(0).uniform(0.1, 3.4, size=6))


# --------------------------------------------------------------------------- errors


def _sinusoid() -> JointTrajectory:
    return SinusoidTrajectory([0.0, 0.0], 0.1, 1.0)


def _quintic() -> JointTrajectory:
    return QuinticTrajectory([0.0], [1.0], 1.0)


def _waypoint() -> JointTrajectory:
    return WaypointTrajectory(WPS, TIMES)


@pytest.mark.parametrize("make", [PaperTrajectory, _sinusoid, _quintic, _waypoint])
@pytest.mark.parametrize("bad_t", [float("nan"), float("inf"), -float("inf"), "abc", None])
def test_bad_time_raises(make: Callable[[], JointTrajectory], bad_t: object) -> None:
    traj = make()
    with pytest.raises(InputError):
        traj(bad_t)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        traj.offset(bad_t)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "build",
    [
        lambda m: SinusoidTrajectory([0.0, 0.0], 0.1, 1.0, model=m),  # nq = 4 expected
        lambda m: SinusoidTrajectory([1.0, 0.0, 0.5, 0.0], 0.1, 1.0, model=m),  # not normalized
        lambda m: SinusoidTrajectory([1.0, 0.0, np.nan, 0.0], 0.1, 1.0, model=m),
        lambda m: SinusoidTrajectory([1.0, 0.0, 1.0, 0.0], [0.1, 0.2, 0.3], 1.0, model=m),
        lambda m: QuinticTrajectory([1.0, 0.0, 1.0, 0.0], [1.0, 0.0], 1.0, model=m),
        lambda m: WaypointTrajectory([[1.0, 0.0], [1.0, 0.0]], [0.0, 1.0], model=m),
    ],
)
def test_bad_model_shapes(
    continuous_model: pin.Model, build: Callable[[pin.Model], object]
) -> None:
    with pytest.raises(ConfigurationError):
        build(continuous_model)


@pytest.mark.parametrize(
    "build",
    [
        lambda: SinusoidTrajectory([], 0.1, 1.0),
        lambda: SinusoidTrajectory([[0.0, 0.0]], 0.1, 1.0),
        lambda: SinusoidTrajectory([0.0, np.inf], 0.1, 1.0),
        lambda: SinusoidTrajectory([0.0, 0.0], [0.1, np.nan], 1.0),
        lambda: SinusoidTrajectory([0.0, 0.0], [0.1, 0.2, 0.3], 1.0),
        lambda: SinusoidTrajectory([0.0, 0.0], 0.1, 0.0),
        lambda: SinusoidTrajectory([0.0, 0.0], 0.1, [1.0, -1.0]),
        lambda: SinusoidTrajectory([0.0, 0.0], 0.1, np.inf),
        lambda: SinusoidTrajectory([0.0, 0.0], 0.1, 1.0, phase=[0.0, 1.0, 2.0]),
        lambda: QuinticTrajectory([0.0, 0.0], [1.0, 1.0], -1.0),
        lambda: QuinticTrajectory([0.0, 0.0], [1.0, 1.0], 0.0),
        lambda: QuinticTrajectory([0.0, 0.0], [1.0, 1.0], np.nan),
        lambda: QuinticTrajectory([0.0, 0.0], [1.0, 1.0, 1.0], 1.0),
        lambda: QuinticTrajectory([0.0, 0.0], [1.0, 1.0], 1.0, t_start=np.nan),
        lambda: WaypointTrajectory([[0.0, 0.0], [1.0, 1.0]], [0.0, 0.0]),
        lambda: WaypointTrajectory([[0.0], [1.0], [2.0]], [0.0, 2.0, 1.0]),
        lambda: WaypointTrajectory([[0.0], [1.0], [2.0]], [0.0, 1.0]),
        lambda: WaypointTrajectory([[0.0, 0.0]], [0.0]),
        lambda: WaypointTrajectory([0.0, 1.0], [0.0, 1.0]),
        lambda: WaypointTrajectory([[0.0], [np.nan]], [0.0, 1.0]),
        lambda: WaypointTrajectory([[0.0], [1.0]], [0.0, np.inf]),
        lambda: WaypointTrajectory([[0.0], [1.0]], [[0.0, 1.0]]),
    ],
)
def test_bad_arguments(build: Callable[[], object]) -> None:
    with pytest.raises(ConfigurationError):
        build()
