# Estimator for the shipped scenario paper4_dvl_gap (Gade's Paper IV Figure 5: 1 nmi/h IMU,
# 600 kHz DVL with Gauss–Markov errors, position fixes for the first 500 s and the last 300 s
# of 8000 s; docs/paper4.md):
#   navlab simulate paper4_dvl_gap -o paper4_dvl_gap.h5
#   cp src/navlab/configs/paper4_dvl_gap.yaml . && navlab process paper4_dvl_gap.yaml -o result.h5
# (`dataset` is relative to this file), or from Python: docs/python_api.md.
# The DVL's scale factor (0.2 %), bias (1 mm/s) and misalignment (0.1° = 0.0017453 rad) as the
# scenario's Gauss–Markov processes (τ = 1800 s); depth and fixes white with the streams' σ.
# The navigation preset's IMU misalignments (5″ gyro, 10″ accelerometer: 10″·g = 47 µg, more
# than its 30 µg turn-on bias) are estimated: without these states the attitude NEES is 4-10
# instead of 3. Its scale factors (5 / 100 ppm) are not: on this straight level line they act
# as constant biases, which the bias states absorb (the NEES is the same with or without
# them). Otherwise the configuration of benchmarks/paper4_figure5.py (`estimator_config`):
# heading σ from gyrocompassing, 0.02°/cos(45°); no χ² gate.
dataset: paper4_dvl_gap.h5
imu: {stream: imu, spec: navigation, misalignment: true}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: [0.2 %, 0.2 %, 0.2 %], scale_tau: 1800 s,
              bias_sigma: [1 mm/s, 1 mm/s, 1 mm/s], bias_tau: 1800 s,
              misalignment_sigma: [0.1 deg, 0.1 deg, 0.1 deg], misalignment_tau: 1800 s}
  depth: {model: depth}
  position: {model: gnss_position}
init: {mode: truth, sigma_pos: 1.0 m, sigma_vel: 0.01 m/s,
       sigma_att: [0.005 deg, 0.005 deg, 0.0282842712474619 deg]}   # tilt N, tilt E, heading
filter: {output_rate: 0.1 Hz, gate_prob: null}
