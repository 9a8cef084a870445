# Tuning for the paper's simulated data (../shared/data/paper-sim; noise model in its SOURCE.md).
# Sensor noise is the paper's white noise inflated for the trajectory's own discretization mismatch
# (its SOURCE.md: 95th percentile 0.26-0.6 m/s^2 between the IMU and the finite-difference truth).
imu:
  sample_hold: zoh
  acc_vrw_mps_sqrt_h: 5.0          # paper: 0.00784 m/s^2 per 20 Hz sample = 0.105 m/s/sqrt(h); inflated for the trajectory's own discretization mismatch
  gyro_arw_deg_sqrt_h: 10.0        # paper: 0.0131 rad/s per 20 Hz sample = 10 deg/sqrt(h)
  acc_bias_sd_mps2: 0.3            # uniform(-0.5, 0.5) per axis: SD 0.29
  gyro_bias_sd_deg_s: 0.1          # uniform(-0.003, 0.003) rad/s: SD 0.1 deg/s
  acc_bias_rw_mps2_sqrt_s: 0.0005  # constant in truth; a little freedom
  gyro_bias_rw_deg_s_sqrt_s: 0.0002
  mount_rw_deg_sqrt_s: 0.002       # constant in truth
gnss:
  pos_sd_h_m: 1.25                 # 3/sqrt(2 ln 20) = 1.2256 m
  pos_sd_v_m: 1.3
  speed_sd_mps: 0.5
  estimate_time_offset: false      # the paper's fixes are on time and its filter has no offset
pseudo:
  rate_hz: 20
  nhc_sd_mps: 0.05
  nhc_corr_time_s: 1.0
  roll_sd_deg: 5.5                 # the truth roll is an AR(1) with SD 5.5 deg and a correlation time of about 1.2 s
  roll_corr_time_s: 1.2
  estimate_lever_arm: false        # the paper's NHC holds at the phone (no lever arm)
  lever_arm_consider: false        # nor is it uncertain there: the NHC at full weight in turns too
init:
  level_max_rate_deg_s: 30         # the trajectory never stops and turns from the start: accept a slowly turning window
handling:
  enabled: false                   # the paper assumes the phone fixed; its vehicle roll (AR(1), 1.2 s) turns faster than a car's
