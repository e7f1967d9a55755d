# Parameters of the bag recorder node (ftc_ros.ros.recorder_node; `recorder`).
# Load with: recorder --ros-args --params-file config/recorder_node.yaml
ftc_recorder:
  ros__parameters:
    use_sim_time: true
    bag_path: ''                # empty: ftc_bag_<date>_<time> in the working directory
    storage: mcap               # mcap | sqlite3
    flush_period_s: 1.0         # wall s between writes to the file: what a killed recorder loses at most
