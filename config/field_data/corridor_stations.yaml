# Station map (template): the PeMS station that counts each freeway element of the
# `corridor` network (config/networks.yaml), read by sim_ros.field_data.pems
# (load_station_map) for `import_demand --mapping` and a scenario's `demand_source`.
# docs/FIELD_DATA.md.
#
# The station ids below are PLACEHOLDERS (9000xx, not real PeMS ids): replace each with the
# id of the detector at that place (PeMS station metadata, District 7, I-710 southbound for
# the paper's corridor). Lane types are checked against the PeMS rows: the entry is a
# mainline (ML) station, on-ramps OR, off-ramps FR. A ramp without a detector: null (its
# flow then stays as in the base demand table).
network: corridor
description: I-710 southbound, the paper's six sections (template ids).
mainline_entry: 900001     # ML station upstream of section 1 (the freeway input)
sections:
  - {section: 1, offramp: 900111, onramp: 900112}
  - {section: 2, offramp: 900121, onramp: 900122}
  - {section: 3, offramp: 900131, onramp: 900132}
  - {section: 4, offramp: 900141, onramp: 900142}
  - {section: 5, offramp: 900151, onramp: 900152}
  - {section: 6, offramp: 900161}             # section 6 has no on-ramp
