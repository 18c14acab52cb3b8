"""The plant's step chosen from an error tolerance (step doubling), against fixed-step references.

The references are the former default (RK4 at a tenth of the control period, 10 kHz at 1 kHz
control) and, for the tolerance itself, RK4 at a step a hundred times finer than any chosen.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError, JointSMC
from smc_pin.plants import (
    DEFAULT_TOLERANCE,
    MAX_SUBSTEPS,
    Friction,
    MujocoPlant,
    PinocchioPlant,
    make_plant,
)
from smc_pin.regressor import PaperRegressor
from smc_pin.simulation import simulate, tracking_metrics
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import PaperTrajectory, SinusoidTrajectory

from .conftest import cached_robot


def _worst_rms_deg(result, t_start: float) -> float:
    return math.degrees(float(np.max(tracking_metrics(result, t_start).rms_error)))


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_chosen_step_tracks_like_the_10khz_reference(engine):
    robot = cached_robot("ur5")
    q_ref = robot.range_center()
    reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
    q0 = np.asarray(pin.integrate(robot.model, q_ref, np.full(robot.nv, 0.1)))
    plant_robot = payload_past_last_joint(robot, 2.0)  # unknown to the controller
    runs = {}
    for key, plant in (
        ("fixed", make_plant(plant_robot, engine, dt=1e-4)),
        ("chosen", make_plant(plant_robot, engine)),
    ):
        controller = JointSMC.auto(robot, 1e-3, q_ref=q_ref)
        runs[key] = simulate(plant, controller, reference, 1.5, q0=q0, progress=False)
    fixed, chosen = runs["fixed"], runs["chosen"]
    assert fixed.plant_dt == pytest.approx(1e-4)
    assert chosen.plant_dt > 1e-4  # coarser than the reference, or there is nothing to gain
    assert chosen.plant_dt * round(1e-3 / chosen.plant_dt) == pytest.approx(1e-3)
    rms_fixed, rms_chosen = _worst_rms_deg(fixed, 0.75), _worst_rms_deg(chosen, 0.75)
    assert rms_chosen == pytest.approx(rms_fixed, rel=0.01)
    np.testing.assert_allclose(chosen.q, fixed.q, rtol=0, atol=1e-6)


def test_paper_arm_discontinuous_law_within_one_percent_of_the_reference():
    robot = cached_robot("su_leung_2link")
    plant_robot = robot.with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    q0 = np.deg2rad([80.0, 70.0])
    rms = {}
    for key, plant in (
        ("fixed", PinocchioPlant(plant_robot, dt=1e-4)),
        ("chosen", PinocchioPlant(plant_robot)),
    ):
        # the paper's discontinuous law (8)-(10), sampled at 1 kHz: the torque chatters
        law = JointSMC(
            PaperRegressor(robot), Lambda=4.0, Kd=8.0, Gamma=(0.2, 0.15, 0.1), eta0=(0.8, 0.2, 0.2)
        )
        result = simulate(plant, law, PaperTrajectory(), 4.0, q0=q0, progress=False)
        rms[key] = _worst_rms_deg(result, 2.0)
    assert rms["chosen"] == pytest.approx(rms["fixed"], rel=0.01)


def test_step_doubling_keeps_the_error_per_period_within_the_tolerance():
    robot = cached_robot("su_leung_2link")
    q0 = np.array([0.0, 0.5])  # the arm falls from horizontal: fast and far from linear
    period, tol, periods = 2e-2, 1e-9, 10
    u = np.zeros(robot.nv)
    chosen = PinocchioPlant(robot, tolerance=tol)
    coarse = PinocchioPlant(robot, dt=period)  # one RK4 step a period
    reference = PinocchioPlant(robot, dt=period / 2000)
    errors, coarse_errors = [], []
    for plant in (chosen, coarse, reference):
        plant.reset(q0)
    for _ in range(periods):
        for plant in (chosen, coarse, reference):
            plant.advance(u, period)
        errors.append(np.abs(chosen.q - reference.q).max())
        coarse_errors.append(np.abs(coarse.q - reference.q).max())
    n = chosen.substeps(period)[0]
    assert n > 1  # the tolerance asked for more than one step a period
    assert chosen.dt is None and chosen.tolerance == tol
    assert max(errors) <= periods * tol  # at most the tolerance per period, accumulated
    assert max(coarse_errors) > max(periods * tol, 10 * max(errors))  # the check can fail
    assert chosen.t == pytest.approx(periods * period)


def test_the_choice_starts_again_at_each_reset():
    robot = cached_robot("panda")
    q0 = robot.range_center()
    plant = PinocchioPlant(robot, tolerance=1e-12)
    finals = []
    for _ in range(2):
        plant.reset(q0)
        for k in range(5):
            plant.advance(np.full(robot.nv, 2.0 * math.sin(k)), 1e-3)
        finals.append((plant.q, plant.v, plant.substeps(1e-3)))
    np.testing.assert_array_equal(finals[0][0], finals[1][0])
    np.testing.assert_array_equal(finals[0][1], finals[1][1])
    assert finals[0][2] == finals[1][2]


def test_mujoco_step_doubling_restores_its_state_exactly():
    robot = cached_robot("ur5")
    q0 = robot.range_center()
    u = np.full(robot.nv, 1.0)
    chosen, fixed = MujocoPlant(robot, tolerance=1e-14), MujocoPlant(robot)
    chosen.reset(q0)
    chosen.advance(u, 1e-3)  # a checked period: integrated with n, then again with 2n
    n = chosen.substeps(1e-3)[0]
    fixed_n = MujocoPlant(robot, dt=1e-3 / (2 * n)) if n < 64 else MujocoPlant(robot, dt=1e-3 / n)
    fixed_n.reset(q0)
    fixed_n.advance(u, 1e-3)
    np.testing.assert_array_equal(chosen.q, fixed_n.q)  # the kept state: the finer run alone
    np.testing.assert_array_equal(chosen.v, fixed_n.v)
    assert fixed.tolerance == DEFAULT_TOLERANCE and fixed.dt is None


def test_tolerance_options_are_checked():
    robot = cached_robot("su_leung_2link")
    with pytest.raises(ConfigurationError, match="not both"):
        PinocchioPlant(robot, dt=1e-4, tolerance=1e-9)
    for bad in (0.0, -1e-9, math.nan, math.inf, "tight", [1e-9]):
        with pytest.raises(ConfigurationError, match="tolerance must be a positive"):
            PinocchioPlant(robot, tolerance=bad)
    with pytest.raises(ConfigurationError, match="fixed step"):
        make_plant(robot, "pybullet", tolerance=1e-9)
    assert PinocchioPlant(robot, dt=1e-4).tolerance is None
    assert PinocchioPlant(robot).tolerance == DEFAULT_TOLERANCE
    assert PinocchioPlant(robot, "semi_implicit_euler").tolerance is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert make_plant(robot, "mujoco", tolerance=1e-8).tolerance == 1e-8


def test_a_kink_from_coulomb_friction_does_not_drive_the_step_to_its_floor():
    robot = cached_robot("su_leung_2link")
    friction = Friction(viscous=0.0, coulomb=2.0)  # sgn(v): the dynamics kink at reversals
    chosen = PinocchioPlant(robot, tolerance=1e-14, friction=friction)
    floor = PinocchioPlant(robot, dt=1e-2 / MAX_SUBSTEPS, friction=friction)
    reference = PinocchioPlant(robot, dt=1e-6, friction=friction)
    plants = (chosen, floor, reference)
    for plant in plants:  # joint 2 comes to rest and sticks within the first periods
        plant.reset(np.array([-1.2, 0.9]), np.array([0.3, -0.2]))
    for k in range(3):
        for plant in plants:
            plant.advance(np.full(2, 3.0 * math.sin(k)), 1e-2)
    assert 4 <= chosen.substeps(1e-2)[0] < MAX_SUBSTEPS  # refined, but not to the floor
    gap, floor_gap = (np.abs(p.q - reference.q).max() for p in (chosen, floor))
    assert floor_gap > 1e-7  # the kink costs the finest step too...
    assert gap <= 1.01 * floor_gap  # ...as much as the step chosen
