"""Marker sources: each produces ``SourceFrame`` objects (numpy, world frame, m). The I/O lives here.

``c3d`` (recordings), ``natnet`` (OptiTrack Motive over UDP), ``libmotioncapture`` (Vicon, OptiTrack,
Qualisys, VRPN rigid bodies). The simulator's Zenoh marker port needs no source: the component
subscribes to it.
"""
