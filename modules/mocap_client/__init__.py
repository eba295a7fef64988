"""mocap_client: cap markers from a motion-capture source -> each person's head pose and gaze ray.

Codels (no I/O): ``cap_model`` (the markers' layout in the head frame), ``identify`` (which point is
which marker), ``rigid_fit`` (least squares with outlier rejection), ``pose_filter`` (low-lag One
Euro filter), ``tracker`` (all three per person). I/O: ``sources/`` (C3D, NatNet, libmotioncapture),
``component`` (the shell), ``cli`` (``shared-attention mocap c3d``), ``bench``.
"""
