"""The simulator: the world, the robot's hardware and the truth that the evaluation scores against."""
