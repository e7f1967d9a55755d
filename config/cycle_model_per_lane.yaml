# Fitted cycle length model Tc = alpha1 ln(Tl / (1 - Y)) + alpha2 (Yuan & Ioannou,
# eq. modifiedwebstermodel), calibrated in SUMO on the isolated intersection.
# Written by calibrate_signals (arterial_ros.calibration); do not edit by hand: rerun
# the command below. Read by arterial_ros.cycle_models.load_cycle_model. See docs/SIGNALS.md.
alpha1: 23.63579136094466
alpha2: -19.152526040122396
lost_time_s: 16.0
r_squared: 0.5491231410720554
n_points: 20
paper: {alpha1: 136.8, alpha2: -357.7, lost_time_s: 16.0, source: 'Yuan & Ioannou, VISSIM 10'}
command: calibrate_signals --left-phase per_lane --out config/cycle_model_per_lane.yaml --plot docs/figures/cycle_model_per_lane.png
  --no-progress
design:
  kind: latin_hypercube_candidates_stratified_by_y
  network: isolated_intersection
  seed: 1
  n_points: 20
  reps: 2
  demand_levels_veh_h: [400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700,
    1800, 1900, 2000]
  left_phase_ratio: per_lane
  max_y: 0.95
  y_strata_edges: [0.0, 0.5, 0.65, 0.8, 0.95]
  candidates_drawn: 2276
  candidates_rejected_y_over_max: 1563
  candidates_rejected_y_over_1: 1392
  candidates_rejected_stratum_full: 693
  points_y_over_1_excluded_from_fit: 0
  cycles_s: [40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150, 160, 170, 180]
  base_cycle_s: 60
  weights: [0.4, 0.3, 0.3]
  duration_s: 1500.0
  warmup_s: 300.0
  drain_max_s: 600.0
  time_to_teleport_s: -1.0
  best_cycle: lowest P averaged over the reps
  saturation_flow_veh_h: 7200.0
  sumo_version: 1.28.0
  runs: 600
  cohort_vehicles: 618180
  censored_in_network: 4230
  censored_not_entered: 10
  wall_s: 659.5
turning_ratios:
  source: 'config/demand.yaml: intersection 1, mean flows'
  E: {l: 0.1351, t: 0.7297, r: 0.1351}
  S: {l: 0.1129, t: 0.7823, r: 0.1048}
  W: {l: 0.2278, t: 0.5823, r: 0.1899}
  N: {l: 0.1008, t: 0.7983, r: 0.1008}
points:
- index: 0
  demands_veh_h: {E: 1900, S: 1200, W: 900, N: 600}
  y_total: 0.9402
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.003
  left_lane_x_at_best: 1.0566
  mean_p: {40: 1.119, 50: 1.0573, 60: 1.0, 70: 0.937, 80: 0.8756, 90: 0.8486, 100: 0.8329, 110: 0.8447,
    120: 0.8452, 130: 0.8583, 140: 0.8605, 150: 0.8721, 160: 0.8911, 170: 0.9154, 180: 0.906}
- index: 1
  demands_veh_h: {E: 1200, S: 1000, W: 500, N: 800}
  y_total: 0.761
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.819
  mean_p: {40: 1.2769, 50: 1.0773, 60: 1.0, 70: 0.897, 80: 0.8482, 90: 0.7968, 100: 0.7547, 110: 0.7646,
    120: 0.7683, 130: 0.7802, 140: 0.7835, 150: 0.7908, 160: 0.7996, 170: 0.8202, 180: 0.8245}
- index: 2
  demands_veh_h: {E: 800, S: 400, W: 700, N: 1400}
  y_total: 0.7339
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.7975
  mean_p: {40: 1.4051, 50: 1.0128, 60: 1.0, 70: 0.9328, 80: 0.9389, 90: 0.9214, 100: 0.9342, 110: 0.9302,
    120: 0.9335, 130: 0.9398, 140: 0.9611, 150: 0.9551, 160: 0.9754, 170: 0.9948, 180: 0.9904}
- index: 3
  demands_veh_h: {E: 400, S: 700, W: 800, N: 1000}
  y_total: 0.6823
  best_cycle_s: 70
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.7876
  mean_p: {40: 1.2302, 50: 1.0636, 60: 1.0, 70: 0.9964, 80: 0.998, 90: 1.0143, 100: 1.0202, 110: 1.0245,
    120: 1.0345, 130: 1.0578, 140: 1.0665, 150: 1.0815, 160: 1.0794, 170: 1.104, 180: 1.0962}
- index: 4
  demands_veh_h: {E: 600, S: 500, W: 700, N: 600}
  y_total: 0.5251
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.7089
  mean_p: {40: 0.9991, 50: 1.0098, 60: 1.0, 70: 1.0071, 80: 1.0097, 90: 1.0224, 100: 1.0421, 110: 1.0527,
    120: 1.0684, 130: 1.0881, 140: 1.0956, 150: 1.1026, 160: 1.1132, 170: 1.14, 180: 1.1431}
- index: 5
  demands_veh_h: {E: 1700, S: 600, W: 900, N: 1000}
  y_total: 0.8494
  best_cycle_s: 110
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.9359
  mean_p: {40: 1.2204, 50: 1.1138, 60: 1.0, 70: 0.914, 80: 0.8714, 90: 0.8286, 100: 0.7964, 110: 0.7962,
    120: 0.8093, 130: 0.8086, 140: 0.839, 150: 0.8402, 160: 0.8505, 170: 0.8603, 180: 0.8661}
- index: 6
  demands_veh_h: {E: 900, S: 900, W: 1000, N: 1400}
  y_total: 0.9471
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 1.0357
  mean_p: {40: 1.552, 50: 1.2729, 60: 1.0, 70: 0.9329, 80: 0.8834, 90: 0.8304, 100: 0.8455, 110: 0.8389,
    120: 0.8356, 130: 0.8514, 140: 0.8453, 150: 0.8582, 160: 0.871, 170: 0.8785, 180: 0.8844}
- index: 7
  demands_veh_h: {E: 1500, S: 400, W: 1800, N: 400}
  y_total: 0.8114
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.9594
  mean_p: {40: 1.4953, 50: 1.0996, 60: 1.0, 70: 0.984, 80: 0.9558, 90: 0.9663, 100: 0.9848, 110: 0.9882,
    120: 1.0031, 130: 1.0149, 140: 1.012, 150: 1.042, 160: 1.0402, 170: 1.0536, 180: 1.0818}
- index: 8
  demands_veh_h: {E: 400, S: 1700, W: 600, N: 900}
  y_total: 0.8713
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0004
  left_lane_x_at_best: 0.8935
  mean_p: {40: 1.251, 50: 0.9839, 60: 1.0, 70: 0.9159, 80: 0.8811, 90: 0.8626, 100: 0.846, 110: 0.8469,
    120: 0.8491, 130: 0.8462, 140: 0.8498, 150: 0.8588, 160: 0.8681, 170: 0.8706, 180: 0.8744}
- index: 9
  demands_veh_h: {E: 1000, S: 500, W: 800, N: 700}
  y_total: 0.6229
  best_cycle_s: 70
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.7462
  mean_p: {40: 1.287, 50: 1.1499, 60: 1.0, 70: 0.9884, 80: 0.9892, 90: 0.9973, 100: 1.0129, 110: 1.0233,
    120: 1.0412, 130: 1.061, 140: 1.0614, 150: 1.08, 160: 1.0909, 170: 1.1049, 180: 1.113}
- index: 10
  demands_veh_h: {E: 1300, S: 1000, W: 600, N: 600}
  y_total: 0.7385
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.8133
  mean_p: {40: 1.3671, 50: 1.0872, 60: 1.0, 70: 0.9119, 80: 0.8352, 90: 0.7971, 100: 0.7602, 110: 0.7649,
    120: 0.771, 130: 0.7742, 140: 0.791, 150: 0.7887, 160: 0.7974, 170: 0.8182, 180: 0.8087}
- index: 11
  demands_veh_h: {E: 400, S: 1400, W: 1100, N: 400}
  y_total: 0.7777
  best_cycle_s: 110
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.8509
  mean_p: {40: 1.3552, 50: 1.1232, 60: 1.0, 70: 0.9243, 80: 0.8677, 90: 0.8264, 100: 0.8479, 110: 0.8264,
    120: 0.8489, 130: 0.8504, 140: 0.8491, 150: 0.8688, 160: 0.8793, 170: 0.8895, 180: 0.8809}
- index: 12
  demands_veh_h: {E: 500, S: 500, W: 500, N: 900}
  y_total: 0.5454
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.6329
  mean_p: {40: 1.0496, 50: 0.9939, 60: 1.0, 70: 1.0081, 80: 1.006, 90: 1.0227, 100: 1.0343, 110: 1.0533,
    120: 1.0592, 130: 1.0765, 140: 1.0848, 150: 1.0922, 160: 1.1197, 170: 1.127, 180: 1.1338}
- index: 13
  demands_veh_h: {E: 1400, S: 600, W: 600, N: 400}
  y_total: 0.6004
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.7007
  mean_p: {40: 1.5481, 50: 1.2419, 60: 1.0, 70: 0.9874, 80: 0.9789, 90: 0.9861, 100: 1.002, 110: 1.0048,
    120: 1.025, 130: 1.0309, 140: 1.0484, 150: 1.0483, 160: 1.063, 170: 1.0937, 180: 1.112}
- index: 14
  demands_veh_h: {E: 1000, S: 700, W: 500, N: 600}
  y_total: 0.5905
  best_cycle_s: 70
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.6569
  mean_p: {40: 1.3822, 50: 1.0045, 60: 1.0, 70: 0.9668, 80: 0.9737, 90: 0.9865, 100: 0.9906, 110: 1.0044,
    120: 1.0219, 130: 1.0295, 140: 1.0447, 150: 1.0589, 160: 1.0709, 170: 1.0851, 180: 1.0917}
- index: 15
  demands_veh_h: {E: 800, S: 600, W: 500, N: 400}
  y_total: 0.4758
  best_cycle_s: 60
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.5425
  mean_p: {40: 1.2879, 50: 1.0127, 60: 1.0, 70: 1.0093, 80: 1.015, 90: 1.0297, 100: 1.0389, 110: 1.0498,
    120: 1.064, 130: 1.0748, 140: 1.094, 150: 1.1053, 160: 1.1153, 170: 1.1222, 180: 1.1481}
- index: 16
  demands_veh_h: {E: 600, S: 500, W: 400, N: 700}
  y_total: 0.4813
  best_cycle_s: 60
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.5524
  mean_p: {40: 1.0895, 50: 1.0156, 60: 1.0, 70: 1.011, 80: 1.0133, 90: 1.0201, 100: 1.0388, 110: 1.0444,
    120: 1.0631, 130: 1.0829, 140: 1.0885, 150: 1.1055, 160: 1.1167, 170: 1.1263, 180: 1.1381}
- index: 17
  demands_veh_h: {E: 500, S: 600, W: 400, N: 700}
  y_total: 0.4955
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.5626
  mean_p: {40: 1.0529, 50: 0.9997, 60: 1.0, 70: 1.0077, 80: 1.0167, 90: 1.0287, 100: 1.0517, 110: 1.0539,
    120: 1.0715, 130: 1.0868, 140: 1.0893, 150: 1.105, 160: 1.1214, 170: 1.1243, 180: 1.1366}
- index: 18
  demands_veh_h: {E: 700, S: 400, W: 500, N: 400}
  y_total: 0.4113
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.4869
  mean_p: {40: 1.0316, 50: 0.9914, 60: 1.0, 70: 1.0109, 80: 1.027, 90: 1.0419, 100: 1.0513, 110: 1.0632,
    120: 1.0895, 130: 1.1042, 140: 1.1047, 150: 1.1194, 160: 1.1384, 170: 1.1523, 180: 1.1661}
- index: 19
  demands_veh_h: {E: 500, S: 600, W: 400, N: 400}
  y_total: 0.4164
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.5063
  mean_p: {40: 1.0016, 50: 0.9883, 60: 1.0, 70: 1.0057, 80: 1.0125, 90: 1.0295, 100: 1.0501, 110: 1.051,
    120: 1.0633, 130: 1.0809, 140: 1.0898, 150: 1.1091, 160: 1.1153, 170: 1.1192, 180: 1.1497}
