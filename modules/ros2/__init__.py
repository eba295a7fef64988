"""The system as ROS 2 sees it: REP-155 frames and topics, CDR over rmw_zenoh's key expressions
(component.py), and MCAP export of a recorded session (export.py). docs/ROS2.md."""
