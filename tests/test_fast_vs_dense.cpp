// The fast filter path against the straightforward dense reference:
//  * one covariance predict (block-sparse Phi P Phi^T + Qd vs error_dynamics_F + discretize + predict_dense),
//    at random states and covariances, both layouts, random-walk and Gauss-Markov biases, and the dense Phi
//    handed to a StepRecorder;
//  * one update of every model (ErrorStateEkf::update vs update_dense) and the in-place retraction;
//  * a whole simulated drive (mechanization, predict, GNSS, NHC, zero roll, re-orthonormalization), the fast
//    Filter (dense_reference = false) against the reference Filter (dense_reference = true): the nominal states
//    and covariances agree to ~1e-9 relative all along.
#include <gtest/gtest.h>

#include <random>

#include "phonenav/config.hpp"
#include "phonenav/fast_predict.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/models/gnss.hpp"
#include "phonenav/models/pseudo.hpp"
#include "phonenav/sim/simulator.hpp"

using namespace phonenav;

namespace {

template <int N>
double rel_diff(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, N>& b) {
  return (a - b).norm() / b.norm();
}

/// Largest |P_a(i,j) - P_b(i,j)| / sqrt(P_b(i,i) P_b(j,j)): the difference relative to the standard deviations
/// (a correlation-scale measure that is meaningful for every entry, including the tiny cross terms).
template <int N>
double corr_diff(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, N>& b) {
  double m = 0.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) m = std::max(m, std::abs(a(i, j) - b(i, j)) / std::sqrt(b(i, i) * b(j, j)));
  return m;
}

template <int N>
Eigen::Matrix<double, N, N> random_spd(std::mt19937_64& rng, const Eigen::Matrix<double, N, 1>& sd) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Matrix<double, N, N> X;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) X(i, j) = n(rng);
  Eigen::Matrix<double, N, N> C = X * X.transpose() / N + Eigen::Matrix<double, N, N>::Identity() * 0.1;
  // scale to correlations times SDs
  Eigen::Matrix<double, N, 1> d = C.diagonal().cwiseSqrt().cwiseInverse();
  C = d.asDiagonal() * C * d.asDiagonal();
  C = sd.asDiagonal() * C * sd.asDiagonal();
  return 0.5 * (C + C.transpose());  // exactly symmetric, as the filter keeps P
}

template <class L>
Eigen::Matrix<double, L::N, 1> typical_sd() {
  Eigen::Matrix<double, L::N, 1> sd;
  const double s[6] = {3.0, 0.3, 2.0 * kDeg, 5.0 * kDeg, 0.1, 0.2 * kDeg};
  for (int b = 0; b < 6; ++b) {
    const int i = L::index(static_cast<Block>(b));
    if (i < 0) continue;
    for (int j = 0; j < 3; ++j) sd(i + j) = s[b];
  }
  if constexpr (L::has_axle) sd.template segment<3>(L::AXL) << 1.0, 0.3, 0.005;  // m, m, rad per m/s^2
  return sd;
}

Nominal random_state(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> u(-1, 1);
  Nominal x;
  x.nav.lat = 1.4 * u(rng);
  x.nav.lon = 3.0 * u(rng);
  x.nav.h = 200.0 * u(rng);
  x.nav.v_ts_t = Vec3(20 * n(rng), 20 * n(rng), 1 * n(rng));
  Quat q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  x.nav.C_t_s = q.toRotationMatrix();
  Quat q2(n(rng), n(rng), n(rng), n(rng));
  q2.normalize();
  x.C_b_s = q2.toRotationMatrix();
  x.b_a = Vec3(0.1 * n(rng), 0.1 * n(rng), 0.1 * n(rng));
  x.b_g = Vec3(1e-3 * n(rng), 1e-3 * n(rng), 1e-3 * n(rng));
  return x;
}

template <class L>
void check_predict(bool gauss_markov) {
  using MatN = Eigen::Matrix<double, L::N, L::N>;
  std::mt19937_64 rng(gauss_markov ? 5 : 4);
  std::normal_distribution<double> n(0, 1);
  FilterConfig cfg = default_config();
  if (gauss_markov) {
    cfg.bias_model = BiasModel::GaussMarkov;
    cfg.acc_bias_tau = 300.0;
    cfg.gyro_bias_tau = 50.0;
  }
  const ProcessNoise pn = cfg.process_noise();
  const auto qc = continuous_noise_diag<L>(pn);
  for (int trial = 0; trial < 50; ++trial) {
    const Nominal x = random_state(rng);
    const Vec3 f(3 * n(rng), 3 * n(rng), -9.8 + 3 * n(rng));
    const MatN P0 = random_spd<L::N>(rng, typical_sd<L>());
    for (double dt : {0.01, 0.05, 0.5}) {
      const MatN F = error_dynamics_F<L>(x, f, pn);
      MatN Phi, Qd;
      discretize<L>(F, qc, dt, Phi, Qd);
      ErrorStateEkf<L::N> ref;
      ref.P = P0;
      ref.predict_dense(Phi, Qd);

      SparsePhi<L> sp;
      transition_sparse<L>(x, f, pn, earth_terms(x.nav), dt, sp);
      MatN P = P0;
      predict_sparse<L>(P, sp, qc, dt);

      EXPECT_LT(rel_diff<L::N>(sp.dense(), Phi), 1e-13) << "trial " << trial << " dt " << dt;
      EXPECT_LT(rel_diff<L::N>(P, ref.P), 1e-13) << "trial " << trial << " dt " << dt;
      EXPECT_LT(corr_diff<L::N>(P, ref.P), 1e-12) << "trial " << trial << " dt " << dt;
      EXPECT_EQ(P, P.transpose()) << "the fast predict must return an exactly symmetric P";
    }
  }
}

}  // namespace

TEST(FastVsDense, PredictAligned) { check_predict<AlignedLayout>(false); }
TEST(FastVsDense, PredictStandard) { check_predict<StandardLayout>(false); }
TEST(FastVsDense, PredictAlignedGaussMarkov) { check_predict<AlignedLayout>(true); }
TEST(FastVsDense, PredictStandardGaussMarkov) { check_predict<StandardLayout>(true); }
TEST(FastVsDense, PredictLeverArm) { check_predict<LeverLayout>(false); }

TEST(FastVsDense, EveryUpdateAndTheRetraction) {
  using L = AlignedLayout;
  using MatN = Eigen::Matrix<double, L::N, L::N>;
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 50; ++trial) {
    Nominal x = random_state(rng);
    x.nav.v_ts_t.z() *= 0.1;
    const MatN P0 = random_spd<L::N>(rng, typical_sd<L>());
    const earth::Radii R = earth::radii(x.nav.lat);
    const double sp = x.nav.v_ts_t.head<2>().norm();
    auto run = [&](auto&& lin, double gate) {
      Filter<L> a, b;
      a.x = b.x = x;
      a.ekf.P = b.ekf.P = P0;
      b.dense_reference = true;
      const auto ra = a.apply(lin(a.x), gate, Model::Nhc);
      const auto rb = b.apply(lin(b.x), gate, Model::Nhc);
      ASSERT_EQ(ra.applied, rb.applied);
      EXPECT_NEAR(ra.nis, rb.nis, 1e-12 * (1.0 + rb.nis));
      EXPECT_NEAR(ra.log_likelihood, rb.log_likelihood, 1e-12 * (1.0 + std::abs(rb.log_likelihood)));
      EXPECT_LT(rel_diff<L::N>(a.ekf.P, b.ekf.P), 1e-12);
      EXPECT_LT(corr_diff<L::N>(a.ekf.P, b.ekf.P), 1e-11);
      const Eigen::Matrix<double, L::N, 1> d = boxminus<L>(a.x, b.x);
      EXPECT_LT(d.template head<3>().norm(), 1e-8);          // m
      EXPECT_LT(d.template tail<15>().norm(), 1e-12);        // m/s, rad, m/s^2, rad/s
    };
    run([&](const Nominal& y) { return models::nhc(y, 0.3); }, 0.0);
    run([&](const Nominal& y) { return models::zero_roll(y, 0.05); }, 0.0);
    run([&](const Nominal& y) {
      return models::gnss_position(y, x.nav.lat + 2.0 / R.R_N, x.nav.lon - 3.0 / (R.R_E * std::cos(x.nav.lat)),
                                   x.nav.h + 1.0, 3.0, 5.0);
    }, 0.0);
    run([&](const Nominal& y) { return models::gnss_speed(y, sp + 0.2, 0.3); }, 0.0);
    run([&](const Nominal& y) { return models::gnss_course(y, std::atan2(x.nav.v_ts_t.y(), x.nav.v_ts_t.x()) + 0.02, sp, 0.3, kNaN, 3.0); }, 0.0);
    // gated out: both reject, P unchanged
    run([&](const Nominal& y) { return models::gnss_speed(y, sp + 50.0, 0.3); }, chi2_quantile(1, 0.9999));
  }
}

// NHC and zero roll in one update (Filter::apply_two, ErrorStateEkf::update_two) against sequential processing at
// the same linearization point: the NHC update, then the roll update with its residual moved by the first
// correction (r2 - H2 dx1) on the updated P. Both the fast and the dense two-group updates, and the gates: the
// roll gated out alone leaves exactly the NHC update; the NHC gated out leaves the roll alone.
TEST(FastVsDense, TwoMeasurementsInOneUpdateAreSequentialProcessing) {
  using L = AlignedLayout;
  using MatN = Eigen::Matrix<double, L::N, L::N>;
  using VecN = Eigen::Matrix<double, L::N, 1>;
  std::mt19937_64 rng(17);
  int both = 0, first_only = 0, second_only = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Nominal x = random_state(rng);
    x.nav.v_ts_t.z() *= 0.1;
    const MatN P0 = random_spd<L::N>(rng, typical_sd<L>());
    const auto m1 = models::nhc(x, 0.3);
    const auto m2 = models::zero_roll(x, 0.05);
    // gates: none, the second's tiny (gated out), the first's tiny (gated out)
    const int mode = trial % 3;
    const double g1 = mode == 2 ? 1e-12 : 0.0, g2 = mode == 1 ? 1e-12 : 0.0;
    // sequential reference, linear, one linearization point (column indices of the blocks)
    auto cols_of = [](const auto& m) {
      std::array<int, 3 * std::decay_t<decltype(m)>::kBlocks> c{};
      for (int b = 0; b < std::decay_t<decltype(m)>::kBlocks; ++b)
        for (int k = 0; k < 3; ++k) c[3 * b + k] = L::index(m.blocks[b]) + k;
      return c;
    };
    ErrorStateEkf<L::N> seq;
    seq.P = P0;
    VecN dx_total = VecN::Zero(), dx;
    const UpdateResult s1 = seq.update_dense<2, 9>(m1.r, m1.H, cols_of(m1), m1.R, g1, dx);
    if (s1.applied) dx_total += dx;
    Eigen::Matrix<double, 1, 1> r2 = m2.r;
    for (int j = 0; j < 6; ++j) r2(0) -= m2.H(0, j) * dx_total(cols_of(m2)[j]);
    const UpdateResult s2 = seq.update_dense<1, 6>(r2, m2.H, cols_of(m2), m2.R, g2, dx);
    if (s2.applied) dx_total += dx;
    for (bool dense : {false, true}) {
      Filter<L> f;
      f.x = x;
      f.ekf.P = P0;
      f.dense_reference = dense;
      const auto [r1, rr2] = f.apply_two(m1, g1, Model::Nhc, m2, g2, Model::Roll);
      ASSERT_EQ(r1.applied, s1.applied) << "trial " << trial;
      ASSERT_EQ(rr2.applied, s2.applied) << "trial " << trial;
      EXPECT_NEAR(r1.nis, s1.nis, 1e-10 * (1.0 + s1.nis));
      if (s1.applied) {
        EXPECT_NEAR(rr2.nis, s2.nis, 1e-9 * (1.0 + s2.nis));
      }
      EXPECT_LT(rel_diff<L::N>(f.ekf.P, seq.P), 1e-11);
      EXPECT_LT(corr_diff<L::N>(f.ekf.P, seq.P), 1e-10);
      Filter<L> ref;
      ref.x = x;
      ref.dense_reference = true;
      ref.x = boxplus<L>(x, dx_total);
      const VecN d = boxminus<L>(f.x, ref.x);
      EXPECT_LT(d.template head<3>().norm(), 1e-7);
      EXPECT_LT(d.template tail<15>().norm(), 1e-11);
      EXPECT_EQ(f.counters[static_cast<int>(Model::Nhc)].updates, s1.applied ? 1 : 0);
      EXPECT_EQ(f.counters[static_cast<int>(Model::Roll)].updates, s2.applied ? 1 : 0);
      if (!dense) {
        for (int i = 0; i < L::N; ++i)
          for (int j = 0; j < L::N; ++j) ASSERT_EQ(f.ekf.P(i, j), f.ekf.P(j, i));  // exactly symmetric
      }
    }
    both += s1.applied && s2.applied;
    first_only += s1.applied && !s2.applied;
    second_only += !s1.applied && s2.applied;
  }
  EXPECT_EQ(both, 20);
  EXPECT_EQ(first_only, 20);
  EXPECT_EQ(second_only, 20);
}

namespace {

struct Recorder : StepRecorder<18> {
  MatN phi;
  int calls = 0;
  void on_predict(double, const Nominal&, const MatN&, const MatN& Phi) override {
    phi = Phi;
    ++calls;
  }
  void on_epoch_end(double, const Nominal&, const MatN&) override {}
};

/// The navigator's steady-state scheduling on one filter (as bench/bench_util.hpp's FilterDriver).
template <class L>
struct Driver {
  const sim::SimOutput* d;
  FilterConfig cfg;
  ProcessNoise pn;
  Eigen::Matrix<double, L::N, 1> qc;
  Filter<L> f;
  std::size_t k = 0, g = 0;
  double last_pseudo = 0;
  int since_renorm = 0;
  Driver(const sim::SimOutput& s, const FilterConfig& c, std::size_t k0, bool dense, double cov_period = 0.0)
      : d(&s), cfg(c), pn(c.process_noise()), qc(continuous_noise_diag<L>(pn)) {
    f.dense_reference = dense;
    f.cov_period = cov_period;
    const TruthSample& t = s.truth[k0];
    f.x.nav.lat = t.lat;
    f.x.nav.lon = t.lon;
    f.x.nav.h = t.alt;
    f.x.nav.v_ts_t = t.v_tb_t + Vec3(0.3, -0.2, 0.1);
    f.x.C_b_s = s.C_b_s * Exp(Vec3(0.03, -0.02, 0.05));  // a mount error to estimate
    f.x.nav.C_t_s = dcm_from_euler(t.roll, t.pitch, t.yaw) * s.C_b_s;
    auto& P = f.ekf.P;
    P.setZero();
    const double sd[6] = {3.0, 0.5, 2.0 * kDeg, 5.0 * kDeg, 0.15, 0.4 * kDeg};
    for (int b = 0; b < 6; ++b) {
      const int i = L::index(static_cast<Block>(b));
      if (i < 0) continue;
      for (int j = 0; j < 3; ++j) P(i + j, i + j) = sd[b] * sd[b];
    }
    if constexpr (L::has_axle) {  // a lever arm to estimate: the drive's phone sits at the axle
      f.x.l_b = Vec3(0.8, 0.0, -0.3);
      P.template block<3, 3>(L::AXL, L::AXL).diagonal() << 1.0, 0.09, 2.5e-5;
    }
    k = k0;
    while (g < s.gnss.fixes.size() && s.gnss.fixes[g].time <= s.imu.samples[k].time + 1e-9) ++g;
    last_pseudo = s.imu.samples[k].time;
  }
  bool done() const { return k + 1 >= d->imu.samples.size(); }
  void step() {
    const ImuSample& s0 = d->imu.samples[k];
    const ImuSample& s1 = d->imu.samples[k + 1];
    f.propagate(s0, s1, pn, qc);
    if (++since_renorm >= cfg.renormalize_every) {
      f.renormalize();
      since_renorm = 0;
    }
    const double g3 = chi2_quantile(3, cfg.gnss_gate_prob), g1 = chi2_quantile(1, cfg.gnss_gate_prob);
    while (g < d->gnss.fixes.size() && d->gnss.fixes[g].time <= s1.time + 1e-9) {
      const GnssFix& fx = d->gnss.fixes[g++];
      if (fx.has_position()) f.apply(models::gnss_position(f.x, fx.lat, fx.lon, fx.alt, fx.h_acc, fx.v_acc), g3, Model::Position);
      if (fx.has_speed()) f.apply(models::gnss_speed(f.x, fx.speed, fx.speed_acc), g1, Model::Speed);
      if (fx.has_course() && fx.speed >= cfg.gnss_course_min_speed)
        f.apply(models::gnss_course(f.x, fx.course, fx.speed, fx.speed_acc, fx.course_acc, cfg.gnss_course_min_speed), g1,
                Model::Course);
    }
    if constexpr (L::has_mount) {
      if (s1.time - last_pseudo >= 1.0 / cfg.pseudo_rate_hz - 1e-6) {
        last_pseudo = s1.time;
        if (f.x.nav.v_ts_t.norm() >= cfg.pseudo_min_speed) {
          if constexpr (L::has_axle)
            f.apply_two(models::nhc_axle(f.x, s1.omega_is_s, cfg.nhc_sd), 0.0, Model::Nhc,
                        models::zero_roll(f.x, cfg.roll_sd), 0.0, Model::Roll);
          else
            f.apply_two(models::nhc(f.x, cfg.nhc_sd), 0.0, Model::Nhc, models::zero_roll(f.x, cfg.roll_sd), 0.0,
                        Model::Roll);
        } else
          f.apply(models::zero_roll(f.x, cfg.roll_sd), 0.0, Model::Roll);
      }
    }
    ++k;
  }
};

template <class L>
void check_drive(double rate_hz, double duration_s, double cov_period = 0.0) {
  sim::Scenario sc = sim::default_scenario();
  sc.duration_s = duration_s;
  sc.imu_rate_hz = rate_hz;
  const sim::SimOutput s = sim::simulate(sc, 31);
  const FilterConfig cfg = default_config();
  const std::size_t k0 = static_cast<std::size_t>(12.0 * rate_hz);
  Driver<L> fast(s, cfg, k0, false, cov_period), ref(s, cfg, k0, true, cov_period);
  double worst_p = 0, worst_corr = 0, worst_pos = 0, worst_rest = 0;
  int checks = 0;
  while (!fast.done()) {
    fast.step();
    ref.step();
    if (fast.k % static_cast<std::size_t>(rate_hz) != 0) continue;  // every second
    ++checks;
    worst_p = std::max(worst_p, rel_diff<L::N>(fast.f.current_P(), ref.f.current_P()));
    worst_corr = std::max(worst_corr, corr_diff<L::N>(fast.f.current_P(), ref.f.current_P()));
    const auto d = boxminus<L>(fast.f.x, ref.f.x);
    worst_pos = std::max(worst_pos, d.template head<3>().norm());
    // velocity, attitude, mount, biases relative to their standard deviations
    for (int i = 3; i < L::N; ++i) worst_rest = std::max(worst_rest, std::abs(d(i)) / std::sqrt(ref.f.ekf.P(i, i)));
  }
  EXPECT_GT(checks, duration_s - 20.0);
  EXPECT_EQ(fast.f.counters[static_cast<int>(Model::Position)].updates, ref.f.counters[static_cast<int>(Model::Position)].updates);
  EXPECT_GT(fast.f.counters[static_cast<int>(Model::Position)].updates, duration_s - 20.0);
  // The covariance: ||P_fast - P_ref||_F / ||P_ref||_F and every entry relative to its SDs.
  EXPECT_LT(worst_p, 1e-9);
  EXPECT_LT(worst_corr, 1e-9);
  // The state: position within 1 micrometre (1e-9 of the distance travelled is ~10 micrometres), every other
  // component within 1e-9 of its standard deviation.
  EXPECT_LT(worst_pos, 1e-6);
  EXPECT_LT(worst_rest, 1e-9);
  EXPECT_NEAR(fast.f.log_likelihood, ref.f.log_likelihood, 1e-9 * std::abs(ref.f.log_likelihood));
  std::printf("  %s filter, %g Hz, covariance span %g s: max rel ||dP|| %.2e, max |dP_ij|/(sd_i sd_j) %.2e, max |d pos| %.2e m, "
              "max |dx_i|/sd_i %.2e\n",
              L::has_axle ? "lever-arm" : L::has_mount ? "aligned" : "standard", rate_hz, cov_period, worst_p, worst_corr, worst_pos, worst_rest);
}

}  // namespace

TEST(FastVsDense, AlignedDrive20Hz) { check_drive<AlignedLayout>(20.0, 600.0); }
TEST(FastVsDense, AlignedDrive100Hz) { check_drive<AlignedLayout>(100.0, 300.0); }
TEST(FastVsDense, StandardDrive20Hz) { check_drive<StandardLayout>(20.0, 600.0); }
TEST(FastVsDense, LeverArmDrive100HzDeferredCovariance) { check_drive<LeverLayout>(100.0, 300.0, 0.05); }
// The deferred covariance propagation (Filter::cov_period, imu.cov_rate_hz) has a dense reference too.
TEST(FastVsDense, AlignedDrive100HzDeferredCovariance) { check_drive<AlignedLayout>(100.0, 300.0, 0.05); }

// Deferring the covariance propagation to 20 Hz spans (the default imu.cov_rate_hz) on a 100 Hz IMU changes the
// estimate by a small fraction of its own uncertainty and the SDs by a few per cent: it is the same first-order
// model run at the span's rate, and the mechanization still integrates every interval.
TEST(FastVsDense, DeferredCovarianceKeepsTheAccuracy) {
  using L = AlignedLayout;
  double worst_dx = 0.0, worst_sd = 0.0, err_every = 0.0, err_deferred = 0.0;
  int checks = 0;
  for (int seed : {31, 32}) {
    sim::Scenario sc = sim::default_scenario();
    sc.duration_s = 300.0;
    sc.imu_rate_hz = 100.0;
    const sim::SimOutput s = sim::simulate(sc, seed);
    const FilterConfig cfg = default_config();
    const std::size_t k0 = 1200;
    Driver<L> every(s, cfg, k0, false, 0.0), deferred(s, cfg, k0, false, 0.05);
    while (!every.done()) {
      every.step();
      deferred.step();
      if (every.k % 100 != 0 || every.k < k0 + 6000) continue;  // every second after a minute
      ++checks;
      const auto P1 = every.f.current_P(), P2 = deferred.f.current_P();
      const auto d = boxminus<L>(deferred.f.x, every.f.x);
      for (int i = 0; i < L::N; ++i) {
        worst_dx = std::max(worst_dx, std::abs(d(i)) / std::sqrt(P1(i, i)));
        worst_sd = std::max(worst_sd, std::abs(std::sqrt(P2(i, i) / P1(i, i)) - 1.0));
      }
      const TruthSample& t = s.truth[every.k];
      const Mat3 C_t_b_true = dcm_from_euler(t.roll, t.pitch, t.yaw);
      err_every = std::max(err_every, rotation_angle_between(every.f.x.C_t_b(), C_t_b_true));
      err_deferred = std::max(err_deferred, rotation_angle_between(deferred.f.x.C_t_b(), C_t_b_true));
    }
  }
  std::printf("  100 Hz IMU, covariance every interval vs 20 Hz spans (%d checks): max |dx_i|/sd_i %.3f, max SD "
              "ratio - 1 %.4f; largest vehicle attitude error %.3f vs %.3f deg\n",
              checks, worst_dx, worst_sd, err_every / kDeg, err_deferred / kDeg);
  EXPECT_GT(checks, 400);
  EXPECT_LT(worst_dx, 0.25);
  EXPECT_LT(worst_sd, 0.05);
  EXPECT_LT(err_deferred, 1.1 * err_every + 0.05 * kDeg);
}

TEST(FastVsDense, RecorderGetsTheDensePhi) {
  using L = AlignedLayout;
  std::mt19937_64 rng(2);
  const Nominal x = random_state(rng);
  const FilterConfig cfg = default_config();
  const ProcessNoise pn = cfg.process_noise();
  const auto qc = continuous_noise_diag<L>(pn);
  ImuSample s0, s1;
  s0.f_is_s = Vec3(0.3, -0.2, -9.7);
  s0.omega_is_s = Vec3(0.01, 0.02, -0.1);
  s1 = s0;
  s1.time = 0.05;
  Recorder ra, rb;
  Filter<L> a, b;
  a.x = b.x = x;
  a.ekf.P = b.ekf.P = random_spd<18>(rng, typical_sd<L>());
  b.dense_reference = true;
  a.recorder = &ra;
  b.recorder = &rb;
  a.propagate(s0, s1, pn, qc);
  b.propagate(s0, s1, pn, qc);
  ASSERT_EQ(ra.calls, 1);
  ASSERT_EQ(rb.calls, 1);
  EXPECT_LT(rel_diff<18>(ra.phi, rb.phi), 1e-13);
  EXPECT_LT(rel_diff<18>(a.ekf.P, b.ekf.P), 1e-12);
}

// The lever arm put back to its prior (Filter::reset_lever_arm, the handling detector's when a phone was moved):
// l_x and l_z take the configured values, their rows and columns of P are the prior's alone (nothing of the old
// place is kept), the slip (the car's) and every other entry are left as they were, and the smoother's recorder is
// told of the edit.
TEST(FastVsDense, LeverArmResetIsANamedCovarianceEdit) {
  using L = LeverLayout;
  struct Edits : StepRecorder<21> {
    int resets = 0;
    void on_predict(double, const Nominal&, const MatN&, const MatN&) override {}
    void on_epoch_end(double, const Nominal&, const MatN&) override {}
    void on_covariance_edit(CovEdit e) override { resets += e == CovEdit::Reset; }
  } rec;
  std::mt19937_64 rng(8);
  Filter<L> f;
  f.x = random_state(rng);
  f.x.l_b = Vec3(1.7, 0.3, -0.6);
  f.x.slip_k = 0.006;
  f.ekf.P = random_spd<21>(rng, typical_sd<L>());
  const auto P0 = f.ekf.P;
  f.recorder = &rec;
  f.reset_lever_arm(Vec3(0.5, 0.3, -0.2), 2.0, 0.5);
  EXPECT_EQ(rec.resets, 1);
  EXPECT_EQ(f.x.l_b, Vec3(0.5, 0.3, -0.2));
  EXPECT_EQ(f.x.slip_k, 0.006);
  for (int i = 0; i < L::N; ++i)
    for (int j = 0; j < L::N; ++j) {
      const bool lever_i = i == L::AXL || i == L::AXL + 1, lever_j = j == L::AXL || j == L::AXL + 1;
      if (!lever_i && !lever_j) {
        EXPECT_EQ(f.ekf.P(i, j), P0(i, j));
      } else if (i != j) {
        EXPECT_EQ(f.ekf.P(i, j), 0.0) << i << ", " << j;
      }
    }
  EXPECT_EQ(f.ekf.P(L::AXL, L::AXL), 4.0);
  EXPECT_EQ(f.ekf.P(L::AXL + 1, L::AXL + 1), 0.25);
}
