"""Bag tools and live inspection: `robot-dynamics replay | record | process | inspect`.

- `bagfile`: rosbag2 reading with one-line errors, writing with bulk paths (rosbags underneath);
- `process` (the node's pipeline over a bag, in batches: robot_dynamics.feedforward), `replay`, `record`,
  `inspect`: the subcommands (`commands` registers them);
- `node_setup` (the node's pipeline and output topics from a params file and flags, also for `annotate`),
  `reading` (batches read ahead), `trajectories` (a bag's JointTrajectory topics annotated), `residuals`
  (measured − model torque): parts of `process`;
- `signals`: Ctrl-C / SIGTERM handling shared by the tools.

Nothing is imported here, so that each tool loads only what it uses.
"""
