"""The campaign targets, measured: scaling, overhead, a killed worker, the cost of `simulate`.

`python -m smc_pin.campaign.bench OUT.json [SPEC.toml [ROUNDS]]` runs, on this machine:

- scaling and overhead: the spec (default `campaigns/scaling.toml`, 100 episodes of 1 s) on an
  embedded and on a started cluster of 1 and of 2 workers, each into a fresh folder, in
  `ROUNDS` (default 3) interleaved rounds; episodes/s, the wall time and the wall time over
  (sum of episode times ÷ workers);
- faults: the same spec on a `dask scheduler` and two `dask worker` processes started on
  127.0.0.1, one worker killed (SIGKILL) a third of the way through; every episode must
  appear exactly once;
- `simulate` against the bare loop of its calls (`smc_pin.benchmarks.simulate_overhead`) on
  the Pinocchio and MuJoCo plants.

Every process it starts is stopped by its process id before it returns.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin.campaign.campaign import Campaign
from smc_pin.campaign.spec import CampaignSpec

__all__ = ["LoopbackCluster", "fault", "main", "scaling"]


def _warm() -> bool:
    """Import what an episode needs (run on each worker of a started cluster)."""
    import smc_pin.campaign.episode  # noqa: F401

    return True


def scaling(
    spec: CampaignSpec, workers: Sequence[int] = (1, 2), rounds: int = 1
) -> list[dict[str, Any]]:
    """Run `spec` on clusters of each size in `workers`, each run into a fresh folder.

    The sizes and ways alternate within each of `rounds` rounds, so that a change of load on
    a shared machine hits them alike.

    Two ways per size: `embedded`, the default of `Campaign.run` (the wall time includes
    starting the LocalCluster); `started`, on a LocalCluster started beforehand whose workers
    imported smc_pin (the robot, its regressor and the compiled kernels are still loaded by
    each worker's first episode, inside the timed run).
    """
    import logging

    from distributed import Client, LocalCluster

    rows = []
    for k, n, mode in (
        (k, n, m) for k in range(rounds) for n in workers for m in ("embedded", "started")
    ):
        with tempfile.TemporaryDirectory() as out:
            if mode == "embedded":
                result = Campaign(spec).run(
                    out, workers=n, dashboard=False, progress=False, log=None
                )
            else:
                with (
                    LocalCluster(  # type: ignore[no-untyped-call]
                        n_workers=n,
                        threads_per_worker=1,
                        host="127.0.0.1",
                        dashboard_address="127.0.0.1:0",
                        scheduler_kwargs={"dashboard": False},
                        silence_logs=logging.ERROR,
                    ) as cluster,
                    Client(cluster) as client,  # type: ignore[no-untyped-call]
                ):
                    client.run(_warm)
                    result = Campaign(spec).run(out, client, progress=False, log=None)
        rows.append(
            {
                "round": k,
                "mode": mode,
                "workers": n,
                "episodes": result.ran,
                "wall_s": result.wall_s,
                "episodes_per_s": result.ran / result.wall_s,
                "episode_s": result.episode_s,
                "overhead": result.overhead,
                "not_ok": int((result.episodes["status"] != "ok").sum()),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return rows


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LoopbackCluster:
    """`dask scheduler` and `n` `dask worker --no-nanny` processes on 127.0.0.1.

    Use as a context manager: the processes are stopped by their ids on exit.
    """

    def __init__(self, n_workers: int = 2) -> None:
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        dask = [sys.executable, "-m", "dask"]
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            **quiet,  # type: ignore[call-overload]
        )
        worker = [*dask, "worker", self.address, "--nworkers", "1", "--nthreads", "1"]
        worker += ["--host", "127.0.0.1", "--no-dashboard", "--no-nanny"]
        self.workers = [
            subprocess.Popen(worker, **quiet)  # type: ignore[call-overload]
            for _ in range(n_workers)
        ]

    def __enter__(self) -> LoopbackCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        """Interrupt the workers, then the scheduler; kill any still alive after 15 s.

        Workers go first: one interrupted after its scheduler waits for it to come back.
        """
        for group in (self.workers, [self.scheduler]):
            for proc in group:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
            for proc in group:
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=15)


def fault(spec: CampaignSpec) -> dict[str, Any]:
    """Run `spec` on two started workers and kill one a third of the way through."""
    from distributed import Client

    campaign = Campaign(spec)
    total = len(campaign.episodes)
    seen: list[int] = []
    killed_at: list[int] = []
    busy: list[int] = []
    with LoopbackCluster(2) as cluster:
        victim = cluster.workers[0]

        def kill_once(rows: list[dict[str, Any]]) -> None:
            seen.append(len(rows))
            if not killed_at and sum(seen) >= total // 3:
                pids = client.run(os.getpid)
                address = next(a for a, pid in pids.items() if pid == victim.pid)
                processing = client.processing([address])
                busy.append(len(processing[address]))
                victim.send_signal(signal.SIGKILL)
                killed_at.append(sum(seen))

        with Client(cluster.address, timeout=60) as client:  # type: ignore[no-untyped-call]
            client.wait_for_workers(2, timeout=120)
            with tempfile.TemporaryDirectory() as out:
                result = Campaign(spec).run(
                    out, client, progress=False, log=None, on_batch=kill_once
                )
                left = len(client.scheduler_info()["workers"])
    keys = list(result.episodes["key"])
    expected = sorted(ep.key for ep in campaign.episodes)
    return {
        "episodes": total,
        "killed_after": killed_at[0] if killed_at else None,
        "tasks_on_killed_worker": busy[0] if busy else None,
        "workers_left": left,
        "rows": len(keys),
        "unique": len(set(keys)),
        "every_episode_once": sorted(keys) == expected,
        "not_ok": int((result.episodes["status"] != "ok").sum()),
        "wall_s": result.wall_s,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Measure every target; write them to the JSON file named first."""
    from smc_pin.benchmarks.report import machine_description
    from smc_pin.benchmarks.simulate_overhead import simulate_overhead

    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        usage = "usage: python -m smc_pin.campaign.bench OUT.json [SPEC.toml [ROUNDS]]"
        print(usage, file=sys.stderr)
        return 2
    out = Path(args[0])
    root = Path(__file__).resolve().parents[2]
    spec = CampaignSpec.from_toml(args[1] if len(args) > 1 else root / "campaigns/scaling.toml")
    report: dict[str, Any] = {"machine": machine_description(), "started": time.time()}
    rounds = int(args[2]) if len(args) > 2 else 3
    report["scaling"] = rows = scaling(spec, rounds=rounds)
    rate = {
        (mode, n): float(
            np.median([r["episodes_per_s"] for r in rows if (r["mode"], r["workers"]) == (mode, n)])
        )
        for mode in ("embedded", "started")
        for n in (1, 2)
    }
    report["median_episodes_per_s"] = {f"{m}/{n}": v for (m, n), v in rate.items()}
    report["speedup_2_over_1"] = {
        mode: rate[mode, 2] / rate[mode, 1] for mode in ("embedded", "started")
    }
    print(json.dumps(report["speedup_2_over_1"]))
    report["fault"] = fault(spec)
    print(json.dumps(report["fault"], indent=1))
    report["simulate_overhead"] = [
        simulate_overhead("panda", engine, 2.0, 5)._asdict() for engine in ("pinocchio", "mujoco")
    ]
    print(json.dumps(report["simulate_overhead"], indent=1))
    out.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
