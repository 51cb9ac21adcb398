# Live state of one scene object, published by the simulator.
std_msgs/Header header        # frame_id "world"
string name                   # object name in the scene file
geometry_msgs/Pose pose       # pose of the object frame in the world (m, unit quaternion)
float64 theta_rad             # yaw about the object's vertical pivot axis, rad
string coupling               # free | caged | fixtured
