# An aircraft: take-off run, climb, turns at cruise height, descent; tactical IMU with 1 Hz
# GNSS position and velocity.
name: aircraft
description: Aircraft with take-off, climb, turns and descent; tactical IMU, 1 Hz GNSS
seed: 4
trajectory:
  pattern: {type: aircraft, lat: 60 deg, lon: 10 deg, height: 100 m, heading: 30 deg,
            cruise_height: 1500 m, cruise_speed: 90 m/s, cruise_time: 300 s}
imu:
  rate: 200 Hz
  preset: tactical
sensors:
  gnss:
    kind: gnss_position
    times: {rate: 1 Hz}
    lever_arm: {value: [2.0, 0, -1.0], unit: m}
    errors: {sigma_N: {value: [1.5, 1.5, 3], unit: m}, gm_sigma_N: {value: [1, 1, 2], unit: m}, gm_tau: 300 s}
  gnss_velocity:
    kind: gnss_velocity
    times: {rate: 1 Hz}
    lever_arm: {value: [2.0, 0, -1.0], unit: m}
    errors: {sigma_N: {value: [0.05, 0.05, 0.1], unit: m/s}}
