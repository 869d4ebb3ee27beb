# One object's grasp candidate: the grasp pose and how it may be approached.
# The planner may turn the grasp about free_axis anywhere in [angle_min, angle_max].

uint8 AXIS_X=0
uint8 AXIS_Y=1
uint8 AXIS_Z=2

# stamp: observation time; frame_id: world.
std_msgs/Header header
# Object id (may be empty).
string object
# The grasp frame p- in the world.
geometry_msgs/Pose pose
# AXIS_*: the candidate's axis the tool aligns with (the grasp's free axis).
uint8 free_axis
# AXIS_*: the candidate's axis the tool approaches along.
uint8 approach_axis
# Approach-angle interval (rad): the tool's approach axis may turn about free_axis, either
# way, by an angle in [angle_min, angle_max] from approach_axis; 0 <= angle_min <=
# angle_max <= pi (else the candidate is refused).
float64 angle_min
float64 angle_max
