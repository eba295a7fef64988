# ROS4HRI hri_msgs/IdsList (REP-155): the ids of the currently tracked persons, faces, bodies or voices.
std_msgs/Header header
string[] ids
