# ROS4HRI hri_msgs/Gaze (REP-155), same fields as ros4hri/hri_msgs: a person (sender) looks at
# another person (receiver); an empty id stands for the robot. shared-attention also puts the
# name of the attentional object in receiver (docs/ROS2.md).
std_msgs/Header header
string sender
string receiver
