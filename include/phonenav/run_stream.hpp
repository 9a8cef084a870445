// run_filter (run.hpp) over an IMU source read incrementally instead of an ImuSeries in memory, e.g.
// io::ImuCsvStream: the same merge of IMU samples and GNSS fixes, the same RunOptions (decimation to an output
// rate, withheld outage, keep_uninitialized) and the same epochs, with memory flat in the trip length when a
// sink is given. `ImuSource` is anything with `bool next(ImuSample&)` (false at the end).
//
// Handling events are back-dated (docs/handling.md): the Navigator detects that the phone is being moved 0.1-0.8 s
// after it started to, and reports the event's estimated onset (NavEpoch::handling_onset, at most
// handling.lookback_s before the detection). So the kept rows go through a delay line (RowDelay) of that length
// of trip time: a row leaves it once the filter is lookback_s past it, and a detection re-marks the rows still in
// it from the onset on as `handling`. Otherwise the rows, their order and their content are those of the
// Navigator; the last lookback_s of rows are flushed at the end of the trip. No delay when the handling detector
// is off or the filter is the standard one (no mount, no detector).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>
#include <vector>

#include "phonenav/row_schedule.hpp"
#include "phonenav/run.hpp"
#include "phonenav/time_offset.hpp"

namespace phonenav {

/// A bounded FIFO of output rows held `lag` seconds of trip time, for back-dating handling events. A ring buffer:
/// it grows (doubling) only until it holds a lag's worth of rows, then no epoch allocates. At most kMaxRows rows
/// (a 1.5 s lag at over 2.7 kHz): beyond that the oldest row leaves early (its re-marking is then lost).
class RowDelay {
 public:
  static constexpr std::size_t kMaxRows = 4096;
  explicit RowDelay(double lag_s) : lag_(lag_s) {}
  double lag() const { return lag_; }
  /// Rows with time >= onset, still held, that are not uninitialized: status Handling, handling_onset = onset.
  void remark(double onset) {
    for (std::size_t k = size_; k-- > 0;) {
      NavEpoch& e = at(k);
      if (e.time < onset) break;
      if (e.status == NavStatus::Uninitialized) continue;
      e.status = NavStatus::Handling;
      e.handling_onset = onset;
    }
  }
  /// Holds e (copied).
  template <class Out>
  void push(const NavEpoch& e, Out&& out) {
    if (size_ == ring_.size()) {
      if (ring_.size() >= kMaxRows) {
        out(at(0));
        pop();
      } else {
        grow();
      }
    }
    ring_[(head_ + size_) % ring_.size()] = e;
    ++size_;
  }
  /// Hands out the rows older than now - lag, oldest first.
  template <class Out>
  void release(double now, Out&& out) {
    const double t_keep = now - lag_;
    while (size_ > 0 && at(0).time < t_keep) {
      out(at(0));
      pop();
    }
  }
  /// Hands out every held row (the end of the trip).
  template <class Out>
  void flush(Out&& out) {
    while (size_ > 0) {
      out(at(0));
      pop();
    }
  }
  std::size_t size() const { return size_; }
  std::size_t capacity() const { return ring_.size(); }

 private:
  NavEpoch& at(std::size_t k) { return ring_[(head_ + k) % ring_.size()]; }
  void pop() {
    head_ = (head_ + 1) % ring_.size();
    --size_;
  }
  void grow() {
    std::vector<NavEpoch> r(std::max<std::size_t>(16, 2 * ring_.size()));
    for (std::size_t k = 0; k < size_; ++k) r[k] = at(k);
    ring_.swap(r);
    head_ = 0;
  }
  double lag_;
  std::vector<NavEpoch> ring_;
  std::size_t head_ = 0, size_ = 0;
};

/// A fix inside RunOptions' withheld outage (the filter does not see it).
inline bool withheld(const RunOptions& opt, const GnssFix& f) {
  return opt.outage_end > opt.outage_start && f.time >= opt.outage_start && f.time < opt.outage_end;
}

/// The GNSS time offset found ahead of the filter: the IMU samples of the trip's first cfg.gnss_time_offset_lookahead
/// seconds (read from `imu` into `ahead`, which the merge then replays) and the fixes up to them go through the
/// offset estimator (time_offset.hpp, with the navigator's options) until it is ready. The fixes the filter would
/// not see (the withheld outage) are not used. Returns whether an estimate was found (est, sd).
template <class ImuSource>
bool look_ahead_time_offset(ImuSource& imu, const GnssSeries& gnss, const RunOptions& opt, const FilterConfig& cfg,
                            std::vector<ImuSample>& ahead, double& est, double& sd) {
  if (!cfg.gnss_estimate_time_offset || !cfg.use_gnss_course || !(cfg.gnss_time_offset_lookahead > 0.0)) return false;
  const auto used = [&](const GnssFix& f) { return f.has_speed() && f.has_course() && !withheld(opt, f); };
  if (std::none_of(gnss.fixes.begin(), gnss.fixes.end(), used)) return false;
  TimeOffsetEstimator toff(time_offset_options(cfg));
  std::size_t g = 0;
  double last = -std::numeric_limits<double>::infinity();
  ImuSample s;
  while (imu.next(s)) {
    ahead.push_back(s);
    if (!(s.time > last) || !s.f_is_s.allFinite() || !s.omega_is_s.allFinite()) continue;
    last = s.time;
    for (; g < gnss.fixes.size() && gnss.fixes[g].time <= s.time; ++g)
      if (used(gnss.fixes[g])) toff.add_fix(gnss.fixes[g]);
    toff.add_imu(s);
    if (toff.ready() || s.time - ahead.front().time >= cfg.gnss_time_offset_lookahead) break;
  }
  if (!toff.ready()) return false;
  est = toff.estimate();
  sd = toff.sd();
  return true;
}

/// An in-memory IMU series as a source for merge_trip / run_filter_stream (one loop serves files and memory).
struct SeriesSource {
  const std::vector<ImuSample>& v;
  std::size_t i = 0;
  bool next(ImuSample& s) {
    if (i >= v.size()) return false;
    s = v[i++];
    return true;
  }
  std::size_t size_hint() const { return v.size(); }
};

/// For a caller driving a Navigator itself over a trip in memory: the look-ahead merge_trip does before the first
/// sample (then hand each fix over once the IMU reaches its time minus max(0, nav.time_offset()), as merge_trip).
inline void seed_time_offset_ahead(Navigator& nav, const ImuSeries& imu, const GnssSeries& gnss,
                                   const RunOptions& opt = {}) {
  SeriesSource src{imu.samples};
  std::vector<ImuSample> ahead;
  double est = kNaN, sd = kNaN;
  if (look_ahead_time_offset(src, gnss, opt, nav.config(), ahead, est, sd)) nav.seed_time_offset(est, sd);
}

/// The merge loop every run of a trip goes through (run_filter_stream, the smoother's passes, run_trip): the GNSS
/// fixes up to each IMU sample's time (those inside RunOptions' withheld outage skipped), the speed samples up to
/// it (RunOptions::speed, if any), then the sample, each seen
/// by the input checks first (an implausible IMU sample, a glitch rather than motion, is dropped and counted:
/// input_check.hpp). `before(s)` and `after(s)` run around each Navigator::push_imu.
///
/// Late fixes (GNSS time offset d > 0, docs/conventions.md "Time"): a fix stamped t is handed over once the IMU
/// reaches t - d, the time it describes, with d the navigator's offset in use, so it is applied on time instead of
/// moved to a later epoch (the file holds the fixes ahead). The offset is looked for ahead of the filter first
/// (look_ahead_time_offset) and seeds the navigator, so that the bank and the first turns see fixes on time too.
template <class ImuSource, class Before, class After>
void merge_trip(ImuSource& imu, const GnssSeries& gnss, const RunOptions& opt, Navigator& nav, InputCheck& check,
                Before&& before, After&& after) {
  std::size_t g = 0, v = 0;
  const std::size_t nv = opt.speed ? std::min(opt.speed->time.size(), opt.speed->speed.size()) : 0;
  std::vector<ImuSample> ahead;
  double est = kNaN, sd = kNaN;
  if (look_ahead_time_offset(imu, gnss, opt, nav.config(), ahead, est, sd)) nav.seed_time_offset(est, sd);
  std::size_t k = 0;
  ImuSample s;
  while (k < ahead.size() ? (s = ahead[k++], true) : imu.next(s)) {
    const double d = std::max(0.0, nav.time_offset());
    while (g < gnss.fixes.size() && gnss.fixes[g].time - d <= s.time) {
      const GnssFix& f = gnss.fixes[g++];
      if (withheld(opt, f)) continue;
      check.add_gnss(f);
      nav.push_gnss(f);
    }
    for (; v < nv && opt.speed->time[v] <= s.time; ++v) nav.push_speed(opt.speed->time[v], opt.speed->speed[v]);
    if (!check.plausible(s)) continue;
    check.add_imu(s);
    before(s);
    nav.push_imu(s);
    after(s);
  }
}

/// RunResult's input-check part (stats, warnings, problems) from the checks of a merge_trip.
inline void take_input_checks(const InputCheck& check, const RunOptions& opt, RunResult& out) {
  out.input = check.stats();
  out.warnings = check.warnings(opt.imu_name, opt.gnss_name);
  out.problems = check.problems(opt.imu_name, opt.gnss_name);
}

template <class ImuSource>
RunResult run_filter_stream(ImuSource& imu, const GnssSeries& gnss, const FilterConfig& cfg, const RunOptions& opt = {},
                            const std::function<void(const NavEpoch&)>& sink = nullptr) {
  RunResult out;
  Navigator nav(cfg);
  InputCheck check(opt.check);
  const double period = row_period(opt.output_rate_hz);
  const auto emit = [&](const NavEpoch& e) {
    if (sink) sink(e);
    else out.epochs.push_back(e);
  };
  const bool delay = cfg.handling_enabled && cfg.filter == FilterKind::Aligned && cfg.hd_lookback_s > 0.0;
  RowDelay rows(delay ? cfg.hd_lookback_s : 0.0);
  double remarked_onset = kNaN;
  // The navigator decimates (so the epochs it skips cost no derived outputs); the kept rows pass the delay line.
  nav.on_epoch(
      [&](const NavEpoch& e) {
        if (!delay) return emit(e);
        rows.push(e, emit);
        rows.release(e.time, emit);
      },
      Navigator::EpochSelect{period, opt.keep_uninitialized});
  // A detection is looked for after every epoch, kept or not (an event may begin and end between two kept
  // rows). Rows leave the line only at kept epochs, older than lag before them: none at or after an onset found
  // at a later epoch has left yet (onset >= detection - lag).
  const auto remark = [&](const ImuSample&) {
    if (!delay) return;
    const double onset = nav.handling_onset();
    if (std::isfinite(onset) && onset != remarked_onset) {
      rows.remark(onset);
      remarked_onset = onset;
    }
  };
  if constexpr (requires { imu.size_hint(); }) {
    if (!sink) out.epochs.reserve(period > 0.0 ? 1024 : imu.size_hint());
  }
  merge_trip(imu, gnss, opt, nav, check, [](const ImuSample&) {}, remark);
  rows.flush(emit);
  out.summary = nav.summary();
  take_input_checks(check, opt, out);
  return out;
}

}  // namespace phonenav
