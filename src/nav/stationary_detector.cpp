// The stationary-vehicle detector. See stationary_detector.hpp.
#include "stationary_detector.hpp"

#include <algorithm>
#include <cmath>

namespace phonenav::nav {

StationaryOptions StationaryOptions::from(const FilterConfig& c) {
  StationaryOptions o;
  o.enabled = c.stationary_enabled;
  o.window_s = c.stat_window_s;
  o.acc_sd = c.stat_acc_sd;
  o.gyro_sd = c.stat_gyro_sd;
  o.max_acc_h = c.stat_max_acc_h;
  o.max_speed = c.stat_max_speed;
  return o;
}

bool StationaryDetector::update(const ImuSample& s, const StationaryInputs& in) {
  win_.push_back(s);
  add(s, 1.0);
  while (!win_.empty() && win_.front().time < s.time - opt_.window_s) {
    add(win_.front(), -1.0);
    win_.pop_front();
  }
  // Once per window length the sums are recomputed exactly about a fresh reference: no rounding accumulates.
  if (++since_exact_ >= std::max<std::size_t>(16, win_.size())) recompute();
  stationary_ = false;
  if (!opt_.enabled || in.handling || win_.size() < 3 || win_.back().time - win_.front().time < 0.9 * opt_.window_s)
    return stationary_;
  const double n = static_cast<double>(win_.size());
  // The tests in turn, each computed only when the ones before it pass (a driving car fails the first).
  const Vec3 vf = (s2f_ - s1f_.cwiseAbs2() / n).cwiseMax(0.0);
  const double sf = std::sqrt(vf.maxCoeff() / (n - 1.0));
  if (!(sf < opt_.acc_sd)) return stationary_;
  const Vec3 vw = (s2w_ - s1w_.cwiseAbs2() / n).cwiseMax(0.0);
  const double sw = std::sqrt(vw.maxCoeff() / (n - 1.0));
  if (!(sw < opt_.gyro_sd)) return stationary_;
  const Vec3 mf = ref_f_ + s1f_ / n, mw = ref_w_ + s1w_ / n;
  // The newest sample must fit too, so that the car driving off ends the standstill at once.
  const bool now = ((s.f_is_s - mf).cwiseAbs().maxCoeff() < 4.0 * opt_.acc_sd) &&
                   ((s.omega_is_s - mw).cwiseAbs().maxCoeff() < 4.0 * opt_.gyro_sd);
  if (!now) return stationary_;
  // A quiet window is not yet a standstill: the last second of a smooth braking to a stop is a nearly constant
  // specific force too (seen: the detector fired at 0.36 m/s while decelerating at 1.6 m/s^2; the zero-velocity
  // updates then tilted the attitude by 0.3 deg, which in a GNSS outage doubled the drift). At rest the mean
  // specific force resolved in t is vertical up to the attitude error (0.2 deg: 0.03 m/s^2).
  if (in.C_t_s) {
    const Vec3 f_t = *in.C_t_s * (mf - *in.b_a);
    if (f_t.head<2>().norm() >= opt_.max_acc_h) return stationary_;
  }
  double speed = kNaN;
  if (s.time - in.fix_speed_time <= 2.0) speed = in.fix_speed;
  if (!std::isfinite(speed) && in.v_ts_t) speed = in.v_ts_t->head<2>().norm();
  stationary_ = std::isfinite(speed) && speed < opt_.max_speed;
  return stationary_;
}

/// The window's mean and variance in O(1) per sample: sums of (x - ref) and (x - ref)^2 per axis, with the
/// reference (a sample of the window) close to the data so that the variance does not cancel catastrophically.
void StationaryDetector::add(const ImuSample& x, double sign) {
  const Vec3 df = x.f_is_s - ref_f_, dw = x.omega_is_s - ref_w_;
  s1f_ += sign * df;
  s2f_ += sign * df.cwiseAbs2();
  s1w_ += sign * dw;
  s2w_ += sign * dw.cwiseAbs2();
}

void StationaryDetector::recompute() {
  since_exact_ = 0;
  s1f_.setZero();
  s2f_.setZero();
  s1w_.setZero();
  s2w_.setZero();
  if (win_.empty()) return;
  ref_f_ = win_.back().f_is_s;
  ref_w_ = win_.back().omega_is_s;
  for (const auto& x : win_) add(x, 1.0);
}

}  // namespace phonenav::nav
