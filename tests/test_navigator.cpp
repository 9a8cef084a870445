// The Navigator's scheduling rules (issue 3): no row claims to be initialized before initialization, the status
// sequence, the hypothesis-bank result in the summary, the late-GNSS rule (a fix stamped before the last IMU
// sample is applied at the current epoch, moved along the velocity, when at most gnss.max_lag_s old; dropped and
// counted otherwise), and a trip that fails (no GNSS, bank never settles) says so in the summary and in the
// CLI's exit code (1). The run loop's delay line for back-dated handling events (RowDelay, run_stream.hpp).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "phonenav/earth.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/nav_output.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/run.hpp"
#include "phonenav/run_stream.hpp"
#include "phonenav/sim/simulator.hpp"
#include "test_util.hpp"

using namespace phonenav;

namespace {

sim::SimOutput drive(std::uint64_t seed, double duration = 300.0) {
  sim::Scenario sc = sim::default_scenario();
  sc.duration_s = duration;
  return sim::simulate(sc, seed);
}

double mount_error_deg(const Mat3& C_b_s, const Mat3& truth) { return rad2deg(rotation_angle_between(C_b_s, truth)); }

// Feeds the drive with each fix delivered `delay` seconds after its time stamp (as phones deliver them).
// Returns the summary; `last` is the final epoch, `rms_h` the RMS horizontal position error against the truth
// over the initialized epochs after t = 60 s.
NavSummary run_delayed(const sim::SimOutput& s, double delay, const FilterConfig& cfg, NavEpoch& last, double& rms_h) {
  Navigator nav(cfg);
  std::size_t g = 0, ti = 0;
  double se = 0.0;
  long n = 0;
  for (const ImuSample& x : s.imu.samples) {
    nav.push_imu(x);
    while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time + delay <= x.time) nav.push_gnss(s.gnss.fixes[g++]);
    const NavEpoch& e = nav.current();
    if (e.status == NavStatus::Uninitialized || e.time < 60.0) continue;
    while (ti + 1 < s.truth.size() && s.truth[ti].time < e.time - 1e-9) ++ti;
    const TruthSample& t = s.truth[ti];
    if (std::abs(t.time - e.time) > 1e-6) continue;
    se += earth::ned_exact({t.lat, t.lon, t.alt}, {e.x.nav.lat, e.x.nav.lon, e.x.nav.h}).head<2>().squaredNorm();
    ++n;
  }
  last = nav.current();
  rms_h = n ? std::sqrt(se / n) : kNaN;
  return nav.summary();
}

struct CliResult {
  int code = -1;
  std::string err;
};

CliResult cli(const std::string& args) {
  const auto errf = std::filesystem::temp_directory_path() / ("phonenav_nav_test_err_" + std::to_string(::getpid()));
  const std::string cmd = test_support::cli_path().string() + " " + args + " 2> " + errf.string();
  const int st = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream f(errf);
  std::stringstream ss;
  ss << f.rdbuf();
  r.err = ss.str();
  std::filesystem::remove(errf);
  return r;
}

nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

struct TempDir {
  std::filesystem::path p;
  explicit TempDir(const std::string& tag)
      : p(std::filesystem::temp_directory_path() / ("phonenav_" + tag + "_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(p);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(p, ec);
  }
};

}  // namespace

TEST(Navigator, StatusSequenceAndNoRowInitializedBeforeInit) {
  const sim::SimOutput s = drive(11);
  Navigator nav;
  std::vector<NavStatus> seq;
  bool bad_row = false;
  nav.on_epoch([&](const NavEpoch& e) {
    if (seq.empty() || seq.back() != e.status) seq.push_back(e.status);
    // An uninitialized row carries no estimate in nav.csv: lat, lon, ... are empty (NaN).
    std::vector<double> row(nav_columns().size());
    nav_row(e, row.data());
    if (e.status == NavStatus::Uninitialized && (std::isfinite(row[1]) || std::isfinite(row[7]))) bad_row = true;
  });
  std::size_t g = 0;
  for (const ImuSample& x : s.imu.samples) {
    while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time <= x.time) nav.push_gnss(s.gnss.fixes[g++]);
    nav.push_imu(x);
  }
  EXPECT_FALSE(bad_row);
  ASSERT_GE(seq.size(), 3u);
  EXPECT_EQ(seq.front(), NavStatus::Uninitialized);
  EXPECT_EQ(seq[1], NavStatus::Bank);
  EXPECT_EQ(seq.back(), NavStatus::Nav);
  // Once initialized, never back to uninitialized; the bank runs once, before any single-filter row.
  for (std::size_t k = 1; k < seq.size(); ++k) EXPECT_NE(seq[k], NavStatus::Uninitialized);
  const NavSummary sum = nav.summary();
  EXPECT_TRUE(sum.initialized);
  EXPECT_TRUE(sum.bank.ran);
  EXPECT_TRUE(sum.bank.settled);
  EXPECT_GE(sum.bank.winner, 0);
  EXPECT_GT(sum.bank.winner_weight, 0.5);  // settled: with the hypotheses converged to its mount, the threshold
  EXPECT_GT(sum.bank.end_time, sum.bank.start_time);
  EXPECT_LT(mount_error_deg(nav.current().x.C_b_s, s.C_b_s), 2.0);
}

TEST(Navigator, LateFixesWithinMaxLagAreUsedAndOlderOnesDropped) {
  const sim::SimOutput s = drive(12);
  const FilterConfig cfg = default_config();
  NavEpoch on_time, late, too_late;
  double rms_a = 0, rms_b = 0, rms_c = 0;
  const NavSummary a = run_delayed(s, 0.0, cfg, on_time, rms_a);
  const NavSummary b = run_delayed(s, 0.35, cfg, late, rms_b);  // within the default max lag (1 s)
  const NavSummary c = run_delayed(s, cfg.gnss_max_lag + 0.5, cfg, too_late, rms_c);
  std::printf("horizontal RMS error after 60 s: fixes on time %.2f m, 0.35 s late %.2f m\n", rms_a, rms_b);
  EXPECT_EQ(a.gnss_late_dropped, 0);
  EXPECT_EQ(b.gnss_late_dropped, 0);
  EXPECT_TRUE(b.initialized);
  // Applied (moved along the velocity) rather than dropped: the delayed run ends as well as the on-time one.
  // (the last fix or two arrive after the last IMU sample, and the standstill hold pauses a slightly different
  // set of fixes).
  const double na = a.counters[static_cast<int>(Model::Position)].updates,
               nb = b.counters[static_cast<int>(Model::Position)].updates;
  EXPECT_NEAR(nb, na, std::max(2.0, 0.05 * na));
  EXPECT_LT(rms_b, 1.15 * rms_a + 0.2);
  EXPECT_LT(mount_error_deg(late.x.C_b_s, s.C_b_s), 2.0);
  // Beyond the max lag every fix arrives too late: all dropped and counted, and the trip never initializes.
  EXPECT_EQ(c.gnss_late_dropped, c.gnss_fixes);
  EXPECT_FALSE(c.initialized);
}

TEST(Navigator, SummaryAndCliSayWhenATripFails) {
  const sim::SimOutput s = drive(13, 180.0);
  TempDir dir("nav_fail");
  const auto imu = dir.p / "imu.csv", gnss = dir.p / "gnss.csv";
  io::write_imu_csv(imu.string(), s.imu);
  io::write_gnss_csv(gnss.string(), s.gnss);
  const std::string base = "run --imu " + imu.string() + " -o " + (dir.p / "nav.csv").string() + " --summary " +
                           (dir.p / "summary.json").string();

  // A good trip: exit 0, ok.
  {
    const CliResult r = cli(base + " --gnss " + gnss.string());
    EXPECT_EQ(r.code, 0) << r.err;
    const auto j = read_json(dir.p / "summary.json");
    EXPECT_TRUE(j["ok"].get<bool>());
    EXPECT_TRUE(j["problems"].empty());
  }
  // No GNSS at all (no --gnss): exit 1 and "no GNSS fixes".
  {
    const CliResult r = cli(base);
    EXPECT_EQ(r.code, 1) << r.err;
    const auto j = read_json(dir.p / "summary.json");
    EXPECT_FALSE(j["ok"].get<bool>());
    EXPECT_NE(j["problems"].dump().find("no GNSS fixes"), std::string::npos) << j["problems"].dump();
    EXPECT_NE(r.err.find("no GNSS"), std::string::npos) << r.err;
  }
  // A bank that cannot settle (threshold above any reachable weight, a short max time): exit 1 and the reason.
  {
    std::ofstream(dir.p / "cfg.yaml")
        << "bank:\n  weight_threshold: 0.999999999\n  min_time_s: 0\n  max_time_s: 3\n  prune_weight: 0\n";
    const CliResult r = cli(base + " --gnss " + gnss.string() + " --config " + (dir.p / "cfg.yaml").string());
    EXPECT_EQ(r.code, 1) << r.err;
    const auto j = read_json(dir.p / "summary.json");
    EXPECT_FALSE(j["ok"].get<bool>());
    EXPECT_NE(j["problems"].dump().find("did not settle"), std::string::npos) << j["problems"].dump();
  }
  // The library reports the same through NavSummary, without printing.
  {
    FilterConfig cfg = default_config();
    cfg.bank_weight_threshold = 0.999999999;
    cfg.bank_min_time_s = 0.0;
    cfg.bank_max_time_s = 3.0;
    cfg.bank_prune_weight = 0.0;
    const RunResult r = run_filter(s.imu, s.gnss, cfg);
    EXPECT_TRUE(r.summary.bank.ran);
    EXPECT_FALSE(r.summary.bank.settled);
    EXPECT_NEAR(r.summary.bank.end_time - r.summary.bank.start_time, 3.0, 0.1);
  }
}

// The covariance stays exactly symmetric at every epoch, through the bank, the initial stop (stationary hold), the
// pseudo-observations and the GNSS updates, both filters: the updates and predicts preserve exact symmetry (they do
// not restore it), so the initial covariance must be exactly symmetric too (it was not: a product of rotations).
TEST(NavigatorCovariance, ExactlySymmetricAtEveryEpoch) {
  sim::Scenario sc = sim::default_scenario();
  sc.duration_s = 150.0;
  const sim::SimOutput s = sim::simulate(sc, 3);
  for (FilterKind kind : {FilterKind::Aligned, FilterKind::Standard}) {
    FilterConfig cfg = default_config();
    cfg.filter = kind;
    Navigator nav(cfg);
    std::size_t g = 0;
    long checked = 0;
    for (const ImuSample& m : s.imu.samples) {
      while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time <= m.time) nav.push_gnss(s.gnss.fixes[g++]);
      nav.push_imu(m);
      if (!nav.initialized()) continue;
      const std::vector<double> P = nav.covariance();
      const int n = nav.state_dim();
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < i; ++j) ASSERT_EQ(P[i * n + j], P[j * n + i]) << "t " << m.time << " (" << i << ", " << j << ")";
      ++checked;
    }
    EXPECT_GT(checked, 2000);
  }
}

// The delay line of run_filter_stream: rows come out oldest first, once the filter is `lag` past them; a re-mark
// reaches the held rows from the onset on (never uninitialized ones); the ring stops growing at a lag's worth of
// rows and flush empties it.
TEST(RowDelay, HoldsALagOfRowsRemarksFromTheOnsetAndFlushes) {
  for (const double rate : {20.0, 100.0}) {
    RowDelay d(1.5);
    std::vector<NavEpoch> out;
    const auto emit = [&](const NavEpoch& e) { out.push_back(e); };
    std::size_t cap = 0;
    const int n = static_cast<int>(120 * rate);
    for (int k = 0; k < n; ++k) {
      NavEpoch e;
      e.time = k / rate;
      e.status = k < 10 ? NavStatus::Uninitialized : NavStatus::Nav;
      if (k == 5 * static_cast<int>(rate)) d.remark(e.time - 1.0);  // a detection at 5 s, onset 1 s before
      d.push(e, emit);
      d.release(e.time, emit);
      // every row older than the lag is out, none younger
      ASSERT_TRUE(out.empty() || out.back().time < e.time - 1.5);
      ASSERT_LE(d.size(), static_cast<std::size_t>(1.5 * rate) + 1);
      if (k == n / 2) cap = d.capacity();
    }
    EXPECT_EQ(d.capacity(), cap);  // no growth after the first look-back
    EXPECT_LE(d.capacity(), rate == 20.0 ? 32u : 256u);
    d.flush(emit);
    EXPECT_EQ(d.size(), 0u);
    ASSERT_EQ(out.size(), static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
      ASSERT_EQ(out[k].time, k / rate);
      const bool remarked = out[k].time >= 4.0 - 1e-12 && out[k].time < 5.0;
      EXPECT_EQ(out[k].status, k < 10 ? NavStatus::Uninitialized : remarked ? NavStatus::Handling : NavStatus::Nav)
          << "t " << out[k].time;
      if (remarked) {
        EXPECT_EQ(out[k].handling_onset, 4.0);
      }
    }
  }
  // Re-marking never touches uninitialized rows; a full ring at kMaxRows hands its oldest row out early.
  RowDelay d(1e9);
  std::vector<NavEpoch> out;
  const auto emit = [&](const NavEpoch& e) { out.push_back(e); };
  for (std::size_t k = 0; k < RowDelay::kMaxRows + 3; ++k) {
    NavEpoch e;
    e.time = static_cast<double>(k);
    d.push(e, emit);
  }
  d.remark(0.0);
  EXPECT_EQ(d.size(), RowDelay::kMaxRows);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[2].time, 2.0);
  d.flush(emit);
  for (const NavEpoch& e : out) EXPECT_EQ(e.status, NavStatus::Uninitialized);
}

// run_filter's delay: the same rows in the same order, and identical to the Navigator's epochs on a drive without
// handling events (nothing is re-marked), for the aligned filter (delayed) and the standard one (not delayed).
TEST(RowDelay, RunFilterRowsEqualTheNavigatorsWithoutEvents) {
  const sim::SimOutput s = sim::simulate(sim::default_scenario(), 4);
  for (const FilterKind kind : {FilterKind::Aligned, FilterKind::Standard}) {
    FilterConfig cfg = default_config();
    cfg.filter = kind;
    std::vector<NavEpoch> pushed;
    Navigator nav(cfg);
    nav.on_epoch([&](const NavEpoch& e) { pushed.push_back(e); });
    seed_time_offset_ahead(nav, s.imu, s.gnss);  // the offset looked for ahead and the fixes handed over on time, as merge_trip
    std::size_t g = 0;
    for (const ImuSample& x : s.imu.samples) {
      const double d = std::max(0.0, nav.time_offset());
      while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time - d <= x.time) nav.push_gnss(s.gnss.fixes[g++]);
      nav.push_imu(x);
    }
    const RunResult r = run_filter(s.imu, s.gnss, cfg);
    ASSERT_EQ(r.epochs.size(), pushed.size());
    for (std::size_t i = 0; i < pushed.size(); ++i) {
      ASSERT_EQ(r.epochs[i].time, pushed[i].time);
      ASSERT_EQ(r.epochs[i].status, pushed[i].status);
      ASSERT_EQ(r.epochs[i].x.nav.lat, pushed[i].x.nav.lat);
      ASSERT_EQ(r.epochs[i].x.nav.v_ts_t, pushed[i].x.nav.v_ts_t);
      ASSERT_EQ(r.epochs[i].x.C_b_s, pushed[i].x.C_b_s);
    }
  }
}

namespace {

// A drive through the navigator scored against its truth: the vehicle yaw and horizontal position RMS over the
// epochs with status nav after t = 60 s, the final mount error, the summary and its JSON.
struct Scored {
  NavSummary sm;
  nlohmann::json summary;
  double yaw_rms_deg = kNaN, pos_rms_m = kNaN, mount_err_deg = kNaN;
  long scored = 0;
};

Scored run_scored(const sim::SimOutput& s, const FilterConfig& cfg) {
  Navigator nav(cfg);
  std::size_t g = 0, ti = 0;
  double se = 0.0, sp = 0.0;
  Scored o;
  for (const ImuSample& x : s.imu.samples) {
    nav.push_imu(x);
    while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time <= x.time) nav.push_gnss(s.gnss.fixes[g++]);
    const NavEpoch& e = nav.current();
    if (e.status != NavStatus::Nav || e.time < 60.0) continue;
    while (ti + 1 < s.truth.size() && s.truth[ti].time < e.time - 1e-9) ++ti;
    const TruthSample& t = s.truth[ti];
    if (std::abs(t.time - e.time) > 1e-6) continue;
    const double dy = std::remainder(e.vehicle.yaw - t.yaw, 2.0 * kPi);
    se += dy * dy;
    sp += earth::ned_exact({t.lat, t.lon, t.alt}, {e.x.nav.lat, e.x.nav.lon, e.x.nav.h}).head<2>().squaredNorm();
    ++o.scored;
  }
  o.sm = nav.summary();
  o.summary = summary_json(o.sm, nav.current(), cfg);
  o.yaw_rms_deg = o.scored ? rad2deg(std::sqrt(se / o.scored)) : kNaN;
  o.pos_rms_m = o.scored ? std::sqrt(sp / o.scored) : kNaN;
  o.mount_err_deg = mount_error_deg(nav.current().x.C_b_s, s.C_b_s);
  return o;
}

// run_scored with one line printed: what was run, the bank, the mount error and the RMS after 60 s.
Scored run_reported(const sim::SimOutput& s, const FilterConfig& cfg, const std::string& what) {
  const Scored o = run_scored(s, cfg);
  std::printf("%s: %d hypotheses, bank ended at %.1f s, mount error %.2f deg, vehicle yaw RMS %.2f deg, horizontal "
              "position RMS %.1f m after 60 s\n",
              what.c_str(), o.sm.bank.size, o.sm.bank.end_time, o.mount_err_deg, o.yaw_rms_deg, o.pos_rms_m);
  return o;
}

// Sparse GNSS: keeps fixes 0, n, 2n, ... of the drive (n = 5: 0.2 Hz from the simulator's 1 Hz).
void keep_every_nth_fix(sim::SimOutput& s, std::size_t n) {
  std::vector<GnssFix> kept;
  for (std::size_t i = 0; i < s.gnss.fixes.size(); i += n) kept.push_back(s.gnss.fixes[i]);
  s.gnss.fixes = std::move(kept);
}

}  // namespace

// Position-only GNSS (no speed, no course: GGA-only NMEA, GPX tracks) on default-scenario seed 12: a straight at
// constant speed from 14 to 40 s tells the yaw hypotheses apart by noise alone. With bank.prune_weight 1e-6 the true
// one was dropped there, the bank settled on a wrong one and the trip ran with the vehicle yaw 77 deg RMS and the
// positions 89 m RMS off, exit code 0 and no warning. Now the default is 1e-20, and a summary whose position fixes
// were mostly gated out warns (nav_output.hpp, kInconsistentRejectedShare). Bounds: the mount within 5 deg (the
// studies' failed-run threshold), the vehicle yaw within 3 deg RMS after 60 s (measured 0.2); the old setting is
// run too, as the fault the warning must catch.
TEST(NavigatorBank, PositionOnlyGnssKeepsTheTrueHypothesisThroughAStraight) {
  const sim::SimOutput s = drive(12, 150.0);
  auto run = [&](double prune) {
    FilterConfig cfg = default_config();
    cfg.use_gnss_speed = false;
    cfg.use_gnss_course = false;
    cfg.bank_prune_weight = prune;
    const Scored o = run_scored(s, cfg);
    EXPECT_GT(o.scored, 100);
    EXPECT_TRUE(o.sm.bank.settled);
    std::printf("position-only GNSS, seed 12, bank.prune_weight %g: winner %d at %.1f s, mount error %.2f deg, "
                "vehicle yaw RMS %.2f deg, warnings %s\n",
                prune, o.sm.bank.winner, o.sm.bank.end_time, o.mount_err_deg, o.yaw_rms_deg,
                o.summary["warnings"].dump().c_str());
    return o;
  };
  const Scored now = run(default_config().bank_prune_weight);
  EXPECT_LT(now.mount_err_deg, 5.0);
  EXPECT_LT(now.yaw_rms_deg, 3.0);
  EXPECT_TRUE(now.summary["warnings"].empty());
  const Scored old = run(1e-6);
  // The old setting loses the true hypothesis: the vehicle yaw runs tens of degrees off (the mount alone can look
  // near right when the wrong hypothesis differs from the true one mostly in the phone yaw).
  ASSERT_GT(old.yaw_rms_deg, 5.0) << "the old setting no longer fails here: pick another fault for the warning";
  ASSERT_EQ(old.summary["warnings"].size(), 1u);
  EXPECT_NE(old.summary["warnings"][0].get<std::string>().find("GNSS updates inconsistent"), std::string::npos);
}

// Fixes 5 s apart (0.2 Hz: some phones' logs, decimated tracks), default-scenario seed 1. The NHC tells the yaw
// hypotheses apart within seconds; with the bank ending after 10 s on time alone it had seen two fixes, and its
// winner's mount was 37 deg off with an SD of 2 deg. The filter then gated out 11 right GNSS speeds in a row and ran
// 78 m RMS off (max 634 m). Now the bank also waits for bank.min_fixes (6) fixes. Through the CLI on 30 seeds: worst
// 3.5 m RMS, median 2.8 m (was worst 78 m). Bounds: 10 m RMS, the mount within 5 deg; the old rule (no fix count)
// must still fail here.
TEST(NavigatorBank, SparseFixesBankWaitsForEnoughOfThem) {
  sim::SimOutput s = drive(1, 300.0);
  keep_every_nth_fix(s, 5);
  FilterConfig cfg = default_config();
  const std::string what = "0.2 Hz fixes, seed 1, bank.min_fixes ";
  const Scored now = run_reported(s, cfg, what + std::to_string(static_cast<int>(cfg.bank_min_fixes)));
  EXPECT_GT(now.scored, 1000);
  EXPECT_LT(now.pos_rms_m, 10.0);
  EXPECT_LT(now.mount_err_deg, 5.0);
  EXPECT_GE(now.sm.bank.end_time - now.sm.bank.start_time, 5.0 * (default_config().bank_min_fixes - 1));
  cfg.bank_min_fixes = 0;
  const Scored old = run_reported(s, cfg, what + "0");
  ASSERT_GT(old.pos_rms_m, 20.0) << "the old rule no longer fails on this drive: pick another for the guard";
}

// Fixes 10 s apart (0.1 Hz), default-scenario seed 10: a yaw hypothesis half the bank's spacing off (22.5 deg with
// 8) drives the NHC along the wrong axis for 10 s between fixes; the bank's winner then ran 607 m RMS off. The bank
// now gets finer with the fix interval beyond 1.25 x 5 s (K = 8 T / 5 s: 16 at 0.1 Hz; unchanged at 1 and 0.2 Hz).
// Through the CLI on 30 seeds at 0.1 Hz: 1 drive off (seed 15, 449 m; 347 m with 8) against 2 with 8, median 3.2 m.
// Bounds: 10 m RMS; with bank.hypotheses 4 (8 after the rule, the old bank) this drive must still fail.
TEST(NavigatorBank, VerySparseFixesGetAFinerBank) {
  sim::SimOutput s = drive(10, 600.0);
  keep_every_nth_fix(s, 10);
  FilterConfig cfg = default_config();
  const Scored now = run_reported(s, cfg, "0.1 Hz fixes, seed 10, bank.hypotheses " + std::to_string(cfg.bank_size));
  EXPECT_EQ(now.sm.bank.size, 2 * default_config().bank_size);
  EXPECT_GT(now.scored, 1000);
  EXPECT_LT(now.pos_rms_m, 10.0);
  EXPECT_LT(now.mount_err_deg, 5.0);
  cfg.bank_size = default_config().bank_size / 2;
  const Scored old = run_reported(s, cfg, "0.1 Hz fixes, seed 10, bank.hypotheses " + std::to_string(cfg.bank_size));
  EXPECT_EQ(old.sm.bank.size, default_config().bank_size);
  ASSERT_GT(old.pos_rms_m, 20.0) << "8 hypotheses no longer fail on this drive: pick another for the guard";
}

// Position-only fixes 5 s apart (a GPX track logged every 5 s): no two fixes are within init.position_baseline_s
// (3 s), and such a track never initialized. Now the chord to the newest earlier fix up to init.sparse_baseline_s
// (12 s) back initializes it, but only while the IMU shows steady driving (speed change and heading change over
// half the chord below 1 m/s and 5 deg): from a chord taken while speeding up, seed 1 started 7 m/s slow and ran
// 409 m RMS off. Through the CLI on 30 seeds (every fifth fix, speed and course blanked): all initialize, 28 within
// 8.5 m RMS (median 3.7 m); 2 are not (51 m, and 497 m with the inconsistency warning: a bank settled during a
// constant-speed cruise, where the phone-yaw hypothesis and its 180-degree twin differ by noise). Bounds: 10 m RMS,
// mount within 5 deg; with sparse_baseline_s 0 it must not initialize.
TEST(NavigatorInit, SparsePositionOnlyFixesInitialize) {
  for (const std::uint64_t seed : {1u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    sim::SimOutput s = drive(seed, 600.0);
    keep_every_nth_fix(s, 5);
    for (GnssFix& f : s.gnss.fixes) f.speed = f.course = f.speed_acc = f.course_acc = kNaN;
    const Scored o = run_scored(s, default_config());
    ASSERT_TRUE(o.sm.initialized);
    std::printf("position-only fixes at 0.2 Hz, seed %d: initialized at %.1f s, bank ended %.1f s, mount error %.2f "
                "deg, vehicle yaw RMS %.2f deg, horizontal position RMS %.1f m after 60 s\n",
                static_cast<int>(seed), o.sm.init_time, o.sm.bank.end_time, o.mount_err_deg, o.yaw_rms_deg,
                o.pos_rms_m);
    EXPECT_TRUE(o.sm.init_from_positions);
    EXPECT_GT(o.scored, 1000);
    EXPECT_LT(o.pos_rms_m, 10.0);
    EXPECT_LT(o.mount_err_deg, 5.0);
    FilterConfig old = default_config();
    old.init_sparse_baseline_s = 0.0;
    EXPECT_FALSE(run_scored(s, old).sm.initialized);
  }
}

// Fixes without speed or course (GPX tracks, GGA-only NMEA): before init.position_baseline_s every such trip failed
// ("never initialized"). The first velocity now comes from two position fixes 0.9-3 s apart, once its speed is
// at least init.min_speed_mps and 5 times its noise (sqrt(2) h_acc / dt). Seed 13 stands still for 11 s: with
// the noise test left out it initialized at rest (a 3 m/s chord from 2.6 m fixes 1 s apart, course 150 deg off)
// and settled driving backwards (vehicle yaw 178 deg RMS off). Seed 1 initializes while speeding up: through the
// CLI (its CSV files, speed and course blanked) it started 4 m/s slow without the acceleration term in the chord's
// SD (3.3 sigma), the bank settled on a mount 43 deg off and the trip ran away (positions 187 m RMS off); this
// in-memory run of the same drive passes without that term too (the failure depends on the last digits), so seed
// 1 here is one more drive, not a guard of the term. Both 600 s, as `phonenav simulate` makes them. Bounds as above.
TEST(NavigatorInit, PositionOnlyFixesInitializeOnceMoving) {
  for (const std::uint64_t seed : {13u, 1u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    sim::SimOutput s = drive(seed, 600.0);
    for (GnssFix& f : s.gnss.fixes) {
      f.speed = kNaN;
      f.course = kNaN;
      f.speed_acc = kNaN;
      f.course_acc = kNaN;
    }
    const Scored o = run_scored(s, default_config());
    ASSERT_TRUE(o.sm.initialized);
    EXPECT_TRUE(o.sm.init_from_positions);
    std::size_t k = 0;
    while (k + 1 < s.truth.size() && s.truth[k].time < o.sm.init_time) ++k;
    const double v_init = s.truth[k].v_tb_t.head<2>().norm();
    std::printf("fixes without speed/course, seed %d: initialized at %.1f s (true speed %.1f m/s), mount error "
                "%.2f deg, vehicle yaw RMS %.2f deg after 60 s\n",
                static_cast<int>(seed), o.sm.init_time, v_init, o.mount_err_deg, o.yaw_rms_deg);
    EXPECT_GT(v_init, 2.0);  // not at rest
    EXPECT_LT(o.mount_err_deg, 5.0);
    EXPECT_LT(o.yaw_rms_deg, 3.0);
    FilterConfig old = default_config();
    old.init_position_baseline_s = 0.0;  // the old rule: only a fix with speed and course initializes
    EXPECT_FALSE(run_scored(s, old).sm.initialized);
  }
}
