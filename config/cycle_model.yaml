# Fitted cycle length model Tc = alpha1 ln(Tl / (1 - Y)) + alpha2 (Yuan & Ioannou,
# eq. modifiedwebstermodel), calibrated in SUMO on the isolated intersection.
# Written by calibrate_signals (arterial_ros.calibration); do not edit by hand: rerun
# the command below. Read by arterial_ros.cycle_models.load_cycle_model. See docs/SIGNALS.md.
alpha1: 7.590999709657889
alpha2: 54.538288669159726
lost_time_s: 16.0
r_squared: 0.0299385182225107
n_points: 20
paper: {alpha1: 136.8, alpha2: -357.7, lost_time_s: 16.0, source: 'Yuan & Ioannou, VISSIM 10'}
command: calibrate_signals
design:
  kind: latin_hypercube_candidates_stratified_by_y
  network: isolated_intersection
  seed: 1
  n_points: 20
  reps: 2
  demand_levels_veh_h: [400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700,
    1800, 1900, 2000]
  max_y: 0.95
  y_strata_edges: [0.0, 0.5, 0.65, 0.8, 0.95]
  candidates_drawn: 598
  candidates_rejected_y_over_max: 307
  candidates_rejected_y_over_1: 268
  candidates_rejected_stratum_full: 271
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
  cohort_vehicles: 694215
  censored_in_network: 37954
  censored_not_entered: 105
  wall_s: 1157.9
turning_ratios:
  source: 'config/demand.yaml: intersection 1, mean flows'
  E: {l: 0.1351, t: 0.7297, r: 0.1351}
  S: {l: 0.1129, t: 0.7823, r: 0.1048}
  W: {l: 0.2278, t: 0.5823, r: 0.1899}
  N: {l: 0.1008, t: 0.7983, r: 0.1008}
points:
- index: 0
  demands_veh_h: {E: 1900, S: 1200, W: 900, N: 600}
  y_total: 0.8617
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0642
  left_lane_x_at_best: 1.9019
  mean_p: {40: 1.1419, 50: 1.0787, 60: 1.0, 70: 0.9321, 80: 0.9283, 90: 0.9253, 100: 0.9251, 110: 0.9585,
    120: 0.963, 130: 0.9779, 140: 0.9938, 150: 1.0074, 160: 1.0396, 170: 1.0197, 180: 1.023}
- index: 1
  demands_veh_h: {E: 1200, S: 1000, W: 500, N: 800}
  y_total: 0.7092
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0245
  left_lane_x_at_best: 1.638
  mean_p: {40: 1.1612, 50: 1.0613, 60: 1.0, 70: 0.9332, 80: 0.8721, 90: 0.8429, 100: 0.8397, 110: 0.867,
    120: 0.8804, 130: 0.8767, 140: 0.8911, 150: 0.8948, 160: 0.889, 170: 0.9458, 180: 0.9578}
- index: 2
  demands_veh_h: {E: 1300, S: 800, W: 1600, N: 1100}
  y_total: 0.9026
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0723
  left_lane_x_at_best: 2.604
  mean_p: {40: 1.3687, 50: 1.1166, 60: 1.0, 70: 0.9631, 80: 0.9655, 90: 0.9566, 100: 0.9751, 110: 0.9704,
    120: 0.996, 130: 1.0402, 140: 1.0565, 150: 1.0781, 160: 1.1014, 170: 1.1395, 180: 1.169}
- index: 3
  demands_veh_h: {E: 1000, S: 1300, W: 2000, N: 500}
  y_total: 0.8893
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0808
  left_lane_x_at_best: 2.8933
  mean_p: {40: 1.1853, 50: 1.0831, 60: 1.0, 70: 0.9615, 80: 0.9331, 90: 0.9452, 100: 0.9671, 110: 1.0008,
    120: 1.0388, 130: 1.0602, 140: 1.0791, 150: 1.1033, 160: 1.1151, 170: 1.1656, 180: 1.1602}
- index: 4
  demands_veh_h: {E: 1700, S: 1400, W: 1400, N: 400}
  y_total: 0.903
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0629
  left_lane_x_at_best: 2.1266
  mean_p: {40: 1.2692, 50: 1.0992, 60: 1.0, 70: 0.9498, 80: 0.9287, 90: 0.917, 100: 0.9401, 110: 0.9512,
    120: 0.9651, 130: 1.0075, 140: 0.9982, 150: 1.0254, 160: 1.0384, 170: 1.0224, 180: 1.0346}
- index: 5
  demands_veh_h: {E: 800, S: 400, W: 700, N: 1400}
  y_total: 0.6825
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0155
  left_lane_x_at_best: 1.519
  mean_p: {40: 1.0452, 50: 0.9931, 60: 1.0, 70: 1.0165, 80: 0.9851, 90: 0.9616, 100: 0.9695, 110: 0.9836,
    120: 0.955, 130: 0.9832, 140: 0.9965, 150: 0.9981, 160: 0.9875, 170: 1.0039, 180: 1.0021}
- index: 6
  demands_veh_h: {E: 400, S: 700, W: 800, N: 1000}
  y_total: 0.6139
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0313
  left_lane_x_at_best: 1.6878
  mean_p: {40: 1.0486, 50: 0.9836, 60: 1.0, 70: 1.016, 80: 0.998, 90: 0.9876, 100: 1.0033, 110: 1.0166,
    120: 1.0241, 130: 1.0318, 140: 1.0262, 150: 1.045, 160: 1.0568, 170: 1.0649, 180: 1.0573}
- index: 7
  demands_veh_h: {E: 600, S: 1700, W: 1100, N: 700}
  y_total: 0.8663
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0568
  left_lane_x_at_best: 2.5063
  mean_p: {40: 1.1011, 50: 1.0496, 60: 1.0, 70: 0.9589, 80: 0.9421, 90: 0.9187, 100: 0.9192, 110: 0.9306,
    120: 0.9394, 130: 0.9298, 140: 0.9356, 150: 0.9542, 160: 0.9605, 170: 0.9569, 180: 0.9658}
- index: 8
  demands_veh_h: {E: 600, S: 500, W: 700, N: 600}
  y_total: 0.4699
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0167
  left_lane_x_at_best: 1.4177
  mean_p: {40: 0.9022, 50: 0.9623, 60: 1.0, 70: 0.9033, 80: 0.9366, 90: 0.9448, 100: 0.9067, 110: 0.9322,
    120: 0.9337, 130: 0.9408, 140: 0.949, 150: 0.9704, 160: 0.9467, 170: 0.9698, 180: 0.9739}
- index: 9
  demands_veh_h: {E: 1700, S: 600, W: 900, N: 1000}
  y_total: 0.7821
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0796
  left_lane_x_at_best: 1.7017
  mean_p: {40: 1.1651, 50: 1.1026, 60: 1.0, 70: 0.9068, 80: 0.9011, 90: 0.9149, 100: 0.9112, 110: 0.9423,
    120: 0.9613, 130: 0.9681, 140: 1.0039, 150: 0.9995, 160: 1.0275, 170: 1.018, 180: 1.0344}
- index: 10
  demands_veh_h: {E: 1500, S: 400, W: 1800, N: 400}
  y_total: 0.6687
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0617
  left_lane_x_at_best: 1.8856
  mean_p: {40: 1.0757, 50: 0.9835, 60: 1.0, 70: 0.977, 80: 1.0328, 90: 0.9968, 100: 0.9573, 110: 0.9458,
    120: 0.9415, 130: 0.9565, 140: 0.9804, 150: 0.9562, 160: 0.9943, 170: 1.0779, 180: 1.0044}
- index: 11
  demands_veh_h: {E: 1000, S: 500, W: 800, N: 700}
  y_total: 0.5657
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0188
  left_lane_x_at_best: 1.302
  mean_p: {40: 0.9966, 50: 1.0225, 60: 1.0, 70: 0.9737, 80: 0.988, 90: 0.9345, 100: 0.9515, 110: 0.9571,
    120: 0.9511, 130: 0.9548, 140: 0.9734, 150: 0.9624, 160: 0.9762, 170: 0.968, 180: 0.9846}
- index: 12
  demands_veh_h: {E: 1300, S: 1000, W: 600, N: 600}
  y_total: 0.6842
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0435
  left_lane_x_at_best: 1.5616
  mean_p: {40: 1.2464, 50: 1.0798, 60: 1.0, 70: 0.9246, 80: 0.8838, 90: 0.8872, 100: 0.8958, 110: 0.8927,
    120: 0.9038, 130: 0.9307, 140: 0.9166, 150: 0.9508, 160: 0.9555, 170: 0.9563, 180: 0.9936}
- index: 13
  demands_veh_h: {E: 1100, S: 400, W: 1200, N: 600}
  y_total: 0.5825
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0345
  left_lane_x_at_best: 1.585
  mean_p: {40: 1.0808, 50: 1.0595, 60: 1.0, 70: 1.0242, 80: 0.978, 90: 0.9908, 100: 0.9638, 110: 0.9851,
    120: 0.9611, 130: 0.9821, 140: 0.9729, 150: 0.9816, 160: 0.9778, 170: 0.9891, 180: 0.9949}
- index: 14
  demands_veh_h: {E: 400, S: 800, W: 500, N: 1100}
  y_total: 0.6248
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0108
  left_lane_x_at_best: 1.2658
  mean_p: {40: 0.9367, 50: 0.9892, 60: 1.0, 70: 1.0272, 80: 1.0572, 90: 1.0688, 100: 1.0859, 110: 1.0822,
    120: 1.0647, 130: 1.08, 140: 1.0815, 150: 1.0924, 160: 1.1005, 170: 1.0875, 180: 1.116}
- index: 15
  demands_veh_h: {E: 400, S: 600, W: 1600, N: 700}
  y_total: 0.6197
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0828
  left_lane_x_at_best: 2.3146
  mean_p: {40: 1.2355, 50: 1.0908, 60: 1.0, 70: 1.0085, 80: 0.9894, 90: 1.0083, 100: 1.0194, 110: 1.0153,
    120: 1.0287, 130: 1.042, 140: 1.0475, 150: 1.0739, 160: 1.0978, 170: 1.0968, 180: 1.1275}
- index: 16
  demands_veh_h: {E: 800, S: 600, W: 500, N: 400}
  y_total: 0.4433
  best_cycle_s: 70
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 0.8861
  mean_p: {40: 0.881, 50: 0.9625, 60: 1.0, 70: 0.8727, 80: 0.9042, 90: 0.9587, 100: 0.9088, 110: 0.9203,
    120: 0.945, 130: 0.9215, 140: 0.9398, 150: 0.94, 160: 0.9447, 170: 0.9589, 180: 0.9768}
- index: 17
  demands_veh_h: {E: 600, S: 800, W: 500, N: 500}
  y_total: 0.4943
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0
  left_lane_x_at_best: 1.2658
  mean_p: {40: 0.8854, 50: 0.942, 60: 1.0, 70: 1.0387, 80: 1.0276, 90: 0.9771, 100: 0.9876, 110: 1.0213,
    120: 1.0219, 130: 0.9905, 140: 1.0141, 150: 1.0146, 160: 1.0092, 170: 1.0184, 180: 1.0313}
- index: 18
  demands_veh_h: {E: 400, S: 400, W: 1300, N: 500}
  y_total: 0.4728
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.054
  left_lane_x_at_best: 1.7322
  mean_p: {40: 1.0887, 50: 1.0292, 60: 1.0, 70: 1.0236, 80: 0.9959, 90: 1.0185, 100: 0.9934, 110: 1.0058,
    120: 0.9974, 130: 1.0152, 140: 0.9939, 150: 0.9999, 160: 1.0116, 170: 1.0211, 180: 1.0314}
- index: 19
  demands_veh_h: {E: 1200, S: 500, W: 500, N: 400}
  y_total: 0.4727
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0036
  left_lane_x_at_best: 1.138
  mean_p: {40: 1.0295, 50: 1.0014, 60: 1.0, 70: 0.9175, 80: 0.9708, 90: 0.921, 100: 0.9252, 110: 0.9413,
    120: 0.9047, 130: 0.9501, 140: 0.917, 150: 0.9125, 160: 0.9317, 170: 0.918, 180: 0.9208}
