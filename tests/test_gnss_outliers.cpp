// GNSS outliers and outages on a simulated drive (the simulator shares no code with the filter): multipath jumps of
// 30-80 m and a wrong fix after a tunnel are rejected by the chi-square gate (counted in the summary) while the
// trajectory error stays at the clean run's level; a 5-minute outage is survived and reported; and a persistent
// offset does not lock GNSS out forever (gnss.reaccept_after). Each case also runs the unprotected filter, to show
// the corruption is large enough that the test would fail without the protection.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "phonenav/earth.hpp"
#include "phonenav/run.hpp"
#include "phonenav/sim/simulator.hpp"

using namespace phonenav;

namespace {

const sim::SimOutput& trip() {
  static const sim::SimOutput s = [] {
    sim::Scenario sc = sim::default_scenario();
    sc.duration_s = 600.0;
    return sim::simulate(sc, 21);
  }();
  return s;
}

void shift(GnssFix& f, double dn, double de) {
  const earth::Radii R = earth::radii(f.lat);
  f.lat += dn / (R.R_N + f.alt);
  f.lon += de / ((R.R_E + f.alt) * std::cos(f.lat));
}

struct Err {
  double rms = 0.0, max = 0.0;
  long n = 0;
};

/// Horizontal position error of the epochs with lo <= t < hi against the truth moved by (dn, de) from t_shift on.
Err horizontal_error(const RunResult& r, double lo, double hi, double t_shift = 1e300, double dn = 0.0, double de = 0.0) {
  const auto& truth = trip().truth;
  Err e;
  double se = 0.0;
  std::size_t ti = 0;
  for (const NavEpoch& ep : r.epochs) {
    if (ep.status == NavStatus::Uninitialized || ep.time < lo || ep.time >= hi) continue;
    while (ti + 1 < truth.size() && truth[ti].time < ep.time - 1e-9) ++ti;
    const TruthSample& t = truth[ti];
    if (std::abs(t.time - ep.time) > 1e-6) continue;
    const earth::Radii R = earth::radii(t.lat);
    double n = (ep.x.nav.lat - t.lat) * (R.R_N + t.alt);
    double east = wrap_pi(ep.x.nav.lon - t.lon) * (R.R_E + t.alt) * std::cos(t.lat);
    if (ep.time >= t_shift) {
      n -= dn;
      east -= de;
    }
    const double d = std::hypot(n, east);
    se += d * d;
    e.max = std::max(e.max, d);
    ++e.n;
  }
  e.rms = e.n ? std::sqrt(se / e.n) : kNaN;
  return e;
}

// The gate in isolation: the default configuration without the standstill position hold (stationary section:
// fixes paused after stat_hold_pos_after_s at a stop), which would otherwise keep some injected fixes from ever
// reaching the gate.
FilterConfig gate_config() {
  FilterConfig c = default_config();
  c.stat_hold_pos_after_s = 1e9;
  return c;
}

RunResult run(const GnssSeries& g, const FilterConfig& cfg = gate_config()) {
  return run_filter(trip().imu, g, cfg);
}

const ModelCounter& pos(const RunResult& r) { return r.summary.counters[static_cast<int>(Model::Position)]; }

FilterConfig no_gate() {
  FilterConfig c = gate_config();
  c.gnss_gate_prob = 0.0;
  return c;
}

TEST(GnssOutliers, MultipathJumpsAreRejected) {
  const RunResult clean = run(trip().gnss);
  ASSERT_TRUE(clean.summary.initialized);
  EXPECT_EQ(pos(clean).reaccepted, 0);
  GnssSeries g = trip().gnss;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> mag(30.0, 80.0), dir(-kPi, kPi);
  int injected = 0;
  for (std::size_t k = 0; k < g.fixes.size(); ++k) {
    if (g.fixes[k].time < 120.0 || k % 13 != 4 || !g.fixes[k].has_position()) continue;
    const double m = mag(rng), a = dir(rng);
    shift(g.fixes[k], m * std::cos(a), m * std::sin(a));
    ++injected;
  }
  ASSERT_GE(injected, 30);
  const RunResult r = run(g);
  const Err e0 = horizontal_error(clean, 120.0, 600.0), e1 = horizontal_error(r, 120.0, 600.0);
  std::printf("multipath: %d jumps injected; position rejected %ld (clean run %ld); horizontal error RMS %.2f m max "
              "%.2f m (clean %.2f / %.2f)\n",
              injected, pos(r).rejected, pos(clean).rejected, e1.rms, e1.max, e0.rms, e0.max);
  EXPECT_GE(pos(r).rejected - pos(clean).rejected, injected);      // every jump gated out
  EXPECT_LE(pos(r).rejected - pos(clean).rejected, injected + 3);  // and hardly a good fix with them
  EXPECT_EQ(pos(r).reaccepted, 0);
  EXPECT_LT(e1.rms, e0.rms + 0.3);
  EXPECT_LT(e1.max, e0.max + 1.5);
  // Without the gate the same jumps pull the trajectory by metres.
  const Err eu = horizontal_error(run(g, no_gate()), 120.0, 600.0);
  std::printf("multipath without the gate: RMS %.2f max %.2f m\n", eu.rms, eu.max);
  EXPECT_GT(eu.max, e1.max + 1.0) << "the injected jumps are too small to test anything";
  EXPECT_GT(eu.rms, e1.rms + 0.3);
  // With time-correlated fix errors modelled (gnss.pos_corr_time_s: R inflated for the update) the gate still
  // tests each fix against its own sd: the same jumps are gated out, the good fixes kept.
  FilterConfig gm = gate_config();
  gm.gnss_pos_corr_time = 30.0;
  const RunResult cg = run(trip().gnss, gm), rg = run(g, gm);
  std::printf("multipath, pos_corr_time_s 30: position rejected %ld (clean run %ld)\n", pos(rg).rejected,
              pos(cg).rejected);
  EXPECT_GE(pos(rg).rejected - pos(cg).rejected, injected);
  EXPECT_LE(pos(rg).rejected - pos(cg).rejected, injected + 3);
  EXPECT_EQ(pos(rg).reaccepted, 0);
}

TEST(GnssOutliers, WrongFixAfterTunnelIsRejected) {
  // A 30 s tunnel, and the first fix after it is 120 m off (a stale or multipath fix).
  GnssSeries tunnel;
  for (const GnssFix& f : trip().gnss.fixes)
    if (!(f.time >= 300.0 && f.time < 330.0)) tunnel.fixes.push_back(f);
  GnssSeries wrong = tunnel;
  std::size_t k = 0;
  while (wrong.fixes[k].time < 330.0) ++k;
  shift(wrong.fixes[k], 80.0, -90.0);
  const RunResult base = run(tunnel), r = run(wrong);
  const Err e0 = horizontal_error(base, 330.0, 400.0), e1 = horizontal_error(r, 330.0, 400.0);
  std::printf("tunnel: position rejected %ld (without the wrong fix %ld); error after it RMS %.2f max %.2f m (%.2f / %.2f)\n",
              pos(r).rejected, pos(base).rejected, e1.rms, e1.max, e0.rms, e0.max);
  EXPECT_EQ(pos(r).rejected, pos(base).rejected + 1);
  EXPECT_LT(e1.max, e0.max + 0.5);
  const Err eu = horizontal_error(run(wrong, no_gate()), 330.0, 400.0);
  EXPECT_GT(eu.max, e0.max + 3.0);
}

TEST(GnssOutliers, FiveMinuteOutageIsSurvivedAndReported) {
  RunOptions opt;
  opt.outage_start = 150.0;
  opt.outage_end = 450.0;
  opt.check.gnss_gap_warn_s = 30.0;
  const RunResult r = run_filter(trip().imu, trip().gnss, gate_config(), opt);
  ASSERT_TRUE(r.summary.initialized);
  // Reported: the longest gap between position fixes (149 s -> 450 s).
  EXPECT_NEAR(r.input.gnss_longest_gap_s, 301.0, 1.01);
  EXPECT_NEAR(r.input.gnss_longest_gap_start, 149.0, 1.01);
  bool warned = false;
  for (const auto& w : r.warnings) warned |= w.find("GNSS outage: no position fix for 301") != std::string::npos;
  EXPECT_TRUE(warned);
  // Survived: GNSS accepted again right after it (no lock-out), and the error back at the GNSS level.
  long usable = 0;  // fixes with a position after the initialization and outside the outage
  for (const GnssFix& f : trip().gnss.fixes)
    usable += f.has_position() && f.time > r.summary.init_time && !(f.time >= 150.0 && f.time < 450.0);
  const Err during = horizontal_error(r, 440.0, 450.0), after = horizontal_error(r, 470.0, 600.0);
  std::printf("5-min outage: error at its end %.1f m, after it RMS %.2f max %.2f m; position rejected %ld, longest "
              "rejected run %ld, reaccepted %ld\n",
              during.max, after.rms, after.max, pos(r).rejected, pos(r).longest_rejected_run, pos(r).reaccepted);
  EXPECT_LT(pos(r).longest_rejected_run, 5);
  EXPECT_GE(pos(r).updates, usable - 2);
  // The reason there is no lock-out: the covariance grew with the error. At the end of the outage the horizontal
  // error lies within 3 of the filter's own horizontal SDs.
  const NavEpoch* end = nullptr;
  for (const NavEpoch& ep : r.epochs)
    if (ep.time < 450.0) end = &ep;
  ASSERT_NE(end, nullptr);
  const double sd_h = std::hypot(end->pos_sd(0), end->pos_sd(1));
  std::printf("  at the end of the outage: horizontal SD %.1f m for an error of %.1f m\n", sd_h, during.max);
  EXPECT_LT(during.max, 3.0 * sd_h);
  EXPECT_GT(during.max, 5.0) << "the outage is too short to test anything";
  EXPECT_LT(after.max, 8.0);
  EXPECT_LT(after.rms, 4.0);
}

TEST(GnssOutliers, PersistentOffsetIsReacceptedNotLockedOut) {
  // From t = 300 s on every fix is 60 m east of the truth (a datum jump): after gnss.reaccept_after rejections the
  // filter follows the fixes instead of ignoring GNSS for the rest of the trip.
  GnssSeries g = trip().gnss;
  for (GnssFix& f : g.fixes)
    if (f.time >= 300.0) shift(f, 0.0, 60.0);
  const RunResult r = run(g);
  const Err follow = horizontal_error(r, 330.0, 600.0, 300.0, 0.0, 60.0);
  std::printf("persistent offset: reaccepted %ld, rejected %ld, error vs the shifted fixes after 30 s: RMS %.2f max %.2f m\n",
              pos(r).reaccepted, pos(r).rejected, follow.rms, follow.max);
  EXPECT_GE(pos(r).reaccepted, 1);
  EXPECT_LE(pos(r).longest_rejected_run, 5);
  EXPECT_LT(follow.max, 8.0);
  // Without the rule the gate locks the fixes out for minutes.
  FilterConfig never = gate_config();
  never.gnss_reaccept_after = 0;
  const RunResult locked = run(g, never);
  EXPECT_GT(pos(locked).longest_rejected_run, 60);
}

}  // namespace
