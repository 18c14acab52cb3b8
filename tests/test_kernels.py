"""The compiled kernels against independent references: Pinocchio, numpy's LAPACK, closed forms.

The controllers' behaviour is tested through their public steps elsewhere; these tests pin
down the pieces that replaced library calls (`pin.log3`, `np.linalg.svd`, `np.linalg.cholesky`,
the simulator's RK4) so that a regression points at the kernel that caused it.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import ConfigurationError
from smc_pin.controllers import (
    BoundEstimationLaw,
    LawGains,
    LawOptions,
    LayerSpec,
    TaskOptions,
)
from smc_pin.controllers.task_space import _damped_inverse, log3, svd_work
from smc_pin.plants import PinocchioPlant
from smc_pin.simulation import Friction

from .conftest import cached_robot


def _rotation(rng, theta):
    axis = rng.standard_normal(3)
    return pin.exp3(theta * axis / np.linalg.norm(axis))


@pytest.mark.parametrize("kind", ["random", "small", "near_pi", "pi", "zero"])
def test_log3_matches_pinocchio(kind):
    rng = np.random.default_rng(11)
    out = np.empty(3)
    for _ in range(300):
        theta = {
            "random": rng.uniform(0.0, math.pi),
            "small": 10.0 ** rng.uniform(-12, -2),
            "near_pi": math.pi - 10.0 ** rng.uniform(-10, -2),
            "pi": math.pi,
            "zero": 0.0,
        }[kind]
        R = _rotation(rng, theta)
        log3(np.ascontiguousarray(R), out)
        ref = np.asarray(pin.log3(R))
        # at θ = π both ±θ·axis are logarithms; elsewhere the log is unique
        err = np.abs(out - ref).max()
        if kind in ("near_pi", "pi"):
            err = min(err, np.abs(out + ref).max())
        assert err < 1e-9
        np.testing.assert_allclose(pin.exp3(out), R, atol=1e-12)


def _reference_inverse(J, eps, lam):
    u, sv, vt = np.linalg.svd(J, full_matrices=False)
    damping_sq = lam**2 * (1.0 - (sv[-1] / eps) ** 2) if sv[-1] < eps else 0.0
    return (vt.T * (sv / (sv**2 + damping_sq))) @ u.T, np.eye(J.shape[1]) - vt.T @ vt, sv[-1]


@pytest.mark.parametrize("shape", [(6, 7), (3, 7), (6, 6), (2, 2), (3, 2), (6, 5)])
def test_damped_inverse_matches_numpy_svd(shape):
    rng = np.random.default_rng(12)
    k, nv = shape
    pinv, null, work = np.zeros((nv, k)), np.zeros((nv, nv)), svd_work(k, nv)
    for scale in (1.0, 0.02, 0.004):  # undamped, and σ_min inside the damping band
        J = rng.standard_normal(shape)
        u, sv, vt = np.linalg.svd(J, full_matrices=False)
        sv[-1] = scale * sv[-1] if scale < 1.0 else sv[-1]
        J = (u * sv) @ vt
        ref_pinv, ref_null, ref_sigma = _reference_inverse(J, 0.05, 0.03)
        sigma, damping = _damped_inverse(J, 0.05, 0.03, pinv, null, work)
        assert sigma == pytest.approx(ref_sigma, rel=1e-12)
        assert (damping > 0.0) == (ref_sigma < 0.05)
        np.testing.assert_allclose(pinv, ref_pinv, atol=1e-12 * np.abs(ref_pinv).max())
        if nv > k:
            np.testing.assert_allclose(null, ref_null, atol=1e-12)


def test_damped_inverse_at_an_exact_singularity():
    rng = np.random.default_rng(13)
    J = rng.standard_normal((6, 7))
    J[5] = J[0]  # two equal rows: rank 5
    pinv, null, work = np.zeros((7, 6)), np.zeros((7, 7)), svd_work(6, 7)
    sigma, damping = _damped_inverse(J, 0.02, 0.02, pinv, null, work)
    assert sigma < 1e-14  # full relative accuracy: not the 1e-8 of eigenvalues of J Jᵀ
    assert damping == pytest.approx(0.02, rel=1e-12)
    ref_pinv, _, _ = _reference_inverse(J, 0.02, 0.02)
    np.testing.assert_allclose(pinv, ref_pinv, atol=1e-12)
    # N is still an orthogonal projector onto a subspace of the null space of J
    np.testing.assert_allclose(null @ null, null, atol=1e-12)
    np.testing.assert_allclose(null, null.T, atol=1e-14)
    np.testing.assert_allclose(J @ null, 0.0, atol=1e-12)
    assert np.trace(null) == pytest.approx(1.0, abs=1e-9)  # nv − k of the reduced SVD


def _spd(rng, n):
    a = rng.standard_normal((n, n))
    return a @ a.T + n * np.eye(n)


def test_inertia_scaled_gains_are_cholesky_products():
    rng = np.random.default_rng(14)
    n, m = 4, 6
    K = _spd(rng, n)
    law = BoundEstimationLaw(n, m, LawGains(K, 1.0, 0.1), LawOptions(inertia_scaled=True))
    M = _spd(rng, n)
    upper = np.triu(M) + np.tril(np.full((n, n), 123.0), -1)  # what crba fills, and garbage
    law.set_inertia(upper)
    L = np.linalg.cholesky(M)
    np.testing.assert_allclose(law.Kd, L @ K @ L.T, rtol=1e-12)
    before = law.Kd.copy()
    with pytest.raises(ConfigurationError, match="positive definite"):
        law.set_inertia(-M)
    np.testing.assert_array_equal(law.Kd, before)  # nothing changed


def test_layer_widening_with_inertia_scaled_by_hand():
    rng = np.random.default_rng(15)
    n, m = 3, 5
    phi, bandwidth = np.array([0.1, 0.2, 0.05]), 50.0
    eta0 = rng.uniform(1.0, 5.0, m)
    law = BoundEstimationLaw(
        n,
        m,
        LawGains(2.0, 1.0, eta0, boundary_layer=LayerSpec(phi, bandwidth)),
        LawOptions(inertia_scaled=True),
    )
    Phi = rng.standard_normal((n, m))
    M = _spd(rng, n) * 0.01
    s = np.array([0.3, -0.01, 0.02])
    tau = law.torque(Phi, s, 1e-3, np.empty(n), np.triu(M))
    # by hand: ε = Σ φ_j abs(Φ_j), widened until ‖L⁻¹ Φ diag(η̂/ε) Φᵀ L⁻ᵀ‖_F ≤ bandwidth
    eps = phi @ np.abs(Phi)
    L_inv = np.linalg.inv(np.linalg.cholesky(M))
    W = L_inv @ Phi
    total = np.linalg.norm(W @ np.diag(eta0 / eps) @ W.T)
    assert total > bandwidth  # the case widens
    eps = eps * total / bandwidth
    s_phi = s - phi * np.clip(s / phi, -1.0, 1.0)
    y = Phi.T @ s
    expected = Phi @ (-eta0 * np.clip(y / eps, -1.0, 1.0)) - 2.0 * M @ s_phi
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("friction", [None, Friction(viscous=0.7, coulomb=0.3)])
def test_rk4_step_matches_a_plain_rk4(friction):
    robot = cached_robot("ur5")
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(16)
    q, v, u = robot.home(), rng.standard_normal(robot.nv), rng.standard_normal(robot.nv)
    h = 1e-3
    visc, coul = (0.0, 0.0) if friction is None else (0.7, 0.3)

    def f(qq, vv):
        return pin.aba(model, data, qq, vv, u - visc * vv - coul * np.sign(vv))

    a1 = f(q, v)
    a2 = f(q + 0.5 * h * v, v + 0.5 * h * a1)
    a3 = f(q + 0.5 * h * (v + 0.5 * h * a1), v + 0.5 * h * a2)
    a4 = f(q + h * (v + 0.5 * h * a2), v + h * a3)
    v2, v3, v4 = v + 0.5 * h * a1, v + 0.5 * h * a2, v + h * a3
    q_ref = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
    v_ref = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    q_next, v_next = PinocchioPlant(robot, friction=friction).rk4(0.0, q, v, u, h)
    np.testing.assert_allclose(q_next, q_ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(v_next, v_ref, rtol=1e-13, atol=1e-12)


def test_single_joint_arm_runs_joint_and_cartesian_steps():
    """nv = 1: Pinocchio's bindings return the regressor and J as vectors; the kernels need
    matrices (a fuzzed URDF found this)."""
    from smc_pin import CartesianSMC, JointSMC, SlotineLiRegressor
    from smc_pin.benchmarks import serial_chain

    robot = serial_chain(1)
    model, data = robot.model, robot.model.createData()
    reg = SlotineLiRegressor(robot)
    q, v, v_r, a_r = np.array([0.3]), np.array([0.7]), np.array([-0.2]), np.array([1.1])
    M = pin.crba(model, data, q)
    C = pin.computeCoriolisMatrix(model, data, q, v)
    g = pin.computeGeneralizedGravity(model, data, q)
    np.testing.assert_allclose(reg(q, v, v_r, a_r) @ reg.parameters(), M @ a_r + C @ v_r + g)
    ctrl = JointSMC(reg, 5.0, 5.0, 0.1, 0.1, boundary_layer=0.05)
    assert np.all(np.isfinite(ctrl.step(q, v, q + 0.1, v, a_r, 1e-3)))
    cart = CartesianSMC(reg, "tool", "position", Lambda=5.0, gains=LawGains(5.0, 0.1, 0.1),
                        task=TaskOptions(axes=(0,)))  # fmt: skip
    tau = cart.step(q, v, np.array([0.05]), np.zeros(1), np.zeros(1), 1e-3)
    assert tau.shape == (1,) and np.all(np.isfinite(tau)) and np.isfinite(cart.sigma_min)
