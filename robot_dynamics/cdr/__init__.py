"""sensor_msgs/JointState and std_msgs/Float64MultiArray in CDR, with numpy, importing no ROS module.

- `layout`: where everything is in one serialized JointState (and the errors for bytes that are not one);
- `decode`: JointStates in bulk (a bag's batch) and one at a time (`JointStateReader`, the node's raw input), in
  little- or big-endian plain CDR, names read as rclpy reads them; Float64MultiArray for reading outputs back;
- `encode`: the node's and the bag tools' output messages, one at a time or N at once, from one template each.

The encoding (XCDR1, as ROS 2 Jazzy's Fast DDS writes it): a 4-byte encapsulation header (0x00 0x01 = little-endian
CDR, then two option bytes), then the fields, each aligned to its own size relative to the end of that header;
a string is a uint32 length that counts its NUL, the bytes, the NUL; a sequence is a uint32 count and its items,
and a float64 sequence aligns to 8 only when it is not empty. Fast DDS leaves padding bytes uninitialised and may
append up to 8 bytes after the last field, so neither padding nor a tail is part of a layout here.
The encoder writes what rosbags' serializer writes (zero padding, no tail) — a test checks it byte for byte.
"""

from robot_dynamics.cdr.layout import CdrError

__all__ = ["CdrError"]
