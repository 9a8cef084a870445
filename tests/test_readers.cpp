// Format readers on the hand-written sample logs in tests/data/readers/ and on files written by the tests
// (error cases). The real data sets are in test_readers_data.cpp, the throughput in test_readers_perf.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "phonenav/error.hpp"
#include "phonenav/io/formats.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phonenav;
using namespace phonenav::io;

namespace {

std::string sample(const std::string& name) {
  return (phonenav::test_support::source_dir() / "tests" / "data" / "readers" / name).string();
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// A file in a per-test temporary folder.
class TempFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("phonenav_readers_" + std::string(info->test_suite_name()) + "_" +
                                        info->name() + "_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }
  fs::path dir_;
};

bool has_warning(const ImportStats& st, const std::string& part) {
  for (const auto& w : st.warnings)
    if (w.find(part) != std::string::npos) return true;
  return false;
}

// Expects fn() to throw InputError at the given line (and column when col > 0); returns the message.
template <class F>
std::string expect_input_error(F fn, std::int64_t line, std::int64_t col = 0) {
  try {
    fn();
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    if (col > 0) {
      EXPECT_EQ(e.column(), col) << e.what();
    }
    return e.what();
  }
  ADD_FAILURE() << "no InputError thrown";
  return {};
}

// 1-based line number of the first line containing `needle`.
std::int64_t line_of(const std::string& text, const std::string& needle) {
  std::istringstream is(text);
  std::string l;
  std::int64_t n = 0;
  while (std::getline(is, l)) {
    ++n;
    if (l.find(needle) != std::string::npos) return n;
  }
  return -1;
}

constexpr double kKn = 1852.0 / 3600.0;

}  // namespace

// ------------------------------------------------------------------------------------------------ GnssLogger

TEST(GnssLogger, V3SampleImuMergeAndBiasSubtraction) {
  const ImportResult r = read_gnsslogger(sample("gnsslogger_v3.txt"));
  // 6 UncalAccel epochs (+1 duplicate time stamp); the first (1000.000 s) precedes the first gyro (1000.005 s).
  ASSERT_EQ(r.imu.samples.size(), 5u);
  EXPECT_EQ(r.stats.imu, 5u);
  EXPECT_EQ(r.stats.skipped_duplicate, 1u);
  for (std::size_t k = 0; k < r.imu.samples.size(); ++k) {
    const ImuSample& s = r.imu.samples[k];
    const double t = 1000.010 + 0.010 * static_cast<double>(k);
    EXPECT_NEAR(s.time, t, 1e-9);
    // calibrated = uncal - bias: (0.1, 0.2, 9.9) - (0.05, -0.05, 0.1); the duplicate (7, 7, 7) is not used
    EXPECT_NEAR(s.f_is_s.x(), 0.05, 1e-12);
    EXPECT_NEAR(s.f_is_s.y(), 0.25, 1e-12);
    EXPECT_NEAR(s.f_is_s.z(), 9.8, 1e-12);
    // gyro (linear in time, the out-of-order record at 1000.035 s sorted in) interpolated to the accel times
    EXPECT_NEAR(s.omega_is_s.x(), 0.01 + 0.1 * (t - 1000.0), 1e-9);
    EXPECT_NEAR(s.omega_is_s.y(), -0.02, 1e-9);
    EXPECT_NEAR(s.omega_is_s.z(), 0.03, 1e-9);
  }
  EXPECT_TRUE(has_warning(r.stats, "Accel records not used"));
  EXPECT_TRUE(has_warning(r.stats, "outside the gyro time span"));
}

TEST(GnssLogger, V3SampleFixesProvidersAndUnknownTypes) {
  const ImportResult r = read_gnsslogger(sample("gnsslogger_v3.txt"));
  ASSERT_EQ(r.gnss.fixes.size(), 2u);
  const GnssFix& a = r.gnss.fixes[0];
  EXPECT_NEAR(a.time, 1000.020, 1e-9);  // elapsedRealtimeNanos, not UnixTimeMillis
  EXPECT_NEAR(a.lat, deg2rad(37.422), 1e-12);
  EXPECT_NEAR(a.lon, deg2rad(-122.084), 1e-12);
  EXPECT_DOUBLE_EQ(a.alt, 10.5);
  EXPECT_DOUBLE_EQ(a.speed, 12.5);
  EXPECT_NEAR(a.course, kPi / 2, 1e-12);
  EXPECT_DOUBLE_EQ(a.h_acc, 3.9);
  EXPECT_DOUBLE_EQ(a.v_acc, 4.5);
  EXPECT_DOUBLE_EQ(a.speed_acc, 0.5);
  EXPECT_NEAR(a.course_acc, deg2rad(5.0), 1e-12);
  const GnssFix& b = r.gnss.fixes[1];
  EXPECT_NEAR(b.time, 1000.045, 1e-9);
  EXPECT_NEAR(b.course, deg2rad(359.5), 1e-12);
  EXPECT_TRUE(std::isnan(b.speed_acc));
  EXPECT_TRUE(std::isnan(b.course_acc));
  EXPECT_EQ(r.stats.skipped_filtered, 2u);  // FLP and NLP
  EXPECT_EQ(r.stats.skipped_unknown, 7u);
  for (const char* t : {"Raw", "Status", "UncalMag", "OrientationDeg", "Agc", "GnssAntennaInfo", "NMEA"})
    EXPECT_EQ(r.stats.unknown_types.count(t), 1u) << t;
  EXPECT_EQ(r.stats.records, 36u);
  EXPECT_EQ(r.stats.skipped_partial, 0u);

  GnssLoggerOptions o;
  o.provider = "fused";
  const ImportResult f = read_gnsslogger(sample("gnsslogger_v3.txt"), o);
  ASSERT_EQ(f.gnss.fixes.size(), 1u);
  EXPECT_DOUBLE_EQ(f.gnss.fixes[0].alt, 11.0);
  o.provider = "NLP";
  const ImportResult n = read_gnsslogger(sample("gnsslogger_v3.txt"), o);
  ASSERT_EQ(n.gnss.fixes.size(), 1u);
  EXPECT_TRUE(std::isnan(n.gnss.fixes[0].alt));
  EXPECT_TRUE(std::isnan(n.gnss.fixes[0].speed));
}

TEST(GnssLogger, V3SampleOptions) {
  GnssLoggerOptions o;
  o.prefer_uncalibrated = false;
  const ImportResult c = read_gnsslogger(sample("gnsslogger_v3.txt"), o);
  ASSERT_EQ(c.imu.samples.size(), 5u);
  EXPECT_EQ(c.imu.samples[0].f_is_s, Vec3(1.0, 2.0, 3.0));
  EXPECT_EQ(c.imu.samples[0].omega_is_s, Vec3(0.5, 0.6, 0.7));
  EXPECT_TRUE(has_warning(c.stats, "UncalAccel records not used"));

  o = {};
  o.subtract_bias = false;
  const ImportResult u = read_gnsslogger(sample("gnsslogger_v3.txt"), o);
  ASSERT_EQ(u.imu.samples.size(), 5u);
  EXPECT_NEAR(u.imu.samples[0].f_is_s.z(), 9.9, 1e-12);
  EXPECT_NEAR(u.imu.samples[0].omega_is_s.y(), -0.018, 1e-9);

  o = {};
  o.time_base = GnssLoggerTimeBase::UtcUnix;
  o.accuracy_scale = 0.5;
  const ImportResult t = read_gnsslogger(sample("gnsslogger_v3.txt"), o);
  ASSERT_EQ(t.imu.samples.size(), 5u);
  EXPECT_NEAR(t.imu.samples[0].time, 1663163000.0 + 1000.010, 1e-6);
  ASSERT_EQ(t.gnss.fixes.size(), 2u);
  EXPECT_NEAR(t.gnss.fixes[0].time, 1663163999.990, 1e-6);  // UnixTimeMillis of the fix
  EXPECT_DOUBLE_EQ(t.gnss.fixes[0].h_acc, 3.9 * 0.5);
}

TEST(GnssLogger, V2SampleOldHeadersReorderedColumnsCrlf) {
  const ImportResult r = read_gnsslogger(sample("gnsslogger_v2.txt"));
  // Accel (calibrated only; columns reordered + an extra column) at 50 Hz from 2000.00 s, gyro 10 ms later.
  ASSERT_EQ(r.imu.samples.size(), 7u);
  for (std::size_t k = 0; k < 7; ++k) {
    const double kk = static_cast<double>(k + 1);
    const ImuSample& s = r.imu.samples[k];
    EXPECT_NEAR(s.time, 2000.0 + 0.02 * kk, 1e-9);
    EXPECT_NEAR(s.f_is_s.x(), 0.1 * kk, 1e-12);
    EXPECT_NEAR(s.f_is_s.z(), 9.81, 1e-12);
    EXPECT_NEAR(s.omega_is_s.x(), 0.02 * kk - 0.01, 1e-9);
  }
  // Fix without elapsedRealtimeNanos: UnixTimeMillis - median(utcTimeMillis - elapsedRealtimeNanos).
  ASSERT_EQ(r.gnss.fixes.size(), 2u);
  EXPECT_NEAR(r.gnss.fixes[0].time, 2000.050, 1e-6);
  EXPECT_NEAR(r.gnss.fixes[1].time, 2000.130, 1e-6);
  EXPECT_DOUBLE_EQ(r.gnss.fixes[0].alt, -14.2);
  EXPECT_DOUBLE_EQ(r.gnss.fixes[0].h_acc, 5.9);
  EXPECT_TRUE(std::isnan(r.gnss.fixes[0].course));
  EXPECT_TRUE(std::isnan(r.gnss.fixes[0].v_acc));
  EXPECT_TRUE(has_warning(r.stats, "fixes timed by UnixTimeMillis"));
  EXPECT_EQ(r.stats.unknown_types.at("Nav"), 1u);
  EXPECT_EQ(r.stats.skipped_filtered, 2u);
}

TEST(GnssLogger, TruncatedLastLineIsPartial) {
  const ImportResult r = read_gnsslogger(sample("gnsslogger_v3_truncated.txt"));
  EXPECT_EQ(r.stats.skipped_partial, 1u);
  EXPECT_TRUE(has_warning(r.stats, "truncated last line"));
  EXPECT_EQ(r.imu.samples.size(), 5u);
  EXPECT_EQ(r.gnss.fixes.size(), 2u);
}

class GnssLoggerErrors : public TempFiles {};

TEST_F(GnssLoggerErrors, MalformedMiddleLineReportsLineAndColumn) {
  std::string text = slurp(sample("gnsslogger_v3.txt"));
  const std::string anchor = "UncalAccel,1663164000020,1000020000000,0.1,0.2,9.9,0.05,-0.05,0.1\n";
  const std::size_t at = text.find(anchor);
  ASSERT_NE(at, std::string::npos);
  const std::string bad = "UncalAccel,1663164000021,1000021000000,0.1,0.2x,9.9,0.05,-0.05,0.1\n";
  text.insert(at + anchor.size(), bad);
  const std::string p = write("bad.txt", text);
  const std::int64_t line = line_of(text, "0.2x");
  const std::string msg =
      expect_input_error([&] { read_gnsslogger(p); }, line, static_cast<std::int64_t>(bad.find("0.2x")) + 1);
  EXPECT_NE(msg.find(":" + std::to_string(line) + ":"), std::string::npos) << msg;
}

TEST_F(GnssLoggerErrors, ShortMiddleRecordAndMissingTimeAreErrors) {
  std::string text = slurp(sample("gnsslogger_v3.txt"));
  std::string t1 = text;
  t1.insert(t1.find("Fix,GPS"), "UncalGyro,1663164000020,1000020000000,0.1\n");
  expect_input_error([&] { read_gnsslogger(write("short.txt", t1)); }, line_of(t1, "UncalGyro,1663164000020,"));
  std::string t2 = text;
  t2.insert(t2.find("Fix,GPS"), "Fix,GPS,37.4,-122.0,1,1,1,1,,,,,1,0\n");
  expect_input_error([&] { read_gnsslogger(write("notime.txt", t2)); }, line_of(t2, "Fix,GPS,37.4,"));
  std::string t3 = text;
  t3.insert(t3.find("Fix,GPS"), "Fix,GPS,97.4,-122.0,1,1,1,1,1663164000000,,,,1,0\n");
  expect_input_error([&] { read_gnsslogger(write("range.txt", t3)); }, line_of(t3, "Fix,GPS,97.4,"));
}

TEST_F(GnssLoggerErrors, HeaderWithoutRequiredColumn) {
  const std::string text =
      "# UncalAccel,utcTimeMillis,elapsedRealtimeNanos,UncalAccelXMps2,UncalAccelZMps2\n"
      "UncalAccel,1,2,3,4\n";
  const std::string msg = expect_input_error([&] { read_gnsslogger(write("h.txt", text)); }, 1);
  EXPECT_NE(msg.find("UncalAccelYMps2"), std::string::npos) << msg;
}

TEST_F(GnssLoggerErrors, NoHeaderUsesDefaultLayoutAndMissingFileThrows) {
  const std::string text =
      "UncalAccel,1663164000000,1000000000000,0,0,9.8,0,0,0\n"
      "UncalGyro,1663164000000,1000000000000,0.1,0,0,0,0,0\n"
      "UncalAccel,1663164000010,1000010000000,0,0,9.8,0,0,0\n"
      "UncalGyro,1663164000020,1000020000000,0.3,0,0,0,0,0\n";
  const ImportResult r = read_gnsslogger(write("nohdr.txt", text));
  ASSERT_EQ(r.imu.samples.size(), 2u);
  EXPECT_NEAR(r.imu.samples[1].omega_is_s.x(), 0.2, 1e-12);
  EXPECT_TRUE(has_warning(r.stats, "assumed the GnssLogger v3 layout"));
  expect_input_error([&] { read_gnsslogger((dir_ / "does_not_exist.txt").string()); }, 0);
}

TEST_F(GnssLoggerErrors, GyroGapDropsAccelSamples) {
  const std::string text =
      "UncalAccel,0,1000000000000,0,0,9.8,0,0,0\n"
      "UncalGyro,0,999990000000,0.1,0,0,0,0,0\n"
      "UncalGyro,0,1000500000000,0.3,0,0,0,0,0\n";
  GnssLoggerOptions o;
  o.max_interp_gap_s = 0.1;
  const ImportResult r = read_gnsslogger(write("gap.txt", text), o);
  EXPECT_EQ(r.imu.samples.size(), 0u);
  EXPECT_TRUE(has_warning(r.stats, "gyro gaps"));
  o.max_interp_gap_s = 1.0;
  EXPECT_EQ(read_gnsslogger(write("gap.txt", text), o).imu.samples.size(), 1u);
}

// ------------------------------------------------------------------------------------------------ NMEA

TEST(Nmea, SampleMergesEpochsAcrossMidnight) {
  const ImportResult r = read_nmea(sample("sample.nmea"));
  const auto& fx = r.gnss.fixes;
  ASSERT_EQ(fx.size(), 5u);
  // Seconds since UTC midnight of the first epoch's date; the day rolls over at 00:00:00.
  EXPECT_DOUBLE_EQ(fx[0].time, 86398.0);
  EXPECT_DOUBLE_EQ(fx[1].time, 86399.0);
  EXPECT_DOUBLE_EQ(fx[2].time, 86400.0);
  EXPECT_DOUBLE_EQ(fx[3].time, 86401.0);
  EXPECT_DOUBLE_EQ(fx[4].time, 86403.0);  // 00:00:02 has no valid fix
  // Epoch 1: GGA position, ellipsoidal h = MSL + N, RMC speed/course, GST sigmas.
  EXPECT_NEAR(fx[0].lat, deg2rad(48.0 + 7.038 / 60.0), 1e-12);
  EXPECT_NEAR(fx[0].lon, deg2rad(11.0 + 31.0 / 60.0), 1e-12);
  EXPECT_NEAR(fx[0].alt, 545.4 + 46.9, 1e-9);
  EXPECT_NEAR(fx[0].speed, 22.4 * kKn, 1e-12);
  EXPECT_NEAR(fx[0].course, deg2rad(84.4), 1e-12);
  EXPECT_NEAR(fx[0].h_acc, std::sqrt(0.5 * (1.5 * 1.5 + 2.5 * 2.5)), 1e-12);
  EXPECT_DOUBLE_EQ(fx[0].v_acc, 3.0);
  // Epoch 2 (GGA before RMC).
  EXPECT_NEAR(fx[1].alt, 545.6 + 46.9, 1e-9);
  EXPECT_NEAR(fx[1].speed, 22.5 * kKn, 1e-12);
  EXPECT_TRUE(std::isnan(fx[1].h_acc));
  // Epoch 3: GN talker; RMC without speed, VTG fills in (km/h).
  EXPECT_NEAR(fx[2].speed, 41.9 / 3.6, 1e-12);
  EXPECT_NEAR(fx[2].course, deg2rad(85.0), 1e-12);
  // Epoch 4: its GGA has a bad checksum: RMC position (S/W hemispheres), no altitude.
  EXPECT_NEAR(fx[3].lat, -deg2rad(48.0 + 7.044 / 60.0), 1e-12);
  EXPECT_NEAR(fx[3].lon, -deg2rad(11.0 + 31.03 / 60.0), 1e-12);
  EXPECT_TRUE(std::isnan(fx[3].alt));
  // Epoch 6: BD talker GGA, old-style VTG (no unit letters).
  EXPECT_NEAR(fx[4].alt, 546.2 + 46.9, 1e-9);
  EXPECT_NEAR(fx[4].speed, 42.2 / 3.6, 1e-12);
  EXPECT_NEAR(fx[4].course, deg2rad(86.0), 1e-12);

  EXPECT_EQ(r.stats.skipped_checksum, 2u);
  EXPECT_EQ(r.stats.skipped_invalid, 2u);  // RMC 'V', GGA quality 0
  EXPECT_EQ(r.stats.records, 21u);
  EXPECT_EQ(r.stats.unknown_types.at("GPTXT"), 1u);
  EXPECT_EQ(r.stats.unknown_types.at("GPGSA"), 1u);
  EXPECT_EQ(r.stats.unknown_types.at("GPGSV"), 1u);
  EXPECT_EQ(r.stats.unknown_types.at("PUBX"), 1u);
  EXPECT_TRUE(has_warning(r.stats, "bad checksum"));
}

TEST(Nmea, TimeBasesAndHdop) {
  NmeaOptions o;
  o.time_base = NmeaTimeBase::UtcUnix;
  const ImportResult u = read_nmea(sample("sample.nmea"), o);
  ASSERT_EQ(u.gnss.fixes.size(), 5u);
  EXPECT_DOUBLE_EQ(u.gnss.fixes[0].time, 1735689598.0);  // 2024-12-31T23:59:58Z
  EXPECT_DOUBLE_EQ(u.gnss.fixes[2].time, 1735689600.0);  // 2025-01-01T00:00:00Z
  o.time_base = NmeaTimeBase::GpsSeconds;
  const ImportResult g = read_nmea(sample("sample.nmea"), o);
  EXPECT_DOUBLE_EQ(g.gnss.fixes[0].time, 1735689598.0 - 315964800.0 + 18.0);
  o = {};
  o.uere_m = 5.0;
  const ImportResult h = read_nmea(sample("sample.nmea"), o);
  EXPECT_NEAR(h.gnss.fixes[1].h_acc, 0.8 * 5.0, 1e-12);                              // HDOP * UERE
  EXPECT_NEAR(h.gnss.fixes[0].h_acc, std::sqrt(0.5 * (1.5 * 1.5 + 2.5 * 2.5)), 1e-12);  // GST wins
}

class NmeaErrors : public TempFiles {};

TEST_F(NmeaErrors, StrictChecksumAndMalformedSentences) {
  NmeaOptions o;
  o.strict = true;
  const std::string msg = expect_input_error([&] { read_nmea(sample("sample.nmea"), o); }, 11);
  EXPECT_NE(msg.find("checksum"), std::string::npos);

  // Malformed latitude in the middle (valid checksum): error with line and column.
  const std::string s1 = "$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*67\r\n";
  std::string body = "GPGGA,120001.00,48x7.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
  unsigned sum = 0;
  for (char c : body) sum ^= static_cast<unsigned char>(c);
  char hex[3];
  std::snprintf(hex, sizeof hex, "%02X", sum);
  const std::string s2 = "$" + body + "*" + hex + "\r\n";
  const std::string text = s1 + s2 + s1;
  expect_input_error([&] { read_nmea(write("bad.nmea", text)); }, 2, static_cast<std::int64_t>(s2.find("48x")) + 1);
  // Garbage line.
  expect_input_error([&] { read_nmea(write("junk.nmea", s1 + "hello\n" + s1)); }, 2);
}

TEST_F(NmeaErrors, TruncatedLastSentenceAndMissingDate) {
  const std::string good = slurp(sample("sample.nmea"));
  const ImportResult r = read_nmea(write("trunc.nmea", good + "$GPGGA,000004.00,4807.0"));
  EXPECT_EQ(r.stats.skipped_partial, 1u);
  EXPECT_EQ(r.gnss.fixes.size(), 5u);
  // GGA only: seconds of day work, Unix time needs a date.
  const std::string gga = "$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*67\n";
  const std::string p = write("gga.nmea", gga);
  ASSERT_EQ(read_nmea(p).gnss.fixes.size(), 1u);
  EXPECT_DOUBLE_EQ(read_nmea(p).gnss.fixes[0].time, 43200.0);
  NmeaOptions o;
  o.time_base = NmeaTimeBase::UtcUnix;
  expect_input_error([&] { read_nmea(p, o); }, 0);
  // Without a checksum: accepted by default, counted as bad with require_checksum.
  const std::string nock = "$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\n";
  EXPECT_EQ(read_nmea(write("nock.nmea", nock)).gnss.fixes.size(), 1u);
  o = {};
  o.require_checksum = true;
  const ImportResult rc = read_nmea(write("nock.nmea", nock), o);
  EXPECT_EQ(rc.gnss.fixes.size(), 0u);
  EXPECT_EQ(rc.stats.skipped_checksum, 1u);
}

// ------------------------------------------------------------------------------------------------ RTKLIB .pos

namespace {
constexpr double kWeekSec = 604800.0;
const double kT0 = 2374 * kWeekSec + 2 * 86400.0 + 19 * 3600.0 + 34 * 60.0 + 18.499;  // 2025/07/08 19:34:18.499 GPST
}  // namespace

TEST(RtklibPos, LlhWithVelocity) {
  const ImportResult r = read_rtklib_pos(sample("rtklib_llh_vel.pos"));
  const auto& fx = r.gnss.fixes;
  ASSERT_EQ(fx.size(), 6u);  // 7 lines, one duplicate epoch; sorted
  EXPECT_EQ(r.stats.skipped_duplicate, 1u);
  for (std::size_t k = 0; k < fx.size(); ++k) EXPECT_NEAR(fx[k].time, kT0 + 0.25 * static_cast<double>(k), 1e-6);
  EXPECT_NEAR(fx[0].lat, deg2rad(40.0966268), 1e-12);
  EXPECT_NEAR(fx[0].lon, deg2rad(-105.1474483), 1e-12);
  EXPECT_DOUBLE_EQ(fx[0].alt, 1601.474);
  EXPECT_NEAR(fx[0].h_acc, std::sqrt(0.5 * (0.01 * 0.01 + 0.02 * 0.02)), 1e-12);
  EXPECT_NEAR(fx[0].v_acc, 0.03, 1e-12);
  EXPECT_NEAR(fx[0].speed, 5.0, 1e-12);
  EXPECT_NEAR(fx[0].course, std::atan2(4.0, 3.0), 1e-12);
  EXPECT_NEAR(fx[0].speed_acc, std::sqrt(0.36 * 0.06 * 0.06 + 0.64 * 0.08 * 0.08), 1e-12);
  EXPECT_NEAR(fx[0].course_acc, std::sqrt(0.64 * 0.06 * 0.06 + 0.36 * 0.08 * 0.08) / 5.0, 1e-12);
  EXPECT_DOUBLE_EQ(fx[1].speed, 0.0);
  EXPECT_TRUE(std::isnan(fx[1].course));
  EXPECT_NEAR(fx[2].course, kPi, 1e-12);
  EXPECT_NEAR(fx[3].course, 1.5 * kPi, 1e-12);
  EXPECT_NEAR(fx[5].lat, deg2rad(40.0966278), 1e-12);  // the first of the duplicate epochs
  EXPECT_NEAR(fx[5].speed_acc, 0.04, 1e-12);
  EXPECT_NEAR(fx[5].course_acc, 0.05, 1e-12);
}

TEST(RtklibPos, QualityFilterTimeScalesDecimation) {
  RtklibPosOptions o;
  o.max_q = 2;
  const ImportResult q = read_rtklib_pos(sample("rtklib_llh_vel.pos"), o);
  EXPECT_EQ(q.gnss.fixes.size(), 5u);
  EXPECT_EQ(q.stats.skipped_filtered, 1u);
  o = {};
  o.time_scale = GpsTimeScale::GpstUnix;
  EXPECT_NEAR(read_rtklib_pos(sample("rtklib_llh_vel.pos"), o).gnss.fixes[0].time, kT0 + 315964800.0, 1e-6);
  o.time_scale = GpsTimeScale::UtcUnix;
  EXPECT_NEAR(read_rtklib_pos(sample("rtklib_llh_vel.pos"), o).gnss.fixes[0].time, kT0 + 315964800.0 - 18, 1e-6);
  o = {};
  o.decimate_hz = 1.0;
  const ImportResult d = read_rtklib_pos(sample("rtklib_llh_vel.pos"), o);
  ASSERT_EQ(d.gnss.fixes.size(), 1u);  // only 19:34:18.999 is within 0.1875 s of a whole second
  EXPECT_NEAR(d.gnss.fixes[0].time, kT0 + 0.5, 1e-6);
}

TEST(RtklibPos, Truth) {
  const std::vector<TruthSample> t = read_rtklib_pos_truth(sample("rtklib_llh_vel.pos"));
  ASSERT_EQ(t.size(), 6u);
  EXPECT_NEAR(t[0].v_tb_t.x(), 3.0, 1e-12);
  EXPECT_NEAR(t[0].v_tb_t.y(), 4.0, 1e-12);
  EXPECT_NEAR(t[0].v_tb_t.z(), -0.5, 1e-12);  // vu = +0.5 up -> v_d = -0.5
  EXPECT_TRUE(std::isnan(t[0].roll) && std::isnan(t[0].pitch) && std::isnan(t[0].yaw));
  const std::vector<TruthSample> n = read_rtklib_pos_truth(sample("rtklib_dms_tow.pos"));
  ASSERT_EQ(n.size(), 3u);
  EXPECT_TRUE(std::isnan(n[0].v_tb_t.x()));  // no velocity columns
}

TEST(RtklibPos, DmsAndWeekTow) {
  const ImportResult r = read_rtklib_pos(sample("rtklib_dms_tow.pos"));
  const auto& fx = r.gnss.fixes;
  ASSERT_EQ(fx.size(), 3u);
  EXPECT_NEAR(fx[0].time, 2374 * kWeekSec + 243261.844, 1e-6);
  EXPECT_NEAR(fx[0].lat, deg2rad(40.0966268), 1e-10);
  EXPECT_NEAR(fx[0].lon, deg2rad(-105.1474483), 1e-10);
  EXPECT_NEAR(fx[1].lat, deg2rad(-0.5), 1e-12);  // "-0 30 00.00000"
  EXPECT_NEAR(fx[1].lon, deg2rad(-0.25), 1e-12);
  EXPECT_TRUE(std::isnan(fx[0].speed));
  EXPECT_NEAR(fx[0].v_acc, 0.02, 1e-12);
}

// Longitudes as the other readers take them (detail::check_fix): [-180, 360) deg, wrapped to [-180, 180); outside
// that an error at the line (fuzz_rtklib_pos found -305 deg passing this reader's own, looser check).
class RtklibPosRange : public TempFiles {};
TEST_F(RtklibPosRange, LongitudeWrappedOrRejected) {
  std::string text = slurp(sample("rtklib_dms_tow.pos"));
  const std::string west = "-105 08 50.81388";
  ASSERT_NE(text.find(west), std::string::npos);
  std::string east = text;
  east.replace(east.find(west), west.size(), " 254 51 09.18612");  // 360 - 105.1474483 deg
  const ImportResult r = read_rtklib_pos(write("east.pos", east));
  ASSERT_EQ(r.gnss.fixes.size(), 3u);
  EXPECT_NEAR(r.gnss.fixes[0].lon, deg2rad(-105.1474483), 1e-10);
  std::string bad = text;
  bad.replace(bad.find(west), west.size(), "-305 08 50.81388");
  const std::string path = write("bad.pos", bad);
  const std::string msg = expect_input_error([&] { read_rtklib_pos(path); }, 4);
  EXPECT_NE(msg.find("outside [-180, 360)"), std::string::npos) << msg;
}

TEST(RtklibPos, EcefUtcLabelled) {
  const ImportResult r = read_rtklib_pos(sample("rtklib_xyz_utc.pos"));
  ASSERT_EQ(r.gnss.fixes.size(), 1u);
  const GnssFix& f = r.gnss.fixes[0];
  EXPECT_NEAR(f.time, 2374 * kWeekSec + 2 * 86400.0 + 19 * 3600.0 + 34 * 60.0 + 18.0, 1e-6);  // UTC + 18 s
  EXPECT_NEAR(f.lat, deg2rad(40.0966268), 1e-9);
  EXPECT_NEAR(f.lon, deg2rad(-105.1474483), 1e-9);
  EXPECT_NEAR(f.alt, 1601.474, 1e-3);
  EXPECT_NEAR(f.speed, 5.0, 1e-4);
  EXPECT_NEAR(f.course, std::atan2(4.0, 3.0), 1e-4);
  EXPECT_NEAR(f.h_acc, 0.02, 1e-9);
  const auto t = read_rtklib_pos_truth(sample("rtklib_xyz_utc.pos"));
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR(t[0].v_tb_t.z(), -0.5, 1e-4);
}

class RtklibErrors : public TempFiles {};

TEST_F(RtklibErrors, MalformedTruncatedUnsupported) {
  std::string text = slurp(sample("rtklib_llh_vel.pos"));
  const std::string good = text;
  const std::size_t p = text.find("1601.4760");
  text.replace(p, 9, "1601.4z60");
  const std::int64_t line = line_of(text, "1601.4z60");
  std::string l;
  {
    std::istringstream is(text);
    for (std::int64_t i = 0; i < line; ++i) std::getline(is, l);
  }
  expect_input_error([&] { read_rtklib_pos(write("bad.pos", text)); }, line,
                     static_cast<std::int64_t>(l.find("1601.4z60")) + 1);
  // A cut-off last line is skipped.
  const ImportResult r = read_rtklib_pos(write("trunc.pos", good + "2025/07/08 19:34:20.249   40.0966"));
  EXPECT_EQ(r.stats.skipped_partial, 1u);
  EXPECT_EQ(r.gnss.fixes.size(), 6u);
  // Short line in the middle.
  const auto good_lines = static_cast<std::int64_t>(std::count(good.begin(), good.end(), '\n'));
  expect_input_error([&] { read_rtklib_pos(write("short.pos", good + "2025/07/08 19:34:20.249 40.0\n" + good)); },
                     good_lines + 1);
  // ENU baseline files are not supported.
  expect_input_error(
      [&] {
        read_rtklib_pos(write("enu.pos", "%  GPST   e-baseline(m) n-baseline(m) u-baseline(m) Q ns\n"));
      },
      1);
  // No header: the default llh layout with a warning.
  const std::string body = good.substr(good.find("\n2025/07/08") + 1);
  const ImportResult nh = read_rtklib_pos(write("nohdr.pos", body));
  EXPECT_EQ(nh.gnss.fixes.size(), 6u);
  EXPECT_NEAR(nh.gnss.fixes[0].speed, 5.0, 1e-12);
  EXPECT_TRUE(has_warning(nh.stats, "assumed RTKLIB's default"));
}

// ------------------------------------------------------------------------------------------------ generic CSV

TEST(GenericCsv, SemicolonDecimalCommaGAndDegNegated) {
  GenericCsvOptions o;
  o.decimal_comma = true;
  o.time_column = "timestamp_ms";
  o.time_unit = "ms";
  o.acc_unit = "g";
  o.gyro_unit = "deg_s";
  o.negate_specific_force = true;  // CoreMotion userAcceleration + gravity: (0, 0, -1) g lying flat
  const ImportResult r = read_generic_csv(sample("generic_imu_semicolon.csv"), "", o);
  ASSERT_EQ(r.imu.samples.size(), 5u);
  EXPECT_NEAR(r.imu.samples[1].time, 1.010, 1e-12);
  EXPECT_NEAR(r.imu.samples[0].f_is_s.z(), 9.80665, 1e-12);  // +g along up, as phonenav
  EXPECT_NEAR(r.imu.samples[0].f_is_s.y(), -0.0980665, 1e-12);
  EXPECT_NEAR(r.imu.samples[0].omega_is_s.x(), deg2rad(1.5), 1e-12);
  EXPECT_NEAR(r.imu.samples[0].omega_is_s.z(), deg2rad(-90.0), 1e-12);
  EXPECT_TRUE(r.gnss.fixes.empty());
}

TEST(GenericCsv, TabGnssUnitsSortingAndOptionalColumns) {
  GenericCsvOptions o;
  o.time_column = "time_ms";
  o.time_unit = "ms";
  o.lat_column = "latitude";
  o.lon_column = "longitude";
  o.alt_column = "height";
  o.speed_column = "speed_kmh";
  o.speed_unit = "kmh";
  o.course_column = "course_deg";
  o.h_acc_column = "hacc";
  o.v_acc_column = "vacc";  // absent: NaN with a warning
  const ImportResult r = read_generic_csv("", sample("generic_gnss.tsv"), o);
  const auto& fx = r.gnss.fixes;
  ASSERT_EQ(fx.size(), 3u);
  EXPECT_DOUBLE_EQ(fx[0].time, 1.0);
  EXPECT_DOUBLE_EQ(fx[1].time, 1.5);
  EXPECT_DOUBLE_EQ(fx[2].time, 2.0);
  EXPECT_NEAR(fx[0].lat, deg2rad(48.1173), 1e-12);
  EXPECT_NEAR(fx[0].speed, 10.0, 1e-12);
  EXPECT_NEAR(fx[0].course, kPi / 2, 1e-12);
  EXPECT_NEAR(fx[1].course, deg2rad(10.0), 1e-12);  // 370 deg wrapped
  EXPECT_TRUE(std::isnan(fx[2].speed));
  EXPECT_DOUBLE_EQ(fx[0].h_acc, 3.5);
  EXPECT_TRUE(std::isnan(fx[0].v_acc));
  EXPECT_TRUE(has_warning(r.stats, "'vacc' not found"));
}

class GenericErrors : public TempFiles {};

TEST_F(GenericErrors, IndexColumnsWhitespaceErrors) {
  GenericCsvOptions o;
  o.has_header = false;
  o.time_column = "0";
  o.acc_columns = {"1", "2", "3"};
  o.gyro_columns = {"4", "5", "6"};
  o.gyro_signs = {1.0, -1.0, 1.0};
  const std::string p = write("ws.txt", "0.00  0 0 9.8  0.1 0.2 0.3\n0.01\t0 0 9.8 0.1 0.2 0.3\n");
  const ImportResult r = read_generic_csv(p, "", o);
  ASSERT_EQ(r.imu.samples.size(), 2u);
  EXPECT_DOUBLE_EQ(r.imu.samples[1].omega_is_s.y(), -0.2);
  // Bad number in the middle.
  const std::string bad = write("bad.csv", "time,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n1,0,0,nine,0,0,0\n2,0,0,9.8,0,0,0\n");
  expect_input_error([&] { read_generic_csv(bad, "", GenericCsvOptions{}); }, 3, 7);
  // Missing column.
  const std::string miss = write("miss.csv", "time,ax,ay,az,gx,gy\n0,0,0,9.8,0,0\n");
  expect_input_error([&] { read_generic_csv(miss, "", GenericCsvOptions{}); }, 1);
  // Truncated last line.
  const ImportResult t =
      read_generic_csv(write("t.csv", "time,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n1,0,0,9.8,0"), "", GenericCsvOptions{});
  EXPECT_EQ(t.imu.samples.size(), 1u);
  EXPECT_EQ(t.stats.skipped_partial, 1u);
  // Bad unit.
  GenericCsvOptions u;
  u.acc_unit = "furlongs";
  EXPECT_THROW(read_generic_csv(bad, "", u), ConfigError);
}

// ------------------------------------------------------------------------------------------------ degrade / decimate

namespace {
GnssSeries straight_line(double rate_hz, double duration_s, double speed) {
  GnssSeries s;
  const double lat0 = deg2rad(45.0);
  for (int k = 0; k <= static_cast<int>(duration_s * rate_hz); ++k) {
    GnssFix f;
    f.time = 100.0 + k / rate_hz;
    f.lat = lat0 + speed * (f.time - 100.0) / 6367000.0;
    f.lon = deg2rad(7.0);
    f.alt = 300.0;
    f.speed = speed;
    f.course = 0.0;
    s.fixes.push_back(f);
  }
  return s;
}
}  // namespace

TEST(Degrade, DecimationDeterminismAndWhiteNoiseLevel) {
  const GnssSeries ref = straight_line(10.0, 3600.0, 15.0);
  DegradeOptions o;
  o.pos_gm_sd_m = 0.0;
  o.alt_gm_sd_m = 0.0;
  o.pos_white_sd_m = 1.0;
  o.alt_white_sd_m = 2.0;
  o.vel_sd_mps = 0.2;
  const GnssSeries a = degrade_gnss(ref, o, 42);
  const GnssSeries b = degrade_gnss(ref, o, 42);
  const GnssSeries c = degrade_gnss(ref, o, 43);
  ASSERT_EQ(a.fixes.size(), 3601u);  // 1 Hz
  for (std::size_t k = 0; k < a.fixes.size(); ++k) {
    EXPECT_DOUBLE_EQ(a.fixes[k].lat, b.fixes[k].lat);
    EXPECT_NEAR(a.fixes[k].time, 100.0 + static_cast<double>(k), 1e-9);
  }
  EXPECT_NE(a.fixes[10].lat, c.fixes[10].lat);
  double sn = 0, sd = 0, ss = 0;
  for (std::size_t k = 0; k < a.fixes.size(); ++k) {
    const GnssFix& f = a.fixes[k];
    const GnssFix& r = ref.fixes[10 * k];
    const double dn = (f.lat - r.lat) * 6367000.0;
    sn += dn * dn;
    sd += (f.alt - r.alt) * (f.alt - r.alt);
    ss += (f.speed - 15.0) * (f.speed - 15.0);
  }
  const double n = static_cast<double>(a.fixes.size());
  EXPECT_NEAR(std::sqrt(sn / n), 1.0, 0.05);
  EXPECT_NEAR(std::sqrt(sd / n), 2.0, 0.1);
  EXPECT_NEAR(std::sqrt(ss / n), 0.2, 0.01);
  EXPECT_NEAR(a.fixes[0].h_acc, 1.0, 1e-12);
  EXPECT_NEAR(a.fixes[0].speed_acc, 0.2, 1e-12);
  EXPECT_NEAR(a.fixes[0].course_acc, 0.2 / a.fixes[0].speed, 1e-12);
}

TEST(Degrade, GaussMarkovCorrelationAndSlowCourse) {
  const GnssSeries ref = straight_line(1.0, 20000.0, 0.1);
  DegradeOptions o;
  o.rate_hz = 0.0;
  o.pos_white_sd_m = 0.0;
  o.alt_white_sd_m = 0.0;
  o.pos_gm_sd_m = 3.0;
  o.gm_tau_s = 20.0;
  o.vel_sd_mps = 0.01;
  const GnssSeries a = degrade_gnss(ref, o, 7);
  ASSERT_EQ(a.fixes.size(), ref.fixes.size());
  std::vector<double> e(a.fixes.size());
  for (std::size_t k = 0; k < e.size(); ++k) e[k] = (a.fixes[k].lat - ref.fixes[k].lat) * 6367000.0;
  double s0 = 0, s1 = 0;
  for (std::size_t k = 0; k + 1 < e.size(); ++k) {
    s0 += e[k] * e[k];
    s1 += e[k] * e[k + 1];
  }
  EXPECT_NEAR(std::sqrt(s0 / static_cast<double>(e.size())), 3.0, 0.3);
  EXPECT_NEAR(s1 / s0, std::exp(-1.0 / 20.0), 0.02);
  EXPECT_NEAR(a.fixes[0].h_acc, 3.0, 1e-12);
  // 0.1 m/s < course_min_speed_mps: no course.
  EXPECT_TRUE(std::isnan(a.fixes[5].course));
  DegradeOptions bad;
  bad.pos_white_sd_m = -1.0;
  EXPECT_THROW(degrade_gnss(ref, bad, 1), ConfigError);
}

TEST(Decimate, GridNearestWithinToleranceOfInputSpacing) {
  std::vector<GnssFix> in;
  for (double t : {10.249, 10.499, 10.749, 10.999, 11.249, 11.499, 11.749, 11.999, 13.001}) {
    GnssFix f;
    f.time = t;
    in.push_back(f);
  }
  const auto out = decimate_fixes(in, 1.0);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_DOUBLE_EQ(out[0].time, 10.999);
  EXPECT_DOUBLE_EQ(out[1].time, 11.999);
  EXPECT_DOUBLE_EQ(out[2].time, 13.001);
  EXPECT_EQ(decimate_fixes(in, 0.0).size(), in.size());
}

// ------------------------------------------------------------------------------------------------ robustness

class ReadersFuzz : public TempFiles {};

// Randomly damaged sample files (bytes replaced, inserted, lines cut, file truncated): every reader either succeeds
// or throws InputError, never crashes or throws anything else.
TEST_F(ReadersFuzz, DamagedInputsThrowInputErrorOrSucceed) {
  const std::vector<std::string> names = {"gnsslogger_v3.txt", "gnsslogger_v2.txt", "sample.nmea",
                                          "rtklib_llh_vel.pos", "rtklib_dms_tow.pos", "rtklib_xyz_utc.pos",
                                          "generic_gnss.tsv"};
  std::uint64_t state = 12345;
  auto rnd = [&](std::uint64_t n) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return (state >> 33) % n;
  };
  const std::string junk = ",,;*$#%\n\r\t -+.eE0123456789/:abcNSEW";
  std::size_t ok = 0, errors = 0;
  for (const auto& name : names) {
    const std::string orig = slurp(sample(name));
    for (int it = 0; it < 150; ++it) {
      std::string s = orig;
      const int edits = 1 + static_cast<int>(rnd(4));
      for (int e = 0; e < edits && !s.empty(); ++e) {
        const std::size_t pos = rnd(s.size());
        switch (rnd(4)) {
          case 0: s[pos] = junk[rnd(junk.size())]; break;
          case 1: s.insert(pos, 1, junk[rnd(junk.size())]); break;
          case 2: s.erase(pos, 1 + rnd(20)); break;
          default: s.resize(pos); break;
        }
      }
      const std::string p = write("fuzz_" + name, s);
      try {
        if (name.rfind("gnsslogger", 0) == 0) {
          read_gnsslogger(p);
        } else if (name == "sample.nmea") {
          read_nmea(p);
        } else if (name.rfind("rtklib", 0) == 0) {
          read_rtklib_pos(p);
          read_rtklib_pos_truth(p);
        } else {
          GenericCsvOptions o;
          o.time_column = "time_ms";
          o.lat_column = "latitude";
          o.lon_column = "longitude";
          read_generic_csv("", p, o);
        }
        ++ok;
      } catch (const InputError& e) {
        ++errors;
        EXPECT_GE(e.line(), 0);
      }
    }
  }
  EXPECT_GT(ok, 0u);
  EXPECT_GT(errors, 0u);
}
