# Estimator configuration for the real drive drive_0708 (consumer MEMS IMU + RTK GNSS).
# Used by navlab.cases.drive_0708.load_config, which fills the initial antenna-derived body
# position (lat, lon, height) and velocity (v_EB_N) from the GNSS epoch at init.t0, as the
# peers of the README were started. The dataset comes from prepare().
imu:
  stream: imu
  bias_model: auto          # random walk with the random-constant start σ
  # The README's figures are white noise at rest; driving adds vibration and unmodelled errors
  # (scale factor, misalignment, g-sensitivity). noise_factor scales the white noises (ARW,
  # VRW; not the bias random walks): chosen as the factor at which the forward filter's GNSS innovations
  # are consistent on the run WITH ALL GNSS (mean NIS after T0+60 s: 158 / 40 / 9.1 / 4.2 /
  # 2.8 for factors 1 / 3 / 10 / 20 / 30; χ²(3) mean 3), i.e. without using the outages.
  # (Measured with the README's IMU offset −0.125 s. With the estimated −0.20 s the mean NIS is
  # 1.7 at 30 and 2.5 at 20, but factor 20 fails the one-click verdict (1.2 % outliers,
  # attitude z² 3.5): 30 kept, not re-tuned; docs/drive_0708.md "Time offset".)
  noise_factor: 30.0
  spec:
    name: icm45686_author_figures
    gyro:
      white: 0.0038 deg/s/sqrt(Hz)
      bias: 0.2 deg/s                        # initial bias σ
      bias_random_walk: 3.8e-5 deg/s^2/sqrt(Hz)
    accel:
      white: 70 ug/sqrt(Hz)
      bias: 0.2 m/s^2                        # initial bias σ
      bias_random_walk: 7 ug/sqrt(Hz)*sqrt(s)
streams:
  gnss: {model: gnss_position}
  gnss_velocity: {model: gnss_velocity, enabled: false}
  zupt: {model: zupt, enabled: false}   # prepare(): detect_static gated by GNSS speed
init:
  mode: given
  t0: 243315.499 s         # first epoch moving > 3 m/s with steady course (README)
  roll: 0.0 deg
  pitch: 1.49 deg
  yaw: 88.07 deg            # from the GNSS course
  sigma_pos: 0.05 m         # N-E-D; RTK fix σ ≈ 1 cm, plus the 5 cm lever arm's attitude term
  sigma_vel: 0.1 m/s        # N-E-D; GNSS velocity σ ≈ 0.06 m/s
  sigma_att: [2.0 deg, 2.0 deg, 3.0 deg]   # tilt N, tilt E, heading; roll 0 and pitch from
                                           # the track; yaw = course (slip)
filter:
  gate_prob: 0.9999        # fault detection + re-admission: docs/estimator.md §8
  max_interval: 1.0 s
  output_rate: 25.0 Hz
  smoother: true
