// The GNSS policy alone (src/nav/gnss_policy.hpp): the accuracy-or-default rule, the gate and the re-acceptance,
// held speed and course, the queue with the time offset, and the offset's SD.
#include <gtest/gtest.h>

#include <cmath>

#include "nav/gnss_policy.hpp"
#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"

using namespace phonenav;
using phonenav::nav::FixNoise;
using phonenav::nav::GnssOptions;
using phonenav::nav::GnssPolicy;
using phonenav::nav::Hypothesis;
using L = phonenav::StandardLayout;

namespace {

constexpr double kLat = 59.4 * kDeg, kLon = 18.3 * kDeg, kAlt = 30.0;

/// A filter at (kLat, kLon, kAlt) driving north at 10 m/s, position known to 1 m, velocity to 0.1 m/s.
Hypothesis<L> hypothesis() {
  Hypothesis<L> h;
  h.f.x.nav.lat = kLat;
  h.f.x.nav.lon = kLon;
  h.f.x.nav.h = kAlt;
  h.f.x.nav.v_ts_t = Vec3(10.0, 0.0, 0.0);
  Filter<L>::MatN P = Filter<L>::MatN::Identity() * 1e-4;
  P.block<3, 3>(L::R, L::R) = Mat3::Identity();
  P.block<3, 3>(L::V, L::V) = Mat3::Identity() * 0.01;
  h.f.set_covariance(P);
  return h;
}

/// A fix `north_m` north of the filter's position, no speed or course, horizontal accuracy 2 m.
GnssFix fix_north(double t, double north_m) {
  GnssFix fx;
  fx.time = t;
  const earth::Radii R = earth::radii(kLat);
  fx.lat = kLat + north_m / (R.R_N + kAlt);
  fx.lon = kLon;
  fx.alt = kAlt;
  fx.h_acc = 2.0;
  fx.v_acc = 3.0;
  return fx;
}

GnssOptions options(FilterConfig c = default_config()) {
  c.gnss_estimate_time_offset = false;  // the offset's consider terms off: the gate sees the fix's own noise
  return GnssOptions::from(c);
}

}  // namespace

TEST(GnssPolicy, AccuracyOrDefault) {
  FilterConfig c = default_config();
  c.gnss_acc_scale = 1.5;
  const FixNoise n = FixNoise::from(c);
  GnssFix fx;
  fx.h_acc = 2.0;
  fx.v_acc = 4.0;
  fx.speed_acc = 0.2;
  fx.course_acc = 3.0 * kDeg;
  EXPECT_DOUBLE_EQ(n.h(fx), 3.0);
  EXPECT_DOUBLE_EQ(n.v(fx), 6.0);
  EXPECT_DOUBLE_EQ(n.speed(fx), 0.3);
  EXPECT_DOUBLE_EQ(n.course(fx), 4.5 * kDeg);
  // Not given (NaN), zero or negative: the configured defaults; the course has none (NaN: speed SD / speed).
  for (double bad : {kNaN, 0.0, -1.0}) {
    GnssFix g;
    g.h_acc = g.v_acc = g.speed_acc = g.course_acc = bad;
    EXPECT_DOUBLE_EQ(n.h(g), c.gnss_pos_sd_h);
    EXPECT_DOUBLE_EQ(n.v(g), c.gnss_pos_sd_v);
    EXPECT_DOUBLE_EQ(n.speed(g), c.gnss_speed_sd);
    EXPECT_TRUE(std::isnan(n.course(g)));
  }
  // gnss.use_accuracy false: always the defaults.
  c.gnss_use_accuracy = false;
  const FixNoise off = FixNoise::from(c);
  EXPECT_DOUBLE_EQ(off.h(fx), c.gnss_pos_sd_h);
  EXPECT_DOUBLE_EQ(off.speed(fx), c.gnss_speed_sd);
}

TEST(GnssPolicy, GatesAnOutlierAndAppliesAGoodFix) {
  const GnssPolicy<L> p(options());
  Hypothesis<L> h = hypothesis();
  const ModelCounter& c = h.f.counters[static_cast<int>(Model::Position)];
  p.apply(h, fix_north(1.0, 2.0), 1.0, false, 0.0);
  EXPECT_EQ(c.updates, 1);
  EXPECT_EQ(c.rejected, 0);
  const double lat_after_good = h.f.x.nav.lat;
  EXPECT_GT(lat_after_good, kLat);  // pulled towards the fix
  p.apply(h, fix_north(2.0, 300.0), 2.0, false, 0.0);
  EXPECT_EQ(c.rejected, 1);
  EXPECT_EQ(h.f.x.nav.lat, lat_after_good);  // not applied
}

TEST(GnssPolicy, ReacceptsAfterARunOfRejections) {
  const FilterConfig cfg = default_config();
  ASSERT_GT(cfg.gnss_reaccept_after, 0);
  const GnssPolicy<L> p(options(cfg));
  Hypothesis<L> h = hypothesis();
  const ModelCounter& c = h.f.counters[static_cast<int>(Model::Position)];
  const int n = static_cast<int>(cfg.gnss_reaccept_after);
  for (int k = 0; k < n; ++k) p.apply(h, fix_north(1.0 + k, 300.0), 1.0 + k, false, 0.0);
  EXPECT_EQ(c.rejected, n);
  EXPECT_EQ(c.reaccepted, 0);
  EXPECT_DOUBLE_EQ(h.f.x.nav.lat, kLat);
  // The next one widens the position covariance by the residual and is applied ungated: the car is really there.
  p.apply(h, fix_north(1.0 + n, 300.0), 1.0 + n, false, 0.0);
  EXPECT_EQ(c.reaccepted, 1);
  const earth::Radii R = earth::radii(kLat);
  EXPECT_GT((h.f.x.nav.lat - kLat) * (R.R_N + kAlt), 200.0);
}

TEST(GnssPolicy, PositionHeldAtALongStandstill) {
  const FilterConfig cfg = default_config();
  const GnssPolicy<L> p(options(cfg));
  Hypothesis<L> h = hypothesis();
  const ModelCounter& c = h.f.counters[static_cast<int>(Model::Position)];
  p.apply(h, fix_north(1.0, 2.0), 1.0, true, cfg.stat_hold_pos_after_s + 1.0);
  EXPECT_EQ(c.updates + c.rejected, 0);
  p.apply(h, fix_north(2.0, 2.0), 2.0, true, 0.5 * cfg.stat_hold_pos_after_s);
  EXPECT_EQ(c.updates, 1);
}

TEST(GnssPolicy, HeldSpeedAndCourseAreDropped) {
  GnssPolicy<L> p(options());
  GnssFix a = fix_north(1.0, 0.0);
  a.speed = 10.0;
  a.course = 0.3;
  EXPECT_FALSE(p.drop_held_speed_course(a));
  EXPECT_EQ(a.speed, 10.0);
  GnssFix b = a;  // the fused location repeats them bit for bit
  b.time = 2.0;
  EXPECT_TRUE(p.drop_held_speed_course(b));
  EXPECT_TRUE(std::isnan(b.speed));
  EXPECT_TRUE(std::isnan(b.course));
  EXPECT_TRUE(b.has_position());  // the position is still used
  GnssFix c = a;
  c.time = 3.0;
  c.speed = 10.0000001;
  EXPECT_FALSE(p.drop_held_speed_course(c));
}

TEST(GnssPolicy, AFixWaitsForTheTimeItDescribes) {
  FilterConfig cfg = default_config();
  cfg.gnss_estimate_time_offset = false;
  cfg.gnss_time_offset = 1.0;  // stamps 1 s after the time the fix describes
  GnssPolicy<L> p(GnssOptions::from(cfg));
  GnssFix a = fix_north(10.0, 0.0);
  a.speed = 7.0;
  p.queue(a);
  GnssFix out;
  EXPECT_FALSE(p.next_due(8.5, out));
  EXPECT_TRUE(p.next_due(9.0, out));
  EXPECT_EQ(out.time, 10.0);
  EXPECT_EQ(p.last_fix_speed(), 7.0);
  EXPECT_FALSE(p.next_due(20.0, out));  // the queue is empty
}

TEST(GnssPolicy, OffsetSd) {
  FilterConfig cfg = default_config();
  cfg.gnss_estimate_time_offset = false;
  EXPECT_EQ(GnssPolicy<L>(GnssOptions::from(cfg)).offset_sd(), 0.0);  // the configured offset is exact
  cfg.gnss_estimate_time_offset = true;
  GnssPolicy<L> p(GnssOptions::from(cfg));
  EXPECT_EQ(p.offset_sd(), 0.0);  // no fix with a course yet: nothing to estimate it from
  GnssFix a = fix_north(1.0, 0.0);
  a.speed = 10.0;
  a.course = 0.0;
  p.received(a, false);
  EXPECT_EQ(p.offset_sd(), GnssPolicy<L>::kOffsetPriorSd);  // not yet estimated: the prior
  for (int k = 0; k < 4; ++k) p.before_init(fix_north(10.0 * k, 0.0));  // 0.1 Hz fixes
  EXPECT_DOUBLE_EQ(p.median_fix_interval(), 10.0);
  EXPECT_EQ(p.offset_sd(), 0.0);  // too sparse for the estimator: never known, not counted
}
