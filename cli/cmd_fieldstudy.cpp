// phonenav fieldstudy: the paper's Section VI on the real drives under --data (rtklibexplorer drive_0708, comma2k19
// example segment; whichever are present; and the GSDC phone folders named by --gsdc). The aligned filter on the reference GNSS, on it degraded to phone grade,
// and (comma) on the phone's own fixes; scored against the references; the mount against independent values; GNSS
// outages (rtklibexplorer); equivariance under rotations of the real IMU streams.
// Writes OUT/results.json and OUT/results_real.md (or --markdown PATH): the real-drive Table I that
// tools/make_results.py includes in docs/results.md.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "phonenav/config.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/studies.hpp"
#include "phonenav/studies/field.hpp"

namespace phonenav::cli {
namespace {

namespace fs = std::filesystem;

struct FieldArgs {
  std::string data = "../shared/data", out = "out/paper/field", markdown, config;
  std::vector<std::string> gsdc;
  std::uint64_t seed = 1;
  int threads = 0, random_rotations = 8;
  double acc_floor = studies::FieldOptions{}.reference_acc_floor;
  bool no_outage = false, no_equivariance = false, quiet = false;
};

int fieldstudy_cmd(const FieldArgs& a) {
  studies::FieldOptions opt;
  opt.data_dir = a.data;
  opt.gsdc = a.gsdc;
  if (!fs::exists(opt.data_dir)) {
    const std::string p = studies::find_project_path(a.data);
    if (!p.empty()) opt.data_dir = p;
  }
  if (!a.config.empty()) opt.cfg = load_config_yaml(a.config);
  opt.seed = a.seed;
  opt.reference_acc_floor = a.acc_floor;
  opt.threads = a.threads;
  opt.outage = !a.no_outage;
  opt.equivariance = !a.no_equivariance;
  opt.equivariance_random = a.random_rotations;
  if (!a.quiet) opt.log = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  const studies::FieldResult r = studies::run_field_study(opt);
  fs::create_directories(a.out);
  io::write_file_atomic(a.out + "/results.json", r.summary.dump(2) + "\n");
  const std::string md = a.markdown.empty() ? a.out + "/results_real.md" : a.markdown;
  if (fs::path(md).has_parent_path()) fs::create_directories(fs::path(md).parent_path());
  io::write_file_atomic(md, r.markdown);
  if (!a.quiet) {
    std::printf("phonenav fieldstudy: %zu runs scored, %.1f s wall\n", r.summary["cases"].size(),
                r.summary["wall_time_s"].get<double>());
    std::printf("  wrote %s/results.json, %s\n", a.out.c_str(), md.c_str());
  }
  return kOk;
}

Registrar reg_fieldstudy("fieldstudy", [](CLI::App& app, int* rc) {
  static FieldArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  CLI::App* s = app.add_subcommand("fieldstudy", "the real-drive study (Table I on rtklibexplorer and comma2k19)");
  s->add_option("--data", a->data, "folder holding rtklibexplorer_drive0708/ and/or comma2k19_example1/")
      ->capture_default_str();
  s->add_option("--gsdc", a->gsdc,
                "GSDC phone folder(s) (device_imu.csv, device_gnss.csv or the GnssLogger log, ground_truth.csv), each "
                "scored on its own GNSS against its ground_truth.csv; a folder of them is searched")
      ->take_all();
  s->add_option("-o,--out", a->out, "output folder (results.json, results_real.md)")->capture_default_str();
  s->add_option("--markdown", a->markdown, "write the markdown here instead of OUT/results_real.md");
  s->add_option("--config", a->config, "filter YAML (default: the built-in defaults)");
  s->add_option("--seed", a->seed, "seed of the phone-grade GNSS noise")->capture_default_str();
  s->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  s->add_option("--random-rotations", a->random_rotations, "random rotations in the equivariance check")
      ->capture_default_str();
  s->add_option("--reference-acc-floor", a->acc_floor,
                 "floor on the reference-grade fixes' accuracies (RTK, u-blox), m and m/s; 0: as read")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  s->add_flag("--no-outage", a->no_outage, "skip the GNSS outage study");
  s->add_flag("--no-equivariance", a->no_equivariance, "skip the rotated-IMU equivariance check");
  s->add_flag("-q,--quiet", a->quiet, "no progress lines, no summary");
  s->callback([a, rc] { *rc = fieldstudy_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
