// The stationary-vehicle detector: a standstill is a quiet IMU window (per-axis SDs of the specific force and the
// angular rate below stationary.acc_sd_mps2 / gyro_sd_deg_s over stationary.window_s, the newest sample within
// 4 SDs of the window's mean), a window-mean horizontal specific force (resolved in t) below max_acc_h_mps2 and a
// speed near zero (the last GNSS speed within 2 s, else the filter's). The navigator then holds the attitude
// (Filter::predict_hold) and applies the zero-velocity and zero-rotation updates (docs/handling.md).
// Private to the navigator (src/nav/).
#pragma once

#include <cstddef>

#include "phonenav/config.hpp"
#include "phonenav/ring_buffer.hpp"
#include "phonenav/types.hpp"

namespace phonenav::nav {

/// The `stationary` section of FilterConfig (its defaults are there; build with from()).
struct StationaryOptions {
  bool enabled = false;
  double window_s = 0.0;   // s
  double acc_sd = 0.0;     // m/s^2: per-axis SD of the specific force over the window below this
  double gyro_sd = 0.0;    // rad/s: per-axis SD of the angular rate below this
  double max_acc_h = 0.0;  // m/s^2: window-mean horizontal specific force in t below this
  double max_speed = 0.0;  // m/s: the speed below this
  static StationaryOptions from(const FilterConfig& c);
};

/// What the decision needs from outside the IMU window: the handling detector's state, the most likely
/// hypothesis' attitude, accelerometer bias and velocity (null before initialization) and the last GNSS speed.
struct StationaryInputs {
  bool handling = false;
  const Mat3* C_t_s = nullptr;
  const Vec3* b_a = nullptr;
  const Vec3* v_ts_t = nullptr;
  double fix_speed = kNaN, fix_speed_time = -1e300;  // the last GNSS speed and its fix's time
};

class StationaryDetector {
 public:
  StationaryDetector() = default;
  explicit StationaryDetector(const StationaryOptions& o) : opt_(o) {}

  /// Adds the sample to the window and decides; returns stationary().
  bool update(const ImuSample& s, const StationaryInputs& in);
  /// Advances the standstill's duration by dt (reset to 0 when not stationary).
  void count(double dt) { stationary_time_ = stationary_ ? stationary_time_ + dt : 0.0; }
  bool stationary() const { return stationary_; }
  double stationary_time() const { return stationary_time_; }  // s since the standstill began

 private:
  void add(const ImuSample& x, double sign);
  void recompute();

  StationaryOptions opt_;
  RingBuffer<ImuSample> win_;
  Vec3 ref_f_ = Vec3::Zero(), ref_w_ = Vec3::Zero();  // add's reference
  Vec3 s1f_ = Vec3::Zero(), s2f_ = Vec3::Zero(), s1w_ = Vec3::Zero(), s2w_ = Vec3::Zero();
  std::size_t since_exact_ = 0;
  bool stationary_ = false;
  double stationary_time_ = 0.0;
};

}  // namespace phonenav::nav
