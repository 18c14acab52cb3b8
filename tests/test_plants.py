"""The engines behind `Plant`: MuJoCo and PyBullet against Pinocchio's own plant.

Reference: `pin.crba` / `pin.rnea` of the plant's `Robot`, and the Pinocchio plant run open loop
under the same torque sequence. Tolerances:

- MuJoCo at its RK4 with the same step evaluates the same RK4 formula on its own dynamics
  (recursive Newton–Euler, sparse factorization of M): the two runs differ by rounding only,
  amplified over 0.5 s of open-loop motion. 1e-8 rad leaves four orders of magnitude to the
  measured 1e-13–1e-12 and still fails on any real modelling difference (a 1 % mass error moves
  the arms here by 1e-3 rad in 0.5 s).
- PyBullet integrates by semi-implicit Euler (`v += h q̈`, then `q += h v`): it is compared with
  the Pinocchio plant's `semi_implicit_euler` at the same step, to 1e-7 rad (measured 1e-9 on
  Panda); against RK4 it differs by the O(h) integration error, 1e-3 rad on Panda here.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, InputError, JointSMC, RobotLoadError, SimulationError
from smc_pin.plants import (
    ENGINES,
    Friction,
    MujocoPlant,
    PinocchioPlant,
    PyBulletPlant,
    engine_urdf,
    make_plant,
)
from smc_pin.simulation import simulate, tracking_metrics
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import SinusoidTrajectory

from .conftest import cached_robot

DATA = Path(__file__).parent / "data"
ARMS = ["su_leung_2link", "ur5", "panda", "double_pendulum_continuous", "branching"]
pybullet = pytest.importorskip("pybullet", reason="pybullet is the optional extra [pybullet]")


def _robot(name: str):
    return cached_robot(str(DATA / "branching.urdf") if name == "branching" else name)


def _start(robot) -> np.ndarray:
    base = robot.range_center() if robot.vector_space else robot.neutral()
    return np.asarray(pin.integrate(robot.model, base, np.full(robot.nv, 0.2)))


def _open_loop(plants, robot, q0, seconds=0.5, dt=1e-3):
    """Run every plant under gravity compensation at q0 plus a 1 Hz, 0.3 N·m sinusoid."""
    g0 = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    for plant in plants:
        plant.reset(q0)
    for k in range(round(seconds / dt)):
        u = g0 + 0.3 * math.sin(2 * math.pi * k * dt)
        for plant in plants:
            plant.advance(u, dt)


def _gap(robot, a, b) -> float:
    return float(np.abs(pin.difference(robot.model, a.q, b.q)).max())


@pytest.mark.parametrize("name", ARMS)
def test_engines_agree_with_pinocchio_open_loop(name):
    robot = _robot(name)
    plant_robot = payload_past_last_joint(robot, 1.5)
    q0 = _start(robot)
    rk4 = PinocchioPlant(plant_robot)
    euler = PinocchioPlant(plant_robot, "semi_implicit_euler")
    mj, pb = MujocoPlant(plant_robot), PyBulletPlant(plant_robot)
    _open_loop([rk4, euler, mj, pb], plant_robot, q0)
    moved = float(np.abs(pin.difference(robot.model, q0, rk4.q)).max())
    assert moved > 1e-2  # the test moves the arm
    assert _gap(robot, mj, rk4) < 1e-8
    assert np.abs(mj.v - rk4.v).max() < 1e-6
    assert _gap(robot, pb, euler) < 1e-7
    assert np.abs(pb.v - euler.v).max() < 1e-5
    assert mj.t == pytest.approx(0.5) and pb.t == pytest.approx(0.5)


@pytest.mark.parametrize("name", ARMS)
def test_engines_see_the_same_mass_matrix_and_bias(name, rng):
    robot = _robot(name)
    plant_robot = robot.with_payload(2.0, (0.01, 0.02, 0.05), joint=robot.joint_names[-1])
    plant_robot = plant_robot.with_scaled_masses(np.linspace(0.8, 1.2, robot.n_bodies))
    reference = PinocchioPlant(plant_robot)
    engines = [MujocoPlant(plant_robot), PyBulletPlant(plant_robot)]
    for _ in range(3):
        q = np.asarray(pin.integrate(robot.model, _start(robot), rng.uniform(-1, 1, robot.nv)))
        v = rng.normal(size=robot.nv)
        M, bias, g = reference.mass_matrix(q), reference.bias_torque(q, v), reference.bias_torque(q)
        scale = max(1.0, float(np.abs(M).max()))
        for plant in engines:
            np.testing.assert_allclose(plant.mass_matrix(q), M, rtol=0, atol=1e-9 * scale)
            np.testing.assert_allclose(plant.bias_torque(q, v), bias, rtol=0, atol=1e-8 * scale)
            np.testing.assert_allclose(plant.bias_torque(q), g, rtol=0, atol=1e-8 * scale)


def test_payload_and_mass_scale_reach_every_engine():
    robot = _robot("ur5")
    q = _start(robot)
    plain = PinocchioPlant(robot).bias_torque(q)
    heavy = robot.with_payload(3.0, (0, 0.05, 0), joint="wrist_3_joint").with_scaled_masses(1.2)
    expected = PinocchioPlant(heavy).bias_torque(q)
    assert np.abs(expected - plain).max() > 5.0  # the change is large enough to see
    for plant in (MujocoPlant(heavy), PyBulletPlant(heavy)):
        np.testing.assert_allclose(plant.bias_torque(q), expected, rtol=0, atol=1e-9)


def test_branching_arm_joints_are_mapped_by_name():
    import mujoco

    robot = _robot("branching")
    mj = MujocoPlant(robot)
    mj_order = [
        mujoco.mj_id2name(mj.model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(mj.model.njnt)
    ]
    assert mj_order != robot.joint_names  # the orders differ, so position would be wrong
    assert sorted(mj_order) == sorted(robot.joint_names)
    pb = PyBulletPlant(robot)
    pb_order = [
        pybullet.getJointInfo(pb._body, j, physicsClientId=pb._client)[1].decode()
        for j in range(pybullet.getNumJoints(pb._body, physicsClientId=pb._client))
    ]
    assert [n for n in pb_order if n in robot.joint_names] != robot.joint_names
    # a state set in Pinocchio's order reads back the same
    q = np.array([0.1, -0.2, 0.3, -0.4, 0.5])
    v = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    for plant in (mj, pb):
        plant.reset(q, v)
        np.testing.assert_allclose(plant.q, q, atol=1e-12)
        np.testing.assert_allclose(plant.v, v, atol=1e-12)
        # torque on one joint moves that joint first
        plant.reset(q)
        u = PinocchioPlant(robot).bias_torque(q)
        u[robot.joint_names.index("a_left_elbow")] += 1.0
        plant.advance(u, 1e-3)
        assert int(np.argmax(np.abs(plant.v))) == robot.joint_names.index("a_left_elbow")


def test_locked_fingers_are_fixed_for_the_engines():
    panda = _robot("panda")
    assert panda.locked_joints  # panda's fingers
    text = engine_urdf(panda)
    for joint in panda.locked_joints:
        assert f'name="{joint}" type="fixed"' in text
    assert "<visual" not in text and "<collision" not in text
    assert MujocoPlant(panda).model.njnt == panda.nv


def test_mujoco_viscous_friction_matches_the_pinocchio_plant():
    robot = _robot("ur5")
    friction = Friction(viscous=np.linspace(0.5, 2.0, robot.nv))
    rk4 = PinocchioPlant(robot, friction=friction)
    mj = MujocoPlant(robot, friction=friction)
    q0 = _start(robot)
    for plant in (rk4, mj):
        plant.reset(q0, np.ones(robot.nv))
    g0 = PinocchioPlant(robot).bias_torque(q0)
    for _ in range(200):
        rk4.advance(g0, 1e-3)
        mj.advance(g0, 1e-3)
    assert _gap(robot, rk4, mj) < 1e-8
    np.testing.assert_allclose(mj.model.dof_damping, friction.coefficients(robot.nv)[0][::1])
    # Coulomb friction: sgn(q̇) applied by the plant (the default model), or MuJoCo's own
    # frictionloss by name
    coulomb = MujocoPlant(robot, friction=Friction(coulomb=0.7))
    assert np.all(coulomb.model.dof_frictionloss == 0.0)
    stick = MujocoPlant(robot, friction=Friction(coulomb=0.7, model="stick_slip"))
    assert np.all(stick.model.dof_frictionloss == 0.7)


def test_closed_loop_on_mujoco_matches_pinocchio():
    robot = _robot("panda")
    plant_robot = payload_past_last_joint(robot, 2.0)
    center = robot.range_center()
    reference = SinusoidTrajectory(center, 0.4, 0.25, model=robot.model)
    q0 = np.asarray(pin.integrate(robot.model, center, np.full(robot.nv, 0.1)))
    runs = {}
    for engine in ("pinocchio", "mujoco"):
        controller = JointSMC.auto(robot, 1e-3, q_ref=center)
        plant = make_plant(plant_robot, engine)
        runs[engine] = simulate(plant, controller, reference, 1.0, q0=q0, progress=False)
    np.testing.assert_allclose(runs["mujoco"].q, runs["pinocchio"].q, rtol=0, atol=1e-6)
    rms = [np.degrees(tracking_metrics(r, t_start=0.5).rms_error).max() for r in runs.values()]
    assert rms[1] <= 1.5 * rms[0]
    assert runs["mujoco"].info["plant"] == "mujoco"


def test_mujoco_divergence_is_an_error_not_a_silent_reset(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working folder
    robot = _robot("su_leung_2link")
    plant = MujocoPlant(robot)
    plant.reset(robot.neutral())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SimulationError, match="MuJoCo"):
            plant.advance(np.full(robot.nv, 1e30), 1e-3)
    assert (tmp_path / "MUJOCO_LOG.TXT").is_file()  # its warning went to the temporary folder


def test_unknown_engine_lists_the_engines():
    with pytest.raises(ConfigurationError, match="pinocchio, mujoco, pybullet"):
        make_plant(_robot("ur5"), "bullet")
    assert ENGINES == ("pinocchio", "mujoco", "pybullet")


def test_urdf_an_engine_rejects_gives_the_engine_message(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text(
        '<robot name="broken"><link name="a"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="nowhere"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    robot = dataclasses.replace(_robot("su_leung_2link"), urdf_path=broken)
    with pytest.raises(RobotLoadError, match=r"MuJoCo rejected the URDF of 'su_leung_2link': .+"):
        MujocoPlant(robot)
    with pytest.raises(RobotLoadError, match=r"PyBullet rejected the URDF of 'su_leung_2link': .+"):
        PyBulletPlant(robot)
    no_file = dataclasses.replace(_robot("su_leung_2link"), urdf_path=None)
    with pytest.raises(ConfigurationError, match="not loaded from a URDF file"):
        MujocoPlant(no_file)


def test_bad_plant_input_changes_nothing():
    robot = _robot("ur5")
    for plant in (PinocchioPlant(robot), MujocoPlant(robot), PyBulletPlant(robot)):
        q0 = _start(robot)
        plant.reset(q0)
        with pytest.raises(InputError, match="q0"):
            plant.reset(np.full(robot.nq, np.nan))
        with pytest.raises(InputError, match="torque"):
            plant.advance(np.full(robot.nv, np.inf), 1e-3)
        with pytest.raises(InputError, match="torque"):
            plant.advance(np.zeros(robot.nv + 1), 1e-3)
        np.testing.assert_allclose(plant.q, q0, atol=1e-12)
        assert plant.t == 0.0
    with pytest.raises(ConfigurationError, match="integrator"):
        MujocoPlant(robot, integrator="verlet")
    with pytest.raises(ConfigurationError, match="divide"):
        MujocoPlant(robot, dt=3e-4).advance(np.zeros(robot.nv), 1e-3)


def test_plant_options_belong_to_the_plant():
    robot = _robot("su_leung_2link")
    controller = JointSMC.auto(robot, 1e-3)
    reference = SinusoidTrajectory(robot.neutral(), 0.1, 0.5)
    with pytest.raises(ConfigurationError, match=r"friction.*MujocoPlant constructor"):
        simulate(MujocoPlant(robot), controller, reference, 0.01, friction=Friction(0.1))


def test_the_three_engines_agree_open_loop_under_coulomb_friction() -> None:
    """ur5, 2 N·m of Coulomb friction on every joint, 0.3 s open loop: the gravity torque at
    q0 plus offsets, two wrist joints' below F_c (the joint stays put, dithering about zero
    velocity) and four above (it slides). One model, `sign`, in all three engines: they agree
    to a few mrad, and the held joints hold in each (MuJoCo's frictionloss, the old MuJoCo
    model, lets joint 4 creep 4.6 mrad here). Stick-slip is MuJoCo's by name only."""
    robot = cached_robot("ur5")
    q0 = robot.home()
    g = PinocchioPlant(robot).bias_torque(q0)
    offset = np.array([3.0, 4.0, -3.0, 1.5, -0.5, 2.5])
    below = np.abs(offset) < 2.0
    moved = {}
    for friction in (None, Friction(0.0, 2.0)):
        for engine in ENGINES:
            plant = make_plant(robot, engine, dt=1e-4, friction=friction)
            plant.reset(q0)
            for _ in range(300):
                plant.advance(g + offset, 1e-3)
            moved[engine, friction is None] = plant.q - q0
            plant.close()
    for engine in ENGINES:
        dq = moved[engine, False]
        assert np.max(np.abs(dq[below])) < 1e-3  # held by friction
        assert np.all(np.abs(dq[~below]) > 0.01)  # sliding
        assert np.all(np.abs(dq[~below]) < np.abs(moved[engine, True][~below]))  # slowed
        assert np.max(np.abs(dq - moved["pinocchio", False])) < 5e-3
    # stick-slip is MuJoCo's frictionloss: the others refuse it by name
    for engine in ("pinocchio", "pybullet"):
        with pytest.raises(ConfigurationError, match="no stick-slip"):
            make_plant(robot, engine, friction=Friction(0.0, 2.0, "stick_slip"))
    stick = make_plant(robot, "mujoco", friction=Friction(0.0, 2.0, "stick_slip"))
    assert np.all(stick.model.dof_frictionloss == 2.0)
    stick.close()
    with pytest.raises(ConfigurationError, match="friction model must be one of"):
        Friction(0.0, 1.0, "lugre")
