# One obstacle in the world frame, with its translational motion.

uint8 SPHERE=0
uint8 BOX=1
uint8 CAPSULE=2
uint8 PLANE=3

# One of the constants above.
uint8 type
# SPHERE, BOX: centre (and BOX orientation). CAPSULE: pose.position is one end of the axis.
geometry_msgs/Pose pose
# BOX: half extents along the box axes (m).
geometry_msgs/Vector3 half_extents
# SPHERE, CAPSULE: radius (m).
float64 radius
# CAPSULE: the other end of the axis.
geometry_msgs/Point point_b
# PLANE: unit normal pointing into free space; the free half-space is normal·p + offset >= 0.
geometry_msgs/Vector3 normal
float64 offset
# Velocity (m/s) and acceleration (m/s^2) of the whole obstacle, world frame.
geometry_msgs/Vector3 velocity
geometry_msgs/Vector3 acceleration
