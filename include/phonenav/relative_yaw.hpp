// The phone's rotation about the vertical relative to the car, for the handling detector (docs/handling.md).
//
//   r(t) = psi_s(t) - chi(t),   psi_s(t) = integral of w_t,D dt,   w_t = C_t_s (omega~_is_s - b^_g)
//
// psi_s is the phone's rotation about the local vertical (t frame, NED: D positive, i.e. clockwise seen from above,
// like the course), chi the GNSS course (rad, clockwise from north). A phone fixed in the car turns with it, so r is
// constant up to the course's noise, the side-slip and the gyro's bias and scale errors; a phone turned relative to
// the car changes r by the angle it was turned. r is sampled only where both are steady: at a fix whose course and
// psi_s each varied by less than `steady_deg` over the `steady_s` before it (the car drives straight, the phone
// does not move). There a late fix (phones deliver them up to 2 s late and hold the course between updates) and
// the side-slip (zero when driving straight) do not matter. The statistic is the largest |r_now - r_k| over the
// steady samples r_k within `horizon_s` before the newest one; it fires above `threshold`.
//
// Unlike the NHC innovation (which a lever arm, a side-slip, late fixes or a still-converging mount raise as much
// as a moved phone), r changes only if the phone rotates relative to the car. A vibrating phone does not change it
// (the vibration integrates to nothing). The rotation about a horizontal axis is the IMU tests' job (a car's roll
// and pitch stay within a few degrees; gravity shows the phone's tilt).
//
// Units SI (rad, s, m/s). O(steady_s x IMU rate) per fix, O(1) per IMU sample.
#pragma once

#include <deque>
#include <utility>

#include "phonenav/ring_buffer.hpp"
#include "phonenav/so3.hpp"
#include "phonenav/types.hpp"

namespace phonenav {

struct RelativeYawOptions {
  double threshold = 15.0 * kDeg;  // rad: handling.rel_yaw_deg
  double horizon_s = 60.0;         // s: handling.rel_yaw_horizon_s (gyro bias drift over it stays well below threshold)
  double steady_s = 3.0;           // s: course and phone yaw steady over this long before a fix ...
  double steady_deg = 3.0 * kDeg;  // rad: ... within this
  double min_speed = 5.0;          // m/s: courses at lower speeds are too noisy
};

class RelativeYaw {
 public:
  explicit RelativeYaw(RelativeYawOptions opt = {}) : opt_(opt) {}

  /// The phone's rate about the local vertical (rad/s, positive clockwise seen from above) over the interval dt
  /// ending at t.
  void add_rate(double t, double w_down, double dt);
  /// A GNSS course (rad) and speed (m/s) at time t (the IMU time it is applied at).
  void add_course(double t, double course, double speed);
  /// Forgets the steady samples (the phone's mount was re-estimated); the yaw integral goes on.
  void reset();

  /// rad: the statistic at the newest steady sample (0 before two).
  double deviation() const { return dev_; }
  bool fired() const { return dev_ > opt_.threshold; }
  /// Time of the steady sample the newest deviated most from (NaN when none): the phone turned after it.
  double reference_time() const { return ref_t_; }
  /// rad: psi_s so far.
  double phone_yaw() const { return psi_; }
  const RelativeYawOptions& options() const { return opt_; }

 private:
  RelativeYawOptions opt_;
  double psi_ = 0.0;
  RingBuffer<std::pair<double, double>> psi_hist_;  // (t, psi_s) over steady_s (every IMU sample)
  std::deque<std::pair<double, double>> courses_;   // (t, course) over steady_s
  std::deque<std::pair<double, double>> steady_;    // (t, r) over horizon_s
  double dev_ = 0.0, ref_t_ = kNaN;
};

}  // namespace phonenav
