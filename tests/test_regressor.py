from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, InputError, PaperRegressor, SlotineLiRegressor
from smc_pin.regressor import identify_base_parameters

from .conftest import TEST_ARMS, cached_robot

EXPECTED_BASE_COUNTS = {
    "su_leung_2link": 6,
    "double_pendulum": 6,
    "ur5": 36,
    "panda": 43,
    "xarm7": 43,
}


def _state(robot, rng):
    q = robot.random_configuration(rng)
    v, v_r, a_r = rng.standard_normal((3, robot.nv))
    return q, v, v_r, a_r


def _slotine_li_reference(robot, q, v, v_r, a_r):
    model, data = robot.model, robot.data
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v)
    g = pin.computeGeneralizedGravity(model, data, q)
    return M @ a_r + C @ v_r + g


def test_torque_regressor_identity_with_rnea(arm, rng):
    pi = arm.standard_parameters()
    for _ in range(10):
        q, v, _, a = _state(arm, rng)
        Y = pin.computeJointTorqueRegressor(arm.model, arm.data, q, v, a)
        tau = pin.rnea(arm.model, arm.data, q, v, a)
        np.testing.assert_allclose(Y @ pi, tau, rtol=1e-10, atol=1e-10 * np.abs(tau).max())


@pytest.mark.parametrize("basis", ["standard", "base"])
def test_slotine_li_regressor_matches_crba_coriolis_gravity(arm, basis, rng):
    reg = SlotineLiRegressor(arm, basis)
    alpha = reg.parameters()
    assert reg.robot is arm and alpha.shape == (reg.n_params,)
    worst = 0.0
    for _ in range(10):
        q, v, v_r, a_r = _state(arm, rng)
        Phi = reg(q, v, v_r, a_r)
        assert Phi.shape == (arm.nv, reg.n_params)
        ref = _slotine_li_reference(arm, q, v, v_r, a_r)
        worst = max(worst, np.abs(Phi @ alpha - ref).max() / np.abs(ref).max())
        # with v_r = v it is the inverse dynamics
        tau = pin.rnea(arm.model, arm.data, q, v, a_r)
        np.testing.assert_allclose(reg(q, v, v, a_r) @ alpha, tau, atol=1e-9 * np.abs(tau).max())
    assert worst < 1e-9


def test_two_call_form_equals_three_call_polarization(arm, rng):
    """Φ from two regressor calls equals Y(q, 0, a_r) + ¼ [Y(q, v + v_r, 0) − Y(q, v − v_r, 0)]."""
    reg = SlotineLiRegressor(arm)
    model, data = arm.model, arm.model.createData()
    zero = np.zeros(arm.nv)
    n = 10 * arm.n_bodies
    for _ in range(5):
        q, v, v_r, a_r = _state(arm, rng)
        v, v_r = 3.0 * v, 0.1 * v_r  # unequal sizes: the squares must cancel exactly
        three = pin.computeJointTorqueRegressor(model, data, q, zero, a_r) + 0.25 * (
            pin.computeJointTorqueRegressor(model, data, q, v + v_r, zero)
            - pin.computeJointTorqueRegressor(model, data, q, v - v_r, zero)
        )
        np.testing.assert_allclose(
            reg(q, v, v_r, a_r)[:, :n], three, rtol=0, atol=1e-11 * np.abs(three).max()
        )


def test_measured_velocity_is_inside_coriolis(rng):
    """Φ(q, v, v_r, a_r) differs from Y(q, v_r, a_r) exactly by (C(q, v) − C(q, v_r)) v_r."""
    robot = cached_robot("ur5")
    reg = SlotineLiRegressor(robot)
    pi = reg.parameters()
    q, v, v_r, a_r = _state(robot, rng)
    C_v = pin.computeCoriolisMatrix(robot.model, robot.data, q, v)
    C_r = pin.computeCoriolisMatrix(robot.model, robot.data, q, v_r)
    diff = reg(q, v, v_r, a_r) @ pi - pin.rnea(robot.model, robot.data, q, v_r, a_r)
    np.testing.assert_allclose(diff, (C_v - C_r) @ v_r, atol=1e-10)
    assert np.abs(diff).max() > 1e-3  # the two really differ


def test_property_2_mdot_minus_2c_is_skew(arm, rng):
    model, data = arm.model, arm.data
    h = 1e-6
    for _ in range(5):
        q, v, _, _ = _state(arm, rng)
        M = lambda qq: pin.crba(model, data, qq).copy()  # noqa: E731
        Mp = M(pin.integrate(model, q, h * v))
        Mm = M(pin.integrate(model, q, -h * v))
        Mdot = (np.triu(Mp) + np.triu(Mp, 1).T - np.triu(Mm) - np.triu(Mm, 1).T) / (2 * h)
        C = pin.computeCoriolisMatrix(model, data, q, v)
        N = Mdot - 2 * C
        scale = max(1.0, np.abs(Mdot).max())
        np.testing.assert_allclose(N + N.T, 0, atol=1e-6 * scale)
        assert np.abs(C).max() > 0


@pytest.mark.parametrize("name", list(EXPECTED_BASE_COUNTS))
def test_base_parameter_count_is_stacked_rank(name, rng):
    robot = cached_robot(name)
    reg = SlotineLiRegressor(robot, "base")
    assert reg.base_parameters is not None
    assert reg.n_params == EXPECTED_BASE_COUNTS[name]
    # independent sampling (other seed, other states): the stacked standard regressor's rank
    std = SlotineLiRegressor(robot)
    rows = [std(*_state(robot, rng)) for _ in range(3 * std.n_params // robot.nv + 10)]
    W = np.vstack(rows)
    s = np.linalg.svd(W, compute_uv=False)
    assert int(np.sum(s > 1e-9 * s[0])) == reg.n_params


def test_base_reproduces_standard(arm, rng):
    std = SlotineLiRegressor(arm)
    base = SlotineLiRegressor(arm, "base")
    pi, beta = std.parameters(), base.parameters()
    assert base.n_params < std.n_params
    for _ in range(10):
        args = _state(arm, rng)
        ref = std(*args) @ pi
        assert np.abs(base(*args) @ beta - ref).max() <= 1e-9 * np.abs(ref).max()


def test_base_rank_stable_over_tolerances():
    robot = cached_robot("panda")
    counts = {
        tol: SlotineLiRegressor(robot, "base", tolerance=tol).n_params
        for tol in (1e-6, 1e-9, 1e-12)
    }
    assert set(counts.values()) == {43}, counts


def test_identify_needs_enough_rows():
    with pytest.raises(ConfigurationError, match="rows"):
        identify_base_parameters(np.ones((3, 5)))


@pytest.mark.parametrize("basis", ["standard", "base"])
def test_same_regressor_gives_plant_parameters(basis, rng):
    robot = cached_robot("panda")
    plant = robot.with_payload(2.0, (0, 0, 0.05)).with_scaled_masses(1.2)
    reg = SlotineLiRegressor(robot, basis)
    alpha_plant = reg.parameters(plant)
    assert not np.allclose(alpha_plant, reg.parameters())
    for _ in range(5):
        q, v, v_r, a_r = _state(robot, rng)
        ref = _slotine_li_reference(plant, q, v, v_r, a_r)
        np.testing.assert_allclose(
            reg(q, v, v_r, a_r) @ alpha_plant, ref, atol=1e-9 * np.abs(ref).max()
        )


def test_other_structure_rejected():
    reg = SlotineLiRegressor(cached_robot("ur5"))
    with pytest.raises(ConfigurationError, match="structure"):
        reg.parameters(cached_robot("panda"))
    ur3 = cached_robot("ur3")  # same joint types, other lengths
    with pytest.raises(ConfigurationError, match="structure"):
        reg.parameters(ur3)


def test_armature_as_extra_parameters(rng):
    robot = cached_robot("ur5").copy()
    robot.model.armature = np.array([0.1, 0.2, 0.0, 0.05, 0.0, 0.01])
    reg = SlotineLiRegressor(robot)
    assert reg.n_params == 60 + 4 and list(reg.armature_joints) == [0, 1, 3, 5]
    alpha = reg.parameters()
    for _ in range(5):
        q, v, v_r, a_r = _state(robot, rng)
        ref = _slotine_li_reference(robot, q, v, v_r, a_r)
        np.testing.assert_allclose(reg(q, v, v_r, a_r) @ alpha, ref, atol=1e-10 * np.abs(ref).max())
        tau = pin.rnea(robot.model, robot.data, q, v, a_r)
        np.testing.assert_allclose(reg(q, v, v, a_r) @ alpha, tau, atol=1e-10 * np.abs(tau).max())
    base = SlotineLiRegressor(robot, "base")
    args = _state(robot, rng)
    np.testing.assert_allclose(
        base(*args) @ base.parameters(), reg(*args) @ alpha, rtol=1e-9, atol=1e-9
    )
    # a plant with armature where the model has none cannot be represented
    with pytest.raises(ConfigurationError, match="armature"):
        SlotineLiRegressor(cached_robot("ur5")).parameters(robot)


def test_paper_regressor_equals_pinocchio(rng):
    robot = cached_robot("su_leung_2link")
    paper = PaperRegressor(robot)
    pin_reg = SlotineLiRegressor(robot)
    alpha = paper.parameters()
    np.testing.assert_allclose(alpha, [1.0, 0.32, 0.4], atol=1e-12)
    pi = pin_reg.parameters()
    for _ in range(20):
        q, v, v_r, a_r = rng.uniform(-3, 3, (4, 2))
        np.testing.assert_allclose(
            paper(q, v, v_r, a_r) @ alpha, pin_reg(q, v, v_r, a_r) @ pi, atol=1e-12
        )
    # the plant with the 0.5 kg load at the tip of link 2: m2 = 1 kg
    plant = robot.with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    np.testing.assert_allclose(paper.parameters(plant), [1.5, 0.64, 0.8], atol=1e-12)


def test_paper_regressor_rejects_other_arms():
    with pytest.raises(ConfigurationError):
        PaperRegressor(cached_robot("ur5"))
    robot = cached_robot("su_leung_2link")
    off_tip = robot.with_payload(0.3, (0.4, 0.0, 0.1), joint="joint2")
    with pytest.raises(ConfigurationError, match="point-mass"):
        PaperRegressor(robot).parameters(off_tip)


def test_shape_errors_give_expected_shape():
    reg = SlotineLiRegressor(cached_robot("ur5"))
    z = np.zeros(6)
    with pytest.raises(InputError, match=r"\(6,\)"):
        reg(np.zeros(5), z, z, z)
    with pytest.raises(InputError, match="finite"):
        reg(z, z, np.full(6, np.nan), z)
    with pytest.raises(ConfigurationError, match="basis"):
        SlotineLiRegressor(cached_robot("ur5"), "nope")


def test_out_buffer_is_filled_and_returned(rng):
    robot = cached_robot("panda")
    reg = SlotineLiRegressor(robot, "base")
    out = np.empty((robot.nv, reg.n_params))
    args = _state(robot, rng)
    res = reg(*args, out=out)
    assert res is out
    np.testing.assert_array_equal(out, reg(*args))


def test_continuous_joint_regressor_names(rng):
    robot = cached_robot("double_pendulum_continuous")
    assert "double_pendulum_continuous" in TEST_ARMS
    reg = SlotineLiRegressor(robot, "base")
    q, v, v_r, a_r = _state(robot, rng)
    assert q.shape == (4,) and reg(q, v, v_r, a_r).shape == (2, 6)
