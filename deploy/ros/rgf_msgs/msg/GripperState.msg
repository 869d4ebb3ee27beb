# The gripper as the controller's loop last read it (/<robot>/gripper_state, each tick).
# The field order is the wire (CDR) order: the Rust type rgf_ros::msgs::rgf::GripperState
# matches it field by field.

# stamp: the loop tick it was read at (ROS time).
std_msgs/Header header
# Measured stroke fraction: 0 open .. 1 closed.
float64 position
# The position last commanded.
float64 target
# A command is being carried out.
bool moving
# The fingers hold an object (stalled closing, short of the target).
bool held
# The driver reported a fault: the loop is stopping, and what the hand held counts as
# dropped (held is false).
bool fault
# The last gripper_command accepted by the loop (0: none yet).
uint64 last_seq
