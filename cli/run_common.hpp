// Shared by the CLI commands that read a trip.
#pragma once

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "phonenav/types.hpp"

namespace phonenav::cli {

struct TripInput {
  ImuSeries imu;
  GnssSeries gnss;
  std::vector<std::string> warnings;
};

/// format: "" or "csv" (imu.csv + gnss.csv), "gnsslogger" (imu = the log), "comma2k19" / "rtklibexplorer"
/// (imu = the dataset folder), "nmea" / "rtklib-pos" (gnss file in that format, imu.csv beside it).
/// Checks that the IMU and GNSS time ranges overlap (InputError showing both ranges).
TripInput load_trip(const std::string& format, const std::string& imu, const std::string& gnss);
/// The --format names load_trip accepts, for help texts and errors.
inline constexpr const char* kTripFormats = "csv, gnsslogger, comma2k19, rtklibexplorer, nmea, rtklib-pos";

/// A short human summary of a summary.json on `os`.
void print_run_summary(std::ostream& os, const nlohmann::json& j);

}  // namespace phonenav::cli
