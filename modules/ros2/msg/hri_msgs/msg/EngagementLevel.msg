# ROS4HRI hri_msgs/EngagementLevel (REP-155), same fields as ros4hri/hri_msgs: a person's
# engagement with the robot, on /humans/persons/<personID>/engagement_status
# (modules/ros2/engagement.py says how the level is decided).
std_msgs/Header header

uint8 UNKNOWN=0
uint8 DISENGAGED=1
uint8 ENGAGING=2
uint8 ENGAGED=3
uint8 DISENGAGING=4

uint8 level
