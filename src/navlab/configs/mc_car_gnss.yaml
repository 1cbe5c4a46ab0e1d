# Estimator for the Monte Carlo car case (scenario mc_car_gnss): the simulator's IMU figures,
# the GNSS position model with the stream's lever arm, start from the truth with the σ the
# Monte Carlo draws the initial error from. `navlab montecarlo mc_car_gnss <this file>`.
imu:
  stream: imu
  spec: {gyro: {white: 0.1 deg/sqrt(h), bias: 1.0 deg/h, bias_random_walk: 3.0 deg/h/sqrt(h)},
         accel: {white: 0.03 m/s/sqrt(h), bias: 1000 ug, bias_random_walk: 300 ug/sqrt(h)}}
streams:
  gnss: {model: gnss_position}
init: {mode: truth, sigma_pos: 3 m, sigma_vel: 0.2 m/s, sigma_att: [0.5 deg, 0.5 deg, 2 deg]}
filter: {output_rate: 1 Hz}
