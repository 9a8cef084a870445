// phonenav events: harsh acceleration / braking / cornering events from an existing nav.csv -> events.csv.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "events_common.hpp"
#include "phonenav/error.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/io/csv.hpp"

namespace phonenav::cli {
namespace {

struct EventsArgs {
  std::string nav, out, summary;
  EventCliOptions ev;
  bool print_config = false, quiet = false;
};

int events_cmd(const EventsArgs& a) {
  const EventConfig cfg = a.ev.resolve();
  if (a.print_config) {
    std::cout << event_config_to_yaml(cfg);
    return kOk;
  }
  if (a.nav.empty() || a.out.empty()) {
    std::cerr << "phonenav events: --nav and -o are required (or --print-config)\n";
    return kUsage;
  }
  const std::vector<EventSample> s = read_event_samples_nav_csv(a.nav);
  std::size_t n_valid = 0;
  std::vector<double> dts;
  for (std::size_t i = 0; i < s.size(); ++i) {
    n_valid += s[i].valid;
    if (i > 0) dts.push_back(s[i].time - s[i - 1].time);
  }
  const std::vector<DrivingEvent> ev = detect_events(s, cfg);
  write_events_csv(a.out, ev, cfg);
  nlohmann::json j = events_summary_json(ev, cfg);
  j["file"] = a.out;
  j["nav"] = a.nav;
  j["rows"] = s.size();
  j["rows_dyn_valid"] = n_valid;
  double med_dt = 0.0;
  if (!dts.empty()) {
    std::nth_element(dts.begin(), dts.begin() + dts.size() / 2, dts.end());
    med_dt = dts[dts.size() / 2];
  }
  if (!a.summary.empty()) {
    // Merge into an existing summary.json (e.g. the run's), else write a new one.
    nlohmann::json root = nlohmann::json::object();
    if (std::filesystem::exists(a.summary)) {
      try {
        root = nlohmann::json::parse(io::read_text_file(a.summary));
      } catch (const nlohmann::json::exception& e) {
        throw InputError(a.summary, 0, 0, std::string("not a JSON file: ") + e.what());
      }
      if (!root.is_object()) throw InputError(a.summary, 0, 0, "expected a JSON object");
    }
    root["events"] = j;
    io::AtomicFile f(a.summary);
    f.write(root.dump(2) + "\n");
    f.commit();
  }
  if (!a.quiet) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "phonenav events: %zu rows (%zu with dyn_valid = 1): %d harsh acceleration, %d harsh braking, "
                  "%d harsh cornering\n",
                  s.size(), n_valid, j["harsh_acceleration"].get<int>(), j["harsh_braking"].get<int>(),
                  j["harsh_cornering"].get<int>());
    std::cerr << buf;
    if (n_valid == 0)
      std::cerr << "  WARNING: no row has dyn_valid = 1 (the mount never converged, or the standard filter): no "
                   "events can be reported\n";
    if (med_dt > 0.25)
      std::cerr << "  WARNING: nav.csv rows are " << med_dt
                << " s apart; the detector needs the full-rate output (run without --rate, or use run --events)\n";
  }
  return kOk;
}

Registrar reg_events("events", [](CLI::App& app, int* rc) {
  static EventsArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  CLI::App* s = app.add_subcommand(
      "events", "Harsh acceleration, braking and cornering events from a nav.csv -> events.csv");
  s->add_option("--nav", a->nav, "nav.csv written by `phonenav run` (full rate)");
  s->add_option("-o,--out", a->out, "events.csv to write (atomically)");
  s->add_option("--summary", a->summary, "summary.json to add the event counts to (created if absent)");
  a->ev.add_to(s, /*own_command=*/true);
  s->add_flag("--print-config", a->print_config, "print the effective event configuration and exit");
  s->add_flag("-q,--quiet", a->quiet, "no summary on stderr");
  s->callback([a, rc] { *rc = events_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
