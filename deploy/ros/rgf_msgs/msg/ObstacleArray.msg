# A snapshot of the obstacles (replaces the previous one), e.g. from perception
# (/<robot>/obstacles). stamp: time of observation (ROS time); frame_id: "world" (or empty).
std_msgs/Header header
Obstacle[] obstacles
