// Whole-trip smoothing (issue 9): a backward pass over the error-state filter's own forward pass, for the aligned
// (18-state) and the standard (15-state) filter: by default the adjoint (modified Bryson-Frazier) form over the
// updates the EKF reports (ekf.hpp, UpdateObserver), with the Rauch-Tung-Striebel step below where the adjoint form
// would be worse or could not follow P; SmootherForm::Rts is RTS throughout. Design, equations and storage:
// docs/smoother.md.
//
// Forward (filter, recorded; docs/conventions.md error state, truth = estimate (+) dx):
//   prior at k:      x^-_k = f(x^+_{k-1}),  P^-_k = Phi_{k-1} P^+_{k-1} Phi_{k-1}^T + Qd_{k-1}
//   posterior at k:  x^+_k = x^-_k (+) dx^_k (every update of the epoch), P^+_k
// Backward (RTS in the forward pass's error coordinates; d_k is the smoothed correction about x^+_k):
//   e_k     = (x^+_k (+) d_k) (-) x^-_k                 the smoothed state in the prior's coordinates (exact)
//   Pe_k    = J_k P^s_k J_k^T,  J_k = d[(x^+_k (+) d) (-) x^-_k]/dd at d = 0   (the reset Jacobian's inverse:
//             I except I - 1/2 skew(D) on the attitude and mount blocks, D = x^+_k (-) x^-_k; docs/smoother.md)
//   C_{k-1} = P^+_{k-1} Phi_{k-1}^T (P^-_k)^-1
//   d_{k-1} = C_{k-1} e_k,   P^s_{k-1} = P^+_{k-1} + C_{k-1} (Pe_k - P^-_k) C_{k-1}^T
// Adjoint form (lam, Lam about each posterior; W = P H~^T, H~ = Lc^-1 H, z = Lc^-1 r of each update):
//   over an update  lam <- lam - H~^T (W^T lam + z),  Lam <- (I - W H~)^T Lam (I - W H~) + H~^T H~
//   over a predict  lam <- Phi^T lam,  Lam <- Phi^T Lam Phi;    rows: d = -P^+ lam,  P^s = P^+ - P^+ Lam P^+
// and the RTS step at epochs whose P changed outside the reported updates or whose attitude/mount SD exceeds
// SmoothOptions::adjoint_max_sd (the converging start, where the linear adjoint form loses accuracy).
// Output rows: x^s_k = x^+_k (+) d_k with P^s_k, through the navigator's own derived outputs
// (derive_epoch_outputs, navigator.hpp), so a smoothed nav.csv has exactly the forward nav.csv's columns.
//
// The yaw-hypothesis bank: when the configuration runs a bank (bank.hypotheses > 1, no forced hypothesis), a
// first forward pass finds the winner; the recorded pass re-runs that hypothesis alone from the start
// (bank.force_hypothesis), which reproduces the winner's history exactly (hypotheses are independent filters).
//
// Memory: the recorded pass propagates P over the forward filter's own spans (imu.cov_rate_hz) and records the
// span ends, the updated epochs and those with a row. Each record (doubles: Phi by its known sparsity, and only
// what the chosen form's backward pass reads of nominal, P^-, P^+ and the updates; docs/smoother.md, Storage) goes
// to a stack that keeps at most SmoothOptions::memory_budget_bytes in RAM and spills older chunks to an unlinked
// temporary file (sequential writes forward, chunk reads backward, the file shrinks as it is read). The smoothed
// rows are reversed through a second such stack. Resident memory is therefore bounded by the budgets whatever the
// trip length; disk use is ~3 kB per row-carrying epoch, ~2 kB per other record (docs/smoother.md).
#pragma once

#include <cmath>

#include <cstddef>
#include <functional>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "phonenav/run.hpp"

namespace phonenav {

/// How the smoothed covariance is carried from an epoch's posterior coordinates to its prior's (the RTS form; the
/// adjoint form works in the forward filter's own coordinates, i.e. Identity, except at epochs it steps by RTS).
enum class SmootherReset {
  FirstOrder,  // J = I - 1/2 skew(D) on the attitude blocks (default; tests/test_smoother.cpp checks it)
  Identity,    // J = I (the forward filter's own choice for P after a correction)
};

/// How the backward pass is computed (docs/smoother.md). Both give the same smoothed states and covariances (to
/// rounding, and the second-order reset term below); Adjoint's backward pass is 15-20 % faster with a row at every
/// epoch and 1.7-2.1 times faster with rows at 1 Hz (bench/bench_smoother.cpp), and its records are smaller.
enum class SmootherForm {
  Adjoint,  // modified Bryson-Frazier: adjoint recursion over the recorded updates, no P^- inverse (default)
  Rts,      // Rauch-Tung-Striebel: one P^- solve per epoch
};

struct SmoothOptions {
  SmootherForm form = SmootherForm::Adjoint;
  /// The adjoint form is linear in the forward pass's error coordinates; while the filter is still converging its
  /// corrections are degrees and RTS, which re-expresses the smoothed state exactly at every epoch, is measurably
  /// better. Epochs whose forward attitude or mount SD (largest diagonal) exceeds this are stepped by RTS (rad).
  double adjoint_max_sd = 1.0 * 0.017453292519943295;
  std::size_t memory_budget_bytes = std::size_t{160} << 20;  // epoch records kept in RAM before spilling
  std::size_t row_budget_bytes = std::size_t{48} << 20;      // smoothed rows kept in RAM before spilling
  std::string spill_dir;  // where the temporary files go ("" : the system's, TMPDIR)
  SmootherReset reset = SmootherReset::FirstOrder;
  /// Rows before the filter's initialization get the smoothed first state mechanized backwards over at most this
  /// span (s); earlier rows stay uninitialized. 0: none.
  double max_backfill_s = 30.0;
};

struct SmoothStats {
  int forward_passes = 0;          // 1, or 2 when the bank ran (bank pass + recorded pass)
  int hypothesis = -1;             // the recorded hypothesis (the bank's winner), -1 without a bank
  long records = 0;                // recorded epochs (from initialization to the end)
  long folded = 0;  // adjoint form: of which folded into the next record (a predict that needs only its Phi)
  long rows = 0;                   // smoothed rows written
  SmootherForm form = SmootherForm::Adjoint;  // the form that ran (SmoothOptions::form)
  long rts_epochs = 0;  // adjoint form: epochs stepped by RTS (the converging start, P changed outside the updates)
  double record_bytes = 0;         // bytes recorded (all epochs)
  double spilled_bytes = 0;        // of which written to the temporary file
  double peak_memory_bytes = 0;    // peak RAM of both stacks
  double bank_pass_s = 0, forward_s = 0, backward_s = 0;  // wall time of each pass (s)
  double bank_pass_cpu_s = 0, forward_cpu_s = 0, backward_cpu_s = 0;  // process CPU time of each pass (s)
};

/// A source of IMU samples: returns false after the last one.
using ImuReader = std::function<bool(ImuSample&)>;
/// Makes a fresh reader over the same samples (called once per forward pass).
using ImuReaderFactory = std::function<ImuReader()>;

/// The smoothed counterpart of run_filter (run.hpp): the same inputs, options, epochs and summary, except that
/// every initialized epoch is the smoothed one. Rows before initialization (up to max_backfill_s before it) carry
/// the smoothed first state extrapolated backwards over the IMU; earlier ones stay uninitialized. `sink` receives rows in time order (else they are collected in RunResult::epochs). summary.bank comes
/// from the bank pass.
RunResult run_smoothed(const ImuReaderFactory& imu, const GnssSeries& gnss, const FilterConfig& cfg,
                       const RunOptions& opt = {}, const std::function<void(const NavEpoch&)>& sink = nullptr,
                       const SmoothOptions& so = {}, SmoothStats* stats = nullptr);
RunResult run_smoothed(const ImuSeries& imu, const GnssSeries& gnss, const FilterConfig& cfg, const RunOptions& opt = {},
                       const std::function<void(const NavEpoch&)>& sink = nullptr, const SmoothOptions& so = {},
                       SmoothStats* stats = nullptr);

/// The Jacobian J = d[(x_post (+) d) (-) x_prior]/dd at d = 0 for layout N (18 or 15), given D = x_post (-) x_prior:
/// identity except I - 1/2 skew(D_psi) (and I - 1/2 skew(D_mount)). Exposed for the tests.
Eigen::Matrix<double, 18, 18> smoother_reset_jacobian18(const Eigen::Matrix<double, 18, 1>& D);
Eigen::Matrix<double, 15, 15> smoother_reset_jacobian15(const Eigen::Matrix<double, 15, 1>& D);

/// Solves P X = B in place (B := P^-1 B) for a symmetric positive definite N x N P, by a fixed-size Cholesky
/// P = L L^T and two triangular substitutions over B's rows; false (B unchanged) if a pivot is not positive.
/// Eigen's LLT::solveInPlace takes its dynamic-size blocked path at N = 18 and was 3.8 of the backward step's
/// 5.4 us; this is 1.5 us. The substitutions run on B^T, so every operation is on a contiguous column of N.
template <int N>
bool spd_solve_in_place(const Eigen::Matrix<double, N, N>& P, Eigen::Matrix<double, N, N>& B) {
  Eigen::Matrix<double, N, N> L;  // lower triangle used
  double inv[N];
  for (int j = 0; j < N; ++j) {
    double s = P(j, j);
    for (int k = 0; k < j; ++k) s -= L(j, k) * L(j, k);
    if (!(s > 0.0) || !std::isfinite(s)) return false;
    const double ljj = std::sqrt(s);
    L(j, j) = ljj;
    inv[j] = 1.0 / ljj;
    for (int i = j + 1; i < N; ++i) {
      double t = P(i, j);
      for (int k = 0; k < j; ++k) t -= L(i, k) * L(j, k);
      L(i, j) = t * inv[j];
    }
  }
  Eigen::Matrix<double, N, N> Xt = B.transpose();  // column i of Xt is row i of B
  for (int i = 0; i < N; ++i) {                    // L Y = B
    for (int k = 0; k < i; ++k) Xt.col(i) -= L(i, k) * Xt.col(k);
    Xt.col(i) *= inv[i];
  }
  for (int i = N - 1; i >= 0; --i) {  // L^T X = Y
    for (int k = i + 1; k < N; ++k) Xt.col(i) -= L(k, i) * Xt.col(k);
    Xt.col(i) *= inv[i];
  }
  B = Xt.transpose();
  return true;
}

/// The RTS step given Phi P^+_{k-1} (see rts_step below).
template <int N>
void rts_step_phip(const Eigen::Matrix<double, N, 1>& e, const Eigen::Matrix<double, N, N>& Pe,
                   const Eigen::Matrix<double, N, N>& P_post_prev, const Eigen::Matrix<double, N, N>& PhiP,
                   const Eigen::Matrix<double, N, N>& P_prior, Eigen::Matrix<double, N, 1>& d_prev,
                   Eigen::Matrix<double, N, N>& Ps_prev) {
  using MatN = Eigen::Matrix<double, N, N>;
  // C^T = (P^-_k)^-1 Phi P^+_{k-1}. P^-_k is symmetric positive definite (Qd > 0); Cholesky copes with its wide
  // dynamic range (metres^2 next to (rad/s)^2) in double; LDLT with pivoting if it ever fails.
  MatN Ct = PhiP;
  if (!spd_solve_in_place<N>(P_prior, Ct)) Ct = P_prior.ldlt().solve(PhiP).eval();
  d_prev.noalias() = Ct.transpose() * e;
  const MatN Dp = Pe - P_prior;
  MatN T;
  T.noalias() = Dp * Ct;
  Ps_prev = P_post_prev;
  Ps_prev.noalias() += Ct.transpose() * T;
  Ps_prev = (0.5 * (Ps_prev + Ps_prev.transpose())).eval();
}

/// One RTS step in the forward pass's error coordinates (the formulas above), exposed for the linear-Gaussian
/// tests: from the smoothed (e_k, Pe_k) at k in the prior's coordinates, the forward P^+_{k-1}, Phi_{k-1}, P^-_k,
/// returns d_{k-1} and P^s_{k-1}. (rts_step_phip takes the product Phi P^+_{k-1} instead of Phi: the smoother
/// forms it from Phi's sparsity.)
template <int N>
void rts_step(const Eigen::Matrix<double, N, 1>& e, const Eigen::Matrix<double, N, N>& Pe,
              const Eigen::Matrix<double, N, N>& P_post_prev, const Eigen::Matrix<double, N, N>& Phi,
              const Eigen::Matrix<double, N, N>& P_prior, Eigen::Matrix<double, N, 1>& d_prev,
              Eigen::Matrix<double, N, N>& Ps_prev) {
  const Eigen::Matrix<double, N, N> PhiP = Phi * P_post_prev;
  rts_step_phip<N>(e, Pe, P_post_prev, PhiP, P_prior, d_prev, Ps_prev);
}

}  // namespace phonenav
