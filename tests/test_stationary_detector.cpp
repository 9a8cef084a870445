// The stationary-vehicle detector alone (src/nav/stationary_detector.hpp) on synthetic IMU windows.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <random>

#include "nav/stationary_detector.hpp"
#include "phonenav/config.hpp"
#include "phonenav/ring_buffer.hpp"

using namespace phonenav;
using phonenav::nav::StationaryDetector;
using phonenav::nav::StationaryInputs;
using phonenav::nav::StationaryOptions;

namespace {

constexpr double kG = 9.81;
constexpr double kRate = 100.0;  // Hz

struct Still {
  Mat3 C_t_s = Mat3::Identity();
  Vec3 b_a = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  StationaryInputs in() const {
    StationaryInputs i;
    i.C_t_s = &C_t_s;
    i.b_a = &b_a;
    i.v_ts_t = &v;
    return i;
  }
};

/// Feeds `seconds` of samples f(t), w(t) (plus white noise acc_sd, gyro_sd); returns the last decision and the
/// number of stationary epochs.
template <class F, class W>
std::pair<bool, int> feed(StationaryDetector& d, const StationaryInputs& in, double seconds, F f, W w, double acc_sd,
                          double gyro_sd, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  bool last = false;
  int count = 0;
  for (int k = 0; k <= static_cast<int>(seconds * kRate); ++k) {
    ImuSample s;
    s.time = k / kRate;
    s.f_is_s = f(s.time) + acc_sd * Vec3(n(rng), n(rng), n(rng));
    s.omega_is_s = w(s.time) + gyro_sd * Vec3(n(rng), n(rng), n(rng));
    last = d.update(s, in);
    count += last;
    d.count(1.0 / kRate);
  }
  return {last, count};
}

const auto kGravity = [](double) { return Vec3(0.0, 0.0, -kG); };
const auto kNoRate = [](double) { return Vec3::Zero(); };

// The detectors' window (phonenav/ring_buffer.hpp) against std::deque: pushes and pops in bursts across several
// growths and wrap-arounds, indexing, front/back, iteration and clear.
TEST(RingBuffer, BehavesAsADeque) {
  phonenav::RingBuffer<std::pair<double, int>> r;
  std::deque<std::pair<double, int>> d;
  std::mt19937 rng(5);
  for (int step = 0; step < 20000; ++step) {
    const int push = static_cast<int>(rng() % 7), pop = static_cast<int>(rng() % 7);
    for (int k = 0; k < push; ++k) {
      r.push_back({step * 0.5, k});
      d.emplace_back(step * 0.5, k);
    }
    for (int k = 0; k < pop && !d.empty(); ++k) {
      r.pop_front();
      d.pop_front();
    }
    if (step % 5000 == 4999) {
      r.clear();
      d.clear();
    }
    ASSERT_EQ(r.size(), d.size());
    ASSERT_EQ(r.empty(), d.empty());
    if (d.empty()) continue;
    ASSERT_EQ(r.front(), d.front());
    ASSERT_EQ(r.back(), d.back());
    const std::size_t i = rng() % d.size();
    ASSERT_EQ(r[i], d[i]);
    std::size_t n = 0;
    for (const auto& x : r) ASSERT_EQ(x, d[n++]);
    ASSERT_EQ(n, d.size());
  }
}

}  // namespace

TEST(StationaryDetector, StillPhoneIsStationaryAfterOneWindow) {
  const FilterConfig c = default_config();
  StationaryDetector d(StationaryOptions::from(c));
  Still st;
  const auto [last, count] = feed(d, st.in(), 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg);
  EXPECT_TRUE(last);
  EXPECT_TRUE(d.stationary());
  // Not before the window is (nearly) full: 0.9 window_s of samples first.
  EXPECT_LE(count, static_cast<int>((3.0 - 0.9 * c.stat_window_s) * kRate) + 2);
  EXPECT_GT(count, static_cast<int>((3.0 - 1.0 - c.stat_window_s) * kRate));
  EXPECT_GT(d.stationary_time(), 1.0);
}

TEST(StationaryDetector, VibratingPhoneIsNot) {
  StationaryDetector d(StationaryOptions::from(default_config()));
  Still st;
  // Engine idle / rough road: 0.6 m/s^2 per axis, above stationary.acc_sd_mps2.
  const auto [last, count] = feed(d, st.in(), 3.0, kGravity, kNoRate, 0.6, 0.05 * kDeg);
  EXPECT_FALSE(last);
  EXPECT_EQ(count, 0);
  EXPECT_EQ(d.stationary_time(), 0.0);
}

TEST(StationaryDetector, TurningPhoneIsNot) {
  StationaryDetector d(StationaryOptions::from(default_config()));
  Still st;
  // A yaw rate growing by 20 deg/s every second: the window's rate SD is ~6 deg/s.
  const auto turn = [](double t) { return Vec3(0.0, 0.0, 20.0 * kDeg * t); };
  EXPECT_EQ(feed(d, st.in(), 3.0, kGravity, turn, 0.02, 0.05 * kDeg).second, 0);
}

TEST(StationaryDetector, SmoothBrakingIsNotAStandstill) {
  const FilterConfig c = default_config();
  StationaryDetector d(StationaryOptions::from(c));
  Still st;
  // A quiet window, but a constant 1.6 m/s^2 deceleration (the specific force resolved in t is not vertical).
  const auto brake = [](double) { return Vec3(-1.6, 0.0, -kG); };
  EXPECT_EQ(feed(d, st.in(), 3.0, brake, kNoRate, 0.02, 0.05 * kDeg).second, 0);
  // The same window with the attitude unknown (no filter yet) is judged by the IMU and the speed alone.
  StationaryDetector d2(StationaryOptions::from(c));
  StationaryInputs none;
  none.fix_speed = 0.0;
  none.fix_speed_time = 2.5;
  EXPECT_TRUE(feed(d2, none, 3.0, brake, kNoRate, 0.02, 0.05 * kDeg).first);
}

TEST(StationaryDetector, SpeedDecides) {
  const FilterConfig c = default_config();
  Still st;
  // A recent GNSS speed above stationary.max_speed_mps: a car gliding on a smooth road is not standing.
  StationaryDetector d(StationaryOptions::from(c));
  StationaryInputs in = st.in();
  in.fix_speed = 5.0;
  in.fix_speed_time = 2.5;
  EXPECT_FALSE(feed(d, in, 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg).first);
  // An old GNSS speed is not used: the filter's (zero) speed decides.
  StationaryDetector d2(StationaryOptions::from(c));
  in.fix_speed_time = -10.0;
  EXPECT_TRUE(feed(d2, in, 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg).first);
  // The filter's speed above the threshold.
  StationaryDetector d3(StationaryOptions::from(c));
  st.v = Vec3(1.0, 0.0, 0.0);
  EXPECT_FALSE(feed(d3, st.in(), 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg).first);
}

TEST(StationaryDetector, OffWhileHandledOrDisabled) {
  FilterConfig c = default_config();
  Still st;
  StationaryDetector d(StationaryOptions::from(c));
  StationaryInputs in = st.in();
  in.handling = true;
  EXPECT_EQ(feed(d, in, 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg).second, 0);
  c.stationary_enabled = false;
  StationaryDetector d2(StationaryOptions::from(c));
  EXPECT_EQ(feed(d2, st.in(), 3.0, kGravity, kNoRate, 0.02, 0.05 * kDeg).second, 0);
}

TEST(StationaryDetector, DrivingOffEndsTheStandstillAtOnce) {
  StationaryDetector d(StationaryOptions::from(default_config()));
  Still st;
  ASSERT_TRUE(feed(d, st.in(), 3.0, kGravity, kNoRate, 0.0, 0.0).first);
  // One sample of 1.5 m/s^2 forward (4 SDs of acc_sd above the window's mean): no longer stationary.
  ImuSample s;
  s.time = 3.01;
  s.f_is_s = Vec3(1.5, 0.0, -kG);
  EXPECT_FALSE(d.update(s, st.in()));
  d.count(0.01);
  EXPECT_EQ(d.stationary_time(), 0.0);
}
