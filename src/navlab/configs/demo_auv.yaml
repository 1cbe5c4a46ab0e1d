# Estimator configuration for the demo dataset (scenario demo_auv): the same sensor models
# and figures the simulator used.
dataset: demo_auv.h5
imu: {stream: imu, spec: tactical, scale_factors: true, misalignment: true}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: [0.003, 0.003, 0.003], bias_sigma: [0.002, 0.002, 0.002],
              misalignment_sigma: [0.001745, 0.001745, 0.001745]}
  depth: {model: depth}
  compass: {model: compass, options: {bias_sigma: 0.01745, bias_tau: 600.0}}
  usbl: {model: usbl}
init: {mode: given, lat_deg: 59.5, lon_deg: 10.5, height_m: -60.0, v_EB_N_mps: [2, 0, 0],
       roll_deg: 0, pitch_deg: 0, yaw_deg: 0, sigma_pos_m: [2, 2, 0.5], sigma_vel_mps: 0.1,
       sigma_att_deg: [0.1, 0.1, 1.0]}
filter: {output_rate_hz: 1}
outputs: {result: demo_auv_result.h5, csv: demo_auv.csv, csv_solution: smoother}
