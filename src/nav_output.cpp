#include "phonenav/nav_output.hpp"

#include <cmath>
#include <cstdio>

#include "phonenav/events.hpp"
#include "phonenav/json_number.hpp"

namespace phonenav {

const std::vector<std::string>& nav_columns() {
  static const std::vector<std::string> c = {
      "time", "lat", "lon", "alt", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw", "mount_roll", "mount_pitch",
      "mount_yaw",
      // standard deviations
      "pos_n_sd", "pos_e_sd", "pos_d_sd", "vel_n_sd", "vel_e_sd", "vel_d_sd", "roll_sd", "pitch_sd", "yaw_sd",
      "mount_roll_sd", "mount_pitch_sd", "mount_yaw_sd",
      // phone attitude and biases
      "phone_roll", "phone_pitch", "phone_yaw", "phone_roll_sd", "phone_pitch_sd", "phone_yaw_sd", "acc_bias_x",
      "acc_bias_y", "acc_bias_z", "gyro_bias_x_deg_s", "gyro_bias_y_deg_s", "gyro_bias_z_deg_s", "hypothesis",
      "hypothesis_weight",
      // vehicle-frame dynamics (docs/vehicle_dynamics.md): written once initialized (aligned filter), trusted only
      // where dyn_valid = 1 (status nav, no IMU gap)
      "acc_lon", "acc_lat", "acc_vert", "yaw_rate", "grade", "bank", "acc_lon_sd", "acc_lat_sd", "acc_vert_sd",
      "yaw_rate_sd", "grade_sd", "bank_sd", "dyn_valid"};
  return c;
}

void nav_row(const NavEpoch& e, double* o) {
  const std::size_t n = nav_columns().size();
  for (std::size_t i = 0; i < n; ++i) o[i] = kNaN;
  o[0] = e.time;
  o[51] = 0.0;  // dyn_valid
  if (e.status == NavStatus::Uninitialized) return;
  const Nominal& x = e.x;
  o[1] = rad2deg(x.nav.lat);
  o[2] = rad2deg(x.nav.lon);
  o[3] = x.nav.h;
  for (int i = 0; i < 3; ++i) o[4 + i] = x.nav.v_ts_t(i);
  o[7] = rad2deg(e.vehicle.roll);
  o[8] = rad2deg(e.vehicle.pitch);
  o[9] = rad2deg(e.vehicle.yaw);
  o[10] = rad2deg(e.mount.roll);
  o[11] = rad2deg(e.mount.pitch);
  o[12] = rad2deg(e.mount.yaw);
  for (int i = 0; i < 3; ++i) {
    o[13 + i] = e.pos_sd(i);
    o[16 + i] = e.vel_sd(i);
    o[19 + i] = rad2deg(e.vehicle_sd(i));
    o[22 + i] = rad2deg(e.mount_sd(i));
    o[28 + i] = rad2deg(e.phone_sd(i));
    o[31 + i] = x.b_a(i);
    o[34 + i] = rad2deg(x.b_g(i));
  }
  o[25] = rad2deg(e.phone.roll);
  o[26] = rad2deg(e.phone.pitch);
  o[27] = rad2deg(e.phone.yaw);
  o[37] = e.hypothesis;
  o[38] = e.hypothesis_weight;
  const VehicleDynamics& d = e.dyn;
  o[51] = dynamics_trusted(e) ? 1.0 : 0.0;
  if (!d.valid) return;
  o[39] = d.acc_lon;
  o[40] = d.acc_lat;
  o[41] = d.acc_vert;
  o[42] = rad2deg(d.yaw_rate);
  o[43] = rad2deg(d.grade);
  o[44] = rad2deg(d.bank);
  o[45] = d.acc_lon_sd;
  o[46] = d.acc_lat_sd;
  o[47] = d.acc_vert_sd;
  o[48] = rad2deg(d.yaw_rate_sd);
  o[49] = rad2deg(d.grade_sd);
  o[50] = rad2deg(d.bank_sd);
}


NavCsvWriter::NavCsvWriter(const std::string& path) : w_(path), buf_(nav_columns().size()) {
  std::vector<std::string> h = nav_columns();
  h.push_back("status");
  w_.write_header(h);
}

void NavCsvWriter::write(const NavEpoch& e) {
  nav_row(e, buf_.data());
  for (double v : buf_) w_.cell(v);
  std::string st = status_name(e.status);
  if (e.imu_gap) st += "|imu_gap";
  w_.cell(std::string_view(st));
  w_.end_row();
}

void NavCsvWriter::commit() { w_.commit(); }

namespace {
nlohmann::json deg3(const Vec3& v) { return {json_number(rad2deg(v(0))), json_number(rad2deg(v(1))), json_number(rad2deg(v(2)))}; }
}  // namespace

nlohmann::json smoother_json(const SmoothStats& st) {
  const bool adj = st.form == SmootherForm::Adjoint;
  return {{"method", adj ? "adjoint" : "rts"},
          {"rts_epochs", st.rts_epochs},
          {"forward_passes", st.forward_passes},
          {"hypothesis", st.hypothesis},
          {"records", st.records},
          {"records_folded", st.folded},
          {"rows", st.rows},
          {"record_mb", st.record_bytes / 1048576.0},
          {"spilled_mb", st.spilled_bytes / 1048576.0},
          {"peak_memory_mb", st.peak_memory_bytes / 1048576.0},
          {"bank_pass_s", st.bank_pass_s},
          {"forward_s", st.forward_s},
          {"backward_s", st.backward_s},
          {"cpu_s", {{"bank_pass", st.bank_pass_cpu_s}, {"forward", st.forward_cpu_s}, {"backward", st.backward_cpu_s}}},
          {"note", std::string(adj ? "adjoint (modified Bryson-Frazier) backward pass, RTS over the rts_epochs (the "
                                     "converging start and any epoch whose covariance was edited); "
                                   : "RTS backward pass; ") +
                       "rows are smoothed over the whole trip (SDs too); mount, bank and counters are the forward "
                       "filter's"}};
}

nlohmann::json summary_json(const NavSummary& s, const NavEpoch& last, const FilterConfig& cfg) {
  using nlohmann::json;
  json j;
  j["filter"] = cfg.filter == FilterKind::Aligned ? "aligned" : "standard";
  j["initialized"] = s.initialized;
  j["init_time"] = json_number(s.init_time);
  j["level_from_quiet_window"] = s.level_from_quiet_window;
  j["init_from_positions"] = s.init_from_positions;
  if (s.initialized && cfg.filter == FilterKind::Aligned) {
    json m;
    m["mount_deg"] = {{"roll", json_number(rad2deg(last.mount.roll))}, {"pitch", json_number(rad2deg(last.mount.pitch))},
                      {"yaw", json_number(rad2deg(last.mount.yaw))}};
    m["mount_sd_deg"] = {{"roll", json_number(rad2deg(last.mount_sd(0)))}, {"pitch", json_number(rad2deg(last.mount_sd(1)))},
                         {"yaw", json_number(rad2deg(last.mount_sd(2)))}};
    json C = json::array();
    for (int r = 0; r < 3; ++r) C.push_back({last.x.C_b_s(r, 0), last.x.C_b_s(r, 1), last.x.C_b_s(r, 2)});
    m["C_s_b"] = C;
    m["C_s_b_note"] = "row-major; v_vehicle = C_s_b * v_phone (the paper-sim meta.json key convention; C_b_s in code)";
    m["converged_time"] = json_number(s.mount_converged_time);
    m["converged_sd_threshold_deg"] = rad2deg(cfg.mount_converged_sd);
    j["mount"] = m;
  }
  json b;
  b["ran"] = s.bank.ran;
  b["size"] = s.bank.size;
  b["settled"] = s.bank.settled;
  b["winner"] = s.bank.winner;
  b["winner_initial_phone_yaw_deg"] = json_number(rad2deg(s.bank.winner_initial_yaw));
  b["winner_weight"] = json_number(s.bank.winner_weight);
  b["start_time"] = json_number(s.bank.start_time);
  b["end_time"] = json_number(s.bank.end_time);
  b["final_weights"] = s.bank.final_weights;
  j["bank"] = b;
  json c;
  for (int i = 0; i < static_cast<int>(Model::kCount); ++i) {
    if (static_cast<Model>(i) == Model::VehicleSpeed && s.speed_samples == 0) continue;  // no speed input
    const ModelCounter& m = s.counters[i];
    c[model_name(static_cast<Model>(i))] = {{"updates", m.updates},
                                            {"rejected", m.rejected},
                                            {"longest_rejected_run", m.longest_rejected_run},
                                            {"reaccepted", m.reaccepted},
                                            {"mean_nis", m.updates ? json_number(m.nis_sum / m.updates) : json(nullptr)}};
  }
  j["updates"] = c;
  j["imu"] = {{"samples", s.imu_samples}, {"nonincreasing_ignored", s.imu_nonincreasing}, {"gaps_bridged", s.imu_gaps},
              {"first_time", json_number(s.first_imu_time)}, {"last_time", json_number(s.last_imu_time)}};
  j["gnss"] = {{"fixes", s.gnss_fixes}, {"late_dropped", s.gnss_late_dropped}, {"held_speed_course", s.gnss_held_speed_course}, {"before_init", s.gnss_before_init},
               {"first_time", json_number(s.first_gnss_time)}, {"last_time", json_number(s.last_gnss_time)},
               {"time_offset_s", json_number(s.time_offset)},
               {"time_offset_sd_s", json_number(s.time_offset_sd)},
               {"time_offset_estimated", s.time_offset_estimated},
               {"time_offset_estimate_s", json_number(s.time_offset_estimate)},
               {"time_offset_pairs", s.time_offset_pairs},
               {"time_offset_joint", s.time_offset_joint},
               {"time_offset_lookahead_s", json_number(s.time_offset_seed)},
               {"time_offset_lookahead_sd_s", json_number(s.time_offset_seed_sd)}};
  if (s.speed_samples > 0)
    j["speed_aid"] = {{"samples", s.speed_samples},         {"dropped", s.speed_dropped},
                      {"enabled", cfg.speed_enabled},         {"scale_estimate", json_number(s.speed_scale)},
                      {"scale_sd", json_number(s.speed_scale_sd)},    {"scale_fixes", s.speed_scale_fixes}};
  j["lever_arm_m"] = {s.lever_arm_b.x(), s.lever_arm_b.y(), s.lever_arm_b.z()};
  j["lever_arm_sd_m"] = {json_number(s.lever_arm_x_sd), 0.0, json_number(s.lever_arm_z_sd)};
  j["side_slip_deg_per_g"] = s.side_slip * 9.80665 / kDeg;
  j["side_slip_sd_deg_per_g"] = s.side_slip_sd * 9.80665 / kDeg;
  // The course fit's (time_offset.hpp): mount-free, from the GNSS course and the gyro alone; reported, not used.
  j["lever_arm_from_course"] = {{"x_m", json_number(s.course_lever_arm_x)},
                                {"x_sd_m", json_number(s.course_lever_arm_x_sd)},
                                {"side_slip_deg_per_g", json_number(s.course_side_slip * 9.80665 / kDeg)},
                                {"side_slip_sd_deg_per_g", json_number(s.course_side_slip_sd * 9.80665 / kDeg)}};
  if (s.initialized) {
    j["final"] = {{"time", last.time},
                  {"status", status_name(last.status)},
                  {"vehicle_deg", deg3(last.vehicle.vec())},
                  {"vehicle_sd_deg", deg3(last.vehicle_sd)},
                  {"acc_bias_mps2", {last.x.b_a(0), last.x.b_a(1), last.x.b_a(2)}},
                  {"gyro_bias_deg_s", deg3(last.x.b_g)}};
    // A trip that ends while the phone is handled (or its new mount still awaits re-estimation) has no valid
    // vehicle attitude or mount at its end: the filter's numbers there are the pre-event mount applied to a
    // phone that has moved, so they are not reported.
    if (last.status == NavStatus::Handling) {
      j["final"]["vehicle_deg"] = nullptr;
      j["final"]["vehicle_sd_deg"] = nullptr;
      j["final"]["valid"] = false;
      const double t0 = s.handling.empty() ? kNaN : s.handling.back().t_onset;
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "the trip ended inside a handling event (from t=%.2f s): the phone moved relative to the car, "
                    "the vehicle attitude and mount at the end are not known",
                    t0);
      j["final"]["note"] = buf;
    } else {
      j["final"]["valid"] = true;
    }
  }
  json hd = json::array();
  for (const HandlingRecord& r : s.handling)
    hd.push_back({{"t_onset", json_number(r.t_onset)},
                  {"t_start", json_number(r.t_start)},
                  {"t_quiet", json_number(r.t_quiet)},
                  {"t_reinit", json_number(r.t_reinit)},
                  {"trigger", r.trigger},
                  {"reinit", r.reinit},
                  {"mount_kept", r.mount_kept},
                  {"mount_change_deg", json_number(rad2deg(r.mount_change))},
                  {"relative_rotation_deg", json_number(rad2deg(r.relative_rotation))}});
  j["handling"] = {{"events", s.handling_events}, {"list", hd},
                   {"note", "the phone handled mid-drive: estimated to begin at t_onset (nav.csv rows from it on "
                            "are handling), detected at t_start, at rest again at t_quiet, mount re-estimated at "
                            "t_reinit (docs/handling.md); list holds the first 1000"}};
  j["stationary_epochs"] = s.stationary_epochs;
  // Failure flags: a trip must not fail silently.
  json problems = json::array();
  if (s.gnss_fixes == 0) problems.push_back("no GNSS fixes");
  if (!s.initialized) problems.push_back("never initialized (needs a non-rotating IMU window and a fix with speed >= init.min_speed_mps and a course, or two position fixes showing that speed: init.position_baseline_s)");
  // A diverged filter must not pass as a result: a non-finite state or covariance at the end fails the trip.
  if (s.initialized && !(std::isfinite(last.x.nav.lat) && std::isfinite(last.x.nav.lon) && std::isfinite(last.x.nav.h) &&
                         last.x.nav.v_ts_t.allFinite() && last.x.nav.C_t_s.allFinite() && last.pos_sd.allFinite() &&
                         last.vel_sd.allFinite()))
    problems.push_back("the filter diverged (non-finite state or covariance at the end of the trip)");
  if (s.initialized && s.bank.ran && !s.bank.settled) problems.push_back("yaw-hypothesis bank did not settle (ended at bank.max_time_s)");
  j["problems"] = problems;
  j["ok"] = problems.empty();
  // A trip can run to the end and still be wrong (a wrong bank winner: positions tens of metres off, most fixes
  // gated out and the rest re-accepted by force). Normal drives reject almost none (simulated: 0 of ~580;
  // rtklibexplorer with its 1 cm RTK accuracies as read: 10 %), so a majority rejected is flagged.
  json warnings = json::array();
  // Every GNSS update kind counts: a wrong attitude (e.g. a sign-flipped accelerometer) shows first in the course
  // (seen: 107 of 122 courses rejected, positions kept by the re-acceptance).
  long rejected = 0, seen = 0, reaccepted = 0;
  bool one_kind = false;  // a majority of one kind rejected
  std::string detail;
  for (const auto& [m, name] : {std::pair{Model::Position, "positions"}, std::pair{Model::Speed, "speeds"},
                                std::pair{Model::Course, "courses"}}) {
    const ModelCounter& mc = s.counters[static_cast<int>(m)];
    const long n = mc.updates + mc.rejected;
    if (n == 0) continue;
    rejected += mc.rejected;
    seen += n;
    reaccepted += mc.reaccepted;
    one_kind = one_kind || (n >= kInconsistentMinFixes && mc.rejected > kInconsistentRejectedShare * n);
    detail += std::string(detail.empty() ? "" : ", ") + name + " " + std::to_string(mc.rejected) + " of " +
              std::to_string(n);
  }
  if (s.initialized && (one_kind || (seen >= kInconsistentMinFixes && rejected > kInconsistentRejectedShare * seen)))
    warnings.push_back("GNSS updates inconsistent with the filter: " + std::to_string(rejected) + " of " +
                       std::to_string(seen) + " rejected by the gate (" + detail + "; " + std::to_string(reaccepted) +
                       " positions re-accepted); the alignment (bank winner), the IMU's signs or the fixes' "
                       "accuracies may be wrong");
  j["warnings"] = warnings;
  return j;
}

void add_input_check(nlohmann::json& j, const RunResult& r) {
  if (!j.contains("warnings") || !j["warnings"].is_array()) j["warnings"] = nlohmann::json::array();
  for (const auto& w : r.warnings) j["warnings"].push_back(w);
  for (const auto& p : r.problems) j["problems"].push_back("input: " + p);
  j["ok"] = j["problems"].empty();
  j["imu"]["longest_gap_s"] = r.input.imu_longest_gap_s;
  j["imu"]["longest_gap_start"] = json_number(r.input.imu_longest_gap_start);
  j["imu"]["implausible_dropped"] = r.input.imu_implausible_dropped;
  j["imu"]["acc_norm_mean_mps2"] = json_number(r.input.acc_norm_mean);
  j["imu"]["gyro_norm_rms_rad_s"] = json_number(r.input.gyro_norm_rms);
  j["gnss"]["longest_gap_s"] = r.input.gnss_longest_gap_s;
  j["gnss"]["longest_gap_start"] = json_number(r.input.gnss_longest_gap_start);
}

}  // namespace phonenav
