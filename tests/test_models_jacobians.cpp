// Every measurement Jacobian against central differences of the model's own prediction through the error-state
// retraction (truth = estimate (+) dx), at random and hard states: near-vertical phone, vehicle pointing north
// and south, slow speed, pitched vehicles.
#include <gtest/gtest.h>

#include <random>

#include "phonenav/models/gnss.hpp"
#include "phonenav/models/pseudo.hpp"
#include "phonenav/models/vehicle_speed.hpp"
#include "phonenav/navigator.hpp"

using namespace phonenav;
using L = AlignedLayout;
using VecN = Eigen::Matrix<double, L::N, 1>;

namespace {

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  Quat q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return q.toRotationMatrix();
}

Nominal make_state(const Mat3& C_t_b, const Mat3& C_b_s, double speed, double lat_deg, double climb = 0.0) {
  Nominal x;
  x.nav.lat = deg2rad(lat_deg);
  x.nav.lon = deg2rad(18.0);
  x.nav.h = 40.0;
  x.nav.C_t_s = C_t_b * C_b_s;
  x.C_b_s = C_b_s;
  // Velocity along the vehicle x axis plus a small violation so the NHC residual is not zero.
  x.nav.v_ts_t = C_t_b * Vec3(speed, 0.3, -0.2 + climb);
  x.b_a = Vec3(0.05, -0.02, 0.03);
  x.b_g = Vec3(1e-3, -2e-3, 5e-4);
  return x;
}

std::vector<Nominal> test_states() {
  std::mt19937_64 rng(12345);
  std::vector<Nominal> s;
  for (int i = 0; i < 20; ++i) {
    std::uniform_real_distribution<double> u(-1, 1);
    const Mat3 C_t_b = dcm_from_euler(0.1 * u(rng), 0.1 * u(rng), kPi * u(rng));
    s.push_back(make_state(C_t_b, random_rotation(rng), 3.0 + 20.0 * std::abs(u(rng)), 60.0 * u(rng)));
  }
  // Hard states.
  const Mat3 vertical_phone = dcm_from_euler(0.3, deg2rad(89.9), 1.0);  // phone pitch ~ 90 deg
  s.push_back(make_state(dcm_from_euler(0.02, 0.01, 0.0), vertical_phone, 15.0, 45.0));    // north
  s.push_back(make_state(dcm_from_euler(-0.02, 0.03, kPi), vertical_phone, 15.0, -30.0));  // south
  s.push_back(make_state(dcm_from_euler(0.0, 0.0, kPi / 2), Rx(kPi / 2), 0.8, 10.0));      // slow
  s.push_back(make_state(dcm_from_euler(0.05, deg2rad(25), -2.0), Mat3::Identity(), 8.0, 70.0));  // steep
  s.push_back(make_state(dcm_from_euler(0.0, 0.0, 0.0), Rz(kPi) * Ry(kPi / 2), 12.0, 0.0));
  return s;
}

// Central difference of h(x (+) dx) over the columns of the given blocks (layout La).
template <class Lin, class H, class La = L>
Eigen::MatrixXd numeric(const Nominal& x, const Lin& lin, H h, double eps) {
  using V = Eigen::Matrix<double, La::N, 1>;
  const int M = Lin::kRows;
  Eigen::MatrixXd J(M, 3 * Lin::kBlocks);
  for (int b = 0; b < Lin::kBlocks; ++b)
    for (int k = 0; k < 3; ++k) {
      V dx = V::Zero();
      dx(La::index(lin.blocks[b]) + k) = eps;
      const Eigen::VectorXd hp = h(boxplus<La>(x, dx));
      dx = -dx;
      const Eigen::VectorXd hm = h(boxplus<La>(x, dx));
      J.col(3 * b + k) = (hp - hm) / (2 * eps);
    }
  return J;
}

void expect_close(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double tol, const std::string& what) {
  const double scale = std::max(1.0, B.cwiseAbs().maxCoeff());
  EXPECT_LT((A - B).cwiseAbs().maxCoeff(), tol * scale) << what << "\nanalytic\n" << A << "\nnumeric\n" << B;
}

}  // namespace

TEST(Jacobians, Nhc) {
  for (const Nominal& x : test_states()) {
    const auto lin = models::nhc(x, 0.1);
    auto h = [](const Nominal& y) { return Eigen::VectorXd(models::nhc_predict(y)); };
    expect_close(lin.H, numeric(x, lin, h, 1e-6), 1e-6, "nhc");
    EXPECT_NEAR(lin.r(0), -models::nhc_predict(x)(0), 1e-12);
  }
}

// The NHC at the rear axle with the phone a lever arm from it: every block (velocity, phone attitude, mount, gyro
// bias) and the forward lever arm's column, at the random and hard states, with a car's yaw rate and a raw gyro
// sample carrying every axis.
TEST(Jacobians, NhcLeverArm) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Nominal x : test_states()) {
    x.l_b = Vec3(2.5 * std::abs(u(rng)), 0.5 * u(rng), -0.5 * std::abs(u(rng)));
    const Vec3 w_b(0.05 * u(rng), 0.05 * u(rng), deg2rad(30.0) * u(rng));
    const Vec3 gyro = x.C_b_s.transpose() * w_b + x.b_g + Vec3(1e-3, -2e-3, 1e-3) * u(rng);
    const auto lin = models::nhc_lever(x, gyro, 0.1);
    auto h = [&](const Nominal& y) { return Eigen::VectorXd(models::nhc_lever_predict(y, gyro)); };
    expect_close(lin.H, numeric(x, lin, h, 1e-6), 1e-6, "nhc_lever");
    EXPECT_NEAR(lin.r(0), -models::nhc_lever_predict(x, gyro)(0), 1e-12);
    // d h / d l_x
    Nominal xp = x, xm = x;
    xp.l_b.x() += 1e-4;
    xm.l_b.x() -= 1e-4;
    const Eigen::Vector2d Jn = (models::nhc_lever_predict(xp, gyro) - models::nhc_lever_predict(xm, gyro)) / 2e-4;
    expect_close(models::nhc_lever_J_lx(x, gyro), Jn, 1e-8, "nhc_lever_J_lx");
  }
}

// The NHC with the rear axle's side-slip: every block at the random and hard states with a lever arm and a slip
// coefficient well above a car's (the slip term's own derivatives then matter), d h / d k, and k = 0 as nhc_lever.
TEST(Jacobians, NhcLeverArmSideSlip) {
  std::mt19937_64 rng(101);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Nominal x : test_states()) {
    x.l_b = Vec3(2.5 * std::abs(u(rng)), 0.5 * u(rng), -0.5 * std::abs(u(rng)));
    const double k = 0.05 * u(rng);  // rad per m/s^2 (a car: 0.003-0.011)
    const Vec3 w_b(0.05 * u(rng), 0.05 * u(rng), deg2rad(30.0) * u(rng));
    const Vec3 gyro = x.C_b_s.transpose() * w_b + x.b_g + Vec3(1e-3, -2e-3, 1e-3) * u(rng);
    const auto lin = models::nhc_lever_slip(x, gyro, k, 0.1);
    auto h = [&](const Nominal& y) { return Eigen::VectorXd(models::nhc_lever_slip_predict(y, gyro, k)); };
    expect_close(lin.H, numeric(x, lin, h, 1e-6), 1e-6, "nhc_lever_slip");
    EXPECT_NEAR(lin.r(0), -models::nhc_lever_slip_predict(x, gyro, k)(0), 1e-12);
    const Eigen::Vector2d Jn =
        (models::nhc_lever_slip_predict(x, gyro, k + 1e-4) - models::nhc_lever_slip_predict(x, gyro, k - 1e-4)) / 2e-4;
    expect_close(models::nhc_slip_J_k(x, gyro), Jn, 1e-7, "nhc_slip_J_k");
    const auto z = models::nhc_lever_slip(x, gyro, 0.0, 0.1);
    const auto l = models::nhc_lever(x, gyro, 0.1);
    EXPECT_EQ(z.r, l.r);
    EXPECT_EQ(Eigen::MatrixXd(z.H), Eigen::MatrixXd(l.H));
  }
}

// The NHC with the rear-axle block as error states (the lever-arm filter): every block, the axle's (l_x, l_z, k)
// included, through the 21-state retraction, at the random and hard states with roll and pitch rates (the l_z
// column's w_x and its slip cross term) and a slip well above a car's; its first four blocks are nhc_lever_slip's.
TEST(Jacobians, NhcAxleBlock) {
  std::mt19937_64 rng(103);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Nominal x : test_states()) {
    x.l_b = Vec3(2.5 * std::abs(u(rng)), 0.5 * u(rng), -0.5 * std::abs(u(rng)));
    x.slip_k = 0.05 * u(rng);
    const Vec3 w_b(0.2 * u(rng), 0.2 * u(rng), deg2rad(30.0) * u(rng));
    const Vec3 gyro = x.C_b_s.transpose() * w_b + x.b_g + Vec3(1e-3, -2e-3, 1e-3) * u(rng);
    const auto lin = models::nhc_axle(x, gyro, 0.1);
    auto h = [&](const Nominal& y) { return Eigen::VectorXd(models::nhc_axle_predict(y, gyro)); };
    expect_close(lin.H, numeric<decltype(lin), decltype(h), LeverLayout>(x, lin, h, 1e-6), 1e-6, "nhc_axle");
    EXPECT_NEAR(lin.r(0), -models::nhc_axle_predict(x, gyro)(0), 1e-12);
    const auto s = models::nhc_lever_slip(x, gyro, x.slip_k, 0.1);
    expect_close(lin.H.leftCols<12>(), s.H, 1e-12, "nhc_axle vs nhc_lever_slip");
    EXPECT_NEAR((lin.r - s.r).norm(), 0.0, 1e-12);
    EXPECT_GT(lin.H.col(13).cwiseAbs().maxCoeff(), 0.0);
  }
}

// The slip's size and sign: 4 deg/g (k = 0.0071 rad per m/s^2) at 10 m/s in a 20 deg/s right turn (a_lat 3.5 m/s^2)
// is a 1.4 deg slip angle, the axle sliding left at 0.25 m/s; the model with that k sees no violation.
TEST(Models, NhcSideSlipMagnitudeAndSign) {
  Nominal x = make_state(Mat3::Identity(), Mat3::Identity(), 10.0, 45.0);
  x.b_g.setZero();
  const double k = deg2rad(4.0) / 9.80665, w = deg2rad(20.0);
  x.nav.v_ts_t = Vec3(10.0, -k * 100.0 * w, 0.0);  // the axle's velocity: forward, sliding left
  const Vec3 gyro(0.0, 0.0, w);
  EXPECT_NEAR(models::nhc_lever(x, gyro, 0.05).r(0), 0.2487, 1e-3);  // without the slip: 0.25 m/s to explain
  EXPECT_NEAR(models::nhc_lever_slip(x, gyro, k, 0.05).r(0), 0.0, 1e-3);
}

// The size of the effect the model exists for: 1.5 m ahead of the axle in a 20 deg/s right turn the phone moves
// 0.52 m/s to the right while the axle moves straight ahead; zero lever arm is the plain NHC.
TEST(Models, NhcLeverArmMagnitudeAndZero) {
  Nominal x = make_state(Mat3::Identity(), Mat3::Identity(), 10.0, 45.0);
  x.b_g.setZero();
  x.nav.v_ts_t = Vec3(10.0, deg2rad(20.0) * 1.5, 0.0);  // the phone's velocity: axle + omega x l
  x.l_b = Vec3(1.5, 0.0, 0.0);
  const Vec3 gyro(0.0, 0.0, deg2rad(20.0));
  const auto m = models::nhc_lever(x, gyro, 0.05);
  EXPECT_NEAR(m.r(0), 0.0, 1e-3);  // Earth and transport rates only (~1e-4 m/s)
  EXPECT_NEAR(models::nhc(x, 0.05).r(0), -0.5236, 1e-3);  // the plain NHC sees 0.52 m/s sideways
  x.l_b.setZero();
  const auto z = models::nhc_lever(x, gyro, 0.05);
  const auto p = models::nhc(x, 0.05);
  EXPECT_EQ(z.r, p.r);
  EXPECT_EQ(Eigen::MatrixXd(z.H.leftCols<9>()), Eigen::MatrixXd(p.H));
  EXPECT_TRUE(z.H.rightCols<3>().isZero(0.0));
}

// The wheel speed at the rear axle, the phone a lever arm from it: every block, at the random and hard states,
// driving forward and reversing (the measured speed is unsigned), with a turn rate on every axis.
TEST(Jacobians, VehicleSpeed) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int n = 0;
  for (Nominal x : test_states()) {
    for (const double dir : {1.0, -1.0}) {
      x.nav.v_ts_t *= dir;
      x.l_b = Vec3(2.5 * u(rng), 0.8 * u(rng), -0.5 * std::abs(u(rng)));
      const Vec3 w_b(0.05 * u(rng), 0.05 * u(rng), deg2rad(30.0) * u(rng));
      const Vec3 gyro = x.C_b_s.transpose() * w_b + x.b_g + Vec3(1e-3, -2e-3, 1e-3) * u(rng);
      const double y = 10.0 * std::abs(u(rng));
      const auto lin = models::vehicle_speed(x, gyro, y, 0.1, 0.01);
      ASSERT_TRUE(lin.valid);
      auto h = [&](const Nominal& z) { return Eigen::VectorXd::Constant(1, models::vehicle_speed_predict(z, gyro)); };
      expect_close(lin.H, numeric(x, lin, h, 1e-6), 1e-6, "vehicle_speed");
      EXPECT_NEAR(lin.r(0), y - models::vehicle_speed_predict(x, gyro), 1e-12);
      EXPECT_NEAR(lin.R(0, 0), 0.01 + 1e-4 * y * y, 1e-12);
      ++n;
    }
  }
  EXPECT_EQ(n, 50);
}

// What the model exists for, in numbers: the phone 1.5 m ahead of and 0.5 m right of the axle centre in a 20 deg/s
// right turn (on the inside) moves 0.5 * 0.349 = 0.175 m/s slower forward than the axle, which the wheels measure; the forward lever arm
// does not enter; reversing at 3 m/s reads +3 m/s; a car at rest cannot be linearized.
TEST(Models, VehicleSpeedAtTheRearAxle) {
  Nominal x = make_state(Mat3::Identity(), Mat3::Identity(), 10.0, 45.0);
  x.b_g.setZero();
  const double w = deg2rad(20.0);
  x.l_b = Vec3(1.5, 0.5, 0.0);
  x.nav.v_ts_t = Vec3(10.0 - w * 0.5, w * 1.5, 0.0);  // the phone's velocity: axle (10, 0, 0) + omega x l
  const Vec3 gyro(0.0, 0.0, w);
  EXPECT_NEAR(models::vehicle_speed_predict(x, gyro), 10.0, 2e-3);  // Earth and transport rates only
  const auto m = models::vehicle_speed(x, gyro, 10.0, 0.1, 0.0);
  EXPECT_NEAR(m.r(0), 0.0, 2e-3);
  x.l_b.x() = -3.0;
  EXPECT_NEAR(models::vehicle_speed_predict(x, gyro), 10.0, 2e-3);
  x.l_b.setZero();
  EXPECT_NEAR(models::vehicle_speed_predict(x, gyro), 10.0 - w * 0.5, 2e-3);
  x.nav.v_ts_t = Vec3(-3.0, 0.0, 0.0);
  EXPECT_NEAR(models::vehicle_speed_predict(x, Vec3::Zero()), 3.0, 1e-3);
  EXPECT_NEAR(models::vehicle_speed(x, Vec3::Zero(), 3.0, 0.1, 0.0).r(0), 0.0, 1e-3);
  x.nav.v_ts_t.setZero();
  EXPECT_FALSE(models::vehicle_speed(x, Vec3::Zero(), 0.0, 0.1, 0.0).valid);
}

TEST(Jacobians, ZeroRoll) {
  for (const Nominal& x : test_states()) {
    const auto lin = models::zero_roll(x, 0.05);
    ASSERT_TRUE(lin.valid);
    auto h = [](const Nominal& y) { return Eigen::VectorXd::Constant(1, models::vehicle_roll(y)); };
    expect_close(lin.H, numeric(x, lin, h, 1e-6), 1e-6, "zero_roll");
  }
}

TEST(Jacobians, ZeroRollDiffersFromPaperAwayFromLevel) {
  // The paper's eq. 29 takes d roll = first component of dpsi_tb; that holds only at zero pitch and yaw.
  const Nominal x = make_state(dcm_from_euler(0.0, deg2rad(20), deg2rad(90)), Mat3::Identity(), 10, 45);
  const auto lin = models::zero_roll(x, 0.05);
  EXPECT_GT(std::abs(lin.H(0, 0) - 1.0), 0.5);  // at yaw 90 deg roll responds to the east tilt, not the north one
}

TEST(Jacobians, GnssPosition) {
  for (const Nominal& x : test_states()) {
    const auto lin = models::gnss_position(x, x.nav.lat + 1e-6, x.nav.lon - 2e-6, x.nav.h + 3.0, 2.0, 3.0);
    auto h = [&](const Nominal& y) { return Eigen::VectorXd(models::gnss_position_predict_ned(y, x)); };
    expect_close(lin.H, numeric(x, lin, h, 1e-3), 1e-6, "gnss_position");
  }
}

TEST(Jacobians, GnssSpeedCourse) {
  for (const Nominal& x : test_states()) {
    const auto ls = models::gnss_speed(x, 10.0, 0.3);
    auto hs = [](const Nominal& y) { return Eigen::VectorXd::Constant(1, models::gnss_speed_predict(y)); };
    expect_close(ls.H, numeric(x, ls, hs, 1e-6), 1e-6, "speed");
    const auto lc = models::gnss_course(x, 0.5, 10.0, 0.3, kNaN, 0.5);
    if (!lc.valid) continue;
    auto hc = [](const Nominal& y) { return Eigen::VectorXd::Constant(1, models::gnss_course_predict(y)); };
    expect_close(lc.H, numeric(x, lc, hc, 1e-6), 1e-6, "course");
  }
}

TEST(Models, CourseWrapsAndNoise) {
  Nominal x = make_state(Rz(deg2rad(179.0)), Mat3::Identity(), 10.0, 0.0);
  x.nav.v_ts_t = Rz(deg2rad(179.0)) * Vec3(10, 0, 0);
  const auto lc = models::gnss_course(x, deg2rad(-179.0), 10.0, 0.5, kNaN, 1.0);
  ASSERT_TRUE(lc.valid);
  EXPECT_NEAR(lc.r(0), deg2rad(2.0), 1e-9);                 // across +-180, not -358 deg
  EXPECT_NEAR(lc.R(0, 0), (0.5 / 10.0) * (0.5 / 10.0), 1e-12);  // eq. 6: sigma_v^2 / v^2
  EXPECT_FALSE(models::gnss_course(x, 0.0, 0.5, 0.5, kNaN, 1.0).valid);  // below the speed threshold
}

TEST(Jacobians, EulerLeftPerturbation) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 200; ++i) {
    Mat3 C = random_rotation(rng);
    if (std::abs(euler_from_dcm(C).pitch) > deg2rad(85)) continue;
    const Mat3 J = J_euler_psi_left(C);
    Mat3 Jn;
    for (int k = 0; k < 3; ++k) {
      Vec3 d = Vec3::Zero();
      d(k) = 1e-6;
      const Euler a = euler_from_dcm(Exp(d) * C), b = euler_from_dcm(Exp(-d) * C);
      Jn.col(k) << wrap_pi(a.roll - b.roll) / 2e-6, (a.pitch - b.pitch) / 2e-6, wrap_pi(a.yaw - b.yaw) / 2e-6;
    }
    expect_close(J, Jn, 1e-5, "J_euler_psi_left");
  }
}

TEST(Jacobians, ZeroRotationAndVelocity) {
  for (const Nominal& x : test_states()) {
    const Vec3 w_raw(0.01, -0.02, 0.005);
    const auto lz = models::zero_rotation(x, w_raw, 1e-3);
    auto hz = [&](const Nominal& y) {
      return Eigen::VectorXd(w_raw - y.b_g - y.nav.C_t_s.transpose() * earth::omega_ie_t(y.nav.lat));
    };
    // r = 0 - h(x^), H = dh/ddx over dbg only (the Earth-rate term's attitude dependence is ~1e-4 and ignored)
    Eigen::MatrixXd Jn = numeric(x, lz, hz, 1e-6);
    expect_close(lz.H, Jn, 1e-6, "zero_rotation");
    const auto lv = models::zero_velocity(x, 0.01);
    auto hv = [](const Nominal& y) { return Eigen::VectorXd(y.nav.v_ts_t); };
    expect_close(lv.H, numeric(x, lv, hv, 1e-6), 1e-7, "zero_velocity");
  }
}
