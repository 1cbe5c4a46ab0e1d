# Estimator for the Monte Carlo AUV case (scenario mc_auv_dvl): the simulator's IMU figures,
# the DVL model with the scenario's random-constant scale factor (0.3 %), bias (2 mm/s) and
# misalignment (0.1° = 0.001745 rad) states, the depth and compass models (white errors
# only); start from the truth with the σ the Monte Carlo draws the initial error from.
# `navlab montecarlo mc_auv_dvl <this file>`.
imu:
  stream: imu
  spec: {gyro: {white: 0.1, bias: 1.0, bias_random_walk: 3.0},
         accel: {white: 0.03, bias: 1000.0, bias_random_walk: 300.0}}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: [0.003, 0.003, 0.003], bias_sigma: [0.002, 0.002, 0.002],
              misalignment_sigma: [0.001745, 0.001745, 0.001745]}
  depth: {model: depth}
  compass: {model: compass}
init: {mode: truth, sigma_pos_m: [2, 2, 0.5], sigma_vel_mps: 0.05, sigma_att_deg: [0.1, 0.1, 0.5]}
filter: {output_rate_hz: 1}
