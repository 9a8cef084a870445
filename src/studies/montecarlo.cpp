// Monte Carlo study (the paper's Fig. 4): N trials through the filter, scored against the truth on a time grid.
//
// Definitions (docs/results.md "Definitions"):
//  * vehicle error: ZYX Euler differences estimate - truth, wrapped to (-pi, pi] (as the authors' Main2.m);
//  * per-time RMSE(t) over the runs that have an estimate at t; "time-averaged RMSE" over a span is
//    sqrt(mean_t RMSE(t)^2) (the RMS over runs and time: the definition that reproduces the paper's 5.74/4.29 for
//    the zero estimate and SOURCE.md's figures from the authors' outputs); the mean of RMSE(t) is reported too;
//  * theoretical SD: NavEpoch::vehicle_sd (eq. 17 mapped to Euler angles), averaged over runs (and time);
//  * mount error: dpsi_sb = Log(C_s_b,true C_s_b,est^T) (phone frame, our error-state definition), its norm is the
//    rotation-angle error; SD per axis sqrt(diag cov_psi_sb), and sqrt(trace) beside the rotation angle;
//  * NEES of the vehicle attitude: e = Log(C_t_b,true C_t_b,est^T) (t frame; truth = Exp(e) estimate),
//    e^T cov_psi_tb^-1 e, averaged over runs per time; the 95 % band of that mean for N runs and 3 dof is
//    [chi2_0.025(3N), chi2_0.975(3N)] / N;
//  * convergence time: the first epoch after the last epoch whose mount error was >= converge_deg (or that had no
//    estimate); a run whose last epoch is above has not converged; failed: final mount error > fail_deg.
#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>

#include "parallel.hpp"
#include "phonenav/config.hpp"
#include "phonenav/ekf.hpp"
#include "phonenav/error.hpp"
#include "phonenav/json_number.hpp"
#include "phonenav/run.hpp"
#include "phonenav/smoother.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::studies {
namespace {

using nlohmann::json;

/// Scored values of one run at one grid time (radians). NaN when not available.
struct BinVals {
  double err[3] = {kNaN, kNaN, kNaN};
  double sd[3] = {kNaN, kNaN, kNaN};
  double mang = kNaN;
  double merr[3] = {kNaN, kNaN, kNaN};
  double msd[3] = {kNaN, kNaN, kNaN};
  double msd_ang = kNaN;
  double nees = kNaN;
};

/// One filter's (ours or the authors') scored run.
struct Scored {
  std::vector<BinVals> bins;
  std::vector<double> bin_dist;  // |epoch time - grid time| of the epoch kept in the bin; +inf: empty
  double final_mount_err = kNaN;  // rad
  double conv_time = kNaN;        // s since t0; NaN: not converged
  double first_time = kNaN;       // first scored epoch, s since t0
  Euler mount_est;                // final estimate
  bool have_mount_est = false;
  double rms_after[3] = {kNaN, kNaN, kNaN};  // this run's RMS vehicle error over t - t0 >= settle (rad)

  void finish(double grid, double settle) {
    double s2[3] = {0, 0, 0};
    long n = 0;
    for (std::size_t k = 0; k < bins.size(); ++k) {
      if (!std::isfinite(bin_dist[k]) || k * grid < settle - 1e-9 || !std::isfinite(bins[k].err[0])) continue;
      for (int i = 0; i < 3; ++i) s2[i] += bins[k].err[i] * bins[k].err[i];
      ++n;
    }
    if (n > 0)
      for (int i = 0; i < 3; ++i) rms_after[i] = std::sqrt(s2[i] / n);
  }

  void resize(std::size_t K) {
    bins.assign(K, BinVals{});
    bin_dist.assign(K, std::numeric_limits<double>::infinity());
  }
  // Adds an epoch's values at time tau (s since t0); `ok`: there is an estimate.
  void add(double tau, bool ok, const BinVals& v, double grid, double conv_thr) {
    const bool bad = !ok || !(v.mang < conv_thr);
    if (bad) conv_time = kNaN;
    else if (!std::isfinite(conv_time)) conv_time = tau;
    if (ok) {
      final_mount_err = v.mang;
      if (!std::isfinite(first_time)) first_time = tau;
    } else {
      final_mount_err = kNaN;
    }
    if (!ok) return;
    const long k = std::lround(tau / grid);
    if (k < 0 || k >= static_cast<long>(bins.size())) return;
    const double d = std::abs(tau - k * grid);
    if (d > 0.5 * grid + 1e-9 || d >= bin_dist[k]) return;
    bin_dist[k] = d;
    bins[k] = v;
  }
};

struct RunRecord {
  int index = 0;
  std::uint64_t seed = 0;
  std::string name;
  std::size_t K = 0;
  // truth on the grid
  std::vector<double> true_roll, true_pitch, roll_bound, roll_oracle;  // NaN where the truth does not cover the bin
  Scored ours, ref;
  bool has_ref = false;
  NavSummary summary;
  bool has_mount = false;
  Euler mount_true;
  Vec3 lever_true = Vec3::Constant(kNaN);  // Trial::lever_arm_b
  double slip_true = kNaN;
};

/// Per-bin sums over runs.
struct Accum {
  std::vector<long> n;
  std::vector<std::array<double, 3>> se, sd;
  std::vector<std::array<long, 3>> n_sd;
  std::vector<double> mse_ang, msd_ang;
  std::vector<std::array<double, 3>> mse, msd;
  std::vector<long> n_m, n_msd;
  std::vector<double> nees;
  std::vector<long> n_nees;
  void grow(std::size_t K) {
    if (n.size() >= K) return;
    n.resize(K, 0);
    se.resize(K, {0, 0, 0});
    sd.resize(K, {0, 0, 0});
    n_sd.resize(K, {0, 0, 0});
    mse_ang.resize(K, 0);
    msd_ang.resize(K, 0);
    mse.resize(K, {0, 0, 0});
    msd.resize(K, {0, 0, 0});
    n_m.resize(K, 0);
    n_msd.resize(K, 0);
    nees.resize(K, 0);
    n_nees.resize(K, 0);
  }
  void add(const Scored& s) {
    grow(s.bins.size());
    for (std::size_t k = 0; k < s.bins.size(); ++k) {
      if (!std::isfinite(s.bin_dist[k])) continue;
      const BinVals& v = s.bins[k];
      if (std::isfinite(v.err[0]) && std::isfinite(v.err[1]) && std::isfinite(v.err[2])) {
        ++n[k];
        for (int i = 0; i < 3; ++i) se[k][i] += v.err[i] * v.err[i];
      }
      for (int i = 0; i < 3; ++i)
        if (std::isfinite(v.sd[i])) {
          sd[k][i] += v.sd[i];
          ++n_sd[k][i];
        }
      if (std::isfinite(v.mang)) {
        ++n_m[k];
        mse_ang[k] += v.mang * v.mang;
        for (int i = 0; i < 3; ++i) mse[k][i] += v.merr[i] * v.merr[i];
      }
      if (std::isfinite(v.msd[0]) && std::isfinite(v.msd[1]) && std::isfinite(v.msd[2])) {
        ++n_msd[k];
        for (int i = 0; i < 3; ++i) msd[k][i] += v.msd[i];
        msd_ang[k] += v.msd_ang;
      }
      if (std::isfinite(v.nees)) {
        nees[k] += v.nees;
        ++n_nees[k];
      }
    }
  }
};

struct TruthAccum {
  std::vector<double> zr, zp, rb, ro;
  std::vector<long> n;
  void add(const RunRecord& r) {
    if (n.size() < r.K) {
      zr.resize(r.K, 0);
      zp.resize(r.K, 0);
      rb.resize(r.K, 0);
      ro.resize(r.K, 0);
      n.resize(r.K, 0);
    }
    for (std::size_t k = 0; k < r.K; ++k) {
      if (!std::isfinite(r.true_roll[k])) continue;
      ++n[k];
      zr[k] += r.true_roll[k] * r.true_roll[k];
      zp[k] += r.true_pitch[k] * r.true_pitch[k];
      rb[k] += r.roll_bound[k] * r.roll_bound[k];
      ro[k] += r.roll_oracle[k] * r.roll_oracle[k];
    }
  }
};

double quantile(std::vector<double> v, double p) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = p * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  const double f = pos - i;
  if (i + 1 >= v.size()) return v.back();
  return v[i] * (1 - f) + v[i + 1] * f;
}

double r2d(double x) { return std::isfinite(x) ? rad2deg(x) : kNaN; }
json rpy(const double* v) { return {{"roll", json_number(v[0])}, {"pitch", json_number(v[1])}, {"yaw", json_number(v[2])}}; }

/// Averages over bins selected by `sel`: returns sqrt(mean of per-bin MSE) and mean of per-bin RMSE.
struct SpanStats {
  double rms[3] = {kNaN, kNaN, kNaN}, mean_rmse[3] = {kNaN, kNaN, kNaN}, sd[3] = {kNaN, kNaN, kNaN};
  double m_rms_ang = kNaN, m_rms[3] = {kNaN, kNaN, kNaN}, m_sd[3] = {kNaN, kNaN, kNaN}, m_sd_ang = kNaN;
  double nees = kNaN;
  double nees_in_band = kNaN;
  long bins = 0;
};

SpanStats span_stats(const Accum& a, double grid, double tau_lo, double tau_hi, int runs) {
  SpanStats s;
  double mse[3] = {0, 0, 0}, mr[3] = {0, 0, 0}, sd[3] = {0, 0, 0};
  long nb = 0, nsd[3] = {0, 0, 0};
  double m_ang = 0, m_ax[3] = {0, 0, 0}, m_sd[3] = {0, 0, 0}, m_sd_ang = 0;
  long nm = 0, nmsd = 0;
  double nees = 0;
  long nn = 0, in_band = 0;
  const double lo = runs > 0 ? chi2_quantile(3 * runs, 0.025) / runs : kNaN;
  const double hi = runs > 0 ? chi2_quantile(3 * runs, 0.975) / runs : kNaN;
  for (std::size_t k = 0; k < a.n.size(); ++k) {
    const double tau = k * grid;
    if (tau < tau_lo - 1e-9 || tau > tau_hi + 1e-9) continue;
    if (a.n[k] > 0) {
      ++nb;
      for (int i = 0; i < 3; ++i) {
        const double m = a.se[k][i] / a.n[k];
        mse[i] += m;
        mr[i] += std::sqrt(m);
      }
    }
    for (int i = 0; i < 3; ++i)
      if (a.n_sd[k][i] > 0) {
        sd[i] += a.sd[k][i] / a.n_sd[k][i];
        ++nsd[i];
      }
    if (a.n_m[k] > 0) {
      ++nm;
      m_ang += a.mse_ang[k] / a.n_m[k];
      for (int i = 0; i < 3; ++i) m_ax[i] += a.mse[k][i] / a.n_m[k];
    }
    if (a.n_msd[k] > 0) {
      ++nmsd;
      for (int i = 0; i < 3; ++i) m_sd[i] += a.msd[k][i] / a.n_msd[k];
      m_sd_ang += a.msd_ang[k] / a.n_msd[k];
    }
    if (a.n_nees[k] > 0) {
      const double v = a.nees[k] / a.n_nees[k];
      nees += v;
      ++nn;
      // the band for the number of runs actually averaged in this bin
      const long r = a.n_nees[k];
      const double blo = r == runs ? lo : chi2_quantile(3 * r, 0.025) / r;
      const double bhi = r == runs ? hi : chi2_quantile(3 * r, 0.975) / r;
      if (v >= blo && v <= bhi) ++in_band;
    }
  }
  s.bins = nb;
  for (int i = 0; i < 3; ++i) {
    if (nb > 0) {
      s.rms[i] = std::sqrt(mse[i] / nb);
      s.mean_rmse[i] = mr[i] / nb;
    }
    if (nsd[i] > 0) s.sd[i] = sd[i] / nsd[i];
  }
  if (nm > 0) {
    s.m_rms_ang = std::sqrt(m_ang / nm);
    for (int i = 0; i < 3; ++i) s.m_rms[i] = std::sqrt(m_ax[i] / nm);
  }
  if (nmsd > 0) {
    for (int i = 0; i < 3; ++i) s.m_sd[i] = m_sd[i] / nmsd;
    s.m_sd_ang = m_sd_ang / nmsd;
  }
  if (nn > 0) {
    s.nees = nees / nn;
    s.nees_in_band = static_cast<double>(in_band) / nn;
  }
  return s;
}

json stats_json(const Accum& a, const std::vector<const Scored*>& runs_scored, const std::vector<RunRecord*>& recs,
                double grid, double settle, double t_end, const MonteCarloOptions& opt, int runs, bool with_nees) {
  json j;
  const SpanStats after = span_stats(a, grid, settle, t_end, runs);
  const SpanStats whole = span_stats(a, grid, 0.0, t_end, runs);
  auto deg3 = [](const double* v) {
    const double d[3] = {r2d(v[0]), r2d(v[1]), r2d(v[2])};
    return rpy(d);
  };
  j["vehicle_rmse_after_settle_deg"] = deg3(after.rms);
  j["vehicle_rmse_whole_deg"] = deg3(whole.rms);
  j["vehicle_mean_rmse_after_settle_deg"] = deg3(after.mean_rmse);
  j["vehicle_mean_rmse_whole_deg"] = deg3(whole.mean_rmse);
  j["vehicle_sd_after_settle_deg"] = deg3(after.sd);
  j["vehicle_sd_whole_deg"] = deg3(whole.sd);
  {
    double ratio[3];
    for (int i = 0; i < 3; ++i) ratio[i] = after.sd[i] / after.rms[i];
    j["sd_over_rmse_after_settle"] = rpy(ratio);
  }
  json at = json::object();
  for (double T : opt.report_at_s) {
    const long k = std::lround(T / grid);
    double v[3] = {kNaN, kNaN, kNaN}, s[3] = {kNaN, kNaN, kNaN};
    if (k >= 0 && k < static_cast<long>(a.n.size())) {
      for (int i = 0; i < 3; ++i) {
        if (a.n[k] > 0) v[i] = r2d(std::sqrt(a.se[k][i] / a.n[k]));
        if (a.n_sd[k][i] > 0) s[i] = r2d(a.sd[k][i] / a.n_sd[k][i]);
      }
    }
    char key[32];
    std::snprintf(key, sizeof key, "%g", T);
    at[key] = {{"rmse", rpy(v)}, {"sd", rpy(s)}};
  }
  j["vehicle_at_deg"] = at;
  j["mount_rmse_after_settle_deg"] = {{"angle", json_number(r2d(after.m_rms_ang))},
                                      {"axis1", json_number(r2d(after.m_rms[0]))},
                                      {"axis2", json_number(r2d(after.m_rms[1]))},
                                      {"axis3", json_number(r2d(after.m_rms[2]))}};
  j["mount_sd_after_settle_deg"] = {{"angle_sqrt_trace", json_number(r2d(after.m_sd_ang))},
                                    {"axis1", json_number(r2d(after.m_sd[0]))},
                                    {"axis2", json_number(r2d(after.m_sd[1]))},
                                    {"axis3", json_number(r2d(after.m_sd[2]))}};
  std::vector<double> fin, conv;
  int not_conv = 0;
  json failed_runs = json::array(), failed_seeds = json::array(), failed_names = json::array();
  for (std::size_t r = 0; r < runs_scored.size(); ++r) {
    const Scored& s = *runs_scored[r];
    const double fe = r2d(s.final_mount_err);
    fin.push_back(std::isfinite(fe) ? fe : std::numeric_limits<double>::infinity());
    if (std::isfinite(s.conv_time)) conv.push_back(s.conv_time);
    else ++not_conv;
    if (!(fe <= opt.fail_deg)) {
      failed_runs.push_back(recs[r]->index);
      failed_seeds.push_back(recs[r]->seed);
      failed_names.push_back(recs[r]->name);
    }
  }
  j["mount_final_error_deg"] = {{"median", json_number(quantile(fin, 0.5))},
                                {"p90", json_number(quantile(fin, 0.9))},
                                {"max", json_number(fin.empty() ? kNaN : *std::max_element(fin.begin(), fin.end()))}};
  std::vector<double> conv_all = conv;  // non-converged count as +inf for the median
  for (int i = 0; i < not_conv; ++i) conv_all.push_back(std::numeric_limits<double>::infinity());
  json times = json::array();
  for (std::size_t r = 0; r < runs_scored.size(); ++r) times.push_back(json_number(runs_scored[r]->conv_time));
  j["convergence"] = {{"threshold_deg", opt.converge_deg},
                      {"median_s", json_number(quantile(conv_all, 0.5))},
                      {"p90_s", json_number(quantile(conv_all, 0.9))},
                      {"max_s", json_number(conv.size() == runs_scored.size() && !conv.empty()
                                        ? *std::max_element(conv.begin(), conv.end())
                                        : kNaN)},
                      {"min_s", json_number(conv.empty() ? kNaN : *std::min_element(conv.begin(), conv.end()))},
                      {"not_converged", not_conv},
                      {"times_s", times}};
  j["failed"] = {{"threshold_deg", opt.fail_deg},
                 {"count", failed_runs.size()},
                 {"runs", failed_runs},
                 {"seeds", failed_seeds},
                 {"names", failed_names}};
  if (with_nees) {
    const double lo = chi2_quantile(3 * runs, 0.025) / runs, hi = chi2_quantile(3 * runs, 0.975) / runs;
    j["nees_vehicle_attitude"] = {{"dof", 3},
                                  {"runs", runs},
                                  {"mean_after_settle", json_number(after.nees)},
                                  {"mean_whole", json_number(whole.nees)},
                                  {"band95_of_run_mean", {lo, hi}},
                                  {"fraction_of_epochs_in_band_after_settle", json_number(after.nees_in_band)},
                                  {"fraction_of_epochs_in_band_whole", json_number(whole.nees_in_band)}};
  }
  j["scored_bins_after_settle"] = after.bins;
  j["scored_bins_whole"] = whole.bins;
  return j;
}

CurveTable curves_table(const Accum& a, const TruthAccum* ta, double grid, bool with_nees) {
  CurveTable c;
  c.columns = {"time", "runs", "roll_rmse", "pitch_rmse", "yaw_rmse", "roll_sd", "pitch_sd", "yaw_sd", "mount_rmse",
               "mount_rmse_1", "mount_rmse_2", "mount_rmse_3", "mount_sd", "mount_sd_1", "mount_sd_2", "mount_sd_3"};
  if (with_nees) {
    c.columns.push_back("nees");
    c.columns.push_back("nees_lo95");
    c.columns.push_back("nees_hi95");
  }
  if (ta) {
    c.columns.push_back("zero_roll_rmse");
    c.columns.push_back("zero_pitch_rmse");
    c.columns.push_back("roll_running_mean_rmse");
  }
  std::size_t K = a.n.size();
  if (ta) K = std::max(K, ta->n.size());
  for (std::size_t k = 0; k < K; ++k) {
    std::vector<double> row;
    row.reserve(c.columns.size());
    row.push_back(k * grid);
    const bool in = k < a.n.size();
    row.push_back(in ? static_cast<double>(a.n[k]) : 0.0);
    for (int i = 0; i < 3; ++i) row.push_back(in && a.n[k] > 0 ? r2d(std::sqrt(a.se[k][i] / a.n[k])) : kNaN);
    for (int i = 0; i < 3; ++i) row.push_back(in && a.n_sd[k][i] > 0 ? r2d(a.sd[k][i] / a.n_sd[k][i]) : kNaN);
    const bool m = in && a.n_m[k] > 0, ms = in && a.n_msd[k] > 0;
    row.push_back(m ? r2d(std::sqrt(a.mse_ang[k] / a.n_m[k])) : kNaN);
    for (int i = 0; i < 3; ++i) row.push_back(m ? r2d(std::sqrt(a.mse[k][i] / a.n_m[k])) : kNaN);
    row.push_back(ms ? r2d(a.msd_ang[k] / a.n_msd[k]) : kNaN);
    for (int i = 0; i < 3; ++i) row.push_back(ms ? r2d(a.msd[k][i] / a.n_msd[k]) : kNaN);
    if (with_nees) {
      const long r = in ? a.n_nees[k] : 0;
      row.push_back(r > 0 ? a.nees[k] / r : kNaN);
      row.push_back(r > 0 ? chi2_quantile(3 * r, 0.025) / r : kNaN);
      row.push_back(r > 0 ? chi2_quantile(3 * r, 0.975) / r : kNaN);
    }
    if (ta) {
      const bool t = k < ta->n.size() && ta->n[k] > 0;
      row.push_back(t ? r2d(std::sqrt(ta->zr[k] / ta->n[k])) : kNaN);
      row.push_back(t ? r2d(std::sqrt(ta->zp[k] / ta->n[k])) : kNaN);
      row.push_back(t ? r2d(std::sqrt(ta->rb[k] / ta->n[k])) : kNaN);
    }
    c.rows.push_back(std::move(row));
  }
  return c;
}

/// The filter on one trial, scored.
RunRecord score_trial(const Trial& tr, int index, const FilterConfig& cfg, const MonteCarloOptions& opt) {
  RunRecord rec;
  rec.index = index;
  rec.seed = tr.seed;
  rec.name = tr.name;
  if (tr.imu.samples.empty()) throw InputError(tr.name, 0, 0, "trial has no IMU samples");
  const double t0 = tr.imu.samples.front().time;
  const double t1 = tr.imu.samples.back().time;
  const double grid = opt.grid_s;
  rec.K = static_cast<std::size_t>(std::floor((t1 - t0) / grid + 0.5)) + 1;
  rec.ours.resize(rec.K);
  rec.has_mount = tr.has_mount;
  if (tr.has_mount) rec.mount_true = euler_from_dcm(tr.C_b_s);
  rec.lever_true = tr.lever_arm_b;
  rec.slip_true = tr.side_slip;
  const double thr = deg2rad(opt.converge_deg);
  const TruthTrack track(tr.truth, 5.0);

  // Truth on the grid: zero-estimate baseline and the running-mean roll bound.
  rec.true_roll.assign(rec.K, kNaN);
  rec.true_pitch.assign(rec.K, kNaN);
  rec.roll_bound.assign(rec.K, kNaN);
  rec.roll_oracle.assign(rec.K, kNaN);
  if (tr.has_attitude) {
    double sum = 0.0, first = 0.0;
    long n = 0;
    // The oracle: the best linear unbiased estimate of a constant roll offset (the mount's rotation about the
    // vehicle's forward axis) from the true roll samples y_0..y_m since t0, if the phone's attitude were known
    // exactly and the roll were the AR(1) process the zero-roll pseudo-observation assumes (SD roll_sd,
    // correlation time pseudo.roll_corr_time_s; phi = exp(-grid / tau) per sample). Its tridiagonal precision
    // gives  mu = [y_0 + y_m + (1 - phi) sum_{0<k<m} y_k] / [2 + (m - 1)(1 - phi)]  (m >= 1), the roll error of
    // that estimate. No filter given only the zero-roll assumption does better on average.
    const double phi = cfg.roll_corr_time > 0.0 ? std::exp(-grid / cfg.roll_corr_time) : 0.0;
    TruthSample ts;
    for (std::size_t k = 0; k < rec.K; ++k) {
      if (!track.at(t0 + k * grid, ts)) continue;
      rec.true_roll[k] = ts.roll;
      rec.true_pitch[k] = ts.pitch;
      if (n == 0) first = ts.roll;
      sum += ts.roll;
      ++n;
      rec.roll_bound[k] = sum / n;  // the roll error of an estimate that makes the mean roll since t0 zero
      rec.roll_oracle[k] = n == 1 ? ts.roll
                                  : (first + ts.roll + (1.0 - phi) * (sum - first - ts.roll)) /
                                        (2.0 + static_cast<double>(n - 2) * (1.0 - phi));
    }
  }

  const Mat3 C_s_b_true = tr.C_b_s.transpose();
  const TruthTrack track2(tr.truth, 5.0);
  RunOptions ro;
  ro.keep_uninitialized = true;
  ro.speed = &tr.speed;
  NavEpoch last;
  bool any = false;
  const auto score_row = [&](const NavEpoch& e) {
    const double tau = e.time - t0;
    BinVals v;
    bool ok = e.status != NavStatus::Uninitialized;
    TruthSample ts;
    if (ok && tr.has_attitude && track2.at(e.time, ts)) {
      const Mat3 C_true = dcm_from_euler(ts.roll, ts.pitch, ts.yaw);
      const Mat3 C_est = e.x.C_t_b();
      v.err[0] = wrap_pi(e.vehicle.roll - ts.roll);
      v.err[1] = wrap_pi(e.vehicle.pitch - ts.pitch);
      v.err[2] = wrap_pi(e.vehicle.yaw - ts.yaw);
      for (int i = 0; i < 3; ++i) v.sd[i] = e.vehicle_sd(i);
      const Vec3 d = Log(C_true * C_est.transpose());
      const Mat3& P = e.cov_psi_tb;
      if (P.allFinite()) {
        Eigen::LDLT<Mat3> ldlt(P);
        if (ldlt.info() == Eigen::Success && ldlt.isPositive() && (ldlt.vectorD().array() > 0).all())
          v.nees = d.dot(ldlt.solve(d));
      }
    }
    if (ok && tr.has_mount) {
      const Vec3 dm = Log(C_s_b_true * e.x.C_b_s);  // C_s_b,true C_s_b,est^T with C_s_b,est^T = C_b_s,est
      v.mang = dm.norm();
      for (int i = 0; i < 3; ++i) v.merr[i] = dm(i);
      const Mat3& Pm = e.cov_psi_sb;
      if (Pm.allFinite()) {
        for (int i = 0; i < 3; ++i) v.msd[i] = std::sqrt(std::max(0.0, Pm(i, i)));
        v.msd_ang = std::sqrt(std::max(0.0, Pm.trace()));
      }
    }
    rec.ours.add(tau, ok, v, grid, tr.has_mount ? thr : std::numeric_limits<double>::infinity());
    last = e;
    any = true;
  };
  RunResult res = opt.smooth ? run_smoothed(tr.imu, tr.gnss, cfg, ro, score_row)
                             : run_filter(tr.imu, tr.gnss, cfg, ro, score_row);
  rec.summary = res.summary;
  rec.ours.finish(grid, opt.settle_s);
  if (any && last.status != NavStatus::Uninitialized) {
    rec.ours.mount_est = last.mount;
    rec.ours.have_mount_est = true;
  }

  if (opt.compare_reference && !tr.reference_output.empty()) {
    const ReferenceOutput ro2 = load_reference_output(tr.reference_output);
    rec.has_ref = true;
    rec.ref.resize(rec.K);
    for (std::size_t k = 0; k < ro2.time.size(); ++k) {
      BinVals v;
      for (int i = 0; i < 3; ++i) {
        v.err[i] = ro2.veh_err[k](i);
        v.sd[i] = ro2.veh_sd[k](i);
        v.merr[i] = ro2.mis_err[k](i);
        v.msd[i] = ro2.mis_sd[k](i);
      }
      // mis_err are the ZYX angles of the small rotation C_b_s,est C_s_b,true (meta.json naming): its angle.
      v.mang = Log(dcm_from_euler(ro2.mis_err[k](0), ro2.mis_err[k](1), ro2.mis_err[k](2))).norm();
      v.msd_ang = ro2.mis_sd[k].norm();
      rec.ref.add(ro2.time[k] - t0, true, v, grid, thr);
    }
    rec.ref.finish(grid, opt.settle_s);
  }
  return rec;
}

}  // namespace

MonteCarloResult run_montecarlo(const TrialSource& source, int runs, const FilterConfig& cfg,
                                const MonteCarloOptions& opt) {
  if (cfg.filter != FilterKind::Aligned)
    throw ConfigError("montecarlo: the study scores the vehicle attitude and the mount; it needs the aligned filter");
  if (runs <= 0) throw ConfigError("montecarlo: the number of runs must be positive");
  if (!(opt.grid_s > 0.0)) throw ConfigError("montecarlo: grid_s must be positive");
  const auto wall0 = std::chrono::steady_clock::now();
  Accum ours, ref;
  TruthAccum truth;
  std::vector<RunRecord> recs;  // scalars only (bins cleared after accumulation)
  recs.reserve(runs);
  bool any_ref = false;
  double t_end = 0.0;
  const int threads = detail::resolve_threads(opt.threads, runs);
  detail::parallel_ordered<RunRecord>(
      runs, threads,
      [&](int i) {
        const Trial tr = source(i);
        return score_trial(tr, i, cfg, opt);
      },
      [&](int, RunRecord&& r) {
        ours.add(r.ours);
        truth.add(r);
        if (r.has_ref) {
          ref.add(r.ref);
          any_ref = true;
        }
        t_end = std::max(t_end, (r.K - 1) * opt.grid_s);
        r.ours.bins.clear();
        r.ours.bins.shrink_to_fit();
        r.ours.bin_dist.clear();
        r.ours.bin_dist.shrink_to_fit();
        r.ref.bins.clear();
        r.ref.bins.shrink_to_fit();
        r.ref.bin_dist.clear();
        r.ref.bin_dist.shrink_to_fit();
        r.true_roll.clear();
        r.true_pitch.clear();
        r.roll_bound.clear();
        r.roll_oracle.clear();
        recs.push_back(std::move(r));
      },
      opt.progress);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  MonteCarloResult out;
  json& j = out.summary;
  j["study"] = "montecarlo";
  j["runs"] = runs;
  j["threads"] = threads;
  j["wall_time_s"] = wall;
  j["settle_s"] = opt.settle_s;
  j["smoothed"] = opt.smooth;
  j["grid_s"] = opt.grid_s;
  j["span_s"] = t_end;
  std::vector<const Scored*> so, sr;
  std::vector<RunRecord*> rp;
  for (auto& r : recs) {
    so.push_back(&r.ours);
    rp.push_back(&r);
  }
  j["results"] = stats_json(ours, so, rp, opt.grid_s, opt.settle_s, t_end, opt, runs, true);
  // The estimated lever arm against the simulated one (pseudo.estimate_lever_arm; simulated trials).
  {
    std::vector<double> ae;
    double sum_e = 0.0, z2 = 0.0, zk2 = 0.0;
    long nk = 0;
    for (const auto& r : recs) {
      if (!(r.summary.lever_arm_x_sd > 0.0) || !std::isfinite(r.lever_true.x())) continue;
      const double e = r.summary.lever_arm_b.x() - r.lever_true.x();
      ae.push_back(std::abs(e));
      sum_e += e;
      z2 += (e / r.summary.lever_arm_x_sd) * (e / r.summary.lever_arm_x_sd);
      if (std::isfinite(r.slip_true) && r.summary.side_slip_sd > 0.0) {
        const double z = (r.summary.side_slip - r.slip_true) / r.summary.side_slip_sd;
        zk2 += z * z;
        ++nk;
      }
    }
    if (!ae.empty()) {
      const std::size_t n = ae.size();
      j["results"]["lever_arm"] = {
          {"runs", n},
          {"x_within_0_3_m", std::count_if(ae.begin(), ae.end(), [](double a) { return a <= 0.3; })},
          {"x_median_abs_error_m", quantile(ae, 0.5)},
          {"x_max_abs_error_m", quantile(ae, 1.0)},
          {"x_mean_error_m", sum_e / n},
          {"x_z_rms", std::sqrt(z2 / n)},
          {"side_slip_z_rms", nk > 0 ? json(std::sqrt(zk2 / nk)) : json(nullptr)},
          {"note", "forward lever arm at the end of each run against the simulated one; z: error over the reported SD"}};
    }
  }
  // Truth-only references (zero estimate, running-mean roll bound), RMS over runs and time.
  {
    auto span = [&](double lo, const std::vector<double>& v) {
      double s = 0;
      long n = 0;
      for (std::size_t k = 0; k < truth.n.size(); ++k)
        if (truth.n[k] > 0 && k * opt.grid_s >= lo - 1e-9) {
          s += v[k] / truth.n[k];
          ++n;
        }
      return n > 0 ? r2d(std::sqrt(s / n)) : kNaN;
    };
    j["zero_estimate_rmse_whole_deg"] = {{"roll", json_number(span(0.0, truth.zr))}, {"pitch", json_number(span(0.0, truth.zp))}};
    j["zero_estimate_rmse_after_settle_deg"] = {{"roll", json_number(span(opt.settle_s, truth.zr))},
                                                {"pitch", json_number(span(opt.settle_s, truth.zp))}};
    j["roll_running_mean_bound_deg"] = {
        {"after_settle", json_number(span(opt.settle_s, truth.rb))},
        {"whole", json_number(span(0.0, truth.rb))},
        {"note", "RMS of the running mean of the true roll since t0: the roll error of an estimate whose mean "
                 "roll since start-up is zero (the zero-roll pseudo-observation is the only roll information)"}};
    // The oracle at the last covered bin has seen every true roll sample: the one constant offset a smoother (which
    // uses the whole run) would carry on every row.
    double last_ro = kNaN;
    for (std::size_t k = truth.n.size(); k-- > 0;)
      if (truth.n[k] > 0) {
        last_ro = r2d(std::sqrt(truth.ro[k] / truth.n[k]));
        break;
      }
    j["roll_oracle_bound_deg"] = {
        {"after_settle", json_number(span(opt.settle_s, truth.ro))},
        {"whole", json_number(span(0.0, truth.ro))},
        {"smoothed_whole", json_number(last_ro)},
        {"note", "RMS roll error of the best linear unbiased estimate of a constant roll offset from the true roll "
                 "since t0, with the phone's attitude known exactly and the roll the AR(1) of the zero-roll "
                 "pseudo-observation (pseudo.roll_corr_time_s): what the zero-roll assumption permits on average; "
                 "smoothed_whole: the same from all of the run's true roll, the error on every row of a smoother"}};
  }
  if (any_ref) {
    std::vector<RunRecord*> rr;
    for (auto& r : recs)
      if (r.has_ref) {
        sr.push_back(&r.ref);
        rr.push_back(&r);
      }
    j["reference"] = stats_json(ref, sr, rr, opt.grid_s, opt.settle_s, t_end, opt, static_cast<int>(sr.size()), false);
    j["reference"]["note"] = "the authors' filter (reference_output.csv) on exactly the same inputs";
    out.reference_curves = curves_table(ref, nullptr, opt.grid_s, false);
  }
  json per = json::array();
  for (const auto& r : recs) {
    json p;
    p["index"] = r.index;
    p["name"] = r.name;
    p["seed"] = r.seed;
    p["init_time_s"] = json_number(r.summary.init_time);
    p["bank"] = {{"winner", r.summary.bank.winner},
                 {"settled", r.summary.bank.settled},
                 {"end_time_s", json_number(r.summary.bank.end_time)},
                 {"winner_weight", json_number(r.summary.bank.winner_weight)}};
    if (r.has_mount)
      p["mount_true_deg"] = {rad2deg(r.mount_true.roll), rad2deg(r.mount_true.pitch), rad2deg(r.mount_true.yaw)};
    if (r.ours.have_mount_est)
      p["mount_est_deg"] = {rad2deg(r.ours.mount_est.roll), rad2deg(r.ours.mount_est.pitch),
                            rad2deg(r.ours.mount_est.yaw)};
    p["final_mount_error_deg"] = json_number(r2d(r.ours.final_mount_err));
    p["convergence_time_s"] = json_number(r.ours.conv_time);
    // A fixed phone's detected handling events are false alarms (each one re-initializes the mount); the offset
    // found for late fixes (gnss.estimate_time_offset) beside the one in use.
    p["handling_events"] = r.summary.handling_events;
    p["drive_s"] = json_number(r.summary.last_imu_time - r.summary.first_imu_time);
    p["time_offset_s"] = json_number(r.summary.time_offset);
    p["time_offset_estimate_s"] = json_number(r.summary.time_offset_estimate);
    p["failed"] = !(r2d(r.ours.final_mount_err) <= opt.fail_deg);
    if (r.summary.lever_arm_x_sd > 0.0 && std::isfinite(r.lever_true.x())) {  // estimated (pseudo.estimate_lever_arm)
      p["lever_arm_x_m"] = {{"estimate", r.summary.lever_arm_b.x()},
                            {"sd", r.summary.lever_arm_x_sd},
                            {"true", r.lever_true.x()}};
      p["side_slip_deg_per_g"] = {{"estimate", r.summary.side_slip * 9.80665 / kDeg},
                                  {"sd", r.summary.side_slip_sd * 9.80665 / kDeg},
                                  {"true", json_number(r.slip_true * 9.80665 / kDeg)}};
    }
    const double ro3[3] = {r2d(r.ours.rms_after[0]), r2d(r.ours.rms_after[1]), r2d(r.ours.rms_after[2])};
    p["vehicle_rmse_after_settle_deg"] = rpy(ro3);
    if (r.has_ref) {
      const double rr3[3] = {r2d(r.ref.rms_after[0]), r2d(r.ref.rms_after[1]), r2d(r.ref.rms_after[2])};
      p["reference"] = {{"final_mount_error_deg", json_number(r2d(r.ref.final_mount_err))},
                        {"convergence_time_s", json_number(r.ref.conv_time)},
                        {"vehicle_rmse_after_settle_deg", rpy(rr3)}};
    }
    per.push_back(p);
  }
  j["per_run"] = per;
  out.curves = curves_table(ours, &truth, opt.grid_s, true);
  return out;
}

}  // namespace phonenav::studies
