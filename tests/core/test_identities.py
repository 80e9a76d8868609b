# SPDX-License-Identifier: Apache-2.0
"""Each identity of docs/theory.md, checked against Pinocchio and physics.

Every test runs over ``N_CONFIGS`` states from a fixed seed for each robot and base, on the
compiled tick and on the NumPy reference (``core_kind``). The reference is always Pinocchio
(centerOfMass, jacobianCenterOfMass, getFrameVelocity, computeCentroidalMomentum, crba,
finite differences through pin.integrate), never the core's own formulas re-derived.
"""

import numpy as np
import pinocchio as pin
import pytest
from core_cases import CORES, NO_FREEZE, along, rel_err, robot, states, ticks

# Round-off tolerance for quantities computed by a few products of O(1)-conditioned
# 13 x 13 matrices: ~100 ulps of the entries' magnitude.
ROUND_OFF = 1e-12


def _pin_state(name, base, q, v):
    model = robot(name, base).model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    pin.centerOfMass(model, data, q, v)
    return model, data


def _each(name, base, core_kind):
    for (q, v), tick in zip(states(name, base), ticks(name, base, core_kind)):
        yield q, v, tick, *_pin_state(name, base, q, v)


def test_v_c_equals_pinocchio_com_velocity(case, core_kind):
    for q, v, tick, model, data in _each(*case, core_kind):
        assert rel_err(tick.v_c, data.vcom[0]) < ROUND_OFF
        assert tick.mass == pytest.approx(pin.computeTotalMass(model), rel=1e-14)


def test_jacobian_center_of_mass_is_r_wb_times_e_minus_p_bc_x_jbar_v(case, core_kind):
    for q, v, tick, model, data in _each(*case, core_kind):
        r_wb = data.oMi[1].rotation
        p_bc = r_wb.T @ (data.com[0] - data.oMi[1].translation)
        assert rel_err(tick.p_bc, p_bc) < ROUND_OFF
        expected = r_wb @ np.hstack((np.eye(3), -pin.skew(tick.p_bc), tick.jbar_v))
        assert rel_err(expected, pin.jacobianCenterOfMass(model, data, q)) < ROUND_OFF


def _g_matrices(model, data, robot_desc):
    """G_vc (6x3) and G_wb (6x3) from Pinocchio placements."""
    o_e = data.oMf[robot_desc.ee_frame_id]
    r_ec = o_e.rotation.T
    r_eb = r_ec @ data.oMi[1].rotation
    p_ec = r_ec @ (data.com[0] - o_e.translation)
    g_vc = np.vstack((r_ec, np.zeros((3, 3))))
    g_wb = np.vstack((pin.skew(p_ec) @ r_eb, r_eb))
    return g_vc, g_wb, r_eb


def test_nu_e_decomposition(case, core_kind):
    desc = robot(*case)
    for q, v, tick, model, data in _each(*case, core_kind):
        nu_e = pin.getFrameVelocity(model, data, desc.ee_frame_id, pin.LOCAL).vector
        g_vc, g_wb, r_eb = _g_matrices(model, data, desc)
        w_b, qdot = v[3:6], v[6:]
        assert rel_err(g_vc @ data.vcom[0] + g_wb @ w_b + tick.j_oplus @ qdot, nu_e) < ROUND_OFF
        assert rel_err(tick.nu_e_oplus, nu_e - g_vc @ data.vcom[0]) < ROUND_OFF
        j_nue = pin.computeFrameJacobian(model, data, q, desc.ee_frame_id, pin.LOCAL)[:, 6:]
        j_oplus = j_nue - np.vstack((r_eb, np.zeros((3, 3)))) @ tick.jbar_v
        assert rel_err(tick.j_oplus, j_oplus) < ROUND_OFF


def test_ee_pose_relative_to_com_is_pinocchio_placement_minus_com(case, core_kind):
    desc = robot(*case)
    for q, v, tick, model, data in _each(*case, core_kind):
        o_e = data.oMf[desc.ee_frame_id]
        assert rel_err(tick.ee_position_com, o_e.translation - data.com[0]) < ROUND_OFF
        assert rel_err(tick.ee_rotation, o_e.rotation) < ROUND_OFF


def test_linear_nu_e_oplus_is_ee_velocity_relative_to_com_in_ee_axes(case, core_kind):
    # Central difference of p_e - p_c along v through pin.integrate: error O(h^2) ~ 1e-10
    # relative for h = 1e-5 against round-off ~1e-16 / h ~ 1e-11; 1e-7 leaves margin for
    # curvature at the random states.
    h = 1e-5
    desc = robot(*case)
    for q, v, tick, model, data in _each(*case, core_kind):
        ends = []
        for sign in (1.0, -1.0):
            _, moved = _pin_state(*case, pin.integrate(model, q, sign * h * v), v)
            ends.append(moved.oMf[desc.ee_frame_id].translation - moved.com[0])
        rate = (ends[0] - ends[1]) / (2.0 * h)
        assert rel_err(tick.nu_e_oplus[:3], tick.ee_rotation.T @ rate) < 1e-7


def test_gamma_maps_v_to_v_c_w_b_nu_e_oplus(case, core_kind):
    desc = robot(*case)
    rng = np.random.default_rng(7)
    for q, _, tick, model, data in _each(*case, core_kind):
        v = rng.standard_normal(model.nv)
        _, data = _pin_state(*case, q, v)
        nu_e = pin.getFrameVelocity(model, data, desc.ee_frame_id, pin.LOCAL).vector
        g_vc = _g_matrices(model, data, desc)[0]
        expected = np.concatenate((data.vcom[0], v[3:6], nu_e - g_vc @ data.vcom[0]))
        assert rel_err(tick.gamma @ v, expected) < ROUND_OFF


def test_gamma_k_hat_is_zero(redundant_case, core_kind):
    """The self-motion moves neither the CoM, the base attitude nor the end effector."""
    desc = robot(*redundant_case)
    for q, _, tick, model, data in _each(*redundant_case, core_kind):
        k = tick.k_hat
        _, data = _pin_state(*redundant_case, q, k)
        nu_e = pin.getFrameVelocity(model, data, desc.ee_frame_id, pin.LOCAL).vector
        assert np.linalg.norm(tick.n_hat) == pytest.approx(1.0, abs=1e-14)
        assert np.max(np.abs(data.vcom[0])) < ROUND_OFF
        assert np.max(np.abs(nu_e)) < ROUND_OFF
        assert np.all(k[3:6] == 0.0)


def test_z_a_transpose_k_hat_is_one(redundant_case, core_kind):
    for q, _, tick, model, data in _each(*redundant_case, core_kind):
        assert tick.z_a @ tick.k_hat == pytest.approx(1.0, abs=ROUND_OFF)
        mass = pin.crba(model, data, q)
        assert rel_err(tick.z_a[3:], (mass @ tick.k_hat / (tick.k_hat @ mass @ tick.k_hat))[3:]) \
            < ROUND_OFF


def test_z_a_linear_part_is_zero_k_hat_carries_no_linear_momentum(redundant_case, core_kind):
    for q, _, tick, model, data in _each(*redundant_case, core_kind):
        momentum = pin.computeCentroidalMomentum(model, data, q, tick.k_hat)
        assert np.max(np.abs(momentum.linear)) < ROUND_OFF * tick.mass
        assert np.all(tick.z_a[:3] == 0.0)


def test_z_a_transpose_x_is_zero_on_task_motions(redundant_case, core_kind):
    rng = np.random.default_rng(11)
    for q, _, tick, model, data in _each(*redundant_case, core_kind):
        mass, k = pin.crba(model, data, q), tick.k_hat
        x = rng.standard_normal(model.nv)
        x -= k * (k @ mass @ x) / (k @ mass @ k)  # M-orthogonal to the self-motion
        assert abs(tick.z_a @ x) < ROUND_OFF * np.max(np.abs(x)) * np.max(np.abs(tick.z_a))


def test_gamma_ext_inverse_is_gamma_plus_m_and_k_hat(redundant_case, core_kind):
    # Conditioning: Gamma M^-1 Gamma^T has condition ~ (sigma_max / sigma_G)^2 <= ~1e6 over
    # the samples, so the reference itself carries ~1e-10 relative error.
    for q, _, tick, model, data in _each(*redundant_case, core_kind):
        m_inv = np.linalg.inv(pin.crba(model, data, q))
        g = tick.gamma
        g_plus_m = m_inv @ g.T @ np.linalg.inv(g @ m_inv @ g.T)
        assert rel_err(tick.gamma_ext_inv[:, :12], g_plus_m) < 1e-9
        assert rel_err(tick.gamma_ext_inv[:, 12], tick.k_hat) < 1e-9
        r_wb = data.oMi[1].rotation
        com_columns = np.vstack((r_wb.T, np.zeros((model.nv - 3, 3))))
        assert rel_err(tick.gamma_ext_inv[:, :3], com_columns) < 1e-9
        assert rel_err(tick.gamma_ext @ tick.gamma_ext_inv, np.eye(model.nv)) < 1e-9


def test_m_hat_is_blockdiag_m_e_m_breve_mu_k(case, core_kind):
    for q, _, tick, model, data in _each(*case, core_kind):
        mass = pin.crba(model, data, q)
        inv = np.linalg.inv(tick.gamma_ext)
        m_hat = inv.T @ mass @ inv
        # Two products with an inverse of condition kappa: error ~ eps kappa^2 (kappa reaches
        # ~1e4 for the ur5's near-singular samples), never below 1e-9.
        tol = max(1e-9, 1e-14 * tick.kappa ** 2)
        assert rel_err(tick.m_hat, m_hat) < tol
        scale = np.max(np.abs(m_hat))
        assert rel_err(m_hat[:3, :3], pin.computeTotalMass(model) * np.eye(3)) < tol
        assert np.max(np.abs(m_hat[:3, 3:])) < tol * scale
        if model.nv == 13:
            assert np.max(np.abs(m_hat[3:12, 12])) < tol * scale
            assert tick.mu_k == pytest.approx(tick.k_hat @ mass @ tick.k_hat, rel=tol)
        assert tick.decoupling_residual < tol
        g_r = tick.gamma[3:12]
        m_breve = np.linalg.inv(g_r @ np.linalg.inv(mass) @ g_r.T)
        assert rel_err(tick.m_breve, m_breve) < tol


N_FD = 200


def _stencils(name, base, h, core_kind, count=N_FD):
    """Ticks at q + s v h, s = -2, -1, 0, 1, 2, in that order on one core of ``core_kind``
    (n_hat continuous)."""
    desc = robot(name, base)
    core = CORES[core_kind](desc, **NO_FREEZE)
    for q, v in states(name, base)[:count]:
        core.reset()
        yield [core.step(along(desc.model, q, v, s * h), v) for s in (-2.0, -1.0, 0.0, 1.0, 2.0)]


def _derivative(ticks_, field, h):
    """Fourth-order central difference of a Tick field along the motion."""
    f = [getattr(t, field) for t in ticks_]
    return (f[0] - 8.0 * f[1] + 8.0 * f[3] - f[4]) / (12.0 * h)


# Fourth-order central differences with h = 1e-4: truncation ~ h^4 |f^(5)| / 30 and round-off
# ~ eps |f| / h ~ 1e-12 relative. The ruler's derivatives grow like powers of 1/sigma near a
# singularity (the samples reach sigma_min(J_oplus) ~ 1e-3), so theory.md's 1e-8
# applies away from singularities (sigma_min(J_oplus) >= 0.02) and 1e-6 over all samples.
FD_STEP = 1e-4


def _fd_tolerance(tick):
    return 1e-8 if tick.sigma_min_j >= 0.02 else 1e-6


# A stencil spans 4 h |v| ~ 1e-3 in configuration: samples closer than that to a singularity
# (sigma_min(J_oplus) < 1e-3; a few of the ur5's) say nothing about the derivative.
NEAR_SINGULAR = 1e-3


def test_gamma_ext_dot_matches_central_difference(case, core_kind):
    for st in _stencils(*case, FD_STEP, core_kind):
        if min(t.sigma_min_j for t in st) < NEAR_SINGULAR:
            continue
        err = rel_err(st[2].gamma_ext_dot, _derivative(st, 'gamma_ext', FD_STEP))
        assert err < _fd_tolerance(st[2]), err


def test_m_hat_dot_equals_c_hat_plus_c_hat_transpose(case, core_kind):
    for st in _stencils(*case, FD_STEP, core_kind):
        tick = st[2]
        if min(t.sigma_min_j for t in st) < NEAR_SINGULAR:
            continue
        err = rel_err(tick.c_hat + tick.c_hat.T, _derivative(st, 'm_hat', FD_STEP))
        assert err < _fd_tolerance(tick), err


def test_passivity_test_catches_a_constant_ruler(redundant_case, core_kind):
    """Without z_a_dot the identity above fails by far more than its tolerance."""
    errors = []
    for st in _stencils(*redundant_case, FD_STEP, core_kind, count=20):
        tick = st[2]
        g_dot = tick.gamma_ext_dot.copy()
        g_dot[12] = 0.0
        inv = tick.gamma_ext_inv
        c_bad = inv.T @ (tick.c - tick.m @ inv @ g_dot) @ inv
        errors.append(rel_err(c_bad + c_bad.T, _derivative(st, 'm_hat', FD_STEP)))
    print(f'passivity error with a constant ruler: median {np.median(errors):.2%}')
    assert np.median(errors) > 100 * 1e-6


def test_c_hat_com_row_and_column_vanish(case, core_kind):
    for q, v, tick, model, data in _each(*case, core_kind):
        scale = max(np.max(np.abs(tick.c_hat)), 1e-300)
        # Round-off of congruences with condition <= ~1e3.
        assert np.max(np.abs(tick.c_hat[:3])) < 1e-9 * scale
        assert np.max(np.abs(tick.c_hat[:, :3])) < 1e-9 * scale
        assert np.max(np.abs(tick.c_c)) < 1e-9 * scale


def test_c_hat_reproduces_rnea_in_reduced_coordinates(case, core_kind):
    """C_hat nu = Gamma_ext^-T (C v - M Gamma_ext^-1 Gamma_ext_dot v), C from Pinocchio."""
    for q, v, tick, model, data in _each(*case, core_kind):
        c_v = pin.rnea(model, data, q, v, np.zeros(model.nv))  # C v (no gravity: orbit)
        model_g = model.gravity.copy()
        assert np.allclose(model_g.linear, [0, 0, -9.81])
        c_v -= pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
        inv = tick.gamma_ext_inv
        mass = pin.crba(model, data, q)
        expected = inv.T @ (c_v - mass @ inv @ (tick.gamma_ext_dot @ v))
        assert rel_err(tick.c_hat @ (tick.gamma_ext @ v), expected) < 1e-9
