"""`TuningSpec`: a campaign spec plus what to tune and how to judge it (`[tuning]`).

```toml
[campaign]              # as for `smc-pin campaign`: one robot, the SMC only
name = "xarm7-realistic"
episodes = 40
robots = ["xarm7"]
plants = ["mujoco"]
sensing = ["realistic"]

[perturbations]
payload_kg = [0.0, 3.0]
delay_periods = [0, 1]

[tuning]
objective = "trimmed_rms"          # or ["trimmed_rms", "torque_rate"] for a Pareto front
max_saturation = 0.05              # share of the second halves at a torque limit: infeasible above
max_failed = 0                     # episodes that may diverge or fail in a feasible trial
max_torque_rate = 1000.0           # optional: every episode's max |du/dt| [N·m/s] at most this
chattering_vs_auto = 1.0           # optional: no more chattering than auto's
held_out_seed = 1                  # the draws of the held-out validation
batch = 4                          # trials asked per round (fixed: the study does not depend on
                                   # the workers)
[tuning.ranges]                    # factors of the `auto` value, log-uniform; default [0.1, 10]
Lambda = [0.5, 2.0]
```
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smc_pin._toml import read_toml
from smc_pin.campaign.spec import CampaignSpec
from smc_pin.controllers.gains import JOINT_FACTORS
from smc_pin.errors import ConfigurationError

__all__ = [
    "CARTESIAN_PARAMETERS",
    "DRIVE_PARAMETERS",
    "JOINT_PARAMETERS",
    "OBJECTIVES",
    "OBSERVER_PARAMETER",
    "TUNING_KEYS",
    "TuningSpec",
]

#: what a trial may minimize: statistics over the episodes' worst-joint RMS [deg] (Cartesian:
#: position RMS [mm]: `trimmed_rms` the mean without the worst tenth of the episodes,
#: `cvar_rms` the mean of the worst quarter), their chattering index [N·m/s], and
#: `torque_rate`, the mean over episodes of the worst joint's max |Δu|/T [N·m/s]
OBJECTIVES = (
    "p95_rms",
    "p50_rms",
    "mean_rms",
    "max_rms",
    "trimmed_rms",
    "cvar_rms",
    "chattering",
    "p95_chattering",
    "torque_rate",
)
#: the `JointSMC` gains searched, each a factor of its `auto` value (docs/tuning.md)
JOINT_PARAMETERS = JOINT_FACTORS
CARTESIAN_PARAMETERS = (*JOINT_PARAMETERS, "posture_gain")
#: searched too when the spec's sensing is not exact: the factor of the observer's bandwidth
OBSERVER_PARAMETER = "observer_bandwidth"
#: searched too when the spec has a drive: the factors of the rate-aware design's knobs (the
#: torque state's lag and the reaching velocity bound, docs/gains.md)
DRIVE_PARAMETERS = ("torque_bandwidth", "max_reaching_velocity")
TUNING_KEYS = (
    "objective",
    "max_saturation",
    "max_failed",
    "max_torque_rate",
    "chattering_vs_auto",
    "held_out_seed",
    "held_out_candidates",
    "held_out_episodes",
    "batch",
    "startup_trials",
    "ranges",
)
DEFAULT_RANGE = (0.1, 10.0)
#: the observer's bandwidth may not exceed 0.7 / T, 1.56x auto's 0.45 / T
DEFAULT_RANGES = {
    OBSERVER_PARAMETER: (0.3, 1.5),
    "torque_bandwidth": (0.3, 3.0),
    "max_reaching_velocity": (0.3, 3.0),
}


@dataclass(frozen=True)
class TuningSpec:
    """A checked tuning spec.

    Attributes:
        campaign: the episodes a trial runs (one robot, the `smc` controller).
        objective: one or two names of `OBJECTIVES`, minimized.
        ranges: per parameter, the factor range `(lo, hi)` of its `auto` value, log-uniform.
        max_saturation: a trial whose episodes hold a torque limit longer than this share of
            the time of their second halves, all together (or one of which diverges or
            fails), is infeasible.
        held_out_seed: the seed of the held-out draws (default: the campaign's seed + 1).
        chattering_vs_auto: if given, a trial whose mean chattering index exceeds this multiple
            of `auto`'s (the auto trial's, on the same draws) is infeasible too.
        max_failed: a trial with more diverged or failed episodes than this is infeasible.
        max_torque_rate: if given [N·m/s], a trial with an episode whose worst joint's
            max |Δu_command|/T exceeds it is infeasible (Franka refuses > 1000).
        batch: trials asked per round, fixed by the spec (default 4), so the study is the same
            whatever the number of workers.
        startup_trials: the TPE sampler's random start-up trials (default 10).
        held_out_candidates: the best feasible trials checked on the held-out draws against
            `auto` (default 3); `auto` is kept when none of them beats it there.
        held_out_episodes: draws of the held-out check (default the campaign's `episodes`).
    """

    campaign: CampaignSpec
    objective: tuple[str, ...] = ("p95_rms",)
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    max_saturation: float = 0.05
    held_out_seed: int = 1
    chattering_vs_auto: float | None = None
    max_failed: int = 0
    max_torque_rate: float | None = None
    batch: int = 4
    startup_trials: int = 10
    held_out_candidates: int = 3
    held_out_episodes: int | None = None

    @property
    def name(self) -> str:
        """The campaign's name (the study's)."""
        return self.campaign.name

    @property
    def robot(self) -> str:
        """The one robot tuned for."""
        return self.campaign.robots[0]

    @property
    def parameters(self) -> tuple[str, ...]:
        """The parameters searched (the ranges' keys, in order)."""
        return tuple(self.ranges)

    @classmethod
    def from_toml(cls, path: str | Path) -> TuningSpec:
        """Read and check a tuning spec file.

        Raises:
            ConfigurationError: unreadable, or a spec `from_dict` rejects.
        """
        return cls.from_dict(read_toml(path, "tuning spec"), str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "tuning spec") -> TuningSpec:
        """Check a parsed spec: `[campaign]`, `[perturbations]` and `[tuning]`.

        Raises:
            ConfigurationError: naming the key and what is allowed: an unknown key, objective
                or parameter; a range with lo >= hi or lo <= 0; more than one robot; a
                controller other than `smc`; anything `CampaignSpec` rejects.
        """
        data = dict(data)
        tuning = dict(data.pop("tuning", {}))
        campaign = dict(data.get("campaign", {}))
        controllers = campaign.get("controllers", ["smc"])
        if list(controllers) != ["smc"]:
            raise ConfigurationError(
                f"{source}: [campaign] controllers: tuning tunes the SMC only (['smc']), got "
                f"{controllers!r}"
            )
        campaign["controllers"] = ["smc"]
        data["campaign"] = campaign
        spec = CampaignSpec.from_dict(data, source)
        if len(spec.robots) != 1:
            raise ConfigurationError(
                f"{source}: [campaign] robots: tuning is for one robot, got {list(spec.robots)}"
            )
        unknown = set(tuning) - set(TUNING_KEYS)
        if unknown:
            raise ConfigurationError(
                f"{source}: unknown key(s) {sorted(unknown)} in [tuning]; valid: "
                f"{', '.join(TUNING_KEYS)}"
            )
        names = _objective(tuning.get("objective", "p95_rms"), source)
        ranges = _ranges(spec, dict(tuning.get("ranges", {})), source)
        saturation = tuning.get("max_saturation", 0.05)
        if not isinstance(saturation, int | float) or not 0 <= saturation <= 1:
            raise ConfigurationError(
                f"{source}: [tuning] max_saturation must be a share in [0, 1], got {saturation!r}"
            )
        held_out = tuning.get("held_out_seed", spec.seed + 1)
        if not isinstance(held_out, int) or isinstance(held_out, bool) or held_out == spec.seed:
            raise ConfigurationError(
                f"{source}: [tuning] held_out_seed must be an integer other than the campaign's "
                f"seed {spec.seed}, got {held_out!r}"
            )
        ratio = _positive_or_none(
            tuning.get("chattering_vs_auto"), source,
            "chattering_vs_auto must be a factor > 0 of auto's chattering",
        )  # fmt: skip
        rate = _positive_or_none(
            tuning.get("max_torque_rate"), source, "max_torque_rate must be a rate > 0 [N·m/s]"
        )
        counts = {
            key: _count(tuning.get(key, default), key, least, source)
            for key, default, least in (
                ("max_failed", 0, 0),
                ("batch", 4, 1),
                ("startup_trials", 10, 0),
                ("held_out_candidates", 3, 1),
                ("held_out_episodes", spec.episodes, 1),
            )
        }
        return cls(
            spec,
            names,
            ranges,
            float(saturation),
            held_out,
            ratio,
            max_torque_rate=rate,
            **counts,
        )


def _objective(objective: Any, source: str) -> tuple[str, ...]:
    """One or two names of `OBJECTIVES`.

    Raises:
        ConfigurationError: another name, or not one or two.
    """
    names = (objective,) if isinstance(objective, str) else tuple(objective)
    if not 1 <= len(names) <= 2 or any(n not in OBJECTIVES for n in names):
        raise ConfigurationError(
            f"{source}: [tuning] objective must be one or two of {', '.join(OBJECTIVES)}, "
            f"got {objective!r}"
        )
    return names


def _ranges(
    spec: CampaignSpec, given: dict[str, Any], source: str
) -> dict[str, tuple[float, float]]:
    """The factor range of every parameter the spec searches (defaults where not given).

    The joint or Cartesian gains; the observer's bandwidth when the sensing is not exact; the
    drive's knobs when the campaign has a drive.

    Raises:
        ConfigurationError: a parameter not searched, or a range that is not `0 < lo < hi`.
    """
    parameters = CARTESIAN_PARAMETERS if spec.space == "cartesian" else JOINT_PARAMETERS
    if any(s != "exact" for s in spec.sensing):
        parameters = (*parameters, OBSERVER_PARAMETER)
    if spec.actuator != "none":
        parameters = (*parameters, *DRIVE_PARAMETERS)
    unknown = set(given) - set(parameters)
    if unknown:
        raise ConfigurationError(
            f"{source}: unknown parameter(s) {sorted(unknown)} in [tuning.ranges]; valid: "
            f"{', '.join(parameters)}"
        )
    return {
        p: _log_range(given.get(p, DEFAULT_RANGES.get(p, DEFAULT_RANGE)), p, source)
        for p in parameters
    }


def _positive_or_none(value: Any, source: str, what: str) -> float | None:
    """None, or `value` as a float > 0.

    Raises:
        ConfigurationError: a value that is not a number > 0 (the message says `what`).
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ConfigurationError(f"{source}: [tuning] {what}, got {value!r}")
    return float(value)


def _count(value: Any, key: str, least: int, source: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ConfigurationError(
            f"{source}: [tuning] {key} must be an integer >= {least}, got {value!r}"
        )
    return int(value)


def _log_range(value: Any, key: str, source: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"{source}: [tuning.ranges] {key} must be [lo, hi], got {value!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or lo >= hi:
        raise ConfigurationError(
            f"{source}: [tuning.ranges] {key} = [{lo:g}, {hi:g}]: a log scale needs "
            "0 < lo < hi (factors of the auto value)"
        )
    return lo, hi
