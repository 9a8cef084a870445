// phonenav outage: GNSS outage study (the paper's Fig. 5). The aligned filter against the standard 15-state filter
// on identical data, GNSS withheld from one window per run; horizontal position error against time into the outage.
//
//   phonenav outage --scenario YAML --runs N            simulated drives (truth known)
//   phonenav outage --paper [DIR]                       the authors' protocol on the paper's data: realizations
//                                                       run_001..run_020, outage from 68 s to the end
//   phonenav outage --imu imu.csv --gnss gnss.csv --truth truth.csv   a real drive with a reference trajectory
//   phonenav outage --format gsdc --imu PHONE_FOLDER                  a GSDC drive against its ground_truth.csv
//
// Writes DIR/results.json and DIR/curves.csv.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "phonenav/config.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/io/formats.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/studies.hpp"
#include "run_common.hpp"
#include "study_common.hpp"

namespace phonenav::cli {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> truth_formats() {
  std::vector<std::string> v;
  for (const auto& f : io::trip_formats())
    if (f.has_truth) v.push_back(f.name);
  return v;
}
using nlohmann::json;

struct OutArgs {
  std::string scenario, paper = "../shared/data/paper-sim", imu, gnss, truth, truth_format = "csv", config,
      out = "out/outage";
  FormatCliOptions input;  // real drive: --format and the generic options
  int runs = 10, generate = 0;
  std::uint64_t seed = 1;
  int threads = 0;
  double window = 60.0, first = 240.0, step = 0.0, grid = 1.0, truth_gap = 5.0;
  bool to_end = false, quiet = false;
  CLI::Option *paper_opt = nullptr, *runs_opt = nullptr, *window_opt = nullptr, *first_opt = nullptr,
              *truth_format_opt = nullptr;
};

int outage_cmd(OutArgs& a) {
  const bool paper = a.paper_opt->count() > 0;
  const int modes = paper + (!a.scenario.empty()) + (!a.imu.empty());
  if (modes != 1) {
    std::cerr << "phonenav outage: give exactly one of --paper [DIR], --scenario YAML, --imu/--gnss/--truth\n";
    return kUsage;
  }
  std::string config_file = a.config;
  if (config_file.empty() && paper) config_file = studies::find_project_path("configs/paper-sim.yaml");
  const FilterConfig cfg = config_file.empty() ? default_config() : load_config_yaml(config_file);

  studies::OutageOptions opt;
  opt.window_s = a.window;
  opt.first_start_s = a.first;
  opt.step_s = a.step;
  opt.to_end = a.to_end;
  opt.grid_s = a.grid;
  opt.threads = a.threads;
  opt.truth_max_gap_s = a.truth_gap;
  json source;
  studies::TrialSource src;
  int trials = a.runs;
  auto traj = std::make_shared<studies::PaperTrajectory>();
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto sc = std::make_shared<sim::Scenario>();
  auto real = std::make_shared<studies::Trial>();
  if (paper) {
    // The authors' outage: 68 s to the end of the data, unless a window is given.
    if (a.first_opt->count() == 0) opt.first_start_s = 68.0;
    if (a.window_opt->count() == 0) opt.to_end = true;
    const std::string root = resolve_data_path(a.paper);
    if (a.generate > 0) {
      *traj = studies::load_paper_trajectory((fs::path(root) / "trajectory").string());
      src = paper_trial_source(traj, a.seed);
      trials = a.generate;
      source = {{"kind", "paper-generated"}, {"trajectory", (fs::path(root) / "trajectory").string()},
                {"base_seed", a.seed}, {"count", trials}};
    } else {
      *dirs = studies::find_realizations(root);
      if (dirs->empty()) {
        std::cerr << "phonenav outage: no run_* folders under " << root << "\n";
        return kInput;
      }
      if (a.runs_opt->count() == 0 || trials > static_cast<int>(dirs->size())) trials = static_cast<int>(dirs->size());
      src = saved_trial_source(dirs);
      source = {{"kind", "realizations"}, {"folder", root}, {"count", trials}};
    }
  } else if (!a.scenario.empty()) {
    *sc = a.scenario == "default" ? sim::default_scenario() : sim::load_scenario_yaml(a.scenario);
    src = scenario_trial_source(sc, a.seed);
    source = {{"kind", "scenario"}, {"scenario", a.scenario}, {"base_seed", a.seed}, {"count", trials},
              {"parameters", sim::scenario_to_json(*sc)}};
  } else {
    // A trip folder that holds its own reference (GSDC's ground_truth.csv, ...) is its default --truth.
    const io::TripFormatInfo* fi = io::find_trip_format(a.input.format.empty() ? "csv" : a.input.format);
    const bool own_truth = fi && fi->truth_in_trip;
    const std::string truth = a.truth.empty() && own_truth ? a.imu : a.truth;
    const std::string truth_format = a.truth_format_opt->count() == 0 && own_truth ? fi->name : a.truth_format;
    if (truth.empty()) {
      std::string own;
      for (const auto& f : io::trip_formats())
        if (f.truth_in_trip) own += (own.empty() ? "" : ", ") + std::string(f.name);
      std::cerr << "phonenav outage: a real drive needs --truth (its reference trajectory, truth.csv; with --format "
                << own << " the --imu folder holds its own)\n";
      return kUsage;
    }
    TripInput in = load_trip(a.input.format, a.imu, a.gnss, a.input.resolve());
    real->name = fs::path(a.imu).parent_path().filename().string();
    real->imu = std::move(in.imu);
    real->gnss = std::move(in.gnss);
    real->speed = std::move(in.speed);  // the format's own vehicle speed (comma2k19's CAN), used per speed_aid
    if (truth_format == "csv") {
      io::ReadOptions ro;
      ro.allow_unsorted = true;
      real->truth = io::read_truth_csv(truth, ro);
    } else {
      real->truth = io::read_trip_truth(truth_format, truth);
    }
    if (real->truth.empty()) {
      std::cerr << "phonenav outage: the reference " << truth << " holds no samples\n";
      return kInput;
    }
    real->has_attitude = false;
    src = [real](int) { return *real; };
    trials = 1;
    source = {{"kind", "drive"}, {"imu", a.imu},     {"gnss", a.gnss},
              {"truth", truth},   {"truth_format", truth_format}, {"format", a.input.format}};
  }
  if (trials <= 0) {
    std::cerr << "phonenav outage: --runs must be positive\n";
    return kUsage;
  }
  const bool tty = stderr_is_tty() && !a.quiet;
  opt.progress = stderr_progress(tty, "filter runs");
  studies::OutageResult res = studies::run_outage(src, trials, cfg, opt);
  if (tty) std::fprintf(stderr, "\n");
  json& j = res.summary;
  stamp_study_summary(j, source, config_file, cfg);
  fs::create_directories(a.out);
  res.curves.write_csv(a.out + "/curves.csv");
  {
    io::AtomicFile f(a.out + "/results.json");
    f.write(j.dump(2) + "\n");
    f.commit();
  }
  if (!a.quiet) {
    std::printf("phonenav outage: %d trial(s), %zu windows, %d threads, %.2f s wall\n", trials,
                j["windows"].get<std::size_t>(), j["threads"].get<int>(), j["wall_time_s"].get<double>());
    std::printf("  RMS horizontal error (m) at time into the outage:\n    %-10s", "tau (s)");
    for (const auto& [k, v] : j["aligned_rms_m"].items()) std::printf("%9s", k.c_str());
    std::printf("\n    %-10s", "aligned");
    for (const auto& [k, v] : j["aligned_rms_m"].items()) std::printf("%9.1f", v.is_null() ? NAN : v.get<double>());
    std::printf("\n    %-10s", "standard");
    for (const auto& [k, v] : j["standard_rms_m"].items()) std::printf("%9.1f", v.is_null() ? NAN : v.get<double>());
    std::printf("\n    %-10s", "ratio");
    for (const auto& [k, v] : j["aligned_over_standard"].items())
      std::printf("%9.3f", v.is_null() ? NAN : v.get<double>());
    std::printf("\n  wrote %s/results.json, %s/curves.csv\n", a.out.c_str(), a.out.c_str());
  }
  return kOk;
}

Registrar reg_outage("outage", [](CLI::App& app, int* rc) {
  static OutArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  CLI::App* s = app.add_subcommand("outage", "GNSS outage study (the paper's Fig. 5): aligned vs standard filter");
  a->paper_opt = s->add_option("--paper", a->paper,
                               "paper-sim folder: realizations run_NNN (or --generate N from its trajectory/), "
                               "outage 68 s to the end")
                     ->expected(0, 1)
                     ->capture_default_str();
  s->add_option("--generate", a->generate, "with --paper: draw N realizations of the noise model instead");
  s->add_option("--scenario", a->scenario, "simulator scenario YAML (\"default\": the built-in scenario)");
  a->runs_opt = s->add_option("--runs", a->runs, "simulated drives (or the first N saved realizations)")
                    ->capture_default_str();
  s->add_option("--seed", a->seed, "base seed")->capture_default_str();
  s->add_option("--imu", a->imu, "real drive: IMU file (see phonenav run --format)");
  s->add_option("--gnss", a->gnss, "real drive: GNSS file");
  a->input.add_to(s);  // real drive: --format and the generic options, as phonenav run
  s->add_option("--truth", a->truth,
                "real drive: reference trajectory (any rate; interpolated to the epochs); default with --format gsdc, "
                "comma2k19 or rtklibexplorer: the --imu folder's own (GSDC: ground_truth.csv)");
  a->truth_format_opt =
      s->add_option("--truth-format", a->truth_format,
                    "csv (truth.csv), comma2k19 or rtklibexplorer (the dataset folder), rtklib-pos (a .pos file), "
                    "gsdc (the phone folder or its ground_truth.csv); default: --format when its folder holds the "
                    "reference, else csv")
          ->check(CLI::IsMember(truth_formats()))
          ->capture_default_str();
  s->add_option("--truth-max-gap", a->truth_gap, "no truth interpolation across larger gaps (s)")->capture_default_str();
  a->window_opt = s->add_option("--window", a->window, "outage length (s)")->capture_default_str();
  a->first_opt = s->add_option("--first", a->first, "start of the first outage after start-up (s)")->capture_default_str();
  s->add_option("--step", a->step, "start-to-start spacing of the windows (s; default the length)");
  s->add_flag("--to-end", a->to_end, "one window from --first to the end of the data");
  s->add_option("--grid", a->grid, "error sampling step into the outage (s)")->capture_default_str();
  s->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  s->add_option("--config", a->config, "filter YAML (default: configs/paper-sim.yaml with --paper)");
  s->add_option("-o,--out", a->out, "output folder")->capture_default_str();
  s->add_flag("-q,--quiet", a->quiet, "no summary, no progress bar");
  s->callback([a, rc] { *rc = outage_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
