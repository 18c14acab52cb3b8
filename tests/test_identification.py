"""smc_pin.identification against ground truth: recordings of arms with known parameters."""

import json
import warnings

import numpy as np
import pinocchio as pin
import pytest

from smc_pin.controllers import JointSMC
from smc_pin.identification import Payload, identify, identify_payload
from smc_pin.identification.excitation import FourierTrajectory
from smc_pin.identification.identification import COULOMB_EPSILON
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import load_robot

EPS = COULOMB_EPSILON  # the data follow the identification's own Coulomb model


def _robot(name="ur5"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(name, load_geometry=False)


def _truth(robot):
    truth = robot.with_scaled_masses(np.linspace(0.8, 1.3, robot.n_bodies))
    truth = truth.with_armature(np.linspace(0.05, 0.2, robot.nv))
    return truth, np.linspace(0.1, 0.5, robot.nv), np.linspace(0.2, 1.0, robot.nv)


def _record(robot, truth, fv, fc, seconds=10.0, noise=0.0, seed=0):
    """An independent reference: RNEA of the true arm (armature included) plus friction."""
    rng = np.random.default_rng(seed)
    traj = FourierTrajectory(
        robot.home(), rng.uniform(-0.3, 0.3, (robot.nv, 4)), rng.uniform(-0.3, 0.3, (robot.nv, 4)),
        1.0 / seconds, 1, robot.model,
    )  # fmt: skip
    t = np.arange(0.0, seconds, 1e-3)
    d, v, a = traj.sample(t)
    q = robot.home() + d
    data = truth.model.createData()
    tau = np.array([pin.rnea(truth.model, data, q[k], v[k], a[k]) for k in range(t.size)])
    tau += fv * v + fc * np.tanh(v / EPS)
    return t, q, v, tau + noise * rng.standard_normal(tau.shape)


@pytest.fixture(scope="module")
def ur5_case():
    robot = _robot()
    truth, fv, fc = _truth(robot)
    return robot, truth, fv, fc, _record(robot, truth, fv, fc)


def test_exact_recovery_of_the_base_parameters_without_noise(ur5_case):
    robot, truth, fv, fc, (t, q, v, tau) = ur5_case
    ident = identify(robot, t, q, tau, v=v, consistent=False)
    pi_true = np.concatenate([truth.standard_parameters(), truth.model.armature, fv, fc])
    beta_true = ident.base.projection @ pi_true
    rel = np.linalg.norm(ident.base_parameters - beta_true) / np.linalg.norm(beta_true)
    assert rel < 1e-6
    # the prediction is the true arm's torque (RNEA + friction) at new states
    _, q2, v2, _tau2 = _record(robot, truth, fv, fc, seconds=4.0, seed=3)
    a2 = np.gradient(v2, 1e-3, axis=0)
    data = truth.model.createData()
    ref = np.array([pin.rnea(truth.model, data, q2[k], v2[k], a2[k]) for k in range(0, 4000, 97)])
    ref += fv * v2[::97] + fc * np.tanh(v2[::97] / EPS)
    pred = ident.predict(q2[::97], v2[::97], a2[::97])
    assert np.max(np.abs(pred - ref)) < 1e-5 * np.max(np.abs(ref))


def test_physically_consistent_model_urdf_and_file_round_trip(ur5_case, tmp_path):
    robot, truth, fv, fc, _ = ur5_case
    t, q, v, tau = _record(robot, truth, fv, fc, noise=0.05, seed=1)
    ident = identify(robot, t, q, tau, v=v)
    assert ident.physically_consistent
    pi_true = np.concatenate([truth.standard_parameters(), truth.model.armature, fv, fc])
    beta_true = ident.base.projection @ pi_true
    assert np.linalg.norm(ident.base_parameters - beta_true) < 0.02 * np.linalg.norm(beta_true)
    assert np.all(ident.extra("coulomb") >= 0) and np.all(ident.std > 0)
    path = ident.to_urdf(tmp_path / "identified.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no inertia warning
        loaded = load_robot(path, load_geometry=False)
    identified = ident.robot()
    for jid in range(1, robot.model.njoints):
        assert np.allclose(
            loaded.model.inertias[jid].toDynamicParameters(),
            identified.model.inertias[jid].toDynamicParameters(), atol=1e-9,
        )  # fmt: skip
    assert np.allclose(loaded.model.damping, ident.extra("viscous"))
    saved = ident.save(tmp_path / "identification.json", {"targets": []})
    again = type(ident).load(saved, robot)
    assert np.allclose(again.predict(q[:50], v[:50], v[:50]), ident.predict(q[:50], v[:50], v[:50]))
    stored = json.loads(saved.read_text())
    assert stored["targets"] == []
    assert stored["model"]["robot"]["urdf"] == "ur5"  # a known robot by name: no local path
    by_name = type(ident).load(saved)  # the nominal robot found again from the file alone
    head = (q[:50], v[:50], v[:50])
    assert np.allclose(by_name.predict(*head), ident.predict(*head))


def test_auto_takes_theta0_from_the_identification(ur5_case):
    from smc_pin.errors import ConfigurationError

    robot, _, _, _, (t, q, v, tau) = ur5_case
    ident = identify(robot, t, q, tau, v=v)
    ctrl = JointSMC.auto(robot, 1e-3, nominal=ident)
    reg = ctrl.regressor
    assert isinstance(reg, SlotineLiRegressor)
    assert reg.extras == ("armature", "viscous", "coulomb")
    # the controller's model is the identified arm: its gains take the identified inertia
    assert np.allclose(ctrl.robot.model.armature, ident.extra("armature"))
    with pytest.raises(ConfigurationError):  # another arm's identification
        JointSMC.auto(_robot("z1"), 1e-3, nominal=ident)
    theta0 = reg.parameters(ident.robot())
    assert np.allclose(theta0[reg.extra_columns("coulomb")], ident.extra("coulomb"))
    ctrl2 = JointSMC.auto(robot, 1e-3, nominal=ident.robot())
    u1 = ctrl.step(robot.home(), np.zeros(robot.nv), robot.home(), np.zeros(6), np.zeros(6), 1e-3)
    u2 = ctrl2.step(robot.home(), np.zeros(robot.nv), robot.home(), np.zeros(6), np.zeros(6), 1e-3)
    assert np.allclose(u1, u2)
    # at rest on the reference, the nominal torque is the identified gravity
    g = pin.computeGeneralizedGravity(ident.robot().model, ident.robot().data, robot.home())
    assert np.allclose(u1, g, atol=1e-6 * np.max(np.abs(g)) + 1e-9)


def test_the_nominal_path_refuses_what_is_not_a_model_and_follows_the_sensor(ur5_case):
    """A vector nominal stays an override; a differenced velocity drops the Coulomb column;
    the recording interface passes the robot's held torque to the loop."""
    from smc_pin.controllers import AutoGains
    from smc_pin.controllers.gains import auto_regressor
    from smc_pin.errors import ConfigurationError
    from smc_pin.hardware import SimInterface
    from smc_pin.identification.session import RecordingInterface
    from smc_pin.plants import PinocchioPlant
    from smc_pin.sensing import SensorModel

    robot, _, _, _, (t, q, v, tau) = ur5_case
    ident = identify(robot, t, q, tau, v=v)
    reg = SlotineLiRegressor(robot, "base")
    with pytest.raises(ConfigurationError, match="identified model"):
        AutoGains.design(reg, 1e-3, nominal=reg.parameters())  # type: ignore[arg-type]
    alpha = 1.1 * reg.parameters()
    assert np.array_equal(JointSMC.auto(reg, 1e-3, nominal=alpha).law.alpha0, alpha)
    realistic = auto_regressor(robot, ident, SensorModel.realistic())
    assert isinstance(realistic, SlotineLiRegressor)
    assert realistic.extras == ("armature", "viscous")
    with SimInterface(PinocchioPlant(robot), robot.home(), pace="free") as sim:
        rec = RecordingInterface(sim)
        assert np.array_equal(rec.held_torque(), sim.held_torque())
    assert getattr(RecordingInterface(_NoHeld(sim)), "held_torque", None) is None


class _NoHeld:
    """A robot that states no held torque (a Franka): only what RecordingInterface reads."""

    def __init__(self, inner):
        self.control_period = inner.control_period
        self.compensates_gravity = inner.compensates_gravity
        self.torque_rate_limit = inner.torque_rate_limit


def test_payload_by_the_difference_method():
    robot = _robot()
    truth, fv, fc = _truth(robot)
    payload = Payload(1.5, [0.03, 0.02, 0.05], np.diag([2e-3, 3e-3, 1e-3]))
    loaded = truth.with_payload(payload)
    without = _record(robot, truth, fv, fc, seconds=8.0, noise=0.05, seed=4)
    carried = _record(robot, loaded, fv, fc, seconds=8.0, noise=0.05, seed=4)
    t0, q0, v0, tau0 = without
    t1, q1, v1, tau1 = carried
    found = identify_payload(robot, t1, q1, tau1, v1, reference=(t0, q0, tau0, v0))
    assert abs(found.mass - 1.5) < 0.015
    assert np.linalg.norm(found.com - payload.com) < 2e-3
    assert found.std is not None and found.std.mass > 0
    # with_payload(Payload) is the same body as giving the fields one by one
    a = robot.with_payload(found)
    b = robot.with_payload(found.mass, found.com, joint=robot.joint_names[-1],
                           rotational_inertia=found.inertia)  # fmt: skip
    assert np.allclose(a.standard_parameters(), b.standard_parameters())


def test_identify_refuses_bad_input(ur5_case):
    robot, _, _, _, (t, q, v, tau) = ur5_case
    from smc_pin.errors import ConfigurationError, InputError

    with pytest.raises(ConfigurationError, match="method"):
        identify(robot, t, q, tau, v=v, method="ridge")
    with pytest.raises(InputError):
        identify(robot, t[:100], q, tau, v=v)
    with pytest.raises(InputError, match="excite"):
        identify(robot, t, np.tile(q[:1], (t.size, 1)), tau, v=np.zeros_like(v))


def test_dry_run_refuses_an_excitation_outside_the_limits(tmp_path, capsys):
    from smc_pin.cli import main

    code = main(["identify", "--robot", "ur5", "--dry-run", "--scale", "4", "--duration", "10",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 1
    assert "REFUSED" in capsys.readouterr().err
    assert (tmp_path / "plan.json").is_file()


def test_campaign_and_tuning_specs_take_an_identification_file(tmp_path):
    from smc_pin.campaign import CampaignSpec
    from smc_pin.campaign.episode import EpisodeSetup, campaign_controller, episodes_of, run_episode
    from smc_pin.sensing import SensorModel
    from smc_pin.tuning import TuningSpec
    from smc_pin.tuning.evaluate import trial_gains

    robot = _robot("double_pendulum")
    truth = robot.with_scaled_masses(1.1)  # the campaign's plant: friction, no rotor inertia
    fv, fc = np.full(2, 0.05), np.full(2, 0.02)
    t, q, v, tau = _record(robot, truth, fv, fc, seconds=6.0, noise=0.01, seed=2)
    ident = identify(robot, t, q, tau, v=v)
    ident.save(tmp_path / "identification.json")
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text("")  # the folder relative paths resolve against
    table = {
        "name": "id", "episodes": 1, "duration": 0.2, "robots": ["double_pendulum"],
        "controllers": ["smc", "computed_torque"], "identification": "identification.json",
    }  # fmt: skip
    pert = {"mass_scale": [1.1, 1.1], "viscous": [0.05, 0.05], "coulomb": [0.02, 0.02]}
    spec = CampaignSpec.from_dict({"campaign": table, "perturbations": pert}, str(spec_file))
    eps = episodes_of(spec)
    smc = next(e for e in eps if e.controller == "smc")
    other = next(e for e in eps if e.controller != "smc")
    assert smc.identification.endswith("identification.json") and other.identification == ""
    assert run_episode(smc)["status"] == "ok"
    from smc_pin.campaign.episode import identified_nominal

    nominal, reg = identified_nominal(smc.identification, smc.robot, smc.robot_sha)
    setup = EpisodeSetup(smc, robot, reg, robot.home(), SensorModel(), None, nominal)
    law = campaign_controller(setup)[0]
    assert np.allclose(law.law.alpha0, reg.parameters(ident.robot()))
    gains = trial_gains(reg, 1e-3, {}, q_ref=robot.home(), sensor=None, cartesian=False,
                        nominal=nominal)  # fmt: skip
    assert np.allclose(gains.nominal, reg.parameters(ident.robot()))
    # a tuning spec embeds the campaign table: the key passes through
    tuned = TuningSpec.from_dict({"campaign": {**table, "controllers": ["smc"]}}, str(spec_file))
    assert tuned.campaign.identification == spec.identification
    from smc_pin.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="identification"):
        CampaignSpec.from_dict(
            {"campaign": {**table, "identification": "nope.json"}}, str(spec_file)
        )


def test_a_study_with_an_identification_writes_gains_that_rebuild_its_trials(tmp_path):
    """best_gains.toml of a tuning over an identified arm: the trials' controller, bit for bit."""
    from smc_pin.campaign.episode import identified_nominal
    from smc_pin.controllers import CartesianSMC
    from smc_pin.controllers.gains_file import read_gains
    from smc_pin.errors import ConfigurationError
    from smc_pin.identification import Identification
    from smc_pin.sensing import SensorModel
    from smc_pin.tuning import TuningSpec
    from smc_pin.tuning.evaluate import trial_gains
    from smc_pin.tuning.study import _write_best_gains

    robot = _robot("double_pendulum")
    truth = robot.with_scaled_masses(1.2).with_armature(np.full(2, 0.02))
    t, q, v, tau = _record(robot, truth, np.full(2, 0.05), np.full(2, 0.02), 6.0, 0.01, 3)
    identify(robot, t, q, tau, v=v).save(tmp_path / "identification.json")
    (tmp_path / "spec.toml").write_text("")
    table = {"name": "id", "episodes": 1, "duration": 0.2, "robots": ["double_pendulum"],
             "controllers": ["smc"], "identification": "identification.json"}  # fmt: skip
    factors = {"Kd_scale": 1.3, "Gamma_scale": 0.7}
    for space, kind in (("joint", JointSMC), ("cartesian", CartesianSMC)):
        spec = TuningSpec.from_dict(
            {"campaign": {**table, "space": space}}, str(tmp_path / "spec.toml")
        )
        _write_best_gains(tmp_path, spec, factors, 4)
        path = dict(spec.campaign.identification)["double_pendulum"]
        ident = Identification.load(path, robot)
        rebuilt = kind.from_gains(robot, tmp_path / "best_gains.toml", nominal=ident)
        nominal, reg = identified_nominal(path, "double_pendulum", sensor=SensorModel())
        gains = trial_gains(reg, 1e-3, factors, q_ref=robot.home(), sensor=SensorModel(),
                            cartesian=space == "cartesian", nominal=nominal)  # fmt: skip
        # the trials' model: the identified arm (its armature), θ₀ the identified parameters
        assert np.allclose(rebuilt.robot.model.armature, ident.extra("armature"))
        assert rebuilt.regressor.describe() == reg.describe()
        assert np.array_equal(rebuilt.law.alpha0, reg.parameters(ident.robot()))
        assert np.array_equal(rebuilt.law.alpha0, np.asarray(gains.nominal))
        assert read_gains(tmp_path / "best_gains.toml").gains == gains  # the trials' design
        with pytest.raises(ConfigurationError, match="identified arm"):
            kind.from_gains(robot, tmp_path / "best_gains.toml")  # the URDF's arm: refused


def test_identify_cli_end_to_end_on_a_simulated_arm(tmp_path):
    """The whole `smc-pin identify --interface sim` path, short: files, JSON keys, the model."""
    from smc_pin.cli import main
    from smc_pin.identification import Identification

    out = tmp_path / "out"
    argv = ["identify", "--robot", "ur5", "--plant", "mujoco", "--sim-pace", "free",
            "--duration", "8", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    for name in ("identified.urdf", "identification.json", "residuals.png", "plan.json",
                 "report.html"):  # fmt: skip
        assert (out / name).is_file(), name
    report = json.loads((out / "identification.json").read_text())
    assert {"name", "value", "limit", "unit", "met"} <= set(report["targets"][0])
    assert len(report["held_out"]["rms_error"]) == 6 and report["robot"] == "ur5"
    assert report["method"].startswith("weighted least squares")
    assert report["command"] == "smc-pin " + " ".join(argv)  # the page shows how to rerun it
    ident = Identification.load(out / "identification.json")
    assert ident.physically_consistent
    # better than the URDF's model on every joint even from 8 s
    assert np.all(np.array(report["held_out_error"]) < np.array(report["urdf_held_out_error"]))
