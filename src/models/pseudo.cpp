// Pseudo-observations; equations in include/phonenav/models/pseudo.hpp.
#include "phonenav/models/pseudo.hpp"

#include <cmath>

namespace phonenav::models {

Eigen::Vector2d nhc_predict(const Nominal& x) {
  const Vec3 v_b = x.C_b_s * (x.nav.C_t_s.transpose() * x.nav.v_ts_t);
  return v_b.tail<2>();
}

Linearization<2, 3> nhc(const Nominal& x, double sigma_mps) {
  Linearization<2, 3> m;
  m.blocks = {Block::Vel, Block::PsiTs, Block::PsiSb};
  const Mat3 C_s_t = x.nav.C_t_s.transpose();
  const Vec3 v_s = C_s_t * x.nav.v_ts_t;
  const Vec3 v_b = x.C_b_s * v_s;
  const Mat3 C_b_t = x.C_b_s * C_s_t;
  Eigen::Matrix<double, 3, 9> J;
  J.block<3, 3>(0, 0) = C_b_t;
  J.block<3, 3>(0, 3) = C_b_t * skew(x.nav.v_ts_t);
  J.block<3, 3>(0, 6) = x.C_b_s * skew(v_s);
  m.H = J.bottomRows<2>();
  m.r = -v_b.tail<2>();
  m.R = Eigen::Matrix2d::Identity() * (sigma_mps * sigma_mps);
  return m;
}

namespace {
// omega_tb_b and omega^_s = w~ - b^_g - C_s_t omega_it_t (the phone's rate w.r.t. t).
Vec3 omega_ts_s(const Nominal& x, const Vec3& gyro_raw_s, Vec3& w_it_t) {
  const earth::Radii R = earth::radii(x.nav.lat);
  w_it_t = earth::omega_ie_t(x.nav.lat) + earth::omega_et_t(x.nav.lat, x.nav.h, x.nav.v_ts_t, R);
  return gyro_raw_s - x.b_g - x.nav.C_t_s.transpose() * w_it_t;
}

// The rates and velocities the NHC at the reference point is made of (header), formed once per model. (The
// predictions, nhc_lever_J_lx and nhc_slip_J_k keep their own lines: the default filter's consider noise reads the
// last two, and forming them from this struct moved its outputs' last bits.)
struct AxleKinematics {
  Mat3 C_s_t;
  Vec3 w_it, w_s, w_b;  // omega_it_t; omega^_s; omega_tb_b = C_b_s omega^_s
  Vec3 v_s, v_b;        // C_s_t v_ts_t; v_tp_b = C_b_s v_s - omega_tb_b x l_b
};
AxleKinematics axle_kinematics(const Nominal& x, const Vec3& gyro_raw_s) {
  AxleKinematics k;
  k.w_s = omega_ts_s(x, gyro_raw_s, k.w_it);
  k.w_b = x.C_b_s * k.w_s;
  k.C_s_t = x.nav.C_t_s.transpose();
  k.v_s = k.C_s_t * x.nav.v_ts_t;
  k.v_b = x.C_b_s * k.v_s - k.w_b.cross(x.l_b);
  return k;
}

// The 3x12 Jacobian of v_tp_b over (dv, dpsi_ts, dpsi_sb, dbg) (header), from the velocity in s and the products
// C_b_t [w_it]x and C_b_s [w_s]x (the rows of d omega_tb_b, which the slip term reuses).
void reference_velocity_J(const Nominal& x, const Mat3& C_b_t, const Vec3& v_s, const Mat3& Cw_it, const Mat3& Cw_s,
                          Eigen::Matrix<double, 3, 12>& J) {
  const Mat3 Lx = skew(x.l_b);
  J.block<3, 3>(0, 0) = C_b_t;
  J.block<3, 3>(0, 3) = C_b_t * skew(x.nav.v_ts_t) - Lx * Cw_it;
  J.block<3, 3>(0, 6) = x.C_b_s * skew(v_s) + Lx * Cw_s;
  J.block<3, 3>(0, 9) = -Lx * x.C_b_s;
}

// nhc_lever_slip at the slip k from the kinematics kk (also nhc_axle's first four blocks).
Linearization<2, 4> lever_slip(const Nominal& x, const AxleKinematics& kk, double k, double sigma_mps) {
  Linearization<2, 4> m;
  m.blocks = {Block::Vel, Block::PsiTs, Block::PsiSb, Block::Bg};
  const Mat3 C_b_t = x.C_b_s * kk.C_s_t;
  const Mat3 Cw_it = C_b_t * skew(kk.w_it), Cw_s = x.C_b_s * skew(kk.w_s);
  Eigen::Matrix<double, 3, 12> J;
  reference_velocity_J(x, C_b_t, kk.v_s, Cw_it, Cw_s, J);
  // d omega_tb_b = -C^_b_t [omega_it]x dpsi_ts + C^_b_s [omega^_s]x dpsi_sb - C^_b_s dbg (header); its z row.
  Eigen::Matrix<double, 1, 12> dwz = Eigen::Matrix<double, 1, 12>::Zero();
  dwz.segment<3>(3) = -Cw_it.row(2);
  dwz.segment<3>(6) = Cw_s.row(2);
  dwz.segment<3>(9) = -x.C_b_s.row(2);
  const double vx = kk.v_b.x(), wz = kk.w_b.z();
  m.H = J.bottomRows<2>();
  m.H.row(0) += k * (2.0 * vx * wz * J.row(0) + vx * vx * dwz);
  m.r = -Eigen::Vector2d(kk.v_b.y() + k * vx * vx * wz, kk.v_b.z());
  m.R = Eigen::Matrix2d::Identity() * (sigma_mps * sigma_mps);
  return m;
}
}  // namespace

Eigen::Vector2d nhc_lever_predict(const Nominal& x, const Vec3& gyro_raw_s) {
  Vec3 w_it;
  const Vec3 w_b = x.C_b_s * omega_ts_s(x, gyro_raw_s, w_it);
  const Vec3 v_b = x.C_b_s * (x.nav.C_t_s.transpose() * x.nav.v_ts_t) - w_b.cross(x.l_b);
  return v_b.tail<2>();
}

Eigen::Vector2d nhc_lever_J_lx(const Nominal& x, const Vec3& gyro_raw_s) {
  Vec3 w_it;
  const Vec3 w_b = x.C_b_s * omega_ts_s(x, gyro_raw_s, w_it);
  return {-w_b.z(), w_b.y()};  // rows y, z of -[omega]x e_x = -(0, omega_z, -omega_y)
}

Vec3 reference_velocity_b(const Nominal& x, const Vec3& gyro_raw_s, Eigen::Matrix<double, 3, 12>* J) {
  const AxleKinematics kk = axle_kinematics(x, gyro_raw_s);
  if (J) {
    const Mat3 C_b_t = x.C_b_s * kk.C_s_t;
    reference_velocity_J(x, C_b_t, kk.v_s, C_b_t * skew(kk.w_it), x.C_b_s * skew(kk.w_s), *J);
  }
  return kk.v_b;
}

Linearization<2, 4> nhc_lever(const Nominal& x, const Vec3& gyro_raw_s, double sigma_mps) {
  Linearization<2, 4> m;
  m.blocks = {Block::Vel, Block::PsiTs, Block::PsiSb, Block::Bg};
  Eigen::Matrix<double, 3, 12> J;
  const Vec3 v_b = reference_velocity_b(x, gyro_raw_s, &J);
  m.H = J.bottomRows<2>();
  m.r = -v_b.tail<2>();
  m.R = Eigen::Matrix2d::Identity() * (sigma_mps * sigma_mps);
  return m;
}

Eigen::Vector2d nhc_lever_slip_predict(const Nominal& x, const Vec3& gyro_raw_s, double k) {
  Vec3 w_it;
  const Vec3 w_b = x.C_b_s * omega_ts_s(x, gyro_raw_s, w_it);
  const Vec3 v_b = x.C_b_s * (x.nav.C_t_s.transpose() * x.nav.v_ts_t) - w_b.cross(x.l_b);
  return {v_b.y() + k * v_b.x() * v_b.x() * w_b.z(), v_b.z()};
}

Eigen::Vector2d nhc_slip_J_k(const Nominal& x, const Vec3& gyro_raw_s) {
  Vec3 w_it;
  const Vec3 w_b = x.C_b_s * omega_ts_s(x, gyro_raw_s, w_it);
  const Vec3 v_b = x.C_b_s * (x.nav.C_t_s.transpose() * x.nav.v_ts_t) - w_b.cross(x.l_b);
  return {v_b.x() * v_b.x() * w_b.z(), 0.0};
}

Linearization<2, 4> nhc_lever_slip(const Nominal& x, const Vec3& gyro_raw_s, double k, double sigma_mps) {
  return lever_slip(x, axle_kinematics(x, gyro_raw_s), k, sigma_mps);
}

Eigen::Vector2d nhc_axle_predict(const Nominal& x, const Vec3& gyro_raw_s) {
  return nhc_lever_slip_predict(x, gyro_raw_s, x.slip_k);
}

Linearization<2, 5> nhc_axle(const Nominal& x, const Vec3& gyro_raw_s, double sigma_mps) {
  // nhc_lever_slip at k = x.slip_k and the rear-axle block's columns, from one set of rates (this runs at the
  // pseudo-observation rate on every filter of the lever-arm layout).
  const AxleKinematics kk = axle_kinematics(x, gyro_raw_s);
  const Linearization<2, 4> a = lever_slip(x, kk, x.slip_k, sigma_mps);
  Linearization<2, 5> m;
  m.blocks = {Block::Vel, Block::PsiTs, Block::PsiSb, Block::Bg, Block::Axle};
  m.H.leftCols<12>() = a.H;
  m.r = a.r;
  m.R = a.R;
  const double k = x.slip_k, vx = kk.v_b.x(), wz = kk.w_b.z();
  // d v_tp_b / d l_b = -[omega_tb_b]x: its x column (0, -w_z, w_y), its z column (-w_y, w_x, 0); the slip term
  // k v_x^2 w_z of row y adds 2 k v_x w_z d v_x.
  m.H.col(12) << -wz, kk.w_b.y();
  m.H.col(13) << kk.w_b.x() - 2.0 * k * vx * wz * kk.w_b.y(), 0.0;
  m.H.col(14) << vx * vx * wz, 0.0;
  return m;
}

double vehicle_roll(const Nominal& x) {
  const Mat3 C = x.C_t_b();
  return std::atan2(C(2, 1), C(2, 2));
}

Eigen::Matrix<double, 1, 3> J_roll_psitb(const Mat3& C) {
  // d c3^T = [-d2, d1, 0] C  =>  d c32 = -d2 C01 + d1 C11,  d c33 = -d2 C02 + d1 C12
  const double c32 = C(2, 1), c33 = C(2, 2);
  const double n = c32 * c32 + c33 * c33;
  Eigen::Matrix<double, 1, 3> J;
  J << (c33 * C(1, 1) - c32 * C(1, 2)) / n, (-c33 * C(0, 1) + c32 * C(0, 2)) / n, 0.0;
  return J;
}

Linearization<1, 2> zero_roll(const Nominal& x, double sigma_rad) {
  Linearization<1, 2> m;
  m.blocks = {Block::PsiTs, Block::PsiSb};
  const Mat3 C = x.C_t_b();
  const double n = C(2, 1) * C(2, 1) + C(2, 2) * C(2, 2);
  if (n < 1e-6) {  // vehicle pitch at +-90 deg: roll undefined
    m.valid = false;
    return m;
  }
  const Eigen::Matrix<double, 1, 3> J = J_roll_psitb(C);
  m.H.block<1, 3>(0, 0) = J;
  m.H.block<1, 3>(0, 3) = J * x.nav.C_t_s;  // dpsi_tb = dpsi_ts + C_t_s dpsi_sb
  m.r(0) = -std::atan2(C(2, 1), C(2, 2));
  m.R(0, 0) = sigma_rad * sigma_rad;
  return m;
}

Linearization<3, 1> zero_velocity(const Nominal& x, double sigma_mps) {
  Linearization<3, 1> m;
  m.blocks = {Block::Vel};
  m.r = -x.nav.v_ts_t;
  m.H.setIdentity();
  m.R = Mat3::Identity() * (sigma_mps * sigma_mps);
  return m;
}

Linearization<3, 1> zero_rotation(const Nominal& x, const Vec3& gyro_raw_s, double sigma_rad_s) {
  Linearization<3, 1> m;
  m.blocks = {Block::Bg};
  const Vec3 w_ie_s = x.nav.C_t_s.transpose() * earth::omega_ie_t(x.nav.lat);
  // y = 0 = w~ - b_g - w_ie_s - n  with b_g = b^_g + dbg:  h(dx) = w~ - b^_g - dbg - w_ie_s
  m.r = -(gyro_raw_s - x.b_g - w_ie_s);
  m.H = -Mat3::Identity();
  m.R = Mat3::Identity() * (sigma_rad_s * sigma_rad_s);
  return m;
}

}  // namespace phonenav::models
