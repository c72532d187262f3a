# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Start the probe-driver simulator and the detector with their installed parameter files.

Both nodes get config/machine.yaml (its ``/**`` section: one machine for both), then
their own config/<node>.yaml.

    ros2 launch rotor_monitor monitor.launch.py
    ros2 launch rotor_monitor monitor.launch.py with_sim:=false   # a real probe driver
    ros2 launch rotor_monitor monitor.launch.py machine_params:=/path/to/my_machine.yaml

Every argument is checked before either node starts (a boolean that is not true or false,
a parameter file that is missing or not one): launch then stops with the problems named.
"""

import os
from typing import List

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from rotor_monitor.ros.launch_args import launch_argument_problems


def check_arguments(context: LaunchContext) -> List:
    """
    Refuse the launch before any node starts if an argument is invalid.

    Raises
    ------
    RuntimeError
        Naming each invalid argument and its value; launch reports it and exits 1.

    """
    problems = launch_argument_problems(context.launch_configurations)
    if problems:
        raise RuntimeError('invalid launch arguments: ' + '; '.join(problems))
    return []


def generate_launch_description() -> LaunchDescription:
    """
    Describe the sim and detector nodes: config/machine.yaml, then config/<node>.yaml.

    Returns
    -------
    launch.LaunchDescription
        The arguments ``machine_params``, ``sim_params``, ``detector_params``,
        ``with_sim`` and ``use_sim_time``, their check, and the two nodes.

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
        OpaqueFunction(function=check_arguments),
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
