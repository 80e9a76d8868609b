"""Start the reduced-dynamics node with a parameter file.

    ros2 launch ffm_dynamics ffm_dynamics.launch.py [params_file:=...] [namespace:=...]
        [robot:=panda]

Remap the inputs with the usual ``--ros-args -r`` or by namespacing the robot's topics.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    default_params = PathJoinSubstitution(
        [FindPackageShare('ffm_dynamics'), 'config', 'ffm_dynamics.yaml'])
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file of the dynamics node'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and of its input topics'),
        DeclareLaunchArgument('robot', default_value='panda',
                              description='example-robot-data robot (panda, xarm7, ur5)'),
        Node(
            package='ffm_dynamics', executable='dynamics_node', name='ffm_dynamics',
            namespace=LaunchConfiguration('namespace'), output='screen',
            parameters=[LaunchConfiguration('params_file'),
                        {'robot': LaunchConfiguration('robot')}],
        ),
    ])
