# ROS4HRI hri_msgs/Gaze (REP-155), same fields as ros4hri/hri_msgs: a person (sender) looks at
# another known person (receiver); an empty id stands for the robot. Objects never appear here
# (docs/ROS2.md: /shared_attention/attention carries the attentional object).
std_msgs/Header header
string sender
string receiver
