# A car: static start, then city blocks at 15 m/s with RTK-class GNSS at 5 Hz and three
# 30-second GNSS outages; consumer MEMS IMU.
name: car_gnss_outages
description: Car drive with GNSS outages, consumer MEMS IMU, 5 Hz GNSS position and velocity
seed: 3
trajectory:
  start: {lat: 40.097 deg, lon: -105.147 deg, height: 1600 m, yaw: 90 deg}
  segments:
    - {pattern: static, duration: 40 s}
    - {pattern: speed_change, v0: 0 m/s, v1: 15 m/s, max_accel: 2 m/s^2}
    - {pattern: straight_line, length: 400 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 300 m, speed: 15 m/s}
    - {pattern: turn, angle: 90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 400 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 500 m, speed: 15 m/s}
    - {pattern: turn, angle: -90 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 600 m, speed: 15 m/s}
    - {pattern: turn, angle: 180 deg, speed: 15 m/s, rate: 20 deg/s}
    - {pattern: straight_line, length: 800 m, speed: 15 m/s}
    - {pattern: speed_change, v0: 15 m/s, v1: 0 m/s, max_accel: 2 m/s^2}
    - {pattern: static, duration: 20 s}
imu:
  rate: 100 Hz
  preset: consumer
sensors:
  gnss:
    kind: gnss_position
    times: {rate: 5 Hz, dropouts: [[90 s, 120 s], [150 s, 180 s], [210 s, 240 s]]}
    lever_arm: {value: [0.5, 0, -1.5], unit: m}
    errors: {sigma_N: {value: [0.02, 0.02, 0.04], unit: m}}
  gnss_velocity:
    kind: gnss_velocity
    times: {rate: 5 Hz, dropouts: [[90 s, 120 s], [150 s, 180 s], [210 s, 240 s]]}
    lever_arm: {value: [0.5, 0, -1.5], unit: m}
    errors: {sigma_N: {value: [0.05, 0.05, 0.1], unit: m/s}}
