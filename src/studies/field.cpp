// The field study on real drives (include/phonenav/studies/field.hpp; the paper's Section VI and Table I).
//
// Scores (all after the navigator reports the mount converged, status nav: mount rotation SD < 2 deg; from
// initialization when it never converges, flagged):
//  * horizontal position error |[r_est - r_ref]_{N,E}| (m) and velocity error |v_est - v_ref| (m/s) against the
//    reference, interpolated to the epoch (TruthTrack);
//  * vehicle attitude where the reference has none (rtklibexplorer): yaw of C_t_b against the reference course
//    atan2(v_E, v_N) and pitch against the reference grade atan2(-v_D, |v_NE|), above course_min_speed_mps. Both
//    differ from the true attitude by the sideslip / angle of attack (a few tenths of a degree in normal driving);
//  * phone attitude (comma2k19): ZYX of C_t_s against the reference device attitude, per angle, wrapped;
//  * the mount found: final ZYX of C_b_s, compared with the author's estimate (rtklibexplorer) or with the
//    direction of the reference velocity in the device frame (comma2k19: the vehicle's x axis in s,
//    C_b_s^T e_x, against the mean of C_t_s^T v_t / |v_t|; roll about it is not observable that way); GSDC has no
//    mount reference.
//  * GSDC ground truth has a horizontal velocity only (SpeedMps, BearingDegrees): velocity RMSE and pitch vs grade
//    need the vertical one and stay empty there; horizontal velocity and yaw vs course are scored.
#include "phonenav/studies/field.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <memory>
#include <random>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "parallel.hpp"
#include "phonenav/batch.hpp"
#include "phonenav/dynamics_check.hpp"
#include "phonenav/earth.hpp"
#include "phonenav/error.hpp"
#include "phonenav/events.hpp"
#include "phonenav/io/trip_formats.hpp"
#include "phonenav/json_number.hpp"
#include "phonenav/run.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::studies {

namespace fs = std::filesystem;
using nlohmann::json;

ImuSeries rotate_imu(const ImuSeries& in, const Mat3& C_new_old) {
  ImuSeries out = in;
  for (ImuSample& s : out.samples) {
    s.f_is_s = C_new_old * s.f_is_s;
    s.omega_is_s = C_new_old * s.omega_is_s;
  }
  return out;
}

std::vector<Mat3> right_angle_rotations() {
  std::vector<Mat3> out;
  out.push_back(Mat3::Identity());
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Mat3 R = Mat3::Zero();
      for (int r = 0; r < 3; ++r) R(r, p[r]) = (signs >> r) & 1 ? -1.0 : 1.0;
      if (R.determinant() < 0.0 || R.isIdentity(0.0)) continue;
      out.push_back(R);
    }
  return out;
}

std::vector<Mat3> random_rotations(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Mat3> out;
  for (int i = 0; i < n; ++i) {
    Quat q;
    q.w() = g(rng);
    q.x() = g(rng);
    q.y() = g(rng);
    q.z() = g(rng);
    q.normalize();
    out.push_back(q.toRotationMatrix());
  }
  return out;
}

std::vector<Mat3> equivariance_rotations(int n_random, std::uint64_t seed) {
  std::vector<Mat3> rots = right_angle_rotations();
  for (const Mat3& R : random_rotations(n_random, seed)) rots.push_back(R);
  return rots;
}

Mat3 rtklibexplorer_author_mount() {
  return dcm_from_euler(deg2rad(180.0), deg2rad(-6.79), deg2rad(185.35)).transpose();
}

namespace {

json deg(double x) { return json_number(rad2deg(x)); }
json euler_deg(const Euler& e) { return json{deg(e.roll), deg(e.pitch), deg(e.yaw)}; }

bool estimating(NavStatus s) { return s == NavStatus::Aligning || s == NavStatus::Nav || s == NavStatus::Bank; }

// ---- equivariance ----------------------------------------------------------------------------------------------

struct EqRecord {
  double time;
  bool init;
  Mat3 C_b_s, C_t_b;
  bool trusted;  // dynamics_trusted
  double acc_lon, acc_lat, yaw_rate;
};

}  // namespace

json EquivarianceResult::to_json() const {
  json j;
  j["base_mount_deg"] = euler_deg(base_mount);
  j["base_init_s"] = json_number(base_init_time);
  j["base_mount_converged_s"] = json_number(base_mount_converged_time);
  j["tail_start_s"] = json_number(tail_start);
  j["rotations"] = cases.size();
  j["worst_mount_final_deg"] = deg(worst_mount_final);
  j["worst_mount_rms_deg"] = deg(worst_mount_rms);
  j["worst_vehicle_final_deg"] = deg(worst_vehicle_final);
  j["worst_vehicle_rms_deg"] = deg(worst_vehicle_rms);
  j["worst_acc_lon_rms_mps2"] = json_number(worst_acc_lon_rms);
  j["worst_acc_lat_rms_mps2"] = json_number(worst_acc_lat_rms);
  j["worst_yaw_rate_rms_deg_s"] = deg(worst_yaw_rate_rms);
  j["worst_yaw_rate_max_deg_s"] = deg(worst_yaw_rate_max);
  j["min_dyn_seconds"] = min_dyn_seconds;
  json arr = json::array();
  for (const EquivarianceCase& c : cases) {
    json r = json::array();
    for (int i = 0; i < 3; ++i) r.push_back(json{c.R(i, 0), c.R(i, 1), c.R(i, 2)});
    arr.push_back({{"R", r},
                   {"mount_final_deg", deg(c.mount_final)},
                   {"mount_rms_deg", deg(c.mount_rms)},
                   {"mount_max_deg", deg(c.mount_max)},
                   {"vehicle_final_deg", deg(c.vehicle_final)},
                   {"vehicle_rms_deg", deg(c.vehicle_rms)},
                   {"vehicle_max_deg", deg(c.vehicle_max)},
                   {"tail_epochs", c.tail_epochs},
                   {"init_s", json_number(c.init_time)},
                   {"mount_converged_s", json_number(c.mount_converged_time)},
                   {"mount_deg", euler_deg(c.mount)},
                   {"acc_lon_rms_mps2", json_number(c.acc_lon_rms)},
                   {"acc_lat_rms_mps2", json_number(c.acc_lat_rms)},
                   {"yaw_rate_rms_deg_s", deg(c.yaw_rate_rms)},
                   {"yaw_rate_max_deg_s", deg(c.yaw_rate_max)},
                   {"dyn_seconds", c.dyn_seconds},
                   {"dyn_epochs", c.dyn_epochs}});
  }
  j["cases"] = arr;
  return j;
}

EquivarianceResult run_equivariance(const ImuSeries& imu, const GnssSeries& gnss, const FilterConfig& cfg,
                                    const std::vector<Mat3>& rotations, const EquivarianceOptions& opt) {
  if (imu.samples.empty()) throw InputError("equivariance", 0, 0, "no IMU samples");
  EquivarianceResult out;
  const double t0 = imu.samples.front().time, t1 = imu.samples.back().time;
  const double t_tail = t0 + (1.0 - opt.tail_fraction) * (t1 - t0);
  out.tail_start = t_tail - t0;
  RunOptions ro;
  ro.keep_uninitialized = true;

  std::vector<EqRecord> base;
  base.reserve(imu.samples.size());
  const RunResult rb = run_filter(imu, gnss, cfg, ro, [&](const NavEpoch& e) {
    base.push_back({e.time, estimating(e.status), e.x.C_b_s, e.x.C_t_b(), dynamics_trusted(e), e.dyn.acc_lon,
                    e.dyn.acc_lat, e.dyn.yaw_rate});
  });
  out.base_init_time = rb.summary.init_time - t0;
  out.base_mount_converged_time = rb.summary.mount_converged_time - t0;
  if (!base.empty()) out.base_mount = euler_from_dcm(base.back().C_b_s);

  // Whole seconds of the dynamics comparison: at least half the nominal epochs per second.
  const double per_sec = t1 > t0 ? static_cast<double>(imu.samples.size() - 1) / (t1 - t0) : 0.0;
  const int n = static_cast<int>(rotations.size());
  out.cases.resize(rotations.size());
  detail::parallel_ordered<EquivarianceCase>(
      n, detail::resolve_threads(opt.threads, std::max(1, n)),
      [&](int k) {
        EquivarianceCase c;
        c.R = rotations[k];
        const Mat3 Rt = c.R.transpose();
        std::size_t i = 0;
        double s2m = 0, s2v = 0, mm = 0, mv = 0;
        long nt = 0;
        Mat3 last_mount = Mat3::Identity();
        // dynamics: the current second's sums of the acc_lon / acc_lat differences, its epoch count, and whether an
        // epoch in it was not trusted in both runs
        double sec_lon = 0, sec_lat = 0, s2lon = 0, s2lat = 0, s2w = 0, mw = 0;
        long sec_n = 0, nsec = 0, nw = 0;
        bool sec_bad = false, have_sec = false;
        double sec_k = 0;
        const auto close_second = [&] {
          if (have_sec && !sec_bad && sec_n > 0 && sec_n >= 0.5 * per_sec) {
            const double lo = sec_lon / static_cast<double>(sec_n), la = sec_lat / static_cast<double>(sec_n);
            s2lon += lo * lo;
            s2lat += la * la;
            ++nsec;
          }
          sec_lon = sec_lat = 0;
          sec_n = 0;
          sec_bad = false;
        };
        const RunResult rr = run_filter(rotate_imu(imu, c.R), gnss, cfg, ro, [&](const NavEpoch& e) {
          while (i < base.size() && base[i].time < e.time) ++i;
          last_mount = e.x.C_b_s;
          const double sec = std::floor(e.time);
          if (!have_sec || sec != sec_k) {
            close_second();
            sec_k = sec;
            have_sec = true;
          }
          if (i >= base.size() || base[i].time != e.time) {
            sec_bad = true;
            return;
          }
          const EqRecord& b = base[i];
          if (b.trusted && dynamics_trusted(e)) {
            sec_lon += e.dyn.acc_lon - b.acc_lon;
            sec_lat += e.dyn.acc_lat - b.acc_lat;
            ++sec_n;
            const double ew = e.dyn.yaw_rate - b.yaw_rate;
            s2w += ew * ew;
            mw = std::max(mw, std::abs(ew));
            ++nw;
          } else {
            sec_bad = true;
          }
          if (!b.init || !estimating(e.status)) return;
          const double em = rotation_angle_between(e.x.C_b_s, b.C_b_s * Rt);
          const double ev = rotation_angle_between(e.x.C_t_b(), b.C_t_b);
          c.mount_final = em;
          c.vehicle_final = ev;
          if (e.time < t_tail) return;
          s2m += em * em;
          s2v += ev * ev;
          mm = std::max(mm, em);
          mv = std::max(mv, ev);
          ++nt;
        });
        close_second();
        c.dyn_seconds = nsec;
        c.dyn_epochs = nw;
        if (nsec > 0) {
          c.acc_lon_rms = std::sqrt(s2lon / static_cast<double>(nsec));
          c.acc_lat_rms = std::sqrt(s2lat / static_cast<double>(nsec));
        }
        if (nw > 0) {
          c.yaw_rate_rms = std::sqrt(s2w / static_cast<double>(nw));
          c.yaw_rate_max = mw;
        }
        c.tail_epochs = nt;
        if (nt > 0) {
          c.mount_rms = std::sqrt(s2m / nt);
          c.vehicle_rms = std::sqrt(s2v / nt);
          c.mount_max = mm;
          c.vehicle_max = mv;
        }
        c.init_time = rr.summary.init_time - t0;
        c.mount_converged_time = rr.summary.mount_converged_time - t0;
        c.mount = euler_from_dcm(last_mount);
        return c;
      },
      [&](int k, EquivarianceCase&& c) { out.cases[k] = std::move(c); }, opt.progress);
  // A NaN (never compared) counts as the worst case: infinity.
  const auto worst = [](double w, double x) {
    return std::isfinite(x) ? std::max(w, x) : std::numeric_limits<double>::infinity();
  };
  out.min_dyn_seconds = out.cases.empty() ? 0 : std::numeric_limits<long>::max();
  for (const EquivarianceCase& c : out.cases) {
    out.worst_acc_lon_rms = worst(out.worst_acc_lon_rms, c.acc_lon_rms);
    out.worst_acc_lat_rms = worst(out.worst_acc_lat_rms, c.acc_lat_rms);
    out.worst_yaw_rate_rms = worst(out.worst_yaw_rate_rms, c.yaw_rate_rms);
    out.worst_yaw_rate_max = worst(out.worst_yaw_rate_max, c.yaw_rate_max);
    out.min_dyn_seconds = std::min(out.min_dyn_seconds, c.dyn_seconds);
    out.worst_mount_final = worst(out.worst_mount_final, c.mount_final);
    out.worst_mount_rms = worst(out.worst_mount_rms, c.mount_rms);
    out.worst_vehicle_final = worst(out.worst_vehicle_final, c.vehicle_final);
    out.worst_vehicle_rms = worst(out.worst_vehicle_rms, c.vehicle_rms);
  }
  return out;
}

// ---- the field study -------------------------------------------------------------------------------------------

namespace {

enum class Ref { Rtk, CommaPose, Gsdc };

struct Case {
  std::string dataset, variant, label, gnss_desc;
  Ref ref = Ref::Rtk;
  const ImuSeries* imu = nullptr;
  GnssSeries gnss;
  const std::vector<TruthSample>* truth = nullptr;
  const io::SpeedSeries* can = nullptr;  ///< comma2k19: the CAN speed, for acc_lon against its derivative
  const SpeedSeries* aid = nullptr;      ///< the speed input of the run (config speed_aid), nullptr: none
};

struct Rec {
  double time;
  NavStatus status;
  double lat, lon, h;
  Vec3 v;
  Euler phone, vehicle;
};

struct Rms {
  double s2 = 0;
  long n = 0;
  void add(double e) {
    if (std::isfinite(e)) s2 += e * e, ++n;
  }
  double value() const { return n > 0 ? std::sqrt(s2 / n) : kNaN; }
};

json score_case(const Case& c, const FilterConfig& cfg, double min_speed, const Vec3& ref_dir_s) {
  std::vector<Rec> recs;
  recs.reserve(c.imu->samples.size());
  RunOptions ro;
  ro.keep_uninitialized = false;
  ro.speed = c.aid;
  Mat3 last_mount = Mat3::Identity();
  Mat3 last_cov = Mat3::Constant(kNaN);
  std::vector<AccLonSample> acc;
  if (c.can) acc.reserve(c.imu->samples.size());
  const RunResult rr = run_filter(*c.imu, c.gnss, cfg, ro, [&](const NavEpoch& e) {
    recs.push_back({e.time, e.status, e.x.nav.lat, e.x.nav.lon, e.x.nav.h, e.x.nav.v_ts_t, e.phone, e.vehicle});
    if (c.can) acc.push_back(acc_lon_sample(e));
    last_mount = e.x.C_b_s;
    last_cov = e.cov_psi_sb;
  });
  const double t0 = c.imu->samples.front().time, t_end = c.imu->samples.back().time;
  const NavSummary& s = rr.summary;
  const bool converged = std::isfinite(s.mount_converged_time);
  const double t_from = converged ? s.mount_converged_time : s.init_time;
  json j;
  j["dataset"] = c.dataset;
  j["variant"] = c.variant;
  j["label"] = c.label;
  j["gnss"] = c.gnss_desc;
  j["gnss_fixes"] = c.gnss.fixes.size();
  j["duration_s"] = t_end - t0;
  j["initialized"] = s.initialized;
  j["init_s"] = json_number(s.init_time - t0);
  j["bank_settled_s"] = json_number(s.bank.settled ? s.bank.end_time - t0 : kNaN);
  j["mount_converged"] = converged;
  j["mount_converged_s"] = json_number(s.mount_converged_time - t0);
  j["scored_from_s"] = json_number(t_from - t0);
  j["scored_from"] = converged ? "mount converged (status nav)" : "initialization (mount never converged)";

  Rms hpos, vel, hvel, yaw_c, pitch_g, ph_r, ph_p, ph_y, ph_rot;
  const TruthTrack track(*c.truth, 5.0);
  for (const Rec& r : recs) {
    if (!(r.time >= t_from) || !estimating(r.status)) continue;
    TruthSample ts;
    if (!track.at(r.time, ts)) continue;
    const Vec3 dr = earth::ned_offset({ts.lat, ts.lon, ts.alt}, {r.lat, r.lon, r.h});
    hpos.add(std::hypot(dr.x(), dr.y()));
    if (std::isfinite(ts.v_tb_t.x()) && std::isfinite(ts.v_tb_t.y())) {
      const bool vertical = std::isfinite(ts.v_tb_t.z());
      if (vertical) vel.add((r.v - ts.v_tb_t).norm());
      hvel.add(std::hypot(r.v.x() - ts.v_tb_t.x(), r.v.y() - ts.v_tb_t.y()));
      const double sp = std::hypot(ts.v_tb_t.x(), ts.v_tb_t.y());
      if (sp > min_speed) {
        yaw_c.add(wrap_pi(r.vehicle.yaw - std::atan2(ts.v_tb_t.y(), ts.v_tb_t.x())));
        if (vertical) pitch_g.add(r.vehicle.pitch - std::atan2(-ts.v_tb_t.z(), sp));
      }
    }
    if (c.ref == Ref::CommaPose && std::isfinite(ts.roll)) {
      ph_r.add(wrap_pi(r.phone.roll - ts.roll));
      ph_p.add(wrap_pi(r.phone.pitch - ts.pitch));
      ph_y.add(wrap_pi(r.phone.yaw - ts.yaw));
      ph_rot.add(rotation_angle_between(dcm_from_euler(r.phone), dcm_from_euler(ts.roll, ts.pitch, ts.yaw)));
    }
  }
  j["scored_epochs"] = hpos.n;
  j["hpos_rmse_m"] = json_number(hpos.value());
  j["vel_rmse_mps"] = json_number(vel.value());
  j["hvel_rmse_mps"] = json_number(hvel.value());
  j["vehicle_yaw_vs_course_rmse_deg"] = deg(yaw_c.value());
  j["vehicle_pitch_vs_grade_rmse_deg"] = deg(pitch_g.value());
  j["attitude_vs_velocity_epochs"] = yaw_c.n;
  if (c.ref == Ref::CommaPose) {
    j["phone_rmse_deg"] = json{deg(ph_r.value()), deg(ph_p.value()), deg(ph_y.value())};
    j["phone_rotation_rmse_deg"] = deg(ph_rot.value());
  }
  if (c.can) j["acc_lon_vs_can_speed"] = compare_acc_lon_with_speed(acc, c.can->time, c.can->speed).to_json();
  const Euler m = euler_from_dcm(last_mount);
  j["mount_deg"] = euler_deg(m);
  {
    double sd = kNaN;
    if (last_cov.allFinite()) {
      const Eigen::SelfAdjointEigenSolver<Mat3> es(last_cov);
      sd = std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
    }
    j["mount_rotation_sd_deg"] = deg(sd);
  }
  if (c.ref == Ref::Rtk) {
    // The author's convention: C_b_s = (Rz(yaw) Ry(pitch) Rx(roll))^T = [180, 0, 180] + misalignment.
    const Mat3 A = rtklibexplorer_author_mount();
    const Euler g = euler_from_dcm(last_mount.transpose());
    j["mount_author_convention_deg"] = json{json_number(wrap_180(rad2deg(g.roll) - 180.0)), deg(g.pitch),
                                            json_number(wrap_180(rad2deg(g.yaw) - 180.0))};
    j["reference_mount"] = "the author's estimate (drive_config.py): [0, -6.79, 5.35] deg on top of [180, 0, 180]";
    j["reference_mount_deg"] = euler_deg(euler_from_dcm(A));
    j["mount_vs_reference_deg"] = deg(rotation_angle_between(last_mount, A));
  } else if (c.ref == Ref::Gsdc) {
    j["reference_mount"] = "none (GSDC's ground truth has no attitude)";
    j["mount_vs_reference_deg"] = nullptr;
  } else {
    // Vehicle x axis in the device frame vs the mean reference velocity direction there.
    const Vec3 x_s = last_mount.transpose() * Vec3::UnitX();
    const auto dir = [](const Vec3& d) {
      return json{deg(std::atan2(d.y(), d.x())), deg(std::atan2(-d.z(), std::hypot(d.x(), d.y())))};
    };
    j["vehicle_x_in_device_yaw_elev_deg"] = dir(x_s);
    j["reference_velocity_in_device_yaw_elev_deg"] = dir(ref_dir_s);
    j["reference_mount"] = "direction of the reference velocity in the device frame (SOURCE.md: ~0.8 deg yaw right, "
                           "~3.8 deg up)";
    j["mount_vs_reference_deg"] =
        deg(std::acos(std::clamp(x_s.normalized().dot(ref_dir_s.normalized()), -1.0, 1.0)));
  }
  return j;
}

/// Mean unit direction of the reference velocity in the device frame (reference attitude), above min_speed.
Vec3 velocity_direction_in_device(const std::vector<TruthSample>& truth, double min_speed) {
  Vec3 acc = Vec3::Zero();
  for (const TruthSample& t : truth) {
    if (!t.v_tb_t.allFinite() || !std::isfinite(t.roll) || std::hypot(t.v_tb_t.x(), t.v_tb_t.y()) < min_speed)
      continue;
    acc += dcm_from_euler(t.roll, t.pitch, t.yaw).transpose() * t.v_tb_t.normalized();
  }
  return acc.norm() > 0 ? Vec3(acc.normalized()) : Vec3::Constant(kNaN);
}

std::string f(const json& v, int prec = 2) {
  if (!v.is_number()) return "–";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", prec, v.get<double>());
  return b;
}
std::string triple(const json& v, int prec = 1) {
  if (!v.is_array() || v.size() < 3) return "–";
  return "(" + f(v[0], prec) + ", " + f(v[1], prec) + ", " + f(v[2], prec) + ")";
}

std::string make_markdown(const json& j) {
  std::ostringstream o;
  const json& cases = j["cases"];
  o << "Generated by `phonenav fieldstudy` (" << j["command"].get<std::string>()
    << "); do not edit by hand. Datasets: `" << j["data_dir"].get<std::string>()
    << "` (SOURCE.md of each). Degraded GNSS: " << j["degrade"]["description"].get<std::string>()
    << ". The reference-grade fixes' accuracies are floored at " << f(j["reference_acc_floor"], 2)
    << " m and m/s before use (as read, the RTK's ~1 cm pull the position onto the reference and bend the attitude: "
       "docs/field.md, Findings).\n\n";
  o << "### Table I beside the paper's\n\n";
  o << "The paper's Table I is the RMSE of the *vehicle* Euler angles against a Microstrain reference aligned to the "
       "car, 25 min of driving per phone. Neither dataset here has a vehicle-attitude reference: for "
       "rtklibexplorer the rows are vehicle yaw against the RTK course and vehicle pitch against the RTK velocity "
       "grade (speed > "
    << f(j["course_min_speed_mps"], 0)
    << " m/s; they include the sideslip and angle of attack); for comma2k19 they are the *phone* (device) attitude "
       "against comma's reference pose"
    << (j["gsdc"].empty() ? ""
                          : "; for GSDC phones, vehicle yaw against the ground truth's bearing (it has no vertical "
                            "velocity: no grade, no 3-D velocity)")
    << ". All scored after the mount converged (status nav), else from initialization (marked \\*).\n\n";
  o << "| | Samsung S3 | Samsung S4 | iPhone 5";
  for (const json& c : cases) o << " | " << c["label"].get<std::string>();
  o << " |\n|---|---|---|---";
  for (std::size_t i = 0; i < cases.size(); ++i) o << "|---";
  o << "|\n";
  using Cell = std::function<std::string(const json&)>;
  const auto row = [&](const std::string& name, const std::string& paper, const Cell& g) {
    o << "| " << name << " | " << paper;
    for (const json& c : cases) o << " | " << g(c) << (c["mount_converged"].get<bool>() ? "" : "\\*");
    o << " |\n";
  };
  row("roll RMSE (deg)", "0.86 | 0.96 | 1.49", [](const json& c) {
    return c.contains("phone_rmse_deg") ? f(c["phone_rmse_deg"][0]) : std::string("– (no reference)");
  });
  row("pitch RMSE (deg)", "0.87 | 0.86 | 1.29", [](const json& c) {
    return c.contains("phone_rmse_deg") ? f(c["phone_rmse_deg"][1])
                                        : f(c["vehicle_pitch_vs_grade_rmse_deg"]) + " (grade)";
  });
  row("yaw RMSE (deg)", "2.36 | 2.08 | 3.21", [](const json& c) {
    return c.contains("phone_rmse_deg") ? f(c["phone_rmse_deg"][2])
                                        : f(c["vehicle_yaw_vs_course_rmse_deg"]) + " (course)";
  });
  row("horizontal position RMSE (m)", "– | – | –", [](const json& c) { return f(c["hpos_rmse_m"]); });
  row("velocity RMSE (m/s)", "– | – | –", [](const json& c) { return f(c["vel_rmse_mps"]); });
  row("mount found, ZYX of C_b_s (deg)", "– | – | –", [](const json& c) { return triple(c["mount_deg"]); });
  row("mount vs independent value (deg)", "– | – | –",
      [](const json& c) { return f(c["mount_vs_reference_deg"]); });
  row("time to converge (s)", "\"within minutes\" | – | –",
      [](const json& c) { return f(c["mount_converged_s"], 1); });
  o << "\n";
  o << "### Per run\n\n";
  for (const json& c : cases) {
    o << "- **" << c["label"].get<std::string>() << "** (" << c["gnss"].get<std::string>() << ", "
      << c["gnss_fixes"].get<std::size_t>() << " fixes, " << f(c["duration_s"], 0) << " s): initialized at "
      << f(c["init_s"], 1) << " s, yaw bank settled at " << f(c["bank_settled_s"], 1) << " s, mount converged at "
      << f(c["mount_converged_s"], 1) << " s (final mount rotation SD " << f(c["mount_rotation_sd_deg"]) << " deg); "
      << c["scored_epochs"].get<long>() << " epochs scored. Mount (ZYX of C_b_s) " << triple(c["mount_deg"], 2)
      << " deg";
    if (c.contains("mount_author_convention_deg"))
      o << "; in the author's convention (misalignment on top of [180, 0, 180]) "
        << triple(c["mount_author_convention_deg"], 2)
        << " deg against the author's (0, -6.79, 5.35)";
    if (c.contains("vehicle_x_in_device_yaw_elev_deg"))
      o << "; the vehicle's x axis points at yaw " << f(c["vehicle_x_in_device_yaw_elev_deg"][0]) << ", elevation "
        << f(c["vehicle_x_in_device_yaw_elev_deg"][1]) << " deg in the device frame, the reference velocity at "
        << f(c["reference_velocity_in_device_yaw_elev_deg"][0]) << ", "
        << f(c["reference_velocity_in_device_yaw_elev_deg"][1])
        << " deg (SOURCE.md: 0.8, 3.8)";
    o << "; " << f(c["mount_vs_reference_deg"]) << " deg apart. Horizontal position RMSE " << f(c["hpos_rmse_m"])
      << " m, velocity RMSE " << f(c["vel_rmse_mps"]) << " m/s (horizontal " << f(c["hvel_rmse_mps"]) << ").";
    if (c.contains("phone_rmse_deg"))
      o << " Phone attitude RMSE (roll, pitch, yaw) " << triple(c["phone_rmse_deg"], 2) << " deg, rotation "
        << f(c["phone_rotation_rmse_deg"]) << " deg.";
    o << " Vehicle yaw vs course " << f(c["vehicle_yaw_vs_course_rmse_deg"]) << " deg, pitch vs grade "
      << f(c["vehicle_pitch_vs_grade_rmse_deg"]) << " deg.\n";
  }
  o << "\n";
  if (j.contains("outage") && !j["outage"].empty()) {
    o << "### GNSS outages on the rtklibexplorer drive (RTK truth)\n\n";
    o << "60 s outages back to back from 240 s (the paper's Fig. 5 protocol), aligned against the standard 15-state "
         "filter on identical inputs. RMS horizontal error (m) at the time into the outage:\n\n";
    o << "| GNSS | windows | 10 s | 30 s | 60 s | ratio at 60 s |\n|---|---|---|---|---|---|\n";
    for (const auto& [k, v] : j["outage"].items()) {
      const json& al = v["aligned_rms_m"];
      const json& st = v["standard_rms_m"];
      const auto at = [](const json& x, const char* key) { return x.contains(key) ? x[key] : json(nullptr); };
      o << "| " << k << " | " << v["windows"].get<std::size_t>() << " | " << f(at(al, "10"), 1) << " / "
        << f(at(st, "10"), 1) << " | " << f(at(al, "30"), 1) << " / " << f(at(st, "30"), 1) << " | "
        << f(at(al, "60"), 1) << " / " << f(at(st, "60"), 1) << " | " << f(at(v["aligned_over_standard"], "60"), 3)
        << " |\n";
    }
    o << "\n(aligned / standard)\n\n";
  }
  if (j.contains("equivariance") && !j["equivariance"].empty()) {
    o << "### Equivariance under rotations of the real IMU stream\n\n";
    o << "The IMU stream rotated by R (f' = R f, ω' = R ω; the 24 right-angle rotations and "
      << j["equivariance_random"].get<int>()
      << " random ones, seeded): the mount must come out as C_b_s R^T and the vehicle attitude unchanged. Errors are "
         "rotation angles against the unrotated run: final, and RMS over the last half of the data.\n\n";
    o << "| data | rotations | unrotated mount converged (s) | worst mount error final / RMS (deg) | worst vehicle "
         "attitude change final / RMS (deg) |\n|---|---|---|---|---|\n";
    for (const auto& [k, v] : j["equivariance"].items())
      o << "| " << k << " | " << v["rotations"].get<std::size_t>() << " | " << f(v["base_mount_converged_s"], 1)
        << " | " << f(v["worst_mount_final_deg"], 3) << " / " << f(v["worst_mount_rms_deg"], 3) << " | "
        << f(v["worst_vehicle_final_deg"], 3) << " / " << f(v["worst_vehicle_rms_deg"], 3) << " |\n";
    o << "\n";
  }
  o << "Regenerate: `" << j["command"].get<std::string>() << "` (or `make paper`).\n";
  return o.str();
}

/// The fixes with their accuracies raised to at least `floor` (m, m/s; course_acc left as read).
GnssSeries floor_accuracy(GnssSeries g, double lo) {
  if (!(lo > 0.0)) return g;
  for (GnssFix& x : g.fixes) {
    if (std::isfinite(x.h_acc)) x.h_acc = std::max(x.h_acc, lo);
    if (std::isfinite(x.v_acc)) x.v_acc = std::max(x.v_acc, lo);
    if (std::isfinite(x.speed_acc)) x.speed_acc = std::max(x.speed_acc, lo);
  }
  return g;
}

}  // namespace

FieldResult run_field_study(const FieldOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  const auto say = [&](const std::string& line) {
    if (opt.log) opt.log(line);
  };
  const fs::path root(opt.data_dir);
  const fs::path rtk_dir = root / "rtklibexplorer_drive0708", comma_dir = root / "comma2k19_example1";
  const bool have_rtk = fs::exists(rtk_dir / "imu_1934_gpst.csv");
  const bool have_comma = fs::exists(comma_dir / "csv" / "imu.csv");
  // The GSDC phones: named directly (ground_truth.csv required) or found under a named folder (phones without
  // one are the challenge's test set: skipped).
  struct GsdcPhone {
    std::string name, dir;
    io::ImportResult in;
    std::vector<TruthSample> truth;
  };
  std::deque<GsdcPhone> phones;
  for (const std::string& g : opt.gsdc) {
    std::error_code ec;
    if (io::is_gsdc_folder(g)) {
      phones.push_back({fs::path(g).parent_path().filename().string() + "/" + fs::path(g).filename().string(), g, {}, {}});
      continue;
    }
    batch::DiscoverOptions d;
    d.format = "gsdc";
    const std::vector<batch::TripSpec> found = batch::discover_trips(g, "", d);
    std::size_t used = 0;
    for (const batch::TripSpec& t : found) {
      if (!fs::is_regular_file(fs::path(t.path) / "ground_truth.csv", ec)) {
        say("  GSDC " + t.name + ": no ground_truth.csv, skipped");
        continue;
      }
      phones.push_back({t.name, t.path, {}, {}});
      ++used;
    }
    if (used == 0)
      throw InputError(g, 0, 0, "no GSDC phone folder with device_imu.csv and ground_truth.csv found under it");
  }
  if (!have_rtk && !have_comma && phones.empty())
    throw InputError(opt.data_dir, 0, 0,
                     "no dataset found (rtklibexplorer_drive0708/imu_1934_gpst.csv, comma2k19_example1/csv/imu.csv; "
                     "GSDC phone folders: --gsdc)");

  io::ImportResult rtk, comma_u, comma_q;
  io::SpeedSeries comma_can;
  std::vector<TruthSample> rtk_truth, comma_truth;
  std::vector<Case> cases;
  std::ostringstream deg_desc;
  deg_desc << opt.degrade.rate_hz << " Hz, position white " << opt.degrade.pos_white_sd_m << " m + Gauss-Markov "
           << opt.degrade.pos_gm_sd_m << " m (tau " << opt.degrade.gm_tau_s << " s) per horizontal axis, height "
           << opt.degrade.alt_white_sd_m << " + " << opt.degrade.alt_gm_sd_m << " m, velocity "
           << opt.degrade.vel_sd_mps << " m/s per N/E axis, seed " << opt.seed;
  if (have_rtk) {
    rtk = io::read_rtklibexplorer(rtk_dir.string());
    rtk_truth = io::read_rtklibexplorer_truth(rtk_dir.string());
    Case a{"rtklibexplorer_drive0708", "reference", "rtklibexplorer, RTK 4 Hz", "RTK fixes, 4 Hz", Ref::Rtk, &rtk.imu,
           floor_accuracy(rtk.gnss, opt.reference_acc_floor), &rtk_truth, nullptr};
    Case b{"rtklibexplorer_drive0708", "phone-grade", "rtklibexplorer, RTK degraded", "RTK degraded to phone grade",
           Ref::Rtk, &rtk.imu, io::degrade_gnss(rtk.gnss, opt.degrade, opt.seed), &rtk_truth, nullptr};
    cases.push_back(std::move(a));
    cases.push_back(std::move(b));
  }
  if (have_comma) {
    comma_u = io::read_comma2k19(comma_dir.string());
    io::Comma2k19Options qo;
    qo.gnss = io::Comma2k19Gnss::Qcom;
    comma_q = io::read_comma2k19(comma_dir.string(), qo);
    comma_truth = io::read_comma2k19_truth(comma_dir.string());
    const bool have_can = fs::exists(comma_dir / "csv" / "can_speed.csv");
    if (have_can) comma_can = io::read_comma2k19_can_speed(comma_dir.string());
    const io::SpeedSeries* can = have_can ? &comma_can : nullptr;
    cases.push_back({"comma2k19_example1", "reference", "comma2k19, u-blox 10 Hz", "u-blox fixes, 10 Hz",
                     Ref::CommaPose, &comma_u.imu, floor_accuracy(comma_u.gnss, opt.reference_acc_floor),
                     &comma_truth, can});
    cases.push_back({"comma2k19_example1", "phone-grade", "comma2k19, u-blox degraded",
                     "u-blox degraded to phone grade", Ref::CommaPose, &comma_u.imu,
                     io::degrade_gnss(comma_u.gnss, opt.degrade, opt.seed), &comma_truth, can});
    cases.push_back({"comma2k19_example1", "phone-gnss", "comma2k19, phone Qualcomm 0.5 Hz",
                     "the phone's own Qualcomm fixes, 0.5 Hz", Ref::CommaPose, &comma_u.imu, comma_q.gnss,
                     &comma_truth, can});
    // The same two phone-grade inputs aided by the CAN speed (config speed_aid; models/vehicle_speed.hpp).
    if (have_can) {
      cases.push_back({"comma2k19_example1", "phone-grade+speed", "comma2k19, u-blox degraded + CAN speed",
                       "u-blox degraded to phone grade, CAN speed aiding", Ref::CommaPose, &comma_u.imu,
                       io::degrade_gnss(comma_u.gnss, opt.degrade, opt.seed), &comma_truth, can, can});
      cases.push_back({"comma2k19_example1", "phone-gnss+speed", "comma2k19, phone Qualcomm 0.5 Hz + CAN speed",
                       "the phone's own Qualcomm fixes, 0.5 Hz, CAN speed aiding", Ref::CommaPose, &comma_u.imu,
                       comma_q.gnss, &comma_truth, can, can});
    }
  }
  for (GsdcPhone& p : phones) {
    p.in = io::read_trip_checked("gsdc", p.dir);
    p.truth = io::read_gsdc_truth(p.dir);
    bool wls = false;
    for (const std::string& w : p.in.stats.warnings) wls = wls || w.find("WLS") != std::string::npos;
    cases.push_back({"gsdc:" + p.name, "phone-gnss", "GSDC " + p.name,
                     wls ? "the phone's WLS positions (device_gnss.csv)" : "the phone's own fixes (GnssLogger Fix rows)",
                     Ref::Gsdc, &p.in.imu, p.in.gnss, &p.truth, nullptr});
  }
  const Vec3 comma_dir_s = have_comma ? velocity_direction_in_device(comma_truth, opt.course_min_speed_mps)
                                      : Vec3(Vec3::Constant(kNaN));

  json j;
  j["study"] = "field";
  j["data_dir"] = opt.data_dir;
  j["gsdc"] = json::array();
  for (const GsdcPhone& p : phones) j["gsdc"].push_back(p.dir);
  j["command"] = process_command_line();
  j["course_min_speed_mps"] = opt.course_min_speed_mps;
  j["reference_acc_floor"] = opt.reference_acc_floor;
  j["degrade"] = {{"rate_hz", opt.degrade.rate_hz},
                  {"pos_white_sd_m", opt.degrade.pos_white_sd_m},
                  {"alt_white_sd_m", opt.degrade.alt_white_sd_m},
                  {"pos_gm_sd_m", opt.degrade.pos_gm_sd_m},
                  {"alt_gm_sd_m", opt.degrade.alt_gm_sd_m},
                  {"gm_tau_s", opt.degrade.gm_tau_s},
                  {"vel_sd_mps", opt.degrade.vel_sd_mps},
                  {"seed", opt.seed},
                  {"description", deg_desc.str()}};
  j["paper_table_I_deg"] = {{"Samsung S3", {0.86, 0.87, 2.36}},
                            {"Samsung S4", {0.96, 0.86, 2.08}},
                            {"iPhone 5", {1.49, 1.29, 3.21}}};
  j["cases"] = json::array();
  const int nc = static_cast<int>(cases.size());
  detail::parallel_ordered<json>(
      nc, detail::resolve_threads(opt.threads, nc),
      [&](int k) {
        const Case& c = cases[k];
        return score_case(c, opt.cfg, opt.course_min_speed_mps,
                          c.ref == Ref::CommaPose ? comma_dir_s : Vec3(Vec3::Constant(kNaN)));
      },
      [&](int, json&& r) {
        say("  " + r["label"].get<std::string>() + ": mount converged at " +
            (r["mount_converged_s"].is_number() ? std::to_string(r["mount_converged_s"].get<double>()) : "never") +
            " s, horizontal position RMSE " +
            (r["hpos_rmse_m"].is_number() ? std::to_string(r["hpos_rmse_m"].get<double>()) : "-") + " m");
        j["cases"].push_back(std::move(r));
      });

  j["outage"] = json::object();
  if (have_rtk && opt.outage) {
    for (int v = 0; v < 2; ++v) {
      auto trial = std::make_shared<Trial>();
      trial->name = v == 0 ? "rtk" : "rtk-degraded";
      trial->imu = rtk.imu;
      trial->gnss = cases[v].gnss;
      trial->truth = rtk_truth;
      trial->has_attitude = false;
      OutageOptions oo;
      oo.threads = opt.threads;
      oo.report_at_s = {10.0, 30.0, 60.0};
      const OutageResult r = run_outage([trial](int) { return *trial; }, 1, opt.cfg, oo);
      json s = r.summary;
      s.erase("per_window");
      j["outage"][cases[v].gnss_desc] = s;
      say("  outage study on " + cases[v].gnss_desc + ": " + std::to_string(s["windows"].get<std::size_t>()) +
          " windows");
    }
  }
  j["equivariance"] = json::object();
  j["equivariance_random"] = opt.equivariance_random;
  if (opt.equivariance) {
    const std::vector<Mat3> rots = equivariance_rotations(opt.equivariance_random, opt.equivariance_seed);
    EquivarianceOptions eo;
    eo.threads = opt.threads;
    if (have_rtk) {
      const EquivarianceResult e = run_equivariance(rtk.imu, cases[0].gnss, opt.cfg, rots, eo);
      j["equivariance"]["rtklibexplorer (RTK 4 Hz, 549 s)"] = e.to_json();
      say("  equivariance, rtklibexplorer: worst mount error " + std::to_string(rad2deg(e.worst_mount_final)) +
          " deg, worst vehicle change " + std::to_string(rad2deg(e.worst_vehicle_final)) +
          " deg (final); worst RMS change acc_lon " + std::to_string(e.worst_acc_lon_rms) + ", acc_lat " +
          std::to_string(e.worst_acc_lat_rms) + " m/s^2, yaw rate " + std::to_string(rad2deg(e.worst_yaw_rate_rms)) +
          " deg/s");
    }
    if (have_comma) {
      const EquivarianceResult e =
          run_equivariance(comma_u.imu, floor_accuracy(comma_u.gnss, opt.reference_acc_floor), opt.cfg, rots, eo);
      j["equivariance"]["comma2k19 (u-blox 10 Hz, 60 s)"] = e.to_json();
      say("  equivariance, comma2k19: worst mount error " + std::to_string(rad2deg(e.worst_mount_final)) +
          " deg, worst vehicle change " + std::to_string(rad2deg(e.worst_vehicle_final)) + " deg (final)");
    }
  }
  j["config_yaml"] = config_to_yaml(opt.cfg);
  j["wall_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  FieldResult out;
  out.markdown = make_markdown(j);
  out.summary = std::move(j);
  return out;
}

}  // namespace phonenav::studies
