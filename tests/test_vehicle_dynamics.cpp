// Vehicle-frame dynamics (include/phonenav/vehicle_dynamics.hpp, docs/vehicle_dynamics.md):
//  - the Jacobians of acc_lon/acc_lat/acc_vert/yaw_rate/grade/bank w.r.t. dpsi_ts, dpsi_sb, dba, dbg against central
//    differences through the error-state retraction boxplus, and the SDs against Monte Carlo through boxplus;
//  - the output is the simulator's truth quantity (perfect sensors, true state: agreement to rounding);
//  - accuracy after convergence on seeded default-scenario drives with the mount uniform over SO(3);
//  - nav.csv columns;
//  - equivariance under rotations of the phone frame on a real drive (rtklibexplorer drive_0708): the 24 right-angle
//    rotations and 8 seeded random ones;
//  - comma2k19: acc_lon against the derivative of the CAN speed (compare_acc_lon_with_speed; correlation, RMS
//    difference), and that comparison on synthetic signals.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include "phonenav/config.hpp"
#include "phonenav/dynamics_check.hpp"
#include "phonenav/events.hpp"
#include "phonenav/io/formats.hpp"
#include "phonenav/nav_output.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/run.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/studies/field.hpp"
#include "phonenav/vehicle_dynamics.hpp"
#include "test_util.hpp"
#include "vd_test_util.hpp"

using namespace phonenav;
using phonenav::test_support::shared_data;
using L = AlignedLayout;
using VecN = Eigen::Matrix<double, L::N, 1>;

namespace {

constexpr int kBlockIndex[4] = {L::PSI, L::MNT, L::BA, L::BG};

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Quat q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return q.toRotationMatrix();
}

struct Case {
  Nominal x;
  ImuSample imu;
};

Case make_case(const Mat3& C_t_b, const Mat3& C_b_s, double speed, double lat_deg, const Vec3& a_b,
               const Vec3& w_tb_b) {
  Case c;
  Nominal& x = c.x;
  x.nav.lat = deg2rad(lat_deg);
  x.nav.lon = deg2rad(-105.0);
  x.nav.h = 1600.0;
  x.nav.C_t_s = C_t_b * C_b_s;
  x.C_b_s = C_b_s;
  x.nav.v_ts_t = C_t_b * Vec3(speed, 0.05, -0.02);
  x.b_a = Vec3(0.05, -0.08, 0.03);
  x.b_g = Vec3(2e-3, -1e-3, 3e-3);
  // A raw sample consistent with a vehicle acceleration a_b and rate w_tb_b (biases added).
  const earth::Radii R = earth::radii(x.nav.lat);
  const Vec3 w_ie = earth::omega_ie_t(x.nav.lat), w_et = earth::omega_et_t(x.nav.lat, x.nav.h, x.nav.v_ts_t, R);
  const Mat3 C_s_b = C_b_s.transpose(), C_b_t = C_t_b.transpose();
  const Vec3 f_b = a_b + C_b_t * ((2.0 * w_ie + w_et).cross(x.nav.v_ts_t) - earth::gravity_t(x.nav.lat, x.nav.h));
  c.imu.f_is_s = C_s_b * f_b + x.b_a;
  c.imu.omega_is_s = C_s_b * (w_tb_b + C_b_t * (w_ie + w_et)) + x.b_g;
  return c;
}

std::vector<Case> test_cases() {
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Case> v;
  for (int i = 0; i < 30; ++i) {
    const Mat3 C_t_b = dcm_from_euler(0.08 * u(rng), 0.1 * u(rng), kPi * u(rng));
    v.push_back(make_case(C_t_b, random_rotation(rng), 2.0 + 25.0 * std::abs(u(rng)), 70.0 * u(rng),
                          Vec3(4.0 * u(rng), 4.0 * u(rng), 0.5 * u(rng)), Vec3(0.05 * u(rng), 0.05 * u(rng), 0.5 * u(rng))));
  }
  // Hard ones: phone on its side / upright, steep road, vehicle pointing north and south, standstill.
  v.push_back(make_case(dcm_from_euler(0.02, 0.01, 0.0), dcm_from_euler(0.3, deg2rad(89.5), 1.0), 15.0, 45.0,
                        Vec3(-3.5, 0.5, 0.0), Vec3(0, 0, 0.2)));
  v.push_back(make_case(dcm_from_euler(-0.03, 0.02, kPi), Rx(kPi / 2), 12.0, -33.0, Vec3(1.0, -4.0, 0.1),
                        Vec3(0, 0, -0.3)));
  v.push_back(make_case(dcm_from_euler(0.05, deg2rad(20), -2.0), Rz(kPi) * Ry(kPi / 2), 8.0, 60.0, Vec3(2.0, 3.0, -0.5),
                        Vec3(0.01, 0.02, 0.4)));
  v.push_back(make_case(dcm_from_euler(0.0, 0.0, 1.0), Mat3::Identity(), 0.0, 10.0, Vec3::Zero(), Vec3::Zero()));
  return v;
}

DynamicsJacobian numeric_jacobian(const Case& c, double eps) {
  DynamicsJacobian J;
  for (int b = 0; b < 4; ++b)
    for (int k = 0; k < 3; ++k) {
      VecN dx = VecN::Zero();
      dx(kBlockIndex[b] + k) = eps;
      const DynamicsVec yp = dynamics_values(boxplus<L>(c.x, dx), c.imu);
      const DynamicsVec ym = dynamics_values(boxplus<L>(c.x, VecN(-dx)), c.imu);
      J.col(3 * b + k) = (yp - ym) / (2.0 * eps);
    }
  return J;
}

// dynamics_jacobian against numeric_jacobian. The acc rows are in m/s^2 per rad or per m/s^2; the rows are scaled
// alike, so one absolute tolerance per row.
void expect_jacobian_matches_retraction(const Case& c) {
  const DynamicsJacobian Ja = dynamics_jacobian(c.x, c.imu);
  const DynamicsJacobian Jn = numeric_jacobian(c, 1e-6);
  for (int r = 0; r < 6; ++r) {
    const double scale = std::max(1.0, Jn.row(r).cwiseAbs().maxCoeff());
    EXPECT_LT((Ja.row(r) - Jn.row(r)).cwiseAbs().maxCoeff(), 2e-6 * scale)
        << "row " << r << "\nanalytic " << Ja.row(r) << "\nnumeric  " << Jn.row(r);
  }
}

// A realistic covariance over dpsi_ts, dpsi_sb, dba, dbg with correlations.
DynamicsCov random_cov(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Matrix<double, 12, 12> A;
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j < 12; ++j) A(i, j) = n(rng);
  Eigen::Matrix<double, 12, 1> s;
  s << Vec3::Constant(0.5 * kDeg), Vec3::Constant(1.5 * kDeg), Vec3::Constant(0.05), Vec3::Constant(0.1 * kDeg);
  const Eigen::Matrix<double, 12, 12> M = s.asDiagonal() * (0.6 * Eigen::Matrix<double, 12, 12>::Identity() + 0.15 * A);
  return M * M.transpose();
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------

TEST(VehicleDynamics, JacobianMatchesRetraction) {
  for (const Case& c : test_cases()) {
    expect_jacobian_matches_retraction(c);
  }
}

// With a lever arm (the dynamics at the rear axle: less w x (w x l)) the centripetal term moves with the rate, so
// the acceleration rows depend on the attitude and gyro-bias errors through it too; and d / d l_b is -[w]x [w]x.
// At the random and hard cases, with a dashboard phone's lever arm and the rates well above a car's.
TEST(VehicleDynamics, JacobianWithALeverArmMatchesRetraction) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Case c : test_cases()) {
    c.x.l_b = Vec3(2.5 * std::abs(u(rng)), 0.4 * u(rng), -0.8 * std::abs(u(rng)));
    c.imu.omega_is_s += c.x.C_b_s.transpose() * Vec3(0.3 * u(rng), 0.3 * u(rng), 0.6 * u(rng));
    expect_jacobian_matches_retraction(c);
    const DynamicsLeverJacobian Jl = dynamics_lever_jacobian(c.x, c.imu);
    for (int k = 0; k < 3; ++k) {
      Nominal xp = c.x, xm = c.x;
      xp.l_b(k) += 1e-4;
      xm.l_b(k) -= 1e-4;
      const DynamicsVec d = (dynamics_values(xp, c.imu) - dynamics_values(xm, c.imu)) / 2e-4;
      EXPECT_LT((Jl.col(k) - d).cwiseAbs().maxCoeff(), 1e-8) << "column " << k;
    }
    // The lever arm's own uncertainty: with it zero the 15-block SDs are the 12-block ones; with 0.3 m on x and z
    // the accelerations' SDs grow by what -[w]x [w]x carries.
    std::mt19937_64 r2(5);
    const DynamicsCov P = random_cov(r2);
    DynamicsCovLever Pl = DynamicsCovLever::Zero();
    Pl.topLeftCorner<12, 12>() = P;
    const VehicleDynamics a = vehicle_dynamics(c.x, P, c.imu), b = vehicle_dynamics(c.x, Pl, c.imu);
    EXPECT_NEAR(a.acc_lat_sd, b.acc_lat_sd, 1e-12);
    Pl(12, 12) = Pl(14, 14) = 0.09;
    const VehicleDynamics w = vehicle_dynamics(c.x, Pl, c.imu);
    const Vec3 wl = Jl.topRows<3>().col(0), wz = Jl.topRows<3>().col(2);
    EXPECT_NEAR(w.acc_lon_sd * w.acc_lon_sd, a.acc_lon_sd * a.acc_lon_sd + 0.09 * (wl(0) * wl(0) + wz(0) * wz(0)),
                1e-12 + 1e-9 * w.acc_lon_sd * w.acc_lon_sd);
  }
}

TEST(VehicleDynamics, JacobianStructure) {
  // The accelerometer bias enters as -C_b_s, the gyro bias only the yaw rate; the yaw rate's attitude term is the
  // tiny Earth/transport rate; grade and bank do not depend on the biases.
  for (const Case& c : test_cases()) {
    const DynamicsJacobian J = dynamics_jacobian(c.x, c.imu);
    EXPECT_LT(((J.block<3, 3>(0, 6) + c.x.C_b_s).norm()), 1e-12);
    EXPECT_LT((J.block<3, 3>(0, 9).norm()), 1e-15);
    EXPECT_LT(((J.block<1, 3>(3, 9) + c.x.C_b_s.row(2)).norm()), 1e-12);
    EXPECT_LT((J.block<1, 3>(3, 0).norm()), 2e-4);
    EXPECT_LT((J.block<2, 6>(4, 6).norm()), 1e-15);
    // Rolling the vehicle estimate right by 1 mrad about its own x axis (dpsi_ts = C_t_b e_x 1e-3, dpsi_sb = 0)
    // moves gravity into +y of b: acc_lat grows by g cos(roll) cos(pitch) per radian.
    const double g = earth::gravity_t(c.x.nav.lat, c.x.nav.h).norm();
    const Euler ev = euler_from_dcm(c.x.C_t_b());
    Eigen::Matrix<double, 12, 1> d = Eigen::Matrix<double, 12, 1>::Zero();
    d.head<3>() = c.x.C_t_b() * Vec3(1e-3, 0, 0);
    EXPECT_NEAR((J * d)(1), g * 1e-3 * std::cos(ev.roll) * std::cos(ev.pitch),
                0.05 * g * 1e-3 + 1e-5);
  }
}

TEST(VehicleDynamics, SdMatchesMonteCarloThroughRetraction) {
  std::mt19937_64 rng(99);
  std::normal_distribution<double> n(0, 1);
  const DynamicsNoise noise{0.1, 0.15 * kDeg};
  int checked = 0;
  for (const Case& c : test_cases()) {
    if (checked++ >= 8) break;
    const DynamicsCov P = random_cov(rng);
    const VehicleDynamics d = vehicle_dynamics(c.x, P, c.imu, noise);
    ASSERT_TRUE(d.valid);
    const Eigen::LLT<DynamicsCov> llt(P);
    const Eigen::Matrix<double, 12, 12> Lc = llt.matrixL();
    const int M = 20000;
    Eigen::Matrix<double, 6, 1> sum = Eigen::Matrix<double, 6, 1>::Zero(), sum2 = sum;
    for (int m = 0; m < M; ++m) {
      Eigen::Matrix<double, 12, 1> z;
      for (int i = 0; i < 12; ++i) z(i) = n(rng);
      const Eigen::Matrix<double, 12, 1> e = Lc * z;
      VecN dx = VecN::Zero();
      for (int b = 0; b < 4; ++b) dx.segment<3>(kBlockIndex[b]) = e.segment<3>(3 * b);
      ImuSample s = c.imu;  // white sensor noise on the raw sample
      s.f_is_s += noise.acc_sd * Vec3(n(rng), n(rng), n(rng));
      s.omega_is_s += noise.gyro_sd * Vec3(n(rng), n(rng), n(rng));
      DynamicsVec y = dynamics_values(boxplus<L>(c.x, dx), s) - dynamics_values(c.x, c.imu);
      sum += y;
      sum2 += y.cwiseProduct(y);
    }
    const Eigen::Matrix<double, 6, 1> var = sum2 / M - (sum / M).cwiseProduct(sum / M);
    const double sd[6] = {d.acc_lon_sd, d.acc_lat_sd, d.acc_vert_sd, d.yaw_rate_sd, d.grade_sd, d.bank_sd};
    for (int i = 0; i < 6; ++i) {
      if (i >= 4 && std::abs(euler_from_dcm(c.x.C_t_b()).pitch) > deg2rad(80)) continue;
      EXPECT_NEAR(std::sqrt(var(i)), sd[i], 0.04 * sd[i]) << "output " << i;
    }
  }
}

TEST(VehicleDynamics, NoiseFromDensities) {
  const FilterConfig c = default_config();
  const DynamicsNoise n = dynamics_noise(c.acc_vrw, c.gyro_arw, 0.05);
  EXPECT_NEAR(n.acc_sd, c.acc_vrw / std::sqrt(0.05), 1e-15);
  EXPECT_NEAR(n.gyro_sd, c.gyro_arw / std::sqrt(0.05), 1e-15);
  EXPECT_EQ(dynamics_noise(1, 1, 0.0).acc_sd, 0.0);
  // The SD with noise is the root sum of squares of the state part and the per-sample noise.
  const Case c0 = test_cases()[0];
  DynamicsCov P = DynamicsCov::Identity() * 1e-6;
  const VehicleDynamics a = vehicle_dynamics(c0.x, P, c0.imu), b = vehicle_dynamics(c0.x, P, c0.imu, {0.1, 0.002});
  EXPECT_NEAR(b.acc_lat_sd * b.acc_lat_sd, a.acc_lat_sd * a.acc_lat_sd + 0.01, 1e-12);
  EXPECT_NEAR(b.yaw_rate_sd * b.yaw_rate_sd, a.yaw_rate_sd * a.yaw_rate_sd + 4e-6, 1e-12);
  EXPECT_NEAR(b.grade_sd, a.grade_sd, 1e-15);
}

// The filter outputs exactly the simulator's truth quantity: with perfect sensors and the true state, the
// outputs equal truth.csv's acc_lon, acc_lat, acc_vert, yaw_rate, pitch and roll.
TEST(VehicleDynamics, SameQuantityAsSimulatorTruth) {
  sim::Scenario sc = sim::default_scenario();
  sc.perfect_sensors = true;
  sc.duration_s = 300;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const sim::SimOutput o = sim::simulate(sc, seed);
    ASSERT_EQ(o.imu.samples.size(), o.truth.size());
    double e_acc = 0, e_w = 0, e_att = 0, max_acc = 0;
    for (std::size_t k = 0; k < o.truth.size(); ++k) {
      const TruthSample& t = o.truth[k];
      ASSERT_EQ(t.time, o.imu.samples[k].time);
      Nominal x;
      x.nav.lat = t.lat;
      x.nav.lon = t.lon;
      x.nav.h = t.alt;
      x.nav.v_ts_t = t.v_tb_t;
      x.C_b_s = o.C_b_s;
      x.nav.C_t_s = dcm_from_euler(t.roll, t.pitch, t.yaw) * o.C_b_s;
      const DynamicsVec y = dynamics_values(x, o.imu.samples[k]);
      e_acc = std::max({e_acc, std::abs(y(0) - t.acc_lon), std::abs(y(1) - t.acc_lat), std::abs(y(2) - t.acc_vert)});
      e_w = std::max(e_w, std::abs(y(3) - t.yaw_rate));
      e_att = std::max({e_att, std::abs(y(4) - t.pitch), std::abs(wrap_pi(y(5) - t.roll))});
      max_acc = std::max(max_acc, std::hypot(t.acc_lon, t.acc_lat));
    }
    // gravity_t (filter) vs GeographicLib (simulator) differ by < 1e-6 m/s^2
    EXPECT_LT(e_acc, 2e-6) << "seed " << seed;
    EXPECT_LT(e_w, 1e-12) << "seed " << seed;
    EXPECT_LT(e_att, 1e-12) << "seed " << seed;
    EXPECT_GT(max_acc, 1.0);  // the drive does accelerate and turn
  }
}

TEST(VehicleDynamics, NavCsvColumns) {
  const auto& c = nav_columns();
  const std::vector<std::string> want = {"acc_lon",    "acc_lat",    "acc_vert",    "yaw_rate",    "grade",
                                         "bank",       "acc_lon_sd", "acc_lat_sd",  "acc_vert_sd", "yaw_rate_sd",
                                         "grade_sd",   "bank_sd",    "dyn_valid"};
  ASSERT_GE(c.size(), 39u + want.size());
  EXPECT_EQ(c[38], "hypothesis_weight");  // the existing order is kept; the new ones follow
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(c[39 + i], want[i]);
  auto col = [&](const std::string& n) { return static_cast<std::size_t>(std::find(c.begin(), c.end(), n) - c.begin()); };

  NavEpoch e;
  e.time = 3.0;
  std::vector<double> row(c.size());
  nav_row(e, row.data());
  EXPECT_EQ(row[col("dyn_valid")], 0.0);
  EXPECT_TRUE(std::isnan(row[col("acc_lon")]));

  e.status = NavStatus::Aligning;
  e.dyn.valid = true;
  e.dyn.acc_lon = 1.5;
  e.dyn.acc_lat = -2.0;
  e.dyn.acc_vert = 0.1;
  e.dyn.yaw_rate = deg2rad(10.0);
  e.dyn.grade = deg2rad(2.0);
  e.dyn.bank = deg2rad(-1.0);
  e.dyn.acc_lon_sd = 0.1;
  e.dyn.yaw_rate_sd = deg2rad(0.2);
  nav_row(e, row.data());
  EXPECT_EQ(row[col("acc_lon")], 1.5);  // written once initialized...
  EXPECT_EQ(row[col("acc_lat")], -2.0);
  EXPECT_NEAR(row[col("yaw_rate")], 10.0, 1e-12);  // deg/s
  EXPECT_NEAR(row[col("grade")], 2.0, 1e-12);
  EXPECT_NEAR(row[col("bank")], -1.0, 1e-12);
  EXPECT_NEAR(row[col("yaw_rate_sd")], 0.2, 1e-12);
  EXPECT_EQ(row[col("dyn_valid")], 0.0);  // ...but trusted only with status nav
  e.status = NavStatus::Nav;
  nav_row(e, row.data());
  EXPECT_EQ(row[col("dyn_valid")], 1.0);
  e.imu_gap = true;
  nav_row(e, row.data());
  EXPECT_EQ(row[col("dyn_valid")], 0.0);
}

// ---------------------------------------------------------------------------------------------------------------
// Accuracy on seeded default-scenario drives (phone-grade sensors, mount uniform over SO(3)).

namespace {

struct AccStats {
  double sum2_lon = 0, sum2_lat = 0, sum2_w = 0, sum2_vert = 0;
  long n_sec = 0, n_ep = 0;
  double max_sec_lon = 0, max_sec_lat = 0, max_w = 0;
  long within2_lon = 0, within2_lat = 0, within2_w = 0;  // per-epoch |err| <= 2 SD (SD incl. sensor noise)
  double rms_lon() const { return std::sqrt(sum2_lon / std::max(1L, n_sec)); }
  double rms_lat() const { return std::sqrt(sum2_lat / std::max(1L, n_sec)); }
  double rms_vert() const { return std::sqrt(sum2_vert / std::max(1L, n_sec)); }
  double rms_w() const { return std::sqrt(sum2_w / std::max(1L, n_ep)); }
};

/// Adds the drive's post-convergence errors: 1-second means of acc (seconds whose every epoch is status nav) and
/// per-epoch yaw rate.
void accumulate_stats(const phonenav::test_support::SimRun& r, const FilterConfig& cfg, AccStats& s) {
  const DynamicsNoise nz = dynamics_noise(cfg.acc_vrw, cfg.gyro_arw, r.imu_dt);
  std::map<long, std::array<double, 5>> sec;  // second -> sums of est lon, lat, vert minus truth, count, all-nav
  const auto& ep = r.run.epochs;
  for (std::size_t i = 0; i < ep.size(); ++i) {
    const NavEpoch& e = ep[i];
    const long k = static_cast<long>(std::floor(e.time + 1e-9));
    auto& a = sec[k];
    if (a[4] == 0 && a[3] == 0) a[4] = 1;
    if (!dynamics_trusted(e) || r.truth_of[i] < 0) {
      a[4] = -1;
      continue;
    }
    const TruthSample& t = r.sim.truth[static_cast<std::size_t>(r.truth_of[i])];
    a[0] += e.dyn.acc_lon - t.acc_lon;
    a[1] += e.dyn.acc_lat - t.acc_lat;
    a[2] += e.dyn.acc_vert - t.acc_vert;
    a[3] += 1;
    const double ew = e.dyn.yaw_rate - t.yaw_rate;
    s.sum2_w += ew * ew;
    s.max_w = std::max(s.max_w, std::abs(ew));
    ++s.n_ep;
    auto tot = [](double sd, double n) { return std::sqrt(sd * sd + n * n); };
    s.within2_lon += std::abs(e.dyn.acc_lon - t.acc_lon) <= 2 * tot(e.dyn.acc_lon_sd, nz.acc_sd);
    s.within2_lat += std::abs(e.dyn.acc_lat - t.acc_lat) <= 2 * tot(e.dyn.acc_lat_sd, nz.acc_sd);
    s.within2_w += std::abs(ew) <= 2 * tot(e.dyn.yaw_rate_sd, nz.gyro_sd);
  }
  const double per_sec = 1.0 / r.imu_dt;
  for (const auto& [k, a] : sec) {
    if (a[4] < 0 || a[3] < 0.9 * per_sec) continue;
    const double lo = a[0] / a[3], la = a[1] / a[3], ve = a[2] / a[3];
    s.sum2_lon += lo * lo;
    s.sum2_lat += la * la;
    s.sum2_vert += ve * ve;
    s.max_sec_lon = std::max(s.max_sec_lon, std::abs(lo));
    s.max_sec_lat = std::max(s.max_sec_lat, std::abs(la));
    ++s.n_sec;
  }
}

}  // namespace

TEST(VehicleDynamicsAccuracy, SeededDefaultScenarioDrives) {
  const sim::Scenario sc = sim::default_scenario();  // 10 min, phone-grade sensors, random (Haar) mount
  const FilterConfig cfg = default_config();
  AccStats all;
  int converged = 0;
  const int kDrives = phonenav::test_support::scaled(30, 3);  // PHONENAV_TEST_SCALE: fewer, same bounds
  for (int seed = 1; seed <= kDrives; ++seed) {
    const phonenav::test_support::SimRun r = phonenav::test_support::simulate_and_run(sc, static_cast<std::uint64_t>(seed), cfg);
    AccStats one;
    accumulate_stats(r, cfg, one);
    accumulate_stats(r, cfg, all);
    converged += one.n_sec > 0;
    std::printf("  seed %2d: mount (%7.2f %6.2f %7.2f) deg, converged t=%6.1f s, %4ld s: RMS 1-s mean acc_lon %.4f "
                "acc_lat %.4f acc_vert %.4f m/s^2, yaw rate %.3f deg/s (max %.3f)\n",
                seed, rad2deg(r.sim.mount.roll), rad2deg(r.sim.mount.pitch), rad2deg(r.sim.mount.yaw),
                r.run.summary.mount_converged_time, one.n_sec, one.rms_lon(), one.rms_lat(), one.rms_vert(),
                rad2deg(one.rms_w()), rad2deg(one.max_w));
  }
  std::printf("  ALL %d drives: %ld s after convergence; RMS of 1-s means: acc_lon %.4f, acc_lat %.4f, acc_vert %.4f "
              "m/s^2 (max |1-s mean err| lon %.3f, lat %.3f); per-epoch yaw rate RMS %.3f deg/s (max %.3f); "
              "|err| <= 2 SD: lon %.1f%%, lat %.1f%%, yaw rate %.1f%%\n",
              kDrives, all.n_sec, all.rms_lon(), all.rms_lat(), all.rms_vert(), all.max_sec_lon, all.max_sec_lat,
              rad2deg(all.rms_w()), rad2deg(all.max_w), 100.0 * all.within2_lon / all.n_ep,
              100.0 * all.within2_lat / all.n_ep, 100.0 * all.within2_w / all.n_ep);
  // Every drive must reach status nav, also where the true mount's Euler pitch is near +-90 deg (seed 9: -86 deg):
  // the status uses the mount's rotation SD, which, unlike its Euler-angle SDs, has no gimbal lock.
  EXPECT_EQ(converged, kDrives) << "every drive must reach status nav";
  EXPECT_GT(all.n_sec, kDrives * 300);
  EXPECT_LE(all.rms_lon(), 0.05);
  EXPECT_LE(all.rms_lat(), 0.05);
  EXPECT_LE(rad2deg(all.rms_w()), 0.3);
  // The SDs are meaningful: most errors lie within 2 SD (a consistent filter gives ~95 %).
  EXPECT_GT(static_cast<double>(all.within2_lon) / all.n_ep, 0.8);
  EXPECT_GT(static_cast<double>(all.within2_lat) / all.n_ep, 0.8);
  EXPECT_GT(static_cast<double>(all.within2_w) / all.n_ep, 0.8);
}

// ---------------------------------------------------------------------------------------------------------------
// Real data.

// Rotating the phone frame must not change the vehicle-frame outputs: the whole drive rotated by every one of the 24
// right-angle rotations (phone face up / down, on each edge, upright, ...) and 8 seeded random ones
// (studies::run_equivariance, the same set as FieldEquivariance.RtklibExplorerAllRotations), compared with the
// unrotated run where both have converged mounts (status nav).
TEST(VehicleDynamicsRealData, EquivariantUnderPhoneRotation_RtklibExplorer) {
  PHONENAV_REQUIRE_DATA("rtklibexplorer_drive0708/imu_1934_gpst.csv");
  const io::ImportResult in = io::read_rtklibexplorer((shared_data() / "rtklibexplorer_drive0708").string());
  const FilterConfig cfg = default_config();
  const double t0 = in.imu.samples.front().time;
  {
    // Kinematic consistency from independent sensors: acc_lat (accelerometers) against speed * yaw_rate (gyros,
    // GNSS/INS speed), 1-s means where trusted: they agree when the car does not slip (NHC).
    std::map<long, std::array<double, 3>> sec;
    run_filter(in.imu, in.gnss, cfg, {}, [&](const NavEpoch& e) {
      auto& a = sec[static_cast<long>(std::floor(e.time))];
      if (!dynamics_trusted(e)) {
        a[2] = -1e9;
        return;
      }
      a[0] += e.dyn.acc_lat;
      a[1] += std::hypot(e.x.nav.v_ts_t.x(), e.x.nav.v_ts_t.y()) * e.dyn.yaw_rate;
      a[2] += 1;
    });
    std::vector<double> x, y;
    for (const auto& [k, a] : sec)
      if (a[2] >= 50) x.push_back(a[0] / a[2]), y.push_back(a[1] / a[2]);
    double mx = 0, my = 0, sxy = 0, sxx = 0, syy = 0, sd = 0;
    for (std::size_t i = 0; i < x.size(); ++i) mx += x[i] / x.size(), my += y[i] / y.size();
    for (std::size_t i = 0; i < x.size(); ++i) {
      sxy += (x[i] - mx) * (y[i] - my);
      sxx += (x[i] - mx) * (x[i] - mx);
      syy += (y[i] - my) * (y[i] - my);
      sd += (x[i] - y[i]) * (x[i] - y[i]);
    }
    const double corr = sxy / std::sqrt(sxx * syy), rms = std::sqrt(sd / std::max<std::size_t>(1, x.size()));
    std::printf("  acc_lat vs speed * yaw_rate (1-s means, %zu s): correlation %.4f, RMS difference %.3f m/s^2\n",
                x.size(), corr, rms);
    EXPECT_GT(corr, 0.98);
    EXPECT_LT(rms, 0.1);
  }
  const std::vector<Mat3> all = studies::equivariance_rotations(phonenav::test_support::kEquivarianceRandomRotations,
                                                                phonenav::test_support::kEquivarianceRotationSeed);
  ASSERT_EQ(all.size(), 32u);
  // PHONENAV_TEST_SCALE < 1 (the sanitizer job): every (32 / n)-th rotation, the identity first, as
  // test_field_equivariance.cpp's all_rotations (under ASan the 32 took 96 s)
  const int n = phonenav::test_support::scaled(static_cast<int>(all.size()), 4);
  std::vector<Mat3> rots;
  for (int i = 0; i < n; ++i) rots.push_back(all[static_cast<std::size_t>(i) * all.size() / n]);
  studies::EquivarianceOptions eo;
  eo.threads = 2;
  const studies::EquivarianceResult r = studies::run_equivariance(in.imu, in.gnss, cfg, rots, eo);
  ASSERT_EQ(r.cases.size(), rots.size());
  std::printf("  unrotated run: initialized at +%.1f s, status nav from +%.1f s, final mount (%.1f, %.1f, %.1f) deg "
              "(drive %.0f s)\n",
              r.base_init_time, r.base_mount_converged_time, rad2deg(r.base_mount.roll), rad2deg(r.base_mount.pitch),
              rad2deg(r.base_mount.yaw), in.imu.samples.back().time - t0);
  std::printf("    %3s %22s %7s %6s %8s %8s %8s %8s\n", "#", "mount' (deg)", "nav_s", "secs", "lon_rms", "lat_rms",
              "w_rms", "w_max");
  for (std::size_t k = 0; k < r.cases.size(); ++k) {
    const auto& c = r.cases[k];
    std::printf("    %3zu (%6.1f,%6.1f,%6.1f) %7.1f %6ld %8.4f %8.4f %8.4f %8.3f\n", k, rad2deg(c.mount.roll),
                rad2deg(c.mount.pitch), rad2deg(c.mount.yaw), c.mount_converged_time, c.dyn_seconds, c.acc_lon_rms,
                c.acc_lat_rms, rad2deg(c.yaw_rate_rms), rad2deg(c.yaw_rate_max));
  }
  std::printf("  worst over %zu rotations (fewest %ld common converged seconds): RMS 1-s mean difference acc_lon "
              "%.4f, acc_lat %.4f m/s^2; per-epoch yaw rate RMS %.4f deg/s (max %.3f)\n",
              r.cases.size(), r.min_dyn_seconds, r.worst_acc_lon_rms, r.worst_acc_lat_rms,
              rad2deg(r.worst_yaw_rate_rms), rad2deg(r.worst_yaw_rate_max));
  for (std::size_t k = 1; k < r.cases.size(); ++k) {  // case 0 is the identity
    const auto& c = r.cases[k];
    ASSERT_TRUE(std::isfinite(c.mount_converged_time)) << "rotation " << k << ": the mount never converged";
    ASSERT_GT(c.dyn_seconds, 60) << "rotation " << k << ": fewer than 60 s where both runs have converged mounts";
    EXPECT_LE(c.acc_lon_rms, 0.05) << "rotation " << k;
    EXPECT_LE(c.acc_lat_rms, 0.05) << "rotation " << k;
    EXPECT_LE(rad2deg(c.yaw_rate_rms), 0.3) << "rotation " << k;
  }
}

// acc_lon against the derivative of the CAN speed (compare_acc_lon_with_speed, dynamics_check.hpp; the field study
// reports the same comparison in docs/results.md).
TEST(VehicleDynamicsRealData, Comma2k19AccLonVersusCanSpeed) {
  PHONENAV_REQUIRE_DATA("comma2k19_example1/csv/can_speed.csv");
  const std::string dir = (shared_data() / "comma2k19_example1").string();
  const io::ImportResult in = io::read_comma2k19(dir);
  const io::SpeedSeries can = io::read_comma2k19_can_speed(dir);
  ASSERT_GT(can.time.size(), 4000u);
  std::vector<AccLonSample> acc;
  const RunResult res =
      run_filter(in.imu, in.gnss, default_config(), {}, [&](const NavEpoch& e) { acc.push_back(acc_lon_sample(e)); });
  const SpeedDerivativeComparison c = compare_acc_lon_with_speed(acc, can.time, can.speed);
  std::printf("  comma2k19: initialized at %.1f s, mount converged at %.1f s (segment %.1f .. %.1f s)\n",
              res.summary.init_time, res.summary.mount_converged_time, res.summary.first_imu_time,
              res.summary.last_imu_time);
  std::printf("  comma2k19 acc_lon vs d(CAN speed)/dt (1-s smoothing, CAN range %.2f .. %.2f m/s^2):\n"
              "    all initialized epochs: n=%ld s, correlation %.4f, RMS difference %.4f m/s^2, mean difference %.4f\n"
              "    status nav only:        n=%ld s, correlation %.4f, RMS difference %.4f m/s^2, mean difference %.4f\n",
              c.a_ref_min, c.a_ref_max, c.all.seconds, c.all.correlation, c.all.rms_diff, c.all.mean_diff,
              c.trusted.seconds, c.trusted.correlation, c.trusted.rms_diff, c.trusted.mean_diff);
  ASSERT_GT(c.all.seconds, 40) << "the filter initialized too late on the 60-s segment";
  EXPECT_GT(c.all.correlation, 0.95);
  EXPECT_LT(c.all.rms_diff, 0.1);
  ASSERT_GT(c.trusted.seconds, 20) << "the mount converged too late on the 60-s segment";
  EXPECT_GT(c.trusted.correlation, 0.95);
  EXPECT_LT(c.trusted.rms_diff, 0.1);
}

// The comparison itself on synthetic signals: a known acceleration profile is recovered exactly; uninitialized and
// untrusted epochs and gaps are handled as documented.
TEST(VehicleDynamicsCheck, SpeedDerivativeOnSyntheticSignals) {
  // speed v(t) = 10 + 2 sin(0.3 t) at 89 Hz; acc_lon = dv/dt at 100 Hz. The triangular mean of the derivative equals
  // the difference of the 1-s bin means of v up to the sampling of the bins (~1e-3 m/s^2 here).
  std::vector<double> tv, v;
  for (double t = 0.0; t < 60.0; t += 1.0 / 89.0) tv.push_back(t), v.push_back(10.0 + 2.0 * std::sin(0.3 * t));
  std::vector<AccLonSample> est;
  for (int i = 0; i < 6000; ++i) {
    const double t = 0.005 + i * 0.01;
    AccLonSample s;
    s.time = t;
    s.acc_lon = t < 5.0 ? kNaN : 0.6 * std::cos(0.3 * t);  // initialized at 5 s
    s.trusted = t >= 20.0;                                   // converged at 20 s
    est.push_back(s);
  }
  SpeedDerivativeComparison c = compare_acc_lon_with_speed(est, tv, v);
  // k = 1 .. 58 (t0 = ceil(0) = 0, t1 = floor(59.99) = 59); windows [k-1, k+1) need k - 1 >= 5 (initialized).
  EXPECT_EQ(c.all.seconds, 58 - 6 + 1);
  EXPECT_EQ(c.trusted.seconds, 58 - 21 + 1);
  EXPECT_GT(c.all.correlation, 0.9999);
  EXPECT_LT(c.all.rms_diff, 3e-3);
  EXPECT_NEAR(c.a_ref_max, 0.6, 0.02);
  EXPECT_NEAR(c.a_ref_min, -0.6, 0.02);
  // A 0.3 s gap in the epochs drops the (two) windows containing it.
  std::vector<AccLonSample> gap;
  for (const AccLonSample& s : est)
    if (!(s.time > 30.1 && s.time < 30.4)) gap.push_back(s);
  c = compare_acc_lon_with_speed(gap, tv, v);
  EXPECT_EQ(c.all.seconds, 58 - 6 + 1 - 2);
  // A constant offset shows as the mean difference, not in the correlation.
  for (AccLonSample& s : est) s.acc_lon += 0.1;
  c = compare_acc_lon_with_speed(est, tv, v);
  EXPECT_NEAR(c.all.mean_diff, 0.1, 2e-3);
  EXPECT_GT(c.all.correlation, 0.9999);
  const nlohmann::json j = c.to_json();
  EXPECT_EQ(j["trusted"]["seconds"].get<long>(), c.trusted.seconds);
  EXPECT_TRUE(j.contains("method"));
}
