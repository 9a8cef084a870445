// Shared helpers for the tests: where ../shared/data is, how much work the slow tests do.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace phonenav::test_support {

/// Root of the shared data (PHONENAV_DATA overrides the build-time default).
inline std::filesystem::path shared_data() {
  if (const char* e = std::getenv("PHONENAV_DATA")) return e;
  return PHONENAV_DEFAULT_DATA;
}

/// Skips the current test, saying why, when a shared data path is missing.
#define PHONENAV_REQUIRE_DATA(rel)                                                              \
  do {                                                                                         \
    if (!std::filesystem::exists(::phonenav::test_support::shared_data() / (rel)))                  \
      GTEST_SKIP() << "shared data not found: " << (::phonenav::test_support::shared_data() / (rel)) \
                   << " (set PHONENAV_DATA to the folder holding ../shared/data)";             \
  } while (0)

/// Seed of the random rotations of the equivariance tests (studies::equivariance_rotations(8, this): the 24
/// right-angle rotations and 8 random ones), shared by test_field_equivariance and test_vehicle_dynamics.
inline constexpr unsigned long long kEquivarianceRotationSeed = 20260708;
inline constexpr int kEquivarianceRandomRotations = 8;

/// PHONENAV_TEST_SCALE, in (0, 1] (default 1, also for anything unparsable): the share of their Monte Carlo work
/// (seeds, drives, drive length) the slow tests do. Test preset `sanitize-full` (CMakePresets.json, CI) sets 0.2,
/// so that the whole suite runs under ASan + UBSan within CI's budget: every test still runs every code path, on
/// fewer or shorter drives, and an assertion on a statistic is relaxed only where the smaller sample makes it
/// necessary (each such place says so). The release suite runs at 1.
inline double test_scale() {
  static const double s = [] {
    const char* e = std::getenv("PHONENAV_TEST_SCALE");
    if (!e) return 1.0;
    char* end = nullptr;
    const double v = std::strtod(e, &end);
    return end != e && v > 0.0 && v <= 1.0 ? v : 1.0;
  }();
  return s;
}
/// True when the slow tests run reduced (PHONENAV_TEST_SCALE < 1).
inline bool test_reduced() { return test_scale() < 1.0; }
/// n (seeds, drives) times the scale, rounded, but at least lo (and at most n).
inline int scaled(int n, int lo) {
  return std::clamp(static_cast<int>(std::lround(n * test_scale())), std::min(lo, n), n);
}

/// A duration (s) times the scale, but at least lo (and at most s).
inline double scaled_s(double s, double lo) { return std::clamp(s * test_scale(), std::min(lo, s), s); }

/// True in a build with AddressSanitizer (GCC defines __SANITIZE_ADDRESS__, clang has the feature test).
#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAsan = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAsan = true;
#else
inline constexpr bool kAsan = false;
#endif
#else
inline constexpr bool kAsan = false;
#endif

inline std::filesystem::path cli_path() { return PHONENAV_CLI_PATH; }
inline std::filesystem::path source_dir() { return PHONENAV_SOURCE_DIR; }

}  // namespace phonenav::test_support
