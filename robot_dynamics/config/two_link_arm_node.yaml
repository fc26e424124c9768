# Parameters of the inverse_dynamics node for the lecture's planar two-link arm (config/two_link_arm.yaml).
#   inverse_dynamics_node --ros-args --params-file config/two_link_arm_node.yaml
# `/**` applies them whatever the node is named or namespaced as. Write doubles with a decimal point (1.0, not 1):
# ROS 2 parameters are strictly typed. Every parameter and its default: README, "The ROS 2 node".
/**:
  ros__parameters:
    # The model: package:// resolves through the ament index (in a venv without one, package://robot_dynamics falls
    # back to the installed Python package's config/ directory, the same files).
    model_file: package://robot_dynamics/config/two_link_arm.yaml
    # q̈ from the JointState's effort array (a desired state), not from differentiation.
    acceleration_source: message
    # The DH file has no effort limits: clamping changes nothing here, but it is on for any model that has them.
    clamp_to_effort_limits: true
    publish_mass_matrix: false
    # rclpy.experimental.EventsExecutor, driven by a spin_once loop (README, benchmarks); single_threaded: rclpy's
    # default executor.
    executor: events
    # QoS is reliable, keep-last 10, volatile for the input and every output; override it the ROS 2 way, per
    # resolved topic name (read-only, at start-up), e.g.:
    # qos_overrides:
    #   /joint_states:
    #     subscription:
    #       reliability: best_effort
    #       depth: 1
    #   /effort_commands:
    #     publisher:
    #       depth: 1
