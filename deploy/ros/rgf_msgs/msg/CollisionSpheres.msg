# A robot's collision spheres in the world frame, for the other robots to avoid
# (/<robot>/collision_spheres). stamp: measurement time (ROS time); frame_id: "world".
std_msgs/Header header
# The publishing robot's namespace.
string robot
# Sphere centres, radii (m) and centre velocities (m/s); the three arrays have one entry
# per sphere.
geometry_msgs/Point[] centers
float64[] radii
geometry_msgs/Vector3[] velocities
