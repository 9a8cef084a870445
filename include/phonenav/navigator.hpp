// The navigator: a streaming GNSS/IMU alignment filter. Feed IMU samples and GNSS fixes in time order (push);
// read the current epoch (state, covariance-derived SDs, status) after every IMU sample. The same code serves a
// phone app in real time and the CLI on files.
//
// It schedules the measurement models (GNSS position/speed/course at each fix, NHC and zero-roll pseudo-
// observations at pseudo.rate_hz, eq. 13), runs the initialization of the paper's Section IV.B (levelling from a
// non-rotating window, vehicle yaw from the first course) and the bank of phone-yaw hypotheses (the paper's
// marginalized particle filter), and hands out one epoch per IMU sample.
//
// Rules (docs/conventions.md, README "Streaming API"):
//  * IMU time must increase: a sample with dt <= 0 is ignored and counted (imu_nonincreasing).
//  * A gap dt > status.max_imu_gap_s is bridged, not integrated: position advances with the velocity, velocity and
//    attitude are held, their covariance is inflated (velocity by 2 m/s^2 * dt, phone attitude by 10 deg/s * dt);
//    the epoch's status says imu_gap.
//  * A GNSS fix stamped after the last IMU sample waits until the IMU reaches its time, then updates at that
//    epoch; one stamped before the last IMU sample (late, as phones deliver them) updates at the current epoch if
//    it is at most gnss.max_lag_s old, else it is dropped and counted (gnss_late_dropped). In both cases the
//    measured position is shifted along the estimated velocity by the time difference.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "phonenav/config.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/time_offset.hpp"
#include "phonenav/types.hpp"
#include "phonenav/vehicle_dynamics.hpp"

namespace phonenav {

enum class NavStatus {
  Uninitialized,  // no output: waiting for levelling and a fix with a course
  Bank,           // the yaw-hypothesis bank is running; rows are its most likely hypothesis
  Aligning,       // one filter; the mount SD is still above status.mount_converged_sd_deg
  Nav,            // mount converged
  Handling,       // the phone is being moved relative to the car (or its new mount awaits re-estimation): the
                  // vehicle attitude and dynamics of these rows are not valid (docs/handling.md)
};
const char* status_name(NavStatus s);

/// One output epoch (at an IMU sample time). Angles in radians, SI units.
struct NavEpoch {
  double time = 0.0;
  NavStatus status = NavStatus::Uninitialized;
  bool imu_gap = false;
  bool gnss_update = false;   // a GNSS fix was applied at this epoch
  bool stationary = false;    // the stationary detector holds (zero-velocity/zero-rotation updates, attitude hold)
  Nominal x;                  // phone navigation state, mount, biases
  Euler vehicle;              // ZYX of C_t_b
  Euler mount;                // ZYX of C_b_s
  Euler phone;                // ZYX of C_t_s
  Vec3 pos_sd = Vec3::Constant(kNaN);      // NED m
  Vec3 vel_sd = Vec3::Constant(kNaN);      // NED m/s
  Vec3 vehicle_sd = Vec3::Constant(kNaN);  // roll, pitch, yaw SD (rad), eq. 17 mapped to Euler angles
  Vec3 mount_sd = Vec3::Constant(kNaN);    // mount roll, pitch, yaw SD (rad)
  Vec3 phone_sd = Vec3::Constant(kNaN);
  Vec3 ba_sd = Vec3::Constant(kNaN), bg_sd = Vec3::Constant(kNaN);
  Mat3 cov_psi_tb = Mat3::Constant(kNaN);  // small-angle covariance of the vehicle attitude (t frame), eq. 17
  Mat3 cov_psi_sb = Mat3::Constant(kNaN);  // of the mount (s frame)
  VehicleDynamics dyn;                     // vehicle-frame dynamics (aligned filter)
  ImuSample imu;                           // the raw IMU sample of this epoch
  int hypothesis = -1;                     // index of the hypothesis these rows come from
  double hypothesis_weight = kNaN;
  /// While status is Handling: the estimated time the current handling event began (s, at most
  /// handling.lookback_s before its detection; docs/handling.md), NaN otherwise. The detector fires 0.1-0.8 s
  /// after the phone starts to move, so the rows already handed out from this time on belong to the event too:
  /// push-style users re-mark them (status Handling) when the status turns Handling. run_filter does it itself
  /// (its output lags the filter by handling.lookback_s, run.hpp); the Navigator has no delay.
  double handling_onset = kNaN;
};

struct BankResult {
  bool ran = false;
  bool settled = false;        // a hypothesis reached the weight threshold (false: ended at max time or not at all)
  int winner = -1;
  double winner_initial_yaw = kNaN;  // rad, initial phone yaw of the winner
  double winner_weight = kNaN;
  double start_time = kNaN, end_time = kNaN;
  int size = 0;
  std::vector<double> final_weights;  // when the bank ended, or (still running) at the last epoch
};

/// One detected handling event (docs/handling.md). Times in s; NaN while not reached.
struct HandlingRecord {
  double t_start = kNaN;   // detection
  double t_onset = kNaN;   // estimated start of the event (<= t_start, >= t_start - handling.lookback_s)
  double t_quiet = kNaN;   // the phone at rest relative to the car again (start of the settle time)
  double t_reinit = kNaN;  // the mount re-estimated: status leaves `handling`
  std::string trigger;     // rotation | yaw_rate | yaw_accel | forward | relative_yaw (| vertical_force |
                           // horizontal_force with handling.force_triggers)
  std::string reinit;      // velocity (vehicle attitude from the velocity) | still (the car did not move) |
                           // unturned (the phone did not turn relative to the car: mount and covariance kept) | ""
  bool mount_kept = false; // the new mount was within handling.same_mount_deg of the old: old estimate kept
  double mount_change = kNaN;  // rad, angle between the mount estimates before and after
  double relative_rotation = kNaN;  // rad, the phone's rotation relative to the car over the event (NaN: unknown)
};

struct NavSummary {
  bool initialized = false;
  double init_time = kNaN;
  bool level_from_quiet_window = false;
  bool init_from_positions = false;  // the first velocity from two position fixes (no speed/course; init.position_baseline_s)
  BankResult bank;
  double mount_converged_time = kNaN;  // first time the mount rotation SD (largest principal axis) < threshold
  long imu_samples = 0, imu_nonincreasing = 0, imu_gaps = 0;
  long gnss_fixes = 0, gnss_late_dropped = 0, gnss_before_init = 0;
  long gnss_held_speed_course = 0;  // fixes whose speed and course repeat the previous fix's: position only
  long speed_samples = 0, speed_dropped = 0;  // vehicle speed samples pushed; dropped (late or not finite)
  // The wheel-speed scale error (speed_scale.hpp): estimate, SD, GNSS fixes used (NaN, NaN, 0 while not estimated).
  double speed_scale = kNaN, speed_scale_sd = kNaN;
  long speed_scale_fixes = 0;
  long stationary_epochs = 0;
  long handling_events = 0;             // every detected event
  std::vector<HandlingRecord> handling;  // the first kMaxHandlingRecords of them (memory stays flat)
  static constexpr std::size_t kMaxHandlingRecords = 1000;
  std::array<ModelCounter, static_cast<int>(Model::kCount)> counters{};
  double first_imu_time = kNaN, last_imu_time = kNaN, first_gnss_time = kNaN, last_gnss_time = kNaN;
  // GNSS time offset (docs/conventions.md, "Time"): the value in use at the end, the estimate (time_offset.hpp) and
  // its SD (NaN while not estimated: no turns, or estimation off), whether it was estimated, the course pairs used.
  double time_offset = 0.0, time_offset_estimate = kNaN, time_offset_sd = kNaN;
  bool time_offset_estimated = false;
  long time_offset_pairs = 0;
  // Whether the estimate is the joint fit's (lever arm and slip free) or the restricted one's, and the joint fit's
  // forward lever arm (m) and side-slip (rad per m/s^2) with their SDs (NaN: no joint fit yet).
  bool time_offset_joint = false;
  double course_lever_arm_x = kNaN, course_lever_arm_x_sd = kNaN, course_side_slip = kNaN, course_side_slip_sd = kNaN;
  // The offset found by the look-ahead before the filter started (merge_trip) and its SD; NaN: none.
  double time_offset_seed = kNaN, time_offset_seed_sd = kNaN;
  // The phone's lever arm from the NHC point (b frame, m) at the end, and the SDs of its estimated forward and
  // vertical components (0 when not estimated: the configured value).
  Vec3 lever_arm_b = Vec3::Zero();
  double lever_arm_x_sd = 0.0, lever_arm_z_sd = 0.0;
  // The rear axle's side-slip per lateral acceleration (rad per m/s^2) and its SD (0 when not estimated).
  double side_slip = 0.0, side_slip_sd = 0.0;
};

/// Which epochs reach Navigator::on_epoch's callback. Epochs not selected skip the derived outputs (Euler angles,
/// SDs, eq. 17, vehicle dynamics), the larger part of an epoch's cost at 100 Hz; current() still derives on demand.
struct NavEpochSelect {
  double period_s = 0.0;           // > 0: the first epoch at or after each multiple of the period (decimation)
  bool keep_uninitialized = true;  // false: no Uninitialized epochs
  /// false: the callback's epoch has only time, status, flags, the IMU sample and the hypothesis; the state, SDs,
  /// angles and dynamics are stale (the smoother's recorded pass, which derives its own rows from the smoothed state).
  bool derive = true;
};

class Navigator {
 public:
  explicit Navigator(const FilterConfig& cfg = default_config());
  ~Navigator();
  Navigator(Navigator&&) noexcept;
  Navigator& operator=(Navigator&&) noexcept;

  /// Processes one IMU sample; current() is then the epoch at its time.
  void push_imu(const ImuSample& s);
  /// Queues (or, when late, applies) a GNSS fix.
  void push_gnss(const GnssFix& f);
  /// Queues a vehicle speed sample (wheel / CAN / OBD-II: the rear axle's forward speed, m/s, unsigned; config
  /// speed_aid): applied at the first IMU epoch at or after the time it describes (time - speed_aid.time_offset_s),
  /// the newest at most speed_aid.rate_hz, to the aligned filter; dropped and counted when more than
  /// speed_aid.max_lag_s old. Push in time order.
  void push_speed(double time, double speed_mps);

  const NavEpoch& current() const;
  bool initialized() const;
  /// The GNSS time offset in use (s; > 0: a fix stamped t describes the car at t - offset). merge_trip hands a
  /// fix to the navigator once the IMU reaches the time it describes, so that it is applied on time.
  double time_offset() const;
  /// Starts with the offset `est` (SD `sd`, s) found ahead of the filter; before the first IMU sample. Taken as
  /// the online estimate would be (3 SD and gnss.time_offset_min_change_s from the configured value).
  void seed_time_offset(double est, double sd);
  /// While a handling event is under way: its estimated onset (NavEpoch::handling_onset), NaN otherwise. Cheap:
  /// no derived outputs (run_filter_stream polls it after every sample).
  double handling_onset() const;
  NavSummary summary() const;
  const FilterConfig& config() const;

  /// Covariance of the current (most likely) filter, N x N row-major (N = state_dim(): 18 aligned, 15 standard,
  /// 21 aligned with pseudo.estimate_lever_arm).
  std::vector<double> covariance() const;
  int state_dim() const;

  using EpochSelect = NavEpochSelect;
  /// Called after every processed IMU epoch (also before initialization, with status Uninitialized), or only the
  /// selected ones.
  void on_epoch(std::function<void(const NavEpoch&)> cb, EpochSelect sel = {});

  /// Attaches a recorder to the filter once there is a single one (the bank's winner, or a forced hypothesis);
  /// pass nullptr to detach. on_epoch_end is called at every epoch end, also after a late fix updated an epoch
  /// already emitted (then twice for the same time: the last call is the state the next predict starts from). The matching overload for the configured filter is used; the other is ignored.
  void set_recorder(StepRecorder<18>* r);
  void set_recorder(StepRecorder<15>* r);
  void set_recorder(StepRecorder<21>* r);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The GNSS time-offset estimator's options the navigator uses (its range, speeds, pairs), for an estimate made
/// outside it (merge_trip's look-ahead) to be the same.
TimeOffsetOptions time_offset_options(const FilterConfig& c);

/// The error-state dimension of the filter a configuration runs: 15 (standard), 18 (aligned), 21 (aligned with the
/// rear-axle block, pseudo.estimate_lever_arm: error_state.hpp LeverLayout).
int state_dim(const FilterConfig& c);
/// f(L{}) for the layout L of that filter (AlignedLayout, StandardLayout or LeverLayout): the one place a caller
/// (the navigator, the smoother) turns a configuration into its layout type.
template <class F>
decltype(auto) with_layout(const FilterConfig& c, F&& f) {
  switch (state_dim(c)) {
    case AlignedLayout::N: return f(AlignedLayout{});
    case StandardLayout::N: return f(StandardLayout{});
    default: return f(LeverLayout{});
  }
}

/// An epoch's derived outputs from a nominal state, its covariance (error state of the layout, N = 18 aligned,
/// 15 standard or 21 with the rear-axle block) and the epoch's raw IMU sample: x, imu, Euler angles, SDs, the eq. 17 vehicle-attitude covariance
/// and the vehicle dynamics. The navigator fills every epoch with it; the smoother its smoothed rows. Leaves time,
/// status, flags and hypothesis alone.
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 18, 18>& P, const ImuSample& imu, NavEpoch& e);
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 15, 15>& P, const ImuSample& imu, NavEpoch& e);
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 21, 21>& P, const ImuSample& imu, NavEpoch& e);

/// ZYX Euler angles' 3x3 Jacobian w.r.t. a left (resolving-frame) small rotation of C: d euler = J d psi.
Mat3 J_euler_psi_left(const Mat3& C);

}  // namespace phonenav
