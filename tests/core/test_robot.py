# SPDX-License-Identifier: Apache-2.0
"""Loading robots: by name, from a URDF file or string, locked joints, base inertia override."""

import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pytest

from ffm_dynamics.core import (
    ROBOTS,
    RobotConfigError,
    UnknownFrameError,
    UnknownJointError,
    UnknownRobotError,
    load_robot,
)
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


ANCHORED_URDF = """<robot name="anchored">
  <link name="world"/>
  <joint name="world_joint" type="fixed">
    <parent link="world"/><child link="base_footprint"/><origin xyz="1 2 3" rpy="0 0 1"/>
  </joint>
  <link name="base_footprint"><inertial><mass value="0"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="footprint_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_link"/><origin xyz="0 0 0.1"/>
  </joint>
  <link name="base_link"><inertial><mass value="2.0"/><origin xyz="0 0 0.05"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="tip"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <link name="tip"><inertial><mass value="0.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>"""


def _urdf_masses(text):
    return [float(m.get('value')) for m in ElementTree.fromstring(text).iter('mass')]


@pytest.mark.parametrize('name, base', [('panda', 'panda_link0'), ('xarm7', 'link_base'),
                                        ('ur5', 'base_link')])
def test_the_floating_base_is_the_arms_base_link_never_a_world_anchor(name, base):
    desc = load_robot(name, locked_joints=())
    assert desc.base_frame == base
    assert not desc.model.existFrame('world')
    # The anchor is massless: the system's mass is every URDF link's, to round-off (1e-9 kg).
    urdf = (_robots_dir() / ROBOTS[name].urdf).read_text()
    assert abs(sum(desc.model.inertias[j].mass for j in range(1, desc.model.njoints))
               - sum(_urdf_masses(urdf))) < 1e-9


def test_massless_fixed_roots_of_a_urdf_string_are_dropped():
    desc = load_robot(urdf_string=ANCHORED_URDF, ee_frame='tip')
    assert desc.base_frame == 'base_link'
    assert not desc.model.existFrame('world') and not desc.model.existFrame('base_footprint')
    # base_link's frame is the free flyer's own: the tip sits 0.2 m up the base's z axis, with
    # no trace of the anchors' offsets (exact: one translation composed with the identity).
    data = desc.model.createData()
    pin.framesForwardKinematics(desc.model, data, pin.neutral(desc.model))
    assert np.allclose(data.oMf[desc.model.getFrameId('base_link')].homogeneous, np.eye(4))
    assert np.allclose(data.oMf[desc.ee_frame_id].translation, [0, 0, 0.2])
    # The base body's inertia is base_link's, CoM 5 cm up (the anchors add nothing).
    assert np.isclose(desc.model.inertias[1].mass, 2.0)
    assert np.allclose(desc.model.inertias[1].lever, [0, 0, 0.05])


def test_a_root_with_mass_or_a_moving_joint_stays_the_base():
    massive = ANCHORED_URDF.replace('<link name="world"/>',
                                    '<link name="world"><inertial><mass value="1"/><inertia '
                                    'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
                                    '</inertial></link>')
    assert load_robot(urdf_string=massive, ee_frame='tip').base_frame == 'world'
    moving = ANCHORED_URDF.replace('name="footprint_joint" type="fixed"',
                                   'name="footprint_joint" type="prismatic"').replace(
        '<origin xyz="0 0 0.1"/>', '<origin xyz="0 0 0.1"/><axis xyz="1 0 0"/><limit '
        'lower="-1" upper="1" effort="1" velocity="1"/>')
    assert load_robot(urdf_string=moving, ee_frame='tip').base_frame == 'base_footprint'
