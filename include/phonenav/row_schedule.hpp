// Which epochs get an output row at a given rate (`phonenav run --rate`, RunOptions::output_rate_hz): the first
// epoch, then the first epoch at or after each following multiple of the period (1e-9 s of slack for times that
// are multiples of it up to rounding). One rule for the navigator's own decimation (NavEpochSelect), the smoother's
// recorded pass, and the nav.csv written beside an event detector (the batch runner, `phonenav run --events`), so
// their rows fall on the same epochs.
#pragma once

#include <cmath>

namespace phonenav {

/// The row period of an output rate (Hz; <= 0: every epoch, period 0).
inline double row_period(double rate_hz) { return rate_hz > 0.0 ? 1.0 / rate_hz : 0.0; }

struct RowSchedule {
  double period = 0.0;  // s; <= 0: every epoch
  double next = -1e300;
  RowSchedule() = default;
  explicit RowSchedule(double period_s) : period(period_s) {}
  /// Whether a row is due at t (does not advance the schedule).
  bool due(double t) const { return !(period > 0.0) || !(t + 1e-9 < next); }
  /// Records that the row at t was written.
  void take(double t) {
    if (period > 0.0) next = (std::floor(t / period + 1e-9) + 1.0) * period;
  }
  /// due(t), and if so take(t).
  bool select(double t) {
    if (!due(t)) return false;
    take(t);
    return true;
  }
};

}  // namespace phonenav
