# SPDX-License-Identifier: Apache-2.0
"""The compiled tick's CDR outputs (``DynamicsCore.step_cdr``) are the bytes ``OutputWriter``
writes from the ``Tick`` of ``DynamicsCore.step``, byte for byte.

``OutputWriter`` is the executable specification of the layouts (``test_cdr_out.py`` checks it
against rclpy's and rosbags' own serializers). Two cores of one robot take the same calls, one
through ``step`` and the Python writer, the other through ``step_cdr``: random states along a
path, thresholds set around each state's sigma_G so that the three tiers come in a random order
(a frozen tick reusing what the compiled path kept), a reset part way, stamps of both signs and
world frames of every length mod 8. Equality is exact: both sides copy the same float64 bits.
The Tick that ``last_tick`` makes after a ``step_cdr`` is the one ``step`` returned, field by
field, and making it changes nothing of the ticks that follow.
"""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import (
    SUGGESTED_THRESHOLDS,
    DynamicsCore,
    InvalidStateError,
    Tier,
    load_robot,
)
from ffm_dynamics.runtime.cdr_out import OutputWriter

# One EE with r = 1 (panda) and r = 0 (ur5), two EEs with r = 2 (baxter) and r = 3 (tiago_pro).
ROBOTS = ('panda', 'ur5', 'baxter', 'tiago_pro')
STEPS = 60
FRAMES = ['', 'a', 'ab', 'map', 'base', 'world', 'link_0', 'épaule', 'panda_link0']
# Stamps: random within builtin_interfaces/Time's int32 seconds, both signs, and -1 ns.
# Thresholds as multiples of the state's sigma_G that put a tick in each tier (frozen once
# there is something to freeze, else damped).
TIER_FACTORS = {Tier.EXACT: (0.5, 0.25), Tier.DAMPED: (2.0, 0.5), Tier.FROZEN: (4.0, 2.0)}


def _states(robot, rng):
    """``STEPS`` states (q, v) along a random path: 10 ms steps of a random velocity."""
    q = pin.randomConfiguration(robot.model)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    for _ in range(STEPS):
        v = rng.standard_normal(robot.model.nv)
        yield q.copy(), v
        q = pin.integrate(robot.model, q, 0.01 * v)


def _assert_ticks_equal(ref, other):
    assert ref.__dict__.keys() == other.__dict__.keys()
    for name, value in ref.__dict__.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(getattr(other, name), value, err_msg=name)
            assert getattr(other, name).shape == value.shape, name
        else:
            assert getattr(other, name) == value, name


@pytest.mark.parametrize('name', ROBOTS)
def test_step_cdr_writes_the_bytes_of_output_writer(name):
    robot = load_robot(name)
    thresholds = SUGGESTED_THRESHOLDS.get(name, SUGGESTED_THRESHOLDS['panda'])
    python_core, compiled_core, probe = (DynamicsCore(robot, **thresholds) for _ in range(3))
    writer = OutputWriter(robot.joint_names, robot.base_frame)
    rng = np.random.default_rng(19)
    tiers, asked = set(), 0
    for k, (q, v) in enumerate(_states(robot, rng)):
        if k == STEPS // 2:
            python_core.reset()
            compiled_core.reset()
        sigma = probe.step(q, v).sigma_g
        c2, c3 = TIER_FACTORS[Tier(rng.integers(3))]
        for core in (python_core, compiled_core):
            core.set_thresholds(sigma_c2=c2 * sigma, sigma_c3=c3 * sigma, hysteresis=0.0)
        stamp_ns = int(rng.integers(-2**31 * 10**9, 2**31 * 10**9)) if k % 7 else -1
        world = FRAMES[k % len(FRAMES)]
        reduced, asks = bool(rng.random() < 0.8), bool(rng.random() < 0.3)

        tick = python_core.step(q, v)
        out = compiled_core.step_cdr(q, v, stamp_ns, world, reduced_dynamics=reduced)
        where = f'{name} step {k} ({tick.tier.name})'
        assert out.tier is tick.tier and out.sigma_g == tick.sigma_g, where
        assert out.conditioning == writer.conditioning(tick, stamp_ns), where
        assert out.self_motion == writer.self_motion(tick, stamp_ns), where
        if reduced:
            assert out.reduced_dynamics == writer.reduced_dynamics(
                tick, stamp_ns, world, q[:7], v[:6]), where
        else:
            assert out.reduced_dynamics is None, where
        if asks:
            for _ in range(1 + k % 2):
                last = compiled_core.last_tick()
                _assert_ticks_equal(tick, last)
                assert not last.j_oplus_inv.flags.writeable or not tick.frozen, where
            asked += 1
        tiers.add(tick.tier)
    assert tiers == set(Tier) and asked > 0, (tiers, asked)


def test_step_cdr_refuses_a_state_as_step_does_and_then_has_no_last_tick(core):
    q = np.zeros(7 + core.n)
    q[6] = 1.0
    v = np.zeros(6 + core.n)
    assert core.last_tick() is None
    core.step_cdr(q, v, 0, 'world')
    assert core.last_tick() is not None
    v[7] = np.nan
    with pytest.raises(InvalidStateError) as by_step:
        core.step(q, v)
    with pytest.raises(InvalidStateError) as by_step_cdr:
        core.step_cdr(q, v, 0, 'world')
    assert by_step_cdr.value.reason == by_step.value.reason == 'nan'
    assert core.last_tick() is None
    v[7] = 0.0
    core.step_cdr(q, v, 0, 'world')
    core.reset()
    assert core.last_tick() is None
    core.step_cdr(q, v, 0, 'world')
    core.step(q, v)
    assert core.last_tick() is None
    core.step_cdr(q, v, 0, 'world')
    core.set_thresholds(sigma_c2=0.05)
    assert core.last_tick() is None


@pytest.mark.parametrize('name', ROBOTS)
def test_step_cdr_parts_writes_the_bytes_of_step_cdr(name):
    """``step_cdr_parts`` (q and v put together by the compiled tick) against ``step_cdr`` of
    their concatenation, on two cores taking the same states: float64 parts as the session
    gives them, and parts it puts together the readable way (lists, a quaternion off unit
    norm that validation normalises); a NaN refused by both for the same reason."""
    robot = load_robot(name)
    thresholds = SUGGESTED_THRESHOLDS.get(name, SUGGESTED_THRESHOLDS['panda'])
    whole, parts = DynamicsCore(robot, **thresholds), DynamicsCore(robot, **thresholds)
    rng = np.random.default_rng(31)
    for k, (q, v) in enumerate(_states(robot, rng)):
        if k % 5 == 1:
            q[3:7] *= 1.0 + 5e-4
        split = (q[:7], v[:6], q[7:], v[6:])
        if k % 5 == 2:
            split = tuple(part.tolist() for part in split)
        stamp_ns, world, reduced = k * 1_000_000, FRAMES[k % len(FRAMES)], k % 3 != 0
        a = whole.step_cdr(q, v, stamp_ns, world, reduced_dynamics=reduced)
        b = parts.step_cdr_parts(*split, stamp_ns, world, reduced_dynamics=reduced)
        assert (b.conditioning, b.self_motion, b.reduced_dynamics, b.tier, b.sigma_g) == (
            a.conditioning, a.self_motion, a.reduced_dynamics, a.tier, a.sigma_g), (name, k)
        if k % 11 == 0:
            _assert_ticks_equal(whole.last_tick(), parts.last_tick())
    q_arm = q[7:].copy()
    q_arm[0] = np.nan
    for step in (lambda: whole.step_cdr(np.concatenate((q[:7], q_arm)), v, 0, 'world'),
                 lambda: parts.step_cdr_parts(q[:7], v[:6], q_arm, v[6:], 0, 'world')):
        with pytest.raises(InvalidStateError) as info:
            step()
        assert info.value.reason == 'nan'
    assert parts.last_tick() is None
