// Driving events (include/phonenav/events.hpp, docs/vehicle_dynamics.md "Driving events"):
//  - the detector on synthetic signals (thresholds, hysteresis, minimum duration, filters, trust and gaps);
//  - configuration (YAML `events:` section, validation);
//  - truth labels: the detector on the simulator's truth finds exactly the planned harsh manoeuvres;
//  - the filter's events on seeded simulated drives (mount uniform over SO(3), and fixed 90-degree mounts): every
//    harsh event after convergence found with the right type, no false events;
//  - the CLI: `phonenav run --events` and `phonenav events --nav` agree.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "phonenav/error.hpp"
#include "phonenav/events.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/sim/simulator.hpp"
#include "test_util.hpp"
#include "vd_test_util.hpp"

using namespace phonenav;
namespace fs = std::filesystem;

namespace {

constexpr double kG = 9.80665;

/// A smooth pulse: 0 -> A over ramp, A for hold, A -> 0 over ramp, starting at t0 (smootherstep edges).
double pulse(double t, double t0, double ramp, double hold, double A) {
  auto S = [](double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * x * (10 + x * (-15 + 6 * x));
  };
  if (t < t0) return 0.0;
  if (t < t0 + ramp) return A * S((t - t0) / ramp);
  if (t < t0 + ramp + hold) return A;
  return A * (1.0 - S((t - t0 - ramp - hold) / ramp));
}

std::vector<EventSample> signal(double duration, double rate, const std::function<double(double)>& lon,
                                const std::function<double(double)>& lat) {
  std::vector<EventSample> v;
  for (int k = 0; k <= static_cast<int>(duration * rate); ++k) {
    EventSample s;
    s.time = k / rate;
    s.valid = true;
    s.acc_lon = lon(s.time);
    s.acc_lat = lat(s.time);
    s.speed = 15.0;
    s.lat = deg2rad(59.0);
    s.lon = deg2rad(18.0) + 1e-6 * s.time;
    v.push_back(s);
  }
  return v;
}

auto zero = [](double) { return 0.0; };

}  // namespace

// ---------------------------------------------------------------------------------------------------------------

TEST(EventDetector, HarshAccelerationFromAPulse) {
  const EventConfig cfg;
  // 0.45 g for 3 s (plus 0.5 s ramps) from t = 10 s.
  const auto s = signal(30, 20, [](double t) { return pulse(t, 10, 0.5, 3.0, 0.45 * kG); }, zero);
  const auto ev = detect_events(s, cfg);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].type, EventType::HarshAcceleration);
  EXPECT_NEAR(ev[0].peak, 0.45 * kG, 1e-9);  // the 1-s average reaches the hold level
  // Delay-compensated times: the smoothed signal crosses 0.30 g shortly after the ramp starts and falls below
  // 0.24 g shortly after the hold ends.
  EXPECT_GT(ev[0].start, 10.0);
  EXPECT_LT(ev[0].start, 10.6);
  EXPECT_GT(ev[0].end, 13.4);
  EXPECT_LT(ev[0].end, 14.2);
  EXPECT_GT(ev[0].peak_time, ev[0].start);
  EXPECT_LT(ev[0].peak_time, ev[0].end);
  EXPECT_NEAR(ev[0].speed, 15.0, 1e-12);
  EXPECT_NEAR(ev[0].lat, deg2rad(59.0), 1e-12);
}

TEST(EventDetector, BrakingAndCorneringTypesAndSigns) {
  const EventConfig cfg;
  const auto s = signal(
      60, 20, [](double t) { return pulse(t, 5, 0.5, 2.0, -0.5 * kG); },
      [](double t) { return pulse(t, 20, 1.0, 3.0, 0.45 * kG) + pulse(t, 40, 1.0, 3.0, -0.5 * kG); });
  const auto ev = detect_events(s, cfg);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].type, EventType::HarshBraking);
  EXPECT_NEAR(ev[0].peak, -0.5 * kG, 1e-9);
  EXPECT_EQ(ev[1].type, EventType::HarshCornering);
  EXPECT_NEAR(ev[1].peak, 0.45 * kG, 1e-9);  // right turn: positive
  EXPECT_EQ(ev[2].type, EventType::HarshCornering);
  EXPECT_NEAR(ev[2].peak, -0.5 * kG, 1e-9);  // left turn: negative
  EXPECT_STREQ(event_type_name(ev[0].type), "harsh_braking");
  EXPECT_STREQ(event_type_name(ev[1].type), "harsh_cornering");
  EXPECT_STREQ(event_type_name(EventType::HarshAcceleration), "harsh_acceleration");
}

TEST(EventDetector, ThresholdsAreInclusiveAndBelowIsNothing) {
  EventConfig cfg;
  // Just below each threshold: nothing (braking -0.34 g is not harsh, though acceleration +0.34 g would be).
  auto below = signal(
      40, 20, [](double t) { return pulse(t, 5, 0.5, 3, 0.29 * kG) + pulse(t, 15, 0.5, 3, -0.34 * kG); },
      [](double t) { return pulse(t, 25, 0.5, 3, 0.39 * kG); });
  EXPECT_TRUE(detect_events(below, cfg).empty());
  auto above = signal(
      40, 20, [](double t) { return pulse(t, 5, 0.5, 3, 0.31 * kG) + pulse(t, 15, 0.5, 3, -0.36 * kG); },
      [](double t) { return pulse(t, 25, 0.5, 3, -0.41 * kG); });
  const auto ev = detect_events(above, cfg);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].type, EventType::HarshAcceleration);
  EXPECT_EQ(ev[1].type, EventType::HarshBraking);
  EXPECT_EQ(ev[2].type, EventType::HarshCornering);
  // Configurable thresholds.
  cfg.accel_threshold_g = 0.25;
  cfg.brake_threshold_g = -0.30;
  cfg.corner_threshold_g = 0.35;
  EXPECT_EQ(detect_events(below, cfg).size(), 3u);
}

TEST(EventDetector, MinimumDuration) {
  EventConfig cfg;
  cfg.filter = EventFilter::None;  // exact timing
  // 0.5 g above threshold for 0.4 s: too short; for 0.6 s: reported.
  auto s1 = signal(20, 100, [](double t) { return (t >= 5 && t < 5.4) ? 0.5 * kG : 0.0; }, zero);
  EXPECT_TRUE(detect_events(s1, cfg).empty());
  auto s2 = signal(20, 100, [](double t) { return (t >= 5 && t < 5.6) ? 0.5 * kG : 0.0; }, zero);
  const auto ev = detect_events(s2, cfg);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NEAR(ev[0].start, 5.0, 1e-9);
  EXPECT_NEAR(ev[0].end, 5.6, 1e-9);
  cfg.min_duration_s = 0.7;
  EXPECT_TRUE(detect_events(s2, cfg).empty());
}

TEST(EventDetector, HysteresisKeepsOneEvent) {
  EventConfig cfg;
  cfg.filter = EventFilter::None;
  // Enters at 0.45 g, dips to 0.26 g (above 80 % of 0.30 g), rises again: one event. A dip to 0.22 g splits it.
  auto dip = [](double level) {
    return [level](double t) {
      if (t < 5 || t >= 9) return 0.0;
      return (t >= 6.5 && t < 7.0) ? level * kG : 0.45 * kG;
    };
  };
  auto one = detect_events(signal(20, 50, dip(0.26), zero), cfg);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_NEAR(one[0].start, 5.0, 1e-9);
  EXPECT_NEAR(one[0].end, 9.0, 1e-9);
  auto two = detect_events(signal(20, 50, dip(0.22), zero), cfg);
  EXPECT_EQ(two.size(), 2u);
  cfg.exit_fraction = 1.0;  // no hysteresis: 0.26 g splits it too
  EXPECT_EQ(detect_events(signal(20, 50, dip(0.26), zero), cfg).size(), 2u);
}

TEST(EventDetector, MovingAverageSmoothsSpikes) {
  const EventConfig cfg;
  // A 0.3-s spike of 0.8 g averages to 0.24 g over 1 s: no event (unfiltered it would be one).
  auto s = signal(20, 20, [](double t) { return (t >= 5 && t < 5.3) ? 0.8 * kG : 0.0; }, zero);
  EXPECT_TRUE(detect_events(s, cfg).empty());
  // White noise of 0.1 m/s^2 on a 0.27 g plateau: no event; on 0.33 g: exactly one.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 0.1);
  auto noisy = [&](double level) {
    auto v = signal(30, 20, [level](double t) { return pulse(t, 5, 0.5, 15, level * kG); }, zero);
    for (auto& x : v) x.acc_lon += n(rng);
    return v;
  };
  EXPECT_TRUE(detect_events(noisy(0.27), cfg).empty());
  EXPECT_EQ(detect_events(noisy(0.33), cfg).size(), 1u);
}

TEST(EventDetector, ButterworthOption) {
  EventConfig cfg;
  cfg.filter = EventFilter::Butterworth;
  cfg.cutoff_hz = 0.5;
  const auto s = signal(30, 20, [](double t) { return pulse(t, 10, 0.5, 3.0, 0.45 * kG); }, zero);
  const auto ev = detect_events(s, cfg);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].type, EventType::HarshAcceleration);
  EXPECT_NEAR(ev[0].peak, 0.45 * kG, 0.06 * kG);  // 2nd-order Butterworth overshoots by ~4 %
  EXPECT_GT(ev[0].start, 9.8);
  EXPECT_LT(ev[0].start, 10.8);
  EventDetector d(cfg);
  EXPECT_NEAR(d.nominal_delay(), std::sqrt(2.0) / (2 * kPi * 0.5), 1e-12);
  // A constant input passes unchanged (steady-state start).
  auto c = signal(10, 20, [](double) { return 1.23; }, [](double) { return -0.5; });
  for (const auto& x : c) d.push(x);
  EXPECT_NEAR(d.filtered_lon(), 1.23, 1e-9);
  EXPECT_NEAR(d.filtered_lat(), -0.5, 1e-9);
}

TEST(EventDetector, UntrustedEpochsNeverMakeEvents) {
  const EventConfig cfg;
  auto s = signal(40, 20, [](double t) { return pulse(t, 5, 0.5, 5.0, -0.6 * kG); },
                  [](double t) { return pulse(t, 20, 0.5, 5.0, 0.6 * kG); });
  for (auto& x : s) x.valid = false;
  EXPECT_TRUE(detect_events(s, cfg).empty());
  // Trust that starts mid-event: the event is cut at its start and reported from there; trust that ends mid-event
  // closes it at the last trusted epoch.
  for (auto& x : s) x.valid = x.time >= 6.5 && x.time < 22.0;
  const auto ev = detect_events(s, cfg);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].type, EventType::HarshBraking);
  EXPECT_GE(ev[0].start, 6.5);
  EXPECT_EQ(ev[1].type, EventType::HarshCornering);
  EXPECT_LT(ev[1].end, 22.0);
}

TEST(EventDetector, NavEpochsOnlyWithStatusNav) {
  const EventConfig cfg;
  std::vector<NavEpoch> ep;
  for (int k = 0; k <= 600; ++k) {
    NavEpoch e;
    e.time = k / 20.0;
    e.status = NavStatus::Aligning;  // mount not yet trusted: a phone at 90 deg could show braking as cornering
    e.dyn.valid = true;
    e.dyn.acc_lon = pulse(e.time, 5, 0.5, 5, -0.6 * kG);
    e.dyn.acc_lat = 0.0;
    e.x.nav.v_ts_t = Vec3(10, 0, 0);
    ep.push_back(e);
  }
  EXPECT_TRUE(detect_events(ep, cfg).empty());
  for (auto& e : ep) e.status = NavStatus::Nav;
  auto ev = detect_events(ep, cfg);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].type, EventType::HarshBraking);
  EXPECT_NEAR(ev[0].speed, 10.0, 1e-12);
  for (auto& e : ep) e.imu_gap = e.time > 7.0 && e.time < 7.2;  // a bridged IMU gap interrupts it
  ev = detect_events(ep, cfg);
  ASSERT_GE(ev.size(), 1u);
  EXPECT_LE(ev[0].end, 7.0);
}

TEST(EventDetector, TimeGapClosesEvent) {
  EventConfig cfg;
  cfg.filter = EventFilter::None;
  auto s = signal(20, 20, [](double t) { return (t >= 5 && t < 10) ? 0.5 * kG : 0.0; }, zero);
  std::vector<EventSample> g;
  for (const auto& x : s)
    if (x.time < 7.0 || x.time >= 8.0) g.push_back(x);  // 1 s without data
  const auto ev = detect_events(g, cfg);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_NEAR(ev[0].end, 6.95, 1e-9);
  EXPECT_NEAR(ev[1].start, 8.0, 1e-9);
}

TEST(EventDetector, StreamingEqualsBatch) {
  const EventConfig cfg;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0, 0.15);
  auto s = signal(
      120, 20, [](double t) { return pulse(t, 10, 0.5, 2, 0.4 * kG) + pulse(t, 50, 0.5, 2, -0.45 * kG); },
      [](double t) { return pulse(t, 80, 1, 4, 0.5 * kG); });
  for (auto& x : s) x.acc_lon += n(rng), x.acc_lat += n(rng);
  const auto batch = detect_events(s, cfg);
  EventDetector d(cfg);
  std::vector<DrivingEvent> stream;
  for (const auto& x : s) {
    d.push(x);
    for (auto& e : d.take()) {
      EXPECT_LE(e.end, x.time);  // reported once it has ended (causal)
      stream.push_back(e);
    }
  }
  d.finish();
  for (auto& e : d.take()) stream.push_back(e);
  ASSERT_EQ(stream.size(), batch.size());
  ASSERT_EQ(batch.size(), 3u);
  for (std::size_t i = 0; i < batch.size(); ++i) {
    EXPECT_EQ(stream[i].type, batch[i].type);
    EXPECT_EQ(stream[i].start, batch[i].start);
    EXPECT_EQ(stream[i].peak, batch[i].peak);
  }
}

// ---------------------------------------------------------------------------------------------------------------

TEST(EventConfig, YamlSectionDefaultsAndErrors) {
  const EventConfig d = default_event_config();
  EXPECT_DOUBLE_EQ(d.accel_threshold_g, 0.30);
  EXPECT_DOUBLE_EQ(d.brake_threshold_g, -0.35);
  EXPECT_DOUBLE_EQ(d.corner_threshold_g, 0.40);
  EXPECT_DOUBLE_EQ(d.exit_fraction, 0.8);
  EXPECT_DOUBLE_EQ(d.min_duration_s, 0.5);
  EXPECT_DOUBLE_EQ(d.window_s, 1.0);
  const EventConfig c = event_config_from_yaml_string(
      "imu: {acc_vrw_mps_sqrt_h: 1}\n"
      "events:\n  accel_threshold_g: 0.25\n  brake_threshold_g: -0.4\n  filter: butterworth\n  cutoff_hz: 0.8\n"
      "  min_duration_s: 1.0\n  compensate_delay: false\n");
  EXPECT_DOUBLE_EQ(c.accel_threshold_g, 0.25);
  EXPECT_DOUBLE_EQ(c.brake_threshold_g, -0.4);
  EXPECT_DOUBLE_EQ(c.corner_threshold_g, 0.40);
  EXPECT_EQ(c.filter, EventFilter::Butterworth);
  EXPECT_DOUBLE_EQ(c.cutoff_hz, 0.8);
  EXPECT_FALSE(c.compensate_delay);
  // Round trip through the writer.
  const EventConfig r = event_config_from_yaml_string(event_config_to_yaml(c));
  EXPECT_EQ(r.filter, c.filter);
  EXPECT_DOUBLE_EQ(r.min_duration_s, 1.0);
  EXPECT_DOUBLE_EQ(r.brake_threshold_g, -0.4);
  EXPECT_EQ(r.compensate_delay, false);
  auto err = [](const std::string& y) {
    try {
      event_config_from_yaml_string(y, "f.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(err("events:\n  acel_threshold_g: 0.3\n").find("events.acel_threshold_g: unknown key"), std::string::npos);
  EXPECT_NE(err("events:\n  brake_threshold_g: 0.35\n").find("brake_threshold_g"), std::string::npos);
  EXPECT_NE(err("events:\n  filter: kalman\n").find("events.filter"), std::string::npos);
  EXPECT_NE(err("events:\n  window_s: abc\n").find("expected a number"), std::string::npos);
  EXPECT_NE(err("imu: {}\n").find("no 'events:' section"), std::string::npos);
  EXPECT_NE(err("events:\n  exit_fraction: 1.5\n").find("exit_fraction"), std::string::npos);
  // The shipped file parses and equals the defaults.
  const auto p = phonenav::test_support::source_dir() / "configs" / "events.yaml";
  ASSERT_TRUE(fs::exists(p));
  const EventConfig f = load_event_config_yaml(p.string());
  EXPECT_DOUBLE_EQ(f.accel_threshold_g, d.accel_threshold_g);
  EXPECT_DOUBLE_EQ(f.brake_threshold_g, d.brake_threshold_g);
  EXPECT_DOUBLE_EQ(f.corner_threshold_g, d.corner_threshold_g);
  EXPECT_DOUBLE_EQ(f.min_duration_s, d.min_duration_s);
  EXPECT_EQ(f.filter, d.filter);
}

// ---------------------------------------------------------------------------------------------------------------
// Simulated drives with labelled harsh manoeuvres.

namespace {

sim::Scenario harsh_scenario() {
  return sim::load_scenario_yaml((phonenav::test_support::source_dir() / "scenarios" / "harsh_events.yaml").string());
}

EventType expected_type(const sim::SimEvent& e) {
  if (e.kind == "accelerate") return EventType::HarshAcceleration;
  if (e.kind == "decelerate") return EventType::HarshBraking;
  return EventType::HarshCornering;
}

bool overlaps(double a0, double a1, double b0, double b1) { return a0 <= b1 && b0 <= a1; }

/// Trusted time intervals (dyn_valid) of a run.
std::vector<std::pair<double, double>> trusted_spans(const std::vector<NavEpoch>& ep) {
  std::vector<std::pair<double, double>> v;
  bool in = false;
  for (const NavEpoch& e : ep) {
    const bool t = dynamics_trusted(e);
    if (t && !in) v.push_back({e.time, e.time});
    if (t) v.back().second = e.time;
    in = t;
  }
  return v;
}

}  // namespace

// The truth labels (the detector on the truth acc) are exactly the planned harsh manoeuvres.
TEST(EventsSim, TruthLabelsAreThePlannedHarshManoeuvres) {
  const sim::Scenario sc = harsh_scenario();
  const EventConfig cfg;
  int n[3] = {0, 0, 0};
  for (std::uint64_t seed = 1; seed <= 30; ++seed) {
    const sim::SimOutput o = sim::simulate(sc, seed);
    const auto truth = detect_events(o.truth, cfg);
    std::vector<bool> used(truth.size(), false);
    for (const sim::SimEvent& h : o.events) {
      if (!h.harsh) continue;
      const bool complete = h.t_end <= sc.duration_s - 1.0;  // else cut by the end of the drive: not required
      int found = 0;
      for (std::size_t i = 0; i < truth.size(); ++i)
        if (truth[i].type == expected_type(h) && overlaps(truth[i].start, truth[i].end, h.t_start, h.t_end)) {
          ++found;
          used[i] = true;
          if (truth[i].type == EventType::HarshCornering) {
            EXPECT_GT(truth[i].peak * h.peak, 0.0) << "cornering side";
          }
          if (complete) {
            EXPECT_NEAR(truth[i].peak, h.peak, 0.1 * std::abs(h.peak)) << "seed " << seed << " " << h.kind;
          }
        }
      if (!complete) continue;
      EXPECT_EQ(found, 1) << "seed " << seed << ": planned harsh " << h.kind << " at " << h.t_start;
      ++n[static_cast<int>(expected_type(h))];
    }
    for (std::size_t i = 0; i < truth.size(); ++i)
      if (!used[i])
        ADD_FAILURE() << "seed " << seed << ": truth event " << event_type_name(truth[i].type) << " at "
                      << truth[i].start << " without a planned harsh manoeuvre";
  }
  std::printf("  planned harsh manoeuvres in 30 drives: %d acceleration, %d braking, %d cornering\n", n[0], n[1], n[2]);
  EXPECT_GE(n[0], 20);
  EXPECT_GE(n[1], 20);
  EXPECT_GE(n[2], 40);
}

namespace {

struct MatchStats {
  int truth_total[3] = {0, 0, 0}, detected[3] = {0, 0, 0}, missed[3] = {0, 0, 0}, false_events[3] = {0, 0, 0};
  int excluded = 0;
  double sum2_dpeak = 0, max_dpeak = 0, sum2_dstart = 0, max_dstart = 0;
  int n_match = 0;
};

/// Compares the filter's events with the truth labels over the trusted part of a run.
void match_events(const phonenav::test_support::SimRun& r, const EventConfig& cfg, const std::string& what, MatchStats& m) {
  const auto truth = detect_events(r.sim.truth, cfg);
  const auto est = detect_events(r.run.epochs, cfg);
  const auto spans = trusted_spans(r.run.epochs);
  // A truth event is judged only when the filter was trusted from a warm-up window before it to after it.
  auto judged = [&](const DrivingEvent& t) {
    for (const auto& [a, b] : spans)
      if (t.start - cfg.window_s - 1.0 >= a && t.end + 1.0 <= b) return true;
    return false;
  };
  std::vector<bool> matched(est.size(), false);
  for (const DrivingEvent& t : truth) {
    const int k = static_cast<int>(t.type);
    bool any = false;
    for (std::size_t i = 0; i < est.size(); ++i)
      if (est[i].type == t.type && overlaps(est[i].start, est[i].end, t.start, t.end)) {
        matched[i] = true;
        if (!any && judged(t)) {
          const double dp = est[i].peak - t.peak, ds = est[i].start - t.start;
          m.sum2_dpeak += dp * dp;
          m.max_dpeak = std::max(m.max_dpeak, std::abs(dp));
          m.sum2_dstart += ds * ds;
          m.max_dstart = std::max(m.max_dstart, std::abs(ds));
          ++m.n_match;
        }
        any = true;
      }
    if (!judged(t)) {
      ++m.excluded;
      continue;
    }
    ++m.truth_total[k];
    if (any) {
      ++m.detected[k];
    } else {
      ++m.missed[k];
      ADD_FAILURE() << what << ": missed " << event_type_name(t.type) << " at " << t.start << ".." << t.end
                    << " peak " << t.peak / kG << " g";
    }
  }
  for (std::size_t i = 0; i < est.size(); ++i) {
    if (matched[i]) continue;
    // An event overlapping an excluded (partly untrusted) truth event of the same type is not false; any other is.
    ++m.false_events[static_cast<int>(est[i].type)];
    ADD_FAILURE() << what << ": false " << event_type_name(est[i].type) << " at " << est[i].start << ".."
                  << est[i].end << " peak " << est[i].peak / kG << " g";
  }
}

void print(const MatchStats& m, const char* title) {
  std::printf("  %s: truth events judged (acc/brake/corner) %d/%d/%d, detected %d/%d/%d, missed %d/%d/%d, false "
              "%d/%d/%d; %d truth events outside the converged span; matched events: peak error RMS %.3f m/s^2 "
              "(max %.3f), start-time error RMS %.2f s (max %.2f)\n",
              title, m.truth_total[0], m.truth_total[1], m.truth_total[2], m.detected[0], m.detected[1],
              m.detected[2], m.missed[0], m.missed[1], m.missed[2], m.false_events[0], m.false_events[1],
              m.false_events[2], m.excluded, std::sqrt(m.sum2_dpeak / std::max(1, m.n_match)), m.max_dpeak,
              std::sqrt(m.sum2_dstart / std::max(1, m.n_match)), m.max_dstart);
}

}  // namespace

// 30 seeded 5-minute drives (phone-grade sensors, mount uniform over SO(3)): every harsh event after convergence is
// found with the right type, and there are no false events. (PHONENAV_TEST_SCALE: fewer drives, at least 4, and
// proportionally fewer events required of each type.)
TEST(EventsSim, FilterFindsEveryHarshEventAfterConvergence) {
  const sim::Scenario sc = harsh_scenario();
  const EventConfig cfg;
  MatchStats m;
  const int drives = phonenav::test_support::scaled(30, 4);
  for (std::uint64_t seed = 1; seed <= static_cast<std::uint64_t>(drives); ++seed) {
    const phonenav::test_support::SimRun r = phonenav::test_support::simulate_and_run(sc, seed);
    match_events(r, cfg, "seed " + std::to_string(seed), m);
  }
  print(m, (std::to_string(drives) + " drives x 300 s, random mount").c_str());
  EXPECT_GE(m.truth_total[0], (10 * drives + 29) / 30);
  EXPECT_GE(m.truth_total[1], (10 * drives + 29) / 30);
  EXPECT_GE(m.truth_total[2], (20 * drives + 29) / 30);
}

// A phone at 90 degrees (on its side, upright, rotated in the dash): braking never becomes cornering.
TEST(EventsSim, NinetyDegreeMounts) {
  sim::Scenario sc = harsh_scenario();
  sc.mount = sim::MountMode::Fixed;
  const EventConfig cfg;
  MatchStats m;
  const double mounts[][3] = {{0, 0, 90}, {90, 0, 0}, {0, 90, 0}, {90, 0, 90}, {0, -90, 180}, {-90, 0, -90}};
  std::uint64_t seed = 100;
  for (const auto& md : mounts) {
    sc.mount_roll_deg = md[0];
    sc.mount_pitch_deg = md[1];
    sc.mount_yaw_deg = md[2];
    for (int rep = 0; rep < 2; ++rep, ++seed) {
      const phonenav::test_support::SimRun r = phonenav::test_support::simulate_and_run(sc, seed);
      char what[128];
      std::snprintf(what, sizeof what, "mount (%g, %g, %g) seed %llu", md[0], md[1], md[2],
                    static_cast<unsigned long long>(seed));
      match_events(r, cfg, what, m);
      const double conv = r.run.summary.mount_converged_time;
      std::printf("  %s: mount converged (status nav) at %s\n", what,
                  std::isfinite(conv) ? std::to_string(conv).c_str() : "NEVER");
      // Every mount converges, mount pitch +-90 deg (the phone's x axis vertical, e.g. a landscape phone upright
      // in a holder) included: the status uses the mount's rotation SD, which has no gimbal lock.
      EXPECT_TRUE(std::isfinite(conv)) << what;
      // Nothing is reported before the mount has converged.
      for (const DrivingEvent& e : detect_events(r.run.epochs, cfg))
        EXPECT_GE(e.start, r.run.summary.mount_converged_time) << what;
    }
  }
  print(m, "12 drives x 300 s, 90-degree mounts");
  EXPECT_GE(m.truth_total[0], 4);
  EXPECT_GE(m.truth_total[1], 4);
  EXPECT_GE(m.truth_total[2], 8);
}

// ---------------------------------------------------------------------------------------------------------------

namespace {
int sh(const std::string& cmd) { return std::system(cmd.c_str()); }
std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}
}  // namespace

TEST(EventsCli, RunEventsAndEventsFromNavCsvAgree) {
  const fs::path dir = fs::temp_directory_path() / ("phonenav_events_cli_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cli = phonenav::test_support::cli_path().string();
  const std::string scen = (phonenav::test_support::source_dir() / "scenarios" / "harsh_events.yaml").string();
  const std::string d = dir.string();
  ASSERT_EQ(sh(cli + " simulate --scenario " + scen + " --seed 4 -o " + d + "/sim > /dev/null 2>&1"), 0);
  ASSERT_EQ(sh(cli + " run --imu " + d + "/sim/imu.csv --gnss " + d + "/sim/gnss.csv -o " + d + "/nav.csv --summary " +
               d + "/summary.json --events " + d + "/events_run.csv -q"),
            0);
  ASSERT_EQ(sh(cli + " events --nav " + d + "/nav.csv -o " + d + "/events.csv --summary " + d + "/summary.json -q"), 0);
  const std::string a = slurp(dir / "events_run.csv"), b = slurp(dir / "events.csv");
  EXPECT_EQ(a, b);
  EXPECT_EQ(a.substr(0, a.find('\n')), "start,end,duration,peak_time,peak_g,type,speed,lat,lon");
  const io::CsvTable t = io::read_csv_table((dir / "events.csv").string(), {{"start", "peak_g"}, {}});
  EXPECT_GT(t.rows(), 0u);
  const nlohmann::json j = nlohmann::json::parse(slurp(dir / "summary.json"));
  ASSERT_TRUE(j.contains("events"));
  EXPECT_EQ(j["events"]["count"].get<std::size_t>(), t.rows());
  EXPECT_TRUE(j.contains("mount"));  // merged into the run's summary, not replacing it
  // With --rate the run still detects on every epoch.
  ASSERT_EQ(sh(cli + " run --imu " + d + "/sim/imu.csv --gnss " + d + "/sim/gnss.csv -o " + d + "/nav1.csv --rate 1 " +
               "--events " + d + "/events_rate.csv -q"),
            0);
  EXPECT_EQ(slurp(dir / "events_rate.csv"), a);
  // Flags and config.
  ASSERT_EQ(sh(cli + " events --nav " + d + "/nav.csv -o " + d + "/e2.csv --accel-g 5 --brake-g -5 --corner-g 5 -q"), 0);
  EXPECT_EQ(io::read_csv_table((dir / "e2.csv").string(), {{"start"}, {}}).rows(), 0u);
  EXPECT_EQ(sh(cli + " events --nav " + d + "/nav.csv -o " + d + "/e3.csv --brake-g 0.3 -q 2> /dev/null") / 256, 4);
  EXPECT_EQ(sh(cli + " events --nav " + d + "/sim/imu.csv -o " + d + "/e4.csv -q 2> /dev/null") / 256, 3);
  fs::remove_all(dir);
}
