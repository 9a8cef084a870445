// Per-epoch cost of the filter's pieces and of whole epochs. All on a simulated default-scenario drive
// (bench_util.hpp), single thread:
//   BM_Mechanization          one strapdown step (bias correction + mechanize)
//   BM_CovariancePredict/*    the covariance over one IMU interval: F, Phi (and Qd), P <- Phi P Phi^T + Qd;
//                             /dense is the reference (error_dynamics_F + discretize + ErrorStateEkf::predict_dense),
//                             /fast the block-sparse path the filter uses
//   BM_Update_*               one measurement update incl. its linearization and the state correction
//   BM_AlignedEpoch/*         the aligned filter's steady-state epoch: mechanization, predict, NHC + zero roll at
//                             every epoch (20 Hz IMU, pseudo-observations at 20 Hz), GNSS at 1 Hz amortized
//   BM_StandardEpoch/*        the standard 15-state filter's epoch (no pseudo-observations), GNSS at 1 Hz
//   BM_NavigatorEpoch         Navigator::push_imu in steady state (status nav): the aligned epoch plus the
//                             navigator's per-epoch output (Euler angles, SDs, vehicle dynamics)
//   BM_BankEpoch              Navigator::push_imu while the yaw-hypothesis bank runs 8 hypotheses
#include <benchmark/benchmark.h>

#include <memory>
#include <optional>

#include "bench_util.hpp"
#include "phonenav/error_dynamics.hpp"
#include "phonenav/mechanization.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/fast_predict.hpp"

namespace {

using namespace phonenav;
using namespace phonenav::bench;

constexpr double kRate = 20.0;
constexpr double kDuration = 1200.0;

const sim::SimOutput& drive20() { return drive(kRate, kDuration); }

/// A driver after 60 s of warm-up from t = 30 s (P in steady state); copied to restart at the end of the data.
template <class L>
const FilterDriver<L>& warm_driver() {
  static const FilterDriver<L> w = [] {
    FilterDriver<L> d(drive20(), default_config());
    d.start(static_cast<std::size_t>(30.0 * kRate));
    for (int i = 0; i < static_cast<int>(60.0 * kRate); ++i) d.step();
    return d;
  }();
  return w;
}

// ---- pieces ----------------------------------------------------------------------------------------------------

void BM_Mechanization(benchmark::State& state) {
  const auto& w = warm_driver<AlignedLayout>();
  const auto& imu = w.d->imu.samples;
  const Nominal x0 = w.f.x;
  NavState x = x0.nav;
  std::size_t k = w.k;
  for (auto _ : state) {
    if (k + 1 >= imu.size()) {
      k = w.k;
      x = x0.nav;
    }
    ImuPair p;
    p.f0 = imu[k].f_is_s - x0.b_a;
    p.w0 = imu[k].omega_is_s - x0.b_g;
    p.f1 = imu[k + 1].f_is_s - x0.b_a;
    p.w1 = imu[k + 1].omega_is_s - x0.b_g;
    p.dt = imu[k + 1].time - imu[k].time;
    benchmark::DoNotOptimize(mechanize(x, p));
    ++k;
  }
  set_rate_counters(state, static_cast<double>(state.iterations()), state.iterations() / kRate);
}
BENCHMARK(BM_Mechanization);

template <class L>
void covariance_predict(benchmark::State& state, bool dense) {
  using MatN = Eigen::Matrix<double, L::N, L::N>;
  const auto& w = warm_driver<L>();
  const FilterConfig cfg = default_config();
  const ProcessNoise pn = cfg.process_noise();
  const auto qc = continuous_noise_diag<L>(pn);
  const Nominal x = w.f.x;
  const MatN P0 = w.f.ekf.P;
  ErrorStateEkf<L::N> ekf;
  ekf.P = P0;
  const Vec3 f_s = x.nav.C_t_s.transpose() * Vec3(0.8, 0.3, -9.8);
  const Vec3 w_s = x.nav.C_t_s.transpose() * Vec3(0.01, -0.02, 0.1);
  const double dt = 1.0 / kRate;
  int n = 0;
  for (auto _ : state) {
    if (++n == 1000) {  // keep P in its steady-state range (pure prediction makes it grow)
      ekf.P = P0;
      n = 0;
    }
    if (dense) {
      const MatN F = error_dynamics_F<L>(x, f_s, pn);
      MatN Phi, Qd;
      discretize<L>(F, qc, dt, Phi, Qd);
      ekf.predict_dense(Phi, Qd);
    } else {
      const EarthTerms e = earth_terms(x.nav);
      SparsePhi<L> Phi;
      transition_sparse<L>(x, f_s, pn, e, dt, Phi);
      predict_sparse<L>(ekf.P, Phi, qc, dt);
    }
    benchmark::DoNotOptimize(ekf.P.data());
    benchmark::ClobberMemory();
  }
  (void)w_s;
  set_rate_counters(state, static_cast<double>(state.iterations()), state.iterations() / kRate);
}
void BM_CovariancePredict_Aligned_Dense(benchmark::State& s) { covariance_predict<AlignedLayout>(s, true); }
void BM_CovariancePredict_Aligned_Fast(benchmark::State& s) { covariance_predict<AlignedLayout>(s, false); }
void BM_CovariancePredict_Standard_Dense(benchmark::State& s) { covariance_predict<StandardLayout>(s, true); }
void BM_CovariancePredict_Standard_Fast(benchmark::State& s) { covariance_predict<StandardLayout>(s, false); }
BENCHMARK(BM_CovariancePredict_Aligned_Dense);
BENCHMARK(BM_CovariancePredict_Aligned_Fast);
BENCHMARK(BM_CovariancePredict_Standard_Dense);
BENCHMARK(BM_CovariancePredict_Standard_Fast);

/// One model applied repeatedly to the steady-state filter (restored every 1000 updates).
template <class Make>
void update_bench(benchmark::State& state, Make make, bool dense) {
  const auto& w = warm_driver<AlignedLayout>();
  Filter<AlignedLayout> f = w.f;
  f.dense_reference = dense;
  const Filter<AlignedLayout> f0 = f;
  int n = 0;
  for (auto _ : state) {
    if (++n == 1000) {
      f = f0;
      n = 0;
    }
    make(f);
    benchmark::DoNotOptimize(f.ekf.P.data());
    benchmark::ClobberMemory();
  }
  state.counters["updates_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

const FilterConfig& cfg0() {
  static const FilterConfig c = default_config();
  return c;
}
const double kGate3 = chi2_quantile(3, 0.9999), kGate1 = chi2_quantile(1, 0.9999);

void nhc(Filter<AlignedLayout>& f) { f.apply(models::nhc(f.x, cfg0().nhc_sd), 0.0, Model::Nhc); }
void roll(Filter<AlignedLayout>& f) { f.apply(models::zero_roll(f.x, cfg0().roll_sd), 0.0, Model::Roll); }
void nhc_roll(Filter<AlignedLayout>& f) {
  f.apply_two(models::nhc(f.x, cfg0().nhc_sd), 0.0, Model::Nhc, models::zero_roll(f.x, cfg0().roll_sd), 0.0,
              Model::Roll);
}
void pos(Filter<AlignedLayout>& f) {
  // a fix 2 m north-east of the estimate, gated like the navigator (it always passes)
  const earth::Radii R = earth::radii(f.x.nav.lat);
  f.apply(models::gnss_position(f.x, f.x.nav.lat + 2.0 / R.R_N, f.x.nav.lon + 2.0 / (R.R_E * std::cos(f.x.nav.lat)),
                                f.x.nav.h + 1.0, 3.0, 5.0),
          kGate3, Model::Position);
}
void speed(Filter<AlignedLayout>& f) {
  f.apply(models::gnss_speed(f.x, f.x.nav.v_ts_t.head<2>().norm() + 0.1, 0.3), kGate1, Model::Speed);
}
void course(Filter<AlignedLayout>& f) {
  const double c = std::atan2(f.x.nav.v_ts_t.y(), f.x.nav.v_ts_t.x()) + 0.01;
  f.apply(models::gnss_course(f.x, c, f.x.nav.v_ts_t.head<2>().norm(), 0.3, kNaN, 3.0), kGate1,
          Model::Course);
}

void BM_Update_Nhc_Dense(benchmark::State& s) { update_bench(s, nhc, true); }
void BM_Update_Nhc_Fast(benchmark::State& s) { update_bench(s, nhc, false); }
void BM_Update_Roll_Dense(benchmark::State& s) { update_bench(s, roll, true); }
void BM_Update_NhcRoll_Dense(benchmark::State& s) { update_bench(s, nhc_roll, true); }
void BM_Update_NhcRoll_Fast(benchmark::State& s) { update_bench(s, nhc_roll, false); }
void BM_Update_Roll_Fast(benchmark::State& s) { update_bench(s, roll, false); }
void BM_Update_GnssPosition_Dense(benchmark::State& s) { update_bench(s, pos, true); }
void BM_Update_GnssPosition_Fast(benchmark::State& s) { update_bench(s, pos, false); }
void BM_Update_GnssSpeed_Dense(benchmark::State& s) { update_bench(s, speed, true); }
void BM_Update_GnssSpeed_Fast(benchmark::State& s) { update_bench(s, speed, false); }
void BM_Update_GnssCourse_Dense(benchmark::State& s) { update_bench(s, course, true); }
void BM_Update_GnssCourse_Fast(benchmark::State& s) { update_bench(s, course, false); }
BENCHMARK(BM_Update_Nhc_Dense);
BENCHMARK(BM_Update_Nhc_Fast);
BENCHMARK(BM_Update_Roll_Dense);
BENCHMARK(BM_Update_NhcRoll_Dense);
BENCHMARK(BM_Update_NhcRoll_Fast);
BENCHMARK(BM_Update_Roll_Fast);
BENCHMARK(BM_Update_GnssPosition_Dense);
BENCHMARK(BM_Update_GnssPosition_Fast);
BENCHMARK(BM_Update_GnssSpeed_Dense);
BENCHMARK(BM_Update_GnssSpeed_Fast);
BENCHMARK(BM_Update_GnssCourse_Dense);
BENCHMARK(BM_Update_GnssCourse_Fast);

// ---- whole epochs ----------------------------------------------------------------------------------------------

template <class L>
void epoch_bench(benchmark::State& state, bool dense) {
  FilterDriver<L> d = warm_driver<L>();
  d.f.dense_reference = dense;
  const FilterDriver<L> d0 = d;
  for (auto _ : state) {
    if (d.done()) d = d0;
    d.step();
  }
  benchmark::DoNotOptimize(d.f.x.nav.lat);
  set_rate_counters(state, static_cast<double>(state.iterations()), state.iterations() / kRate);
}
void BM_AlignedEpoch_Dense(benchmark::State& s) { epoch_bench<AlignedLayout>(s, true); }
void BM_AlignedEpoch_Fast(benchmark::State& s) { epoch_bench<AlignedLayout>(s, false); }
void BM_StandardEpoch_Dense(benchmark::State& s) { epoch_bench<StandardLayout>(s, true); }
void BM_StandardEpoch_Fast(benchmark::State& s) { epoch_bench<StandardLayout>(s, false); }
BENCHMARK(BM_AlignedEpoch_Dense);
BENCHMARK(BM_AlignedEpoch_Fast);
// The aligned filter with the rear-axle block (21 states, pseudo.estimate_lever_arm).
void BM_LeverEpoch_Fast(benchmark::State& s) { epoch_bench<LeverLayout>(s, false); }
BENCHMARK(BM_LeverEpoch_Fast);
BENCHMARK(BM_StandardEpoch_Dense);
BENCHMARK(BM_StandardEpoch_Fast);

/// Navigator::push_imu over the drive; `want` selects the epochs that are timed (the others are pushed with the
/// timer paused). The navigator is rebuilt when the data ends or the wanted phase is over.
template <class Want>
void navigator_bench(benchmark::State& state, const FilterConfig& cfg, Want want) {
  const sim::SimOutput& d = drive20();
  const auto& imu = d.imu.samples;
  const auto& fixes = d.gnss.fixes;
  std::unique_ptr<Navigator> nav;
  std::size_t k = 0, g = 0;
  auto push = [&](std::size_t i) {
    while (g < fixes.size() && fixes[g].time <= imu[i].time) nav->push_gnss(fixes[g++]);
    nav->push_imu(imu[i]);
  };
  auto restart = [&] {
    nav = std::make_unique<Navigator>(cfg);
    k = 0;
    g = 0;
    while (k < imu.size()) {
      push(k++);
      if (want(nav->current().status)) return;
    }
    state.SkipWithError("the wanted navigator phase never starts");
  };
  restart();  // before the timed loop
  for (auto _ : state) {
    if (k >= imu.size() || !want(nav->current().status)) {
      state.PauseTiming();
      restart();
      state.ResumeTiming();
    }
    push(k++);
  }
  set_rate_counters(state, static_cast<double>(state.iterations()), state.iterations() / kRate);
}

void BM_NavigatorEpoch(benchmark::State& state) {
  navigator_bench(state, default_config(), [](NavStatus s) { return s == NavStatus::Nav || s == NavStatus::Aligning; });
}
BENCHMARK(BM_NavigatorEpoch);

// The same with the rear-axle block estimated (pseudo.estimate_lever_arm: the 21-state LeverLayout).
void BM_NavigatorEpoch_LeverArm(benchmark::State& state) {
  FilterConfig c = default_config();
  c.estimate_lever_arm = true;
  navigator_bench(state, c, [](NavStatus s) { return s == NavStatus::Nav || s == NavStatus::Aligning; });
}
BENCHMARK(BM_NavigatorEpoch_LeverArm);

void BM_BankEpoch(benchmark::State& state) {
  FilterConfig c = default_config();
  c.bank_size = 8;
  c.bank_prune_weight = 0.0;        // all 8 hypotheses run for the whole bank
  c.bank_weight_threshold = 1.01;   // never settles early: runs to bank_max_time_s
  c.bank_max_time_s = 100.0;
  navigator_bench(state, c, [](NavStatus s) { return s == NavStatus::Bank; });
  state.counters["hypotheses"] = 8;
}
BENCHMARK(BM_BankEpoch);

}  // namespace
