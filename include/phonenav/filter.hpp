// One error-state filter over one hypothesis: nominal state + generic EKF, the propagation (mechanization,
// then its linearization) and the application of measurement models. Scheduling (which model when, the
// initialization and the yaw-hypothesis bank) is the navigator's job, not this class's.
#pragma once

#include <algorithm>
#include <array>
#include <utility>

#include "phonenav/config.hpp"
#include "phonenav/ekf.hpp"
#include "phonenav/error_dynamics.hpp"
#include "phonenav/error_state.hpp"
#include "phonenav/fast_math.hpp"
#include "phonenav/fast_predict.hpp"
#include "phonenav/mechanization.hpp"
#include "phonenav/models/linearization.hpp"
#include "phonenav/types.hpp"

namespace phonenav {

/// Per-model counters.
struct ModelCounter {
  long updates = 0;
  long rejected = 0;
  double nis_sum = 0.0;
  long rejected_run = 0;   // consecutive rejections up to now (0 after an applied update)
  long longest_rejected_run = 0;
  long reaccepted = 0;     // updates forced through after a run of rejections (gnss.reaccept_after)
};

enum class Model : int { Position = 0, Speed, Course, Nhc, Roll, Zupt, Zaru, VehicleSpeed, kCount };
inline const char* model_name(Model m) {
  switch (m) {
    case Model::Position: return "gnss_position";
    case Model::Speed: return "gnss_speed";
    case Model::Course: return "gnss_course";
    case Model::Nhc: return "nhc";
    case Model::Roll: return "zero_roll";
    case Model::Zupt: return "zero_velocity";
    case Model::Zaru: return "zero_rotation";
    case Model::VehicleSpeed: return "vehicle_speed";
    default: return "?";
  }
}

/// A covariance edit that is neither a Kalman predict nor an update (Filter's named operations below).
enum class CovEdit {
  Inflate,  // P widened (a fix re-accepted after a run of rejections, a mount kept after handling)
  Reset,    // part of the state re-initialized (the mount after the phone was handled): nothing carries across
};

/// Receives what a backward (smoothing) pass needs, when attached to a filter. Calls are made only when a
/// recorder is attached, so the forward filter pays nothing otherwise.
template <int N>
struct StepRecorder : UpdateObserver<N> {
  using MatN = Eigen::Matrix<double, N, N>;
  virtual ~StepRecorder() = default;
  /// After the covariance predict over one IMU interval, or one deferred span of them (Filter::cov_period), ending
  /// at t1: the predicted nominal and covariance at t1 and the transition matrix Phi over it.
  virtual void on_predict(double t1, const Nominal& prior, const MatN& P_prior, const MatN& Phi) = 0;
  /// At the end of an epoch (after every update at t): the posterior nominal and covariance. May come twice for one
  /// epoch (a late GNSS fix applied after the epoch was emitted): the last call is what the next predict starts from.
  virtual void on_epoch_end(double t, const Nominal& post, const MatN& P_post) = 0;
  /// Whether the epoch ending at t needs P brought to it (Filter::cov_period): a deferred span is otherwise
  /// carried on and that epoch gets no on_epoch_end. Default: every epoch.
  virtual bool wants_covariance(double /*t*/) { return true; }
  /// Each applied update between on_predict and the next one (UpdateObserver, ekf.hpp); ignored by default.
  void on_update(int, const double*, int, const int*, const double*, const double*) override {}
  /// A covariance edit (CovEdit) at the current epoch, after its on_predict: P^+ of the epoch then differs from
  /// P^- by more than the reported updates.
  virtual void on_covariance_edit(CovEdit) {}
};

template <class L>
class Filter {
 public:
  static constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  Nominal x;
  ErrorStateEkf<N> ekf;
  double log_likelihood = 0.0;  // sum over applied and gated updates (the bank's score)
  std::array<ModelCounter, static_cast<int>(Model::kCount)> counters{};
  long epochs = 0;
  StepRecorder<N>* recorder = nullptr;
  /// false (default): the fast path (fast_predict.hpp, ErrorStateEkf::update, in-place correction).
  /// true: the straightforward dense reference (mechanize_reference, error_dynamics_F + discretize +
  /// predict_dense, update_dense, boxplus); the two agree to rounding (tests/test_fast_vs_dense.cpp).
  bool dense_reference = false;

  /// Deferred covariance propagation (config `imu.cov_rate_hz`): > 0 propagates P over spans of at least this
  /// many seconds, while every IMU interval is still mechanized. Phi over a span is linearized at the span's start
  /// (the nominal and Earth terms there) with the span's mean specific force resolved in t, and Qd integrates the
  /// span: the same first-order model as a filter run at the span's rate. 0 (default): every interval. An
  /// attached recorder gets one on_predict per span (its Phi). P is brought to the current epoch before any
  /// update (apply) and by flush_predict(); current_P() gives it without committing the span.
  double cov_period = 0.0;

  /// Propagates over one IMU interval with raw samples s0 -> s1 (dt = s1.time - s0.time > 0).
  void propagate(const ImuSample& s0, const ImuSample& s1, const ProcessNoise& pn, const VecN& qc) {
    ImuPair p;
    p.f0 = s0.f_is_s - x.b_a;
    p.w0 = s0.omega_is_s - x.b_g;
    p.f1 = s1.f_is_s - x.b_a;
    p.w1 = s1.omega_is_s - x.b_g;
    p.dt = s1.time - s0.time;
    // Linearize at the start of the interval (the paper's Phi_k at z^_k|k and u~_k).
    const Vec3 f_mean = 0.5 * (p.f0 + p.f1);
    // Deferred unless the interval alone fills the span (an IMU at or below the covariance rate: the plain path).
    const bool defer = cov_period > 0.0 && (pend_dt_ > 0.0 || 1.5 * p.dt < cov_period);
    if (defer) {
      const EarthTerms e0 = earth_terms(x.nav);
      if (!(pend_dt_ > 0.0)) {
        pend_x_ = x;
        pend_e_ = e0;
        pend_pn_ = pn;
        pend_qc_ = qc;
        pend_cf_.setZero();
      }
      pend_cf_ += (x.nav.C_t_s * f_mean) * p.dt;
      pend_dt_ += p.dt;
      pend_t1_ = s1.time;
      trig_lat_ = x.nav.lat;
      trig_s_ = e0.sl;
      trig_c_ = e0.cl;
      if (dense_reference) mechanize_reference(x.nav, p);
      else mechanize(x.nav, p, e0);
      // Spans of the whole number of intervals nearest to cov_period (at an IMU rate <= 1/cov_period: every one).
      if (pend_dt_ >= cov_period - 0.5 * p.dt) flush_predict();
    } else if (dense_reference) {
      flush_predict();
      const MatN F = error_dynamics_F<L>(x, f_mean, pn);
      mechanize_reference(x.nav, p);
      MatN Phi, Qd;
      discretize<L>(F, qc, p.dt, Phi, Qd);
      ekf.predict_dense(Phi, Qd);
      if (recorder) recorder->on_predict(s1.time, x, ekf.P, Phi);
    } else {
      flush_predict();
      const EarthTerms e0 = earth_terms(x.nav);
      trig_lat_ = x.nav.lat;
      trig_s_ = e0.sl;
      trig_c_ = e0.cl;
      SparsePhi<L> phi;
      transition_sparse<L>(x, f_mean, pn, e0, p.dt, phi);
      mechanize(x.nav, p, e0);
      predict_sparse<L>(ekf.P, phi, qc, p.dt);
      if (recorder) recorder->on_predict(s1.time, x, ekf.P, phi.dense());
    }
    ++epochs;
  }

  /// Seconds of propagation not yet applied to P (deferred, see cov_period).
  double predict_pending() const { return pend_dt_; }

  /// Applies the deferred propagation, if any, to P.
  void flush_predict() {
    if (!(pend_dt_ > 0.0)) return;
    if (recorder) {
      MatN Phi;
      predict_span(ekf.P, &Phi);
      pend_dt_ = 0.0;
      recorder->on_predict(pend_t1_, x, ekf.P, Phi);
      return;
    }
    predict_span(ekf.P);
    pend_dt_ = 0.0;
  }

  /// P at the current epoch, the deferred propagation included, without committing it.
  MatN current_P() const {
    MatN P = ekf.P;
    if (pend_dt_ > 0.0) predict_span(P);
    return P;
  }

  /// Applies a linearized measurement; returns the EKF result. Gating threshold `gate` (NIS; <= 0 none).
  template <class Lin>
  UpdateResult apply(const Lin& m, double gate, Model which) {
    UpdateResult res;
    if (!m.valid) return res;
    flush_predict();
    constexpr int M = Lin::kRows, B = Lin::kBlocks;
    std::array<int, 3 * B> cols{};
    if (!block_columns(m, cols)) return res;  // the model touches a block this layout does not have
    VecN dx;
    ekf.observer = recorder;  // the smoother's recorder sees each applied update (ekf.hpp, UpdateObserver)
    if (dense_reference) res = ekf.template update_dense<M, 3 * B>(m.r, m.H, cols, m.R, gate, dx);
    else res = ekf.template update<M, 3 * B>(m.r, m.H, cols, m.R, gate, dx);
    if (res.applied) retract(dx);
    count(res, which);
    return res;
  }

  /// The error-state columns of a model's Jacobian blocks; false when the layout lacks one of them.
  template <class Lin>
  static bool block_columns(const Lin& m, std::array<int, 3 * Lin::kBlocks>& cols) {
    for (int b = 0; b < Lin::kBlocks; ++b) {
      const int base = L::index(m.blocks[b]);
      if (base < 0) return false;
      for (int k = 0; k < 3; ++k) cols[3 * b + k] = base + k;
    }
    return true;
  }

  /// x <- x (+) dx by the path in use (dense reference or in place).
  void retract(const VecN& dx) {
    if (dense_reference) x = boxplus<L>(x, dx);
    else boxplus_in_place(x, dx);
  }

  /// The model's counters and the likelihood for one update result.
  void count(const UpdateResult& res, Model which) {
    ModelCounter& c = counters[static_cast<int>(which)];
    log_likelihood += res.log_likelihood;
    if (res.applied) {
      ++c.updates;
      c.nis_sum += res.nis;
      c.rejected_run = 0;
    } else {
      ++c.rejected;
      c.longest_rejected_run = std::max(c.longest_rejected_run, ++c.rejected_run);
    }
  }

  /// Two measurements in one update (ErrorStateEkf::update_two: sequential processing at one linearization
  /// point, one pass over P, one retraction), e.g. NHC and zero roll. The second's blocks must be among the
  /// first's; otherwise, or when either is invalid, the two are applied one after the other.
  template <class Lin1, class Lin2>
  std::pair<UpdateResult, UpdateResult> apply_two(const Lin1& m1, double gate1, Model which1, const Lin2& m2,
                                                  double gate2, Model which2) {
    constexpr int M1 = Lin1::kRows, M2 = Lin2::kRows, B1 = Lin1::kBlocks, B2 = Lin2::kBlocks;
    constexpr int M = M1 + M2, K = 3 * B1;
    std::array<int, B2> where{};
    bool nested = m1.valid && m2.valid;
    for (int b = 0; b < B2 && nested; ++b) {
      where[b] = -1;
      for (int c = 0; c < B1; ++c)
        if (m1.blocks[c] == m2.blocks[b]) where[b] = c;
      nested = where[b] >= 0;
    }
    std::array<int, K> cols{};
    nested = nested && block_columns(m1, cols);
    if (!nested) {
      UpdateResult r1 = apply(m1, gate1, which1);
      return {r1, apply(m2, gate2, which2)};
    }
    flush_predict();
    Eigen::Matrix<double, M, 1> r;
    r << m1.r, m2.r;
    Eigen::Matrix<double, M, K> H = Eigen::Matrix<double, M, K>::Zero();
    H.template topRows<M1>() = m1.H;
    for (int b = 0; b < B2; ++b) H.template block<M2, 3>(M1, 3 * where[b]) = m2.H.template middleCols<3>(3 * b);
    Eigen::Matrix<double, M, M> R = Eigen::Matrix<double, M, M>::Zero();
    R.template topLeftCorner<M1, M1>() = m1.R;
    R.template bottomRightCorner<M2, M2>() = m2.R;
    VecN dx;
    UpdateResult r1, r2;
    ekf.observer = recorder;
    const int rows = dense_reference ? ekf.template update_two_dense<M, K>(r, H, cols, R, M1, gate1, gate2, dx, r1, r2)
                                     : ekf.template update_two<M, K>(r, H, cols, R, M1, gate1, gate2, dx, r1, r2);
    if (rows == 0) {  // the first gated out (or S not positive definite): the second alone, as sequentially
      count(r1, which1);
      return {r1, apply(m2, gate2, which2)};
    }
    retract(dx);
    count(r1, which1);
    count(r2, which2);
    return {r1, r2};
  }

  /// x <- x (+) dx in place (the same retraction as boxplus<L>, error_state.hpp; agrees to rounding). sin/cos of
  /// the latitude come from those of the last propagate by angle addition (the latitude has moved by ~1e-7 rad).
  void boxplus_in_place(Nominal& y, const VecN& dx) {
    double sl, cl;
    if (std::isfinite(trig_lat_)) {  // set by propagate
      fast::sincos_near(trig_s_, trig_c_, y.nav.lat - trig_lat_, y.nav.lat, sl, cl);
    } else {
      sl = std::sin(y.nav.lat);
      cl = std::cos(y.nav.lat);
    }
    const double d = 1.0 - earth::kE2 * sl * sl;
    const double sq = std::sqrt(d);
    const double R_N = earth::kA * (1.0 - earth::kE2) / (d * sq), R_E = earth::kA / sq;
    y.nav.lat += dx(L::R + 0) / (R_N + y.nav.h);
    y.nav.lon = fast::wrap_pi(y.nav.lon + dx(L::R + 1) / ((R_E + y.nav.h) * cl));
    y.nav.h -= dx(L::R + 2);
    y.nav.v_ts_t += dx.template segment<3>(L::V);
    y.nav.C_t_s = fast::exp_so3(dx.template segment<3>(L::PSI)) * y.nav.C_t_s;
    if constexpr (L::has_mount) y.C_b_s = y.C_b_s * fast::exp_so3(-Vec3(dx.template segment<3>(L::MNT)));
    y.b_a += dx.template segment<3>(L::BA);
    y.b_g += dx.template segment<3>(L::BG);
    if constexpr (L::has_axle) {
      y.l_b.x() += dx(L::AXL + 0);
      y.l_b.z() += dx(L::AXL + 1);
      y.slip_k += dx(L::AXL + 2);
    }
  }

  // ---- covariance edits other than the Kalman predict and update: all of them here, each reported to the
  // recorder (a smoother must know where P changed for another reason than a measurement) ----

  /// The first covariance (initialization), made exactly symmetric: the updates and the predict keep exact
  /// symmetry but do not restore it.
  void set_covariance(const MatN& P) { ekf.P = 0.5 * (P + P.transpose()); }

  /// Adds `var` to the diagonal of the 3x3 block starting at error-state index `first` (after any deferred
  /// propagation): information given up on purpose.
  void inflate_diagonal(int first, const Vec3& var) {
    flush_predict();
    for (int i = 0; i < 3; ++i) ekf.P(first + i, first + i) += var(i);
    if (recorder) recorder->on_covariance_edit(CovEdit::Inflate);
  }
  /// The same with the variances given as the squares of `sd` (e.g. a residual), each added by one fused
  /// multiply-add.
  void inflate_diagonal_sq(int first, const Vec3& sd) {
    flush_predict();
    for (int i = 0; i < 3; ++i) ekf.P(first + i, first + i) = std::fma(sd(i), sd(i), ekf.P(first + i, first + i));
    if (recorder) recorder->on_covariance_edit(CovEdit::Inflate);
  }

  /// The mount re-initialized to C_b_s_new with the vehicle attitude known to Cov(dpsi_tb) = Ptb independently of
  /// the phone attitude: dpsi_sb = C_s_t (dpsi_tb - dpsi_ts), so the mount rows become -C_s_t times the phone
  /// attitude rows and Cov(dpsi_sb) = C_s_t (Ptb + P_ts) C_t_s (the initialization's construction).
  void reset_mount(const Mat3& C_b_s_new, const Mat3& Ptb) {
    static_assert(L::has_mount, "only a layout with the mount has a mount to reset");
    flush_predict();
    x.C_b_s = C_b_s_new;
    MatN& P = ekf.P;
    const Mat3 Cst = x.nav.C_t_s.transpose();
    const Eigen::Matrix<double, 3, N> rows = -Cst * P.template middleRows<3>(L::PSI);
    P.template middleRows<3>(L::MNT) = rows;
    P.template middleCols<3>(L::MNT) = rows.transpose();
    P.template block<3, 3>(L::MNT, L::MNT) = Cst * (Ptb + P.template block<3, 3>(L::PSI, L::PSI)) * Cst.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    if (recorder) recorder->on_covariance_edit(CovEdit::Reset);
  }

  /// The lever arm's estimated components (the rear-axle block's l_x, l_z) re-initialized to l_b_prior with the
  /// prior SDs and no correlation with anything (the phone was moved: nothing of the old place carries across).
  void reset_lever_arm(const Vec3& l_b_prior, double sd_x, double sd_z) {
    static_assert(L::has_axle, "only the lever-arm layout estimates the lever arm");
    flush_predict();
    x.l_b.x() = l_b_prior.x();
    x.l_b.z() = l_b_prior.z();
    MatN& P = ekf.P;
    for (int i = 0; i < 2; ++i) {
      P.row(L::AXL + i).setZero();
      P.col(L::AXL + i).setZero();
    }
    P(L::AXL, L::AXL) = sd_x * sd_x;
    P(L::AXL + 1, L::AXL + 1) = sd_z * sd_z;
    if (recorder) recorder->on_covariance_edit(CovEdit::Reset);
  }

  /// The covariance predict of a step the nominal took without the IMU at a standstill (the navigator's hold):
  /// Phi = I + dt E_RV (position advanced along the velocity), P <- Phi P Phi^T + diag(q). Counts an epoch; the
  /// recorder gets it as a predict ending at t1.
  void predict_hold(double t1, double dt, const MatN& Phi, const VecN& q) {
    flush_predict();
    if (dense_reference) {
      ekf.predict(Phi, MatN(q.asDiagonal()));
    } else {
      // Phi P Phi^T adds dt x (rows V) to rows R, then dt x (columns V) to columns R. The rows R are then copied
      // from the columns R and the R block symmetrized, so P stays exactly symmetric.
      MatN& P = ekf.P;
      P.template middleRows<3>(L::R) += dt * P.template middleRows<3>(L::V);
      P.template middleCols<3>(L::R) += dt * P.template middleCols<3>(L::V);
      const Eigen::Matrix<double, 3, N> rows = P.template middleCols<3>(L::R).transpose();  // no aliasing
      P.template middleRows<3>(L::R) = rows;
      const Mat3 rr = P.template block<3, 3>(L::R, L::R);
      P.template block<3, 3>(L::R, L::R) = 0.5 * (rr + rr.transpose());  // a + b == b + a: exactly symmetric
      P.diagonal() += q;
    }
    ++epochs;
    if (recorder) recorder->on_predict(t1, x, ekf.P, Phi);
  }

  /// A dense covariance predict P <- Phi P Phi^T + Qd over a step the nominal took by other means than the
  /// mechanization (the navigator's bridge over an IMU gap); the recorder gets it as a predict ending at t1.
  void predict_with(double t1, const MatN& Phi, const MatN& Qd) {
    flush_predict();
    ekf.predict(Phi, Qd);
    if (recorder) recorder->on_predict(t1, x, ekf.P, Phi);
  }

  void renormalize() {
    x.nav.C_t_s = normalize_rotation(x.nav.C_t_s);
    x.C_b_s = normalize_rotation(x.C_b_s);
  }

 private:
  void predict_span(MatN& P, MatN* Phi_out = nullptr) const {
    const Vec3 f_s = pend_x_.nav.C_t_s.transpose() * (pend_cf_ / pend_dt_);
    if (dense_reference) {
      const MatN F = error_dynamics_F<L>(pend_x_, f_s, pend_pn_);
      MatN Phi, Qd;
      discretize<L>(F, pend_qc_, pend_dt_, Phi, Qd);
      P = Phi * P * Phi.transpose() + Qd;
      P = 0.5 * (P + P.transpose()).eval();
      if (Phi_out) *Phi_out = Phi;
    } else {
      SparsePhi<L> phi;
      transition_sparse<L>(pend_x_, f_s, pend_pn_, pend_e_, pend_dt_, phi);
      predict_sparse<L>(P, phi, pend_qc_, pend_dt_);
      if (Phi_out) *Phi_out = phi.dense();
    }
  }

  double trig_lat_ = kNaN, trig_s_ = 0.0, trig_c_ = 1.0;  // latitude and its sin/cos at the last propagate
  // the deferred span (cov_period): its start, Earth terms and noise there, integral of C_t_s f dt, length
  Nominal pend_x_;
  EarthTerms pend_e_;
  ProcessNoise pend_pn_;
  VecN pend_qc_ = VecN::Zero();
  Vec3 pend_cf_ = Vec3::Zero();
  double pend_dt_ = 0.0;
  double pend_t1_ = 0.0;  // the span's end (the last propagated sample's time)
};

}  // namespace phonenav
