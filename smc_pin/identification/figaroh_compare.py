"""FIGAROH side by side: its own identification pipeline on the same recordings.

FIGAROH (`pip install 'smc-pin[figaroh]'`) is a Pinocchio-based identification toolbox. On a
recording `(t, q, τ)` it runs its documented steps: zero-phase Butterworth of the positions
(`low_pass_filter_data`), velocity and acceleration by differences
(`calculate_first_second_order_differentiation`), the regressor with its friction (viscous,
Coulomb `sign`) and actuator-inertia columns (`build_regressor_basic`), zero columns removed,
base parameters by its QR (`get_baseParams`) and least squares. The held-out torque is
predicted with its own regressor of the held-out recording, filtered as it filters.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError
from smc_pin.identification.identification import relative_error
from smc_pin.robot import Robot

__all__ = ["FigarohResult", "figaroh_identify"]


class FigarohResult(NamedTuple):
    """FIGAROH's identification of a recording.

    Attributes:
        held_out_error: `RMS(τ̂ − τ)/RMS(τ)` per joint on the held-out recording `(nv,)`.
        condition_number: of its base regressor on the training recording.
        n_base: its number of base parameters.
        seconds: its wall time (regressor, base parameters, least squares) [s].
    """

    held_out_error: np.ndarray
    condition_number: float
    n_base: int
    seconds: float


class _Wrapper:
    """What FIGAROH's regressor builder reads of a robot: `model` and `data`."""

    def __init__(self, robot: Robot) -> None:
        self.model = robot.model
        self.data = robot.model.createData()


def _prepared(
    robot: Robot, t: np.ndarray, q: np.ndarray, tau: np.ndarray, config: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from figaroh.identification.identification_tools import (
        calculate_first_second_order_differentiation,
        low_pass_filter_data,
    )

    qf = low_pass_filter_data(q, config, 5)
    tf = low_pass_filter_data(tau, config, 5)
    qs, vs, acc = calculate_first_second_order_differentiation(robot.model, qf, config)
    return qs, vs, acc, tf[: qs.shape[0]]


def figaroh_identify(
    robot: Robot,
    train: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike],
    held_out: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike],
    *,
    cutoff: float = 10.0,
) -> FigarohResult:
    """FIGAROH's pipeline on `train = (t, q, τ)`, scored on `held_out = (t, q, τ)`.

    Raises:
        ConfigurationError: FIGAROH is not installed.
    """
    try:
        from figaroh.tools.qrdecomposition import get_baseParams
        from figaroh.tools.regressor import build_regressor_basic
    except ImportError as exc:
        raise ConfigurationError(
            f"the FIGAROH comparison needs figaroh: pip install 'smc-pin[figaroh]' ({exc})"
        ) from None
    t, q, tau = (np.asarray(x, dtype=float) for x in train)
    dt = float(t[1] - t[0])
    config: dict[str, Any] = {
        "ts": dt,
        "cut_off_frequency_butterworth": cutoff,
        "has_friction": True,
        "has_actuator_inertia": True,
        "has_joint_offset": False,
        "is_joint_torques": True,
        "is_external_wrench": False,
        "act_idxv": list(range(robot.nv)),
    }
    wrapper = _Wrapper(robot)
    nv = robot.nv
    start = time.perf_counter()
    qs, vs, acc, ts = _prepared(robot, t, q, tau, config)
    W = build_regressor_basic(wrapper, qs, vs, acc, config)
    keep = np.flatnonzero(np.sum(W * W, axis=0) > 1e-6)
    names = [f"p{i}" for i in keep]
    y = ts.T.reshape(-1)  # FIGAROH stacks joint-major: all samples of joint 1, then 2, ...
    _, _, base_index = get_baseParams(W[:, keep], names)
    columns = keep[np.asarray(base_index, dtype=int)]
    W_b = W[:, columns]
    phi = np.linalg.lstsq(W_b, y, rcond=None)[0]
    seconds = time.perf_counter() - start
    singular = np.linalg.svd(W_b, compute_uv=False)
    th, qh, tauh = (np.asarray(x, dtype=float) for x in held_out)
    qs2, vs2, acc2, ts2 = _prepared(robot, th, qh, tauh, config)
    W2 = build_regressor_basic(wrapper, qs2, vs2, acc2, config)[:, columns]
    predicted = (W2 @ phi).reshape(nv, -1).T
    return FigarohResult(
        relative_error(predicted, ts2), float(singular[0] / singular[-1]), len(columns), seconds
    )
