"""Freeway traffic control agent: tabular Q-learning over VSL, LC advice and ramp metering.

Pure-Python core (no rclpy import here); ROS nodes live in ``*_node.py`` modules.
"""
