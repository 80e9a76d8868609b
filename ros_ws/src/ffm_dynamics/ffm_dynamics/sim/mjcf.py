# SPDX-License-Identifier: Apache-2.0
"""The MuJoCo model of a free-flying robot, generated from its Pinocchio model.

The simulator must run exactly the robot the dynamics node loads, so the MJCF is written from
the ``pinocchio.Model`` that :func:`ffm_dynamics.core.load_robot` returns (locked joints
already removed, base inertia override already applied), not from the URDF a second time:

- one MuJoCo body per Pinocchio joint, named after the joint's link (:func:`_link_name`);
  the body frame is the joint frame, placed by ``model.jointPlacements`` (``pos``, ``quat``
  w-first) in its parent's frame;
- the body's inertial is the joint's ``model.inertias`` entry (mass [kg], CoM [m] and the full
  inertia about the CoM [kg m^2], all in the joint frame), which already merges the links
  fixed to that joint;
- a ``freejoint`` at the base; for the arm, ``hinge`` or ``slide`` joints with the Pinocchio
  joint's axis (read from its motion subspace), since ``load_robot`` leaves only 1-DOF
  revolute, continuous and prismatic arm joints. A continuous joint (Pinocchio's unbounded
  revolute, configuration ``(cos, sin)``) is an unlimited hinge whose ``qpos`` is its angle,
  which is also what the core's ``q`` carries for it;
- no meshes, visuals or geoms at all (so no contacts), gravity off, no joint limits, no
  damping, friction loss or armature: the only forces are the joint torques of the tracker,
  which are internal, so linear and angular momentum are conserved.

Inertias MuJoCo would reject. MuJoCo's compiler refuses a moving body whose mass or principal
inertia is below ``mjMINVAL`` (1e-15), or whose principal inertia breaks the triangle
inequality A + B >= C, and its ``balanceinertia`` option would alter the robot. Such
inertias are legal for Pinocchio (a massless intermediate link is common in URDFs, and a
rounded URDF inertia may violate the inequality by a little). The dynamics are defined for
them all the same, so this module does not balance anything: such a body is compiled with a
unit placeholder inertial, which is then overwritten in the compiled ``mjModel`` by the exact
mass, CoM, principal axes and moments, after which ``mj_setConst`` recomputes the derived
constants. The simulated robot is therefore always exactly the Pinocchio model.
"""

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
import pinocchio as pin

#: MuJoCo's compiler threshold on masses and principal inertias (mjMINVAL in mjtnum.h).
MJ_MINVAL = 1e-15

#: Margins that make the acceptance test below stricter than MuJoCo's own, so a borderline
#: inertia takes the exact-overwrite path instead of failing to compile.
_MIN_MARGIN = 1e3
_TRIANGLE_MARGIN = 1e-9

INTEGRATORS = ('RK4', 'implicit', 'implicitfast', 'Euler')


@dataclass(frozen=True)
class MjRobot:
    """A compiled MuJoCo model and how its coordinates map to the Pinocchio model's.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        xml: the MJCF text it was compiled from (placeholder inertials included).
        base_body: MuJoCo id of the free-flying base body.
        joint_bodies: MuJoCo body id of each Pinocchio joint (index 0: the world, 0).
        base_frame: name of the base link (Pinocchio BODY frame of the root joint).
        joint_names: the arm joints, in Pinocchio's velocity order.
        qpos_adr: for each arm joint, its index in MuJoCo's ``qpos``.
        dof_adr: for each arm joint, its index in MuJoCo's ``qvel``.
        pin_idx_q: for each arm joint, its index in the core's ``q`` (``7 + n`` entries, a
            continuous joint's angle like any revolute joint's; see
            :meth:`ffm_dynamics.core.RobotDescription.pinocchio_configuration`).
        pin_idx_v: for each arm joint, its index in Pinocchio's ``v``.
    """

    model: mujoco.MjModel
    xml: str
    base_body: int
    joint_bodies: np.ndarray
    base_frame: str
    joint_names: tuple
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    pin_idx_q: np.ndarray
    pin_idx_v: np.ndarray


def _num(values):
    """Format numbers for MJCF with round-trip precision."""
    return ' '.join(repr(float(x)) for x in np.ravel(values))


def _link_name(model, joint_id):
    """Return the name of the link a joint moves, else the joint's name.

    That is its first BODY frame not named ``world``: URDFs that bolt the robot to the ground
    (xarm7, ur5) start with a ``world`` link, which in a free-flying robot is just part of the
    base, and the name is reserved for the inertial frame (REP 105) and by MuJoCo.
    """
    for frame in model.frames:
        if (frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY
                and frame.name != 'world'):
            return frame.name
    return model.names[joint_id]


def base_frame_name(model):
    """Name of the base link of a free-flyer model (e.g. ``panda_link0``, ``link_base``)."""
    return _link_name(model, 1)


def _joint_kind(model, joint_id):
    """Return (MJCF joint type, unit axis in the joint frame) of a 1-DOF arm joint."""
    joint = model.joints[joint_id]
    name = model.names[joint_id]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise ValueError(
            f'joint {name!r} of type {joint.shortname()} cannot be simulated: only 1-DOF '
            'revolute, continuous and prismatic arm joints are supported')
    jdata = joint.createData()
    joint.calc(jdata, pin.neutral(model))
    motion = np.asarray(jdata.S).reshape(6)
    linear, angular = motion[:3], motion[3:]
    if np.linalg.norm(linear) < 1e-12 and np.linalg.norm(angular) > 0.0:
        return 'hinge', angular / np.linalg.norm(angular)
    if np.linalg.norm(angular) < 1e-12 and np.linalg.norm(linear) > 0.0:
        return 'slide', linear / np.linalg.norm(linear)
    raise ValueError(f'joint {name!r} of type {joint.shortname()} is neither a pure rotation '
                     'nor a pure translation and cannot be simulated')


def _principal(inertia):
    """Return (moments, quaternion w-first) of a 3x3 inertia: I = R diag(moments) R^T."""
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
    return moments, quat


def _mujoco_accepts(inertia):
    """Whether to give MuJoCo's compiler this ``pin.Inertia`` (a test stricter than its own)."""
    moments = np.linalg.eigvalsh(inertia.inertia)
    a, b, c = moments
    floor = _MIN_MARGIN * MJ_MINVAL
    return (inertia.mass >= floor and moments.min() >= floor
            and a + b >= c * (1.0 + _TRIANGLE_MARGIN))


def _inertial_xml(inertia):
    """Return the MJCF ``inertial`` element of a ``pin.Inertia`` (placeholder if rejected)."""
    if not _mujoco_accepts(inertia):
        return '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
    full = inertia.inertia
    full_attr = _num([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]])
    return (f'<inertial pos="{_num(inertia.lever)}" mass="{_num(inertia.mass)}" '
            f'fullinertia="{full_attr}"/>')


def mjcf_from_model(model, *, timestep=1e-3, integrator='RK4', name='ffm_robot'):
    """Return MJCF text for a Pinocchio model whose root joint is a free flyer.

    Bodies whose inertia MuJoCo would reject carry a unit placeholder inertial here;
    :func:`build_mujoco` writes their exact inertia into the compiled model.

    Args:
        model: ``pinocchio.Model`` with ``JointModelFreeFlyer`` as joint 1 (identity placement).
        timestep: physics time step [s].
        integrator: one of :data:`INTEGRATORS` (MuJoCo's names).
        name: the model's name.

    Raises:
        ValueError: the root is not a free flyer, or an arm joint is not a 1-DOF joint.
    """
    if model.njoints < 2 or model.joints[1].shortname() != 'JointModelFreeFlyer':
        raise ValueError('the model must have a JointModelFreeFlyer root joint')
    if not model.jointPlacements[1].isIdentity():
        raise ValueError('the free-flyer root joint must have an identity placement')
    if integrator not in INTEGRATORS:
        raise ValueError(f'integrator={integrator!r} is not one of {INTEGRATORS}')
    if not timestep > 0.0:
        raise ValueError(f'timestep={timestep!r} must be > 0 [s]')
    children = {i: [] for i in range(model.njoints)}
    for joint_id in range(2, model.njoints):
        children[model.parents[joint_id]].append(joint_id)

    def body(joint_id, indent):
        pad = ' ' * indent
        placement = model.jointPlacements[joint_id]
        quat = pin.Quaternion(placement.rotation).coeffs()
        lines = [f'{pad}<body name={quoteattr(_link_name(model, joint_id))} '
                 f'pos="{_num(placement.translation)}" '
                 f'quat="{_num([quat[3], quat[0], quat[1], quat[2]])}">']
        if joint_id == 1:
            lines.append(f'{pad}  <freejoint name={quoteattr(model.names[1])}/>')
        else:
            kind, axis = _joint_kind(model, joint_id)
            lines.append(f'{pad}  <joint name={quoteattr(model.names[joint_id])} type="{kind}" '
                         f'axis="{_num(axis)}" limited="false"/>')
        lines.append(f'{pad}  {_inertial_xml(model.inertias[joint_id])}')
        for child in children[joint_id]:
            lines.extend(body(child, indent + 2))
        lines.append(f'{pad}</body>')
        return lines

    header = [
        f'<mujoco model={quoteattr(name)}>',
        '  <compiler angle="radian" inertiafromgeom="false" balanceinertia="false" '
        'autolimits="false"/>',
        f'  <option timestep="{_num(timestep)}" integrator="{integrator}" gravity="0 0 0">',
        '    <flag contact="disable" gravity="disable"/>',
        '  </option>',
        '  <default><joint damping="0" armature="0" frictionloss="0" stiffness="0"/></default>',
        '  <worldbody>',
    ]
    return '\n'.join(header + body(1, 4) + ['  </worldbody>', '</mujoco>']) + '\n'


def _write_exact_inertias(mj_model, model, body_ids):
    """Overwrite the inertials MuJoCo was given placeholders for, then refresh constants."""
    changed = False
    for joint_id, body_id in body_ids.items():
        inertia = model.inertias[joint_id]
        if _mujoco_accepts(inertia):
            continue
        moments, quat = _principal(inertia.inertia)
        mj_model.body_mass[body_id] = inertia.mass
        mj_model.body_ipos[body_id] = inertia.lever
        mj_model.body_iquat[body_id] = quat
        mj_model.body_inertia[body_id] = moments
        changed = True
    if changed:
        mujoco.mj_setConst(mj_model, mujoco.MjData(mj_model))


def build_mujoco(model, *, timestep=1e-3, integrator='RK4'):
    """Compile the MuJoCo twin of a free-flyer Pinocchio model.

    Args:
        model: ``pinocchio.Model`` with a free-flyer root (e.g. ``load_robot(...).model``).
        timestep: physics time step [s].
        integrator: MuJoCo integrator name, one of :data:`INTEGRATORS`.

    Returns:
        An :class:`MjRobot` with the compiled model and the index maps between the two.
    """
    xml = mjcf_from_model(model, timestep=timestep, integrator=integrator)
    mj_model = mujoco.MjModel.from_xml_string(xml)
    body_ids = {j: mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, _link_name(model, j))
                for j in range(1, model.njoints)}
    _write_exact_inertias(mj_model, model, body_ids)
    arm = range(2, model.njoints)
    mj_joint = [mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, model.names[j])
                for j in arm]
    return MjRobot(
        model=mj_model,
        xml=xml,
        base_body=body_ids[1],
        joint_bodies=np.array([0] + [body_ids[j] for j in range(1, model.njoints)], dtype=int),
        base_frame=base_frame_name(model),
        joint_names=tuple(model.names[j] for j in arm),
        qpos_adr=np.array([mj_model.jnt_qposadr[j] for j in mj_joint], dtype=int),
        dof_adr=np.array([mj_model.jnt_dofadr[j] for j in mj_joint], dtype=int),
        pin_idx_q=np.array([model.joints[j].idx_v + 1 for j in arm], dtype=int),
        pin_idx_v=np.array([model.joints[j].idx_v for j in arm], dtype=int),
    )
