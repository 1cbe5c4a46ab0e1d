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
  gnss: {model: gnss_position, options: {bias_sigma: [1 m, 1 m, 2 m], bias_tau: 300 s}}
  gnss_velocity: {model: gnss_velocity}
init: {mode: truth, sigma_pos: [2 m, 2 m, 3 m], sigma_vel: 0.1 m/s,
       sigma_att: [0.2 deg, 0.2 deg, 1 deg]}     # tilt N, tilt E, heading
filter: {output_rate: 1 Hz}
