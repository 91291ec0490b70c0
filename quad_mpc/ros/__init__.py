"""The ROS 2 side of quad_mpc: nodes, message conversion, QoS, DDS profile selection, process
launching and the ROS tools (``replay``).

This is the only package that imports rclpy or message packages; the core (everything else in
``quad_mpc`` and ``quad_sim``) is plain Python, and ``test/core/test_ros_boundary.py`` fails if
that changes.
"""
