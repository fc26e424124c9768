"""Bag tools and live inspection: `robot-dynamics replay | record | process | inspect`.

- `bagfile`: rosbag2 reading with one-line errors, writing with bulk paths (rosbags underneath);
- `jointstate_cdr`: JointState / Float64MultiArray CDR in bulk (numpy);
- `batch`: the node's per-message pipeline for a batch of messages, same numbers and reasons;
- `process`, `replay`, `record`, `inspect`: the subcommands (`commands` registers them);
- `signals`: Ctrl-C / SIGTERM handling shared by the tools.

Nothing is imported here, so that each tool loads only what it uses.
"""
