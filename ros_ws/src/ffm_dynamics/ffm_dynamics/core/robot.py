# SPDX-License-Identifier: Apache-2.0
"""Loading a free-floating robot: an arm on a free-flyer base, as a Pinocchio model.

The base body is the URDF's root link, attached to the world through a
``pinocchio.JointModelFreeFlyer``. A fixed-base URDF roots in an anchor (``world``,
``base_footprint``): a massless link fixed to the arm's base link. Such a root is dropped
(repeatedly), so that the floating base is the arm's real base link and never a frame named
like the world. Configuration and velocity follow Pinocchio's free-flyer
conventions (see :mod:`ffm_dynamics.core.state`). Only kinematics and inertias are read: no
geometry and no meshes are loaded. SI units throughout (REP 103).
"""

import importlib.metadata
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import RobotConfigError, UnknownFrameError, UnknownJointError, UnknownRobotError

__all__ = ['ROBOTS', 'RobotDescription', 'RobotSpec', 'example_urdf', 'load_robot']


@dataclass(frozen=True)
class RobotSpec:
    """A robot shipped by example-robot-data: URDF path inside its ``robots`` folder."""

    urdf: str
    ee_frame: str
    locked_joints: tuple = ()


ROBOTS = {
    'panda': RobotSpec('panda_description/urdf/panda.urdf', 'panda_hand_tcp',
                       ('panda_finger_joint1', 'panda_finger_joint2')),
    'xarm7': RobotSpec('xarm_description/urdf/xarm7.urdf', 'link_eef'),
    'ur5': RobotSpec('ur_description/urdf/ur5_robot.urdf', 'tool0'),
}
"""Robots known by name, each with its default end-effector frame and locked joints."""


@dataclass(frozen=True)
class RobotDescription:
    """A loaded robot.

    ``model`` is the ``pinocchio.Model`` (joint 1 the free-flyer root, the base body);
    ``joint_names`` the arm joints in velocity order (``v[6:]``); ``ee_frame`` the name of the
    end-effector frame and ``ee_frame_id`` its Pinocchio index; ``source`` says where the
    model came from. Treat ``model`` as read-only.
    """

    model: pin.Model
    joint_names: tuple
    ee_frame: str
    ee_frame_id: int
    source: str

    @property
    def n(self) -> int:
        """Number of arm joints (the arm's degrees of freedom)."""
        return len(self.joint_names)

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
        raise UnknownRobotError(
            f'unknown robot {name!r}; known robots: {", ".join(sorted(ROBOTS))}')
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


def load_robot(name: str | None = None, *, urdf_path: str | Path | None = None,
               urdf_string: str | None = None, ee_frame: str | None = None,
               locked_joints: Sequence[str] | None = None, base_mass: float | None = None,
               base_com: Sequence[float] | None = None,
               base_inertia: Sequence[float] | Sequence[Sequence[float]] | None = None
               ) -> 'RobotDescription':
    """Load a robot on a free-flying base.

    Exactly one source: ``name`` (a key of :data:`ROBOTS`), ``urdf_path`` (a URDF file) or
    ``urdf_string`` (URDF XML, the ``robot_description`` convention). ``ee_frame`` names the
    end-effector frame (a robot's default, else required). ``locked_joints`` names arm joints
    to fix at their neutral position (a robot's default list when ``None``; pass ``()`` to
    lock none). ``base_mass`` [kg], ``base_com`` (3, base frame) [m] and ``base_inertia``
    (diagonal 3-vector or 3x3 about the base CoM) [kg m^2] override the base body's
    inertia, e.g. to model a spacecraft bus; components left ``None`` keep the URDF's.

    The arm joints left must each have one configuration and one velocity coordinate
    (revolute or prismatic); continuous joints must be locked.

    Raises :class:`UnknownRobotError`, :class:`UnknownFrameError`,
    :class:`UnknownJointError` or :class:`RobotConfigError` (all ``ValueError``).
    """
    model, source = _build(name, urdf_path, urdf_string)
    spec = ROBOTS.get(name)
    if locked_joints is None:
        locked_joints = spec.locked_joints if spec else ()
    model = _lock(model, tuple(locked_joints))
    if ee_frame is None:
        if spec is None:
            raise RobotConfigError('ee_frame is required when loading from a URDF', 'ee_frame')
        ee_frame = spec.ee_frame
    if not model.existFrame(ee_frame):
        frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise UnknownFrameError(
            f'unknown end-effector frame {ee_frame!r}; link frames: {", ".join(frames)}')
    for j in range(2, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotConfigError(
                f'joint {model.names[j]!r} is not a 1-DOF revolute/prismatic joint; lock it')
    _override_base(model, base_mass, base_com, base_inertia)
    return RobotDescription(model=model, joint_names=tuple(model.names)[2:], ee_frame=ee_frame,
                            ee_frame_id=model.getFrameId(ee_frame), source=source)
