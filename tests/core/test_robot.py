"""Loading robots: by name, from a URDF file or string, locked joints, base inertia override."""

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import (load_robot, RobotConfigError, ROBOTS, UnknownFrameError,
                               UnknownJointError, UnknownRobotError)
from ffm_dynamics.core.robot import _robots_dir


@pytest.mark.parametrize('name, n, ee', [('panda', 7, 'panda_hand_tcp'), ('xarm7', 7, 'link_eef'),
                                         ('ur5', 6, 'tool0')])
def test_known_robots_load_with_a_free_flyer_root(name, n, ee):
    desc = load_robot(name)
    assert desc.model.joints[1].shortname() == 'JointModelFreeFlyer'
    assert desc.n == n and len(desc.joint_names) == n and desc.ee_frame == ee
    assert desc.model.nv == 6 + n and desc.model.nq == 7 + n
    assert name in ROBOTS


def test_panda_fingers_are_locked():
    desc = load_robot('panda')
    assert not any('finger' in j for j in desc.joint_names)
    assert load_robot('panda', locked_joints=()).n == 9


def test_urdf_path_and_string_give_the_same_model():
    path = _robots_dir() / ROBOTS['xarm7'].urdf
    by_path = load_robot(urdf_path=path, ee_frame='link_eef')
    by_string = load_robot(urdf_string=path.read_text(), ee_frame='link_eef')
    q = pin.neutral(by_path.model)
    assert np.allclose(pin.crba(by_path.model, by_path.model.createData(), q),
                       pin.crba(by_string.model, by_string.model.createData(), q))
    assert by_path.joint_names == by_string.joint_names == load_robot('xarm7').joint_names


def test_base_inertia_override():
    desc = load_robot('panda', base_mass=100.0, base_com=[0.1, 0.0, -0.2],
                      base_inertia=[10.0, 11.0, 12.0])
    base = desc.model.inertias[1]
    assert base.mass == 100.0
    assert np.allclose(base.lever, [0.1, 0.0, -0.2])
    assert np.allclose(base.inertia, np.diag([10.0, 11.0, 12.0]))
    full = np.array([[10.0, 0.1, 0.0], [0.1, 10.0, 0.0], [0.0, 0.0, 10.0]])
    assert np.allclose(load_robot('panda', base_inertia=full).model.inertias[1].inertia, full)
    own = load_robot('panda').model.inertias[1]
    assert np.allclose(load_robot('panda', base_mass=5.0).model.inertias[1].lever, own.lever)


@pytest.mark.parametrize('kwargs', [
    {'base_mass': -1.0}, {'base_mass': float('nan')}, {'base_com': [0.0, 1.0]},
    {'base_inertia': [1.0, -1.0, 1.0]}, {'base_inertia': [[1.0, 2.0, 0.0]] * 3},
])
def test_bad_base_inertia_is_rejected(kwargs):
    with pytest.raises(RobotConfigError):
        load_robot('panda', **kwargs)


def test_unknown_names_are_reported_with_the_choices():
    with pytest.raises(UnknownRobotError, match="'kuka'.*panda, ur5, xarm7"):
        load_robot('kuka')
    with pytest.raises(UnknownFrameError, match="'tcp'.*panda_hand_tcp"):
        load_robot('panda', ee_frame='tcp')
    with pytest.raises(UnknownJointError, match="'elbow'.*panda_joint1"):
        load_robot('panda', locked_joints=['elbow'])
    for error in (UnknownRobotError, UnknownFrameError, UnknownJointError):
        assert issubclass(error, ValueError)


@pytest.mark.parametrize('kwargs', [
    {}, {'name': 'panda', 'urdf_string': '<robot/>'}, {'urdf_path': '/nonexistent.urdf'},
    {'urdf_string': ''}, {'urdf_string': '<robot name="x"><link name="a"/></robot>'},
])
def test_bad_sources_are_rejected(kwargs):
    with pytest.raises(RobotConfigError):
        load_robot(**kwargs)
