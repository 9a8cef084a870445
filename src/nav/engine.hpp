// The navigator's engine: it schedules. Each IMU epoch it asks the units what to do and in which order: the
// initializer (initializer.hpp) until the first usable fix, the yaw bank (yaw_bank.hpp) over the hypotheses, the
// stationary detector (stationary_detector.hpp) for the hold and the zero-velocity updates, the GNSS policy
// (gnss_policy.hpp) for the fixes and the time offset, the handling detector (handling_detector.hpp); the vehicle
// speed, the pseudo-observations and the outputs are here. Every covariance change is a named Filter operation
// (filter.hpp), which the smoother's recorder sees. Navigator (src/navigator.cpp) holds one Engine of the configured
// layout. Private to the navigator (src/nav/).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Cholesky>

#include "gnss_policy.hpp"
#include "handling_detector.hpp"
#include "hypothesis.hpp"
#include "initializer.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/models/pseudo.hpp"
#include "phonenav/models/vehicle_speed.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/row_schedule.hpp"
#include "phonenav/speed_scale.hpp"
#include "stationary_detector.hpp"
#include "yaw_bank.hpp"

namespace phonenav::nav {
// Internal linkage (this header is navigator.cpp's alone): the compiler treats the engine's functions as that
// translation unit's own when it inlines and clones them, as it did when they were written there. Its choices
// reach the outputs' last bits through FMA contraction (-march=x86-64-v3), so they are kept.
namespace {

template <class L>
class Engine {
 public:
  static constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  explicit Engine(const FilterConfig& c)
      : cfg_(c),
        pn_(c.process_noise()),
        init_(InitOptions::from(c)),
        bank_(YawBankOptions::from(c)),
        stat_(StationaryOptions::from(c)),
        hd_(HandlingOptions::from(c)),
        gnss_(GnssOptions::from(c)) {
    qc_ = continuous_noise_diag<L>(pn_);
    pseudo_gate2_ = c.pseudo_gate_prob > 0.0 ? chi2_quantile(2, c.pseudo_gate_prob) : 0.0;
    pseudo_gate1_ = c.pseudo_gate_prob > 0.0 ? chi2_quantile(1, c.pseudo_gate_prob) : 0.0;
    // Zero-velocity/zero-rotation updates are gated always: the detector can be late when the car starts off.
    stat_gate3_ = chi2_quantile(3, 0.9999);
    kin_keep_s_ = std::max({c.gnss_max_lag, c.gnss_time_offset_max, c.speed_max_lag, 0.0}) + 0.5;
    speed_gate_ = c.speed_gate_prob > 0.0 ? chi2_quantile(1, c.speed_gate_prob) : 0.0;
    SpeedScaleOptions so;
    so.prior_sd = c.speed_scale_sd;
    speed_scale_ = SpeedScaleEstimator(so);
    P_lk0_ = Eigen::Vector2d(c.lever_arm_sd0 * c.lever_arm_sd0, c.side_slip_sd0 * c.side_slip_sd0).asDiagonal();
  }

  // ---------- one IMU epoch ----------
  void push_imu(const ImuSample& s) {
    ++sum_.imu_samples;
    if (!std::isfinite(sum_.first_imu_time)) sum_.first_imu_time = s.time;
    if (have_last_ && !(s.time > last_.time)) {
      ++sum_.imu_nonincreasing;
      return;
    }
    sum_.last_imu_time = s.time;
    gnss_.track_imu(s, hd_.handling(), bank_.hypotheses());  // the time offset's estimator
    epoch_.gnss_update = false;
    epoch_.imu_gap = false;
    if (!initialized_) {
      push_imu_before_init(s);
      return;
    }
    const double dt = s.time - last_.time;
    stat_.update(s, stationary_inputs());
    stat_.count(dt);
    propagate(s, dt);  // a gap bridged, a standstill held, else the strapdown
    last_ = s;
    renormalize();
    process_pending(s.time);  // the fixes due
    if constexpr (L::has_mount)
      hd_.update(s, dt, bank_.hypotheses(), bank_.best(), bank_.running(), std::isfinite(sum_.mount_converged_time),
                 [this] { return gnss_.offset_sd(); });
    if constexpr (L::has_mount) apply_speed(s);
    else take_speed(s.time);  // the model needs the mount: the standard filter has none
    apply_pseudo_observations(s);
    epoch_.time = s.time;
    epoch_.stationary = stat_.stationary();
    if (stat_.stationary()) ++sum_.stationary_epochs;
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
    gnss_.received(fx, hd_.handling());
    if (!std::isfinite(sum_.first_gnss_time)) sum_.first_gnss_time = fx.time;
    sum_.last_gnss_time = fx.time;
    if (have_last_ && fx.time <= last_.time) {
      if (last_.time - fx.time > cfg_.gnss_max_lag) {
        ++sum_.gnss_late_dropped;
        return;
      }
      gnss_.queue(fx);
      process_pending(last_.time);
      if (initialized_) finish_epoch(/*emit=*/false);
      return;
    }
    gnss_.queue(fx);
  }

  const NavEpoch& current() const {
    derive_now();
    return epoch_;
  }
  bool initialized() const { return initialized_; }
  double time_offset() const { return gnss_.offset(); }
  /// The offset found ahead of the filter (GnssPolicy::seed_offset); before any IMU sample.
  void seed_time_offset(double est, double sd) {
    if (have_last_) return;
    const double seed = gnss_.seed_offset(est, sd);
    if (!std::isfinite(seed)) return;
    sum_.time_offset_seed = seed;
    sum_.time_offset_seed_sd = sd;
  }
  double handling_onset() const { return hd_.handling() ? hd_.onset() : kNaN; }  // aligned filter only
  NavSummary summary() const {
    NavSummary s = sum_;
    const auto& hyps = bank_.hypotheses();
    const int best = bank_.best();
    if (best >= 0) s.counters = hyps[best].f.counters;
    s.bank = bank_.result();
    s.handling_events = hd_.events();
    s.handling = hd_.records();
    const TimeOffsetEstimator& toff = gnss_.offset_estimator();
    s.time_offset = gnss_.offset();
    s.time_offset_estimate = toff.estimate();
    s.time_offset_sd = toff.ready() ? toff.sd() : kNaN;
    s.time_offset_estimated = toff.ready();
    s.time_offset_pairs = toff.pairs();
    s.time_offset_joint = toff.joint();
    if (std::isfinite(toff.lever_arm_sd())) {
      s.course_lever_arm_x = toff.lever_arm();
      s.course_lever_arm_x_sd = toff.lever_arm_sd();
      s.course_side_slip = toff.slip();
      s.course_side_slip_sd = toff.slip_sd();
    }
    if (cfg_.speed_estimate_scale && s.speed_samples > 0 && L::has_mount) {
      s.speed_scale = speed_scale_.scale();
      s.speed_scale_sd = speed_scale_.sd();
      s.speed_scale_fixes = speed_scale_.used();
    }
    if (best >= 0) {
      const Filter<L>& f = hyps[best].f;
      s.lever_arm_b = f.x.l_b;
      s.side_slip = f.x.slip_k;
      if constexpr (L::has_axle) {  // error states (the lever-arm layout); else configured, SD 0
        const MatN P = f.current_P();
        s.lever_arm_x_sd = std::sqrt(P(L::AXL, L::AXL));
        s.lever_arm_z_sd = std::sqrt(P(L::AXL + 1, L::AXL + 1));
        s.side_slip_sd = std::sqrt(P(L::AXL + 2, L::AXL + 2));
      }
    }
    // A bank that never settled: its weights now.
    if (bank_.running() && s.bank.final_weights.empty()) s.bank.final_weights = bank_.weights();
    return s;
  }
  std::vector<double> covariance() const {
    std::vector<double> v;
    if (bank_.best() < 0) return v;
    v.resize(N * N);
    const MatN P = bank_.hypotheses()[bank_.best()].f.current_P();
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
      for (auto& h : bank_.hypotheses()) h.f.recorder = nullptr;
  }

 private:

  // The steps of push_imu are always inlined: the compiler then sees the epoch as one function, as when it was
  // written as one, and makes the same inlining and FMA-contraction choices (-march=x86-64-v3): otherwise the
  // bank's log-likelihoods changed in their last bits, and the outputs with them.

  // ---------- the steps of an epoch ----------
  [[gnu::always_inline]] void push_imu_before_init(const ImuSample& s) {
    init_.track(s, have_last_ ? &last_ : nullptr);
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
  }

  [[gnu::always_inline]] StationaryInputs stationary_inputs() const {
    StationaryInputs in;
    in.handling = hd_.handling();
    if (bank_.best() >= 0) {
      const Filter<L>& fb = bank_.hypotheses()[bank_.best()].f;
      in.C_t_s = &fb.x.nav.C_t_s;
      in.b_a = &fb.x.b_a;
      in.v_ts_t = &fb.x.nav.v_ts_t;
    }
    in.fix_speed = gnss_.last_fix_speed();
    in.fix_speed_time = gnss_.last_fix_speed_time();
    return in;
  }

  [[gnu::always_inline]] void propagate(const ImuSample& s, double dt) {
    auto& hyps = bank_.hypotheses();
    for (std::size_t j = 0; j < hyps.size(); ++j) kin_v0_[j] = hyps[j].f.x.nav.v_ts_t;
    if (dt > cfg_.max_imu_gap_s) {
      ++sum_.imu_gaps;
      for (auto& h : hyps)
        if (h.active) bridge_gap(h.f, dt);
      epoch_.imu_gap = true;
    } else if (stat_.stationary()) {
      for (auto& h : hyps)
        if (h.active) hold_propagate(h.f, dt);
      bank_.pause(dt);  // a standstill tells the bank nothing: its time-out counts driving
    } else {
      ImuSample s1 = s;
      if (cfg_.imu_zoh) {  // sample k held over the interval: both ends take the earlier sample's values
        s1.f_is_s = last_.f_is_s;
        s1.omega_is_s = last_.omega_is_s;
      }
      for (auto& h : hyps)
        if (h.active) {
          const Vec3 v0 = h.f.x.nav.v_ts_t;
          h.f.propagate(last_, s1, pn_, qc_);
          h.a_ts_t = (h.f.x.nav.v_ts_t - v0) / dt;
        }
    }
    for (std::size_t j = 0; j < hyps.size(); ++j)
      if (hyps[j].active) hyps[j].record_kin(s.time, dt, kin_v0_[j], kin_keep_s_);
  }

  [[gnu::always_inline]] void renormalize() {
    ++epochs_since_renorm_;
    if (epochs_since_renorm_ >= cfg_.renormalize_every) {
      for (auto& h : bank_.hypotheses()) h.f.renormalize();
      epochs_since_renorm_ = 0;
    }
  }

  void process_pending(double t_now) {
    GnssFix fx;
    while (gnss_.next_due(t_now, fx)) {
      if (gnss_.drop_held_speed_course(fx)) ++sum_.gnss_held_speed_course;
      if (!initialized_) {
        gnss_.before_init(fx);
        if (!try_initialize(fx, t_now)) ++sum_.gnss_before_init;
        init_.after_fix(fx);
        continue;
      }
      for (auto& h : bank_.hypotheses())
        if (h.active) gnss_.apply(h, fx, t_now, stat_.stationary(), stat_.stationary_time());
      if constexpr (L::has_mount) feed_speed_scale(fx);
      if constexpr (L::has_mount) hd_.course_fix(t_now, fx, bank_.running());
      gnss_.applied(fx);
      last_fix_time_ = t_now;
      bank_.fix_applied();
      epoch_.gnss_update = true;
    }
  }

  bool try_initialize(const GnssFix& fx, double t_now) {
    InitialState st;
    if (!init_.initial_state(fx, t_now, gnss_.offset(), [this] { return gnss_.offset_sd(); }, st)) return false;
    sum_.level_from_quiet_window = st.level_from_quiet_window;
    bank_.start(st, bank_.size(gnss_.median_fix_interval()), t_now);
    kin_v0_.assign(bank_.hypotheses().size(), Vec3::Zero());
    initialized_ = true;
    sum_.initialized = true;
    sum_.init_time = t_now;
    sum_.init_from_positions = st.from_positions;
    last_pseudo_time_ = t_now;
    return true;
  }

  // Pseudo-observations: none of the vehicle's while the phone is handled; zero velocity and rotation while the
  // car stands still.
  [[gnu::always_inline]] void apply_pseudo_observations(const ImuSample& s) {
    if (s.time - last_pseudo_time_ >= 1.0 / cfg_.pseudo_rate_hz - 1e-6) {
      auto& hyps = bank_.hypotheses();
      const Vec3& gyro = s.omega_is_s;
      const double dtp = std::min(s.time - last_pseudo_time_, 1.0);
      last_pseudo_time_ = s.time;
      // Not while the bank runs: its hypotheses are weighed by their likelihoods, which need one noise model (the
      // consider noise depends on each hypothesis' own velocity and rates in its vehicle frame; seen: position-only
      // fixes, the bank settled on a hypothesis 66 deg off).
      consider_now_ = cfg_.lever_arm_consider && !bank_.running() && s.time - last_fix_time_ <= cfg_.consider_max_fix_gap;
      if (stat_.stationary()) {
        for (auto& h : hyps) {
          if (!h.active) continue;
          h.f.apply(models::zero_velocity(h.f.x, cfg_.zupt_sd), stat_gate3_, Model::Zupt);
          h.f.apply(models::zero_rotation(h.f.x, s.omega_is_s, cfg_.zaru_sd), stat_gate3_, Model::Zaru);
        }
      }
      if constexpr (L::has_mount) {
        if (!hd_.handling()) {
          const double kn = std::sqrt(std::max(1.0, 2.0 * cfg_.nhc_corr_time / dtp));
          consider_scale_ = kn * kn;
          const double kr = std::sqrt(std::max(1.0, 2.0 * cfg_.roll_corr_time / dtp));
          for (std::size_t j = 0; j < hyps.size(); ++j)
            if (hyps[j].active)
              apply_pseudo(hyps[j].f, gyro, cfg_.nhc_sd * kn, cfg_.roll_sd * kr);
        }
      }
    }
  }

  void apply_pseudo(Filter<L>& f, const Vec3& gyro, double nhc_sd, double roll_sd) {
    if (f.x.nav.v_ts_t.norm() >= cfg_.pseudo_min_speed) {
      // NHC and zero roll in one update (sequential processing at one linearization point, one pass over P);
      // the roll violation is correlated in distance, not time: at a standstill every update would repeat the same
      // measurement of the same (nonzero) roll, so none is made.
      if constexpr (L::has_axle) {
        // The lever-arm layout: the NHC at the rear axle with the axle block (l_x, l_z, k) as error states
        // (models::nhc_axle): the EKF itself shares each turn's residual between them, the mount and the heading.
        apply_nhc_roll(f, models::nhc_axle(f.x, gyro, nhc_sd), roll_sd);
      } else if (f.x.l_b.isZero() && f.x.slip_k == 0.0) {
        auto m = models::nhc(f.x, nhc_sd);
        if (consider_now_) m.R += consider_noise(f, gyro);
        apply_nhc_roll(f, m, roll_sd);
      } else {
        // The NHC at the rear axle, the phone the configured l_b ahead of it (models::nhc_lever_slip).
        auto m = models::nhc_lever_slip(f.x, gyro, f.x.slip_k, nhc_sd);
        if (consider_now_) m.R += consider_noise(f, gyro);
        apply_nhc_roll(f, m, roll_sd);
      }
      return;
    }
    if (!stat_.stationary()) f.apply(models::zero_roll(f.x, roll_sd), pseudo_gate1_, Model::Roll);
  }

  template <class Lin>
  void apply_nhc_roll(Filter<L>& f, const Lin& m, double roll_sd) {
    if (!stat_.stationary())
      f.apply_two(m, pseudo_gate2_, Model::Nhc, models::zero_roll(f.x, roll_sd), pseudo_gate1_, Model::Roll);
    else
      f.apply(m, pseudo_gate2_, Model::Nhc);
  }

  /// The NHC's noise for the lever arm and the side-slip taken as uncertain but not estimated (consider parameters,
  /// docs/conventions.md "Lever arm"): J P_lk J^T with J = [d h / d l_x, d h / d k] at their prior (lever_arm_sd_m,
  /// side_slip_sd_deg_per_g), scaled like the NHC's own noise for its correlation over nhc_corr_time_s
  /// (the factor 2 tau / dt of apply_pseudo_observations): a turn's unmodelled lateral velocity omega_z (l_x - k v_x^2) is one
  /// error for the whole turn, not a fresh one at every update.
  Eigen::Matrix2d consider_noise(const Filter<L>& f, const Vec3& gyro) const {
    const Eigen::Matrix2d J = lever_slip_J(f, gyro);
    return consider_scale_ * (J * P_lk0_ * J.transpose());
  }

  /// J = [d h / d l_x, d h / d k] of the NHC at the rear axle (models::nhc_lever_J_lx, nhc_slip_J_k).
  static Eigen::Matrix2d lever_slip_J(const Filter<L>& f, const Vec3& gyro) {
    Eigen::Matrix2d J;
    J.col(0) = models::nhc_lever_J_lx(f.x, gyro);
    J.col(1) = models::nhc_slip_J_k(f.x, gyro);
    return J;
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
    if (hd_.handling() || stat_.stationary() || !(y.speed >= cfg_.speed_min_speed)) return;
    if (s.time - last_speed_time_ < 1.0 / cfg_.speed_rate_hz - 1e-6) return;
    last_speed_time_ = s.time;
    const bool est = cfg_.speed_estimate_scale;
    const double scale_sd = est ? speed_scale_.sd() : cfg_.speed_scale_sd;
    const double y_true = est ? y.speed / (1.0 + speed_scale_.scale()) : y.speed;
    for (auto& h : bank_.hypotheses()) {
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
    if (!cfg_.speed_enabled || !cfg_.speed_estimate_scale || !fx.has_speed() || speed_hist_.empty() ||
        bank_.best() < 0)
      return;
    const double v_d = bank_.hypotheses()[bank_.best()].f.x.nav.v_ts_t.z();
    const double sd_g = gnss_.noise().speed(fx);
    scale_fixes_.push_back({fx.time - gnss_.offset(), std::sqrt(fx.speed * fx.speed + v_d * v_d), sd_g});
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

  // ---------- propagation without the strapdown ----------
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

  void bridge_gap(Filter<L>& f, double dt) {
    const MatN Phi = constant_velocity_step(f, dt);
    MatN Q = MatN::Zero();
    const double sv = 2.0 * dt, sa = 10.0 * kDeg * dt;
    Q.template block<3, 3>(L::V, L::V).diagonal().setConstant(sv * sv);
    Q.template block<3, 3>(L::PSI, L::PSI).diagonal().setConstant(sa * sa);
    Q.template block<3, 3>(L::R, L::R).diagonal().setConstant(sv * sv * dt * dt / 3.0);
    f.predict_with(last_.time + dt, Phi, Q);
  }

  // ---------- status and output ----------
  void finish_epoch(bool do_emit = true) {
    bank_.update(epoch_.time);
    Filter<L>& f = bank_.hypotheses()[bank_.best()].f;
    if (!bank_.running() && recorder_) {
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
    epoch_.hypothesis = bank_.running() ? bank_.best() : bank_.winner_index();
    epoch_.hypothesis_weight = bank_.weights()[bank_.best()];
    epoch_.handling_onset = handling_onset();
    if (hd_.handling()) {
      epoch_.status = NavStatus::Handling;
    } else if (bank_.running()) {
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
    const Filter<L>& f = bank_.hypotheses()[bank_.best()].f;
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
  double pseudo_gate2_ = 0, pseudo_gate1_ = 0, stat_gate3_ = 0;

  // the units
  Initializer init_;
  YawBank<L> bank_;
  StationaryDetector stat_;
  HandlingDetector<L> hd_;
  GnssPolicy<L> gnss_;

  bool initialized_ = false;
  bool have_last_ = false;
  ImuSample last_;
  double kin_keep_s_ = 3.5;   // s of propagation history kept (Hypothesis::kin)
  std::vector<Vec3> kin_v0_;  // each hypothesis' velocity before this epoch's propagation
  double last_pseudo_time_ = -1e300;
  int epochs_since_renorm_ = 0;

  // vehicle speed aiding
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
  // the lever arm and the side-slip when not estimated (consider_noise)
  Eigen::Matrix2d P_lk0_ = Eigen::Matrix2d::Identity();  // prior covariance of (l_x m, k rad per m/s^2)
  double consider_scale_ = 1.0;     // the NHC noise's correlation factor 2 tau / dt (consider_noise)
  bool consider_now_ = false;        // the lever arm and side-slip considered in this pseudo epoch's NHC
  double last_fix_time_ = -1e300;    // s: the newest fix handed to the filter (accepted or not)

  mutable NavEpoch epoch_;
  mutable bool derive_pending_ = false;  // epoch_'s derived outputs are stale (derive_now)
  NavSummary sum_;
  std::function<void(const NavEpoch&)> cb_;
  NavEpochSelect sel_;
  RowSchedule rows_;  // sel_.period_s
  StepRecorder<N>* recorder_ = nullptr;
};

}  // namespace
}  // namespace phonenav::nav
