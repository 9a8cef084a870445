// The GNSS policy: how a fix becomes updates of a hypothesis' filter. Noise from the fix's own accuracies or the
// configured defaults (FixNoise: eq. 6 with the accuracies), the chi-square gates and the re-acceptance after a
// run of rejections (gnss.reaccept_after), time-correlated position errors (gnss.pos_corr_time_s), fixes that only
// repeat the previous speed and course (held by a fused location: position only), fixes moved from the time they
// describe to the current epoch, and the GNSS time offset (time_offset.hpp: its estimate applied with hysteresis,
// its uncertainty as consider terms on position, speed and course). The fix's queue until the IMU reaches it is
// here too. The models themselves are models/gnss.hpp. Private to the navigator (src/nav/).
#pragma once

#include <Eigen/Cholesky>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <deque>
#include <vector>

#include "hypothesis.hpp"
#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/ekf.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/models/gnss.hpp"
#include "phonenav/time_offset.hpp"
#include "phonenav/types.hpp"

namespace phonenav::nav {

/// The accuracy-or-default rule: a fix's own accuracy (times gnss.acc_scale) when gnss.use_accuracy and it is given
/// (finite and positive), else the configured default.
struct FixNoise {
  bool use_accuracy = false;
  double acc_scale = 1.0;
  double pos_sd_h = 0.0, pos_sd_v = 0.0, speed_sd = 0.0;  // the defaults (m, m, m/s)

  static FixNoise from(const FilterConfig& c) {
    FixNoise n;
    n.use_accuracy = c.gnss_use_accuracy;
    n.acc_scale = c.gnss_acc_scale;
    n.pos_sd_h = c.gnss_pos_sd_h;
    n.pos_sd_v = c.gnss_pos_sd_v;
    n.speed_sd = c.gnss_speed_sd;
    return n;
  }
  double accuracy_or(double acc, double dflt) const {
    return use_accuracy && std::isfinite(acc) && acc > 0 ? acc * acc_scale : dflt;
  }
  /// Horizontal position 1-sigma as the position update uses it.
  double h(const GnssFix& fx) const { return accuracy_or(fx.h_acc, pos_sd_h); }
  double v(const GnssFix& fx) const { return accuracy_or(fx.v_acc, pos_sd_v); }
  double speed(const GnssFix& fx) const { return accuracy_or(fx.speed_acc, speed_sd); }
  /// NaN without an accuracy: models::gnss_course then takes speed SD / speed (eq. 6).
  double course(const GnssFix& fx) const { return accuracy_or(fx.course_acc, kNaN); }
};

/// The `gnss` section of FilterConfig that the policy uses (its defaults are there; build with from()).
struct GnssOptions {
  FixNoise noise;
  double gate_prob = 0.0;          // chi-square gate probability of position, speed and course (0: none)
  double reaccept_after = 0;       // rejections in a row after which a fix is applied ungated (0: never)
  double pos_corr_time = 0.0;      // s: correlation time of the fixes' position errors (0: white)
  bool use_speed = false, use_course = false;
  double course_min_speed = 0.0;   // m/s: course ignored below
  double max_lag = 0.0;            // s: a fix older than this against the last IMU sample is dropped
  double hold_pos_after_s = 0.0;   // s: positions not used after this long at a standstill
  double time_offset = 0.0;        // s: the configured offset (stamp minus the time the fix describes)
  bool estimate_time_offset = false;
  double time_offset_min = 0.0, time_offset_max = 0.0, time_offset_min_change = 0.0;  // s
  // The offset's fit takes the phone's forward lever arm and the axle's side-slip (time_offset.hpp) under the
  // NHC's priors: pseudo.lever_arm_x_m +- lever_arm_sd_m, 0 +- side_slip_sd_deg_per_g.
  double lever_prior_m = 0.0, lever_prior_sd_m = 2.0, slip_prior_sd = 5.0 * kDeg / 9.80665;

  static GnssOptions from(const FilterConfig& c) {
    GnssOptions o;
    o.noise = FixNoise::from(c);
    o.gate_prob = c.gnss_gate_prob;
    o.reaccept_after = c.gnss_reaccept_after;
    o.pos_corr_time = c.gnss_pos_corr_time;
    o.use_speed = c.use_gnss_speed;
    o.use_course = c.use_gnss_course;
    o.course_min_speed = c.gnss_course_min_speed;
    o.max_lag = c.gnss_max_lag;
    o.hold_pos_after_s = c.stat_hold_pos_after_s;
    o.time_offset = c.gnss_time_offset;
    o.estimate_time_offset = c.gnss_estimate_time_offset;
    o.time_offset_min = c.gnss_time_offset_min;
    o.time_offset_max = c.gnss_time_offset_max;
    o.time_offset_min_change = c.gnss_time_offset_min_change;
    o.lever_prior_m = c.lever_arm_b.x();
    o.lever_prior_sd_m = c.lever_arm_sd0;
    o.slip_prior_sd = c.side_slip_sd0;
    return o;
  }
};

/// The NIS and log-likelihood of a linearized measurement against the filter's P (flushed by the caller), not
/// applied: S = H P H^T + R over the model's blocks. For a gate on another noise than the update's.
template <class L, class Lin>
UpdateResult evaluate_update(const Filter<L>& f, const Lin& m) {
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

/// The offset estimator's options from the GNSS options (also those of merge_trip's look-ahead:
/// phonenav::time_offset_options).
inline TimeOffsetOptions time_offset_options_from(const GnssOptions& o) {
  TimeOffsetOptions to;
  to.min_s = o.time_offset_min;
  to.max_s = o.time_offset_max;
  to.min_speed = std::max(o.course_min_speed, 3.0);
  // 50 pairs (a minute of turning at 1 Hz): at 30 the RTK drive's first estimates were 0.22 +- 0.06 s and
  // 0.16 +- 0.09 s against the 0.10-0.15 s of the whole drive.
  to.min_pairs = 50;
  to.lever_prior_m = o.lever_prior_m;
  to.lever_prior_sd_m = o.lever_prior_sd_m;
  to.slip_prior_sd = o.slip_prior_sd;
  return to;
}

template <class L>
class GnssPolicy {
 public:
  static constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  static constexpr double kOffsetPriorSd = 1.0;  // s: the offset's SD before it is estimated

  GnssPolicy() = default;
  explicit GnssPolicy(const GnssOptions& o) : opt_(o) {
    gate3_ = o.gate_prob > 0.0 ? chi2_quantile(3, o.gate_prob) : 0.0;
    gate1_ = o.gate_prob > 0.0 ? chi2_quantile(1, o.gate_prob) : 0.0;
    toff_ = TimeOffsetEstimator(time_offset_options_from(o));
    offset_ = o.time_offset;
  }

  /// The offset found ahead of the filter (merge_trip's look-ahead over the trip's first minutes), before the first
  /// fix: used from the first fix by the rule update_offset applies to the online estimate, its SD the consider
  /// terms' until the online estimate is ready. Returns the estimate clamped to the range, NaN when not taken
  /// (invalid).
  double seed_offset(double est, double sd) {
    if (!std::isfinite(est) || !(sd > 0.0)) return kNaN;
    est = std::clamp(est, opt_.time_offset_min, opt_.time_offset_max);
    seed_sd_ = sd;
    if (significant(est, sd)) offset_ = est;
    return est;
  }

  const GnssOptions& options() const { return opt_; }
  const FixNoise& noise() const { return opt_.noise; }

  // ---------- the queue ----------
  /// A fix as pushed: the time offset's estimator takes its course (not while the phone is handled: its rotation
  /// is not the car's turn). The offset is estimated from the fixes' courses; a configuration that does not trust
  /// them (gnss.use_course false) does not estimate it either.
  void received(const GnssFix& fx, bool handling) {
    const bool course_used = opt_.use_course && fx.has_speed() && fx.has_course();
    if (opt_.estimate_time_offset && !handling && course_used) toff_.add_fix(fx);
    fix_has_course_ = fix_has_course_ || course_used;
  }
  void queue(const GnssFix& fx) { pending_.push_back(fx); }
  /// The next queued fix due at t_now: a fix waits until the IMU reaches the time it describes, its stamp minus
  /// the offset (offset < 0: early).
  bool next_due(double t_now, GnssFix& fx) {
    if (pending_.empty() || !(pending_.front().time - offset_ <= t_now + 1e-9)) return false;
    fx = pending_.front();
    pending_.pop_front();
    if (fx.has_speed()) {
      last_fix_speed_ = fx.speed;
      last_fix_speed_time_ = fx.time;
    }
    return true;
  }
  /// A fix before initialization: its time, for the fix interval (median_fix_interval).
  void before_init(const GnssFix& fx) {
    pre_fix_times_.push_back(fx.time);
    while (pre_fix_times_.size() > kFixTimesKept) pre_fix_times_.pop_front();
  }
  /// A fused location holds its speed and course between their updates (seen 1-2.5 s on phones): a fix repeating
  /// the previous fix's speed and course bit for bit measures them no more; applied again, a stale course pulls
  /// the velocity off the car's axis in every turn (the handling detector's forward test then fired on
  /// simulated drives with 2 s holds, and each false event lost the alignment). Its position is still used: the
  /// speed and course are set to NaN. True when held. Before initialization too: a held speed taken as fresh by the
  /// first update after it, 2.5 m/s behind a car speeding up, was gated out with the fresh ones after it, and the
  /// heading lost on a simulated drive.
  bool drop_held_speed_course(GnssFix& fx) {
    const bool sc = fx.has_speed() && fx.has_course();
    const bool held = sc && have_sc_prev_ && fx.speed == sc_prev_speed_ && fx.course == sc_prev_course_;
    if (sc) {
      sc_prev_speed_ = fx.speed;
      sc_prev_course_ = fx.course;
      have_sc_prev_ = true;
    }
    if (held) {
      fx.speed = kNaN;
      fx.course = kNaN;
    }
    return held;
  }
  /// After the fix was applied to every hypothesis.
  void applied(const GnssFix& fx) {
    if (fx.has_position()) last_pos_fix_time_ = fx.time;
  }

  // ---------- one fix, one hypothesis ----------
  /// At a standstill (`stationary`, for `stationary_time` s) the measured speed is replaced by the zero-velocity
  /// update, and after gnss.hold_pos_after_s the position too.
  void apply(Hypothesis<L>& hy, const GnssFix& fx, double t_now, bool stationary, double stationary_time) const {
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
    if (fx.has_position() && !(stationary && stationary_time > opt_.hold_pos_after_s)) {
      double lat = fx.lat, lon = fx.lon, alt = fx.alt;
      if (lag != 0.0) {
        const earth::Radii R = earth::radii(lat);
        lat += dD.x() / (R.R_N + alt);
        lon += dD.y() / ((R.R_E + alt) * std::cos(lat));
        alt -= dD.z();
      }
      const double sh = opt_.noise.h(fx);
      const double sv = opt_.noise.v(fx);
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
      if (opt_.pos_corr_time > 0.0 && std::isfinite(last_pos_fix_time_) && fx.time > last_pos_fix_time_)
        inflate = std::max(1.0, 2.0 * opt_.pos_corr_time / (fx.time - last_pos_fix_time_));
      bool gated_out = false;
      if (inflate > 1.0 && m.valid) {
        f.flush_predict();
        gated_out = gate3_ > 0.0 && !(evaluate_update(f, m).nis <= gate3_);
        m.R *= inflate;
      }
      if (opt_.reaccept_after > 0 && c.rejected_run >= opt_.reaccept_after && m.valid) {
        // No lock-out (config.hpp gnss_reaccept_after): widen the position covariance by the residual, then
        // apply this fix ungated.
        f.flush_predict();
        f.inflate_diagonal_sq(L::R, m.r);
        if (f.apply(m, 0.0, Model::Position).applied) ++c.reaccepted;
      } else if (gated_out) {
        // Not applied; counted like an update the filter gated out, with the NIS and likelihood under the noise it
        // uses (a gated-out fix still scores the yaw hypotheses, as ErrorStateEkf::update reports it).
        f.count(evaluate_update(f, m), Model::Position);
      } else {
        f.apply(m, inflate > 1.0 ? 0.0 : gate3_, Model::Position);
      }
    }
    const double ss = opt_.noise.speed(fx);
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
    if (opt_.use_speed && fx.has_speed() && !stationary) {
      auto ms = models::gnss_speed(f.x, speed, ss_c);
      ModelCounter& cs = f.counters[static_cast<int>(Model::Speed)];
      if (opt_.reaccept_after > 0 && cs.rejected_run >= opt_.reaccept_after && ms.valid) {
        // No lock-out of the speed either, as of the position: the horizontal velocity covariance widened by the
        // residual, this speed applied ungated. Seen on a 10-hour simulated drive: after a handling event every
        // speed was gated out for minutes while the estimate ran to 264 m/s with the car at a standstill, the
        // mount was re-estimated from that velocity 100 deg off, and the position was lost by 150 km for hours.
        // The speed does not depend on the yaw: a wrong hypothesis of the bank is not helped by it.
        f.flush_predict();
        f.inflate_diagonal_sq(L::V, Vec3(ms.r(0), ms.r(0), 0.0));
        if (f.apply(ms, 0.0, Model::Speed).applied) ++cs.reaccepted;
      } else {
        f.apply(ms, gate1_, Model::Speed);
      }
    }
    if (opt_.use_course && fx.has_course() && fx.has_speed() && fx.speed >= opt_.course_min_speed) {
      const double sc = opt_.noise.course(fx);
      auto mc = models::gnss_course(f.x, course, speed, ss, sc, opt_.course_min_speed);
      if (sd_d > 0.0) mc.R(0, 0) += crate * crate * sd_d * sd_d;
      f.apply(mc, gate1_, Model::Course);
    }
  }

  // ---------- the time offset ----------
  /// An IMU sample for the offset's estimator (when estimated), then the offset in use brought to the estimate
  /// (update_offset). Not while the phone is handled: its rotation is not the car's turn (seen: estimates jumping
  /// between -0.5 and 1.8 s after an event on a drive with fixes on time, and the offset in use ending at -0.48 s).
  void track_imu(const ImuSample& s, bool handling, std::vector<Hypothesis<L>>& hyps) {
    if (!opt_.estimate_time_offset) return;
    if (handling) {
      toff_interrupted_ = true;
    } else {
      if (toff_interrupted_) toff_.interrupt();
      toff_interrupted_ = false;
      toff_.add_imu(s);
      update_offset(hyps);
    }
  }

  /// The offset in use follows the estimate once it is known (TimeOffsetEstimator::ready) and differs from the
  /// configured value by more than 3 SD and gnss.time_offset_min_change_s; once applied it follows the estimate in
  /// steps of at least max(SD / 2, 0.02 s) and returns to the configured value only when the estimate comes within
  /// half of min_change of it. The hysteresis matters: on the RTK drive the estimate hovers about 0.13 s with an
  /// optimistic SD of 0.01-0.02 s, and a single threshold switched the offset on and off 28 times, each switch
  /// moving every filter's position by v * 0.15 s (0.93 m RMS against the reference, 0.15 m without).
  void update_offset(std::vector<Hypothesis<L>>& hyps) {
    if (!toff_.ready()) return;
    const double est = std::clamp(toff_.estimate(), opt_.time_offset_min, opt_.time_offset_max);
    const double sd = toff_.sd();
    const bool applied = offset_ != opt_.time_offset;
    const bool keep = applied && std::abs(est - opt_.time_offset) > 0.5 * opt_.time_offset_min_change;
    const double target = significant(est, sd) || keep ? est : opt_.time_offset;
    const double delta = target - offset_;
    const bool revert = applied && target == opt_.time_offset;  // always taken, however small
    if (!revert && !(std::abs(delta) > std::max(0.5 * sd, 0.02))) return;
    offset_ = target;
    for (auto& h : hyps) {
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
    if (!opt_.estimate_time_offset) return 0.0;
    // Fixes without speed and course (position-only logs): the estimator has nothing to work with and will never
    // know the offset; the prior would discount every position along the track for the whole trip.
    if (!fix_has_course_) return 0.0;
    // Once estimated, its SD (an estimate below gnss.time_offset_min_change_s is judged on time, not off by it: on
    // the RTK drive the 0.13 s it finds is the course's lag behind positions on time, and counting it discounted
    // the positions along the track, 0.58 m RMS against the RTK positions instead of 0.15 m).
    if (toff_.ready()) return toff_.sd();
    // Fixes too sparse for the estimator's course pairs (0.2 Hz): it will never know the offset, and the prior
    // would discount every speed and course in a manoeuvre (seen: 32 of 107 positions gated out at 0.2 Hz).
    if (std::isfinite(seed_sd_)) return seed_sd_;  // found ahead (seed_offset)
    return median_fix_interval() > 3.0 ? 0.0 : kOffsetPriorSd;
  }

  /// The median interval of the fixes before initialization (the last kFixTimesKept), 0 when fewer than two.
  double median_fix_interval() const {
    std::vector<double> d;
    for (std::size_t i = 1; i < pre_fix_times_.size(); ++i) d.push_back(pre_fix_times_[i] - pre_fix_times_[i - 1]);
    if (d.empty()) return 0.0;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  }

  double offset() const { return offset_; }  // s: the GNSS time offset in use
  const TimeOffsetEstimator& offset_estimator() const { return toff_; }
  double last_fix_speed() const { return last_fix_speed_; }
  double last_fix_speed_time() const { return last_fix_speed_time_; }

 private:
  static constexpr std::size_t kFixTimesKept = 6;  // fix times before initialization (median_fix_interval)

  GnssOptions opt_;
  double gate3_ = 0.0, gate1_ = 0.0;  // chi-square gates of the position (3 dof), speed and course (1 dof)
  std::deque<GnssFix> pending_;
  TimeOffsetEstimator toff_;
  bool toff_interrupted_ = false;  // the estimator was not fed during a handling event
  bool fix_has_course_ = false;    // a fix with speed and course was seen (offset_sd)
  double sc_prev_speed_ = kNaN, sc_prev_course_ = kNaN;  // the previous applied fix's speed and course
  bool have_sc_prev_ = false;
  double offset_ = 0.0;  // the GNSS time offset in use (s)
  double seed_sd_ = kNaN;  // s: SD of the offset found ahead (seed_offset); NaN: none

  /// An estimate (est, sd) replaces the configured offset when it differs from it by more than 3 SD and
  /// gnss.time_offset_min_change_s (the look-ahead's seed and the online estimate alike).
  bool significant(double est, double sd) const {
    const double change = std::abs(est - opt_.time_offset);
    return change > 3.0 * sd && change > opt_.time_offset_min_change;
  }
  double last_fix_speed_ = kNaN, last_fix_speed_time_ = -1e300;
  double last_pos_fix_time_ = kNaN;  // the last fix with a position applied (gnss.pos_corr_time_s)
  std::deque<double> pre_fix_times_;
};

}  // namespace phonenav::nav
