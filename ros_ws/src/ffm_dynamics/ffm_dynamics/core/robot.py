# SPDX-License-Identifier: Apache-2.0
"""Loading a free-floating robot: arms on a free-flyer base, as a Pinocchio model.

The base body is the URDF's root link, attached to the world through a
``pinocchio.JointModelFreeFlyer``. A fixed-base URDF roots in an anchor (``world``,
``base_footprint``): a massless link fixed to the arm's base link. Such a root is dropped
(repeatedly), so that the floating base is the arm's real base link and never a frame named
like the world. Configuration and velocity follow Pinocchio's free-flyer
conventions (see :mod:`ffm_dynamics.core.state`). Only kinematics and inertias are read: no
geometry and no meshes are loaded. SI units throughout (REP 103).

A robot carries ``m >= 1`` end-effector frames, an ordered list (the row order of the core's
stacked EE blocks), and ``n`` arm joints, each with one velocity coordinate: revolute,
prismatic, or continuous (Pinocchio's unbounded revolute, whose configuration is
``(cos, sin)``: nq 2, nv 1). The core's state gives a continuous joint's *angle*, like any
revolute joint's, so that its configuration has ``7 + n`` entries whatever the joints;
:meth:`RobotDescription.pinocchio_configuration` makes Pinocchio's ``q`` from it.
"""

import importlib.metadata
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import (
    ParameterError,
    RobotConfigError,
    UnknownFrameError,
    UnknownJointError,
    UnknownRobotError,
)

__all__ = ['ONE_ARM', 'ROBOTS', 'RobotDescription', 'RobotSpec', 'TIP_RULE', 'check_counts',
           'chain_tips', 'example_urdf', 'load_robot']


@dataclass(frozen=True)
class RobotSpec:
    """A robot shipped by example-robot-data: URDF path inside its ``robots`` folder, default
    end-effector frames (in order) and joints locked by default."""

    urdf: str
    ee_frames: tuple
    locked_joints: tuple = ()

    @property
    def ee_frame(self) -> str:
        """The first default end-effector frame (the only one of a one-arm robot)."""
        return self.ee_frames[0]


def _gripper_joints(side):
    prefix = f'gripper_{side}_'
    return tuple(prefix + j for j in (
        'finger_joint', 'inner_finger_left_joint', 'fingertip_left_joint',
        'inner_finger_right_joint', 'fingertip_right_joint', 'outer_finger_right_joint'))


ROBOTS = {
    'panda': RobotSpec('panda_description/urdf/panda.urdf', ('panda_hand_tcp',),
                       ('panda_finger_joint1', 'panda_finger_joint2')),
    'xarm7': RobotSpec('xarm_description/urdf/xarm7.urdf', ('link_eef',)),
    'ur5': RobotSpec('ur_description/urdf/ur5_robot.urdf', ('tool0',)),
    # Two 7-joint arms (n 14, m 2, r 2); the head pan and the four finger joints locked.
    'baxter': RobotSpec('baxter_description/urdf/baxter.urdf',
                        ('left_gripper', 'right_gripper'),
                        ('head_pan', 'l_gripper_l_finger_joint', 'l_gripper_r_finger_joint',
                         'r_gripper_l_finger_joint', 'r_gripper_r_finger_joint')),
    # Two 7-joint arms on the shared torso lift (n 15, m 2, r 3); wheels, grippers, head locked.
    'tiago_pro': RobotSpec('tiago_pro_description/robots/tiago_pro.urdf',
                           ('arm_left_tool_link', 'arm_right_tool_link'),
                           ('wheel_front_left_joint', 'wheel_front_right_joint',
                            'wheel_rear_left_joint', 'wheel_rear_right_joint')
                           + _gripper_joints('left') + _gripper_joints('right')
                           + ('head_1_joint', 'head_2_joint')),
    # Legs, torso and arms (n 28, m 2, r 16); the two gripper joints and the head locked.
    'talos': RobotSpec('talos_data/robots/talos_reduced.urdf',
                       ('gripper_left_base_link', 'gripper_right_base_link'),
                       ('gripper_left_joint', 'gripper_right_joint', 'head_1_joint',
                        'head_2_joint')),
}
"""Robots known by name, each with its default end-effector frames and locked joints."""

ONE_ARM = ('panda', 'ur5', 'xarm7')
"""The robots of :data:`ROBOTS` with one end effector by default."""


@dataclass(frozen=True)
class RobotDescription:
    """A loaded robot.

    ``model`` is the ``pinocchio.Model`` (joint 1 the free-flyer root, the base body);
    ``joint_names`` the arm joints in velocity order (``v[6:]``); ``ee_frames`` the names of
    the ``m`` end-effector frames in order and ``ee_frame_ids`` their Pinocchio indices;
    ``source`` says where the model came from. Treat ``model`` as read-only.
    """

    model: pin.Model
    joint_names: tuple
    ee_frames: tuple
    ee_frame_ids: tuple
    source: str

    @property
    def ee_frame(self) -> str:
        """The first end-effector frame (the only one when m = 1)."""
        return self.ee_frames[0]

    @property
    def ee_frame_id(self) -> int:
        """Pinocchio index of :attr:`ee_frame`."""
        return self.ee_frame_ids[0]

    @property
    def n(self) -> int:
        """Number of arm joints (their velocity coordinates, ``v[6:]``)."""
        return len(self.joint_names)

    @property
    def m(self) -> int:
        """Number of end effectors."""
        return len(self.ee_frames)

    @property
    def r(self) -> int:
        """Redundancy ``n - 6 m``: the number of self-motion speeds (the core needs >= 0)."""
        return self.n - 6 * self.m

    @property
    def continuous_joints(self) -> tuple:
        """Indices into the arm joints (``joint_names``) of the continuous joints."""
        return tuple(i for i, j in enumerate(self.model.joints[2:]) if j.nq == 2)

    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's ``q`` (``model.nq``) from the core's ``q`` (``7 + n``, angles for the
        continuous joints): each continuous joint's angle becomes its ``(cos, sin)``. Returns
        ``q`` itself when the robot has no continuous joint."""
        cont = self.continuous_joints
        if not cont:
            return q
        out = np.empty(self.model.nq)
        src = 0
        for j, joint in enumerate(self.model.joints[1:]):
            dst = joint.idx_q
            if joint.nq == 2 and j >= 1:
                out[dst], out[dst + 1] = np.cos(q[src]), np.sin(q[src])
                src += 1
            else:
                out[dst:dst + joint.nq] = q[src:src + joint.nq]
                src += joint.nq
        return out

    @property
    def base_frame(self) -> str:
        """Name of the base body's frame (the URDF's root link once a fixed anchor is dropped),
        the frame of the base twist."""
        return next(f.name for f in self.model.frames
                    if f.type == pin.FrameType.BODY and f.parentJoint == 1)


def _robots_dir():
    """The ``robots`` folder of the installed example-robot-data package."""
    try:
        dist = importlib.metadata.distribution('example-robot-data')
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotConfigError(
            'robots by name need the example-robot-data package (pip install '
            'example-robot-data); or pass urdf_path= or urdf_string=', 'name') from exc
    for f in dist.files or ():
        if Path(f).parts[-3:] == ('share', 'example-robot-data', 'package.xml'):
            return Path(dist.locate_file(f)).parent / 'robots'
    raise RobotConfigError('example-robot-data is installed but its robots folder is missing',
                           'name')


def example_urdf(name: str) -> Path:
    """The URDF file of the example-robot-data robot ``name`` (a key of :data:`ROBOTS`)."""
    if name not in ROBOTS:
        several = sorted(set(ROBOTS) - set(ONE_ARM))
        raise UnknownRobotError(
            f'unknown robot {name!r}; known robots: {", ".join(ONE_ARM)} (one end effector), '
            f'{", ".join(several)} (several)')
    return _robots_dir() / ROBOTS[name].urdf


def _is_massless(link) -> bool:
    inertial = link.find('inertial')
    mass = None if inertial is None else inertial.find('mass')
    if mass is None:
        return True
    try:
        return float(mass.get('value', '0')) == 0.0
    except ValueError:
        return False


def _drop_anchor_roots(urdf: str) -> str:
    """``urdf`` without its root link while that root is massless and attached to the rest by
    one fixed joint only (a fixed-base robot's ``world`` or ``base_footprint`` anchor); the
    joint goes too. Its placement does not matter: the base floats. Raises
    :class:`RobotConfigError` when the XML does not parse."""
    try:
        robot = ElementTree.fromstring(urdf)
    except ElementTree.ParseError as exc:
        raise RobotConfigError(f'not well-formed XML: {exc}') from exc
    dropped = False
    while True:
        links = {link.get('name'): link for link in robot.findall('link')}
        joints = robot.findall('joint')
        children = {j.find('child').get('link') for j in joints if j.find('child') is not None}
        roots = [name for name in links if name not in children]
        if len(roots) != 1:
            break
        out = [j for j in joints
               if j.find('parent') is not None and j.find('parent').get('link') == roots[0]]
        if len(out) != 1 or out[0].get('type') != 'fixed' or not _is_massless(links[roots[0]]):
            break
        robot.remove(links[roots[0]])
        robot.remove(out[0])
        dropped = True
    return ElementTree.tostring(robot, encoding='unicode') if dropped else urdf


def _from_xml(urdf: str, root) -> pin.Model:
    return pin.buildModelFromXML(_drop_anchor_roots(urdf), root)


def _build(name, urdf_path, urdf_string):
    """Build the free-flyer model from exactly one source; return it and a source label."""
    given = [s is not None for s in (name, urdf_path, urdf_string)]
    if sum(given) != 1:
        raise RobotConfigError('give exactly one of name, urdf_path, urdf_string')
    root = pin.JointModelFreeFlyer()
    if name is not None:
        return _from_xml(example_urdf(name).read_text(), root), f'example-robot-data:{name}'
    if urdf_path is not None:
        path = Path(urdf_path)
        if not path.is_file():
            raise RobotConfigError(f'URDF file not found: {str(path)!r}', 'urdf_path')
        try:
            return _from_xml(path.read_text(), root), str(path)
        except (RuntimeError, ValueError) as exc:
            raise RobotConfigError(f'cannot parse URDF {str(path)!r}: {exc}',
                                   'urdf_path') from exc
    if not isinstance(urdf_string, str) or not urdf_string.strip():
        raise RobotConfigError('urdf_string is empty', 'urdf_string')
    try:
        return _from_xml(urdf_string, root), 'urdf_string'
    except (RuntimeError, ValueError) as exc:
        raise RobotConfigError(f'cannot parse urdf_string: {exc}', 'urdf_string') from exc


def _lock(model, locked):
    """Lock the named arm joints at their neutral position (for Pinocchio: zero / lower)."""
    if not locked:
        return model
    arm = list(model.names)[2:]
    ids = []
    for joint in locked:
        if joint not in arm:
            raise UnknownJointError(
                f'cannot lock unknown joint {joint!r}; arm joints: {", ".join(arm)}')
        ids.append(model.getJointId(joint))
    return pin.buildReducedModel(model, ids, pin.neutral(model))


def _override_base(model, base_mass, base_com, base_inertia):
    """Replace the base body's inertia (mass kg, CoM in base frame m, inertia about CoM)."""
    if base_mass is None and base_com is None and base_inertia is None:
        return
    old = model.inertias[1]
    mass = old.mass if base_mass is None else float(base_mass)
    if not np.isfinite(mass) or mass <= 0.0:
        raise RobotConfigError(f'base_mass={base_mass!r} must be finite and > 0 [kg]',
                               'base_mass')
    com = old.lever.copy() if base_com is None else np.asarray(base_com, dtype=float)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise RobotConfigError(f'base_com={base_com!r} must be 3 finite numbers [m]',
                               'base_com')
    inertia = old.inertia.copy() if base_inertia is None else np.asarray(base_inertia, float)
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise RobotConfigError(
            f'base_inertia={base_inertia!r} must be a diagonal 3-vector or a 3x3 [kg m^2]',
            'base_inertia')
    if not np.allclose(inertia, inertia.T) or np.linalg.eigvalsh(inertia)[0] <= 0.0:
        raise RobotConfigError(
            f'base_inertia={base_inertia!r} must be symmetric positive definite [kg m^2]',
            'base_inertia')
    model.inertias[1] = pin.Inertia(mass, com, inertia)


def _ee_frames(model, ee_frames, argument):
    """The ids of the EE frames ``ee_frames`` (names, in order), checked: each a frame of the
    model, none given twice, each moved by some arm joint."""
    frames = tuple(ee_frames)
    if not frames or not all(isinstance(f, str) and f for f in frames):
        raise RobotConfigError(f'{argument}={list(frames)!r}: give one or more frame names',
                               argument)
    for frame in frames:
        if frames.count(frame) > 1:
            raise RobotConfigError(
                f'{argument}: frame {frame!r} is given {frames.count(frame)} times among the '
                f'{len(frames)} end-effector frames', argument)
        if not model.existFrame(frame):
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            error = UnknownFrameError(
                f'unknown end-effector frame {frame!r}; link frames: {", ".join(links)}')
            error.argument = argument
            raise error
    ids = tuple(model.getFrameId(frame) for frame in frames)
    for frame, fid in zip(frames, ids):
        if model.frames[fid].parentJoint <= 1:
            raise RobotConfigError(
                f'{argument}: frame {frame!r} is moved by none of the {model.nv - 6} arm joints '
                '(it is fixed to the base)', argument)
    return ids


TIP_RULE = 'the tips of the kinematic tree whose chains carry moving joints, in URDF order'
"""How :func:`load_robot` chooses the end-effector frames of a URDF when none are given."""


def chain_tips(model) -> tuple:
    """The tips of ``model``'s kinematic tree, per chain: ``((joint, (frames...)), ...)``.

    A chain ends at a leaf joint, an arm joint that no other arm joint follows; its tips are
    the link frames rigidly attached to that joint (through fixed and locked joints) that no
    other such link follows: one frame when the chain ends in one link, several when it forks
    (a flange and a tool frame side by side). Leaf joints in the model's order, which is the
    URDF's depth first.
    """
    parents = {model.parents[j] for j in range(2, model.njoints)}
    chains = []
    for joint in range(2, model.njoints):
        if joint in parents:
            continue
        bodies = [i for i, f in enumerate(model.frames)
                  if f.type == pin.FrameType.BODY and f.parentJoint == joint]
        followed = set()
        for i in bodies:
            # Up the frame tree to the joint: every frame passed is followed by body i. A
            # joint locked by buildReducedModel leaves a frame that is its own parent: the
            # walk stops there (what is above it is followed through another body anyway).
            k = model.frames[i].parentFrame
            while (model.frames[k].parentJoint == joint
                   and model.frames[k].type != pin.FrameType.JOINT and k not in followed):
                followed.add(k)
                parent = model.frames[k].parentFrame
                if parent == k:
                    break
                k = parent
        tips = tuple(model.frames[i].name for i in bodies if i not in followed)
        chains.append((model.names[joint], tips))
    return tuple(chains)


def _tip_frames(model) -> tuple:
    """The EE frames of :data:`TIP_RULE`, or :class:`RobotConfigError` (argument
    ``ee_frames``) in one line listing the candidate frames where the rule does not decide:
    a chain that forks, or more tips than the joints can move (n < 6 m)."""
    chains = chain_tips(model)
    forked = [(joint, tips) for joint, tips in chains if len(tips) != 1]
    tips = tuple(t for _, chain in chains for t in chain)
    n = model.nv - 6
    if forked:
        where = ', '.join(f'{joint!r} ({len(t)} tips)' for joint, t in forked)
        reason = f'chains fork after {where}; candidate frames: {", ".join(tips)}'
    elif n < 6 * len(tips):
        reason = (f'{len(tips)} tips ({", ".join(tips)}) need {6 * len(tips)} arm joints, the '
                  f'model has {n} (lock the joints of grippers with locked_joints)')
    else:
        return tips
    raise RobotConfigError(f'ee_frames not given and {TIP_RULE} do not decide: {reason}; set '
                           'ee_frames', 'ee_frames')


def check_counts(robot) -> None:
    """Raise :class:`ParameterError` (parameter ``robot``, as the node names it) unless the
    redundancy ``r = n - 6 m`` of ``robot`` is >= 0: with fewer than six joints per end
    effector, Gamma cannot have full row rank. One line naming the counts."""
    if robot.r < 0:
        raise ParameterError(
            'robot', robot.source,
            f'{robot.m} end effector(s) {list(robot.ee_frames)} need at least {6 * robot.m} '
            f'arm joints; it has n = {robot.n} (r = n - 6 m = {robot.r} < 0)')


def load_robot(name: str | None = None, *, urdf_path: str | Path | None = None,
               urdf_string: str | None = None, ee_frames: Sequence[str] | None = None,
               ee_frame: str | None = None, locked_joints: Sequence[str] | None = None,
               base_mass: float | None = None, base_com: Sequence[float] | None = None,
               base_inertia: Sequence[float] | Sequence[Sequence[float]] | None = None
               ) -> 'RobotDescription':
    """Load a robot on a free-flying base.

    Exactly one source: ``name`` (a key of :data:`ROBOTS`), ``urdf_path`` (a URDF file) or
    ``urdf_string`` (URDF XML, the ``robot_description`` convention). ``ee_frames`` names the
    end-effector frames in order (a robot's defaults, else required); ``ee_frame`` is the
    one-frame shorthand ``ee_frames=[ee_frame]`` (give one of the two). Each must be a frame
    of the model, given once, and moved by some arm joint; a URDF without ``ee_frames`` takes
    :data:`TIP_RULE` (:func:`chain_tips`; one tip for one arm), or raises naming the candidate
    frames where that rule does not decide. ``locked_joints`` names arm joints
    to fix at their neutral position (a robot's default list when ``None``; pass ``()`` to
    lock none). ``base_mass`` [kg], ``base_com`` (3, base frame) [m] and ``base_inertia``
    (diagonal 3-vector or 3x3 about the base CoM) [kg m^2] override the base body's
    inertia, e.g. to model a spacecraft bus; components left ``None`` keep the URDF's.

    The arm joints left must each have one velocity coordinate: revolute, prismatic or
    continuous (see the module's docstring for the configuration of a continuous joint).
    The cores also need ``n >= 6 m`` (:func:`check_counts`).

    Raises :class:`UnknownRobotError`, :class:`UnknownFrameError`,
    :class:`UnknownJointError` or :class:`RobotConfigError` (all ``ValueError``).
    """
    model, source = _build(name, urdf_path, urdf_string)
    spec = ROBOTS.get(name)
    if locked_joints is None:
        locked_joints = spec.locked_joints if spec else ()
    model = _lock(model, tuple(locked_joints))
    if ee_frame is not None and ee_frames is not None:
        raise RobotConfigError('give ee_frames or ee_frame, not both', 'ee_frames')
    argument = 'ee_frames' if ee_frames is not None else 'ee_frame'
    if ee_frame is not None:
        ee_frames = (ee_frame,)
    elif isinstance(ee_frames, str):
        ee_frames = (ee_frames,)
    if ee_frames is None:
        ee_frames = spec.ee_frames if spec else _tip_frames(model)
        argument = 'ee_frames'
    ids = _ee_frames(model, ee_frames, argument)
    for j in range(2, model.njoints):
        joint = model.joints[j]
        # Pinocchio's unbounded revolute joints: JointModelRUBX/Y/Z, RevoluteUnboundedUnaligned.
        name = joint.shortname()
        continuous = joint.nq == 2 and (name.startswith('JointModelRUB') or 'Unbounded' in name)
        if joint.nv != 1 or (joint.nq != 1 and not continuous):
            raise RobotConfigError(
                f'joint {model.names[j]!r} is not a 1-DOF revolute, prismatic or continuous '
                'joint; lock it')
    _override_base(model, base_mass, base_com, base_inertia)
    return RobotDescription(model=model, joint_names=tuple(model.names)[2:],
                            ee_frames=tuple(ee_frames), ee_frame_ids=ids, source=source)
