// nav.csv rows and summary.json from navigator epochs (formats in docs/formats.md). Degrees at this edge only.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "phonenav/io/csv.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/run.hpp"
#include "phonenav/smoother.hpp"

namespace phonenav {

/// The nav.csv numeric columns (the `status` text column comes last).
const std::vector<std::string>& nav_columns();
/// Fills `out` (nav_columns().size() values) from an epoch; NaN where unknown (before initialization, or
/// vehicle attitude and mount in the standard filter).
void nav_row(const NavEpoch& e, double* out);

/// Streams epochs into nav.csv atomically (nothing at `path` until commit()).
class NavCsvWriter {
 public:
  explicit NavCsvWriter(const std::string& path);
  void write(const NavEpoch& e);
  void commit();
  std::size_t rows() const { return w_.rows_written(); }

 private:
  io::CsvWriter w_;
  std::vector<double> buf_;
};

/// A summary warns (`warnings`) when more than this share of at least kInconsistentMinFixes GNSS position fixes
/// was rejected by the gate: the trip ran but its alignment or the fixes' accuracies are likely wrong.
inline constexpr double kInconsistentRejectedShare = 0.5;
inline constexpr long kInconsistentMinFixes = 20;

/// summary.json content (mount, bank, convergence, counters, `problems`, `warnings`). `last` is the final epoch.
nlohmann::json summary_json(const NavSummary& s, const NavEpoch& last, const FilterConfig& cfg);

/// summary.json "smoother" section of a smoothed run (docs/smoother.md): method, passes, records, memory, times.
nlohmann::json smoother_json(const SmoothStats& st);

/// Adds run_filter's input checks (input_check.hpp) to a summary: imu/gnss "longest_gap_s" and "longest_gap_start",
/// the mean |acc| and RMS |gyro|, "warnings" (appended), and the checks' problems (a suspected unit), which set
/// "ok" false.
void add_input_check(nlohmann::json& j, const RunResult& r);

}  // namespace phonenav
