"""Launch the inverse_dynamics node: a params file, the model, and the two remappings a controller setup needs.

    ros2 launch robot_dynamics inverse_dynamics.launch.py
    ros2 launch robot_dynamics inverse_dynamics.launch.py \
        params_file:=$(ros2 pkg prefix robot_dynamics)/share/robot_dynamics/config/panda_node.yaml \
        joint_states:=/desired_joint_states effort_commands:=/effort_controller/commands

The model arguments (model_file, robot_description, base_link, tip_link) and use_sim_time override the params
file only when given: an empty argument leaves the file's value alone. With neither robot_description nor
model_file anywhere, the node reads the model from the robot_description topic (robot_state_publisher's,
transient local).
"""

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchContext, LaunchDescription

MODEL_ARGUMENTS = ("model_file", "robot_description", "base_link", "tip_link")


def _node(context: LaunchContext) -> list[Node]:
    """The node, with the model arguments that were given (resolved now, so that empty ones can be left out)."""
    overrides = {}
    for name in MODEL_ARGUMENTS:
        value = LaunchConfiguration(name).perform(context)
        if value:
            # value_type=str: a URDF or a path must reach the node as a string, not be parsed as YAML.
            overrides[name] = ParameterValue(value, value_type=str)
    sim_time = LaunchConfiguration("use_sim_time").perform(context).strip().lower()
    if sim_time:
        overrides["use_sim_time"] = sim_time in ("true", "1", "yes")
    return [
        Node(
            package="robot_dynamics",
            executable="inverse_dynamics_node",
            name=LaunchConfiguration("node_name"),
            namespace=LaunchConfiguration("namespace"),
            output="screen",
            emulate_tty=True,
            parameters=[LaunchConfiguration("params_file"), overrides],
            remappings=[
                ("joint_states", LaunchConfiguration("joint_states")),
                ("effort_commands", LaunchConfiguration("effort_commands")),
            ],
        )
    ]


def generate_launch_description() -> LaunchDescription:
    default_params = PathJoinSubstitution([FindPackageShare("robot_dynamics"), "config", "two_link_arm_node.yaml"])
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=default_params, description="node parameters (YAML)"),
            DeclareLaunchArgument("model_file", default_value="", description="URDF or DH file, or package://pkg/path"),
            DeclareLaunchArgument("robot_description", default_value="", description="URDF XML (e.g. from xacro)"),
            DeclareLaunchArgument("base_link", default_value="", description="URDF chain start"),
            DeclareLaunchArgument("tip_link", default_value="", description="URDF chain end"),
            DeclareLaunchArgument("joint_states", default_value="joint_states", description="input topic (remapped)"),
            DeclareLaunchArgument(
                "effort_commands",
                default_value="effort_commands",
                description="output topic (remapped), e.g. /effort_controller/commands",
            ),
            DeclareLaunchArgument("node_name", default_value="inverse_dynamics"),
            DeclareLaunchArgument("namespace", default_value=""),
            DeclareLaunchArgument(
                "use_sim_time", default_value="", description="true | false (empty: the params file's)"
            ),
            OpaqueFunction(function=_node),
        ]
    )
