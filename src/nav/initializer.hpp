// The initializer (the paper's Section IV.B, before the yaw bank): the phone's roll and pitch from the mean specific
// force of a quiet IMU window (level.window_s; f_is_s ~ -C_s_t g_t at rest or unaccelerated), carried to the first
// usable fix by the gyro; the vehicle's velocity and yaw from that fix's speed and course (or, for fixes without
// them, from the chord between two position fixes), moved from the time the fix describes to the current epoch;
// and the first covariance. The phone's yaw is unknown: the yaw bank (yaw_bank.hpp) spreads hypotheses over it.
// Private to the navigator (src/nav/).
#pragma once

#include <deque>
#include <functional>

#include "gnss_policy.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error_state.hpp"
#include "phonenav/types.hpp"

namespace phonenav::nav {

/// The `level` and `init` sections of FilterConfig (and the priors of the state), defaults there; build with from().
struct InitOptions {
  double level_window_s = 0.0;  // s of IMU averaged for roll and pitch
  double level_max_rate = 0.0;  // rad/s: the window counts as quiet below this
  double level_max_age_s = 0.0; // s between the end of the quiet window and the fix
  double max_imu_gap_s = 0.0;   // s: the rotation since the window is not carried over longer gaps
  double min_speed = 0.0;       // m/s: the fix's speed at least this
  double phone_level_sd = 0.0, vehicle_level_sd = 0.0, course_sd = 0.0;  // rad
  double vel_sd = 0.0;          // m/s
  double pos_sd = 0.0;          // m, when the fix has no h_acc
  double position_baseline_s = 0.0, sparse_baseline_s = 0.0;  // s: chords for fixes without speed and course
  double acc_bias_sd = 0.0, gyro_bias_sd = 0.0;  // priors of the biases
  Vec3 lever_arm_b = Vec3::Zero();
  Vec3 axle_sd = Vec3::Zero();  // priors of the rear-axle block (l_x m, l_z m, k rad per m/s^2): lever-arm layout
  FixNoise noise;
  static InitOptions from(const FilterConfig& c);
};

/// The state the filter starts from, except the phone's yaw (each hypothesis' own).
struct InitialState {
  Nominal x;                   // position (moved to the current epoch), velocity, lever arm; attitudes unset
  Mat3 C_level = Mat3::Identity();  // the phone's levelled attitude with zero yaw
  Mat3 C_t_b = Mat3::Identity();    // the vehicle's attitude: yaw the fix's course, level
  double pos_sd_h = 0.0, pos_sd_v = 0.0, vel_sd = 0.0;  // m, m, m/s
  double level_sd = 0.0, vehicle_level_sd = 0.0, course_sd = 0.0;  // rad
  double acc_bias_sd = 0.0, gyro_bias_sd = 0.0;
  Vec3 axle_sd = Vec3::Zero();           // the rear-axle block's (lever-arm layout)
  bool from_positions = false;           // the velocity from two position fixes
  bool level_from_quiet_window = false;  // roll and pitch from a quiet window (else the trailing one, wider)
};

class Initializer {
 public:
  Initializer() = default;
  explicit Initializer(const InitOptions& o) : opt_(o) {}

  /// Every IMU sample before initialization; `last` is the previous one (null for the first).
  void track(const ImuSample& s, const ImuSample* last);
  /// The initial state from the fix at t_now (the fix describes the car at its stamp minus `offset`, whose SD
  /// offset_sd() widens the velocity's SDs); false when this fix cannot initialize.
  bool initial_state(const GnssFix& fx, double t_now, double offset, const std::function<double()>& offset_sd,
                     InitialState& st);
  /// After each fix before initialization: the previous fix with speed and course (its rates move the next one).
  void after_fix(const GnssFix& fx);

  /// Roll and pitch from the specific force at rest, zero yaw.
  static Mat3 leveled_attitude(const Vec3& f);
  /// The mean specific force over the trailing IMU window (the window must not be empty).
  Vec3 window_mean_f() const;

 private:
  bool velocity_from_positions(const GnssFix& fx, double& speed, double& course, double& vel_sd,
                               double& course_sd) const;

  InitOptions opt_;
  std::deque<ImuSample> window_;
  bool have_level_ = false, level_quiet_ = false;
  Vec3 level_f_ = Vec3::Zero();
  double level_time_ = -1e300;
  Mat3 dC_since_level_ = Mat3::Identity();
  GnssFix init_prev_fix_;           // the previous fix with speed and course before initialization
  bool have_init_prev_fix_ = false;
  std::deque<GnssFix> init_fixes_;  // position fixes before initialization (velocity_from_positions)
};

/// The first covariance of a hypothesis whose phone attitude is C_t_s with yaw SD yaw_sd: position, velocity,
/// independent phone- and vehicle-attitude errors (the mount's follows from the chain), biases.
template <class L>
Eigen::Matrix<double, L::N, L::N> initial_covariance(const InitialState& st, const Mat3& C_t_s, double yaw_sd) {
  using MatN = Eigen::Matrix<double, L::N, L::N>;
  MatN P = MatN::Zero();
  const double ps = st.pos_sd_h, pv = st.pos_sd_v, vel_sd = st.vel_sd, level_sd = st.level_sd;
  P.template block<3, 3>(L::R, L::R).diagonal() << ps * ps, ps * ps, pv * pv;
  P.template block<3, 3>(L::V, L::V).diagonal().setConstant(vel_sd * vel_sd);
  // Independent phone-attitude and vehicle-attitude errors; the mount error follows from the chain
  // dpsi_tb = dpsi_ts + C_t_s dpsi_sb  =>  dpsi_sb = C_s_t (dpsi_tb - dpsi_ts).
  Mat3 Pts = Mat3::Zero();
  Pts.diagonal() << level_sd * level_sd, level_sd * level_sd, yaw_sd * yaw_sd;
  P.template block<3, 3>(L::PSI, L::PSI) = Pts;
  if constexpr (L::has_mount) {
    Mat3 Ptb = Mat3::Zero();
    const double vl = st.vehicle_level_sd, cs = st.course_sd;
    Ptb.diagonal() << vl * vl, vl * vl, cs * cs;
    const Mat3 Cst = C_t_s.transpose();
    P.template block<3, 3>(L::MNT, L::MNT) = Cst * (Ptb + Pts) * Cst.transpose();
    P.template block<3, 3>(L::MNT, L::PSI) = -Cst * Pts;
    P.template block<3, 3>(L::PSI, L::MNT) = (-Cst * Pts).transpose();
  }
  P.template block<3, 3>(L::BA, L::BA).diagonal().setConstant(st.acc_bias_sd * st.acc_bias_sd);
  P.template block<3, 3>(L::BG, L::BG).diagonal().setConstant(st.gyro_bias_sd * st.gyro_bias_sd);
  if constexpr (L::has_axle) P.template block<3, 3>(L::AXL, L::AXL).diagonal() = st.axle_sd.cwiseAbs2();
  return P;
}

}  // namespace phonenav::nav
