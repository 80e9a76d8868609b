# SPDX-License-Identifier: Apache-2.0
"""MuJoCo's conventions against Pinocchio's: tested, not assumed.

MuJoCo's free joint stores the quaternion w first and the linear velocity of the body origin
in the world frame (angular in the body frame); Pinocchio's free flyer stores the quaternion
x y z w and both velocities in the base frame. The simulator converts between the two; these
tests check the conversion against quantities each engine computes on its own: poses, body
velocities, the joint-space mass matrix, the centre of mass and its velocity.

Tolerance 1e-9 relative (the issue's figure) everywhere the engines compute the same physical
quantity by different algorithms: both are exact in floating point, observed agreement is
~1e-15, so 1e-9 leaves six orders of magnitude for round-off on conditioned inputs while any
convention error (a transposed rotation, a swapped quaternion order, a world/body velocity
mix-up) gives errors of order 1.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import DynamicsCore, load_robot
from ffm_dynamics.sim import Simulator, build_mujoco
from helpers.mujoco_physics import com, com_velocity, mass_matrix

REL = 1e-9


def rel_err(actual, expected):
    """Largest absolute difference relative to the largest magnitude of ``expected``."""
    return np.max(np.abs(actual - expected)) / max(np.max(np.abs(expected)), 1e-300)


@pytest.fixture(scope='module')
def setup(any_robot):
    return any_robot, Simulator(any_robot), any_robot.model.createData()


def test_state_round_trip(setup, random_states):
    robot, sim, _ = setup
    for q, v in random_states(robot.model, 50, seed=1):
        sim.set_state(q, v)
        q_back, v_back = sim.state()
        # Two rotations by the same matrix and its transpose: a few ulps.
        np.testing.assert_allclose(q_back, q, rtol=0, atol=1e-14)
        np.testing.assert_allclose(v_back, v, rtol=0, atol=1e-13)


def test_free_joint_quaternion_is_w_first(setup, random_states):
    robot, sim, data = setup
    for q, v in random_states(robot.model, 20, seed=2):
        sim.set_state(q, v)
        pin.forwardKinematics(robot.model, data, q)
        body = sim.mj.base_body
        np.testing.assert_allclose(sim.data.qpos[3:7], [q[6], q[3], q[4], q[5]], atol=1e-15)
        np.testing.assert_allclose(sim.data.xmat[body].reshape(3, 3), data.oMi[1].rotation,
                                   atol=1e-14)
        np.testing.assert_allclose(sim.data.xpos[body], data.oMi[1].translation, atol=1e-14)


def test_free_joint_linear_velocity_is_world_frame(setup, random_states):
    robot, sim, _ = setup
    for q, v in random_states(robot.model, 20, seed=3):
        sim.set_state(q, v)
        rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        np.testing.assert_allclose(sim.data.qvel[0:3], rotation @ v[0:3], atol=1e-13)
        np.testing.assert_allclose(sim.data.qvel[3:6], v[3:6], atol=0)


def test_every_body_velocity_matches_pinocchio(setup, random_states):
    """MuJoCo's own body twists (mj_objectVelocity, local frame) equal Pinocchio's (LOCAL)."""
    robot, sim, data = setup
    model = robot.model
    twist = np.zeros(6)
    for q, v in random_states(model, 20, seed=4):
        sim.set_state(q, v)
        pin.forwardKinematics(model, data, q, v)
        for joint_id in range(1, model.njoints):
            mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_XBODY,
                                     sim.mj.joint_bodies[joint_id], twist, 1)
            expected = data.v[joint_id]
            # Speeds ~1 m/s and rad/s: a few hundred ulps of accumulated kinematics.
            np.testing.assert_allclose(twist[3:6], expected.linear, rtol=0, atol=1e-12)
            np.testing.assert_allclose(twist[0:3], expected.angular, rtol=0, atol=1e-12)


def test_mass_matrix_matches_crba(setup, random_states):
    robot, sim, data = setup
    worst = 0.0
    for q, v in random_states(robot.model, 100, seed=5):
        sim.set_state(q, v)
        worst = max(worst, rel_err(mass_matrix(sim), pin.crba(robot.model, data, q)))
    assert worst < REL, worst


def test_com_and_com_velocity_match_pinocchio(setup, random_states):
    robot, sim, data = setup
    for q, v in random_states(robot.model, 100, seed=6):
        sim.set_state(q, v)
        pin.centerOfMass(robot.model, data, q, v)
        # Absolute scale: positions ~1 m and speeds ~1 m/s, so relative to max(1, |x|).
        assert np.max(np.abs(com(sim) - data.com[0])) < REL * max(1.0, np.abs(data.com[0]).max())
        assert np.max(np.abs(com_velocity(sim) - data.vcom[0])) < REL * max(
            1.0, np.abs(data.vcom[0]).max())
        assert abs(sim.total_mass() - data.mass[0]) < REL * data.mass[0]


def test_model_has_no_contacts_gravity_damping_armature_or_limits(panda_bus):
    mj = build_mujoco(panda_bus.model).model
    assert mj.ngeom == 0 and mj.nmesh == 0
    assert np.all(mj.opt.gravity == 0.0)
    assert np.all(mj.dof_damping == 0.0) and np.all(mj.dof_armature == 0.0)
    assert np.all(mj.dof_frictionloss == 0.0) and not np.any(mj.jnt_limited)
    assert mj.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


ODD_URDF = """<robot name="odd">
  <link name="bus"><inertial><origin xyz="0.1 0 0"/><mass value="50"/>
    <inertia ixx="5" iyy="6" izz="7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="bus"/><child link="ghost"/>
    <origin xyz="0 0 0.5" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <link name="ghost"/>
  <joint name="j2" type="revolute"><parent link="ghost"/><child link="rod"/>
    <origin xyz="0 0.2 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <link name="rod"><inertial><origin xyz="0 0 0.3" rpy="0.2 0.1 0"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.05" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <joint name="j3" type="prismatic"><parent link="rod"/><child link="tip"/>
    <origin xyz="0 0 0.6"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="tip"><inertial><mass value="0.5"/>
    <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>"""


def test_inertias_mujoco_rejects_are_simulated_exactly(random_states):
    """A massless link, a triangle-violating inertia and a point mass: still exact.

    Link ``ghost`` has no mass, ``rod``'s inertia breaks A + B >= C and ``tip`` is a point
    mass; MuJoCo's compiler refuses all three, the module compiles placeholders and writes
    the exact values back. Axes are unaligned and one joint is prismatic.
    """
    robot = load_robot(urdf_string=ODD_URDF, ee_frame='tip')
    sim = Simulator(robot)
    assert sim.mj.xml.count('diaginertia="1 1 1"') == 3
    data = robot.model.createData()
    for q, v in random_states(robot.model, 50, seed=7):
        sim.set_state(q, v)
        assert rel_err(mass_matrix(sim), pin.crba(robot.model, data, q)) < REL
        pin.centerOfMass(robot.model, data, q, v)
        assert np.max(np.abs(com(sim) - data.com[0])) < REL * max(1.0, np.abs(data.com[0]).max())


def test_mass_matrix_com_and_com_velocity_match_the_core(setup, random_states):
    """The same three quantities against what the dynamics node publishes (the core's Tick)."""
    robot, sim, _ = setup
    core = DynamicsCore(robot, sigma_c2=0.04, sigma_c3=0.01, lambda_j=0.02)
    for q, v in random_states(robot.model, 50, seed=8):
        sim.set_state(q, v)
        tick = core.step(q, v)
        rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        core_com = q[0:3] + rotation @ tick.p_bc
        assert rel_err(mass_matrix(sim), tick.m) < REL
        assert np.max(np.abs(com(sim) - core_com)) < REL * max(1.0, np.abs(core_com).max())
        assert np.max(np.abs(com_velocity(sim) - tick.v_c)) < REL * max(
            1.0, np.abs(tick.v_c).max())
        assert abs(sim.total_mass() - tick.mass) < REL * tick.mass
