// Shared by the study commands (`phonenav montecarlo`, `phonenav outage`): where the data is, the trial sources
// they both offer, the progress line, and the provenance every results.json carries.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "phonenav/config.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::cli {

/// A path given relative to the current folder, or failing that found in the project tree.
std::string resolve_data_path(const std::string& p);

/// Fresh noisy realizations of the paper's trajectory (the paper's noise model), run i from run_seed(base, i).
studies::TrialSource paper_trial_source(std::shared_ptr<const studies::PaperTrajectory> traj, std::uint64_t base);
/// Simulated drives of a scenario, run i from run_seed(base, i).
studies::TrialSource scenario_trial_source(std::shared_ptr<const sim::Scenario> sc, std::uint64_t base);
/// The saved realizations run_* (studies::find_realizations), run i from the i-th folder.
studies::TrialSource saved_trial_source(std::shared_ptr<const std::vector<std::string>> dirs);

/// A progress callback writing studies::progress_line to stderr (carriage return, no newline) when `show`, else
/// empty. The caller ends the line.
std::function<void(int, int)> stderr_progress(bool show, const std::string& what);

/// The provenance of a study's results.json: its source, the configuration file and YAML, the command line.
void stamp_study_summary(nlohmann::json& j, const nlohmann::json& source, const std::string& config_file,
                         const FilterConfig& cfg);

}  // namespace phonenav::cli
