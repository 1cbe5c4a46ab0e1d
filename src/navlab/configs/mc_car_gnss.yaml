# Estimator for the Monte Carlo car case (scenario mc_car_gnss): the simulator's IMU figures,
# the GNSS position model with the stream's lever arm, start from the truth with the σ the
# Monte Carlo draws the initial error from. `navlab montecarlo mc_car_gnss <this file>`.
imu:
  stream: imu
  spec: {gyro: {white: 0.1, bias: 1.0, bias_random_walk: 3.0},
         accel: {white: 0.03, bias: 1000.0, bias_random_walk: 300.0}}
streams:
  gnss: {model: gnss_position}
init: {mode: truth, sigma_pos_m: [3, 3, 3], sigma_vel_mps: 0.2, sigma_att_deg: [0.5, 0.5, 2]}
filter: {output_rate_hz: 1}
