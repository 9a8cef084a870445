// One yaw hypothesis of the navigator: a filter (filter.hpp) and what the propagation alone did over the last few
// seconds, from which a late measurement (a fix, a wheel speed describing the car some time ago) is moved to the
// current epoch. Private to the navigator (src/nav/).
#pragma once

#include <cstddef>
#include <deque>

#include "phonenav/filter.hpp"
#include "phonenav/types.hpp"

namespace phonenav::nav {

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
  /// Appends the propagation since the previous epoch (velocity v0 before it) to the history, keeping keep_s.
  void record_kin(double t, double dt, const Vec3& v0, double keep_s) {
    const Vec3& v1 = f.x.nav.v_ts_t;
    Kin k{t, Vec3::Zero(), Vec3::Zero()};
    if (!kin.empty()) {
      k.D = kin.back().D + 0.5 * (v0 + v1) * dt;
      k.V = kin.back().V + (v1 - v0);
    }
    kin.push_back(k);
    while (kin.size() > 2 && kin[1].t < t - keep_s) kin.pop_front();
  }
};

}  // namespace phonenav::nav
