# Paper experiment "dragging and then rolling": free flight (0-11 s), then drag the box on a
# low-friction floor (5.5 s), then roll it over its front edge where the floor turns
# high-friction. The floor changes at x = 0.55 m: the drag ends with the box's centre at
# x = 0.5 m, so the edge it rolls over already stands on the rough part.
version: 1
name: drag_then_roll
description: Free flight, drag on low friction, then roll where the friction turns high.

fleet:
  driver: sim
  vehicles:
    - name: cf1
      uri: sim://cf1
      profile: crazybolt
      initial_position_m: [-0.8, -0.3, 0.0]
    - name: cf2
      uri: sim://cf2
      profile: crazybolt
      initial_position_m: [-0.8, 0.3, 0.0]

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
  initial_position_m: [0.0, 0.0]
  initial_yaw_rad: 0.0

surface:
  friction: 0.2
  zones:
    - name: rough
      min_m: [0.55, -1.0]
      max_m: [2.0, 1.0]
      friction: 1.0

safety:
  min_altitude_m: 0.15
  geofence: {min_m: [-2.0, -2.0, 0.0], max_m: [2.0, 2.0, 2.0]}

plan:
  - action: takeoff
    height_m: 0.5
    duration_s: 3.0
  - action: move                  # free catenary: swing the cable plane across the box's path
    lowest_point_m: [-0.6, 0.0, 0.25]
    yaw_rad: pi/2
    span_m: 0.7
    duration_s: 8.0
  - action: drag
    path:
      type: line
      end_m: [0.5, 0.0]
      duration_s: 5.5
      timing: min_jerk
    contact:
      height_m: 0.05
  - action: roll
    faces: 1
    duration_per_face_s: 4.0
    contact:
      height_m: 0.12
  - action: land
    duration_s: 3.0
