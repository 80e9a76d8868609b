# SPDX-License-Identifier: Apache-2.0
"""MuJoCo's own physics of a :class:`~ffm_dynamics.sim.simulator.Simulator`, in Pinocchio's
conventions, for tests that check the simulator and the core against each other.

Velocities: Pinocchio's free-flyer order and frames (base twist in the base frame, SI);
MuJoCo's free joint has its linear velocity in the world frame, so ``v_mj = T v_pin`` with
``T = blockdiag(R_wb, E, E)``.
"""

import mujoco
import numpy as np

from ffm_dynamics.sim.simulator import _quat_wxyz_to_matrix


def mass_matrix(sim) -> np.ndarray:
    """Joint-space inertia in Pinocchio's velocity coordinates, (6+n)x(6+n) [SI]:
    ``M_pin = T^T M_mj T``, ``M_mj`` from ``mj_fullM`` reordered to Pinocchio's order."""
    mujoco.mj_forward(sim.model, sim.data)
    full = np.zeros((sim.model.nv, sim.model.nv))
    mujoco.mj_fullM(sim.model, sim.data, full)
    order = np.empty(6 + sim.n, dtype=int)
    order[0:6] = np.arange(6)
    order[sim.mj.pin_idx_v] = sim.mj.dof_adr
    quat_wxyz = sim.data.qpos[3:7] / np.linalg.norm(sim.data.qpos[3:7])
    transform = np.eye(6 + sim.n)
    transform[0:3, 0:3] = _quat_wxyz_to_matrix(quat_wxyz)
    return transform.T @ full[np.ix_(order, order)] @ transform


def _subtree(sim):
    mujoco.mj_forward(sim.model, sim.data)
    mujoco.mj_subtreeVel(sim.model, sim.data)


def com(sim) -> np.ndarray:
    """System centre of mass in the world frame [m] (MuJoCo's ``subtree_com``)."""
    _subtree(sim)
    return sim.data.subtree_com[sim.mj.base_body].copy()


def com_velocity(sim) -> np.ndarray:
    """System CoM velocity in the world frame [m/s] (MuJoCo's ``subtree_linvel``)."""
    _subtree(sim)
    return sim.data.subtree_linvel[sim.mj.base_body].copy()


def momentum(sim):
    """(linear [kg m/s], angular about the CoM [kg m^2/s]), both in the world frame."""
    _subtree(sim)
    body = sim.mj.base_body
    return sim.total_mass() * sim.data.subtree_linvel[body], sim.data.subtree_angmom[body].copy()
