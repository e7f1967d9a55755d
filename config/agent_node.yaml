# Parameters of the freeway agent node (ftc_ros.ros.agent_node; `ros2 run ftc_ros agent`).
# Load with: agent --ros-args --params-file config/agent_node.yaml
ftc_agent:
  ros__parameters:
    use_sim_time: true
    controller: ql_coordinated  # ql_coordinated, or any controller run_scenario knows
    table_path: ''              # empty: the table of config/agent.yaml (the shipped one)
    agent_config: ''            # empty: the shipped config/agent.yaml
    feedback_config: ''         # empty: the shipped config/feedback.yaml
    learning: false             # explore and learn online
    explore: false              # explore without learning (learn from the bag afterwards)
    save_path: ''               # learning table; empty: ~/.ros/ftc_ros/qtable_online.npz
    save_every_cycles: 20       # save the learning table every N control cycles
    exploration_seed: 0
    wait_for_subscribers: 0     # matched subscribers of the commands to wait for (0: none)
    wait_timeout_s: 60.0        # wall s that wait waits at most
    sync_signal_plan: true      # wait for the plan of the same cycle (coordinated agent)
