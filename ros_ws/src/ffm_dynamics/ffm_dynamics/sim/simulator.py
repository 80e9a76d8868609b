# SPDX-License-Identifier: Apache-2.0
"""MuJoCo simulation of a free-flying robot, with its state in Pinocchio's conventions.

State exchanged with callers (REP 103, SI units), as in :mod:`ffm_dynamics.core.state`:

- ``q = [p_wb (3), quaternion x y z w (4), q_arm (n)]``: base position in the world [m],
  base orientation R_wb, arm joint positions [rad or m] in ``joint_names`` order (a
  continuous joint's angle, as the core's ``q``);
- ``v = [v_b (3), w_b (3), qdot (n)]``: base linear [m/s] and angular [rad/s] velocity of the
  base origin, **both in the base frame**, then the arm joint velocities.

MuJoCo's free joint differs, and the mapping is done here only:

- ``qpos[0:7] = [p_wb, quaternion w x y z]`` (w first);
- ``qvel[0:6] = [R_wb v_b, w_b]``: the linear velocity of the base origin **in the world
  frame**, the angular velocity in the base (local) frame.

So ``v_mj = T v`` with ``T = blockdiag(R_wb, E, E)``, and quantities dual to velocities map by
``T^T`` (the mass matrix: ``M_pin = T^T M_mj T``).

Integration: MuJoCo's RK4 with a 1 ms step by default. The joint torques are held constant
over a step; the only forces are those internal torques (no gravity, contacts, limits,
damping or armature; see :mod:`.mjcf`), so linear and angular momentum are conserved by the
physics and RK4's fourth-order error keeps the drift far below 1e-6 over minutes.
"""

import mujoco
import numpy as np

from .mjcf import build_mujoco

DEFAULT_TIMESTEP = 1e-3
DEFAULT_INTEGRATOR = 'RK4'


def _quat_wxyz_to_matrix(quat_wxyz):
    """Rotation matrix (3x3) of a unit quaternion given w first."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    return mat.reshape(3, 3)


class Simulator:
    """A free-flying robot in MuJoCo, driven by joint torques from an optional tracker.

    Args:
        robot: a robot description from :func:`ffm_dynamics.core.load_robot` (uses ``.model``
            and ``.joint_names``).
        timestep: physics step [s].
        integrator: MuJoCo integrator (``'RK4'``, ``'implicit'``, ``'implicitfast'``,
            ``'Euler'``).
        tracker: ``None`` (zero torques) or a callable
            ``tracker(t, q_arm, qdot_arm, mass_matrix, bias) -> tau``, called before every
            physics step with the arm state and the joint-space ``mass_matrix`` ((6+n)x(6+n))
            and ``bias`` forces (6+n), ordered ``[base (6), arm (n)]`` with the arm in
            ``joint_names`` order and the base in MuJoCo's coordinates; ``tau`` (n) [N m or N]
            is applied to the arm joints over that step.
    """

    def __init__(self, robot, *, timestep=DEFAULT_TIMESTEP, integrator=DEFAULT_INTEGRATOR,
                 tracker=None):
        self.robot = robot
        self.mj = build_mujoco(robot.model, timestep=timestep, integrator=integrator)
        if self.mj.joint_names != tuple(robot.joint_names):
            raise ValueError('MuJoCo and Pinocchio arm joints differ: '
                             f'{self.mj.joint_names} != {tuple(robot.joint_names)}')
        self.model = self.mj.model
        self.data = mujoco.MjData(self.model)
        self.tracker = tracker
        self.n = len(self.mj.joint_names)
        self._dofs = np.concatenate([np.arange(6), self.mj.dof_adr])
        self._full_m = np.zeros((self.model.nv, self.model.nv))
        self.effort = np.zeros(self.n)

    @property
    def timestep(self):
        """Physics step [s]."""
        return float(self.model.opt.timestep)

    @property
    def time(self):
        """Simulated time since the last reset [s]."""
        return float(self.data.time)

    @property
    def joint_names(self):
        """Arm joint names, in Pinocchio's velocity order."""
        return self.mj.joint_names

    @property
    def base_frame(self):
        """Name of the base link (the child frame of the base odometry)."""
        return self.mj.base_frame

    def set_state(self, q, v):
        """Set the state from Pinocchio's ``(q, v)`` (free-flyer conventions, see module)."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        quat_xyzw = q[3:7] / np.linalg.norm(q[3:7])
        quat_wxyz = np.array([quat_xyzw[3], quat_xyzw[0], quat_xyzw[1], quat_xyzw[2]])
        self.data.qpos[0:3] = q[0:3]
        self.data.qpos[3:7] = quat_wxyz
        self.data.qpos[self.mj.qpos_adr] = q[self.mj.pin_idx_q]
        self.data.qvel[0:3] = _quat_wxyz_to_matrix(quat_wxyz) @ v[0:3]
        self.data.qvel[3:6] = v[3:6]
        self.data.qvel[self.mj.dof_adr] = v[self.mj.pin_idx_v]
        mujoco.mj_forward(self.model, self.data)

    def state(self):
        """Return ``(q, v)`` in Pinocchio's free-flyer conventions (see module)."""
        quat_wxyz = self.data.qpos[3:7] / np.linalg.norm(self.data.qpos[3:7])
        q = np.empty(7 + self.n)
        v = np.empty(6 + self.n)
        q[0:3] = self.data.qpos[0:3]
        q[3:6] = quat_wxyz[1:4]
        q[6] = quat_wxyz[0]
        q[self.mj.pin_idx_q] = self.data.qpos[self.mj.qpos_adr]
        v[0:3] = _quat_wxyz_to_matrix(quat_wxyz).T @ self.data.qvel[0:3]
        v[3:6] = self.data.qvel[3:6]
        v[self.mj.pin_idx_v] = self.data.qvel[self.mj.dof_adr]
        return q, v

    def reset(self, q_arm, qdot_arm=None, *, base_position=(0.0, 0.0, 0.0),
              base_quaternion_xyzw=(0.0, 0.0, 0.0, 1.0), com_velocity=(0.0, 0.0, 0.0)):
        """Start over at time 0 with the given arm state, zero angular momentum and the
        linear momentum of a CoM moving at ``com_velocity`` (world frame) [m/s].

        The base velocity is the one that makes the total linear and angular momentum zero
        given the arm's joint velocities ``qdot_arm`` [rad/s or m/s] (default zero): MuJoCo's
        mass-matrix rows of the free joint are the generalized momenta conjugate to its
        coordinates, i.e. the linear momentum (world frame) and the angular momentum about
        the base origin (base frame). The linear one is set to ``m v_c`` and the one about
        the base origin to ``p_bc x m v_c``, which is zero angular momentum about the CoM.
        """
        q_arm = np.asarray(q_arm, dtype=float)
        qdot_arm = np.zeros(self.n) if qdot_arm is None else np.asarray(qdot_arm, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        q = np.concatenate([base_position, base_quaternion_xyzw, q_arm])
        self.set_state(q, np.concatenate([np.zeros(6), qdot_arm]))
        mujoco.mj_fullM(self.model, self.data, self._full_m)
        rhs = -self._full_m[0:6, self.mj.dof_adr] @ qdot_arm
        linear = self.total_mass() * np.asarray(com_velocity, dtype=float)
        p_bc_world = self.data.subtree_com[self.mj.base_body] - self.data.qpos[0:3]
        rhs[0:3] += linear
        rhs[3:6] += _quat_wxyz_to_matrix(self.data.qpos[3:7]).T @ np.cross(p_bc_world, linear)
        self.data.qvel[0:6] = np.linalg.solve(self._full_m[0:6, 0:6], rhs)
        mujoco.mj_forward(self.model, self.data)
        self.effort = np.zeros(self.n)

    def apply(self, joint_torques, base_torque):
        """Hold arm torques (n) [N m or N] and a base torque (3, base frame) [N m] over the
        next steps (without a tracker). MuJoCo's free-joint angular velocity is in the base
        frame, so its generalized force is the base-frame torque as given."""
        self.effort = np.array(joint_torques, dtype=float)
        self.data.qfrc_applied[self.mj.dof_adr] = self.effort
        self.data.qfrc_applied[3:6] = base_torque

    def step(self, count=1):
        """Advance ``count`` physics steps, asking the tracker for torques before each."""
        for _ in range(count):
            if self.tracker is not None:
                mujoco.mj_forward(self.model, self.data)
                mujoco.mj_fullM(self.model, self.data, self._full_m)
                self.effort = np.asarray(self.tracker(
                    self.data.time, self.data.qpos[self.mj.qpos_adr],
                    self.data.qvel[self.mj.dof_adr],
                    self._full_m[np.ix_(self._dofs, self._dofs)],
                    self.data.qfrc_bias[self._dofs]), dtype=float)
                self.data.qfrc_applied[self.mj.dof_adr] = self.effort
            mujoco.mj_step(self.model, self.data)

    def total_mass(self):
        """Total mass of the robot [kg]."""
        return float(self.model.body_subtreemass[self.mj.base_body])
