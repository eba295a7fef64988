"""face_tracker: persons from the robot's own cameras (face detection, landmarks, head pose)."""
