"""SUMO side of the system: network generation, scenarios, the simulator seam and metrics.

``sim_ros.sumo_seam`` is the only module that imports libsumo.
"""
