# An end-effector subgoal from the planner to the controller (/<robot>/subgoal).
# The field order is the wire (CDR) order: the Rust type rgf_ros::msgs::rgf::Subgoal
# matches it field by field.

# stamp: when the plan was made (ROS time); frame_id: "world" (or empty).
std_msgs/Header header
# Strictly increasing, also across planner restarts (rgf-planner starts at its start time
# in microseconds since the epoch). Not above the last accepted one: rejected as out of order.
uint64 seq
# After this time (ROS time) the controller no longer tracks it and holds.
builtin_interfaces/Time valid_until
# Tool-frame pose FK(q_T) in the world frame.
geometry_msgs/Pose pose
# false: only the position is tracked (orientation is informative).
bool orientation_constrained
# The planned final configuration q_T (optional; empty or one value per name).
string[] joint_names
float64[] q_final
# Where the hand may touch: static spheres no larger than touch_radius, centred within
# touch_radius of touch_point (the object being grasped, or the one just set down) are no
# obstacle to the hand's collision spheres (the arm's other links still avoid them).
# touch_radius 0: nowhere; otherwise in (0, 0.15] m, else the subgoal is rejected.
geometry_msgs/Point touch_point
float64 touch_radius
