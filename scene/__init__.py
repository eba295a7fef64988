"""The robot's knowledge of its world, shared by every module and the simulator.

One model of the robot's geometry (``robot``), of the person's body (``person``), of the objects
(``objects``) and of the scenario file (``scenario``): never two.
"""
