# One-click processing of the real drive drive_0708 (consumer MEMS IMU + RTK GNSS), read in
# place from ../shared/data/drive_0708 beside the repository (paths are relative to this file).
#   navlab oneclick src/navlab/configs/oneclick_drive_0708.yaml -o drive_0708_oneclick
# The same chain as the hand-written navlab.cases.drive_0708 (prepare → load_config → estimate):
# geometry from the data's README, estimator settings from drive_0708.yaml (engineer A's file,
# referenced, not copied), the 11 outages of outages.csv withheld from the estimator.
# Its verdict is RED: with the README's IMU time offset 1.7 % of the fixes are outliers (tight
# turns) and the smoother − filter attitude is inconsistent. navlab's innovation-likelihood
# estimate of the offset is −0.21 ± 0.02 s; oneclick_drive_0708_align.yaml uses it (GREEN).
name: drive_0708
description: rtklibexplorer car drive, ICM45686 IMU + u-blox X20 RTK, GNSS withheld in 11 outages
inputs:
  imu: {file: ../../../../shared/data/drive_0708/imu_raw_sensor_frame.csv,
        format: drive_0708_imu}                       # sow, acc [m/s²], gyro [rad/s], S frame
  gnss: {file: ../../../../shared/data/drive_0708/original/gnss_1934_sf.pos,
         format: rtklib_pos}                          # → gnss, gnss_velocity, gnss_status
preproc:
  streams:
    imu:
      time_offset: -0.125 s # README: true time = IMU tag − 0.125 s (verdict RED: see below)
      # README: R_SB = zyx2R(185.35°, −6.79°, 180°); R_BS = R_SBᵀ as roll, pitch, yaw
      mounting_rpy: [-179.36394951817653 deg, 6.760282457068155 deg, -174.6124324833188 deg]
    gnss: {lever_arm: [0 m, -0.05 m, 0 m]}           # p_BS_B: IMU → antenna, in B
    gnss_velocity: {lever_arm: [0 m, -0.05 m, 0 m]}
  outages:
    file: ../../../../shared/data/drive_0708/outages.csv
    streams: [gnss, gnss_velocity]
init_position: {stream: gnss, velocity_stream: gnss_velocity}   # at init.t0 of drive_0708.yaml
estimator: drive_0708.yaml
outputs:
  solution: smoother
  point: gnss                                        # export the antenna track
  report_reference: gnss_withheld                    # score the report in the outages
