// Every tuning value of the filters, with its documented default. The YAML file (configs/default.yaml documents
// every key) holds engineering units with the unit in the key name; `FilterConfig` holds SI, converted once in
// load_config().
#pragma once

#include <limits>

#include <string>

#include "phonenav/error_dynamics.hpp"

namespace phonenav {

enum class FilterKind { Aligned, Standard };
enum class BiasModel { RandomWalk, GaussMarkov };

struct FilterConfig {
  FilterKind filter = FilterKind::Aligned;

  // --- IMU error model (SI inside) ---
  double acc_vrw = 1.5 / 60.0;                 // m/s/sqrt(s)   (YAML acc_vrw_mps_sqrt_h)
  double gyro_arw = 2.0 * kDeg / 60.0;         // rad/sqrt(s)   (YAML gyro_arw_deg_sqrt_h)
  double acc_bias_sd0 = 0.15;                  // m/s^2 initial 1-sigma (YAML acc_bias_sd_mps2)
  double gyro_bias_sd0 = 0.4 * kDeg;           // rad/s initial 1-sigma (YAML gyro_bias_sd_deg_s)
  BiasModel bias_model = BiasModel::RandomWalk;
  double acc_bias_rw = 0.002;                  // m/s^2/sqrt(s)  (YAML acc_bias_rw_mps2_sqrt_s)
  double gyro_bias_rw = 0.002 * kDeg;          // rad/s/sqrt(s)  (YAML gyro_bias_rw_deg_s_sqrt_s)
  double acc_bias_tau = 600.0;                 // s, Gauss-Markov only
  double gyro_bias_tau = 600.0;                // s
  double mount_rw = 0.05 * kDeg;               // rad/sqrt(s)   (YAML mount_rw_deg_sqrt_s)
  // How a sample relates to the interval after it: false (YAML sample_hold: linear), the samples are
  // instantaneous values and the input is linear between two samples (phones, most loggers); true
  // (sample_hold: zoh), sample k is the input held over [t_k, t_k+1) (the paper's simulated data).
  bool imu_zoh = false;

  // --- GNSS ---
  double gnss_pos_sd_h = 3.0;           // m, used when the fix has no h_acc
  double gnss_pos_sd_v = 5.0;           // m, used when the fix has no v_acc
  double gnss_speed_sd = 0.3;           // m/s, used when the fix has no speed_acc
  double gnss_course_min_speed = 3.0;   // m/s: course ignored below
  bool gnss_use_accuracy = true;        // use h_acc, v_acc, speed_acc, course_acc when present
  double gnss_acc_scale = 1.0;          // multiplies the accuracy columns
  double gnss_pos_corr_time = 0.0;      // s (YAML gnss.pos_corr_time_s): correlation time of the fixes' position
                                        // errors; each update's R is sd^2*max(1, 2 tau/dt), the gate uses sd^2
  double gnss_gate_prob = 0.9999;       // chi-square gate probability (0: no gating)
  // Re-acceptance (no lock-out): after this many consecutive gated-out position fixes the next position fix is
  // applied anyway, with the position covariance first widened by its residual (the filter, not the fixes, is
  // then presumed wrong: e.g. it drifted more than its covariance says). 0: never.
  double gnss_reaccept_after = 5;
  bool use_gnss_speed = true;
  bool use_gnss_course = true;
  double gnss_max_lag = 0.5;            // s: a fix older than this vs the last IMU sample is dropped
  // The GNSS time offset d (docs/conventions.md, "Time"): a fix stamped t describes the phone at t - d (d > 0: late,
  // as fused phone locations are). Estimated from the course against the gyro (time_offset.hpp) within
  // [min, max] and applied to every GNSS update once known; until then, or with estimation off, the given value.
  double gnss_time_offset = 0.0;        // s (YAML gnss.time_offset_s)
  bool gnss_estimate_time_offset = true;  // docs/conventions.md, "The GNSS time offset"
  double gnss_time_offset_min = -1.0;   // s
  double gnss_time_offset_max = 3.0;    // s
  // Below this change the configured offset is kept (and an applied one returns to it below half of it): a 0.25 s
  // offset moves a fix by less than a phone's position error at city speeds, while the estimator's own bias reaches
  // 0.05 s on simulated drives, and on the RTK drive it reads 0.10-0.16 s (SD 0.01-0.05 s: optimistic), the lag of
  // the RTK course against positions on time; applied there it cost 1.2 m RMS against the RTK positions (0.15 m).
  double gnss_time_offset_min_change = 0.25;  // s
  // How far ahead of the filter merge_trip looks for the offset before the filter starts (IMU samples held in
  // memory until the estimate is ready or this much of the trip is read: 5 min at 400 Hz is 6 MB), so that the
  // fixes are on time from the first one: late fixes before the offset is known poisoned the bank and the heading
  // on simulated drives (fixes 2 s late: the heading lost in the first turn, even with the offset exact but applied
  // to the current epoch). 0: no look-ahead (the online estimate alone).
  double gnss_time_offset_lookahead = 300.0;  // s

  // --- pseudo-observations (aligned filter only) ---
  double pseudo_rate_hz = 20.0;         // applied at most this often
  // The constraints hold only approximately: the violation is a coloured process (SD, correlation time).
  // Each update uses the equivalent white noise for the time since the previous one, dt:
  //   sigma_update^2 = sd^2 * max(1, 2 tau / dt),
  // so the information per second does not depend on the update rate.
  double nhc_sd = 0.05;                 // m/s (YAML nhc_sd_mps)
  double nhc_corr_time = 1.0;           // s   (YAML nhc_corr_time_s)
  double roll_sd = 1.2 * kDeg;          // rad (YAML roll_sd_deg): SD of the vehicle's roll about zero
  double roll_corr_time = 5.0;          // s   (YAML roll_corr_time_s)
  double pseudo_gate_prob = 0.0;        // 0: no gating of pseudo-observations
  double pseudo_min_speed = 1.0;        // m/s: below this NHC is skipped (heading of v ill-defined; ZUPT instead)
  // The phone's offset from the point where the NHC holds (the rear-axle centre), vehicle frame (forward, right,
  // down), m (YAML pseudo.lever_arm_{x,y,z}_m). With estimate_lever_arm the filter is the 21-state one whose
  // rear-axle block (forward and vertical component, side-slip) the EKF estimates from the turns (docs/conventions.md,
  // "Lever arm"); l_y is taken as given. Off by default: on the realistic family the vehicle-attitude NEES left its
  // band (3.55 -> 3.76 on 50 drives, band 2.36-3.72), which the consider noise below keeps.
  Vec3 lever_arm_b = Vec3::Zero();
  bool estimate_lever_arm = false;
  double lever_arm_sd0 = 2.0;           // m: prior SD of the forward component about lever_arm_b.x
  double lever_arm_z_sd0 = 0.5;         // m: the vertical component's about lever_arm_b.z (estimated only)
  // The rear axle's side-slip (models::nhc_lever_slip: slip angle k * lateral acceleration), estimated with the
  // forward lever arm (a turn's lateral velocity at the phone is omega_z (l_x - k v_x^2): speed tells them apart).
  // Unestimated, the slip read as a lever arm 0.5-2.4 m too short on simulated drives. Prior about zero.
  double side_slip_sd0 = 5.0 * kDeg / 9.80665;  // rad per m/s^2 (YAML pseudo.side_slip_sd_deg_per_g)
  // Not estimated, the two are still uncertain: with lever_arm_consider their prior SDs (lever_arm_sd0, side_slip_sd0)
  // enter the NHC's noise as consider parameters (a turn's lateral velocity at the phone is omega_z (l_x - k v_x^2),
  // unknown), but only while fixes come (the newest at most consider_max_fix_gap old): there they keep the turns
  // from pulling the mount and the heading off (realistic family, 50 drives: vehicle yaw NEES 4.83 -> 3.62, band
  // 2.36-3.72; median yaw RMSE 0.37 -> 0.30 deg). In a GNSS outage the NHC is the only aiding and its bias is bounded
  // (l_x times the heading change), while a weakened NHC lets the lateral velocity drift: there it stays at full
  // weight (rtklibexplorer outages: 3.2 m RMS at 30 s either way, 19 m when considered throughout).
  bool lever_arm_consider = true;       // YAML pseudo.lever_arm_consider
  double consider_max_fix_gap = 3.0;    // s (YAML pseudo.consider_max_fix_gap_s)

  // --- vehicle speed aiding (aligned filter; models/vehicle_speed.hpp, docs/formats.md "speed.csv") ---
  // A wheel / CAN / OBD-II speed input (Navigator::push_speed, RunOptions::speed): without one nothing changes.
  bool speed_enabled = true;            // use the speed input when one is given
  double speed_sd = 0.1;                // m/s: white noise of one sample (YAML speed_aid.sd_mps)
  // The wheel radius is known to about 1 % (tyre wear, pressure): a scale error of the whole signal, not white.
  double speed_scale_sd = 0.01;         // relative (YAML speed_aid.scale_sd)
  // The scale error estimated from the GNSS speeds (speed_scale.hpp); the samples are divided by 1 + the estimate
  // and its SD replaces scale_sd. 60-s GNSS outages on 12 simulated drives: with a 2 % scale error the drift RMS
  // fell from 11.5 m to 4.1 m with it, with 0.5 % from 4.5 to 4.1 m (docs/field.md, "Vehicle speed aiding").
  bool speed_estimate_scale = true;
  double speed_rate_hz = 5.0;           // Hz: applied at most this often (the newest sample; CAN runs at ~100 Hz)
  double speed_min_speed = 1.0;         // m/s: samples below are skipped (wheel sensors read 0 below ~0.5 m/s)
  double speed_max_lag = 0.2;           // s: a sample describing the car longer ago than this is dropped
  // A sample stamped t describes the car at t - offset (> 0: delivered late); it is moved to the epoch it is
  // applied at by the velocity change the propagation made since (as a late GNSS speed).
  double speed_time_offset = 0.0;       // s (YAML speed_aid.time_offset_s)
  double speed_gate_prob = 0.9999;      // chi-square gate (0: none)

  // --- initialization ---
  double level_window_s = 1.0;          // s of IMU averaged for roll/pitch
  double level_max_rate = 5.0 * kDeg;   // rad/s: the window counts as "not rotating" below this
  double level_max_age_s = 5.0;         // s between the end of the window and the first fix
  double init_min_speed = 3.0;          // m/s: the first fix used must have a course at least this fast
  double init_phone_level_sd = 6.0 * kDeg;    // rad, phone roll/pitch from gravity (in motion)
  double init_vehicle_level_sd = 5.0 * kDeg;  // rad, vehicle roll/pitch assumed zero
  double init_course_sd = 3.0 * kDeg;         // rad, vehicle yaw from the course
  double init_vel_sd = 0.5;             // m/s
  double init_pos_sd = 5.0;             // m, when the fix has no h_acc
  // Fixes without speed or course (GGA-only NMEA, GPX tracks): the first velocity from two position fixes at most
  // this far apart (and at least 0.9 s); 0: initialize only from a fix with speed and course.
  double init_position_baseline_s = 3.0;
  // Sparser fixes (a GPX track logged every 5 s): with no fix 0.9 s to position_baseline_s back, the chord to the
  // newest earlier fix at most this far back (its SDs widened by the turn rate and acceleration over half of it).
  // Without it such a track never initialized. Only position_baseline_s .. this: 1 Hz fixes are unaffected.
  double init_sparse_baseline_s = 12.0;

  // --- yaw-hypothesis bank ---
  int bank_size = 8;
  double bank_weight_threshold = 0.99;
  double bank_min_time_s = 10.0;
  // The bank's decision needs GNSS evidence, not just time: the NHC tells the hypotheses apart within seconds, and
  // with fixes 5 s apart (0.2 Hz) a winner chosen after two fixes had its mount 37 deg off with an SD of 2 deg; the
  // filter then gated out the right GNSS speeds and ran 78 m RMS off (simulated drive, seed 1). At 1 Hz min_time_s
  // already covers it.
  double bank_min_fixes = 6;
  double bank_max_time_s = 100.0;
  // Low: a long straight at constant speed tells the hypotheses apart by noise only, and at 1e-6 the true one was
  // once dropped there (position-only GNSS, default scenario seed 12: vehicle yaw 77 deg RMS, tests/test_navigator.cpp).
  double bank_prune_weight = 1e-20;
  int bank_force_hypothesis = -1;  // >= 0: run only this hypothesis of the bank (smoother re-runs the winner)
  // Not a YAML key: the handling detector runs from this time on (IMU clock, s). The smoother's recorded pass,
  // which runs the bank's winner alone, sets it to the bank pass's end so that both passes watch the same span.
  double hd_start_time = -std::numeric_limits<double>::infinity();

  // --- stationary vehicle (docs/handling.md): zero-velocity and zero-rotation updates, attitude hold ---
  // Stationary when, over the last window, every axis of the gyro and of the accelerometer varies less than the
  // SDs below and the speed (the latest GNSS fix within 2 s, else the estimate) is below max_speed.
  bool stationary_enabled = true;
  double stat_window_s = 1.0;           // s
  double stat_gyro_sd = 0.5 * kDeg;     // rad/s (YAML gyro_sd_deg_s)
  double stat_acc_sd = 0.25;            // m/s^2 (YAML acc_sd_mps2)
  double stat_max_speed = 0.6;          // m/s
  double stat_max_acc_h = 0.3;          // m/s^2: window-mean horizontal specific force (in t) below this
  double zupt_sd = 0.02;                // m/s, zero-velocity update 1-sigma
  double zaru_sd = 0.3 * kDeg;          // rad/s, zero-rotation update 1-sigma (one raw gyro sample)
  double stat_hold_pos_after_s = 2.0;   // s: GNSS position updates paused after this long at a standstill

  // --- the phone handled mid-drive (docs/handling.md) ---
  bool handling_enabled = true;
  double hd_rate_h = 20.0 * kDeg;       // rad/s: phone rotation about a horizontal axis beyond a car's (and its suspension)
  double hd_rate_v = 60.0 * kDeg;       // rad/s: about the vertical beyond a car's yaw rate
  double hd_accel_v = 80.0 * kDeg;      // rad/s^2: yaw acceleration beyond a car's
  double hd_acc_v = 3.0;                // m/s^2: vertical specific force away from gravity beyond a car's
  double hd_acc_h = 8.0;                // m/s^2: horizontal specific force beyond a car's
  double hd_rel_yaw = 15.0 * kDeg;      // rad: the phone turned about the vertical relative to the car's course
                                        // (relative_yaw.hpp) by more than this
  double hd_rel_yaw_horizon_s = 60.0;   // s: over at most this long
  double hd_forward = 10.0 * kDeg;      // rad: the velocity's direction in the phone frame moved by more than this
  double hd_forward_lag_s = 3.0;        // s: against its direction this long before (both at >= hd_forward_speed)
  double hd_forward_speed = 3.0;        // m/s (below it the IMU tests run instead)
  bool hd_force_triggers = false;       // the vertical/horizontal force tests trigger (else they only delay the end)
  double hd_no_turn = 3.0 * kDeg;       // rad: a re-estimation that finds the phone turned less than this relative
                                        // to the car keeps the mount and its covariance
  double hd_smooth_s = 0.25;            // s: rates and forces averaged over this before the tests
  double hd_end_rate_h = 8.0 * kDeg;    // rad/s: the event ends once the horizontal rate and
  double hd_end_acc_v = 1.0;            // m/s^2: the vertical force deviation stay below these
  double hd_settle_s = 2.0;             // s: for this long
  double hd_still_dist = 5.0;           // m: a car that moved less during the event kept its attitude
  double hd_same_deg = 6.0 * kDeg;      // rad: a new mount this close to the old one keeps the old estimate
  double hd_lookback_s = 1.5;           // s: a detected event's onset is searched at most this far back (and run
                                        // output is held back this long to re-mark those rows; docs/handling.md)
  double hd_onset_fraction = 0.15;      // the onset: where the horizontal rate, vertical force deviation and yaw
                                        // acceleration were last below this fraction of their thresholds
  double hd_onset_margin_s = 0.3;       // s: the onset is put this long before that

  // --- status / scheduling ---
  double mount_converged_sd = 2.0 * kDeg;  // rad: "nav" status when all mount SDs are below
  double max_imu_gap_s = 0.5;              // s: longer gaps are bridged by the documented gap rule
  double renormalize_every = 100;          // epochs between re-orthonormalizations of the DCMs
  double cov_rate_hz = 20.0;               // Hz: covariance propagated at most this often (Filter::cov_period);
                                           // 0: at every IMU interval

  ProcessNoise process_noise() const;
};

FilterConfig default_config();
/// Loads YAML over the defaults; unknown keys and bad values throw ConfigError naming the key.
FilterConfig load_config_yaml(const std::string& path);
FilterConfig config_from_yaml_string(const std::string& text, const std::string& name = "<string>");
/// The effective configuration as YAML in engineering units (phonenav run --print-config).
std::string config_to_yaml(const FilterConfig& c);

}  // namespace phonenav
