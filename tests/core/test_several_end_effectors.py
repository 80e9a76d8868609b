# SPDX-License-Identifier: Apache-2.0
"""The general core, m >= 1 end effectors and redundancy r = n - 6 m >= 0, against Pinocchio,
physics and finite differences through pin.integrate (docs/theory.md §Several end effectors).

Models (100 kg bus, inertia diag(10, 10, 10)): ur5 (m 1, r 0), panda (1, 1), tiago with its
torso lift (1, 2), baxter (2, 2), tiago_pro (2, 3), talos with both hands (2, 16) and with
hands and soles (4, 4); for the square case r = 0 also baxter (2, 0) and talos (4, 0) with
joints locked. Each is built once per module; a few random states each, with sigma_G >= 1e-3
(joints uniform within their limits, random base pose and twist). Every identity runs on
the compiled tick and on the NumPy reference (CORES): both against the same physics.

Tolerances. ROUND_OFF (1e-11) for products of a few well-conditioned matrices (measured
worst 4e-15). RULER (1e-8) for what goes through mu_K^-1 or the LU inverse of Gamma_ext:
their round-off is eps times cond(mu_K) (up to about 2e3 on these models) times
cond(Gamma_ext) (kappa, up to about 1e3 at sigma_G >= 1e-3), about 1e-10 at worst (1e-13 to
5e-12 measured). FD (1e-6) for Richardson central differences along q (+) v t with
h = min(1e-4, 0.01 sigma_G / max(1, |v|)): truncation falls like h^4 and M_hat ~ 1/sigma^2,
so this h keeps it below 1e-8; the round-off of a difference is eps |f| / h, about 1e-11 /
sigma_G, below 1e-7 at these states (measured worst 3e-9).
"""

import functools

import numpy as np
import pinocchio as pin
import pytest
from core_cases import BUS, CORES, sample_states

from ffm_dynamics.core import DynamicsCore, ParameterError, RobotConfigError, Tier, load_robot
from ffm_dynamics.core.reference import ReferenceCore, align_basis, polar
from ffm_dynamics.core.robot import ROBOTS, example_urdf

ROUND_OFF = 1e-11
RULER = 1e-8
FD = 1e-6
NO_FREEZE = {'sigma_c2': 0.02, 'sigma_c3': 0.0, 'lambda_j': 0.01}
TIAGO_LOCKED = ('head_1_joint', 'head_2_joint', 'wheel_left_joint', 'wheel_right_joint')
TALOS_FOUR = ('gripper_left_base_link', 'gripper_right_base_link', 'left_sole_link',
              'right_sole_link')
MODELS = {
    'ur5': lambda: load_robot('ur5', **BUS),
    'panda': lambda: load_robot('panda', **BUS),
    'tiago': lambda: load_robot(
        urdf_path=example_urdf('panda').parents[2] / 'tiago_description/robots/tiago_no_hand.urdf',
        ee_frames=['arm_tool_link'], locked_joints=TIAGO_LOCKED, **BUS),
    'baxter': lambda: load_robot('baxter', **BUS),
    'tiago_pro': lambda: load_robot('tiago_pro', **BUS),
    'talos': lambda: load_robot('talos', **BUS),
    'talos4': lambda: load_robot('talos', ee_frames=TALOS_FOUR, **BUS),
}
COUNTS = {'ur5': (1, 0), 'panda': (1, 1), 'tiago': (1, 2), 'baxter': (2, 2),
          'tiago_pro': (2, 3), 'talos': (2, 16), 'talos4': (4, 4)}
SAMPLES = 3


@functools.cache
def _robot(name):
    """The robot of MODELS (cached: loading parses the URDF and reduces the model)."""
    return MODELS[name]()


def _rel(a, b):
    """max-abs error / max(1, max-abs reference)."""
    b = np.asarray(b, dtype=float)
    return float(np.max(np.abs(np.asarray(a) - b), initial=0.0)
                 / max(1.0, np.max(np.abs(b), initial=0.0)))


@pytest.fixture(scope='module', params=[(name, core) for name in MODELS for core in CORES],
                ids='-'.join)
def model_case(request):
    """(name, robot, [(q, v, tick)], core class) with the tick of a fresh core (compiled or
    reference), sigma_G >= 1e-3."""
    name, kind = request.param
    robot = _robot(name)
    assert (robot.m, robot.r) == COUNTS[name]
    core = CORES[kind](robot, **NO_FREEZE)
    out = []
    for q, v in sample_states(robot.model, 8 * SAMPLES, 20190401):
        core.reset()
        tick = core.step(q, v)
        if tick.sigma_g >= 1e-3:
            out.append((q, v, tick))
        if len(out) == SAMPLES:
            break
    return name, robot, out, CORES[kind]


def _data(robot, q, v):
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    pin.centerOfMass(model, data, q, v)
    return data


def test_gamma_maps_v_to_com_base_rate_and_each_ee_about_the_com(model_case):
    _, robot, cases, _ = model_case
    for q, v, tick in cases:
        data = _data(robot, q, v)
        expected = [data.vcom[0], v[3:6]]
        for i, fid in enumerate(robot.ee_frame_ids):
            nu_e = pin.getFrameVelocity(robot.model, data, fid, pin.LOCAL).vector
            r_ec = data.oMf[fid].rotation.T
            expected.append(nu_e - np.r_[r_ec @ data.vcom[0], np.zeros(3)])
            assert _rel(tick.ee_positions_com[i], data.oMf[fid].translation - data.com[0]) \
                < ROUND_OFF
            assert _rel(tick.ee_rotations[i], data.oMf[fid].rotation) < ROUND_OFF
        assert _rel(tick.gamma @ v, np.concatenate(expected)) < ROUND_OFF
        assert tick.gamma.shape == (6 + 6 * robot.m, 6 + robot.n)


def test_kernel_basis_is_orthonormal_and_annihilated_by_gamma(model_case):
    _, robot, cases, _ = model_case
    for _, _, tick in cases:
        assert tick.n_basis.shape == (robot.n, robot.r) and tick.r == robot.r
        assert _rel(tick.gamma @ tick.k_basis, np.zeros((tick.gamma.shape[0], robot.r))) \
            < ROUND_OFF
        assert _rel(tick.n_basis.T @ tick.n_basis, np.eye(robot.r)) < ROUND_OFF
        assert _rel(tick.j_oplus @ tick.n_basis, np.zeros((6 * robot.m, robot.r))) < ROUND_OFF


def test_ruler_reads_self_motion_and_nothing_else(model_case):
    _, robot, cases, _ = model_case
    rng = np.random.default_rng(3)
    for _, _, tick in cases:
        z, k, mass = tick.z_basis, tick.k_basis, tick.m
        assert _rel(z.T @ k, np.eye(robot.r)) < RULER
        assert np.all(z[:3] == 0.0)
        # Z_a[0:3] = 0 holds exactly before it is imposed: M K_hat carries no linear momentum.
        assert _rel((mass @ k)[:3], np.zeros((3, robot.r))) < RULER
        x = rng.standard_normal((6 + robot.n, 4))
        if robot.r:  # project onto K^T M x = 0 (M-orthogonal to the self-motion)
            x -= k @ np.linalg.solve(k.T @ mass @ k, k.T @ mass @ x)
        assert _rel(z.T @ x, np.zeros((robot.r, 4))) < RULER


def test_gamma_ext_inverse_is_gamma_plus_m_and_k_hat(model_case):
    _, robot, cases, _ = model_case
    for _, _, tick in cases:
        gamma, m_inv = tick.gamma, np.linalg.inv(tick.m)
        plus_m = m_inv @ gamma.T @ np.linalg.inv(gamma @ m_inv @ gamma.T)
        assert _rel(tick.gamma_ext_inv, np.hstack((plus_m, tick.k_basis))) < RULER


def test_m_hat_is_blockdiag_m_e_m_breve_mu_k(model_case):
    _, robot, cases, _ = model_case
    g = 6 + 6 * robot.m
    for _, _, tick in cases:
        m_hat = tick.m_hat
        assert _rel(m_hat[:3, :3], tick.mass * np.eye(3)) < RULER
        assert _rel(m_hat[:3, 3:] / tick.mass, np.zeros((3, m_hat.shape[0] - 3))) < RULER
        assert _rel(m_hat[3:g, g:], np.zeros((g - 3, robot.r))) < RULER
        k = tick.k_basis
        assert _rel(tick.mu_k_matrix, k.T @ tick.m @ k) < RULER
        gamma_r = tick.gamma[3:]
        assert _rel(tick.m_breve, np.linalg.inv(gamma_r @ np.linalg.inv(tick.m) @ gamma_r.T)) \
            < RULER


def test_momentum_in_reduced_coordinates(model_case):
    _, robot, cases, _ = model_case
    for q, v, tick in cases:
        data = robot.model.createData()
        h_g = pin.computeCentroidalMomentum(robot.model, data, q, v)
        nu = tick.gamma_ext @ v
        assert _rel(nu[:3], tick.v_c) < ROUND_OFF
        assert _rel((tick.m_hat @ nu)[:3] / tick.mass, h_g.linear / tick.mass) < RULER
        assert _rel(tick.k_basis.T @ tick.m @ v, tick.mu_k_matrix @ tick.zetas) < RULER


def test_com_force_is_the_base_force_rotated_rnea(model_case):
    """The CoM force: m vdot_c from Pinocchio's forward dynamics (no gravity) equals
    (Gamma_ext^-T u)[0:3] = R_wb u[0:3]."""
    _, robot, cases, _ = model_case
    rng = np.random.default_rng(5)
    for q, v, tick in cases:
        u = rng.standard_normal(6 + robot.n)
        model = pin.Model(robot.model)
        model.gravity.setZero()  # in orbit, as the core
        data = model.createData()
        a = pin.aba(model, data, q, v, u)
        pin.centerOfMass(model, data, q, v, a)
        r_wb = tick.gamma[:3, :3]
        assert _rel(tick.mass * data.acom[0], r_wb @ u[:3]) < RULER
        assert _rel((tick.gamma_ext_inv.T @ u)[:3], r_wb @ u[:3]) < RULER


def _step_h(tick, v):
    return min(1e-4, 0.01 * tick.sigma_g / max(1.0, float(np.linalg.norm(v))))


def _richardson(f, h):
    d1 = (f(h) - f(-h)) / (2 * h)
    d2 = (f(h / 2) - f(-h / 2)) / h
    return (4 * d2 - d1) / 3


def _moved(robot, q, v, core_class):
    """f(s): the tick at q (+) v s of a core whose previous tick was at q (so the basis at
    the end points is aligned to N_hat(q) by the continuity rule)."""
    core = core_class(robot, **NO_FREEZE)

    def tick_at(s):
        core.reset()
        core.step(q, v)
        return core.step(pin.integrate(robot.model, q, v * s), v)
    return tick_at


def test_gamma_ext_dot_and_passivity_against_finite_differences(model_case):
    """Gamma_dot, the Z_a_dot rows (the matrix form of mu_dot; the scalar shorthand is off by
    about 6e-2 there and passivity would not see it), d/dt M_hat = C_hat + C_hat^T, and the
    CoM row and column of C_hat."""
    _, robot, cases, core_class = model_case
    for q, v, tick in cases:
        h = _step_h(tick, v)
        tick_at = _moved(robot, q, v, core_class)
        d_ext = _richardson(lambda s: tick_at(s).gamma_ext, h)
        assert _rel(d_ext, tick.gamma_ext_dot) < FD
        d_m_hat = _richardson(lambda s: tick_at(s).m_hat, h)
        assert _rel(d_m_hat, tick.c_hat + tick.c_hat.T) / max(1.0, np.abs(d_m_hat).max()) < FD
        c_scale = np.abs(tick.c_hat).max()
        assert np.abs(tick.c_hat[:3]).max() / c_scale < RULER
        assert np.abs(tick.c_hat[:, :3]).max() / c_scale < RULER


def test_reduced_equations_of_motion_against_forward_dynamics(model_case):
    """M_hat nu_dot + C_hat nu = Gamma_ext^-T u, with the acceleration a from Pinocchio's
    forward dynamics (aba, no gravity) for a random u and nu_dot a Richardson difference of
    nu = Gamma_ext v along the motion (q (+) v s, v + a s), the basis at the end points aligned
    to N_hat(q) by the continuity rule. Passivity sees only C_hat + C_hat^T; this sees C_hat
    itself, its skew part included (with the symmetric part alone the residual is 0.2 to 200).

    Tolerance FD, relative to max(1, |Gamma_ext^-T u|): the difference's truncation and
    round-off as above; the ruler rows of nu carry mu_K^-1 and both sides go through the LU
    inverse of Gamma_ext, so their round-off grows like eps cond(mu_K) kappa |v| / h (3e-8
    measured at worst, the panda at its smallest sigma_G; 1e-10 typical).
    """
    _, robot, cases, core_class = model_case
    model = pin.Model(robot.model)
    model.gravity.setZero()  # in orbit, as the core
    data = model.createData()
    rng = np.random.default_rng(13)
    for q, v, tick in cases:
        u = rng.standard_normal(6 + robot.n)
        a = pin.aba(model, data, q, v, u)
        h = _step_h(tick, v)
        tick_at = _moved(robot, q, v, core_class)
        nu_dot = _richardson(lambda s: tick_at(s).gamma_ext @ (v + a * s), h)
        lhs = tick.m_hat @ nu_dot + tick.c_hat @ (tick.gamma_ext @ v)
        assert _rel(lhs, tick.gamma_ext_inv.T @ u) < FD


def test_held_sigma_lies_between_the_stacked_and_the_block_sigma(model_case):
    _, robot, cases, _ = model_case
    for _, _, tick in cases:
        s_j = np.linalg.svd(tick.j_oplus, compute_uv=False)
        assert tick.sigma_min_j == pytest.approx(s_j[-1], rel=ROUND_OFF, abs=ROUND_OFF)
        for i in range(robot.m):
            j_i = tick.j_oplus[6 * i:6 * i + 6]
            assert tick.ee_sigma_block[i] == pytest.approx(
                np.linalg.svd(j_i, compute_uv=False)[-1], rel=1e-9)
            others = np.delete(tick.j_oplus, np.s_[6 * i:6 * i + 6], axis=0)
            proj = np.eye(robot.n) - (np.linalg.pinv(others) @ others if others.size else 0.0)
            assert tick.ee_sigma_held[i] == pytest.approx(
                np.linalg.svd(j_i @ proj, compute_uv=False)[5], rel=1e-9)
            assert tick.sigma_min_j <= tick.ee_sigma_held[i] * (1 + ROUND_OFF)
            assert tick.ee_sigma_held[i] <= tick.ee_sigma_block[i] * (1 + ROUND_OFF)
        assert tick.limiting_ee == int(np.argmin(tick.ee_sigma_held))
        # sigma_G <= sigma_min(J_oplus) / sqrt(1 + |G_wb^T u|^2), u its left singular vector.
        u = np.linalg.svd(tick.j_oplus)[0][:, -1]
        g_wb = tick.gamma[6:, 3:6]
        assert tick.sigma_g <= tick.sigma_min_j / np.sqrt(1 + np.sum((g_wb.T @ u) ** 2)) \
            * (1 + ROUND_OFF)


def test_tiers_use_pinv_and_tikhonov_of_the_stacked_j_oplus(model_case):
    _, robot, cases, _ = model_case
    lam = NO_FREEZE['lambda_j']
    for _, _, tick in cases:
        j = tick.j_oplus
        if tick.tier is Tier.EXACT:
            assert _rel(tick.j_oplus_inv, np.linalg.pinv(j)) < RULER
        else:
            damped = j.T @ np.linalg.inv(j @ j.T + lam ** 2 * np.eye(j.shape[0]))
            assert _rel(tick.j_oplus_inv, damped) < 1e-9


def test_first_tick_basis_depends_on_the_subspace_only():
    rng = np.random.default_rng(11)
    for r in (1, 2, 3, 16):
        basis = np.linalg.qr(rng.standard_normal((r + 12, r)))[0]
        rotation = np.linalg.qr(rng.standard_normal((r, r)))[0]
        first = align_basis(basis, None)
        assert _rel(align_basis(basis @ rotation, None), first) < RULER
        rows = np.sort(np.argsort(-np.sum(first ** 2, axis=1), kind='stable')[:r])
        block = first[rows]
        assert _rel(block, block.T) < ROUND_OFF  # symmetric positive semidefinite
        assert np.linalg.eigvalsh(0.5 * (block + block.T)).min() > -ROUND_OFF


def test_polar_factor_at_r_1_is_the_sign_rule():
    for value in (0.3, -0.3, 1e-12, -1e-12):
        assert polar(np.array([[value]]))[0, 0] == np.sign(value)


def _path_through_freeze(robot, steps=120):
    q0, v = sample_states(robot.model, 1, 7)[0]
    out = []
    for s in np.r_[np.linspace(0.0, 1.0, steps // 2), np.linspace(1.0, 0.0, steps // 2)]:
        q = q0.copy()
        q[7:] = (1.0 - s) * q0[7:]  # q_arm = 0: both arms stretched, singular
        out.append((q, v))
    return out


@pytest.fixture(scope='module')
def tiago_pro():
    return _robot('tiago_pro')


@pytest.mark.parametrize('core_class', CORES.values(), ids=CORES)
def test_basis_continuity_into_and_out_of_the_frozen_tier(tiago_pro, core_class):
    """tiago_pro (r = 3): outside the freeze, ||N_k - N_{k-1}||^2 = 2 sum (1 - cos theta_j),
    theta_j the principal angles between successive kernels (the least motion any basis can
    make), and N_k^T N_{k-1} symmetric positive semidefinite; frozen ticks return the last
    live tick's inverse and bases bit for bit, and the first live tick after them aligns to
    that basis."""
    core = core_class(tiago_pro, sigma_c2=0.02, sigma_c3=0.005, lambda_j=0.01)
    prev = live = None
    tiers = []
    for q, v in _path_through_freeze(tiago_pro):
        tick = core.step(q, v)
        tiers.append(tick.tier)
        if prev is not None:
            if tick.frozen:
                for field in ('j_oplus_inv', 'n_basis', 'k_basis', 'z_basis'):
                    assert np.array_equal(getattr(tick, field), getattr(live, field)), field
                if prev.frozen:
                    assert tick.n_basis is prev.n_basis and tick.z_basis is prev.z_basis
            else:
                cross = tick.n_basis.T @ prev.n_basis
                assert _rel(cross, cross.T) < ROUND_OFF
                assert np.linalg.eigvalsh(0.5 * (cross + cross.T)).min() > -ROUND_OFF
                cosines = np.clip(np.linalg.svd(cross, compute_uv=False), -1.0, 1.0)
                jump = np.sum((tick.n_basis - prev.n_basis) ** 2)
                assert abs(jump - 2 * np.sum(1 - cosines)) < ROUND_OFF
        prev = tick
        live = live if tick.frozen else tick
    assert Tier.FROZEN in tiers and tiers[-1] is Tier.EXACT


@pytest.mark.parametrize('core_class', CORES.values(), ids=CORES)
def test_frozen_ruler_keeps_the_com_decoupling_and_reports_its_alignment(tiago_pro, core_class):
    core = core_class(tiago_pro, sigma_c2=0.02, sigma_c3=0.005, lambda_j=0.01)
    frozen = [t for t in (core.step(q, v) for q, v in _path_through_freeze(tiago_pro))
              if t.frozen and t.kappa < 1e6]
    assert frozen
    for tick in frozen:
        assert np.all(tick.gamma_ext[6 + 6 * tiago_pro.m:, :3] == 0.0)
        assert np.all(tick.gamma_ext_dot[6 + 6 * tiago_pro.m:] == 0.0)
        n_now = np.linalg.svd(tick.j_oplus)[2][-tiago_pro.r:].T
        alpha = tick.z_basis[6:].T @ n_now  # any basis of the kernel: same singular values
        assert tick.ruler_sigma_min == pytest.approx(
            np.linalg.svd(alpha, compute_uv=False)[-1], rel=1e-8)
        assert _rel(tick.m_hat[:3, 3:] / tick.mass, np.zeros((3, tick.m_hat.shape[0] - 3))) \
            < RULER


# Frozen ticks checked by finite differences: Gamma_ext = [Gamma(q); Z_a_frozen^T] there, of
# condition kappa / ruler_sigma_min or so; a stencil whose ticks pass these bounds is far
# enough from the exact singularity for a difference to mean anything (at q_arm = 0 itself
# kappa reaches 1e15).
FROZEN_KAPPA = 1e4
FROZEN_RULER = 1e-2


@pytest.mark.parametrize('core_class', CORES.values(), ids=CORES)
@pytest.mark.parametrize('name', ['panda', 'tiago', 'baxter', 'tiago_pro', 'talos4'])
def test_frozen_tier_stays_passive_against_finite_differences(name, core_class):
    """In the frozen tier, with Z_a frozen and its derivative zero, d/dt M_hat along
    pin.integrate(q, +-v s) still equals C_hat + C_hat^T, and the CoM row and column of C_hat
    vanish: m 1 (r 1 and 2), m 2 (r 2 and 3) and m 4 (r 4). Ticks along the path into the
    stretched pose and back; each stencil is stepped on the path's own core, so it sees the
    same freeze.

    Tolerance: a fourth-order central difference with h = 1e-5 truncates at about
    h^4 |M_hat^(5)|, negligible here, and rounds off at eps |M_hat| cond(Gamma_ext) / h: M_hat
    goes through the LU inverse of the frozen Gamma_ext twice, and the frozen ruler's
    Z_a = M K mu_K^-1 carries cond(mu_K) (up to about 2e3), so with kappa < 1e4 and
    ruler_sigma_min > 1e-2 the bound is about 1e-7 relative; 1e-6 as at m = 1
    (test_tiers.py), 7e-9 measured. The CoM decoupling is exact algebra (Z_a[0:3] = 0 is
    imposed): RULER of C_hat's scale.
    """
    robot = _robot(name)
    core = core_class(robot, sigma_c2=0.02, sigma_c3=0.005, lambda_j=0.01)
    model = robot.model
    h = 1e-5
    path = _path_through_freeze(robot)
    alignments = []
    for i, (q, _) in enumerate(path[:-1]):
        direction = pin.difference(model, q, path[i + 1][0])
        if not np.any(direction):  # the turn of the path: no direction of motion
            continue
        direction /= np.linalg.norm(direction)
        if not core.step(q, direction).frozen:
            continue
        stencil = [core.step(pin.integrate(model, q, direction * s * h), direction)
                   for s in (-2.0, -1.0, 0.0, 1.0, 2.0)]
        if not all(t.frozen and t.kappa < FROZEN_KAPPA and t.ruler_sigma_min > FROZEN_RULER
                   for t in stencil):
            continue
        f = [t.m_hat for t in stencil]
        fd = (f[0] - 8.0 * f[1] + 8.0 * f[3] - f[4]) / (12.0 * h)
        mid = stencil[2]
        assert np.max(np.abs(mid.c_hat + mid.c_hat.T - fd)) < FD * np.max(np.abs(fd))
        scale = np.max(np.abs(mid.c_hat))
        assert np.max(np.abs(mid.c_hat[:3])) < RULER * scale
        assert np.max(np.abs(mid.c_hat[:, :3])) < RULER * scale
        alignments.append(mid.ruler_sigma_min)
    # Enough ticks, and a ruler gone stale (a fresh one has Z_a^T K_hat = I: sigma_min 1).
    assert len(alignments) >= 3 and max(abs(a - 1.0) for a in alignments) > 0.1, alignments


# r = 0 with one, two and four EEs: the ur5, baxter with each arm's upper-arm roll (e0)
# locked (n 12), talos with hands and soles, its torso and each arm's joint 3 locked (n 24).
SQUARE = {
    'ur5': lambda: _robot('ur5'),
    'baxter12': lambda: load_robot('baxter', locked_joints=(
        *ROBOTS['baxter'].locked_joints, 'left_e0', 'right_e0'), **BUS),
    'talos24': lambda: load_robot('talos', ee_frames=TALOS_FOUR, locked_joints=(
        *ROBOTS['talos'].locked_joints, 'torso_1_joint', 'torso_2_joint', 'arm_left_3_joint',
        'arm_right_3_joint'), **BUS),
}


@functools.cache
def _square(name):
    return SQUARE[name]()


def _pinocchio_nu(robot, q, v):
    """[v_c; w_b; nu_ei - [R_eic v_c; 0] for each EE] from Pinocchio's velocity kinematics
    alone (forwardKinematics, centerOfMass, getFrameVelocity LOCAL): no Jacobian, none of the
    core's formulas."""
    model = robot.model
    data = _data(robot, q, v)
    out = [data.vcom[0], v[3:6]]
    for fid in robot.ee_frame_ids:
        nu_e = pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector
        out.append(nu_e - np.r_[data.oMf[fid].rotation.T @ data.vcom[0], np.zeros(3)])
    return np.concatenate(out)


def _pinocchio_gamma(robot, q):
    """The square map v -> nu, column by column: nu of each unit velocity."""
    return np.column_stack([_pinocchio_nu(robot, q, e) for e in np.eye(robot.model.nv)])


@pytest.mark.parametrize('core_class', CORES.values(), ids=CORES)
@pytest.mark.parametrize('name', list(SQUARE))
def test_square_case_against_an_independent_route(name, core_class):
    """At r = 0 (n = 6 m) Gamma is square and nothing in the reduced dynamics depends on a
    kernel basis. Against a route that shares no formula with the core: Gamma built column
    by column from Pinocchio's frame and CoM velocities, its inverse by NumPy, M_hat by the
    congruence of crba, Gamma_dot by a Richardson difference of that Gamma along
    pin.integrate, and the reduced equations of motion M_hat nu_dot + C_hat nu = Gamma^-T u
    with the acceleration from Pinocchio's forward dynamics (aba, no gravity) and nu_dot a
    Richardson difference of nu along the motion (q (+) v s, v + a s).

    Tolerances: Gamma ROUND_OFF (a few products; 2e-15 measured); the inverse and M_hat go
    through one and two inverses of condition kappa (at most about 1e3 at sigma_G >= 1e-3):
    RULER (3e-14 measured). The differences use h = min(1e-4, 0.01 sigma_G / max(1, |v|)) as
    above: FD (4e-11 for Gamma_dot, 6e-10 for the equations of motion measured, relative to
    max(1, |Gamma^-T u|)). In the frozen tier at r = 0 only J_oplus^+ is frozen: the tick
    still inverts the live Gamma, which the route checks along the path into the freeze: an
    inverse's round-off, eps kappa, with 50 eps for the sums of order N (kappa < 1e6 there;
    up to 0.2 of that bound measured).
    """
    robot = _square(name)
    assert robot.r == 0 and robot.n == 6 * robot.m
    model = robot.model
    no_gravity = pin.Model(model)
    no_gravity.gravity.setZero()  # in orbit, as the core
    data = no_gravity.createData()
    core = core_class(robot, **NO_FREEZE)
    rng = np.random.default_rng(5)
    checked = 0
    for q, v in sample_states(model, 8 * SAMPLES, 20190401):
        core.reset()
        tick = core.step(q, v)
        if tick.sigma_g < 1e-3:
            continue
        gamma = _pinocchio_gamma(robot, q)
        inverse = np.linalg.inv(gamma)
        assert _rel(tick.gamma, gamma) < ROUND_OFF
        assert _rel(tick.gamma_ext, gamma) < ROUND_OFF
        assert _rel(tick.gamma_ext_inv, inverse) < RULER
        mass = pin.crba(model, model.createData(), q)
        mass = np.triu(mass) + np.triu(mass, 1).T  # crba fills the upper triangle
        assert _rel(tick.m_hat, inverse.T @ mass @ inverse) < RULER
        h = _step_h(tick, v)
        gamma_dot = _richardson(lambda s: _pinocchio_gamma(robot, pin.integrate(model, q, v * s)),
                                h)
        assert _rel(tick.gamma_ext_dot, gamma_dot) < FD
        u = rng.standard_normal(model.nv)
        a = pin.aba(no_gravity, data, q, v, u)
        nu_dot = _richardson(
            lambda s: _pinocchio_nu(robot, pin.integrate(model, q, v * s), v + a * s), h)
        assert _rel(tick.m_hat @ nu_dot + tick.c_hat @ (gamma @ v), inverse.T @ u) < FD
        checked += 1
        if checked == SAMPLES:
            break
    assert checked == SAMPLES
    core = core_class(robot, sigma_c2=0.02, sigma_c3=0.005, lambda_j=0.01)
    frozen = 0
    for q, v in _path_through_freeze(robot):
        tick = core.step(q, v)
        if tick.frozen and tick.kappa < 1e6:
            frozen += 1
            assert _rel(tick.gamma_ext_inv, np.linalg.inv(_pinocchio_gamma(robot, q))) \
                < 1e-14 * tick.kappa
    assert frozen


@pytest.mark.parametrize('name', list(MODELS))
def test_compiled_tick_matches_reference_through_every_tier(name):
    """Along a path into the exact singularity and back (both cores in lockstep), every field
    as in test_compiled_tick (round-off amplified by kappa); r > 1 bases too."""
    from test_compiled_tick import _assert_ticks_match
    robot = _robot(name)
    th = {'sigma_c2': 0.02, 'sigma_c3': 0.005, 'lambda_j': 0.01, 'hysteresis': 0.002}
    compiled, reference = DynamicsCore(robot, **th), ReferenceCore(robot, **th)
    for q, v in _path_through_freeze(robot, steps=40):
        _assert_ticks_match(compiled.step(q, v), reference.step(q, v), v)


def test_a_continuous_joint_is_its_angle():
    """panda_joint7 as a continuous joint (Pinocchio's (cos, sin)) with the same angle gives
    the panda's tick."""
    text = example_urdf('panda').read_text().replace(
        '<joint name="panda_joint7" type="revolute">', '<joint name="panda_joint7" '
        'type="continuous">')
    assert 'type="continuous"' in text
    continuous = load_robot(urdf_string=text, ee_frames=['panda_hand_tcp'],
                            locked_joints=['panda_finger_joint1', 'panda_finger_joint2'], **BUS)
    assert continuous.continuous_joints == (6,) and continuous.model.nq == 7 + 7 + 1
    revolute = _robot('panda')
    for q, v in sample_states(revolute.model, 3, 2):
        a = DynamicsCore(continuous, **NO_FREEZE).step(q, v)
        b = DynamicsCore(revolute, **NO_FREEZE).step(q, v)
        for name in ('gamma', 'gamma_dot', 'm_hat', 'c_hat', 'n_hat', 'ee_positions_com'):
            assert _rel(getattr(a, name), getattr(b, name)) < RULER, name


def test_bad_end_effector_lists_are_refused_with_the_counts():
    with pytest.raises(ParameterError, match=r'2 end effector.*12 arm joints.*n = 7.*r = .*-5'):
        DynamicsCore(load_robot('panda', ee_frames=['panda_hand_tcp', 'panda_link4']),
                     **NO_FREEZE)
    with pytest.raises(RobotConfigError, match="'left_gripper' is given 2 times"):
        load_robot('baxter', ee_frames=['left_gripper', 'left_gripper'])
    with pytest.raises(RobotConfigError, match="'panda_link0' is moved by none of the 7"):
        load_robot('panda', ee_frames=['panda_link0'])
