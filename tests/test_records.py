"""The controllers' records: `AutoGains`, `LawGains`, `LayerSpec`, `LawOptions`, `DriveSpec`,
`ReachingSpec`, `TaskOptions`, the `TorqueState`, and the keywords they replaced.

- every record checks its values when built (`__post_init__`), with a message naming the field;
- the keywords of before still build the same controller, with a `DeprecationWarning`;
- `auto` is `from_auto_gains(AutoGains.design(...))`; `scaled`, `for_task_space`, overrides;
- `rate_aware_design` raises when no design fits (it returned its lowest row, silently);
- a gains file of an earlier version (docs/tuning_xarm7_best_gains.toml) still loads.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from smc_pin.controllers import (
    AutoGains,
    CartesianSMC,
    ClassicSMC,
    ComputedTorque,
    DriveSpec,
    JointSMC,
    LawGains,
    LawOptions,
    LayerSpec,
    ObserverGains,
    ReachingSpec,
    SlotineLiAdaptive,
    TaskComputedTorque,
    TaskOptions,
    TorqueState,
)
from smc_pin.controllers.gains import rate_aware_design
from smc_pin.controllers.law import TorqueRateLimiter
from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.sensing import ActuatorModel, SensorModel
from tests.conftest import cached_robot

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: LawGains(1.0, 0.0, 0.1), "Gamma"),
        (lambda: LawGains(1.0, 1.0, -0.1), "eta0"),
        (lambda: LawGains(math.nan, 1.0, 0.1), "Kd"),
        (lambda: LawGains(1.0, 1.0, 0.1, nominal="cad"), "nominal"),
        (lambda: LawGains(1.0, 1.0, 0.1, robust={"zeta": 1.0}), "zeta0"),
        (lambda: LayerSpec(0.0), "boundary_layer"),
        (lambda: LayerSpec(0.05, bandwidth=-1.0), "layer_bandwidth"),
        (lambda: LawOptions(leakage=-1.0), "leakage"),
        (lambda: LawOptions(eta_max=0.0), "eta_max"),
        (lambda: DriveSpec(torque_limit="cad"), "torque_limit"),
        (lambda: DriveSpec(torque_rate_limit=-1.0), "torque_rate_limit"),
        (lambda: DriveSpec(actuator="franka"), "actuator"),  # type: ignore[arg-type]
        (lambda: DriveSpec(period=0.0), "period"),
        (lambda: ReachingSpec(bandwidth=0.0), "bandwidth"),
        (lambda: ReachingSpec(max_velocity=-1.0), "max_reaching_velocity"),
        (lambda: TaskOptions(axes=(0, 0)), "axes"),
        (lambda: TaskOptions(posture_gain=math.nan), "posture_gain"),
        (lambda: ObserverGains(0.0), "observer bandwidth"),
        (lambda: ObserverGains(100.0, -1), "delay_periods"),
    ],
)
def test_records_check_their_values(build: Any, field: str) -> None:
    with pytest.raises(ConfigurationError, match=field):
        build()


def _same_steps(a: Any, b: Any, robot: Any, task: bool = False) -> None:
    rng = np.random.default_rng(3)
    q = robot.home()
    for _ in range(4):
        v = rng.standard_normal(robot.nv)
        if task:
            from smc_pin.trajectories import frame_pose

            pose = frame_pose(robot, q, robot.end_effector_frame)
            args: tuple[Any, ...] = (pose, np.zeros(6), np.zeros(6))
        else:
            args = (q + 0.05, np.zeros(robot.nv), np.zeros(robot.nv))
        np.testing.assert_array_equal(a.step(q, v, *args, 1e-3), b.step(q, v, *args, 1e-3))


def test_the_old_keywords_build_the_same_controllers_with_a_warning() -> None:
    robot = cached_robot("ur5")
    reg = SlotineLiRegressor(robot, "base")
    drive = ActuatorModel(torque_rate_limit=1000.0)
    frame = robot.end_effector_frame
    pairs: list[tuple[Any, Any, bool]] = []
    with pytest.warns(DeprecationWarning, match="torque_limit → DriveSpec"):
        old = JointSMC(reg, 5.0, 5.0, 0.1, 0.1, 0.05, torque_limit="urdf", inertia_scaled=True,
                       layer_bandwidth=50.0, eta_max=1.0, actuator=drive,
                       torque_bandwidth=300.0, max_reaching_velocity=0.1,
                       reaching_bandwidth=4.0)  # fmt: skip
    new = JointSMC(reg, 5.0, 5.0, 0.1, 0.1, LayerSpec(0.05, 50.0),
                   options=LawOptions(inertia_scaled=True, eta_max=1.0),
                   drive=DriveSpec("urdf", drive, torque_bandwidth=300.0),
                   reaching=ReachingSpec(0.1, 4.0))  # fmt: skip
    pairs.append((old, new, False))
    with pytest.warns(DeprecationWarning, match="Kd → LawGains"):
        old = CartesianSMC(reg, frame, "pose", Lambda=4.0, Kd=3.0, Gamma=0.5, eta0=0.1,
                           boundary_layer=0.05, posture_gain=2.0, torque_limit="urdf")  # fmt: skip
    new = CartesianSMC(reg, frame, "pose", Lambda=4.0, gains=LawGains(3.0, 0.5, 0.1, 0.05),
                       task=TaskOptions(posture_gain=2.0), drive=DriveSpec("urdf"))  # fmt: skip
    pairs.append((old, new, True))
    with pytest.warns(DeprecationWarning, match="adaptive|torque_limit"):
        old = ClassicSMC(reg, 5.0, 5.0, eta=0.2, boundary_layer=0.05, torque_limit="urdf")
    new = ClassicSMC(reg, 5.0, 5.0, 0.2, 0.05, drive=DriveSpec("urdf"))
    pairs.append((old, new, False))
    with pytest.warns(DeprecationWarning, match="actuator → DriveSpec"):
        old = ComputedTorque(robot, 100.0, 20.0, torque_limit="urdf", actuator=drive)
    pairs.append((old, ComputedTorque(robot, 100.0, 20.0, drive=DriveSpec("urdf", drive)), False))
    with pytest.warns(DeprecationWarning, match="max_reaching_velocity"):
        old = SlotineLiAdaptive(reg, 5.0, 5.0, 0.1, max_reaching_velocity=0.2, actuator=drive)
    new = SlotineLiAdaptive(reg, 5.0, 5.0, 0.1, drive=DriveSpec(actuator=drive),
                            reaching=ReachingSpec(0.2))  # fmt: skip
    pairs.append((old, new, False))
    with pytest.warns(DeprecationWarning, match="axes → TaskOptions"):
        old = TaskComputedTorque(robot, frame, "position", Kp=100.0, Kd=20.0, axes=(0, 2))
    new = TaskComputedTorque(robot, frame, "position", Kp=100.0, Kd=20.0,
                             task=TaskOptions(axes=(0, 2)))  # fmt: skip
    for a, b, task in pairs:
        _same_steps(a, b, robot, task)
    x = np.array([0.4, 0.3])
    np.testing.assert_array_equal(
        old.step(robot.home(), np.zeros(6), x, np.zeros(2), np.zeros(2), 1e-3),
        new.step(robot.home(), np.zeros(6), x, np.zeros(2), np.zeros(2), 1e-3),
    )
    with pytest.raises(TypeError, match="unexpected keyword argument 'not_a_gain'"):
        JointSMC(reg, 5.0, 5.0, 0.1, 0.1, not_a_gain=1.0)
    with pytest.warns(DeprecationWarning, match="TorqueState"):
        limiter = TorqueRateLimiter(2, 1000.0)
    assert isinstance(limiter, TorqueState)


def test_auto_is_the_controller_of_its_design() -> None:
    robot = cached_robot("panda")
    reg = SlotineLiRegressor(robot, "base")
    sensor, drive = SensorModel.realistic(), ActuatorModel.franka()
    q_ref = robot.home()
    design = AutoGains.design(reg, 1e-3, q_ref=q_ref, sensor=sensor, actuator=drive)
    assert design.rate_aware and design.observer is not None
    assert design.observer.delay_periods == 1 and design.drive().period == 1e-3
    auto = JointSMC.auto(reg, 1e-3, q_ref=q_ref, sensor=sensor, actuator=drive)
    _same_steps(auto, JointSMC.from_auto_gains(reg, design), robot)
    assert design.scaled({}) == design
    task = design.for_task_space()
    assert task.reaching_bandwidth is None and task.max_reaching_velocity is None
    assert task.Lambda == min(design.Lambda)  # type: ignore[type-var]
    np.testing.assert_allclose(task.feedback_limit, 1000.0 / (2.0 * np.asarray(design.Kd)))
    cart = CartesianSMC.auto(reg, robot.end_effector_frame, "pose", 1e-3, q_ref=q_ref,
                             sensor=sensor, actuator=drive)  # fmt: skip
    rebuilt = CartesianSMC.from_auto_gains(reg, robot.end_effector_frame, "pose", task)
    _same_steps(cart, rebuilt, robot, task=True)
    with pytest.raises(ConfigurationError, match="unknown factors"):
        design.scaled({"Kp": 2.0})
    doubled = design.scaled({"Kd_scale": 2.0, "observer_bandwidth": 0.5})
    np.testing.assert_allclose(doubled.Kd, 2.0 * np.asarray(design.Kd))
    assert doubled.observer is not None
    np.testing.assert_allclose(
        doubled.observer.bandwidth, 0.5 * np.asarray(design.observer.bandwidth)
    )
    with pytest.raises(ConfigurationError, match="unknown overrides"):
        JointSMC.auto(reg, 1e-3, Kp=1.0)


def test_rate_aware_design_raises_when_no_design_fits() -> None:
    heavy = [1.0, 400.0]  # a 400 kg·m² joint behind a 1 N·m-a-period drive and a coarse encoder
    with pytest.raises(SmcPinError, match="no rate-aware design fits joint 1"):
        rate_aware_design(heavy, 1e-3, [1000.0, 1000.0], 1e-3)
    fine = rate_aware_design(heavy, 1e-3, [1000.0, 1000.0], None)  # exact positions: the cap
    np.testing.assert_allclose(fine.bandwidth, 450.0)


def test_a_gains_file_of_an_earlier_version_loads() -> None:
    path = DOCS / "tuning_xarm7_best_gains.toml"
    ctrl = JointSMC.from_gains(cached_robot("xarm7"), path)
    assert ctrl.Lambda[0, 0] == pytest.approx(103.02216337118608, rel=1e-15)
    assert ctrl.estimator is not None and ctrl.law.torque_limit is not None


def test_the_torque_state_takes_a_fixed_period() -> None:
    state = TorqueState(2, 1000.0, period=1e-3)
    state.hold(np.zeros(2))
    u = np.array([10.0, 0.0])
    assert state.apply(u, 5e-3)  # a long step: still 1 N·m from the torque held
    np.testing.assert_allclose(u, [1.0, 0.0])
    state.reset()
    assert state.period == 1e-3
    np.testing.assert_array_equal(state.held, 0.0)
    replaced = dataclasses.replace(DriveSpec(torque_rate_limit=500.0), period=2e-3)
    limit, made = replaced.torque_state(cached_robot("su_leung_2link"))
    assert limit is None and made is not None and made.period == 2e-3
