"""Traffic-responsive arterial signal planner (modified Webster cycle model).

Pure-Python core (no rclpy import here); ROS nodes live in ``*_node.py`` modules.
"""
