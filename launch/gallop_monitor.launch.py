"""Launch the gallop_monitor node on a Jazzy system.

    ros2 launch cable_gallop_ros gallop_monitor.launch.py \
        params_file:=/path/to/monitor.yaml namespace:=bridge use_sim_time:=false

The parameters default to the package's config/monitor.yaml, whose stay names the
shipped cable file (package://cable_gallop_ros/...): the node builds its model at
start (cached), so the defaults work from any directory.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(
        get_package_share_directory("cable_gallop_ros"), "config", "monitor.yaml"
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=default_params,
                                  description="ros__parameters file of the node"),
            DeclareLaunchArgument("namespace", default_value="",
                                  description="namespace of the node and its topics"),
            DeclareLaunchArgument("use_sim_time", default_value="false",
                                  description="use /clock (bag replay)"),
            Node(
                package="cable_gallop_ros",
                executable="gallop_monitor",
                name="gallop_monitor",
                namespace=LaunchConfiguration("namespace"),
                parameters=[
                    LaunchConfiguration("params_file"),
                    {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"),
                                                    value_type=bool)},
                ],
                output="screen",
                emulate_tty=True,
            ),
        ]
    )
