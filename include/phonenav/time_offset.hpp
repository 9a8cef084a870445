// The GNSS time offset d: a fix stamped t_s describes the car at t_s - d (d > 0: the fix is late, as fused phone
// locations are; d < 0: early), with the phone's forward lever arm l_x and the rear axle's side-slip k found in the
// same fit. Estimated without the mount, from the course alone. The course of the phone's velocity is the car's
// heading plus the angle of the phone's lateral velocity, omega (l_x - k v^2) (docs/conventions.md, "Lever arm"):
//
//   c(t) = heading(t - d) + l_x omega / v - k v omega,    heading' = omega_down,   (omega, v at the time t - d)
//
// where omega_down = omega_is_s . u_down and u_down = -f/|f| is the gravity direction in the phone frame from the
// low-passed specific force of straight driving (a car's rate about the local vertical is its course rate, whatever
// the mount; the Earth rate and the road's grade and bank enter at second order). omega is the mean rate over the
// described time +- rate_half_window_s, v the fix's speed. The fixes form segments (consecutive fixes at most
// max_pair_dt apart with course changes below 60 deg, at most segment_max_s long; at most a row per min_row_dt_s),
// the course unwrapped within a segment, and for every candidate d on a grid over [min_s, max_s]
//
//   c_k = s Y(t_k - d) + b t_k + l_x omega_k / v_k - k omega_k v_k + c_seg,     Y = int omega_down dt,
//
// with a free scale s (a tilted vertical scales Y, it does not shift it), a free rate b (the gyro bias about the
// vertical) and an intercept per segment (the mount's yaw and the heading's drift), each row weighted by
// (v / kRefSpeed)^2 (the course's noise is the velocity's over the speed). Two fits at every d:
//  - restricted: l_x, k at their priors' means (lever_prior_m, slip_prior): precise, biased by
//    -(l_x - l0)/v + (k - k0) v (a phone 2 m ahead at 10 m/s reads as fixes 0.2 s early);
//  - joint: l_x, k free under Gaussian priors (lever_prior_sd_m, slip_prior_sd) weighed against the restricted
//    fit's residual variance.
// SSR(d) is each fit's weighted least-squares residual, d^ = argmin SSR (a parabola through the grid minimum and
// its neighbours), SD sqrt(2 s^2 / SSR''(d^)) with s^2 = SSR(d^) / (rows - segments - parameters). The joint fit's
// SD is the larger of that and the SD of d in the fit linearized in all five unknowns (d c / d d = -s omega): the
// first-order information, which turns all taken at one speed lack (omega, omega/v and omega v proportional),
// where the SSR profile still finds a minimum from second-order terms that model errors move. The joint fit is the
// estimate once ready and once it explains the course better than the restricted one by more than chance
// (likelihood ratio above kLrGate), the restricted one otherwise; ready: SD below ready_sd_s, the minimum inside the range,
// min_pairs rows, and the fit explaining half of the course's variance (straight driving tells nothing: no
// estimate, the configured value is used). (l_x, k) and their SDs come from the joint fit (linearized). The sums
// grow with every row, so the same estimate is the start-up one and its online refinement. A fix whose speed and
// course repeat the previous fix's exactly (a fused location held between updates) carries no new course and is
// skipped. Units: s, rad, rad/s, m, rad per m/s^2.
#pragma once

#include <deque>
#include <vector>

#include "phonenav/types.hpp"

namespace phonenav {

struct TimeOffsetOptions {
  double min_s = -1.0, max_s = 3.0;  // the range searched
  double step_s = 0.04;              // grid spacing (the minimum refined by a parabola)
  double min_speed = 3.0;            // m/s: course pairs below this are skipped
  double max_pair_dt = 3.0;          // s: consecutive course fixes further apart are not in one segment
  double segment_max_s = 30.0;       // s: a segment's longest span (the gyro's random walk within it)
  double min_row_dt_s = 0.45;        // s: fixes closer than this to the segment's previous row are skipped
  double ready_sd_s = 0.1;           // s: the estimate is used once its SD is below this
  double min_pairs = 30;             // rows (fixes used)
  double gravity_tau_s = 10.0;       // s: low-pass of the specific force (straight driving) for the vertical
  // The lever arm and the slip in the fit (fit_lever_arm false: the two terms are left out, d alone).
  bool fit_lever_arm = true;
  double rate_half_window_s = 0.2;   // s: omega at a fix is the mean rate over its described time +- this
  double lever_prior_m = 0.0;        // m: the prior forward lever arm (pseudo.lever_arm_x_m)
  double lever_prior_sd_m = 2.0;     // m (pseudo.lever_arm_sd_m)
  double slip_prior = 0.0;           // rad per m/s^2: the prior slip
  double slip_prior_sd = 5.0 * kDeg / 9.80665;  // rad per m/s^2 (pseudo.side_slip_sd_deg_per_g)
};

class TimeOffsetEstimator {
 public:
  explicit TimeOffsetEstimator(const TimeOffsetOptions& o = {});

  /// Every IMU sample, in time order (raw phone-frame samples).
  void add_imu(const ImuSample& s);
  /// Every GNSS fix, in stamp order (only speed and course are used).
  void add_fix(const GnssFix& f);
  /// The phone moved relative to the car (a handling event): the gyro's rate about the old vertical is not the
  /// car's turn. Drops the IMU history, the pairs waiting for it and the previous fix, and re-seeds the vertical;
  /// the fit so far is kept. The caller feeds nothing while the phone moves and calls this before feeding again.
  void interrupt();

  bool ready() const { return ready_; }
  double estimate() const { return est_; }  // s (NaN before any fit)
  double sd() const { return sd_; }         // s (NaN before any fit)
  long pairs() const { return n_; }
  /// The estimate is the joint fit's (l_x and k free); false: the restricted fit's (l_x and k at their priors),
  /// used until the joint fit is ready.
  bool joint() const { return joint_; }
  /// The forward lever arm (m) and the slip (rad per m/s^2) of the fit at the estimate, with their SDs; the priors'
  /// values before any fit. Meaningful once ready().
  double lever_arm() const { return lx_; }
  double lever_arm_sd() const { return lx_sd_; }
  double slip() const { return k_; }
  double slip_sd() const { return k_sd_; }

 private:
  struct Row {
    double t, c, v;  // stamp, course unwrapped from the segment's first fix (rad), speed
    long seg;        // the segment it belongs to
  };
  static constexpr double kRefSpeed = 10.0;  // m/s: a row's weight is (v / kRefSpeed)^2
  static constexpr double kLrGate = 9.21;    // chi-square(2) 99 %: the joint fit's likelihood-ratio test
  using Mat4 = Eigen::Matrix4d;
  using Vec4 = Eigen::Vector4d;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  /// One segment's sums per grid cell (regressors x = (Y(t - d) - Y_0, t - t_0, omega/v, -omega v, omega), course
  /// c; the last, d c / d d up to the scale, only for the linearized covariance).
  struct Sums {
    std::vector<Mat5> xx;
    std::vector<Vec5> x, xc;
    std::vector<double> y0;  // Y(t_0 - d) of the segment's first row, per cell
    double n = 0.0, w = 0.0, c = 0.0, cc = 0.0, t0 = 0.0;  // rows, their weight, weighted sums of c, c^2
    void reset(std::size_t cells);
    /// Adds cell j's rows centred on their weighted means (the segment's intercept eliminated) to A and z:
    /// xx - x x^T / w, xc - x c / w (A: lower triangle). Nothing for fewer than two rows.
    void add_centred(std::size_t j, Mat5& A, Vec5& z) const;
    double centred_cc() const { return n >= 2.0 ? cc - c * c / w : 0.0; }
  };
  void close_segment();
  void evaluate(const Row& r);
  void refit();
  bool integrals(double t, std::vector<double>& y) const;

  TimeOffsetOptions o_;
  std::vector<double> grid_, ya_;
  int m_ = 0;                      // the rate's half window in grid steps (integrals over the grid widened by m_)
  std::vector<Mat5> M_;            // per grid cell: the closed segments' centred normal matrix of x
  std::vector<Vec5> z_;            // and their right-hand side (centred x times c)
  std::vector<Mat5> A_;            // refit's scratch: every segment's centred sums, per cell
  std::vector<Vec5> Az_;
  double scc_ = 0.0;               // the closed segments' centred sum of c^2
  double segs_ = 0.0;              // segments with at least two rows (closed)
  Sums open_;                      // the segment being filled
  long open_seg_ = -1, seg_ = 0;   // the open segment's id; the id of the segment new fixes join
  double seg_t0_ = 0.0, c_unwrapped_ = 0.0, last_row_t_ = -1e300;
  long n_ = 0;
  // IMU history: time and the running integral of omega . u_down (rad), back to max_s + max_pair_dt.
  std::deque<std::pair<double, double>> hist_;
  double last_t_ = kNaN, y_ = 0.0;
  Vec3 f_lp_ = Vec3::Zero();
  bool have_f_ = false;
  Vec3 w_last_ = Vec3::Zero();
  std::deque<Row> queue_;  // rows waiting for the IMU to reach t - min_s
  GnssFix prev_;
  bool have_prev_ = false;
  bool ready_ = false;
  double est_ = kNaN, sd_ = kNaN;
  double lx_ = 0.0, lx_sd_ = kNaN, k_ = 0.0, k_sd_ = kNaN;
  bool joint_ = false;
};

}  // namespace phonenav
