// WGS-84 Earth model. See include/phonenav/earth.hpp for the equations.
#include "phonenav/earth.hpp"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/NormalGravity.hpp>
#include <cmath>

namespace phonenav::earth {

Radii radii(double lat) {
  const double s = std::sin(lat);
  const double d = 1.0 - kE2 * s * s;
  const double sq = std::sqrt(d);
  return {kA * (1.0 - kE2) / (d * sq), kA / sq};
}

Vec3 omega_ie_t(double lat) { return {kOmega * std::cos(lat), 0.0, -kOmega * std::sin(lat)}; }

Vec3 omega_et_t(double lat, double h, const Vec3& v_t, const Radii& R) {
  const double re = R.R_E + h, rn = R.R_N + h;
  return {v_t.y() / re, -v_t.x() / rn, -v_t.y() * std::tan(lat) / re};
}

namespace {
/// The down component at sin(lat) = s; one function for gravity_t and gravity_down, so the two give the same bits.
[[gnu::noinline]] double gravity_down_at(double s, double h) {
  // Somigliana normal gravity on the ellipsoid, then the standard second-order free-air correction
  // (Groves eq. 2.134, 2.139, 2.140). Error vs GeographicLib well below 1e-5 m/s^2 for |h| < 10 km.
  constexpr double ge = 9.7803253359, k = 0.00193185265241, m = 0.00344978650684;
  const double s2 = s * s;
  const double g0 = ge * (1.0 + k * s2) / std::sqrt(1.0 - kE2 * s2);
  return g0 * (1.0 - 2.0 / kA * (1.0 + kF + m - 2.0 * kF * s2) * h + 3.0 * h * h / (kA * kA));
}
}  // namespace

Vec3 gravity_t(double lat, double h) {
  const double gd = gravity_down_at(std::sin(lat), h);
  const double gn = -8.08e-9 * h * std::sin(2.0 * lat);
  return {gn, 0.0, gd};
}

double gravity_down(double lat, double h) { return gravity_down_at(std::sin(lat), h); }

Vec3 gravity_t_geographiclib(double lat, double h) {
  const GeographicLib::NormalGravity& grav = GeographicLib::NormalGravity::WGS84();
  const double latd = rad2deg(lat);
  double gy, gz;  // north, up (NormalGravity is axially symmetric: no east component, no longitude)
  grav.Gravity(latd, h, gy, gz);
  return {gy, 0.0, -gz};
}

Vec3 ecef_from_geodetic(const Geodetic& g) {
  double x, y, z;
  GeographicLib::Geocentric::WGS84().Forward(rad2deg(g.lat), rad2deg(g.lon), g.h, x, y, z);
  return {x, y, z};
}

Geodetic geodetic_from_ecef(const Vec3& r) {
  double lat, lon, h;
  GeographicLib::Geocentric::WGS84().Reverse(r.x(), r.y(), r.z(), lat, lon, h);
  return {deg2rad(lat), deg2rad(lon), h};
}

Mat3 C_e_t(double lat, double lon) {
  const double sl = std::sin(lat), cl = std::cos(lat), so = std::sin(lon), co = std::cos(lon);
  Mat3 C;  // columns: north, east, down resolved in ECEF
  C << -sl * co, -so, -cl * co,  //
      -sl * so, co, -cl * so,    //
      cl, 0.0, -sl;
  return C;
}

Vec3 ned_offset(const Geodetic& o, const Geodetic& p) {
  const Radii R = radii(o.lat);
  return {(p.lat - o.lat) * (R.R_N + o.h), wrap_pi(p.lon - o.lon) * (R.R_E + o.h) * std::cos(o.lat), -(p.h - o.h)};
}

Geodetic offset_geodetic(const Geodetic& o, const Vec3& d) {
  const Radii R = radii(o.lat);
  Geodetic g;
  g.lat = o.lat + d.x() / (R.R_N + o.h);
  g.lon = wrap_pi(o.lon + d.y() / ((R.R_E + o.h) * std::cos(o.lat)));
  g.h = o.h - d.z();
  return g;
}

Vec3 ned_exact(const Geodetic& o, const Geodetic& p) {
  const Vec3 d = ecef_from_geodetic(p) - ecef_from_geodetic(o);
  return C_e_t(o.lat, o.lon).transpose() * d;
}

}  // namespace phonenav::earth
