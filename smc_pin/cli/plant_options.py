"""`--plant` and `--sensor`: the engine and the sensing a command-line run uses."""

from __future__ import annotations

import argparse

from smc_pin.errors import ConfigurationError
from smc_pin.plants import ENGINES
from smc_pin.sensing import SensorModel

__all__ = ["SENSORS", "add_plant_arguments", "sensor_from_name"]

SENSORS = ("exact", "realistic")


def add_plant_arguments(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Add `--plant pinocchio|mujoco|pybullet` and `--sensor exact|realistic`."""
    parser.add_argument(
        "--plant",
        choices=ENGINES,
        default="pinocchio",
        help="the engine that integrates the arm (pybullet needs the [pybullet] extra)",
    )
    parser.add_argument(
        "--sensor",
        choices=SENSORS,
        default="exact",
        help=(
            "exact state, or realistic: 18-bit encoders, differenced velocity through a 60 Hz "
            "filter, torque one period late (auto is told, and builds its observer in)"
        ),
    )


def sensor_from_name(name: str) -> SensorModel | None:
    """`"exact"` → None, `"realistic"` → `SensorModel.realistic()`.

    Raises:
        ConfigurationError: on another name.
    """
    if name == "exact":
        return None
    if name == "realistic":
        return SensorModel.realistic()
    raise ConfigurationError(f"sensor must be one of {SENSORS}, got {name!r}")
