// Studies over many runs of the filter: the paper's Monte Carlo study (Fig. 4), GNSS outages (Fig. 5), and the
// realization generator of the paper's own noise model (the truth side of those studies).
//
//  * A Trial is one realization: the filter's inputs (phone-frame IMU, GNSS) and the truth they were made from.
//    Trials come from the paper's noise-free trajectory with the noise redrawn (paper_realization), from the
//    saved realizations ../shared/data/paper-sim/run_NNN (load_saved_realization), from the drive simulator
//    (trial_from_simulation) or from a real drive with a reference trajectory.
//  * run_montecarlo() runs the configured (aligned) filter on N trials in parallel and scores it against the
//    truth on a common time grid; run_outage() withholds GNSS in windows and scores the horizontal drift of the
//    aligned and the standard 15-state filter on identical data.
//  * Deterministic: a trial depends only on (its source, its index); the run seed is run_seed(base, index), and
//    results are reduced in index order, so any thread count gives bit-identical outputs.
//
// The generator deliberately shares nothing with the filter's measurement models: it uses only so3.hpp,
// earth.hpp and the simulator's RNG. Angles are radians inside, degrees only in the JSON/CSV outputs (keys and
// columns say so).
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <limits>
#include <string>
#include <vector>

#include "phonenav/config.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/types.hpp"

namespace phonenav::studies {

// ------------------------------------------------------------------------------------------------------------
// Trials

struct Trial {
  std::string name;             // "paper#17", "run_003", "scenario#4", the trip folder, ...
  std::uint64_t seed = 0;       // the seed it was drawn from (0: loaded from files)
  ImuSeries imu;                // phone frame
  GnssSeries gnss;
  SpeedSeries speed;            // wheel speed (the simulator's wheel_speed_rate_hz, a trip's speed.csv), else empty
  std::vector<TruthSample> truth;  // vehicle truth (attitude may be unknown for real drives: has_attitude)
  bool has_attitude = true;     // the truth holds vehicle roll/pitch/yaw
  bool has_mount = false;       // C_b_s below is the true mount
  Mat3 C_b_s = Mat3::Identity();  // v_b = C_b_s v_s (docs/conventions.md)
  Vec3 acc_bias_b = Vec3::Zero(), gyro_bias_b = Vec3::Zero();  // vehicle-frame draws (paper model), if known
  Vec3 acc_bias_s = Vec3::Zero(), gyro_bias_s = Vec3::Zero();  // the same in the phone frame
  // The phone's lever arm from the rear axle (b frame, m) and the axle's side-slip (rad per m/s^2), when known
  // (simulated trials); NaN otherwise.
  Vec3 lever_arm_b = Vec3::Constant(std::numeric_limits<double>::quiet_NaN());
  double side_slip = std::numeric_limits<double>::quiet_NaN();
  std::string reference_output;  // the authors' reference_output.csv for this trial (saved realizations), or ""
};

/// Seed of run `index` of a study with base seed `base` (SplitMix64 of both; independent of the thread count).
std::uint64_t run_seed(std::uint64_t base, int index);

/// Produces trial `index` (0-based). Must be callable from several threads at once.
using TrialSource = std::function<Trial(int index)>;

// ------------------------------------------------------------------------------------------------------------
// The paper's trajectory and noise model (../shared/data/paper-sim/SOURCE.md)

/// The noise model of the authors' Main2.m, as SOURCE.md describes it. Defaults are the paper's values.
struct PaperNoiseModel {
  double gnss_pos_sd_m = 3.0 / std::sqrt(2.0 * std::log(20.0));  // 1.2256 m per N, E, D
  double gnss_down_extra_sd_m = 0.2;        // an additional independent N(0, 0.2^2) on D
  double gnss_speed_sd_mps = 0.5;           // on the truth horizontal speed
  double gnss_course_num_mps = 0.5;         // course noise SD = this / (noisy speed) rad
  int gnss_every = 20;                      // GNSS on IMU samples 0, 20, 40, ... (1 Hz)
  double acc_bias_half_mps2 = 0.5;          // vehicle-frame accelerometer bias, each axis uniform(-a, a)
  double gyro_bias_half_radps = 0.003;      // gyro bias, uniform(-a, a)
  double acc_white_mps2 = 10.0 * 9.8 * 80e-6;          // per-sample white noise SD (0.00784)
  double gyro_white_radps = 25.0 * 0.03 * kPi / 180.0;  // (0.01309)
};

struct PaperTrajectory {
  std::vector<ImuSample> imu_b;       // noise-free specific force and rate in the vehicle frame (time, f, omega)
  std::vector<TruthSample> truth;     // identical time stamps
  std::vector<Vec3> ned;              // truth position in the tangent frame at `origin` (exact, via ECEF)
  earth::Geodetic origin;             // init_lla: 59.4783 N, 18.2987 E, 38.531 m
};

/// Reads DIR/imu_vehicle.csv and DIR/truth.csv (../shared/data/paper-sim/trajectory). Throws InputError.
PaperTrajectory load_paper_trajectory(const std::string& dir);

/// The authors' mount: the three angles psi = (roll-like, pitch-like, yaw-like) of Main2.m (Psi_sb2s) define
/// C_s_b = Rz(yaw) Ry(pitch) Rx(roll) (maps vehicle into phone coordinates); the returned matrix is the code's
/// C_b_s = C_s_b^T (the meta.json key "C_s_b", see the JSON-key quirk in docs/conventions.md).
Mat3 paper_mount_from_angles(const Vec3& psi);

/// One realization of the paper's noise model on the trajectory, drawn from `seed`:
///  1. mount angles uniform in (-180, 180) x (-90, 90) x (-180, 180) deg, rotation as paper_mount_from_angles;
///  2. constant biases, vehicle frame, each axis uniform (+-0.5 m/s^2, +-0.003 rad/s);
///  3. per IMU sample, white noise added in the vehicle frame, then f_s = C_b_s^T (f_b + b + n) (same for omega);
///  4. GNSS at every 20th sample: NED position + N(0, sd^2) per axis (+ the extra down noise), converted to
///     lat/lon/h through ECEF at the origin; speed = truth horizontal speed + N(0, 0.5^2); course = truth
///     atan2(v_E, v_N) + N(0, (0.5 / noisy speed)^2), wrapped to [0, 2 pi).
/// Independent RNG sub-streams for the mount, the biases, the IMU noise and the GNSS noise.
Trial paper_realization(const PaperTrajectory& traj, std::uint64_t seed, const PaperNoiseModel& model = {});

/// A saved realization folder (imu.csv, gnss.csv, truth.csv, meta.json; reference_output.csv when present).
Trial load_saved_realization(const std::string& run_dir);
/// The run_* subfolders of `dir` that hold an imu.csv, sorted by name.
std::vector<std::string> find_realizations(const std::string& dir);

/// A simulator output as a trial.
Trial trial_from_simulation(const sim::SimOutput& s, std::uint64_t seed, std::string name);

/// The authors' filter output on a saved realization (reference_output.csv), radians.
struct ReferenceOutput {
  std::vector<double> time;
  std::vector<Vec3> veh_err;  // estimate - truth, ZYX Euler differences (roll, pitch, yaw)
  std::vector<Vec3> veh_sd;
  std::vector<Vec3> mis_err;  // ZYX angles of the small rotation between estimated and true mount
  std::vector<Vec3> mis_sd;   // sqrt(diag P) of the mount block (phone frame)
};
ReferenceOutput load_reference_output(const std::string& path);

// ------------------------------------------------------------------------------------------------------------
// Truth interpolation (references at any rate)

/// Truth at arbitrary times: position and velocity linear, attitude along the SO(3) geodesic between the
/// neighbouring samples. Exact (no interpolation) at the samples' own time stamps.
class TruthTrack {
 public:
  /// `truth` must be sorted by time and outlive the track. `max_gap_s`: no interpolation across larger gaps.
  explicit TruthTrack(const std::vector<TruthSample>& truth, double max_gap_s = 5.0);
  /// false outside [first, last] (+-1e-9 s) or inside a gap.
  bool at(double t, TruthSample& out) const;

 private:
  const std::vector<TruthSample>* truth_;
  double max_gap_;
  mutable std::size_t hint_ = 0;  // not shared between threads: one track per thread
};

// ------------------------------------------------------------------------------------------------------------
// Tables

/// A numeric table (the curves CSV).
struct CurveTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  /// Atomic CSV write (io::CsvWriter); NaN is an empty field.
  void write_csv(const std::string& path) const;
};

// ------------------------------------------------------------------------------------------------------------
// Monte Carlo (the paper's Fig. 4)

struct MonteCarloOptions {
  int threads = 0;           // 0: std::thread::hardware_concurrency()
  double settle_s = 60.0;    // "after settling": t - t0 >= settle_s (t0 = the trial's first IMU time)
  double grid_s = 0.05;      // epochs are scored on the grid t0 + k grid_s (the nearest epoch within grid/2)
  double converge_deg = 5.0;  // convergence: the mount rotation error stays below this for good
  double fail_deg = 5.0;      // failed run: final mount rotation error above this
  std::vector<double> report_at_s = {10.0, 30.0, 60.0};
  bool compare_reference = false;  // also score each trial's reference_output.csv (the authors' filter)
  // Score the whole-trip smoother (run_smoothed, docs/smoother.md) instead of the forward filter: every row then
  // carries the smoothed state and SDs, rows before initialization the backfilled ones (`montecarlo --smooth`).
  bool smooth = false;
  std::function<void(int done, int total)> progress;  // called under a lock, in completion order
};

struct MonteCarloResult {
  nlohmann::json summary;       // results JSON (layout in docs/results.md, "Outputs")
  CurveTable curves;            // ours, per grid time
  CurveTable reference_curves;  // the authors' filter (compare_reference), else empty
};

/// Runs the configured filter (must be the aligned filter) on trials 0..runs-1 of `source`.
/// Throws ConfigError for a standard-filter config, InputError from the source.
MonteCarloResult run_montecarlo(const TrialSource& source, int runs, const FilterConfig& cfg,
                                const MonteCarloOptions& opt = {});

// ------------------------------------------------------------------------------------------------------------
// GNSS outages (the paper's Fig. 5)

struct OutageWindow {
  double start = 0.0, end = 0.0;  // absolute times; fixes with start <= t <= end are withheld
};

struct OutageOptions {
  double window_s = 60.0;        // outage length
  double first_start_s = 240.0;  // first window starts this long after the trial's first IMU sample
  double step_s = 0.0;           // start-to-start spacing; 0: window_s (sequential, back to back)
  bool to_end = false;           // a single window from first_start_s to the end of the data (the paper's 68 s)
  double grid_s = 1.0;           // error sampled at tau = 0, grid, 2 grid, ... into the outage
  std::vector<double> report_at_s = {10.0, 20.0, 30.0, 50.0, 60.0};
  double truth_max_gap_s = 5.0;  // truth interpolation limit (real-drive references)
  int threads = 0;
  std::function<void(int done, int total)> progress;
};

/// The windows of one trial whose IMU spans [t_first, t_last]: start_k = t_first + first_start + k step, kept
/// while start_k + window <= t_last (to_end: one window [t_first + first_start, t_last], if it is not empty).
std::vector<OutageWindow> outage_windows(double t_first, double t_last, const OutageOptions& opt);

struct OutageResult {
  nlohmann::json summary;
  CurveTable curves;  // tau, RMS horizontal error of each filter over windows and trials, counts
};

/// For every trial and window: the aligned filter (cfg with filter = Aligned) and the standard filter (cfg with
/// filter = Standard) on identical inputs with the window's fixes withheld; horizontal error against the truth.
OutageResult run_outage(const TrialSource& source, int trials, const FilterConfig& cfg,
                        const OutageOptions& opt = {});

// ------------------------------------------------------------------------------------------------------------
// Helpers for the front ends (the CLI commands and `make paper`); no printing here.

/// Finds `rel` (e.g. "tools/plot_common.py", "configs/paper-sim.yaml") in the project tree: under
/// $PHONENAV_SOURCE_DIR when set, then in each ancestor of the running executable's folder, then in the current
/// folder and its ancestors. Returns the path, or "" when it is nowhere.
std::string find_project_path(const std::string& rel);

/// One line of a progress bar: "[########............]  37/100 runs  3.2 s".
std::string progress_line(int done, int total, double elapsed_s, const std::string& what = "runs");

/// The running process's command line (Linux /proc/self/cmdline), shell-quoted where needed; "" if unknown.
std::string process_command_line();

}  // namespace phonenav::studies
