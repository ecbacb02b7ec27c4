# Paper experiment "dragging": the box is dragged along the semicircle
# x = sin t, y = cos t (t from 0 to pi) with its yaw along the path, on a low-friction floor.
# Contact low on the rear face, gamma = pi/12, alpha = pi/4. The paper's path runs at 1 m/s;
# here it is flown five times slower (duration 5 pi s), which the paper's quads also needed
# to keep the cable on the box.
version: 1
name: drag_semicircle
description: Drag the box along the paper's semicircle x = sin t, y = cos t on low friction.

fleet:
  driver: sim
  vehicles:
    - name: cf1
      uri: sim://cf1
      profile: crazybolt
      initial_position_m: [-0.8, 0.7, 0.0]
    - name: cf2
      uri: sim://cf2
      profile: crazybolt
      initial_position_m: [-0.8, 1.3, 0.0]

mocap:
  kind: sim
  rate_hz: 120
  noise_std_m: 0.001
  latency_s: 0.01

cable:
  length_m: 1.0
  linear_density_kg_m: 0.01

box:
  size_m: [0.155, 0.155, 0.155]   # width, length, height
  mass_kg: 0.08
  initial_position_m: [0.0, 1.0]
  initial_yaw_rad: 0.0

surface:
  friction: 0.2                   # low friction: dragging

safety:
  min_altitude_m: 0.15
  geofence: {min_m: [-2.5, -2.5, 0.0], max_m: [2.5, 2.5, 2.0]}

plan:
  - action: takeoff
    height_m: 0.5
    duration_s: 3.0
  - action: drag
    path:
      type: arc                   # x = sin t, y = cos t: centre 0, radius 1, from 90 deg, clockwise
      center_m: [0.0, 0.0]
      radius_m: 1.0
      start_angle_rad: pi/2
      sweep_rad: -pi
      duration_s: 15.708
    contact:
      height_m: 0.05
      gamma_rad: pi/12
      alpha_rad: pi/4
  - action: land
    duration_s: 3.0
