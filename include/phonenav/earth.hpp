// WGS-84 Earth model for the local-level NED mechanization.
//
// Radii of curvature (Groves eq. 2.105/2.106):  R_N = a(1-e^2)/(1-e^2 sin^2 L)^1.5  (meridian),
//                                               R_E = a/sqrt(1-e^2 sin^2 L)         (transverse).
// Earth rate in t (NED):     omega_ie_t = Omega [cos L, 0, -sin L].
// Transport rate in t:       omega_et_t = [v_E/(R_E+h), -v_N/(R_N+h), -v_E tan L/(R_E+h)].
// Normal gravity: GeographicLib's NormalGravity (WGS-84, Somigliana with the height correction done exactly),
// gravity = gravitation + centrifugal, resolved in NED. Units: rad, m, m/s, m/s^2.
#pragma once

#include <Eigen/Core>

#include "phonenav/so3.hpp"

namespace phonenav::earth {

constexpr double kA = 6378137.0;                   // WGS-84 semi-major axis (m)
constexpr double kF = 1.0 / 298.257223563;         // flattening
constexpr double kE2 = kF * (2.0 - kF);            // first eccentricity squared
constexpr double kOmega = 7.292115e-5;             // Earth rotation rate (rad/s)

struct Geodetic {
  double lat = 0.0;  // rad
  double lon = 0.0;  // rad
  double h = 0.0;    // m, ellipsoidal
};

struct Radii {
  double R_N = 0.0;  // meridian radius of curvature (m)
  double R_E = 0.0;  // transverse (prime vertical) radius of curvature (m)
};

Radii radii(double lat);

/// Earth rotation rate resolved in local NED.
Vec3 omega_ie_t(double lat);

/// Transport rate (rotation of the local-level frame w.r.t. e) in NED.
Vec3 omega_et_t(double lat, double h, const Vec3& v_t, const Radii& R);

/// WGS-84 normal gravity (gravitation plus centrifugal) in NED, m/s^2. Fast closed form
/// (Somigliana with second-order height terms, matching GeographicLib to < 1e-6 m/s^2 below 10 km).
Vec3 gravity_t(double lat, double h);
/// gravity_t(lat, h).z() (the same bits), without the north component's sine.
double gravity_down(double lat, double h);

/// The same via GeographicLib::NormalGravity (the reference used by tests and by the simulator).
Vec3 gravity_t_geographiclib(double lat, double h);

/// Geodetic <-> ECEF (GeographicLib::Geocentric::WGS84).
Vec3 ecef_from_geodetic(const Geodetic& g);
Geodetic geodetic_from_ecef(const Vec3& r_e);

/// Rotation from local NED at (lat, lon) to ECEF: r_e = C_e_t * r_t.
Mat3 C_e_t(double lat, double lon);

/// NED offset (m) of `p` from `origin` using the local curvature at origin (small offsets, the error-state's dr),
/// and its inverse.
Vec3 ned_offset(const Geodetic& origin, const Geodetic& p);
Geodetic offset_geodetic(const Geodetic& origin, const Vec3& dr_ned);

/// Exact NED coordinates of p in the tangent plane at origin (via ECEF), for scoring.
Vec3 ned_exact(const Geodetic& origin, const Geodetic& p);

}  // namespace phonenav::earth
