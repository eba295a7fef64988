# ROS4HRI hri_msgs/Gaze (REP-155): a person (sender) looks at someone or something (receiver).
std_msgs/Header header
string sender
string receiver
