"""The baselines the paper compares against: decentralized feedback, ALINEA, and Q-learning
without coordination (docs/BASELINES.md). Pure core: no rclpy, no simulator."""
