// Whole-trip RTS smoothing over the error-state filter: equations in include/phonenav/smoother.hpp, design and
// storage in docs/smoother.md.
#include "phonenav/smoother.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <utility>
#include <vector>

#include "phonenav/error.hpp"
#include "phonenav/error_state.hpp"
#include "phonenav/filter.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/row_schedule.hpp"
#include "phonenav/run_stream.hpp"

namespace phonenav {

namespace {

// ---------------------------------------------------------------------------------------------------------------
// A LIFO stack of variable-length records of doubles with bounded RAM. Records are appended to chunks; when the
// chunks in RAM exceed the budget, the oldest chunk is appended to an unlinked temporary file. pop() returns the
// newest record: from the newest chunk in RAM, else the last chunk read back from the file (the file is truncated
// behind it, so disk use shrinks during the backward pass). Each record is stored as [payload..., length].
class SpillStack {
 public:
  SpillStack(std::size_t budget_bytes, std::string dir, std::size_t chunk_bytes = std::size_t{4} << 20)
      : chunk_(std::max<std::size_t>(1024, chunk_bytes / sizeof(double))),
        max_chunks_(std::max<std::size_t>(1, budget_bytes / (chunk_ * sizeof(double)))),
        dir_(std::move(dir)) {}
  SpillStack(const SpillStack&) = delete;
  SpillStack& operator=(const SpillStack&) = delete;
  ~SpillStack() {
    if (f_) std::fclose(f_);
  }

  void push(const double* p, std::size_t n) {
    release_last();
    if (mem_.empty() || mem_.back().size + n + 1 > mem_.back().cap) {
      mem_.push_back(take(std::max(chunk_, n + 1)));
      while (mem_.size() > max_chunks_) spill_front();
    }
    Chunk& c = mem_.back();
    std::memcpy(c.data.get() + c.size, p, n * sizeof(double));
    c.data[c.size + n] = static_cast<double>(n);
    c.size += n + 1;
    pushed_ += (n + 1) * sizeof(double);
    peak_ = std::max(peak_, (mem_.size() + pool_.size()) * chunk_ * sizeof(double));
  }

  bool pop(std::vector<double>& out) {
    const double *b, *e;
    if (!pop_view(b, e)) return false;
    out.assign(b, e);
    return true;
  }
  /// pop() without the copy: [begin, end) stays valid until the next push or pop.
  bool pop_view(const double*& begin, const double*& end) {
    release_last();
    if (mem_.empty()) {
      if (disk_.empty()) return false;
      load_back();
    }
    Chunk& c = mem_.back();
    const std::size_t n = static_cast<std::size_t>(c.data[c.size - 1]);
    end = c.data.get() + c.size - 1;
    begin = end - n;
    c.size -= n + 1;
    if (c.size == 0) {  // kept until the next push or pop: the view points into it
      last_ = std::move(c);
      mem_.pop_back();
    }
    return true;
  }

  double pushed_bytes() const { return static_cast<double>(pushed_); }
  double spilled_bytes() const { return static_cast<double>(spilled_); }
  double peak_bytes() const { return static_cast<double>(peak_); }

 private:
  struct Free {
    void operator()(double* p) const { std::free(p); }
  };
  struct Chunk {
    std::unique_ptr<double[], Free> data;
    std::size_t size = 0, cap = 0;
  };
  // Chunk buffers are reused (a fresh page costs a fault on first touch, which on a VM dominates a sequential
  // store) and, where the kernel offers it, backed by transparent huge pages (2 MB: 512 times fewer faults).
  Chunk take(std::size_t n) {
    if (n <= chunk_ && !pool_.empty()) {
      Chunk c = std::move(pool_.back());
      pool_.pop_back();
      c.size = 0;
      return c;
    }
    constexpr std::size_t kHuge = std::size_t{2} << 20;
    const std::size_t cap = std::max(n, chunk_);
    const std::size_t bytes = (cap * sizeof(double) + kHuge - 1) / kHuge * kHuge;
    auto* p = static_cast<double*>(std::aligned_alloc(kHuge, bytes));
    if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    madvise(p, bytes, MADV_HUGEPAGE);
#endif
    Chunk c;
    c.data.reset(p);
    c.cap = bytes / sizeof(double);
    return c;
  }
  void release_last() {
    if (last_.data) give(std::move(last_));
    last_ = Chunk{};
  }
  void give(Chunk&& c) {
    if (c.cap >= chunk_ && pool_.size() < 2) pool_.push_back(std::move(c));
  }
  void open() {
    if (dir_.empty()) {
      f_ = std::tmpfile();
      if (!f_) throw Error("smoother: cannot create a temporary file for the backward pass (set TMPDIR)");
      return;
    }
    std::string tmpl = dir_ + "/phonenav-smooth-XXXXXX";
    std::vector<char> name(tmpl.begin(), tmpl.end());
    name.push_back('\0');
    const int fd = mkstemp(name.data());
    if (fd < 0) throw Error("smoother: cannot create a temporary file in '" + dir_ + "'");
    unlink(name.data());  // removed when closed, also if the process dies
    f_ = fdopen(fd, "w+b");
    if (!f_) {
      close(fd);
      throw Error("smoother: cannot open a temporary file in '" + dir_ + "'");
    }
  }
  void spill_front() {
    if (!f_) open();
    Chunk& c = mem_.front();
    if (fseeko(f_, end_, SEEK_SET) != 0 || std::fwrite(c.data.get(), sizeof(double), c.size, f_) != c.size)
      throw Error("smoother: cannot write the temporary file (disk full?)");
    disk_.emplace_back(end_, c.size);
    end_ += static_cast<off_t>(c.size * sizeof(double));
    spilled_ += c.size * sizeof(double);
    give(std::move(c));
    mem_.pop_front();
  }
  void load_back() {
    const auto [off, n] = disk_.back();
    disk_.pop_back();
    Chunk c = take(n);
    if (std::fflush(f_) != 0 || fseeko(f_, off, SEEK_SET) != 0 || std::fread(c.data.get(), sizeof(double), n, f_) != n)
      throw Error("smoother: cannot read back the temporary file");
    c.size = n;
    end_ = off;
    if (ftruncate(fileno(f_), off) != 0) { /* disk space is released when the file closes anyway */ }
    mem_.push_back(std::move(c));
  }

  std::size_t chunk_, max_chunks_;
  std::string dir_;
  std::deque<Chunk> mem_;                            // oldest first
  std::vector<Chunk> pool_;                          // empty buffers for reuse
  Chunk last_;                                       // the chunk pop_view's last record came from, if emptied
  std::vector<std::pair<off_t, std::size_t>> disk_;  // spilled chunks, oldest first
  std::FILE* f_ = nullptr;
  off_t end_ = 0;
  std::size_t pushed_ = 0, spilled_ = 0, peak_ = 0;
};

// ---------------------------------------------------------------------------------------------------------------
// One epoch as the backward pass needs it.
// kAdjStep (adjoint form only): the backward pass steps over this epoch by the adjoint recursion. The record
// carries its updates in whitened form (ekf.hpp, UpdateObserver), they account for the whole change of P from P^-
// to P^+ (Recorder::flush checks the diagonal), and the forward attitude/mount SD is within
// SmoothOptions::adjoint_max_sd; neither P^- nor the prior nominal is stored.
// kNoPost: nor P^+ and the posterior nominal: no row is due here and the next epoch is kAdjStep too, so nothing
// reads them (only rows, the RTS step and its conversion back do). Both are decided when the record is written.
enum : unsigned {
  kPredict = 1,
  kUpdate = 2,
  kOutput = 4,
  kGnss = 8,
  kGap = 16,
  kDensePhi = 32,
  kAdjStep = 64,
  kNoPost = 128,
  kEdited = 256,  // P was edited at this epoch other than by its updates (CovEdit::Inflate): stepped by RTS
  kReset = 512    // part of the state was re-initialized here (CovEdit::Reset): nothing is carried across
};

// Whether the forward filter has converged enough for the adjoint form (SmoothOptions::adjoint_max_sd): attitude
// and mount variances (diagonal) at most max_var.
template <class L>
bool adjoint_converged(const Eigen::Matrix<double, L::N, L::N>& P, double max_var) {
  for (int i = 0; i < 3; ++i) {
    if (!(P(L::PSI + i, L::PSI + i) <= max_var)) return false;
    if constexpr (L::has_mount)
      if (!(P(L::MNT + i, L::MNT + i) <= max_var)) return false;
  }
  return true;
}

template <class L>
struct EpochRecord {
  static constexpr int N = L::N;
  using MatN = Eigen::Matrix<double, N, N>;
  double t = 0.0;
  unsigned flags = 0;
  int hypothesis = -1;
  double weight = kNaN;
  ImuSample imu;
  Nominal post, prior;        // prior stored only with kPredict | kUpdate without kAdjStep (else = post)
  MatN P_prior, P_post, Phi;  // Phi with kPredict; P_prior with kPredict without kAdjStep; P_post where it differs
                              // from P_prior or P_prior is not stored, and not with kNoPost (see the flags)
  // With kAdjStep: the epoch's applied updates in order, each [A, K, cols (K), W (N x A), H~ (A x K), z (A)].
  std::vector<double> updates;
  int n_updates = 0;
};

void put_nominal(const Nominal& x, std::vector<double>& b) {
  b.push_back(x.nav.lat);
  b.push_back(x.nav.lon);
  b.push_back(x.nav.h);
  b.insert(b.end(), x.nav.v_ts_t.data(), x.nav.v_ts_t.data() + 3);
  b.insert(b.end(), x.nav.C_t_s.data(), x.nav.C_t_s.data() + 9);
  b.insert(b.end(), x.C_b_s.data(), x.C_b_s.data() + 9);
  b.insert(b.end(), x.b_a.data(), x.b_a.data() + 3);
  b.insert(b.end(), x.b_g.data(), x.b_g.data() + 3);
  b.insert(b.end(), x.l_b.data(), x.l_b.data() + 3);
  b.push_back(x.slip_k);
}
const double* get_nominal(const double* p, Nominal& x) {
  x.nav.lat = p[0];
  x.nav.lon = p[1];
  x.nav.h = p[2];
  p += 3;
  std::memcpy(x.nav.v_ts_t.data(), p, 3 * sizeof(double));
  p += 3;
  std::memcpy(x.nav.C_t_s.data(), p, 9 * sizeof(double));
  p += 9;
  std::memcpy(x.C_b_s.data(), p, 9 * sizeof(double));
  p += 9;
  std::memcpy(x.b_a.data(), p, 3 * sizeof(double));
  p += 3;
  std::memcpy(x.b_g.data(), p, 3 * sizeof(double));
  p += 3;
  std::memcpy(x.l_b.data(), p, 3 * sizeof(double));
  x.slip_k = p[3];
  return p + 4;
}
// The upper triangle column by column (each column's part is contiguous in Eigen's column-major storage).
template <int N>
void put_upper(const Eigen::Matrix<double, N, N>& P, std::vector<double>& b) {
  for (int j = 0; j < N; ++j) b.insert(b.end(), P.data() + N * j, P.data() + N * j + j + 1);
}
template <int N>
const double* get_upper(const double* p, Eigen::Matrix<double, N, N>& P) {
  for (int j = 0; j < N; ++j) {
    std::memcpy(P.data() + N * j, p, sizeof(double) * (j + 1));
    p += j + 1;
  }
  P.template triangularView<Eigen::StrictlyLower>() = P.transpose();  // reads only the upper triangle
  return p;
}

// Phi's known structure (fast_predict.hpp, SparsePhi, and the navigator's gap bridge): rows r, v, psi (0..8) are
// non-zero only in the columns r, v, psi, ba, bg; every other row is a unit row except its diagonal.
template <class L>
constexpr bool phi_col(int j) {
  return j < 9 || j >= L::BA;
}
template <class L>
bool phi_has_pattern(const Eigen::Matrix<double, L::N, L::N>& Phi) {
  for (int j = 0; j < L::N; ++j)
    for (int i = 0; i < L::N; ++i) {
      const bool free = (i < 9 && phi_col<L>(j)) || (i == j);
      if (!free && Phi(i, j) != 0.0) return false;
    }
  return true;
}

bool stores_prior(unsigned flags) {
  return (flags & kPredict) && !(flags & kAdjStep);
}
bool stores_post(unsigned flags) {
  return !(flags & kNoPost) && (!(flags & kPredict) || (flags & kUpdate) || (flags & kAdjStep));
}

// Phi2 <- Phi2 Phi1 for two Phi of that structure (the product keeps it: [A2 B2; 0 D2] [A1 B1; 0 D1] with D
// diagonal, the top rows over the same columns).
template <class L>
void phi_fold(Eigen::Matrix<double, L::N, L::N>& Phi2, const Eigen::Matrix<double, L::N, L::N>& Phi1) {
  constexpr int N = L::N;
  Eigen::Matrix<double, 9, N> top = Phi2.template topLeftCorner<9, 9>().lazyProduct(Phi1.template topRows<9>());
  for (int j = 9; j < N; ++j) top.col(j) += Phi2.col(j).template head<9>() * Phi1(j, j);
  Phi2.template topRows<9>() = top;
  for (int i = 9; i < N; ++i) Phi2(i, i) *= Phi1(i, i);
}

template <class L>
void pack(const EpochRecord<L>& r, std::vector<double>& b) {
  constexpr int N = L::N;
  b.clear();
  b.push_back(r.t);
  b.push_back(static_cast<double>(r.flags));
  b.push_back(r.hypothesis);
  b.push_back(r.weight);
  b.push_back(r.imu.time);
  b.insert(b.end(), r.imu.f_is_s.data(), r.imu.f_is_s.data() + 3);
  b.insert(b.end(), r.imu.omega_is_s.data(), r.imu.omega_is_s.data() + 3);
  if (!(r.flags & kNoPost)) put_nominal(r.post, b);
  if (r.flags & kPredict) {
    if (stores_prior(r.flags)) put_upper<N>(r.P_prior, b);
    if (r.flags & kDensePhi) {
      b.insert(b.end(), r.Phi.data(), r.Phi.data() + N * N);
    } else {
      for (int j = 0; j < N; ++j)
        if (phi_col<L>(j))
          for (int i = 0; i < 9; ++i) b.push_back(r.Phi(i, j));
      for (int i = 9; i < N; ++i) b.push_back(r.Phi(i, i));
    }
  }
  if (stores_post(r.flags)) put_upper<N>(r.P_post, b);
  if ((r.flags & kUpdate) && stores_prior(r.flags)) put_nominal(r.prior, b);
  if (r.flags & kAdjStep) {
    b.push_back(r.n_updates);
    b.insert(b.end(), r.updates.begin(), r.updates.end());
  }
}

// Reads a record written by pack from [p, end). What pack left out is not restored: with kAdjStep P_prior and
// prior are stale, with kNoPost P_post and post too; their first entries are set to NaN so that a reader that
// should not have used them shows it.
template <class L>
void unpack(const double* p, const double* end, EpochRecord<L>& r) {
  constexpr int N = L::N;
  r.t = p[0];
  r.flags = static_cast<unsigned>(p[1]);
  r.hypothesis = static_cast<int>(p[2]);
  r.weight = p[3];
  r.imu.time = p[4];
  std::memcpy(r.imu.f_is_s.data(), p + 5, 3 * sizeof(double));
  std::memcpy(r.imu.omega_is_s.data(), p + 8, 3 * sizeof(double));
  p += 11;
  if (!(r.flags & kNoPost)) p = get_nominal(p, r.post);
  if (r.flags & kPredict) {
    if (stores_prior(r.flags)) p = get_upper<N>(p, r.P_prior);
    if (r.flags & kDensePhi) {
      std::memcpy(r.Phi.data(), p, N * N * sizeof(double));
      p += N * N;
    } else {
      r.Phi.setZero();
      for (int j = 0; j < N; ++j)
        if (phi_col<L>(j))
          for (int i = 0; i < 9; ++i) r.Phi(i, j) = *p++;
      for (int i = 9; i < N; ++i) r.Phi(i, i) = *p++;
    }
  }
  if (stores_post(r.flags)) p = get_upper<N>(p, r.P_post);
  else if (stores_prior(r.flags)) r.P_post = r.P_prior;  // predicted only
  if ((r.flags & kUpdate) && stores_prior(r.flags)) p = get_nominal(p, r.prior);
  else if (!(r.flags & kNoPost)) r.prior = r.post;
  if (!stores_prior(r.flags)) {
    r.P_prior(0, 0) = kNaN;
    r.prior.nav.lat = kNaN;
  }
  if (r.flags & kNoPost) {
    r.P_post(0, 0) = kNaN;
    r.post.nav.lat = kNaN;
  }
  r.updates.clear();
  r.n_updates = 0;
  if (r.flags & kAdjStep) {
    r.n_updates = static_cast<int>(*p++);
    r.updates.assign(p, end);
  }
}

bool same_nominal(const Nominal& a, const Nominal& b) {
  return a.nav.lat == b.nav.lat && a.nav.lon == b.nav.lon && a.nav.h == b.nav.h && a.nav.v_ts_t == b.nav.v_ts_t &&
         a.nav.C_t_s == b.nav.C_t_s && a.C_b_s == b.C_b_s && a.b_a == b.b_a && a.b_g == b.b_g;
}

// ---------------------------------------------------------------------------------------------------------------
// The recorder attached to the forward filter. A record is complete only when the next predict starts (a late fix
// may update an epoch after its end), so the current one is kept aside until then.
template <class L>
class Recorder final : public StepRecorder<L::N> {
 public:
  static constexpr int N = L::N;
  using MatN = Eigen::Matrix<double, N, N>;
  /// `adjoint`: record for the adjoint form (keep each epoch's reported updates and leave out what it does not
  /// read, see kAdjStep and kNoPost); `adjoint_max_sd`: SmoothOptions::adjoint_max_sd.
  /// `rows`: where rows are due (only those epochs need P; the filter may defer it over the others).
  Recorder(SpillStack& s, bool adjoint, double adjoint_max_sd, const RowSchedule& rows)
      : s_(s), updates_(adjoint), max_var_(adjoint_max_sd * adjoint_max_sd), rows_(rows) {}

  bool wants_covariance(double t) override { return rows_.due(t); }

  void on_predict(double t1, const Nominal& prior, const MatN& P_prior, const MatN& Phi) override {
    flush();
    EpochRecord<L>& r = *r_;
    r.t = t1;
    r.flags = kPredict;
    r.updates.clear();
    r.n_updates = 0;
    wsum_.setZero();
    r.prior = prior;
    r.post = prior;
    r.P_prior = P_prior;
    r.P_post = P_prior;
    r.Phi = Phi;
    if (!phi_has_pattern<L>(Phi)) r.flags |= kDensePhi;
    have_ = true;
  }
  void on_update(int A, const double* W, int K, const int* cols, const double* Ht, const double* z) override {
    if (!updates_ || !have_ || !(r_->flags & kPredict)) return;  // before the first predict: that record restarts
    std::vector<double>& u = r_->updates;
    u.push_back(A);
    u.push_back(K);
    for (int j = 0; j < K; ++j) u.push_back(cols[j]);
    u.insert(u.end(), W, W + N * A);
    u.insert(u.end(), Ht, Ht + A * K);
    u.insert(u.end(), z, z + A);
    ++r_->n_updates;
    for (int a = 0; a < A; ++a)
      for (int i = 0; i < N; ++i) wsum_(i) += W[N * a + i] * W[N * a + i];
  }
  void on_covariance_edit(CovEdit k) override {
    if (!have_ || !(r_->flags & kPredict)) return;  // not recording yet
    r_->flags |= k == CovEdit::Reset ? unsigned(kReset) : unsigned(kEdited);
  }
  void on_epoch_end(double t, const Nominal& post, const MatN& P_post) override {
    if (!have_) {
      r_->flags = 0;
      r_->updates.clear();
      r_->n_updates = 0;
      have_ = true;
    }
    r_->t = t;
    r_->post = post;
    r_->P_post = P_post;
  }
  /// The navigator's epoch (emitted after on_epoch_end): flags, IMU sample, hypothesis; `output`: a row is due.
  void meta(const NavEpoch& e, bool output) {
    if (!have_) return;  // not recording yet (the bank still running: no recorder attached)
    if (r_->t != e.time) {  // inside a deferred span: not recorded, and no row is due (wants_covariance)
      if (output) throw Error("smoother: internal error: a row is due at an epoch that was not recorded");
      return;
    }
    EpochRecord<L>& r = *r_;
    r.flags &= ~unsigned(kOutput | kGnss | kGap);
    if (output) r.flags |= kOutput;
    if (e.gnss_update) r.flags |= kGnss;
    if (e.imu_gap) r.flags |= kGap;
    r.imu = e.imu;
    r.hypothesis = e.hypothesis;
    r.weight = e.hypothesis_weight;
  }
  /// Completes the current epoch's record. It is written once the next one is complete too (whether the backward
  /// pass reads its P^+ depends on how that one is stepped: kNoPost).
  void flush() {
    if (!have_) return;
    EpochRecord<L>& r = *r_;
    if ((r.flags & kPredict) && !(same_nominal(r.post, r.prior) && r.P_post == r.P_prior)) r.flags |= kUpdate;
    // The reported updates explain P^+ only if P^+ = P^- - sum W W^T; its diagonal is the check (any other change
    // of P, e.g. a position covariance widened to re-accept GNSS, or the dense reference path that does not
    // report, shows there). The EKF subtracts W W^T by one fused multiply-add per term: rounding is ~1e-16.
    if (updates_ && (r.flags & kPredict) && !(r.flags & (kEdited | kReset))) {
      bool ok = true;
      for (int i = 0; i < N && ok; ++i)
        ok = std::abs(r.P_post(i, i) - (r.P_prior(i, i) - wsum_(i))) <= 1e-9 * r.P_prior(i, i);
      if (ok && adjoint_converged<L>(r.P_post, max_var_)) r.flags |= kAdjStep;
    }
    write_held(&r);
    std::swap(r_, held_);
    held_valid_ = true;
    have_ = false;
  }
  /// Completes and writes everything (the last epoch keeps its P^+: the backward pass starts there).
  void finish() {
    flush();
    write_held(nullptr);
  }
  long records() const { return records_; }
  long folded() const { return folded_; }

 private:
  // Writes the held record; `next`: the epoch after it (complete), if any. A held epoch that the backward pass
  // reads nothing of but its Phi (kNoPost, predicted only) is folded into `next` instead: the adjoint recursion over
  // two predicts is Phi_k^T Phi_k+1^T Lam Phi_k+1 Phi_k, so next's Phi becomes Phi_k+1 Phi_k and one record fewer is
  // written (at 100 Hz with 20 Hz pseudo-observations and sparse rows, 4 of 5).
  void write_held(EpochRecord<L>* next) {
    if (!held_valid_) return;
    EpochRecord<L>& h = *held_;
    const bool next_adjoint = next && (next->flags & kAdjStep);
    if ((h.flags & kAdjStep) && !(h.flags & kOutput) && next_adjoint) h.flags |= kNoPost;
    if ((h.flags & kNoPost) && !(h.flags & kUpdate) && h.n_updates == 0 && (next->flags & kPredict)) {
      if ((h.flags & kDensePhi) || (next->flags & kDensePhi)) {
        next->Phi = (next->Phi * h.Phi).eval();
        if (!phi_has_pattern<L>(next->Phi)) next->flags |= kDensePhi;
      } else {
        phi_fold<L>(next->Phi, h.Phi);
      }
      ++folded_;
      held_valid_ = false;
      return;
    }
    pack(h, buf_);
    s_.push(buf_.data(), buf_.size());
    ++records_;
    held_valid_ = false;
  }

  SpillStack& s_;
  const bool updates_;
  const double max_var_;
  const RowSchedule& rows_;
  EpochRecord<L> a_, b_;  // the current record and the held one (complete, not yet written), swapped by pointer
  EpochRecord<L>* r_ = &a_;
  EpochRecord<L>* held_ = &b_;
  bool held_valid_ = false;
  std::vector<double> buf_;
  Eigen::Matrix<double, N, 1> wsum_ = Eigen::Matrix<double, N, 1>::Zero();  // sum of W(i, a)^2 over the updates
  bool have_ = false;
  long records_ = 0, folded_ = 0;
};

// ---------------------------------------------------------------------------------------------------------------
// NavEpoch <-> doubles (the reversed smoothed rows).
void put_vec(const Vec3& v, std::vector<double>& b) { b.insert(b.end(), v.data(), v.data() + 3); }
const double* get_vec(const double* p, Vec3& v) {
  std::memcpy(v.data(), p, 3 * sizeof(double));
  return p + 3;
}
void put_epoch(const NavEpoch& e, std::vector<double>& b) {
  b.clear();
  b.push_back(e.time);
  b.push_back(static_cast<double>(e.status));
  b.push_back(e.imu_gap);
  b.push_back(e.gnss_update);
  put_nominal(e.x, b);
  for (const Euler* a : {&e.vehicle, &e.mount, &e.phone}) put_vec(a->vec(), b);
  for (const Vec3* v : {&e.pos_sd, &e.vel_sd, &e.vehicle_sd, &e.mount_sd, &e.phone_sd, &e.ba_sd, &e.bg_sd}) put_vec(*v, b);
  b.insert(b.end(), e.cov_psi_tb.data(), e.cov_psi_tb.data() + 9);
  b.insert(b.end(), e.cov_psi_sb.data(), e.cov_psi_sb.data() + 9);
  const VehicleDynamics& d = e.dyn;
  for (double v : {double(d.valid), d.acc_lon, d.acc_lat, d.acc_vert, d.yaw_rate, d.grade, d.bank, d.acc_lon_sd,
                   d.acc_lat_sd, d.acc_vert_sd, d.yaw_rate_sd, d.grade_sd, d.bank_sd})
    b.push_back(v);
  b.push_back(e.imu.time);
  put_vec(e.imu.f_is_s, b);
  put_vec(e.imu.omega_is_s, b);
  b.push_back(e.hypothesis);
  b.push_back(e.hypothesis_weight);
}
void get_epoch(const std::vector<double>& b, NavEpoch& e) {
  const double* p = b.data();
  e.time = p[0];
  e.status = static_cast<NavStatus>(static_cast<int>(p[1]));
  e.imu_gap = p[2] != 0.0;
  e.gnss_update = p[3] != 0.0;
  p = get_nominal(p + 4, e.x);
  for (Euler* a : {&e.vehicle, &e.mount, &e.phone}) {
    Vec3 v;
    p = get_vec(p, v);
    *a = Euler{v(0), v(1), v(2)};
  }
  for (Vec3* v : {&e.pos_sd, &e.vel_sd, &e.vehicle_sd, &e.mount_sd, &e.phone_sd, &e.ba_sd, &e.bg_sd}) p = get_vec(p, *v);
  std::memcpy(e.cov_psi_tb.data(), p, 9 * sizeof(double));
  std::memcpy(e.cov_psi_sb.data(), p + 9, 9 * sizeof(double));
  p += 18;
  VehicleDynamics& d = e.dyn;
  d.valid = p[0] != 0.0;
  double* f[] = {&d.acc_lon, &d.acc_lat, &d.acc_vert, &d.yaw_rate, &d.grade, &d.bank,
                 &d.acc_lon_sd, &d.acc_lat_sd, &d.acc_vert_sd, &d.yaw_rate_sd, &d.grade_sd, &d.bank_sd};
  for (int i = 0; i < 12; ++i) *f[i] = p[1 + i];
  p += 13;
  e.imu.time = *p++;
  p = get_vec(p, e.imu.f_is_s);
  p = get_vec(p, e.imu.omega_is_s);
  e.hypothesis = static_cast<int>(p[0]);
  e.hypothesis_weight = p[1];
}

template <class L>
Eigen::Matrix<double, L::N, L::N> reset_jacobian(const Eigen::Matrix<double, L::N, 1>& D) {
  Eigen::Matrix<double, L::N, L::N> J = Eigen::Matrix<double, L::N, L::N>::Identity();
  J.template block<3, 3>(L::PSI, L::PSI) -= 0.5 * skew(D.template segment<3>(L::PSI));
  if constexpr (L::has_mount) J.template block<3, 3>(L::MNT, L::MNT) -= 0.5 * skew(D.template segment<3>(L::MNT));
  return J;
}

// ---------------------------------------------------------------------------------------------------------------
// The backward pass over the recorded epochs (newest first); smoothed rows go to `rows` (newest first).
template <class L>
struct SmoothedStart {
  bool valid = false;
  double t = 0.0;
  ImuSample imu;
  Nominal x;
  Eigen::Matrix<double, L::N, L::N> P;
  int hyp = -1;
  double weight = kNaN;
};

template <class L>
void push_row(SpillStack& rows, const FilterConfig& cfg, double t, unsigned flags, int hyp, double w, const Nominal& x,
              const Eigen::Matrix<double, L::N, L::N>& P, const ImuSample& imu, std::vector<double>& row,
              double handling_onset = kNaN) {
  NavEpoch e;
  e.time = t;
  e.imu_gap = flags & kGap;
  e.gnss_update = flags & kGnss;
  derive_epoch_outputs(x, P, imu, e);
  bool conv = true;
  if constexpr (L::has_mount) conv = e.mount_sd.maxCoeff() < cfg.mount_converged_sd;
  e.status = conv ? NavStatus::Nav : NavStatus::Aligning;
  if (std::isfinite(handling_onset)) {
    e.status = NavStatus::Handling;
    e.handling_onset = handling_onset;
  }
  e.hypothesis = hyp;
  e.hypothesis_weight = w;
  put_epoch(e, row);
  rows.push(row.data(), row.size());
}

// The spans of the trip that are not smoothed: the phone handled, from an event's (back-dated) onset to the mount's
// re-initialization (docs/handling.md). The mount is unknown inside and re-estimated at the end, so their rows are
// the forward filter's (status handling) and the backward pass restarts before each span (nothing of the drive
// after it is carried across into the drive before it).
struct Unsmoothed {
  std::vector<std::pair<double, double>> spans;  // [onset, end), in time order

  explicit Unsmoothed(const NavSummary& s) {
    for (const HandlingRecord& h : s.handling)
      if (std::isfinite(h.t_onset))
        spans.emplace_back(h.t_onset, std::isfinite(h.t_reinit) ? h.t_reinit : std::numeric_limits<double>::infinity());
  }
  /// The onset of the span holding t, NaN when none does.
  double onset(double t) const {
    for (const auto& [a, b] : spans)
      if (t >= a && t < b) return a;
    return kNaN;
  }
  /// Span boundaries at or before t.
  int segment(double t) const {
    int n = 0;
    for (const auto& [a, b] : spans) n += (t >= a) + (t >= b);
    return n;
  }
  /// Whether the backward pass must restart at `prev` instead of stepping from `cur` to it.
  template <class L>
  bool cut(const EpochRecord<L>& cur, const EpochRecord<L>& prev) const {
    if (cur.flags & kReset) return true;
    if (spans.empty()) return false;
    return std::isfinite(onset(cur.t)) || segment(cur.t) != segment(prev.t);
  }
};

// One RTS step from the smoothed (xs, Ps) at `cur`'s posterior to the smoothed correction d and covariance Ps_prev
// about `prev`'s posterior (the formulas in smoother.hpp). `cur` has kPredict.
template <class L>
void rts_back(const EpochRecord<L>& cur, const EpochRecord<L>& prev, const Nominal& xs,
              const Eigen::Matrix<double, L::N, 1>& d_cur, const Eigen::Matrix<double, L::N, L::N>& Ps,
              const SmoothOptions& so, Eigen::Matrix<double, L::N, 1>& d, Eigen::Matrix<double, L::N, L::N>& Ps_prev) {
  constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  VecN e;
  MatN Pe;
  if (cur.flags & kUpdate) {
    e = boxminus<L>(xs, cur.prior);
    if (so.reset == SmootherReset::FirstOrder) {
      // J P J^T with J = I except the 3x3 attitude (and mount) diagonal blocks: only those rows and columns.
      const VecN D = boxminus<L>(cur.post, cur.prior);
      const Mat3 Jp = Mat3::Identity() - 0.5 * skew(D.template segment<3>(L::PSI));
      Pe = Ps;
      Pe.template middleRows<3>(L::PSI) = Jp * Ps.template middleRows<3>(L::PSI);
      if constexpr (L::has_mount) {
        const Mat3 Jm = Mat3::Identity() - 0.5 * skew(D.template segment<3>(L::MNT));
        Pe.template middleRows<3>(L::MNT) = Jm * Ps.template middleRows<3>(L::MNT);
        Pe.template middleCols<3>(L::MNT) = (Pe.template middleCols<3>(L::MNT) * Jm.transpose()).eval();
      }
      Pe.template middleCols<3>(L::PSI) = (Pe.template middleCols<3>(L::PSI) * Jp.transpose()).eval();
    } else {
      Pe = Ps;
    }
  } else {
    e = d_cur;  // the prior is the posterior
    Pe = Ps;
  }
  // Phi P^+ from Phi's structure (rows r, v, psi full; the others diagonal), exact unless Phi was stored dense.
  MatN PhiP;
  if (cur.flags & kDensePhi) {
    PhiP.noalias() = cur.Phi * prev.P_post;
  } else {
    PhiP.template topRows<9>().noalias() = cur.Phi.template topRows<9>() * prev.P_post;
    for (int i = 9; i < N; ++i) PhiP.row(i) = cur.Phi(i, i) * prev.P_post.row(i);
  }
  rts_step_phip<N>(e, Pe, prev.P_post, PhiP, cur.P_prior, d, Ps_prev);
}

// The records newest first, two at a time: step(cur, prev) carries the smoothed state from cur's posterior to
// prev's, emit(r) writes r's row if one is due, whole(r) gives the smoothed state and whole covariance at r (the
// first record's: the start of the backfill).
template <class L, class Step, class Emit, class Whole>
SmoothedStart<L> walk_back(SpillStack& recs, Step&& step, Emit&& emit, Whole&& whole) {
  const double *b, *e;
  EpochRecord<L> ra, rb;  // the two records in use, swapped by pointer (each is ~13 kB)
  EpochRecord<L>* pc = &ra;
  EpochRecord<L>* pp = &rb;
  SmoothedStart<L> start;
  if (!recs.pop_view(b, e)) return start;
  unpack(b, e, *pc);
  emit(*pc);
  while (recs.pop_view(b, e)) {
    unpack(b, e, *pp);
    step(*pc, *pp);
    emit(*pp);
    std::swap(pc, pp);
  }
  start.valid = true;
  start.t = pc->t;
  start.imu = pc->imu;
  whole(*pc, start.x, start.P);
  start.hyp = pc->hypothesis;
  start.weight = pc->weight;
  return start;
}

template <class L>
SmoothedStart<L> backward_rts(SpillStack& recs, SpillStack& rows, const FilterConfig& cfg, const SmoothOptions& so,
                              const Unsmoothed& skip, long& nrows) {
  constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  std::vector<double> row;
  bool first = true;
  VecN d = VecN::Zero();
  MatN Ps;
  Nominal xs;
  auto emit = [&](const EpochRecord<L>& r) {
    if (first) {  // the last epoch is the filter's
      Ps = r.P_post;
      xs = r.post;
      first = false;
    }
    if (!(r.flags & kOutput)) return;
    const double onset = skip.onset(r.t);
    if (std::isfinite(onset)) push_row<L>(rows, cfg, r.t, r.flags, r.hypothesis, r.weight, r.post, r.P_post, r.imu, row, onset);
    else push_row<L>(rows, cfg, r.t, r.flags, r.hypothesis, r.weight, xs, Ps, r.imu, row);
    ++nrows;
  };
  auto step = [&](const EpochRecord<L>& cur, const EpochRecord<L>& prev) {
    if (!(cur.flags & kPredict) || skip.cut(cur, prev)) {
      // Restart the recursion at the filter: across a re-initialization or a span not smoothed (and, not
      // expected, where an epoch after the first was not predicted into).
      d.setZero();
      Ps = prev.P_post;
    } else {
      const MatN Ps_cur = Ps;
      const VecN d_cur = d;
      rts_back<L>(cur, prev, xs, d_cur, Ps_cur, so, d, Ps);
    }
    xs = boxplus<L>(prev.post, d);
  };
  auto whole = [&](const EpochRecord<L>&, Nominal& x, MatN& P) {
    x = xs;
    P = Ps;
  };
  return walk_back<L>(recs, step, emit, whole);
}

// The adjoint (modified Bryson-Frazier) form over the same records (docs/smoother.md): lam, Lam about each epoch's
// posterior, smoothed d = -P^+ lam, P^s = P^+ - P^+ Lam P^+. Backward over an update (W, H~, z; P <- P - W W^T):
//   lam <- lam - H~^T (W^T lam + z),   Lam <- (I - W H~)^T Lam (I - W H~) + H~^T H~
// and over a predict: lam <- Phi^T lam, Lam <- Phi^T Lam Phi. No P^- inverse; Qd is not needed. An epoch whose P
// changed other than by its reported updates (no kAdjStep) is stepped by RTS and converted back (P^+ inverse there).

// One update of the adjoint recursion: A rows over K columns (compile-time for the common shapes, Eigen::Dynamic
// otherwise; a, k are the run-time sizes). With E = Lam W H~ (non-zero only in the columns cols),
//   Lam <- Lam - E - E^T + H~^T (W^T Lam W + I) H~,   lam <- lam - H~^T (W^T lam + z).
// Coefficient-based (lazy) products: Eigen's blocked GEMM costs more than it saves at these skinny sizes.
template <int N, int A, int K>
void adjoint_update_shape(int a, int k, const double* W_, const int* cols, const double* Ht_, const double* z_,
                          Eigen::Matrix<double, N, 1>& lam, Eigen::Matrix<double, N, N>& Lam) {
  const Eigen::Map<const Eigen::Matrix<double, N, A>> W(W_, N, a);
  const Eigen::Map<const Eigen::Matrix<double, A, K>> Ht(Ht_, a, k);
  const Eigen::Map<const Eigen::Matrix<double, A, 1>> z(z_, a);
  const Eigen::Matrix<double, A, 1> g = W.transpose() * lam + z;
  const Eigen::Matrix<double, N, A> B = Lam.lazyProduct(W);
  const Eigen::Matrix<double, N, K> E = B.lazyProduct(Ht);
  Eigen::Matrix<double, A, A> M = W.transpose().lazyProduct(B);
  M.diagonal().array() += 1.0;
  const Eigen::Matrix<double, A, K> MH = M.lazyProduct(Ht);
  const Eigen::Matrix<double, K, K> G = Ht.transpose().lazyProduct(MH);
  for (int j = 0; j < k; ++j) Lam.col(cols[j]) -= E.col(j);
  for (int j = 0; j < k; ++j) Lam.row(cols[j]) -= E.col(j).transpose();
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) Lam(cols[i], cols[j]) += 0.5 * (G(i, j) + G(j, i));
  const Eigen::Matrix<double, K, 1> hg = Ht.transpose() * g;
  for (int j = 0; j < k; ++j) lam(cols[j]) -= hg(j);
}

// Steps back over one recorded update ([A, K, cols, W, H~, z]), advancing p past it.
template <class L>
void adjoint_update(const double*& p, Eigen::Matrix<double, L::N, 1>& lam, Eigen::Matrix<double, L::N, L::N>& Lam) {
  constexpr int N = L::N;
  const int A = static_cast<int>(p[0]), K = static_cast<int>(p[1]);
  int cols[N];
  for (int j = 0; j < K; ++j) cols[j] = static_cast<int>(p[2 + j]);
  const double* W = p + 2 + K;
  const double* Ht = W + N * A;
  const double* z = Ht + A * K;
  p = z + A;
  constexpr int X = Eigen::Dynamic;
  if (A == 3 && K == 9) adjoint_update_shape<N, 3, 9>(A, K, W, cols, Ht, z, lam, Lam);  // NHC + roll (aligned)
  else if (A == 3 && K == 6) adjoint_update_shape<N, 3, 6>(A, K, W, cols, Ht, z, lam, Lam);  // (standard)
  else if (A == 3 && K == 3) adjoint_update_shape<N, 3, 3>(A, K, W, cols, Ht, z, lam, Lam);  // GNSS position
  else if (A == 1) adjoint_update_shape<N, 1, X>(A, K, W, cols, Ht, z, lam, Lam);            // speed, course
  else adjoint_update_shape<N, X, X>(A, K, W, cols, Ht, z, lam, Lam);
}

template <class L>
void adjoint_predict(const EpochRecord<L>& r, Eigen::Matrix<double, L::N, 1>& lam,
                     Eigen::Matrix<double, L::N, L::N>& Lam) {
  constexpr int N = L::N;
  using MatN = Eigen::Matrix<double, N, N>;
  if (r.flags & kDensePhi) {
    lam = (r.Phi.transpose() * lam).eval();
    const MatN Y = Lam * r.Phi;
    Lam.noalias() = r.Phi.transpose() * Y;
    Lam = (0.5 * (Lam + Lam.transpose())).eval();
    return;
  }
  // Phi's pattern (phi_col): Phi = [A B~; 0 D] with A = Phi(0:9, 0:9), D diagonal and B~ (9 x M) non-zero only in
  // the bias columns (B, 9 x NB, from column K0 = L::BA; the mount columns of the top rows are zero). Then
  //   Phi^T Lam Phi = [A^T L11 A, A^T C; C^T A, B~^T C + D (L21 B~ + L22 D)],  C = L11 B~ + L12 D,
  // formed by blocks: about two thirds of the multiplications of Phi^T (Lam Phi) over the dense top rows.
  constexpr int M = N - 9, K0 = L::BA, NB = N - K0, OB = K0 - 9;
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  using Mat9M = Eigen::Matrix<double, 9, M>;
  using MatM = Eigen::Matrix<double, M, M>;
  const Mat9 A = r.Phi.template topLeftCorner<9, 9>();
  const Eigen::Matrix<double, 9, NB> B = r.Phi.template block<9, NB>(0, K0);
  const Eigen::Matrix<double, M, 1> D = r.Phi.diagonal().template tail<M>();
  Eigen::Matrix<double, N, 1> l2;
  l2.template head<9>().noalias() = A.transpose() * lam.template head<9>();
  l2.template tail<M>() = D.cwiseProduct(lam.template tail<M>());
  l2.template segment<NB>(K0).noalias() += B.transpose() * lam.template head<9>();
  lam = l2;
  const Mat9 L11 = Lam.template topLeftCorner<9, 9>();
  Mat9M C = Lam.template topRightCorner<9, M>() * D.asDiagonal();
  C.template rightCols<NB>() += L11.lazyProduct(B);
  const Mat9 L11A = L11.lazyProduct(A);
  const Mat9 T11 = A.transpose().lazyProduct(L11A);
  const Mat9M T12 = A.transpose().lazyProduct(C);
  MatM T22 = D.asDiagonal() * Lam.template bottomRightCorner<M, M>() * D.asDiagonal();
  T22.template rightCols<NB>() += D.asDiagonal() * Lam.template bottomLeftCorner<M, 9>().lazyProduct(B);
  T22.template bottomRows<NB>() += B.transpose().lazyProduct(C);
  static_assert(OB >= 0 && OB + NB == M);
  Lam.template topLeftCorner<9, 9>() = 0.5 * (T11 + T11.transpose());
  Lam.template topRightCorner<9, M>() = T12;
  Lam.template bottomLeftCorner<M, 9>() = T12.transpose();
  Lam.template bottomRightCorner<M, M>() = 0.5 * (T22 + T22.transpose());
}

template <class L>
SmoothedStart<L> backward_adjoint(SpillStack& recs, SpillStack& rows, const FilterConfig& cfg,
                                  const SmoothOptions& so, const Unsmoothed& skip, long& nrows, long& nrts) {
  constexpr int N = L::N;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  std::vector<double> row;
  VecN lam = VecN::Zero();  // the last epoch is the filter's
  MatN Lam = MatN::Zero();
  Nominal xs;
  MatN Ps;
  VecN d;
  std::vector<const double*> starts;
  // The smoothed state at r's posterior from the adjoints: d = -P lam (x^s = x^+ (+) d), Ps = P - P Lam P.
  auto state = [&](const EpochRecord<L>& r) {
    d.noalias() = -(r.P_post * lam);
    xs = boxplus<L>(r.post, d);
  };
  auto smoothed = [&](const EpochRecord<L>& r) {
    state(r);
    MatN PL;
    PL.noalias() = r.P_post * Lam;
    Ps = r.P_post;
    Ps.noalias() -= PL * r.P_post;
    Ps = (0.5 * (Ps + Ps.transpose())).eval();
  };
  // For a row only what derive_epoch_outputs reads (navigator.cpp): the diagonal of the position and velocity
  // blocks and the whole block from the attitude on (attitude, mount, biases: indices PSI..N-1, contiguous), a
  // third of the products of the whole Ps. The other entries are left at NaN. AdjointFormEqualsRts compares every
  // SD column of the rows against RTS's, which forms the whole Ps.
  auto emit = [&](const EpochRecord<L>& r) {
    if (!(r.flags & kOutput)) return;
    if (const double onset = skip.onset(r.t); std::isfinite(onset)) {
      push_row<L>(rows, cfg, r.t, r.flags, r.hypothesis, r.weight, r.post, r.P_post, r.imu, row, onset);
      ++nrows;
      return;
    }
    constexpr int T = N - L::PSI;
    state(r);
    MatN Q;
    Q.noalias() = Lam * r.P_post;
    Ps.setConstant(kNaN);
    for (int i = 0; i < L::PSI; ++i) Ps(i, i) = r.P_post(i, i) - r.P_post.col(i).dot(Q.col(i));
    Eigen::Matrix<double, T, T> S = r.P_post.template bottomRightCorner<T, T>();
    S.noalias() -= r.P_post.template rightCols<T>().transpose() * Q.template rightCols<T>();
    Ps.template bottomRightCorner<T, T>() = 0.5 * (S + S.transpose());
    push_row<L>(rows, cfg, r.t, r.flags, r.hypothesis, r.weight, xs, Ps, r.imu, row);
    ++nrows;
  };
  auto step = [&](const EpochRecord<L>& cur, const EpochRecord<L>& prev) {
    if (!(cur.flags & kPredict) || skip.cut(cur, prev)) {
      lam.setZero();  // restart at the filter (see backward_rts)
      Lam.setZero();
    } else if (cur.flags & kAdjStep) {
      // The updates newest first: find each one's start, then step back over them.
      starts.clear();
      const double* p = cur.updates.data();
      for (int u = 0; u < cur.n_updates; ++u) {
        const int A = static_cast<int>(p[0]), K = static_cast<int>(p[1]);
        starts.push_back(p);
        p += 2 + K + N * A + A * K + A;
      }
      for (auto it = starts.rbegin(); it != starts.rend(); ++it) {
        const double* q = *it;
        adjoint_update<L>(q, lam, Lam);
      }
      adjoint_predict<L>(cur, lam, Lam);
    } else {
      // RTS over this epoch, then back to adjoints about prev's posterior: lam = -P^-1 d, Lam = P^-1 (P - Ps) P^-1.
      ++nrts;
      smoothed(cur);
      VecN d_prev;
      MatN Ps_prev;
      rts_back<L>(cur, prev, xs, d, Ps, so, d_prev, Ps_prev);
      MatN Pinv = MatN::Identity();
      if (!spd_solve_in_place<N>(prev.P_post, Pinv)) Pinv = prev.P_post.ldlt().solve(MatN::Identity()).eval();
      lam = -(Pinv * d_prev);
      const MatN T = Pinv * (prev.P_post - Ps_prev);
      Lam.noalias() = T * Pinv;
      Lam = (0.5 * (Lam + Lam.transpose())).eval();
    }
  };
  auto whole = [&](const EpochRecord<L>& r, Nominal& x, MatN& P) {
    smoothed(r);
    x = xs;
    P = Ps;
  };
  return walk_back<L>(recs, step, emit, whole);
}

template <class L>
SmoothedStart<L> backward(SpillStack& recs, SpillStack& rows, const FilterConfig& cfg, const SmoothOptions& so,
                          const Unsmoothed& skip, SmoothStats& st) {
  return so.form == SmootherForm::Adjoint ? backward_adjoint<L>(recs, rows, cfg, so, skip, st.rows, st.rts_epochs)
                                          : backward_rts<L>(recs, rows, cfg, so, skip, st.rows);
}

// Rows before the filter's initialization (newest first from `pre`): the smoothed state at the first recorded
// epoch mechanized backwards over the raw samples (strapdown in reverse with the smoothed biases; the Earth and
// transport rates and Coriolis, < 1e-4 rad/s and 3e-3 m/s^2, are neglected over these seconds), its covariance
// grown by the process noise, for at most so.max_backfill_s; earlier rows stay uninitialized.
template <class L>
void backfill(SpillStack& pre, SpillStack& rows, const FilterConfig& cfg, const SmoothOptions& so,
              SmoothedStart<L> st, long& nrows) {
  constexpr int N = L::N;
  using MatN = Eigen::Matrix<double, N, N>;
  const Eigen::Matrix<double, N, 1> qc = continuous_noise_diag<L>(cfg.process_noise());
  std::vector<double> b, row;
  bool extrap = st.valid;
  const double t_first = st.t;
  Nominal x = st.x;
  MatN P = st.P;
  ImuSample s1 = st.imu;  // the later sample of the interval being undone
  double t1 = st.t;
  while (pre.pop(b)) {
    const double t = b[0];
    const bool out = b[1] != 0.0;
    ImuSample s0;
    s0.time = b[3];
    s0.f_is_s = Vec3(b[4], b[5], b[6]);
    s0.omega_is_s = Vec3(b[7], b[8], b[9]);
    const double dt = t1 - t;
    if (extrap && (!(dt > 0.0) || dt > cfg.max_imu_gap_s || t_first - t > so.max_backfill_s)) extrap = false;
    if (extrap) {
      const Vec3 f0 = s0.f_is_s - x.b_a, w0 = s0.omega_is_s - x.b_g;
      const Vec3 f1 = s1.f_is_s - x.b_a, w1 = s1.omega_is_s - x.b_g;
      const Vec3 w = cfg.imu_zoh ? w0 : Vec3(0.5 * (w0 + w1));
      const Vec3 f = cfg.imu_zoh ? f0 : Vec3(0.5 * (f0 + f1));
      const Mat3 C1 = x.nav.C_t_s;
      const Mat3 Cm = C1 * Exp(Vec3(-0.5 * dt * w));
      x.nav.C_t_s = C1 * Exp(Vec3(-dt * w));
      const Vec3 v1 = x.nav.v_ts_t;
      x.nav.v_ts_t = v1 - (Cm * f + earth::gravity_t(x.nav.lat, x.nav.h)) * dt;
      const Vec3 vm = 0.5 * (v1 + x.nav.v_ts_t);
      const earth::Radii R = earth::radii(x.nav.lat);
      x.nav.lat -= vm.x() * dt / (R.R_N + x.nav.h);
      x.nav.lon = wrap_pi(x.nav.lon - vm.y() * dt / ((R.R_E + x.nav.h) * std::cos(x.nav.lat)));
      x.nav.h += vm.z() * dt;
      MatN Phi = MatN::Identity();
      Phi.template block<3, 3>(L::R, L::V) = -dt * Mat3::Identity();
      P = (Phi * P * Phi.transpose()).eval();
      P.diagonal() += qc * dt;
      s1 = s0;
      t1 = t;
    }
    if (!out) continue;
    if (extrap) {
      push_row<L>(rows, cfg, t, b[2] != 0.0 ? unsigned(kGap) : 0u, st.hyp, st.weight, x, P, s0, row);
    } else {
      NavEpoch e;  // uninitialized: only the time (nav.csv writes NaN elsewhere)
      e.time = t;
      e.status = NavStatus::Uninitialized;
      e.imu_gap = b[2] != 0.0;
      put_epoch(e, row);
      rows.push(row.data(), row.size());
    }
    ++nrows;
  }
}

// A pass over the trip: run_filter's own merge loop and input checks (run_stream.hpp, merge_trip). `pushing` points
// at the sample being pushed while push_imu runs.
void drive(const ImuReaderFactory& make, const GnssSeries& gnss, const RunOptions& opt, Navigator& nav,
           InputCheck& check, const ImuSample** pushing = nullptr) {
  struct Source {
    ImuReader next_;
    bool next(ImuSample& s) { return next_(s); }
  } src{make()};
  merge_trip(src, gnss, opt, nav, check, [&](const ImuSample& s) {
    if (pushing) *pushing = &s;
  }, [](const ImuSample&) {});
}

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
double cpu_now() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

template <class L>
NavSummary recorded_pass(const ImuReaderFactory& imu, const GnssSeries& gnss, const FilterConfig& cfg,
                         const RunOptions& opt, SpillStack& pre, SpillStack& recs, SmoothStats& st,
                         SmootherForm form, double adjoint_max_sd, InputCheck& check) {
  Navigator nav(cfg);
  const ImuSample* pushing = nullptr;
  // run_filter's selection of rows (row_schedule.hpp), shared with the recorder (it asks the filter for P only
  // where a row is due).
  RowSchedule sched(row_period(opt.output_rate_hz));
  Recorder<L> rec(recs, form == SmootherForm::Adjoint, adjoint_max_sd, sched);
  nav.set_recorder(&rec);
  nav.on_epoch([&](const NavEpoch& e) {
    const bool out = !(!opt.keep_uninitialized && e.status == NavStatus::Uninitialized) && sched.select(e.time);
    if (e.status == NavStatus::Uninitialized) {
      // Before initialization: the raw sample (for the backward extrapolation) and whether a row is due.
      const ImuSample& x = *pushing;
      const double b[10] = {e.time, out ? 1.0 : 0.0, e.imu_gap ? 1.0 : 0.0, x.time, x.f_is_s.x(), x.f_is_s.y(),
                            x.f_is_s.z(), x.omega_is_s.x(), x.omega_is_s.y(), x.omega_is_s.z()};
      pre.push(b, 10);
      return;
    }
    rec.meta(e, out);
  }, Navigator::EpochSelect{0.0, true, /*derive=*/false});  // the rows come from the backward pass
  drive(imu, gnss, opt, nav, check, &pushing);
  rec.finish();
  nav.set_recorder(static_cast<StepRecorder<L::N>*>(nullptr));
  st.records = rec.records() + rec.folded();
  st.folded = rec.folded();
  return nav.summary();
}

}  // namespace

Eigen::Matrix<double, 18, 18> smoother_reset_jacobian18(const Eigen::Matrix<double, 18, 1>& D) {
  return reset_jacobian<AlignedLayout>(D);
}
Eigen::Matrix<double, 15, 15> smoother_reset_jacobian15(const Eigen::Matrix<double, 15, 1>& D) {
  return reset_jacobian<StandardLayout>(D);
}

RunResult run_smoothed(const ImuReaderFactory& imu, const GnssSeries& gnss, const FilterConfig& cfg,
                       const RunOptions& opt, const std::function<void(const NavEpoch&)>& sink,
                       const SmoothOptions& so, SmoothStats* stats) {
  SmoothStats st;
  st.form = so.form;
  RunResult out;
  auto deliver = [&](const NavEpoch& e) {
    if (sink) sink(e);
    else out.epochs.push_back(e);
  };
  // The passes run the forward filter's own configuration, detectors included: the standstill hold is a recorded
  // predict, the other covariance edits reach the recorder (Filter, CovEdit), and the handling events' spans are
  // left unsmoothed (Unsmoothed).
  FilterConfig rc = cfg;
  std::optional<NavSummary> bank_summary;
  if (rc.bank_size > 1 && rc.bank_force_hypothesis < 0) {
    // The bank pass: which hypothesis wins (no rows, no recording).
    const auto t0 = Clock::now();
    const double c0 = cpu_now();
    Navigator nav(rc);
    InputCheck unused(opt.check);  // the recorded pass's checks are reported (the same samples)
    drive(imu, gnss, opt, nav, unused);
    bank_summary = nav.summary();
    st.bank_pass_s = since(t0);
    st.bank_pass_cpu_s = cpu_now() - c0;
    ++st.forward_passes;
    const BankResult& b = bank_summary->bank;
    int pick = b.winner;
    if (pick < 0 && !b.final_weights.empty()) {
      // The bank never settled (a short trip): the hypothesis weighed highest at the end, the one the forward
      // run's last rows come from. Left running, the recorded pass would record nothing until the bank settles,
      // and the rows due before that would be lost.
      pick = static_cast<int>(std::max_element(b.final_weights.begin(), b.final_weights.end()) -
                              b.final_weights.begin());
    }
    if (pick >= 0) {
      rc.bank_force_hypothesis = pick;
      st.hypothesis = pick;
      // The forward run watches for handling only once its bank has ended; the recorded pass, which has no bank,
      // waits as long (a bank that never ended: never), or it would judge the mount while it is still settling.
      rc.hd_start_time = std::isfinite(b.end_time) ? b.end_time : std::numeric_limits<double>::infinity();
    }
  }
  SpillStack recs(so.memory_budget_bytes, so.spill_dir);
  SpillStack rows(so.row_budget_bytes, so.spill_dir);
  SpillStack pre(std::size_t{8} << 20, so.spill_dir, std::size_t{1} << 20);
  const auto t1 = Clock::now();
  const double c1 = cpu_now();
  InputCheck check(opt.check);
  // The layout the forward filter runs (navigator.hpp, with_layout).
  NavSummary sum = with_layout(rc, [&](auto layout) {
    return recorded_pass<decltype(layout)>(imu, gnss, rc, opt, pre, recs, st, so.form, so.adjoint_max_sd, check);
  });
  take_input_checks(check, opt, out);
  st.forward_s = since(t1);
  st.forward_cpu_s = cpu_now() - c1;
  ++st.forward_passes;
  st.record_bytes = recs.pushed_bytes();
  const auto t2 = Clock::now();
  const double c2 = cpu_now();
  const Unsmoothed skip(sum);
  with_layout(rc, [&](auto layout) {
    using La = decltype(layout);
    backfill<La>(pre, rows, rc, so, backward<La>(recs, rows, rc, so, skip, st), st.rows);
  });
  st.backward_s = since(t2);
  st.backward_cpu_s = cpu_now() - c2;
  st.spilled_bytes = recs.spilled_bytes() + rows.spilled_bytes();
  std::vector<double> buf;
  NavEpoch e;
  while (rows.pop(buf)) {
    get_epoch(buf, e);
    deliver(e);
  }
  st.peak_memory_bytes = recs.peak_bytes() + rows.peak_bytes();
  // The forward filter's summary (bank, counters, convergence): that of the bank pass when there was one.
  out.summary = bank_summary ? *bank_summary : sum;
  // The handling events are those of the recorded pass (the rows' own).
  out.summary.handling = sum.handling;
  out.summary.handling_events = sum.handling_events;
  if (stats) *stats = st;
  return out;
}

RunResult run_smoothed(const ImuSeries& imu, const GnssSeries& gnss, const FilterConfig& cfg, const RunOptions& opt,
                       const std::function<void(const NavEpoch&)>& sink, const SmoothOptions& so,
                       SmoothStats* stats) {
  const ImuReaderFactory make = [&imu]() -> ImuReader {
    return [&imu, k = std::size_t{0}](ImuSample& s) mutable {
      if (k >= imu.samples.size()) return false;
      s = imu.samples[k++];
      return true;
    };
  };
  return run_smoothed(make, gnss, cfg, opt, sink, so, stats);
}

}  // namespace phonenav
