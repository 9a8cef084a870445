// The yaw bank: the paper's marginalized particle filter over the phone's unknown yaw (Section IV.B). At
// initialization K hypotheses start from the same initial state (initializer.hpp) with phone yaws 2 pi j / K apart
// (finer for sparse fixes), each a full filter; every measurement scores each one (Filter::log_likelihood), their
// normalized likelihoods are the weights. The bank ends when one hypothesis (with those converged to its mount)
// holds bank.weight_threshold after bank.min_time_s and bank.min_fixes, or at bank.max_time_s of driving (the
// time-out); the winner continues alone. Private to the navigator (src/nav/).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "hypothesis.hpp"
#include "initializer.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/so3.hpp"

namespace phonenav::nav {

/// The `bank` section of FilterConfig (defaults there; build with from()).
struct YawBankOptions {
  int size = 0;                    // hypotheses (bank.hypotheses; the standard filter: 1 unless set)
  double weight_threshold = 0.0;   // the winner's weight share that settles the bank
  double min_time_s = 0.0;         // s: not settled before
  double min_fixes = 0;            // GNSS fixes applied before it settles
  double max_time_s = 0.0;         // s of driving: the time-out
  double prune_weight = 0.0;       // hypotheses below this weight stop (not the most likely)
  int force_hypothesis = -1;       // >= 0: run only this one (the smoother re-runs the winner)
  double cov_period = 0.0;         // s: each filter's covariance span (Filter::cov_period; imu.cov_rate_hz)
  static YawBankOptions from(const FilterConfig& c) {
    YawBankOptions o;
    o.size = c.bank_size;
    o.weight_threshold = c.bank_weight_threshold;
    o.min_time_s = c.bank_min_time_s;
    o.min_fixes = c.bank_min_fixes;
    o.max_time_s = c.bank_max_time_s;
    o.prune_weight = c.bank_prune_weight;
    o.force_hypothesis = c.bank_force_hypothesis;
    o.cov_period = c.cov_rate_hz > 0.0 ? 1.0 / c.cov_rate_hz : 0.0;
    return o;
  }
};

template <class L>
class YawBank {
 public:
  static constexpr double kSparseFixInterval = 5.0;  // s: fixes further apart get a finer bank (size)

  YawBank() = default;
  explicit YawBank(const YawBankOptions& o) : opt_(o) {}

  /// The number of hypotheses for fixes T = median_fix_interval apart (0: unknown). Sparse fixes: a hypothesis half
  /// a spacing off drifts sideways between fixes for as long as they are apart (NHC along the wrong axis), so the
  /// spacing shrinks with the fix interval beyond kSparseFixInterval. Seen at 0.1 Hz: with 8 hypotheses (22.5 deg
  /// from the truth at worst, 10 s between fixes) the bank's winner ran 607 m RMS off (seed 10); with 16, 3.2 m.
  /// At 1 Hz and 0.2 Hz K is unchanged.
  int size(double median_fix_interval) const {
    int K = (L::has_mount || opt_.size > 0) ? std::max(1, opt_.size) : 1;
    if (K > 1) {
      const double T = median_fix_interval;
      if (T > 1.25 * kSparseFixInterval) K = std::min(4 * K, static_cast<int>(std::ceil(K * T / kSparseFixInterval)));
    }
    return K;
  }

  /// The hypotheses from the initial state at t_now, K of them (size()); a bank of one is finished at once.
  void start(const InitialState& st, int K, double t_now) {
    const double spacing = 2.0 * kPi / K;
    const double yaw_sd = K > 1 ? 0.433 * spacing : 3.0 * kDeg;
    hyps_.clear();
    for (int j = 0; j < K; ++j) {
      if (opt_.force_hypothesis >= 0 && j != opt_.force_hypothesis) continue;
      Hypothesis<L> h;
      h.initial_yaw = wrap_pi(j * spacing);
      Nominal& x = h.f.x;
      x.nav.lat = st.x.nav.lat;
      x.nav.lon = st.x.nav.lon;
      x.nav.h = st.x.nav.h;
      x.nav.v_ts_t = st.x.nav.v_ts_t;
      x.nav.C_t_s = Rz(h.initial_yaw) * st.C_level;
      x.C_b_s = st.C_t_b.transpose() * x.nav.C_t_s;
      x.l_b = st.x.l_b;
      // Exactly symmetric from the start (the products in initial_covariance, C_s_t (P_tb + P_ts) C_t_s, are so
      // only to rounding).
      h.f.set_covariance(initial_covariance<L>(st, x.nav.C_t_s, yaw_sd));
      h.f.cov_period = opt_.cov_period;
      hyps_.push_back(std::move(h));
    }
    if (hyps_.empty()) throw ConfigError("bank.force_hypothesis is not below bank.hypotheses");
    weights_.assign(hyps_.size(), 1.0 / hyps_.size());
    best_ = 0;
    result_.ran = hyps_.size() > 1;
    result_.size = K;
    result_.start_time = t_now;
    fixes_ = 0;
    running_ = hyps_.size() > 1;
    if (!running_) {
      finish(0, false, t_now);
      if (opt_.force_hypothesis >= 0) winner_index_ = opt_.force_hypothesis;
    }
  }

  /// The weights from the hypotheses' likelihoods at the end of an epoch, the pruning, and the decision.
  void update(double t) {
    if (!running_) return;
    double lmax = -std::numeric_limits<double>::infinity();
    for (const auto& h : hyps_)
      if (h.active) lmax = std::max(lmax, h.f.log_likelihood);
    double total = 0.0;
    for (std::size_t j = 0; j < hyps_.size(); ++j) {
      weights_[j] = hyps_[j].active ? std::exp(hyps_[j].f.log_likelihood - lmax) : 0.0;
      total += weights_[j];
    }
    int jbest = 0;
    for (std::size_t j = 0; j < hyps_.size(); ++j) {
      weights_[j] /= total;
      if (weights_[j] > weights_[jbest]) jbest = static_cast<int>(j);
    }
    for (std::size_t j = 0; j < hyps_.size(); ++j)
      if (hyps_[j].active && weights_[j] < opt_.prune_weight && static_cast<int>(j) != jbest) hyps_[j].active = false;
    best_ = jbest;
    const double elapsed = t - result_.start_time;
    // Hypotheses that started apart but have converged to the winner's solution (mount within 3 deg) are the same
    // answer: their weight counts for the winner. Otherwise two neighbours of the true yaw split the weight (seen:
    // 0.966 + 0.03 with the mount known to 0.4 deg) and the bank never reaches the threshold.
    double share = weights_[jbest];
    if constexpr (L::has_mount) {
      for (std::size_t j = 0; j < hyps_.size(); ++j)
        if (static_cast<int>(j) != jbest && hyps_[j].active &&
            rotation_angle_between(hyps_[j].f.x.C_b_s, hyps_[jbest].f.x.C_b_s) < 3.0 * kDeg)
          share += weights_[j];
    }
    if (elapsed >= opt_.min_time_s && fixes_ >= opt_.min_fixes && share >= opt_.weight_threshold)
      finish(jbest, true, t);
    else if (elapsed - paused_ >= opt_.max_time_s)  // the time-out counts driving only
      finish(jbest, false, t);
  }

  /// A standstill tells the bank nothing: its time-out counts driving.
  void pause(double dt) {
    if (running_) paused_ += dt;
  }
  /// A GNSS fix applied to the hypotheses (bank.min_fixes).
  void fix_applied() {
    if (running_) ++fixes_;
  }

  bool running() const { return running_; }
  std::vector<Hypothesis<L>>& hypotheses() { return hyps_; }
  const std::vector<Hypothesis<L>>& hypotheses() const { return hyps_; }
  int best() const { return best_; }                  // the most likely hypothesis (-1 before start)
  int winner_index() const { return winner_index_; }  // the winner's index in the bank as started
  const std::vector<double>& weights() const { return weights_; }
  const BankResult& result() const { return result_; }

 private:
  void finish(int j, bool settled, double t) {
    running_ = false;
    result_.settled = settled || hyps_.size() == 1;
    result_.winner = j;
    result_.winner_initial_yaw = hyps_[j].initial_yaw;
    result_.winner_weight = hyps_.size() == 1 ? 1.0 : weights_[j];
    result_.end_time = t;
    result_.final_weights = weights_;
    Hypothesis<L> keep = std::move(hyps_[j]);
    keep.f.ekf.compute_likelihood = false;  // only the bank's weights use it
    hyps_.clear();
    hyps_.push_back(std::move(keep));
    weights_.assign(1, 1.0);
    best_ = 0;
    winner_index_ = j;
  }

  YawBankOptions opt_;
  std::vector<Hypothesis<L>> hyps_;
  std::vector<double> weights_;
  int best_ = -1;
  int winner_index_ = -1;
  bool running_ = false;
  BankResult result_;
  double paused_ = 0.0;  // s of standstill while the bank ran
  long fixes_ = 0;       // GNSS fixes applied while the bank ran (bank.min_fixes)
};

}  // namespace phonenav::nav
