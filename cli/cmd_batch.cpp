// phonenav batch: every trip under a folder, in parallel, resumable -> OUT_DIR/<trip>/{nav,events,summary} and
// OUT_DIR/batch.csv (include/phonenav/batch.hpp, docs/python.md "Batch processing").
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include "commands.hpp"
#include "phonenav/batch.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error.hpp"
#include "phonenav/events.hpp"
#include "run_common.hpp"

namespace phonenav::cli {
namespace {

struct BatchArgs {
  std::string input, out, config, filter, events_config, pattern;
  FormatCliOptions read;  // --format (restricts discovery) and the generic format's options, as phonenav run
  int jobs = 0;
  double rate = 0.0;
  bool force = false;
  bool no_events = false;
  bool quiet = false;
  bool progress = false, no_progress = false;
};

std::string fmt_time(double s) {
  char buf[32];
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), (static_cast<int>(s) / 60) % 60);
  return buf;
}

void draw_progress(const batch::BatchProgress& p) {
  const int width = 30;
  const double frac = p.total ? static_cast<double>(p.done) / static_cast<double>(p.total) : 1.0;
  const int filled = static_cast<int>(frac * width + 0.5);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(width, '.');
  const double rate = p.elapsed_s > 0 ? static_cast<double>(p.done) / p.elapsed_s : 0.0;
  const double eta = rate > 0 ? static_cast<double>(p.total - p.done) / rate : NAN;
  std::fprintf(stderr, "\r[%s] %zu/%zu trips, %zu failed, %zu skipped, %.1f trips/s, ETA %s   ", bar.c_str(), p.done,
               p.total, p.failed, p.skipped, rate, fmt_time(eta).c_str());
  if (p.done == p.total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

int batch_cmd(const BatchArgs& a) {
  batch::BatchOptions opt;
  opt.trip.config = a.config.empty() ? default_config() : load_config_yaml(a.config);
  if (a.filter == "aligned") opt.trip.config.filter = FilterKind::Aligned;
  else if (a.filter == "standard") opt.trip.config.filter = FilterKind::Standard;
  opt.trip.output_rate_hz = a.rate;
  opt.trip.resume = !a.force;
  opt.trip.detect_events = !a.no_events;
  if (!a.events_config.empty()) opt.trip.events = load_event_config_yaml(a.events_config);
  opt.trip.read = a.read.resolve();
  opt.discover.format = a.read.format;
  if (!a.pattern.empty()) {
    if (a.read.format != "generic")
      throw ConfigError("--pattern applies to --format generic only (the other formats are recognised by their "
                        "contents)");
    opt.discover.pattern = a.pattern;
  }
  opt.jobs = a.jobs;
  const bool bar = !a.quiet && !a.no_progress && (a.progress || stderr_is_tty());
  if (bar) opt.progress = draw_progress;
  const batch::BatchResult r = batch::run_batch(a.input, a.out, opt);
  if (!a.quiet) {
    std::fprintf(stderr, "phonenav batch: %zu trips: %zu ok, %zu failed, %zu skipped (already done) in %.2f s -> %s/batch.csv\n",
                 r.rows.size(), r.ok, r.failed, r.skipped, r.elapsed_s, a.out.c_str());
    std::size_t shown = 0;
    for (const auto& row : r.rows) {
      if (row.status != "failed") continue;
      if (++shown > 10) {
        std::fprintf(stderr, "  ... (%zu failed trips in all; see batch.csv)\n", r.failed);
        break;
      }
      std::fprintf(stderr, "  FAILED %s: %s\n", row.trip.c_str(), (row.error.empty() ? row.problems : row.error).c_str());
    }
  }
  return r.failed == 0 ? kOk : kTripFailed;
}

Registrar reg_batch("batch", [](CLI::App& app, int* rc) {
  static BatchArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  a->read.unset = "each trip's format detected";
  CLI::App* s = app.add_subcommand(
      "batch",
      "Run every trip under a folder in parallel (folders with imu.csv + gnss.csv, Sensor Logger exports (folder "
      "or .zip), GSDC phone folders, GnssLogger *.txt logs, SensorLog .csv files; with --format NAME only that "
      "format; --format generic: folders with imu.csv + gnss.csv and the files matching --pattern) -> "
      "OUT_DIR/<trip>/{nav.csv,events.csv,summary.json} + OUT_DIR/batch.csv; finished trips are skipped (resumable)");
  s->add_option("INPUT_DIR", a->input, "folder searched recursively for trips")->required();
  s->add_option("-o,--out", a->out, "output folder")->required();
  a->read.add_to(s);
  s->add_option("--pattern", a->pattern,
                "--format generic: the file names that are trips, a glob (default *.csv); a folder holding imu.csv "
                "and gnss.csv is one trip");
  s->add_option("-j,--jobs", a->jobs, "parallel trips (default: the number of cores)")->check(CLI::NonNegativeNumber);
  s->add_option("--config", a->config, "YAML configuration (see configs/default.yaml)");
  s->add_option("--filter", a->filter, "aligned or standard (default: the configuration's, i.e. aligned)")
      ->check(CLI::IsMember({"aligned", "standard"}));
  s->add_option("--rate", a->rate, "nav.csv output rate in Hz (default: every IMU epoch)")->check(CLI::NonNegativeNumber);
  s->add_option("--events-config", a->events_config, "YAML file with an 'events:' section (driving-event detector)");
  s->add_flag("--no-events", a->no_events, "no driving-event detection (no events.csv, empty event counts)");
  s->add_flag("--force", a->force, "process every trip again (default: skip trips whose summary.json is complete)");
  s->add_flag("--progress", a->progress, "show the progress bar even when stderr is not a terminal");
  s->add_flag("--no-progress", a->no_progress, "never show the progress bar");
  s->add_flag("-q,--quiet", a->quiet, "nothing on stderr");
  s->callback([a, rc] { *rc = batch_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
