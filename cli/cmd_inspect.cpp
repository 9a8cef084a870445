// phonenav inspect FILE_OR_DIR: what a recording is (its format, as io::detect_trip_format sees it), what it holds
// (sensors, rates, duration, gaps, GNSS rate and accuracies) and the command that runs it.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "phonenav/error.hpp"
#include "phonenav/io/trip_formats.hpp"
#include "run_common.hpp"

namespace phonenav::cli {
namespace {

struct InspectArgs {
  std::string path, gnss;
  FormatCliOptions input;
};

double median_of(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

template <class T, class F>
std::vector<double> diffs(const std::vector<T>& v, F time) {
  std::vector<double> d;
  for (std::size_t i = 1; i < v.size(); ++i) d.push_back(time(v[i]) - time(v[i - 1]));
  return d;
}

std::string quoted(const std::string& s) {
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || std::string("/._-+:=,").find(c) != std::string::npos))
      return "'" + s + "'";
  return s;
}

int inspect_cmd(const InspectArgs& a) {
  std::string format = a.input.format;
  const bool detected = format.empty();
  if (detected) format = io::detect_trip_format(a.path);
  if (format.empty()) {
    std::cerr << "phonenav inspect: " << a.path << ": not a recording phonenav recognises.\n"
              << "  Known formats (--format): " << io::trip_format_names() << "\n";
    for (const auto& f : io::trip_formats()) std::cerr << "    " << f.name << ": " << f.input << "\n";
    std::cerr << "  Any other delimited file: phonenav inspect FILE --format generic --columns time=..,acc_x=..,...\n";
    return kInput;
  }
  const auto [imu_path, gnss_default] = io::trip_paths(format, a.path);
  const std::string gnss_path = a.gnss.empty() ? gnss_default : a.gnss;
  io::ImportResult r = io::read_trip(format, imu_path, gnss_path, a.input.resolve());
  const auto& imu = r.imu.samples;
  const auto& fixes = r.gnss.fixes;
  char buf[512];
  std::cout << a.path << ": format " << format << (detected ? " (detected)" : "") << "\n";
  if (const auto* info = io::find_trip_format(format)) std::cout << "  input: " << info->input << "\n";
  if (imu.empty()) {
    std::cout << "  IMU: none\n";
  } else {
    const std::vector<double> dt = diffs(imu, [](const ImuSample& s) { return s.time; });
    const double med = median_of(dt);
    const double span = imu.back().time - imu.front().time;
    std::size_t gaps = 0;
    double longest = 0.0, longest_at = imu.front().time;
    for (std::size_t i = 0; i < dt.size(); ++i) {
      if (dt[i] > std::max(0.1, 5.0 * med)) ++gaps;
      if (dt[i] > longest) {
        longest = dt[i];
        longest_at = imu[i].time;
      }
    }
    double acc_norm = 0.0;
    for (const auto& s : imu) acc_norm += s.f_is_s.norm();
    acc_norm /= static_cast<double>(imu.size());
    std::snprintf(buf, sizeof buf,
                  "  IMU: %zu samples (accelerometer + gyro), %.1f Hz median (%.4f s), from t=%.3f to %.3f s "
                  "(%.1f s = %.1f min)\n",
                  imu.size(), med > 0 ? 1.0 / med : NAN, med, imu.front().time, imu.back().time, span, span / 60.0);
    std::cout << buf;
    std::snprintf(buf, sizeof buf, "  IMU gaps over max(0.1 s, 5 x median): %zu; longest step %.3f s at t=%.3f s\n",
                  gaps, longest, longest_at);
    std::cout << buf;
    std::snprintf(buf, sizeof buf, "  mean |specific force| %.3f m/s^2 (about 9.8 expected)\n", acc_norm);
    std::cout << buf;
  }
  if (fixes.empty()) {
    std::cout << "  GNSS: none\n";
  } else {
    const std::vector<double> dt = diffs(fixes, [](const GnssFix& f) { return f.time; });
    const double med = median_of(dt);
    std::size_t pos = 0, spd = 0, crs = 0;
    std::vector<double> hacc, sacc;
    double longest = 0.0;
    for (const auto& f : fixes) {
      pos += f.has_position();
      spd += f.has_speed();
      crs += f.has_course();
      if (std::isfinite(f.h_acc)) hacc.push_back(f.h_acc);
      if (std::isfinite(f.speed_acc)) sacc.push_back(f.speed_acc);
    }
    for (double d : dt) longest = std::max(longest, d);
    char rate[96] = "rate unknown (one fix)";
    if (med > 0)
      std::snprintf(rate, sizeof rate, "%.2f Hz median (%.3f s; longest gap %.1f s)", 1.0 / med, med, longest);
    std::snprintf(buf, sizeof buf,
                  "  GNSS: %zu fixes, %s, from t=%.3f to %.3f s; with position %zu, speed %zu, course %zu\n",
                  fixes.size(), rate, fixes.front().time, fixes.back().time, pos, spd, crs);
    std::cout << buf;
    if (!hacc.empty()) {
      std::sort(hacc.begin(), hacc.end());
      std::snprintf(buf, sizeof buf, "  GNSS h_acc: median %.2f m, 90 %% %.2f m (%zu fixes with it)\n",
                    hacc[hacc.size() / 2], hacc[std::min(hacc.size() - 1, hacc.size() * 9 / 10)], hacc.size());
      std::cout << buf;
    } else {
      std::cout << "  GNSS h_acc: none given (the filter's default sigma applies)\n";
    }
    if (!sacc.empty()) {
      std::snprintf(buf, sizeof buf, "  GNSS speed_acc: median %.2f m/s\n", median_of(sacc));
      std::cout << buf;
    }
    if (!imu.empty() && (fixes.back().time < imu.front().time || fixes.front().time > imu.back().time))
      std::cout << "  WARNING: the GNSS and IMU time ranges do not overlap\n";
  }
  for (const auto& w : r.stats.warnings) std::cout << "  note: " << w << "\n";
  std::string cmd = "phonenav run --format " + format + " --imu " + quoted(imu_path);
  if (!gnss_path.empty()) cmd += " --gnss " + quoted(gnss_path);
  if (!a.input.columns.empty()) cmd += " --columns " + quoted(a.input.columns);
  cmd += " -o nav.csv --summary summary.json";
  std::cout << "  run it: " << cmd << "\n";
  // A GSDC phone folder with its ground truth can be scored too.
  std::error_code ec;
  if (format == "gsdc" && std::filesystem::is_regular_file(std::filesystem::path(a.path) / "ground_truth.csv", ec))
    std::cout << "  score it against ground_truth.csv: phonenav outage --format gsdc --imu " << quoted(a.path)
              << " -o out/outage (or phonenav fieldstudy --gsdc FOLDER)\n";
  return kOk;
}

Registrar reg_inspect("inspect", [](CLI::App& app, int* rc) {
  static InspectArgs args;
  auto* a = &args;
  CLI::App* s = app.add_subcommand(
      "inspect", "Say what a recording is: its format, sensors, rates, duration, gaps, GNSS, and the command to run it");
  s->add_option("path", a->path, "the file or folder (a trip folder, a Sensor Logger export, a GnssLogger log, ...)")
      ->required();
  s->add_option("--gnss", a->gnss, "the GNSS file, for the formats that take two files");
  a->input.add_to(s);
  s->callback([a, rc] { *rc = inspect_cmd(*a); });
});

}  // namespace
}  // namespace phonenav::cli
