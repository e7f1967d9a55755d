# Fitted cycle length model Tc = alpha1 ln(Tl / (1 - Y)) + alpha2 (Yuan & Ioannou,
# eq. modifiedwebstermodel), calibrated in SUMO on the isolated intersection.
# Written by calibrate_signals (arterial_ros/calibration.py); do not edit by hand: rerun
# the command below. Read by arterial_ros.calibration.load_cycle_model. See docs/SIGNALS.md.
alpha1: 10.028977461297155
alpha2: 43.386279816972866
lost_time_s: 16.0
r_squared: 0.04770123554610517
n_points: 16
paper: {alpha1: 136.8, alpha2: -357.7, lost_time_s: 16.0, source: 'Yuan & Ioannou, VISSIM 10'}
command: calibrate_signals
design:
  kind: latin_hypercube_candidates_stratified_by_y
  network: isolated_intersection
  seed: 1
  n_points: 16
  reps: 2
  demand_levels_veh_h: [400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700,
    1800, 1900, 2000]
  max_y: 0.95
  y_strata_edges: [0.0, 0.5, 0.65, 0.8, 0.95]
  candidates_drawn: 494
  candidates_rejected_y_over_max: 254
  candidates_rejected_y_over_1: 224
  candidates_rejected_stratum_full: 224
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
  runs: 480
  cohort_vehicles: 558540
  censored_in_network: 28917
  censored_not_entered: 102
  wall_s: 798.1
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
  mean_p: {40: 1.1419, 50: 1.0787, 60: 1.0, 70: 0.9321, 80: 0.9283, 90: 0.9253, 100: 0.9251, 110: 0.9585,
    120: 0.963, 130: 0.9779, 140: 0.9938, 150: 1.0074, 160: 1.0396, 170: 1.0197, 180: 1.023}
- index: 1
  demands_veh_h: {E: 1200, S: 1000, W: 500, N: 800}
  y_total: 0.7092
  best_cycle_s: 100
  in_fit: true
  censored_share_at_best: 0.0245
  mean_p: {40: 1.1612, 50: 1.0613, 60: 1.0, 70: 0.9332, 80: 0.8721, 90: 0.8429, 100: 0.8397, 110: 0.867,
    120: 0.8804, 130: 0.8767, 140: 0.8911, 150: 0.8948, 160: 0.889, 170: 0.9458, 180: 0.9578}
- index: 2
  demands_veh_h: {E: 1300, S: 800, W: 1600, N: 1100}
  y_total: 0.9026
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0723
  mean_p: {40: 1.3687, 50: 1.1166, 60: 1.0, 70: 0.9631, 80: 0.9655, 90: 0.9566, 100: 0.9751, 110: 0.9704,
    120: 0.996, 130: 1.0402, 140: 1.0565, 150: 1.0781, 160: 1.1014, 170: 1.1395, 180: 1.169}
- index: 3
  demands_veh_h: {E: 1000, S: 1300, W: 2000, N: 500}
  y_total: 0.8893
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0808
  mean_p: {40: 1.1853, 50: 1.0831, 60: 1.0, 70: 0.9615, 80: 0.9331, 90: 0.9452, 100: 0.9671, 110: 1.0008,
    120: 1.0388, 130: 1.0602, 140: 1.0791, 150: 1.1033, 160: 1.1151, 170: 1.1656, 180: 1.1602}
- index: 4
  demands_veh_h: {E: 1700, S: 1400, W: 1400, N: 400}
  y_total: 0.903
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.0629
  mean_p: {40: 1.2692, 50: 1.0992, 60: 1.0, 70: 0.9498, 80: 0.9287, 90: 0.917, 100: 0.9401, 110: 0.9512,
    120: 0.9651, 130: 1.0075, 140: 0.9982, 150: 1.0254, 160: 1.0384, 170: 1.0224, 180: 1.0346}
- index: 5
  demands_veh_h: {E: 800, S: 400, W: 700, N: 1400}
  y_total: 0.6825
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0155
  mean_p: {40: 1.0452, 50: 0.9931, 60: 1.0, 70: 1.0165, 80: 0.9851, 90: 0.9616, 100: 0.9695, 110: 0.9836,
    120: 0.955, 130: 0.9832, 140: 0.9965, 150: 0.9981, 160: 0.9875, 170: 1.0039, 180: 1.0021}
- index: 6
  demands_veh_h: {E: 400, S: 700, W: 800, N: 1000}
  y_total: 0.6139
  best_cycle_s: 50
  in_fit: true
  censored_share_at_best: 0.0313
  mean_p: {40: 1.0486, 50: 0.9836, 60: 1.0, 70: 1.016, 80: 0.998, 90: 0.9876, 100: 1.0033, 110: 1.0166,
    120: 1.0241, 130: 1.0318, 140: 1.0262, 150: 1.045, 160: 1.0568, 170: 1.0649, 180: 1.0573}
- index: 7
  demands_veh_h: {E: 600, S: 500, W: 700, N: 600}
  y_total: 0.4699
  best_cycle_s: 70
  in_fit: true
  censored_share_at_best: 0.0228
  mean_p: {40: 0.9072, 50: 0.9569, 60: 1.0, 70: 0.9043, 80: 0.9328, 90: 0.9479, 100: 0.9328, 110: 0.9384,
    120: 0.9529, 130: 0.9566, 140: 0.9494, 150: 0.9558, 160: 0.97, 170: 0.9786, 180: 0.9853}
- index: 8
  demands_veh_h: {E: 1700, S: 600, W: 900, N: 1000}
  y_total: 0.7821
  best_cycle_s: 80
  in_fit: true
  censored_share_at_best: 0.0609
  mean_p: {40: 1.2658, 50: 1.1389, 60: 1.0, 70: 0.9183, 80: 0.9155, 90: 0.9287, 100: 0.9364, 110: 0.9759,
    120: 0.993, 130: 0.9876, 140: 1.0225, 150: 1.026, 160: 1.0548, 170: 1.0432, 180: 1.0422}
- index: 9
  demands_veh_h: {E: 1500, S: 400, W: 1800, N: 400}
  y_total: 0.6687
  best_cycle_s: 110
  in_fit: true
  censored_share_at_best: 0.04
  mean_p: {40: 1.0891, 50: 0.9708, 60: 1.0, 70: 0.9641, 80: 0.9485, 90: 0.9412, 100: 0.9252, 110: 0.9137,
    120: 0.9184, 130: 0.9164, 140: 0.9428, 150: 0.9339, 160: 0.9959, 170: 0.9689, 180: 0.9722}
- index: 10
  demands_veh_h: {E: 1000, S: 500, W: 800, N: 700}
  y_total: 0.5657
  best_cycle_s: 90
  in_fit: true
  censored_share_at_best: 0.026
  mean_p: {40: 1.0518, 50: 1.0137, 60: 1.0, 70: 0.9482, 80: 0.9669, 90: 0.9172, 100: 0.9342, 110: 0.9486,
    120: 0.9411, 130: 0.9457, 140: 0.9636, 150: 0.9437, 160: 0.962, 170: 0.9495, 180: 0.9567}
- index: 11
  demands_veh_h: {E: 1100, S: 400, W: 1200, N: 600}
  y_total: 0.5825
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0356
  mean_p: {40: 1.0798, 50: 1.0447, 60: 1.0, 70: 1.0232, 80: 0.9825, 90: 1.0017, 100: 0.9845, 110: 0.9866,
    120: 0.9753, 130: 0.9958, 140: 1.0049, 150: 1.0022, 160: 1.0011, 170: 1.0143, 180: 1.0095}
- index: 12
  demands_veh_h: {E: 400, S: 800, W: 500, N: 1100}
  y_total: 0.6248
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0011
  mean_p: {40: 0.9477, 50: 0.9832, 60: 1.0, 70: 1.0244, 80: 1.0428, 90: 1.0618, 100: 1.0659, 110: 1.0669,
    120: 1.055, 130: 1.0802, 140: 1.0891, 150: 1.0856, 160: 1.0989, 170: 1.0921, 180: 1.1063}
- index: 13
  demands_veh_h: {E: 800, S: 600, W: 500, N: 400}
  y_total: 0.4433
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0105
  mean_p: {40: 0.8755, 50: 0.9557, 60: 1.0, 70: 0.8951, 80: 0.9017, 90: 0.9497, 100: 0.8804, 110: 0.9067,
    120: 0.9212, 130: 0.8939, 140: 0.917, 150: 0.9335, 160: 0.9224, 170: 0.9362, 180: 0.9518}
- index: 14
  demands_veh_h: {E: 600, S: 800, W: 500, N: 500}
  y_total: 0.4943
  best_cycle_s: 40
  in_fit: true
  censored_share_at_best: 0.0045
  mean_p: {40: 0.8909, 50: 0.9427, 60: 1.0, 70: 1.034, 80: 1.0231, 90: 0.9859, 100: 0.9896, 110: 1.0084,
    120: 1.029, 130: 0.9926, 140: 1.0105, 150: 1.0284, 160: 1.0163, 170: 1.0269, 180: 1.0312}
- index: 15
  demands_veh_h: {E: 400, S: 400, W: 1300, N: 500}
  y_total: 0.4728
  best_cycle_s: 120
  in_fit: true
  censored_share_at_best: 0.0424
  mean_p: {40: 1.0488, 50: 1.0285, 60: 1.0, 70: 1.0254, 80: 0.9981, 90: 1.0095, 100: 0.9998, 110: 1.0096,
    120: 0.997, 130: 1.005, 140: 0.9975, 150: 1.0057, 160: 1.0145, 170: 1.0219, 180: 1.0202}
