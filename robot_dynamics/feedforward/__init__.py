"""The feedforward pipeline, free of ROS: what happens to one input's worth of joint state, or to N of them.

- `checks`: names matched to the model's joints, lengths, finite numbers, age; `Reason` and `Rejection`;
- `acceleration`: where q̈ comes from (the message, differentiation, zero), for 1 or N inputs;
- `pipeline`: checks → q̈ → the model's terms → output order → clamping (`evaluate_one`, `evaluate_batch`);
- `settings`: `PipelineSettings`, what runtime parameters change; `evaluation`: `Evaluation`, `BatchEvaluation`;
- `outputs`: the one table of outputs (topic, type, content, when) and their encoding;
- `choices`: the names parameters choose from (acceleration sources, terms), free of numpy;
- `trajectory`: a JointTrajectory's points through the pipeline, every point's effort filled in;
- `timeout`: what is commanded when the input stops (the policies) and the watchdog that decides when.

The node (robot_dynamics.ros) and the bag tools (robot_dynamics.bags) both call these.
"""
