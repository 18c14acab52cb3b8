"""`identify`: the arm's parameters from a recording, with the regressor the controller uses.

With the measured acceleration in place of `q̈_r` (and `q̇_r = q̇`), `SlotineLiRegressor`'s
`Φ(q, q̇, q̇, q̈)` is the identification regressor: `Φ θ = M q̈ + C q̇ + g` plus the extras'
columns (rotor inertia `q̈_i`, viscous `q̇_i`, Coulomb `tanh(q̇_i/ε)`). Its base parameters are
found once over the rigid *and* extra columns (a first joint's rotor inertia adds to its
body's inertia about the same axis: one base parameter). Then:

1. velocity (unless given) and acceleration from a zero-phase filter, the torque through the
   same filter (`filter_samples`);
2. the base parameters by least squares, and with `method="wls"` weighted per joint by the
   inverse of its residual's standard deviation (one re-weighting);
3. with `consistent`, the physically consistent standard parameters closest to that estimate
   in the data's metric (`project_consistent`), whose base parameters then replace it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError, InputError
from smc_pin.identification.consistency import is_physically_consistent, project_consistent
from smc_pin.identification.filtering import filter_samples, lowpass
from smc_pin.regressor import BaseParameters, SlotineLiRegressor, identify_base_parameters
from smc_pin.regressor.slotine_li import EXTRAS
from smc_pin.robot import Robot, known_robots, load_robot

__all__ = [
    "BASE_TOLERANCE",
    "COULOMB_EPSILON",
    "DEFAULT_CUTOFF",
    "FORMAT",
    "METHODS",
    "Identification",
    "identification_regressor",
    "identify",
    "relative_error",
    "trim_for",
]

METHODS = ("ls", "wls")
_METHOD_NAMES = {"wls": "weighted least squares", "ls": "least squares"}
"""`"ls"`: ordinary least squares; `"wls"`: weighted per joint by its residual's σ."""

DEFAULT_CUTOFF = 5.0
"""The zero-phase low-pass's cutoff [Hz]: an excitation's harmonics (≤ 1 Hz) lie well below."""

COULOMB_EPSILON = 0.005
"""ε of the Coulomb column `tanh(q̇/ε)` identification uses [rad/s]: sharper than the
controller's 0.05 (a measured velocity is clean enough; on franky-sim's stick-slip joints the
held-out error of the lightest joints halves from ε = 0.05 to 0.005). F_c is the same
parameter whatever ε: θ₀ hands it to the controller's own column."""

BASE_TOLERANCE = 1e-5
"""The base parameters' rank tolerance: columns dependent to 1e-5 are regrouped (xarm7's
URDF rounds its right angles to 1.5708 rad, so its second body's `Izz` and the second joint's
rotor inertia differ by 4e-6 of a column: no excitation tells them apart)."""

FORMAT = "smc_pin.identification/1"
"""The `format` key of a saved identification (`Identification.save`)."""


def trim_for(cutoff: float) -> float:
    """The time cut at each end of a recording [s]: `5 / cutoff`.

    The zero-phase filter's start-up has decayed below 1e-8 of the signal by then (0.5 s left
    1e-5 at 5 Hz).
    """
    return 5.0 / float(cutoff)


def identification_regressor(
    robot: Robot, extras: Iterable[str] = EXTRAS, coulomb_epsilon: float = COULOMB_EPSILON
) -> SlotineLiRegressor:
    """The standard-basis regressor identification stacks: `Φ(q, q̇, q̇, q̈)` with `extras`."""
    return SlotineLiRegressor(robot, "standard", extras, coulomb_epsilon=coulomb_epsilon)


def _stack(
    regressor: SlotineLiRegressor, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """`W (N·nv, n_params)`: the regressor at each sample, rows sample-major."""
    n, nv = v.shape[0], regressor.nv
    out = np.empty((n * nv, regressor.n_params))
    phi = np.empty((nv, regressor.n_params))
    for k in range(n):
        regressor.compute_into(q[k], v[k], v[k], a[k], phi)
        out[k * nv : (k + 1) * nv] = phi
    return out


def _base_map(regressor: SlotineLiRegressor, seed: int = 0) -> BaseParameters:
    """The base parameters of the identification regressor (rigid and extra columns)."""
    robot = regressor.robot
    rng = np.random.default_rng(seed)
    samples = max(60, -(-3 * regressor.n_params // robot.nv))
    q = np.array([robot.random_configuration(rng) for _ in range(samples)])
    v, a = rng.standard_normal((2, samples, robot.nv))
    return identify_base_parameters(_stack(regressor, q, v, a), BASE_TOLERANCE, 10 * BASE_TOLERANCE)


def _fields(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


@dataclass(frozen=True, eq=False)
class Identification:
    """An identified arm: base and standard parameters, their quality, and the model.

    Build one with `identify` (or `Identification.load`).

    Attributes:
        nominal: the model the identification started from (the URDF's `Robot`): its
            kinematics, and the prior for what the data does not determine.
        extras: the extra per-joint terms identified (`SlotineLiRegressor`'s order).
        coulomb_epsilon: ε of the Coulomb column `tanh(q̇/ε)` [rad/s].
        method: `"ls"` or `"wls"`.
        consistent: whether the physical-consistency projection was applied.
        base: the map from standard to base parameters (`β = T π`).
        base_parameters: `β (n_base,)`, the identified base parameters (of the consistent
            model when `consistent`).
        standard_parameters: `π (n_standard,)`: per body `[m, m c, I_o]` in its joint frame,
            then the extras, `nv` each [kg, kg·m, kg·m², kg·m², N·m·s/rad, N·m]. Physically
            consistent when `consistent`; otherwise the URDF's, corrected by the least-norm
            step that gives `β`.
        std: standard deviations of the unconstrained estimate of `β` `(n_base,)` (from the
            weighted residual).
        noise_std: each joint's residual standard deviation `(nv,)` [N·m], the weights'.
        condition_number: of the stacked base regressor of the data.
        residual_rms: the fit's RMS residual per joint `(nv,)` [N·m] (filtered data).
        n_samples: the samples used (after trimming and thinning).
        cutoff: the low-pass's cutoff [Hz].
    """

    nominal: Robot
    extras: tuple[str, ...]
    coulomb_epsilon: float
    method: str
    consistent: bool
    base: BaseParameters
    base_parameters: np.ndarray
    standard_parameters: np.ndarray
    std: np.ndarray
    noise_std: np.ndarray
    condition_number: float
    residual_rms: np.ndarray
    n_samples: int
    cutoff: float
    _regressor: SlotineLiRegressor = field(repr=False)

    @property
    def n_base(self) -> int:
        """The number of base parameters."""
        return int(self.base.rank)

    @property
    def physically_consistent(self) -> bool:
        """Whether every body's pseudo-inertia is positive definite and the extras ≥ 0."""
        return is_physically_consistent(self.standard_parameters, self.nominal.n_bodies)

    def extra(self, name: str) -> np.ndarray:
        """The identified values of the extra `name` `(nv,)`.

        Armature [kg·m²], viscous [N·m·s/rad] or Coulomb [N·m] friction.

        Raises:
            ConfigurationError: `name` was not identified.
        """
        cols = self._regressor.extra_columns(name)
        return np.asarray(self.standard_parameters[cols], dtype=float)

    def regressor_matrix(self, q: npt.ArrayLike, v: npt.ArrayLike, a: npt.ArrayLike) -> np.ndarray:
        """The base regressor of the samples `W_b (N·nv, n_base)`, rows sample-major."""
        qq, vv, aa = _samples(self.nominal, q, v, a)
        return _stack(self._regressor, qq, vv, aa)[:, self.base.columns]

    def predict(self, q: npt.ArrayLike, v: npt.ArrayLike, a: npt.ArrayLike) -> np.ndarray:
        """The joint torque the identified model predicts `(N, nv)` [N·m].

        Args:
            q: configurations `(N, nq)` (or one `(nq,)`).
            v: velocities `(N, nv)` [rad/s].
            a: accelerations `(N, nv)` [rad/s²].

        Raises:
            InputError: shapes that do not fit the robot, or non-finite values.
        """
        qq, vv, aa = _samples(self.nominal, q, v, a)
        tau = _stack(self._regressor, qq, vv, aa)[:, self.base.columns] @ self.base_parameters
        return np.asarray(tau, dtype=float).reshape(-1, self.nominal.nv)

    @property
    def regressor(self) -> SlotineLiRegressor:
        """The standard-basis identification regressor (`identification_regressor`)."""
        return self._regressor

    def residuals(
        self,
        t: npt.ArrayLike,
        q: npt.ArrayLike,
        tau: npt.ArrayLike,
        v: npt.ArrayLike | None = None,
        rate: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The measured and the predicted torque `(n, nv)` each [N·m] of a recording.

        Both filtered as `identify` filters (the torque and the regressor's columns through
        the same low-pass, `trim_for(cutoff)` cut at each end), thinned to `rate` [Hz] (None:
        every sample).
        """
        W, y, _ = _filtered_system(
            self._regressor, self.base, t, q, tau, v, self.cutoff, trim_for(self.cutoff), rate
        )
        nv = self.nominal.nv
        return y.reshape(-1, nv), (W @ self.base_parameters).reshape(-1, nv)

    def prediction_error(
        self,
        t: npt.ArrayLike,
        q: npt.ArrayLike,
        tau: npt.ArrayLike,
        v: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """`RMS(τ̂ − τ) / RMS(τ)` per joint `(nv,)` on a (held-out) recording (`residuals`)."""
        measured, predicted = self.residuals(t, q, tau, v)
        return relative_error(predicted, measured)

    def robot(self) -> Robot:
        """The identified arm: the nominal robot with the identified inertias and extras.

        Each body's inertia is its identified standard parameters; the armature becomes
        `model.armature`, the friction `viscous_friction` and `coulomb_friction`
        (`Robot.with_friction`). `SlotineLiRegressor.parameters` of it is θ₀ for
        `JointSMC.auto(..., nominal=...)`.
        """
        pi = self.standard_parameters
        out = self.nominal.copy(name=f"{self.nominal.name}+identified")
        for k, jid in enumerate(range(1, out.model.njoints)):
            out.model.inertias[jid] = pin.Inertia.FromDynamicParameters(pi[10 * k : 10 * k + 10])
        reg = self._regressor
        if reg.armature_joints.size:
            armature = np.array(out.model.armature, dtype=float)
            armature[reg.armature_joints] = pi[10 * out.n_bodies : reg.n_standard]
            out.model.armature = armature
        if "armature" in self.extras:
            out.model.armature = self.extra("armature")
        friction: dict[str, Any] = {}
        for name in ("viscous", "coulomb"):
            if name in self.extras:
                friction[f"{name}_friction"] = tuple(float(x) for x in self.extra(name))
        if friction:
            import dataclasses

            out = dataclasses.replace(out, **friction)
        return out

    def to_urdf(self, path: str | Path) -> Path:
        """Write the identified arm as a URDF (dynamics only) that `load_robot` reads.

        Each moving body's inertial is the identified one (links Pinocchio merges into it
        massless), locked joints fixed; the friction goes into `<dynamics damping friction>`.
        The armature has no URDF element: it is written as a comment, and
        `Identification.load` of the saved JSON carries everything.

        Raises:
            ConfigurationError: the nominal robot was not loaded from a URDF file.
        """
        import xml.etree.ElementTree as ET

        from smc_pin.plants import engine_urdf

        identified = self.robot()
        root = ET.fromstring(engine_urdf(identified, inertias=True))
        viscous = identified.viscous_friction
        coulomb = identified.coulomb_friction
        joints = identified.joint_names
        for joint in root.findall("joint"):
            name = joint.get("name", "")
            if name not in joints:
                continue
            j = joints.index(name)
            for element in joint.findall("dynamics"):
                joint.remove(element)
            ET.SubElement(
                joint,
                "dynamics",
                {
                    "damping": f"{viscous[j] if viscous else 0.0:.17g}",
                    "friction": f"{coulomb[j] if coulomb else 0.0:.17g}",
                },
            )
        pairs = zip(joints, identified.model.armature, strict=True)
        armature = ", ".join(f"{n}: {a:.6g}" for n, a in pairs)
        root.insert(
            0,
            ET.Comment(
                f" identified by smc_pin ({self.method}); rotor inertia [kg m^2] (no URDF "
                f"element): {armature} "
            ),
        )
        out = Path(path)
        ET.ElementTree(root).write(out, encoding="unicode", xml_declaration=True)
        return out

    # --- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field as JSON-friendly values (`save` writes them).

        The top level is what a report page reads (docs/report.md: `robot`, `method`,
        `condition_number`, ...); the model is under `model` (the base map is not stored: it
        is found again from the robot when loading, and checked against `base_columns`).
        """
        robot = self.nominal
        model = {
            "robot": {
                "name": robot.name,
                "urdf": _urdf_spec(robot),
                "locked_joints": dict(robot.locked_joints),
                "joints": robot.joint_names,
            },
            "extras": list(self.extras),
            "coulomb_epsilon": self.coulomb_epsilon,
            "consistent": self.consistent,
            "base_columns": self.base.columns.tolist(),
            "base_parameters": self.base_parameters.tolist(),
            "standard_parameters": self.standard_parameters.tolist(),
            "std": self.std.tolist(),
            "noise_std": self.noise_std.tolist(),
            "residual_rms": self.residual_rms.tolist(),
            "n_samples": self.n_samples,
            "cutoff_hz": self.cutoff,
        }
        return {
            "format": FORMAT,
            "robot": robot.name,
            "method": _METHOD_NAMES[self.method]
            + " on the base parameters"
            + (", physically consistent (pseudo-inertias positive definite)" * self.consistent),
            "condition_number": self.condition_number,
            "physically_consistent": self.physically_consistent,
            "n_base": self.n_base,
            "model": model,
        }

    def save(self, path: str | Path, report: Mapping[str, Any] | None = None) -> Path:
        """Write the identification as JSON (`Identification.load` reads it back).

        Args:
            path: the file (`identification.json`).
            report: further top-level keys (held-out errors, the payload, `targets`); `load`
                ignores them.
        """
        data = self.to_dict()
        if report:
            data.update({k: _fields(v) for k, v in report.items() if k not in data})
        out = Path(path)
        out.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        return out

    @classmethod
    def load(cls, path: str | Path, robot: Robot | None = None) -> Identification:
        """Read an identification `save` wrote.

        Args:
            path: the JSON file.
            robot: the nominal robot (default: loaded again from the name or URDF stored).

        Raises:
            InputError: not an identification file, or malformed.
            ConfigurationError: `robot` does not have the stored joints, or its base
                parameters are not the stored ones (another URDF).
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the identification {path}: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InputError(f"{path} is not an identification file (format {FORMAT!r})")
        try:
            model = data["model"]
            stored = model["robot"]
            if robot is None:
                robot = _load_nominal(stored)
            if robot.joint_names != list(stored["joints"]):
                raise ConfigurationError(
                    f"the identification is of the joints {stored['joints']}; the robot given "
                    f"has {robot.joint_names}"
                )
            extras = tuple(model["extras"])
            eps = float(model["coulomb_epsilon"])
            regressor = identification_regressor(robot, extras, eps)
            base = _base_map(regressor)
            if base.columns.tolist() != list(model["base_columns"]):
                raise ConfigurationError(
                    f"{path}: the robot's base parameters are not those identified (another URDF?)"
                )
            method = "ls" if str(data["method"]).startswith(_METHOD_NAMES["ls"]) else "wls"
            return cls(
                nominal=robot,
                extras=extras,
                coulomb_epsilon=eps,
                method=method,
                consistent=bool(model["consistent"]),
                base=base,
                base_parameters=np.asarray(model["base_parameters"], dtype=float),
                standard_parameters=np.asarray(model["standard_parameters"], dtype=float),
                std=np.asarray(model["std"], dtype=float),
                noise_std=np.asarray(model["noise_std"], dtype=float),
                condition_number=float(data["condition_number"]),
                residual_rms=np.asarray(model["residual_rms"], dtype=float),
                n_samples=int(model["n_samples"]),
                cutoff=float(model["cutoff_hz"]),
                _regressor=regressor,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{path}: malformed identification ({exc!r})") from None


def _urdf_spec(robot: Robot) -> str | None:
    """What `load_robot` takes to load `robot` again (None without a URDF).

    Its name for a robot known by name on its own URDF (no local path in the file), else its
    URDF's path.
    """
    if robot.urdf_path is None:
        return None
    known = known_robots().get(robot.name)
    if known is not None and Path(known.urdf).resolve() == Path(robot.urdf_path).resolve():
        return robot.name
    return str(robot.urdf_path)


def _load_nominal(stored: Mapping[str, Any]) -> Robot:
    """The nominal robot of a saved identification: by name when known, else its URDF."""
    import warnings

    locked = {str(k): float(v) for k, v in dict(stored.get("locked_joints", {})).items()}
    name = str(stored.get("name", ""))
    spec: str = name if name in known_robots() else str(stored.get("urdf"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(spec, locked, load_geometry=False)


def _samples(
    robot: Robot, q: npt.ArrayLike, v: npt.ArrayLike, a: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    qq = np.atleast_2d(np.asarray(q, dtype=float))
    vv = np.atleast_2d(np.asarray(v, dtype=float))
    aa = np.atleast_2d(np.asarray(a, dtype=float))
    n = qq.shape[0]
    if qq.shape != (n, robot.nq) or vv.shape != (n, robot.nv) or aa.shape != (n, robot.nv):
        raise InputError(
            f"q ({n}, {robot.nq}), v and a ({n}, {robot.nv}) expected; got {qq.shape}, "
            f"{vv.shape}, {aa.shape}"
        )
    if not (np.all(np.isfinite(qq)) and np.all(np.isfinite(vv)) and np.all(np.isfinite(aa))):
        raise InputError("q, v and a must be finite")
    return qq, vv, aa


def relative_error(predicted: npt.ArrayLike, measured: npt.ArrayLike) -> np.ndarray:
    """`RMS(τ̂ − τ) / RMS(τ)` per column `(nv,)` of two `(N, nv)` torque arrays."""
    p, m = np.asarray(predicted, dtype=float), np.asarray(measured, dtype=float)
    rms = np.sqrt(np.mean(m * m, axis=0))
    return np.asarray(np.sqrt(np.mean((p - m) ** 2, axis=0)) / np.maximum(rms, 1e-300))


def _weighted_fit(
    W: np.ndarray, y: np.ndarray, nv: int, weighted: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """β̂, the residual σ per joint, `R` (information `RᵀR`) and the std of β̂."""
    beta = np.linalg.lstsq(W, y, rcond=None)[0]
    residual = (y - W @ beta).reshape(-1, nv)
    sigma = np.sqrt(np.mean(residual**2, axis=0))
    floor = 1e-9 * max(float(np.max(sigma)), 1e-300)
    sigma = np.maximum(sigma, floor)
    if weighted:
        w = np.tile(1.0 / sigma, y.size // nv)
        beta = np.linalg.lstsq(W * w[:, None], y * w, rcond=None)[0]
        residual = (y - W @ beta).reshape(-1, nv)
        sigma = np.maximum(np.sqrt(np.mean(residual**2, axis=0)), floor)
    w = np.tile(1.0 / sigma, y.size // nv)
    R = np.linalg.qr(W * w[:, None], mode="r")
    dof = max(y.size - W.shape[1], 1)
    scale = float(np.sum((residual / sigma) ** 2)) / dof
    R_inv = np.linalg.inv(R)
    std = np.sqrt(scale * np.sum(R_inv * R_inv, axis=1))
    return beta, sigma, np.asarray(R), std


def _filtered_system(
    regressor: SlotineLiRegressor,
    base: BaseParameters,
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    tau: npt.ArrayLike,
    v: npt.ArrayLike | None,
    cutoff: float,
    trim: float,
    rate: float | None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """`W_b (n·nv, n_base)` and `τ (n·nv,)` of a recording, filtered alike, trimmed, thinned."""
    nv = regressor.nv
    s, keep = filter_samples(t, q, tau, v, nv=nv, cutoff=cutoff, trim=trim, rate=rate)
    dt = float(s.t[1] - s.t[0])
    n_base = base.columns.shape[0]
    W = _stack(regressor, s.q, s.v, s.a)[:, base.columns].reshape(-1, nv * n_base)
    W = lowpass(W, dt, cutoff)[keep].reshape(-1, n_base)
    y = lowpass(s.tau, dt, cutoff)[keep].reshape(-1)
    return W, y, int(keep.size)


def identify(
    robot: Robot,
    t: npt.ArrayLike,
    q: npt.ArrayLike,
    tau: npt.ArrayLike,
    v: npt.ArrayLike | None = None,
    extras: Iterable[str] = EXTRAS,
    method: str = "wls",
    consistent: bool = True,
    *,
    cutoff: float = DEFAULT_CUTOFF,
    trim: float | None = None,
    rate: float | None = 100.0,
    coulomb_epsilon: float = COULOMB_EPSILON,
    prior_weight: float = 1e-3,
) -> Identification:
    """Identify the arm's base parameters (and extras) from a recording.

    Implements eq. (7) as an identification: `Φ(q, q̇, q̇, q̈) θ = τ` stacked over the recording
    (the module's docstring gives the steps).

    Args:
        robot: the nominal model (the URDF's): kinematics, and the prior of the consistent
            projection.
        t: the sample times `(N,)`, one per control period [s].
        q: the measured configurations `(N, nq)` [rad].
        tau: the measured joint torques `(N, nv)` [N·m] (on Franka `tau_J`).
        v: the measured velocities `(N, nv)` [rad/s], or None to differentiate `q`. Give
            only a velocity without lag (a filtered one would shift it against the torque).
        extras: the extra per-joint terms (`"armature"`, `"viscous"`, `"coulomb"`).
        method: `"wls"` (weights per joint from its residual) or `"ls"`.
        consistent: project onto physically consistent parameters (pseudo-inertias positive
            definite, extras ≥ 0).
        cutoff: the zero-phase low-pass's cutoff [Hz].
        trim: time cut at each end of the recording [s] (the filter's start-up; default
            `trim_for(cutoff)`).
        rate: the samples are thinned to this rate [Hz] after filtering (None: all kept).
        coulomb_epsilon: ε of the Coulomb column [rad/s].
        prior_weight: the pull towards the URDF's parameters in the projection (relative).

    Raises:
        ConfigurationError: an unknown method or extra.
        InputError: a recording of the wrong shape, non-finite, not uniformly sampled, too
            short, or that excites fewer parameters than the base parameters.
    """
    if method not in METHODS:
        raise ConfigurationError(f"method must be one of {METHODS}, got {method!r}")
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise ConfigurationError(f"cutoff must be > 0 [Hz], got {cutoff!r}")
    regressor = identification_regressor(robot, extras, coulomb_epsilon)
    base = _base_map(regressor)
    cut = trim_for(cutoff) if trim is None else float(trim)
    W, y, n_kept = _filtered_system(regressor, base, t, q, tau, v, cutoff, cut, rate)
    if W.shape[0] < W.shape[1]:
        raise InputError(
            f"{n_kept} samples give {W.shape[0]} equations for {W.shape[1]} base "
            "parameters: record longer"
        )
    singular = np.linalg.svd(W, compute_uv=False)
    cond = float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf
    if not math.isfinite(cond) or cond > 1e12:
        raise InputError(
            f"the recording does not excite every base parameter (condition number {cond:.3g}): "
            "use an excitation (smc_pin.identification.excitation)"
        )
    beta, sigma, R, std = _weighted_fit(W, y, robot.nv, method == "wls")
    prior = regressor.parameters(robot)
    T = base.projection
    if consistent:
        pi = project_consistent(T, beta, R, prior, robot.n_bodies, prior_weight=prior_weight)
        beta_model = T @ pi
    else:
        pi = prior + np.linalg.pinv(T) @ (beta - T @ prior)
        beta_model = beta
    residual = (y - W @ beta_model).reshape(-1, robot.nv)
    return Identification(
        nominal=robot,
        extras=regressor.extras,
        coulomb_epsilon=regressor.coulomb_epsilon,
        method=method,
        consistent=bool(consistent),
        base=base,
        base_parameters=np.asarray(beta_model),
        standard_parameters=np.asarray(pi),
        std=std,
        noise_std=sigma,
        condition_number=cond,
        residual_rms=np.sqrt(np.mean(residual**2, axis=0)),
        n_samples=n_kept,
        cutoff=float(cutoff),
        _regressor=regressor,
    )
