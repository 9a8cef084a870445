// Vehicle-constraint pseudo-observations (the paper's eq. 8, 9, 13), for the error state of error_state.hpp.
//
//  NHC (eq. 8, 13a): zero lateral and vertical vehicle velocity, h = A v_tb_b, A = [0_{2x1} I_2],
//     v_tb_b = C_b_s C_s_t v_ts_t (zero lever arm: v_tb ~ v_ts). With C_t_s = Exp(dpsi_ts) C^_t_s and
//     C_b_s = C^_b_s Exp(-dpsi_sb):
//       v_b(dx) ~ v^_b + C^_b_t dv + C^_b_t [v^_t]x dpsi_ts + C^_b_s [C^_s_t v^_t]x dpsi_sb
//     so H = A [C^_b_t, C^_b_t [v^_t]x, C^_b_s [v^_s]x] over (dv, dpsi_ts, dpsi_sb). (The paper's eq. 25 with
//     the opposite sign, as our dx is truth minus estimate.) r = 0 - A v^_b, R = sigma^2 I_2.
//  NHC with a lever arm: the constraint holds at the vehicle's reference point (rear-axle centre) p, the phone sits
//     l_b from it (b frame, Nominal::l_b), so v_tp_b = v_ts_b - omega_tb_b x l_b, with
//       v_ts_b = C_b_s C_s_t v_ts_t,   omega_tb_b = C_b_s (w~ - b_g - C_s_t omega_it_t)   (w~ the raw gyro sample),
//     h = A v_tp_b (a dashboard phone 1.5 m ahead of the axle in a 20 deg/s turn: 0.5 m/s lateral at the phone).
//     With C_s_t = C^_s_t (I - [dpsi_ts]x), C_b_s = C^_b_s (I - [dpsi_sb]x), b_g = b^_g + dbg and T = [l_b]x omega_tb_b:
//       d omega_tb_b = -C^_b_t [omega_it]x dpsi_ts + C^_b_s [omega^_s]x dpsi_sb - C^_b_s dbg,
//     H = A [C^_b_t,  C^_b_t [v^_t]x - [l]x C^_b_t [omega_it]x,  C^_b_s [v^_s]x + [l]x C^_b_s [omega^_s]x,  -[l]x C^_b_s]
//     over (dv, dpsi_ts, dpsi_sb, dbg), omega^_s = w~ - b^_g - C^_s_t omega_it. d h / d l_b = -A [omega_tb_b]x; its
//     column for the forward component, A (0, -omega_z, omega_y)^T, is nhc_lever_J_lx. l_b = 0 gives nhc() exactly
//     (with zero dbg columns). Units: m/s, rad/s, m.
//  NHC with the rear axle's side-slip: in a turn the rear tyres slip outwards by the slip angle beta = k a_lat
//     (k, rad per m/s^2, the cornering compliance; passenger cars 2-6 deg/g), a_lat = v_x omega_z the centripetal
//     acceleration, so the reference point moves sideways at -beta v_x = -k v_x^2 omega_z (FRD: a right turn,
//     omega_z > 0, slides it left). The constraint is then h = (v_y + k v_x^2 omega_z, v_z) = 0 with v = v_tp_b;
//     H row y gains k (2 v_x omega_z d v_x + v_x^2 d omega_z), d v_x the x row of the lever-arm Jacobian and
//     d omega_z the z row of d omega_tb_b above. At the phone a turn's lateral velocity is omega_z (l_x - k v_x^2):
//     the lever arm and the slip are told apart by turns taken at different speeds. d h / d k = (v_x^2 omega_z, 0)
//     (nhc_slip_J_k). k = 0 gives nhc_lever exactly.
//  NHC with the rear-axle block estimated (the lever-arm filter, error_state.hpp Block::Axle = (l_x, l_z, k)):
//     h and the first four blocks as nhc_lever_slip at k = x.slip_k; with d v_tp_b / d l_b = -[omega_tb_b]x,
//       d h / d l_x = (-w_z, w_y),   d h / d l_z = (w_x - 2 k v_x w_z w_y, 0),   d h / d k = (v_x^2 w_z, 0)
//     (w = omega_tb_b, v = v_tp_b; d v_x / d l_x = 0, d v_x / d l_z = -w_y). l_y is not in the block: it moves
//     the phone's forward velocity, which the NHC does not see, and its vertical term w_x l_y is a roll rate's.
//  Zero roll (eq. 9, 13b): h = roll of C_t_b = atan2(c32, c33) (ZYX), C_t_b = C_t_s C_s_b.
//     dpsi_tb = dpsi_ts + C^_t_s dpsi_sb (eq. 27 with our sign); left perturbation of row 3 of C_t_b:
//     d c3^T = [-d2, d1, 0] C^_t_b, so d roll = (c33 d c32 - c32 d c33)/(c32^2 + c33^2).
//     The paper's H = b^T [I, C^_t_s] (eq. 29) equals this only at zero pitch and yaw; we use the exact one.
//     r = 0 - roll^ (wrapped), R = sigma^2.
//  Zero velocity (stationary vehicle): h = v_ts_t, H = I over dv; zero rotation: see navigator (gyro bias).
// Frames: t NED, b vehicle FRD, s phone. Units: m/s, rad.
#pragma once

#include "phonenav/models/linearization.hpp"

namespace phonenav::models {

Linearization<2, 3> nhc(const Nominal& x, double sigma_mps);
Eigen::Vector2d nhc_predict(const Nominal& x);

/// The velocity of the vehicle's reference point (rear-axle centre) in b, v_tp_b = v_ts_b - omega_tb_b x l_b, and,
/// when J is given, its 3x12 Jacobian over (dv, dpsi_ts, dpsi_sb, dbg) derived above (the NHC uses rows y and z,
/// models::vehicle_speed row x). gyro_raw_s: the raw gyro sample (phone frame, rad/s).
Vec3 reference_velocity_b(const Nominal& x, const Vec3& gyro_raw_s, Eigen::Matrix<double, 3, 12>* J = nullptr);

/// NHC at the reference point, the phone at x.l_b from it; gyro_raw_s: the raw gyro sample (phone frame, rad/s).
Linearization<2, 4> nhc_lever(const Nominal& x, const Vec3& gyro_raw_s, double sigma_mps);
Eigen::Vector2d nhc_lever_predict(const Nominal& x, const Vec3& gyro_raw_s);
/// d h / d l_b.x of nhc_lever (the forward lever arm's column).
Eigen::Vector2d nhc_lever_J_lx(const Nominal& x, const Vec3& gyro_raw_s);

/// NHC at the reference point with the rear axle's side-slip k (rad per m/s^2 of lateral acceleration).
Linearization<2, 4> nhc_lever_slip(const Nominal& x, const Vec3& gyro_raw_s, double k, double sigma_mps);
Eigen::Vector2d nhc_lever_slip_predict(const Nominal& x, const Vec3& gyro_raw_s, double k);
/// d h / d k of nhc_lever_slip (rows y, z).
Eigen::Vector2d nhc_slip_J_k(const Nominal& x, const Vec3& gyro_raw_s);

/// NHC at the reference point with the rear-axle block (l_x, l_z, k) as error states: x.l_b, x.slip_k.
Linearization<2, 5> nhc_axle(const Nominal& x, const Vec3& gyro_raw_s, double sigma_mps);
Eigen::Vector2d nhc_axle_predict(const Nominal& x, const Vec3& gyro_raw_s);

Linearization<1, 2> zero_roll(const Nominal& x, double sigma_rad);
double vehicle_roll(const Nominal& x);

/// J_roll_psitb: the 1x3 derivative of the ZYX roll of C_t_b w.r.t. a left (t-frame) perturbation.
Eigen::Matrix<double, 1, 3> J_roll_psitb(const Mat3& C_t_b);

Linearization<3, 1> zero_velocity(const Nominal& x, double sigma_mps);

/// Zero angular rate of the vehicle w.r.t. the Earth while stationary: the bias-corrected gyro must read the
/// Earth rate, h = w~ - b^_g - C_s_t omega_ie_t, r = -h, H over dbg = -I (w_true = w~ - b_g).
Linearization<3, 1> zero_rotation(const Nominal& x, const Vec3& gyro_raw_s, double sigma_rad_s);

}  // namespace phonenav::models
