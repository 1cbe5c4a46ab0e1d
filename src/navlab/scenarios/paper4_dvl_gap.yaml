# Gade's Paper IV §3.2 / Figure 5: an AUV on a straight line to the east at latitude 45°,
# 1 nmi/h-class IMU and a 600 kHz DVL; position fixes for the first 500 s, then a 2-hour gap,
# then fixes again for the last 300 s.
name: paper4_dvl_gap
description: Straight line east at 45° latitude, 1 nmi/h IMU, 600 kHz DVL, 2 h position gap
seed: 1
trajectory:
  start: {lat: 45 deg, lon: 10 deg, height: -100 m, yaw: 90 deg, v_EB_B: {value: [2, 0, 0], unit: m/s}}
  segments:
    - {duration: 8000 s}
imu:
  rate: 100 Hz
  preset: navigation
sensors:
  dvl:
    kind: dvl_bottom_track
    times: {rate: 1 Hz}
    lever_arm: {value: [0.5, 0, 0.4], unit: m}
    # RDI WHN-600 "±0.2 % o.s. ± 1 mm/s", 1σ, "two independent varying components" (Paper VI
    # Table 2): scale factor and bias as Gauss–Markov processes; the "of speed" error also
    # reaches the cross axes (Paper VI §4: σ(δψ_DVL) = 0.1° for a WHN-600), modelled as a
    # slowly varying misalignment. τ = 1800 s (30 min): no published value,
    # see docs/paper4.md for the sensitivity. The estimator models exactly these processes.
    errors:
      scale_sigma: 0.2 %
      bias_sigma: 1 mm/s
      misalignment_sigma: 0.1 deg
      scale_tau: 30 min
      bias_tau: 30 min
      misalignment_tau: 30 min
      sigma: 5 mm/s
  depth:
    kind: depth
    times: {rate: 1 Hz}
    errors: {sigma: 0.05 m}
  position:
    kind: gnss_position      # any position fix (surface GNSS, USBL): σ 1 m horizontal
    times: {rate: 1 Hz, dropouts: [[500.5 s, 7700 s]]}
    errors: {sigma_N: {value: [1, 1, 2], unit: m}}
