# SPDX-License-Identifier: Apache-2.0
"""The scripted pass near a singularity, its tracker, and the three tiers it drives the core
through at the core's suggested thresholds (offline: the simulator stepped, core.step called
at the simulator's 500 Hz publish rate)."""

import numpy as np
import pytest

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, Tier
from ffm_dynamics.sim import (
    ComputedTorqueTracker,
    Simulator,
    SingularityPass,
    plan_pass,
    turning_depth,
)


def test_pass_derivatives_match_finite_differences():
    motion = SingularityPass(np.array([0.5, -1.0]), np.array([0.0, 0.3]), 0.8, period=3.0)
    h = 1e-5
    for t in np.linspace(0.0, 6.0, 37):
        q, qd, qdd = motion.sample(t)
        # Central differences: error ~h^2 |q'''| ~ 1e-10 at these speeds.
        np.testing.assert_allclose(qd, (motion.sample(t + h)[0] - motion.sample(t - h)[0])
                                   / (2 * h), atol=1e-8)
        np.testing.assert_allclose(qdd, (motion.sample(t + h)[1] - motion.sample(t - h)[1])
                                   / (2 * h), atol=1e-7)
    np.testing.assert_allclose(motion.sample(0.0)[0], motion.home)
    np.testing.assert_allclose(motion.sample(1.5)[0], motion.point(0.8))
    np.testing.assert_allclose(motion.sample(1.5)[1], 0.0, atol=1e-15)


def test_turning_depth_finds_the_first_crossing():
    # sigma falls linearly from 1 at home to 0 at s = 0.5, then rises again.
    def sigma_of(q):
        return abs(1.0 - 2.0 * q[0])

    depth = turning_depth(sigma_of, [0.0], [1.0], 0.1)
    assert depth == pytest.approx(0.45, abs=1e-12)
    assert turning_depth(sigma_of, [0.0], [0.2], 0.1) == 1.0
    with pytest.raises(ValueError, match='home'):
        turning_depth(sigma_of, [0.5], [1.0], 0.1)


def test_tracker_follows_the_pass(panda_bus):
    motion = plan_pass(panda_bus, name='panda', period=4.0)
    sim = Simulator(panda_bus, tracker=ComputedTorqueTracker(motion))
    sim.reset(motion.home)
    worst = 0.0
    while sim.time < 4.0 - 1e-9:
        sim.step(5)
        worst = max(worst, np.abs(sim.state()[0][7:] - motion.sample(sim.time)[0]).max())
    # Exact model, torque held over each 1 ms step: an error of order dt^2 |qddd| ~ 1e-6.
    assert worst < 1e-5


@pytest.mark.parametrize('name', ['panda', 'xarm7', 'ur5'])
def test_the_pass_drives_the_core_through_all_three_tiers(name, load_case):
    robot = load_case(name, 'bus')
    thresholds = SUGGESTED_THRESHOLDS[name]
    motion = plan_pass(robot, name=name)
    sim = Simulator(robot, tracker=ComputedTorqueTracker(motion))
    sim.reset(motion.home)
    core = DynamicsCore(robot, **thresholds)
    tiers = []
    while sim.time < motion.period - 1e-9:
        sim.step(2)
        tiers.append(core.step(*sim.state()).tier)
    visited = [tiers[0]] + [b for a, b in zip(tiers, tiers[1:]) if b != a]
    counts = {tier.name: tiers.count(tier) for tier in Tier}
    print(f'{name}: tiers visited {[t.name for t in visited]}, ticks {counts}')
    assert visited == [Tier.EXACT, Tier.DAMPED, Tier.FROZEN, Tier.DAMPED, Tier.EXACT]
    # Each tier lasts a visible while at 500 Hz (at least 0.1 s), not a one-tick blip.
    assert min(counts.values()) >= 50
