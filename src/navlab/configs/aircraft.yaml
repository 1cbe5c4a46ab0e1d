# Estimator for the shipped scenario aircraft (tactical IMU, 1 Hz GNSS position and velocity):
#   navlab simulate aircraft -o aircraft.h5
#   cp src/navlab/configs/aircraft.yaml . && navlab process aircraft.yaml -o result.h5
# (`dataset` is relative to this file), or from Python: docs/python_api.md.
# The scenario's GNSS position error is white (σ 1.5/1.5/3 m, the stream's σ) PLUS a
# Gauss–Markov error (σ 1/1/2 m north/east/down, τ = 300 s): it is modelled as the block
# gnss.bias (without it the filter averages a 5-minute error as if it were white noise and its
# position NEES is 45-70 filtered, 130-200 smoothed instead of 3). IMU: the tactical preset with
# its scale-factor and misalignment states. init: the truth at the start with these σ.
dataset: aircraft.h5
imu: {stream: imu, spec: tactical, scale_factors: true, misalignment: true}
streams:
  gnss: {model: gnss_position, options: {bias_sigma: [1.0, 1.0, 2.0], bias_tau: 300.0}}
  gnss_velocity: {model: gnss_velocity}
init: {mode: truth, sigma_pos_m: [2, 2, 3], sigma_vel_mps: 0.1, sigma_att_deg: [0.2, 0.2, 1]}
filter: {output_rate_hz: 1}
