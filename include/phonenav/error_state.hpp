// The error state, defined once (docs/conventions.md, "The error state"): truth = estimate (+) dx,
// every block truth minus estimate. The paper's eq. 11 with the opposite sign.
//
//   dr       NED metres      lat = lat^ + dr_n/(R_N+h), lon = lon^ + dr_e/((R_E+h)cos lat), h = h^ - dr_d
//   dv       m/s NED         v_ts_t = v^_ts_t + dv
//   dpsi_ts  rad, t frame    C_t_s = Exp(dpsi_ts) C^_t_s
//   dpsi_sb  rad, s frame    C_s_b = Exp(dpsi_sb) C^_s_b   <=>  C_b_s = C^_b_s Exp(-dpsi_sb)   (aligned filter only)
//   dba      m/s^2, s frame  b_a = b^_a + dba
//   dbg      rad/s, s frame  b_g = b^_g + dbg
//   dax      (m, m, rad per m/s^2)  l_b.x = l^_b.x + dax_0, l_b.z = l^_b.z + dax_1, k = k^ + dax_2
//            (the rear-axle block: the phone's forward and vertical offset from the NHC point and the axle's
//            side-slip coefficient; lever-arm filter only)
#pragma once

#include <Eigen/Core>

#include "phonenav/earth.hpp"
#include "phonenav/mechanization.hpp"
#include "phonenav/so3.hpp"

namespace phonenav {

/// Named error-state blocks (3 components each). Measurement models speak in these; a Layout maps them to indices.
enum class Block : int { Pos = 0, Vel = 1, PsiTs = 2, PsiSb = 3, Ba = 4, Bg = 5, Axle = 6 };

/// Index layout of an error-state vector. kMount: the paper's 18-state aligned filter; else the standard 15-state one.
/// kAxle (with the mount): the rear-axle block appended, 21 states (the lever-arm filter, config
/// `pseudo.estimate_lever_arm`). The appended block has no dynamics (constants), so every structure the fast
/// propagation relies on (fast_predict.hpp) holds unchanged.
template <bool kMount, bool kAxle = false>
struct Layout {
  static_assert(kMount || !kAxle, "the rear-axle block lives in the vehicle frame: it needs the mount");
  static constexpr bool has_mount = kMount;
  static constexpr bool has_axle = kAxle;
  static constexpr int N = (kMount ? 18 : 15) + (kAxle ? 3 : 0);
  static constexpr int R = 0, V = 3, PSI = 6;
  static constexpr int MNT = kMount ? 9 : -1;
  static constexpr int BA = kMount ? 12 : 9;
  static constexpr int BG = kMount ? 15 : 12;
  static constexpr int AXL = kAxle ? 18 : -1;
  static constexpr int index(Block b) {
    switch (b) {
      case Block::Pos: return R;
      case Block::Vel: return V;
      case Block::PsiTs: return PSI;
      case Block::PsiSb: return MNT;
      case Block::Ba: return BA;
      case Block::Bg: return BG;
      case Block::Axle: return AXL;
    }
    return -1;
  }
};
using AlignedLayout = Layout<true>;
using StandardLayout = Layout<false>;
using LeverLayout = Layout<true, true>;

/// The nominal (whole) state of one filter.
struct Nominal {
  NavState nav;
  Mat3 C_b_s = Mat3::Identity();  // mount: maps phone coordinates into the vehicle frame
  Vec3 b_a = Vec3::Zero();        // accelerometer bias, phone frame (m/s^2)
  Vec3 b_g = Vec3::Zero();        // gyro bias, phone frame (rad/s)
  // The phone's position relative to the vehicle's NHC point (rear-axle centre), vehicle frame (m), and the rear
  // axle's side-slip coefficient k (rad per m/s^2 of lateral acceleration). Error states (x, z and k) in the
  // lever-arm layout only; else configured constants (docs/conventions.md, "Lever arm").
  Vec3 l_b = Vec3::Zero();
  double slip_k = 0.0;

  Mat3 C_t_b() const { return nav.C_t_s * C_b_s.transpose(); }
};

/// x (+) dx for the blocks of layout L (the retraction; the filter's correction and the tests' perturbation).
template <class L, class Vec>
Nominal boxplus(const Nominal& x, const Vec& dx) {
  Nominal y = x;
  const earth::Radii Rc = earth::radii(x.nav.lat);
  y.nav.lat = x.nav.lat + dx(L::R + 0) / (Rc.R_N + x.nav.h);
  y.nav.lon = wrap_pi(x.nav.lon + dx(L::R + 1) / ((Rc.R_E + x.nav.h) * std::cos(x.nav.lat)));
  y.nav.h = x.nav.h - dx(L::R + 2);
  y.nav.v_ts_t = x.nav.v_ts_t + dx.template segment<3>(L::V);
  y.nav.C_t_s = Exp(dx.template segment<3>(L::PSI)) * x.nav.C_t_s;
  if constexpr (L::has_mount) {
    y.C_b_s = x.C_b_s * Exp(-Vec3(dx.template segment<3>(L::MNT)));
  }
  y.b_a = x.b_a + dx.template segment<3>(L::BA);
  y.b_g = x.b_g + dx.template segment<3>(L::BG);
  if constexpr (L::has_axle) {
    y.l_b.x() = x.l_b.x() + dx(L::AXL + 0);
    y.l_b.z() = x.l_b.z() + dx(L::AXL + 1);
    y.slip_k = x.slip_k + dx(L::AXL + 2);
  }
  return y;
}

/// The vehicle attitude's error and covariance (the paper's eq. 17): C_t_b = C_t_s C_s_b, so to first order
/// dpsi_tb = dpsi_ts + C_t_s dpsi_sb and
///   Cov(dpsi_tb) = P_ts + C P_sb,ts + (C P_sb,ts)^T + C P_sb C^T,   C = C^_t_s,
/// from the phone-attitude (PSI) and mount (MNT) blocks of an aligned layout's P. The one place it is written.
template <class L, class MatP>
Mat3 vehicle_attitude_cov(const Mat3& C_t_s, const MatP& P) {
  static_assert(L::has_mount, "the vehicle attitude needs the mount");
  const Mat3 Pts = P.template block<3, 3>(L::PSI, L::PSI);
  const Mat3 Pmp = P.template block<3, 3>(L::MNT, L::PSI);  // Cov(dpsi_sb, dpsi_ts)
  const Mat3 Pmm = P.template block<3, 3>(L::MNT, L::MNT);
  const Mat3 CPmp = C_t_s * Pmp;
  return Pts + CPmp + CPmp.transpose() + C_t_s * Pmm * C_t_s.transpose();
}

/// y (-) x: the error dx with x (+) dx = y (for tests and for NEES against the truth).
template <class L>
Eigen::Matrix<double, L::N, 1> boxminus(const Nominal& y, const Nominal& x) {
  Eigen::Matrix<double, L::N, 1> dx;
  const earth::Radii Rc = earth::radii(x.nav.lat);
  dx(L::R + 0) = (y.nav.lat - x.nav.lat) * (Rc.R_N + x.nav.h);
  dx(L::R + 1) = wrap_pi(y.nav.lon - x.nav.lon) * (Rc.R_E + x.nav.h) * std::cos(x.nav.lat);
  dx(L::R + 2) = -(y.nav.h - x.nav.h);
  dx.template segment<3>(L::V) = y.nav.v_ts_t - x.nav.v_ts_t;
  dx.template segment<3>(L::PSI) = Log(y.nav.C_t_s * x.nav.C_t_s.transpose());
  if constexpr (L::has_mount) {
    dx.template segment<3>(L::MNT) = -Log(x.C_b_s.transpose() * y.C_b_s);
  }
  dx.template segment<3>(L::BA) = y.b_a - x.b_a;
  dx.template segment<3>(L::BG) = y.b_g - x.b_g;
  if constexpr (L::has_axle) {
    dx(L::AXL + 0) = y.l_b.x() - x.l_b.x();
    dx(L::AXL + 1) = y.l_b.z() - x.l_b.z();
    dx(L::AXL + 2) = y.slip_k - x.slip_k;
  }
  return dx;
}

}  // namespace phonenav
