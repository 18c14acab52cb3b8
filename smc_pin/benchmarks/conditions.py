"""`RunConditions`: what the machine was doing while a benchmark ran.

A wall time means little without the load it was measured under: two cores shared with other
work made `smc-pin paper` look 7× slower than it is. A benchmark records the load average
before and after it ran, the CPU model and the core count, and the README's figures are only
written from a run on a quiet machine (`QUIET_LOAD_SHARE`).
"""

from __future__ import annotations

import os
import platform
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from smc_pin.errors import ConfigurationError

__all__ = [
    "QUIET_LOAD_SHARE",
    "RunConditions",
    "check_quiet",
    "cpu_model",
    "load_average",
    "writes_readme_figures",
]

QUIET_LOAD_SHARE = 0.5
"""A machine is quiet when its 1-minute load average is at most this share of its cores."""


def cpu_model() -> str:
    """The CPU's model name (`/proc/cpuinfo`), else what `platform` says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> tuple[float, float, float]:
    """The 1-, 5- and 15-minute load averages (NaN where the system gives none)."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        nan = float("nan")
        return nan, nan, nan
    return float(one), float(five), float(fifteen)


@dataclass(frozen=True)
class RunConditions:
    """The machine a benchmark ran on, and its load.

    Attributes:
        cpu_model: the CPU's model name.
        cores: logical cores (`os.cpu_count()`).
        load_before: the 1-, 5- and 15-minute load averages when the run started.
        load_after: the same when it ended (the benchmark's own process counts in it).
    """

    cpu_model: str
    cores: int
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float] | None = None

    @classmethod
    def now(cls) -> RunConditions:
        """The conditions at the start of a run (`load_after` not yet known)."""
        return cls(cpu_model(), os.cpu_count() or 1, load_average())

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConditions:
        """The conditions `as_dict` wrote (bench.json's `conditions`)."""
        after = data.get("load_after")
        return cls(
            str(data["cpu_model"]),
            int(data["cores"]),
            tuple(float(x) for x in data["load_before"]),  # type: ignore[arg-type]
            None if after is None else tuple(float(x) for x in after),  # type: ignore[arg-type]
        )

    def finished(self) -> RunConditions:
        """The same, with the load average at the end of the run."""
        return RunConditions(self.cpu_model, self.cores, self.load_before, load_average())

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly (what bench.json holds under `conditions`)."""
        return asdict(self)

    @property
    def quiet_before(self) -> bool:
        """The 1-minute load at the start was at most `QUIET_LOAD_SHARE` of the cores."""
        return self.load_before[0] <= QUIET_LOAD_SHARE * self.cores

    @property
    def quiet_after(self) -> bool:
        """The same at the end, less the benchmark's own process (a load of 1)."""
        if self.load_after is None:
            return self.quiet_before
        return self.load_after[0] - 1.0 <= QUIET_LOAD_SHARE * self.cores

    def describe(self) -> str:
        """`"AMD EPYC, 2 cores, load average 0.21 before and 1.05 after"`."""
        after = "" if self.load_after is None else f" and {self.load_after[0]:.2f} after"
        return (
            f"{self.cpu_model}, {self.cores} cores, load average "
            f"{self.load_before[0]:.2f} before{after}"
        )


def check_quiet(conditions: RunConditions, what: str) -> None:
    """Refuse `what` when the machine was not quiet (`--force` overrides, in the CLI).

    Raises:
        ConfigurationError: when the 1-minute load average before the run (or after it, less
            the benchmark's own process) was above `QUIET_LOAD_SHARE` of the cores.
    """
    limit = QUIET_LOAD_SHARE * conditions.cores
    if not conditions.quiet_before:
        raise ConfigurationError(
            f"{what}: the load average is {conditions.load_before[0]:.2f} on "
            f"{conditions.cores} cores, above {limit:g} (half the cores); the README's figures "
            "need a quiet machine: stop other work, or --force to write them anyway"
        )
    if not conditions.quiet_after and conditions.load_after is not None:
        raise ConfigurationError(
            f"{what}: the load average rose to {conditions.load_after[0]:.2f} during the run "
            f"on {conditions.cores} cores (above {limit:g} besides the benchmark itself); "
            "the README's figures need a quiet machine: rerun, or --force to write them anyway"
        )


def writes_readme_figures(out: str | Path) -> bool:
    """Whether `out/headline.json` is the file a README beside `out` takes its figures from."""
    readme = Path(out).resolve().parent / "README.md"
    try:
        return "<!-- headline:" in readme.read_text(encoding="utf-8")
    except OSError:
        return False
