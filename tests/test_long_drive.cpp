// Numerical soundness over a long trip: a simulated 10-hour drive at 20 Hz (720,000 IMU epochs, GNSS
// at 1 Hz; stops, reversing, the phone handled 40-80 times) through the navigator with the fast filter path. Every 3 minutes the covariance must be finite,
// exactly symmetric and positive definite (smallest eigenvalue > 0, and not collapsing relative to the largest);
// no epoch may carry a NaN; the estimate stays close to the truth to the end. Then the same trip through
// `phonenav run` (streaming imu.csv) must stay under 50 MB resident.
// PHONENAV_TEST_SCALE (test_util.hpp) shortens the drive (at least 1 h, with proportionally fewer handling events
// and covariance checks); under AddressSanitizer the resident size is reported, not bounded (its shadow memory and
// quarantine are not the program's).
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Eigenvalues>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "phonenav/io/csv.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/sim/simulator.hpp"
#include "test_util.hpp"

using namespace phonenav;

namespace {

/// The drive's length: 10 h, or less under PHONENAV_TEST_SCALE (at least 1 h).
double drive_s() { return phonenav::test_support::scaled_s(36000.0, 3600.0); }

const sim::SimOutput& ten_hours() {
  static const sim::SimOutput s = [] {
    sim::Scenario sc = sim::default_scenario();
    sc.duration_s = drive_s();
    sc.imu_rate_hz = 20.0;
    sc.truth_rate_hz = 1.0;
    // Real driving: the phone handled 40-80 times (in 10 h), reversing after a fifth of the stops.
    const double f = drive_s() / 36000.0;
    sc.handling_count_min = std::round(40.0 * f);
    sc.handling_count_max = std::round(80.0 * f);
    sc.reverse_prob = 0.2;
    return sim::simulate(sc, 77);
  }();
  return s;
}

}  // namespace

TEST(LongDrive, TenHoursCovarianceStaysPositiveDefinite) {
  const sim::SimOutput& s = ten_hours();
  ASSERT_GE(s.imu.samples.size(), static_cast<std::size_t>(drive_s() * 20.0) - 1000);
  Navigator nav(default_config());
  bool finite = true;
  double first_bad = kNaN;
  nav.on_epoch([&](const NavEpoch& e) {
    if (e.status == NavStatus::Uninitialized) return;
    const bool ok = std::isfinite(e.x.nav.lat) && std::isfinite(e.x.nav.lon) && std::isfinite(e.x.nav.h) &&
                    e.x.nav.v_ts_t.allFinite() && e.x.nav.C_t_s.allFinite() && e.x.C_b_s.allFinite() &&
                    e.pos_sd.allFinite() && e.vel_sd.allFinite() && e.mount_sd.allFinite() && e.phone_sd.allFinite();
    if (!ok && finite) {
      finite = false;
      first_bad = e.time;
    }
  });
  const auto& fixes = s.gnss.fixes;
  std::size_t g = 0;
  const std::size_t every = static_cast<std::size_t>(180.0 * 20.0);  // 3 minutes
  int checks = 0;
  double min_eig_seen = 1e300, min_ratio_seen = 1e300;
  // The track all through the drive, not only at its end: once every speed was gated out after a handling event
  // and the filter ran 150 km off for hours before it happened to recover by the end.
  double worst_h = 0.0, worst_h_t = kNaN;
  std::size_t ti = 0;
  int scored = 0;
  for (std::size_t k = 0; k < s.imu.samples.size(); ++k) {
    const ImuSample& x = s.imu.samples[k];
    while (g < fixes.size() && fixes[g].time <= x.time) nav.push_gnss(fixes[g++]);
    nav.push_imu(x);
    if (k % every == 0 && nav.initialized()) {  // on whole seconds, where the truth has a sample
      while (ti + 1 < s.truth.size() && s.truth[ti + 1].time <= x.time + 1e-9) ++ti;
      const TruthSample& tr = s.truth[ti];
      const NavEpoch& ec = nav.current();
      if (std::abs(tr.time - x.time) < 0.1 && ec.status == NavStatus::Nav) {
        const double h =
            earth::ned_offset({tr.lat, tr.lon, tr.alt}, {ec.x.nav.lat, ec.x.nav.lon, ec.x.nav.h}).head<2>().norm();
        if (!(h <= worst_h)) worst_h = h, worst_h_t = x.time;
        ++scored;
      }
    }
    if (k % every != every - 1 || !nav.initialized()) continue;
    const std::vector<double> c = nav.covariance();
    const int n = nav.state_dim();
    ASSERT_EQ(c.size(), static_cast<std::size_t>(n * n));
    Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(c.data(), n, n);
    ASSERT_TRUE(P.allFinite()) << "t = " << x.time;
    ASSERT_EQ(P, P.transpose()) << "P not symmetric at t = " << x.time;
    // Scale to unit diagonal (the states have very different units), then look at the eigenvalues.
    const Eigen::VectorXd d = P.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd Cn = d.asDiagonal() * P * d.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(P, Eigen::EigenvaluesOnly);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> esn(Cn, Eigen::EigenvaluesOnly);
    const double lmin = es.eigenvalues().minCoeff();
    const double ratio = esn.eigenvalues().minCoeff();  // correlation matrix: in (0, 1]
    min_eig_seen = std::min(min_eig_seen, lmin);
    min_ratio_seen = std::min(min_ratio_seen, ratio);
    ASSERT_GT(lmin, 0.0) << "P not positive definite at t = " << x.time;
    ASSERT_GT(ratio, 1e-12) << "P nearly singular at t = " << x.time;
    ++checks;
  }
  EXPECT_TRUE(finite) << "first epoch with a NaN at t = " << first_bad;
  EXPECT_GE(checks, static_cast<int>(drive_s() / 180.0) - 10);  // 190 of 200 in 10 h
  const NavSummary sum = nav.summary();
  EXPECT_TRUE(sum.initialized);
  EXPECT_EQ(sum.imu_nonincreasing, 0);
  // Still tracking the truth after 10 hours: position within a few GNSS sigmas, mount within a few degrees.
  const NavEpoch& e = nav.current();
  const TruthSample& t = s.truth.back();
  const Vec3 dpos = earth::ned_offset({t.lat, t.lon, t.alt}, {e.x.nav.lat, e.x.nav.lon, e.x.nav.h});
  EXPECT_LT(dpos.head<2>().norm(), 15.0);
  EXPECT_GE(scored, checks / 2);
  EXPECT_LT(worst_h, 50.0) << "at t = " << worst_h_t;
  const Mat3 mount_end = dcm_from_euler(t.mount_roll, t.mount_pitch, t.mount_yaw);  // after the last handling event
  EXPECT_LT(rad2deg(rotation_angle_between(e.x.C_b_s, mount_end)), 3.0);
  EXPECT_GE(sum.handling_events, static_cast<long>(s.handling.size()));
  std::printf("  worst horizontal error at %d checks with status nav: %.1f m at %.0f s\n", scored, worst_h, worst_h_t);
  std::printf("  %d checks; min eigenvalue of P %.3e, of the correlation matrix %.3e; final horizontal error %.2f m, "
              "mount error %.3f deg; %zu handling events simulated, %ld detected; %ld stationary epochs\n",
              checks, min_eig_seen, min_ratio_seen, dpos.head<2>().norm(),
              rad2deg(rotation_angle_between(e.x.C_b_s, mount_end)), s.handling.size(), sum.handling_events,
              sum.stationary_epochs);
}

TEST(LongDrive, TenHourStreamingRunStaysUnder50MB) {
  const sim::SimOutput& s = ten_hours();
  const auto dir = std::filesystem::temp_directory_path() / ("phonenav_long_drive_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string imu = (dir / "imu.csv").string(), gnss = (dir / "gnss.csv").string(),
                    out = (dir / "nav.csv").string();
  io::write_imu_csv(imu, s.imu);
  io::write_gnss_csv(gnss, s.gnss);
  const std::string cli = phonenav::test_support::cli_path().string();
  // The CLI's own peak: VmHWM of its address space, polled from /proc while it runs. (wait4's ru_maxrss is kept
  // across exec, so a child of this process would report the ~60 MB of the simulated trip it shared before exec.)
  std::vector<std::string> args = {cli, "run", "--imu", imu, "--gnss", gnss, "-o", out, "--rate", "1", "-q"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(::posix_spawn(&pid, cli.c_str(), nullptr, nullptr, argv.data(), environ), 0);
  int status = 0;
  long hwm_kb = 0;
  const std::string proc = "/proc/" + std::to_string(pid) + "/status";
  for (;;) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    ASSERT_GE(r, 0);
    if (r == pid) break;
    std::ifstream st(proc);
    std::string line;
    while (std::getline(st, line))
      if (line.rfind("VmHWM:", 0) == 0) hwm_kb = std::max(hwm_kb, std::stol(line.substr(6)));
    ::usleep(20000);
  }
  const double imu_mb = static_cast<double>(std::filesystem::file_size(imu)) / 1e6;
  std::error_code ec;
  const bool wrote = std::filesystem::exists(out, ec);
  std::filesystem::remove_all(dir, ec);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_TRUE(WEXITSTATUS(status) == 0 || WEXITSTATUS(status) == 3) << "exit " << WEXITSTATUS(status);
  EXPECT_TRUE(wrote);
  ASSERT_GT(hwm_kb, 0) << "no VmHWM read from " << proc;
  const double rss_mb = static_cast<double>(hwm_kb) / 1024.0;
  std::printf("  phonenav run on a %.0f MB imu.csv (%.1f h, 20 Hz): peak resident %.1f MB%s\n", imu_mb,
              drive_s() / 3600.0, rss_mb, phonenav::test_support::kAsan ? " (AddressSanitizer build: not bounded)" : "");
  if (!phonenav::test_support::kAsan) {
    EXPECT_LT(rss_mb, 50.0);
  }
}
