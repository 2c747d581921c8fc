"""ROS applications over the ROS-agnostic bridge (:mod:`daac.bridge`).

* ``daac.ros.ros1``: the DAAC node for ROS 1 (rospy), ``daac-ros1``.
* ``daac.ros.ros2``: the same node for ROS 2 (rclpy), ``daac-ros2``.
* ``daac.ros.sim_node``: the daac simulator as a ROS 1 robot (tests, demos).
* ``daac.ros.sim_robot``: that simulated robot without ROS.

Nothing here is imported by the rest of daac; rospy / rclpy are imported only
by the node modules themselves.
"""
