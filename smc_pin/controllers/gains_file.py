"""Gains files: an `AutoGains` written as TOML and read back exactly.

`smc-pin tune` writes its best gains this way; `JointSMC.from_gains(regressor, path)` and
`CartesianSMC.from_gains(...)` build the controller again, the one the gains describe
(`from_auto_gains`): a tuned study's file rebuilds the tuned controller, its drive's terms and
observer included. Floats are written with `repr`, which reads back to the same double, so a
file round-trips its gains bit for bit. The layout:

```toml
[controller]
kind = "JointSMC"          # or "CartesianSMC" (then frame and mode)
n_params = 43              # the regressor's columns the vectors below belong to
control_dt = 0.001

[gains]                    # the fields of AutoGains (floats, booleans, vectors)
Lambda = 100.0
Gamma = [ ... ]
torque_rate_limit = [ ... ]

[observer]                 # optional: AutoGains.observer, the StateObserver in front of the law
bandwidth = 450.0          # or one per joint
delay_periods = 1

[robust]                   # optional: AutoGains.robust (zeta0, zeta1, sigma0, sigma1)

[regressor]                # optional: the regressor the vectors belong to (`describe()`)
regressor = "SlotineLiRegressor"
basis = "base"
extras = ["armature", "viscous", "coulomb"]
coulomb_epsilon = 0.05

[notes]                    # optional, free-form: how the gains were found
identification = "..."     # the identification the trials' model was (`regressor_for`)
```

A file that names its regressor is read only with that regressor (`GainsFile.check`): two
regressors with the same number of columns, but other extras, differ.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin._toml import read_toml
from smc_pin.controllers.gains import AutoGains, ObserverGains, identified_arm
from smc_pin.controllers.law_gains import RobustGains
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = ["KINDS", "GainsFile", "constructor_gains", "read_gains", "write_gains"]

KINDS = ("JointSMC", "CartesianSMC")
"""The controllers a gains file is for."""

_OWN = ("control_dt", "observer", "robust")  # AutoGains fields held elsewhere in the file
_CONSTRUCTOR_DEFAULTS = {
    "inertia_scaled": False,
    "adaptive": True,
    "leakage": 0.0,
    "disturbance_feedforward": False,
}


@dataclass(frozen=True)
class GainsFile:
    """The contents of a gains file.

    Attributes:
        kind: `"JointSMC"` or `"CartesianSMC"`.
        n_params: the number of regressor columns the parameter vectors have.
        gains: the gains (`AutoGains`, its control period and observer included).
        task: `{"frame": ..., "mode": ...}` for a `CartesianSMC`, else None.
        notes: free-form `[notes]` (how the gains were found), JSON-like.
        regressor: the regressor's `describe()` (class, basis, extras), or None (files
            written before it was recorded: only `n_params` is checked).

    Raises:
        ConfigurationError: an unknown kind, a Cartesian file without its task, or gains that
            are not `AutoGains`.
    """

    kind: str
    n_params: int
    gains: AutoGains
    task: dict[str, str] | None = None
    notes: dict[str, Any] = field(default_factory=dict)
    regressor: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigurationError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "CartesianSMC" and (
            self.task is None or not {"frame", "mode"} <= set(self.task)
        ):
            raise ConfigurationError("a CartesianSMC gains file needs its task's frame and mode")
        if not isinstance(self.gains, AutoGains):
            raise ConfigurationError(f"gains must be AutoGains, got {type(self.gains).__name__}")
        object.__setattr__(self, "n_params", int(self.n_params))
        object.__setattr__(self, "notes", dict(self.notes or {}))

    @property
    def control_dt(self) -> float:
        """The control period the gains are for [s]."""
        return self.gains.control_dt

    @property
    def observer(self) -> ObserverGains | None:
        """The observer in front of the law, or None."""
        return self.gains.observer

    def regressor_for(self, regressor: Regressor | Robot, nominal: object = None) -> Regressor:
        """The regressor the file's gains belong to: `regressor`, or built on a `Robot`.

        On a `Robot` (or on the identified arm of `nominal`, an `Identification` or its
        `.robot()`, as for `JointSMC.auto(..., nominal=...)`): a `SlotineLiRegressor` of the
        basis, extras and Coulomb ε the file records (a base-basis one without extras for a
        file that records none). A tuned study with an identification (the trials' controller
        the identified arm's) is rebuilt so: `from_gains(robot, path, nominal=identification)`.

        Raises:
            ConfigurationError: a `nominal` beside a `Regressor` (the regressor is the model
                then), none for a file whose notes name the identification it was tuned with,
                an identified arm of another structure, or a file that records another
                regressor class (give that regressor).
        """
        if not isinstance(regressor, Robot):
            if nominal is not None:
                raise ConfigurationError(
                    "nominal is for a Robot (the regressor is built on its identified arm); a "
                    "Regressor given is the controller's model as it is"
                )
            return regressor
        tuned_with = self.notes.get("identification")
        if tuned_with and nominal is None:
            raise ConfigurationError(
                f"the gains were tuned on the identified arm of {tuned_with}: give "
                "nominal=Identification.load(that file) (or the identified regressor)"
            )
        arm = identified_arm(nominal, regressor)
        recorded = self.regressor or {"regressor": "SlotineLiRegressor", "basis": "base"}
        if recorded.get("regressor") != "SlotineLiRegressor":
            raise ConfigurationError(
                f"the gains file is for the regressor {recorded}: build that regressor and "
                "give it in place of the robot"
            )
        robot, basis = regressor if arm is None else arm, str(recorded.get("basis", "base"))
        extras = tuple(recorded.get("extras", ()))
        if "coulomb_epsilon" in recorded:
            eps = float(recorded["coulomb_epsilon"])
            return SlotineLiRegressor(robot, basis, extras, coulomb_epsilon=eps)
        return SlotineLiRegressor(robot, basis, extras)

    def check(self, kind: str, regressor: Regressor) -> None:
        """Raise unless the file is for a `kind` on `regressor`.

        Raises:
            ConfigurationError: another kind, or vectors for another regressor (fewer or more
                columns, or another basis or extras than the file names).
        """
        if self.kind != kind:
            raise ConfigurationError(f"the gains file is for a {self.kind}, not a {kind}")
        if self.regressor is not None:
            mine = regressor.describe()
            if not _same_regressor(self.regressor, mine):
                raise ConfigurationError(
                    f"the gains file is for the regressor {self.regressor}, not {mine}: build "
                    "the controller with the regressor the gains were tuned with"
                )
        if self.n_params != regressor.n_params:
            raise ConfigurationError(
                f"the gains file's vectors have {self.n_params} parameters, the regressor "
                f"{regressor.n_params}: use the regressor the gains were tuned with (basis)"
            )


def _value(x: Any) -> str:
    """A TOML value: floats by `repr` (exact), vectors as arrays, strings quoted."""
    if isinstance(x, bool | np.bool_):
        return "true" if x else "false"
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        f = float(x)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, np.ndarray | list | tuple):
        arr = np.asarray(x)
        if arr.ndim == 0:
            return _value(arr.item())
        return "[" + ", ".join(_value(v) for v in arr.tolist()) + "]"
    raise ConfigurationError(f"cannot write {type(x).__name__} {x!r} to a gains file")


def _table(name: str, values: dict[str, Any]) -> list[str]:
    lines = [f"[{name}]"]
    for key, value in values.items():
        if value is None:
            continue  # TOML has no null: an absent key is None
        lines.append(f"{key} = {_value(value)}")
    return [*lines, ""]


def write_gains(path: str | Path, file: GainsFile) -> Path:
    """Write `file` to `path` (TOML; floats exact).

    Raises:
        ConfigurationError: a gain that is not a number, a boolean, a string or a vector.
    """
    gains = file.gains
    head = {"kind": file.kind, "n_params": file.n_params, "control_dt": gains.control_dt}
    table = {
        f.name: getattr(gains, f.name) for f in dataclasses.fields(gains) if f.name not in _OWN
    }
    lines = ["# smc_pin gains: JointSMC.from_gains / CartesianSMC.from_gains read this file", ""]
    lines += _table("controller", {**head, **(file.task or {})})
    lines += _table("gains", table)
    if gains.observer is not None:
        lines += _table("observer", dataclasses.asdict(gains.observer))
    if gains.robust is not None:
        lines += _table("robust", dataclasses.asdict(gains.robust))
    if file.regressor is not None:
        lines += _table("regressor", file.regressor)
    if file.notes:
        lines += _table("notes", file.notes)
    out = Path(path)
    out.write_text("\n".join(lines), encoding="utf-8")
    return out


def read_gains(path: str | Path) -> GainsFile:
    """Read a gains file into its `AutoGains` (files of older versions included).

    Raises:
        ConfigurationError: a missing, unreadable or malformed file (the message says what).
    """
    file = Path(path)
    data = read_toml(file, "gains file")
    unknown = set(data) - {"controller", "gains", "observer", "robust", "notes", "regressor"}
    if unknown or "controller" not in data or "gains" not in data:
        raise ConfigurationError(
            f"gains file {file} needs [controller] and [gains] (optional [observer], [robust], "
            f"[notes], [regressor]); got {sorted(data)}"
        )
    head = dict(data["controller"])
    try:
        kind, n_params, dt = head.pop("kind"), head.pop("n_params"), head.pop("control_dt")
    except KeyError as exc:
        raise ConfigurationError(f"gains file {file}: [controller] lacks {exc}") from None
    values = dict(data["gains"])
    names = {f.name for f in dataclasses.fields(AutoGains)} - set(_OWN)
    if set(values) - names:
        raise ConfigurationError(
            f"gains file {file}: unknown gains {sorted(set(values) - names)}; allowed: "
            f"{sorted(names)}"
        )
    try:
        observer = None if "observer" not in data else ObserverGains(**data["observer"])
        robust = None if "robust" not in data else RobustGains(**data["robust"])
        gains = AutoGains(control_dt=dt, observer=observer, robust=robust, **values)
    except TypeError as exc:
        raise ConfigurationError(f"gains file {file}: {exc}") from None
    return GainsFile(kind, n_params, gains, head or None, data.get("notes") or {},
                     data.get("regressor"))  # fmt: skip


def constructor_gains(
    file: GainsFile,
    kind: str,
    robot: Robot,
    n_params: int,
    allowed: set[str],
    *,
    regressor: Regressor | None = None,
) -> dict[str, Any]:
    """Deprecated: `GainsFile.check` and `JointSMC.from_auto_gains(regressor, file.gains)`.

    The file's gains by the constructors' keyword names of before, its observer built.

    Raises:
        ConfigurationError: another kind, vectors for another regressor, or an unknown gain.
    """
    warnings.warn(
        "constructor_gains is deprecated: GainsFile.check, then from_auto_gains(file.gains)",
        DeprecationWarning,
        stacklevel=2,
    )
    if file.kind != kind:
        raise ConfigurationError(f"the gains file is for a {file.kind}, not a {kind}")
    if regressor is not None:
        file.check(kind, regressor)
    if file.n_params != n_params:
        raise ConfigurationError(
            f"the gains file's vectors have {file.n_params} parameters, the regressor "
            f"{n_params}: use the regressor the gains were tuned with (basis)"
        )
    gains = file.gains
    out: dict[str, Any] = {}
    for f in dataclasses.fields(gains):
        value = getattr(gains, f.name)
        if f.name in ("control_dt", "observer", "torque_rate_limit") or value is None:
            continue
        if f.name in _CONSTRUCTOR_DEFAULTS and value == _CONSTRUCTOR_DEFAULTS[f.name]:
            continue  # the constructors' own default
        out[f.name] = np.asarray(value) if isinstance(value, tuple) else value
    unknown = set(out) - allowed
    if unknown:
        raise ConfigurationError(f"unknown gains {sorted(unknown)}; allowed: {sorted(allowed)}")
    out["estimator"] = gains.estimator(robot)
    return out


def _same_regressor(recorded: dict[str, Any], mine: dict[str, object]) -> bool:
    """Whether two `describe()`s name the same regressor (floats to 1e-12 relative)."""
    if set(recorded) != set(mine):
        return False
    for key, value in recorded.items():
        other = mine[key]
        if isinstance(value, float) and isinstance(other, float):
            if not math.isclose(value, other, rel_tol=1e-12):
                return False
        elif (list(value) if isinstance(value, tuple) else value) != other:
            return False
    return True
