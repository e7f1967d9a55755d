"""The ROS 2 side of the agent: its node, the recorder, bags, bring-up and the online loop
(docs/INTERFACES.md)."""
