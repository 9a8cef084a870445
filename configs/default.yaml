# phonenav effective configuration (engineering units; every key documented in configs/default.yaml)
filter: aligned
imu:
  bias_model: random_walk  # random_walk | gauss_markov
  sample_hold: linear  # linear: samples are instantaneous values; zoh: sample k held over [t_k, t_k+1)
  acc_vrw_mps_sqrt_h: 1.5  # accelerometer white noise, m/s/sqrt(h)
  gyro_arw_deg_sqrt_h: 2  # gyro white noise (angle random walk), deg/sqrt(h)
  acc_bias_sd_mps2: 0.15  # initial accelerometer bias 1-sigma, m/s^2
  gyro_bias_sd_deg_s: 0.4  # initial gyro bias 1-sigma, deg/s
  acc_bias_rw_mps2_sqrt_s: 0.002  # accelerometer bias driving noise, m/s^2/sqrt(s)
  gyro_bias_rw_deg_s_sqrt_s: 0.002  # gyro bias driving noise, deg/s/sqrt(s)
  acc_bias_tau_s: 600  # accelerometer bias correlation time (gauss_markov), s
  gyro_bias_tau_s: 600  # gyro bias correlation time (gauss_markov), s
  cov_rate_hz: 20  # covariance propagated at most this often (every IMU interval is still mechanized; spans of whole intervals), Hz; 0 = at every IMU interval
  mount_rw_deg_sqrt_s: 0.05  # random walk of the phone-to-vehicle rotation, deg/sqrt(s)
gnss:
  use_accuracy: true  # use the accuracy columns of gnss.csv
  use_speed: true  # GNSS speed updates
  use_course: true  # GNSS course updates
  estimate_time_offset: true  # estimate the GNSS time offset from the course against the gyro
  pos_sd_h_m: 3  # horizontal position 1-sigma when the fix has no h_acc, m
  pos_sd_v_m: 5  # vertical position 1-sigma when the fix has no v_acc, m
  speed_sd_mps: 0.3  # speed 1-sigma when the fix has no speed_acc, m/s (course: this / speed, eq. 6)
  course_min_speed_mps: 3  # course ignored below this speed, m/s
  accuracy_scale: 1  # factor on the accuracy columns of gnss.csv
  pos_corr_time_s: 0  # correlation time of the position errors (0: white); per update sd^2*max(1, 2 tau/dt), gated with sd^2, s
  gate_prob: 0.9999  # chi-square gate probability for GNSS updates (0 = no gate)
  reaccept_after: 5  # after this many consecutive gated-out position fixes (or speeds) the next is applied, the position (velocity) covariance widened to its residual (0 = never)
  max_lag_s: 0.5  # late fixes older than this vs the last IMU sample are dropped, s
  time_offset_s: 0  # GNSS time offset (a fix stamped t describes the phone at t - offset; > 0: late): the value used until it is estimated, or always with estimate_time_offset false, s
  time_offset_min_s: -1  # lower bound of the estimated GNSS time offset, s
  time_offset_max_s: 3  # upper bound of the estimated GNSS time offset, s
  time_offset_min_change_s: 0.25  # an estimated GNSS time offset replaces time_offset_s only when it differs from it by more than this (and 3 SD), and an applied one returns to it within half of this, s
  time_offset_lookahead_s: 300  # the GNSS time offset is looked for over at most this much of the trip before the filter starts (0: only online), s
pseudo:
  estimate_lever_arm: false  # estimate the lever arm (forward, vertical) and the rear axle's side-slip from the turns, as error states (the 21-state filter)
  lever_arm_consider: true  # not estimated: the lever arm's and side-slip's prior SDs in the NHC's noise while fixes come
  lever_arm_x_m: 0  # phone offset from the rear-axle centre, forward, m
  lever_arm_y_m: 0  # phone offset from the rear-axle centre, right, m
  lever_arm_z_m: 0  # phone offset from the rear-axle centre, down, m
  rate_hz: 20  # pseudo-observations applied at most this often, Hz
  nhc_sd_mps: 0.05  # SD of the lateral/vertical vehicle velocity (NHC violation), m/s
  nhc_corr_time_s: 1  # its correlation time; per update sd^2*max(1, 2 tau/dt), s
  roll_sd_deg: 1.2  # SD of the vehicle roll about zero, deg
  roll_corr_time_s: 5  # its correlation time; per update sd^2*max(1, 2 tau/dt), s
  gate_prob: 0  # chi-square gate for pseudo-observations (0 = none)
  min_speed_mps: 1  # NHC skipped below this speed, m/s
  lever_arm_sd_m: 2  # prior 1-sigma of the forward lever arm about lever_arm_x_m (estimated with estimate_lever_arm, else considered with lever_arm_consider), m
  lever_arm_z_sd_m: 0.5  # with estimate_lever_arm: prior 1-sigma of the vertical lever arm about lever_arm_z_m, m
  side_slip_sd_deg_per_g: 5  # prior 1-sigma (about zero) of the rear axle's side-slip angle per g of lateral acceleration (estimated or considered with the lever arm), deg/g
  consider_max_fix_gap_s: 3  # with lever_arm_consider: the lever arm's and side-slip's uncertainty enters the NHC only while the newest fix is at most this old (not in GNSS outages), s
speed_aid:
  enabled: true  # vehicle speed updates (wheel/CAN/OBD-II) when a speed input is given (run --speed, comma2k19's CAN)
  estimate_scale: true  # estimate the wheel-radius (scale) error from the GNSS speeds, scale_sd its prior
  sd_mps: 0.1  # white noise 1-sigma of one speed sample, m/s
  scale_sd: 0.01  # relative 1-sigma of the wheel radius (scale error of the speed; 0.01 = 1 %)
  rate_hz: 5  # speed updates applied at most this often (the newest sample), Hz
  min_speed_mps: 1  # samples below this speed are skipped, m/s
  max_lag_s: 0.2  # a sample describing the car longer ago than this is dropped, s
  time_offset_s: 0  # a sample stamped t describes the car at t - offset (its delivery delay), s
  gate_prob: 0.9999  # chi-square gate probability for speed updates (0 = no gate)
init:
  level_window_s: 1  # IMU averaged for the phone's roll and pitch, s
  level_max_rate_deg_s: 5  # the window counts as not rotating below this rate, deg/s
  level_max_age_s: 5  # oldest levelling window accepted at the first fix, s
  min_speed_mps: 3  # the initializing fix (or the two fixes of init.position_baseline_s) needs this speed, m/s
  phone_level_sd_deg: 6  # phone roll/pitch 1-sigma from gravity levelling, deg
  vehicle_level_sd_deg: 5  # vehicle roll/pitch 1-sigma (assumed 0), deg
  course_sd_deg: 3  # vehicle yaw 1-sigma from the first course, deg
  vel_sd_mps: 0.5  # initial velocity 1-sigma, m/s
  pos_sd_m: 5  # initial position 1-sigma without h_acc, m
  position_baseline_s: 3  # fixes without speed or course: the first velocity from two fixes at most this far apart (at least 0.9 s; 0 = only from a fix with speed and course), s
  sparse_baseline_s: 12  # fixes sparser than position_baseline_s: the chord to the newest earlier fix at most this far back, taken while the IMU shows steady driving, s
bank:
  hypotheses: 8  # initial phone-yaw hypotheses, spaced uniformly
  weight_threshold: 0.99  # the bank ends when one hypothesis holds this share
  min_time_s: 10  # the bank runs at least this long, s
  min_fixes: 6  # and until at least this many GNSS fixes were applied (sparse fixes: time alone is no evidence)
  max_time_s: 100  # the bank ends after this long at the latest, s
  prune_weight: 1e-20  # hypotheses below this weight are dropped (keep it tiny: an uninformative stretch moves the weights by noise alone)
stationary:
  enabled: true  # zero-velocity and zero-rotation updates and attitude hold while the car stands still
  window_s: 1  # IMU window of the stationary detector, s
  gyro_sd_deg_s: 0.5  # stationary: largest per-axis gyro SD over the window, deg/s
  acc_sd_mps2: 0.25  # stationary: largest per-axis accelerometer SD over the window, m/s^2
  max_speed_mps: 0.6  # stationary: GNSS (or estimated) speed below this, m/s
  max_acc_h_mps2: 0.3  # stationary: window-mean horizontal specific force (t frame, bias-corrected) below this: a smooth braking to a stop is a constant force too, m/s^2
  zupt_sd_mps: 0.02  # zero-velocity update 1-sigma, m/s
  zaru_sd_deg_s: 0.3  # zero-rotation update 1-sigma (one raw gyro sample), deg/s
  hold_position_after_s: 2  # GNSS position updates paused after this long at a standstill, s
handling:
  enabled: true  # detect the phone being handled; no vehicle constraints meanwhile, then re-estimate the mount
  force_triggers: false  # the vertical/horizontal force tests raise an event (else they only keep one from ending)
  rate_h_deg_s: 20  # handling: phone rotation about a horizontal axis above this, deg/s
  rate_v_deg_s: 60  # handling: rotation about the vertical above this, deg/s
  accel_v_deg_s2: 80  # handling: yaw acceleration above this, deg/s^2
  acc_v_mps2: 3  # handling: vertical specific force this far from gravity, m/s^2
  acc_h_mps2: 8  # handling: horizontal specific force above this, m/s^2
  rel_yaw_deg: 15  # handling: the phone's rotation about the vertical minus the car's course change (both steady) above this, deg
  rel_yaw_horizon_s: 60  # over at most this long, s
  forward_deg: 10  # handling: the velocity's direction in the phone frame (the car's forward axis as the phone sees it) moved by more than this, deg
  forward_lag_s: 3  # against its direction this long before, s
  forward_speed_mps: 3  # at speeds of at least this (both times; below it the IMU rate tests run instead), m/s
  no_turn_deg: 3  # a re-estimation finding the phone turned less than this relative to the car keeps the mount and its covariance, deg
  smooth_s: 0.25  # rates and forces are averaged over this before the tests, s
  end_rate_h_deg_s: 8  # the event ends when the horizontal rate stays below this, deg/s
  end_acc_v_mps2: 1  # and the vertical force deviation below this, m/s^2
  settle_s: 2  # for this long, s
  still_distance_m: 5  # a car that moved less during the event kept its attitude, m
  same_mount_deg: 6  # a new mount this close to the old one keeps the old estimate, deg
  lookback_s: 1.5  # a detected event's onset is searched this far back; run output is held back this long to re-mark its rows, s
  onset_fraction: 0.15  # the onset: where the horizontal rate, vertical force deviation and yaw acceleration were last below this fraction of their thresholds
  onset_margin_s: 0.3  # the onset is put this long before that (the start of a motion too slow for any test), s
status:
  mount_converged_sd_deg: 2  # status nav once the mount rotation SD (largest principal axis) is below, deg
  max_imu_gap_s: 0.5  # IMU gaps longer than this are bridged, not integrated, s
