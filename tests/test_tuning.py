"""`smc_pin.tuning`: seeded studies on an in-process Dask cluster, resume, gains files.

The episodes are the paper arm's, 0.6 s on the Pinocchio plant: a trial costs a fraction of a
second, so the study's logic is what is tested; the gains' quality is the benchmark's
(docs/tuning.md).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from smc_pin import CartesianSMC, ConfigurationError, JointSMC, SlotineLiRegressor
from smc_pin.controllers.gains_file import GainsFile, read_gains, write_gains
from smc_pin.sensing import SensorModel, StateObserver
from smc_pin.tuning import TuningSpec, summarize_rows, trial_gains, tune

from .conftest import cached_robot

distributed = pytest.importorskip("distributed")


def _spec(robot="su_leung_2link", **tuning):
    data = {
        "campaign": {
            "name": "tiny",
            "episodes": 2,
            "duration": 0.6,
            "robots": [robot],
            "plants": ["pinocchio"],
            "sensing": ["exact"],
        },
        "perturbations": {"payload_kg": [0.0, 0.5]},
        "tuning": {"objective": "p95_rms", **tuning},
    }
    return TuningSpec.from_dict(data)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://",
        host="127.0.0.1", dashboard_address="127.0.0.1:0",
    )  # fmt: skip
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def _trials(folder):
    return json.loads((folder / "study.json").read_text())["trials"]


def test_a_seeded_study_gives_the_same_best_gains(client, tmp_path):
    spec = _spec()
    a = tune(spec, 6, tmp_path / "a", client=client, progress=False, log=None)
    b = tune(spec, 6, tmp_path / "b", client=client, progress=False, log=None)
    assert a.trials == b.trials == 6
    assert a.best is not None and a.best == b.best and a.kept_auto == b.kept_auto
    assert a.held_out == b.held_out and a.verdict == b.verdict
    assert set(a.best) == set(spec.parameters)
    for name, (lo, hi) in spec.ranges.items():
        assert lo <= a.best[name] <= hi
    # the first trial is auto itself
    first = _trials(tmp_path / "a")[0]
    assert first["params"] == dict.fromkeys(spec.parameters, 1.0) and first["auto"]
    # the pick never loses to auto on the held-out draws: auto is kept otherwise
    objective = spec.objective[0]
    if a.kept_auto:
        assert a.best == dict.fromkeys(spec.parameters, 1.0) and a.best_number is None
        assert all(not c["beats_auto"] for c in a.candidates)
    else:
        assert a.held_out["tuned"].value(objective) < a.held_out["auto"].value(objective)
    assert (tmp_path / "a" / "best_gains.toml").exists()
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| held out | auto |" in report and a.verdict[1:] in report


def test_a_stopped_study_resumes_without_repeating(client, tmp_path):
    spec = _spec()
    first = tune(spec, 3, tmp_path, client=client, progress=False, log=None)
    params_before = [t["params"] for t in _trials(tmp_path)]
    said: list[str] = []
    second = tune(spec, 6, tmp_path, client=client, progress=False, log=said.append)
    trials = _trials(tmp_path)
    assert first.trials == 3 and second.trials == 6
    assert [t["params"] for t in trials[:3]] == params_before
    assert all(t["state"] == "COMPLETE" for t in trials) and len(trials) == 6
    flat = [tuple(sorted(t["params"].items())) for t in trials]
    assert len(set(flat)) == 6  # no trial drawn twice
    assert any("3 of 6 trials already" in s for s in said)
    # a further call with what is there runs no trial
    again = tune(spec, 6, tmp_path, client=client, progress=False, log=None)
    assert again.trials == 6 and len(_trials(tmp_path)) == 6


def test_an_infeasible_trial_is_recorded_not_raised(client, tmp_path):
    # K_d at 50-60x auto's 500 /s makes the 1 kHz loop diverge on every draw (the double
    # pendulum's URDF has no effort limits that would hold it)
    spec = _spec("double_pendulum", ranges={"Kd_scale": [50.0, 60.0]})
    result = tune(spec, 2, tmp_path, client=client, progress=False, log=None)
    trials = _trials(tmp_path)
    assert result.trials == 2 and result.feasible == 0
    assert all(not t["feasible"] for t in trials)
    assert all(t["summary"]["failed"] == t["summary"]["episodes"] for t in trials)
    assert all(t["state"] == "COMPLETE" and t["values"] is not None for t in trials)
    # nothing beat auto: auto is kept, written and said
    assert result.kept_auto and result.best == dict.fromkeys(spec.parameters, 1.0)
    assert (tmp_path / "best_gains.toml").exists() and "no feasible trial" in result.verdict
    assert "Auto kept: no feasible trial" in (tmp_path / "report.md").read_text()
    assert result.held_out["auto"].failed == 0  # auto itself is fine on the held-out draws


def test_saturation_beyond_the_share_makes_a_trial_infeasible():
    rows = [
        {"status": "ok", "rms": 0.1, "chattering": 5.0, "saturation": 0.2},
        {"status": "ok", "rms": 0.3, "chattering": 7.0, "saturation": 0.0},
    ]
    s = summarize_rows(rows)
    assert s.max_saturation == 0.2 and s.saturation == pytest.approx(0.1) and s.failed == 0
    assert s.p50_rms == pytest.approx(0.2) and s.chattering == pytest.approx(6.0)
    from smc_pin.tuning.study import _violation

    assert _violation(s, 0.05) > 0 and _violation(s, 0.1) <= 0
    assert _violation(s, 0.1, 1.0, 6.0) <= 0 < _violation(s, 0.1, 0.9, 6.0)  # chattering 6
    rows.append({"status": "diverged", "rms": math.nan, "chattering": math.nan, "saturation": 0})
    assert _violation(summarize_rows(rows), 0.25) == 1.0


def test_gains_files_round_trip_exactly(tmp_path):
    robot = cached_robot("ur5")
    reg = SlotineLiRegressor(robot, "base")
    factors = {"Lambda": 1.3, "Kd_scale": 0.7, "Gamma_scale": 2.1, "eta0_scale": 0.4}
    sensor = SensorModel.realistic()
    gains = trial_gains(reg, 1e-3, factors, q_ref=robot.home(), sensor=sensor, cartesian=False)
    path = write_gains(tmp_path / "g.toml", GainsFile("JointSMC", reg.n_params, gains))
    back = read_gains(path)
    assert back.gains == gains  # every field, the observer's included, bit for bit
    for f in dataclasses.fields(gains):
        assert np.array_equal(np.asarray(getattr(back.gains, f.name)),
                              np.asarray(getattr(gains, f.name))), f.name  # fmt: skip
    loaded = JointSMC.from_gains(reg, path)
    direct = JointSMC.from_auto_gains(reg, gains)
    assert isinstance(loaded.estimator, StateObserver) and loaded.estimator.delay_periods == 1
    q, v = robot.home(), np.full(robot.nv, 0.1)
    for _ in range(3):
        np.testing.assert_array_equal(
            loaded.step(q, v, q, np.zeros(robot.nv), np.zeros(robot.nv), 1e-3),
            direct.step(q, v, q, np.zeros(robot.nv), np.zeros(robot.nv), 1e-3),
        )
    assert loaded.Lambda[0, 0] == 1.3 * 100.0
    # the same for a Cartesian controller, whose file names its task
    cgains = trial_gains(reg, 1e-3, factors, q_ref=robot.home(), sensor=None, cartesian=True)
    frame = robot.end_effector_frame
    cpath = write_gains(
        tmp_path / "c.toml",
        GainsFile("CartesianSMC", reg.n_params, cgains, {"frame": frame, "mode": "pose"}),
    )
    cart = CartesianSMC.from_gains(reg, cpath)
    assert cart.frame == frame and cart.mode == "pose" and cart.estimator is None
    assert cart.posture_gain == 5.0
    with pytest.raises(ConfigurationError, match="for a CartesianSMC, not a JointSMC"):
        JointSMC.from_gains(reg, cpath)
    with pytest.raises(ConfigurationError, match="parameters"):
        JointSMC.from_gains(SlotineLiRegressor(robot, "standard"), path)


def test_best_gains_of_a_study_load(client, tmp_path):
    spec = _spec()
    result = tune(spec, 2, tmp_path, client=client, progress=False, log=None)
    assert result.best is not None
    robot = cached_robot("su_leung_2link")
    ctrl = JointSMC.from_gains(robot, tmp_path / "best_gains.toml")
    assert ctrl.Lambda[0, 0] == pytest.approx(100.0 * result.best["Lambda"], rel=1e-12)


@pytest.mark.parametrize(
    ("tuning", "text"),
    [
        ({"objective": "p99_rms"}, "objective must be one or two of"),
        ({"objective": ["p95_rms", "chattering", "max_rms"]}, "one or two"),
        ({"ranges": {"Kp": [0.5, 2.0]}}, r"unknown parameter\(s\) \['Kp'\].*valid: Lambda"),
        ({"ranges": {"Lambda": [2.0, 2.0]}}, "0 < lo < hi"),
        ({"ranges": {"Lambda": [0.0, 2.0]}}, "0 < lo < hi"),
        ({"ranges": {"Lambda": [-1.0, 2.0]}}, "0 < lo < hi"),
        ({"max_saturation": 2.0}, "max_saturation"),
        ({"chattering_vs_auto": 0.0}, "chattering_vs_auto must be a factor > 0"),
        ({"sampler": "cma"}, r"unknown key\(s\) \['sampler'\] in \[tuning\]"),
    ],
)
def test_bad_tuning_specs_are_refused(tuning, text):
    with pytest.raises(ConfigurationError, match=text):
        _spec(**tuning)


def test_bad_campaigns_and_trials_are_refused(tmp_path):
    data = {
        "campaign": {"name": "x", "episodes": 1, "robots": ["ur5", "panda"]},
        "tuning": {},
    }
    with pytest.raises(ConfigurationError, match="one robot"):
        TuningSpec.from_dict(data)
    data["campaign"] = {"name": "x", "episodes": 1, "controllers": ["smc", "adaptive"]}
    with pytest.raises(ConfigurationError, match="tunes the SMC only"):
        TuningSpec.from_dict(data)
    for bad in (0, -3, 1.5):
        with pytest.raises(ConfigurationError, match="trials must be an integer > 0"):
            tune(_spec(), bad, tmp_path)  # type: ignore[arg-type]
    assert not (tmp_path / "study.db").exists()  # refused before any work


def test_tune_command_on_a_started_scheduler(tmp_path, capsys):
    """`smc-pin tune --scheduler` against a `dask scheduler` and a `dask worker` on loopback;
    every process is gone afterwards."""
    import os

    from smc_pin.campaign.bench import LoopbackCluster
    from smc_pin.cli import main

    spec = tmp_path / "tune.toml"
    spec.write_text(
        '[campaign]\nname = "cli"\nepisodes = 2\nduration = 0.6\nrobots = ["su_leung_2link"]\n'
        "[perturbations]\npayload_kg = [0.0, 0.5]\n"
        '[tuning]\nobjective = ["p95_rms", "chattering"]\n'
    )
    cluster = LoopbackCluster(1)
    try:
        with distributed.Client(cluster.address, timeout=60) as c:
            c.wait_for_workers(1, timeout=90)
        out = tmp_path / "out"
        argv = ["tune", str(spec), "--trials", "3", "--out", str(out)]
        code = main([*argv, "--scheduler", cluster.address, "--quiet"])
    finally:
        cluster.stop()
    for proc in [cluster.scheduler, *cluster.workers]:
        assert proc.poll() is not None
        with pytest.raises(ProcessLookupError):
            os.kill(proc.pid, 0)
    assert code == 0
    printed = capsys.readouterr().out
    assert "held out  auto" in printed and "3 trials" in printed
    study = json.loads((out / "study.json").read_text())
    assert study["objective"] == ["p95_rms", "chattering"]
    assert len(study["trials"]) == 3 and all(len(t["values"]) == 2 for t in study["trials"])
    assert set(study["pareto"]) <= {t["number"] for t in study["trials"]} and study["pareto"]
    assert (out / "history.png").exists() and (out / "pareto.png").exists()


def test_unreadable_specs_and_gains_say_what_and_where(tmp_path):
    from smc_pin.campaign import CampaignSpec

    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign\nname = 1\n")
    for read, what in (
        (TuningSpec.from_toml, "tuning spec"),
        (CampaignSpec.from_toml, "campaign spec"),
        (read_gains, "gains file"),
    ):
        with pytest.raises(ConfigurationError, match=f"{what} .*bad.toml is not valid TOML"):
            read(bad)
        with pytest.raises(ConfigurationError, match=f"cannot read {what} .*missing.toml"):
            read(tmp_path / "missing.toml")


# --- determinism, fingerprints, failures, the held-out guard ----------------------------------


def _local(n):
    return distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=False, protocol="tcp://",
        host="127.0.0.1", dashboard_address="127.0.0.1:0",
    )  # fmt: skip


def test_the_study_does_not_depend_on_the_worker_count(tmp_path):
    """1 and 2 workers, past the sampler's start-up trials: the same trials, the same pick."""
    spec = _spec(batch=2, startup_trials=2)
    results, trials = [], []
    for n in (1, 2):
        with _local(n) as cluster, distributed.Client(cluster) as c:
            results.append(tune(spec, 6, tmp_path / str(n), client=c, progress=False, log=None))
        trials.append(_trials(tmp_path / str(n)))
    assert results[0].workers == 1 and results[1].workers == 2
    assert [t["params"] for t in trials[0]] == [t["params"] for t in trials[1]]
    assert [t["values"] for t in trials[0]] == [t["values"] for t in trials[1]]
    assert len({tuple(sorted(t["params"].items())) for t in trials[0]}) == 6  # TPE past start-up
    assert results[0].best == results[1].best and results[0].verdict == results[1].verdict


def test_a_changed_spec_on_the_same_storage_is_refused(client, tmp_path):
    tune(_spec(), 1, tmp_path, client=client, progress=False, log=None)
    changed = _spec(max_saturation=0.2)
    with pytest.raises(ConfigurationError, match="made from another spec"):
        tune(changed, 2, tmp_path, client=client, progress=False, log=None)


def test_an_interrupted_auto_trial_is_run_again(client, tmp_path, monkeypatch):
    from smc_pin.tuning import study as study_module

    real = study_module._evaluate

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(study_module, "_evaluate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        tune(_spec(chattering_vs_auto=1.5), 3, tmp_path, client=client, progress=False, log=None)
    assert not (tmp_path / "study.json").exists()  # interrupted in the first round
    monkeypatch.setattr(study_module, "_evaluate", real)
    said: list[str] = []
    result = tune(_spec(chattering_vs_auto=1.5), 3, tmp_path, client=client, progress=False,
                  log=said.append)  # fmt: skip
    trials = _trials(tmp_path)
    autos = [t for t in trials if t["auto"]]
    assert any("auto trial did not complete" in s for s in said)
    assert [t["state"] for t in autos] == ["FAIL", "COMPLETE"]  # the lost one, then again
    assert autos[1]["params"] == dict.fromkeys(_spec().parameters, 1.0)
    assert result.trials == 3
    # chattering_vs_auto is in force: each trial's feasibility against the auto trial's
    auto_chat = autos[1]["summary"]["chattering"]
    for t in trials:
        if t["state"] == "COMPLETE" and t["summary"]["failed"] == 0:
            over = t["summary"]["chattering"] > 1.5 * auto_chat
            saturated = t["summary"]["saturation"] > 0.05
            assert t["feasible"] == (not over and not saturated)


def _raise_for_small_lambda(episodes, factors):
    from smc_pin.tuning import run_trial_batch

    if factors.get("Lambda", 1.0) < 1.0:
        raise ValueError("a task that raises")
    return run_trial_batch(episodes, factors)


def test_a_raising_task_fails_its_trial_and_the_study_goes_on(client, tmp_path, monkeypatch):
    from smc_pin.tuning import study as study_module

    monkeypatch.setattr(study_module, "run_trial_batch", _raise_for_small_lambda)
    spec = _spec(ranges={"Lambda": [0.5, 2.0]})
    result = tune(spec, 4, tmp_path, client=client, progress=False, log=None)
    trials = _trials(tmp_path)
    failed = [t for t in trials if t["state"] == "FAIL"]
    assert failed and all("ValueError: a task that raises" in t["error"] for t in failed)
    assert all(t["params"]["Lambda"] < 1.0 for t in failed)
    assert result.trials == 4  # four complete trials in the end: the study went on
    assert not client.processing() or not any(client.processing().values())  # none left


def _summary(trimmed, rate=100.0, failed=0):
    nan = math.nan
    return summarize_rows([]).__class__(
        p50_rms=trimmed, p95_rms=trimmed, mean_rms=trimmed, max_rms=trimmed, chattering=10.0,
        p95_chattering=10.0, saturation=0.0, max_saturation=0.0, failed=failed, episodes=10,
        trimmed_rms=trimmed, cvar_rms=nan, torque_rate=rate, max_torque_rate=rate,
    )  # fmt: skip


def test_the_pick_never_loses_to_auto_held_out():
    from smc_pin.tuning import choose_on_held_out

    spec = _spec(objective="trimmed_rms", max_torque_rate=1000.0)
    auto = _summary(0.30)
    # better on training (0.1), worse held out (0.35): auto is kept, and said
    kept = choose_on_held_out(spec, [(4, 0.1, _summary(0.35))], auto)
    assert kept.number is None and kept.verdict.startswith("auto kept: none of the 1 best")
    assert "0.35" in kept.verdict and "0.3" in kept.verdict
    # better held out, but one episode above the torque-rate limit: not picked either
    fast = choose_on_held_out(spec, [(4, 0.1, _summary(0.2, rate=1500.0))], auto)
    assert fast.number is None and "infeasible there" in fast.verdict
    # a better trimmed mean held out but a worse p95: not picked (p95 never above auto's)
    worse_tail = dataclasses.replace(_summary(0.2), p95_rms=0.5)
    assert choose_on_held_out(spec, [(4, 0.1, worse_tail)], auto).number is None
    # a failed held-out episode: not picked
    assert choose_on_held_out(spec, [(4, 0.1, _summary(0.2, failed=1))], auto).number is None
    # of two that beat auto, the better held out, whatever their training order
    two = [(4, 0.1, _summary(0.28)), (7, 0.2, _summary(0.25))]
    pick = choose_on_held_out(spec, two, auto)
    assert pick.number == 7 and pick.held_out.trimmed_rms == 0.25
    assert [c["beats_auto"] for c in pick.checked] == [True, True]
    assert choose_on_held_out(spec, [], auto).verdict == "auto kept: no feasible trial"


def test_new_tuning_keys_are_checked():
    spec = _spec(robot="su_leung_2link", batch=3, max_failed=1, max_torque_rate=900)
    assert spec.batch == 3 and spec.max_failed == 1 and spec.max_torque_rate == 900.0
    for bad, text in (
        ({"batch": 0}, "batch must be an integer >= 1"),
        ({"max_torque_rate": -1}, "max_torque_rate must be a rate > 0"),
        ({"objective": "torque_rat"}, "objective must be one or two"),
    ):
        with pytest.raises(ConfigurationError, match=text):
            _spec(**bad)


def test_best_gains_of_a_study_with_a_drive_rebuild_the_tuned_controller(client, tmp_path):
    """best_gains.toml holds the trials' own gains (the drive's terms included): loaded into
    new controllers, they give the pick's held-out figures again, to 1e-9."""
    from dataclasses import replace

    from smc_pin.campaign import episodes_of, run_episode

    data = {
        "campaign": {
            "name": "drive",
            "episodes": 2,
            "duration": 0.4,
            "robots": ["panda"],
            "plants": ["pinocchio"],
            "sensing": ["exact"],
            "actuator": "franka",
        },
        "perturbations": {"payload_kg": [0.0, 1.0]},
        "tuning": {"objective": "p95_rms", "held_out_candidates": 1, "batch": 2},
    }
    spec = TuningSpec.from_dict(data)
    result = tune(spec, 2, tmp_path, client=client, progress=False, log=None)
    picked = result.held_out["tuned" if "tuned" in result.held_out else "auto"]
    path = tmp_path / "best_gains.toml"
    rebuilt = JointSMC.from_gains(cached_robot("panda"), path)
    assert rebuilt.law.torque_rate_limit is not None and rebuilt.governor is not None
    held_spec = replace(spec.campaign, seed=spec.held_out_seed, episodes=spec.campaign.episodes)

    def from_file(setup):
        return JointSMC.from_gains(setup.regressor, path), None

    again = summarize_rows([run_episode(ep, from_file) for ep in episodes_of(held_spec)])
    assert again.episodes == picked.episodes and again.failed == picked.failed == 0
    for name in ("p50_rms", "p95_rms", "mean_rms", "max_rms", "max_torque_rate"):
        assert getattr(again, name) == pytest.approx(getattr(picked, name), rel=1e-9), name


def _recorded_bars(monkeypatch):
    import smc_pin.tuning.study as study_module

    closed: list[bool] = []
    made = study_module.progress_bar

    def bar(**kwargs):
        made_bar = made(**kwargs)
        close = made_bar.close

        def recorded_close():
            closed.append(True)
            close()

        made_bar.close = recorded_close
        return made_bar

    monkeypatch.setattr(study_module, "progress_bar", bar)
    return study_module, closed


def test_a_study_whose_every_task_fails_ends_and_closes_its_bar(client, tmp_path, monkeypatch):
    import threading

    study_module, closed = _recorded_bars(monkeypatch)

    def broken(episodes, factors):
        raise RuntimeError("the plant cannot be built")

    monkeypatch.setattr(study_module, "run_trial_batch", broken)
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            tune(_spec(), 2, tmp_path, client=client, progress=False, log=None)
        except BaseException as exc:  # the held-out check's tasks fail too
            outcome.append(exc)
        else:
            outcome.append(None)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(180)
    assert not worker.is_alive(), "tune did not end when every task failed"
    assert isinstance(outcome[0], ConfigurationError) and "task raised" in str(outcome[0])
    trials = _trials(tmp_path)
    assert len(trials) == 2 and all(t["state"] == "FAIL" for t in trials)
    assert closed  # the bar is closed on this path too


def test_the_progress_bar_is_closed_when_a_round_raises(client, tmp_path, monkeypatch):
    study_module, closed = _recorded_bars(monkeypatch)

    def interrupted(*args):
        raise RuntimeError("interrupted")

    monkeypatch.setattr(study_module, "_evaluate", interrupted)
    with pytest.raises(RuntimeError, match="interrupted"):
        tune(_spec(), 2, tmp_path, client=client, progress=False, log=None)
    assert closed
    import optuna

    study = optuna.load_study(study_name="tiny", storage=f"sqlite:///{tmp_path / 'study.db'}")
    states = {t.state for t in study.trials}
    assert states == {optuna.trial.TrialState.FAIL}  # asked, never told: failed
