# Monte Carlo acceptance case (issue #4), AUV DVL/INS with depth: a lawn-mower survey at 50 m
# depth and 1.5 m/s at 63.4° N (three 250 m lines, 30 m apart, ≈ 620 s), DVL bottom track at
# 1 Hz 0.8 m ahead of and 0.3 m below the IMU (random-constant scale factor, bias and
# misalignment, white noise), pressure depth and a magnetic compass (white 0.5°) at 1 Hz.
# No position fixes: the horizontal position drifts and the filter must say by how much.
# The IMU has only the errors configs/mc_auv_dvl.yaml models exactly: white noise, turn-on
# bias and bias random walk.
name: mc_auv_dvl
description: Monte Carlo case - AUV DVL/INS with depth and compass, lawn-mower at 50 m, tactical IMU
seed: 0
trajectory:
  start: {lat: 63.4 deg, lon: 10.4 deg, height: -50 m, yaw: 20 deg, v_EB_B: {value: [1.5, 0, 0], unit: m/s}}
  segments:
    - {duration: 30 s}
    - {pattern: lawnmower, line_length: 250 m, spacing: 30 m, n_lines: 3, speed: 1.5 m/s, turn_radius: 15 m}
    - {duration: 30 s}
imu:
  rate: 100 Hz
  preset: perfect
  gyro: {white: 0.1, bias: 1.0, bias_random_walk: 3.0}
  accel: {white: 0.03, bias: 1000.0, bias_random_walk: 300.0}
sensors:
  dvl:
    kind: dvl_bottom_track
    times: {rate: 1 Hz}
    lever_arm: {value: [0.8, 0, 0.3], unit: m}
    errors: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.1 deg, sigma: 1 cm/s}
  depth:
    kind: depth
    times: {rate: 1 Hz}
    errors: {sigma: 0.05 m}
  compass:
    kind: compass
    times: {rate: 1 Hz}
    errors: {sigma: 0.5 deg}
