"""The ROS 2 adapters of robot_dynamics: thin wiring around the ROS-free feedforward pipeline.

- `node`: `InverseDynamicsNode` and `main()` (the `inverse_dynamics_node` executable);
- `parameters`: every parameter declared once (the table, its names, the --help text); `declaration`: one
  parameter's declaration and check, `ConfigError`; `config`: `configure(values)` → `Config`, and `declare` on a
  node (shared with `robot-dynamics process`); `params_file`: params files as rcl reads them, for `process`;
- `model_file`: where the model comes from (model_file, robot_description), package:// URIs;
- `messages`: rclpy message adapters (message classes, rclpy's deserializer as a reference, JointState ↔ arrays);
- `diagnostics`: counters, timing percentiles, throttled warnings, the DiagnosticArray;
- `context`: the rclpy context of a tool's own (bag tools, sim, demo client), without sys.argv or rclpy's signal
  handlers;
- `processes`: an isolated ROS environment and node subprocesses, for the demo, the benchmark and the tests;
- `executable`: the `inverse_dynamics_node` entry point (`--help` without loading ROS), `trajectory`: the
  joint_trajectory path, `timeout`: the input timeout's timer, commands, log lines and diagnostics.

rclpy is imported here, by the bag tools and by the demo; the core and `robot_dynamics.feedforward` never import it.
Nothing is imported in this file, so that importing one module does not pull in the node.
"""
