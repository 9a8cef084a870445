// The YAML configuration: documented defaults, engineering units, strict keys.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "phonenav/config.hpp"
#include "phonenav/error.hpp"
#include "test_util.hpp"

using namespace phonenav;

TEST(Config, DefaultYamlEqualsDefaults) {
  const FilterConfig c = load_config_yaml((phonenav::test_support::source_dir() / "configs/default.yaml").string());
  EXPECT_EQ(config_to_yaml(c), config_to_yaml(default_config()));
}

// The file is the printout itself (`phonenav run --print-config > configs/default.yaml`), so a new section or key
// cannot be missing from it (loading alone would fill a missing one with its default).
TEST(Config, DefaultYamlIsThePrintedDefaults) {
  std::ifstream f(phonenav::test_support::source_dir() / "configs/default.yaml", std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str(), config_to_yaml(default_config()));
}

// The speed aiding section: its switch and keys in engineering units, its bounds.
TEST(Config, SpeedAidSection) {
  const FilterConfig c = config_from_yaml_string(
      "speed_aid:\n  enabled: false\n  sd_mps: 0.2\n  scale_sd: 0.02\n  rate_hz: 2\n  time_offset_s: 0.1\n");
  EXPECT_FALSE(c.speed_enabled);
  EXPECT_EQ(c.speed_sd, 0.2);
  EXPECT_EQ(c.speed_scale_sd, 0.02);
  EXPECT_EQ(c.speed_rate_hz, 2.0);
  EXPECT_EQ(c.speed_time_offset, 0.1);
  EXPECT_TRUE(default_config().speed_enabled);
  EXPECT_THROW(config_from_yaml_string("speed_aid:\n  rate_hz: 0\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("speed_aid:\n  gate_prob: 1\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("speed_aid:\n  enabled: maybe\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("speed_aid:\n  sd: 1\n"), ConfigError);
}

TEST(Config, PrintedConfigRoundTrips) {
  FilterConfig c = default_config();
  c.acc_vrw = 0.123;
  c.bank_size = 12;
  c.filter = FilterKind::Standard;
  c.imu_zoh = true;
  const FilterConfig d = config_from_yaml_string(config_to_yaml(c));
  EXPECT_EQ(config_to_yaml(d), config_to_yaml(c));
  EXPECT_EQ(d.bank_size, 12);
  EXPECT_NEAR(d.acc_vrw, 0.123, 1e-9);
}

TEST(Config, EngineeringUnitsConverted) {
  const FilterConfig c = config_from_yaml_string("imu:\n  gyro_arw_deg_sqrt_h: 60\n  gyro_bias_sd_deg_s: 1\n");
  EXPECT_NEAR(c.gyro_arw, kDeg, 1e-15);  // 60 deg/sqrt(h) = 1 deg/sqrt(s)
  EXPECT_NEAR(c.gyro_bias_sd0, kDeg, 1e-15);
}

TEST(Config, UnknownKeysAndBadValuesNamed) {
  try {
    config_from_yaml_string("imu:\n  acc_vrw: 1\n", "cfg.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("imu.acc_vrw"), std::string::npos) << e.what();
  }
  EXPECT_THROW(config_from_yaml_string("nosuch:\n  a: 1\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("gnss:\n  pos_sd_h_m: abc\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("gnss:\n  pos_sd_h_m: -1\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("bank:\n  hypotheses: 2.5\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("filter: fancy\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("imu: [1, 2\n"), ConfigError);  // YAML syntax error, with line:column
  EXPECT_THROW(load_config_yaml("/nonexistent/x.yaml"), ConfigError);
}

// The GNSS time offset and the lever arm: signed values, the offset within its bounds, clear errors otherwise.
TEST(Config, TimeOffsetAndLeverArmKeys) {
  const FilterConfig c = config_from_yaml_string(
      "gnss:\n  time_offset_s: -0.4\n  time_offset_min_s: -0.5\n  time_offset_max_s: 2\n  estimate_time_offset: false\n"
      "pseudo:\n  lever_arm_x_m: 1.5\n  lever_arm_y_m: -0.3\n  estimate_lever_arm: false\n");
  EXPECT_DOUBLE_EQ(c.gnss_time_offset, -0.4);
  EXPECT_DOUBLE_EQ(c.gnss_time_offset_min, -0.5);
  EXPECT_DOUBLE_EQ(c.gnss_time_offset_max, 2.0);
  EXPECT_FALSE(c.gnss_estimate_time_offset);
  EXPECT_DOUBLE_EQ(c.lever_arm_b.x(), 1.5);
  EXPECT_DOUBLE_EQ(c.lever_arm_b.y(), -0.3);
  EXPECT_FALSE(c.estimate_lever_arm);
  const FilterConfig d = config_from_yaml_string(config_to_yaml(c));
  EXPECT_EQ(config_to_yaml(d), config_to_yaml(c));
  const FilterConfig def = default_config();
  EXPECT_TRUE(def.gnss_estimate_time_offset);  // on by default (docs/conventions.md)
  EXPECT_DOUBLE_EQ(def.gnss_time_offset_min_change, 0.25);
  EXPECT_DOUBLE_EQ(def.gnss_time_offset_min, -1.0);
  EXPECT_DOUBLE_EQ(def.gnss_time_offset_max, 3.0);
  try {
    config_from_yaml_string("gnss:\n  time_offset_s: 4\n", "cfg.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("gnss.time_offset_s"), std::string::npos) << e.what();
  }
  EXPECT_THROW(config_from_yaml_string("gnss:\n  time_offset_min_s: 1\n  time_offset_max_s: 0\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("pseudo:\n  lever_arm_x_m: 20\n"), ConfigError);
  EXPECT_THROW(config_from_yaml_string("pseudo:\n  estimate_lever_arm: maybe\n"), ConfigError);
}

// The shipped lever-arm configuration (configs/lever-arm.yaml, make paper) is the defaults with the lever arm
// estimated, nothing else.
TEST(Config, LeverArmYamlIsTheDefaultsWithTheLeverArmEstimated) {
  const FilterConfig c = load_config_yaml((phonenav::test_support::source_dir() / "configs/lever-arm.yaml").string());
  EXPECT_TRUE(c.estimate_lever_arm);
  FilterConfig d = default_config();
  d.estimate_lever_arm = true;
  EXPECT_EQ(config_to_yaml(c), config_to_yaml(d));
}
