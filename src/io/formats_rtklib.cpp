// RTKLIB solution file (.pos) reader, see docs/readers.md "RTKLIB .pos".
#include <algorithm>
#include <cmath>

#include "phonenav/earth.hpp"
#include "phonenav/error.hpp"
#include "phonenav/io/formats.hpp"

namespace phonenav::io {
namespace {

using detail::Num;

enum class PosKind { LlhDeg, LlhDms, Xyz };
enum TimeLabel { kGpst = 0, kUtc, kJst };

struct PosLayout {
  bool defined = false;
  PosKind kind = PosKind::LlhDeg;
  TimeLabel label = kGpst;
  int pos[3] = {-1, -1, -1};
  int q = -1;
  int sd[6] = {-1, -1, -1, -1, -1, -1};   // llh: n e u ne eu un / xyz: x y z xy yz zx
  int vel[3] = {-1, -1, -1};              // llh: n e u / xyz: x y z
  int sdv[6] = {-1, -1, -1, -1, -1, -1};
  std::size_t min_tokens = 0;             // tokens needed for the position and Q
  std::size_t all_tokens = 0;             // tokens of a full record
};

// Fix from the solution: h_acc = sqrt((P_nn + P_ee) / 2), v_acc = sqrt(P_dd); speed, course and their sigmas from the
// horizontal velocity and its covariance (speed sigma along the motion, course sigma across it / speed).
GnssFix make_fix(double time, double lat, double lon, double h, const Mat3& P_t, const Vec3& v_t, const Mat3& Pv_t) {
  GnssFix f;
  f.time = time;
  f.lat = lat;
  f.lon = lon;
  f.alt = h;
  if (std::isfinite(P_t(0, 0)) && std::isfinite(P_t(1, 1))) f.h_acc = std::sqrt(0.5 * (P_t(0, 0) + P_t(1, 1)));
  if (std::isfinite(P_t(2, 2))) f.v_acc = std::sqrt(P_t(2, 2));
  const double vn = v_t.x(), ve = v_t.y();
  if (std::isfinite(vn) && std::isfinite(ve)) {
    const double s = std::hypot(vn, ve);
    f.speed = s;
    const Eigen::Matrix2d Ph = Pv_t.topLeftCorner<2, 2>();
    if (s > 0.0) {
      f.course = detail::wrap_2pi(std::atan2(ve, vn));
      const Eigen::Vector2d u(vn / s, ve / s), w(-ve / s, vn / s);
      if (Ph.allFinite()) {
        f.speed_acc = std::sqrt(std::max(0.0, u.dot(Ph * u)));
        f.course_acc = std::sqrt(std::max(0.0, w.dot(Ph * w))) / s;
      }
    } else if (Ph.allFinite()) {
      f.speed_acc = std::sqrt(std::max(0.0, 0.5 * Ph.trace()));
    }
  }
  return f;
}

bool starts_with_ci(std::string_view s, std::string_view p) {
  return s.size() >= p.size() && detail::iequals(s.substr(0, p.size()), p);
}

// Builds the layout from the column header tokens (tok[0] is the time label).
bool make_layout(const std::vector<std::string_view>& tok, PosLayout& L, std::string& err) {
  L = PosLayout{};
  if (tok.empty()) return false;
  if (detail::iequals(tok[0], "GPST"))
    L.label = kGpst;
  else if (detail::iequals(tok[0], "UTC"))
    L.label = kUtc;
  else if (detail::iequals(tok[0], "JST"))
    L.label = kJst;
  else
    return false;
  int d = 2;  // the time takes two data tokens: "yyyy/mm/dd hh:mm:ss.sss" or "week tow"
  bool any = false;
  for (std::size_t k = 1; k < tok.size(); ++k) {
    const std::string n = detail::to_lower(tok[k]);
    int w = 1;
    auto set = [&](int& slot) { slot = d; };
    if (starts_with_ci(n, "latitude(d'")) {
      L.kind = PosKind::LlhDms, w = 3, set(L.pos[0]), any = true;
    } else if (starts_with_ci(n, "longitude(d'")) {
      w = 3, set(L.pos[1]);
    } else if (n == "latitude(deg)") {
      L.kind = PosKind::LlhDeg, set(L.pos[0]), any = true;
    } else if (n == "longitude(deg)") {
      set(L.pos[1]);
    } else if (n == "height(m)") {
      set(L.pos[2]);
    } else if (n == "x-ecef(m)") {
      L.kind = PosKind::Xyz, set(L.pos[0]), any = true;
    } else if (n == "y-ecef(m)") {
      set(L.pos[1]);
    } else if (n == "z-ecef(m)") {
      set(L.pos[2]);
    } else if (n == "e-baseline(m)") {
      err = "e/n/u-baseline solutions are not supported (output llh or xyz)";
      return false;
    } else if (n == "q") {
      set(L.q);
    } else if (n == "sdn(m)" || n == "sdx(m)") {
      set(L.sd[0]);
    } else if (n == "sde(m)" || n == "sdy(m)") {
      set(L.sd[1]);
    } else if (n == "sdu(m)" || n == "sdz(m)") {
      set(L.sd[2]);
    } else if (n == "sdne(m)" || n == "sdxy(m)") {
      set(L.sd[3]);
    } else if (n == "sdeu(m)" || n == "sdyz(m)") {
      set(L.sd[4]);
    } else if (n == "sdun(m)" || n == "sdue(m)" || n == "sdzx(m)") {
      set(L.sd[5]);
    } else if (n == "vn(m/s)" || n == "vx(m/s)" || n == "vx-ecef(m/s)") {
      set(L.vel[0]);
    } else if (n == "ve(m/s)" || n == "vy(m/s)" || n == "vy-ecef(m/s)") {
      set(L.vel[1]);
    } else if (n == "vu(m/s)" || n == "vz(m/s)" || n == "vz-ecef(m/s)") {
      set(L.vel[2]);
    } else if (n == "sdvn" || n == "sdvx") {
      set(L.sdv[0]);
    } else if (n == "sdve" || n == "sdvy") {
      set(L.sdv[1]);
    } else if (n == "sdvu" || n == "sdvz") {
      set(L.sdv[2]);
    } else if (n == "sdvne" || n == "sdvxy") {
      set(L.sdv[3]);
    } else if (n == "sdveu" || n == "sdvyz") {
      set(L.sdv[4]);
    } else if (n == "sdvun" || n == "sdvzx") {
      set(L.sdv[5]);
    }
    d += w;
  }
  if (!any) return false;
  if (L.pos[0] < 0 || L.pos[1] < 0 || L.pos[2] < 0 || L.q < 0) {
    err = "solution header lacks position or Q columns";
    return false;
  }
  L.defined = true;
  L.all_tokens = static_cast<std::size_t>(d);
  int mx = std::max({L.pos[0], L.pos[1], L.pos[2], L.q});
  if (L.kind == PosKind::LlhDms) mx = std::max({mx, L.pos[0] + 2, L.pos[1] + 2});
  L.min_tokens = static_cast<std::size_t>(mx + 1);
  return true;
}

PosLayout default_layout(bool with_velocity) {
  std::vector<std::string_view> tok = {"GPST", "latitude(deg)", "longitude(deg)", "height(m)", "Q", "ns",
                                       "sdn(m)", "sde(m)", "sdu(m)", "sdne(m)", "sdeu(m)", "sdun(m)", "age(s)",
                                       "ratio"};
  if (with_velocity)
    for (std::string_view s : {"vn(m/s)", "ve(m/s)", "vu(m/s)", "sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun"})
      tok.push_back(s);
  PosLayout L;
  std::string err;
  make_layout(tok, L, err);
  return L;
}

inline double sq_signed(double s) { return s < 0 ? -s * s : s * s; }  // RTKLIB writes sign(c) sqrt(|c|)

// Parses the solutions into `out` (sorted, duplicates dropped) and, when `vel` is given, their NED velocities.
void parse_pos(const std::string& path, const RtklibPosOptions& opt, ImportStats& st, std::vector<GnssFix>& out,
               std::vector<Vec3>* vel) {
  const detail::FileData file = detail::read_file(path);
  const std::string_view buf = file.view();
  detail::WarningSink warn;
  PosLayout L;
  out.reserve(detail::count_lines(buf));
  if (vel) vel->reserve(out.capacity());
  detail::LineCursor cur(buf);
  std::string_view line;
  std::vector<std::string_view> tok, parts;
  const std::int64_t gps_epoch_day = detail::days_from_civil(1980, 1, 6);

  while (cur.next(line)) {
    const std::string_view tl = detail::trim(line);
    if (tl.empty()) continue;
    if (tl.front() == '%' || tl.front() == '#') {
      const std::string_view h = tl.substr(1);
      detail::split_ws(h, tok, true);
      std::string err;
      PosLayout nl;
      if (make_layout(tok, nl, err)) {
        L = nl;
      } else if (!err.empty()) {
        throw InputError(path, cur.line_number(), 0, err);
      }
      if (h.find("/geodetic") != std::string_view::npos)
        warn.add("heights are geodetic (above the geoid), not ellipsoidal", cur.line_number());
      if (h.find("Tokyo") != std::string_view::npos && h.find("lat/lon/height") != std::string_view::npos)
        warn.add("datum is Tokyo, not WGS84", cur.line_number());
      continue;
    }
    ++st.records;
    detail::split_ws(line, tok, true);
    if (!L.defined) {
      L = default_layout(tok.size() >= 24);
      warn.add("no '%  GPST latitude(deg) ...' column header: assumed RTKLIB's default llh layout",
               cur.line_number());
    }
    const bool last = cur.is_last();
    try {
      auto fail = [&](std::string_view fld, const std::string& msg) {
        throw InputError(path, cur.line_number(), detail::column_of(line, fld), msg);
      };
      auto end_field = line.substr(line.size());
      if (tok.size() < L.min_tokens || tok.size() < 2)
        fail(end_field, "solution line has " + std::to_string(tok.size()) + " fields, expected " +
                            std::to_string(L.all_tokens));
      if (last && !cur.terminated() && tok.size() < L.all_tokens)
        fail(end_field, "truncated solution line");
      auto number = [&](int idx, bool required, const char* what) -> double {
        if (idx < 0 || static_cast<std::size_t>(idx) >= tok.size()) {
          if (required) fail(end_field, std::string("missing ") + what);
          return kNaN;
        }
        double v = kNaN;
        const Num r = detail::parse_number(tok[static_cast<std::size_t>(idx)], v);
        if (r != Num::Ok)
          fail(tok[static_cast<std::size_t>(idx)],
               std::string("not a number in ") + what + ": '" + std::string(tok[static_cast<std::size_t>(idx)]) + "'");
        return v;
      };
      // Time.
      double gpst = 0.0;  // seconds since the GPS epoch on the file's label scale
      const std::string_view t0 = tok[0], t1 = tok[1];
      if (t0.find('/') != std::string_view::npos) {
        std::int64_t y = 0, mo = 0, dd = 0, hh = 0, mi = 0;
        double ss = 0.0;
        std::vector<std::string_view>& p = parts;
        detail::split(t0, '/', p);
        if (p.size() != 3 || detail::parse_int(p[0], y) != Num::Ok || detail::parse_int(p[1], mo) != Num::Ok ||
            detail::parse_int(p[2], dd) != Num::Ok || mo < 1 || mo > 12 || dd < 1 || dd > 31 || y < 1900 || y > 2200)
          fail(t0, "bad date '" + std::string(t0) + "' (expected yyyy/mm/dd)");
        detail::split(t1, ':', p);
        if (p.size() != 3 || detail::parse_int(p[0], hh) != Num::Ok || detail::parse_int(p[1], mi) != Num::Ok ||
            detail::parse_number(p[2], ss) != Num::Ok || hh < 0 || hh > 23 || mi < 0 || mi > 59 || ss < 0 || ss >= 61)
          fail(t1, "bad time '" + std::string(t1) + "' (expected hh:mm:ss.sss)");
        gpst = static_cast<double>(detail::days_from_civil(y, static_cast<unsigned>(mo), static_cast<unsigned>(dd)) -
                                   gps_epoch_day) *
                   86400.0 +
               static_cast<double>(hh * 3600 + mi * 60) + ss;
      } else {
        std::int64_t week = 0;
        double tow = 0.0;
        if (detail::parse_int(t0, week) != Num::Ok || week < 0) fail(t0, "bad GPS week '" + std::string(t0) + "'");
        if (detail::parse_number(t1, tow) != Num::Ok || tow < 0 || tow > 604800.5)
          fail(t1, "bad time of week '" + std::string(t1) + "'");
        gpst = static_cast<double>(week) * 604800.0 + tow;
      }
      if (L.label == kJst) gpst -= 9 * 3600.0;
      if (L.label != kGpst) gpst += opt.leap_seconds;  // UTC -> GPST
      struct {
        double time = 0.0, lat = kNaN, lon = kNaN, h = kNaN;
        int q = 0;
        Vec3 v_t;
        Mat3 P_t, Pv_t;
      } r;
      switch (opt.time_scale) {
        case GpsTimeScale::GpsSeconds: r.time = gpst; break;
        case GpsTimeScale::GpstUnix: r.time = gpst + detail::kGpsUnixOffset; break;
        case GpsTimeScale::UtcUnix: r.time = gpst + detail::kGpsUnixOffset - opt.leap_seconds; break;
      }
      // Position.
      if (L.kind == PosKind::LlhDms) {
        for (int a = 0; a < 2; ++a) {
          const int i = L.pos[a];
          const double dg = number(i, true, "degrees"), mn = number(i + 1, true, "minutes"),
                       sc = number(i + 2, true, "seconds");
          const bool neg = detail::trim(tok[static_cast<std::size_t>(i)]).front() == '-';
          if (mn < 0 || mn >= 60 || sc < 0 || sc >= 60) fail(tok[static_cast<std::size_t>(i)], "bad d m s angle");
          const double v = (std::abs(dg) + mn / 60.0 + sc / 3600.0) * kDeg;
          (a == 0 ? r.lat : r.lon) = neg ? -v : v;
        }
        r.h = number(L.pos[2], true, "height");
      } else if (L.kind == PosKind::LlhDeg) {
        r.lat = number(L.pos[0], true, "latitude") * kDeg;
        r.lon = number(L.pos[1], true, "longitude") * kDeg;
        r.h = number(L.pos[2], true, "height");
      } else {
        const Vec3 x(number(L.pos[0], true, "x"), number(L.pos[1], true, "y"), number(L.pos[2], true, "z"));
        const earth::Geodetic g = earth::geodetic_from_ecef(x);
        r.lat = g.lat, r.lon = g.lon, r.h = g.h;
      }
      const double qd = number(L.q, true, "Q");
      // Range first: converting a double outside int's range is undefined behaviour (found by fuzz_rtklib_pos).
      if (!(qd >= 0 && qd <= 7) || qd != std::floor(qd)) fail(tok[static_cast<std::size_t>(L.q)], "bad solution quality Q");
      r.q = static_cast<int>(qd);
      // Covariances (symmetric 3x3 from the 6 signed square roots).
      auto cov = [&](const int* idx, Mat3& P) {
        double s[6];
        for (int k = 0; k < 6; ++k) s[k] = number(idx[k], false, "standard deviation");
        P << s[0] * s[0], sq_signed(s[3]), sq_signed(s[5]),  //
            sq_signed(s[3]), s[1] * s[1], sq_signed(s[4]),   //
            sq_signed(s[5]), sq_signed(s[4]), s[2] * s[2];
      };
      Mat3 P, Pv;
      cov(L.sd, P);
      cov(L.sdv, Pv);
      Vec3 v(number(L.vel[0], false, "velocity"), number(L.vel[1], false, "velocity"),
             number(L.vel[2], false, "velocity"));
      if (L.kind == PosKind::Xyz) {
        const Mat3 C = earth::C_e_t(r.lat, r.lon);  // NED -> ECEF
        r.P_t = C.transpose() * P * C;
        r.Pv_t = C.transpose() * Pv * C;
        r.v_t = C.transpose() * v;
      } else {
        // llh files hold ENU-derived n, e, u: reorder to NED (d = -u; the n-u / e-u covariances change sign).
        r.v_t = Vec3(v.x(), v.y(), -v.z());
        const Mat3 S = Vec3(1.0, 1.0, -1.0).asDiagonal();
        r.P_t = S * P * S;
        r.Pv_t = S * Pv * S;
      }
      if (r.q < 1 || r.q > opt.max_q) {
        ++st.skipped_filtered;
        continue;
      }
      GnssFix fix = make_fix(r.time, r.lat, r.lon, r.h, r.P_t, r.v_t, r.Pv_t);
      // The readers' one range check and wrap (latitude in [-90, 90], longitude in [-180, 360) wrapped to
      // [-180, 180)); this reader had its own, which let -305 deg through (found by fuzz_rtklib_pos).
      if (const std::string why = detail::check_fix(fix); !why.empty())
        fail(tok[static_cast<std::size_t>(L.pos[0])], why);
      out.push_back(fix);
      if (vel) vel->push_back(r.v_t);
    } catch (const InputError&) {
      if (!last) throw;
      ++st.skipped_partial;
      warn.add("malformed last line skipped (truncated solution?)", cur.line_number());
    }
  }
  if (st.skipped_filtered)
    warn.add(std::to_string(st.skipped_filtered) + " solutions with Q > " + std::to_string(opt.max_q) + " skipped", 0);
  // Sort (stable; only when needed) and drop exact time duplicates, keeping the velocities aligned.
  const auto by_time = [](const GnssFix& a, const GnssFix& b) { return a.time < b.time; };
  if (!std::is_sorted(out.begin(), out.end(), by_time)) {
    std::vector<std::size_t> idx(out.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return out[a].time < out[b].time; });
    std::vector<GnssFix> o2;
    o2.reserve(out.size());
    for (std::size_t i : idx) o2.push_back(out[i]);
    out = std::move(o2);
    if (vel) {
      std::vector<Vec3> v2;
      v2.reserve(vel->size());
      for (std::size_t i : idx) v2.push_back((*vel)[i]);
      *vel = std::move(v2);
    }
  }
  std::size_t w = 0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (w > 0 && out[w - 1].time == out[i].time) {
      ++st.skipped_duplicate;
      continue;
    }
    if (w != i) {
      out[w] = out[i];
      if (vel) (*vel)[w] = (*vel)[i];
    }
    ++w;
  }
  out.resize(w);
  if (vel) vel->resize(w);
  if (st.skipped_duplicate) warn.add(std::to_string(st.skipped_duplicate) + " duplicate epochs dropped", 0);
  warn.flush(path, st.warnings);
}

}  // namespace

ImportResult read_rtklib_pos(const std::string& path, const RtklibPosOptions& opt) {
  ImportResult res;
  parse_pos(path, opt, res.stats, res.gnss.fixes, nullptr);
  if (opt.decimate_hz > 0.0) res.gnss.fixes = decimate_fixes(res.gnss.fixes, opt.decimate_hz);
  res.stats.gnss = res.gnss.fixes.size();
  return res;
}

std::vector<TruthSample> read_rtklib_pos_truth(const std::string& path, const RtklibPosOptions& opt) {
  ImportStats st;
  std::vector<GnssFix> fx;
  std::vector<Vec3> vel;
  parse_pos(path, opt, st, fx, &vel);
  std::vector<TruthSample> out;
  out.reserve(fx.size());
  for (std::size_t i = 0; i < fx.size(); ++i) {
    TruthSample t;
    t.time = fx[i].time;
    t.lat = fx[i].lat;
    t.lon = fx[i].lon;
    t.alt = fx[i].alt;
    t.v_tb_t = vel[i];  // NaN when the file has no velocity columns
    t.roll = t.pitch = t.yaw = kNaN;
    out.push_back(t);
  }
  return out;
}

}  // namespace phonenav::io
