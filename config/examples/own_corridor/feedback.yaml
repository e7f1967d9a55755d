# The feedback laws' config of the example corridor: the shipped config/feedback.yaml with
# the critical density and ALINEA's set-point measured on the example's 4-lane section
# (`one_section`). test/test_own_corridor.py keeps every other value the shipped one's.
# Parameters of the decentralized feedback baselines ('feedback' and 'alinea' controllers),
# read by ftc_ros.baselines.feedback_config; the laws are in ftc_ros/baselines/feedback.py and docs/BASELINES.md.
# Units are in the key names. The bottleneck capacities C_b, the capacity-drop factor eps0,
# the free-flow speed v_f and the triangular fundamental diagram (w, rho_j) of the VSL law
# are not repeated here: they are read from config/agent.yaml
# (agent.bottleneck_capacity_veh_h, agent.capacity_drop_factor, agent.free_flow_speed_kmh,
# upstream_vsl.backward_wave_speed_kmh and upstream_vsl.jam_density_veh_km_lane).

feedback:
  # Density per lane at which a section carries its capacity, veh/km/lane, measured on
  # the example's section:
  #   measure_fd --network one_section --networks-file config/examples/own_corridor/networks.yaml --seeds 1 2
  #   merge seed 1: critical density 25.5 veh/km/lane at 2025 veh/h/lane (best 5-min flow, 4 lanes)
  #   merge seed 2: critical density 26.1 veh/km/lane at 2088 veh/h/lane (best 5-min flow, 4 lanes)
  #   critical density (mean over 2 seeds): 25.8 veh/km/lane
  critical_density_veh_km_lane: 25.8
  alinea:
    # K_R of r(k) = r(k-1) + K_R (o_set - o_out(k)), veh/h per % occupancy (Papageorgiou).
    gain_veh_h_per_percent: 70
    # o_set, %: the critical occupancy of the merge detectors, measured by the same command:
    #   merge seed 1: critical occupancy 12.6 % (merge detectors, same best 5-min flow)
    #   merge seed 2: critical occupancy 13.3 % (merge detectors, same best 5-min flow)
    #   critical occupancy (mean over 2 seeds): 12.9 %
    occupancy_setpoint_percent: 12.9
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
    # Zhang & Ioannou's design constants in their units, as in the dissertation's example
    # (Y. Zhang, "Integrated control of traffic flow", USC, 2018): lambda1 = lambda2 =
    # 70 mi/h, delta1 = 20 veh/mi, delta2 = 5 veh/mi, densities over all lanes of that
    # example. lambda (flow per density error) is the same per lane and is only converted
    # to km/h; delta1 and delta2 are converted to veh/km and divided by the example's lanes
    # (C = 6,500 veh/h and rho_j = 425 veh/mi are 3 lanes at 2,167 veh/h/lane and 142
    # veh/mi/lane): 4.14 and 1.04 veh/km/lane, x the open lanes of our sections.
    lambda_mi_h: 70
    delta1_veh_mi: 20
    delta2_veh_mi: 5
    example_lanes: 3
