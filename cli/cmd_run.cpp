// phonenav run: the filter on imu.csv + gnss.csv -> nav.csv (+ summary.json).
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <cstdlib>

#include "commands.hpp"
#include "events_common.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/nav_output.hpp"
#include "phonenav/trip.hpp"
#include "run_common.hpp"
#include "trip_stream.hpp"

namespace phonenav::cli {
namespace {

/// This process's peak resident set (VmHWM of /proc/self/status, MB), 0 where unavailable. Not getrusage's
/// ru_maxrss: that one carries over the parent's resident set when a test forks and execs the CLI.
double peak_resident_mb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;  // kB
  return 0.0;
}

struct RunArgs {
  std::string imu, gnss, out, config, summary, filter = "aligned";
  std::string speed;  // --speed speed.csv (vehicle speed; docs/formats.md)
  FormatCliOptions input;  // --format and the generic format's options
  std::string events;         // events.csv (driving events, docs/vehicle_dynamics.md)
  EventCliOptions events_opt;  // --events-config
  double rate = 0.0;
  bool print_config = false;
  bool smooth = false;          // --smooth: backward pass over the whole trip (docs/smoother.md)
  double smooth_memory_mb = 160;  // --smooth-memory-mb
  std::string smooth_tmpdir;     // --smooth-tmpdir
  std::string smooth_form = "adjoint";  // --smooth-form
  bool quiet = false;
};

int run_cmd(const RunArgs& a) {
  FilterConfig cfg = a.config.empty() ? default_config() : load_config_yaml(a.config);
  if (a.filter == "aligned") cfg.filter = FilterKind::Aligned;
  else if (a.filter == "standard") cfg.filter = FilterKind::Standard;
  if (a.print_config) {
    std::cout << config_to_yaml(cfg);
    return kOk;
  }
  if (a.imu.empty() || a.out.empty()) {
    std::cerr << "phonenav run: --imu and -o are required (or --print-config)\n";
    return kUsage;
  }
  const auto t0 = std::chrono::steady_clock::now();
  // csv: imu.csv is streamed (flat memory), see trip_stream.hpp
  TripSource in(a.input.format, a.imu, a.gnss, a.input.resolve());
  // The vehicle speed: --speed, else the format's own (comma2k19's CAN speed).
  const SpeedSeries speed = a.speed.empty() ? in.speed() : io::read_speed_csv(a.speed);
  const auto t1 = std::chrono::steady_clock::now();
  NavCsvWriter w(a.out);
  TripRunOptions o;
  o.output_rate_hz = a.rate;
  o.imu_name = a.imu;
  o.gnss_name = a.gnss.empty() ? a.imu : a.gnss;
  o.detect_events = !a.events.empty();
  if (!speed.empty()) o.speed = &speed;
  if (o.detect_events) o.events = a.events_opt.resolve();
  o.smooth = a.smooth;
  if (a.smooth) {
    SmoothOptions& so = o.smoother;
    so.form = a.smooth_form == "rts" ? SmootherForm::Rts : SmootherForm::Adjoint;
    so.memory_budget_bytes = static_cast<std::size_t>(a.smooth_memory_mb * 1048576.0);
    so.row_budget_bytes = std::max<std::size_t>(std::size_t{4} << 20, so.memory_budget_bytes * 3 / 10);
    so.spill_dir = a.smooth_tmpdir;
  }
  const TripResult r = run_trip(in.reader(), in.gnss(), cfg, o, [&](const NavEpoch& e) { w.write(e); }, in.warnings());
  const auto t2 = std::chrono::steady_clock::now();
  nlohmann::json j = r.summary;
  add_processing(j, r, std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count(),
                 w.rows());
  if (const double rss = peak_resident_mb(); rss > 0.0) j["processing"]["peak_resident_mb"] = rss;
  if (o.detect_events) {
    write_events_csv(a.events, r.events, o.events);
    j["events"]["file"] = a.events;
  }
  w.commit();
  if (!a.summary.empty()) {
    io::AtomicFile f(a.summary);
    f.write(j.dump(2) + "\n");
    f.commit();
  }
  for (const auto& wmsg : j["warnings"]) std::cerr << "phonenav: warning: " << wmsg.get<std::string>() << "\n";
  if (!a.quiet) print_run_summary(std::cerr, j);
  return j["ok"].get<bool>() ? kOk : kTripFailed;
}

Registrar reg_run("run", [](CLI::App& app, int* rc) {
  static RunArgs args;  // lives as long as the process
  auto* a = &args;
  CLI::App* s = app.add_subcommand("run", "Run the filter on a trip: imu.csv + gnss.csv -> nav.csv");
  s->add_option("--imu", a->imu, "IMU file (imu.csv, or the file/dir of --format)");
  s->add_option("--gnss", a->gnss, "GNSS file (gnss.csv, or per --format)");
  s->add_option("--speed", a->speed,
                "vehicle speed file speed.csv (time, speed_mps; wheel/CAN/OBD-II), used per the config's speed_aid "
                "(default: the format's own, e.g. comma2k19's CAN speed)");
  s->add_option("-o,--out", a->out, "nav.csv to write (atomically)");
  s->add_option("--config", a->config, "YAML configuration (see configs/default.yaml)");
  s->add_option("--filter", a->filter, "aligned (the paper's 18-state filter) or standard (15-state)")
      ->check(CLI::IsMember({"aligned", "standard"}));
  s->add_option("--summary", a->summary, "summary.json to write");
  s->add_option("--events", a->events, "events.csv to write: harsh acceleration/braking/cornering (counts in summary.json)");
  a->events_opt.add_to(s, /*own_command=*/false);
  s->add_option("--rate", a->rate, "output rate in Hz (default: every IMU epoch)")->check(CLI::NonNegativeNumber);
  a->input.add_to(s);
  s->add_flag("--smooth", a->smooth,
              "smooth over the whole trip (backward pass; the bank's winner from the start; docs/smoother.md)");
  s->add_option("--smooth-form", a->smooth_form,
                "backward pass: adjoint (modified Bryson-Frazier, RTS while converging; default) or rts")
      ->check(CLI::IsMember({"adjoint", "rts"}));
  s->add_option("--smooth-memory-mb", a->smooth_memory_mb,
                "RAM for the smoother's epoch records before they spill to a temporary file (default 160)")
      ->check(CLI::PositiveNumber);
  s->add_option("--smooth-tmpdir", a->smooth_tmpdir, "folder for the smoother's temporary file (default: TMPDIR)");
  s->add_flag("--print-config", a->print_config, "print the effective configuration and exit");
  s->add_flag("-q,--quiet", a->quiet, "no summary on stderr");
  s->callback([a, rc] { *rc = run_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
