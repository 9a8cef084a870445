// The handling detector: the phone picked up, turned or put back relative to the car (docs/handling.md). Its
// triggers: the phone's rates about the horizontal and the vertical, its accumulated tilt and yaw acceleration
// (where the car is slow: a car's own rates are bounded there), the velocity's direction in the phone frame moving
// (the forward test) and the phone's yaw against the car's course (relative_yaw.hpp). Then the event's onset
// (where the statistics first departed), its end (quiet for handling.settle_s) and the re-initialization of the
// mount: from the velocity (moving), kept from before the event (the car did not move), or left as it was when the
// phone did not turn relative to the car ("unturned": estimate and covariance kept). The covariance edits are the
// filter's named operations (Filter::inflate_diagonal, reset_mount), which the smoother's recorder sees.
// Aligned layout only (the standard filter has no mount to lose). Private to the navigator (src/nav/).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <deque>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "hypothesis.hpp"
#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/error_state.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/relative_yaw.hpp"
#include "phonenav/ring_buffer.hpp"
#include "phonenav/so3.hpp"

namespace phonenav::nav {

/// The `handling` section of FilterConfig (defaults there; build with from()), with the IMU noise the thresholds
/// are raised by and the initialization's SDs the re-estimated mount takes.
struct HandlingOptions {
  bool enabled = false;
  double start_time = 0.0;     // s: no detection before
  double rate_h = 0.0, rate_v = 0.0;  // rad/s: horizontal, vertical rate thresholds
  double accel_v = 0.0;        // rad/s^2: yaw acceleration
  double acc_v = 0.0, acc_h = 0.0;    // m/s^2: vertical force deviation, horizontal force
  double forward = 0.0;        // rad: the forward test's angle
  double forward_lag_s = 0.0, forward_speed = 0.0;  // s, m/s
  bool force_triggers = false; // the force tests trigger (else they only delay the end)
  double no_turn = 0.0;        // rad: below, the phone did not turn relative to the car ("unturned")
  double smooth_s = 0.0;       // s: averaging window of the rates and forces
  double end_rate_h = 0.0, end_acc_v = 0.0, settle_s = 0.0;  // the event's end
  double still_dist = 0.0;     // m: the car did not move
  double same_deg = 0.0;       // rad: a new mount this close keeps the old estimate
  double lookback_s = 0.0;     // s: the onset at most this far back
  double onset_fraction = 0.0, onset_margin_s = 0.0;
  double gyro_arw = 0.0, acc_vrw = 0.0;  // the IMU's white noise (thresholds above the averages' noise)
  double min_speed = 0.0;      // m/s: a course from the velocity at least this fast (init.min_speed_mps)
  double vehicle_level_sd = 0.0, course_sd = 0.0;  // rad: the re-estimated vehicle attitude's SDs (init)
  // The phone's lever arm it is put back to when it moved (lever-arm layout): the configured one and its priors.
  Vec3 lever_arm_b = Vec3::Zero();
  double lever_sd_x = 0.0, lever_sd_z = 0.0;  // m
  RelativeYawOptions rel_yaw;

  static HandlingOptions from(const FilterConfig& c) {
    HandlingOptions o;
    o.enabled = c.handling_enabled;
    o.start_time = c.hd_start_time;
    o.rate_h = c.hd_rate_h;
    o.rate_v = c.hd_rate_v;
    o.accel_v = c.hd_accel_v;
    o.acc_v = c.hd_acc_v;
    o.acc_h = c.hd_acc_h;
    o.forward = c.hd_forward;
    o.forward_lag_s = c.hd_forward_lag_s;
    o.forward_speed = c.hd_forward_speed;
    o.force_triggers = c.hd_force_triggers;
    o.no_turn = c.hd_no_turn;
    o.smooth_s = c.hd_smooth_s;
    o.end_rate_h = c.hd_end_rate_h;
    o.end_acc_v = c.hd_end_acc_v;
    o.settle_s = c.hd_settle_s;
    o.still_dist = c.hd_still_dist;
    o.same_deg = c.hd_same_deg;
    o.lever_arm_b = c.lever_arm_b;
    o.lever_sd_x = c.lever_arm_sd0;
    o.lever_sd_z = c.lever_arm_z_sd0;
    o.lookback_s = c.hd_lookback_s;
    o.onset_fraction = c.hd_onset_fraction;
    o.onset_margin_s = c.hd_onset_margin_s;
    o.gyro_arw = c.gyro_arw;
    o.acc_vrw = c.acc_vrw;
    o.min_speed = c.init_min_speed;
    o.vehicle_level_sd = c.init_vehicle_level_sd;
    o.course_sd = c.init_course_sd;
    o.rel_yaw.threshold = c.hd_rel_yaw;
    o.rel_yaw.horizon_s = c.hd_rel_yaw_horizon_s;
    return o;
  }
};

template <class L>
class HandlingDetector {
 public:
  HandlingDetector() = default;
  explicit HandlingDetector(const HandlingOptions& o) : opt_(o), rel_yaw_(o.rel_yaw) {}

  bool handling() const { return handling_; }
  double onset() const { return onset_; }  // the current event's estimated start (NaN outside one)
  long events() const { return events_; }
  const std::vector<HandlingRecord>& records() const { return records_; }  // the first kMaxHandlingRecords

  /// A fix's course for the relative-yaw test (not while the bank runs).
  void course_fix(double t, const GnssFix& fx, bool bank_running) {
    if (opt_.enabled && !bank_running && fx.has_course() && fx.has_speed()) rel_yaw_.add_course(t, fx.course, fx.speed);
  }

  /// One IMU epoch of the aligned filter, after its GNSS: hyps and best are the bank's hypotheses and the most
  /// likely one; mount_converged: the mount has converged once (NavSummary::mount_converged_time); offset_sd()
  /// the GNSS time offset's SD (GnssPolicy::offset_sd), asked only when the car's course changes.
  template <class OffsetSd>
  void update(const ImuSample& s, double dt, std::vector<Hypothesis<L>>& hyps, int best, bool bank_running,
              bool mount_converged, const OffsetSd& offset_sd) {
    // Not while the bank runs: the phone's tilt is still settling (its error times the yaw rate looks like a
    // horizontal rotation), and there is no single mount to lose yet.
    if (!opt_.enabled || best < 0 || bank_running || !(dt > 0.0) || s.time < opt_.start_time) {
      departed_since_ = kNaN;
      return;
    }
    const Filter<L>& fb = hyps[best].f;
    // Snapshots of every hypothesis' filter every 0.25 s, kept 1.5 s: the vehicle attitude from before the
    // phone started to move (the detector fires a little after). The filters are copied as they are; the
    // attitudes and their covariances (a propagation of the deferred span each) are derived from the oldest
    // only when an event starts (start()). The oldest snapshot's storage is reused.
    if (!handling_ && (snaps_.empty() || s.time - snaps_.back().t >= 0.25)) {
      Snapshot sn;
      if (snaps_.size() >= 7) {
        sn = std::move(snaps_.front());
        snaps_.pop_front();
      }
      sn.t = s.time;
      sn.f.clear();
      for (const auto& h : hyps) sn.f.push_back(h.f);
      snaps_.push_back(std::move(sn));
    }
    const Vec3 w_t = fb.x.nav.C_t_s * (s.omega_is_s - fb.x.b_g);
    const Vec3 f_t = fb.x.nav.C_t_s * (s.f_is_s - fb.x.b_a);
    rel_yaw_.add_rate(s.time, w_t.z(), dt);
    if (!std::isfinite(det_first_t_)) det_first_t_ = s.time;
    det_.push_back({s.time, w_t, f_t});
    const double T = opt_.smooth_s;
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
    if (tilt_.empty()) tilt_first_t_ = s.time;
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
    const double fwd = mount_converged ? forward_change(s.time, fb, offset_sd) : 0.0;
    const int n1 = det_n1_, n0 = det_n0_;
    const Vec3 w1 = det_w1_ / n1, f1 = det_f1_ / n1, w0 = det_w0_;
    const double g = earth::gravity_down(fb.x.nav.lat, fb.x.nav.h);
    const double rate_h = w1.head<2>().norm(), rate_v = std::abs(w1.z());
    const double acc_v = std::abs(f1.z() + g), acc_h = f1.head<2>().norm();
    const double yaw_acc = n0 > 0 ? std::abs(w1.z() - w0.z() / n0) / T : 0.0;
    // Thresholds above the sensor noise of the averages: 3 SDs of the white noise of one sample (the configured
    // random walks over this dt) over the n1 averaged samples.
    // They depend on dt and the window counts only: computed again when one of them changes (the same values).
    if (!(dt == thr_dt_ && n1 == thr_n1_ && n0 == thr_n0_)) {
      thr_dt_ = dt;
      thr_n1_ = n1;
      thr_n0_ = n0;
      thr_sw_ = 3.0 * opt_.gyro_arw / std::sqrt(dt * n1);
      thr_sf_ = 3.0 * opt_.acc_vrw / std::sqrt(dt * n1);
      thr_swd_ = n0 > 0 ? 3.0 * opt_.gyro_arw / std::sqrt(dt) * std::sqrt(1.0 / n1 + 1.0 / n0) / T : 0.0;
    }
    const double sw = thr_sw_, sf = thr_sf_, swd = thr_swd_;
    const char* trig = nullptr;
    if (!std::isfinite(tilt_thr_)) tilt_thr_ = opt_.rate_h * T + 3.0 * opt_.gyro_arw * std::sqrt(4.0 * T);
    const double tilt_thr = tilt_thr_;
    double trig_window = T;  // the averaging window of the test that fired
    // The IMU's own tests (a car's rates are bounded) only where the car is slow: at speed its own rotation is not
    // bounded tightly enough (the paper's trajectory rolls at 26 deg/s and yaws at 200 deg/s), and there the
    // forward and relative-yaw tests measure the phone's rotation relative to the car directly.
    // Each only once its averaging windows are full (2 smooth_s of samples; the accumulated tilt 4): a partial
    // window averages a sample or two, and a phone rattling at 12 Hz in a loose holder fired `rotation` on the
    // first sample after the bank (synthetic; tests/test_handling_detector.cpp).
    const bool slow = fb.x.nav.v_ts_t.norm() < opt_.forward_speed && s.time - det_first_t_ >= 2.0 * T - 0.5 * dt;
    const bool tilt_full = s.time - tilt_first_t_ >= 4.0 * T - 0.5 * dt;  // `slow`: the car slow, windows full
    if (slow && rate_h > opt_.rate_h + sw) trig = "rotation";
    else if (slow && tilt_full && tilt_sum_.norm() > tilt_thr) trig = "rotation", trig_window = 4.0 * T;
    else if (slow && rate_v > opt_.rate_v + sw) trig = "yaw_rate";
    else if (slow && yaw_acc > opt_.accel_v + swd) trig = "yaw_accel", trig_window = 2.0 * T;
    else if (fwd > opt_.forward) trig = "forward", trig_window = opt_.forward_lag_s;
    else if (opt_.force_triggers && acc_v > opt_.acc_v + sf) trig = "vertical_force";
    else if (opt_.force_triggers && acc_h > opt_.acc_h + sf) trig = "horizontal_force";
    else if (rel_yaw_.fired()) trig = "relative_yaw", trig_window = opt_.lookback_s;
    if (!handling_) {
      // The onset: the run of epochs before the detection in which the horizontal rate, the vertical force
      // deviation or the yaw acceleration exceeded onset_fraction of its threshold (docs/handling.md, "Rows inside
      // an event before detection"). Not the yaw rate or the horizontal force: a car's own turns and braking.
      const double fr = opt_.onset_fraction;
      const bool departed = rate_h > fr * opt_.rate_h + sw || acc_v > fr * opt_.acc_v + sf ||
                            yaw_acc > fr * opt_.accel_v + swd;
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
        const double onset = std::max(t0 - W - opt_.onset_margin_s, s.time - std::max(0.0, opt_.lookback_s));
        start(trig, s.time, std::min(onset, s.time), hyps);
      }
      return;
    }
    hd_dist_ += fb.x.nav.v_ts_t.template head<2>().norm() * dt;
    const bool quiet = !trig && rate_h < opt_.end_rate_h + sw && acc_v < opt_.end_acc_v + sf &&
                       yaw_acc < 0.5 * opt_.accel_v + swd;
    if (!quiet) {
      quiet_since_ = kNaN;
      return;
    }
    if (!std::isfinite(quiet_since_)) quiet_since_ = s.time;
    if (s.time - quiet_since_ >= opt_.settle_s) try_reinit(s.time, hyps, best);
  }


 private:
  /// Vehicle attitude and its covariance (eq. 17, error_state.hpp vehicle_attitude_cov) of a filter.
  static void vehicle_attitude(const Filter<L>& f, Mat3& C_t_b, Mat3& Ptb) {
    C_t_b = f.x.C_t_b();
    Ptb = vehicle_attitude_cov<L>(f.x.nav.C_t_s, f.current_P());
  }

  /// rad: the angle between the velocity's direction in the phone frame now and hd_forward_lag_s ago (0 when
  /// either is slower than forward_speed or missing), less 3 times the larger of the two epochs' phone-attitude
  /// and velocity-direction SDs: the filter's own corrections of an attitude still converging (the yaw after the
  /// bank) turn u as much as they are uncertain. The car's course rate (the velocity's, between samples: not the
  /// phone's, which a handled phone raises) enters the velocity direction's SD through the GNSS time offset's
  /// uncertainty: fixes d late pull the velocity towards the course of d ago, course_rate * d behind the car's (the
  /// P of the filter does not know it: the offset is not a state). Without it, fixes 1-2 s late with the offset not
  /// yet estimated raised `forward` in the first turns of simulated drives, and each false event lost the alignment.
  template <class OffsetSd>
  double forward_change(double t, const Filter<L>& f, const OffsetSd& offset_sd) {
    const Vec3& v = f.x.nav.v_ts_t;
    if (fwd_hist_.empty() || t - fwd_hist_.back().t >= 0.1 - 1e-9) {
      const double sp = v.norm();
      const double course = std::atan2(v.y(), v.x());
      const bool prev = !fwd_hist_.empty() && std::isfinite(fwd_hist_.back().course) && t > fwd_hist_.back().t;
      const double crate = prev && sp >= opt_.forward_speed
                               ? std::abs(wrap_pi(course - fwd_hist_.back().course)) / (t - fwd_hist_.back().t)
                               : 0.0;
      // sqrt(trace) bounds the largest principal SD of the attitude; the velocity's direction SD is |dv| / |v|.
      const double so = crate > 0.0 ? crate * offset_sd() : 0.0;  // offset_sd may sort the fix intervals
      const double sd = std::sqrt(f.ekf.P.template block<3, 3>(L::PSI, L::PSI).trace() +
                                  f.ekf.P.template block<3, 3>(L::V, L::V).trace() / std::max(sp * sp, 1e-6) +
                                  so * so);
      if (sp < opt_.forward_speed) fwd_slow_t_ = t;
      fwd_hist_.push_back({t, sp >= opt_.forward_speed ? Vec3(f.x.nav.C_t_s.transpose() * v / sp)
                                                          : Vec3::Constant(kNaN), sd,
                           sp >= opt_.forward_speed ? course : kNaN});
      fwd_angle_valid_ = false;
    }
    while (fwd_hist_.size() > 1 && fwd_hist_[1].t <= t - opt_.forward_lag_s) {
      fwd_hist_.pop_front();
      fwd_angle_valid_ = false;
    }
    const FwdSample& a = fwd_hist_.front();
    const FwdSample& b = fwd_hist_.back();
    if (t - a.t < opt_.forward_lag_s - 1e-9 || !a.u.allFinite() || !b.u.allFinite()) return 0.0;
    // Only over a window the car drove through: below forward_speed it may have stopped and reversed (its velocity
    // then points backwards along the same axis, 180 deg from before, with the phone fixed). Seen: fixes 2 s late,
    // the offset not yet known, the filter's velocity reversed as the car started off and `forward` fired.
    if (fwd_slow_t_ >= a.t) return 0.0;
    // A function of the window's two ends alone, which change every 0.1 s: kept until they do.
    if (!fwd_angle_valid_) {
      fwd_angle_ = std::acos(std::clamp(a.u.dot(b.u), -1.0, 1.0)) - 3.0 * std::max(a.sd, b.sd);
      fwd_angle_valid_ = true;
    }
    return fwd_angle_;
  }

  void start(const char* trigger, double t, double onset, const std::vector<Hypothesis<L>>& hyps) {
    handling_ = true;
    onset_ = onset;
    departed_since_ = kNaN;
    quiet_since_ = kNaN;
    hd_dist_ = 0.0;
    rel_yaw_.reset();
    fwd_hist_.clear();
    fwd_angle_valid_ = false;
    // The oldest snapshot (about 1.5 s before detection) holds the vehicle attitude before the phone moved.
    pre_C_t_b_.clear();
    pre_P_tb_.clear();
    pre_C_t_s_.clear();
    pre_course_.clear();
    // The relative-yaw test fires after the phone turned, at some time since its reference: the snapshots may
    // already hold the turned phone, so none is taken (the re-estimation waits for a velocity).
    if (!snaps_.empty() && snaps_.front().f.size() == hyps.size() && std::string(trigger) != "relative_yaw") {
      for (const Filter<L>& f : snaps_.front().f) {
        Mat3 C, P;
        vehicle_attitude(f, C, P);
        pre_C_t_b_.push_back(C);
        pre_P_tb_.push_back(P);
        pre_C_t_s_.push_back(f.x.nav.C_t_s);
        const Vec3& v = f.x.nav.v_ts_t;
        pre_course_.push_back(v.head<2>().norm() >= opt_.min_speed ? std::atan2(v.y(), v.x()) : kNaN);
      }
    }
    snaps_.clear();
    ++events_;
    if (records_.size() < NavSummary::kMaxHandlingRecords) {
      HandlingRecord r;
      r.t_start = t;
      r.t_onset = onset;
      r.trigger = trigger;
      records_.push_back(r);
    }
  }

  /// Re-estimates the mount once the phone is at rest again. The phone's own attitude was tracked through the
  /// event by the strapdown; what is lost is the phone-to-vehicle rotation. The vehicle attitude is taken from the
  /// velocity (yaw = course of v, pitch = its climb angle, roll 0) when the car is moving, or kept from before the
  /// event when it has not moved; the mount is then C_b_s = C_b_t C_t_s with the covariance of init (the vehicle
  /// attitude error independent of the phone's: dpsi_sb = C_s_t (dpsi_tb - dpsi_ts)). A car that moved but is now
  /// too slow for a course waits (status stays `handling`).
  void try_reinit(double t, std::vector<Hypothesis<L>>& hyps, int best) {
    const Filter<L>& fb = hyps[best].f;
    const Vec3& v = fb.x.nav.v_ts_t;
    const double speed = v.head<2>().norm();
    const bool moving = speed >= opt_.min_speed;
    const bool still = !moving && hd_dist_ < opt_.still_dist && pre_C_t_b_.size() == hyps.size();
    HandlingRecord* rec = records_.empty() || std::isfinite(records_.back().t_reinit) ? nullptr
                                                                                                : &records_.back();
    if (rec && !std::isfinite(rec->t_quiet)) rec->t_quiet = t - opt_.settle_s;
    if (!moving && !still) return;  // wait for speed
    double change_best = kNaN, rel_best = kNaN;
    bool kept_best = false, unturned_best = false;
    for (std::size_t j = 0; j < hyps.size(); ++j) {
      if (!hyps[j].active) continue;
      Filter<L>& f = hyps[j].f;
      f.flush_predict();
      Mat3 C_t_b, Ptb = Mat3::Zero();
      if (moving) {
        const double yaw = std::atan2(v.y(), v.x()), pitch = std::atan2(-v.z(), speed);
        C_t_b = dcm_from_euler(0.0, pitch, yaw);
        const double vl = opt_.vehicle_level_sd, cs = opt_.course_sd, ps = 2.0 * kDeg;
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
      const double rel = relative_rotation(j, f, moving, still, hyps.size());
      const bool unturned = rel < opt_.no_turn;
      const bool keep = unturned || change < opt_.same_deg;
      if (unturned) {
        // The event changed nothing the filter knows: estimate and covariance stay as they are.
      } else if (keep) {
        // Put back as it was (within the vehicle attitude's accuracy): the old estimate is the better one.
        f.inflate_diagonal(L::MNT, Vec3::Constant(change * change + kDeg * kDeg));
      } else {
        f.reset_mount(C_b_s_new, Ptb);
        // A phone put down at another angle was put down at another place: the estimated lever arm is the old
        // place's (the side-slip, the car's, is kept).
        if constexpr (L::has_axle) f.reset_lever_arm(opt_.lever_arm_b, opt_.lever_sd_x, opt_.lever_sd_z);
      }
      if (static_cast<int>(j) == best) {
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
    fwd_angle_valid_ = false;
    tilt_.clear();
    tilt_sum_.setZero();
  }

  /// rad: the rotation of hypothesis j's phone relative to the car since the pre-event snapshot (NaN without one,
  /// or when the car's turn is unknown: it moved, but its course before the event was not measured).
  double relative_rotation(std::size_t j, const Filter<L>& f, bool moving, bool still, std::size_t n_hyps) const {
    if (pre_C_t_s_.size() != n_hyps || pre_course_.size() != n_hyps) return kNaN;
    double turn = kNaN;
    if (still) turn = 0.0;
    else if (moving && std::isfinite(pre_course_[j]))
      turn = wrap_pi(std::atan2(f.x.nav.v_ts_t.y(), f.x.nav.v_ts_t.x()) - pre_course_[j]);
    if (!std::isfinite(turn)) return kNaN;
    const Mat3 C_t_b = Rz(turn) * pre_C_t_b_[j];
    return rotation_angle_between(C_t_b.transpose() * f.x.nav.C_t_s, pre_C_t_b_[j].transpose() * pre_C_t_s_[j]);
  }

  struct DetSample {
    double t;
    Vec3 w, f;  // bias-corrected rate and specific force resolved in t
  };
  struct Snapshot {
    double t = 0.0;
    std::vector<Filter<L>> f;  // every hypothesis' filter at t
  };
  struct FwdSample {
    double t;
    Vec3 u;     // velocity direction in s (NaN when slow)
    double sd;  // rad, its 1-sigma bound from the filter
    double course;  // rad, the velocity's course (NaN when slow)
  };

  HandlingOptions opt_;
  RingBuffer<DetSample> det_;
  Vec3 det_w1_ = Vec3::Zero(), det_f1_ = Vec3::Zero(), det_w0_ = Vec3::Zero();  // sums, see update
  int det_n1_ = 0, det_n0_ = 0;  // det_[0, n0) are older than T, det_[n0, n0 + n1) within T
  int det_since_exact_ = 0;
  double thr_dt_ = kNaN, thr_sw_ = 0.0, thr_sf_ = 0.0, thr_swd_ = 0.0;  // update's noise thresholds for
  int thr_n1_ = -1, thr_n0_ = -1;                                      // (dt, n1, n0)
  double tilt_thr_ = kNaN;  // the accumulated tilt's threshold (a constant of the options)
  RingBuffer<std::pair<double, Eigen::Vector2d>> tilt_;  // (time, horizontal rotation increment) over 4 windows
  Eigen::Vector2d tilt_sum_ = Eigen::Vector2d::Zero();
  double det_first_t_ = kNaN, tilt_first_t_ = kNaN;  // the first sample of det_ and of tilt_ (windows full)
  RelativeYaw rel_yaw_;  // the phone's rotation about the vertical relative to the car's course
  RingBuffer<FwdSample> fwd_hist_;  // every 0.1 s (forward_change)
  double fwd_angle_ = 0.0;          // forward_change's angle between fwd_hist_'s ends, valid while
  bool fwd_angle_valid_ = false;    // fwd_hist_ is unchanged
  double fwd_slow_t_ = -std::numeric_limits<double>::infinity();  // the last sample below forward_speed
  std::deque<Snapshot> snaps_;
  std::vector<Mat3> pre_C_t_b_, pre_P_tb_, pre_C_t_s_;
  std::vector<double> pre_course_;
  bool handling_ = false;
  double onset_ = kNaN;           // the current event's estimated start
  double departed_since_ = kNaN;  // before detection: start of the run of epochs above the onset thresholds
  double quiet_since_ = kNaN;
  double hd_dist_ = 0.0;
  long events_ = 0;                      // every detected event
  std::vector<HandlingRecord> records_;  // the first NavSummary::kMaxHandlingRecords of them
};

}  // namespace phonenav::nav
