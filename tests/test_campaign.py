"""Robustness campaigns on Dask: specs, determinism, resume, a real cluster, faults, loopback."""

from __future__ import annotations

import dataclasses
import ipaddress
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from smc_pin import SmcPinError
from smc_pin.campaign import Campaign, CampaignSpec, episodes_of, run_episode
from smc_pin.campaign.bench import LoopbackCluster
from smc_pin.cli.main import main
from smc_pin.controllers import arm_controller
from smc_pin.errors import SimulationError

from .conftest import cached_robot

distributed = pytest.importorskip("distributed")


def tiny(episodes: int = 3, **camp: Any) -> dict[str, Any]:
    """A spec of 0.2 s ur5 episodes on the Pinocchio plant (about 0.1 s of work each)."""
    base: dict[str, Any] = {
        "name": "tiny",
        "episodes": episodes,
        "duration": 0.2,
        "robots": ["ur5"],
        "controllers": ["smc", "computed_torque"],
        "plants": ["pinocchio"],
        "sensing": ["exact"],
        "seed": 7,
    }
    base.update(camp)
    pert = {"payload_kg": [0.0, 3.0], "delay_periods": [0, 2], "initial_error_rad": [0.0, 0.1]}
    return {"campaign": base, "perturbations": pert}


def write_toml(path: Path, spec: dict[str, Any]) -> Path:
    def value(v: Any) -> str:
        return json.dumps(v)

    lines = []
    for table, entries in spec.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {value(v)}" for k, v in entries.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def local_client() -> Iterator[Any]:
    """An in-process LocalCluster (threads), two workers of one thread, on loopback."""
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=["wall_s"]).reset_index(drop=True)


# --- specs ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda s: s["campaign"].update(episdoes=3), ["'episdoes'", "valid:", "episodes"]),
        (lambda s: s["perturbations"].update(payload=[0, 1]), ["'payload'", "payload_kg"]),
        (lambda s: s.update(extra={}), ["'extra'", "campaign, perturbations"]),
        (lambda s: s["perturbations"].update(viscous=[1.0, 0.5]), ["viscous", "lo > hi"]),
        (lambda s: s["perturbations"].update(payload_kg=[-1.0, 2.0]), ["payload_kg", "negative"]),
        (lambda s: s["perturbations"].update(mass_scale=[0.0, 1.2]), ["mass_scale", "> 0"]),
        (lambda s: s["perturbations"].update(delay_periods=[0, 1.5]), ["delay_periods"]),
        (
            lambda s: s["campaign"].update(controllers=["smc", "pid"]),
            ["controllers", "classic_smc"],
        ),
        (lambda s: s["campaign"].update(robots=["no_such_arm"]), ["robots", "no_such_arm", "ur5"]),
        (lambda s: s["campaign"].update(plants=["gazebo"]), ["plants", "mujoco"]),
        (lambda s: s["campaign"].update(actuator="kuka"), ["actuator", "franka", "none"]),
        (lambda s: s["campaign"].update(actuator="franka"), ["franka", "ur5", "nv = 6"]),
        (lambda s: s["campaign"].update(friction_model="lugre"), ["friction_model", "sign"]),
        (
            lambda s: (
                s["campaign"].update(friction_model="stick_slip"),
                s["perturbations"].update(coulomb=[0.0, 1.0]),
            ),
            ["stick_slip", "frictionloss", "pinocchio"],
        ),
        (lambda s: s["campaign"].update(episodes=0), ["episodes", "> 0"]),
        (lambda s: s["campaign"].update(episodes=-3), ["episodes", "> 0"]),
        (lambda s: s["campaign"].update(duration=-1.0), ["duration", "> 0"]),
        (
            lambda s: s["campaign"].update(space="cartesian", controllers=["adaptive"]),
            ["adaptive", "cartesian", "computed_torque"],
        ),
    ],
)
def test_bad_spec_is_rejected_before_any_work(
    tmp_path: Path, change: Any, words: list[str]
) -> None:
    spec = tiny()
    change(spec)
    with pytest.raises(SmcPinError) as err:
        CampaignSpec.from_dict(spec)
    for word in words:
        assert word in str(err.value)
    out = tmp_path / "never"
    code = main(["campaign", str(write_toml(tmp_path / "bad.toml", spec)), "--out", str(out)])
    assert code == 2
    assert not out.exists()  # nothing was started


def test_example_specs_are_valid() -> None:
    folder = Path(__file__).resolve().parents[1] / "campaigns"
    specs = sorted(p for p in folder.glob("*.toml") if not p.name.startswith("tune-"))
    assert len(specs) >= 3
    for path in specs:
        spec = CampaignSpec.from_toml(path)
        assert spec.n_episodes == spec.episodes * len(spec.combinations)
    from smc_pin.tuning import TuningSpec  # the tuning specs: a campaign plus [tuning]

    tuning = sorted(folder.glob("tune-*.toml"))
    assert len(tuning) >= 2
    for path in tuning:
        assert TuningSpec.from_toml(path).campaign.controllers == ("smc",)
    big = CampaignSpec.from_toml(folder / "panda-1000.toml")
    assert big.n_episodes >= 1000
    assert set(big.controllers) == {"smc", "classic_smc", "adaptive", "computed_torque"}


def test_episodes_are_determined_by_spec_and_index() -> None:
    spec = CampaignSpec.from_dict(tiny(episodes=20))
    a, b = episodes_of(spec), episodes_of(CampaignSpec.from_dict(tiny(episodes=20)))
    assert a == b and [e.key for e in a] == [e.key for e in b]
    assert len({e.key for e in a}) == len(a) == 40
    # every combination meets the same draws (common random numbers), within the ranges
    smc = [e for e in a if e.controller == "smc"]
    ct = [e for e in a if e.controller == "computed_torque"]
    assert [e.payload_kg for e in smc] == [e.payload_kg for e in ct]
    payloads = np.array([e.payload_kg for e in smc])
    assert np.all((payloads >= 0) & (payloads <= 3)) and np.ptp(payloads) > 1
    assert {e.delay_periods for e in smc} == {0, 1, 2}
    # draw i does not depend on how many draws there are; another seed draws otherwise
    fewer = episodes_of(CampaignSpec.from_dict(tiny(episodes=5)))
    assert [e.key for e in fewer if e.controller == "smc"] == [e.key for e in smc[:5]]
    other = episodes_of(CampaignSpec.from_dict(tiny(episodes=20, seed=8)))
    assert other[0].payload_kg != a[0].payload_kg


# --- runs -------------------------------------------------------------------------------------


def test_episode_matches_a_direct_simulation() -> None:
    """One campaign row against the same run built from the public API by hand."""
    import pinocchio as pin

    from smc_pin import JointSMC, SinusoidTrajectory, SlotineLiRegressor, load_robot, simulate
    from smc_pin.sensing import SensorModel
    from smc_pin.simulation import tracking_metrics
    from smc_pin.simulation.tracking import payload_past_last_joint

    spec = CampaignSpec.from_dict(tiny(episodes=2, controllers=["smc"]))
    ep = episodes_of(spec)[1]
    row = run_episode(ep)
    assert row["status"] == "ok"
    robot = load_robot("ur5", load_geometry=False)
    q_ref = robot.home()
    sensor = SensorModel(delay_periods=ep.delay_periods)
    ctrl = JointSMC.auto(SlotineLiRegressor(robot, "base"), 1e-3, q_ref=q_ref, sensor=sensor)
    q0 = pin.integrate(robot.model, q_ref, np.full(robot.nv, ep.initial_error_rad))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(
            payload_past_last_joint(robot, ep.payload_kg),
            ctrl,
            SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model),
            0.2,
            q0=q0,
            sensor=sensor,
            progress=False,
        )
    m = tracking_metrics(result, 0.1)
    assert math.isclose(row["rms"], math.degrees(float(np.max(m.rms_error))), rel_tol=1e-12)
    assert math.isclose(row["peak_torque"], float(np.max(m.max_abs_torque)), rel_tol=1e-12)


def test_cartesian_episode_reports_millimetres() -> None:
    spec = CampaignSpec.from_dict(
        tiny(episodes=1, space="cartesian", controllers=["smc", "computed_torque"])
    )
    smc, ct = (run_episode(ep) for ep in episodes_of(spec))
    for row in (smc, ct):
        assert row["status"] == "ok" and row["unit"] == "mm"
        assert 0 < row["rms"] <= row["max"] and row["peak_torque"] > 0
    assert smc["controller"] == "smc" and smc["rms"] < 1.0  # the pose circle within 1 mm


def test_local_campaign_streams_records_failures_and_is_deterministic(
    tmp_path: Path, local_client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    import smc_pin.simulation as simulation  # run_episode imports simulate from here

    campaign = Campaign(CampaignSpec.from_dict(tiny(episodes=3)))
    original, bad_seed = simulation.simulate, campaign.episodes[1].seed

    def diverge_on_draw_1(*args: Any, **kwargs: Any) -> Any:
        if kwargs["seed"] == bad_seed:
            raise SimulationError("simulation diverged at t = 0.1 s (test)")
        return original(*args, **kwargs)

    monkeypatch.setattr(simulation, "simulate", diverge_on_draw_1)
    batches: list[int] = []
    a = campaign.run(
        tmp_path / "a",
        local_client,
        progress=False,
        log=None,
        on_batch=lambda r: batches.append(len(r)),
    )
    assert sum(batches) == 6 and len(batches) > 1  # streamed, batch by batch
    rows = pd.read_parquet(tmp_path / "a" / "episodes.parquet")
    assert len(rows) == 6 and list(rows["key"]) == [e.key for e in campaign.episodes]
    assert list(rows["status"]) == ["ok", "diverged", "ok", "ok", "diverged", "ok"]
    assert rows["message"][1].startswith("simulation diverged")
    assert np.isnan(rows["rms"][1]) and np.all(np.isfinite(rows["rms"][rows["status"] == "ok"]))
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    for combo in summary["combinations"]:
        group = rows[rows["controller"] == combo["controller"]]
        ok = group[group["status"] == "ok"]
        assert combo["episodes"] == 3 and combo["diverged"] == 1
        assert combo["success_rate"] == pytest.approx(np.sum(ok["rms"] <= 0.5) / 3)
        assert combo["rms_max"] == pytest.approx(ok["rms"].max())
    assert (
        "| ur5 | joint | pinocchio | exact | smc | 3 |"
        in (tmp_path / "a" / "summary.md").read_text()
    )
    # the same spec again, into another folder: identical rows
    b = campaign.run(tmp_path / "b", local_client, progress=False, log=None)
    assert a.ran == b.ran == 6
    pd.testing.assert_frame_equal(comparable(a.episodes), comparable(b.episodes))


def test_interrupted_run_resumes_with_only_the_missing_episodes(
    tmp_path: Path, local_client: Any
) -> None:
    campaign = Campaign(CampaignSpec.from_dict(tiny(episodes=6)))

    def interrupt(rows: list[dict[str, Any]]) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        campaign.run(tmp_path, local_client, progress=False, log=None, on_batch=interrupt)
    first = pd.read_parquet(tmp_path / "episodes.parquet")  # written on the way out
    assert 0 < len(first) < 12
    said: list[str] = []
    result = campaign.run(tmp_path, local_client, progress=False, log=said.append)
    assert result.skipped == len(first) and result.ran == 12 - len(first)
    assert any(f"{len(first)} of 12 episodes already" in s for s in said)
    rows = result.episodes
    assert len(rows) == 12 and rows["key"].is_unique
    kept = rows.set_index("key").loc[first["key"]]
    assert np.array_equal(kept["wall_s"].to_numpy(), first["wall_s"].to_numpy())  # not rerun
    again = campaign.run(tmp_path, local_client, progress=False, log=None)
    assert again.ran == 0 and again.skipped == 12
    # another spec into the same folder: its own rows; the first spec's are kept aside
    other = Campaign(CampaignSpec.from_dict(tiny(episodes=1, seed=8)))
    assert other.run(tmp_path, local_client, progress=False, log=None).ran == 2
    assert len(pd.read_parquet(tmp_path / "episodes.parquet")) == 2
    kept_aside = pd.read_parquet(tmp_path / "other_episodes.parquet")
    assert sorted(kept_aside["key"]) == sorted(rows["key"])


def test_ctrl_c_keeps_the_finished_episodes(tmp_path: Path) -> None:
    """SIGINT to a running `smc-pin campaign`: exit 130, finished episodes on disk, no worker."""
    import psutil

    spec = write_toml(tmp_path / "spec.toml", tiny(episodes=20))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "smc_pin", "campaign", str(spec), "--out", str(out)]
    proc = subprocess.Popen(
        [*command, "--workers", "1", "--quiet", "--no-dashboard"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # even under nohup
    )
    try:
        deadline = time.monotonic() + 180  # the first part; a loaded machine is slow
        while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.05)
        children = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGINT)
        printed, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, printed
    assert "interrupted" in printed
    rows = pd.read_parquet(out / "episodes.parquet")
    assert 0 < len(rows) < 40 and rows["key"].is_unique
    assert not list((out / "parts").glob("*.parquet"))  # merged
    psutil.wait_procs(children, timeout=15)
    assert children and not any(c.is_running() for c in children)


def _listening(pids: set[int]) -> list[tuple[int, str, int]]:
    import psutil

    out = []
    for pid in pids:
        try:
            conns = psutil.Process(pid).net_connections(kind="inet")
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        out += [(pid, c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]
    return out


def test_local_cluster_listens_on_loopback_only(tmp_path: Path) -> None:
    import psutil

    me = psutil.Process()
    seen: list[tuple[int, str, int]] = []
    said: list[str] = []

    def inspect(rows: list[dict[str, Any]]) -> None:
        pids = {me.pid} | {p.pid for p in me.children(recursive=True)}
        seen.extend(_listening(pids))

    campaign = Campaign(CampaignSpec.from_dict(tiny(episodes=2)))
    result = campaign.run(tmp_path, workers=2, progress=False, log=said.append, on_batch=inspect)
    assert result.ran == 4 and result.workers == 2
    assert len(seen) >= 4  # scheduler, dashboard, two workers (and their nannies)
    outside = [
        s for s in seen if ipaddress.ip_address(s[1]) not in ipaddress.ip_network("127.0.0.0/8")
    ]
    assert not outside, outside
    url = next(s for s in said if s.startswith("dashboard: "))
    assert url.startswith("dashboard: http://127.0.0.1:")
    assert int(url.split(":")[-1].split("/")[0]) in {port for _, _, port in seen}


# --- a real cluster: `dask scheduler` and two `dask worker` processes on 127.0.0.1 ----------


@pytest.fixture
def dask_cluster() -> Iterator[LoopbackCluster]:
    cluster = LoopbackCluster(2)
    try:
        with distributed.Client(cluster.address, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
        yield cluster
    finally:
        cluster.stop()
    for proc in [cluster.scheduler, *cluster.workers]:
        assert proc.poll() is not None
        assert not _alive(proc.pid)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_cli_runs_against_a_started_scheduler(
    tmp_path: Path,
    dask_cluster: LoopbackCluster,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spec = write_toml(tmp_path / "spec.toml", tiny(episodes=3))
    out = tmp_path / "out"
    code = main(
        ["campaign", str(spec), "--out", str(out), "--scheduler", dask_cluster.address, "--quiet"]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert dask_cluster.address in printed and "ran 6 episodes, skipped 0" in printed
    rows = pd.read_parquet(out / "episodes.parquet")
    assert len(rows) == 6 and set(rows["status"]) == {"ok"}
    assert (out / "summary.md").exists() and (out / "rms_vs_payload.png").exists()
    # the same campaign on the in-process path gives the same rows (the cluster changes nothing)
    local = Campaign(CampaignSpec.from_toml(spec)).episodes
    again = pd.DataFrame([run_episode(ep) for ep in local])
    pd.testing.assert_frame_equal(comparable(rows), comparable(again), check_dtype=False)
    # one more draw, through DASK_SCHEDULER_ADDRESS: only the two new episodes run there
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", dask_cluster.address)
    bigger = write_toml(tmp_path / "bigger.toml", tiny(episodes=4))
    assert main(["campaign", str(bigger), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert dask_cluster.address in printed and "ran 2 episodes, skipped 6" in printed
    assert len(pd.read_parquet(out / "episodes.parquet")) == 8


def test_a_killed_worker_loses_no_episode(tmp_path: Path, dask_cluster: LoopbackCluster) -> None:
    campaign = Campaign(CampaignSpec.from_dict(tiny(episodes=8)))
    victim = dask_cluster.workers[0]
    killed_after: list[int] = []
    done: list[int] = []

    def kill_once(rows: list[dict[str, Any]]) -> None:
        done.append(len(rows))
        if not killed_after:
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=15)
            killed_after.append(sum(done))

    with distributed.Client(dask_cluster.address) as client:
        result = campaign.run(
            tmp_path, client, progress=False, log=None, on_batch=kill_once, task_s=0.3
        )
        assert len(client.scheduler_info()["workers"]) == 1
    assert killed_after and killed_after[0] < 16  # killed in the middle
    rows = result.episodes
    assert len(rows) == 16 and rows["key"].is_unique
    assert sorted(rows["key"]) == sorted(e.key for e in campaign.episodes)
    assert set(rows["status"]) == {"ok"}


# --- results keyed on what produced them; infrastructure is not the law ------------------------


def _paper_spec(urdf: Path, episodes: int = 2) -> CampaignSpec:
    data = tiny(episodes=episodes, robots=[str(urdf)], controllers=["smc"])
    data["perturbations"] = {"payload_kg": [0.0, 0.5]}
    return CampaignSpec.from_dict(data)


def test_a_changed_urdf_or_code_reruns_its_episodes(
    tmp_path: Path, local_client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from smc_pin.campaign import fingerprint
    from smc_pin.robot import known_robots

    urdf = tmp_path / "arm.urdf"
    text = known_robots()["su_leung_2link"].urdf.read_text()
    urdf.write_text(text)
    out = tmp_path / "out"
    first = Campaign(_paper_spec(urdf)).run(out, local_client, progress=False, log=None)
    assert first.ran == 2
    again = Campaign(_paper_spec(urdf)).run(out, local_client, progress=False, log=None)
    assert again.ran == 0 and again.skipped == 2
    last = json.loads((out / "summary.json").read_text())["last_run"]
    assert last["reused"] == 2 and "same robot files" in last["reused_because"]
    # one link's mass scaled by 1.5 in the file: the old rows move aside, the new robot runs
    urdf.write_text(text.replace('<mass value="0.5"/>', '<mass value="0.75"/>', 1))
    said: list[str] = []
    changed = Campaign(_paper_spec(urdf)).run(out, local_client, progress=False, log=said.append)
    assert changed.ran == 2 and changed.skipped == 0
    assert any("other robot files" in s for s in said)
    last = json.loads((out / "summary.json").read_text())["last_run"]
    assert last["set_aside"] == {"were made with other robot files (the URDF changed)": 2}
    assert not np.allclose(changed.episodes["rms"], first.episodes["rms"])  # a new plant
    aside = pd.read_parquet(out / "other_episodes.parquet")
    assert sorted(aside["key"]) == sorted(first.episodes["key"])
    # other code: everything runs anew, and the summary says why
    monkeypatch.setattr(fingerprint, "code_fingerprint", lambda: "0.1.0+other")
    recoded = Campaign(_paper_spec(urdf)).run(out, local_client, progress=False, log=None)
    assert recoded.ran == 2
    last = json.loads((out / "summary.json").read_text())["last_run"]
    assert list(last["set_aside"]) == [f"were made by other code ({changed.episodes['code'][0]})"]


_LOST: set[str] = set()


def _killed(key: str) -> Exception:
    from types import SimpleNamespace

    worker = SimpleNamespace(address="tcp://127.0.0.1:1")
    return distributed.scheduler.KilledWorker(key, worker, 0)  # type: ignore[arg-type]


def _lose_each_batch_once(episodes: list[Any], controller: Any = None) -> list[dict[str, Any]]:
    """A worker lost on the first attempt of every batch (in-process cluster: shared state)."""
    from smc_pin.campaign import run_batch

    if episodes[0].key not in _LOST:
        _LOST.add(episodes[0].key)
        raise _killed(episodes[0].key)
    return run_batch(episodes, controller)


def _always_lost(episodes: list[Any], controller: Any = None) -> list[dict[str, Any]]:
    raise distributed.comm.CommClosedError("connection to the worker lost (test)")


def test_infrastructure_failures_are_retried_and_not_counted_against_the_law(
    tmp_path: Path, local_client: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from smc_pin.campaign import campaign as campaign_module

    spec = CampaignSpec.from_dict(tiny(episodes=2))
    # lost once per task: retried in the run, every episode a controller outcome
    monkeypatch.setattr(campaign_module, "run_batch", _lose_each_batch_once)
    result = Campaign(spec).run(tmp_path / "a", local_client, progress=False, log=None)
    assert _LOST and list(result.episodes["status"]) == ["ok"] * 4
    assert set(result.episodes["failure_kind"]) == {""}
    # lost on every attempt: recorded as infrastructure, not against the law (another seed:
    # other task keys than the first run's, which the cluster may still hold)
    spec = CampaignSpec.from_dict(tiny(episodes=2, seed=9))
    monkeypatch.setattr(campaign_module, "run_batch", _always_lost)
    lost = Campaign(spec).run(tmp_path / "b", local_client, progress=False, log=None)
    rows = lost.episodes
    assert list(rows["status"]) == ["failed"] * 4
    assert set(rows["failure_kind"]) == {"infrastructure"}
    assert all("after 3 attempts: CommClosedError" in m for m in rows["message"])
    for combo in lost.summary:
        assert combo["failed"] == 0 and combo["diverged"] == 0 and combo["infrastructure"] == 2
        assert combo["episodes"] == 2 and math.isnan(combo["success_rate"])
    assert "(+2 infrastructure)" in (tmp_path / "b" / "summary.md").read_text()
    # on resume they run again
    monkeypatch.undo()
    said: list[str] = []
    resumed = Campaign(spec).run(tmp_path / "b", local_client, progress=False, log=said.append)
    assert resumed.ran == 4 and list(resumed.episodes["status"]) == ["ok"] * 4
    assert any("4 episodes lost to the infrastructure last time" in s for s in said)
    assert set(resumed.episodes["failure_kind"]) == {""}


def test_a_controller_failure_is_the_laws() -> None:
    from smc_pin.campaign import is_infrastructure_error
    from smc_pin.campaign.episode import _torque_limit

    # the saturation column reads the SMCs' limit where they hold it (on their law)
    robot = cached_robot("ur5")
    for name in ("SMC bound estimation", "classic SMC", "computed torque"):
        limit = _torque_limit(arm_controller(name, robot, robot.home()))
        assert np.array_equal(limit, robot.effort_limit)

    spec = CampaignSpec.from_dict(tiny(episodes=1, controllers=["smc"]))
    # franka's 7 joint limits on the 6-joint ur5 (the spec refuses it; an episode made by hand)
    row = run_episode(dataclasses.replace(episodes_of(spec)[0], actuator="franka"))
    assert row["status"] == "failed" and row["failure_kind"] == "controller"
    assert is_infrastructure_error(_killed("k"))
    assert is_infrastructure_error(MemoryError()) and not is_infrastructure_error(ValueError())
