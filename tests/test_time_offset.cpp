// The GNSS time offset (time_offset.hpp, docs/conventions.md "Time"): the estimator on synthetic course and gyro
// series with a known offset (any phone orientation), silence on straight roads, and the navigator on simulated
// drives whose fixes describe the car d seconds before their stamps: the offset found, applied, and the vehicle yaw
// as good as on time.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "phonenav/navigator.hpp"
#include "phonenav/run.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/time_offset.hpp"
#include "test_util.hpp"

using namespace phonenav;

namespace {

// A car's yaw rate (rad/s, about the down axis): turns of 6-12 s, both ways, at up to 25 deg/s, with straights.
double yaw_rate(double t) {
  const double period = 30.0, tt = std::fmod(t, period);
  const int k = static_cast<int>(t / period);
  const double dur = 6.0 + 6.0 * ((k * 7) % 5) / 4.0;
  const double amp = deg2rad(8.0 + 17.0 * ((k * 3) % 4) / 3.0) * ((k % 2) ? 1.0 : -1.0);
  if (tt > dur) return 0.0;
  return amp * std::sin(kPi * tt / dur) * std::sin(kPi * tt / dur);
}

// IMU at 50 Hz in a phone rotated by C_s_b, fixes at 1 Hz whose course is the car's course d seconds before the
// stamp, with white course noise.
void synthetic(double d, double turn_scale, const Mat3& C_s_b, TimeOffsetEstimator& est, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const double T = 600.0, dt = 0.02;
  // course(t) by integrating the yaw rate finely
  std::vector<double> course(static_cast<std::size_t>(T / 0.001) + 10, 0.0);
  for (std::size_t i = 1; i < course.size(); ++i) course[i] = course[i - 1] + turn_scale * yaw_rate(i * 0.001) * 0.001;
  auto course_at = [&](double t) { return course[static_cast<std::size_t>(std::max(0.0, t) / 0.001)]; };
  double next_fix = 5.0;
  for (double t = 0.0; t <= T; t += dt) {
    ImuSample s;
    s.time = t;
    const Vec3 w_b(0.01 * n(rng), 0.01 * n(rng), turn_scale * yaw_rate(t));
    s.omega_is_s = C_s_b * w_b + Vec3(n(rng), n(rng), n(rng)) * 0.003;
    s.f_is_s = C_s_b * Vec3(0.3 * n(rng), 0.0, -9.81) + Vec3(n(rng), n(rng), n(rng)) * 0.05;
    est.add_imu(s);
    if (t >= next_fix) {
      GnssFix f;
      f.time = t;
      f.speed = 15.0;
      f.course = wrap_pi(course_at(t - d) + deg2rad(0.5) * n(rng));
      est.add_fix(f);
      next_fix += 1.0;
    }
  }
}

}  // namespace

TEST(TimeOffset, FindsTheOffsetWhateverThePhoneOrientation) {
  std::mt19937_64 rng(3);
  for (double d : {-0.8, 0.0, 0.4, 1.5, 2.7}) {
    std::normal_distribution<double> n(0.0, 1.0);
    Quat q(n(rng), n(rng), n(rng), n(rng));
    q.normalize();
    TimeOffsetEstimator est;
    synthetic(d, 1.0, q.toRotationMatrix(), est, 11 + static_cast<std::uint64_t>(10 * d + 10));
    ASSERT_TRUE(est.ready()) << d;
    EXPECT_NEAR(est.estimate(), d, 0.03) << d;
    EXPECT_LT(est.sd(), 0.05) << d;
    EXPECT_LT(std::abs(est.estimate() - d), 4.0 * est.sd() + 0.01) << d << " sd " << est.sd();
  }
}

TEST(TimeOffset, StraightRoadsTellNothing) {
  TimeOffsetEstimator est;
  synthetic(1.0, 0.0, Mat3::Identity(), est, 5);
  EXPECT_FALSE(est.ready());
}

namespace {

struct DriveResult {
  NavSummary sum;
  double yaw_rmse_deg = kNaN;
};

// The default scenario's drive with every fix stamped d seconds late (it describes the car d s before its stamp),
// pushed as run_filter pushes them (at the first IMU sample at or after the stamp). Vehicle yaw RMSE after 120 s.
DriveResult run_late(const sim::SimOutput& s, double d, const FilterConfig& cfg) {
  GnssSeries g = s.gnss;
  for (GnssFix& f : g.fixes) f.time += d;
  DriveResult out;
  double se = 0.0;
  long n = 0;
  std::size_t ti = 0;
  RunOptions ro;
  const RunResult r = run_filter(s.imu, g, cfg, ro, [&](const NavEpoch& e) {
    if (e.status == NavStatus::Uninitialized || e.status == NavStatus::Bank || e.time < 120.0) return;
    while (ti + 1 < s.truth.size() && s.truth[ti].time < e.time - 1e-9) ++ti;
    if (std::abs(s.truth[ti].time - e.time) > 1e-6) return;
    const double err = wrap_pi(e.vehicle.yaw - s.truth[ti].yaw);
    se += err * err;
    ++n;
  });
  out.sum = r.summary;
  out.yaw_rmse_deg = n ? rad2deg(std::sqrt(se / n)) : kNaN;
  return out;
}

// The estimator on: it is off by default (docs/conventions.md, "The GNSS time offset").
FilterConfig estimating_config() {
  FilterConfig c = default_config();
  c.gnss_estimate_time_offset = true;
  return c;
}

}  // namespace

// Latencies 0-2 s: estimated within 0.05 s (these drives' phone sits on the axle: the restricted fit stands, the
// likelihood-ratio test finding no lever arm; the joint fit alone was 0.06 s off on seed 2). The vehicle yaw within 2 x the on-time drive's (+0.1 deg) for fixes up
// to 1 s late (the target is 1.2 x up to 2 s: not met, docs/conventions.md "The GNSS time offset"). With the
// offset not estimated (the behaviour before) fixes 1 s late lost seed 1 (105 deg RMS) and doubled seed 2's error.
constexpr double kTol = 0.05;  // s
TEST(TimeOffset, NavigatorEstimatesAndAppliesTheLatency) {
  const int seeds = test_support::scaled(3, 1);
  for (int seed = 1; seed <= seeds; ++seed) {
    const sim::SimOutput s = sim::simulate(sim::default_scenario(), seed);
    const FilterConfig cfg = estimating_config();
    const DriveResult on_time = run_late(s, 0.0, cfg);
    for (double d : {0.5, 1.0, 2.0}) {
      const DriveResult late = run_late(s, d, cfg);
      ASSERT_TRUE(late.sum.time_offset_estimated) << "seed " << seed << " d " << d;
      EXPECT_NEAR(late.sum.time_offset_estimate, d, kTol) << "seed " << seed;
      EXPECT_NEAR(late.sum.time_offset, d, kTol) << "seed " << seed;
      if (d <= 1.0) {
        EXPECT_LE(late.yaw_rmse_deg, 2.0 * on_time.yaw_rmse_deg + 0.1)
            << "seed " << seed << " d " << d << " on time " << on_time.yaw_rmse_deg;
      }
    }
    EXPECT_LT(std::abs(on_time.sum.time_offset), 0.05) << "seed " << seed;
  }
}

// Early fixes (negative offset) wait for the IMU to reach the time they describe.
TEST(TimeOffset, EarlyFixesWait) {
  const sim::SimOutput s = sim::simulate(sim::default_scenario(), 2);
  const DriveResult on_time = run_late(s, 0.0, estimating_config());
  const DriveResult early = run_late(s, -0.6, estimating_config());
  ASSERT_TRUE(early.sum.time_offset_estimated);
  EXPECT_NEAR(early.sum.time_offset, -0.6, kTol);
  EXPECT_LE(early.yaw_rmse_deg, 2.0 * on_time.yaw_rmse_deg + 0.1);  // as late fixes up to 1 s
}

namespace {

// The estimator alone over a simulated drive (every sample and fix, as the navigator feeds it).
TimeOffsetEstimator estimate_over(const sim::SimOutput& s) {
  TimeOffsetEstimator est;
  std::size_t g = 0;
  for (const ImuSample& x : s.imu.samples) {
    for (; g < s.gnss.fixes.size() && s.gnss.fixes[g].time <= x.time; ++g) est.add_fix(s.gnss.fixes[g]);
    est.add_imu(x);
  }
  return est;
}

}  // namespace

// A phone ahead of the rear axle turns the course before the car's heading does (omega l_x / v), and the axle's
// side-slip after it (k v omega): fitted as a time shift alone, they read as an offset of -l_x / v + k v, -0.1 to
// -0.2 s here. The fit with the two terms: no bias over the drives, every drive within 0.1 s, and where the joint
// fit is used, SDs of the offset and of the lever arm that are honest (their z-scores' RMS below 2). Before the two
// terms (checked on the same drives): a mean error of -0.09 s, every drive 3-10 SD off. Drives whose joint fit is not ready keep the restricted fit (l_x, k at their
// priors), whose SD leaves their bias out (docs/conventions.md, "The GNSS time offset").
TEST(TimeOffset, ALeverArmAndSlipDoNotBiasTheOffset) {
  // Always 12 drives (the estimator alone: 3 s under ASan): the mean of 4 has an SD of 0.04 s.
  const int seeds = 12;
  sim::Scenario sc = sim::default_scenario();
  sc.lever_arm_m = {2.0, 0.2, -0.5};
  sc.side_slip_deg_per_g = 4.0;
  sc.gnss_latency_s = 1.0;
  double sum_err = 0.0, z2_d = 0.0, z2_l = 0.0;
  int joint = 0;
  for (int seed = 1; seed <= seeds; ++seed) {
    const TimeOffsetEstimator est = estimate_over(sim::simulate(sc, 500 + seed));
    ASSERT_TRUE(est.ready()) << "seed " << seed;
    const double err = est.estimate() - sc.gnss_latency_s;
    std::printf("seed %d: offset %.3f +- %.3f s (joint %d), l_x %.2f +- %.2f m, slip %.1f +- %.1f deg/g\n", seed,
                est.estimate(), est.sd(), est.joint() ? 1 : 0, est.lever_arm(), est.lever_arm_sd(),
                rad2deg(est.slip()) * 9.80665, rad2deg(est.slip_sd()) * 9.80665);
    EXPECT_LT(std::abs(err), std::max(0.1, 3.0 * est.sd())) << "seed " << seed;
    sum_err += err;
    if (est.joint()) {
      ++joint;
      z2_d += std::pow(err / est.sd(), 2);
      z2_l += std::pow((est.lever_arm() - sc.lever_arm_m[0]) / est.lever_arm_sd(), 2);
    }
  }
  EXPECT_LT(std::abs(sum_err / seeds), 0.05);  // +0.005 s (the old estimator: -0.094 s)
  ASSERT_GE(joint, seeds / 2);
  EXPECT_LT(std::sqrt(z2_d / joint), 2.0);
  EXPECT_LT(std::sqrt(z2_l / joint), 2.0);
}

// Turns all taken at one speed cannot tell the offset from the lever arm and the slip (omega, omega / v and
// omega v are proportional): the joint fit is not declared ready there and the restricted fit stands. Before the
// linearized SD, the joint fit's SSR profile found a minimum 0.1-0.17 s off with an SD of 0.05-0.07 s (the
// synthetic drives of FindsTheOffsetWhateverThePhoneOrientation, at a constant 15 m/s).
TEST(TimeOffset, OneSpeedKeepsTheRestrictedFit) {
  for (double d : {0.0, 1.5}) {
    TimeOffsetEstimator est;
    synthetic(d, 1.0, Mat3::Identity(), est, 21);
    ASSERT_TRUE(est.ready()) << d;
    EXPECT_FALSE(est.joint()) << d << " sd " << est.sd();
    EXPECT_GT(est.lever_arm_sd(), 1.0) << d;  // the prior's 2 m, barely narrowed
  }
}
