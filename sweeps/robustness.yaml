# The semicircle drag under worse mocap (noise, latency) and a heavier box: where the box's
# tracking error grows past the paper's figures.
version: 1
name: robustness
description: Semicircle drag across mocap noise and latency and box mass.
mission: ../missions/drag_semicircle.yaml
axes:
  mocap.noise_std_m: [0.001, 0.005]
  mocap.latency_s: [0.01, 0.04]
  box.mass_kg: [0.08, 0.16]
seeds: 1
timeout_s: 600
metrics: [duration_s, box_position_error_rms_m, box_position_error_mean_m,
          box_yaw_error_rms_rad, missed_ticks]
