# One-click processing of the real drive drive_0708 FROM THE FIRST IMU SAMPLE with navlab's own
# alignment (estimator drive_0708_align.yaml, init.mode auto): no initial state typed in, so no
# init_position; and with navlab's estimate of the IMU time offset (−0.20 s: the GNSS innovation
# likelihood of the all-GNSS run peaks at −0.21 ± 0.02 s; README −0.125 s) instead of the
# README's: everything navlab can find in the data is taken from the data. Verdict GREEN.
#   navlab oneclick src/navlab/configs/oneclick_drive_0708_align.yaml -o drive_0708_align_oneclick
# The same chain as the hand-written navlab.cases.drive_0708 (prepare → load_config → estimate):
# geometry from the data's README, estimator settings from drive_0708_align.yaml (referenced,
# not copied), the 11 outages of outages.csv withheld from the estimator.
name: drive_0708_align
description: rtklibexplorer car drive from the first IMU sample (navlab alignment), 11 outages
inputs:
  imu: {file: ../../../../shared/data/drive_0708/imu_raw_sensor_frame.csv,
        format: drive_0708_imu}                       # sow, acc [m/s²], gyro [rad/s], S frame
  gnss: {file: ../../../../shared/data/drive_0708/original/gnss_1934_sf.pos,
         format: rtklib_pos}                          # → gnss, gnss_velocity, gnss_status
preproc:
  streams:
    imu:
      time_offset: -0.20 s  # navlab's estimate (docs/drive_0708.md, "Time offset")
      # README: R_SB = zyx2R(185.35°, −6.79°, 180°); R_BS = R_SBᵀ as roll, pitch, yaw
      mounting_rpy: [-179.36394951817653 deg, 6.760282457068155 deg, -174.6124324833188 deg]
    gnss: {lever_arm: [0 m, -0.05 m, 0 m]}           # p_BS_B: IMU → antenna, in B
    gnss_velocity: {lever_arm: [0 m, -0.05 m, 0 m]}
  outages:
    file: ../../../../shared/data/drive_0708/outages.csv
    streams: [gnss, gnss_velocity]
estimator: drive_0708_align.yaml
outputs:
  solution: smoother
  point: gnss                                        # export the antenna track
  report_reference: gnss_withheld                    # score the report in the outages
