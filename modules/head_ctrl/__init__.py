"""head_ctrl: turn the robot's neck to look at a world point, smoothly and within its limits."""
