"""Physical consistency: every body's pseudo-inertia positive definite, the extras ≥ 0.

A body's ten standard parameters `π = [m, m c, I_o]` (`toDynamicParameters`, inertia about the
joint origin) are physical exactly when its 4×4 pseudo-inertia
`J = [[½ tr(I_o) 1 − I_o, m c], [(m c)ᵀ, m]]` is positive definite (Wensing, Kim & Slotine
2017). The log-Cholesky parameters `θ ∈ R¹⁰` of Rucker & Wensing (2022), `J = U Uᵀ` with
`U = e^α [[e^{d₁}, s₁₂, s₁₃, t₁], [0, e^{d₂}, s₂₃, t₂], [0, 0, e^{d₃}, t₃], [0, 0, 0, 1]]`,
reach every positive definite `J` and nothing else: Pinocchio's `pin.LogCholeskyParameters`
maps them to `π` and gives the Jacobian. The consistent estimate is the least squares in `θ`
(and the extras, bounded at 0) of the base-parameter misfit in the data's own metric,
`‖R (T π(θ) − β̂)‖²` (`R` from the QR of the weighted regressor), plus a faint pull towards the
URDF's parameters for the directions the data does not see.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from smc_pin.errors import ConfigurationError

__all__ = [
    "LMI_MARGIN",
    "START_MARGIN",
    "dynamic_from_log_cholesky",
    "have_lmi_solver",
    "is_physically_consistent",
    "log_cholesky_from_dynamic",
    "project_consistent",
    "pseudo_inertia",
]

#: the smallest eigenvalue given to a URDF body's pseudo-inertia for the starting point,
#: relative to its largest (point masses and rods have a singular one)
START_MARGIN = 1e-6


def pseudo_inertia(params: np.ndarray) -> np.ndarray:
    """The pseudo-inertia `J` `(4, 4)` of a body's standard parameters `(10,)`."""
    return np.asarray(pin.PseudoInertia.FromDynamicParameters(np.asarray(params)).toMatrix())


def is_physically_consistent(params: np.ndarray, n_bodies: int, tolerance: float = 0.0) -> bool:
    """Whether `params` is physical: the bodies' pseudo-inertias definite, the rest ≥ 0.

    The first `10·n_bodies` entries give the pseudo-inertias (smallest eigenvalue above
    `tolerance` times the largest); the rest (the extras) must be ≥ 0.
    """
    for k in range(n_bodies):
        eig = np.linalg.eigvalsh(pseudo_inertia(params[10 * k : 10 * k + 10]))
        if not eig[0] > tolerance * max(eig[-1], 0.0):
            return False
    return bool(np.all(params[10 * n_bodies :] >= 0.0))


def log_cholesky_from_dynamic(params: np.ndarray) -> np.ndarray:
    """The log-Cholesky parameters `(10,)` of a body's standard parameters `(10,)`.

    A positive semi-definite pseudo-inertia (a point mass) is first made definite by adding
    `START_MARGIN` of its largest eigenvalue.
    """
    J = pseudo_inertia(params)
    eig = np.linalg.eigvalsh(J)
    floor = START_MARGIN * max(float(eig[-1]), 1e-12)
    if eig[0] < floor:
        J = J + (floor - min(float(eig[0]), 0.0)) * np.eye(4)
    flip = np.eye(4)[::-1]
    U = flip @ np.linalg.cholesky(flip @ J @ flip) @ flip  # upper triangular, J = U Uᵀ
    alpha = float(np.log(U[3, 3]))
    U = U / U[3, 3]
    d = np.log(np.diag(U)[:3])
    return np.array([alpha, d[0], d[1], d[2], U[0, 1], U[1, 2], U[0, 2], U[0, 3], U[1, 3], U[2, 3]])


def dynamic_from_log_cholesky(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A body's standard parameters `(10,)` and their Jacobian `(10, 10)` in `θ`."""
    lc = pin.LogCholeskyParameters(np.asarray(theta, dtype=float))
    return np.asarray(lc.toDynamicParameters()), np.asarray(lc.calculateJacobian())


def _project_log_cholesky(
    projection: np.ndarray,
    beta: np.ndarray,
    R: np.ndarray,
    prior: np.ndarray,
    n_bodies: int,
    weight: np.ndarray,
    max_iterations: int = 400,
) -> np.ndarray:
    """`project_consistent` by Levenberg–Marquardt in the log-Cholesky parameters.

    From the least-norm standard vector of `β̂`, each body's pseudo-inertia lifted to
    definite; the extras as squares.
    """
    from scipy.optimize import least_squares

    n_inertial = 10 * n_bodies
    n_std = projection.shape[1]
    RT = R @ projection
    start = prior + np.linalg.lstsq(projection, beta - projection @ prior, rcond=None)[0]
    x0 = np.concatenate(
        [
            *(log_cholesky_from_dynamic(start[10 * k : 10 * k + 10]) for k in range(n_bodies)),
            np.sqrt(np.maximum(start[n_inertial:], 1e-6)),
        ]
    )

    def standard(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pi = np.empty(n_std)
        jac = np.zeros((n_std, n_std))
        for k in range(n_bodies):
            block = slice(10 * k, 10 * k + 10)
            pi[block], jac[block, block] = dynamic_from_log_cholesky(x[block])
        extra = x[n_inertial:]
        pi[n_inertial:] = extra * extra
        jac[n_inertial:, n_inertial:] = np.diag(2.0 * extra)
        return pi, jac

    def fun(x: np.ndarray) -> np.ndarray:
        pi = standard(x)[0]
        return np.concatenate([R @ (projection @ pi - beta), weight * (pi - prior)])

    def jac(x: np.ndarray) -> np.ndarray:
        dpi = standard(x)[1]
        return np.vstack([RT @ dpi, weight[:, None] * dpi])

    fit = least_squares(
        fun, x0, jac=jac, method="lm", x_scale="jac", ftol=1e-15, xtol=1e-15, gtol=1e-15,
        max_nfev=max_iterations,
    )  # fmt: skip
    return standard(fit.x)[0]


#: the smallest eigenvalue the LMI keeps in each pseudo-inertia, relative to the prior's largest
LMI_MARGIN = 1e-7


def have_lmi_solver() -> bool:
    """Whether cvxpy and Clarabel are installed (the extra `smc-pin[identification]`)."""
    try:
        import clarabel  # noqa: F401
        import cvxpy  # noqa: F401
    except ImportError:
        return False
    return True


def _pseudo_inertia_expression(p: Any) -> Any:
    """The pseudo-inertia of a body's parameters `p` (a cvxpy (10,) expression), affine."""
    import importlib

    cp: Any = importlib.import_module("cvxpy")

    m, h = p[0], p[1:4]
    ixx, ixy, iyy, ixz, iyz, izz = p[4], p[5], p[6], p[7], p[8], p[9]
    half_trace = 0.5 * (ixx + iyy + izz)
    sigma = cp.bmat(
        [
            [half_trace - ixx, -ixy, -ixz],
            [-ixy, half_trace - iyy, -iyz],
            [-ixz, -iyz, half_trace - izz],
        ]
    )
    return cp.bmat(
        [
            [sigma, cp.reshape(h, (3, 1), order="F")],
            [cp.reshape(h, (1, 3), order="F"), cp.reshape(m, (1, 1), order="F")],
        ]
    )


def _project_lmi(
    projection: np.ndarray,
    beta: np.ndarray,
    R: np.ndarray,
    prior: np.ndarray,
    n_bodies: int,
    weight: np.ndarray,
) -> np.ndarray:
    """The convex problem of `project_consistent` as an LMI (cvxpy, Clarabel)."""
    import importlib

    cp: Any = importlib.import_module("cvxpy")

    n_inertial = 10 * n_bodies
    n_std = projection.shape[1]
    # π = T⁺ (β̂ + R⁻¹ u) + N z: the data term is ‖u‖², perfectly conditioned
    pinv = np.linalg.pinv(projection)
    _, sv, vt = np.linalg.svd(projection)
    null = vt[int(np.count_nonzero(sv > 1e-10 * sv[0])) :].T
    weakest = float(np.linalg.svd(R, compute_uv=False)[-1])
    R_inv = np.linalg.inv(R / weakest)  # norm 1: the solver's variables stay of one size
    weight = weight / weakest
    u = cp.Variable(projection.shape[0])
    z = cp.Variable(null.shape[1])
    offset = pinv @ beta
    pi = offset + (pinv @ R_inv) @ u + null @ z
    constraints = []
    for k in range(n_bodies):
        block = prior[10 * k : 10 * k + 10]
        floor = LMI_MARGIN * max(float(np.max(np.linalg.eigvalsh(pseudo_inertia(block)))), 1e-9)
        J = _pseudo_inertia_expression(pi[10 * k : 10 * k + 10])
        constraints.append(0.5 * (J + J.T) >> floor * np.eye(4))
    if n_std > n_inertial:
        constraints.append(pi[n_inertial:] >= 0)
    objective = cp.sum_squares(u) + cp.sum_squares(cp.multiply(weight, pi - prior))
    problem = cp.Problem(cp.Minimize(objective), constraints)
    problem.solve(solver=cp.CLARABEL)
    if u.value is None or z.value is None:
        raise RuntimeError(f"the LMI solver failed: {problem.status}")
    return np.asarray(offset + pinv @ R_inv @ u.value + null @ z.value, dtype=float)


def project_consistent(
    projection: np.ndarray,
    beta: np.ndarray,
    R: np.ndarray,
    prior: np.ndarray,
    n_bodies: int,
    *,
    prior_weight: float = 1e-3,
    solver: str = "auto",
) -> np.ndarray:
    """The physically consistent standard parameters closest to `β̂` in the data's metric.

    Minimises `‖R (T π − β̂)‖² + w ‖π − π₀‖²` over `π` with every body's pseudo-inertia
    positive definite and the entries past `10·n_bodies` (the armature and friction) ≥ 0;
    `w` is `prior_weight` times the smallest eigenvalue of `RᵀR`: weaker than the data in
    every direction it determines, it settles only what the data leaves open. The problem is
    convex:

    - `solver="lmi"`: the pseudo-inertias as linear matrix inequalities (Wensing et al. 2017),
      solved by Clarabel through cvxpy (`smc-pin[identification]`);
    - `solver="log-cholesky"`: Levenberg–Marquardt in Pinocchio's log-Cholesky parameters
      (no extra dependency; slower to converge when a body's optimum is near singular);
    - `"auto"`: the LMI when cvxpy is installed, else log-Cholesky.

    Args:
        projection: `T (n_base, n_standard)`, `β = T π`.
        beta: the unconstrained estimate `β̂ (n_base,)`.
        R: `(n_base, n_base)` with `RᵀR` the information matrix of `β̂`.
        prior: `π₀ (n_standard,)`, the URDF's.
        n_bodies: the number of bodies (the first `10·n_bodies` entries are inertial).
        prior_weight: see above.
        solver: `"auto"`, `"lmi"` or `"log-cholesky"`.

    Returns:
        `π (n_standard,)`.

    Raises:
        ConfigurationError: an unknown solver, or `"lmi"` without cvxpy.
    """
    if solver not in ("auto", "lmi", "log-cholesky"):
        raise ConfigurationError(f"solver must be 'auto', 'lmi' or 'log-cholesky', got {solver!r}")
    lmi = solver == "lmi" or (solver == "auto" and have_lmi_solver())
    if solver == "lmi" and not have_lmi_solver():
        raise ConfigurationError(
            "the LMI needs cvxpy and clarabel: pip install 'smc-pin[identification]'"
        )
    weakest = float(np.linalg.svd(R, compute_uv=False)[-1])
    weight = np.full(projection.shape[1], np.sqrt(prior_weight) * weakest)
    if lmi:
        try:
            return _project_lmi(projection, beta, R, prior, n_bodies, weight)
        except RuntimeError:
            if solver == "lmi":
                raise
    return _project_log_cholesky(projection, beta, R, prior, n_bodies, weight)
