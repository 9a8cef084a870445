// The handling detector alone (src/nav/handling_detector.hpp) on synthetic drives: the filter's state is set to
// the truth every sample (no EKF), the gyro reads the phone's rotation, the accelerometer gravity only.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "nav/handling_detector.hpp"
#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/so3.hpp"

using namespace phonenav;
using phonenav::nav::HandlingDetector;
using phonenav::nav::HandlingOptions;
using phonenav::nav::Hypothesis;
using L = phonenav::AlignedLayout;

namespace {

constexpr double kLat = 59.4 * kDeg, kAlt = 30.0, kRate = 100.0;

/// A car and a phone in it: the car's yaw rate and speed, the phone's rotation relative to the car (phone frame).
struct Drive {
  std::function<double(double)> car_yaw_rate = [](double) { return 0.0; };  // rad/s
  std::function<double(double)> speed = [](double) { return 0.0; };         // m/s, forward
  std::function<Vec3(double)> phone_rate = [](double) { return Vec3::Zero(); };  // rad/s, relative to the car, in s
};

struct Bench {
  HandlingDetector<L> det;
  std::vector<Hypothesis<L>> hyps;
  Mat3 C_b_s0 = dcm_from_euler(10.0 * kDeg, -70.0 * kDeg, 120.0 * kDeg);  // the phone's mount before any event
  double yaw = 0.3;                                                       // the car's heading
  Mat3 C_t_s;
  double t = 0.0;
  bool mount_converged = true;

  explicit Bench(const FilterConfig& c = default_config()) : det(HandlingOptions::from(c)), hyps(1) {
    C_t_s = Rz(yaw) * C_b_s0;
    Filter<L>& f = hyps[0].f;
    f.x.nav.lat = kLat;
    f.x.nav.h = kAlt;
    f.x.C_b_s = C_b_s0;
    f.set_covariance(Filter<L>::MatN::Identity() * 1e-6);
    sync(0.0);
  }
  void sync(double speed) {
    Filter<L>& f = hyps[0].f;
    f.x.nav.C_t_s = C_t_s;
    f.x.nav.v_ts_t = Rz(yaw) * Vec3(speed, 0.0, 0.0);
  }
  /// Runs the drive for `seconds`; returns the triggers that fired (in order).
  std::vector<std::string> run(const Drive& d, double seconds) {
    std::vector<std::string> fired;
    const double dt = 1.0 / kRate, g = earth::gravity_t(kLat, kAlt).z();
    const int n = static_cast<int>(std::lround(seconds * kRate));
    const long k0 = std::lround(t * kRate);
    for (int k = 0; k < n; ++k) {
      const Mat3 C0 = C_t_s;
      const double tm = (k0 + k + 0.5) / kRate;  // the rates at the middle of the interval
      const double dyaw = d.car_yaw_rate(tm) * dt;
      yaw += dyaw;
      C_t_s = Rz(dyaw) * C_t_s * Exp(d.phone_rate(tm) * dt);
      t = (k0 + k + 1) / kRate;
      ImuSample s;
      s.time = t;
      s.omega_is_s = Log(C0.transpose() * C_t_s) / dt;
      s.f_is_s = C_t_s.transpose() * Vec3(0.0, 0.0, -g);
      sync(d.speed(t));
      const bool before = det.handling();
      det.update(s, dt, hyps, 0, false, mount_converged, [] { return 0.0; });
      if (!before && det.handling()) fired.push_back(det.records().back().trigger);
    }
    return fired;
  }
};

/// 0 -> peak over `ramp` s from t0, held, back to 0 over `ramp` s ending at t1.
std::function<double(double)> trapezoid(double t0, double t1, double ramp, double peak) {
  return [=](double t) {
    if (t <= t0 || t >= t1) return 0.0;
    return peak * std::min({1.0, (t - t0) / ramp, (t1 - t) / ramp});
  };
}

}  // namespace

TEST(HandlingDetector, PhonePickedUpAndPutBackUnturnedKeepsTheMount) {
  Bench b;
  const Drive still;
  EXPECT_TRUE(b.run(still, 3.0).empty());
  const Filter<L>::MatN P0 = b.hyps[0].f.ekf.P;
  // Lifted: tilted at 60 deg/s about a horizontal axis (north) for 0.5 s, then back.
  const Vec3 axis = b.C_t_s.transpose() * Vec3::UnitX();
  Drive lift;
  lift.phone_rate = [axis](double t) { return (t < 3.5 ? 60.0 : -60.0) * kDeg * axis; };
  const auto fired = b.run(lift, 1.0);
  ASSERT_EQ(fired.size(), 1u);
  EXPECT_EQ(fired[0], "rotation");
  EXPECT_TRUE(b.det.handling());
  EXPECT_GE(b.det.onset(), 2.0);
  EXPECT_LE(b.det.onset(), 3.0);
  EXPECT_LE(b.det.onset(), b.det.records()[0].t_start);
  b.run(still, 4.0);  // at rest again for longer than handling.settle_s
  EXPECT_FALSE(b.det.handling());
  ASSERT_EQ(b.det.events(), 1);
  const HandlingRecord& r = b.det.records()[0];
  EXPECT_EQ(r.reinit, "unturned");
  EXPECT_LT(r.relative_rotation, 0.1 * kDeg);
  // The event changed nothing the filter knows: mount estimate and covariance as they were.
  EXPECT_LT(rotation_angle_between(b.hyps[0].f.x.C_b_s, b.C_b_s0), 1e-9);
  EXPECT_EQ(b.hyps[0].f.ekf.P, P0);
}

TEST(HandlingDetector, PhonePutBackTurnedGetsANewMount) {
  Bench b;
  const Drive still;
  b.run(still, 3.0);
  // Turned by 90 deg about the vertical in one second, starting at once: the yaw-acceleration test (the car is not
  // moving).
  const Vec3 up = b.C_t_s.transpose() * Vec3::UnitZ();
  Drive turn;
  turn.phone_rate = [up](double) { return 90.0 * kDeg * up; };
  const auto fired = b.run(turn, 1.0);
  ASSERT_EQ(fired.size(), 1u);
  EXPECT_EQ(fired[0], "yaw_accel");
  b.run(still, 4.0);
  EXPECT_FALSE(b.det.handling());
  const HandlingRecord& r = b.det.records()[0];
  EXPECT_EQ(r.reinit, "still");  // the car did not move: its attitude from before the event
  EXPECT_FALSE(r.mount_kept);
  EXPECT_NEAR(r.relative_rotation, 90.0 * kDeg, 1.0 * kDeg);
  // The new mount is the truth: the old one turned by the phone's 90 deg about the vertical (z of t and of b).
  const Mat3 C_b_s_true = Rz(90.0 * kDeg) * b.C_b_s0;
  EXPECT_LT(rotation_angle_between(b.hyps[0].f.x.C_b_s, C_b_s_true), 1.0 * kDeg);
}

TEST(HandlingDetector, TheCarsOwnTurnsDoNotTrigger) {
  Bench b;
  // Slow (the IMU tests run): a 30 deg/s turn at 2 m/s, the yaw rate ramped over 1.5 s.
  Drive slow;
  slow.speed = [](double) { return 2.0; };
  slow.car_yaw_rate = trapezoid(1.0, 9.0, 1.5, 30.0 * kDeg);
  EXPECT_TRUE(b.run(slow, 10.0).empty());
  // At speed (the forward test runs): turns left and right at 15 m/s, 25 deg/s.
  Drive fast;
  fast.speed = [](double) { return 15.0; };
  const auto left = trapezoid(12.0, 20.0, 2.0, 25.0 * kDeg), right = trapezoid(24.0, 30.0, 2.0, -25.0 * kDeg);
  fast.car_yaw_rate = [=](double t) { return left(t) + right(t); };
  EXPECT_TRUE(b.run(fast, 22.0).empty());
  EXPECT_EQ(b.det.events(), 0);
}

// A loose phone rattling in its holder is not a handled phone: it oscillates about a fixed attitude. A rattle of
// 1 deg at 12 Hz about both horizontal phone axes (75 deg/s peak rate) raises nothing, slow (the IMU's own rate
// tests run, each once its averaging window is full: before, a partial window fired `rotation` on the first sample)
// or at speed (the forward and relative-yaw tests measure the phone against the car). A wobble of 2 deg at 2 Hz
// (25 deg/s peak) raises nothing at speed; in a slow car it fires `yaw_accel` for this steeply pitched phone (the
// wobble's axis nearly vertical): docs/handling.md, "Known limits", not asserted here.
TEST(HandlingDetector, AVibratingPhoneIsNotHandled) {
  for (const auto& [amp_deg, hz] : {std::pair{1.0, 12.0}, std::pair{2.0, 2.0}}) {
    SCOPED_TRACE(std::to_string(amp_deg) + " deg at " + std::to_string(hz) + " Hz");
    Bench b;
    Drive d;
    const double w0 = 2.0 * M_PI * hz * amp_deg * kDeg;
    d.phone_rate = [=](double t) {
      return Vec3(w0 * std::cos(2.0 * M_PI * hz * t), w0 * std::cos(2.0 * M_PI * 1.3 * hz * t + 0.7), 0.0);
    };
    if (hz > 5.0) {
      d.speed = [](double) { return 2.0; };
      for (const std::string& f : b.run(d, 30.0)) ADD_FAILURE() << "slow: " << f;
    }
    d.speed = [](double) { return 15.0; };
    for (const std::string& f : b.run(d, 60.0)) ADD_FAILURE() << "at speed: " << f;
    EXPECT_EQ(b.det.events(), 0);
  }
}

TEST(HandlingDetector, PhoneTurnedInTheCarAtSpeedTriggersTheForwardTest) {
  Bench b;
  Drive d;
  d.speed = [](double) { return 15.0; };
  EXPECT_TRUE(b.run(d, 5.0).empty());
  // 40 deg about the phone's own z axis at 15 deg/s, below every IMU threshold; the car drives straight on.
  d.phone_rate = [](double t) { return Vec3(0.0, 0.0, t < 5.0 + 40.0 / 15.0 ? 15.0 * kDeg : 0.0); };
  const auto fired = b.run(d, 4.0);
  ASSERT_EQ(fired.size(), 1u);
  EXPECT_EQ(fired[0], "forward");
  // Not before the mount converged once: the filter's own corrections would look the same.
  Bench early;
  early.mount_converged = false;
  Drive d2;
  d2.speed = d.speed;
  early.run(d2, 5.0);
  EXPECT_TRUE(early.run(d, 4.0).empty());
}
