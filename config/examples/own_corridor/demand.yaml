# The demand of the example corridor (networks.yaml beside this file), in the format of
# config/demand.yaml (read there for what each entry means). Flows in veh/h, each
# [mean, standard deviation]; a scenario's demand_factor multiplies them.

freeway:
  input_veh_h: [5200, 200]
  offramp_mean_veh_h: [400, 420, 450]

ramp_terminal:
  - {intersection: 1, eastbound: {onramp: [380, 47], east: [220, 27]},
     westbound: {onramp: [170, 21], west: [420, 52]},
     offramp: {west: [340, 42], east: [120, 15]}}
  - {intersection: 2, eastbound: {onramp: [350, 44], east: [250, 31]},
     westbound: {onramp: [160, 20], west: [380, 47]},
     offramp: {west: [360, 45], east: [130, 16]}}
  - {intersection: 3, eastbound: {east: [240, 30]},   # section 3 has no on-ramp
     westbound: {west: [370, 46]},
     offramp: {west: [380, 47], east: [130, 16]}}

intersections:
  - intersection: 1
    S: {l: [70, 12], t: [480, 60], r: [65, 11]}
    N: {l: [60, 10], t: [470, 58], r: [60, 9]}
    E: {l: [50, 8], t: [260, 32], r: [50, 8]}
    W: {l: [85, 14], t: [225, 28], r: [75, 12]}
  - intersection: 2
    S: {l: [75, 12], t: [460, 57], r: [70, 12]}
    N: {l: [65, 11], t: [430, 54], r: [60, 9]}
    E: {l: [60, 10], t: [230, 28], r: [45, 8]}
    W: {l: [85, 14], t: [220, 27], r: [75, 12]}
  - intersection: 3
    S: {l: [70, 12], t: [440, 55], r: [60, 10]}
    N: {l: [60, 10], t: [450, 56], r: [70, 12]}
    E: {l: [55, 9], t: [270, 33], r: [45, 7]}
    W: {l: [85, 14], t: [245, 30], r: [75, 12]}
  - intersection: 4
    S: {l: [65, 11], t: [440, 55], r: [55, 8]}
    N: {l: [60, 10], t: [480, 60], r: [60, 9]}
    E: {l: [60, 10], t: [230, 28], r: [45, 8]}
    W: {l: [75, 12], t: [235, 29], r: [75, 12]}
