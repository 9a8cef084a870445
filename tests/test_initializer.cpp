// The initializer alone (src/nav/initializer.hpp): roll and pitch from a tilted gravity vector, the first velocity
// from a fix's speed and course or from two position fixes, and the fixes that cannot initialize.
#include <gtest/gtest.h>

#include <cmath>

#include "nav/initializer.hpp"
#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/so3.hpp"

using namespace phonenav;
using phonenav::nav::InitialState;
using phonenav::nav::Initializer;
using phonenav::nav::InitOptions;

namespace {

constexpr double kLat = 59.4 * kDeg, kLon = 18.3 * kDeg, kAlt = 30.0, kG = 9.82;
const auto kNoOffsetSd = [] { return 0.0; };

/// The specific force of a phone at rest with attitude C_t_s: f = -C_s_t g_t.
Vec3 at_rest(const Mat3& C_t_s) { return -(C_t_s.transpose() * Vec3(0.0, 0.0, kG)); }

/// `seconds` of 100 Hz samples ending at t_end, specific force f, angular rate w.
void feed(Initializer& init, double t_end, double seconds, const Vec3& f, const Vec3& w) {
  ImuSample last;
  bool have = false;
  for (int k = static_cast<int>(seconds * 100.0); k >= 0; --k) {
    ImuSample s;
    s.time = t_end - k / 100.0;
    s.f_is_s = f;
    s.omega_is_s = w;
    init.track(s, have ? &last : nullptr);
    last = s;
    have = true;
  }
}

GnssFix fix(double t, double north_m, double speed, double course) {
  GnssFix fx;
  fx.time = t;
  const earth::Radii R = earth::radii(kLat);
  fx.lat = kLat + north_m / (R.R_N + kAlt);
  fx.lon = kLon;
  fx.alt = kAlt;
  fx.speed = speed;
  fx.course = course;
  fx.h_acc = 2.0;
  return fx;
}

}  // namespace

TEST(Initializer, LevelledAttitudeFromATiltedGravityVector) {
  for (const auto& [roll, pitch] : {std::pair{20.0, -10.0}, std::pair{-150.0, 40.0}, std::pair{5.0, 85.0}}) {
    const Mat3 C = dcm_from_euler(roll * kDeg, pitch * kDeg, 1.2);  // any yaw: gravity does not see it
    const Euler e = euler_from_dcm(Initializer::leveled_attitude(at_rest(C)));
    EXPECT_NEAR(e.roll, roll * kDeg, 1e-9) << roll << " " << pitch;
    EXPECT_NEAR(e.pitch, pitch * kDeg, 1e-9) << roll << " " << pitch;
    EXPECT_NEAR(e.yaw, 0.0, 1e-12);
  }
}

TEST(Initializer, FromAFixWithSpeedAndCourse) {
  const FilterConfig c = default_config();
  Initializer init(InitOptions::from(c));
  const Mat3 C = dcm_from_euler(20.0 * kDeg, -10.0 * kDeg, 0.0);
  feed(init, 10.0, 2.0, at_rest(C), Vec3::Zero());  // a quiet window
  InitialState st;
  ASSERT_TRUE(init.initial_state(fix(10.0, 0.0, 12.0, 30.0 * kDeg), 10.0, 0.0, kNoOffsetSd, st));
  EXPECT_TRUE(st.level_from_quiet_window);
  EXPECT_FALSE(st.from_positions);
  EXPECT_LT(rotation_angle_between(st.C_level, C), 1e-9);
  EXPECT_NEAR(euler_from_dcm(st.C_t_b).yaw, 30.0 * kDeg, 1e-12);
  EXPECT_NEAR(st.x.nav.v_ts_t.x(), 12.0 * std::cos(30.0 * kDeg), 1e-12);
  EXPECT_NEAR(st.x.nav.v_ts_t.y(), 12.0 * std::sin(30.0 * kDeg), 1e-12);
  EXPECT_EQ(st.x.nav.lat, fix(10.0, 0.0, 12.0, 0.0).lat);  // on time: not moved
  EXPECT_EQ(st.pos_sd_h, 2.0);                             // the fix's accuracy
  EXPECT_EQ(st.level_sd, c.init_phone_level_sd);
  EXPECT_EQ(st.vel_sd, c.init_vel_sd);
}

// A logger writing 0 for an unknown accuracy: the initial position SD is the default, as for the position updates
// (FixNoise), not 0 (a position covariance of zero, and every later fix gated out against it).
TEST(Initializer, AZeroAccuracyIsNoAccuracy) {
  const FilterConfig c = default_config();
  Initializer init(InitOptions::from(c));
  feed(init, 10.0, 2.0, at_rest(Mat3::Identity()), Vec3::Zero());
  GnssFix f = fix(10.0, 0.0, 12.0, 0.0);
  f.h_acc = 0.0;
  f.v_acc = -1.0;
  InitialState st;
  ASSERT_TRUE(init.initial_state(f, 10.0, 0.0, kNoOffsetSd, st));
  EXPECT_EQ(st.pos_sd_h, c.init_pos_sd);
  EXPECT_EQ(st.pos_sd_v, std::max(c.init_pos_sd, c.gnss_pos_sd_v));
}

TEST(Initializer, ALateFixIsMovedAlongTheVelocity) {
  Initializer init(InitOptions::from(default_config()));
  feed(init, 10.5, 2.0, at_rest(Mat3::Identity()), Vec3::Zero());
  InitialState st;
  // The fix describes the car 0.5 s before the current epoch, driving north at 10 m/s: 5 m north of it now.
  ASSERT_TRUE(init.initial_state(fix(10.0, 0.0, 10.0, 0.0), 10.5, 0.0, kNoOffsetSd, st));
  const earth::Radii R = earth::radii(kLat);
  EXPECT_NEAR((st.x.nav.lat - kLat) * (R.R_N + kAlt), 5.0, 1e-6);
}

TEST(Initializer, FromTwoPositionFixes) {
  const FilterConfig c = default_config();
  Initializer init(InitOptions::from(c));
  feed(init, 12.0, 3.0, at_rest(Mat3::Identity()), Vec3::Zero());
  InitialState st;
  // Positions only, 20 m north in 2 s: 10 m/s, course north.
  EXPECT_FALSE(init.initial_state(fix(10.0, 0.0, kNaN, kNaN), 10.0, 0.0, kNoOffsetSd, st));  // nothing to pair with
  ASSERT_TRUE(init.initial_state(fix(12.0, 20.0, kNaN, kNaN), 12.0, 0.0, kNoOffsetSd, st));
  EXPECT_TRUE(st.from_positions);
  EXPECT_NEAR(st.x.nav.v_ts_t.x(), 10.0, 1e-4);
  EXPECT_NEAR(st.x.nav.v_ts_t.y(), 0.0, 1e-4);
  EXPECT_GT(st.course_sd, c.init_course_sd);  // the fixes' noise over the chord
}

TEST(Initializer, AChordWithinTheNoiseIsNoCourse) {
  Initializer init(InitOptions::from(default_config()));
  feed(init, 11.0, 2.0, at_rest(Mat3::Identity()), Vec3::Zero());
  InitialState st;
  // A car standing still with 2 m fixes: 3 m apart in 1 s is within 5 SDs of their noise.
  EXPECT_FALSE(init.initial_state(fix(10.0, 0.0, kNaN, kNaN), 10.0, 0.0, kNoOffsetSd, st));
  EXPECT_FALSE(init.initial_state(fix(11.0, 3.0, kNaN, kNaN), 11.0, 0.0, kNoOffsetSd, st));
}

TEST(Initializer, TooSlowOrNoPositionDoesNotInitialize) {
  const FilterConfig c = default_config();
  Initializer init(InitOptions::from(c));
  feed(init, 10.0, 2.0, at_rest(Mat3::Identity()), Vec3::Zero());
  InitialState st;
  EXPECT_FALSE(init.initial_state(fix(10.0, 0.0, 0.5 * c.init_min_speed, 0.0), 10.0, 0.0, kNoOffsetSd, st));
  GnssFix nopos = fix(10.0, 0.0, 10.0, 0.0);
  nopos.alt = kNaN;
  EXPECT_FALSE(init.initial_state(nopos, 10.0, 0.0, kNoOffsetSd, st));
}

TEST(Initializer, NoQuietWindowLevelsFromTheTrailingOneWithAWiderPrior) {
  const FilterConfig c = default_config();
  Initializer init(InitOptions::from(c));
  const Mat3 C = dcm_from_euler(-8.0 * kDeg, 4.0 * kDeg, 0.0);
  // Rotating faster than level.max_rate_deg_s all along (the rate does not change the mean specific force here).
  feed(init, 10.0, 2.0, at_rest(C), Vec3(0.0, 0.0, 2.0 * c.level_max_rate));
  InitialState st;
  ASSERT_TRUE(init.initial_state(fix(10.0, 0.0, 10.0, 0.0), 10.0, 0.0, kNoOffsetSd, st));
  EXPECT_FALSE(st.level_from_quiet_window);
  EXPECT_GE(st.level_sd, 15.0 * kDeg);
  EXPECT_LT(rotation_angle_between(st.C_level, C), 1e-9);
}
