// Vehicle-frame acceleration, yaw rate, grade and bank from the aligned filter's state, with their SDs from the
// filter covariance (first-order propagation through the error-state retraction) plus the white sensor noise.
// Equations: docs/vehicle_dynamics.md.
#include "phonenav/vehicle_dynamics.hpp"

#include <cmath>

#include "phonenav/earth.hpp"

namespace phonenav {

namespace {

struct Terms {
  Mat3 C_b_s, C_b_t;
  Vec3 g_eff_t;   // g_t - (2 w_ie + w_et) x v_t
  Vec3 w_it_t;    // w_ie + w_et
  Vec3 u_s;       // kinematic acceleration in s: f^ + C_s_t g_eff_t
  Vec3 w_ts_s;    // w^ - C_s_t w_it_t
  Mat3 C_t_b;
  Vec3 l_b;       // the phone's lever arm from the reference point (b frame)
};

Terms terms(const Nominal& x, const ImuSample& imu) {
  Terms T;
  const NavState& n = x.nav;
  T.C_b_s = x.C_b_s;
  const Mat3 C_s_t = n.C_t_s.transpose();
  T.C_b_t = x.C_b_s * C_s_t;
  T.C_t_b = T.C_b_t.transpose();
  const earth::Radii R = earth::radii(n.lat);
  const Vec3 w_ie = earth::omega_ie_t(n.lat);
  const Vec3 w_et = earth::omega_et_t(n.lat, n.h, n.v_ts_t, R);
  T.g_eff_t = earth::gravity_t(n.lat, n.h) - (2.0 * w_ie + w_et).cross(n.v_ts_t);
  T.w_it_t = w_ie + w_et;
  T.u_s = (imu.f_is_s - x.b_a) + C_s_t * T.g_eff_t;
  T.w_ts_s = (imu.omega_is_s - x.b_g) - C_s_t * T.w_it_t;
  T.l_b = x.l_b;
  return T;
}

// Rows roll (0) and pitch (1) of the ZYX Euler angles' Jacobian w.r.t. a left small rotation of C
// (C' = (I + [d]x) C). Same as J_euler_psi_left in navigator.cpp; kept here so this module stands alone.
Eigen::Matrix<double, 2, 3> J_roll_pitch_left(const Mat3& C) {
  Eigen::Matrix<double, 2, 3> J = Eigen::Matrix<double, 2, 3>::Zero();
  // roll = atan2(c32, c33), pitch = -asin(c31); row 3 of dC = [-d2, d1, 0] C.
  const double c32 = C(2, 1), c33 = C(2, 2);
  const double nr = c32 * c32 + c33 * c33;
  if (nr < 1e-12) return J;  // gimbal lock: roll undefined
  J(0, 0) = (c33 * C(1, 1) - c32 * C(1, 2)) / nr;
  J(0, 1) = (-c33 * C(0, 1) + c32 * C(0, 2)) / nr;
  const double cp = std::sqrt(nr);
  J(1, 0) = -C(1, 0) / cp;
  J(1, 1) = C(0, 0) / cp;
  return J;
}

DynamicsVec values(const Terms& T) {
  DynamicsVec y;
  // a_b = C_b_s (f^ + C_s_t g_eff) at the phone; at the reference point less the centripetal term of the lever arm,
  // omega x (omega x l_b) (the angular-acceleration term is not removed: docs/conventions.md, "Lever arm").
  const Vec3 w_b = T.C_b_s * T.w_ts_s;          // omega_tb_b = C_b_s (w^ - C_s_t w_it)
  y.head<3>() = T.C_b_s * T.u_s - w_b.cross(w_b.cross(T.l_b));
  y(3) = w_b.z();
  const Euler e = euler_from_dcm(T.C_t_b);
  y(4) = e.pitch;
  y(5) = e.roll;
  return y;
}

DynamicsJacobian jacobian(const Terms& T, const Mat3& C_t_s) {
  DynamicsJacobian J = DynamicsJacobian::Zero();
  // Perturbations (first order): C_s_t = C^_s_t (I - [dpsi_ts]x), C_b_s = C^_b_s (I - [dpsi_sb]x),
  // b_a = b^_a + dba, b_g = b^_g + dbg.
  //   a_b   = a^_b + C_b_t [g_eff]x dpsi_ts + C_b_s [u_s]x dpsi_sb - C_b_s dba
  //   w_tb  = w^_tb - C_b_t [w_it]x dpsi_ts + C_b_s [w_ts_s]x dpsi_sb - C_b_s dbg
  J.block<3, 3>(0, 0) = T.C_b_t * skew(T.g_eff_t);
  J.block<3, 3>(0, 3) = T.C_b_s * skew(T.u_s);
  J.block<3, 3>(0, 6) = -T.C_b_s;
  const Mat3 Jw_ts = -T.C_b_t * skew(T.w_it_t);
  const Mat3 Jw_sb = T.C_b_s * skew(T.w_ts_s);
  J.block<1, 3>(3, 0) = Jw_ts.row(2);
  J.block<1, 3>(3, 3) = Jw_sb.row(2);
  J.block<1, 3>(3, 9) = -T.C_b_s.row(2);
  // The lever arm's centripetal term c = w x (w x l) moves with the rate: dc = -([w x l]x + [w]x [l]x) dw, and
  // a_b = ... - c, so the acceleration rows gain ([w x l]x + [w]x [l]x) dw (dw from the three blocks above).
  if (!T.l_b.isZero()) {
    const Vec3 w_b = T.C_b_s * T.w_ts_s;
    const Mat3 Dc = skew(w_b.cross(T.l_b)) + skew(w_b) * skew(T.l_b);
    J.block<3, 3>(0, 0) += Dc * Jw_ts;
    J.block<3, 3>(0, 3) += Dc * Jw_sb;
    J.block<3, 3>(0, 9) -= Dc * T.C_b_s;
  }
  // C_t_b = Exp(dpsi_ts) Exp(C^_t_s dpsi_sb) C^_t_b: left perturbation dpsi_tb = dpsi_ts + C^_t_s dpsi_sb.
  const Eigen::Matrix<double, 2, 3> Je = J_roll_pitch_left(T.C_t_b);
  J.block<1, 3>(4, 0) = Je.row(1);  // grade = pitch
  J.block<1, 3>(4, 3) = Je.row(1) * C_t_s;
  J.block<1, 3>(5, 0) = Je.row(0);  // bank = roll
  J.block<1, 3>(5, 3) = Je.row(0) * C_t_s;
  return J;
}

}  // namespace

DynamicsNoise dynamics_noise(double acc_vrw, double gyro_arw, double imu_dt) {
  DynamicsNoise n;
  if (!(imu_dt > 0.0) || !std::isfinite(imu_dt)) return n;
  n.acc_sd = acc_vrw / std::sqrt(imu_dt);
  n.gyro_sd = gyro_arw / std::sqrt(imu_dt);
  return n;
}

DynamicsVec dynamics_values(const Nominal& x, const ImuSample& imu) { return values(terms(x, imu)); }

DynamicsJacobian dynamics_jacobian(const Nominal& x, const ImuSample& imu) {
  return jacobian(terms(x, imu), x.nav.C_t_s);
}

DynamicsLeverJacobian dynamics_lever_jacobian(const Nominal& x, const ImuSample& imu) {
  const Terms T = terms(x, imu);
  const Vec3 w_b = T.C_b_s * T.w_ts_s;
  DynamicsLeverJacobian J = DynamicsLeverJacobian::Zero();
  J.topRows<3>() = -skew(w_b) * skew(w_b);  // a_b = ... - [w]x [w]x l
  return J;
}

namespace {
/// Values and SDs from the values y, the Jacobian J over the covariance P's blocks and the sample's white noise.
template <int K>
VehicleDynamics finish(const DynamicsVec& y, const Eigen::Matrix<double, 6, K>& J,
                       const Eigen::Matrix<double, K, K>& P, const DynamicsNoise& noise) {
  VehicleDynamics d;
  // Only the variances are reported: diag(J P J^T), row by row (a coefficient-based product; Eigen's blocked GEMM
  // costs more than the whole rest of the function at this size).
  const Eigen::Matrix<double, 6, K> JP = J.lazyProduct(P);
  Eigen::Matrix<double, 6, 1> S = JP.cwiseProduct(J).rowwise().sum();
  // White sensor noise of this sample: acc noise enters as -C_b_s n_a (isotropic: C_b_s s^2 I C_s_b = s^2 I),
  // gyro noise as -(C_b_s n_g).z.
  const double sa2 = noise.acc_sd * noise.acc_sd, sg2 = noise.gyro_sd * noise.gyro_sd;
  for (int i = 0; i < 3; ++i) S(i) += sa2;
  S(3) += sg2;
  auto sd = [&](int i) { return std::sqrt(std::max(0.0, S(i))); };
  d.acc_lon = y(0);
  d.acc_lat = y(1);
  d.acc_vert = y(2);
  d.yaw_rate = y(3);
  d.grade = y(4);
  d.bank = y(5);
  d.acc_lon_sd = sd(0);
  d.acc_lat_sd = sd(1);
  d.acc_vert_sd = sd(2);
  d.yaw_rate_sd = sd(3);
  d.grade_sd = sd(4);
  d.bank_sd = sd(5);
  d.valid = y.allFinite() && S.allFinite();
  return d;
}
}  // namespace

VehicleDynamics vehicle_dynamics(const Nominal& x, const DynamicsCov& P, const ImuSample& imu,
                                 const DynamicsNoise& noise) {
  const Terms T = terms(x, imu);
  return finish<12>(values(T), jacobian(T, x.nav.C_t_s), P, noise);
}

VehicleDynamics vehicle_dynamics(const Nominal& x, const DynamicsCovLever& P, const ImuSample& imu,
                                 const DynamicsNoise& noise) {
  const Terms T = terms(x, imu);
  Eigen::Matrix<double, 6, 15> J;
  J.leftCols<12>() = jacobian(T, x.nav.C_t_s);
  J.rightCols<3>() = dynamics_lever_jacobian(x, imu);
  return finish<15>(values(T), J, P, noise);
}

}  // namespace phonenav
