# Demand tables (veh/h) for the moderate level; the high level multiplies every entry by the
# scenario's demand_factor (1.4, the paper's +40 %). Read by sim_ros.demand.
#
# Source: the paper used PeMS (freeway, April 2019 hourly averages on I-710) and LADOT turning
# counts; neither can be fetched here (no internet). These values are synthetic, chosen to
# have that shape: a 5-lane freeway carrying ~6,600 veh/h at the upstream boundary, off-ramp
# flows of 350-500 veh/h, and turning counts of major Los Angeles arterial intersections
# (main street 550-700 veh/h per direction, cross streets 300-450 veh/h), sized so that the
# arterial saturates at about twice the moderate demand, as the paper observed (the flow
# ratio Y of the 5-phase plan is about 0.5 at the moderate level). Each movement is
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
  - {intersection: 1, eastbound: {onramp: [410, 51], east: [220, 27]},
     westbound: {onramp: [180, 22], west: [450, 56]},
     offramp: {west: [352, 44], east: [130, 16]}}
  - {intersection: 2, eastbound: {onramp: [360, 45], east: [255, 31]},
     westbound: {onramp: [195, 24], west: [355, 44]},
     offramp: {west: [390, 48], east: [140, 17]}}
  - {intersection: 3, eastbound: {onramp: [345, 42], east: [210, 26]},
     westbound: {onramp: [180, 22], west: [415, 51]},
     offramp: {west: [355, 44], east: [140, 17]}}
  - {intersection: 4, eastbound: {onramp: [350, 44], east: [265, 33]},
     westbound: {onramp: [150, 18], west: [440, 55]},
     offramp: {west: [357, 44], east: [140, 17]}}
  - {intersection: 5, eastbound: {onramp: [345, 42], east: [260, 32]},
     westbound: {onramp: [150, 18], west: [385, 48]},
     offramp: {west: [352, 44], east: [165, 20]}}
  - {intersection: 6, eastbound: {east: [245, 30]},   # section 6 has no on-ramp
     westbound: {west: [370, 46]},
     offramp: {west: [392, 49], east: [130, 16]}}

# Turning flows of each intersection (north to south).
intersections:
  - intersection: 1
    S: {l: [70, 12], t: [485, 60], r: [65, 11]}
    N: {l: [60, 10], t: [475, 59], r: [60, 9]}
    E: {l: [50, 8], t: [270, 33], r: [50, 8]}
    W: {l: [90, 15], t: [230, 28], r: [75, 12]}
  - intersection: 2
    S: {l: [75, 12], t: [475, 59], r: [70, 12]}
    N: {l: [65, 11], t: [425, 53], r: [60, 9]}
    E: {l: [60, 10], t: [225, 28], r: [45, 8]}
    W: {l: [85, 14], t: [220, 27], r: [75, 12]}
  - intersection: 3
    S: {l: [75, 12], t: [415, 52], r: [60, 10]}
    N: {l: [60, 10], t: [440, 55], r: [75, 12]}
    E: {l: [60, 9], t: [290, 35], r: [40, 7]}
    W: {l: [85, 14], t: [250, 31], r: [80, 13]}
  - intersection: 4
    S: {l: [65, 11], t: [455, 56], r: [60, 10]}
    N: {l: [75, 12], t: [400, 50], r: [60, 9]}
    E: {l: [55, 8], t: [270, 33], r: [40, 7]}
    W: {l: [90, 15], t: [220, 27], r: [75, 12]}
  - intersection: 5
    S: {l: [75, 12], t: [470, 59], r: [65, 11]}
    N: {l: [75, 12], t: [440, 55], r: [75, 12]}
    E: {l: [55, 8], t: [260, 32], r: [50, 8]}
    W: {l: [75, 12], t: [215, 27], r: [75, 12]}
  - intersection: 6
    S: {l: [65, 11], t: [540, 67], r: [60, 10]}
    N: {l: [60, 10], t: [445, 55], r: [60, 10]}
    E: {l: [50, 8], t: [250, 31], r: [50, 8]}
    W: {l: [90, 15], t: [265, 33], r: [75, 12]}
  - intersection: 7
    S: {l: [65, 11], t: [440, 55], r: [55, 8]}
    N: {l: [60, 10], t: [485, 60], r: [60, 9]}
    E: {l: [60, 10], t: [230, 28], r: [45, 8]}
    W: {l: [75, 12], t: [235, 29], r: [75, 12]}
