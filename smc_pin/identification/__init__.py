"""Identification of the arm and its payload with the controller's own regressor.

`excitation` plans a condition-optimised Fourier excitation within the pre-flight's limits,
`identify` returns an `Identification` (base and standard parameters, physically consistent,
`.robot()`, `.to_urdf`, `.save` / `load`), `identify_payload` a `Payload`; `JointSMC.auto(...,
nominal=identification)` takes it as θ₀. This package sits in the hardware / benchmarks tier
(it uses the robot loop and the pre-flight); controllers read it through `NominalModel` only.
The bench: `python -m smc_pin.identification.bench`. See docs/identification.md.
"""

from smc_pin.identification.excitation import (
    Excitation,
    FourierTrajectory,
    excitation,
    stacked_condition_number,
)
from smc_pin.identification.identification import (
    DEFAULT_CUTOFF,
    METHODS,
    Identification,
    identification_regressor,
    identify,
    relative_error,
)
from smc_pin.identification.payload import identify_payload
from smc_pin.robot import Payload, PayloadStd

__all__ = [
    "DEFAULT_CUTOFF",
    "METHODS",
    "Excitation",
    "FourierTrajectory",
    "Identification",
    "Payload",
    "PayloadStd",
    "excitation",
    "identification_regressor",
    "identify",
    "identify_payload",
    "relative_error",
    "stacked_condition_number",
]
