# An example of your own corridor: a 4-lane freeway with 3 sections (2 on-ramps, 3
# off-ramps) beside 4 signalised intersections. The format is config/networks.yaml's
# (docs/CORRIDOR.md, "Your own corridor"); the scenarios.yaml beside this file names it
# (networks_file), so no shipped file is edited. Lengths in m, speeds in km/h.
# `one_section` is its freeway's geometry in a single section, the bed on which
# `measure_fd --network one_section --networks-file THIS` and `measure_capacity` measure
# the constants of the controllers (config/feedback.yaml, config/agent.yaml).

networks:
  three_sections:
    description: 4-lane freeway with 3 sections, 2 on-ramps, 3 off-ramps, beside 4
      signalised intersections (an example of a corridor of your own).
    freeway: &freeway
      lanes: 4
      speed_limit_kmh: 100
      entry_m: 1000            # insertion stretch before the upstream VSL zone
      upstream_zone_m: 2000    # the upstream VSL zone (v0 / L0)
      upstream_zone_edges: 2
      exit_m: 1000             # stretch after the last section, where trips end
      length_factor: 1.05      # freeway section length / arterial link beside it
      deceleration_lane_m: 200
      diverge_to_merge_m: 700
      acceleration_lane_m: 250
      offramp_m: 450
      onramp_storage_m: 400
      onramp_meter_to_merge_m: 80
      ramp_speed_kmh: 60
      offramp_terminal: free_right
    arterial: &arterial
      speed_limit_kmh: 60
      link_lanes: 2
      approach_lanes: 4        # right, 2 through, left
      approach_m: 100
      cross_street_m: 800
      ramp_terminal_m: 300
    # Intersection spacing along the arterial, north to south: 4 intersections.
    intersection_spacing_m: [1300, 1700, 1500]
    # One entry per freeway section, north to south; section i has its interchange at
    # intersection i.
    sections:
      - {onramp: true, offramp: true}
      - {onramp: true, offramp: true}
      - {onramp: false, offramp: true}
    # A lane-blocking incident between section 2's diverge and merge (lane 0: the right).
    incident: {section: 2, lane: 0, offset_after_diverge_m: 350, length_m: 60}

  one_section:
    description: One section of the example's freeway with its on-ramp, off-ramp and
      intersection, for measure_fd and measure_capacity.
    freeway:
      <<: *freeway
      upstream_zone_m: 1000
      upstream_zone_edges: 1
      entry_m: 600
      exit_m: 600
    arterial: *arterial
    intersection_spacing_m: []
    section_lengths_m: [1600]
    sections:
      - {onramp: true, offramp: true}
    incident: {section: 1, lane: 0, offset_after_diverge_m: 350, length_m: 60}
