// Shared by the benchmarks: simulated drives (made once per process), a nominal state from the truth, and a
// filter driver that schedules the measurement models exactly like the navigator does in steady state
// (propagate, DCM re-orthonormalization, GNSS position/speed/course at each fix, NHC and zero roll at
// pseudo.rate_hz). The driver works on one Filter<L> directly, so a benchmark times the filter's epoch and not
// the navigator's per-epoch output (Euler angles, SDs, the epoch callback).
#pragma once

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "phonenav/config.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/models/gnss.hpp"
#include "phonenav/models/pseudo.hpp"
#include "phonenav/sim/simulator.hpp"

namespace phonenav::bench {

/// The repository root (this file is bench/bench_util.hpp).
inline std::filesystem::path source_dir() { return std::filesystem::path(__FILE__).parent_path().parent_path(); }

/// ../shared/data (PHONENAV_DATA overrides the build-time default).
inline std::filesystem::path shared_data() {
  if (const char* e = std::getenv("PHONENAV_DATA")) return e;
#ifdef PHONENAV_DEFAULT_DATA
  return PHONENAV_DEFAULT_DATA;
#else
  return source_dir().parent_path() / "shared" / "data";
#endif
}

/// A default-scenario drive at `rate_hz`, `duration_s` long (simulated on first use, then cached per rate).
inline const sim::SimOutput& drive(double rate_hz, double duration_s, std::uint64_t seed = 11) {
  struct Key {
    double r, d;
    std::uint64_t s;
  };
  static std::vector<std::pair<Key, std::unique_ptr<sim::SimOutput>>> cache;
  for (auto& [k, v] : cache)
    if (k.r == rate_hz && k.d == duration_s && k.s == seed) return *v;
  sim::Scenario sc = sim::default_scenario();
  sc.duration_s = duration_s;
  sc.imu_rate_hz = rate_hz;
  cache.emplace_back(Key{rate_hz, duration_s, seed}, std::make_unique<sim::SimOutput>(sim::simulate(sc, seed)));
  return *cache.back().second;
}

/// The true nominal state at IMU sample k (needs truth at the IMU rate: the default truth_rate_hz = 0).
inline Nominal truth_nominal(const sim::SimOutput& d, std::size_t k) {
  const TruthSample& t = d.truth[k];
  Nominal x;
  x.nav.lat = t.lat;
  x.nav.lon = t.lon;
  x.nav.h = t.alt;
  x.nav.v_ts_t = t.v_tb_t;
  const Mat3 C_t_b = dcm_from_euler(t.roll, t.pitch, t.yaw);
  x.C_b_s = d.C_b_s;
  x.nav.C_t_s = C_t_b * d.C_b_s;
  x.b_a = d.acc_bias_s;
  x.b_g = d.gyro_bias_s;
  return x;
}

/// Runs one Filter<L> over a simulated drive with the navigator's steady-state scheduling.
template <class L>
struct FilterDriver {
  static constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  const sim::SimOutput* d = nullptr;
  FilterConfig cfg;
  ProcessNoise pn;
  VecN qc;
  double gnss_gate = 0, gnss_gate1 = 0;
  Filter<L> f;
  std::size_t k = 0, g = 0;
  double last_pseudo = -1e300;
  int since_renorm = 0;

  FilterDriver(const sim::SimOutput& drive_, const FilterConfig& c) : d(&drive_), cfg(c), pn(c.process_noise()) {
    qc = continuous_noise_diag<L>(pn);
    gnss_gate = c.gnss_gate_prob > 0.0 ? chi2_quantile(3, c.gnss_gate_prob) : 0.0;
    gnss_gate1 = c.gnss_gate_prob > 0.0 ? chi2_quantile(1, c.gnss_gate_prob) : 0.0;
  }

  /// Starts at sample k0 at the true state with a moderate initial covariance.
  void start(std::size_t k0) {
    k = k0;
    f = Filter<L>{};
    f.x = truth_nominal(*d, k0);
    MatN P = MatN::Zero();
    const double s[6] = {3.0, 0.3, 2.0 * kDeg, 3.0 * kDeg, 0.1, 0.2 * kDeg};
    for (int b = 0; b < 6; ++b) {
      if (b == 3 && !L::has_mount) continue;
      const int i = L::index(static_cast<Block>(b));
      for (int j = 0; j < 3; ++j) P(i + j, i + j) = s[b] * s[b];
    }
    if constexpr (L::has_axle) P.template block<3, 3>(L::AXL, L::AXL).diagonal() << 4.0, 0.25, 1e-4;
    f.ekf.P = P;
    g = 0;
    while (g < d->gnss.fixes.size() && d->gnss.fixes[g].time <= d->imu.samples[k].time + 1e-9) ++g;
    last_pseudo = d->imu.samples[k].time;
    since_renorm = 0;
  }
  bool done() const { return k + 1 >= d->imu.samples.size(); }

  void gnss(const GnssFix& fx) {
    if (fx.has_position()) {
      const double sh = std::isfinite(fx.h_acc) && fx.h_acc > 0 ? fx.h_acc : cfg.gnss_pos_sd_h;
      const double sv = std::isfinite(fx.v_acc) && fx.v_acc > 0 ? fx.v_acc : cfg.gnss_pos_sd_v;
      f.apply(models::gnss_position(f.x, fx.lat, fx.lon, fx.alt, sh, sv), gnss_gate, Model::Position);
    }
    const double ss = std::isfinite(fx.speed_acc) && fx.speed_acc > 0 ? fx.speed_acc : cfg.gnss_speed_sd;
    if (fx.has_speed()) f.apply(models::gnss_speed(f.x, fx.speed, ss), gnss_gate1, Model::Speed);
    if (fx.has_course() && fx.has_speed() && fx.speed >= cfg.gnss_course_min_speed) {
      const double sc = std::isfinite(fx.course_acc) && fx.course_acc > 0 ? fx.course_acc : kNaN;
      f.apply(models::gnss_course(f.x, fx.course, fx.speed, ss, sc, cfg.gnss_course_min_speed), gnss_gate1,
              Model::Course);
    }
  }

  void pseudo(const ImuSample& s) {
    // As the navigator: NHC and zero roll in one update when moving, zero roll alone otherwise; with the rear-axle
    // block, the NHC at the axle (models::nhc_axle).
    if (f.x.nav.v_ts_t.norm() >= cfg.pseudo_min_speed) {
      if constexpr (L::has_axle)
        f.apply_two(models::nhc_axle(f.x, s.omega_is_s, cfg.nhc_sd), 0.0, Model::Nhc,
                    models::zero_roll(f.x, cfg.roll_sd), 0.0, Model::Roll);
      else
        f.apply_two(models::nhc(f.x, cfg.nhc_sd), 0.0, Model::Nhc, models::zero_roll(f.x, cfg.roll_sd), 0.0,
                    Model::Roll);
    } else
      f.apply(models::zero_roll(f.x, cfg.roll_sd), 0.0, Model::Roll);
  }

  /// One IMU epoch k -> k+1.
  void step() {
    const ImuSample& s0 = d->imu.samples[k];
    const ImuSample& s1 = d->imu.samples[k + 1];
    f.propagate(s0, s1, pn, qc);
    if (++since_renorm >= cfg.renormalize_every) {
      f.renormalize();
      since_renorm = 0;
    }
    while (g < d->gnss.fixes.size() && d->gnss.fixes[g].time <= s1.time + 1e-9) gnss(d->gnss.fixes[g++]);
    if constexpr (L::has_mount) {
      if (s1.time - last_pseudo >= 1.0 / cfg.pseudo_rate_hz - 1e-6) {
        last_pseudo = s1.time;
        pseudo(s1);
      }
    }
    ++k;
  }
};

/// epochs/s and the real-time factor (simulated seconds per wall/CPU second) as rate counters.
inline void set_rate_counters(benchmark::State& state, double epochs, double sim_seconds) {
  state.counters["epochs_per_s"] = benchmark::Counter(epochs, benchmark::Counter::kIsRate);
  state.counters["realtime_factor"] = benchmark::Counter(sim_seconds, benchmark::Counter::kIsRate);
}

}  // namespace phonenav::bench
