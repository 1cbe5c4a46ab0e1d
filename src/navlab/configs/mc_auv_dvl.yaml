# Estimator for the Monte Carlo AUV case (scenario mc_auv_dvl): the simulator's IMU figures,
# the DVL model with the scenario's random-constant scale factor (0.3 %), bias (2 mm/s) and
# misalignment (0.1° = 0.001745 rad) states, the depth and compass models (white errors
# only); start from the truth with the σ the Monte Carlo draws the initial error from.
# `navlab montecarlo mc_auv_dvl <this file>`.
imu:
  stream: imu
  spec: {gyro: {white: 0.1 deg/sqrt(h), bias: 1.0 deg/h, bias_random_walk: 3.0 deg/h/sqrt(h)},
         accel: {white: 0.03 m/s/sqrt(h), bias: 1000 ug, bias_random_walk: 300 ug/sqrt(h)}}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.001745 rad}
  depth: {model: depth}
  compass: {model: compass}
init: {mode: truth, sigma_pos: [2 m, 2 m, 0.5 m], sigma_vel: 0.05 m/s,
       sigma_att: [0.1 deg, 0.1 deg, 0.5 deg]}
filter: {output_rate: 1 Hz}
