# Paper experiment "rolling": the box tracks x = t, y = 0.5 while its tip angle is driven
# from 0 to pi/2 over its front edge, on a high-friction floor where it cannot be dragged.
# Contact near the top of the rear face: z_roll = 0.12 m (3.5 cm below the top edge),
# gamma = pi/12, alpha = pi/4.
version: 1
name: roll
description: Roll the box over one edge along x at y = 0.5 on high friction.

fleet:
  driver: sim
  vehicles:
    - name: cf1
      uri: sim://cf1
      profile: crazybolt
      initial_position_m: [-0.8, 0.2, 0.0]
    - name: cf2
      uri: sim://cf2
      profile: crazybolt
      initial_position_m: [-0.8, 0.8, 0.0]

mocap:
  kind: sim
  rate_hz: 120
  noise_std_m: 0.001
  latency_s: 0.01

cable:
  length_m: 1.0
  linear_density_kg_m: 0.01

box:
  size_m: [0.155, 0.155, 0.155]
  mass_kg: 0.08
  initial_position_m: [0.0, 0.5]
  initial_yaw_rad: 0.0

surface:
  friction: 1.0                   # high friction: rolling

safety:
  min_altitude_m: 0.15
  geofence: {min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}

plan:
  - action: takeoff
    height_m: 0.5
    duration_s: 3.0
  - action: roll
    faces: 1
    heading_rad: 0.0
    duration_per_face_s: 4.0
    contact:
      height_m: 0.12
      gamma_rad: pi/12
      alpha_rad: pi/4
  - action: land
    duration_s: 3.0
