// phonenav montecarlo: the paper's Monte Carlo study (Fig. 4) over N realizations, in parallel.
//
//   phonenav montecarlo --paper [DIR]        the paper's noise-free trajectory, noise redrawn per run (SOURCE.md)
//   phonenav montecarlo --realizations DIR   the saved run_NNN folders, beside the authors' reference_output.csv
//   phonenav montecarlo --scenario YAML      drives from the simulator ("default": the built-in scenario)
//
// Writes DIR/results.json and DIR/curves.csv (+ DIR/curves_reference.csv with --realizations).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "phonenav/config.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/studies.hpp"
#include "study_common.hpp"

namespace phonenav::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct McArgs {
  std::string scenario, paper = "../shared/data/paper-sim/trajectory/", realizations, config, out = "out/montecarlo";
  int runs = 100;
  std::uint64_t seed = 1;
  int threads = 0;
  double settle = 60.0, grid = 0.0, converge = 5.0, fail = 5.0;
  bool quiet = false, smooth = false;
  CLI::Option* paper_opt = nullptr;
  CLI::Option* runs_opt = nullptr;
};

double getd(const json& j, const char* a, const char* b) {
  if (!j.contains(a) || !j[a].contains(b) || j[a][b].is_null()) return NAN;
  return j[a][b].get<double>();
}

void print_block(const json& r, const char* who) {
  std::printf("  %s\n", who);
  std::printf("    vehicle RMSE after settle (deg): roll %.2f  pitch %.2f  yaw %.2f   mean SD %.2f %.2f %.2f\n",
              getd(r, "vehicle_rmse_after_settle_deg", "roll"), getd(r, "vehicle_rmse_after_settle_deg", "pitch"),
              getd(r, "vehicle_rmse_after_settle_deg", "yaw"), getd(r, "vehicle_sd_after_settle_deg", "roll"),
              getd(r, "vehicle_sd_after_settle_deg", "pitch"), getd(r, "vehicle_sd_after_settle_deg", "yaw"));
  std::printf("    vehicle RMSE whole run   (deg): roll %.2f  pitch %.2f  yaw %.2f\n",
              getd(r, "vehicle_rmse_whole_deg", "roll"), getd(r, "vehicle_rmse_whole_deg", "pitch"),
              getd(r, "vehicle_rmse_whole_deg", "yaw"));
  std::printf("    mount: RMSE after settle %.2f deg, final error median %.2f / max %.2f deg; convergence (< %.0f deg "
              "for good) median %.1f s, not converged %d; failed %d\n",
              getd(r, "mount_rmse_after_settle_deg", "angle"), getd(r, "mount_final_error_deg", "median"),
              getd(r, "mount_final_error_deg", "max"), r["convergence"]["threshold_deg"].get<double>(),
              getd(r, "convergence", "median_s"), r["convergence"]["not_converged"].get<int>(),
              r["failed"]["count"].get<int>());
  if (r.contains("nees_vehicle_attitude")) {
    const json& n = r["nees_vehicle_attitude"];
    std::printf("    NEES vehicle attitude (3 dof): mean after settle %.2f (95%% band of the run mean %.2f..%.2f; "
                "%.0f%% of epochs inside)\n",
                n["mean_after_settle"].is_null() ? NAN : n["mean_after_settle"].get<double>(),
                n["band95_of_run_mean"][0].get<double>(), n["band95_of_run_mean"][1].get<double>(),
                100.0 * (n["fraction_of_epochs_in_band_after_settle"].is_null()
                             ? NAN
                             : n["fraction_of_epochs_in_band_after_settle"].get<double>()));
  }
}

int montecarlo_cmd(McArgs& a) {
  const int modes = (a.paper_opt->count() > 0) + (!a.realizations.empty()) + (!a.scenario.empty());
  if (modes != 1) {
    std::cerr << "phonenav montecarlo: give exactly one of --paper [DIR], --realizations DIR, --scenario YAML\n";
    return kUsage;
  }
  std::string config_file = a.config;
  const bool paper_like = a.paper_opt->count() > 0 || !a.realizations.empty();
  if (config_file.empty() && paper_like) config_file = studies::find_project_path("configs/paper-sim.yaml");
  const FilterConfig cfg = config_file.empty() ? default_config() : load_config_yaml(config_file);

  studies::MonteCarloOptions opt;
  opt.threads = a.threads;
  opt.settle_s = a.settle;
  opt.converge_deg = a.converge;
  opt.fail_deg = a.fail;
  opt.smooth = a.smooth;
  json source;
  studies::TrialSource src;
  int runs = a.runs;
  std::string what;
  // Keep whatever the sources need alive for the duration of the study.
  auto traj = std::make_shared<studies::PaperTrajectory>();
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto sc = std::make_shared<sim::Scenario>();
  if (a.paper_opt->count() > 0) {
    const std::string dir = resolve_data_path(a.paper);
    *traj = studies::load_paper_trajectory(dir);
    src = paper_trial_source(traj, a.seed);
    opt.grid_s = 0.05;
    source = {{"kind", "paper"}, {"trajectory", dir}, {"base_seed", a.seed},
              {"noise_model", "SOURCE.md (Main2.m): uniform mount angles, uniform biases, white noise, 1 Hz GNSS"}};
    what = "realizations of the paper's trajectory";
  } else if (!a.realizations.empty()) {
    const std::string dir = resolve_data_path(a.realizations);
    *dirs = studies::find_realizations(dir);
    if (dirs->empty()) {
      std::cerr << "phonenav montecarlo: no run_* folders with imu.csv under " << dir << "\n";
      return kInput;
    }
    if (a.runs_opt->count() == 0 || runs > static_cast<int>(dirs->size())) runs = static_cast<int>(dirs->size());
    src = saved_trial_source(dirs);
    opt.grid_s = 0.05;
    opt.compare_reference = true;
    source = {{"kind", "realizations"}, {"folder", dir}, {"count", runs}};
    what = "saved realizations";
  } else {
    *sc = a.scenario == "default" ? sim::default_scenario() : sim::load_scenario_yaml(a.scenario);
    src = scenario_trial_source(sc, a.seed);
    opt.grid_s = 1.0 / sc->imu_rate_hz;
    source = {{"kind", "scenario"}, {"scenario", a.scenario}, {"base_seed", a.seed},
              {"parameters", sim::scenario_to_json(*sc)}};
    what = "simulated drives";
  }
  if (a.grid > 0.0) opt.grid_s = a.grid;
  if (runs <= 0) {
    std::cerr << "phonenav montecarlo: --runs must be positive\n";
    return kUsage;
  }

  const bool tty = stderr_is_tty() && !a.quiet;
  opt.progress = stderr_progress(tty, "runs");
  studies::MonteCarloResult res = studies::run_montecarlo(src, runs, cfg, opt);
  if (tty) std::fprintf(stderr, "\n");

  json& j = res.summary;
  stamp_study_summary(j, source, config_file, cfg);
  fs::create_directories(a.out);
  res.curves.write_csv(a.out + "/curves.csv");
  if (!res.reference_curves.rows.empty()) res.reference_curves.write_csv(a.out + "/curves_reference.csv");
  {
    io::AtomicFile f(a.out + "/results.json");
    f.write(j.dump(2) + "\n");
    f.commit();
  }
  if (!a.quiet) {
    std::printf("phonenav montecarlo: %d %s, %d threads, %.2f s wall (settle %.0f s)%s\n", runs, what.c_str(),
                j["threads"].get<int>(), j["wall_time_s"].get<double>(), opt.settle_s,
                opt.smooth ? ", smoothed (run --smooth)" : "");
    print_block(j["results"], "ours:");
    if (j.contains("reference")) print_block(j["reference"], "the authors' filter on the same inputs:");
    std::printf("  zero estimate, RMSE over the whole run: roll %.2f  pitch %.2f deg (the paper: 5.74, 4.29)\n",
                getd(j, "zero_estimate_rmse_whole_deg", "roll"), getd(j, "zero_estimate_rmse_whole_deg", "pitch"));
    std::printf("  roll bounds after settle: running mean %.2f, oracle %.2f deg\n",
                getd(j, "roll_running_mean_bound_deg", "after_settle"), getd(j, "roll_oracle_bound_deg", "after_settle"));
    std::printf("  wrote %s/results.json, %s/curves.csv%s\n", a.out.c_str(), a.out.c_str(),
                res.reference_curves.rows.empty() ? "" : (", " + a.out + "/curves_reference.csv").c_str());
  }
  return kOk;
}

Registrar reg_montecarlo("montecarlo", [](CLI::App& app, int* rc) {
  static McArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  CLI::App* s = app.add_subcommand("montecarlo", "Monte Carlo study (the paper's Fig. 4): N realizations, in parallel");
  a->paper_opt = s->add_option("--paper", a->paper,
                               "the paper's trajectory folder (imu_vehicle.csv, truth.csv); noise redrawn per run")
                     ->expected(0, 1)
                     ->capture_default_str();
  s->add_option("--realizations", a->realizations, "folder of saved run_NNN realizations (compares reference_output.csv)");
  s->add_option("--scenario", a->scenario, "simulator scenario YAML (\"default\": the built-in scenario)");
  a->runs_opt = s->add_option("--runs", a->runs, "number of runs (realizations: default all)")->capture_default_str();
  s->add_option("--seed", a->seed, "base seed (run i uses run_seed(seed, i))")->capture_default_str();
  s->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  s->add_option("--config", a->config, "filter YAML (default: configs/paper-sim.yaml for --paper/--realizations)");
  s->add_option("--settle", a->settle, "settle time (s) for the steady-state figures")->capture_default_str();
  s->add_option("--grid", a->grid, "scoring grid step (s; default the IMU period)");
  s->add_option("--converge-deg", a->converge, "convergence threshold on the mount error")->capture_default_str();
  s->add_option("--fail-deg", a->fail, "a run fails when its final mount error is above this")->capture_default_str();
  s->add_option("-o,--out", a->out, "output folder")->capture_default_str();
  s->add_flag("--smooth", a->smooth, "score the whole-trip smoother (run --smooth) instead of the forward filter");
  s->add_flag("-q,--quiet", a->quiet, "no summary, no progress bar");
  s->callback([a, rc] { *rc = montecarlo_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
