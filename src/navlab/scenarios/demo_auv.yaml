# The demo: a survey AUV at 60 m depth runs a lawn-mower pattern with DVL, pressure depth and a
# magnetic compass; USBL fixes from the ship drop out twice for several minutes.
name: demo_auv
description: Demo — AUV lawn-mower with DVL, depth, compass and USBL with two outages
seed: 11
trajectory:
  start: {lat: 59.5 deg, lon: 10.5 deg, height: -60 m, yaw: 0 deg, v_EB_B: {value: [2, 0, 0], unit: m/s}}
  segments:
    - {duration: 30 s}
    - {pattern: lawnmower, line_length: 600 m, spacing: 80 m, n_lines: 4, speed: 2 m/s, turn_radius: 25 m}
imu:
  rate: 100 Hz
  preset: tactical
sensors:
  dvl:
    kind: dvl_bottom_track
    times: {rate: 2 Hz}
    lever_arm: {value: [0.8, 0, 0.3], unit: m}
    errors: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.1 deg, sigma: 6 mm/s}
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
    times: {rate: 0.2 Hz, dropouts: [[250 s, 550 s], [800 s, 1100 s]]}
    lever_arm: {value: [0, 0, -0.5], unit: m}
    errors: {ship: [59.5025 deg, 10.5045 deg], k_h: 0.2 %, k_v: 0.2 %}
