// Vehicle-frame dynamics from the aligned filter's state (what telematics buys alignment for). Owned by the
// vehicle-dynamics module; the navigator calls vehicle_dynamics() for every epoch of the aligned filter.
// Definitions, equations and the SD derivation: docs/vehicle_dynamics.md.
//
// Outputs, all in the vehicle frame b (x forward, y right, z down), at the epoch of one raw IMU sample:
//   acc_lon, acc_lat, acc_vert = a_b = C_b_t dv_ts_t/dt, the vehicle's kinematic acceleration w.r.t. the Earth
//       (time derivative of the NED velocity components, the quantity the mechanization integrates), resolved in
//       b; gravity, Coriolis and transport terms removed, sensor biases removed:
//         a_b = C_b_s (f~ - b_a) + C_b_t (g_t - (2 w_ie + w_et) x v_t)
//       at the vehicle's reference point (rear-axle centre): less omega_tb_b x (omega_tb_b x l_b) for the phone's lever
//       arm Nominal::l_b (the angular-acceleration term omega_dot x l_b is not removed); l_b = 0: at the phone.
//   yaw_rate = (omega_tb_b).z, the rate of b w.r.t. the local-level frame t, b-frame z component (positive turning
//       right, clockwise seen from above):  omega_tb_b = C_b_s (w~ - b_g) - C_b_t (w_ie + w_et)
//   grade, bank = pitch and roll of C_t_b (ZYX; grade > 0 nose up, bank > 0 right side down).
// These are exactly the simulator's truth acc_lon/acc_lat/acc_vert/yaw_rate (docs/simulator.md, "Outputs").
#pragma once

#include <Eigen/Core>

#include "phonenav/error_state.hpp"
#include "phonenav/types.hpp"

namespace phonenav {

struct VehicleDynamics {
  bool valid = false;  // computed and finite (trust it only with status nav: see nav.csv dyn_valid)
  double acc_lon = kNaN, acc_lat = kNaN, acc_vert = kNaN;  // m/s^2, b frame (forward, right, down)
  double yaw_rate = kNaN;                                  // rad/s, positive turning right
  double grade = kNaN, bank = kNaN;                        // rad: vehicle pitch and roll
  double acc_lon_sd = kNaN, acc_lat_sd = kNaN, acc_vert_sd = kNaN, yaw_rate_sd = kNaN;
  double grade_sd = kNaN, bank_sd = kNaN;
};

/// Covariance blocks the computation needs, in this order: dpsi_ts, dpsi_sb, dba, dbg (12 x 12).
using DynamicsCov = Eigen::Matrix<double, 12, 12>;

/// The outputs as a vector, in this order: acc_lon, acc_lat, acc_vert (m/s^2), yaw_rate (rad/s), grade, bank (rad).
using DynamicsVec = Eigen::Matrix<double, 6, 1>;
/// d DynamicsVec / d [dpsi_ts, dpsi_sb, dba, dbg] at dx = 0 (truth = estimate (+) dx, docs/conventions.md).
using DynamicsJacobian = Eigen::Matrix<double, 6, 12>;

/// White sensor noise of one IMU sample (SD), the part of a per-sample output's error no filter state carries.
struct DynamicsNoise {
  double acc_sd = 0.0;   // m/s^2 per sample, per axis
  double gyro_sd = 0.0;  // rad/s per sample, per axis
};
/// From the filter's noise densities (FilterConfig::acc_vrw in m/s/sqrt(s), gyro_arw in rad/sqrt(s)) and the IMU
/// sample interval dt (s): SD of one sample = density / sqrt(dt). Zero noise when dt is not positive.
DynamicsNoise dynamics_noise(double acc_vrw, double gyro_arw, double imu_dt);

/// The outputs at the nominal state x for the raw sample imu (phone frame, biases not removed).
DynamicsVec dynamics_values(const Nominal& x, const ImuSample& imu);
/// Their Jacobian w.r.t. the error-state blocks dpsi_ts, dpsi_sb, dba, dbg (velocity and position errors enter only
/// through the Coriolis/transport terms, < 2e-4 (m/s^2)/(m/s); neglected), the lever arm's centripetal term's
/// dependence on the rate included.
DynamicsJacobian dynamics_jacobian(const Nominal& x, const ImuSample& imu);

/// d DynamicsVec / d l_b (the lever arm, b frame): -[w]x [w]x in the acceleration rows (the centripetal term).
using DynamicsLeverJacobian = Eigen::Matrix<double, 6, 3>;
DynamicsLeverJacobian dynamics_lever_jacobian(const Nominal& x, const ImuSample& imu);
/// Covariance blocks dpsi_ts, dpsi_sb, dba, dbg and the lever arm l_b (b frame, m), 15 x 15: the lever-arm filter's
/// (its rear-axle block's l_x and l_z; l_y's variance 0, as configured).
using DynamicsCovLever = Eigen::Matrix<double, 15, 15>;

/// Values and SDs: Cov = J P J^T + diag(acc_sd^2 (x3), gyro_sd^2, 0, 0). `imu` is the raw sample of the epoch
/// (phone frame, biases not removed). With the default `noise` the SDs carry the state uncertainty only.
VehicleDynamics vehicle_dynamics(const Nominal& x, const DynamicsCov& P, const ImuSample& imu,
                                 const DynamicsNoise& noise = {});
/// The same with the lever arm's uncertainty (the lever-arm filter): J = [dynamics_jacobian, dynamics_lever_jacobian].
VehicleDynamics vehicle_dynamics(const Nominal& x, const DynamicsCovLever& P, const ImuSample& imu,
                                 const DynamicsNoise& noise = {});

}  // namespace phonenav
