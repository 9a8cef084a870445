// Plausibility checks on a trip's sensor data, run alongside the filter (run_filter, run_filter_stream): they
// never change the data, they only produce warnings (the library does not print; the CLI shows them on stderr
// and writes them to summary.json "warnings"). docs/formats.md, "Bad input", lists the rules; in short:
//
//  * Units. At rest or driving, |f_is_s| averages about g = 9.81 m/s^2 (driving adds a few percent). A mean
//    |acc| within [0.5, 2] means the file is in g ("looks like g"); within [500, 2000] milli-g; any other mean
//    outside [5, 20] m/s^2 is "not gravity". A car turns at most ~1 rad/s (57 deg/s), so an RMS angular rate
//    above 1 rad/s over the trip (or a median above 0.5 rad/s) means deg/s ("looks like deg/s").
//  * Saturation. A sensor at the end of its range repeats exactly its extreme value: an axis whose largest
//    |value| (at least 19 m/s^2 ~ 2 g for the accelerometer, 4 rad/s ~ 229 deg/s for the gyro, the smallest
//    phone ranges) is hit exactly by at least `saturation_min_samples` samples is reported as saturated.
//  * Impossible values. A sample with |acc| > imu_max_acc_mps2 (1000 m/s^2, ~100 g: phone accelerometers end at
//    16 g) or |gyro| > imu_max_gyro_rad_s (100 rad/s; phone gyros end at ~35 rad/s) is a glitch, not motion: run_filter
//    drops it (plausible() is false) and one warning counts them. One such sample would otherwise wreck the trip.
//  * Gravity removed. A phone's "linear acceleration" (gravity subtracted) has a mean |acc| far below g and a mean
//    vector near zero; an accelerometer in g has both near 1. A mean |acc| below 5 with the mean vector shorter than
//    half of it is "gravity removed", not a unit.
//  * Signs and handedness (once the car has turned: at least `turn_min_intervals` intervals between GNSS courses
//    at least `course_min_speed_mps` with a course rate above 3 deg/s). With the accelerometer's "up" u (its mean
//    specific force direction), the gyro's rate about the local down, -omega.u, is the car's heading rate: it
//    correlates with the GNSS course rate (rho ~ +1). The horizontal specific force regressed on the GNSS speed
//    change and v times the course rate gives the accelerometer's forward and right axes A, B; (A x B).(-u) is +1
//    for a right-handed accelerometer (forward x right = down), -1 for a negated or mirrored one (a rotation, i.e.
//    a mount, cannot turn a determinant -1 into +1). rho < -0.5 with (A x B).(-u) < -0.5: the accelerometer is
//    negated (minus the specific force, the iOS convention; an axis mirrored along the vertical is the same up to
//    a mount yaw); rho > 0.5 with it < -0.5: one horizontal accelerometer axis mirrored (left-handed relative to the
//    gyro); rho < -0.5 with it > 0.5: the gyro negated.
//  * IMU rate. The mean sample rate (intervals up to imu_gap_warn_s): below imu_warn_rate_hz (20 Hz) a warning
//    naming it (10 Hz phone logs are real, and run); below imu_min_rate_hz (5 Hz: a car's turn, 0.5 rad/s, turns
//    more than 5 deg between samples and the vibration aliases into the rates) the trip fails.
//  * Gaps. IMU intervals longer than max_imu_gap_s are bridged by the navigator (not integrated); the longest
//    one is reported. The longest GNSS gap (between fixes with a position, and from the last one to the end of
//    the IMU) is reported when it exceeds gnss_gap_warn_s.
//
// Memory and time are O(1) per sample (streaming).
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "phonenav/types.hpp"

namespace phonenav {

/// Throws InputError (naming the GNSS file, else the IMU file) when the IMU time range [imu_t0, imu_t1] and the
/// GNSS fixes' time range do not overlap: the message shows both ranges (both files must share one time base).
/// No fixes: nothing to check (the summary reports "no GNSS fixes").
void require_time_overlap(double imu_t0, double imu_t1, const GnssSeries& gnss, const std::string& imu_name,
                          const std::string& gnss_name);

struct InputCheckOptions {
  std::size_t saturation_min_samples = 10;  // exact repeats of the extreme value that count as clipping
  double acc_saturation_min = 19.0;         // m/s^2: smaller extremes are not a sensor's range limit
  double gyro_saturation_min = 4.0;         // rad/s
  double imu_max_acc_mps2 = 1000.0;         // larger |acc| is a glitch: the sample is dropped
  double imu_max_gyro_rad_s = 100.0;        // larger |gyro| likewise
  double imu_gap_warn_s = 1.0;              // report IMU gaps longer than this
  double gnss_gap_warn_s = 30.0;            // report a GNSS gap longer than this
  double imu_warn_rate_hz = 20.0;           // a slower IMU is reported (it still runs)
  double imu_min_rate_hz = 5.0;             // a slower one fails the trip
  double course_min_speed_mps = 5.0;        // courses below this speed are too noisy for the sign test
  std::size_t turn_min_intervals = 10;      // course intervals turning above 3 deg/s before the sign test decides
};

/// What the checks measured (for summary.json and tests).
struct InputCheckStats {
  std::size_t imu_samples = 0;
  std::size_t imu_implausible_dropped = 0;
  double acc_norm_mean = kNaN;    // m/s^2 (as read)
  double gyro_norm_rms = kNaN;    // rad/s (as read)
  double acc_mean_vector_norm = kNaN;  // m/s^2 (as read): |mean of f|
  double imu_rate_hz = kNaN;           // mean sample rate over intervals up to imu_gap_warn_s
  double yaw_course_correlation = kNaN;  // rho (see above); NaN before the car turned enough
  double acc_handedness = kNaN;          // (A x B).(-u) / (|A| |B|); NaN without enough excitation
  std::size_t turn_intervals = 0;
  double imu_longest_gap_s = 0.0, imu_longest_gap_start = kNaN;
  double gnss_longest_gap_s = 0.0, gnss_longest_gap_start = kNaN;
  std::size_t gnss_fixes_with_position = 0;
};

class InputCheck {
 public:
  explicit InputCheck(InputCheckOptions opt = {}) : opt_(opt) {}

  /// False for a sample with impossible values (see above): it is counted and must not reach the filter.
  bool plausible(const ImuSample& s);
  /// Statistics of a sample that reaches the filter.
  void add_imu(const ImuSample& s);
  /// Fixes in time order (only those with a position count for the gap).
  void add_gnss(const GnssFix& f);

  /// The statistics so far (the trailing GNSS gap runs to the last IMU sample).
  InputCheckStats stats() const;
  /// One line per finding, prefixed with `imu_name` / `gnss_name` (file names, may be empty).
  std::vector<std::string> warnings(const std::string& imu_name = "", const std::string& gnss_name = "") const;
  /// The subset of warnings() that makes the trip meaningless (a suspected unit): the CLI adds them to the
  /// summary's problems, so the run fails (exit 1) instead of returning confident nonsense.
  std::vector<std::string> problems(const std::string& imu_name = "", const std::string& gnss_name = "") const;

 private:
  struct Axis {
    double max = -1e300, min = 1e300;
    std::size_t n_max = 0, n_min = 0;
    double t_max = kNaN, t_min = kNaN;  // first time of the current extreme
  };
  void axis_add(Axis& a, double v, double t);
  std::vector<std::pair<bool, std::string>> findings(const std::string& imu_name, const std::string& gnss_name) const;

  InputCheckOptions opt_;
  std::size_t n_ = 0;
  std::size_t implausible_ = 0;
  double implausible_t_ = kNaN;
  Vec3 norm_f_ = Vec3::Constant(kNaN), norm_w_ = Vec3::Constant(kNaN);  // plausible()'s last sample
  double f_norm_ = kNaN, w_norm_ = kNaN;                                 // and its norms
  double acc_sum_ = 0.0, gyro_sq_sum_ = 0.0;
  // Median of |gyro| via a coarse histogram (log-spaced bins, 1e-4 .. 1e4 rad/s).
  std::array<std::size_t, 64> gyro_hist_{};
  std::size_t gyro_edge_ = 0;  // the last sample's bin edge index (input_check.cpp, gyro_bin)
  std::array<Axis, 6> axes_{};
  bool have_prev_ = false;
  double prev_t_ = 0.0, first_t_ = kNaN;
  double imu_gap_ = 0.0, imu_gap_start_ = kNaN;
  std::size_t imu_gaps_ = 0;
  bool have_fix_ = false;
  double prev_fix_ = 0.0;
  double gnss_gap_ = 0.0, gnss_gap_start_ = kNaN;
  std::size_t fixes_ = 0;
  // gravity removed, rate
  Vec3 acc_vec_sum_ = Vec3::Zero();
  double dt_sum_ = 0.0;
  std::size_t dt_n_ = 0;
  // signs and handedness: the IMU since the last course, the accelerometer's up, the GNSS-against-IMU sums
  Vec3 up_ = Vec3::Zero();  // exponential average of f (20 s)
  Vec3 int_f_ = Vec3::Zero(), int_w_ = Vec3::Zero();
  std::size_t int_n_ = 0;
  double prev_course_t_ = kNaN, prev_course_ = kNaN, prev_speed_ = kNaN;
  double sxy_ = 0.0, sxx_ = 0.0, syy_ = 0.0;
  std::size_t turns_ = 0;
  Eigen::Matrix2d zz_ = Eigen::Matrix2d::Zero();
  Eigen::Matrix<double, 3, 2> fz_ = Eigen::Matrix<double, 3, 2>::Zero();
  void handedness(double& rho, double& hand) const;
};

}  // namespace phonenav
