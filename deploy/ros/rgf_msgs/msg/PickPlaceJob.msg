# One object to move (an element of rgf_msgs/PickPlaceTask). The field order is the wire
# (CDR) order: the Rust type rgf_ros::msgs::rgf::PickPlaceJob matches it field by field.

# How the object is grasped where it lies (grasp.object names it).
rgf_msgs/GraspCandidate grasp
# The grasp frame where the object goes, with its own interval about its free axis (a
# place is a grasp of the empty spot: on a table or a shelf).
rgf_msgs/GraspCandidate place
