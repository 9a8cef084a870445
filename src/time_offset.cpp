// GNSS time-offset estimator; equations in include/phonenav/time_offset.hpp.
#include "phonenav/time_offset.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

namespace phonenav {

TimeOffsetEstimator::TimeOffsetEstimator(const TimeOffsetOptions& o) : o_(o) {
  const int n = std::max(3, static_cast<int>(std::lround((o_.max_s - o_.min_s) / o_.step_s)) + 1);
  grid_.resize(n);
  for (int j = 0; j < n; ++j) grid_[j] = o_.min_s + (o_.max_s - o_.min_s) * j / (n - 1);
  const double h = (o_.max_s - o_.min_s) / (n - 1);
  m_ = o_.fit_lever_arm ? std::max(1, static_cast<int>(std::lround(o_.rate_half_window_s / h))) : 0;
  M_.assign(n, Mat5::Zero());
  z_.assign(n, Vec5::Zero());
  open_.reset(grid_.size());
  lx_ = o_.lever_prior_m;
  k_ = o_.slip_prior;
}

void TimeOffsetEstimator::add_imu(const ImuSample& s) {
  if (!s.f_is_s.allFinite() || !s.omega_is_s.allFinite()) return;
  const double dt = std::isfinite(last_t_) ? s.time - last_t_ : 0.0;
  if (std::isfinite(last_t_) && !(dt > 0.0)) return;
  // The vertical from the specific force of straight driving only: in a turn the centripetal acceleration tilts it
  // by up to ~20 deg, and a low-pass lagging that tilt through the turn scales the rate about it unevenly, which
  // reads as a time shift (0.05-0.1 s on simulated drives).
  if (!have_f_) {
    f_lp_ = s.f_is_s;
    have_f_ = true;
  } else if (s.omega_is_s.norm() < 3.0 * kDeg) {
    f_lp_ += (s.f_is_s - f_lp_) * (dt / (o_.gravity_tau_s + dt));
  }
  if (dt > 0.5) {  // an IMU gap: the integral does not bridge it
    hist_.clear();
  } else if (dt > 0.0 && f_lp_.norm() > 1.0) {
    const Vec3 u_down = -f_lp_.normalized();  // the specific force of a car points up
    y_ += 0.5 * (w_last_ + s.omega_is_s).dot(u_down) * dt;
  }
  w_last_ = s.omega_is_s;
  last_t_ = s.time;
  hist_.emplace_back(s.time, y_);
  const double hw = m_ * (grid_[1] - grid_[0]);  // the rate's half window
  const double keep = o_.max_s - o_.min_s + 2.0 * hw + o_.max_pair_dt + 2.0;
  while (!hist_.empty() && hist_.front().first < s.time - keep) hist_.pop_front();
  while (!queue_.empty() && queue_.front().t - o_.min_s + hw <= s.time) {
    evaluate(queue_.front());
    queue_.pop_front();
  }
}

void TimeOffsetEstimator::add_fix(const GnssFix& f) {
  if (!f.has_course() || !f.has_speed() || f.speed < o_.min_speed) {
    have_prev_ = false;
    return;
  }
  // A fused location held between updates repeats speed and course bit for bit: no new course.
  if (have_prev_ && f.course == prev_.course && f.speed == prev_.speed) return;
  // A segment: fixes at most max_pair_dt apart, course changes below 60 deg, over at most segment_max_s. Its
  // course is unwrapped from its first fix; its own intercept takes the mount's yaw and the heading's error.
  const double dc = have_prev_ ? wrap_pi(f.course - prev_.course) : 0.0;
  const bool joins = have_prev_ && f.time > prev_.time && f.time - prev_.time <= o_.max_pair_dt &&
                     std::abs(dc) < 60.0 * kDeg && f.time - seg_t0_ <= o_.segment_max_s;
  if (joins) {
    c_unwrapped_ += dc;
  } else {
    ++seg_;
    seg_t0_ = f.time;
    c_unwrapped_ = 0.0;
  }
  // At most a row per min_row_dt_s: fixes at 10 Hz repeat a fused course's error, and each row costs a pass over
  // the grid.
  if (!joins || f.time - last_row_t_ >= o_.min_row_dt_s) {
    queue_.push_back({f.time, c_unwrapped_, f.speed, seg_});
    last_row_t_ = f.time;
  }
  prev_ = f;
  have_prev_ = true;
}

void TimeOffsetEstimator::Sums::reset(std::size_t cells) {
  xx.assign(cells, Mat5::Zero());
  x.assign(cells, Vec5::Zero());
  xc.assign(cells, Vec5::Zero());
  y0.assign(cells, 0.0);
  n = w = c = cc = t0 = 0.0;
}

void TimeOffsetEstimator::Sums::add_centred(std::size_t j, Mat5& A, Vec5& z) const {
  if (n < 2.0) return;
  A += xx[j] - x[j] * x[j].transpose() / w;
  z += xc[j] - x[j] * (c / w);
}

void TimeOffsetEstimator::close_segment() {
  if (open_.n >= 2.0) {
    for (std::size_t j = 0; j < grid_.size(); ++j) open_.add_centred(j, M_[j], z_[j]);
    scc_ += open_.centred_cc();
    segs_ += 1.0;
  }
  open_.reset(grid_.size());
}

void TimeOffsetEstimator::interrupt() {
  hist_.clear();
  queue_.clear();
  close_segment();
  open_seg_ = -1;
  have_prev_ = false;
  have_f_ = false;
  last_t_ = kNaN;
}

bool TimeOffsetEstimator::integrals(double t, std::vector<double>& y) const {
  // y[j] = Y(t - e_j) over the grid widened by m_ steps each side, e_j = grid[0] + (j - m_) h: times decreasing
  // with j, found by one search and a walk back through the history.
  const std::size_t n = grid_.size() + 2 * static_cast<std::size_t>(m_);
  const double h = grid_[1] - grid_[0];
  const double e0 = grid_[0] - m_ * h, e1 = grid_.back() + m_ * h;
  y.resize(n);
  if (hist_.size() < 2 || t - e1 < hist_.front().first || t - e0 > hist_.back().first) return false;
  std::size_t i = static_cast<std::size_t>(
      std::lower_bound(hist_.begin(), hist_.end(), t - e0,
                       [](const std::pair<double, double>& a, double v) { return a.first < v; }) -
      hist_.begin());
  for (std::size_t j = 0; j < n; ++j) {
    const double tj = t - (e0 + static_cast<double>(j) * h);
    while (i > 0 && hist_[i - 1].first >= tj) --i;  // hist_[i] is the first sample at or after tj
    if (i == 0) {
      y[j] = hist_[0].second;
      continue;
    }
    const auto& a = hist_[i - 1];
    const auto& b = hist_[i];
    y[j] = a.second + (tj - a.first) / (b.first - a.first) * (b.second - a.second);
  }
  return true;
}

void TimeOffsetEstimator::evaluate(const Row& row) {
  if (!integrals(row.t, ya_)) return;  // all lags or none
  if (row.seg != open_seg_) {
    close_segment();
    open_seg_ = row.seg;
    open_.t0 = row.t;
    for (std::size_t j = 0; j < grid_.size(); ++j) open_.y0[j] = ya_[j + static_cast<std::size_t>(m_)];
  }
  const double h = grid_[1] - grid_[0];
  const double inv2hw = m_ > 0 ? 1.0 / (2.0 * m_ * h) : 0.0;
  const double T = row.t - open_.t0;
  // Weighted by the course's precision, which the speed sets (course noise = velocity noise / speed): unweighted,
  // the slow turns that carry most of the lever arm's signal carry their larger noise into the estimate, and the
  // SDs came out 2.4 times too small (simulated drives with a lever arm and side-slip).
  const double wt = std::pow(row.v / kRefSpeed, 2);
  for (std::size_t j = 0; j < grid_.size(); ++j) {
    const std::size_t c = j + static_cast<std::size_t>(m_);  // the widened index of grid[j]
    Vec5 x;
    x(0) = ya_[c] - open_.y0[j];
    x(1) = T;
    if (m_ > 0) {
      // The mean rate over the described time +- the half window (index c - m_: later, c + m_: earlier).
      const double w = (ya_[c - m_] - ya_[c + m_]) * inv2hw;
      x(2) = w / row.v;
      x(3) = -w * row.v;
      x(4) = w;
    } else {
      x(2) = x(3) = x(4) = 0.0;
    }
    open_.xx[j].selfadjointView<Eigen::Lower>().rankUpdate(x, wt);
    open_.x[j] += wt * x;
    open_.xc[j] += (wt * row.c) * x;
  }
  open_.n += 1.0;
  open_.w += wt;
  open_.c += wt * row.c;
  open_.cc += wt * row.c * row.c;
  ++n_;
  // Every other row until the estimate is ready, then every 30th: the online refinement of a sum that changes slowly.
  if (n_ % (ready_ ? 30 : 2) == 0) refit();
}

namespace {

/// The minimum of an SSR profile over the grid: the parabola through it and its neighbours (est, SD with s^2 =
/// SSR_min / (rows - dof)); false when the minimum is on the grid's edge or the profile is not curved there.
struct Profile {
  int jb = 0;
  double est = kNaN, sd = kNaN, off = 0.0, ssr_min = kNaN;
  bool interior = false;
};
Profile minimum(const std::vector<double>& ssr, const std::vector<double>& grid, double rows, double dof) {
  Profile p;
  const int n = static_cast<int>(ssr.size());
  for (int j = 1; j < n; ++j)
    if (ssr[j] < ssr[p.jb]) p.jb = j;
  p.est = grid[p.jb];
  p.ssr_min = ssr[p.jb];
  if (p.jb == 0 || p.jb == n - 1 || rows < 3.0) return p;
  const double a = ssr[p.jb - 1], b = ssr[p.jb], c = ssr[p.jb + 1];
  const double den = a - 2.0 * b + c;
  if (!(den > 0.0)) return p;
  const double h = grid[1] - grid[0];
  p.off = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
  p.est = grid[p.jb] + p.off * h;
  p.ssr_min = std::max(b - 0.25 * (a - c) * p.off, 0.0);
  const double s2 = p.ssr_min / std::max(1.0, rows - dof);
  p.sd = std::sqrt(2.0 * s2 / (den / (h * h)));
  p.interior = true;
  return p;
}

}  // namespace

void TimeOffsetEstimator::refit() {
  const int n = static_cast<int>(grid_.size());
  Vec4 lam = Vec4::Zero(), th0 = Vec4::Zero();
  th0(2) = o_.lever_prior_m;
  th0(3) = o_.slip_prior;
  // The closed segments' sums and the open one's, centred: once per cell for both fits and the linearized SDs.
  const double scc = open_.n >= 2.0 ? scc_ + open_.cc - open_.c * open_.c / open_.w : scc_;
  const double segs = segs_ + (open_.n >= 2.0 ? 1.0 : 0.0);
  const double rows = static_cast<double>(n_);
  A_.resize(grid_.size());
  Az_.resize(grid_.size());
  for (int j = 0; j < n; ++j) {
    A_[j] = M_[j];
    Az_[j] = z_[j];
    open_.add_centred(j, A_[j], Az_[j]);
    A_[j] = A_[j].selfadjointView<Eigen::Lower>();
  }
  // Two fits per grid cell. Restricted: l_x and k at their priors' means, only the scale and the rate free
  // (c' = c - l0 u - k0 w); precise, but biased by -(l_x - l0)/v + (k - k0) v. Joint: l_x and k free under their
  // priors (penalized least squares, SSR = c0 - r^T A^-1 r with A = M + diag(lam), r = z + lam th0).
  std::vector<double> ssr2(n, scc), ssr4(n, scc);
  std::vector<Vec4> th(n, Vec4::Zero());
  const Eigen::Vector2d t23 = th0.tail<2>();
  for (int j = 0; j < n; ++j) {
    const Mat4 A = A_[j].topLeftCorner<4, 4>();
    const Vec4 z = Az_[j].head<4>();
    const Eigen::Vector2d r2 = z.head<2>() - A.topRightCorner<2, 2>() * t23;
    const double cc2 = scc - 2.0 * t23.dot(z.tail<2>()) + t23.dot(A.bottomRightCorner<2, 2>() * t23);
    const double det = A(0, 0) * A(1, 1) - A(0, 1) * A(0, 1);
    if (det > 1e-12 * (A(0, 0) * A(1, 1) + 1e-300))
      ssr2[j] = cc2 - (A(1, 1) * r2(0) * r2(0) - 2.0 * A(0, 1) * r2(0) * r2(1) + A(0, 0) * r2(1) * r2(1)) / det;
  }
  const Profile p2 = minimum(ssr2, grid_, rows, segs + 2.0);  // an intercept per segment, the scale, the rate
  // The priors weigh against the rows' own noise, lambda = s^2 / prior_sd^2 with s^2 the restricted fit's residual
  // variance (per unit weight; it also holds what the restriction leaves unexplained, which only widens the
  // priors): where the drive cannot tell d from l_x and k (turns all at one speed) the joint fit's d then carries
  // their priors' uncertainty instead of a guess.
  const double s2r = p2.interior ? p2.ssr_min / std::max(1.0, rows - (segs + 2.0)) : kNaN;
  if (m_ > 0 && std::isfinite(s2r) && s2r > 0.0) {
    lam(2) = s2r / (o_.lever_prior_sd_m * o_.lever_prior_sd_m);
    lam(3) = s2r / (o_.slip_prior_sd * o_.slip_prior_sd);
    const double c0 = scc + th0.dot(lam.cwiseProduct(th0));
    for (int j = 0; j < n; ++j) {
      Mat4 A = A_[j].topLeftCorner<4, 4>();
      A.diagonal() += lam;
      const Vec4 r = Az_[j].head<4>() + lam.cwiseProduct(th0);
      const Eigen::LDLT<Mat4> ldlt(A);
      if (ldlt.info() == Eigen::Success && ldlt.isPositive() && ldlt.rcond() > 1e-14) {
        th[j] = ldlt.solve(r);
        ssr4[j] = c0 - r.dot(th[j]);
      }
    }
  }
  const Profile p4 = lam(2) > 0.0 ? minimum(ssr4, grid_, rows, segs + 4.0) : Profile{};
  // Ready: enough rows, a tight fit, and the gyro explaining most of the course's changes.
  const auto ok = [&](const Profile& p) {
    return p.interior && rows >= o_.min_pairs && p.sd < o_.ready_sd_s && p.ssr_min < 0.5 * scc;
  };
  // The joint fit only where the data ask for it: its residual below the restricted fit's by more than the 99 %
  // point of chi-square(2) (a likelihood-ratio test of l_x, k at their priors). On drives whose phone sits on the
  // axle the restricted fit is exact and four times as precise (ideal simulated drives: 0.01 against 0.04 s).
  const double s2j = p4.interior ? p4.ssr_min / std::max(1.0, rows - (segs + 4.0)) : kNaN;
  joint_ = ok(p4) && p2.ssr_min - p4.ssr_min > kLrGate * s2j;
  const Profile& p = joint_ ? p4 : p2;
  ready_ = ok(p);
  est_ = p.est;
  sd_ = p.interior ? p.sd : kNaN;
  lx_ = o_.lever_prior_m;
  k_ = o_.slip_prior;
  lx_sd_ = k_sd_ = kNaN;
  if (p4.interior) {
    // (l_x, k) at the joint fit's d^ (interpolated like d^). Their SDs and d's from the fit linearized in all five
    // (scale, rate, l_x, k, d; d c / d d = -scale omega): the first-order information only. Where the turns were
    // all taken at one speed, omega/v, omega v and omega are collinear and these SDs are the priors', while the
    // SSR profile's curvature still finds a minimum from second-order terms, which model errors move (seen on
    // synthetic drives at a constant 15 m/s: 0.1-0.17 s off with a profile SD of 0.05-0.07 s).
    const double h = grid_[1] - grid_[0];
    const int jb = p4.jb;
    const Vec4 slope = (th[jb + 1] - th[jb - 1]) / (2.0 * h);
    const Vec4 at = th[jb] + p4.off * h * slope;
    Vec5 D = Vec5::Ones();
    D(4) = -th[jb](0);
    Mat5 A = D.asDiagonal() * A_[jb] * D.asDiagonal();
    A.diagonal().head<4>() += lam;
    const Eigen::LDLT<Mat5> ldlt(A);
    lx_ = at(2);
    k_ = at(3);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
      const Mat5 C = s2j * ldlt.solve(Mat5::Identity());
      lx_sd_ = std::sqrt(std::max(C(2, 2), 0.0));
      k_sd_ = std::sqrt(std::max(C(3, 3), 0.0));
      if (joint_) sd_ = std::max(sd_, std::sqrt(std::max(C(4, 4), 0.0)));
    } else if (joint_) {
      sd_ = kNaN;
    }
    if (joint_ && !(sd_ < o_.ready_sd_s)) {
      // The joint fit is not ready after all: the restricted one stands.
      joint_ = false;
      ready_ = ok(p2);
      est_ = p2.est;
      sd_ = p2.interior ? p2.sd : kNaN;
    }
  }
}

}  // namespace phonenav
