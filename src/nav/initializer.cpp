// The initializer. See initializer.hpp.
#include "initializer.hpp"

#include <algorithm>
#include <cmath>

#include "phonenav/earth.hpp"
#include "phonenav/so3.hpp"

namespace phonenav::nav {

InitOptions InitOptions::from(const FilterConfig& c) {
  InitOptions o;
  o.level_window_s = c.level_window_s;
  o.level_max_rate = c.level_max_rate;
  o.level_max_age_s = c.level_max_age_s;
  o.max_imu_gap_s = c.max_imu_gap_s;
  o.min_speed = c.init_min_speed;
  o.phone_level_sd = c.init_phone_level_sd;
  o.vehicle_level_sd = c.init_vehicle_level_sd;
  o.course_sd = c.init_course_sd;
  o.vel_sd = c.init_vel_sd;
  o.pos_sd = c.init_pos_sd;
  o.position_baseline_s = c.init_position_baseline_s;
  o.sparse_baseline_s = c.init_sparse_baseline_s;
  o.acc_bias_sd = c.acc_bias_sd0;
  o.gyro_bias_sd = c.gyro_bias_sd0;
  o.lever_arm_b = c.lever_arm_b;
  o.axle_sd = Vec3(c.lever_arm_sd0, c.lever_arm_z_sd0, c.side_slip_sd0);
  o.noise = FixNoise::from(c);
  return o;
}

void Initializer::track(const ImuSample& s, const ImuSample* last) {
  window_.push_back(s);
  while (!window_.empty() && window_.front().time < s.time - opt_.level_window_s) window_.pop_front();
  if (have_level_ && last) {
    // Carry the rotation since the levelling window (phones can be turned before the drive starts).
    const double dt = s.time - last->time;
    if (dt > 0.0 && dt <= opt_.max_imu_gap_s) dC_since_level_ = dC_since_level_ * Exp(0.5 * (last->omega_is_s + s.omega_is_s) * dt);
  }
  if (window_.size() < 2 || window_.back().time - window_.front().time < 0.9 * opt_.level_window_s) return;
  double wmax = 0.0;
  Vec3 fsum = Vec3::Zero();
  for (const auto& w : window_) {
    wmax = std::max(wmax, w.omega_is_s.norm());
    fsum += w.f_is_s;
  }
  if (wmax < opt_.level_max_rate) {
    level_f_ = fsum / static_cast<double>(window_.size());
    level_time_ = s.time;
    have_level_ = true;
    level_quiet_ = true;
    dC_since_level_.setIdentity();
  }
}

Vec3 Initializer::window_mean_f() const {
  Vec3 fsum = Vec3::Zero();
  for (const auto& w : window_) fsum += w.f_is_s;
  return fsum / static_cast<double>(window_.size());
}

Mat3 Initializer::leveled_attitude(const Vec3& f) {
  // f_is_s ~ -C_s_t g_t = -g * (row 3 of C_t_s)^T  (at rest or unaccelerated)
  const double roll = std::atan2(-f.y(), -f.z());
  const double pitch = std::atan2(f.x(), std::hypot(f.y(), f.z()));
  return dcm_from_euler(roll, pitch, 0.0);
}

// The first velocity for a fix without speed or course: the chord from an earlier position fix 0.9 s to
// init.position_baseline_s before it (the longest such baseline). Its horizontal speed and course, with 1-sigma
// from the two fixes' position noise (sqrt(2) sd / dt, over the speed for the course) and, for the course, the
// heading change over half the baseline (the chord's direction is the heading at its middle), from the gyro's
// rate about the levelled vertical, and for the speed the acceleration over half the baseline. False when there
// is no such fix or the chord is within the noise.
bool Initializer::velocity_from_positions(const GnssFix& fx, double& speed, double& course, double& vel_sd,
                                          double& course_sd) const {
  if (!(opt_.position_baseline_s > 0.0)) return false;
  constexpr double kMinBaseline = 0.9;  // s: shorter chords are mostly the fixes' noise
  const GnssFix* old = nullptr;
  for (const GnssFix& p : init_fixes_) {
    const double dt = fx.time - p.time;
    if (dt >= kMinBaseline && dt <= opt_.position_baseline_s + 1e-9) {
      old = &p;
      break;  // oldest first: the longest baseline
    }
  }
  // Sparser fixes (init.sparse_baseline_s): the newest earlier one, i.e. the shortest baseline there is.
  const bool sparse = !old;
  for (auto it = init_fixes_.rbegin(); !old && it != init_fixes_.rend(); ++it) {
    const double dt = fx.time - it->time;
    if (dt >= kMinBaseline && dt <= opt_.sparse_baseline_s + 1e-9) old = &*it;
  }
  if (!old) return false;
  const double dt = fx.time - old->time;
  const Vec3 d = earth::ned_exact({old->lat, old->lon, old->alt}, {fx.lat, fx.lon, fx.alt});
  const double vn = d.x() / dt, ve = d.y() / dt;
  speed = std::hypot(vn, ve);
  course = std::atan2(ve, vn);
  const double sp = std::hypot(opt_.noise.h(fx), opt_.noise.h(*old)) / dt;  // SD of each horizontal chord velocity component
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
  vel_sd = std::max(opt_.vel_sd, std::hypot(sp, 0.5 * acc_h * dt));
  course_sd = std::hypot(opt_.course_sd, std::hypot(sp / std::max(speed, 1e-3), 0.5 * rate * dt));
  return true;
}

bool Initializer::initial_state(const GnssFix& fx, double t_now, double offset,
                                const std::function<double()>& offset_sd, InitialState& st) {
  if (!fx.has_position()) return false;
  double speed = fx.speed, course = fx.course, vel_sd = opt_.vel_sd, course_sd = opt_.course_sd;
  const bool from_positions = !fx.has_speed() || !fx.has_course();
  if (from_positions) {
    // A fix whose own speed says the car is too slow does not initialize from positions either. Every fix is
    // remembered (the last baseline's worth) for the ones after it to pair with.
    const bool ok = !(fx.has_speed() && fx.speed < opt_.min_speed) &&
                    velocity_from_positions(fx, speed, course, vel_sd, course_sd);
    init_fixes_.push_back(fx);
    const double keep = std::max(opt_.position_baseline_s, opt_.sparse_baseline_s);
    while (!init_fixes_.empty() && fx.time - init_fixes_.front().time > keep + 1e-9) init_fixes_.pop_front();
    if (!ok) return false;
  }
  if (speed < opt_.min_speed) return false;
  Mat3 C_level;
  double level_sd = opt_.phone_level_sd;
  if (have_level_ && t_now - level_time_ <= opt_.level_max_age_s + 1e-9) {
    C_level = leveled_attitude(level_f_) * dC_since_level_;
    st.level_from_quiet_window = level_quiet_;
  } else {
    // No quiet window recently: level from the trailing window anyway, with a wider prior.
    if (window_.size() < 2) return false;
    C_level = leveled_attitude(window_mean_f());
    level_sd = std::max(level_sd, 15.0 * kDeg);
    st.level_from_quiet_window = false;
  }
  st.C_t_b = Rz(course);
  const double lag = t_now - (fx.time - offset);  // the fix describes the car at its stamp minus the offset
  // A fix describing the car a time offset ago: its speed and course moved to now by the rates between it and the
  // previous fix, their SDs widened by half of that change (seen: a car speeding up at 3 m/s^2 initialized from a
  // fix 1 s old started 3 m/s slow, six SDs, and the filter gated out every fix after it).
  // With the offset not yet known (offset_sd), the SDs are widened by the rates times its SD.
  if (!from_positions && have_init_prev_fix_ && fx.time > init_prev_fix_.time &&
      fx.time - init_prev_fix_.time <= 3.0) {
    const double dtf = fx.time - init_prev_fix_.time;
    const double rs = (fx.speed - init_prev_fix_.speed) / dtf, rc = wrap_pi(fx.course - init_prev_fix_.course) / dtf;
    if (offset != 0.0 && lag > 0.0) {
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
  Nominal& x = st.x;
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
  x.l_b = opt_.lever_arm_b;
  st.C_level = C_level;
  const FixNoise& n = opt_.noise;
  // The accuracy-or-default rule of the position updates (FixNoise): a zero or negative accuracy (loggers write 0
  // for "unknown") is no accuracy, not a position known exactly.
  st.pos_sd_h = n.accuracy_or(fx.h_acc, opt_.pos_sd);
  st.pos_sd_v = n.accuracy_or(fx.v_acc, std::max(opt_.pos_sd, n.pos_sd_v));
  st.vel_sd = vel_sd;
  st.level_sd = level_sd;
  st.vehicle_level_sd = opt_.vehicle_level_sd;
  st.course_sd = course_sd;
  st.acc_bias_sd = opt_.acc_bias_sd;
  st.gyro_bias_sd = opt_.gyro_bias_sd;
  st.axle_sd = opt_.axle_sd;
  st.from_positions = from_positions;
  return true;
}

void Initializer::after_fix(const GnssFix& fx) {
  if (fx.has_speed() && fx.has_course()) {
    init_prev_fix_ = fx;
    have_init_prev_fix_ = true;
  }
}

}  // namespace phonenav::nav
