"""The node graph of scara_smc for ``ros2 launch``: plant, trajectory, controller and any node
registered with scara_smc.registry.

    ros2 launch scara_smc scara_smc.launch.py
    ros2 launch scara_smc scara_smc.launch.py params_file:=my_values.yaml composed:=true
    ros2 launch scara_smc scara_smc.launch.py namespace:=arm1
    ros2 launch scara_smc scara_smc.launch.py autostart:=false

Each node reads ``params_file`` (default: the package's config/scara_smc.yaml, the paper's
experiment); ``composed:=true`` starts them in one process on one executor (the
``composed`` executable); ``namespace`` puts the graph in a namespace of its own (its
lock-step clock on ``<namespace>/clock``), so that several arms share a domain.
``autostart`` (default true) has each node drive its own lifecycle as a lifecycle manager
would: configure, then activate (the plant once the controller and the trajectory are
matched, as under ``ros2 run``); ``autostart:=false`` leaves every node unconfigured for a
manager (``ros2 lifecycle set /plant configure``, then ``activate``). To record from
sample 0, start ``ros2 run scara_smc recorder`` (or ``ros2 bag record -s mcap -a``) and set
``required_subscriber: /scara_smc_recorder`` (or ``/rosbag2_recorder``) for every node in
the parameter file.
``experiment`` runs, records and reports the whole experiment without launch (README).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from scara_smc import registry


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration('params_file')
    composed = LaunchConfiguration('composed')
    namespace = LaunchConfiguration('namespace')
    # the argument after the file: it overrides the file's autostart
    parameters = [params_file, {'autostart': PythonExpression(
        ["'", LaunchConfiguration('autostart'), "'.lower() == 'true'"])}]
    separate = [Node(package=spec.package, executable=spec.name, name=spec.name,
                     namespace=namespace, output='screen', parameters=parameters,
                     condition=UnlessCondition(composed))
                for spec in registry.graph_nodes()]
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare('scara_smc'), 'config',
                                                'scara_smc.yaml']),
            description='ROS parameter file read by every node'),
        DeclareLaunchArgument('composed', default_value='false',
                              description='true: every node in one process'),
        DeclareLaunchArgument('namespace', default_value='',
                              description="the graph's ROS namespace ('': none)"),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='false: the nodes wait unconfigured for a '
                                          'lifecycle manager'),
        *separate,
        Node(package='scara_smc', executable='composed', namespace=namespace, output='screen',
             parameters=parameters, condition=IfCondition(composed)),
    ])
