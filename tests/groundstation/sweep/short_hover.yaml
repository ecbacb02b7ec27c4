# The shortest flight worth sweeping in tests: take off, hold, land (about 3 s of flight).
version: 1
name: short_hover
description: Take off, hold briefly, land.

fleet:
  driver: sim
  vehicles:
    - name: cf1
      uri: sim://cf1
      profile: crazybolt
      initial_position_m: [-0.3, 0.0, 0.0]
    - name: cf2
      uri: sim://cf2
      profile: crazybolt
      initial_position_m: [0.3, 0.0, 0.0]

mocap:
  kind: sim
  rate_hz: 120
  noise_std_m: 0.001
  latency_s: 0.01

cable:
  length_m: 1.0
  linear_density_kg_m: 0.01

box:                       # the paper's box, parked out of the way
  size_m: [0.155, 0.155, 0.155]
  mass_kg: 0.08
  initial_position_m: [1.5, 1.5]

surface:
  friction: 0.5

safety:
  min_altitude_m: 0.15
  geofence: {min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}

plan:
  - action: takeoff
    height_m: 0.5
    duration_s: 1.5
  - action: hold
    duration_s: 0.5
  - action: land
    duration_s: 1.5
