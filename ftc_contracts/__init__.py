"""The contracts every other package depends on, and that depend on nothing of ours.

Readings and commands, the controller protocol, the signal plans, config loading, and
the ROS interface (topics, layouts, QoS, codec and node support). docs/ARCHITECTURE.md.
"""
