"""`SlotineLiRegressor(..., extras=...)`: rotor inertia and friction columns, against Pinocchio."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, SlotineLiRegressor
from smc_pin.controllers import JointSMC
from smc_pin.regressor import EXTRAS
from smc_pin.simulation import Friction, simulate
from smc_pin.trajectories import SinusoidTrajectory

from .conftest import cached_robot

ARMS = ["ur5", "double_pendulum_continuous"]  # the second has nq = 4 != nv = 2
EPS = 0.03


def _truth(robot, rng):
    """The robot with rotor inertia (model.armature), and friction coefficients, all random."""
    plant = robot.copy()
    plant.model.armature = rng.uniform(0.05, 0.5, robot.nv)
    return plant, rng.uniform(0.1, 2.0, robot.nv), rng.uniform(0.1, 1.0, robot.nv)


def _state(robot, rng):
    q = robot.random_configuration(rng)
    v, v_r, a_r = rng.standard_normal((3, robot.nv))
    return q, v, v_r, a_r


def _reference(plant, viscous, coulomb, q, v, v_r, a_r):
    """`M_a q̈_r + C(q, q̇) q̇_r + g + F_v q̇ + F_c tanh(q̇/ε)`; M_a from crba (with armature)."""
    model, data = plant.model, plant.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v)
    g = pin.computeGeneralizedGravity(model, data, q)
    return M @ a_r + C @ v_r + g + viscous * v + coulomb * np.tanh(v / EPS)


def _theta(reg, plant, viscous, coulomb):
    theta = reg.parameters(plant)  # rigid part and the armature from the plant's model
    theta[reg.extra_columns("viscous")] = viscous
    theta[reg.extra_columns("coulomb")] = coulomb
    return theta


def test_pinocchio_adds_the_armature_to_crba_and_rnea(rng):
    robot = cached_robot("ur5")
    plant, _, _ = _truth(robot, rng)
    q, v, _, a = _state(robot, rng)
    d0, d1 = robot.model.createData(), plant.model.createData()
    M0, M1 = pin.crba(robot.model, d0, q), pin.crba(plant.model, d1, q)
    np.testing.assert_allclose(np.triu(M1 - M0), np.diag(plant.model.armature), atol=1e-12)
    np.testing.assert_allclose(
        pin.rnea(plant.model, d1, q, v, a) - pin.rnea(robot.model, d0, q, v, a),
        plant.model.armature * a,
        atol=1e-10,
    )


@pytest.mark.parametrize("basis", ["standard", "base"])
@pytest.mark.parametrize("name", ARMS)
def test_extras_match_crba_coriolis_gravity_plus_rotor_inertia_and_friction(name, basis, rng):
    robot = cached_robot(name)
    reg = SlotineLiRegressor(robot, basis, extras=EXTRAS, coulomb_epsilon=EPS)
    rigid = SlotineLiRegressor(robot, basis)
    nv = robot.nv
    assert reg.n_rigid == rigid.n_params and reg.n_params == rigid.n_params + 3 * nv
    assert reg.extras == EXTRAS
    plant, viscous, coulomb = _truth(robot, rng)
    theta = _theta(reg, plant, viscous, coulomb)
    np.testing.assert_allclose(theta[reg.extra_columns("armature")], plant.model.armature)
    for _ in range(8):
        q, v, v_r, a_r = _state(robot, rng)
        ref = _reference(plant, viscous, coulomb, q, v, v_r, a_r)
        phi = reg(q, v, v_r, a_r)
        np.testing.assert_allclose(phi @ theta, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        # v_r = v: the inverse dynamics with armature (rnea) plus the friction torque
        tau = pin.rnea(plant.model, plant.model.createData(), q, v, a_r)
        tau += viscous * v + coulomb * np.tanh(v / EPS)
        np.testing.assert_allclose(reg(q, v, v, a_r) @ theta, tau, atol=1e-9 * np.abs(tau).max())
        # the rigid columns are those of the regressor without extras
        np.testing.assert_array_equal(phi[:, : reg.n_rigid], rigid(q, v, v_r, a_r))


@pytest.mark.parametrize("extras", [s for k in (1, 2) for s in itertools.combinations(EXTRAS, k)])
def test_every_subset_in_the_fixed_order(extras, rng):
    robot = cached_robot("double_pendulum_continuous")
    nv = robot.nv
    reg = SlotineLiRegressor(robot, "base", extras=tuple(reversed(extras)), coulomb_epsilon=EPS)
    assert reg.extras == extras  # column order is EXTRAS' whatever the order given
    assert reg.n_params == reg.n_rigid + nv * len(extras)
    plant, viscous, coulomb = _truth(robot, rng)
    if "armature" not in extras:
        plant.model.armature = np.zeros(nv)
    theta = reg.parameters(plant)
    for name, value in (("viscous", viscous), ("coulomb", coulomb)):
        if name in extras:
            theta[reg.extra_columns(name)] = value
        else:
            value[:] = 0.0  # the plant has none of what the regressor does not carry
    q, v, v_r, a_r = _state(robot, rng)
    ref = _reference(plant, viscous, coulomb, q, v, v_r, a_r)
    np.testing.assert_allclose(reg(q, v, v_r, a_r) @ theta, ref, rtol=1e-9, atol=1e-12)


def test_extra_columns_are_diagonal_and_overwrite_a_dirty_buffer(rng):
    robot = cached_robot("ur5")
    reg = SlotineLiRegressor(robot, "base", ("armature", "viscous", "coulomb"))
    assert reg.coulomb_epsilon == 0.05  # the documented default
    q, v, v_r, a_r = _state(robot, rng)
    out = np.full((robot.nv, reg.n_params), np.nan)
    reg.compute_into(q, v, v_r, a_r, out)
    np.testing.assert_array_equal(out[:, reg.extra_columns("armature")], np.diag(a_r))
    np.testing.assert_array_equal(out[:, reg.extra_columns("viscous")], np.diag(v))
    np.testing.assert_allclose(out[:, reg.extra_columns("coulomb")], np.diag(np.tanh(v / 0.05)))
    np.testing.assert_array_equal(out, reg(q, v, v_r, a_r))


def test_model_armature_becomes_the_extras_nominal(rng):
    robot = cached_robot("ur5").copy()
    robot.model.armature = np.array([0.1, 0.2, 0.0, 0.05, 0.0, 0.01])
    plain = SlotineLiRegressor(robot)
    assert len(plain.armature_joints) == 4  # without the extra: standard armature columns
    reg = SlotineLiRegressor(robot, extras=("armature",))
    assert len(reg.armature_joints) == 0 and reg.n_params == 60 + 6
    theta = reg.parameters()
    np.testing.assert_array_equal(theta[reg.extra_columns("armature")], robot.model.armature)
    args = _state(robot, rng)
    np.testing.assert_allclose(reg(*args) @ theta, plain(*args) @ plain.parameters(), rtol=1e-10)
    # a plant with armature everywhere is representable now (it was not without the extra)
    other = robot.copy()
    other.model.armature = np.full(6, 0.3)
    np.testing.assert_array_equal(reg.parameters(other)[reg.extra_columns("armature")], 0.3)


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [
        ({"extras": ("armature", "stiction")}, r"unknown extras \['stiction'\]; allowed"),
        ({"extras": ("viscous", "viscous")}, "at most once"),
        ({"extras": 3}, "sequence of names"),
        ({"extras": ("coulomb",), "coulomb_epsilon": 0.0}, "coulomb_epsilon"),
        ({"extras": ("coulomb",), "coulomb_epsilon": float("nan")}, "coulomb_epsilon"),
    ],
)
def test_bad_extras_are_refused(kwargs, text):
    with pytest.raises(ConfigurationError, match=text):
        SlotineLiRegressor(cached_robot("double_pendulum"), "standard", **kwargs)


def test_extra_columns_of_a_missing_extra_and_describe():
    reg = SlotineLiRegressor(cached_robot("double_pendulum"), "standard", "viscous")
    assert reg.extras == ("viscous",)
    with pytest.raises(ConfigurationError, match="not 'coulomb'"):
        reg.extra_columns("coulomb")
    assert reg.describe() == {
        "regressor": "SlotineLiRegressor",
        "basis": "standard",
        "extras": ["viscous"],
    }


def test_joint_smc_with_extras_runs_and_adapts_the_extra_bounds():
    """An arm with unknown rotor inertia and friction: the extras' bounds grow from η̂(0)."""
    robot = cached_robot("double_pendulum")
    plant = robot.copy()
    plant.model.armature = np.full(robot.nv, 0.005)  # a third of joint 1's inertia
    ref = SinusoidTrajectory(robot.neutral(), 0.4, 0.5, model=robot.model)
    rms = {}
    for extras in ((), EXTRAS):
        reg = SlotineLiRegressor(robot, "base", extras)
        ctrl = JointSMC.auto(reg, 1e-3)
        eta0 = ctrl.eta.copy()
        res = simulate(
            plant,
            ctrl,
            ref,
            1.5,
            control_dt=1e-3,
            friction=Friction(viscous=0.02, coulomb=0.01),
            progress=False,
        )
        assert res.eta.shape[1] == reg.n_params and np.all(np.isfinite(res.u))
        for name in extras:
            cols = reg.extra_columns(name)
            assert np.all(res.eta[-1, cols] > 2 * eta0[cols]), name
        rms[extras] = float(np.max(np.sqrt(np.mean(res.q_error[1000:] ** 2, axis=0))))
    assert rms[EXTRAS] < 1e-3 and rms[EXTRAS] < rms[()]


def test_auto_scales_of_the_extras():
    """Armature: the joint's inertia M_ii(q_ref); friction: 1 % of the effort limit."""
    from smc_pin.controllers.gains import AutoGains, parameter_scales

    robot = cached_robot("ur5")
    reg = SlotineLiRegressor(robot, "base", EXTRAS)
    q_ref = robot.home()
    gains = AutoGains.design(reg, 1e-3, q_ref=q_ref)
    a = np.asarray(gains.eta0) / 0.02  # η̂(0) = 0.02 a
    mass = pin.crba(robot.model, robot.model.createData(), q_ref)
    floor = parameter_scales(reg.parameters())[-1]  # the floor a zero nominal gets
    np.testing.assert_allclose(a[reg.extra_columns("armature")], np.maximum(np.diag(mass), floor))
    for name in ("viscous", "coulomb"):
        np.testing.assert_allclose(a[reg.extra_columns(name)], 0.01 * robot.effort_limit)
    rigid = AutoGains.design(SlotineLiRegressor(robot, "base"), 1e-3, q_ref=q_ref)
    np.testing.assert_allclose(a[: reg.n_rigid], np.asarray(rigid.eta0) / 0.02)
    np.testing.assert_array_equal(np.asarray(gains.nominal)[reg.n_rigid :], 0.0)


def test_gains_files_name_the_regressor_with_its_extras(tmp_path):
    from smc_pin.controllers.gains import AutoGains
    from smc_pin.controllers.gains_file import GainsFile, read_gains, write_gains

    robot = cached_robot("double_pendulum")
    reg = SlotineLiRegressor(robot, "base", ("armature", "coulomb"), coulomb_epsilon=0.02)
    gains = AutoGains.design(reg, 1e-3)
    path = write_gains(
        tmp_path / "g.toml",
        GainsFile("JointSMC", reg.n_params, gains, regressor=reg.describe()),
    )
    text = path.read_text()
    assert 'extras = ["armature", "coulomb"]' in text and "coulomb_epsilon = 0.02" in text
    back = read_gains(path)
    assert back.regressor == reg.describe()
    same = SlotineLiRegressor(robot, "base", ("coulomb", "armature"), coulomb_epsilon=0.02)
    back.check("JointSMC", same)
    np.testing.assert_array_equal(back.gains.Gamma, gains.Gamma)
    # as many columns, other extras or another ε: refused
    for other in (
        SlotineLiRegressor(robot, "base", ("armature", "viscous")),
        SlotineLiRegressor(robot, "base", ("armature", "coulomb"), coulomb_epsilon=0.05),
    ):
        assert other.n_params == reg.n_params
        with pytest.raises(ConfigurationError, match="regressor the gains were tuned with"):
            back.check("JointSMC", other)
    # JointSMC.from_gains builds the controller with the extras regressor
    ctrl = JointSMC.from_gains(same, path)
    assert ctrl.eta.shape == (reg.n_params,)


def test_cartesian_smc_takes_the_extras_regressor():
    from smc_pin.controllers import CartesianSMC
    from smc_pin.trajectories import CircleTrajectory
    from smc_pin.trajectories.cartesian import frame_pose

    robot = cached_robot("ur5")
    q = robot.home()
    reg = SlotineLiRegressor(robot, "base", EXTRAS)
    frame = robot.end_effector_frame
    ctrl = CartesianSMC.auto(reg, frame, "pose", 1e-3, q_ref=q)
    eta0 = ctrl.eta.copy()
    ref = CircleTrajectory.from_pose(frame_pose(robot, q, frame), 0.05, 0.5, plane="xy")
    res = simulate(robot, ctrl, ref, 0.5, q0=q, friction=Friction(0.5, 0.3), progress=False)
    assert np.all(np.isfinite(res.u)) and res.eta.shape[1] == reg.n_params
    assert np.max(np.linalg.norm(res.x_error[-100:, :3], axis=1)) < 1e-3  # [m]
    cols = reg.extra_columns("viscous")
    assert np.all(res.eta[-1, cols] >= eta0[cols]) and np.any(res.eta[-1, cols] > eta0[cols])
