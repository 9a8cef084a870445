// YAML configuration <-> FilterConfig. One table lists every key, its SI conversion and its comment, so the
// reader, the printer and the documentation cannot drift apart.
#include "phonenav/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

#include "phonenav/error.hpp"

namespace phonenav {

namespace {

struct Key {
  const char* name;
  double FilterConfig::*member;
  double scale;  // SI = yaml * scale
  const char* comment;
  const char* section;
};

/// The switches (true / false), in the order each section prints them (config_to_yaml: first in the section).
struct BoolKey {
  const char* name;
  bool FilterConfig::*member;
  const char* comment;
  const char* section;
};

const std::vector<BoolKey>& bool_keys() {
  static const std::vector<BoolKey> k = {
      {"use_accuracy", &FilterConfig::gnss_use_accuracy, "use the accuracy columns of gnss.csv", "gnss"},
      {"use_speed", &FilterConfig::use_gnss_speed, "GNSS speed updates", "gnss"},
      {"use_course", &FilterConfig::use_gnss_course, "GNSS course updates", "gnss"},
      {"estimate_time_offset", &FilterConfig::gnss_estimate_time_offset,
       "estimate the GNSS time offset from the course against the gyro", "gnss"},
      {"estimate_lever_arm", &FilterConfig::estimate_lever_arm, "estimate the lever arm (forward, vertical) and the rear axle's side-slip from the turns, as error states (the 21-state filter)",
       "pseudo"},
      {"lever_arm_consider", &FilterConfig::lever_arm_consider,
       "not estimated: the lever arm's and side-slip's prior SDs in the NHC's noise while fixes come", "pseudo"},
      {"enabled", &FilterConfig::stationary_enabled,
       "zero-velocity and zero-rotation updates and attitude hold while the car stands still", "stationary"},
      {"enabled", &FilterConfig::speed_enabled,
       "vehicle speed updates (wheel/CAN/OBD-II) when a speed input is given (run --speed, comma2k19's CAN)",
       "speed_aid"},
      {"estimate_scale", &FilterConfig::speed_estimate_scale,
       "estimate the wheel-radius (scale) error from the GNSS speeds, scale_sd its prior", "speed_aid"},
      {"enabled", &FilterConfig::handling_enabled,
       "detect the phone being handled; no vehicle constraints meanwhile, then re-estimate the mount", "handling"},
      {"force_triggers", &FilterConfig::hd_force_triggers,
       "the vertical/horizontal force tests raise an event (else they only keep one from ending)", "handling"},
  };
  return k;
}

const std::vector<Key>& keys() {
  static const std::vector<Key> k = {
      {"acc_vrw_mps_sqrt_h", &FilterConfig::acc_vrw, 1.0 / 60.0, "accelerometer white noise, m/s/sqrt(h)", "imu"},
      {"gyro_arw_deg_sqrt_h", &FilterConfig::gyro_arw, kDeg / 60.0, "gyro white noise (angle random walk), deg/sqrt(h)", "imu"},
      {"acc_bias_sd_mps2", &FilterConfig::acc_bias_sd0, 1.0, "initial accelerometer bias 1-sigma, m/s^2", "imu"},
      {"gyro_bias_sd_deg_s", &FilterConfig::gyro_bias_sd0, kDeg, "initial gyro bias 1-sigma, deg/s", "imu"},
      {"acc_bias_rw_mps2_sqrt_s", &FilterConfig::acc_bias_rw, 1.0, "accelerometer bias driving noise, m/s^2/sqrt(s)", "imu"},
      {"gyro_bias_rw_deg_s_sqrt_s", &FilterConfig::gyro_bias_rw, kDeg, "gyro bias driving noise, deg/s/sqrt(s)", "imu"},
      {"acc_bias_tau_s", &FilterConfig::acc_bias_tau, 1.0, "accelerometer bias correlation time (gauss_markov), s", "imu"},
      {"gyro_bias_tau_s", &FilterConfig::gyro_bias_tau, 1.0, "gyro bias correlation time (gauss_markov), s", "imu"},
      {"cov_rate_hz", &FilterConfig::cov_rate_hz, 1.0, "covariance propagated at most this often (every IMU interval is still mechanized; spans of whole intervals), Hz; 0 = at every IMU interval", "imu"},
      {"mount_rw_deg_sqrt_s", &FilterConfig::mount_rw, kDeg, "random walk of the phone-to-vehicle rotation, deg/sqrt(s)", "imu"},
      {"pos_sd_h_m", &FilterConfig::gnss_pos_sd_h, 1.0, "horizontal position 1-sigma when the fix has no h_acc, m", "gnss"},
      {"pos_sd_v_m", &FilterConfig::gnss_pos_sd_v, 1.0, "vertical position 1-sigma when the fix has no v_acc, m", "gnss"},
      {"speed_sd_mps", &FilterConfig::gnss_speed_sd, 1.0, "speed 1-sigma when the fix has no speed_acc, m/s (course: this / speed, eq. 6)", "gnss"},
      {"course_min_speed_mps", &FilterConfig::gnss_course_min_speed, 1.0, "course ignored below this speed, m/s", "gnss"},
      {"accuracy_scale", &FilterConfig::gnss_acc_scale, 1.0, "factor on the accuracy columns of gnss.csv", "gnss"},
      {"pos_corr_time_s", &FilterConfig::gnss_pos_corr_time, 1.0, "correlation time of the position errors (0: white); per update sd^2*max(1, 2 tau/dt), gated with sd^2, s", "gnss"},
      {"gate_prob", &FilterConfig::gnss_gate_prob, 1.0, "chi-square gate probability for GNSS updates (0 = no gate)", "gnss"},
      {"reaccept_after", &FilterConfig::gnss_reaccept_after, 1.0, "after this many consecutive gated-out position fixes (or speeds) the next is applied, the position (velocity) covariance widened to its residual (0 = never)", "gnss"},
      {"max_lag_s", &FilterConfig::gnss_max_lag, 1.0, "late fixes older than this vs the last IMU sample are dropped, s", "gnss"},
      {"time_offset_s", &FilterConfig::gnss_time_offset, 1.0, "GNSS time offset (a fix stamped t describes the phone at t - offset; > 0: late): the value used until it is estimated, or always with estimate_time_offset false, s", "gnss"},
      {"time_offset_min_s", &FilterConfig::gnss_time_offset_min, 1.0, "lower bound of the estimated GNSS time offset, s", "gnss"},
      {"time_offset_max_s", &FilterConfig::gnss_time_offset_max, 1.0, "upper bound of the estimated GNSS time offset, s", "gnss"},
      {"time_offset_min_change_s", &FilterConfig::gnss_time_offset_min_change, 1.0, "an estimated GNSS time offset replaces time_offset_s only when it differs from it by more than this (and 3 SD), and an applied one returns to it within half of this, s", "gnss"},
      {"time_offset_lookahead_s", &FilterConfig::gnss_time_offset_lookahead, 1.0, "the GNSS time offset is looked for over at most this much of the trip before the filter starts (0: only online), s", "gnss"},
      {"rate_hz", &FilterConfig::pseudo_rate_hz, 1.0, "pseudo-observations applied at most this often, Hz", "pseudo"},
      {"nhc_sd_mps", &FilterConfig::nhc_sd, 1.0, "SD of the lateral/vertical vehicle velocity (NHC violation), m/s", "pseudo"},
      {"nhc_corr_time_s", &FilterConfig::nhc_corr_time, 1.0, "its correlation time; per update sd^2*max(1, 2 tau/dt), s", "pseudo"},
      {"roll_sd_deg", &FilterConfig::roll_sd, kDeg, "SD of the vehicle roll about zero, deg", "pseudo"},
      {"roll_corr_time_s", &FilterConfig::roll_corr_time, 1.0, "its correlation time; per update sd^2*max(1, 2 tau/dt), s", "pseudo"},
      {"gate_prob", &FilterConfig::pseudo_gate_prob, 1.0, "chi-square gate for pseudo-observations (0 = none)", "pseudo"},
      {"min_speed_mps", &FilterConfig::pseudo_min_speed, 1.0, "NHC skipped below this speed, m/s", "pseudo"},
      {"lever_arm_sd_m", &FilterConfig::lever_arm_sd0, 1.0, "prior 1-sigma of the forward lever arm about lever_arm_x_m (estimated with estimate_lever_arm, else considered with lever_arm_consider), m", "pseudo"},
      {"lever_arm_z_sd_m", &FilterConfig::lever_arm_z_sd0, 1.0, "with estimate_lever_arm: prior 1-sigma of the vertical lever arm about lever_arm_z_m, m", "pseudo"},
      {"side_slip_sd_deg_per_g", &FilterConfig::side_slip_sd0, kDeg / 9.80665, "prior 1-sigma (about zero) of the rear axle's side-slip angle per g of lateral acceleration (estimated or considered with the lever arm), deg/g", "pseudo"},
      {"consider_max_fix_gap_s", &FilterConfig::consider_max_fix_gap, 1.0, "with lever_arm_consider: the lever arm's and side-slip's uncertainty enters the NHC only while the newest fix is at most this old (not in GNSS outages), s", "pseudo"},
      {"sd_mps", &FilterConfig::speed_sd, 1.0, "white noise 1-sigma of one speed sample, m/s", "speed_aid"},
      {"scale_sd", &FilterConfig::speed_scale_sd, 1.0, "relative 1-sigma of the wheel radius (scale error of the speed; 0.01 = 1 %)", "speed_aid"},
      {"rate_hz", &FilterConfig::speed_rate_hz, 1.0, "speed updates applied at most this often (the newest sample), Hz", "speed_aid"},
      {"min_speed_mps", &FilterConfig::speed_min_speed, 1.0, "samples below this speed are skipped, m/s", "speed_aid"},
      {"max_lag_s", &FilterConfig::speed_max_lag, 1.0, "a sample describing the car longer ago than this is dropped, s", "speed_aid"},
      {"time_offset_s", &FilterConfig::speed_time_offset, 1.0, "a sample stamped t describes the car at t - offset (its delivery delay), s", "speed_aid"},
      {"gate_prob", &FilterConfig::speed_gate_prob, 1.0, "chi-square gate probability for speed updates (0 = no gate)", "speed_aid"},
      {"level_window_s", &FilterConfig::level_window_s, 1.0, "IMU averaged for the phone's roll and pitch, s", "init"},
      {"level_max_rate_deg_s", &FilterConfig::level_max_rate, kDeg, "the window counts as not rotating below this rate, deg/s", "init"},
      {"level_max_age_s", &FilterConfig::level_max_age_s, 1.0, "oldest levelling window accepted at the first fix, s", "init"},
      {"min_speed_mps", &FilterConfig::init_min_speed, 1.0, "the initializing fix (or the two fixes of init.position_baseline_s) needs this speed, m/s", "init"},
      {"phone_level_sd_deg", &FilterConfig::init_phone_level_sd, kDeg, "phone roll/pitch 1-sigma from gravity levelling, deg", "init"},
      {"vehicle_level_sd_deg", &FilterConfig::init_vehicle_level_sd, kDeg, "vehicle roll/pitch 1-sigma (assumed 0), deg", "init"},
      {"course_sd_deg", &FilterConfig::init_course_sd, kDeg, "vehicle yaw 1-sigma from the first course, deg", "init"},
      {"vel_sd_mps", &FilterConfig::init_vel_sd, 1.0, "initial velocity 1-sigma, m/s", "init"},
      {"pos_sd_m", &FilterConfig::init_pos_sd, 1.0, "initial position 1-sigma without h_acc, m", "init"},
      {"position_baseline_s", &FilterConfig::init_position_baseline_s, 1.0, "fixes without speed or course: the first velocity from two fixes at most this far apart (at least 0.9 s; 0 = only from a fix with speed and course), s", "init"},
      {"sparse_baseline_s", &FilterConfig::init_sparse_baseline_s, 1.0, "fixes sparser than position_baseline_s: the chord to the newest earlier fix at most this far back, taken while the IMU shows steady driving, s", "init"},
      {"weight_threshold", &FilterConfig::bank_weight_threshold, 1.0, "the bank ends when one hypothesis holds this share", "bank"},
      {"min_time_s", &FilterConfig::bank_min_time_s, 1.0, "the bank runs at least this long, s", "bank"},
      {"min_fixes", &FilterConfig::bank_min_fixes, 1.0, "and until at least this many GNSS fixes were applied (sparse fixes: time alone is no evidence)", "bank"},
      {"max_time_s", &FilterConfig::bank_max_time_s, 1.0, "the bank ends after this long at the latest, s", "bank"},
      {"prune_weight", &FilterConfig::bank_prune_weight, 1.0, "hypotheses below this weight are dropped (keep it tiny: an uninformative stretch moves the weights by noise alone)", "bank"},
      {"window_s", &FilterConfig::stat_window_s, 1.0, "IMU window of the stationary detector, s", "stationary"},
      {"gyro_sd_deg_s", &FilterConfig::stat_gyro_sd, kDeg, "stationary: largest per-axis gyro SD over the window, deg/s", "stationary"},
      {"acc_sd_mps2", &FilterConfig::stat_acc_sd, 1.0, "stationary: largest per-axis accelerometer SD over the window, m/s^2", "stationary"},
      {"max_speed_mps", &FilterConfig::stat_max_speed, 1.0, "stationary: GNSS (or estimated) speed below this, m/s", "stationary"},
      {"max_acc_h_mps2", &FilterConfig::stat_max_acc_h, 1.0, "stationary: window-mean horizontal specific force (t frame, bias-corrected) below this: a smooth braking to a stop is a constant force too, m/s^2", "stationary"},
      {"zupt_sd_mps", &FilterConfig::zupt_sd, 1.0, "zero-velocity update 1-sigma, m/s", "stationary"},
      {"zaru_sd_deg_s", &FilterConfig::zaru_sd, kDeg, "zero-rotation update 1-sigma (one raw gyro sample), deg/s", "stationary"},
      {"hold_position_after_s", &FilterConfig::stat_hold_pos_after_s, 1.0, "GNSS position updates paused after this long at a standstill, s", "stationary"},
      {"rate_h_deg_s", &FilterConfig::hd_rate_h, kDeg, "handling: phone rotation about a horizontal axis above this, deg/s", "handling"},
      {"rate_v_deg_s", &FilterConfig::hd_rate_v, kDeg, "handling: rotation about the vertical above this, deg/s", "handling"},
      {"accel_v_deg_s2", &FilterConfig::hd_accel_v, kDeg, "handling: yaw acceleration above this, deg/s^2", "handling"},
      {"acc_v_mps2", &FilterConfig::hd_acc_v, 1.0, "handling: vertical specific force this far from gravity, m/s^2", "handling"},
      {"acc_h_mps2", &FilterConfig::hd_acc_h, 1.0, "handling: horizontal specific force above this, m/s^2", "handling"},
      {"rel_yaw_deg", &FilterConfig::hd_rel_yaw, kDeg, "handling: the phone's rotation about the vertical minus the car's course change (both steady) above this, deg", "handling"},
      {"rel_yaw_horizon_s", &FilterConfig::hd_rel_yaw_horizon_s, 1.0, "over at most this long, s", "handling"},
      {"forward_deg", &FilterConfig::hd_forward, kDeg, "handling: the velocity's direction in the phone frame (the car's forward axis as the phone sees it) moved by more than this, deg", "handling"},
      {"forward_lag_s", &FilterConfig::hd_forward_lag_s, 1.0, "against its direction this long before, s", "handling"},
      {"forward_speed_mps", &FilterConfig::hd_forward_speed, 1.0, "at speeds of at least this (both times; below it the IMU rate tests run instead), m/s", "handling"},
      {"no_turn_deg", &FilterConfig::hd_no_turn, kDeg, "a re-estimation finding the phone turned less than this relative to the car keeps the mount and its covariance, deg", "handling"},
      {"smooth_s", &FilterConfig::hd_smooth_s, 1.0, "rates and forces are averaged over this before the tests, s", "handling"},
      {"end_rate_h_deg_s", &FilterConfig::hd_end_rate_h, kDeg, "the event ends when the horizontal rate stays below this, deg/s", "handling"},
      {"end_acc_v_mps2", &FilterConfig::hd_end_acc_v, 1.0, "and the vertical force deviation below this, m/s^2", "handling"},
      {"settle_s", &FilterConfig::hd_settle_s, 1.0, "for this long, s", "handling"},
      {"still_distance_m", &FilterConfig::hd_still_dist, 1.0, "a car that moved less during the event kept its attitude, m", "handling"},
      {"same_mount_deg", &FilterConfig::hd_same_deg, kDeg, "a new mount this close to the old one keeps the old estimate, deg", "handling"},
      {"lookback_s", &FilterConfig::hd_lookback_s, 1.0, "a detected event's onset is searched this far back; run output is held back this long to re-mark its rows, s", "handling"},
      {"onset_fraction", &FilterConfig::hd_onset_fraction, 1.0, "the onset: where the horizontal rate, vertical force deviation and yaw acceleration were last below this fraction of their thresholds", "handling"},
      {"onset_margin_s", &FilterConfig::hd_onset_margin_s, 1.0, "the onset is put this long before that (the start of a motion too slow for any test), s", "handling"},
      {"mount_converged_sd_deg", &FilterConfig::mount_converged_sd, kDeg, "status nav once the mount rotation SD (largest principal axis) is below, deg", "status"},
      {"max_imu_gap_s", &FilterConfig::max_imu_gap_s, 1.0, "IMU gaps longer than this are bridged, not integrated, s", "status"},
  };
  return k;
}

const char* kSections[] = {"imu", "gnss", "pseudo", "speed_aid", "init", "bank", "stationary", "handling", "status"};

double as_double(const YAML::Node& n, const std::string& where) {
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) throw ConfigError(where + ": value must be finite");
    return v;
  } catch (const YAML::Exception&) {
    throw ConfigError(where + ": expected a number");
  }
}

FilterConfig from_node(const YAML::Node& root, const std::string& name) {
  FilterConfig c = default_config();
  if (!root || root.IsNull()) return c;
  if (!root.IsMap()) throw ConfigError(name + ": expected a mapping at the top level");
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string sec = it->first.as<std::string>();
    const YAML::Node node = it->second;  // a copy (a handle): it-> yields a temporary proxy
    if (sec == "filter") {
      const std::string f = node.as<std::string>();
      if (f == "aligned") c.filter = FilterKind::Aligned;
      else if (f == "standard") c.filter = FilterKind::Standard;
      else throw ConfigError(name + ": filter: expected aligned or standard, got '" + f + "'");
      continue;
    }
    bool known = false;
    for (const char* s : kSections) known = known || sec == s;
    if (!known) throw ConfigError(name + ": unknown section '" + sec + "'");
    if (!node.IsMap()) throw ConfigError(name + ": " + sec + ": expected a mapping");
    for (auto kt = node.begin(); kt != node.end(); ++kt) {
      const std::string key = kt->first.as<std::string>();
      const std::string where = name + ": " + sec + "." + key;
      if (sec == "imu" && key == "bias_model") {
        const std::string m = kt->second.as<std::string>();
        if (m == "random_walk") c.bias_model = BiasModel::RandomWalk;
        else if (m == "gauss_markov") c.bias_model = BiasModel::GaussMarkov;
        else throw ConfigError(where + ": expected random_walk or gauss_markov");
        continue;
      }
      if (sec == "imu" && key == "sample_hold") {
        const std::string m = kt->second.as<std::string>();
        if (m == "linear") c.imu_zoh = false;
        else if (m == "zoh") c.imu_zoh = true;
        else throw ConfigError(where + ": expected linear or zoh");
        continue;
      }
      const auto bk = std::find_if(bool_keys().begin(), bool_keys().end(),
                                   [&](const BoolKey& b) { return sec == b.section && key == b.name; });
      if (bk != bool_keys().end()) {
        try { c.*(bk->member) = kt->second.as<bool>(); } catch (const YAML::Exception&) { throw ConfigError(where + ": expected true or false"); }
        continue;
      }
      if (sec == "pseudo" && (key == "lever_arm_x_m" || key == "lever_arm_y_m" || key == "lever_arm_z_m")) {
        c.lever_arm_b(key[10] - 'x') = as_double(kt->second, where);  // signed: any offset
        continue;
      }
      // Signed keys (the table's keys are otherwise non-negative).
      if (sec == "gnss" && (key == "time_offset_s" || key == "time_offset_min_s" || key == "time_offset_max_s")) {
        const double v = as_double(kt->second, where);
        if (key == "time_offset_s") c.gnss_time_offset = v;
        else if (key == "time_offset_min_s") c.gnss_time_offset_min = v;
        else c.gnss_time_offset_max = v;
        continue;
      }
      if (sec == "bank" && key == "hypotheses") {
        const double v = as_double(kt->second, where);
        if (v < 1 || v > 360 || v != std::floor(v)) throw ConfigError(where + ": expected an integer in 1..360");
        c.bank_size = static_cast<int>(v);
        continue;
      }
      bool found = false;
      for (const Key& k : keys()) {
        if (sec == k.section && key == k.name) {
          const double v = as_double(kt->second, where);
          if (v < 0.0) throw ConfigError(where + ": must not be negative");
          c.*(k.member) = v * k.scale;
          found = true;
        }
      }
      if (!found) throw ConfigError(where + ": unknown key");
    }
  }
  if (c.bank_weight_threshold <= 0.0 || c.bank_weight_threshold > 1.0)
    throw ConfigError(name + ": bank.weight_threshold must be in (0, 1]");
  if (c.gnss_gate_prob >= 1.0 || c.pseudo_gate_prob >= 1.0 || c.speed_gate_prob >= 1.0) throw ConfigError(name + ": gate_prob must be < 1");
  if (!(c.bank_min_fixes >= 0.0) || c.bank_min_fixes != std::floor(c.bank_min_fixes))
    throw ConfigError(name + ": bank.min_fixes must be a whole number >= 0");
  if (c.gnss_reaccept_after != std::floor(c.gnss_reaccept_after))
    throw ConfigError(name + ": gnss.reaccept_after must be a whole number");
  if (c.pseudo_rate_hz <= 0.0) throw ConfigError(name + ": pseudo.rate_hz must be positive");
  if (c.speed_rate_hz <= 0.0) throw ConfigError(name + ": speed_aid.rate_hz must be positive");
  if (c.speed_time_offset > 5.0) throw ConfigError(name + ": speed_aid.time_offset_s must be within [0, 5]");
  if (!(c.init_position_baseline_s >= 0.0) || !std::isfinite(c.init_position_baseline_s))
    throw ConfigError(name + ": init.position_baseline_s must be >= 0");
  if (!(c.init_sparse_baseline_s >= 0.0) || !std::isfinite(c.init_sparse_baseline_s))
    throw ConfigError(name + ": init.sparse_baseline_s must be >= 0");
  if (!(c.gnss_pos_corr_time >= 0.0) || !std::isfinite(c.gnss_pos_corr_time))
    throw ConfigError(name + ": gnss.pos_corr_time_s must be >= 0");
  if (!(c.cov_rate_hz >= 0.0) || !std::isfinite(c.cov_rate_hz)) throw ConfigError(name + ": imu.cov_rate_hz must be >= 0");
  if (c.hd_lookback_s < 0.0 || c.hd_lookback_s > 10.0) throw ConfigError(name + ": handling.lookback_s must be in [0, 10]");
  if (!(c.hd_onset_fraction > 0.0 && c.hd_onset_fraction <= 1.0))
    throw ConfigError(name + ": handling.onset_fraction must be in (0, 1]");
  if (!(c.gnss_time_offset_min <= c.gnss_time_offset_max) || c.gnss_time_offset_min < -10.0 ||
      c.gnss_time_offset_max > 10.0)
    throw ConfigError(name + ": gnss.time_offset_min_s must not exceed gnss.time_offset_max_s (both within +-10 s)");
  if (c.gnss_time_offset < c.gnss_time_offset_min || c.gnss_time_offset > c.gnss_time_offset_max)
    throw ConfigError(name + ": gnss.time_offset_s must be within [time_offset_min_s, time_offset_max_s]");
  if (!(c.gnss_time_offset_lookahead >= 0.0 && c.gnss_time_offset_lookahead <= 3600.0))
    throw ConfigError(name + ": gnss.time_offset_lookahead_s must be within [0, 3600]");
  if (std::abs(c.lever_arm_b.x()) > 10.0 || std::abs(c.lever_arm_b.y()) > 10.0 || std::abs(c.lever_arm_b.z()) > 10.0)
    throw ConfigError(name + ": pseudo.lever_arm_{x,y,z}_m must be within +-10 m");
  if (c.hd_onset_margin_s < 0.0) throw ConfigError(name + ": handling.onset_margin_s must not be negative");
  if (!(c.consider_max_fix_gap >= 0.0) || !std::isfinite(c.consider_max_fix_gap))
    throw ConfigError(name + ": pseudo.consider_max_fix_gap_s must be >= 0");
  return c;
}

}  // namespace

ProcessNoise FilterConfig::process_noise() const {
  ProcessNoise p;
  p.acc_psd = acc_vrw * acc_vrw;
  p.gyro_psd = gyro_arw * gyro_arw;
  p.acc_bias_psd = acc_bias_rw * acc_bias_rw;
  p.gyro_bias_psd = gyro_bias_rw * gyro_bias_rw;
  if (bias_model == BiasModel::GaussMarkov) {
    p.acc_bias_tau = acc_bias_tau;
    p.gyro_bias_tau = gyro_bias_tau;
  }
  p.mount_psd = mount_rw * mount_rw;
  return p;
}

FilterConfig default_config() { return FilterConfig{}; }

FilterConfig config_from_yaml_string(const std::string& text, const std::string& name) {
  try {
    return from_node(YAML::Load(text), name);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
}

FilterConfig load_config_yaml(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return config_from_yaml_string(ss.str(), path);
}

std::string config_to_yaml(const FilterConfig& c) {
  std::ostringstream o;
  o << "# phonenav effective configuration (engineering units; every key documented in configs/default.yaml)\n";
  o << "filter: " << (c.filter == FilterKind::Aligned ? "aligned" : "standard") << "\n";
  for (const char* s : kSections) {
    o << s << ":\n";
    if (std::string(s) == "imu")
      o << "  bias_model: " << (c.bias_model == BiasModel::RandomWalk ? "random_walk" : "gauss_markov")
        << "  # random_walk | gauss_markov\n"
        << "  sample_hold: " << (c.imu_zoh ? "zoh" : "linear")
        << "  # linear: samples are instantaneous values; zoh: sample k held over [t_k, t_k+1)\n";
    for (const BoolKey& b : bool_keys())
      if (std::string(b.section) == s) o << "  " << b.name << ": " << (c.*(b.member) ? "true" : "false") << "  # " << b.comment << "\n";
    if (std::string(s) == "pseudo") {
      const char* ax[3] = {"x", "y", "z"};
      const char* what[3] = {"forward", "right", "down"};
      for (int i = 0; i < 3; ++i) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.10g", c.lever_arm_b(i));
        o << "  lever_arm_" << ax[i] << "_m: " << buf << "  # phone offset from the rear-axle centre, " << what[i] << ", m\n";
      }
    }
    if (std::string(s) == "bank") o << "  hypotheses: " << c.bank_size << "  # initial phone-yaw hypotheses, spaced uniformly\n";
    for (const Key& k : keys()) {
      if (std::string(k.section) != s) continue;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.10g", c.*(k.member) / k.scale);
      o << "  " << k.name << ": " << buf << "  # " << k.comment << "\n";
    }
  }
  return o.str();
}

}  // namespace phonenav
