# SPDX-License-Identifier: Apache-2.0
"""Every output finite for every finite input; clear errors for unusable input."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from core_cases import ALL_CASES, rel_err, robot, states

from ffm_dynamics.core import (
    QUATERNION_NORM_TOLERANCE,
    SUGGESTED_THRESHOLDS,
    DynamicsCore,
    InvalidStateError,
    Tier,
    state_from_ros,
)
from ffm_dynamics.core.state import MAX_ABS_VALUE


def _assert_all_finite(tick):
    for field in dataclasses.fields(tick):
        value = getattr(tick, field.name)
        if field.name == 'ee_frames':  # names, not numbers
            continue
        assert np.all(np.isfinite(np.asarray(value, dtype=float))), field.name


def _singular_states(model):
    """Exact singularities: the stretched arm (q_arm = 0: sigma ~ 1e-17 or exactly 0)."""
    q = pin.neutral(model)
    out = [(q, np.zeros(model.nv)), (q, np.ones(model.nv))]
    if model.nv == 13:
        q = q.copy()
        q[13] = -np.pi / 2  # the xarm7's sigma_min(J_oplus) is exactly 0.0 here
        out.append((q, np.ones(model.nv)))
    return out


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
def test_outputs_finite_at_exact_singularities_and_first_tick_below_floor(case):
    desc = robot(*case)
    core = DynamicsCore(desc, **SUGGESTED_THRESHOLDS[case[0]])
    for q, v in _singular_states(desc.model):
        core.reset()
        first = core.step(q, v)
        _assert_all_finite(first)
        assert first.sigma_g < 1e-12 and first.freeze_unavailable
        assert first.tier == Tier.DAMPED
    for q, v in states(*case)[:10] + _singular_states(desc.model):
        _assert_all_finite(core.step(q, v))  # frozen at the singularities


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
@pytest.mark.parametrize('speed', [1e6, 1e12, 1e60, 1e90])
def test_outputs_finite_for_huge_velocities(case, speed):
    desc = robot(*case)
    core = DynamicsCore(desc, **SUGGESTED_THRESHOLDS[case[0]])
    for q, v in states(*case)[:5] + _singular_states(desc.model):
        _assert_all_finite(core.step(q, v * speed / max(np.max(np.abs(v)), 1.0) + speed))


@pytest.mark.parametrize('case', ALL_CASES, ids='-'.join)
def test_n6_self_motion_fields_are_empty_n7_are_not(case):
    tick = DynamicsCore(robot(*case), **SUGGESTED_THRESHOLDS[case[0]]).step(*states(*case)[0])
    n = robot(*case).n
    nv = 6 + n
    ne = 13 if n == 7 else 12
    assert tick.gamma.shape == tick.gamma_dot.shape == (12, nv)
    assert tick.gamma_ext.shape == tick.gamma_ext_dot.shape == (ne, nv)
    assert tick.m_hat.shape == tick.c_hat.shape == (ne, ne)
    assert tick.m_breve.shape == tick.c_breve.shape == (9, 9) and tick.c_c.shape == (9, 3)
    assert tick.j_oplus.shape == (6, n) and tick.j_oplus_inv.shape == (n, 6)
    if n == 6:
        assert tick.n_hat.shape == tick.k_hat.shape == tick.z_a.shape == (0,)
        assert (tick.mu_k, tick.ruler_alignment, tick.zeta) == (0.0, 1.0, 0.0)
    else:
        assert tick.n_hat.shape == (7,) and tick.k_hat.shape == tick.z_a.shape == (13,)


@pytest.mark.parametrize('bad, reason', [
    (lambda q, v: (q.tolist() + [0.0], v), 'shape'),
    (lambda q, v: (q, v[:-1]), 'shape'),
    (lambda q, v: (np.where(np.arange(q.size) == 8, np.nan, q), v), 'nan'),
    (lambda q, v: (q, np.where(np.arange(v.size) == 2, np.inf, v)), 'nan'),
    (lambda q, v: (q, v * 1e101), 'range'),
    (lambda q, v: (np.where(np.arange(q.size) == 6, 1.1, q), v), 'quaternion'),
    (lambda q, v: (np.where((np.arange(q.size) >= 3) & (np.arange(q.size) < 7), 0.0, q), v),
     'quaternion'),
])
def test_step_rejects_unusable_state_with_a_reason(bad, reason):
    core = DynamicsCore(robot('panda', 'bus'), **SUGGESTED_THRESHOLDS['panda'])
    q, v = states('panda', 'bus')[0]
    with pytest.raises(InvalidStateError) as info:
        core.step(*bad(q, v))
    assert info.value.reason == reason and isinstance(info.value, ValueError)


def test_quaternion_within_tolerance_is_normalised():
    core = DynamicsCore(robot('panda', 'bus'), **SUGGESTED_THRESHOLDS['panda'])
    q, v = states('panda', 'bus')[0]
    off = q.copy()
    off[3:7] *= 1.0 + 0.9 * QUATERNION_NORM_TOLERANCE
    # Normalising moves the quaternion by ~1 ulp; 13 x 13 products amplify that to ~1e-13.
    assert rel_err(core.step(off, v).m_hat, core.step(q, v).m_hat) < 1e-12


def test_state_from_ros_builds_pinocchio_free_flyer_state():
    desc = robot('panda', 'bus')
    rng = np.random.default_rng(3)
    quat = rng.standard_normal(4)
    quat /= np.linalg.norm(quat)
    pos, twist = rng.standard_normal(3), rng.standard_normal(6)
    qj, vj = rng.standard_normal(7), rng.standard_normal(7)
    q, v = state_from_ros(pos, quat * (1 + 5e-4), twist, qj, vj)
    data = desc.model.createData()
    pin.forwardKinematics(desc.model, data, q, v)
    # Base placement and the base's twist in its own frame, as nav_msgs/Odometry carries it.
    assert np.allclose(data.oMi[1].translation, pos, atol=1e-15)
    assert np.allclose(data.oMi[1].rotation, pin.Quaternion(*quat[[3, 0, 1, 2]]).matrix(),
                       atol=1e-12)
    assert np.allclose(data.v[1].vector, twist, atol=1e-15)
    assert np.allclose(q[7:], qj) and np.allclose(v[6:], vj)


@pytest.mark.parametrize('args, reason', [
    (([0, 0], [0, 0, 0, 1], [0] * 6, [0] * 7, [0] * 7), 'shape'),
    (([0, 0, 0], [0, 0, 0, 1], [0] * 6, [0] * 7, [0] * 6), 'shape'),
    (([0, 0, 0], [0, 0, 0, 1], [0] * 6, 'abc', [0] * 7), 'shape'),
    (([0, 0, np.nan], [0, 0, 0, 1], [0] * 6, [0] * 7, [0] * 7), 'nan'),
    (([0, 0, 0], [0, 0, 0, 1], [0] * 5 + [np.inf], [0] * 7, [0] * 7), 'nan'),
    (([0, 0, 0], [0, 0, 0, 0], [0] * 6, [0] * 7, [0] * 7), 'quaternion'),
    (([0, 0, 0], [0, 0, 0, 1.01], [0] * 6, [0] * 7, [0] * 7), 'quaternion'),
    (([0, 0, 0], [0, 0, 0, 1], [1e200] + [0] * 5, [0] * 7, [0] * 7), 'range'),
])
def test_state_from_ros_rejects_with_a_reason(args, reason):
    with pytest.raises(InvalidStateError) as info:
        state_from_ros(*args)
    assert info.value.reason == reason


def test_state_from_ros_bounds_each_entry_not_their_sum():
    big = 0.9 * MAX_ABS_VALUE  # two of them: a squared norm beyond MAX_ABS_VALUE**2
    q, v = state_from_ros([0, 0, 0], [0, 0, 0, 1], [big, big, 0, 0, 0, 0], [0] * 7, [0] * 7)
    assert v[0] == v[1] == big
    with pytest.raises(InvalidStateError) as info:
        state_from_ros([0, 0, 0], [0, 0, 0, 1], [big, 2 * big, 0, 0, 0, 0], [0] * 7, [0] * 7)
    assert info.value.reason == 'range' and 'base_twist_in_base' in str(info.value)

