// acc_lon against the derivative of a reference speed (include/phonenav/dynamics_check.hpp).
#include "phonenav/dynamics_check.hpp"

#include <algorithm>
#include <cmath>

#include "phonenav/events.hpp"
#include "phonenav/json_number.hpp"

namespace phonenav {

namespace {

double mean_in(const std::vector<double>& t, const std::vector<double>& v, double a, double b) {
  const auto lo = std::lower_bound(t.begin(), t.end(), a), hi = std::lower_bound(t.begin(), t.end(), b);
  double s = 0;
  long n = 0;
  for (auto it = lo; it != hi; ++it) {
    const double x = v[static_cast<std::size_t>(it - t.begin())];
    if (std::isfinite(x)) s += x, ++n;
  }
  return n ? s / static_cast<double>(n) : kNaN;
}

SpeedDerivativeStats stats(const std::vector<SpeedDerivativeComparison::Pair>& p, bool trusted_only) {
  SpeedDerivativeStats s;
  double sa = 0, sb = 0;
  long n = 0;
  for (const auto& x : p)
    if (!trusted_only || x.trusted) sa += x.a_ref, sb += x.a_est, ++n;
  s.seconds = n;
  if (n == 0) return s;
  const double ma = sa / static_cast<double>(n), mb = sb / static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0, sd = 0;
  for (const auto& x : p) {
    if (trusted_only && !x.trusted) continue;
    sab += (x.a_ref - ma) * (x.a_est - mb);
    saa += (x.a_ref - ma) * (x.a_ref - ma);
    sbb += (x.a_est - mb) * (x.a_est - mb);
    sd += (x.a_est - x.a_ref) * (x.a_est - x.a_ref);
  }
  s.rms_diff = std::sqrt(sd / static_cast<double>(n));
  s.mean_diff = mb - ma;
  if (n >= 3 && saa > 0 && sbb > 0) s.correlation = sab / std::sqrt(saa * sbb);
  return s;
}

nlohmann::json stats_json(const SpeedDerivativeStats& s) {
  return {{"seconds", s.seconds},
          {"correlation", json_number(s.correlation)},
          {"rms_diff_mps2", json_number(s.rms_diff)},
          {"mean_diff_mps2", json_number(s.mean_diff)}};
}

}  // namespace

AccLonSample acc_lon_sample(const NavEpoch& e) {
  AccLonSample s;
  s.time = e.time;
  s.acc_lon = e.dyn.valid && e.status != NavStatus::Uninitialized ? e.dyn.acc_lon : kNaN;
  s.trusted = dynamics_trusted(e);
  return s;
}

const char* speed_derivative_method() {
  return "the reference speed averaged over whole 1-s bins, its derivative at each whole second k the difference "
         "of the two adjacent bin means; acc_lon averaged over [k-1, k+1) with the triangular weight 1 - |t - k| "
         "(the same smoothing: a difference of 1-s means of speed is that weighted mean of the acceleration); "
         "seconds where the filter is initialized over the whole window, 'trusted' where every epoch has status "
         "nav (mount converged)";
}

SpeedDerivativeComparison compare_acc_lon_with_speed(const std::vector<AccLonSample>& est,
                                                     const std::vector<double>& speed_time,
                                                     const std::vector<double>& speed,
                                                     const SpeedDerivativeOptions& opt) {
  SpeedDerivativeComparison out;
  if (speed_time.size() < 2 || speed.size() != speed_time.size() || est.empty()) {
    out.all = stats(out.pairs, false);
    out.trusted = stats(out.pairs, true);
    return out;
  }
  std::vector<double> te(est.size());
  for (std::size_t i = 0; i < est.size(); ++i) te[i] = est[i].time;
  const double t0 = std::ceil(speed_time.front()), t1 = std::floor(speed_time.back());
  for (double k = t0 + 1.0; k + 1.0 <= t1; k += 1.0) {
    const double a_ref = mean_in(speed_time, speed, k, k + 1.0) - mean_in(speed_time, speed, k - 1.0, k);
    if (!std::isfinite(a_ref)) continue;
    const auto lo = static_cast<std::size_t>(std::lower_bound(te.begin(), te.end(), k - 1.0) - te.begin());
    const auto hi = static_cast<std::size_t>(std::lower_bound(te.begin(), te.end(), k + 1.0) - te.begin());
    if (hi <= lo || te[lo] - (k - 1.0) > opt.max_gap_s || (k + 1.0) - te[hi - 1] > opt.max_gap_s) continue;
    double s = 0, w = 0;
    bool ok = true, trusted = true;
    for (std::size_t i = lo; i < hi && ok; ++i) {
      if (!std::isfinite(est[i].acc_lon) || (i > lo && te[i] - te[i - 1] > opt.max_gap_s)) ok = false;
      const double wi = 1.0 - std::abs(te[i] - k);
      s += wi * est[i].acc_lon;
      w += wi;
      trusted = trusted && est[i].trusted;
    }
    if (!ok || !(w > 0)) continue;
    out.pairs.push_back({k, a_ref, s / w, trusted});
  }
  for (const auto& p : out.pairs) {
    out.a_ref_min = std::isfinite(out.a_ref_min) ? std::min(out.a_ref_min, p.a_ref) : p.a_ref;
    out.a_ref_max = std::isfinite(out.a_ref_max) ? std::max(out.a_ref_max, p.a_ref) : p.a_ref;
  }
  out.all = stats(out.pairs, false);
  out.trusted = stats(out.pairs, true);
  return out;
}

nlohmann::json SpeedDerivativeComparison::to_json() const {
  return {{"method", speed_derivative_method()},
          {"all", stats_json(all)},
          {"trusted", stats_json(trusted)},
          {"reference_accel_range_mps2", {json_number(a_ref_min), json_number(a_ref_max)}}};
}

}  // namespace phonenav
