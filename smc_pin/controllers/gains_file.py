"""Gains files: a controller's gains written as TOML and read back exactly.

`smc-pin tune` writes its best gains this way; `JointSMC.from_gains(regressor, path)` and
`CartesianSMC.from_gains(...)` build the controller again. Floats are written with `repr`, which
reads back to the same double, so a file round-trips its gains bit for bit. The layout:

```toml
[controller]
kind = "JointSMC"          # or "CartesianSMC" (then frame and mode)
n_params = 43              # the regressor's columns the vectors below belong to
control_dt = 0.001

[gains]                    # constructor arguments (floats, booleans, vectors)
Lambda = 100.0
Gamma = [ ... ]

[observer]                 # optional: the StateObserver in front of the law
bandwidth = 450.0
delay_periods = 1

[regressor]                # optional: the regressor the vectors belong to (`describe()`)
regressor = "SlotineLiRegressor"
basis = "base"
extras = ["armature", "viscous", "coulomb"]
coulomb_epsilon = 0.05
```

A file that names its regressor is read only with that regressor (`constructor_gains(...,
regressor=)`): two regressors with the same number of columns, but other extras, differ.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin._toml import read_toml
from smc_pin.controllers.state_observer import StateObserver
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor
from smc_pin.robot import Robot

__all__ = ["GainsFile", "constructor_gains", "read_gains", "write_gains"]


class GainsFile:
    """The contents of a gains file.

    Attributes:
        kind: `"JointSMC"` or `"CartesianSMC"`.
        n_params: the number of regressor columns the parameter vectors have.
        control_dt: the control period the gains are for [s].
        gains: constructor arguments (vectors as `np.ndarray`).
        observer: `{"bandwidth": ω_o, "delay_periods": d}`, or None.
        task: `{"frame": ..., "mode": ...}` for a `CartesianSMC`, else None.
        notes: free-form `[notes]` (how the gains were found), JSON-like.
        regressor: the regressor's `describe()` (class, basis, extras), or None (files
            written before it was recorded: only `n_params` is checked).
    """

    def __init__(
        self,
        kind: str,
        n_params: int,
        control_dt: float,
        gains: dict[str, Any],
        observer: dict[str, Any] | None = None,
        task: dict[str, str] | None = None,
        notes: dict[str, Any] | None = None,
        regressor: dict[str, Any] | None = None,
    ) -> None:
        if kind not in ("JointSMC", "CartesianSMC"):
            raise ConfigurationError(f"kind must be JointSMC or CartesianSMC, got {kind!r}")
        if kind == "CartesianSMC" and (task is None or not {"frame", "mode"} <= set(task)):
            raise ConfigurationError("a CartesianSMC gains file needs its task's frame and mode")
        self.kind = kind
        self.n_params = int(n_params)
        self.control_dt = float(control_dt)
        self.gains = dict(gains)
        self.observer = None if observer is None else dict(observer)
        self.task = None if task is None else dict(task)
        self.notes = dict(notes or {})
        self.regressor = None if regressor is None else dict(regressor)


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
    head = {"kind": file.kind, "n_params": file.n_params, "control_dt": file.control_dt}
    lines = ["# smc_pin gains: JointSMC.from_gains / CartesianSMC.from_gains read this file", ""]
    lines += _table("controller", {**head, **(file.task or {})})
    lines += _table("gains", file.gains)
    if file.observer is not None:
        lines += _table("observer", file.observer)
    if file.regressor is not None:
        lines += _table("regressor", file.regressor)
    if file.notes:
        lines += _table("notes", file.notes)
    out = Path(path)
    out.write_text("\n".join(lines), encoding="utf-8")
    return out


def read_gains(path: str | Path) -> GainsFile:
    """Read a gains file (vectors as float arrays).

    Raises:
        ConfigurationError: a missing, unreadable or malformed file (the message says what).
    """
    file = Path(path)
    data = read_toml(file, "gains file")
    unknown = set(data) - {"controller", "gains", "observer", "notes", "regressor"}
    if unknown or "controller" not in data or "gains" not in data:
        raise ConfigurationError(
            f"gains file {file} needs [controller] and [gains] (optional [observer], [notes], "
            f"[regressor]); got {sorted(data)}"
        )
    head = dict(data["controller"])
    try:
        kind, n_params, dt = head.pop("kind"), head.pop("n_params"), head.pop("control_dt")
    except KeyError as exc:
        raise ConfigurationError(f"gains file {file}: [controller] lacks {exc}") from None
    gains = {
        k: np.asarray(v, dtype=float) if isinstance(v, list) else v
        for k, v in data["gains"].items()
    }
    return GainsFile(
        kind,
        n_params,
        dt,
        gains,
        data.get("observer"),
        head or None,
        data.get("notes"),
        data.get("regressor"),
    )


def constructor_gains(
    file: GainsFile,
    kind: str,
    robot: Robot,
    n_params: int,
    allowed: set[str],
    *,
    regressor: Regressor | None = None,
) -> dict[str, Any]:
    """The constructor arguments of `file` for a `kind` on `robot`, its observer built.

    Args:
        file: the gains file.
        kind: the controller class' name.
        robot: the controller's robot.
        n_params: the regressor's number of columns.
        allowed: the constructor's argument names.
        regressor: the controller's regressor: checked against the one the file names.

    Raises:
        ConfigurationError: another kind, vectors for another regressor (fewer or more
            columns, or another basis or extras than the file names), or an unknown gain.
    """
    if file.kind != kind:
        raise ConfigurationError(f"the gains file is for a {file.kind}, not a {kind}")
    if regressor is not None and file.regressor is not None:
        mine = regressor.describe()
        if not _same_regressor(file.regressor, mine):
            raise ConfigurationError(
                f"the gains file is for the regressor {file.regressor}, not {mine}: build the "
                "controller with the regressor the gains were tuned with"
            )
    if file.n_params != n_params:
        raise ConfigurationError(
            f"the gains file's vectors have {file.n_params} parameters, the regressor "
            f"{n_params}: use the regressor the gains were tuned with (basis)"
        )
    unknown = set(file.gains) - allowed
    if unknown:
        raise ConfigurationError(f"unknown gains {sorted(unknown)}; allowed: {sorted(allowed)}")
    gains = dict(file.gains)
    if file.observer is not None:
        gains["estimator"] = StateObserver(
            robot,
            file.control_dt,
            float(file.observer["bandwidth"]),
            int(file.observer.get("delay_periods", 0)),
        )
    return gains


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
