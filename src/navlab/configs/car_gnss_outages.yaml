# Estimator for the shipped scenario car_gnss_outages (consumer MEMS IMU, 5 Hz RTK-class GNSS
# position and velocity with three 30 s outages):
#   navlab simulate car_gnss_outages -o car_gnss_outages.h5
#   cp src/navlab/configs/car_gnss_outages.yaml . && navlab process car_gnss_outages.yaml -o result.h5
# (`dataset` is relative to this file), or from Python: docs/python_api.md.
# The IMU model is the scenario's preset WITH its scale-factor and misalignment states: the
# consumer preset has 5000 ppm gyro / 1000 ppm accelerometer scale factors and 360″
# misalignments, and a filter that leaves them out (the defaults scale_factors/misalignment:
# false) has smoothed σ about 10× below the actual error (attitude NEES 50-230 instead of 3,
# docs/estimator.md "Shipped configurations"). GNSS: the streams' own σ, white (as simulated).
# init: the truth at the start with these σ (a simulation; with real data use given or auto).
dataset: car_gnss_outages.h5
imu: {stream: imu, spec: consumer, scale_factors: true, misalignment: true}
streams:
  gnss: {model: gnss_position}
  gnss_velocity: {model: gnss_velocity}
init: {mode: truth, sigma_pos: 0.1 m, sigma_vel: 0.05 m/s,
       sigma_att: [1 deg, 1 deg, 2 deg]}         # tilt N, tilt E, heading
filter: {output_rate: 5 Hz}
