# Live states of every object of the scene (simulator topic /objects).
pregrasp_msgs/ObjectState[] objects
