# Parameters of the inverse_dynamics node for the Franka Emika Panda of the example-robot-data package.
#   inverse_dynamics_node --ros-args --params-file config/panda_node.yaml
# The URDF is found through the ament index, as package://example-robot-data/...: in a ROS install that is
# ros-jazzy-example-robot-data; in a pip venv, add the cmeel prefix of the `example-robot-data` wheel:
#   export AMENT_PREFIX_PATH=$VIRTUAL_ENV/lib/python3.11/site-packages/cmeel.prefix:$AMENT_PREFIX_PATH
# To use robot_state_publisher's model instead, leave model_file out: the node then reads /robot_description.
/**:
  ros__parameters:
    model_file: package://example-robot-data/robots/panda_description/urdf/panda.urdf
    base_link: panda_link0
    # The hand is the tip: its body (and the locked fingers) are folded into link 7.
    tip_link: panda_hand
    acceleration_source: message
    # URDF <limit effort>: 87 N·m on joints 1-4, 12 N·m on joints 5-7.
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
