# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Start the probe-driver simulator and the detector with their installed parameter files.

Both nodes get config/machine.yaml (its ``/**`` section: one machine for both), then
their own config/<node>.yaml.

    ros2 launch rotor_monitor monitor.launch.py
    ros2 launch rotor_monitor monitor.launch.py with_sim:=false   # a real probe driver
    ros2 launch rotor_monitor monitor.launch.py machine_params:=/path/to/my_machine.yaml
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    """
    Describe the sim and detector nodes: config/machine.yaml, then config/<node>.yaml.

    Returns
    -------
    launch.LaunchDescription
        The arguments ``machine_params``, ``sim_params``, ``detector_params``,
        ``with_sim`` and ``use_sim_time``, and the two nodes.

    """
    config = os.path.join(get_package_share_directory('rotor_monitor'), 'config')
    use_sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    return LaunchDescription([
        DeclareLaunchArgument(
            'machine_params', default_value=os.path.join(config, 'machine.yaml'),
            description='The machine, for both nodes (/**: ros__parameters:)'),
        DeclareLaunchArgument(
            'sim_params', default_value=os.path.join(config, 'sim.yaml'),
            description='Parameter file of the sim node (sim: ros__parameters:)'),
        DeclareLaunchArgument(
            'detector_params', default_value=os.path.join(config, 'detector.yaml'),
            description='Parameter file of the detector node (detector: ros__parameters:)'),
        DeclareLaunchArgument(
            'with_sim', default_value='true',
            description='Start the simulator; false to monitor a real probe driver'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false',
            description='Detector follows /clock (set when the sim runs faster than real '
                        'time)'),
        Node(
            package='rotor_monitor', executable='sim', name='sim', output='screen',
            parameters=[LaunchConfiguration('machine_params'),
                        LaunchConfiguration('sim_params')],
            condition=IfCondition(LaunchConfiguration('with_sim'))),
        Node(
            package='rotor_monitor', executable='detector', name='detector', output='screen',
            parameters=[LaunchConfiguration('machine_params'),
                        LaunchConfiguration('detector_params'),
                        {'use_sim_time': use_sim_time}]),
    ])
