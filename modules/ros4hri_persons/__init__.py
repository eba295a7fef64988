"""ROS4HRI faces (REP-155) as a person source: /humans/faces/tracked + face_<id>/gaze_<id> on /tf."""
