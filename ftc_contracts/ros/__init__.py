"""The ROS 2 interface, defined once: topics, layouts, QoS, the codec and node support
(docs/INTERFACES.md)."""
