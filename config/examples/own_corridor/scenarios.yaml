# The scenarios of the example corridor (networks.yaml and demand.yaml beside this file).
# Times in s, speeds in km/h. Read by sim_ros.scenario.
# A scenarios file replaces the shipped config/scenarios.yaml whole: its simulation, vehicle
# and incident_model blocks are the shipped ones (test/test_own_corridor.py keeps them
# so). Run it with any command that takes --scenarios-file:
#
#   run_scenario --scenarios-file config/examples/own_corridor/scenarios.yaml \
#       --scenario quick --controller feedback \
#       --agent-config config/examples/own_corridor/agent.yaml \
#       --feedback-config config/examples/own_corridor/feedback.yaml
#   train_agent --scenarios-file config/examples/own_corridor/scenarios.yaml \
#       --config config/examples/own_corridor/agent.yaml --out q.npz
#   evaluate --scenarios-file config/examples/own_corridor/scenarios.yaml \
#       --agent-config config/examples/own_corridor/agent.yaml \
#       --feedback-config config/examples/own_corridor/feedback.yaml \
#       --scenario peak --scenario peak_incident --controller none \
#       --controller feedback --controller alinea --seeds 1-3
#
# agent.yaml and feedback.yaml beside this file hold the controllers' constants measured on
# the example's section (docs/CORRIDOR.md, "Your own corridor").
#
# Relative paths are read from this file's folder.
networks_file: networks.yaml

simulation:
  step_length_s: 0.5        # half-second ramp red times need a 0.5 s step
  control_period_s: 30      # the paper's control cycle T
  time_to_teleport_s: 300
  sample_period_s: 5        # density and queue sampling inside a control cycle
  # Arterial signals: 'planner' runs the traffic-responsive plans of arterial_ros (the
  # paper's), recomputed every planning period from the approach counts; 'fixed' keeps the
  # default plan below. cycle_model: 'paper' (alpha1 = 136.8, alpha2 = -357.7, the paper's
  # VISSIM fit), 'calibrated' (config/cycle_model.yaml, fitted in SUMO with the paper's
  # phase-5 rule) or 'calibrated_per_lane' (config/cycle_model_per_lane.yaml, the left
  # phase sized by its critical lane; needs left_phase_ratio: per_lane). docs/SIGNALS.md.
  signal_control: planner
  signal_planning_period_s: 300
  # Shortest green of a planned phase, s. The paper gives none; with none, a phase whose
  # counted demand falls to 0 (its queue blocked upstream of the count detectors) gets no
  # green at all and its vehicles wait until SUMO teleports them (docs/SIGNALS.md).
  min_green_s: 4
  cycle_model: paper
  # Phase 5's flow ratio: 'per_lane' sizes the left-turn phase by its critical lane (the
  # single left lane of the busier of the two approaches), as the critical-lane method
  # does; 'paper' divides the left turns by the whole 4-lane approach's saturation flow,
  # which gives the westbound lefts at the interchanges a 7-8 s green they cannot
  # discharge in: their queue blocks the through lanes and backs onto the ramp terminals
  # (docs/SIGNALS.md).
  left_phase_ratio: per_lane
  # Fixed 5-phase plan: what the signals run before the first plan, and with 'fixed'.
  default_signal_plan: {cycle_s: 90, greens_s: [12, 26, 12, 16, 8]}
  yellow_s: 3               # after each phase; with the all-red the lost time is 16 s
  all_red_s: 1              # after phase 5
  meter_green_s: 3          # ramp meter green; the red is the control variable

# Driver model, calibrated with `measure_capacity` (docs/CAPACITY.md). Krauss with a 1 s
# action step on a 0.5 s simulation step is the setting that produced a capacity drop at
# forced merges on these machines (shared/reference/sumo-measurements.md).  Queue memory
# gives the incident its capacity drop (6.5-8.7 % over seeds 1-3; 4.1-6.4 % with the drivers
# informed; docs/CAPACITY.md).
vehicle:
  car_following: Krauss
  accel: 2.6
  decel: 4.5
  sigma: 0.5
  tau: 1.0
  length: 5.0
  min_gap: 2.5
  action_step_length_s: 1.0
  speed_factor: "normc(1,0.1,0.2,2)"
  emission_class: HBEFA4/PC_petrol_Euro-4
  lane_change_model: LC2013
  lc_strategic: 1.0
  lc_cooperative: 1.0
  lc_speed_gain: 1.0
  lc_keep_right: 1.0
  # Drivers' memory of a queue (Treiber & Helbing's memory effect): a mainline driver who
  # has driven below jam_speed_kmh keeps tau x tau_factor until hold_s after it; leave the
  # block out for SUMO's plain Krauss drivers (docs/CAPACITY.md, "Alternatives measured").
  queue_memory: {tau_factor: 1.2, hold_s: 60, jam_speed_kmh: 30}

# How drivers meet an incident: stopped vehicles block the side lane over the network's
# incident stretch (a short edge), so drivers see it late and merge out close to it, and the
# open lanes beside it are slowed by rubbernecking. Measured in docs/CAPACITY.md.
incident_model:
  rubbernecking_speed_kmh: 40

# Each scenario takes its demand from demand.yaml beside this file (demand_source) and
# measures the vehicles that want to enter in [warmup_s, duration_s), as the shipped
# evaluation scenarios do (docs/CORRIDOR.md, "Every vehicle counted").
scenarios:
  peak:
    description: The example corridor at its demand, no incident.
    network: three_sections
    demand_source: {file: demand.yaml}
    demand_factor: 1.0
    duration_s: 2400
    warmup_s: 600
    cooldown_max_s: 3600
  peak_incident:
    description: The example corridor at +30 % demand; the right lane of section 2 is
      blocked 10-30 min.
    network: three_sections
    demand_source: {file: demand.yaml}
    demand_factor: 1.3
    duration_s: 2400
    warmup_s: 600
    cooldown_max_s: 3600
    incident: {start_s: 600, end_s: 1800}
  quick:
    description: A 10-minute run of the example corridor, to check it works.
    network: three_sections
    demand_source: {file: demand.yaml}
    demand_factor: 1.0
    duration_s: 600
    warmup_s: 120
  training:
    description: Offline training episode on the example's single section (train_agent
      --scenarios-file this file); an incident with probability 0.2 after the warm-up,
      the demand level drawn per episode.
    network: one_section
    demand_source: {file: demand.yaml}
    demand_factor: [0.8, 1.0, 1.2, 1.4, 1.6]
    duration_s: 1800
    warmup_s: 300
    incident: {start_s: 300, end_s: 1500, probability: 0.2}
