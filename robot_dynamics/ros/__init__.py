"""The ROS 2 layer of robot_dynamics: the inverse dynamics node and what it shares with the bag tools.

- `conversions`: JointState ↔ arrays, name matching, input validation with reasons, the acceleration sources, and
  `FeedforwardPipeline` + `build_outputs` (one input message → the node's output messages). The bag tools use the
  same two so that offline output equals the node's, bit for bit.
- `parameters`: the node's parameters (declarations, descriptors, validation, applying them to a model).
- `diagnostics`: counters, timing percentiles, throttled warnings, the DiagnosticArray.
- `jointstate_cdr`: JointState and Float64MultiArray CDR with numpy, no message objects: the node's input one message
  at a time, and the bag tools' in bulk.
- `serialized`: the node's output messages as bytes, filled into templates that rclpy serialized (cheap publishing).
- `node`: `InverseDynamicsNode` and `main()` (the `inverse_dynamics_node` executable).
- `processes`: an isolated ROS environment and node subprocesses, for the demo, the benchmark and the tests.

Only this package (and the demo and bag tools) imports rclpy; the core (`robot_dynamics.model` and below) never does.
Nothing is imported here, so that `import robot_dynamics.ros.conversions` does not pull in the node.
"""
