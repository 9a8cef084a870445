// Shared helpers for the tests: where ../shared/data is, numerical differentiation.
#pragma once

#include <gtest/gtest.h>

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

inline std::filesystem::path cli_path() { return PHONENAV_CLI_PATH; }
inline std::filesystem::path source_dir() { return PHONENAV_SOURCE_DIR; }

}  // namespace phonenav::test_support
