"""Failing safely: bad URDFs, fuzzed URDFs, bad step inputs, limits, long-run adaptation."""

from __future__ import annotations

import copy
import math
import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smc_pin import (
    InputError,
    JointSMC,
    RobotLoadError,
    SinusoidTrajectory,
    SlotineLiRegressor,
    SmcPinError,
    load_robot,
    simulate,
)
from smc_pin.benchmarks.safety import eta_long_run
from smc_pin.controllers import ComputedTorque, DriveSpec, LawOptions

from .conftest import cached_robot

REPO = Path(__file__).resolve().parent.parent
SU_LEUNG = (REPO / "robots" / "su_leung_2link.urdf").read_text()
FUZZ_EXAMPLES = int(os.environ.get("SMC_PIN_FUZZ_EXAMPLES", "150"))

BAD_URDFS = {
    "not xml": ("hello <<<", "not XML"),
    "empty": ("", "not XML"),
    "not a urdf": ("<?xml version='1.0'?><html><body/></html>", "not a URDF"),
    "truncated": (SU_LEUNG[: len(SU_LEUNG) // 2], "not XML"),
    "no movable joint": (SU_LEUNG.replace('type="revolute"', 'type="fixed"'), "no movable joint"),
    "kinematic loop": (
        SU_LEUNG.replace(
            "</robot>",
            '<joint name="loop" type="revolute"><parent link="link2"/><child link="link1"/>'
            '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            "</robot>",
        ),
        "kinematic loop",
    ),
    "NaN mass": (SU_LEUNG.replace('<mass value="0.5"/>', '<mass value="nan"/>', 1), "mass"),
    "negative mass": (SU_LEUNG.replace('<mass value="0.5"/>', '<mass value="-1"/>', 1), "mass"),
    "huge mass": (SU_LEUNG.replace('<mass value="0.5"/>', '<mass value="1e300"/>', 1), "mass"),
    "inertia not PSD": (
        SU_LEUNG.replace(
            'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',
            'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="-5"',
            1,
        ),
        "positive semi-definite",
    ),
    "inertia triangle": (
        SU_LEUNG.replace(
            'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',
            'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="5"',
            1,
        ),
        "triangle",
    ),
    "zero axis": (SU_LEUNG.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>', 1), "axis"),
    "floating root": (SU_LEUNG.replace('type="revolute"', 'type="floating"', 1), "fixed-base"),
    "limits reversed": (
        SU_LEUNG.replace('lower="-6.2832" upper="6.2832"', 'lower="1" upper="-1"', 1),
        "limits",
    ),
}


@pytest.mark.parametrize("case", list(BAD_URDFS))
def test_bad_urdf_gives_a_clear_smc_pin_error(tmp_path, case):
    text, fragment = BAD_URDFS[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(RobotLoadError) as info:
            load_robot(path)
    assert isinstance(info.value, SmcPinError)
    assert fragment and fragment in str(info.value)


def test_link_without_inertial_warns(tmp_path):
    text = SU_LEUNG.replace(
        """    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>""",
        "",
        1,
    )
    path = tmp_path / "bare.urdf"
    path.write_text(text)
    with pytest.warns(UserWarning, match="no <inertial>"):
        robot = load_robot(path)
    assert robot.model.inertias[1].mass == 0.0


def test_mimic_joint_warns_unless_locked(tmp_path):
    full = cached_robot("panda_fingers")
    assert full.nv == 9  # the mimicking finger is an independent joint
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_robot("panda", load_geometry=False)  # fingers locked: no warning
    assert not [w for w in caught if "mimic" in str(w.message)]
    with pytest.warns(UserWarning, match="mimic"):
        load_robot("panda_fingers", load_geometry=False)


# --- fuzzing ------------------------------------------------------------------------------

_NUMBERS = st.sampled_from(
    ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "1e-300", "abc", "", "1 2", "0 0 0 0"]
)


def _mutate(tree: ET.ElementTree, data: st.DataObject) -> str:
    root = copy.deepcopy(tree.getroot())
    elements = list(root.iter())
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        elements = list(root.iter())
        target = data.draw(st.sampled_from(elements), label="element")
        action = data.draw(
            st.sampled_from(["drop", "duplicate", "garble", "delete_attr", "number"])
        )
        parent = next((p for p in root.iter() if target in list(p)), None)
        if action == "drop" and parent is not None:
            parent.remove(target)
        elif action == "duplicate" and parent is not None:
            parent.append(copy.deepcopy(target))
        elif target.attrib:
            key = data.draw(st.sampled_from(sorted(target.attrib)), label="attribute")
            if action == "delete_attr":
                del target.attrib[key]
            elif action == "number":
                count = len(target.attrib[key].split())
                values = data.draw(st.lists(_NUMBERS, min_size=1, max_size=max(1, count)))
                target.attrib[key] = " ".join(values)
            else:
                target.attrib[key] = data.draw(st.text(max_size=8), label="text")
    return ET.tostring(root, encoding="unicode")


_TREES = {
    "su_leung_2link": ET.ElementTree(ET.fromstring(SU_LEUNG)),
    "ur5": ET.parse(cached_robot("ur5").urdf_path),
}


@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)
@given(data=st.data(), which=st.sampled_from(sorted(_TREES)))
def test_fuzzed_urdfs_give_success_or_smc_pin_error(tmp_path, data, which):
    path = tmp_path / f"fuzz_{which}.urdf"
    path.write_text(_mutate(_TREES[which], data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            robot = load_robot(path, load_geometry=False)
        except SmcPinError:
            return
        # what loads must be usable: the regressor and the dynamics at rest are finite
        reg = SlotineLiRegressor(robot)
        q = robot.neutral()
        z = np.zeros(robot.nv)
        assert np.all(np.isfinite(reg(q, z, z, z)))
        assert np.all(np.isfinite(pin.rnea(robot.model, robot.data, q, z, z)))


# --- control step inputs ------------------------------------------------------------------

_BAD = st.one_of(
    st.just(np.nan),
    st.just(np.inf),
    st.just(-np.inf),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
    st.text(max_size=3),
    st.none(),
)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(which=st.integers(0, 5), bad=_BAD)
def test_bad_step_inputs_are_rejected_before_any_state_changes(which, bad):
    robot = cached_robot("su_leung_2link")
    ctrl = JointSMC(
        SlotineLiRegressor(robot),
        4.0,
        8.0,
        0.1,
        0.3,
        boundary_layer=0.05,
        robust={"zeta0": 1.0, "zeta1": 1.0},
    )
    good = [
        robot.configuration([0.3, 0.2]),
        np.array([0.1, -0.2]),
        robot.configuration([0.0, 0.0]),
        np.zeros(2),
        np.zeros(2),
        1e-3,
    ]
    ctrl.step(*good)
    before = (ctrl.eta, ctrl.sigma, ctrl.s, ctrl.Phi_T_s, ctrl.q_error)
    args = list(good)
    if which == 5:
        args[5] = bad if not isinstance(bad, list) else -1.0
    else:
        args[which] = bad
    try:
        ctrl.step(*args)
    except InputError:
        after = (ctrl.eta, ctrl.sigma, ctrl.s, ctrl.Phi_T_s, ctrl.q_error)
        for a, b in zip(before, after, strict=True):
            np.testing.assert_array_equal(a, b)
    else:  # only a valid value may pass: two finite floats (q, v, q_d, v_d, a_d of this arm)
        arr = np.asarray(args[which], dtype=float)
        assert which != 5 and arr.shape == (2,) and np.all(np.isfinite(arr)), args[which]


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_non_positive_or_non_finite_dt_rejected(dt):
    robot = cached_robot("ur5")
    ctrl = JointSMC.auto(robot, 1e-3)
    q = robot.home()
    with pytest.raises(InputError, match="dt"):
        ctrl.step(q, np.zeros(6), q, np.zeros(6), np.zeros(6), dt)
    assert np.array_equal(ctrl.eta, ctrl.law.eta0)


# --- limits and adaptation safety ---------------------------------------------------------


def test_torque_limits_never_exceeded_and_eta_frozen_while_saturated():
    robot = cached_robot("ur5")
    limit = 0.5 * robot.effort_limit
    ctrl = JointSMC.auto(robot, 1e-3, torque_limit=limit)
    q0 = robot.home()
    reference = SinusoidTrajectory(q0, 0.4, 0.25, model=robot.model)
    etas, saturated, torques = [], [], []
    original = ctrl.step

    def step(*args):
        tau = original(*args)
        etas.append(ctrl.eta)
        saturated.append(ctrl.saturated)
        torques.append(tau)
        return tau

    ctrl.step = step  # type: ignore[method-assign]
    simulate(
        robot,
        ctrl,
        reference,
        1.0,
        q0=np.asarray(q0) + 0.1,
        progress=False,
    )
    torques_arr = np.array(torques)
    assert np.all(np.abs(torques_arr) <= limit * (1 + 1e-12))
    assert any(saturated) and not all(saturated)
    etas_arr = np.array(etas)
    for k in range(1, len(etas_arr)):
        if saturated[k]:
            np.testing.assert_array_equal(etas_arr[k], etas_arr[k - 1])  # anti-windup


def test_computed_torque_limit_scales_the_whole_vector():
    robot = cached_robot("ur5")
    ctrl = ComputedTorque(robot, 1e4, 1e2, drive=DriveSpec(torque_limit="urdf"))
    q = robot.home()
    tau = ctrl.step(q, np.zeros(6), np.asarray(q) + 0.5, np.zeros(6), np.zeros(6), 1e-3)
    free = ComputedTorque(robot, 1e4, 1e2).step(
        q, np.zeros(6), np.asarray(q) + 0.5, np.zeros(6), np.zeros(6), 1e-3
    )
    assert ctrl.saturated and np.all(np.abs(tau) <= robot.effort_limit * (1 + 1e-12))
    np.testing.assert_allclose(tau / np.linalg.norm(tau), free / np.linalg.norm(free), atol=1e-12)


def _quarters(v_std: float, leakage: float = 0.0) -> list[float]:
    """Σ η̂ at the quarters of a 20 s noisy run of the paper arm (φ = 0.05 rad/s)."""
    run = eta_long_run(20_000, v_std=v_std, leakage=leakage, progress=False)
    assert np.all(np.isfinite(run.eta_sum_quarters))
    return run.eta_sum_quarters


def test_eta_stops_when_noise_stays_inside_the_layer():
    # σ_v = 0.005 rad/s, ten times thinner than the layer: η̂ stops for good (Remark 1)
    quarters = _quarters(0.005)
    assert quarters[-1] - quarters[0] <= 1e-9 * quarters[-1]


def test_eta_drifts_with_noise_as_thick_as_the_layer_unless_leakage_or_cap():
    # σ_v = φ: the paper's law keeps adapting on noise, linearly in time (documented) ...
    plain = _quarters(0.05)
    steps = np.diff(plain)
    assert np.all(steps > 0) and steps[-1] > 0.5 * steps[0]
    # ... leakage keeps the estimates bounded: the last half moves by a few percent at most
    leaky = _quarters(0.05, leakage=0.5)
    assert max(leaky) < plain[-1]
    assert abs(leaky[-1] - leaky[1]) <= 0.1 * leaky[-1]


def test_eta_max_is_respected():
    robot = cached_robot("su_leung_2link")
    ctrl = JointSMC(
        SlotineLiRegressor(robot, "base"), 4.0, 8.0, 50.0, 0.0, options=LawOptions(eta_max=0.2)
    )
    q = robot.configuration([0.5, 0.5])
    for _ in range(50):
        ctrl.step(q, np.ones(2), robot.configuration([0.0, 0.0]), np.zeros(2), np.zeros(2), 1e-3)
    assert np.all(ctrl.eta <= 0.2) and np.any(ctrl.eta == 0.2)


def test_leaving_position_limits_warns_once_per_joint():
    robot = cached_robot("ur5").copy()
    robot.model.lowerPositionLimit = np.full(6, -0.05) + robot.home()
    robot.model.upperPositionLimit = np.full(6, 0.05) + robot.home()

    class Zero(ComputedTorque):
        def step(self, *args):
            return np.zeros(6)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate(
            robot,
            Zero(robot, 1.0, 1.0),
            lambda t: (robot.home(), np.zeros(6), np.zeros(6)),
            1.0,
            q0=robot.home(),
            progress=False,
        )
    messages = [str(w.message) for w in caught if "position limits" in str(w.message)]
    names = [m.split("'")[1] for m in messages]
    assert messages and len(names) == len(set(names))  # once per joint
    assert set(names) <= set(robot.joint_names)
