# Where dragging and rolling each succeed across floor friction and contact height, to set
# beside the quasi-static model (docs/models.md): rolling beats sliding only where the force to
# tip the box is below the force to slide it, above about mu 0.65 for the paper's box with
# the cable at 0.12 m (mu 0.55 at gamma = pi/12).
version: 1
name: drag_friction
description: Drag and roll across floor friction and contact height.
mission: [../missions/drag_semicircle.yaml, ../missions/roll.yaml]
axes:
  surface.friction: [0.3, 0.6, 0.9, 1.2]
  plan[1].contact.height_m: [0.08, 0.12]
seeds: 1
timeout_s: 600
metrics: [duration_s, box_position_error_rms_m, box_yaw_error_rms_rad, box_tilt_max_rad,
          box_faces_rolled, phases]
