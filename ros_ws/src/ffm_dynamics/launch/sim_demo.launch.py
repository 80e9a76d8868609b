"""The MuJoCo free-flying robot and the dynamics node, for users with ROS 2 installed.

    ros2 launch ffm_dynamics sim_demo.launch.py [params_file:=...] [robot:=panda]
    ros2 topic echo /ffm_dynamics/conditioning

Both nodes read the same parameter file, so the simulator runs exactly the robot the node
loads (robot, locked joints, base inertia override).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    default_params = PathJoinSubstitution(
        [FindPackageShare('ffm_dynamics'), 'config', 'ffm_dynamics.yaml'])
    params = [LaunchConfiguration('params_file'), {'robot': LaunchConfiguration('robot')}]
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file of both nodes'),
        DeclareLaunchArgument('robot', default_value='panda',
                              description='example-robot-data robot (panda, xarm7, ur5)'),
        Node(package='ffm_dynamics', executable='sim_node', name='sim_node',
             output='screen', parameters=params),
        Node(package='ffm_dynamics', executable='dynamics_node', name='ffm_dynamics',
             output='screen', parameters=params),
    ])
