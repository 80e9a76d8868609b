# SPDX-License-Identifier: Apache-2.0
"""The scripted arm motion of the simulator and the torque tracker that follows it.

The motion runs along a straight line in joint space from a ``home`` configuration toward a
``target`` one (by default the all-zero configuration, a stretched arm, singular for the
panda, xarm7 and ur5) and back, periodically:

    q(t) = home + s(t) (target - home),   s(t) = depth (1 - cos(2 pi t / period)) / 2,

so it starts at rest at ``home``, turns at ``s = depth`` at ``t = period / 2`` (velocity zero
there, the longest dwell) and is back home at rest after each period. ``depth`` is where the
core's ``sigma_G`` first falls to ``sigma_turn`` along the line (:func:`turning_depth`): with
``sigma_turn`` below the freeze threshold ``sigma_c3`` and ``home`` above ``sigma_c2``, every
period crosses the exact, damped and frozen tiers and comes back, without touching the exact
singularity. Joint positions are in rad (revolute) or m (prismatic), time in s.

A robot with several end effectors has one such pass per EE, played in turn
(:class:`TakingTurns`): in pass i only the joints of EE i's own chain (those that move no
other EE's frame) run from ``home`` toward their ``target`` values and back, the shared
joints (a torso) and the other arms holding ``home``; each pass turns where ``sigma_G`` reaches
``sigma_turn`` along its own line.
"""

import math
from dataclasses import dataclass

import numpy as np

from ffm_dynamics.core import DynamicsCore

#: Home configurations of the robots known by name [rad]: well-conditioned, elbow bent.
HOME_CONFIGURATIONS = {
    'panda': (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
    'xarm7': (0.0, -0.6, 0.0, 1.0, 0.0, 1.6, 0.0),
    'ur5': (0.0, -1.2, 1.8, -2.0, -1.57, 0.0),
    # Both arms bent the same way (left_*, then right_*).
    'baxter': (0.0, -0.55, 0.0, 1.2, 0.0, 0.9, 0.0) * 2,
    # Torso lift half-way, then the left and the right arm bent as mirror images.
    'tiago_pro': (0.15, 0.5, -0.6, 0.0, -1.4, 0.0, 0.8, 0.0,
                  -0.5, -0.6, 0.0, -1.4, 0.0, 0.8, 0.0),
    # Legs and torso straight, the arms bent as mirror images.
    'talos': (0.0,) * 14 + (0.2, 0.5, 0.0, -1.2, 0.0, 0.3, 0.0)
             + (-0.2, -0.5, 0.0, -1.2, 0.0, 0.3, 0.0),
}

DEFAULT_PERIOD = 10.0
DEFAULT_SIGMA_TURN = 0.005
DEFAULT_KP = 400.0
DEFAULT_KD = 40.0


@dataclass(frozen=True)
class SingularityPass:
    """The periodic joint-space motion ``home -> home + depth (target - home) -> home``.

    Attributes:
        home: start and end configuration (n,) [rad or m].
        target: the configuration the line points to (n,) [rad or m].
        depth: the turning fraction of the way to ``target``, in (0, 1].
        period: duration of one pass there and back [s].
    """

    home: np.ndarray
    target: np.ndarray
    depth: float
    period: float = DEFAULT_PERIOD

    def __post_init__(self):
        """Validate the shapes and ranges."""
        if np.shape(self.home) != np.shape(self.target) or np.ndim(self.home) != 1:
            raise ValueError('home and target must be joint vectors of the same length')
        if not 0.0 < self.depth <= 1.0:
            raise ValueError(f'depth={self.depth!r} must be in (0, 1]')
        if not self.period > 0.0:
            raise ValueError(f'period={self.period!r} must be > 0 [s]')

    @property
    def depths(self):
        """The turning fraction of each pass: ``(depth,)``."""
        return (self.depth,)

    def point(self, fraction):
        """Configuration at ``fraction`` of the way from home to target (n,)."""
        return self.home + fraction * (self.target - self.home)

    def sample(self, t):
        """Return the desired ``(q, qdot, qddot)`` at time ``t`` [s], each (n,)."""
        omega = 2.0 * math.pi / self.period
        half = 0.5 * self.depth
        s = half * (1.0 - math.cos(omega * t))
        s_dot = half * omega * math.sin(omega * t)
        s_ddot = half * omega * omega * math.cos(omega * t)
        delta = self.target - self.home
        return self.home + s * delta, s_dot * delta, s_ddot * delta


@dataclass(frozen=True)
class TakingTurns:
    """Passes (:class:`SingularityPass`) of one ``home`` played one after another, then again:
    pass ``k`` runs over ``[k T, (k + 1) T)`` of each cycle of ``len(passes) T``, ``T`` their
    common period. Each starts and ends at rest at ``home``, so the joins are smooth."""

    passes: tuple

    def __post_init__(self):
        """Validate: one or more passes with one home and one period."""
        if not self.passes:
            raise ValueError('TakingTurns needs at least one pass')
        first = self.passes[0]
        for other in self.passes[1:]:
            if not np.array_equal(other.home, first.home) or other.period != first.period:
                raise ValueError('the passes taking turns must share their home and period')

    @property
    def home(self):
        """Start and end configuration (n,) [rad or m]."""
        return self.passes[0].home

    @property
    def period(self):
        """Duration of one pass [s] (a whole cycle is ``len(passes)`` times longer)."""
        return self.passes[0].period

    @property
    def depths(self):
        """The turning fraction of each pass, in turn order."""
        return tuple(p.depth for p in self.passes)

    def sample(self, t):
        """Return the desired ``(q, qdot, qddot)`` at time ``t`` [s], each (n,)."""
        k = math.floor(t / self.period)
        return self.passes[k % len(self.passes)].sample(t - k * self.period)


def own_joints(robot):
    """For each EE of ``robot``, the indices (into ``joint_names``) of the arm joints that
    move its frame and no other EE's: the arm of that EE alone."""
    model = robot.model
    chains = [set(model.supports[model.frames[fid].parentJoint]) for fid in robot.ee_frame_ids]
    out = []
    for i, chain in enumerate(chains):
        others = set().union(*(c for k, c in enumerate(chains) if k != i))
        out.append(tuple(j - 2 for j in sorted(chain - others) if j >= 2))
    return tuple(out)


def turning_depth(sigma_of, home, target, sigma_turn, *, samples=400):
    """The first fraction of the way from ``home`` to ``target`` where ``sigma_G <= sigma_turn``.

    Args:
        sigma_of: callable ``sigma_of(q_arm) -> sigma_G`` (e.g. :func:`core_sigma`).
        home, target: the line's ends (n,) [rad or m].
        sigma_turn: the ``sigma_G`` to turn at (units of ``sigma_G``).
        samples: grid size along the line before the crossing is refined by bisection.

    Returns:
        The fraction in (0, 1]; 1.0 (the target itself) if the line never gets that low.

    Raises:
        ValueError: ``home`` is already at or below ``sigma_turn``.
    """
    home = np.asarray(home, dtype=float)
    target = np.asarray(target, dtype=float)

    def sigma(fraction):
        return sigma_of(home + fraction * (target - home))

    if sigma(0.0) <= sigma_turn:
        raise ValueError(f'the home configuration has sigma_G <= sigma_turn = {sigma_turn}')
    grid = np.linspace(0.0, 1.0, samples + 1)
    for low, high in zip(grid[:-1], grid[1:]):
        if sigma(high) <= sigma_turn:
            for _ in range(50):
                mid = 0.5 * (low + high)
                low, high = (mid, high) if sigma(mid) > sigma_turn else (low, mid)
            return float(high)
    return 1.0


def core_sigma(core):
    """``sigma_of(q_arm) -> sigma_G`` from a :class:`~ffm_dynamics.core.DynamicsCore`.

    The base sits at the origin with identity attitude and everything is at rest:
    ``sigma_G`` depends on the arm configuration only. The core is reset before each call.
    """
    def sigma_of(q_arm):
        q_arm = np.asarray(q_arm, dtype=float)
        core.reset()
        q = np.concatenate([np.zeros(6), [1.0], q_arm])
        return float(core.step(q, np.zeros(6 + q_arm.shape[0])).sigma_g)

    return sigma_of


class ComputedTorqueTracker:
    """Computed-torque control of the arm of a free-floating robot, with PD feedback.

    With the base unactuated, the dynamics ``M a + h = [0; tau]`` split into base (b) and arm
    (a) blocks give, for a commanded joint acceleration ``qdd_c``, the base acceleration
    ``a_b = -M_bb^-1 (M_ba qdd_c + h_b)`` and the torque ``tau = M_ab a_b + M_aa qdd_c + h_a``.
    ``qdd_c = qdd_d + kd (qd_d - qd) + kp (q_d - q)``; the error dynamics are then
    ``e'' + kd e' + kp e = 0`` (the defaults: 20 rad/s, critically damped). The base
    coordinates of ``M`` and ``h`` may be any (a change of base coordinates leaves a zero base
    force zero), so MuJoCo's own are used directly.

    Args:
        trajectory: an object with ``sample(t) -> (q, qdot, qddot)``.
        kp: position gain [1/s^2]. kd: velocity gain [1/s].
    """

    def __init__(self, trajectory, *, kp=DEFAULT_KP, kd=DEFAULT_KD):
        self.trajectory = trajectory
        self.kp = float(kp)
        self.kd = float(kd)

    def __call__(self, t, q_arm, qdot_arm, mass_matrix, bias):
        """Joint torques (n,) [N m or N] at time ``t`` [s] (see :class:`Simulator`)."""
        q_d, qd_d, qdd_d = self.trajectory.sample(t)
        qdd_c = qdd_d + self.kd * (qd_d - qdot_arm) + self.kp * (q_d - q_arm)
        m_bb = mass_matrix[:6, :6]
        m_ba = mass_matrix[:6, 6:]
        a_b = -np.linalg.solve(m_bb, m_ba @ qdd_c + bias[:6])
        return mass_matrix[6:, :6] @ a_b + mass_matrix[6:, 6:] @ qdd_c + bias[6:]


def plan_pass(robot, *, home=None, target=None, sigma_turn=DEFAULT_SIGMA_TURN,
              period=DEFAULT_PERIOD, name=None):
    """The :class:`SingularityPass` of a robot, turning where ``sigma_G`` reaches ``sigma_turn``;
    for several EEs, the :class:`TakingTurns` of one pass per EE (see the module), each moving
    that EE's own joints from ``home`` toward their ``target`` values.

    Args:
        robot: a description from :func:`ffm_dynamics.core.load_robot`.
        home: start configuration (n,) [rad or m]; default ``HOME_CONFIGURATIONS[name]``.
        target: the line's far end (n,); default all zeros (a stretched arm).
        sigma_turn: ``sigma_G`` at the turning point; the default is half the suggested
            ``sigma_c3`` (0.01) of the shipped robots, so the frozen tier is entered.
        period: duration of one pass [s] (of each EE's, for several).
        name: the robot's name, to look its home up.

    Raises:
        ValueError: no home given for a robot without a default, a wrong length, or a home
            already at or below ``sigma_turn``.
    """
    if home is None:
        if name not in HOME_CONFIGURATIONS:
            which = 'a robot loaded from a URDF' if name is None else f'robot {name!r}'
            raise ValueError(f'home is required for {which}: defaults exist for '
                             f'{", ".join(sorted(HOME_CONFIGURATIONS))} only')
        home = HOME_CONFIGURATIONS[name]
    home = np.asarray(home, dtype=float)
    target = np.zeros(robot.n) if target is None else np.asarray(target, dtype=float)
    for label, value in (('home', home), ('target', target)):
        if value.shape != (robot.n,):
            raise ValueError(f'{label} has {value.size} values; the robot has {robot.n} '
                             f'joints {list(robot.joint_names)}')
    # sigma_G does not depend on the tier thresholds; any valid ones do.
    core = DynamicsCore(robot, sigma_c2=0.04, sigma_c3=0.01, lambda_j=0.02)
    if robot.m == 1:
        depth = turning_depth(core_sigma(core), home, target, sigma_turn)
        return SingularityPass(home, target, depth, period)
    passes = []
    for joints in own_joints(robot):
        arm_target = home.copy()
        arm_target[list(joints)] = target[list(joints)]
        depth = turning_depth(core_sigma(core), home, arm_target, sigma_turn)
        passes.append(SingularityPass(home, arm_target, depth, period))
    return TakingTurns(tuple(passes))
