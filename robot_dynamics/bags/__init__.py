"""Bag tools and live inspection: `robot-dynamics replay | record | process | inspect`.

- `bagfile`: rosbag2 reading with one-line errors, writing with bulk paths (rosbags underneath);
- `batch`: the node's per-message pipeline for a batch of messages, same numbers and reasons (CDR in bulk:
  robot_dynamics.ros.jointstate_cdr);
- `process`, `replay`, `record`, `inspect`: the subcommands (`commands` registers them);
- `signals`: Ctrl-C / SIGTERM handling shared by the tools.

Nothing is imported here, so that each tool loads only what it uses.
"""
