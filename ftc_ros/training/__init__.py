"""Offline training of the agents on the single-section network (docs/AGENT.md)."""
