# The agent config of the example corridor (networks.yaml beside this file): the shipped
# config/agent.yaml with the bottleneck capacities and the capacity drop measured on the
# example's 4-lane section (`one_section`), by the shipped config's rules. The table is the
# shipped one (learnt on the shipped 5-lane section); `train_agent --scenarios-file
# scenarios.yaml --config agent.yaml --out q.npz` learns one here, and table_path names it.
# test/test_own_corridor.py keeps every other value the shipped one's.
# Parameters of the Q-learning freeway traffic control (FTC) agent, read by
# ftc_ros.agent.config.  Yuan & Ioannou, subsection "Freeway Traffic Control Agent".
# Units are in the key names (km/h, veh/h, m, s).

agent:
  # Discount factor gamma (ftc_ros.agent.qlearning: horizon 1 / (1 - gamma) = 5 cycles of 30 s).
  gamma: 0.8
  deploy_min_visits: 3
  fallback: feedback
  fallback_scope: incident
  # Free-flow speed v_f of the reward and of rho* = min{d, 0.95 C_b} / v_f; the paper's 100.
  free_flow_speed_kmh: 100
  # Reference on-ramp queue w_r of the reward (R = 0 beyond it).  The on-ramp stores 400 m
  # between the cross street and the meter (config/networks.yaml: onramp_storage_m); 300 m
  # leaves 100 m (about 13 cars at 7.5 m) of margin before the queue spills back into the
  # intersection.
  reference_queue_m: 300
  # State with the arterial variables (n_p and the 4 estimated demands): the coordinated
  # agent.  false gives the paper's "QL without coordination".
  coordinated: true
  # Bottleneck capacity C_b of rho*, veh/h (all lanes), the lowest seed rounded down:
  bottleneck_capacity_veh_h:
    # 4-lane on-ramp merge (measure_capacity --network one_section --networks-file
    # config/examples/own_corridor/networks.yaml --bed merge --seeds 1 2 3): pre-queue
    # capacity 7,608-7,992 veh/h, discharge 7,367-7,428 veh/h.
    no_incident: 7600
    # Incident (side lane blocked, 3 open lanes) with the incident's LC advice on (the same
    # with --bed incident --lc-advice): pre-queue capacity 4,920-5,028 veh/h, discharge
    # 4,502-4,538 veh/h.
    incident: 4900
  # Capacity-drop factor eps0: the informed incident's measured drop, 7.9-10.5 % over the
  # 3 seeds (mean 9.1 %); the merge's 3.2-7.1 % (mean 5.3 %).
  capacity_drop_factor: 0.09

convergence:
  # A pair is converged when each of its last `window` updates changed Q by < tolerance.
  tolerance: 0.01
  window: 3

training:
  scenario: training      # config/scenarios.yaml
  episodes: 200           # default budget of one train_agent call
  # Episodes run in parallel on one frozen copy of the table before the learner applies
  # them.  Independent of `workers`, so a seed gives the same table on any worker count.
  batch_episodes: 4
  workers: 2              # processes, one SUMO each
  seed: 1
  # The default table: relative paths are taken in the ftc_ros package folder, so this is
  # the table shipped with the package (made by train_agent, see docs/AGENT.md, "Training").
  table_path: data/qtable.npz

# The most upstream VSL sign (the paper's v0 and L0; ftc_ros.agent.upstream_vsl.UpstreamVsl),
# commanded by the coordinated agent in every run, as in the paper (docs/AGENT.md, "Upstream
# VSL sign").
upstream_vsl:
  enabled: true
  # Triangular fundamental diagram of our freeway (docs/BASELINES.md, measure_fd --seeds
  # 1 2): capacity 2,040 veh/h/lane (2,023 and 2,062) at 28.1 veh/km/lane, jam density
  # 1000 m / 7.5 m per lane, so w = 2040 / (133.3 - 28.1) = 19.4 km/h.
  backward_wave_speed_kmh: 19.4
  jam_density_veh_km_lane: 133.3
  # A section at or above this density per lane is an active bottleneck (v0 sized for C_b).
  critical_density_veh_km_lane: 28.1
  # When the incident (a closed lane) is the bottleneck v0 is sized for, (1 - eps0) C_b:
  # 'queue' once its section or one upstream of it is active, i.e. once its demand exceeds
  # what it passes and a queue forms; 'closed_lane' from the closure on, whether it queues
  # or not.  At moderate demand the informed incident does not queue, and 'closed_lane'
  # slows the upstream zone for nothing (docs/AGENT.md, "Upstream VSL sign").
  activation: queue
  during_incident: false
  # L0 = margin x the paper's lower bound when the incident becomes the bottleneck (t0;
  # the incident time with activation closed_lane) ("slightly greater"), at
  # least l0_min_m; it covers the last L0 of the 4 km upstream zone (all of it if longer).
  l0_margin: 1.1
  l0_min_m: 500
  # The sign's lowest limit, km/h, a multiple of 10 in [10, 100]: the paper's 60.  With it
  # the sign cannot hold the inflow to the incident's discharge (the lowest limit still
  # passes about 9,800 veh/h); v0 for the incident is 17.0 km/h, which 10 would allow
  # (docs/AGENT.md, "Upstream VSL sign").  In-process runs only: the simulator node's
  # command check refuses upstream limits below 60 km/h.
  speed_min_kmh: 60
  # The lane drop of L_b: where the blocked stretch starts in the section that reports the
  # closed lane, m from the section's start.  config/networks.yaml: the deceleration lane
  # (deceleration_lane_m 200) plus incident.offset_after_diverge_m (350), on the corridor
  # and the single-section network alike.
  lane_drop_offset_m: 550
