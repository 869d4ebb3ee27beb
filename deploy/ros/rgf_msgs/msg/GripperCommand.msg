# A gripper position and effort from the task layer to the controller
# (/<robot>/gripper_command). The field order is the wire (CDR) order: the Rust type
# rgf_ros::msgs::rgf::GripperCommand matches it field by field.

# stamp: when sent (ROS time); older than the controller's input.max_age_s: rejected.
std_msgs/Header header
# Strictly increasing; not above the last accepted one: rejected as out of order.
uint64 seq
# Target stroke fraction: 0 open .. 1 closed (outside [0, 1] or NaN: rejected).
float64 position
# Largest effort, 0 .. 1 of the gripper's rated effort (hal.toml gripper.max_effort_full).
float64 max_effort
