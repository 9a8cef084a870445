// A generic fixed-size error-state EKF. It knows nothing about navigation: it holds the error covariance P,
// predicts with (Phi, Qd) and updates from a measurement given as residual r = y - h(x^), the Jacobian H of
// h(x^ (+) dx) over only the error-state columns it touches, and the noise covariance R.
//
//   S = H P H^T + R,  K = P H^T S^-1,  dx = K r,
//   P <- P - K S K^T = P - K U^T  with U = P H^T    (evaluated in O(N^2 M); symmetrized; see update()).
//   NIS = r^T S^-1 r; optional chi-square gating rejects the update when NIS exceeds a threshold.
// The caller applies dx to its nominal state (the error state is reset to zero after each update).
//
// Two implementations of each step: update() is the fast one (S factored by a hand-written Cholesky L L^T,
// W = U L^-T, dx = W L^-1 r and P <- P - W W^T, all in O(N M) per row of P, no temporaries beyond N x M);
// predict_dense() / update_dense() are the straightforward dense reference (tests/test_fast_vs_dense.cpp). The
// fast covariance predict lives in fast_predict.hpp (it needs the structure of Phi, which this class does not
// know); predict() is the dense one.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cmath>

namespace phonenav {

struct UpdateResult {
  bool applied = false;   // false: gated out (or S not positive definite)
  double nis = 0.0;       // normalized innovation squared r^T S^-1 r
  double log_likelihood = 0.0;  // log N(r; 0, S)
};

template <int N>
class ErrorStateEkf {
 public:
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  MatN P = MatN::Identity();
  /// UpdateResult::log_likelihood is computed only when set (a log per update; only a hypothesis bank needs it).
  bool compute_likelihood = true;

  /// P <- Phi P Phi^T + Qd (dense; symmetrized).
  void predict(const MatN& Phi, const MatN& Qd) { predict_dense(Phi, Qd); }
  void predict_dense(const MatN& Phi, const MatN& Qd) {
    P = Phi * P * Phi.transpose() + Qd;
    P = 0.5 * (P + P.transpose()).eval();
  }

  /// Measurement update. `cols[j]` is the error-state index of column j of H. `gate` is the NIS threshold
  /// (<= 0: no gating). On success writes the correction into dx (all N entries).
  template <int M, int K>
  UpdateResult update(const Eigen::Matrix<double, M, 1>& r, const Eigen::Matrix<double, M, K>& H,
                      const std::array<int, K>& cols, const Eigen::Matrix<double, M, M>& R, double gate, VecN& dx) {
    // U = P H^T (N x M) from the touched columns of P: U(:, m) = sum_j P(:, cols[j]) H(m, j).
    Eigen::Matrix<double, N, M> U;
    for (int m = 0; m < M; ++m) {
      VecN u = P.col(cols[0]) * H(m, 0);
      for (int j = 1; j < K; ++j) u.noalias() += P.col(cols[j]) * H(m, j);
      U.col(m) = u;
    }
    // S = H U + R (the rows cols of U), symmetrized.
    Eigen::Matrix<double, M, M> S = R;
    for (int a = 0; a < M; ++a)
      for (int b = 0; b < M; ++b) {
        double acc = 0.0;
        for (int j = 0; j < K; ++j) acc += H(a, j) * U(cols[j], b);
        S(a, b) += acc;
      }
    // Cholesky S = Lc Lc^T (lower), as Eigen::LLT: fails on a non-positive pivot.
    double Lc[M][M] = {};
    for (int a = 0; a < M; ++a) {
      for (int b = 0; b <= a; ++b) {
        double v = 0.5 * (S(a, b) + S(b, a));
        for (int c = 0; c < b; ++c) v -= Lc[a][c] * Lc[b][c];
        if (a == b) {
          if (!(v > 0.0)) return UpdateResult{};
          Lc[a][a] = std::sqrt(v);
        } else {
          Lc[a][b] = v / Lc[b][b];
        }
      }
    }
    // z = Lc^-1 r; NIS = |z|^2; log det S = 2 log prod Lc(i, i).
    double z[M];
    double nis = 0.0, diag = 1.0;
    for (int a = 0; a < M; ++a) {
      double v = r(a);
      for (int c = 0; c < a; ++c) v -= Lc[a][c] * z[c];
      z[a] = v / Lc[a][a];
      nis += z[a] * z[a];
      diag *= Lc[a][a];
    }
    UpdateResult res;
    res.nis = nis;
    if (compute_likelihood)
      res.log_likelihood = -0.5 * (nis + 2.0 * std::log(diag) + M * 1.8378770664093454836);  // log(2 pi)
    if (gate > 0.0 && res.nis > gate) return res;
    // W = U Lc^-T (so that K = U S^-1 = W Lc^-1): W(:, a) = (U(:, a) - sum_c<a W(:, c) Lc(a, c)) / Lc(a, a).
    Eigen::Matrix<double, N, M> W;
    for (int a = 0; a < M; ++a) {
      VecN w = U.col(a);
      for (int c = 0; c < a; ++c) w.noalias() -= W.col(c) * Lc[a][c];
      W.col(a) = w * (1.0 / Lc[a][a]);
    }
    // dx = K r = W z;  P <- P - K S K^T = P - W W^T, on the upper triangle (column j, rows 0..j), mirrored
    // into the lower one: P stays exactly symmetric whatever the vectorizer does with the loop's tail (a fused
    // multiply-add on some entries and not on their mirror images broke exact symmetry otherwise).
    dx.noalias() = W.col(0) * z[0];
    for (int a = 1; a < M; ++a) dx.noalias() += W.col(a) * z[a];
    // Every entry by the same chain of fused multiply-adds, P(i, j) = fma(W(i, a), -W(j, a), P(i, j)) for
    // a = 0..M-1: the mirror entry gets the bitwise identical products (multiplication commutes, negation is
    // exact) and one rounding each, so P stays exactly symmetric with no mirroring pass, and the loop over a
    // column vectorizes whole.
    double* const Pd = P.data();
    const double* const Wd = W.data();
    for (int j = 0; j < N; ++j) {
      double* const pj = Pd + N * j;
      for (int a = 0; a < M; ++a) {
        const double* const wa = Wd + N * a;
        const double wja = -wa[j];
        for (int i = 0; i < N; ++i) pj[i] = std::fma(wa[i], wja, pj[i]);
      }
    }
    res.applied = true;
    return res;
  }

  /// The dense reference of update(): Eigen LLT of S, K = U S^-1, P <- P - K U^T, symmetrized.
  template <int M, int K>
  UpdateResult update_dense(const Eigen::Matrix<double, M, 1>& r, const Eigen::Matrix<double, M, K>& H,
                            const std::array<int, K>& cols, const Eigen::Matrix<double, M, M>& R, double gate,
                            VecN& dx) {
    // U = P H^T (N x M), using only the touched columns of P.
    Eigen::Matrix<double, N, M> U = Eigen::Matrix<double, N, M>::Zero();
    for (int j = 0; j < K; ++j) U.noalias() += P.col(cols[j]) * H.col(j).transpose();
    Eigen::Matrix<double, M, M> S = R;
    for (int j = 0; j < K; ++j) S.noalias() += H.col(j) * U.row(cols[j]);
    S = 0.5 * (S + S.transpose()).eval();
    Eigen::LLT<Eigen::Matrix<double, M, M>> llt(S);
    UpdateResult res;
    if (llt.info() != Eigen::Success) return res;
    const Eigen::Matrix<double, M, 1> Sinv_r = llt.solve(r);
    res.nis = r.dot(Sinv_r);
    double logdet = 0.0;
    const auto& Lm = llt.matrixLLT();
    for (int i = 0; i < M; ++i) logdet += 2.0 * std::log(Lm(i, i));
    res.log_likelihood = -0.5 * (res.nis + logdet + M * std::log(2.0 * 3.14159265358979323846));
    if (gate > 0.0 && res.nis > gate) return res;
    // K = U S^-1
    const Eigen::Matrix<double, N, M> Kg = llt.solve(U.transpose()).transpose();
    dx.noalias() = Kg * r;
    // P - K U^T is symmetric in exact arithmetic (= P - U S^-1 U^T); evaluate the symmetric form.
    P.noalias() -= Kg * U.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    res.applied = true;
    return res;
  }
};

/// Chi-square quantile for 1..6 degrees of freedom (used for gating and NEES bands).
double chi2_quantile(int dof, double p);

}  // namespace phonenav
