# drive_0708 processed from the FIRST IMU SAMPLE with navlab's own alignment: no initial state
# typed in. Everything else is configs/drive_0708.yaml (`extends`: its top-level sections are
# taken, the ones given here replace them). Read by navlab.cases.drive_0708.load_config(ds,
# ALIGN_CONFIG_PATH).
extends: drive_0708.yaml
init:
  # navlab's own alignment from the first IMU sample (docs/drive_0708.md, "Alignment from the
  # first IMU sample"): levelling on the static start (until the GNSS speed reaches 0.2 m/s),
  # heading from the first steady GNSS course ≥ 3 m/s carried back through the gyros (the
  # consumer gyros cannot find north), position from the GNSS fix nearest the start
  mode: auto
  heading: auto
  gnss_position_stream: gnss
  gnss_velocity_stream: gnss_velocity   # used by the initialisation only (disabled above)
  static_max_speed: 0.2 m/s
  course_min_speed: 3.0 m/s
  course_steady_duration: 2.0 s
  course_max_rate: 3.0 deg/s
  sigma_slip: 1.0 deg
  sigma_vel: 0.05 m/s      # N-E-D; parked, engine running
