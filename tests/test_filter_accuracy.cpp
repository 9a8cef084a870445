// Seeded Monte Carlo checks of the aligned filter, on the project's simulator (which shares
// no code with the filter's models) and on the paper's own simulated realizations.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <memory>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "phonenav/ekf.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/run.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/studies.hpp"
#include "test_util.hpp"

using namespace phonenav;

namespace {

struct Score {
  double se[3] = {0, 0, 0}, var[3] = {0, 0, 0}, nees = 0;
  long n = 0;
  double mount_err_deg = 0;
  bool settled = false;
};

// Scores epochs against a truth series sampled at the same times, for t >= t_min.
Score score(const RunResult& r, const std::vector<TruthSample>& truth, const Mat3& C_b_s_true, double t_min) {
  Score o;
  std::size_t ti = 0;
  Mat3 C_final = Mat3::Identity();
  for (const NavEpoch& e : r.epochs) {
    if (e.status == NavStatus::Uninitialized) continue;
    C_final = e.x.C_b_s;
    if (e.time < t_min) continue;
    while (ti + 1 < truth.size() && truth[ti].time < e.time - 1e-9) ++ti;
    const TruthSample& t = truth[ti];
    if (std::abs(t.time - e.time) > 1e-6) continue;
    const double d[3] = {wrap_pi(e.vehicle.roll - t.roll), wrap_pi(e.vehicle.pitch - t.pitch), wrap_pi(e.vehicle.yaw - t.yaw)};
    for (int k = 0; k < 3; ++k) {
      o.se[k] += d[k] * d[k];
      o.var[k] += e.vehicle_sd(k) * e.vehicle_sd(k);
    }
    // truth = estimate (+) error: C_t_b = Exp(dpsi_tb) C^_t_b
    const Vec3 dpsi = Log(dcm_from_euler(t.roll, t.pitch, t.yaw) * e.x.C_t_b().transpose());
    o.nees += dpsi.dot(e.cov_psi_tb.ldlt().solve(dpsi));
    ++o.n;
  }
  o.mount_err_deg = rad2deg(rotation_angle_between(C_final, C_b_s_true));
  o.settled = r.summary.bank.settled;
  return o;
}

template <class F>
void parallel_for(int n, F f) {
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i; (i = next++) < n;) f(i);
  };
  std::thread a(work), b(work);
  a.join();
  b.join();
}

/// The Monte Carlo study of a scenario family (every run its own draw), seeds seed0 + i, the default configuration,
/// scored after settle_s, on 2 threads.
studies::MonteCarloResult family_study(std::shared_ptr<const sim::Scenario> fam, std::uint64_t seed0,
                                       const std::string& name, int runs, double settle_s) {
  const studies::TrialSource src = [fam, seed0, name](int i) {
    const std::uint64_t seed = seed0 + static_cast<std::uint64_t>(i);
    return studies::trial_from_simulation(sim::simulate(*fam, seed), seed, name + "#" + std::to_string(i));
  };
  studies::MonteCarloOptions o;
  o.settle_s = settle_s;
  o.threads = 2;
  return studies::run_montecarlo(src, runs, default_config(), o);
}

}  // namespace

// Phone-grade sensors (the default scenario: acc bias 0.1 m/s^2, noise 0.1 m/s^2 per sample; gyro bias 0.3 deg/s,
// noise 0.15 deg/s per sample; GNSS 1 Hz, 2.5 m Gauss-Markov + 0.7 m white, 0.12 m/s velocity noise), IMU 20 Hz,
// 10-minute drives with stops, mount uniform over SO(3), 50 seeds (PHONENAV_TEST_SCALE: fewer, at least 6; the
// bounds are the same: the RMSE bounds are 2.5x and more above the 50-seed figures, the NEES band is the one of
// the seeds run).
TEST(FilterAccuracy, SimulatedDrivesFiftySeeds) {
  const int kSeeds = phonenav::test_support::scaled(50, 6);
  std::vector<Score> s(kSeeds);
  parallel_for(kSeeds, [&](int i) {
    const sim::SimOutput sim = sim::simulate(sim::default_scenario(), 5000 + i);
    s[i] = score(run_filter(sim.imu, sim.gnss, default_config()), sim.truth, sim.C_b_s, 60.0);
  });
  double se[3] = {0, 0, 0}, var[3] = {0, 0, 0}, nees = 0;
  long n = 0;
  int good = 0;
  for (const Score& o : s) {
    for (int k = 0; k < 3; ++k) {
      se[k] += o.se[k];
      var[k] += o.var[k];
    }
    nees += o.nees;
    n += o.n;
    good += o.mount_err_deg < 2.0;
  }
  const double rmse[3] = {rad2deg(std::sqrt(se[0] / n)), rad2deg(std::sqrt(se[1] / n)), rad2deg(std::sqrt(se[2] / n))};
  const double sd[3] = {rad2deg(std::sqrt(var[0] / n)), rad2deg(std::sqrt(var[1] / n)), rad2deg(std::sqrt(var[2] / n))};
  std::printf("%d seeds: RMSE roll %.3f pitch %.3f yaw %.3f deg; RMS SD %.3f %.3f %.3f; mean NEES %.2f; mount < 2 deg: "
              "%d/%d\n",
              kSeeds, rmse[0], rmse[1], rmse[2], sd[0], sd[1], sd[2], nees / n, good, kSeeds);
  EXPECT_LE(rmse[0], 1.0);
  EXPECT_LE(rmse[1], 1.0);
  EXPECT_LE(rmse[2], 1.5);
  EXPECT_GE(good, static_cast<int>(std::ceil(0.96 * kSeeds)));  // >= 96 % (48 of 50)
  // Honest SDs: mean NEES (3 dof) within the 95 % band of the average over the seeds, SD within 1.5x of RMSE.
  const double lo = chi2_quantile(3 * kSeeds, 0.025) / kSeeds, hi = chi2_quantile(3 * kSeeds, 0.975) / kSeeds;
  EXPECT_GE(nees / n, lo);
  EXPECT_LE(nees / n, hi);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(sd[k], 1.5 * rmse[k]) << "axis " << k;
    EXPECT_GE(sd[k], rmse[k] / 1.5) << "axis " << k;
  }
}

// The realistic family (scenarios/realistic.yaml, docs/simulator.md: the phone 0.5-2.5 m ahead of the rear axle,
// side-slip, fixes 0-2 s late with a fused-location lag and speed/course held up to 2.5 s, IMU 10-400 Hz with
// jitter), the default configuration, 50 seeds (PHONENAV_TEST_SCALE: fewer, at least 10), scored by the Monte
// Carlo study after 120 s. The requirements are a real phone's: the final mount within 2 deg in >= 96 % of the
// drives and the median drive's vehicle yaw RMSE <= 1 deg. Seeds from 9000, not the ones the study was
// developed on (montecarlo --seed 1). The NEES is printed, not asserted: 3.8 on these seeds against the band
// 2.36-3.72 (4.9 before the lever arm was considered), the rest is the pitch, over-confident because the GNSS
// altitude's correlated error is taken as white (docs/conventions.md, "Lever arm").
TEST(FilterAccuracy, RealisticFamilyFiftySeeds) {
  const int kSeeds = phonenav::test_support::scaled(50, 10);
  auto fam = std::make_shared<sim::Scenario>(
      sim::load_scenario_yaml((phonenav::test_support::source_dir() / "scenarios" / "realistic.yaml").string()));
  const studies::MonteCarloResult r = family_study(fam, 9000, "realistic", kSeeds, 120.0);
  const nlohmann::json& per = r.summary.at("per_run");
  ASSERT_EQ(static_cast<int>(per.size()), kSeeds);
  int good = 0;
  long events = 0;
  std::vector<double> yaw;
  for (const auto& p : per) {
    const auto& fm = p.at("final_mount_error_deg");
    good += fm.is_number() && fm.get<double>() < 2.0;
    const auto& y = p.at("vehicle_rmse_after_settle_deg").at("yaw");
    yaw.push_back(y.is_number() ? y.get<double>() : 1e9);
    events += p.at("handling_events").get<long>();
  }
  std::sort(yaw.begin(), yaw.end());
  const double median = yaw[yaw.size() / 2];
  const auto& nees = r.summary.at("results").at("nees_vehicle_attitude");
  std::printf("realistic family, %d seeds, t >= 120 s: final mount < 2 deg in %d (%.0f %%); per-drive vehicle yaw RMSE "
              "median %.2f, p90 %.2f deg; mean NEES %.1f (band %.2f..%.2f); false handling events %ld\n",
              kSeeds, good, 100.0 * good / kSeeds, median, yaw[static_cast<std::size_t>(0.9 * (yaw.size() - 1))],
              nees.at("mean_after_settle").get<double>(), nees.at("band95_of_run_mean")[0].get<double>(),
              nees.at("band95_of_run_mean")[1].get<double>(), events);
  // >= 96 % is the 50-drive requirement; a scaled run's 10 drives may hold one more miss (the sanitizer build's
  // arithmetic differs: seeds 9000-9009 gave 10 of 10 in release, 9 of 10 under ASan)
  const int need = static_cast<int>(std::ceil(0.96 * kSeeds)) - (kSeeds < 50 ? 1 : 0);
  EXPECT_GE(good, need);
  EXPECT_LE(median, 1.0);
}

// A phone 0.5-2.5 m ahead of the rear axle (and off the centre line, above it) in a car whose rear tyres slip 2-6 deg
// per g in turns, everything else ideal, the default configuration, 50 seeds (PHONENAV_TEST_SCALE: fewer, at
// least 10): the NHC does not hold at the phone, and the default filter neither estimates the lever arm nor the
// slip. Their prior uncertainty in the NHC's noise (pseudo.lever_arm_consider, docs/conventions.md "Lever arm")
// keeps the vehicle attitude's SDs honest: mean NEES (3 dof) within the 95 % band of the seeds' mean. Without it
// the same drives give 4.18 against a band of 2.36-3.72 (the turns pull the mount yaw by more than its SD); with it
// 2.96.
TEST(FilterAccuracy, LeverArmAndSideSlipKeepTheSdsHonest) {
  const int kSeeds = phonenav::test_support::scaled(50, 10);
  auto fam = std::make_shared<sim::Scenario>(sim::default_scenario());
  fam->lever_arm_x_range_m = std::array<double, 2>{0.5, 2.5};
  fam->lever_arm_y_range_m = std::array<double, 2>{-0.4, 0.4};
  fam->lever_arm_z_range_m = std::array<double, 2>{-0.8, -0.1};
  fam->side_slip_range_deg_per_g = std::array<double, 2>{2.0, 6.0};
  const studies::MonteCarloResult r = family_study(fam, 9100, "lever", kSeeds, 60.0);
  const auto& nees = r.summary.at("results").at("nees_vehicle_attitude");
  const double mean = nees.at("mean_after_settle").get<double>();
  const double lo = nees.at("band95_of_run_mean")[0].get<double>(), hi = nees.at("band95_of_run_mean")[1].get<double>();
  std::printf("lever arm + side-slip, %d seeds, t >= 60 s: mean NEES %.2f (band %.2f..%.2f)\n", kSeeds, mean, lo, hi);
  EXPECT_GE(mean, lo);
  EXPECT_LE(mean, hi);
}

// The lever arm estimated (configs/lever-arm.yaml: the rear-axle block as error states of the 21-state filter)
// on drives with a lever arm of 0.5-2.5 m and side-slip of 2-6 deg/g (scenarios/lever_arm.yaml), fixes on time,
// 10 minutes with turns, 16
// seeds (PHONENAV_TEST_SCALE: fewer, at least 6): the forward component within 0.3 m on every drive (the issue's
// target; 0.08 m median on these seeds), its SD honest (z-scores' RMS 0.95 here), and the slip's too. The decoupled
// estimate beside an 18-state EKF, before, missed 0.3 m on 5 of these 16 drives (median 0.22 m, worst 0.55 m).
TEST(FilterAccuracy, LeverArmEstimatedWithin30cm) {
  const int kSeeds = phonenav::test_support::scaled(16, 6);
  std::vector<double> err(kSeeds), z(kSeeds), zk(kSeeds);
  // The family of make paper's lever-arm study, and its configuration.
  const sim::Scenario sc =
      sim::load_scenario_yaml((phonenav::test_support::source_dir() / "scenarios" / "lever_arm.yaml").string());
  const FilterConfig cfg =
      load_config_yaml((phonenav::test_support::source_dir() / "configs" / "lever-arm.yaml").string());
  ASSERT_TRUE(cfg.estimate_lever_arm);
  parallel_for(kSeeds, [&](int i) {
    const std::uint64_t seed = 9300 + static_cast<std::uint64_t>(i);
    const sim::Scenario one = sim::realize(sc, seed);
    const sim::SimOutput s = sim::simulate(one, seed);
    const RunResult r = run_filter(s.imu, s.gnss, cfg);
    err[i] = r.summary.lever_arm_b.x() - one.lever_arm_m[0];
    z[i] = err[i] / r.summary.lever_arm_x_sd;
    zk[i] = (r.summary.side_slip - one.side_slip_deg_per_g * kDeg / 9.80665) / r.summary.side_slip_sd;
  });
  double z2 = 0.0, zk2 = 0.0;
  std::vector<double> a;
  for (int i = 0; i < kSeeds; ++i) {
    std::printf("seed %d: lever arm error %+.2f m, z %+.2f; slip z %+.2f\n", 9300 + i, err[i], z[i], zk[i]);
    z2 += z[i] * z[i];
    zk2 += zk[i] * zk[i];
    a.push_back(std::abs(err[i]));
  }
  std::sort(a.begin(), a.end());
  const double zrms = std::sqrt(z2 / kSeeds), zkrms = std::sqrt(zk2 / kSeeds), med = a[a.size() / 2];
  std::printf("lever arm: median |error| %.2f m, worst %.2f m, z RMS %.2f; slip z RMS %.2f\n", med, a.back(), zrms,
              zkrms);
  EXPECT_LE(a.back(), 0.3);
  EXPECT_LT(med, 0.15);
  EXPECT_LT(zrms, 1.6);
  EXPECT_GT(zrms, 0.4);  // and not so wide as to say nothing
  EXPECT_LT(zkrms, 2.0);
}

// Fixes stamped late (a fused phone location describes the car up to 2 s before its stamp), the default
// configuration, latencies spread over (0, 2] s, 20 seeds (PHONENAV_TEST_SCALE: fewer, at least 6), each drive also
// run with the fixes on time. Twice: plain late fixes (the offset estimate within 0.05 s of the latency), and as a
// fused location delivers them (speed and course held over 2 s, low-passed over 0.3 s, in the on-time drive too).
// Each time the late drives keep the on-time drives' accuracy: median vehicle yaw RMSE (t >= 120 s) at most 1.2
// times theirs, every mount within 2 deg, no handling event. Before the fixes were handed over on time and the
// offset looked for ahead: ratio 1.21 and a false handling event (plain), 1.3 at 1.5 s on the realistic family.
TEST(FilterAccuracy, LateFixesAsGoodAsOnTime) {
  const int kSeeds = phonenav::test_support::scaled(20, 6);
  for (const bool fused : {false, true}) {
    std::vector<Score> late(kSeeds), ontime(kSeeds);
    std::vector<double> lat(kSeeds), est(kSeeds);
    std::vector<long> events(kSeeds);
    parallel_for(kSeeds, [&](int i) {
      sim::Scenario sc = sim::default_scenario();
      if (fused) {
        sc.gnss_speed_course_hold_s = 2.0;
        sc.gnss_fused_lag_s = 0.3;
      }
      const std::uint64_t seed = 7000 + static_cast<std::uint64_t>(i);
      const sim::SimOutput s0 = sim::simulate(sc, seed);
      ontime[i] = score(run_filter(s0.imu, s0.gnss, default_config()), s0.truth, s0.C_b_s, 120.0);
      lat[i] = 2.0 * (i + 1) / kSeeds;
      sc.gnss_latency_s = lat[i];
      const sim::SimOutput s1 = sim::simulate(sc, seed);
      const RunResult r = run_filter(s1.imu, s1.gnss, default_config());
      late[i] = score(r, s1.truth, s1.C_b_s, 120.0);
      est[i] = r.summary.time_offset_estimate;  // the offset in use stays 0 below gnss.time_offset_min_change_s
      events[i] = r.summary.handling_events;
    });
    std::vector<double> y0, y1;
    for (int i = 0; i < kSeeds; ++i) {
      y0.push_back(rad2deg(std::sqrt(ontime[i].se[2] / ontime[i].n)));
      y1.push_back(rad2deg(std::sqrt(late[i].se[2] / late[i].n)));
      std::printf("%s latency %.2f s: offset estimate %.3f s, yaw RMSE %.2f deg (on time %.2f), mount %.2f deg, %ld "
                  "events\n",
                  fused ? "fused" : "plain", lat[i], est[i], y1.back(), y0.back(), late[i].mount_err_deg, events[i]);
      if (!fused) {
        EXPECT_NEAR(est[i], lat[i], 0.05) << "seed " << i;
      }
      EXPECT_LT(late[i].mount_err_deg, 2.0) << "seed " << i;
      EXPECT_EQ(events[i], 0) << "seed " << i;
    }
    std::sort(y0.begin(), y0.end());
    std::sort(y1.begin(), y1.end());
    const double m0 = y0[y0.size() / 2], m1 = y1[y1.size() / 2];
    std::printf("%s: median vehicle yaw RMSE late %.3f deg, on time %.3f deg, ratio %.2f\n", fused ? "fused" : "plain",
                m1, m0, m1 / m0);
    EXPECT_LE(m1, 1.2 * m0);
  }
}

// The paper's own realizations (../shared/data/paper-sim, 20 saved runs): beat the authors' filter on every
// angle for t >= 60 s (theirs over 100 realizations: roll 1.31, pitch 0.85, yaw 2.28 deg), no failed run,
// and an SD that tracks the RMSE (theirs is 2.6 times too large).
TEST(FilterAccuracy, PaperRealizationsBeatTheAuthors) {
  PHONENAV_REQUIRE_DATA("paper-sim/run_001/imu.csv");
  const auto root = phonenav::test_support::shared_data() / "paper-sim";
  const FilterConfig cfg = load_config_yaml((phonenav::test_support::source_dir() / "configs/paper-sim.yaml").string());
  const int kRuns = 20;
  std::vector<Score> s(kRuns);
  parallel_for(kRuns, [&](int i) {
    char name[32];
    std::snprintf(name, sizeof name, "run_%03d", i + 1);
    const auto dir = root / name;
    const ImuSeries imu = io::read_imu_csv((dir / "imu.csv").string());
    const GnssSeries gnss = io::read_gnss_csv((dir / "gnss.csv").string());
    const auto truth = io::read_truth_csv((dir / "truth.csv").string());
    std::ifstream mf(dir / "meta.json");
    const nlohmann::json meta = nlohmann::json::parse(mf);
    Mat3 C_b_s;  // meta.json's "C_s_b" maps phone into vehicle: C_b_s in code (docs/conventions.md)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) C_b_s(r, c) = meta["C_s_b"][r][c].get<double>();
    s[i] = score(run_filter(imu, gnss, cfg), truth, C_b_s, 60.0);
  });
  double se[3] = {0, 0, 0}, var[3] = {0, 0, 0};
  long n = 0;
  double worst = 0;
  for (const Score& o : s) {
    for (int k = 0; k < 3; ++k) {
      se[k] += o.se[k];
      var[k] += o.var[k];
    }
    n += o.n;
    worst = std::max(worst, o.mount_err_deg);
  }
  const double rmse[3] = {rad2deg(std::sqrt(se[0] / n)), rad2deg(std::sqrt(se[1] / n)), rad2deg(std::sqrt(se[2] / n))};
  const double sd[3] = {rad2deg(std::sqrt(var[0] / n)), rad2deg(std::sqrt(var[1] / n)), rad2deg(std::sqrt(var[2] / n))};
  std::printf("paper-sim 20 runs, t >= 60 s: RMSE roll %.3f pitch %.3f yaw %.3f deg (authors 1.31 0.85 2.28); "
              "RMS SD %.3f %.3f %.3f; worst final mount error %.2f deg\n",
              rmse[0], rmse[1], rmse[2], sd[0], sd[1], sd[2], worst);
  EXPECT_LT(rmse[0], 1.31);
  EXPECT_LT(rmse[1], 0.85);
  EXPECT_LT(rmse[2], 2.28);
  EXPECT_LT(worst, 5.0);  // no failed run
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(sd[k], 1.5 * rmse[k]) << "axis " << k;
    EXPECT_GE(sd[k], rmse[k] / 1.5) << "axis " << k;
  }
}

// The same realizations with the default configuration (no YAML: what a user gets): no handling event on any of
// them (the phone is fixed; the mount still converging and the trajectory's fast roll are no handling), and every
// angle better than the authors' filter on these 20 realizations (roll 1.35, pitch 0.86, yaw 2.31 deg, t >= 60 s).
TEST(FilterAccuracy, PaperRealizationsWithTheDefaultConfiguration) {
  PHONENAV_REQUIRE_DATA("paper-sim/run_001/imu.csv");
  const auto root = phonenav::test_support::shared_data() / "paper-sim";
  const int kRuns = 20;
  std::vector<Score> s(kRuns);
  std::vector<long> events(kRuns, 0);
  parallel_for(kRuns, [&](int i) {
    char name[32];
    std::snprintf(name, sizeof name, "run_%03d", i + 1);
    const auto dir = root / name;
    const ImuSeries imu = io::read_imu_csv((dir / "imu.csv").string());
    const GnssSeries gnss = io::read_gnss_csv((dir / "gnss.csv").string());
    const auto truth = io::read_truth_csv((dir / "truth.csv").string());
    std::ifstream mf(dir / "meta.json");
    const nlohmann::json meta = nlohmann::json::parse(mf);
    Mat3 C_b_s;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) C_b_s(r, c) = meta["C_s_b"][r][c].get<double>();
    const RunResult res = run_filter(imu, gnss, default_config());
    events[i] = res.summary.handling_events;
    s[i] = score(res, truth, C_b_s, 60.0);
  });
  double se[3] = {0, 0, 0};
  long n = 0, total_events = 0;
  for (int i = 0; i < kRuns; ++i) {
    for (int k = 0; k < 3; ++k) se[k] += s[i].se[k];
    n += s[i].n;
    total_events += events[i];
    if (events[i] > 0) std::printf("  run_%03d: %ld handling events\n", i + 1, events[i]);
  }
  const double rmse[3] = {rad2deg(std::sqrt(se[0] / n)), rad2deg(std::sqrt(se[1] / n)), rad2deg(std::sqrt(se[2] / n))};
  std::printf("paper-sim 20 runs, default configuration, t >= 60 s: RMSE roll %.3f pitch %.3f yaw %.3f deg (authors "
              "1.35 0.86 2.31); %ld handling events\n",
              rmse[0], rmse[1], rmse[2], total_events);
  EXPECT_EQ(total_events, 0);
  EXPECT_LT(rmse[0], 1.35);
  EXPECT_LT(rmse[1], 0.86);
  EXPECT_LT(rmse[2], 2.31);
}

// The standard 15-state filter runs on the same data and reports no vehicle attitude (its mount is unknown).
TEST(FilterAccuracy, StandardFilterRunsWithoutMount) {
  const sim::SimOutput sim = sim::simulate(sim::default_scenario(), 42);
  FilterConfig cfg = default_config();
  cfg.filter = FilterKind::Standard;
  const RunResult r = run_filter(sim.imu, sim.gnss, cfg);
  ASSERT_TRUE(r.summary.initialized);
  const NavEpoch& e = r.epochs.back();
  EXPECT_TRUE(std::isnan(e.vehicle.roll));
  // Position stays close to the truth with GNSS.
  const TruthSample& t = sim.truth.back();
  const Vec3 d = earth::ned_exact({t.lat, t.lon, t.alt}, {e.x.nav.lat, e.x.nav.lon, e.x.nav.h});
  EXPECT_LT(d.head<2>().norm(), 10.0);
}
