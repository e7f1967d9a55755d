# Demand tables (veh/h) for the moderate level; the high level multiplies every entry by the
# scenario's demand_factor (1.4, the paper's +40 %). Read by sim_ros.demand.
#
# Source: the paper used PeMS (freeway, April 2019 hourly averages on I-710) and LADOT turning
# counts; neither can be fetched here (no internet). These values are synthetic, chosen to
# have that shape: a 5-lane freeway carrying ~6,600 veh/h at the upstream boundary, off-ramp
# flows of 350-500 veh/h, and turning counts of major Los Angeles arterial intersections
# (main street 700-900 veh/h per direction, cross streets 400-600 veh/h). Each movement is
# [mean, standard deviation]; every run draws its flows from N(mean, sd) (truncated at 0),
# with the run's seed. Turning ratios the planner uses are estimated from the means only,
# y_t = mu_t / (mu_l + mu_t + mu_r), as in the paper.
#
# Approaches are named by the direction of travel: S = southbound (from the north leg),
# N = northbound, E = eastbound (from the west leg), W = westbound (from the east leg, where
# the ramps are). Movements: l (left), t (through), r (right). At an entrance approach the
# movement flows are the input; at an inner approach only their ratios matter.

freeway:
  input_veh_h: [6600, 250]
  # Historical mean off-ramp flow of each section, s-bar_i (also the planner's s-bar).
  offramp_mean_veh_h: [420, 380, 450, 400, 430, 480]

# Ramp terminals on the east leg of the intersections with an interchange.
#   eastbound: traffic that crossed the intersection eastwards: on-ramp or further east;
#   westbound: traffic from the east entrance: on-ramp (a left turn) or on to the intersection;
#   offramp:   traffic leaving the freeway: west to the intersection, or east.
ramp_terminal:
  - {intersection: 1, eastbound: {onramp: [275, 34], east: [220, 27]},
     westbound: {onramp: [180, 22], west: [450, 56]},
     offramp: {west: [352, 44], east: [130, 16]}}
  - {intersection: 2, eastbound: {onramp: [240, 30], east: [255, 31]},
     westbound: {onramp: [195, 24], west: [355, 44]},
     offramp: {west: [390, 48], east: [140, 17]}}
  - {intersection: 3, eastbound: {onramp: [230, 28], east: [210, 26]},
     westbound: {onramp: [180, 22], west: [415, 51]},
     offramp: {west: [355, 44], east: [140, 17]}}
  - {intersection: 4, eastbound: {onramp: [235, 29], east: [265, 33]},
     westbound: {onramp: [150, 18], west: [440, 55]},
     offramp: {west: [357, 44], east: [140, 17]}}
  - {intersection: 5, eastbound: {onramp: [230, 28], east: [260, 32]},
     westbound: {onramp: [150, 18], west: [385, 48]},
     offramp: {west: [352, 44], east: [165, 20]}}
  - {intersection: 6, eastbound: {east: [245, 30]},   # section 6 has no on-ramp
     westbound: {west: [370, 46]},
     offramp: {west: [392, 49], east: [130, 16]}}

# Turning flows of each intersection (north to south).
intersections:
  - intersection: 1
    S: {l: [90, 15], t: [630, 78], r: [85, 14]}
    N: {l: [80, 13], t: [615, 76], r: [75, 12]}
    E: {l: [65, 10], t: [350, 43], r: [65, 10]}
    W: {l: [115, 19], t: [300, 37], r: [95, 15]}
  - intersection: 2
    S: {l: [95, 15], t: [615, 76], r: [90, 15]}
    N: {l: [85, 14], t: [555, 69], r: [75, 12]}
    E: {l: [80, 13], t: [290, 36], r: [60, 10]}
    W: {l: [110, 18], t: [285, 35], r: [95, 15]}
  - intersection: 3
    S: {l: [95, 15], t: [540, 67], r: [80, 13]}
    N: {l: [80, 13], t: [570, 71], r: [95, 15]}
    E: {l: [75, 12], t: [375, 46], r: [55, 9]}
    W: {l: [110, 18], t: [325, 40], r: [105, 17]}
  - intersection: 4
    S: {l: [85, 14], t: [590, 73], r: [80, 13]}
    N: {l: [100, 16], t: [520, 65], r: [75, 12]}
    E: {l: [70, 11], t: [350, 43], r: [55, 9]}
    W: {l: [120, 20], t: [285, 35], r: [95, 15]}
  - intersection: 5
    S: {l: [95, 15], t: [610, 76], r: [85, 14]}
    N: {l: [100, 16], t: [570, 71], r: [95, 15]}
    E: {l: [70, 11], t: [340, 42], r: [65, 10]}
    W: {l: [100, 16], t: [280, 35], r: [100, 16]}
  - intersection: 6
    S: {l: [85, 14], t: [700, 87], r: [80, 13]}
    N: {l: [80, 13], t: [580, 72], r: [80, 13]}
    E: {l: [65, 10], t: [325, 40], r: [65, 10]}
    W: {l: [115, 19], t: [345, 43], r: [100, 16]}
  - intersection: 7
    S: {l: [85, 14], t: [570, 71], r: [70, 11]}
    N: {l: [80, 13], t: [630, 78], r: [75, 12]}
    E: {l: [80, 13], t: [300, 37], r: [60, 10]}
    W: {l: [100, 16], t: [305, 38], r: [100, 16]}
