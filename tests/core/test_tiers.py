# SPDX-License-Identifier: Apache-2.0
"""The three tiers give exactly their formulas; freezing, hysteresis, n_hat continuity."""

import numpy as np
import pinocchio as pin
import pytest
from core_cases import ALL_CASES, CORES, REDUNDANT_CASES, robot, states

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, ParameterError, Tier

# The inverses are built from one SVD; the references below use NumPy's SVD or closed forms
# of condition <= 1 / sigma_min(J_oplus)^2 <= ~1e6 over the samples: 1e-9 relative.
TOL = 1e-9


def _path_to_singularity(name, base, index, steps=200):
    """States along a straight line in joint space from a sample to the stretched arm."""
    q0, v = states(name, base)[index]
    out = []
    for s in np.linspace(0.0, 1.0, steps):
        q = q0.copy()
        q[7:] = (1.0 - s) * q0[7:]  # q_arm = 0 is an exact singularity for all three robots
        out.append((q, v))
    return out


def _core(name, base, core_kind='compiled', **overrides):
    """A core of ``core_kind`` (a key of CORES) with the robot's suggested thresholds."""
    return CORES[core_kind](robot(name, base), **{**SUGGESTED_THRESHOLDS[name], **overrides})


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
def test_tiers_follow_sigma_g_and_give_their_formulas(case, core_kind):
    core = _core(*case, core_kind)
    seen = set()
    for index in range(0, 40, 4):
        for q, v in _path_to_singularity(*case, index, steps=60):
            t = core.step(q, v)
            seen.add(t.tier)
            u, s, vt = np.linalg.svd(t.j_oplus)
            assert t.sigma_min_j == pytest.approx(s[-1], rel=1e-12, abs=1e-15)
            if t.tier == Tier.EXACT:
                assert t.sigma_g >= t.sigma_c2 and t.lambda_j == 0.0
                assert np.max(np.abs(t.j_oplus_inv - np.linalg.pinv(t.j_oplus))) \
                    < TOL * np.max(np.abs(t.j_oplus_inv))
                assert np.allclose(t.j_oplus @ t.j_oplus_inv, np.eye(6), atol=1e-9)
            elif t.tier == Tier.DAMPED:
                assert t.sigma_g < t.sigma_c2
                assert t.freeze_unavailable or t.sigma_g >= t.sigma_c3
                lam = SUGGESTED_THRESHOLDS[case[0]]['lambda_j']
                assert t.lambda_j == lam
                j = t.j_oplus
                damped = j.T @ np.linalg.inv(j @ j.T + lam ** 2 * np.eye(6))  # Tikhonov
                assert np.max(np.abs(t.j_oplus_inv - damped)) < TOL * np.max(np.abs(damped))
            else:
                assert t.sigma_g < t.sigma_c3 and t.frozen
        core.reset()
    assert seen == {Tier.EXACT, Tier.DAMPED, Tier.FROZEN}


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
def test_frozen_tier_returns_bit_identical_inverse_and_self_motion(case, core_kind):
    core = _core(*case, core_kind)
    last_good = None
    frozen_ticks = 0
    paths = [_path_to_singularity(*case, index) for index in range(5)]
    for q, v in [state for path in paths for state in path]:
        t = core.step(q, v)
        if t.tier == Tier.FROZEN:
            frozen_ticks += 1
            for field in ('j_oplus_inv', 'n_hat', 'k_hat', 'z_a'):
                assert np.array_equal(getattr(t, field), getattr(last_good, field))
            assert t.lambda_j == last_good.lambda_j
            assert np.all(t.gamma_ext_dot[12:] == 0.0)
        else:
            last_good = t
    assert frozen_ticks > 0


@pytest.mark.parametrize('case', REDUNDANT_CASES, ids='-'.join)
def test_n_hat_never_reverses_in_exact_and_damped_tiers(case):
    # The compiled core only: the reference's n_hat equals it along such paths
    # (test_compiled_tick.py), and the rule's general form runs on both
    # (test_several_end_effectors.py).
    core = _core(*case)
    for index in range(20):
        previous = None
        core.reset()
        for q, v in _path_to_singularity(*case, index, steps=400):
            t = core.step(q, v)
            if t.tier != Tier.FROZEN and previous is not None:
                assert t.n_hat @ previous > 0.0
            previous = t.n_hat


@pytest.mark.parametrize('case', REDUNDANT_CASES, ids='-'.join)
def test_frozen_ruler_keeps_passivity_and_com_decoupling(case, core_kind):
    """With z_a frozen and z_a_dot = 0, d/dt M_hat = C_hat + C_hat^T still holds."""
    core = _core(*case, core_kind)
    model = robot(*case).model
    h = 1e-5
    checked = 0
    for index in range(10):
        core.reset()
        path = _path_to_singularity(*case, index, steps=400)
        for i, (q, _) in enumerate(path[:-1]):
            direction = pin.difference(model, q, path[i + 1][0])
            direction /= np.linalg.norm(direction)
            if core.step(q, direction).tier != Tier.FROZEN or i % 10:
                continue
            ticks_ = [core.step(pin.integrate(model, q, direction * s * h), direction)
                      for s in (-2.0, -1.0, 0.0, 1.0, 2.0)]
            if any(t.tier != Tier.FROZEN for t in ticks_):
                continue
            f = [t.m_hat for t in ticks_]
            fd = (f[0] - 8.0 * f[1] + 8.0 * f[3] - f[4]) / (12.0 * h)
            mid = ticks_[2]
            # Frozen ticks sit near a singularity (kappa up to ~1e4): 1e-6 relative.
            assert np.max(np.abs(mid.c_hat + mid.c_hat.T - fd)) < 1e-6 * np.max(np.abs(fd))
            scale = np.max(np.abs(mid.c_hat))
            assert np.max(np.abs(mid.c_hat[:3])) < 1e-8 * scale
            assert np.max(np.abs(mid.c_hat[:, :3])) < 1e-8 * scale
            assert mid.ruler_alignment != 1.0
            checked += 1
    assert checked > 0


def test_first_tick_below_freeze_floor_falls_back_to_damped():
    core = _core('panda', 'bus')
    q = pin.neutral(robot('panda', 'bus').model)
    v = np.ones(13)
    t = core.step(q, v)
    assert t.freeze_unavailable and t.tier == Tier.DAMPED and not t.frozen
    assert t.lambda_j == SUGGESTED_THRESHOLDS['panda']['lambda_j']
    t = core.step(q, v)
    assert t.freeze_unavailable and t.tier == Tier.DAMPED and t.ticks_in_tier == 2


def test_hysteresis_only_ever_delays_a_better_tier():
    name, base = 'panda', 'bus'
    path = _path_to_singularity(name, base, 0, steps=300)
    plain, banded = _core(name, base), _core(name, base, hysteresis=0.01)
    tiers_plain, tiers_band = [], []
    for q, v in path + path[::-1]:
        tiers_plain.append(plain.step(q, v).tier)
        tiers_band.append(banded.step(q, v).tier)
    assert all(band >= plain for band, plain in zip(tiers_band, tiers_plain))
    assert tiers_band != tiers_plain


def test_ticks_in_tier_and_reset():
    core = _core('panda', 'bus')
    q, v = states('panda', 'bus')[0]
    assert [core.step(q, v).ticks_in_tier for _ in range(3)] == [1, 2, 3]
    core.reset()
    assert core.step(q, v).ticks_in_tier == 1


@pytest.mark.parametrize('kwargs, name', [
    ({'sigma_c2': 0.01, 'sigma_c3': 0.02, 'lambda_j': 0.01}, 'sigma_c2'),
    ({'sigma_c2': 0.01, 'sigma_c3': 0.01, 'lambda_j': 0.01}, 'sigma_c2'),
    ({'sigma_c2': 0.04, 'sigma_c3': -0.01, 'lambda_j': 0.01}, 'sigma_c3'),
    ({'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.0}, 'lambda_j'),
    ({'sigma_c2': float('nan'), 'sigma_c3': 0.01, 'lambda_j': 0.01}, 'sigma_c2'),
    ({'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': float('inf')}, 'lambda_j'),
    ({'sigma_c2': 0.04, 'sigma_c3': 0.01, 'lambda_j': 0.01, 'hysteresis': -1.0}, 'hysteresis'),
    ({'sigma_c2': '0.04', 'sigma_c3': 0.01, 'lambda_j': 0.01}, 'sigma_c2'),
])
def test_parameters_are_validated_naming_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=name) as info:
        DynamicsCore(robot('panda', 'bus'), **kwargs)
    assert info.value.name == name and isinstance(info.value, ValueError)


def test_set_thresholds_validates_and_is_all_or_nothing():
    core = _core('panda', 'bus')
    before = core.thresholds
    with pytest.raises(ParameterError, match='sigma_c2'):
        core.set_thresholds(sigma_c3=0.5)
    assert core.thresholds == before
    core.set_thresholds(sigma_c2=0.1, lambda_j=0.03)
    q, v = states('panda', 'bus')[0]
    t = core.step(q, v)
    assert (t.sigma_c2, t.sigma_c3) == (0.1, before.sigma_c3)
