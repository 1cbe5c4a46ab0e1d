# Monte Carlo acceptance case (issue #4), car GNSS/INS: NINE laps of the shipped `car` pattern
# (navlab.sim.patterns.car, block 1500 m, 15 m/s, turn radius 20 m, 2 m/s^2) at 60° N, each
# lap: stop 5 s, accelerate, 1.5 km straights with right/left 90° turns and a 180° turn, brake,
# stop 5 s (551.5 s a lap, 4964 s in all). Nine laps, not one: a consistent estimator's fraction of
# epochs with the mean NEES inside the 95 % bounds scatters by σ_in ≈ 0.02–0.06 on one lap
# (NEES correlated over tens of seconds), too much for the issue's fixed 0.90; nine nearly
# independent laps divide σ_in by 3 (docs/monte_carlo.md §2). The first lap is the old 551 s
# case exactly. 1 Hz GNSS antenna position 1.6 m above and 0.5 m ahead of the IMU. The
# tactical-grade IMU has only the errors configs/mc_car_gnss.yaml models exactly: white noise,
# turn-on bias and bias random walk.
name: mc_car_gnss
description: Monte Carlo case - car GNSS/INS, 9 laps of city blocks (4964 s), 1 Hz GNSS position with lever arm, tactical IMU
seed: 0
trajectory:
  start: {lat: 60 deg, lon: 10 deg, height: 0 m, yaw: 0 deg}
  segments:
    # lap 1
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 2
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 3
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 4
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 5
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 6
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 7
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 8
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
    # lap 9
    - {pattern: static, duration: 5 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 0.75 rad/s}
    - {pattern: straight_line, length: 1500 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 5 s}
imu:
  rate: 100 Hz
  preset: perfect
  gyro: {white: 0.1, bias: 1.0, bias_random_walk: 3.0}
  accel: {white: 0.03, bias: 1000.0, bias_random_walk: 300.0}
sensors:
  gnss:
    kind: gnss_position
    times: {rate: 1 Hz}
    lever_arm: {value: [0.5, 0, -1.6], unit: m}
    errors: {sigma_N: {value: [1.0, 1.0, 2.0], unit: m}}
