"""
ism_mapper on a robot, as nav2's launch files start their nodes (ROS 2 Jazzy ``ros2 launch``).

    ros2 launch occgrid_ism mapper.launch.py namespace:=robot1 params_file:=my_robot.yaml

Arguments: ``namespace`` (default none: the root namespace), ``use_sim_time`` (``false``; set
``true`` when time comes from ``/clock``: a simulator, ``ros2 bag play --clock``),
``params_file`` (default the package's ``config/robot.yaml``, whose ``/**/ism_mapper`` section
applies in any namespace) and ``log_level`` (``info``). The mapper's topics (``map``, the
sensors' Range topics) are relative, so they move into the namespace; ``/tf``, ``/tf_static``
and ``/diagnostics`` stay absolute.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    """Declare the arguments and the ism_mapper node."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='Namespace of the mapper (e.g. robot1)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='Take time from /clock (simulation, bag replay)'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare('occgrid_ism'), 'config',
                                                'robot.yaml']),
            description='ism_mapper parameter file (sections /**/ism_mapper apply in any '
                        'namespace)'),
        DeclareLaunchArgument('log_level', default_value='info',
                              description='Log level of the mapper'),
        Node(
            package='occgrid_ism',
            executable='ism_mapper',
            name='ism_mapper',
            namespace=LaunchConfiguration('namespace'),
            output='screen',
            parameters=[LaunchConfiguration('params_file'),
                        {'use_sim_time': ParameterValue(LaunchConfiguration('use_sim_time'),
                                                        value_type=bool)}],
            ros_arguments=['--log-level', LaunchConfiguration('log_level')],
        ),
    ])
