"""`Campaign`: a spec's episodes run on Dask distributed, streamed to disk, resumable.

The embedded default is a `LocalCluster` of processes with one thread each (as many as cores),
its scheduler, workers and dashboard on 127.0.0.1. With a `scheduler` address (or
`DASK_SCHEDULER_ADDRESS`) or a `Client`, the same campaign runs on an existing cluster.
Episodes go out in batches of a few seconds of work (Dask costs about 1 ms a task); every
finished batch is written at once to `DIR/parts/`, so an interrupted run loses only the batches
in flight; the parts are merged into `DIR/episodes.parquet` at the end (or on interrupt).
Episodes are keyed by a hash of their definition, of the robot's files and of the code
(`smc_pin.campaign.fingerprint`): a rerun into the same folder runs only the missing ones, and
rows made by another spec, another URDF or other code move aside to `other_episodes.parquet`
and run anew. A task lost to the machinery (a killed worker, a cancelled future, an
out-of-memory kill) is retried, and its episodes, if it still fails, are recorded with
`failure_kind = "infrastructure"`, run again on resume and never counted against a law.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from smc_pin._version import __version__
from smc_pin.campaign.cluster import client_for, run_tasks, worker_threads
from smc_pin.campaign.episode import EPISODE_COLUMNS, Episode, episodes_of, failed_row, run_batch
from smc_pin.campaign.fingerprint import code_fingerprint
from smc_pin.campaign.result import CampaignResult, summarize, write_summary
from smc_pin.campaign.spec import CampaignSpec
from smc_pin.errors import ConfigurationError

if TYPE_CHECKING:
    import pandas as pd
    from distributed import Client

__all__ = ["Campaign"]

_PARTS = "parts"
#: where episodes of another definition found in DIR go (another spec, another version)
_OTHER = "other_episodes.parquet"
#: wall time of one episode per simulated second, a first guess to size the batches (panda
#: on Pinocchio or MuJoCo at 1 kHz runs 3-5x faster than real time here)
_WALL_PER_SIM_S = 0.5
#: at least this many tasks per worker, so the last tasks leave little idle time
_TASKS_PER_WORKER = 8


class Campaign:
    """A campaign ready to run: its spec and the episodes it defines.

    Args:
        spec: the checked spec (`CampaignSpec.from_toml` / `from_dict`).
    """

    def __init__(self, spec: CampaignSpec) -> None:
        if not isinstance(spec, CampaignSpec):
            raise ConfigurationError(f"spec must be a CampaignSpec, got {type(spec).__name__}")
        self.spec = spec
        self.episodes: list[Episode] = episodes_of(spec)

    @classmethod
    def from_toml(cls, path: str | Path) -> Campaign:
        """The campaign of a TOML spec file (checked before any work; see `CampaignSpec`)."""
        return cls(CampaignSpec.from_toml(path))

    def batches(
        self, pending: Sequence[Episode], workers: int, task_s: float
    ) -> list[list[Episode]]:
        """Pending episodes in tasks of about `task_s` seconds, at least 8 tasks per worker."""
        guess = _WALL_PER_SIM_S * self.spec.duration
        size = max(1, round(task_s / guess))
        size = max(1, min(size, math.ceil(len(pending) / (_TASKS_PER_WORKER * max(workers, 1)))))
        return [list(pending[i : i + size]) for i in range(0, len(pending), size)]

    def run(
        self,
        out: str | Path,
        client: Client | None = None,
        *,
        scheduler: str | None = None,
        workers: int | None = None,
        dashboard: bool = True,
        task_s: float = 2.0,
        progress: bool = True,
        log: Callable[[str], None] | None = print,
        on_batch: Callable[[list[dict[str, Any]]], None] | None = None,
    ) -> CampaignResult:
        """Run the episodes not yet in `out`, write episodes.parquet, summary.json and .md.

        Args:
            out: the results folder (created; reused to resume).
            client: an existing `dask.distributed.Client` to run on (left open).
            scheduler: else the address of a running scheduler (`tcp://HOST:PORT`); default
                `DASK_SCHEDULER_ADDRESS`, else an embedded `LocalCluster` on 127.0.0.1.
            workers: the embedded cluster's worker processes (default: cores).
            dashboard: serve the embedded cluster's dashboard on 127.0.0.1 (a free port; its
                URL is logged), else only the scheduler's HTTP health routes (same address).
            task_s: the target wall time of one task [s].
            progress: show a progress bar (episodes/s, ETA).
            log: where messages go (None: nowhere).
            on_batch: called with the rows of each finished batch, after they are on disk.

        Returns:
            The episodes of the spec, their summary and this call's counts and timing.

        Raises:
            ConfigurationError: `workers` < 1, or a folder that cannot be written.
            KeyboardInterrupt: after writing what finished (rerun to resume).
        """
        say = log or (lambda _m: None)
        if workers is not None and workers < 1:
            raise ConfigurationError(f"workers must be >= 1, got {workers}")
        start = time.perf_counter()
        folder = Path(out)
        parts = folder / _PARTS
        try:
            parts.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigurationError(f"cannot create the results folder {folder}: {exc}") from None
        done = _read_rows(folder)
        usable = done[done["failure_kind"] != "infrastructure"] if len(done) else done
        have = set(usable["key"]) if len(usable) else set()
        pending = [ep for ep in self.episodes if ep.key not in have]
        skipped = len(self.episodes) - len(pending)
        reasons = _set_aside_reasons(done, self.episodes)
        for reason, count in reasons.items():
            say(f"{count} rows in {folder} {reason}: set aside in {_OTHER}, run anew")
        seen = set(done["key"]) if len(done) else set()
        retry = sum(1 for ep in pending if ep.key in seen)
        if retry:
            say(f"{retry} episodes lost to the infrastructure last time: run again")
        if skipped:
            say(
                f"{skipped} of {len(self.episodes)} episodes already in {folder}: reused (same "
                "definition, robot files and code)"
            )
        ran_rows: list[dict[str, Any]] = []
        n_workers = 0
        if pending:
            own: list[Any] = []
            try:
                client = client or client_for(scheduler, workers, dashboard, say, own)
                n_workers = worker_threads(client)
                batches = self.batches(pending, n_workers, task_s)
                say(
                    f"{len(pending)} episodes in {len(batches)} tasks on {n_workers} workers "
                    f"({_address(client)})"
                )
                # a fresh token per run: a cluster that still remembers an earlier run's failed
                # task of the same key would hand its error back instead of running it
                token = uuid.uuid4().hex[:8]
                keys = [f"smc-pin-episodes-{b[0].key}-{len(b)}-{token}" for b in batches]
                tasks = [(b,) for b in batches]
                outcomes = contextlib.closing(run_tasks(client, run_batch, tasks, keys=keys))
                with _Bar(len(pending), self.spec.name, progress) as bar, outcomes as results:
                    for outcome in results:
                        rows = _rows_of(outcome, batches[outcome.task])
                        _write_part(parts, rows)
                        ran_rows += rows
                        bar.update(len(rows))
                        if on_batch is not None:
                            on_batch(rows)
            finally:
                for thing in reversed(own):
                    thing.close()
                episodes = self._consolidate(folder)
        else:
            episodes = self._consolidate(folder)
        wall = time.perf_counter() - start
        summary = summarize(episodes)
        episode_s = float(sum(r["wall_s"] for r in ran_rows))
        infra = sum(1 for r in ran_rows if r["failure_kind"] == "infrastructure")
        info = {
            "name": self.spec.name,
            "version": __version__,
            "code": code_fingerprint(),
            "spec": dataclasses.asdict(self.spec),
            "episodes": len(episodes),
            "duration": self.spec.duration,
            "last_run": {
                "ran": len(ran_rows),
                "skipped": skipped,
                "reused": skipped,
                "reused_because": (
                    "their key matched: the same episode definition, the same robot files "
                    f"and the same code ({code_fingerprint()})"
                ),
                "set_aside": reasons,
                "rerun_after_infrastructure": retry,
                "infrastructure_failures": infra,
                "workers": n_workers,
                "wall_s": wall,
                "episode_s": episode_s,
            },
        }
        write_summary(folder, self.spec.name, summary, info)
        say(f"wrote {folder / 'episodes.parquet'}, summary.json and summary.md")
        return CampaignResult(
            folder, episodes, summary, len(ran_rows), skipped, wall, episode_s, n_workers
        )

    def _consolidate(self, folder: Path) -> pd.DataFrame:
        """Merge the parts into episodes.parquet: this spec's episodes, in spec order."""
        import pandas as pd

        rows = _read_rows(folder)
        order = {ep.key: i for i, ep in enumerate(self.episodes)}
        if len(rows):
            mine = rows["key"].isin(order)
            if not mine.all():  # another spec's or version's episodes: kept aside, not lost
                other = rows[~mine]
                if (folder / _OTHER).exists():
                    other = pd.concat([pd.read_parquet(folder / _OTHER), other])
                _replace(other.drop_duplicates("key"), folder / _OTHER)
            rows = rows[mine]
            # a controller outcome wins over an infrastructure failure of the same episode, a
            # newer row (parts come after episodes.parquet) over an older one
            lost = (rows["failure_kind"] == "infrastructure").to_numpy()
            rows = rows.iloc[np.argsort(~lost, kind="stable")].drop_duplicates("key", keep="last")
            rows = rows.iloc[rows["key"].map(order).argsort()].reset_index(drop=True)
        else:
            rows = pd.DataFrame(columns=list(EPISODE_COLUMNS))
        _replace(rows, folder / "episodes.parquet")
        for part in (folder / _PARTS).glob("*.parquet"):
            part.unlink()
        return rows


def _address(client: Client) -> str:
    return str(client.scheduler_info().get("address", "?"))


def _rows_of(outcome: Any, batch: list[Episode]) -> list[dict[str, Any]]:
    """The rows of a finished task; a task that failed as a whole fails each of its episodes."""
    if outcome.error is None:
        return list(outcome.value)
    exc = outcome.error
    kind = "infrastructure" if outcome.infrastructure else "controller"
    tries = f" after {outcome.attempts} attempts" if outcome.attempts > 1 else ""
    first = (str(exc).splitlines() or [""])[0][:200]
    message = f"task failed{tries}: {type(exc).__name__}: {first}"
    return [failed_row(ep, message, kind) for ep in batch]


def _set_aside_reasons(done: pd.DataFrame, episodes: list[Episode]) -> dict[str, int]:
    """Why the rows of `done` that are not this campaign's do not match, counted by reason."""
    if not len(done):
        return {}
    mine = {ep.key for ep in episodes}
    other = done[~done["key"].isin(mine)].drop_duplicates("key")
    if not len(other):
        return {}
    by_definition = {ep.definition_key: ep for ep in episodes}
    counts: dict[str, int] = {}
    for row in other.to_dict("records"):
        code, sha = row.get("code"), row.get("robot_sha")
        if not isinstance(code, str) or not code:
            reason = "were made before results were fingerprinted"
        else:
            try:
                values = {f.name: row[f.name] for f in dataclasses.fields(Episode)}
                values = {k: v.item() if hasattr(v, "item") else v for k, v in values.items()}
                ep = Episode(**values)
                match = by_definition.get(ep.definition_key)
            except (KeyError, TypeError):
                match = None
            if match is None:
                reason = "belong to another spec (another episode definition)"
            elif match.robot_sha != sha:
                reason = "were made with other robot files (the URDF changed)"
            else:
                reason = f"were made by other code ({code})"
        counts[reason] = counts.get(reason, 0) + 1
    return counts


def _replace(frame: pd.DataFrame, path: Path) -> None:
    """Write `frame` to `path` atomically (a reader sees the old file or the new one)."""
    tmp = path.with_suffix(".tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def _write_part(parts: Path, rows: list[dict[str, Any]]) -> None:
    import pandas as pd

    frame = pd.DataFrame(rows, columns=list(EPISODE_COLUMNS))
    _replace(frame, parts / f"{rows[0]['key']}-{len(rows)}.parquet")


def _read_rows(folder: Path) -> pd.DataFrame:
    """episodes.parquet and every part beside it, concatenated (possibly with repeats)."""
    import pandas as pd

    files = [folder / "episodes.parquet"] if (folder / "episodes.parquet").exists() else []
    files += sorted((folder / _PARTS).glob("*.parquet"))
    frames = [pd.read_parquet(f) for f in files]
    frames = [f.reindex(columns=list(EPISODE_COLUMNS)) for f in frames if len(f)]
    if not frames:
        return pd.DataFrame(columns=list(EPISODE_COLUMNS))
    return pd.concat(frames, ignore_index=True)


class _Bar:
    """A tqdm bar in episodes (rate and ETA), or nothing."""

    def __init__(self, total: int, name: str, enabled: bool) -> None:
        from tqdm import tqdm

        self._tqdm = tqdm(total=total, desc=name, unit="episode", disable=not enabled)

    def __enter__(self) -> Any:
        return self._tqdm

    def __exit__(self, *exc: object) -> None:
        self._tqdm.close()
