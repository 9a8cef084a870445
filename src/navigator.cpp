// The navigator: scheduling, initialization and the yaw-hypothesis bank. See include/phonenav/navigator.hpp.
#include "phonenav/navigator.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <variant>
#include <vector>

#include "phonenav/error.hpp"
#include "phonenav/models/gnss.hpp"
#include "phonenav/models/pseudo.hpp"
#include "phonenav/models/vehicle_speed.hpp"
#include "phonenav/relative_yaw.hpp"
#include "phonenav/row_schedule.hpp"
#include "phonenav/speed_scale.hpp"
#include "phonenav/time_offset.hpp"

namespace phonenav {

const char* status_name(NavStatus s) {
  switch (s) {
    case NavStatus::Uninitialized: return "uninit";
    case NavStatus::Bank: return "bank";
    case NavStatus::Aligning: return "aligning";
    case NavStatus::Nav: return "nav";
    case NavStatus::Handling: return "handling";
  }
  return "?";
}

Mat3 J_euler_psi_left(const Mat3& C) {
  // Left perturbation C' = (I + [d]x) C. Rows: roll = atan2(c32, c33), pitch = -asin(c31), yaw = atan2(c21, c11).
  Mat3 J = Mat3::Zero();
  const double c32 = C(2, 1), c33 = C(2, 2), c31 = C(2, 0), c11 = C(0, 0), c21 = C(1, 0);
  // row 3 of dC = [-d2, d1, 0] C
  const double nr = c32 * c32 + c33 * c33;
  if (nr > 1e-12) {
    J(0, 0) = (c33 * C(1, 1) - c32 * C(1, 2)) / nr;
    J(0, 1) = (-c33 * C(0, 1) + c32 * C(0, 2)) / nr;
    // d c31 = -d2 C00 + d1 C10;  d pitch = -d c31 / cos(pitch)
    const double cp = std::sqrt(nr);
    J(1, 0) = -C(1, 0) / cp;
    J(1, 1) = C(0, 0) / cp;
  }
  // rows 1, 2 of dC: d c11 = -d3 c21 + d2 c31 ; d c21 = d3 c11 - d1 c31
  const double ny = c11 * c11 + c21 * c21;
  if (ny > 1e-12) {
    // d yaw = (c11 d c21 - c21 d c11)/ny
    J(2, 0) = (c11 * (-c31)) / ny;
    J(2, 1) = (-c21 * c31) / ny;
    J(2, 2) = (c11 * c11 + c21 * c21) / ny;
  }
  return J;
}

namespace {

template <class L>
void derive_outputs(const Nominal& x, const Eigen::Matrix<double, L::N, L::N>& P, const ImuSample& imu, NavEpoch& e) {
  e.x = x;
  e.imu = imu;
  const Mat3 C_t_b = x.C_t_b();
  e.phone = euler_from_dcm(x.nav.C_t_s);
  for (int i = 0; i < 3; ++i) {
    e.pos_sd(i) = std::sqrt(P(L::R + i, L::R + i));
    e.vel_sd(i) = std::sqrt(P(L::V + i, L::V + i));
    e.ba_sd(i) = std::sqrt(P(L::BA + i, L::BA + i));
    e.bg_sd(i) = std::sqrt(P(L::BG + i, L::BG + i));
  }
  const Mat3 Pts = P.template block<3, 3>(L::PSI, L::PSI);
  const Mat3 Jp = J_euler_psi_left(x.nav.C_t_s);
  e.phone_sd = (Jp * Pts * Jp.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
  if constexpr (L::has_mount) {
    e.vehicle = euler_from_dcm(C_t_b);
    e.mount = euler_from_dcm(x.C_b_s);
    const Mat3 Pmm = P.template block<3, 3>(L::MNT, L::MNT);
    const Mat3 Ptb = vehicle_attitude_cov<L>(x.nav.C_t_s, P);  // eq. 17
    e.cov_psi_tb = Ptb;
    e.cov_psi_sb = Pmm;
    const Mat3 Jv = J_euler_psi_left(C_t_b);
    e.vehicle_sd = (Jv * Ptb * Jv.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
    // C_b_s = C^_b_s Exp(-dpsi_sb) = Exp(-C^_b_s dpsi_sb) C^_b_s: left perturbation -C_b_s dpsi_sb in b.
    const Mat3 Jm = J_euler_psi_left(x.C_b_s) * x.C_b_s;
    e.mount_sd = (Jm * Pmm * Jm.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
    DynamicsCov Pd;
    const int idx[4] = {L::PSI, L::MNT, L::BA, L::BG};
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) Pd.template block<3, 3>(3 * a, 3 * b) = P.template block<3, 3>(idx[a], idx[b]);
    e.dyn = vehicle_dynamics(x, Pd, imu);
  } else {
    e.vehicle = Euler{kNaN, kNaN, kNaN};
    e.mount = Euler{kNaN, kNaN, kNaN};
  }
}

}  // namespace

void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 18, 18>& P, const ImuSample& imu, NavEpoch& e) {
  derive_outputs<AlignedLayout>(x, P, imu, e);
}
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 15, 15>& P, const ImuSample& imu, NavEpoch& e) {
  derive_outputs<StandardLayout>(x, P, imu, e);
}

namespace {

}  // namespace

TimeOffsetOptions time_offset_options(const FilterConfig& c) {
  TimeOffsetOptions to;
  to.min_s = c.gnss_time_offset_min;
  to.max_s = c.gnss_time_offset_max;
  to.min_speed = std::max(c.gnss_course_min_speed, 3.0);
  // 50 pairs (a minute of turning at 1 Hz): at 30 the RTK drive's first estimates were 0.22 +- 0.06 s and
  // 0.16 +- 0.09 s against the 0.10-0.15 s of the whole drive.
  to.min_pairs = 50;
  return to;
}

namespace {

RelativeYawOptions relative_yaw_options(const FilterConfig& c) {
  RelativeYawOptions o;
  o.threshold = c.hd_rel_yaw;
  o.horizon_s = c.hd_rel_yaw_horizon_s;
  return o;
}

template <class L>
struct Hypothesis {
  Filter<L> f;
  double initial_yaw = 0.0;
  bool active = true;
  Vec3 a_ts_t = Vec3::Zero();  // kinematic acceleration over the last IMU interval (NED), for late fixes
  // What the propagation alone did since initialization (no corrections): the integral of the velocity (NED m)
  // and the sum of the velocity changes (NED m/s), per IMU epoch over the last few seconds. A fix describing the
  // car at an earlier time tau is moved to the current epoch by D(now) - D(tau) and V(now) - V(tau).
  struct Kin {
    double t;
    Vec3 D, V;
  };
  std::deque<Kin> kin;
  /// The displacement and velocity change from tau to the newest record; false when tau is not within the history.
  bool motion_since(double tau, Vec3& dD, Vec3& dV) const {
    if (kin.size() < 2 || tau < kin.front().t || tau > kin.back().t) return false;
    std::size_t i = kin.size() - 1;
    while (i > 0 && kin[i - 1].t >= tau) --i;  // kin[i]: the first record at or after tau (fixes are recent)
    const Kin& b = kin[i];
    const Kin& a = i > 0 ? kin[i - 1] : b;
    const double w = b.t > a.t ? (tau - a.t) / (b.t - a.t) : 1.0;
    dD = kin.back().D - (a.D + w * (b.D - a.D));
    dV = kin.back().V - (a.V + w * (b.V - a.V));
    return true;
  }
};

template <class L>
class Engine {
 public:
  static constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  explicit Engine(const FilterConfig& c) : cfg_(c), pn_(c.process_noise()), rel_yaw_(relative_yaw_options(c)) {
    qc_ = continuous_noise_diag<L>(pn_);
    gnss_gate_ = c.gnss_gate_prob > 0.0 ? chi2_quantile(3, c.gnss_gate_prob) : 0.0;
    gnss_gate1_ = c.gnss_gate_prob > 0.0 ? chi2_quantile(1, c.gnss_gate_prob) : 0.0;
    pseudo_gate2_ = c.pseudo_gate_prob > 0.0 ? chi2_quantile(2, c.pseudo_gate_prob) : 0.0;
    pseudo_gate1_ = c.pseudo_gate_prob > 0.0 ? chi2_quantile(1, c.pseudo_gate_prob) : 0.0;
    // Zero-velocity/zero-rotation updates are gated always: the detector can be late when the car starts off.
    stat_gate3_ = chi2_quantile(3, 0.9999);
    toff_ = TimeOffsetEstimator(time_offset_options(c));
    offset_ = c.gnss_time_offset;
    kin_keep_s_ = std::max({c.gnss_max_lag, c.gnss_time_offset_max, c.speed_max_lag, 0.0}) + 0.5;
    speed_gate_ = c.speed_gate_prob > 0.0 ? chi2_quantile(1, c.speed_gate_prob) : 0.0;
    SpeedScaleOptions so;
    so.prior_sd = c.speed_scale_sd;
    speed_scale_ = SpeedScaleEstimator(so);
    P_lk_ = Eigen::Vector2d(c.lever_arm_sd0 * c.lever_arm_sd0, c.side_slip_sd0 * c.side_slip_sd0).asDiagonal();
  }

  void push_imu(const ImuSample& s) {
    ++sum_.imu_samples;
    if (!std::isfinite(sum_.first_imu_time)) sum_.first_imu_time = s.time;
    if (have_last_ && !(s.time > last_.time)) {
      ++sum_.imu_nonincreasing;
      return;
    }
    sum_.last_imu_time = s.time;
    if (cfg_.gnss_estimate_time_offset) {
      // Not while the phone is handled: its rotation is not the car's turn (seen: estimates jumping between -0.5
      // and 1.8 s after an event on a drive with fixes on time, and the offset in use ending at -0.48 s).
      if (handling_) {
        toff_interrupted_ = true;
      } else {
        if (toff_interrupted_) toff_.interrupt();
        toff_interrupted_ = false;
        toff_.add_imu(s);
        update_time_offset();
      }
    }
    epoch_.gnss_update = false;
    epoch_.imu_gap = false;
    if (!initialized_) {
      level_track(s);
      last_ = s;
      have_last_ = true;
      // A fix may be waiting for this epoch; speed samples before initialization are not used.
      process_pending(s.time);
      take_speed(s.time);
      epoch_.time = s.time;
      if (!initialized_) {
        derive_pending_ = false;
        epoch_.status = NavStatus::Uninitialized;
        emit();
        return;
      }
      finish_epoch();
      return;
    }
    const double dt = s.time - last_.time;
    update_stationary(s);
    count_stationary(dt);
    for (std::size_t j = 0; j < hyps_.size(); ++j) kin_v0_[j] = hyps_[j].f.x.nav.v_ts_t;
    if (dt > cfg_.max_imu_gap_s) {
      ++sum_.imu_gaps;
      for (auto& h : hyps_)
        if (h.active) bridge_gap(h.f, dt);
      epoch_.imu_gap = true;
    } else if (stationary_) {
      for (auto& h : hyps_)
        if (h.active) hold_propagate(h.f, dt);
      if (bank_running_) bank_paused_ += dt;  // a standstill tells the bank nothing: its time-out counts driving
    } else {
      ImuSample s1 = s;
      if (cfg_.imu_zoh) {  // sample k held over the interval: both ends take the earlier sample's values
        s1.f_is_s = last_.f_is_s;
        s1.omega_is_s = last_.omega_is_s;
      }
      for (auto& h : hyps_)
        if (h.active) {
          const Vec3 v0 = h.f.x.nav.v_ts_t;
          h.f.propagate(last_, s1, pn_, qc_);
          h.a_ts_t = (h.f.x.nav.v_ts_t - v0) / dt;
        }
    }
    for (std::size_t j = 0; j < hyps_.size(); ++j)
      if (hyps_[j].active) record_kin(hyps_[j], s.time, dt, kin_v0_[j]);
    last_ = s;
    ++epochs_since_renorm_;
    if (epochs_since_renorm_ >= cfg_.renormalize_every) {
      for (auto& h : hyps_) h.f.renormalize();
      epochs_since_renorm_ = 0;
    }
    process_pending(s.time);
    if constexpr (L::has_mount) update_handling(s, dt);
    if constexpr (L::has_mount) apply_speed(s);
    else take_speed(s.time);  // the model needs the mount: the standard filter has none
    // Pseudo-observations: none of the vehicle's while the phone is handled; zero velocity and rotation while the
    // car stands still.
    if (s.time - last_pseudo_time_ >= 1.0 / cfg_.pseudo_rate_hz - 1e-6) {
      const Vec3& gyro = s.omega_is_s;
      const double dtp = std::min(s.time - last_pseudo_time_, 1.0);
      last_pseudo_time_ = s.time;
      if (stationary_) {
        for (auto& h : hyps_) {
          if (!h.active) continue;
          h.f.apply(models::zero_velocity(h.f.x, cfg_.zupt_sd), stat_gate3_, Model::Zupt);
          h.f.apply(models::zero_rotation(h.f.x, s.omega_is_s, cfg_.zaru_sd), stat_gate3_, Model::Zaru);
        }
      }
      if constexpr (L::has_mount) {
        if (!handling_) {
          const double kn = std::sqrt(std::max(1.0, 2.0 * cfg_.nhc_corr_time / dtp));
          const double kr = std::sqrt(std::max(1.0, 2.0 * cfg_.roll_corr_time / dtp));
          for (std::size_t j = 0; j < hyps_.size(); ++j)
            if (hyps_[j].active)
              apply_pseudo(hyps_[j].f, gyro, cfg_.nhc_sd * kn, cfg_.roll_sd * kr,
                           !bank_running_ && static_cast<int>(j) == best_ ? s.time : kNaN);
        }
      }
    }
    epoch_.time = s.time;
    epoch_.stationary = stationary_;
    if (stationary_) ++sum_.stationary_epochs;
    finish_epoch();
  }

  void push_speed(double time, double speed) {
    ++sum_.speed_samples;
    if (!cfg_.speed_enabled) return;
    const double tau = time - cfg_.speed_time_offset;  // the time the sample describes
    if (!std::isfinite(tau) || !std::isfinite(speed) || (have_last_ && last_.time - tau > cfg_.speed_max_lag)) {
      ++sum_.speed_dropped;
      return;
    }
    speed_pending_.push_back({tau, speed});
    // The recent samples, for the scale estimate at the GNSS fixes (feed_speed_scale).
    speed_hist_.push_back({tau, speed});
    while (speed_hist_.size() > 2 && speed_hist_[1].tau < tau - kSpeedHistS) speed_hist_.pop_front();
    if (!scale_fixes_.empty()) drain_speed_scale();
  }

  void push_gnss(const GnssFix& fx) {
    ++sum_.gnss_fixes;
    // The offset is estimated from the fixes' courses; a configuration that does not trust them (gnss.use_course
    // false) does not estimate it either.
    const bool course_used = cfg_.use_gnss_course && fx.has_speed() && fx.has_course();
    if (cfg_.gnss_estimate_time_offset && !handling_ && course_used) toff_.add_fix(fx);
    fix_has_course_ = fix_has_course_ || course_used;
    if (!std::isfinite(sum_.first_gnss_time)) sum_.first_gnss_time = fx.time;
    sum_.last_gnss_time = fx.time;
    if (have_last_ && fx.time <= last_.time) {
      if (last_.time - fx.time > cfg_.gnss_max_lag) {
        ++sum_.gnss_late_dropped;
        return;
      }
      pending_.push_back(fx);
      process_pending(last_.time);
      if (initialized_) finish_epoch(/*emit=*/false);
      return;
    }
    pending_.push_back(fx);
  }

  const NavEpoch& current() const {
    derive_now();
    return epoch_;
  }
  bool initialized() const { return initialized_; }
  double time_offset() const { return offset_; }
  /// The offset found ahead of the filter (merge_trip's look-ahead over the trip's first minutes): used from the
  /// first fix, by the rule update_time_offset applies to the online estimate, its SD the consider terms' until the
  /// online estimate is ready. Before any IMU sample.
  void seed_time_offset(double est, double sd) {
    if (!std::isfinite(est) || !(sd > 0.0) || have_last_) return;
    est = std::clamp(est, cfg_.gnss_time_offset_min, cfg_.gnss_time_offset_max);
    const double change = std::abs(est - cfg_.gnss_time_offset);
    seed_sd_ = sd;
    sum_.time_offset_seed = est;
    sum_.time_offset_seed_sd = sd;
    if (change > 3.0 * sd && change > cfg_.gnss_time_offset_min_change) offset_ = est;
  }
  double handling_onset() const { return handling_ ? onset_ : kNaN; }  // handling_: aligned filter only
  NavSummary summary() const {
    NavSummary s = sum_;
    if (best_ >= 0) s.counters = hyps_[best_].f.counters;
    s.bank = bank_;
    s.time_offset = offset_;
    s.time_offset_estimate = toff_.estimate();
    s.time_offset_sd = toff_.ready() ? toff_.sd() : kNaN;
    s.time_offset_estimated = toff_.ready();
    s.time_offset_pairs = toff_.pairs();
    if (cfg_.speed_estimate_scale && s.speed_samples > 0 && L::has_mount) {
      s.speed_scale = speed_scale_.scale();
      s.speed_scale_sd = speed_scale_.sd();
      s.speed_scale_fixes = speed_scale_.used();
    }
    if (best_ >= 0) s.lever_arm_b = hyps_[best_].f.x.l_b;
    s.lever_arm_x_sd = cfg_.estimate_lever_arm ? std::sqrt(P_lk_(0, 0)) : 0.0;
    s.side_slip = slip_k_;
    s.side_slip_sd = cfg_.estimate_lever_arm ? std::sqrt(P_lk_(1, 1)) : 0.0;
    if (bank_running_ && s.bank.final_weights.empty()) s.bank.final_weights = weights_;  // never settled: now's
    return s;
  }
  std::vector<double> covariance() const {
    std::vector<double> v;
    if (best_ < 0) return v;
    v.resize(N * N);
    const MatN P = hyps_[best_].f.current_P();
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) v[i * N + j] = P(i, j);
    return v;
  }
  void on_epoch(std::function<void(const NavEpoch&)> cb, NavEpochSelect sel) {
    cb_ = std::move(cb);
    sel_ = sel;
    rows_ = RowSchedule(sel.period_s);
  }
  void set_recorder(StepRecorder<N>* r) {
    recorder_ = r;
    if (!r)
      for (auto& h : hyps_) h.f.recorder = nullptr;
  }

 private:
  // ---------- initialization ----------
  void level_track(const ImuSample& s) {
    window_.push_back(s);
    while (!window_.empty() && window_.front().time < s.time - cfg_.level_window_s) window_.pop_front();
    if (have_level_ && have_last_) {
      // Carry the rotation since the levelling window (phones can be turned before the drive starts).
      const double dt = s.time - last_.time;
      if (dt > 0.0 && dt <= cfg_.max_imu_gap_s) dC_since_level_ = dC_since_level_ * Exp(0.5 * (last_.omega_is_s + s.omega_is_s) * dt);
    }
    if (window_.size() < 2 || window_.back().time - window_.front().time < 0.9 * cfg_.level_window_s) return;
    double wmax = 0.0;
    Vec3 fsum = Vec3::Zero();
    for (const auto& w : window_) {
      wmax = std::max(wmax, w.omega_is_s.norm());
      fsum += w.f_is_s;
    }
    if (wmax < cfg_.level_max_rate) {
      level_f_ = fsum / static_cast<double>(window_.size());
      level_time_ = s.time;
      have_level_ = true;
      level_quiet_ = true;
      dC_since_level_.setIdentity();
    }
  }

  // The mean specific force over the trailing IMU window (window_ must not be empty).
  Vec3 window_mean_f() const {
    Vec3 fsum = Vec3::Zero();
    for (const auto& w : window_) fsum += w.f_is_s;
    return fsum / static_cast<double>(window_.size());
  }

  static Mat3 leveled_attitude(const Vec3& f) {
    // f_is_s ~ -C_s_t g_t = -g * (row 3 of C_t_s)^T  (at rest or unaccelerated)
    const double roll = std::atan2(-f.y(), -f.z());
    const double pitch = std::atan2(f.x(), std::hypot(f.y(), f.z()));
    return dcm_from_euler(roll, pitch, 0.0);
  }

  // A fix's horizontal position 1-sigma as the position update uses it: its h_acc (scaled) when given and positive,
  // else gnss.pos_sd_h_m.
  double pos_sd_h(const GnssFix& fx) const {
    return cfg_.gnss_use_accuracy && std::isfinite(fx.h_acc) && fx.h_acc > 0 ? fx.h_acc * cfg_.gnss_acc_scale
                                                                              : cfg_.gnss_pos_sd_h;
  }

  // The first velocity for a fix without speed or course: the chord from an earlier position fix 0.9 s to
  // init.position_baseline_s before it (the longest such baseline). Its horizontal speed and course, with 1-sigma
  // from the two fixes' position noise (sqrt(2) sd / dt, over the speed for the course) and, for the course, the
  // heading change over half the baseline (the chord's direction is the heading at its middle), from the gyro's
  // rate about the levelled vertical, and for the speed the acceleration over half the baseline. False when there
  // is no such fix or the chord is within the noise.
  bool velocity_from_positions(const GnssFix& fx, double& speed, double& course, double& vel_sd,
                               double& course_sd) const {
    if (!(cfg_.init_position_baseline_s > 0.0)) return false;
    constexpr double kMinBaseline = 0.9;  // s: shorter chords are mostly the fixes' noise
    const GnssFix* old = nullptr;
    for (const GnssFix& p : init_fixes_) {
      const double dt = fx.time - p.time;
      if (dt >= kMinBaseline && dt <= cfg_.init_position_baseline_s + 1e-9) {
        old = &p;
        break;  // oldest first: the longest baseline
      }
    }
    // Sparser fixes (init.sparse_baseline_s): the newest earlier one, i.e. the shortest baseline there is.
    const bool sparse = !old;
    for (auto it = init_fixes_.rbegin(); !old && it != init_fixes_.rend(); ++it) {
      const double dt = fx.time - it->time;
      if (dt >= kMinBaseline && dt <= cfg_.init_sparse_baseline_s + 1e-9) old = &*it;
    }
    if (!old) return false;
    const double dt = fx.time - old->time;
    const Vec3 d = earth::ned_exact({old->lat, old->lon, old->alt}, {fx.lat, fx.lon, fx.alt});
    const double vn = d.x() / dt, ve = d.y() / dt;
    speed = std::hypot(vn, ve);
    course = std::atan2(ve, vn);
    const double sp = std::hypot(pos_sd_h(fx), pos_sd_h(*old)) / dt;  // SD of each horizontal chord velocity component
    // A chord velocity within 5 sigma of the noise is no course: a car standing still with 2.6 m fixes 1 s apart
    // shows 3-4 m/s (seen: initialized at rest with the course 150 deg off, then settled driving backwards). At
    // 3 sigma (exceeded with probability exp(-4.5) = 1 % per try, 2 dof) one of 8 drives standing still for
    // seconds still started that way; at 5 sigma exp(-12.5) = 4e-6.
    if (speed < 5.0 * sp) return false;
    double rate = 0.0, acc_h = 0.0;  // mean |rate about the vertical|, horizontal acceleration (trailing window)
    if (!window_.empty()) {
      const Vec3 f = window_mean_f();
      const Vec3 up = -f.normalized();  // specific force points up
      for (const auto& w : window_) rate += std::abs(w.omega_is_s.dot(up));
      rate /= static_cast<double>(window_.size());
      // |f|^2 = g^2 + |a_h|^2 on a level road: the acceleration the chord's mean velocity (at its middle) misses.
      const double g = earth::gravity_t(fx.lat, fx.alt).z();
      acc_h = std::sqrt(std::max(0.0, f.squaredNorm() - g * g));
    }
    // The chord is the velocity at its middle: a speed change (acceleration) and a heading change (turn rate) over
    // half the baseline are added to the noise (seen: a car speeding up from rest initialized 4 m/s slow, a 3.3
    // sigma error at the noise-only SD, and the bank settled on a mount 43 deg off).
    // A sparse chord (init.sparse_baseline_s) only while driving steadily: over 5 s a car speeding up at 1.5 m/s^2
    // left the chord 7 m/s slow; with fixes that far apart the filter does not recover from such a start.
    if (sparse && (0.5 * acc_h * dt > 1.0 || 0.5 * rate * dt > 5.0 * kDeg)) return false;
    vel_sd = std::max(cfg_.init_vel_sd, std::hypot(sp, 0.5 * acc_h * dt));
    course_sd = std::hypot(cfg_.init_course_sd, std::hypot(sp / std::max(speed, 1e-3), 0.5 * rate * dt));
    return true;
  }

  bool try_initialize(const GnssFix& fx, double t_now) {
    if (!fx.has_position()) return false;
    double speed = fx.speed, course = fx.course, vel_sd = cfg_.init_vel_sd, course_sd = cfg_.init_course_sd;
    const bool from_positions = !fx.has_speed() || !fx.has_course();
    if (from_positions) {
      // A fix whose own speed says the car is too slow does not initialize from positions either. Every fix is
      // remembered (the last baseline's worth) for the ones after it to pair with.
      const bool ok = !(fx.has_speed() && fx.speed < cfg_.init_min_speed) &&
                      velocity_from_positions(fx, speed, course, vel_sd, course_sd);
      init_fixes_.push_back(fx);
      const double keep = std::max(cfg_.init_position_baseline_s, cfg_.init_sparse_baseline_s);
      while (!init_fixes_.empty() && fx.time - init_fixes_.front().time > keep + 1e-9) init_fixes_.pop_front();
      if (!ok) return false;
    }
    if (speed < cfg_.init_min_speed) return false;
    Mat3 C_level;
    double level_sd = cfg_.init_phone_level_sd;
    if (have_level_ && t_now - level_time_ <= cfg_.level_max_age_s + 1e-9) {
      C_level = leveled_attitude(level_f_) * dC_since_level_;
      sum_.level_from_quiet_window = level_quiet_;
    } else {
      // No quiet window recently: level from the trailing window anyway, with a wider prior.
      if (window_.size() < 2) return false;
      C_level = leveled_attitude(window_mean_f());
      level_sd = std::max(level_sd, 15.0 * kDeg);
      sum_.level_from_quiet_window = false;
    }
    const Mat3 C_t_b = Rz(course);
    int K = (L::has_mount || cfg_.bank_size > 0) ? std::max(1, cfg_.bank_size) : 1;
    // Sparse fixes: a hypothesis half a spacing off drifts sideways between fixes for as long as they are apart
    // (NHC along the wrong axis), so the spacing shrinks with the fix interval beyond kSparseFixInterval. Seen at
    // 0.1 Hz: with 8 hypotheses (22.5 deg from the truth at worst, 10 s between fixes) the bank's winner ran
    // 607 m RMS off (seed 10); with 16, 3.2 m. At 1 Hz and 0.2 Hz K is unchanged.
    if (K > 1) {
      const double T = median_fix_interval();
      if (T > 1.25 * kSparseFixInterval) K = std::min(4 * K, static_cast<int>(std::ceil(K * T / kSparseFixInterval)));
    }
    const double spacing = 2.0 * kPi / K;
    const double yaw_sd = K > 1 ? 0.433 * spacing : 3.0 * kDeg;
    const double lag = t_now - (fx.time - offset_);  // the fix describes the car at its stamp minus the offset
    // A fix describing the car a time offset ago: its speed and course moved to now by the rates between it and the
    // previous fix, their SDs widened by half of that change (seen: a car speeding up at 3 m/s^2 initialized from a
    // fix 1 s old started 3 m/s slow, six SDs, and the filter gated out every fix after it).
    // With the offset not yet known (offset_sd), the SDs are widened by the rates times its SD.
    if (!from_positions && have_init_prev_fix_ && fx.time > init_prev_fix_.time &&
        fx.time - init_prev_fix_.time <= 3.0) {
      const double dtf = fx.time - init_prev_fix_.time;
      const double rs = (fx.speed - init_prev_fix_.speed) / dtf, rc = wrap_pi(fx.course - init_prev_fix_.course) / dtf;
      if (offset_ != 0.0 && lag > 0.0) {
        speed = std::max(0.0, speed + rs * lag);
        course = wrap_pi(course + rc * lag);
        vel_sd = std::hypot(vel_sd, 0.5 * rs * lag);
        course_sd = std::hypot(course_sd, 0.5 * rc * lag);
      }
      const double sd_d = offset_sd();
      if (sd_d > 0.0) {
        vel_sd = std::hypot(vel_sd, rs * sd_d);
        course_sd = std::hypot(course_sd, rc * sd_d);
      }
    }
    hyps_.clear();
    for (int j = 0; j < K; ++j) {
      if (cfg_.bank_force_hypothesis >= 0 && j != cfg_.bank_force_hypothesis) continue;
      Hypothesis<L> h;
      h.initial_yaw = wrap_pi(j * spacing);
      Nominal& x = h.f.x;
      x.nav.lat = fx.lat;
      x.nav.lon = fx.lon;
      x.nav.h = fx.alt;
      x.nav.v_ts_t = Vec3(speed * std::cos(course), speed * std::sin(course), 0.0);
      // move the fix to the current epoch along the velocity
      if (lag > 0.0) {
        const earth::Radii R = earth::radii(x.nav.lat);
        x.nav.lat += x.nav.v_ts_t.x() * lag / (R.R_N + x.nav.h);
        x.nav.lon += x.nav.v_ts_t.y() * lag / ((R.R_E + x.nav.h) * std::cos(x.nav.lat));
      }
      x.nav.C_t_s = Rz(h.initial_yaw) * C_level;
      x.C_b_s = C_t_b.transpose() * x.nav.C_t_s;
      x.l_b = cfg_.lever_arm_b;
      MatN P = MatN::Zero();
      const double ps = std::isfinite(fx.h_acc) && cfg_.gnss_use_accuracy ? fx.h_acc * cfg_.gnss_acc_scale : cfg_.init_pos_sd;
      const double pv = std::isfinite(fx.v_acc) && cfg_.gnss_use_accuracy ? fx.v_acc * cfg_.gnss_acc_scale : std::max(cfg_.init_pos_sd, cfg_.gnss_pos_sd_v);
      P.template block<3, 3>(L::R, L::R).diagonal() << ps * ps, ps * ps, pv * pv;
      P.template block<3, 3>(L::V, L::V).diagonal().setConstant(vel_sd * vel_sd);
      // Independent phone-attitude and vehicle-attitude errors; the mount error follows from the chain
      // dpsi_tb = dpsi_ts + C_t_s dpsi_sb  =>  dpsi_sb = C_s_t (dpsi_tb - dpsi_ts).
      Mat3 Pts = Mat3::Zero();
      Pts.diagonal() << level_sd * level_sd, level_sd * level_sd, yaw_sd * yaw_sd;
      P.template block<3, 3>(L::PSI, L::PSI) = Pts;
      if constexpr (L::has_mount) {
        Mat3 Ptb = Mat3::Zero();
        const double vl = cfg_.init_vehicle_level_sd, cs = course_sd;
        Ptb.diagonal() << vl * vl, vl * vl, cs * cs;
        const Mat3 Cst = x.nav.C_t_s.transpose();
        P.template block<3, 3>(L::MNT, L::MNT) = Cst * (Ptb + Pts) * Cst.transpose();
        P.template block<3, 3>(L::MNT, L::PSI) = -Cst * Pts;
        P.template block<3, 3>(L::PSI, L::MNT) = (-Cst * Pts).transpose();
      }
      P.template block<3, 3>(L::BA, L::BA).diagonal().setConstant(cfg_.acc_bias_sd0 * cfg_.acc_bias_sd0);
      P.template block<3, 3>(L::BG, L::BG).diagonal().setConstant(cfg_.gyro_bias_sd0 * cfg_.gyro_bias_sd0);
      // Exactly symmetric from the start (the products above, C_s_t (P_tb + P_ts) C_t_s, are so only to rounding).
      h.f.set_covariance(P);
      h.f.cov_period = cfg_.cov_rate_hz > 0.0 ? 1.0 / cfg_.cov_rate_hz : 0.0;
      hyps_.push_back(std::move(h));
    }
    if (hyps_.empty()) throw ConfigError("bank.force_hypothesis is not below bank.hypotheses");
    weights_.assign(hyps_.size(), 1.0 / hyps_.size());
    kin_v0_.assign(hyps_.size(), Vec3::Zero());
    best_ = 0;
    initialized_ = true;
    sum_.initialized = true;
    sum_.init_time = t_now;
    sum_.init_from_positions = from_positions;
    bank_.ran = hyps_.size() > 1;
    bank_.size = K;
    bank_.start_time = t_now;
    bank_fixes_ = 0;
    bank_running_ = hyps_.size() > 1;
    if (!bank_running_) {
      finish_bank(0, false, t_now);
      if (cfg_.bank_force_hypothesis >= 0) winner_index_ = cfg_.bank_force_hypothesis;
    }
    last_pseudo_time_ = t_now;
    return true;
  }

  /// The median interval of the fixes before initialization (the last kFixTimesKept), 0 when fewer than two.
  double median_fix_interval() const {
    std::vector<double> d;
    for (std::size_t i = 1; i < pre_fix_times_.size(); ++i) d.push_back(pre_fix_times_[i] - pre_fix_times_[i - 1]);
    if (d.empty()) return 0.0;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  }

  // ---------- GNSS ----------
  void process_pending(double t_now) {
    // A fix waits until the IMU reaches the time it describes, its stamp minus the offset (offset < 0: early).
    while (!pending_.empty() && pending_.front().time - offset_ <= t_now + 1e-9) {
      GnssFix fx = pending_.front();
      pending_.pop_front();
      if (fx.has_speed()) {
        last_fix_speed_ = fx.speed;
        last_fix_speed_time_ = fx.time;
      }
      // A fused location holds its speed and course between their updates (seen 1-2.5 s on phones): a fix repeating
      // the previous fix's speed and course bit for bit measures them no more; applied again, a stale course pulls
      // the velocity off the car's axis in every turn (the handling detector's forward test then fired on
      // simulated drives with 2 s holds, and each false event lost the alignment). Its position is still used. Before
      // initialization too: a held speed taken as fresh by the first update after it, 2.5 m/s behind a car speeding
      // up, was gated out with the fresh ones after it, and the heading lost on a simulated drive.
      const bool sc = fx.has_speed() && fx.has_course();
      const bool held = sc && have_sc_prev_ && fx.speed == sc_prev_speed_ && fx.course == sc_prev_course_;
      if (sc) {
        sc_prev_speed_ = fx.speed;
        sc_prev_course_ = fx.course;
        have_sc_prev_ = true;
      }
      if (held) {
        ++sum_.gnss_held_speed_course;
        fx.speed = kNaN;
        fx.course = kNaN;
      }
      if (!initialized_) {
        pre_fix_times_.push_back(fx.time);
        while (pre_fix_times_.size() > kFixTimesKept) pre_fix_times_.pop_front();
        if (!try_initialize(fx, t_now)) ++sum_.gnss_before_init;
        if (fx.has_speed() && fx.has_course()) {
          init_prev_fix_ = fx;
          have_init_prev_fix_ = true;
        }
        continue;
      }
      for (auto& h : hyps_)
        if (h.active) apply_gnss(h, fx, t_now);
      if constexpr (L::has_mount) feed_speed_scale(fx);
      if constexpr (L::has_mount)
        if (cfg_.handling_enabled && !bank_running_ && fx.has_course() && fx.has_speed())
          rel_yaw_.add_course(t_now, fx.course, fx.speed);
      if (fx.has_position()) last_pos_fix_time_ = fx.time;
      if (bank_running_) ++bank_fixes_;
      epoch_.gnss_update = true;
    }
  }

  void apply_gnss(Hypothesis<L>& hy, const GnssFix& fx, double t_now) {
    Filter<L>& f = hy.f;
    // A late fix (lag > 0: delivered late, or describing the car the time offset before its stamp) is applied at
    // the current epoch, moved to it: the position by the displacement since the time it describes, the speed and
    // course by the change of the horizontal velocity (v(t_fix) = v - dV). Within the last IMU interval the
    // displacement is v lag and dV = a lag (a of that interval); further back both come from the propagation's
    // history (Hypothesis::kin), so that a second-long offset in a turn follows the arc. Without the speed/course
    // shift a 0.35 s delay doubled the position RMS in turns.
    const double lag = t_now - (fx.time - offset_);  // >= 0
    const double sd_d = offset_sd();  // the offset's uncertainty: the consider terms of position, speed and course
    Vec3 dD = f.x.nav.v_ts_t * lag, dV = hy.a_ts_t * lag;
    if (hy.kin.size() >= 2 && lag > t_now - hy.kin[hy.kin.size() - 2].t) hy.motion_since(t_now - lag, dD, dV);
    // At a standstill the fixes' errors are strongly correlated in time (the filter models them white), and through
    // the position-heading correlation built while driving they would walk the unobservable heading: the position
    // is held instead (the zero-velocity updates keep it) and the fixes are used again once the car moves.
    if (fx.has_position() && !(stationary_ && stationary_time_ > cfg_.stat_hold_pos_after_s)) {
      double lat = fx.lat, lon = fx.lon, alt = fx.alt;
      if (lag != 0.0) {
        const earth::Radii R = earth::radii(lat);
        lat += dD.x() / (R.R_N + alt);
        lon += dD.y() / ((R.R_E + alt) * std::cos(lat));
        alt -= dD.z();
      }
      const bool acc = cfg_.gnss_use_accuracy;
      const double sh = pos_sd_h(fx);
      const double sv = acc && std::isfinite(fx.v_acc) && fx.v_acc > 0 ? fx.v_acc * cfg_.gnss_acc_scale : cfg_.gnss_pos_sd_v;
      auto m = models::gnss_position(f.x, lat, lon, alt, sh, sv);
      // The offset's uncertainty SD_d moves the fix along the track: d p_fix / d d = -v, a rank-1 consider term
      // v v^T SD_d^2 (NED). Cross-track the fix keeps its accuracy (what holds the heading); along-track a fix of a
      // car 1-2 s late, the offset not yet estimated, is not 20-40 m "wrong" (seen: positions and courses gated
      // out from the first minute, the heading lost for the whole drive, on simulated drives 1.7 s late).
      if (sd_d > 0.0 && m.valid) m.R += (sd_d * sd_d) * (f.x.nav.v_ts_t * f.x.nav.v_ts_t.transpose());
      ModelCounter& c = f.counters[static_cast<int>(Model::Position)];
      // Time-correlated fix errors (gnss.pos_corr_time_s = tau > 0): fixes dt apart carry the information of
      // white ones 2 tau apart (a first-order Gauss-Markov error has the spectral density 2 sd^2 tau at zero
      // frequency), so each update uses R sd^2 * 2 tau/dt (at least sd^2). Taken as white, fixes averaging a slowly
      // wandering error made the position SD 3-6 times too small on simulated drives. The outlier gate still
      // tests the fix against its own sd: a multipath jump is judged by the per-fix error, not the averaged one.
      double inflate = 1.0;
      if (cfg_.gnss_pos_corr_time > 0.0 && std::isfinite(last_pos_fix_time_) && fx.time > last_pos_fix_time_)
        inflate = std::max(1.0, 2.0 * cfg_.gnss_pos_corr_time / (fx.time - last_pos_fix_time_));
      bool gated_out = false;
      if (inflate > 1.0 && m.valid) {
        f.flush_predict();
        gated_out = gnss_gate_ > 0.0 && !(evaluate(f, m).nis <= gnss_gate_);
        m.R *= inflate;
      }
      if (cfg_.gnss_reaccept_after > 0 && c.rejected_run >= cfg_.gnss_reaccept_after && m.valid) {
        // No lock-out (config.hpp gnss_reaccept_after): widen the position covariance by the residual, then
        // apply this fix ungated.
        f.flush_predict();
        f.inflate_diagonal_sq(L::R, m.r);
        if (f.apply(m, 0.0, Model::Position).applied) ++c.reaccepted;
      } else if (gated_out) {
        // Not applied; counted like an update the filter gated out, with the NIS and likelihood under the noise it
        // uses (a gated-out fix still scores the yaw hypotheses, as ErrorStateEkf::update reports it).
        f.count(evaluate(f, m), Model::Position);
      } else {
        f.apply(m, inflate > 1.0 ? 0.0 : gnss_gate_, Model::Position);
      }
    }
    const double ss = cfg_.gnss_use_accuracy && std::isfinite(fx.speed_acc) && fx.speed_acc > 0
                          ? fx.speed_acc * cfg_.gnss_acc_scale
                          : cfg_.gnss_speed_sd;
    double speed = fx.speed, course = fx.course;
    if (lag > 0.0 && fx.has_speed()) {
      const Vec3& v = f.x.nav.v_ts_t;
      const Vec3 vf = v - dV;  // the estimated velocity at the time the fix describes
      const double sn = std::hypot(v.x(), v.y()), sf = std::hypot(vf.x(), vf.y());
      speed = std::max(0.0, speed + (sn - sf));
      if (fx.has_course() && sn > 0.1 && sf > 0.1)
        course = wrap_pi(course + wrap_pi(std::atan2(v.y(), v.x()) - std::atan2(vf.y(), vf.x())));
    }
    // The offset's uncertainty sd_d (the prior kOffsetPriorSd until it is estimated) in the speed's and the course's
    // noise, through their derivatives in the offset, d speed / d d = -a_along and d course / d d = -course rate
    // (a consider term: the offset is not an error state). Without it a car speeding up at 3 m/s^2 with fixes
    // 1 s late and the offset not yet known had every speed after initialization gated out (3 m/s residuals) and
    // its velocity ran away (simulated seed 1: 75 deg vehicle yaw RMS).
    double ss_c = ss, crate = 0.0;
    if (sd_d > 0.0) {
      Vec3 dD5 = Vec3::Zero(), dV5 = hy.a_ts_t * 0.5;
      if (hy.kin.size() >= 2) hy.motion_since(t_now - 0.5, dD5, dV5);
      const Eigen::Vector2d vh = f.x.nav.v_ts_t.template head<2>(), ah = 2.0 * dV5.template head<2>();
      const double sp = vh.norm();
      if (sp > 0.5) {
        ss_c = std::hypot(ss, vh.dot(ah) / sp * sd_d);
        crate = (vh.x() * ah.y() - vh.y() * ah.x()) / (sp * sp);
      }
    }
    // At a standstill the measured speed is the norm of noise (biased, direction random): zero velocity instead.
    if (cfg_.use_gnss_speed && fx.has_speed() && !stationary_)
      f.apply(models::gnss_speed(f.x, speed, ss_c), gnss_gate1_, Model::Speed);
    if (cfg_.use_gnss_course && fx.has_course() && fx.has_speed() && fx.speed >= cfg_.gnss_course_min_speed) {
      const double sc = cfg_.gnss_use_accuracy && std::isfinite(fx.course_acc) && fx.course_acc > 0
                            ? fx.course_acc * cfg_.gnss_acc_scale
                            : kNaN;
      auto mc = models::gnss_course(f.x, course, speed, ss, sc, cfg_.gnss_course_min_speed);
      if (sd_d > 0.0) mc.R(0, 0) += crate * crate * sd_d * sd_d;
      f.apply(mc, gnss_gate1_, Model::Course);
    }
  }

  /// The NIS and log-likelihood of a linearized measurement against the filter's P (flushed by the caller), not
  /// applied: S = H P H^T + R over the model's blocks. For a gate on another noise than the update's.
  template <class Lin>
  static UpdateResult evaluate(const Filter<L>& f, const Lin& m) {
    constexpr int M = Lin::kRows, K = 3 * Lin::kBlocks;
    UpdateResult res;
    std::array<int, K> cols{};
    if (!m.valid || !Filter<L>::block_columns(m, cols)) return res;
    Eigen::Matrix<double, K, K> Pc;
    for (int a = 0; a < K; ++a)
      for (int b = 0; b < K; ++b) Pc(a, b) = f.ekf.P(cols[a], cols[b]);
    const Eigen::Matrix<double, M, M> S = m.H * Pc * m.H.transpose() + m.R;
    const Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    if (llt.info() != Eigen::Success) return res;
    res.nis = m.r.dot(llt.solve(m.r));
    if (f.ekf.compute_likelihood) {
      double log_det = 0.0;
      for (int i = 0; i < M; ++i) log_det += 2.0 * std::log(llt.matrixLLT()(i, i));
      res.log_likelihood = -0.5 * (res.nis + log_det + M * 1.8378770664093454836);  // log(2 pi)
    }
    return res;
  }

  /// record_time finite: the single filter after the bank (the lever arm is estimated from it only).
  void apply_pseudo(Filter<L>& f, const Vec3& gyro, double nhc_sd, double roll_sd, double record_time) {
    if (f.x.nav.v_ts_t.norm() >= cfg_.pseudo_min_speed) {
      // NHC and zero roll in one update (sequential processing at one linearization point, one pass over P);
      // the roll violation is correlated in distance, not time: at a standstill every update would repeat the same
      // measurement of the same (nonzero) roll, so none is made.
      if (f.x.l_b.isZero() && !cfg_.estimate_lever_arm) {
        if (!stationary_)
          f.apply_two(models::nhc(f.x, nhc_sd), pseudo_gate2_, Model::Nhc, models::zero_roll(f.x, roll_sd),
                      pseudo_gate1_, Model::Roll);
        else
          f.apply(models::nhc(f.x, nhc_sd), pseudo_gate2_, Model::Nhc);
      } else {
        // The NHC at the rear axle, the phone l_b ahead of it (models::nhc_lever). While the forward component is
        // estimated (the single filter, not while handled), its uncertainty is added to the noise and the update's
        // residual refines it (update_lever_arm).
        auto m = models::nhc_lever_slip(f.x, gyro, slip_k_, nhc_sd);
        const bool est = cfg_.estimate_lever_arm && std::isfinite(record_time);
        Eigen::Matrix2d J = Eigen::Matrix2d::Zero();  // columns: d h / d l_x, d h / d k
        if (cfg_.estimate_lever_arm) {
          J.col(0) = models::nhc_lever_J_lx(f.x, gyro);
          J.col(1) = models::nhc_slip_J_k(f.x, gyro);
          m.R += J * P_lk_ * J.transpose();
        }
        if (est) {
          f.flush_predict();
          update_lever_arm(f, m, J);
        }
        if (!stationary_)
          f.apply_two(m, pseudo_gate2_, Model::Nhc, models::zero_roll(f.x, roll_sd), pseudo_gate1_, Model::Roll);
        else
          f.apply(m, pseudo_gate2_, Model::Nhc);
      }
      return;
    }
    if (!stationary_) f.apply(models::zero_roll(f.x, roll_sd), pseudo_gate1_, Model::Roll);
  }

  // ---------- vehicle speed aiding (models/vehicle_speed.hpp) ----------
  struct SpeedSample {
    double tau, speed;  // the time the sample describes (stamp - speed_aid.time_offset_s), m/s
  };
  /// Removes the samples describing the car up to t_now; the newest of them in y (false: none).
  bool take_speed(double t_now, SpeedSample* y = nullptr) {
    bool have = false;
    while (!speed_pending_.empty() && speed_pending_.front().tau <= t_now + 1e-9) {
      if (y) *y = speed_pending_.front();
      speed_pending_.pop_front();
      have = true;
    }
    return have;
  }

  /// The newest speed sample up to this epoch, at most speed_aid.rate_hz, for each hypothesis; none while the phone
  /// is handled (the mount is unknown) or the car stands still (the zero-velocity update holds) or below
  /// speed_aid.min_speed_mps. A sample describing the car lag = t - tau ago is moved to this epoch by the forward
  /// velocity change the propagation made since (Hypothesis::motion_since).
  void apply_speed(const ImuSample& s) {
    SpeedSample y{};
    if (!take_speed(s.time, &y)) return;
    const double lag = s.time - y.tau;
    if (lag > cfg_.speed_max_lag) {
      ++sum_.speed_dropped;
      return;
    }
    if (handling_ || stationary_ || !(y.speed >= cfg_.speed_min_speed)) return;
    if (s.time - last_speed_time_ < 1.0 / cfg_.speed_rate_hz - 1e-6) return;
    last_speed_time_ = s.time;
    const bool est = cfg_.speed_estimate_scale;
    const double scale_sd = est ? speed_scale_.sd() : cfg_.speed_scale_sd;
    const double y_true = est ? y.speed / (1.0 + speed_scale_.scale()) : y.speed;
    for (auto& h : hyps_) {
      if (!h.active) continue;
      double v = y_true;
      Vec3 dD, dV;
      if (lag > 1e-9 && h.motion_since(y.tau, dD, dV)) {
        const double fwd = (h.f.x.C_b_s * (h.f.x.nav.C_t_s.transpose() * dV)).x();
        const double dir = models::reference_velocity_b(h.f.x, s.omega_is_s).x() >= 0.0 ? 1.0 : -1.0;
        v = std::max(0.0, v + dir * fwd);
      }
      h.f.apply(models::vehicle_speed(h.f.x, s.omega_is_s, v, cfg_.speed_sd, scale_sd), speed_gate_,
                Model::VehicleSpeed);
    }
  }

  /// A GNSS speed for the scale estimate, queued until the wheel samples around the time the fix describes have
  /// arrived (drain_speed_scale). The GNSS speed is horizontal: the vertical velocity of the most likely hypothesis
  /// makes it the 3-D speed the wheels see on a grade.
  void feed_speed_scale(const GnssFix& fx) {
    if (!cfg_.speed_enabled || !cfg_.speed_estimate_scale || !fx.has_speed() || speed_hist_.empty() || best_ < 0)
      return;
    const double v_d = hyps_[best_].f.x.nav.v_ts_t.z();
    double sd_g = cfg_.gnss_speed_sd;
    if (cfg_.gnss_use_accuracy && std::isfinite(fx.speed_acc) && fx.speed_acc > 0.0)
      sd_g = fx.speed_acc * cfg_.gnss_acc_scale;
    scale_fixes_.push_back({fx.time - offset_, std::sqrt(fx.speed * fx.speed + v_d * v_d), sd_g});
    if (scale_fixes_.size() > 32) scale_fixes_.pop_front();
    drain_speed_scale();
  }

  /// The queued GNSS speeds against the wheel speed interpolated at their times (samples at most 0.25 s apart
  /// around it); a fix the history no longer brackets is dropped.
  void drain_speed_scale() {
    while (!scale_fixes_.empty() && !speed_hist_.empty() && speed_hist_.back().tau >= scale_fixes_.front().tau) {
      const ScaleFix f = scale_fixes_.front();
      scale_fixes_.pop_front();
      std::size_t i = 1;
      while (i < speed_hist_.size() && speed_hist_[i].tau < f.tau) ++i;
      if (i >= speed_hist_.size() || speed_hist_[i - 1].tau > f.tau) continue;
      const SpeedSample& a = speed_hist_[i - 1];
      const SpeedSample& b = speed_hist_[i];
      if (b.tau - a.tau > 0.25) continue;
      const double w = b.tau > a.tau ? (f.tau - a.tau) / (b.tau - a.tau) : 0.0;
      speed_scale_.add(f.tau, a.speed + w * (b.speed - a.speed), f.speed, cfg_.speed_sd, f.sd);
    }
  }

  // ---------- GNSS time offset, lever arm ----------
  /// The offset in use follows the estimate once it is known (TimeOffsetEstimator::ready) and differs from the
  /// configured value by more than 3 SD and gnss.time_offset_min_change_s; once applied it follows the estimate in
  /// steps of at least max(SD / 2, 0.02 s) and returns to the configured value only when the estimate comes within
  /// half of min_change of it. The hysteresis matters: on the RTK drive the estimate hovers about 0.13 s with an
  /// optimistic SD of 0.01-0.02 s, and a single threshold switched the offset on and off 28 times, each switch
  /// moving every filter's position by v * 0.15 s (0.93 m RMS against the reference, 0.15 m without).
  void update_time_offset() {
    if (!toff_.ready()) return;
    const double est = std::clamp(toff_.estimate(), cfg_.gnss_time_offset_min, cfg_.gnss_time_offset_max);
    const double sd = toff_.sd();
    const double change = std::abs(est - cfg_.gnss_time_offset);
    const bool applied = offset_ != cfg_.gnss_time_offset;
    const bool significant = change > 3.0 * sd && change > cfg_.gnss_time_offset_min_change;
    const bool keep = applied && change > 0.5 * cfg_.gnss_time_offset_min_change;
    const double target = significant || keep ? est : cfg_.gnss_time_offset;
    const double delta = target - offset_;
    const bool revert = applied && target == cfg_.gnss_time_offset;  // always taken, however small
    if (!revert && !(std::abs(delta) > std::max(0.5 * sd, 0.02))) return;
    offset_ = target;
    for (auto& h : hyps_) {
      if (!h.active) continue;
      Filter<L>& f = h.f;
      f.flush_predict();
      // The filter followed fixes taken as delta later than they were: its position is that of about delta ago.
      // It is moved on by what the propagation did over delta (the history; else v delta), and the position and
      // velocity covariance widened by half of the move and of the velocity change over delta.
      Vec3 dD = f.x.nav.v_ts_t * delta, dV = h.a_ts_t * delta;
      if (delta > 0.0) h.motion_since(h.kin.empty() ? 0.0 : h.kin.back().t - delta, dD, dV);
      // Only the position is moved: the velocity, held to the IMU between fixes, is not simply that of delta ago.
      VecN dx = VecN::Zero();
      dx.template segment<3>(L::R) = dD;
      f.retract(dx);
      f.inflate_diagonal_sq(L::R, 0.5 * dD);
      f.inflate_diagonal_sq(L::V, 0.5 * dV);
    }
  }

  /// The SD of the offset in use: 0 with estimation off (the configured value is taken as exact), the estimate's
  /// once known, else the prior kOffsetPriorSd.
  double offset_sd() const {
    if (!cfg_.gnss_estimate_time_offset) return 0.0;
    // Fixes without speed and course (position-only logs): the estimator has nothing to work with and will never
    // know the offset; the prior would discount every position along the track for the whole trip.
    if (!fix_has_course_) return 0.0;
    // Once estimated, its SD (an estimate below gnss.time_offset_min_change_s is judged on time, not off by it: on
    // the RTK drive the 0.13 s it finds is the course's lag behind positions on time, and counting it discounted
    // the positions along the track, 0.58 m RMS against the RTK positions instead of 0.15 m).
    if (toff_.ready()) return toff_.sd();
    // Fixes too sparse for the estimator's course pairs (0.2 Hz): it will never know the offset, and the prior
    // would discount every speed and course in a manoeuvre (seen: 32 of 107 positions gated out at 0.2 Hz).
    if (std::isfinite(seed_sd_)) return seed_sd_;  // found ahead (seed_time_offset)
    return median_fix_interval() > 3.0 ? 0.0 : kOffsetPriorSd;
  }

  /// Appends the propagation since the previous epoch (velocity v0 before it) to the hypothesis' history.
  void record_kin(Hypothesis<L>& h, double t, double dt, const Vec3& v0) {
    const Vec3& v1 = h.f.x.nav.v_ts_t;
    typename Hypothesis<L>::Kin k{t, Vec3::Zero(), Vec3::Zero()};
    if (!h.kin.empty()) {
      k.D = h.kin.back().D + 0.5 * (v0 + v1) * dt;
      k.V = h.kin.back().V + (v1 - v0);
    }
    h.kin.push_back(k);
    while (h.kin.size() > 2 && h.kin[1].t < t - kin_keep_s_) h.kin.pop_front();
  }

  /// The forward lever arm l_x and the rear axle's side-slip k as a decoupled (Schmidt-style) two-parameter
  /// estimate: the NHC residual r with its innovation covariance S = H P H^T + R (R including J P_lk J^T) and the
  /// columns J = [d h / d l_x, d h / d k] (models::nhc_lever_J_lx, nhc_slip_J_k): K = P_lk J^T S^-1,
  /// (l_x, k) += K r, P_lk -= K J P_lk. Their correlations with the EKF's states are not kept (docs/conventions.md,
  /// "Lever arm").
  template <class Lin>
  void update_lever_arm(Filter<L>& f, const Lin& m, const Eigen::Matrix2d& J) {
    if (!m.valid || J.squaredNorm() < 1e-8) return;
    constexpr int K = 3 * Lin::kBlocks;
    std::array<int, K> cols{};
    if (!Filter<L>::block_columns(m, cols)) return;
    Eigen::Matrix<double, K, K> Pc;
    for (int a = 0; a < K; ++a)
      for (int b = 0; b < K; ++b) Pc(a, b) = f.ekf.P(cols[a], cols[b]);
    const Eigen::Matrix2d S = m.H * Pc * m.H.transpose() + m.R;
    const Eigen::LDLT<Eigen::Matrix2d> ldlt(S);
    if (ldlt.info() != Eigen::Success) return;
    // Only from residuals the model explains (NIS below the 99.9 % point of chi-square(2)): a filter off its
    // track would otherwise push the lever arm anywhere (seen: -35 m).
    const double nis = m.r.dot(ldlt.solve(m.r));
    if (nis > 13.8) return;
    const Eigen::Matrix2d Kg = P_lk_ * J.transpose() * ldlt.solve(Eigen::Matrix2d::Identity());
    const Eigen::Vector2d d = Kg * m.r;
    f.x.l_b.x() = std::clamp(f.x.l_b.x() + d(0), kLeverMin, kLeverMax);
    slip_k_ = std::clamp(slip_k_ + d(1), -kSlipMax, kSlipMax);
    P_lk_ -= Kg * J * P_lk_;
    P_lk_ = 0.5 * (P_lk_ + P_lk_.transpose());
    P_lk_(0, 0) = std::max(P_lk_(0, 0), 1e-6);
    P_lk_(1, 1) = std::max(P_lk_(1, 1), 1e-12);
  }

  // ---------- stationary vehicle ----------
  /// Quiet IMU over the window and a speed near zero (GNSS fix within 2 s, else the estimate).
  void update_stationary(const ImuSample& s) {
    stat_win_.push_back(s);
    stat_add(s, 1.0);
    while (!stat_win_.empty() && stat_win_.front().time < s.time - cfg_.stat_window_s) {
      stat_add(stat_win_.front(), -1.0);
      stat_win_.pop_front();
    }
    // Once per window length the sums are recomputed exactly about a fresh reference: no rounding accumulates.
    if (++stat_since_exact_ >= std::max<std::size_t>(16, stat_win_.size())) stat_recompute();
    stationary_ = false;
    if (!cfg_.stationary_enabled || handling_ || stat_win_.size() < 3 ||
        stat_win_.back().time - stat_win_.front().time < 0.9 * cfg_.stat_window_s)
      return;
    const double n = static_cast<double>(stat_win_.size());
    const Vec3 mf = stat_ref_f_ + stat_s1f_ / n, mw = stat_ref_w_ + stat_s1w_ / n;
    const Vec3 vf = (stat_s2f_ - stat_s1f_.cwiseAbs2() / n).cwiseMax(0.0);
    const Vec3 vw = (stat_s2w_ - stat_s1w_.cwiseAbs2() / n).cwiseMax(0.0);
    const double sf = std::sqrt(vf.maxCoeff() / (n - 1.0)), sw = std::sqrt(vw.maxCoeff() / (n - 1.0));
    // The newest sample must fit too, so that the car driving off ends the standstill at once.
    const bool now = ((s.f_is_s - mf).cwiseAbs().maxCoeff() < 4.0 * cfg_.stat_acc_sd) &&
                     ((s.omega_is_s - mw).cwiseAbs().maxCoeff() < 4.0 * cfg_.stat_gyro_sd);
    if (!(sf < cfg_.stat_acc_sd && sw < cfg_.stat_gyro_sd && now)) return;
    // A quiet window is not yet a standstill: the last second of a smooth braking to a stop is a nearly constant
    // specific force too (seen: the detector fired at 0.36 m/s while decelerating at 1.6 m/s^2; the zero-velocity
    // updates then tilted the attitude by 0.3 deg, which in a GNSS outage doubled the drift). At rest the mean
    // specific force resolved in t is vertical up to the attitude error (0.2 deg: 0.03 m/s^2).
    if (best_ >= 0) {
      const Filter<L>& fb = hyps_[best_].f;
      const Vec3 f_t = fb.x.nav.C_t_s * (mf - fb.x.b_a);
      if (f_t.template head<2>().norm() >= cfg_.stat_max_acc_h) return;
    }
    double speed = kNaN;
    if (s.time - last_fix_speed_time_ <= 2.0) speed = last_fix_speed_;
    if (!std::isfinite(speed) && best_ >= 0) speed = hyps_[best_].f.x.nav.v_ts_t.template head<2>().norm();
    stationary_ = std::isfinite(speed) && speed < cfg_.stat_max_speed;
  }
  /// The window's mean and variance in O(1) per sample: sums of (x - ref) and (x - ref)^2 per axis, with the
  /// reference (a sample of the window) close to the data so that the variance does not cancel catastrophically.
  void stat_add(const ImuSample& x, double sign) {
    const Vec3 df = x.f_is_s - stat_ref_f_, dw = x.omega_is_s - stat_ref_w_;
    stat_s1f_ += sign * df;
    stat_s2f_ += sign * df.cwiseAbs2();
    stat_s1w_ += sign * dw;
    stat_s2w_ += sign * dw.cwiseAbs2();
  }
  void stat_recompute() {
    stat_since_exact_ = 0;
    stat_s1f_.setZero();
    stat_s2f_.setZero();
    stat_s1w_.setZero();
    stat_s2w_.setZero();
    if (stat_win_.empty()) return;
    stat_ref_f_ = stat_win_.back().f_is_s;
    stat_ref_w_ = stat_win_.back().omega_is_s;
    for (const auto& x : stat_win_) stat_add(x, 1.0);
  }
  void count_stationary(double dt) { stationary_time_ = stationary_ ? stationary_time_ + dt : 0.0; }

  /// Propagation while the car stands still: a phone at rest on the Earth keeps its attitude in the local-level
  /// frame (the gyro reads only the Earth rate, so integrating its noise would only add drift), position advances
  /// with the (near-zero) velocity, and the covariance gets the accelerometer, bias and mount noise but no
  /// attitude noise; the zero-velocity and zero-rotation updates then bound velocity and gyro bias.
  /// The nominal position moved dt at constant velocity (no IMU integrated), after any deferred covariance
  /// propagation; returns the error transition of that step, I + dt E_RV. Shared by the stationary hold and the
  /// IMU-gap bridge.
  static MatN constant_velocity_step(Filter<L>& f, double dt) {
    f.flush_predict();
    NavState& n = f.x.nav;
    const earth::Radii R = earth::radii(n.lat);
    n.lat += n.v_ts_t.x() * dt / (R.R_N + n.h);
    n.lon = wrap_pi(n.lon + n.v_ts_t.y() * dt / ((R.R_E + n.h) * std::cos(n.lat)));
    n.h -= n.v_ts_t.z() * dt;
    MatN Phi = MatN::Identity();
    Phi.template block<3, 3>(L::R, L::V) = Mat3::Identity() * dt;
    return Phi;
  }

  void hold_propagate(Filter<L>& f, double dt) {
    const MatN Phi = constant_velocity_step(f, dt);
    VecN q = qc_ * dt;
    q.template segment<3>(L::PSI).setZero();
    f.predict_hold(last_.time + dt, dt, Phi, q);
  }

  // ---------- the phone handled ----------
  /// Vehicle attitude and its covariance (eq. 17) of a filter.
  static void vehicle_attitude(const Filter<L>& f, Mat3& C_t_b, Mat3& Ptb) {
    C_t_b = f.x.C_t_b();
    Ptb = vehicle_attitude_cov<L>(f.x.nav.C_t_s, f.current_P());
  }

  void update_handling(const ImuSample& s, double dt) {
    // Not while the bank runs: the phone's tilt is still settling (its error times the yaw rate looks like a
    // horizontal rotation), and there is no single mount to lose yet.
    if (!cfg_.handling_enabled || best_ < 0 || bank_running_ || !(dt > 0.0) || s.time < cfg_.hd_start_time) {
      departed_since_ = kNaN;
      return;
    }
    const Filter<L>& fb = hyps_[best_].f;
    // Snapshots of every hypothesis' vehicle attitude every 0.25 s, kept 1.5 s: the attitude from before the
    // phone started to move (the detector fires a little after).
    if (!handling_ && (snaps_.empty() || s.time - snaps_.back().t >= 0.25)) {
      Snapshot sn;
      sn.t = s.time;
      for (const auto& h : hyps_) {
        Mat3 C, P;
        vehicle_attitude(h.f, C, P);
        sn.C_t_b.push_back(C);
        sn.P_tb.push_back(P);
        sn.C_t_s.push_back(h.f.x.nav.C_t_s);
        const Vec3& v = h.f.x.nav.v_ts_t;
        sn.course.push_back(v.head<2>().norm() >= cfg_.init_min_speed ? std::atan2(v.y(), v.x()) : kNaN);
      }
      snaps_.push_back(std::move(sn));
      while (snaps_.size() > 7) snaps_.pop_front();
    }
    const Vec3 w_t = fb.x.nav.C_t_s * (s.omega_is_s - fb.x.b_g);
    const Vec3 f_t = fb.x.nav.C_t_s * (s.f_is_s - fb.x.b_a);
    rel_yaw_.add_rate(s.time, w_t.z(), dt);
    det_.push_back({s.time, w_t, f_t});
    const double T = cfg_.hd_smooth_s;
    // Running sums over the last T (w1, f1; n1 samples) and the T before it (w0; n0): O(1) per epoch. The
    // oldest recent sample moves to the older part when it ages past T; samples older than 2T leave.
    det_w1_ += w_t;
    det_f1_ += f_t;
    ++det_n1_;
    while (det_n1_ > 0 && !(det_[det_n0_].t > s.time - T)) {
      const DetSample& d = det_[det_n0_];
      det_w1_ -= d.w;
      det_f1_ -= d.f;
      det_w0_ += d.w;
      --det_n1_;
      ++det_n0_;
    }
    while (!det_.empty() && det_.front().t < s.time - 2.0 * T) {
      det_w0_ -= det_.front().w;
      --det_n0_;
      det_.pop_front();
    }
    if (++det_since_exact_ >= 256) {  // exact recomputation now and then: no rounding accumulates
      det_since_exact_ = 0;
      det_w1_.setZero();
      det_f1_.setZero();
      det_w0_.setZero();
      for (std::size_t i = 0; i < det_.size(); ++i) {
        if (static_cast<int>(i) < det_n0_) det_w0_ += det_[i].w;
        else {
          det_w1_ += det_[i].w;
          det_f1_ += det_[i].f;
        }
      }
    }
    // The horizontal rotation accumulated over 4 smoothing windows: the same angle (rate_h * smooth_s) over a longer
    // time catches a pick-up that starts slowly, while the car's suspension, oscillating about its mean, does not
    // accumulate one.
    tilt_.push_back({s.time, Eigen::Vector2d(w_t.x() * dt, w_t.y() * dt)});
    tilt_sum_ += tilt_.back().second;
    while (!tilt_.empty() && tilt_.front().first < s.time - 4.0 * T) {
      tilt_sum_ -= tilt_.front().second;
      tilt_.pop_front();
    }
    // The car's forward axis as the phone sees it: the direction of the velocity in the phone frame,
    // C_s_t v / |v|. It stays put while the phone is fixed, whatever the car does (the NHC: the velocity lies along
    // the car's forward axis up to the side-slip and a lever arm's yaw_rate x l), and it turns with the phone
    // turned relative to the car about any axis but the forward one. Sampled every 0.1 s.
    // Not before the mount has converged once: until then the filter's own corrections of the phone's attitude
    // (its yaw after the bank) turn u by more than their SDs say (seen: one false event 40 s into a drive).
    const double fwd = std::isfinite(sum_.mount_converged_time) ? forward_change(s.time, fb) : 0.0;
    const int n1 = det_n1_, n0 = det_n0_;
    const Vec3 w1 = det_w1_ / n1, f1 = det_f1_ / n1, w0 = det_w0_;
    const double g = earth::gravity_t(fb.x.nav.lat, fb.x.nav.h).z();
    const double rate_h = w1.head<2>().norm(), rate_v = std::abs(w1.z());
    const double acc_v = std::abs(f1.z() + g), acc_h = f1.head<2>().norm();
    const double yaw_acc = n0 > 0 ? std::abs(w1.z() - w0.z() / n0) / T : 0.0;
    // Thresholds above the sensor noise of the averages: 3 SDs of the white noise of one sample (the configured
    // random walks over this dt) over the n1 averaged samples.
    const double sw = 3.0 * cfg_.gyro_arw / std::sqrt(dt * n1), sf = 3.0 * cfg_.acc_vrw / std::sqrt(dt * n1);
    const double swd = n0 > 0 ? 3.0 * cfg_.gyro_arw / std::sqrt(dt) * std::sqrt(1.0 / n1 + 1.0 / n0) / T : 0.0;
    const char* trig = nullptr;
    const double tilt_thr = cfg_.hd_rate_h * T + 3.0 * cfg_.gyro_arw * std::sqrt(4.0 * T);
    double trig_window = T;  // the averaging window of the test that fired
    // The IMU's own tests (a car's rates are bounded) only where the car is slow: at speed its own rotation is not
    // bounded tightly enough (the paper's trajectory rolls at 26 deg/s and yaws at 200 deg/s), and there the
    // forward and relative-yaw tests measure the phone's rotation relative to the car directly.
    const bool slow = fb.x.nav.v_ts_t.norm() < cfg_.hd_forward_speed;
    if (slow && rate_h > cfg_.hd_rate_h + sw) trig = "rotation";
    else if (slow && tilt_sum_.norm() > tilt_thr) trig = "rotation", trig_window = 4.0 * T;
    else if (slow && rate_v > cfg_.hd_rate_v + sw) trig = "yaw_rate";
    else if (slow && yaw_acc > cfg_.hd_accel_v + swd) trig = "yaw_accel", trig_window = 2.0 * T;
    else if (fwd > cfg_.hd_forward) trig = "forward", trig_window = cfg_.hd_forward_lag_s;
    else if (cfg_.hd_force_triggers && acc_v > cfg_.hd_acc_v + sf) trig = "vertical_force";
    else if (cfg_.hd_force_triggers && acc_h > cfg_.hd_acc_h + sf) trig = "horizontal_force";
    else if (rel_yaw_.fired()) trig = "relative_yaw", trig_window = cfg_.hd_lookback_s;
    if (!handling_) {
      // The onset: the run of epochs before the detection in which the horizontal rate, the vertical force
      // deviation or the yaw acceleration exceeded onset_fraction of its threshold (docs/handling.md, "Rows inside
      // an event before detection"). Not the yaw rate or the horizontal force: a car's own turns and braking.
      const double fr = cfg_.hd_onset_fraction;
      const bool departed = rate_h > fr * cfg_.hd_rate_h + sw || acc_v > fr * cfg_.hd_acc_v + sf ||
                            yaw_acc > fr * cfg_.hd_accel_v + swd;
      if (!departed) departed_since_ = kNaN;
      else if (!std::isfinite(departed_since_)) departed_since_ = s.time;
      if (trig) {
        // A statistic averaged over W seconds that is raised at time t was raised by samples after t - W; the
        // margin covers the start of the motion too slow for any statistic. W is smooth_s when that run began
        // before the detection, else the averaging window of the test that fired (the accumulated tilt:
        // 4 smooth_s; the yaw acceleration: 2 smooth_s; the relative yaw: lookback_s, the phone turned at some time
        // since its reference). At most lookback_s back.
        const bool run = std::isfinite(departed_since_);
        const double t0 = run ? departed_since_ : s.time, W = run ? T : trig_window;
        const double onset = std::max(t0 - W - cfg_.hd_onset_margin_s, s.time - std::max(0.0, cfg_.hd_lookback_s));
        start_handling(trig, s.time, std::min(onset, s.time));
      }
      return;
    }
    hd_dist_ += fb.x.nav.v_ts_t.template head<2>().norm() * dt;
    const bool quiet = !trig && rate_h < cfg_.hd_end_rate_h + sw && acc_v < cfg_.hd_end_acc_v + sf &&
                       yaw_acc < 0.5 * cfg_.hd_accel_v + swd;
    if (!quiet) {
      quiet_since_ = kNaN;
      return;
    }
    if (!std::isfinite(quiet_since_)) quiet_since_ = s.time;
    if (s.time - quiet_since_ >= cfg_.hd_settle_s) try_reinit(s.time);
  }

  /// rad: the angle between the velocity's direction in the phone frame now and hd_forward_lag_s ago (0 when
  /// either is slower than hd_forward_speed or missing), less 3 times the larger of the two epochs' phone-attitude
  /// and velocity-direction SDs: the filter's own corrections of an attitude still converging (the yaw after the
  /// bank) turn u as much as they are uncertain. The car's course rate (the velocity's, between samples: not the
  /// phone's, which a handled phone raises) enters the velocity direction's SD through the GNSS time offset's
  /// uncertainty: fixes d late pull the velocity towards the course of d ago, course_rate * d behind the car's (the
  /// P of the filter does not know it: the offset is not a state). Without it, fixes 1-2 s late with the offset not
  /// yet estimated raised `forward` in the first turns of simulated drives, and each false event lost the alignment.
  double forward_change(double t, const Filter<L>& f) {
    const Vec3& v = f.x.nav.v_ts_t;
    if (fwd_hist_.empty() || t - fwd_hist_.back().t >= 0.1 - 1e-9) {
      const double sp = v.norm();
      const double course = std::atan2(v.y(), v.x());
      const bool prev = !fwd_hist_.empty() && std::isfinite(fwd_hist_.back().course) && t > fwd_hist_.back().t;
      const double crate = prev && sp >= cfg_.hd_forward_speed
                               ? std::abs(wrap_pi(course - fwd_hist_.back().course)) / (t - fwd_hist_.back().t)
                               : 0.0;
      // sqrt(trace) bounds the largest principal SD of the attitude; the velocity's direction SD is |dv| / |v|.
      const double so = crate > 0.0 ? crate * offset_sd() : 0.0;  // offset_sd may sort the fix intervals
      const double sd = std::sqrt(f.ekf.P.template block<3, 3>(L::PSI, L::PSI).trace() +
                                  f.ekf.P.template block<3, 3>(L::V, L::V).trace() / std::max(sp * sp, 1e-6) +
                                  so * so);
      if (sp < cfg_.hd_forward_speed) fwd_slow_t_ = t;
      fwd_hist_.push_back({t, sp >= cfg_.hd_forward_speed ? Vec3(f.x.nav.C_t_s.transpose() * v / sp)
                                                          : Vec3::Constant(kNaN), sd,
                           sp >= cfg_.hd_forward_speed ? course : kNaN});
    }
    while (fwd_hist_.size() > 1 && fwd_hist_[1].t <= t - cfg_.hd_forward_lag_s) fwd_hist_.pop_front();
    const FwdSample& a = fwd_hist_.front();
    const FwdSample& b = fwd_hist_.back();
    if (t - a.t < cfg_.hd_forward_lag_s - 1e-9 || !a.u.allFinite() || !b.u.allFinite()) return 0.0;
    // Only over a window the car drove through: below forward_speed it may have stopped and reversed (its velocity
    // then points backwards along the same axis, 180 deg from before, with the phone fixed). Seen: fixes 2 s late,
    // the offset not yet known, the filter's velocity reversed as the car started off and `forward` fired.
    if (fwd_slow_t_ >= a.t) return 0.0;
    return std::acos(std::clamp(a.u.dot(b.u), -1.0, 1.0)) - 3.0 * std::max(a.sd, b.sd);
  }

  void start_handling(const char* trigger, double t, double onset) {
    handling_ = true;
    onset_ = onset;
    departed_since_ = kNaN;
    quiet_since_ = kNaN;
    hd_dist_ = 0.0;
    rel_yaw_.reset();
    fwd_hist_.clear();
    // The oldest snapshot (about 1.5 s before detection) holds the vehicle attitude before the phone moved.
    pre_C_t_b_.clear();
    pre_P_tb_.clear();
    pre_C_t_s_.clear();
    pre_course_.clear();
    // The relative-yaw test fires after the phone turned, at some time since its reference: the snapshots may
    // already hold the turned phone, so none is taken (the re-estimation waits for a velocity).
    if (!snaps_.empty() && snaps_.front().C_t_b.size() == hyps_.size() && std::string(trigger) != "relative_yaw") {
      pre_C_t_b_ = snaps_.front().C_t_b;
      pre_P_tb_ = snaps_.front().P_tb;
      pre_C_t_s_ = snaps_.front().C_t_s;
      pre_course_ = snaps_.front().course;
    }
    snaps_.clear();
    ++sum_.handling_events;
    if (sum_.handling.size() < NavSummary::kMaxHandlingRecords) {
      HandlingRecord r;
      r.t_start = t;
      r.t_onset = onset;
      r.trigger = trigger;
      sum_.handling.push_back(r);
    }
  }

  /// Re-estimates the mount once the phone is at rest again. The phone's own attitude was tracked through the
  /// event by the strapdown; what is lost is the phone-to-vehicle rotation. The vehicle attitude is taken from the
  /// velocity (yaw = course of v, pitch = its climb angle, roll 0) when the car is moving, or kept from before the
  /// event when it has not moved; the mount is then C_b_s = C_b_t C_t_s with the covariance of init (the vehicle
  /// attitude error independent of the phone's: dpsi_sb = C_s_t (dpsi_tb - dpsi_ts)). A car that moved but is now
  /// too slow for a course waits (status stays `handling`).
  void try_reinit(double t) {
    const Filter<L>& fb = hyps_[best_].f;
    const Vec3& v = fb.x.nav.v_ts_t;
    const double speed = v.head<2>().norm();
    const bool moving = speed >= cfg_.init_min_speed;
    const bool still = !moving && hd_dist_ < cfg_.hd_still_dist && pre_C_t_b_.size() == hyps_.size();
    HandlingRecord* rec = sum_.handling.empty() || std::isfinite(sum_.handling.back().t_reinit) ? nullptr
                                                                                                : &sum_.handling.back();
    if (rec && !std::isfinite(rec->t_quiet)) rec->t_quiet = t - cfg_.hd_settle_s;
    if (!moving && !still) return;  // wait for speed
    double change_best = kNaN, rel_best = kNaN;
    bool kept_best = false, unturned_best = false;
    for (std::size_t j = 0; j < hyps_.size(); ++j) {
      if (!hyps_[j].active) continue;
      Filter<L>& f = hyps_[j].f;
      f.flush_predict();
      Mat3 C_t_b, Ptb = Mat3::Zero();
      if (moving) {
        const double yaw = std::atan2(v.y(), v.x()), pitch = std::atan2(-v.z(), speed);
        C_t_b = dcm_from_euler(0.0, pitch, yaw);
        const double vl = cfg_.init_vehicle_level_sd, cs = cfg_.init_course_sd, ps = 2.0 * kDeg;
        Ptb.diagonal() << vl * vl, ps * ps, cs * cs;
        Ptb = C_t_b * Ptb * C_t_b.transpose();  // the SDs are about the vehicle's axes
      } else {
        C_t_b = pre_C_t_b_[j];
        Ptb = pre_P_tb_[j] + Mat3::Identity() * (0.5 * kDeg) * (0.5 * kDeg);
      }
      const Mat3 C_b_s_new = C_t_b.transpose() * f.x.nav.C_t_s;
      const double change = rotation_angle_between(C_b_s_new, f.x.C_b_s);
      // The phone's rotation relative to the car over the event: its attitude now against the one before, the
      // car's turned by the change of the velocity's course since (roll and pitch kept; the car did not move: no
      // turn). Below handling.no_turn_deg the phone did not turn relative to the car: the event changed nothing
      // and the mount keeps its estimate and covariance.
      const double rel = relative_rotation(j, f, moving, still);
      const bool unturned = rel < cfg_.hd_no_turn;
      const bool keep = unturned || change < cfg_.hd_same_deg;
      if (unturned) {
        // The event changed nothing the filter knows: estimate and covariance stay as they are.
      } else if (keep) {
        // Put back as it was (within the vehicle attitude's accuracy): the old estimate is the better one.
        f.inflate_diagonal(L::MNT, Vec3::Constant(change * change + kDeg * kDeg));
      } else {
        f.reset_mount(C_b_s_new, Ptb);
      }
      if (static_cast<int>(j) == best_) {
        change_best = unturned ? rel : change;
        rel_best = rel;
        kept_best = keep;
        unturned_best = unturned;
      }
    }
    if (rec) {
      rec->t_reinit = t;
      rec->reinit = unturned_best ? "unturned" : moving ? "velocity" : "still";
      rec->mount_kept = kept_best;
      rec->mount_change = change_best;
      rec->relative_rotation = rel_best;
    }
    handling_ = false;
    onset_ = kNaN;
    quiet_since_ = kNaN;
    rel_yaw_.reset();
    fwd_hist_.clear();
    tilt_.clear();
    tilt_sum_.setZero();
  }

  /// rad: the rotation of hypothesis j's phone relative to the car since the pre-event snapshot (NaN without one,
  /// or when the car's turn is unknown: it moved, but its course before the event was not measured).
  double relative_rotation(std::size_t j, const Filter<L>& f, bool moving, bool still) const {
    if (pre_C_t_s_.size() != hyps_.size() || pre_course_.size() != hyps_.size()) return kNaN;
    double turn = kNaN;
    if (still) turn = 0.0;
    else if (moving && std::isfinite(pre_course_[j]))
      turn = wrap_pi(std::atan2(f.x.nav.v_ts_t.y(), f.x.nav.v_ts_t.x()) - pre_course_[j]);
    if (!std::isfinite(turn)) return kNaN;
    const Mat3 C_t_b = Rz(turn) * pre_C_t_b_[j];
    return rotation_angle_between(C_t_b.transpose() * f.x.nav.C_t_s, pre_C_t_b_[j].transpose() * pre_C_t_s_[j]);
  }

  void bridge_gap(Filter<L>& f, double dt) {
    const MatN Phi = constant_velocity_step(f, dt);
    MatN Q = MatN::Zero();
    const double sv = 2.0 * dt, sa = 10.0 * kDeg * dt;
    Q.template block<3, 3>(L::V, L::V).diagonal().setConstant(sv * sv);
    Q.template block<3, 3>(L::PSI, L::PSI).diagonal().setConstant(sa * sa);
    Q.template block<3, 3>(L::R, L::R).diagonal().setConstant(sv * sv * dt * dt / 3.0);
    f.predict_with(last_.time + dt, Phi, Q);
  }

  // ---------- bank and output ----------
  void update_bank(double t) {
    if (!bank_running_) return;
    double lmax = -std::numeric_limits<double>::infinity();
    for (const auto& h : hyps_)
      if (h.active) lmax = std::max(lmax, h.f.log_likelihood);
    double total = 0.0;
    for (std::size_t j = 0; j < hyps_.size(); ++j) {
      weights_[j] = hyps_[j].active ? std::exp(hyps_[j].f.log_likelihood - lmax) : 0.0;
      total += weights_[j];
    }
    int jbest = 0;
    for (std::size_t j = 0; j < hyps_.size(); ++j) {
      weights_[j] /= total;
      if (weights_[j] > weights_[jbest]) jbest = static_cast<int>(j);
    }
    for (std::size_t j = 0; j < hyps_.size(); ++j)
      if (hyps_[j].active && weights_[j] < cfg_.bank_prune_weight && static_cast<int>(j) != jbest) hyps_[j].active = false;
    best_ = jbest;
    const double elapsed = t - bank_.start_time;
    // Hypotheses that started apart but have converged to the winner's solution (mount within 3 deg) are the same
    // answer: their weight counts for the winner. Otherwise two neighbours of the true yaw split the weight (seen:
    // 0.966 + 0.03 with the mount known to 0.4 deg) and the bank never reaches the threshold.
    double share = weights_[jbest];
    if constexpr (L::has_mount) {
      for (std::size_t j = 0; j < hyps_.size(); ++j)
        if (static_cast<int>(j) != jbest && hyps_[j].active &&
            rotation_angle_between(hyps_[j].f.x.C_b_s, hyps_[jbest].f.x.C_b_s) < 3.0 * kDeg)
          share += weights_[j];
    }
    if (elapsed >= cfg_.bank_min_time_s && bank_fixes_ >= cfg_.bank_min_fixes && share >= cfg_.bank_weight_threshold)
      finish_bank(jbest, true, t);
    else if (elapsed - bank_paused_ >= cfg_.bank_max_time_s)  // the time-out counts driving only
      finish_bank(jbest, false, t);
  }

  void finish_bank(int j, bool settled, double t) {
    bank_running_ = false;
    bank_.settled = settled || hyps_.size() == 1;
    bank_.winner = j;
    bank_.winner_initial_yaw = hyps_[j].initial_yaw;
    bank_.winner_weight = hyps_.size() == 1 ? 1.0 : weights_[j];
    bank_.end_time = t;
    bank_.final_weights = weights_;
    Hypothesis<L> keep = std::move(hyps_[j]);
    keep.f.ekf.compute_likelihood = false;  // only the bank's weights use it
    hyps_.clear();
    hyps_.push_back(std::move(keep));
    weights_.assign(1, 1.0);
    best_ = 0;
    winner_index_ = j;
  }

  void finish_epoch(bool do_emit = true) {
    update_bank(epoch_.time);
    Filter<L>& f = hyps_[best_].f;
    if (!bank_running_ && recorder_) {
      // The recorder sees P from its first epoch on: a span deferred before it is attached is committed then. After
      // that P is brought to the epochs the recorder asks for (its rows); the others carry the span on
      // (Filter::cov_period: one on_predict per span) and are not recorded.
      if (f.recorder != recorder_ || recorder_->wants_covariance(epoch_.time)) f.flush_predict();
      f.recorder = recorder_;
      // Also without emit (a late fix updated this epoch again): the recorder keeps the last posterior.
      if (!(f.predict_pending() > 0.0)) recorder_->on_epoch_end(epoch_.time, f.x, f.ekf.P);
    }
    // The derived outputs (Euler angles, SDs, eq. 17, vehicle dynamics) are computed only for epochs that are
    // handed out (emit or current()): at 100 Hz with 10 Hz output they were most of the navigator's cost.
    derive_pending_ = true;
    epoch_.hypothesis = bank_running_ ? best_ : winner_index_;
    epoch_.hypothesis_weight = weights_[best_];
    epoch_.handling_onset = handling_onset();
    if (handling_) {
      epoch_.status = NavStatus::Handling;
    } else if (bank_running_) {
      epoch_.status = NavStatus::Bank;
    } else {
      bool conv = true;
      if constexpr (L::has_mount) {
        // The rotation's own uncertainty (largest principal SD of Cov(dpsi_sb)), not the Euler angles' SDs:
        // those diverge at the mount's gimbal lock (a phone standing upright, mount pitch +-90 deg), where a
        // well-known mount would otherwise never count as converged.
        // With a deferred covariance span pending, the mount block has only its random walk to add (Phi is the
        // identity on the mount: docs/conventions.md), so this is the current epoch's value at no cost.
        const Mat3 Pmm = f.ekf.P.template block<3, 3>(L::MNT, L::MNT) +
                         Mat3(f.predict_pending() * qc_.template segment<3>(L::MNT).asDiagonal());
        conv = max_eigenvalue_below(Pmm, cfg_.mount_converged_sd * cfg_.mount_converged_sd);
      }
      if (conv && !std::isfinite(sum_.mount_converged_time)) sum_.mount_converged_time = epoch_.time;
      epoch_.status = conv ? NavStatus::Nav : NavStatus::Aligning;
    }
    if (do_emit) emit();
  }

  /// lambda_max(S) < thr for a symmetric 3x3 S  <=>  thr I - S positive definite (Sylvester: leading minors > 0).
  /// No eigen-decomposition (its trigonometry cost more than the rest of the status logic).
  static bool max_eigenvalue_below(const Mat3& S, double thr) {
    const Mat3 A = thr * Mat3::Identity() - S;
    if (!(A(0, 0) > 0.0)) return false;
    if (!(A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0) > 0.0)) return false;
    return A.determinant() > 0.0;
  }

  void derive_now() const {
    if (!derive_pending_) return;
    derive_pending_ = false;
    const Filter<L>& f = hyps_[best_].f;
    if (f.predict_pending() > 0.0) derive_epoch_outputs(f.x, f.current_P(), last_, epoch_);
    else derive_epoch_outputs(f.x, f.ekf.P, last_, epoch_);
  }

  bool selected() {
    if (!sel_.keep_uninitialized && epoch_.status == NavStatus::Uninitialized) return false;
    return rows_.select(epoch_.time);
  }

  void emit() {
    if (!cb_ || !selected()) return;
    if (sel_.derive) derive_now();
    else epoch_.imu = last_;  // otherwise set by the derived outputs
    cb_(epoch_);
  }

  FilterConfig cfg_;
  ProcessNoise pn_;
  VecN qc_;
  double gnss_gate_ = 0, gnss_gate1_ = 0, pseudo_gate2_ = 0, pseudo_gate1_ = 0, stat_gate3_ = 0;

  // stationary detector
  std::deque<ImuSample> stat_win_;
  Vec3 stat_ref_f_ = Vec3::Zero(), stat_ref_w_ = Vec3::Zero();  // stat_add's reference
  Vec3 stat_s1f_ = Vec3::Zero(), stat_s2f_ = Vec3::Zero(), stat_s1w_ = Vec3::Zero(), stat_s2w_ = Vec3::Zero();
  std::size_t stat_since_exact_ = 0;
  bool stationary_ = false;
  double stationary_time_ = 0.0;  // s since the standstill began
  double last_fix_speed_ = kNaN, last_fix_speed_time_ = -1e300;
  double last_pos_fix_time_ = kNaN;  // the last fix with a position applied (gnss.pos_corr_time_s)
  // handling detector
  struct DetSample {
    double t;
    Vec3 w, f;  // bias-corrected rate and specific force resolved in t
  };
  struct Snapshot {
    double t = 0.0;
    std::vector<Mat3> C_t_b, P_tb, C_t_s;
    std::vector<double> course;  // of the estimated velocity (NaN below init.min_speed_mps)
  };
  std::deque<DetSample> det_;
  Vec3 det_w1_ = Vec3::Zero(), det_f1_ = Vec3::Zero(), det_w0_ = Vec3::Zero();  // sums, see update_handling
  int det_n1_ = 0, det_n0_ = 0;  // det_[0, n0) are older than T, det_[n0, n0 + n1) within T
  int det_since_exact_ = 0;
  std::deque<std::pair<double, Eigen::Vector2d>> tilt_;  // (time, horizontal rotation increment) over 4 windows
  Eigen::Vector2d tilt_sum_ = Eigen::Vector2d::Zero();
  RelativeYaw rel_yaw_;  // the phone's rotation about the vertical relative to the car's course
  struct FwdSample {
    double t;
    Vec3 u;     // velocity direction in s (NaN when slow)
    double sd;  // rad, its 1-sigma bound from the filter
    double course;  // rad, the velocity's course (NaN when slow)
  };
  std::deque<FwdSample> fwd_hist_;  // every 0.1 s (forward_change)
  double fwd_slow_t_ = -std::numeric_limits<double>::infinity();  // the last sample below hd_forward_speed
  std::deque<Snapshot> snaps_;
  std::vector<Mat3> pre_C_t_b_, pre_P_tb_, pre_C_t_s_;
  std::vector<double> pre_course_;
  bool handling_ = false;
  double onset_ = kNaN;           // the current event's estimated start
  double departed_since_ = kNaN;  // before detection: start of the run of epochs above the onset thresholds
  double quiet_since_ = kNaN;
  double hd_dist_ = 0.0;

  bool initialized_ = false;
  bool have_last_ = false;
  ImuSample last_;
  std::deque<ImuSample> window_;
  bool have_level_ = false, level_quiet_ = false;
  Vec3 level_f_ = Vec3::Zero();
  double level_time_ = -1e300;
  Mat3 dC_since_level_ = Mat3::Identity();

  std::deque<GnssFix> pending_;
  std::deque<SpeedSample> speed_pending_;
  std::deque<SpeedSample> speed_hist_;  // the samples of the last kSpeedHistS seconds
  static constexpr double kSpeedHistS = 4.0;
  struct ScaleFix {
    double tau, speed, sd;  // the time the fix describes, its 3-D speed and SD
  };
  std::deque<ScaleFix> scale_fixes_;
  SpeedScaleEstimator speed_scale_;
  double last_speed_time_ = -1e300;
  double speed_gate_ = 0.0;
  TimeOffsetEstimator toff_;
  bool toff_interrupted_ = false;  // the estimator was not fed during a handling event
  bool fix_has_course_ = false;     // a fix with speed and course was seen (offset_sd)
  double sc_prev_speed_ = kNaN, sc_prev_course_ = kNaN;  // the previous applied fix's speed and course
  bool have_sc_prev_ = false;
  double offset_ = 0.0;          // the GNSS time offset in use (s)
  double kin_keep_s_ = 3.5;      // s of propagation history kept (Hypothesis::kin)
  std::vector<Vec3> kin_v0_;     // each hypothesis' velocity before this epoch's propagation
  Eigen::Matrix2d P_lk_ = Eigen::Matrix2d::Identity();  // covariance of (l_x m, k rad per m/s^2), update_lever_arm
  double slip_k_ = 0.0;                                    // rad per m/s^2: the rear axle's side-slip per a_lat
  static constexpr double kSlipMax = 20.0 * kDeg / 9.80665;  // a car's is 2-6 deg/g
  static constexpr double kLeverMin = -2.0, kLeverMax = 5.0;
  double seed_sd_ = kNaN;  // s: SD of the offset found ahead (seed_time_offset); NaN: none
  static constexpr double kOffsetPriorSd = 1.0;  // s: the offset's SD before it is estimated  // m: where a phone in a car can be ahead of the axle
  GnssFix init_prev_fix_;        // the previous fix with speed and course before initialization
  bool have_init_prev_fix_ = false;
  std::deque<GnssFix> init_fixes_;  // position fixes before initialization (velocity_from_positions)
  std::vector<Hypothesis<L>> hyps_;
  std::vector<double> weights_;
  int best_ = -1;
  int winner_index_ = -1;
  bool bank_running_ = false;
  BankResult bank_;
  double last_pseudo_time_ = -1e300;
  double bank_paused_ = 0.0;  // s of standstill while the bank ran
  long bank_fixes_ = 0;       // GNSS fixes applied while the bank ran (bank.min_fixes)
  static constexpr std::size_t kFixTimesKept = 6;      // fix times before initialization (median_fix_interval)
  static constexpr double kSparseFixInterval = 5.0;    // s: fixes further apart get a finer bank (try_initialize)
  std::deque<double> pre_fix_times_;
  int epochs_since_renorm_ = 0;

  mutable NavEpoch epoch_;
  mutable bool derive_pending_ = false;  // epoch_'s derived outputs are stale (derive_now)
  NavSummary sum_;
  std::function<void(const NavEpoch&)> cb_;
  NavEpochSelect sel_;
  RowSchedule rows_;  // sel_.period_s
  StepRecorder<N>* recorder_ = nullptr;
};

}  // namespace

struct Navigator::Impl {
  explicit Impl(const FilterConfig& c) : cfg(c) {
    if (c.filter == FilterKind::Aligned) engine.template emplace<Engine<AlignedLayout>>(c);
    else engine.template emplace<Engine<StandardLayout>>(c);
  }
  FilterConfig cfg;
  std::variant<std::monostate, Engine<AlignedLayout>, Engine<StandardLayout>> engine;
};


Navigator::Navigator(const FilterConfig& cfg) : impl_(std::make_unique<Impl>(cfg)) {}
Navigator::~Navigator() = default;
Navigator::Navigator(Navigator&&) noexcept = default;
Navigator& Navigator::operator=(Navigator&&) noexcept = default;

void Navigator::push_imu(const ImuSample& s) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->push_imu(s);
  else std::get<2>(impl_->engine).push_imu(s);
}
void Navigator::push_gnss(const GnssFix& f) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->push_gnss(f);
  else std::get<2>(impl_->engine).push_gnss(f);
}
void Navigator::push_speed(double time, double speed_mps) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->push_speed(time, speed_mps);
  else std::get<2>(impl_->engine).push_speed(time, speed_mps);
}
const NavEpoch& Navigator::current() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->current();
  return std::get<2>(impl_->engine).current();
}
double Navigator::handling_onset() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->handling_onset();
  return std::get<2>(impl_->engine).handling_onset();
}
double Navigator::time_offset() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->time_offset();
  return std::get<2>(impl_->engine).time_offset();
}
void Navigator::seed_time_offset(double est, double sd) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->seed_time_offset(est, sd);
  else std::get<2>(impl_->engine).seed_time_offset(est, sd);
}
bool Navigator::initialized() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->initialized();
  return std::get<2>(impl_->engine).initialized();
}
NavSummary Navigator::summary() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->summary();
  return std::get<2>(impl_->engine).summary();
}
std::vector<double> Navigator::covariance() const {
  if (auto* a = std::get_if<1>(&impl_->engine)) return a->covariance();
  return std::get<2>(impl_->engine).covariance();
}
int Navigator::state_dim() const { return impl_->cfg.filter == FilterKind::Aligned ? 18 : 15; }
const FilterConfig& Navigator::config() const { return impl_->cfg; }
void Navigator::set_recorder(StepRecorder<18>* r) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->set_recorder(r);
}
void Navigator::set_recorder(StepRecorder<15>* r) {
  if (auto* b = std::get_if<2>(&impl_->engine)) b->set_recorder(r);
}
void Navigator::on_epoch(std::function<void(const NavEpoch&)> cb, EpochSelect sel) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->on_epoch(std::move(cb), sel);
  else std::get<2>(impl_->engine).on_epoch(std::move(cb), sel);
}

}  // namespace phonenav
