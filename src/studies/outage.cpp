// GNSS outage study (the paper's Fig. 5): the fixes of a window are withheld, one run per window, and the
// horizontal position error is followed against the time into the outage, for the aligned filter and the
// standard 15-state filter on identical inputs. RMS over windows (and trials) per time into the outage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

#include "parallel.hpp"
#include "phonenav/error.hpp"
#include "phonenav/json_number.hpp"
#include "phonenav/run.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::studies {

using nlohmann::json;

std::vector<OutageWindow> outage_windows(double t_first, double t_last, const OutageOptions& o) {
  std::vector<OutageWindow> w;
  const double s0 = t_first + o.first_start_s;
  if (o.to_end) {
    if (s0 < t_last) w.push_back({s0, t_last});
    return w;
  }
  const double step = o.step_s > 0.0 ? o.step_s : o.window_s;
  if (!(o.window_s > 0.0)) throw ConfigError("outage: the window length must be positive");
  if (!(step > 0.0)) throw ConfigError("outage: the window step must be positive");
  for (long k = 0;; ++k) {
    const double s = s0 + static_cast<double>(k) * step;  // no accumulated rounding
    const double e = s + o.window_s;
    if (e > t_last + 1e-9) break;
    w.push_back({s, e});
  }
  return w;
}

namespace {

struct Job {
  int trial = 0;
  int window = 0;
  bool standard = false;
};

struct JobResult {
  std::vector<double> err;  // horizontal error (m) at tau = k grid; NaN where no epoch
};


std::string key_of(double T) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", T);
  return b;
}

}  // namespace

OutageResult run_outage(const TrialSource& source, int ntrials, const FilterConfig& cfg, const OutageOptions& opt) {
  if (ntrials <= 0) throw ConfigError("outage: the number of trials must be positive");
  if (!(opt.grid_s > 0.0)) throw ConfigError("outage: grid_s must be positive");
  const auto wall0 = std::chrono::steady_clock::now();
  const int threads = detail::resolve_threads(opt.threads, ntrials);

  // 1. the trials (inputs are shared, read-only, by all the jobs)
  std::vector<Trial> trials;
  trials.reserve(ntrials);
  detail::parallel_ordered<Trial>(
      ntrials, threads, [&](int i) { return source(i); }, [&](int, Trial&& t) { trials.push_back(std::move(t)); });

  // 2. the windows and the jobs
  std::vector<std::vector<OutageWindow>> windows(ntrials);
  std::vector<Job> jobs;
  double max_len = 0.0;
  for (int i = 0; i < ntrials; ++i) {
    const Trial& t = trials[i];
    if (t.imu.samples.empty()) throw InputError(t.name, 0, 0, "trial has no IMU samples");
    windows[i] = outage_windows(t.imu.samples.front().time, t.imu.samples.back().time, opt);
    for (int w = 0; w < static_cast<int>(windows[i].size()); ++w) {
      max_len = std::max(max_len, windows[i][w].end - windows[i][w].start);
      jobs.push_back({i, w, false});
      jobs.push_back({i, w, true});
    }
  }
  if (jobs.empty())
    throw ConfigError("outage: no window fits in the data (first start " + std::to_string(opt.first_start_s) +
                      " s, length " + std::to_string(opt.window_s) + " s)");
  const std::size_t K = static_cast<std::size_t>(std::floor(max_len / opt.grid_s + 1e-9)) + 1;

  FilterConfig cfg_al = cfg, cfg_st = cfg;
  cfg_al.filter = FilterKind::Aligned;
  cfg_st.filter = FilterKind::Standard;

  // 3. run the jobs; reduce in job order
  std::vector<double> se[2], mx[2];
  std::vector<long> cnt[2];
  for (int f = 0; f < 2; ++f) {
    se[f].assign(K, 0.0);
    mx[f].assign(K, 0.0);
    cnt[f].assign(K, 0);
  }
  json per_window = json::array();
  std::vector<JobResult> pending_pair;  // aligned result waiting for its standard partner
  const int njobs = static_cast<int>(jobs.size());
  const int jthreads = detail::resolve_threads(opt.threads, njobs);
  detail::parallel_ordered<JobResult>(
      njobs, jthreads,
      [&](int j) {
        const Job& jb = jobs[j];
        const Trial& t = trials[jb.trial];
        const OutageWindow& w = windows[jb.trial][jb.window];
        RunOptions ro;
        ro.keep_uninitialized = true;
        ro.speed = &t.speed;
        ro.outage_start = w.start;
        ro.outage_end = w.end + 1e-6;  // the fix at exactly `end` is withheld too: tau = length is dead reckoning
        JobResult r;
        const std::size_t Kw = static_cast<std::size_t>(std::floor((w.end - w.start) / opt.grid_s + 1e-9)) + 1;
        r.err.assign(K, kNaN);
        std::vector<double> dist(Kw, std::numeric_limits<double>::infinity());
        const TruthTrack track(t.truth, opt.truth_max_gap_s);
        run_filter(t.imu, t.gnss, jb.standard ? cfg_st : cfg_al, ro, [&](const NavEpoch& e) {
          if (e.time < w.start - 0.5 * opt.grid_s || e.time > w.end + 1e-9) return;
          if (e.status == NavStatus::Uninitialized) return;
          const double tau = e.time - w.start;
          const long k = std::lround(tau / opt.grid_s);
          if (k < 0 || k >= static_cast<long>(Kw)) return;
          const double d = std::abs(tau - k * opt.grid_s);
          if (d >= dist[k] || d > 0.5 * opt.grid_s + 1e-9) return;
          TruthSample ts;
          if (!track.at(e.time, ts)) return;
          const Vec3 dr = earth::ned_offset({ts.lat, ts.lon, ts.alt}, {e.x.nav.lat, e.x.nav.lon, e.x.nav.h});
          dist[k] = d;
          r.err[k] = std::hypot(dr.x(), dr.y());
        });
        return r;
      },
      [&](int j, JobResult&& r) {
        const Job& jb = jobs[j];
        const int f = jb.standard ? 1 : 0;
        for (std::size_t k = 0; k < K; ++k)
          if (std::isfinite(r.err[k])) {
            se[f][k] += r.err[k] * r.err[k];
            mx[f][k] = std::max(mx[f][k], r.err[k]);
            ++cnt[f][k];
          }
        if (!jb.standard) {
          pending_pair.clear();
          pending_pair.push_back(std::move(r));
          return;
        }
        const OutageWindow& w = windows[jb.trial][jb.window];
        json pw;
        pw["trial"] = jb.trial;
        pw["name"] = trials[jb.trial].name;
        pw["seed"] = trials[jb.trial].seed;
        pw["start_s"] = w.start;
        pw["end_s"] = w.end;
        json al = json::object(), st = json::object();
        for (double T : opt.report_at_s) {
          const long k = std::lround(T / opt.grid_s);
          if (k < 0 || k >= static_cast<long>(K)) continue;
          al[key_of(T)] = json_number(pending_pair.empty() ? kNaN : pending_pair[0].err[k]);
          st[key_of(T)] = json_number(r.err[k]);
        }
        pw["aligned_error_m"] = al;
        pw["standard_error_m"] = st;
        per_window.push_back(pw);
      },
      opt.progress);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  OutageResult out;
  out.curves.columns = {"tau", "aligned_rms", "standard_rms", "aligned_max", "standard_max", "aligned_n", "standard_n"};
  for (std::size_t k = 0; k < K; ++k) {
    std::vector<double> row = {k * opt.grid_s,
                               cnt[0][k] > 0 ? std::sqrt(se[0][k] / cnt[0][k]) : kNaN,
                               cnt[1][k] > 0 ? std::sqrt(se[1][k] / cnt[1][k]) : kNaN,
                               cnt[0][k] > 0 ? mx[0][k] : kNaN,
                               cnt[1][k] > 0 ? mx[1][k] : kNaN,
                               static_cast<double>(cnt[0][k]),
                               static_cast<double>(cnt[1][k])};
    out.curves.rows.push_back(std::move(row));
  }
  json& j = out.summary;
  j["study"] = "outage";
  j["trials"] = ntrials;
  j["windows"] = per_window.size();
  j["threads"] = jthreads;
  j["wall_time_s"] = wall;
  j["options"] = {{"window_s", opt.window_s},
                  {"first_start_s", opt.first_start_s},
                  {"step_s", opt.step_s > 0 ? opt.step_s : opt.window_s},
                  {"to_end", opt.to_end},
                  {"grid_s", opt.grid_s},
                  {"withheld", "fixes with start <= t <= end"}};
  json al = json::object(), st = json::object(), ratio = json::object(), na = json::object();
  for (double T : opt.report_at_s) {
    const long k = std::lround(T / opt.grid_s);
    if (k < 0 || k >= static_cast<long>(K)) continue;
    const double a = cnt[0][k] > 0 ? std::sqrt(se[0][k] / cnt[0][k]) : kNaN;
    const double s = cnt[1][k] > 0 ? std::sqrt(se[1][k] / cnt[1][k]) : kNaN;
    al[key_of(T)] = json_number(a);
    st[key_of(T)] = json_number(s);
    ratio[key_of(T)] = json_number(a / s);
    na[key_of(T)] = cnt[0][k];
  }
  j["aligned_rms_m"] = al;
  j["standard_rms_m"] = st;
  j["aligned_over_standard"] = ratio;
  j["windows_at"] = na;
  j["per_window"] = per_window;
  return out;
}

}  // namespace phonenav::studies
