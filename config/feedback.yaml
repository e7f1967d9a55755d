# Parameters of the decentralized feedback baselines ('feedback' and 'alinea' controllers),
# read by ftc_ros.baselines.feedback_config; the laws are in ftc_ros/baselines/feedback.py and docs/BASELINES.md.
# Units are in the key names.

feedback:
  # Density per lane at which a section carries its capacity, veh/km/lane, MEASURED on our
  # fundamental diagram (measure_fd --seeds 1 2, docs/BASELINES.md, drivers with queue
  # memory): the best 5-minute flow of the merge bed came at 26.7 (seed 1) and 29.3 (seed 2)
  # veh/km/lane, 2035-2108 veh/h/lane; this is their mean. It is the VSL target rho*
  # (x open lanes) and, through occupancy = density x 7.5 m, ALINEA's set-point (21.0 %).
  critical_density_veh_km_lane: 28.0
  alinea:
    # K_R of r(k) = r(k-1) + K_R (o_set - o_out(k)), veh/h per % occupancy (Papageorgiou).
    gain_veh_h_per_percent: 70
    # o_set, %; null: the occupancy equivalent of critical_density_veh_km_lane.
    occupancy_setpoint_percent: null
    # Metering-rate range, veh/h: the rates of the 6 s and 0 s reds with the 3 s green.
    rate_min_veh_h: 400
    rate_max_veh_h: 1800
    # Snap the red time to the Q-learning agent's set {0, 0.5, 1, 1.5, 2, 3, 4, 6} s.
    snap_red: true
  queue_override:
    # Smaragdis & Papageorgiou (2003): r >= (w - w_max) / T + d, so the ramp never spills.
    enabled: true
    # w_max: the on-ramp storage between the cross street and the meter, m
    # (config/networks.yaml onramp_storage_m).
    queue_max_m: 400
    # Jam spacing turning a queue length into vehicles, m/veh (5 m car + 2.5 m gap).
    jam_spacing_m: 7.5
  vsl:
    # Zhang & Ioannou's design constants in their units; converted to km/h and veh/km.
    lambda_mi_h: 70
    delta1_veh_mi: 20
    delta2_veh_mi: 5
    # Density fed back to section i's limit: 'downstream' (section i + 1) or 'own'.
    density: downstream
