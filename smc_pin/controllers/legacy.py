"""The controllers' keyword arguments from before their records, sorted into the records.

`JointSMC(..., torque_limit="urdf", eta_max=0.2)` and the like still build the controller they
built, with a `DeprecationWarning` that names the record each keyword moved to: `LawGains`,
`LayerSpec`, `LawOptions`, `DriveSpec`, `ReachingSpec` or `TaskOptions`.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from smc_pin.controllers.law_gains import LawGains, LayerSpec
from smc_pin.errors import ConfigurationError

__all__ = ["MOVED", "apply_moved", "law_gains_of", "sort_moved", "with_layer"]

#: old keyword → (the record it moved to, its field there)
MOVED: dict[str, tuple[str, str]] = {
    "Kd": ("gains", "Kd"),
    "Gamma": ("gains", "Gamma"),
    "eta0": ("gains", "eta0"),
    "boundary_layer": ("gains", "boundary_layer"),
    "robust": ("gains", "robust"),
    "nominal": ("gains", "nominal"),
    "layer_bandwidth": ("layer", "bandwidth"),
    "layer_inertia": ("layer", "inertia"),
    "inertia_scaled": ("options", "inertia_scaled"),
    "adaptive": ("options", "adaptive"),
    "eta_max": ("options", "eta_max"),
    "leakage": ("options", "leakage"),
    "feedback_limit": ("options", "feedback_limit"),
    "disturbance_feedforward": ("options", "disturbance_feedforward"),
    "torque_limit": ("drive", "torque_limit"),
    "actuator": ("drive", "actuator"),
    "torque_bandwidth": ("drive", "torque_bandwidth"),
    "max_reaching_velocity": ("reaching", "max_velocity"),
    "reaching_bandwidth": ("reaching", "bandwidth"),
    "axes": ("task", "axes"),
    "singular_threshold": ("task", "singular_threshold"),
    "max_damping": ("task", "max_damping"),
    "posture": ("task", "posture"),
    "posture_gain": ("task", "posture_gain"),
}

_RECORDS = {
    "gains": "LawGains",
    "layer": "LayerSpec (boundary_layer=)",
    "options": "LawOptions (options=)",
    "drive": "DriveSpec (drive=)",
    "reaching": "ReachingSpec (reaching=)",
    "task": "TaskOptions (task=)",
}

R = TypeVar("R")


def _outside_controllers() -> int:
    """The stack level of the first caller outside `smc_pin.controllers` (for the warning)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith(
        "smc_pin.controllers"
    ):
        frame, level = frame.f_back, level + 1  # type: ignore[assignment]
    return level


def sort_moved(
    owner: str, given: Mapping[str, Any], records: Iterable[str]
) -> dict[str, dict[str, Any]]:
    """The old keywords `given` by record (`MOVED`), with one `DeprecationWarning`.

    The warning points at the first caller outside `smc_pin.controllers` (a subclass that
    forwards them, `ClassicSMC`, is not blamed).

    Args:
        owner: the class, for the messages.
        given: the old keyword arguments.
        records: the records `owner` takes (keys of `_RECORDS`).

    Raises:
        TypeError: a keyword that is not an old one of `owner` (as Python says it).
    """
    allowed = set(records)
    out: dict[str, dict[str, Any]] = {r: {} for r in allowed}
    for name, value in given.items():
        record, field = MOVED.get(name, ("", ""))
        if record not in allowed:
            raise TypeError(f"{owner}() got an unexpected keyword argument {name!r}")
        out[record][field] = value
    if given:
        where = ", ".join(f"{k} → {_RECORDS[MOVED[k][0]]}" for k in given)
        warnings.warn(
            f"{owner}: these keywords moved into records ({where}); give the records",
            DeprecationWarning,
            stacklevel=_outside_controllers(),
        )
    return out


def apply_moved(record: R | None, default: type[R], fields: Mapping[str, Any]) -> R | None:
    """`record` (or `default()` when None) with `fields` replaced; `record` when none given."""
    if not fields:
        return record
    base = default() if record is None else record
    return dataclasses.replace(base, **fields)  # type: ignore[type-var]


def with_layer(
    boundary_layer: Any, fields: Mapping[str, Any]
) -> float | tuple[float, ...] | LayerSpec | None:
    """`boundary_layer` with the old `layer_bandwidth` / `layer_inertia` put in (a `LayerSpec`).

    Raises:
        ConfigurationError: a layer bandwidth or inertia without a boundary layer.
    """
    if not fields:
        return boundary_layer  # type: ignore[no-any-return]
    if boundary_layer is None:
        raise ConfigurationError("layer_bandwidth needs a boundary_layer")
    return apply_moved(LayerSpec.of(boundary_layer), LayerSpec, fields)


def law_gains_of(
    owner: str, gains: LawGains | None, fields: Mapping[str, Any], layer: Mapping[str, Any]
) -> LawGains:
    """`gains` with the old keywords put in (`Kd=`, ..., `layer_bandwidth=`), or built of them.

    Raises:
        ConfigurationError: neither `gains` nor the old `Kd`, `Gamma` and `eta0`.
    """
    fields = dict(fields)
    if layer:
        base = gains.boundary_layer if gains is not None else None
        fields["boundary_layer"] = with_layer(fields.get("boundary_layer", base), layer)
    if gains is not None:
        return dataclasses.replace(gains, **fields) if fields else gains
    missing = [k for k in ("Kd", "Gamma", "eta0") if k not in fields]
    if missing:
        raise ConfigurationError(
            f"{owner} needs gains=LawGains(Kd, Gamma, eta0, ...); missing {', '.join(missing)}"
        )
    return LawGains(**fields)
