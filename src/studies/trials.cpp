// Trials for the studies: the paper's realization generator (SOURCE.md noise model), the saved realizations and
// the authors' reference output, simulator outputs; truth interpolation; the curves table.
//
// The generator is the truth side of the studies: it uses only so3.hpp, earth.hpp and the simulator's RNG, never
// the filter's measurement models.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "phonenav/error.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::studies {

namespace fs = std::filesystem;
using sim::detail::Rng;
using sim::detail::substream_seed;

std::uint64_t run_seed(std::uint64_t base, int index) {
  // Stream 0x5EED... keeps the study seeds apart from the simulator's own sub-streams of the same base.
  return substream_seed(substream_seed(base, 0x5EED5EEDULL), static_cast<std::uint64_t>(index));
}

// ---- the paper's trajectory --------------------------------------------------------------------------------

PaperTrajectory load_paper_trajectory(const std::string& dir) {
  PaperTrajectory tr;
  const std::string imu_path = (fs::path(dir) / "imu_vehicle.csv").string();
  const std::string truth_path = (fs::path(dir) / "truth.csv").string();
  tr.imu_b = io::read_imu_csv(imu_path).samples;
  tr.truth = io::read_truth_csv(truth_path);
  if (tr.imu_b.size() != tr.truth.size())
    throw InputError(truth_path, 0, 0,
                     "has " + std::to_string(tr.truth.size()) + " rows but imu_vehicle.csv has " +
                         std::to_string(tr.imu_b.size()) + " (expected one truth row per IMU sample)");
  for (std::size_t k = 0; k < tr.truth.size(); ++k)
    if (std::abs(tr.truth[k].time - tr.imu_b[k].time) > 1e-9)
      throw InputError(truth_path, static_cast<std::int64_t>(k) + 2, 1,
                       "time differs from imu_vehicle.csv's row " + std::to_string(k + 2));
  // init_lla of simdata.mat (SOURCE.md): the origin of the authors' tangent frame.
  tr.origin = earth::Geodetic{deg2rad(59.4783), deg2rad(18.2987), 38.531};
  tr.ned.reserve(tr.truth.size());
  for (const TruthSample& t : tr.truth) tr.ned.push_back(earth::ned_exact(tr.origin, {t.lat, t.lon, t.alt}));
  return tr;
}

Mat3 paper_mount_from_angles(const Vec3& psi) {
  const Mat3 C_s_b = dcm_from_euler(psi.x(), psi.y(), psi.z());  // vehicle -> phone (Main2.m's C_b2s)
  return C_s_b.transpose();
}

namespace {
enum PaperStream : std::uint64_t { kMount = 1, kBias = 2, kImuNoise = 3, kGnssNoise = 4 };
}

Trial paper_realization(const PaperTrajectory& traj, std::uint64_t seed, const PaperNoiseModel& m) {
  Trial tr;
  tr.seed = seed;
  tr.name = "paper";
  tr.truth = traj.truth;
  tr.has_attitude = true;
  // 1. mount
  Rng rm(substream_seed(seed, kMount));
  const double a_roll = rm.uniform(-kPi, kPi);
  const double a_pitch = rm.uniform(-0.5 * kPi, 0.5 * kPi);
  const double a_yaw = rm.uniform(-kPi, kPi);
  tr.C_b_s = paper_mount_from_angles(Vec3(a_roll, a_pitch, a_yaw));
  tr.has_mount = true;
  const Mat3 C_s_b = tr.C_b_s.transpose();
  // 2. biases (vehicle frame)
  Rng rb(substream_seed(seed, kBias));
  for (int i = 0; i < 3; ++i) tr.acc_bias_b(i) = rb.uniform(-m.acc_bias_half_mps2, m.acc_bias_half_mps2);
  for (int i = 0; i < 3; ++i) tr.gyro_bias_b(i) = rb.uniform(-m.gyro_bias_half_radps, m.gyro_bias_half_radps);
  tr.acc_bias_s = C_s_b * tr.acc_bias_b;
  tr.gyro_bias_s = C_s_b * tr.gyro_bias_b;
  // 3. IMU: signal + bias + white noise in the vehicle frame, then into the phone frame.
  Rng rn(substream_seed(seed, kImuNoise));
  tr.imu.samples.resize(traj.imu_b.size());
  for (std::size_t k = 0; k < traj.imu_b.size(); ++k) {
    const ImuSample& u = traj.imu_b[k];
    Vec3 na, ng;
    for (int i = 0; i < 3; ++i) na(i) = m.acc_white_mps2 * rn.normal();
    for (int i = 0; i < 3; ++i) ng(i) = m.gyro_white_radps * rn.normal();
    ImuSample& s = tr.imu.samples[k];
    s.time = u.time;
    s.f_is_s = C_s_b * (u.f_is_s + tr.acc_bias_b + na);
    s.omega_is_s = C_s_b * (u.omega_is_s + tr.gyro_bias_b + ng);
  }
  // 4. GNSS at every n-th sample.
  Rng rg(substream_seed(seed, kGnssNoise));
  const Vec3 r0_e = earth::ecef_from_geodetic(traj.origin);
  const Mat3 Cet = earth::C_e_t(traj.origin.lat, traj.origin.lon);
  const int every = std::max(1, m.gnss_every);
  for (std::size_t k = 0; k < traj.truth.size(); k += static_cast<std::size_t>(every)) {
    const TruthSample& t = traj.truth[k];
    Vec3 ned = traj.ned[k];
    for (int i = 0; i < 3; ++i) ned(i) += m.gnss_pos_sd_m * rg.normal();
    ned(2) += m.gnss_down_extra_sd_m * rg.normal();
    const earth::Geodetic g = earth::geodetic_from_ecef(r0_e + Cet * ned);
    GnssFix f;
    f.time = t.time;
    f.lat = g.lat;
    f.lon = g.lon;
    f.alt = g.h;
    const double speed_true = std::hypot(t.v_tb_t.x(), t.v_tb_t.y());
    f.speed = speed_true + m.gnss_speed_sd_mps * rg.normal();
    double course = std::atan2(t.v_tb_t.y(), t.v_tb_t.x()) + m.gnss_course_num_mps / f.speed * rg.normal();
    course = std::fmod(course, 2.0 * kPi);
    if (course < 0.0) course += 2.0 * kPi;
    f.course = course;
    tr.gnss.fixes.push_back(f);
  }
  return tr;
}

// ---- saved realizations ------------------------------------------------------------------------------------

namespace {
Vec3 json_vec3(const nlohmann::json& j, const std::string& key, const std::string& file) {
  if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3)
    throw InputError(file, 0, 0, "key \"" + key + "\": expected an array of 3 numbers");
  return Vec3(j[key][0].get<double>(), j[key][1].get<double>(), j[key][2].get<double>());
}
}  // namespace

Trial load_saved_realization(const std::string& run_dir) {
  const fs::path d(run_dir);
  Trial tr;
  tr.name = d.filename().string();
  if (tr.name.empty()) tr.name = d.parent_path().filename().string();
  tr.imu = io::read_imu_csv((d / "imu.csv").string());
  tr.gnss = io::read_gnss_csv((d / "gnss.csv").string());
  tr.truth = io::read_truth_csv((d / "truth.csv").string());
  if (fs::exists(d / "speed.csv")) tr.speed = io::read_speed_csv((d / "speed.csv").string());
  const std::string meta_path = (d / "meta.json").string();
  if (fs::exists(meta_path)) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(io::read_text_file(meta_path));
    } catch (const nlohmann::json::exception& e) {
      throw InputError(meta_path, 0, 0, std::string("invalid JSON: ") + e.what());
    }
    if (!j.contains("C_s_b") || !j["C_s_b"].is_array() || j["C_s_b"].size() != 3)
      throw InputError(meta_path, 0, 0, "key \"C_s_b\": expected a 3x3 row-major array");
    // JSON-key quirk (docs/conventions.md): meta.json "C_s_b" is v_vehicle = M v_phone, the code's C_b_s.
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) tr.C_b_s(r, c) = j["C_s_b"][r][c].get<double>();
    tr.has_mount = true;
    if (j.contains("acc_bias_vehicle_frame_mps2")) tr.acc_bias_b = json_vec3(j, "acc_bias_vehicle_frame_mps2", meta_path);
    if (j.contains("gyro_bias_vehicle_frame_radps")) tr.gyro_bias_b = json_vec3(j, "gyro_bias_vehicle_frame_radps", meta_path);
    if (j.contains("acc_bias_phone_frame_mps2")) tr.acc_bias_s = json_vec3(j, "acc_bias_phone_frame_mps2", meta_path);
    if (j.contains("gyro_bias_phone_frame_radps")) tr.gyro_bias_s = json_vec3(j, "gyro_bias_phone_frame_radps", meta_path);
  }
  if (fs::exists(d / "reference_output.csv")) tr.reference_output = (d / "reference_output.csv").string();
  return tr;
}

std::vector<std::string> find_realizations(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir, 0, 0, "not a folder");
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory() && n.rfind("run_", 0) == 0 && fs::exists(e.path() / "imu.csv")) out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

ReferenceOutput load_reference_output(const std::string& path) {
  io::TableOptions o;
  o.required = {"time",      "veh_err_roll", "veh_err_pitch", "veh_err_yaw", "veh_sd_roll", "veh_sd_pitch",
                "veh_sd_yaw", "mis_err_1",   "mis_err_2",     "mis_err_3",   "mis_sd_1",    "mis_sd_2",
                "mis_sd_3"};
  const io::CsvTable t = io::read_csv_table(path, o);
  ReferenceOutput r;
  const std::size_t n = t.rows();
  r.time = t["time"];
  auto v3 = [&](const char* a, const char* b, const char* c, std::vector<Vec3>& out) {
    const auto &x = t[a], &y = t[b], &z = t[c];
    out.resize(n);
    for (std::size_t k = 0; k < n; ++k) out[k] = Vec3(x[k], y[k], z[k]) * kDeg;
  };
  v3("veh_err_roll", "veh_err_pitch", "veh_err_yaw", r.veh_err);
  v3("veh_sd_roll", "veh_sd_pitch", "veh_sd_yaw", r.veh_sd);
  v3("mis_err_1", "mis_err_2", "mis_err_3", r.mis_err);
  v3("mis_sd_1", "mis_sd_2", "mis_sd_3", r.mis_sd);
  return r;
}

Trial trial_from_simulation(const sim::SimOutput& s, std::uint64_t seed, std::string name) {
  Trial tr;
  tr.name = std::move(name);
  tr.seed = seed;
  tr.imu = s.imu;
  tr.gnss = s.gnss;
  tr.speed = s.speed;
  tr.truth = s.truth;
  tr.has_mount = true;
  tr.C_b_s = s.C_b_s;
  tr.acc_bias_s = s.acc_bias_s;
  tr.gyro_bias_s = s.gyro_bias_s;
  tr.acc_bias_b = s.C_b_s * s.acc_bias_s;
  tr.gyro_bias_b = s.C_b_s * s.gyro_bias_s;
  // The lever arm and the slip as simulated: a family's draw (scenario.json "sampled") or the scenario's own value.
  const nlohmann::json& sj = s.scenario_json;
  auto value = [&](const char* key) -> const nlohmann::json* {
    if (sj.contains("sampled") && sj["sampled"].contains(key)) return &sj["sampled"][key];
    if (sj.contains("parameters") && sj["parameters"].contains(key)) return &sj["parameters"][key];
    return nullptr;
  };
  if (const nlohmann::json* l = value("lever_arm_m"); l && l->is_array() && l->size() == 3)
    tr.lever_arm_b = Vec3((*l)[0].get<double>(), (*l)[1].get<double>(), (*l)[2].get<double>());
  if (const nlohmann::json* k = value("side_slip_deg_per_g"); k && k->is_number())
    tr.side_slip = k->get<double>() * kDeg / 9.80665;
  return tr;
}

// ---- truth interpolation -----------------------------------------------------------------------------------

TruthTrack::TruthTrack(const std::vector<TruthSample>& truth, double max_gap_s) : truth_(&truth), max_gap_(max_gap_s) {}

bool TruthTrack::at(double t, TruthSample& out) const {
  const auto& v = *truth_;
  if (v.empty()) return false;
  constexpr double eps = 1e-9;
  if (t < v.front().time - eps || t > v.back().time + eps) return false;
  // Find k with v[k].time <= t < v[k+1].time, starting from the hint (queries mostly move forward).
  std::size_t k = std::min(hint_, v.size() - 1);
  if (v[k].time > t + eps) k = 0;
  if (k + 8 < v.size() && v[k + 8].time <= t + eps) {
    auto it = std::upper_bound(v.begin(), v.end(), t + eps, [](double x, const TruthSample& s) { return x < s.time; });
    k = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - v.begin()) - 1));
  }
  while (k + 1 < v.size() && v[k + 1].time <= t + eps) ++k;
  hint_ = k;
  if (std::abs(v[k].time - t) <= eps || k + 1 >= v.size()) {
    if (std::abs(v[k].time - t) > eps) return false;
    out = v[k];
    return true;
  }
  const TruthSample &a = v[k], &b = v[k + 1];
  const double dt = b.time - a.time;
  if (!(dt > 0.0) || dt > max_gap_) return false;
  const double s = (t - a.time) / dt;
  out = a;
  out.time = t;
  out.lat = a.lat + s * (b.lat - a.lat);
  out.lon = a.lon + s * wrap_pi(b.lon - a.lon);
  out.alt = a.alt + s * (b.alt - a.alt);
  out.v_tb_t = a.v_tb_t + s * (b.v_tb_t - a.v_tb_t);
  out.phone_lat = a.phone_lat + s * (b.phone_lat - a.phone_lat);
  out.phone_lon = a.phone_lon + s * wrap_pi(b.phone_lon - a.phone_lon);
  out.phone_alt = a.phone_alt + s * (b.phone_alt - a.phone_alt);
  out.v_phone_t = a.v_phone_t + s * (b.v_phone_t - a.v_phone_t);
  if (std::isfinite(a.roll) && std::isfinite(b.roll) && std::isfinite(a.yaw) && std::isfinite(b.yaw)) {
    const Mat3 Ca = dcm_from_euler(a.roll, a.pitch, a.yaw), Cb = dcm_from_euler(b.roll, b.pitch, b.yaw);
    const Euler e = euler_from_dcm(Ca * Exp(s * Log(Ca.transpose() * Cb)));
    out.roll = e.roll;
    out.pitch = e.pitch;
    out.yaw = e.yaw;
  }
  auto lin = [s](double x, double y) { return x + s * (y - x); };
  out.acc_lon = lin(a.acc_lon, b.acc_lon);
  out.acc_lat = lin(a.acc_lat, b.acc_lat);
  out.acc_vert = lin(a.acc_vert, b.acc_vert);
  out.yaw_rate = lin(a.yaw_rate, b.yaw_rate);
  return true;
}

// ---- tables ------------------------------------------------------------------------------------------------

void CurveTable::write_csv(const std::string& path) const {
  io::CsvWriter w(path);
  w.write_header(columns);
  for (const auto& r : rows) w.row(std::span<const double>(r.data(), r.size()));
  w.commit();
}

}  // namespace phonenav::studies
