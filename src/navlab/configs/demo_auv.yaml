# Estimator configuration for the demo dataset (scenario demo_auv): the same sensor models
# and figures the simulator used.
dataset: demo_auv.h5
imu: {stream: imu, spec: tactical, scale_factors: true, misalignment: true}
streams:
  dvl:
    model: dvl_bottom_track
    options: {scale_sigma: 0.3 %, bias_sigma: 2 mm/s, misalignment_sigma: 0.001745 rad}
  depth: {model: depth}
  compass: {model: compass, options: {bias_sigma: 0.01745 rad, bias_tau: 600 s}}
  usbl: {model: usbl}
init: {mode: given, lat: 59.5 deg, lon: 10.5 deg, height: -60 m, v_EB_N: [2 m/s, 0 m/s, 0 m/s],
       roll: 0 deg, pitch: 0 deg, yaw: 0 deg, sigma_pos: [2 m, 2 m, 0.5 m], sigma_vel: 0.1 m/s,
       sigma_att: [0.1 deg, 0.1 deg, 1.0 deg]}   # σ attitude: tilt N, tilt E, heading (N axes)
filter: {output_rate: 1 Hz}
outputs: {result: demo_auv_result.h5, csv: demo_auv.csv, csv_solution: smoother}
