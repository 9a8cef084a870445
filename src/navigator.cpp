// The navigator's public face (include/phonenav/navigator.hpp): the status names, the derived outputs of an epoch
// (Euler angles, SDs, eq. 17, vehicle dynamics) and Navigator, which forwards to the engine of its layout
// (src/nav/engine.hpp: the schedule; the units beside it in src/nav/).
#include "phonenav/navigator.hpp"

#include <cmath>
#include <memory>
#include <utility>
#include <variant>
#include <vector>

#include "nav/engine.hpp"
#include "phonenav/error_state.hpp"
#include "phonenav/so3.hpp"
#include "phonenav/vehicle_dynamics.hpp"

namespace phonenav {

const char* status_name(NavStatus s) {
  switch (s) {
    case NavStatus::Uninitialized: return "uninit";
    case NavStatus::Bank: return "bank";
    case NavStatus::Aligning: return "aligning";
    case NavStatus::Nav: return "nav";
    case NavStatus::Handling: return "handling";
  }
  return "?";
}

Mat3 J_euler_psi_left(const Mat3& C) {
  // Left perturbation C' = (I + [d]x) C. Rows: roll = atan2(c32, c33), pitch = -asin(c31), yaw = atan2(c21, c11).
  Mat3 J = Mat3::Zero();
  const double c32 = C(2, 1), c33 = C(2, 2), c31 = C(2, 0), c11 = C(0, 0), c21 = C(1, 0);
  // row 3 of dC = [-d2, d1, 0] C
  const double nr = c32 * c32 + c33 * c33;
  if (nr > 1e-12) {
    J(0, 0) = (c33 * C(1, 1) - c32 * C(1, 2)) / nr;
    J(0, 1) = (-c33 * C(0, 1) + c32 * C(0, 2)) / nr;
    // d c31 = -d2 C00 + d1 C10;  d pitch = -d c31 / cos(pitch)
    const double cp = std::sqrt(nr);
    J(1, 0) = -C(1, 0) / cp;
    J(1, 1) = C(0, 0) / cp;
  }
  // rows 1, 2 of dC: d c11 = -d3 c21 + d2 c31 ; d c21 = d3 c11 - d1 c31
  const double ny = c11 * c11 + c21 * c21;
  if (ny > 1e-12) {
    // d yaw = (c11 d c21 - c21 d c11)/ny
    J(2, 0) = (c11 * (-c31)) / ny;
    J(2, 1) = (-c21 * c31) / ny;
    J(2, 2) = (c11 * c11 + c21 * c21) / ny;
  }
  return J;
}

namespace {

template <class L>
void derive_outputs(const Nominal& x, const Eigen::Matrix<double, L::N, L::N>& P, const ImuSample& imu, NavEpoch& e) {
  e.x = x;
  e.imu = imu;
  const Mat3 C_t_b = x.C_t_b();
  e.phone = euler_from_dcm(x.nav.C_t_s);
  for (int i = 0; i < 3; ++i) {
    e.pos_sd(i) = std::sqrt(P(L::R + i, L::R + i));
    e.vel_sd(i) = std::sqrt(P(L::V + i, L::V + i));
    e.ba_sd(i) = std::sqrt(P(L::BA + i, L::BA + i));
    e.bg_sd(i) = std::sqrt(P(L::BG + i, L::BG + i));
  }
  const Mat3 Pts = P.template block<3, 3>(L::PSI, L::PSI);
  const Mat3 Jp = J_euler_psi_left(x.nav.C_t_s);
  e.phone_sd = (Jp * Pts * Jp.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
  if constexpr (L::has_mount) {
    e.vehicle = euler_from_dcm(C_t_b);
    e.mount = euler_from_dcm(x.C_b_s);
    const Mat3 Pmm = P.template block<3, 3>(L::MNT, L::MNT);
    const Mat3 Ptb = vehicle_attitude_cov<L>(x.nav.C_t_s, P);  // eq. 17
    e.cov_psi_tb = Ptb;
    e.cov_psi_sb = Pmm;
    const Mat3 Jv = J_euler_psi_left(C_t_b);
    e.vehicle_sd = (Jv * Ptb * Jv.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
    // C_b_s = C^_b_s Exp(-dpsi_sb) = Exp(-C^_b_s dpsi_sb) C^_b_s: left perturbation -C_b_s dpsi_sb in b.
    const Mat3 Jm = J_euler_psi_left(x.C_b_s) * x.C_b_s;
    e.mount_sd = (Jm * Pmm * Jm.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
    // The blocks the vehicle dynamics take (DynamicsCov's order) and, with the lever-arm layout, the rear-axle
    // block's l_x and l_z as l_b's x and z (DynamicsCovLever's rows 12 and 14; l_y as configured, variance 0).
    const int idx[4] = {L::PSI, L::MNT, L::BA, L::BG};
    int from[14], to[14], n = 0;
    auto take = [&](int row, int at) {
      from[n] = row;
      to[n++] = at;
    };
    for (int a = 0; a < 4; ++a)
      for (int k = 0; k < 3; ++k) take(idx[a] + k, 3 * a + k);
    if constexpr (L::has_axle) {
      take(L::AXL, 12);
      take(L::AXL + 1, 14);
    }
    auto dynamics = [&](auto Pd) {
      Pd.setZero();
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) Pd(to[a], to[b]) = P(from[a], from[b]);
      return vehicle_dynamics(x, Pd, imu);
    };
    if constexpr (L::has_axle) e.dyn = dynamics(DynamicsCovLever());
    else e.dyn = dynamics(DynamicsCov());
  } else {
    e.vehicle = Euler{kNaN, kNaN, kNaN};
    e.mount = Euler{kNaN, kNaN, kNaN};
  }
}

}  // namespace

void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 18, 18>& P, const ImuSample& imu, NavEpoch& e) {
  derive_outputs<AlignedLayout>(x, P, imu, e);
}
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 15, 15>& P, const ImuSample& imu, NavEpoch& e) {
  derive_outputs<StandardLayout>(x, P, imu, e);
}
void derive_epoch_outputs(const Nominal& x, const Eigen::Matrix<double, 21, 21>& P, const ImuSample& imu, NavEpoch& e) {
  derive_outputs<LeverLayout>(x, P, imu, e);
}

int state_dim(const FilterConfig& c) {
  if (c.filter != FilterKind::Aligned) return StandardLayout::N;
  return c.estimate_lever_arm ? LeverLayout::N : AlignedLayout::N;
}

struct Navigator::Impl {
  explicit Impl(const FilterConfig& c) : cfg(c) {
    with_layout(c, [&](auto layout) { engine.template emplace<nav::Engine<decltype(layout)>>(c); });
  }
  /// f(engine) on the engine of the configured layout (Navigator's const members reach it through impl_ too).
  template <class F>
  decltype(auto) with(F&& f) {
    if (auto* a = std::get_if<1>(&engine)) return f(*a);
    if (auto* b = std::get_if<2>(&engine)) return f(*b);
    return f(std::get<3>(engine));
  }
  FilterConfig cfg;
  std::variant<std::monostate, nav::Engine<AlignedLayout>, nav::Engine<StandardLayout>, nav::Engine<LeverLayout>>
      engine;
};

Navigator::Navigator(const FilterConfig& cfg) : impl_(std::make_unique<Impl>(cfg)) {}
Navigator::~Navigator() = default;
Navigator::Navigator(Navigator&&) noexcept = default;
Navigator& Navigator::operator=(Navigator&&) noexcept = default;

void Navigator::push_imu(const ImuSample& s) {
  impl_->with([&](auto& e) { e.push_imu(s); });
}
void Navigator::push_gnss(const GnssFix& f) {
  impl_->with([&](auto& e) { e.push_gnss(f); });
}
void Navigator::push_speed(double time, double speed_mps) {
  impl_->with([&](auto& e) { e.push_speed(time, speed_mps); });
}
const NavEpoch& Navigator::current() const {
  return impl_->with([](const auto& e) -> const NavEpoch& { return e.current(); });
}
double Navigator::handling_onset() const {
  return impl_->with([](const auto& e) { return e.handling_onset(); });
}
double Navigator::time_offset() const {
  return impl_->with([](const auto& e) { return e.time_offset(); });
}
void Navigator::seed_time_offset(double est, double sd) {
  impl_->with([&](auto& e) { e.seed_time_offset(est, sd); });
}
TimeOffsetOptions time_offset_options(const FilterConfig& c) {
  return nav::time_offset_options_from(nav::GnssOptions::from(c));
}
bool Navigator::initialized() const {
  return impl_->with([](const auto& e) { return e.initialized(); });
}
NavSummary Navigator::summary() const {
  return impl_->with([](const auto& e) { return e.summary(); });
}
std::vector<double> Navigator::covariance() const {
  return impl_->with([](const auto& e) { return e.covariance(); });
}
int Navigator::state_dim() const { return phonenav::state_dim(impl_->cfg); }
const FilterConfig& Navigator::config() const { return impl_->cfg; }
void Navigator::set_recorder(StepRecorder<18>* r) {
  if (auto* a = std::get_if<1>(&impl_->engine)) a->set_recorder(r);
}
void Navigator::set_recorder(StepRecorder<15>* r) {
  if (auto* b = std::get_if<2>(&impl_->engine)) b->set_recorder(r);
}
void Navigator::set_recorder(StepRecorder<21>* r) {
  if (auto* c = std::get_if<3>(&impl_->engine)) c->set_recorder(r);
}
void Navigator::on_epoch(std::function<void(const NavEpoch&)> cb, EpochSelect sel) {
  impl_->with([&](auto& e) { e.on_epoch(std::move(cb), sel); });
}

}  // namespace phonenav
