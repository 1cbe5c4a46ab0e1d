# Estimator for the shipped scenario auv_lawnmower (tactical IMU, DVL bottom track, depth,
# compass with a Gauss–Markov error, USBL fixes from a ship):
#   navlab simulate auv_lawnmower -o auv_lawnmower.h5
#   cp src/navlab/configs/auv_lawnmower.yaml . && navlab process auv_lawnmower.yaml -o result.h5
# (`dataset` is relative to this file), or from Python: docs/python_api.md.
# Every simulated error process is modelled with the scenario's figures: the IMU preset with
# its scale-factor and misalignment states; the DVL's random-constant scale factor (0.3 %),
# bias (2 mm/s) and misalignment (0.1° = 0.001745 rad); the compass's Gauss–Markov error
# (1° = 0.01745 rad, τ = 600 s); depth and USBL white, with the streams' σ.
# init: the truth at the start with these σ (a simulation).
dataset: auv_lawnmower.h5
imu: {stream: imu, spec: tactical, scale_factors: true, misalignment: true}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.001745 rad}
  depth: {model: depth}
  compass: {model: compass, options: {bias_sigma: 0.01745 rad, bias_tau: 600 s}}
  usbl: {model: usbl}
init: {mode: truth, sigma_pos: [2 m, 2 m, 0.5 m], sigma_vel: 0.1 m/s,
       sigma_att: [0.1 deg, 0.1 deg, 1.0 deg]}   # tilt N, tilt E, heading
filter: {output_rate: 1 Hz}
