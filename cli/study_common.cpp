#include "study_common.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <system_error>

namespace phonenav::cli {

std::string resolve_data_path(const std::string& p) {
  std::error_code ec;
  if (std::filesystem::exists(p, ec)) return p;
  const std::string f = studies::find_project_path(p);
  return f.empty() ? p : f;
}

studies::TrialSource paper_trial_source(std::shared_ptr<const studies::PaperTrajectory> traj, std::uint64_t base) {
  return [traj, base](int i) {
    studies::Trial t = studies::paper_realization(*traj, studies::run_seed(base, i));
    t.name = "paper#" + std::to_string(i);
    return t;
  };
}

studies::TrialSource scenario_trial_source(std::shared_ptr<const sim::Scenario> sc, std::uint64_t base) {
  return [sc, base](int i) {
    const std::uint64_t s = studies::run_seed(base, i);
    return studies::trial_from_simulation(sim::simulate(*sc, s), s, "scenario#" + std::to_string(i));
  };
}

studies::TrialSource saved_trial_source(std::shared_ptr<const std::vector<std::string>> dirs) {
  return [dirs](int i) { return studies::load_saved_realization((*dirs)[static_cast<std::size_t>(i)]); };
}

std::function<void(int, int)> stderr_progress(bool show, const std::string& what) {
  if (!show) return {};
  const auto t0 = std::chrono::steady_clock::now();
  return [t0, what](int done, int total) {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "\r%s", studies::progress_line(done, total, el, what).c_str());
    std::fflush(stderr);
  };
}

void stamp_study_summary(nlohmann::json& j, const nlohmann::json& source, const std::string& config_file,
                         const FilterConfig& cfg) {
  j["source"] = source;
  j["config_file"] = config_file.empty() ? nlohmann::json(nullptr) : nlohmann::json(config_file);
  j["config_yaml"] = config_to_yaml(cfg);
  j["command"] = studies::process_command_line();
}

}  // namespace phonenav::cli
