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

import contextlib
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from smc_pin._progress import progress_bar
from smc_pin.campaign import Episode, episodes_of, run_tasks
from smc_pin.controllers.gains_file import GainsFile, write_gains
from smc_pin.errors import ConfigurationError
from smc_pin.tuning.evaluate import run_trial_batch, trial_gains
from smc_pin.tuning.spec import TuningSpec

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "HeldOutChoice",
    "TrialSummary",
    "TuningResult",
    "choose_on_held_out",
    "summarize_rows",
    "tune",
]


@dataclass(frozen=True)
class TrialSummary:
    """A gain set's figures over a set of episodes.

    Attributes:
        p50_rms, p95_rms, mean_rms, max_rms: over the episodes' RMS [deg or mm] (NaN when
            none ran).
        trimmed_rms: the mean RMS without the worst tenth of the episodes.
        cvar_rms: the mean RMS of the worst quarter of the episodes.
        chattering, p95_chattering: mean and p95 of the chattering index [N·m/s].
        saturation: the share of the episodes' windows, all together, with a torque at its
            limit (the infeasibility test).
        max_saturation: the largest share of one episode's window at a torque limit.
        torque_rate: the mean over episodes of the worst joint's max |Δu|/T [N·m/s].
        max_torque_rate: the largest of them [N·m/s].
        rate_limit_share: the largest share of periods a drive spent at its rate limit.
        failed: episodes that diverged or failed by the law.
        infrastructure: episodes lost to the machinery (after retries).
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
    trimmed_rms: float = math.nan
    cvar_rms: float = math.nan
    torque_rate: float = math.nan
    max_torque_rate: float = math.nan
    rate_limit_share: float = math.nan
    infrastructure: int = 0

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
        best: the factors of `auto` written to best_gains.toml: the pick's, or all 1 when
            `auto` is kept (None if no trial was feasible and auto is not either).
        best_number: the pick's trial number (None when `auto` is kept).
        train: the pick and `auto` on the training draws (`{"tuned": ..., "auto": ...}`).
        held_out: the same on the held-out draws.
        trials: complete trials in the study.
        feasible: how many of them are feasible.
        wall_s: this call's wall time [s].
        workers: the cluster's worker threads.
        kept_auto: True when no candidate beat `auto` on the held-out draws.
        verdict: one sentence: what was picked and why (report.md says it).
        candidates: per candidate checked held out: trial number, training and held-out
            objective, feasible there, beats auto.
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
    kept_auto: bool = False
    verdict: str = ""
    candidates: tuple[dict[str, Any], ...] = ()


def summarize_rows(rows: Sequence[dict[str, Any]]) -> TrialSummary:
    """The figures of a trial from its episodes' rows."""
    lost = [r for r in rows if r.get("failure_kind") == "infrastructure"]
    ok = [r for r in rows if r["status"] == "ok"]
    rms = np.array([r["rms"] for r in ok], dtype=float)
    chat = np.array([r["chattering"] for r in ok], dtype=float)
    sat = np.array([r["saturation"] for r in ok], dtype=float)
    rate = np.array([r.get("max_torque_rate", math.nan) for r in ok], dtype=float)
    share = np.array([r.get("rate_limit_share", math.nan) for r in ok], dtype=float)
    nan = math.nan

    def stat(fn: Callable[[np.ndarray], Any], x: np.ndarray) -> float:
        return float(fn(x)) if x.size else nan

    def trimmed(x: np.ndarray) -> float:  # the mean without the worst tenth
        keep = x.size - math.floor(0.1 * x.size)
        return float(np.mean(np.sort(x)[:keep]))

    def cvar(x: np.ndarray) -> float:  # the mean of the worst quarter
        worst = max(1, math.ceil(0.25 * x.size))
        return float(np.mean(np.sort(x)[-worst:]))

    return TrialSummary(
        trimmed_rms=stat(trimmed, rms),
        cvar_rms=stat(cvar, rms),
        torque_rate=stat(np.mean, rate),
        max_torque_rate=stat(np.max, rate),
        rate_limit_share=stat(np.max, share),
        infrastructure=len(lost),
        p50_rms=stat(lambda x: np.percentile(x, 50), rms),
        p95_rms=stat(lambda x: np.percentile(x, 95), rms),
        mean_rms=stat(np.mean, rms),
        max_rms=stat(np.max, rms),
        chattering=stat(np.mean, chat),
        p95_chattering=stat(lambda x: np.percentile(x, 95), chat),
        saturation=stat(np.mean, sat),
        max_saturation=stat(np.max, sat),
        failed=len(rows) - len(ok) - len(lost),
        episodes=len(rows),
    )


def _violation(
    summary: TrialSummary,
    max_saturation: float,
    chattering_vs_auto: float | None = None,
    auto_chattering: float | None = None,
    *,
    max_failed: int = 0,
    max_torque_rate: float | None = None,
) -> float:
    """≤ 0 when feasible: failed episodes beyond `max_failed` count 1 each, else the worst excess.

    The excesses: of the saturation over its share, (if asked) of the chattering over its
    multiple of auto's, and of the worst episode's torque rate over `max_torque_rate`
    (relative).
    """
    if summary.failed > max_failed or summary.infrastructure:
        return float(max(summary.failed - max_failed, 0) + summary.infrastructure)
    excess = float(summary.saturation - max_saturation)
    if chattering_vs_auto is not None and auto_chattering:
        excess = max(excess, summary.chattering / auto_chattering - chattering_vs_auto)
    if max_torque_rate is not None:
        worst = summary.max_torque_rate
        excess = max(excess, (worst / max_torque_rate - 1.0) if math.isfinite(worst) else 1.0)
    return excess


def _spec_violation(spec: TuningSpec, summary: TrialSummary, auto_chattering: Any) -> float:
    return _violation(
        summary, spec.max_saturation, spec.chattering_vs_auto, auto_chattering,
        max_failed=spec.max_failed, max_torque_rate=spec.max_torque_rate,
    )  # fmt: skip


def _sampler(spec: TuningSpec, seed: int) -> Any:
    """Seeded TPE (one objective) or NSGA-II (two); constraints come with each trial."""
    import optuna

    if len(spec.objective) == 2:
        return optuna.samplers.NSGAIISampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=spec.startup_trials)


def _chunks(episodes: Sequence[Episode], n: int) -> list[list[Episode]]:
    n = max(1, min(n, len(episodes)))
    size = math.ceil(len(episodes) / n)
    return [list(episodes[i : i + size]) for i in range(0, len(episodes), size)]


def _evaluate(
    client: Client, sets: Sequence[dict[str, float]], episodes: Sequence[Episode], workers: int
) -> list[list[dict[str, Any]] | BaseException]:
    """Run every factor set on `episodes`, spread over the cluster; rows per set, in order.

    A set whose task still raises after the infrastructure retries gets the exception instead
    of its rows (the other sets are not affected); pending futures are cancelled on exit.
    """
    per_set = max(1, math.ceil(2 * workers / max(len(sets), 1)))  # ≥ 2 tasks per worker
    owner: list[tuple[int, int]] = []
    tasks: list[tuple[Any, ...]] = []
    for k, factors in enumerate(sets):
        for c, chunk in enumerate(_chunks(episodes, per_set)):
            owner.append((k, c))
            tasks.append((chunk, factors))
    parts: dict[tuple[int, int], list[dict[str, Any]]] = {}
    errors: dict[int, BaseException] = {}
    with contextlib.closing(run_tasks(client, run_trial_batch, tasks)) as outcomes:
        for outcome in outcomes:
            k, c = owner[outcome.task]
            if outcome.error is not None:
                errors.setdefault(k, outcome.error)
            else:
                parts[(k, c)] = list(outcome.value)
    out: list[list[dict[str, Any]] | BaseException] = []
    for k in range(len(sets)):
        if k in errors:
            out.append(errors[k])
        else:
            out.append([r for (kk, _c), rows in sorted(parts.items()) if kk == k for r in rows])
    return out


def _rows(result: list[dict[str, Any]] | BaseException) -> list[dict[str, Any]]:
    if isinstance(result, BaseException):
        message = f"{type(result).__name__}: {(str(result).splitlines() or [''])[0][:200]}"
        raise ConfigurationError(f"a check run's task raised: {message}")
    return result


def _ranked(study: Any) -> list[Any]:
    """The complete feasible trials that are not `auto`, best first (first objective)."""
    import optuna

    done = [
        t
        for t in study.trials
        if t.state == optuna.trial.TrialState.COMPLETE
        and t.user_attrs.get("feasible")
        and not t.user_attrs.get("auto")
    ]
    return sorted(done, key=lambda t: (t.values[0], t.number))


def _auto_trial(study: Any) -> Any | None:
    import optuna

    return next(
        (
            t
            for t in study.trials
            if t.user_attrs.get("auto") and t.state == optuna.trial.TrialState.COMPLETE
        ),
        None,
    )


class HeldOutChoice(NamedTuple):
    """What the held-out check decided.

    Attributes:
        number: the picked trial's number, or None: `auto` is kept.
        held_out: the pick's held-out figures (None when `auto` is kept).
        verdict: one sentence saying what was picked and why.
        checked: per candidate: number, training and held-out objective, feasible there,
            beats auto.
    """

    number: int | None
    held_out: TrialSummary | None
    verdict: str
    checked: tuple[dict[str, Any], ...]


def choose_on_held_out(
    spec: TuningSpec,
    candidates: Sequence[tuple[int, float, TrialSummary]],
    auto: TrialSummary,
) -> HeldOutChoice:
    """The final pick: never worse than `auto` on the held-out draws.

    A candidate `(number, training objective, held-out figures)` qualifies when it is
    feasible on the held-out draws (the spec's constraints: failures, saturation, torque rate
    on every episode, chattering against auto's there), its held-out first objective is below
    `auto`'s, and its held-out p95 RMS is not above `auto`'s (whatever the objective); the
    qualifying one of least held-out objective is picked. When none qualifies, `auto` is kept
    and the verdict says why.
    """
    objective = spec.objective[0]
    auto_value = auto.value(objective)
    checked: list[dict[str, Any]] = []
    best: tuple[int, TrialSummary] | None = None
    for number, train_value, summary in candidates:
        value = summary.value(objective)
        ok_there = _spec_violation(spec, summary, auto.chattering) <= 0
        p95_ok = not summary.p95_rms > auto.p95_rms  # NaN (nothing ran) is no worse
        beats = ok_there and p95_ok and math.isfinite(value) and value < auto_value
        checked.append(
            {"number": number, "train": train_value, "held_out": value,
             "p95_rms": summary.p95_rms, "feasible": ok_there, "beats_auto": beats}
        )  # fmt: skip
        if beats and (best is None or value < best[1].value(objective)):
            best = (number, summary)
    if best is not None:
        value = best[1].value(objective)
        verdict = (
            f"trial {best[0]} picked: held-out {objective} {value:.4g} against auto's "
            f"{auto_value:.4g} ({value / auto_value:.3g}x)"
        )
        return HeldOutChoice(best[0], best[1], verdict, tuple(checked))
    if not candidates:
        why = "no feasible trial"
    else:
        theirs = ", ".join(
            f"{c['held_out']:.4g} (p95 {c['p95_rms']:.4g})"
            + ("" if c["feasible"] else ", infeasible there")
            for c in checked
        )
        why = (
            f"none of the {len(candidates)} best trials beat auto on the held-out draws "
            f"(auto's held-out {objective} {auto_value:.4g}, p95 RMS {auto.p95_rms:.4g}; "
            f"theirs: {theirs})"
        )
    auto_ok = _spec_violation(spec, auto, auto.chattering) <= 0
    verdict = f"auto kept: {why}" + (
        "" if auto_ok else "; auto itself is infeasible on the held-out draws"
    )
    return HeldOutChoice(None, None, verdict, tuple(checked))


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

    Four steps: open (or resume) the study (`_open_study`), run its rounds of trials
    (`_rounds`), check the best on the held-out draws against `auto` (`_held_out`), write
    the results (`_write_results`).

    Args:
        spec: a `TuningSpec` or the path of its TOML file.
        trials: complete trials the study should have (a resumed study runs only the rest);
            the rounds also stop once this many trials of this call have failed (a task that
            raises), so a study whose every task fails ends.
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
        ConfigurationError: trials ≤ 0, a bad spec, a stored study of other objectives, or a
            held-out check whose task raised.
    """
    from smc_pin.campaign import client_for, worker_threads

    if isinstance(trials, bool) or not isinstance(trials, int) or trials <= 0:
        raise ConfigurationError(f"trials must be an integer > 0, got {trials!r}")
    tspec = spec if isinstance(spec, TuningSpec) else TuningSpec.from_toml(spec)
    say = log or (lambda _m: None)
    start = time.perf_counter()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    study = _open_study(tspec, folder, storage, seed, trials, say)
    own: list[Any] = []
    try:
        client = client or client_for(scheduler, workers, False, say, own)
        n_workers = worker_threads(client)
        _rounds(study, tspec, trials, client, n_workers, folder, progress, say)
        check = _held_out(study, tspec, client, n_workers, say)
    finally:
        for thing in reversed(own):
            thing.close()
    return _write_results(folder, tspec, study, check, trials, n_workers, start, say)


def _open_study(
    spec: TuningSpec,
    folder: Path,
    storage: str | None,
    seed: int | None,
    trials: int,
    say: Callable[[str], None],
) -> Any:
    """The study of `spec` in its storage: made, or resumed (fingerprint checked).

    Trials left running by an interrupted run are marked failed, the sampler reseeded by the
    history (a resumed study does not draw its first trials again), and `auto` queued as the
    first trial (again, if an interrupted run lost it).

    Raises:
        ConfigurationError: a stored study of other objectives or of another spec.
    """
    import optuna

    from smc_pin.campaign import robot_fingerprint, spec_fingerprint

    url = storage or f"sqlite:///{(folder / 'study.db').resolve()}"
    base_seed = spec.campaign.seed if seed is None else int(seed)
    fingerprint = spec_fingerprint(
        {"spec": spec_fingerprint(spec), "robot": robot_fingerprint(spec.robot),
         "seed": base_seed}
    )  # fmt: skip
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    directions = [optuna.study.StudyDirection.MINIMIZE] * len(spec.objective)
    try:
        study = optuna.create_study(
            study_name=spec.name, storage=url, load_if_exists=True, directions=directions,
            sampler=_sampler(spec, base_seed),
        )  # fmt: skip
    except ValueError as exc:
        raise ConfigurationError(f"the stored study {spec.name!r} does not fit: {exc}") from None
    _check_stored(study, spec, url, fingerprint, len(directions))
    study.set_user_attr("spec_fingerprint", fingerprint)
    for t in study.trials:  # an interrupted run's trials: failed, not resumed
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    # reseeded by the history, so a resumed study does not draw its first trials again
    study.sampler = _sampler(spec, base_seed + len(study.trials))
    waiting = optuna.trial.TrialState.WAITING
    if _auto_trial(study) is None and not any(
        t.state == waiting and t.user_attrs.get("auto") for t in study.trials
    ):  # the first trial is auto itself, and again if an interrupted run lost it
        if study.trials:
            say("the auto trial did not complete: it is run again")
        auto = {p: min(max(1.0, lo), hi) for p, (lo, hi) in spec.ranges.items()}
        study.enqueue_trial(auto, user_attrs={"auto": True})
    n_done = _complete(study)
    if n_done:
        say(f"{n_done} of {trials} trials already in {url}: resumed")
    return study


def _check_stored(study: Any, spec: TuningSpec, url: str, fingerprint: str, n: int) -> None:
    """Raise unless the stored study was made from this spec, with `n` objectives."""
    if len(study.directions) != n:
        raise ConfigurationError(
            f"the stored study {spec.name!r} has {len(study.directions)} objective(s), the "
            f"spec {n}: use another folder or storage"
        )
    stored = study.user_attrs.get("spec_fingerprint")
    if stored is None and study.trials:
        raise ConfigurationError(
            f"the stored study {spec.name!r} in {url} has no spec fingerprint (made by an "
            "older smc_pin): use another folder or storage"
        )
    if stored is not None and stored != fingerprint:
        raise ConfigurationError(
            f"the stored study {spec.name!r} in {url} was made from another spec (fingerprint "
            f"{stored}, this spec {fingerprint}: its robot files, [campaign], [perturbations], "
            "[tuning] or seed differ); use another folder or storage, or the spec it was made from"
        )


def _complete(study: Any) -> int:
    import optuna

    return sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)


def _rounds(
    study: Any,
    spec: TuningSpec,
    trials: int,
    client: Client,
    n_workers: int,
    folder: Path,
    progress: bool,
    say: Callable[[str], None],
) -> None:
    """Ask, run and tell rounds of `spec.batch` trials until `trials` are complete.

    A trial whose task raised is told failed (the study goes on); once as many trials of
    this call have failed as were asked for, the rounds stop (every task failing would
    otherwise never end). Asked trials never told (an interruption) are told failed, so a
    resume does not wait on them; the progress bar is closed either way.
    """
    import optuna

    n_done, failed = _complete(study), 0
    training = episodes_of(spec.campaign)
    auto = _auto_trial(study)
    auto_chattering = None if auto is None else auto.user_attrs["summary"]["chattering"]
    pending: list[Any] = []
    bar = progress_bar(total=trials, initial=min(n_done, trials), desc=spec.name, unit="trial",
                       disable=not progress)  # fmt: skip
    try:
        while n_done < trials and failed < trials:
            pending = [study.ask() for _ in range(min(spec.batch, trials - n_done))]
            sets = [
                {p: t.suggest_float(p, lo, hi, log=True) for p, (lo, hi) in spec.ranges.items()}
                for t in pending
            ]
            results = _evaluate(client, sets, training, n_workers)
            for trial, rows in zip(pending, results, strict=True):
                if isinstance(rows, BaseException):  # the task raised: failed, the study goes on
                    first = (str(rows).splitlines() or [""])[0][:200]
                    trial.set_user_attr("error", f"{type(rows).__name__}: {first}")
                    say(f"trial {trial.number} failed: {type(rows).__name__}: {first}")
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
                    failed += 1
                else:
                    auto_chattering = _tell(study, spec, trial, rows, auto_chattering)
                    n_done += 1
                bar.update(1)
            pending = []
            _write_study(folder, spec, study, None, trials)
    finally:
        bar.close()
        for trial in pending:  # asked but never told: failed, so a resume does not wait on them
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
    if failed >= trials and n_done < trials:
        say(f"{failed} trials of this run failed: the rounds stop with {n_done} complete")


def _tell(
    study: Any, spec: TuningSpec, trial: Any, rows: list[dict[str, Any]], auto_chattering: Any
) -> Any:
    """Tell `trial` its figures over its episodes' rows; returns auto's chattering (once known).

    The constraint (feasible ≤ 0) goes to the samplers, the summary and feasibility to the
    trial's attributes; a NaN objective (nothing ran) is told as 1e9.
    """
    summary = summarize_rows(rows)
    if auto_chattering is None and trial.user_attrs.get("auto"):
        auto_chattering = summary.chattering
    violation = _spec_violation(spec, summary, auto_chattering)
    trial.set_constraint("violation", violation)  # the samplers read it
    trial.set_user_attr("feasible", violation <= 0)
    trial.set_user_attr("summary", summary.as_dict())
    values = [summary.value(o) for o in spec.objective]
    study.tell(trial, [v if math.isfinite(v) else 1e9 for v in values])
    return auto_chattering


class _HeldOutCheck(NamedTuple):
    """The held-out check's runs: the candidates, auto there, and auto on the training draws."""

    candidates: list[Any]
    held_rows: list[list[dict[str, Any]]]
    train_auto: list[dict[str, Any]]


def _held_out(
    study: Any, spec: TuningSpec, client: Client, n_workers: int, say: Callable[[str], None]
) -> _HeldOutCheck:
    """Run the best feasible trials and `auto` on the held-out draws, and `auto` on training.

    Raises:
        ConfigurationError: a check run's task raised.
    """
    candidates = _ranked(study)[: spec.held_out_candidates]
    auto = dict.fromkeys(spec.parameters, 1.0)  # auto itself, whatever the ranges
    held_spec = replace(
        spec.campaign,
        seed=spec.held_out_seed,
        episodes=spec.held_out_episodes or spec.campaign.episodes,
    )
    held = episodes_of(held_spec)
    sets = [dict(t.params) for t in candidates] + [auto]
    say(
        f"held-out check: {len(candidates)} candidate(s) and auto on {len(held)} episodes "
        f"of seed {spec.held_out_seed}"
    )
    held_rows = [_rows(r) for r in _evaluate(client, sets, held, n_workers)]
    training = episodes_of(spec.campaign)
    train_auto = _rows(_evaluate(client, [auto], training, n_workers)[0])
    return _HeldOutCheck(candidates, held_rows, train_auto)


def _write_results(
    folder: Path,
    spec: TuningSpec,
    study: Any,
    check: _HeldOutCheck,
    trials: int,
    n_workers: int,
    start: float,
    say: Callable[[str], None],
) -> TuningResult:
    """The pick (never worse than `auto` held out), best_gains.toml, study.json, report.md."""
    import optuna

    candidates, held_rows = check.candidates, check.held_rows
    held_auto = summarize_rows(held_rows[-1])
    train_auto = summarize_rows(check.train_auto)
    choice = choose_on_held_out(
        spec,
        [(t.number, t.values[0], summarize_rows(r))
         for t, r in zip(candidates, held_rows, strict=False)],
        held_auto,
    )  # fmt: skip
    pick = next((t for t in candidates if t.number == choice.number), None)
    auto = dict.fromkeys(spec.parameters, 1.0)
    best: dict[str, float] = auto
    held_out: dict[str, TrialSummary] = {"auto": held_auto}
    train: dict[str, TrialSummary] = {"auto": train_auto}
    if pick is not None and choice.held_out is not None:
        best = dict(pick.params)
        held_out = {"tuned": choice.held_out, "auto": held_auto}
        train = {"tuned": TrialSummary(**pick.user_attrs["summary"]), "auto": train_auto}
    elif candidates:  # the best trial by training, for the report
        held_out = {"candidate": summarize_rows(held_rows[0]), **held_out}
        train = {"candidate": TrialSummary(**candidates[0].user_attrs["summary"]), **train}
    say(choice.verdict)
    _write_best_gains(folder, spec, best, choice.number)
    complete = optuna.trial.TrialState.COMPLETE
    feasible = sum(1 for t in study.trials if t.state == complete and t.user_attrs.get("feasible"))
    result = TuningResult(
        folder, best, choice.number, train, held_out, _complete(study), feasible,
        time.perf_counter() - start, n_workers, choice.number is None, choice.verdict,
        tuple(choice.checked),
    )  # fmt: skip
    _write_study(folder, spec, study, result, trials)
    _write_report(folder, spec, result)
    say(f"wrote {folder / 'study.json'}, report.md, best_gains.toml")
    return result


def _write_best_gains(
    folder: Path, spec: TuningSpec, factors: dict[str, float], number: int | None
) -> None:
    """best_gains.toml: the picked gains (or auto's) for the spec's robot, sensing and drive.

    The gains of the trials' own controllers (`trial_gains`, the spec's actuator included):
    `JointSMC.from_gains` / `CartesianSMC.from_gains` rebuild the controller the trial ran
    (with the campaign's identification of the robot, `nominal=` that identification: the
    trials' model is its identified arm, the file's notes name it).
    """
    from smc_pin.campaign import nominal_regressor, nominal_robot, robot_fingerprint
    from smc_pin.campaign.episode import identified_nominal
    from smc_pin.sensing import ActuatorModel, SensorModel

    sha = robot_fingerprint(spec.robot)
    robot = nominal_robot(spec.robot, sha)
    camp = spec.campaign
    sensor = SensorModel.realistic() if "realistic" in camp.sensing else SensorModel()
    identification = dict(camp.identification).get(spec.robot, "")
    nominal, reg = (
        identified_nominal(identification, spec.robot, sha, sensor)
        if identification
        else (None, nominal_regressor(spec.robot, sha))
    )
    cartesian = camp.space == "cartesian"
    gains = trial_gains(
        reg, camp.control_dt, factors, q_ref=robot.home(), sensor=sensor, cartesian=cartesian,
        actuator=ActuatorModel.named(camp.actuator), nominal=nominal,
    )  # fmt: skip
    task = {"frame": robot.end_effector_frame, "mode": "pose"} if cartesian else None
    picked = {"trial": number} if number is not None else {"kept": "auto"}
    notes = {"spec": spec.name, **picked, **{f"factor_{k}": v for k, v in factors.items()}}
    if identification:
        notes["identification"] = identification
    kind = "CartesianSMC" if cartesian else "JointSMC"
    write_gains(
        folder / "best_gains.toml",
        GainsFile(kind, reg.n_params, gains, task, notes, reg.describe()),
    )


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
                "auto": bool(t.user_attrs.get("auto", False)),
                "error": t.user_attrs.get("error"),
                "summary": t.user_attrs.get("summary"),
            }
        )
    data: dict[str, Any] = {
        "name": spec.name,
        "objective": list(spec.objective),
        "ranges": {k: list(v) for k, v in spec.ranges.items()},
        "max_saturation": spec.max_saturation,
        "max_failed": spec.max_failed,
        "max_torque_rate": spec.max_torque_rate,
        "chattering_vs_auto": spec.chattering_vs_auto,
        "batch": spec.batch,
        "startup_trials": spec.startup_trials,
        "held_out_seed": spec.held_out_seed,
        "held_out_candidates": spec.held_out_candidates,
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
            kept_auto=result.kept_auto,
            verdict=result.verdict,
            candidates=list(result.candidates),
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
        f"trimmed mean RMS [{unit}] | CVaR25 RMS [{unit}] | chattering [N·m/s] | "
        "max torque rate [N·m/s] | saturation | failed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    names = {"tuned": "tuned", "candidate": "best trial (not kept)", "auto": "auto"}
    for draws, table in (("training", result.train), ("held out", result.held_out)):
        for gains, label in names.items():
            if gains not in table:
                continue
            s = table[gains]
            lines.append(
                f"| {draws} | {label} | {s.p50_rms:.4g} | {s.p95_rms:.4g} | {s.max_rms:.4g} | "
                f"{s.trimmed_rms:.4g} | {s.cvar_rms:.4g} | {s.chattering:.4g} | "
                f"{s.max_torque_rate:.4g} | {s.saturation:.3g} | {s.failed}/{s.episodes} |"
            )
    lines += ["", f"**{result.verdict[:1].upper() + result.verdict[1:]}.**"]
    if result.candidates:
        lines += ["", "Candidates checked on the held-out draws:", ""]
        lines += [
            f"- trial {c['number']}: training {c['train']:.4g}, held out {c['held_out']:.4g} "
            f"(p95 RMS {c['p95_rms']:.4g}), feasible there: {c['feasible']}, beats auto: "
            f"{c['beats_auto']}"
            for c in result.candidates
        ]
    if result.best is not None:
        what = "auto (kept)" if result.kept_auto else "the pick"
        lines += ["", f"Factors of `auto` in best_gains.toml ({what}):", ""]
        lines += [f"- {k}: {v:.4g}" for k, v in result.best.items()]
    (folder / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
