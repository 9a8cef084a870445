// The yaw bank alone (src/nav/yaw_bank.hpp): the hypotheses it starts, the winner when one hypothesis' likelihood
// dominates, the time-out, pruning and the forced hypothesis.
#include <gtest/gtest.h>

#include <cmath>

#include "nav/yaw_bank.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error.hpp"

using namespace phonenav;
using phonenav::nav::InitialState;
using phonenav::nav::YawBank;
using phonenav::nav::YawBankOptions;

namespace {

InitialState initial_state() {
  InitialState st;
  st.x.nav.lat = 0.9;
  st.x.nav.lon = 0.3;
  st.x.nav.v_ts_t = Vec3(10.0, 0.0, 0.0);
  st.C_level = dcm_from_euler(0.1, -0.2, 0.0);
  st.C_t_b = Mat3::Identity();
  st.pos_sd_h = 3.0;
  st.pos_sd_v = 5.0;
  st.vel_sd = 0.5;
  st.level_sd = 6.0 * kDeg;
  st.vehicle_level_sd = 5.0 * kDeg;
  st.course_sd = 3.0 * kDeg;
  st.acc_bias_sd = 0.15;
  st.gyro_bias_sd = 0.4 * kDeg;
  return st;
}

/// Adds to every hypothesis' log-likelihood: `winner`'s by 0, the others' by -penalty.
template <class L>
void score(YawBank<L>& b, int winner, double penalty) {
  auto& h = b.hypotheses();
  for (std::size_t j = 0; j < h.size(); ++j) h[j].f.log_likelihood += static_cast<int>(j) == winner ? 0.0 : -penalty;
}

}  // namespace

TEST(YawBank, HypothesesSpreadOverThePhoneYaw) {
  const FilterConfig c = default_config();
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  const int K = b.size(1.0);
  EXPECT_EQ(K, c.bank_size);
  b.start(initial_state(), K, 100.0);
  ASSERT_EQ(static_cast<int>(b.hypotheses().size()), K);
  EXPECT_TRUE(b.running());
  for (int j = 0; j < K; ++j) {
    const auto& h = b.hypotheses()[j];
    EXPECT_NEAR(std::abs(wrap_pi(h.initial_yaw - 2.0 * kPi * j / K)), 0.0, 1e-12);
    // Same level, same vehicle: the phone yaw differs, and the mount with it (C_b_s = C_b_t C_t_s).
    const Euler e = euler_from_dcm(h.f.x.nav.C_t_s);
    EXPECT_NEAR(e.roll, 0.1, 1e-12);
    EXPECT_NEAR(e.pitch, -0.2, 1e-12);
    EXPECT_LT(rotation_angle_between(h.f.x.C_b_s, h.f.x.nav.C_t_s), 1e-12);  // C_t_b = I
    EXPECT_EQ(h.f.x.nav.v_ts_t, Vec3(10.0, 0.0, 0.0));
    // The phone-yaw prior covers half a spacing: 0.433 * 2 pi / K.
    EXPECT_NEAR(std::sqrt(h.f.ekf.P(AlignedLayout::PSI + 2, AlignedLayout::PSI + 2)), 0.433 * 2.0 * kPi / K, 1e-12);
  }
  for (double w : b.weights()) EXPECT_DOUBLE_EQ(w, 1.0 / K);
}

TEST(YawBank, SparseFixesGetAFinerBank) {
  const FilterConfig c = default_config();
  const YawBank<AlignedLayout> b(YawBankOptions::from(c));
  EXPECT_EQ(b.size(0.0), c.bank_size);   // interval unknown
  EXPECT_EQ(b.size(5.0), c.bank_size);   // 0.2 Hz
  EXPECT_EQ(b.size(10.0), 2 * c.bank_size);  // 0.1 Hz: twice as fine
  EXPECT_EQ(b.size(100.0), 4 * c.bank_size);  // at most four times
  FilterConfig s = c;
  s.bank_size = 0;
  EXPECT_EQ(YawBank<StandardLayout>(YawBankOptions::from(s)).size(1.0), 1);  // the standard filter: one unless set
}

TEST(YawBank, TheDominantHypothesisWins) {
  const FilterConfig c = default_config();
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  const double t0 = 100.0;
  b.start(initial_state(), b.size(1.0), t0);
  // Hypothesis 5 explains every fix, the others are 20 nats worse per fix.
  for (int k = 1; k <= 30 && b.running(); ++k) {
    score(b, 5, 20.0);
    b.fix_applied();
    b.update(t0 + k);
    EXPECT_EQ(b.best(), b.running() ? 5 : 0);
  }
  ASSERT_FALSE(b.running());
  EXPECT_TRUE(b.result().settled);
  EXPECT_EQ(b.result().winner, 5);
  EXPECT_EQ(b.winner_index(), 5);
  EXPECT_NEAR(b.result().winner_initial_yaw, wrap_pi(5 * 2.0 * kPi / c.bank_size), 1e-12);
  EXPECT_GE(b.result().end_time - t0, c.bank_min_time_s);  // not before bank.min_time_s
  ASSERT_EQ(b.hypotheses().size(), 1u);                   // the winner goes on alone
  EXPECT_FALSE(b.hypotheses()[0].f.ekf.compute_likelihood);
}

TEST(YawBank, NotSettledBeforeMinFixes) {
  const FilterConfig c = default_config();
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  b.start(initial_state(), b.size(1.0), 0.0);
  for (int k = 1; k <= 20; ++k) {  // a dominant hypothesis, but no fix applied
    score(b, 2, 20.0);
    b.update(k);
  }
  EXPECT_TRUE(b.running());
  for (int k = 0; k < static_cast<int>(c.bank_min_fixes); ++k) b.fix_applied();
  b.update(21.0);
  EXPECT_FALSE(b.running());
  EXPECT_EQ(b.result().winner, 2);
}

TEST(YawBank, TimeOutCountsDrivingOnly) {
  const FilterConfig c = default_config();
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  b.start(initial_state(), b.size(1.0), 0.0);
  for (int k = 0; k < 100; ++k) b.fix_applied();
  b.pause(10.0);  // ten seconds at a standstill
  b.update(c.bank_max_time_s);  // equal weights: no winner, and 10 s of the time were standing
  EXPECT_TRUE(b.running());
  b.update(c.bank_max_time_s + 10.0);
  EXPECT_FALSE(b.running());
  EXPECT_FALSE(b.result().settled);  // timed out
  EXPECT_EQ(b.result().final_weights.size(), static_cast<std::size_t>(c.bank_size));
}

TEST(YawBank, PrunesHopelessHypotheses) {
  const FilterConfig c = default_config();
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  b.start(initial_state(), b.size(1.0), 0.0);
  b.hypotheses()[3].f.log_likelihood = -1000.0;  // weight e^-1000, below bank.prune_weight
  b.update(1.0);
  EXPECT_FALSE(b.hypotheses()[3].active);
  EXPECT_TRUE(b.hypotheses()[4].active);
  EXPECT_EQ(b.weights()[3], 0.0);
}

TEST(YawBank, ForcedHypothesisRunsAlone) {
  FilterConfig c = default_config();
  c.bank_force_hypothesis = 6;
  YawBank<AlignedLayout> b(YawBankOptions::from(c));
  b.start(initial_state(), b.size(1.0), 0.0);
  EXPECT_FALSE(b.running());
  ASSERT_EQ(b.hypotheses().size(), 1u);
  EXPECT_EQ(b.winner_index(), 6);
  EXPECT_NEAR(b.hypotheses()[0].initial_yaw, wrap_pi(6 * 2.0 * kPi / c.bank_size), 1e-12);
  c.bank_force_hypothesis = c.bank_size;
  YawBank<AlignedLayout> bad(YawBankOptions::from(c));
  EXPECT_THROW(bad.start(initial_state(), bad.size(1.0), 0.0), ConfigError);
}
