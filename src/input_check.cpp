// Plausibility checks on sensor data (units, saturation, gaps): warnings only. Rules and thresholds:
// include/phonenav/input_check.hpp and docs/formats.md "Bad input".
#include "phonenav/input_check.hpp"

#include "phonenav/error.hpp"
#include "phonenav/so3.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace phonenav {

namespace {
constexpr int kBinsPerDecade = 8;
int gyro_bin_exact(double w) {
  const int b = static_cast<int>(std::floor((std::log10(w) + 4.0) * kBinsPerDecade));
  return std::clamp(b, 0, 63);
}
/// The bins' lower edges 10^(b / kBinsPerDecade - 4), b = 0..64.
const std::array<double, 65>& gyro_edges() {
  static const std::array<double, 65> e = [] {
    std::array<double, 65> a{};
    for (int b = 0; b <= 64; ++b) a[static_cast<std::size_t>(b)] = std::pow(10.0, static_cast<double>(b) / kBinsPerDecade - 4.0);
    return a;
  }();
  return e;
}
/// gyro_bin_exact(w) without a log10 per sample: the bin from the edges, the same as the log10's wherever w is
/// more than 1e-9 (relative) from an edge: there floor's argument is more than 3e-9 from an integer, far above
/// log10's few ulp of error. Closer, the log10 decides. `last` (the previous sample's e index) is tried first:
/// consecutive samples mostly share a bin.
int gyro_bin(double w, std::size_t& last) {
  if (!(w > 1e-4)) return 0;
  const auto& e = gyro_edges();
  std::size_t i = last;  // wanted: e[i-1] <= w < e[i]
  if (!(i >= 1 && i < e.size() && e[i - 1] <= w && w < e[i]))
    i = static_cast<std::size_t>(std::upper_bound(e.begin(), e.end(), w) - e.begin());
  last = i;
  if (i == 0 || i == e.size() || w - e[i - 1] <= 1e-9 * w || e[i] - w <= 1e-9 * w) return gyro_bin_exact(w);
  return static_cast<int>(i) - 1;
}
double bin_upper(int b) { return std::pow(10.0, static_cast<double>(b + 1) / kBinsPerDecade - 4.0); }

std::string fmt(const char* f, double a, double b = 0.0, double c = 0.0) {
  char buf[1024];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}
std::string prefixed(const std::string& name, const std::string& msg) { return name.empty() ? msg : name + ": " + msg; }
}  // namespace

void require_time_overlap(double a0, double a1, const GnssSeries& gnss, const std::string& imu_name,
                          const std::string& gnss_name) {
  if (gnss.fixes.empty()) return;
  const double b0 = gnss.fixes.front().time, b1 = gnss.fixes.back().time;
  if (b1 < a0 || b0 > a1) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "the IMU and GNSS time ranges do not overlap: IMU %.3f .. %.3f s, GNSS %.3f .. %.3f s "
                  "(both files must share one time base)",
                  a0, a1, b0, b1);
    throw InputError(gnss_name.empty() ? imu_name : gnss_name, 0, 0, buf);
  }
}

void InputCheck::axis_add(Axis& a, double v, double t) {
  if (v > a.max) {
    a.max = v;
    a.n_max = 1;
    a.t_max = t;
  } else if (v == a.max) {
    ++a.n_max;
  }
  if (v < a.min) {
    a.min = v;
    a.n_min = 1;
    a.t_min = t;
  } else if (v == a.min) {
    ++a.n_min;
  }
}

bool InputCheck::plausible(const ImuSample& s) {
  // The norms are kept for add_imu, which usually gets the same sample next.
  norm_f_ = s.f_is_s;
  norm_w_ = s.omega_is_s;
  f_norm_ = s.f_is_s.norm();
  w_norm_ = s.omega_is_s.norm();
  if (f_norm_ <= opt_.imu_max_acc_mps2 && w_norm_ <= opt_.imu_max_gyro_rad_s) return true;
  if (implausible_++ == 0) implausible_t_ = s.time;
  return false;
}

void InputCheck::add_imu(const ImuSample& s) {
  if (!std::isfinite(first_t_)) first_t_ = s.time;
  if (have_prev_) {
    const double dt = s.time - prev_t_;
    if (dt > opt_.imu_gap_warn_s) {
      ++imu_gaps_;
      if (dt > imu_gap_) {
        imu_gap_ = dt;
        imu_gap_start_ = prev_t_;
      }
    }
  }
  double dt = 0.0;
  if (have_prev_) {
    dt = s.time - prev_t_;
    if (dt > 0.0 && dt <= opt_.imu_gap_warn_s) {
      dt_sum_ += dt;
      ++dt_n_;
    }
  }
  have_prev_ = true;
  prev_t_ = s.time;
  ++n_;
  const bool same = s.f_is_s == norm_f_ && s.omega_is_s == norm_w_;  // plausible()'s sample: its norms
  acc_sum_ += same ? f_norm_ : s.f_is_s.norm();
  acc_vec_sum_ += s.f_is_s;
  // The accelerometer's up: its specific force averaged over ~20 s (the car's own accelerations average out).
  const double a = n_ == 1 ? 1.0 : std::clamp(dt / 20.0, 0.0, 1.0);
  up_ += a * (s.f_is_s - up_);
  int_f_ += s.f_is_s;
  int_w_ += s.omega_is_s;
  ++int_n_;
  const double w = same ? w_norm_ : s.omega_is_s.norm();
  gyro_sq_sum_ += w * w;
  ++gyro_hist_[static_cast<std::size_t>(gyro_bin(w, gyro_edge_))];
  for (int k = 0; k < 3; ++k) {
    axis_add(axes_[static_cast<std::size_t>(k)], s.f_is_s(k), s.time);
    axis_add(axes_[static_cast<std::size_t>(3 + k)], s.omega_is_s(k), s.time);
  }
}

void InputCheck::add_gnss(const GnssFix& f) {
  if (f.has_course() && f.has_speed() && f.speed >= opt_.course_min_speed_mps) {
    const double dt = f.time - prev_course_t_;
    if (dt > 0.0 && dt <= 2.5 && int_n_ >= 2 && up_.norm() > 1e-9) {
      const double x = wrap_pi(f.course - prev_course_) / dt;  // the car's heading rate, rad/s
      const Vec3 fm = int_f_ / static_cast<double>(int_n_), wm = int_w_ / static_cast<double>(int_n_);
      const Vec3 u = up_.normalized();
      const double y = -wm.dot(u);  // the gyro's rate about the accelerometer's down
      sxy_ += x * y;
      sxx_ += x * x;
      syy_ += y * y;
      if (std::abs(x) > 3.0 * kDeg) ++turns_;
      const double v = 0.5 * (f.speed + prev_speed_);
      const Eigen::Vector2d z((f.speed - prev_speed_) / dt, v * x);  // longitudinal, lateral acceleration
      const Vec3 fh = fm - fm.dot(u) * u;
      zz_ += z * z.transpose();
      fz_ += fh * z.transpose();
    }
    prev_course_t_ = f.time;
    prev_course_ = f.course;
    prev_speed_ = f.speed;
  } else {
    prev_course_t_ = kNaN;
  }
  int_f_.setZero();
  int_w_.setZero();
  int_n_ = 0;
  if (!f.has_position()) return;
  ++fixes_;
  if (have_fix_) {
    const double dt = f.time - prev_fix_;
    if (dt > gnss_gap_) {
      gnss_gap_ = dt;
      gnss_gap_start_ = prev_fix_;
    }
  }
  have_fix_ = true;
  prev_fix_ = f.time;
}

InputCheckStats InputCheck::stats() const {
  InputCheckStats s;
  s.imu_samples = n_;
  s.imu_implausible_dropped = implausible_;
  if (n_ > 0) {
    s.acc_norm_mean = acc_sum_ / static_cast<double>(n_);
    s.gyro_norm_rms = std::sqrt(gyro_sq_sum_ / static_cast<double>(n_));
  }
  s.imu_longest_gap_s = imu_gap_;
  s.imu_longest_gap_start = imu_gap_start_;
  s.gnss_longest_gap_s = gnss_gap_;
  s.gnss_longest_gap_start = gnss_gap_start_;
  // A GNSS stream that stops before the IMU does leaves the rest of the trip without fixes: an outage too.
  if (have_fix_ && have_prev_ && prev_t_ - prev_fix_ > s.gnss_longest_gap_s) {
    s.gnss_longest_gap_s = prev_t_ - prev_fix_;
    s.gnss_longest_gap_start = prev_fix_;
  }
  s.gnss_fixes_with_position = fixes_;
  if (n_ > 0) s.acc_mean_vector_norm = acc_vec_sum_.norm() / static_cast<double>(n_);
  if (dt_n_ > 0 && dt_sum_ > 0.0) s.imu_rate_hz = static_cast<double>(dt_n_) / dt_sum_;
  handedness(s.yaw_course_correlation, s.acc_handedness);
  s.turn_intervals = turns_;
  return s;
}

void InputCheck::handedness(double& rho, double& hand) const {
  rho = kNaN;
  hand = kNaN;
  if (turns_ < opt_.turn_min_intervals || !(sxx_ > 0.0 && syy_ > 0.0)) return;
  rho = sxy_ / std::sqrt(sxx_ * syy_);
  // Enough of both accelerations (each summed square at least 10 (m/s^2)^2, i.e. ten 1 m/s^2 intervals) and not
  // collinear.
  if (!(zz_(0, 0) >= 10.0 && zz_(1, 1) >= 10.0) || !(zz_.determinant() > 0.1 * zz_(0, 0) * zz_(1, 1))) return;
  const Eigen::Matrix<double, 3, 2> AB = fz_ * zz_.inverse();
  const Vec3 A = AB.col(0), B = AB.col(1);
  const double na = A.norm(), nb = B.norm();
  if (!(na > 1e-6 && nb > 1e-6) || !(up_.norm() > 1e-9)) return;
  hand = A.cross(B).dot(-up_.normalized()) / (na * nb);
}

std::vector<std::string> InputCheck::warnings(const std::string& imu_name, const std::string& gnss_name) const {
  std::vector<std::string> out;
  for (auto& f : findings(imu_name, gnss_name)) out.push_back(std::move(f.second));
  return out;
}

std::vector<std::string> InputCheck::problems(const std::string& imu_name, const std::string& gnss_name) const {
  std::vector<std::string> out;
  for (auto& f : findings(imu_name, gnss_name))
    if (f.first) out.push_back(std::move(f.second));
  return out;
}

std::vector<std::pair<bool, std::string>> InputCheck::findings(const std::string& imu_name,
                                                               const std::string& gnss_name) const {
  struct Out {
    std::vector<std::pair<bool, std::string>> v;
    bool fatal = false;
    void push_back(std::string s) { v.emplace_back(fatal, std::move(s)); }
  } out;
  const InputCheckStats st = stats();
  if (n_ >= 2) {
    const double a = st.acc_norm_mean;
    out.fatal = true;  // a wrong unit makes the whole trip meaningless
    const double m = st.acc_mean_vector_norm;
    if (a < 5.0 && m < 0.5 * a) {
      out.push_back(prefixed(imu_name, fmt("accelerometer has gravity removed (mean |acc| = %.3g, |mean acc| = %.3g: "
                                           "a linear acceleration averaging to zero, not the specific force, whose "
                                           "mean is about 9.81 m/s^2 up): record the raw accelerometer (iOS: "
                                           "userAcceleration + gravity; Android: TYPE_ACCELEROMETER, not "
                                           "TYPE_LINEAR_ACCELERATION); no option restores it",
                                           a, m)));
    } else if (a >= 0.5 && a <= 2.0) {
      out.push_back(prefixed(imu_name, fmt("accelerometer looks like g, not m/s^2 (mean |acc| = %.3f; expected about "
                                           "9.81 m/s^2): convert the file, or read it with phonenav run --format generic "
                                           "--acc-unit g (imu.csv's column names are the default)",
                                           a)));
    } else if (a >= 500.0 && a <= 2000.0) {
      out.push_back(prefixed(imu_name, fmt("accelerometer looks like milli-g, not m/s^2 (mean |acc| = %.1f; expected "
                                           "about 9.81 m/s^2): convert the file to m/s^2",
                                           a)));
    } else if (!(a >= 5.0 && a <= 20.0)) {
      out.push_back(prefixed(imu_name, fmt("accelerometer mean |acc| = %.4g is not gravity (expected about 9.81 m/s^2): "
                                           "wrong unit or not specific force",
                                           a)));
    }
    // Median |gyro| from the histogram (upper edge of the bin holding the middle sample).
    std::size_t acc = 0, half = (n_ + 1) / 2;
    double median = 0.0;
    for (int b = 0; b < 64; ++b) {
      acc += gyro_hist_[static_cast<std::size_t>(b)];
      if (acc >= half) {
        median = bin_upper(b);
        break;
      }
    }
    if (st.gyro_norm_rms > 1.0 || median > 0.5) {
      out.push_back(prefixed(imu_name, fmt("gyro looks like deg/s, not rad/s (RMS |gyro| = %.3g, median %.2g; a car "
                                           "turns at most about 1 rad/s): convert the file, or read it with phonenav "
                                           "run --format generic --gyro-unit deg_s",
                                           st.gyro_norm_rms, median)));
    }
    if (std::isfinite(st.yaw_course_correlation)) {
      const double rho = st.yaw_course_correlation, h = st.acc_handedness;
      // A mirrored accelerometer gives a handedness near -1 (-0.99 measured), a right one near +1; a phone moved
      // between mounts during the trip mixes frames in the regression and lands in between (-0.54 seen on a 10-hour
      // drive with handling events), which is no evidence of a mirror.
      constexpr double kMirrored = 0.8;
      char buf[640];
      buf[0] = 0;
      if (rho < -0.5 && !(h > kMirrored)) {
        std::snprintf(buf, sizeof buf,
                      "accelerometer sign flipped: it reports minus the specific force (the iOS convention): the "
                      "gyro's rate about its 'up' runs against the GNSS course rate (correlation %.2f over %zu "
                      "turning intervals)%s; read it with phonenav run --format generic --acc-sign negative",
                      rho, st.turn_intervals,
                      std::isfinite(h) ? fmt(" and its axes form a left-handed frame with the car's (%.2f)", h).c_str()
                                       : "");
      } else if (rho > 0.5 && h < -kMirrored) {
        std::snprintf(buf, sizeof buf,
                      "accelerometer axes left-handed relative to the gyro: its forces against the GNSS speed and "
                      "course changes form a mirrored frame (handedness %.2f; a mount rotation cannot undo a "
                      "mirror) while the gyro agrees with the course (correlation %.2f): one accelerometer axis has "
                      "the wrong sign (generic reader: acc_signs)",
                      h, rho);
      } else if (rho < -0.5 && h > kMirrored) {
        std::snprintf(buf, sizeof buf,
                      "gyro sign flipped: its rate about the accelerometer's 'up' runs against the GNSS course rate "
                      "(correlation %.2f over %zu turning intervals) while the accelerometer agrees with the GNSS "
                      "(handedness %.2f); negate it (generic reader: gyro_signs)",
                      rho, st.turn_intervals, h);
      }
      if (buf[0]) out.push_back(prefixed(imu_name, buf));
    }
    if (std::isfinite(st.imu_rate_hz) && st.imu_rate_hz < opt_.imu_min_rate_hz) {
      out.push_back(prefixed(imu_name, fmt("IMU at %.3g Hz is too slow to integrate (at least %.3g Hz needed: a car "
                                           "turning at 0.5 rad/s turns more than 5 deg between samples); record it "
                                           "faster",
                                           st.imu_rate_hz, opt_.imu_min_rate_hz)));
    }
    out.fatal = false;
    if (std::isfinite(st.imu_rate_hz) && st.imu_rate_hz >= opt_.imu_min_rate_hz &&
        st.imu_rate_hz < opt_.imu_warn_rate_hz) {
      out.push_back(prefixed(imu_name, fmt("IMU at %.3g Hz, below %.3g Hz: it runs, but the attitude and the "
                                           "handling detector's rates are coarser (record at 20 Hz or more if the "
                                           "app allows)",
                                           st.imu_rate_hz, opt_.imu_warn_rate_hz)));
    }
    static const char* kAxis[6] = {"acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"};
    for (int k = 0; k < 6; ++k) {
      const Axis& ax = axes_[static_cast<std::size_t>(k)];
      const double lim = k < 3 ? opt_.acc_saturation_min : opt_.gyro_saturation_min;
      const char* unit = k < 3 ? "m/s^2" : "rad/s";
      for (int side = 0; side < 2; ++side) {
        const double v = side == 0 ? ax.max : ax.min;
        const std::size_t n = side == 0 ? ax.n_max : ax.n_min;
        const double t = side == 0 ? ax.t_max : ax.t_min;
        if (std::fabs(v) >= lim && n >= opt_.saturation_min_samples) {
          char buf[256];
          std::snprintf(buf, sizeof buf,
                        "%s looks saturated: %zu samples read exactly %.6g %s, its extreme value (first at t=%.3f s); "
                        "the motion there is clipped",
                        kAxis[k], n, v, unit, t);
          out.push_back(prefixed(imu_name, buf));
        }
      }
    }
    if (imu_gaps_ > 0) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "%zu IMU gap(s) longer than %.3g s; the longest is %.1f s from t=%.3f s (bridged, not integrated: "
                    "position advances with the velocity)",
                    imu_gaps_, opt_.imu_gap_warn_s, imu_gap_, imu_gap_start_);
      out.push_back(prefixed(imu_name, buf));
    }
  }
  if (implausible_ > 0) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "%zu IMU sample(s) with impossible values dropped (|acc| > %.4g m/s^2 or |gyro| > %.4g rad/s; "
                  "first at t=%.3f s)",
                  implausible_, opt_.imu_max_acc_mps2, opt_.imu_max_gyro_rad_s, implausible_t_);
    out.push_back(prefixed(imu_name, buf));
  }
  if (fixes_ > 0 && st.gnss_longest_gap_s > opt_.gnss_gap_warn_s) {
    out.push_back(prefixed(gnss_name, fmt("GNSS outage: no position fix for %.1f s from t=%.3f s (dead reckoning on the "
                                          "IMU and the vehicle constraints)",
                                          st.gnss_longest_gap_s, st.gnss_longest_gap_start)));
  }
  return std::move(out.v);
}

}  // namespace phonenav
