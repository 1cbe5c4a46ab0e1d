# A survey AUV running a lawn-mower pattern at 100 m depth with DVL, pressure depth, magnetic
# compass and USBL fixes from a surface ship.
name: auv_lawnmower
description: Lawn-mower AUV survey at 100 m depth (DVL, depth, compass, USBL), tactical IMU
seed: 2
trajectory:
  start: {lat: 59.5 deg, lon: 10.5 deg, height: -100 m, yaw: 0 deg, v_EB_B: {value: [2, 0, 0], unit: m/s}}
  segments:
    - {duration: 60 s}
    - {pattern: lawnmower, line_length: 1 km, spacing: 100 m, n_lines: 6, speed: 2 m/s, turn_radius: 30 m}
imu:
  rate: 100 Hz
  preset: tactical
sensors:
  dvl:
    kind: dvl_bottom_track
    times: {rate: 2 Hz}
    lever_arm: {value: [0.8, 0, 0.3], unit: m}
    errors: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.1 deg, sigma: 6 mm/s,
             seabed: 180 m, max_range: 150 m}
  depth:
    kind: depth
    times: {rate: 1 Hz}
    errors: {sigma: 0.05 m}
  compass:
    kind: compass
    times: {rate: 1 Hz}
    errors: {sigma: 0.5 deg, gm_sigma: 1 deg, gm_tau: 600 s}
  usbl:
    kind: usbl
    times: {rate: 0.2 Hz, jitter: 0.01 s}
    lever_arm: {value: [0, 0, -0.5], unit: m}
    errors: {ship: [59.505 deg, 10.51 deg], k_h: 0.2 %, k_v: 0.2 %}
