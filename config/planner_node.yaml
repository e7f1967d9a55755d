# Parameters of the signal planner node (arterial_ros.planner_node; `signal_planner`).
# Load with: signal_planner --ros-args --params-file config/planner_node.yaml
ftc_signal_planner:
  ros__parameters:
    use_sim_time: true
    scenario: high_incident     # turning ratios, historical demand, planning period
    seed: 1
    scenarios_file: ''
    wait_for_subscribers: 0     # matched subscribers of the plan to wait for (0: none)
    wait_timeout_s: 60.0        # wall s that wait waits at most
