# Free-catenary flight, no box contact: the prior work's lowest-point / yaw / span
# parametrisation (RA-L 2021, experiment 1: lowest point held while span and yaw change).
# Climb, widen and narrow the span, turn the cable plane a quarter turn, land.
version: 1
name: hover
description: Free-catenary flight — climb, change span and yaw, land.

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
    height_m: 0.6
    duration_s: 3.0
  - action: move              # span 0.6 -> 0.8 m: the cable rises toward the quads
    lowest_point_m: [0.0, 0.0, 0.35]
    yaw_rad: 0.0
    span_m: 0.8
    duration_s: 4.0
  - action: move              # a quarter turn of the cable plane, span back to 0.6 m
    lowest_point_m: [0.0, 0.0, 0.3]
    yaw_rad: pi/2
    span_m: 0.6
    duration_s: 5.0
  - action: hold
    duration_s: 2.0
  - action: land
    duration_s: 3.0
