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

/// Receives every update update() / update_two() applies, in the whitened form the fast path computes: with
/// S = Lc Lc^T (Cholesky), z = Lc^-1 r, H~ = Lc^-1 H and W = P H~^T (P before this update),
///   dx = W z,   P <- P - W W^T.
/// A backward smoother needs exactly these (docs/smoother.md, the adjoint form). `A` is the number of rows applied
/// (update_two may drop the second measurement's); W is N x A, H~ is A x K over the error-state columns `cols`,
/// both column-major. The dense reference path (update_dense) does not report: a consumer must notice that P
/// changed without a report (the smoother checks P's diagonal against the reported W).
template <int N>
struct UpdateObserver {
  virtual ~UpdateObserver() = default;
  virtual void on_update(int A, const double* W, int K, const int* cols, const double* Ht, const double* z) = 0;
};

template <int N>
class ErrorStateEkf {
 public:
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  MatN P = MatN::Identity();
  /// Told of every applied fast-path update when set (nullptr: nothing is computed for it).
  UpdateObserver<N>* observer = nullptr;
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
    UpdateResult res, unused;
    update_rows<M, K>(r, H, cols, R, M, gate, 0.0, dx, res, unused);
    return res;
  }

  /// Two measurements with independent noise (R block diagonal), rows [0, M1) and [M1, M), in one pass over P:
  /// the same as updating with the first and then with the second at the same linearization point (sequential
  /// processing), each with its own gate. The Cholesky factor of the stacked S makes it exact: z = Lc^-1 r splits
  /// into the first measurement's whitened innovation and the second's given the first, so nis1 (first) and nis2
  /// (the second's NIS after the first update, what sequential processing would see) come out separately, and
  /// dropping the second means dropping the trailing columns of W. Returns the rows applied: M (both), M1 (the
  /// second gated out), 0 (the first gated out or S not positive definite: then nothing was applied, and the
  /// caller applies the second alone, as sequential processing would).
  template <int M, int K>
  int update_two(const Eigen::Matrix<double, M, 1>& r, const Eigen::Matrix<double, M, K>& H,
                 const std::array<int, K>& cols, const Eigen::Matrix<double, M, M>& R, int M1, double gate1,
                 double gate2, VecN& dx, UpdateResult& res1, UpdateResult& res2) {
    return update_rows<M, K>(r, H, cols, R, M1, gate1, gate2, dx, res1, res2);
  }

 private:
  template <int M, int A, int K>
  void apply_rows(const Eigen::Matrix<double, N, M>& U, const double (&Lc)[M][M], const double (&z)[M],
                  const Eigen::Matrix<double, M, K>& H, const std::array<int, K>& cols, VecN& dx) {
    // W = U Lc^-T (so that K = U S^-1 = W Lc^-1): W(:, a) = (U(:, a) - sum_c<a W(:, c) Lc(a, c)) / Lc(a, a).
    Eigen::Matrix<double, N, A> W;
    for (int a = 0; a < A; ++a) {
      VecN w = U.col(a);
      for (int c = 0; c < a; ++c) w.noalias() -= W.col(c) * Lc[a][c];
      W.col(a) = w * (1.0 / Lc[a][a]);
    }
    if (observer) {
      // H~ = Lc^-1 H, its first A rows (Lc is lower triangular, so they depend on H's first A rows only).
      Eigen::Matrix<double, A, K> Ht;
      for (int a = 0; a < A; ++a) {
        Eigen::Matrix<double, 1, K> h = H.row(a);
        for (int c = 0; c < a; ++c) h -= Lc[a][c] * Ht.row(c);
        Ht.row(a) = h * (1.0 / Lc[a][a]);
      }
      observer->on_update(A, W.data(), K, cols.data(), Ht.data(), z);
    }
    // dx = K r = W z;  P <- P - K S K^T = P - W W^T (the applied columns of W).
    dx.noalias() = W.col(0) * z[0];
    for (int a = 1; a < A; ++a) dx.noalias() += W.col(a) * z[a];
    // Every entry by the same chain of fused multiply-adds, P(i, j) = fma(W(i, a), -W(j, a), P(i, j)) for
    // a = 0..A-1: the mirror entry gets the bitwise identical products (multiplication commutes, negation is
    // exact) and one rounding each, so P stays exactly symmetric with no mirroring pass, and the loop over a
    // column vectorizes whole.
    double* const Pd = P.data();
    const double* const Wd = W.data();
    for (int j = 0; j < N; ++j) {
      double* const pj = Pd + N * j;
      for (int a = 0; a < A; ++a) {
        const double* const wa = Wd + N * a;
        const double wja = -wa[j];
        for (int i = 0; i < N; ++i) pj[i] = std::fma(wa[i], wja, pj[i]);
      }
    }
  }
  /// apply_rows<M, A> for the runtime A = Ma < M.
  template <int M, int K, int A = M - 1>
  void dispatch_rows(int Ma, const Eigen::Matrix<double, N, M>& U, const double (&Lc)[M][M], const double (&z)[M],
                     const Eigen::Matrix<double, M, K>& H, const std::array<int, K>& cols, VecN& dx) {
    if (Ma == A) apply_rows<M, A, K>(U, Lc, z, H, cols, dx);
    else if constexpr (A > 1) dispatch_rows<M, K, A - 1>(Ma, U, Lc, z, H, cols, dx);
  }

  template <int M, int K>
  int update_rows(const Eigen::Matrix<double, M, 1>& r, const Eigen::Matrix<double, M, K>& H,
                  const std::array<int, K>& cols, const Eigen::Matrix<double, M, M>& R, int M1, double gate1,
                  double gate2, VecN& dx, UpdateResult& res1, UpdateResult& res2) {
    res1 = UpdateResult{};
    res2 = UpdateResult{};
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
          if (!(v > 0.0)) return 0;
          Lc[a][a] = std::sqrt(v);
        } else {
          Lc[a][b] = v / Lc[b][b];
        }
      }
    }
    // z = Lc^-1 r; NIS = |z|^2; log det S = 2 log prod Lc(i, i); per group.
    double z[M];
    double nis[2] = {0.0, 0.0}, diag[2] = {1.0, 1.0};
    for (int a = 0; a < M; ++a) {
      double v = r(a);
      for (int c = 0; c < a; ++c) v -= Lc[a][c] * z[c];
      z[a] = v / Lc[a][a];
      nis[a < M1 ? 0 : 1] += z[a] * z[a];
      diag[a < M1 ? 0 : 1] *= Lc[a][a];
    }
    res1.nis = nis[0];
    res2.nis = nis[1];
    if (compute_likelihood) {
      constexpr double kLog2Pi = 1.8378770664093454836;
      res1.log_likelihood = -0.5 * (nis[0] + 2.0 * std::log(diag[0]) + M1 * kLog2Pi);
      if (M1 < M) res2.log_likelihood = -0.5 * (nis[1] + 2.0 * std::log(diag[1]) + (M - M1) * kLog2Pi);
    }
    if (gate1 > 0.0 && nis[0] > gate1) return 0;
    const int Ma = (M1 < M && gate2 > 0.0 && nis[1] > gate2) ? M1 : M;  // rows applied
    // The tail with the number of applied rows known at compile time (unrolled, vectorized loops).
    if (Ma == M) apply_rows<M, M, K>(U, Lc, z, H, cols, dx);
    else if constexpr (M > 1) dispatch_rows<M, K>(Ma, U, Lc, z, H, cols, dx);
    res1.applied = true;
    res2.applied = Ma == M && M1 < M;
    return Ma;
  }

 public:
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

  /// The dense reference of update_two(): the gating from S's leading block (the first measurement alone) and the
  /// stacked NIS (nis2 = total - nis1), then update_dense over the rows applied.
  template <int M, int K>
  int update_two_dense(const Eigen::Matrix<double, M, 1>& r, const Eigen::Matrix<double, M, K>& H,
                       const std::array<int, K>& cols, const Eigen::Matrix<double, M, M>& R, int M1, double gate1,
                       double gate2, VecN& dx, UpdateResult& res1, UpdateResult& res2) {
    res1 = UpdateResult{};
    res2 = UpdateResult{};
    Eigen::Matrix<double, N, M> U = Eigen::Matrix<double, N, M>::Zero();
    for (int j = 0; j < K; ++j) U.noalias() += P.col(cols[j]) * H.col(j).transpose();
    Eigen::Matrix<double, M, M> S = R;
    for (int j = 0; j < K; ++j) S.noalias() += H.col(j) * U.row(cols[j]);
    S = 0.5 * (S + S.transpose()).eval();
    const Eigen::MatrixXd S11 = S.topLeftCorner(M1, M1);
    Eigen::LLT<Eigen::MatrixXd> l1(S11);
    Eigen::LLT<Eigen::Matrix<double, M, M>> la(S);
    if (l1.info() != Eigen::Success || la.info() != Eigen::Success) return 0;
    const Eigen::VectorXd r1 = r.head(M1);
    res1.nis = r1.dot(l1.solve(r1));
    const double nis_all = r.dot(la.solve(r));
    res2.nis = nis_all - res1.nis;
    double ld1 = 0.0, lda = 0.0;
    for (int i = 0; i < M1; ++i) ld1 += 2.0 * std::log(l1.matrixLLT()(i, i));
    for (int i = 0; i < M; ++i) lda += 2.0 * std::log(la.matrixLLT()(i, i));
    constexpr double kLog2Pi = 1.8378770664093454836;
    if (compute_likelihood) {
      res1.log_likelihood = -0.5 * (res1.nis + ld1 + M1 * kLog2Pi);
      if (M1 < M) res2.log_likelihood = -0.5 * (res2.nis + (lda - ld1) + (M - M1) * kLog2Pi);
    }
    if (gate1 > 0.0 && res1.nis > gate1) return 0;
    const int Ma = (M1 < M && gate2 > 0.0 && res2.nis > gate2) ? M1 : M;
    const Eigen::MatrixXd Sa = S.topLeftCorner(Ma, Ma);
    Eigen::LLT<Eigen::MatrixXd> ls(Sa);
    const Eigen::MatrixXd Ua = U.leftCols(Ma);
    const Eigen::MatrixXd Kg = ls.solve(Ua.transpose()).transpose();
    dx = Kg * r.head(Ma);
    P -= Kg * Ua.transpose();
    P = 0.5 * (P + P.transpose()).eval();
    res1.applied = true;
    res2.applied = Ma == M && M1 < M;
    return Ma;
  }
};

/// Chi-square quantile for 1..6 degrees of freedom (used for gating and NEES bands).
double chi2_quantile(int dof, double p);

}  // namespace phonenav
