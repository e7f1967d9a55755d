"""The paper's freeway agent: MDP, tabular Q-learning, Q-table files, the controller.

Pure core: no rclpy, no simulator (docs/AGENT.md).
"""
