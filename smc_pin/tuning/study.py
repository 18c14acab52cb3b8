"""`tune`: an Optuna study of the SMC's gains over a campaign, run on Dask, judged held out.

Each trial draws factors of the `auto` gains (log-uniform in the spec's ranges), runs the
campaign's episodes with them (in tasks on the Dask cluster, as campaigns do) and reports the
spec's objective(s) over the episodes. A trial with a diverged or failed episode, or one that
holds a torque limit longer than `max_saturation` of the measured windows' time (over all its
episodes: a payload beyond the arm's limits saturates any gains, and counts in proportion), or
(with `chattering_vs_auto`) chatters more than that multiple of `auto`, is infeasible: its
values are kept, flagged, and the sampler is told through the trial's constraint.

Trial 0 is `auto` itself (every factor 1, clipped into the ranges), so a study never reports
gains worse than `auto` on its own draws unless `auto` is infeasible there. The sampler is
seeded (TPE for one objective, NSGA-II for two); trials are asked in rounds of
as many as the cluster has workers and told in trial order, so the same spec gives the same
study. The study lives in `DIR/study.db` (SQLite, or any Optuna storage URL, e.g. a database
that several machines reach) and resumes: trials left unfinished by an interrupted run are
marked failed, and the sampler is reseeded from the number of trials so far, so a resumed
study does not repeat its first trials.

The best feasible trial is then run on the held-out draws (`held_out_seed`) together with
`auto` (all factors 1), and on the training draws `auto` too, for the report.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from smc_pin.campaign.episode import Episode, episodes_of
from smc_pin.controllers.gains_file import GainsFile, write_gains
from smc_pin.errors import ConfigurationError
from smc_pin.tuning.evaluate import run_trial_batch, trial_gains
from smc_pin.tuning.spec import TuningSpec

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["TrialSummary", "TuningResult", "summarize_rows", "tune"]


@dataclass(frozen=True)
class TrialSummary:
    """A gain set's figures over a set of episodes.

    Attributes:
        p50_rms, p95_rms, mean_rms, max_rms: over the episodes' RMS [deg or mm] (NaN when
            none ran).
        chattering, p95_chattering: mean and p95 of the chattering index [N·m/s].
        saturation: the share of the episodes' windows, all together, with a torque at its
            limit (the infeasibility test).
        max_saturation: the largest share of one episode's window at a torque limit.
        failed: episodes that diverged or failed.
        episodes: episodes run.
    """

    p50_rms: float
    p95_rms: float
    mean_rms: float
    max_rms: float
    chattering: float
    p95_chattering: float
    saturation: float
    max_saturation: float
    failed: int
    episodes: int

    def value(self, name: str) -> float:
        """The objective `name` (a name of `OBJECTIVES`)."""
        return float(getattr(self, name))

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly (NaN as None)."""
        return {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in self.__dict__.items()
        }


@dataclass(frozen=True)
class TuningResult:
    """What `tune` found and wrote.

    Attributes:
        folder: the results folder.
        best: the best feasible trial's factors of `auto` (None if none was feasible).
        best_number: its trial number (None if none).
        train: the best trial and `auto` on the training draws (`{"tuned": ..., "auto": ...}`).
        held_out: the same on the held-out draws.
        trials: complete trials in the study.
        feasible: how many of them are feasible.
        wall_s: this call's wall time [s].
        workers: the cluster's worker threads.
    """

    folder: Path
    best: dict[str, float] | None
    best_number: int | None
    train: dict[str, TrialSummary]
    held_out: dict[str, TrialSummary]
    trials: int
    feasible: int
    wall_s: float
    workers: int


def summarize_rows(rows: Sequence[dict[str, Any]]) -> TrialSummary:
    """The figures of a trial from its episodes' rows."""
    ok = [r for r in rows if r["status"] == "ok"]
    rms = np.array([r["rms"] for r in ok], dtype=float)
    chat = np.array([r["chattering"] for r in ok], dtype=float)
    sat = np.array([r["saturation"] for r in ok], dtype=float)
    nan = math.nan

    def stat(fn: Callable[[np.ndarray], Any], x: np.ndarray) -> float:
        return float(fn(x)) if x.size else nan

    return TrialSummary(
        p50_rms=stat(lambda x: np.percentile(x, 50), rms),
        p95_rms=stat(lambda x: np.percentile(x, 95), rms),
        mean_rms=stat(np.mean, rms),
        max_rms=stat(np.max, rms),
        chattering=stat(np.mean, chat),
        p95_chattering=stat(lambda x: np.percentile(x, 95), chat),
        saturation=stat(np.mean, sat),
        max_saturation=stat(np.max, sat),
        failed=len(rows) - len(ok),
        episodes=len(rows),
    )


def _violation(
    summary: TrialSummary,
    max_saturation: float,
    chattering_vs_auto: float | None = None,
    auto_chattering: float | None = None,
) -> float:
    """≤ 0 when feasible: failed episodes count 1 each, else the worst excess.

    The excesses: of the saturation over its share, and (if asked) of the chattering over its
    multiple of auto's.
    """
    if summary.failed:
        return float(summary.failed)
    excess = float(summary.saturation - max_saturation)
    if chattering_vs_auto is not None and auto_chattering:
        excess = max(excess, summary.chattering / auto_chattering - chattering_vs_auto)
    return excess


def _sampler(spec: TuningSpec, seed: int) -> Any:
    """Seeded TPE (one objective) or NSGA-II (two); constraints come with each trial."""
    import optuna

    if len(spec.objective) == 2:
        return optuna.samplers.NSGAIISampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed)


def _chunks(episodes: Sequence[Episode], n: int) -> list[list[Episode]]:
    n = max(1, min(n, len(episodes)))
    size = math.ceil(len(episodes) / n)
    return [list(episodes[i : i + size]) for i in range(0, len(episodes), size)]


def _evaluate(
    client: Client, sets: Sequence[dict[str, float]], episodes: Sequence[Episode], workers: int
) -> list[list[dict[str, Any]]]:
    """Run every factor set on `episodes`, spread over the cluster; rows per set, in order."""
    per_set = max(1, math.ceil(2 * workers / max(len(sets), 1)))  # ≥ 2 tasks per worker
    futures = []
    for k, factors in enumerate(sets):
        for chunk in _chunks(episodes, per_set):
            futures.append((k, client.submit(run_trial_batch, chunk, factors, pure=False)))
    rows: list[list[dict[str, Any]]] = [[] for _ in sets]
    for k, future in futures:
        rows[k] += future.result()
    return rows


def _best(study: Any, spec: TuningSpec) -> Any | None:
    import optuna

    done = [
        t
        for t in study.trials
        if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("feasible")
    ]
    if not done:
        return None
    return min(done, key=lambda t: (t.values[0], t.number))


def tune(
    spec: TuningSpec | str | Path,
    trials: int,
    out: str | Path = "out/tune",
    *,
    client: Client | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    storage: str | None = None,
    seed: int | None = None,
    progress: bool = True,
    log: Callable[[str], None] | None = print,
) -> TuningResult:
    """Tune the SMC's gains over the spec's campaign; write `DIR/best_gains.toml` and more.

    Args:
        spec: a `TuningSpec` or the path of its TOML file.
        trials: complete trials the study should have (a resumed study runs only the rest).
        out: the results folder: `study.db` (unless `storage`), `best_gains.toml`,
            `study.json` (trials, best, train and held-out figures), `report.md`.
        client: an existing `dask.distributed.Client` (left open).
        scheduler: else a running scheduler's address (or `DASK_SCHEDULER_ADDRESS`); default
            an embedded loopback `LocalCluster` of `workers` processes.
        workers: the embedded cluster's workers (default: cores).
        storage: an Optuna storage URL; default `sqlite:///DIR/study.db`.
        seed: the sampler's seed; default the campaign's.
        progress: show a progress bar over trials.
        log: where messages go (None: nowhere).

    Raises:
        ConfigurationError: trials ≤ 0, a bad spec, or a stored study of other objectives.
    """
    import optuna
    from tqdm import tqdm

    from smc_pin.campaign.campaign import _client, _threads

    if isinstance(trials, bool) or not isinstance(trials, int) or trials <= 0:
        raise ConfigurationError(f"trials must be an integer > 0, got {trials!r}")
    tspec = spec if isinstance(spec, TuningSpec) else TuningSpec.from_toml(spec)
    say = log or (lambda _m: None)
    start = time.perf_counter()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    url = storage or f"sqlite:///{(folder / 'study.db').resolve()}"
    base_seed = tspec.campaign.seed if seed is None else int(seed)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    directions = [optuna.study.StudyDirection.MINIMIZE] * len(tspec.objective)
    try:
        study = optuna.create_study(
            study_name=tspec.name,
            storage=url,
            load_if_exists=True,
            directions=directions,
            sampler=_sampler(tspec, base_seed),
        )
    except ValueError as exc:
        raise ConfigurationError(f"the stored study {tspec.name!r} does not fit: {exc}") from None
    if len(study.directions) != len(directions):
        raise ConfigurationError(
            f"the stored study {tspec.name!r} has {len(study.directions)} objective(s), the "
            f"spec {len(directions)}: use another folder or storage"
        )
    for t in study.trials:  # an interrupted run's trials: failed, not resumed
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    # reseeded by the history, so a resumed study does not draw its first trials again
    study.sampler = _sampler(tspec, base_seed + len(study.trials))
    if not study.trials:  # the first trial is auto itself (clipped into narrowed ranges)
        study.enqueue_trial({p: min(max(1.0, lo), hi) for p, (lo, hi) in tspec.ranges.items()})
    complete = optuna.trial.TrialState.COMPLETE
    n_done = sum(t.state == complete for t in study.trials)
    if n_done:
        say(f"{n_done} of {trials} trials already in {url}: resumed")
    first = next((t for t in study.trials if t.number == 0 and t.state == complete), None)
    auto_chattering = None if first is None else first.user_attrs["summary"]["chattering"]
    training = episodes_of(tspec.campaign)
    held_spec = replace(tspec.campaign, seed=tspec.held_out_seed)
    held = episodes_of(held_spec)
    own: list[Any] = []
    n_workers = 0
    try:
        client = client or _client(scheduler, workers, False, say, own)
        n_workers = _threads(client)
        bar = tqdm(total=trials, initial=min(n_done, trials), desc=tspec.name, unit="trial",
                   disable=not progress)  # fmt: skip
        while n_done < trials:
            batch = [study.ask() for _ in range(min(n_workers, trials - n_done))]
            sets = [
                {p: t.suggest_float(p, lo, hi, log=True) for p, (lo, hi) in tspec.ranges.items()}
                for t in batch
            ]
            results = _evaluate(client, sets, training, n_workers)
            summaries = [summarize_rows(rows) for rows in results]
            if auto_chattering is None and batch[0].number == 0:  # trial 0 is auto
                auto_chattering = summaries[0].chattering
            for trial, summary in zip(batch, summaries, strict=True):
                violation = _violation(
                    summary, tspec.max_saturation, tspec.chattering_vs_auto, auto_chattering
                )
                trial.set_constraint("violation", violation)  # the samplers read it
                trial.set_user_attr("feasible", violation <= 0)
                trial.set_user_attr("summary", summary.as_dict())
                values = [summary.value(o) for o in tspec.objective]
                values = [v if math.isfinite(v) else 1e9 for v in values]
                study.tell(trial, values)
                n_done += 1
                bar.update(1)
            _write_study(folder, tspec, study, None, trials)
        bar.close()
        best = _best(study, tspec)
        best_factors = None if best is None else dict(best.params)
        auto = dict.fromkeys(tspec.parameters, 1.0)
        sets = [auto] if best_factors is None else [best_factors, auto]
        say(f"held-out check: {len(held)} episodes of seed {tspec.held_out_seed}")
        held_rows = _evaluate(client, sets, held, n_workers)
        train_auto = _evaluate(client, [auto], training, n_workers)[0]
    finally:
        for thing in reversed(own):
            thing.close()
    held_out = {"auto": summarize_rows(held_rows[-1])}
    train = {"auto": summarize_rows(train_auto)}
    if best is not None and best_factors is not None:
        held_out["tuned"] = summarize_rows(held_rows[0])
        train["tuned"] = TrialSummary(**best.user_attrs["summary"])
        _write_best_gains(folder, tspec, best_factors, best.number)
    else:
        say("no feasible trial: no best_gains.toml")
    feasible = sum(1 for t in study.trials if t.state == complete and t.user_attrs.get("feasible"))
    result = TuningResult(
        folder, best_factors, None if best is None else best.number, train, held_out,
        sum(t.state == complete for t in study.trials), feasible,
        time.perf_counter() - start, n_workers,
    )  # fmt: skip
    _write_study(folder, tspec, study, result, trials)
    _write_report(folder, tspec, result)
    say(f"wrote {folder / 'study.json'}, report.md" + (", best_gains.toml" if best else ""))
    return result


def _write_best_gains(
    folder: Path, spec: TuningSpec, factors: dict[str, float], number: int
) -> None:
    """best_gains.toml: the tuned gains for the spec's robot, its base sensing and delay."""
    from smc_pin.campaign.episode import _nominal, _regressor
    from smc_pin.sensing import SensorModel

    robot = _nominal(spec.robot)
    reg = _regressor(spec.robot, 0)
    camp = spec.campaign
    sensor = SensorModel.realistic() if "realistic" in camp.sensing else SensorModel()
    cartesian = camp.space == "cartesian"
    gains = trial_gains(
        reg, camp.control_dt, factors, q_ref=robot.home(), sensor=sensor, cartesian=cartesian
    )
    estimator = gains.pop("estimator")
    observer = (
        None
        if estimator is None
        else {"bandwidth": estimator.bandwidth, "delay_periods": estimator.delay_periods}
    )
    task = {"frame": robot.end_effector_frame, "mode": "pose"} if cartesian else None
    notes = {"spec": spec.name, "trial": number, **{f"factor_{k}": v for k, v in factors.items()}}
    write_gains(
        folder / "best_gains.toml",
        GainsFile(
            "CartesianSMC" if cartesian else "JointSMC",
            reg.n_params, camp.control_dt, gains, observer, task, notes,
        ),
    )  # fmt: skip


def _importances(study: Any) -> dict[str, float]:
    import optuna

    feasible = [
        t
        for t in study.trials
        if t.state == optuna.trial.TrialState.COMPLETE and t.user_attrs.get("feasible")
    ]
    if len(feasible) < 3:
        return {}
    try:
        with warnings.catch_warnings():  # its note that low values are the good ones
            warnings.simplefilter("ignore")
            imp = optuna.importance.get_param_importances(
                study, target=lambda t: t.values[0], params=None
            )
    except Exception:  # importances are a figure, not a result
        return {}
    return {k: float(v) for k, v in imp.items()}


def _write_study(
    folder: Path, spec: TuningSpec, study: Any, result: TuningResult | None, trials: int
) -> None:
    import optuna

    rows = []
    for t in study.trials:
        rows.append(
            {
                "number": t.number,
                "state": t.state.name,
                "params": dict(t.params),
                "values": None if t.values is None else list(t.values),
                "feasible": bool(t.user_attrs.get("feasible", False)),
                "summary": t.user_attrs.get("summary"),
            }
        )
    data: dict[str, Any] = {
        "name": spec.name,
        "objective": list(spec.objective),
        "ranges": {k: list(v) for k, v in spec.ranges.items()},
        "max_saturation": spec.max_saturation,
        "held_out_seed": spec.held_out_seed,
        "episodes_per_trial": spec.campaign.n_episodes,
        "trials_requested": trials,
        "trials": rows,
        "importances": _importances(study) if result is not None else {},
        "pareto": [
            t.number
            for t in (study.best_trials if len(spec.objective) == 2 else [])
            if t.state == optuna.trial.TrialState.COMPLETE
        ],
    }
    if result is not None:
        data.update(
            best=result.best,
            best_number=result.best_number,
            train={k: v.as_dict() for k, v in result.train.items()},
            held_out={k: v.as_dict() for k, v in result.held_out.items()},
            complete=result.trials,
            feasible=result.feasible,
            wall_s=result.wall_s,
            workers=result.workers,
        )
    tmp = folder / "study.json.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(folder / "study.json")


def _write_report(folder: Path, spec: TuningSpec, result: TuningResult) -> None:
    unit = "mm" if spec.campaign.space == "cartesian" else "deg"
    lines = [
        f"# Tuning: {spec.name}",
        "",
        f"{result.trials} trials ({result.feasible} feasible) of "
        f"{spec.campaign.n_episodes} episodes each, objective {' and '.join(spec.objective)}, "
        f"{result.wall_s:.0f} s on {result.workers} workers.",
        "",
        f"| draws | gains | p50 RMS [{unit}] | p95 RMS [{unit}] | max RMS [{unit}] | "
        "chattering [N·m/s] | saturation | failed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for draws, table in (("training", result.train), ("held out", result.held_out)):
        for gains in ("tuned", "auto"):
            if gains not in table:
                continue
            s = table[gains]
            lines.append(
                f"| {draws} | {gains} | {s.p50_rms:.4g} | {s.p95_rms:.4g} | {s.max_rms:.4g} | "
                f"{s.chattering:.4g} | {s.saturation:.3g} | {s.failed}/{s.episodes} |"
            )
    if result.best is not None:
        lines += ["", "Best factors of `auto`:", ""]
        lines += [f"- {k}: {v:.4g}" for k, v in result.best.items()]
    (folder / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
