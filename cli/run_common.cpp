#include "run_common.hpp"

#include <cmath>
#include <cstdio>

#include "phonenav/error.hpp"
#include "phonenav/input_check.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/io/formats.hpp"

namespace phonenav::cli {

namespace {
/// A GNSS source that yields no fix at all is unusable input (exit 3), not a trip that failed: say why, with the
/// importer's own findings (records skipped as invalid, other providers, bad checksums...).
void require_fixes(const io::ImportResult& r, const std::string& file) {
  if (!r.gnss.fixes.empty()) return;
  std::string msg = "no usable GNSS fixes in the file (" + std::to_string(r.stats.records) + " records read)";
  for (std::size_t i = 0; i < r.stats.warnings.size() && i < 3; ++i) msg += "; " + r.stats.warnings[i];
  throw InputError(file, 0, 0, msg);
}

void check_overlap(const TripInput& t, const std::string& imu, const std::string& gnss) {
  if (t.imu.samples.empty()) throw InputError(imu, 0, 0, "no IMU samples");
  require_time_overlap(t.imu.samples.front().time, t.imu.samples.back().time, t.gnss, imu, gnss);
}
}  // namespace

TripInput load_trip(const std::string& format, const std::string& imu, const std::string& gnss) {
  TripInput t;
  auto take = [&](io::ImportResult&& r) {
    if (!r.imu.samples.empty()) require_fixes(r, imu);
    t.imu = std::move(r.imu);
    if (!r.gnss.fixes.empty()) t.gnss = std::move(r.gnss);
    for (auto& w : r.stats.warnings) t.warnings.push_back(w);
  };
  if (format.empty() || format == "csv") {
    t.imu = io::read_imu_csv(imu);
    if (!gnss.empty()) t.gnss = io::read_gnss_csv(gnss);
  } else if (format == "gnsslogger") {
    take(io::read_gnsslogger(imu));
  } else if (format == "comma2k19") {
    take(io::read_comma2k19(imu));
  } else if (format == "rtklibexplorer") {
    take(io::read_rtklibexplorer(imu));
  } else if (format == "nmea") {
    t.imu = io::read_imu_csv(imu);
    io::ImportResult r = io::read_nmea(gnss);
    require_fixes(r, gnss);
    t.gnss = std::move(r.gnss);
    for (auto& w : r.stats.warnings) t.warnings.push_back(w);
  } else if (format == "rtklib-pos") {
    t.imu = io::read_imu_csv(imu);
    io::ImportResult r = io::read_rtklib_pos(gnss);
    require_fixes(r, gnss);
    t.gnss = std::move(r.gnss);
    for (auto& w : r.stats.warnings) t.warnings.push_back(w);
  } else {
    throw ConfigError("unknown --format '" + format + "' (" + kTripFormats + ")");
  }
  check_overlap(t, imu, gnss);
  return t;
}

void print_run_summary(std::ostream& os, const nlohmann::json& j) {
  char buf[256];
  os << "phonenav: filter " << j.value("filter", "?") << ", initialized " << (j.value("initialized", false) ? "yes" : "no");
  if (j.contains("init_time") && j["init_time"].is_number()) {
    std::snprintf(buf, sizeof buf, " at t=%.2f s", j["init_time"].get<double>());
    os << buf;
  }
  os << "\n";
  if (j.contains("mount")) {
    const auto& m = j["mount"];
    auto g = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : NAN; };
    std::snprintf(buf, sizeof buf, "  mount (roll, pitch, yaw) = (%.2f, %.2f, %.2f) deg, SD (%.2f, %.2f, %.2f) deg\n",
                  g(m["mount_deg"]["roll"]), g(m["mount_deg"]["pitch"]), g(m["mount_deg"]["yaw"]),
                  g(m["mount_sd_deg"]["roll"]), g(m["mount_sd_deg"]["pitch"]), g(m["mount_sd_deg"]["yaw"]));
    os << buf;
  }
  const auto& b = j["bank"];
  if (b.value("ran", false)) {
    auto g = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : NAN; };
    std::snprintf(buf, sizeof buf, "  yaw bank: hypothesis %d (initial phone yaw %.0f deg) won with weight %.4f at t=%.1f s%s\n",
                  b.value("winner", -1), g(b["winner_initial_phone_yaw_deg"]), g(b["winner_weight"]), g(b["end_time"]),
                  b.value("settled", false) ? "" : " (NOT settled: ended at max time)");
    os << buf;
  }
  if (j.contains("processing")) {
    const auto& p = j["processing"];
    std::snprintf(buf, sizeof buf, "  processing: read %.3f s, filter+write %.3f s, %.0fx real time\n",
                  p.value("read_s", 0.0), p.value("filter_and_write_s", 0.0), p.value("realtime_factor", 0.0));
    os << buf;
  }
  for (const auto& p : j["problems"]) os << "  PROBLEM: " << p.get<std::string>() << "\n";
}

}  // namespace phonenav::cli
