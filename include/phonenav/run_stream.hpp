// run_filter (run.hpp) over an IMU source read incrementally instead of an ImuSeries in memory, e.g.
// io::ImuCsvStream: the same merge of IMU samples and GNSS fixes, the same RunOptions (decimation to an output
// rate, withheld outage, keep_uninitialized) and the same epochs, with memory flat in the trip length when a
// sink is given. `ImuSource` is anything with `bool next(ImuSample&)` (false at the end).
#pragma once

#include <functional>

#include "phonenav/run.hpp"

namespace phonenav {

template <class ImuSource>
RunResult run_filter_stream(ImuSource& imu, const GnssSeries& gnss, const FilterConfig& cfg, const RunOptions& opt = {},
                            const std::function<void(const NavEpoch&)>& sink = nullptr) {
  RunResult out;
  Navigator nav(cfg);
  InputCheck check(opt.check);
  const double period = opt.output_rate_hz > 0.0 ? 1.0 / opt.output_rate_hz : 0.0;
  // The navigator decimates (so the epochs it skips cost no derived outputs).
  nav.on_epoch(
      [&](const NavEpoch& e) {
        if (sink) sink(e);
        else out.epochs.push_back(e);
      },
      Navigator::EpochSelect{period, opt.keep_uninitialized});
  if constexpr (requires { imu.size_hint(); }) {
    if (!sink) out.epochs.reserve(period > 0.0 ? 1024 : imu.size_hint());
  }
  std::size_t g = 0;
  const bool outage = opt.outage_end > opt.outage_start;
  ImuSample s;
  while (imu.next(s)) {
    while (g < gnss.fixes.size() && gnss.fixes[g].time <= s.time) {
      const GnssFix& f = gnss.fixes[g++];
      if (outage && f.time >= opt.outage_start && f.time < opt.outage_end) continue;
      check.add_gnss(f);
      nav.push_gnss(f);
    }
    if (!check.plausible(s)) continue;  // a glitch, not motion (input_check.hpp): dropped and counted
    check.add_imu(s);
    nav.push_imu(s);
  }
  out.summary = nav.summary();
  out.input = check.stats();
  out.warnings = check.warnings(opt.imu_name, opt.gnss_name);
  out.problems = check.problems(opt.imu_name, opt.gnss_name);
  return out;
}

}  // namespace phonenav
