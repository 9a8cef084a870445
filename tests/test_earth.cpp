// Property tests for the WGS-84 Earth model (include/phonenav/earth.hpp, src/earth.cpp).
// Expected values come from independent sources: closed forms written here with GeographicLib's WGS-84
// constants, GeographicLib's Geodesic / LocalCartesian / Geocentric (its ENU rotation matrix) / NormalGravity::U
// (gravity in ECEF), published WGS-84 defining values, and finite differences.
#include <gtest/gtest.h>

#include <GeographicLib/Constants.hpp>
#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/Geodesic.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/NormalGravity.hpp>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <sstream>
#include <vector>

#include "phonenav/earth.hpp"

namespace {

namespace earth = phonenav::earth;
using earth::Geodetic;
using phonenav::kDeg;
using phonenav::kPi;
using phonenav::Mat3;
using phonenav::Vec3;

// ---------------------------------------------------------------------------------------------------------------
// Independent references

const double kA = GeographicLib::Constants::WGS84_a();
const double kF = GeographicLib::Constants::WGS84_f();
const double kB = kA * (1.0 - kF);  // semi-minor axis

/// Radii of curvature in the a, b form (not the e^2 form of the code).
double ref_R_N(double lat) {
  const double c = std::cos(lat), s = std::sin(lat);
  const double d = kA * kA * c * c + kB * kB * s * s;
  return kA * kA * kB * kB / (d * std::sqrt(d));
}
double ref_R_E(double lat) {
  const double c = std::cos(lat), s = std::sin(lat);
  return kA * kA / std::sqrt(kA * kA * c * c + kB * kB * s * s);
}

/// C_e_t (NED -> ECEF) from GeographicLib's ENU -> ECEF matrix: columns (north, east, -up).
Mat3 ref_C_e_t(double lat, double lon, double h = 0.0) {
  std::vector<double> M(9);
  double X, Y, Z;
  GeographicLib::Geocentric::WGS84().Forward(lat / kDeg, lon / kDeg, h, X, Y, Z, M);
  Mat3 enu;
  enu << M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8];
  Mat3 C;
  C.col(0) = enu.col(1);
  C.col(1) = enu.col(0);
  C.col(2) = -enu.col(2);
  return C;
}

Vec3 ref_ecef(double lat, double lon, double h) {
  double X, Y, Z;
  GeographicLib::Geocentric::WGS84().Forward(lat / kDeg, lon / kDeg, h, X, Y, Z);
  return {X, Y, Z};
}

/// Normal gravity (gravitation + centrifugal) in NED from NormalGravity::U in ECEF.
Vec3 ref_gravity_ned(double lat, double h) {
  const Vec3 r = ref_ecef(lat, 0.0, h);
  double gX, gY, gZ;
  GeographicLib::NormalGravity::WGS84().U(r.x(), r.y(), r.z(), gX, gY, gZ);
  return ref_C_e_t(lat, 0.0, h).transpose() * Vec3(gX, gY, gZ);
}

double uniform(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

Vec3 vee(const Mat3& S) { return {S(2, 1), S(0, 2), S(1, 0)}; }

// ---------------------------------------------------------------------------------------------------------------
// Constants and radii

TEST(Earth, ConstantsAreWgs84) {
  EXPECT_EQ(earth::kA, kA);
  EXPECT_NEAR(earth::kF, kF, 1e-18);
  EXPECT_NEAR(earth::kE2, 6.69437999014e-3, 1e-14);  // NIMA TR8350.2 first eccentricity squared
  EXPECT_EQ(earth::kOmega, 7.292115e-5);
}

TEST(Earth, RadiiMatchClosedFormsAndKnownValues) {
  for (double lat_deg = -90.0; lat_deg <= 90.0; lat_deg += 0.5) {
    const double lat = lat_deg * kDeg;
    const earth::Radii R = earth::radii(lat);
    EXPECT_NEAR(R.R_N / ref_R_N(lat), 1.0, 1e-14) << lat_deg;
    EXPECT_NEAR(R.R_E / ref_R_E(lat), 1.0, 1e-14) << lat_deg;
    EXPECT_LE(R.R_N, R.R_E * (1.0 + 1e-15)) << lat_deg;  // meridian curvature is the larger one
  }
  // Equator: R_N = b^2/a, R_E = a; pole: R_N = R_E = a^2/b (polar radius of curvature).
  EXPECT_NEAR(earth::radii(0.0).R_N, 6335439.327, 1e-3);
  EXPECT_NEAR(earth::radii(0.0).R_E, 6378137.0, 1e-6);
  EXPECT_NEAR(earth::radii(kPi / 2).R_N, 6399593.626, 1e-3);
  EXPECT_NEAR(earth::radii(-kPi / 2).R_E, 6399593.626, 1e-3);
  // Symmetric in latitude.
  EXPECT_DOUBLE_EQ(earth::radii(0.7).R_N, earth::radii(-0.7).R_N);
}

TEST(Earth, RadiiConsistentWithGeodesics) {
  // 100 m along a geodesic heading north (a meridian) changes latitude by s / R_N(mid-latitude);
  // heading east, longitude changes by s / (R_E cos lat) (the lat change is second order, see below for the
  // third-order term of the longitude).
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  const double s = 100.0;
  for (double lat_deg = -85.0; lat_deg <= 85.0; lat_deg += 5.0) {
    double lat2, lon2;
    geod.Direct(lat_deg, 10.0, 0.0, s, lat2, lon2);
    const double dlat = (lat2 - lat_deg) * kDeg;
    const double mid = 0.5 * (lat2 + lat_deg) * kDeg;
    EXPECT_NEAR(dlat * earth::radii(mid).R_N / s, 1.0, 1e-9) << lat_deg;

    geod.Direct(lat_deg, 10.0, 90.0, s, lat2, lon2);
    const double lat = lat_deg * kDeg;
    // Third-order term (a great circle heading east on a sphere: tan(dlon) = tan(sigma) / cos(lat)):
    // dlon = sigma / cos(lat) * (1 - sigma^2 tan^2(lat) / 3), sigma = s / R_E; 1e-8 at 85 deg.
    const double sigma = s / ref_R_E(lat), t = std::tan(lat);
    const double expected = 1.0 - sigma * sigma * t * t / 3.0;
    EXPECT_NEAR((lon2 - 10.0) * kDeg * earth::radii(lat).R_E * std::cos(lat) / s, expected, 1e-9) << lat_deg;
  }
}

TEST(Earth, RadiiConsistentWithLocalCartesian) {
  // A point 1 m north (east) of the origin in GeographicLib's tangent plane: its latitude (longitude) change
  // matches R_N + h (R_E + h), and ned_exact gives back (1, 0, 0) ((0, 1, 0)).
  for (double lat_deg : {-70.0, -33.0, 0.0, 12.5, 45.0, 80.0}) {
    for (double h : {0.0, 1500.0}) {
      const double lon_deg = -122.0;
      GeographicLib::LocalCartesian lc(lat_deg, lon_deg, h);
      const Geodetic o{lat_deg * kDeg, lon_deg * kDeg, h};
      const earth::Radii R = earth::radii(o.lat);
      double lat, lon, hh;

      lc.Reverse(0.0, 1.0, 0.0, lat, lon, hh);  // (east, north, up)
      const Geodetic pn{lat * kDeg, lon * kDeg, hh};
      EXPECT_NEAR((pn.lat - o.lat) * (R.R_N + h), 1.0, 1e-7) << lat_deg;
      EXPECT_LT((earth::ned_exact(o, pn) - Vec3(1, 0, 0)).norm(), 1e-8) << lat_deg;

      lc.Reverse(1.0, 0.0, 0.0, lat, lon, hh);
      const Geodetic pe{lat * kDeg, lon * kDeg, hh};
      EXPECT_NEAR((pe.lon - o.lon) * (R.R_E + h) * std::cos(o.lat), 1.0, 1e-7) << lat_deg;
      EXPECT_LT((earth::ned_exact(o, pe) - Vec3(0, 1, 0)).norm(), 1e-8) << lat_deg;

      lc.Reverse(0.0, 0.0, -1.0, lat, lon, hh);  // 1 m down
      const Geodetic pd{lat * kDeg, lon * kDeg, hh};
      EXPECT_LT((earth::ned_exact(o, pd) - Vec3(0, 0, 1)).norm(), 1e-8) << lat_deg;
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Rates

TEST(Earth, EarthRateMagnitudeAndDirection) {
  for (double lat_deg = -90.0; lat_deg <= 90.0; lat_deg += 1.0) {
    const double lat = lat_deg * kDeg;
    const Vec3 w = earth::omega_ie_t(lat);
    EXPECT_NEAR(w.norm(), 7.292115e-5, 1e-18) << lat_deg;
    EXPECT_EQ(w.y(), 0.0);
    // The spin axis is ECEF z; resolve it in NED with GeographicLib's local frame.
    const Vec3 ref = ref_C_e_t(lat, 0.3).transpose() * Vec3(0, 0, 7.292115e-5);
    EXPECT_LT((w - ref).norm(), 1e-15 * 7.292115e-5 * 10) << lat_deg;
  }
  // Northern hemisphere: the Earth rate points north and up (negative down).
  EXPECT_GT(earth::omega_ie_t(0.8).x(), 0.0);
  EXPECT_LT(earth::omega_ie_t(0.8).z(), 0.0);
}

TEST(Earth, TransportRateClosedCases) {
  const double h = 1000.0, v = 100.0;
  // East along the equator: the frame turns about the Earth's axis (= north there) at v / (a + h).
  Vec3 w = earth::omega_et_t(0.0, h, Vec3(0, v, 0), earth::radii(0.0));
  EXPECT_NEAR(w.x(), v / (kA + h), 1e-18);
  EXPECT_NEAR(w.y(), 0.0, 1e-20);
  EXPECT_NEAR(w.z(), 0.0, 1e-20);
  // North along the equator: rotation about -east at v / (b^2/a + h).
  w = earth::omega_et_t(0.0, h, Vec3(v, 0, 0), earth::radii(0.0));
  EXPECT_NEAR(w.x(), 0.0, 1e-20);
  EXPECT_NEAR(w.y(), -v / (kB * kB / kA + h), 1e-18);
  EXPECT_NEAR(w.z(), 0.0, 1e-20);
  // At rest, or moving only vertically, the frame does not turn.
  EXPECT_EQ(earth::omega_et_t(0.5, h, Vec3(0, 0, -3), earth::radii(0.5)).norm(), 0.0);
}

TEST(Earth, TransportRateMatchesFiniteDifferenceOfTheFrame) {
  // dC_e_t/dt = C_e_t [omega_et_t]x with lat' = v_N/(R_N+h), lon' = v_E/((R_E+h) cos lat), frame from GeographicLib.
  std::mt19937_64 rng(21);
  for (int i = 0; i < 200; ++i) {
    const double lat = uniform(rng, -80, 80) * kDeg, lon = uniform(rng, -180, 180) * kDeg;
    const double h = uniform(rng, -100, 9000);
    const Vec3 v(uniform(rng, -60, 60), uniform(rng, -60, 60), uniform(rng, -5, 5));
    const double latd = v.x() / (ref_R_N(lat) + h), lond = v.y() / ((ref_R_E(lat) + h) * std::cos(lat));
    const double dt = 1e-2;
    const Mat3 Cp = ref_C_e_t(lat + latd * dt, lon + lond * dt), Cm = ref_C_e_t(lat - latd * dt, lon - lond * dt);
    const Mat3 S = ref_C_e_t(lat, lon).transpose() * (Cp - Cm) / (2 * dt);
    const Vec3 ref = vee(0.5 * (S - S.transpose()));
    const Vec3 w = earth::omega_et_t(lat, h, v, earth::radii(lat));
    EXPECT_LT((w - ref).norm(), 1e-6 * ref.norm() + 1e-15) << "lat " << lat / kDeg << " v " << v.transpose();
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Gravity

TEST(Earth, GeographicLibGravityMatchesNormalPotentialGradient) {
  // gravity_t_geographiclib against the gradient of the normal potential in ECEF, rotated independently.
  for (double lat_deg = -90.0; lat_deg <= 90.0; lat_deg += 3.0) {
    for (double h : {-100.0, 0.0, 3000.0, 9000.0}) {
      const Vec3 g = earth::gravity_t_geographiclib(lat_deg * kDeg, h);
      const Vec3 ref = ref_gravity_ned(lat_deg * kDeg, h);
      EXPECT_LT((g - ref).norm(), 1e-11) << lat_deg << " " << h << ": " << g.transpose() << " vs "
                                         << ref.transpose();
    }
  }
}

TEST(Earth, FastGravityMatchesGeographicLib) {
  double worst = 0.0;
  for (double lat_deg = -89.0; lat_deg <= 89.0; lat_deg += 0.5) {
    for (double h : {-100.0, 0.0, 100.0, 500.0, 1000.0, 2000.0, 3500.0, 5000.0, 7000.0, 9000.0}) {
      const double lat = lat_deg * kDeg;
      const Vec3 g = earth::gravity_t(lat, h);
      const Vec3 ref = earth::gravity_t_geographiclib(lat, h);
      const double err = (g - ref).norm();
      worst = std::max(worst, err);
      EXPECT_LT(err, 1e-5) << lat_deg << " deg, " << h << " m: " << g.transpose() << " vs " << ref.transpose();
      EXPECT_EQ(g.y(), 0.0);
    }
  }
  std::ostringstream os;
  os << std::scientific << worst;
  ::testing::Test::RecordProperty("worst_gravity_error_mps2", os.str());
}

TEST(Earth, GravityMagnitudeAtEquatorAndPoles) {
  // WGS-84 normal gravity on the ellipsoid (NIMA TR8350.2): equator 9.7803253359, poles 9.8321849378 m/s^2.
  for (auto g : {earth::gravity_t(0.0, 0.0), earth::gravity_t_geographiclib(0.0, 0.0)}) {
    EXPECT_NEAR(g.norm(), 9.7803253359, 1e-8);
    EXPECT_NEAR(g.z(), 9.7803253359, 1e-8);  // pointing down
  }
  for (double lat : {kPi / 2, -kPi / 2}) {
    for (auto g : {earth::gravity_t(lat, 0.0), earth::gravity_t_geographiclib(lat, 0.0)}) {
      EXPECT_NEAR(g.norm(), 9.8321849378, 1e-8);
      EXPECT_GT(g.z(), 9.83);
    }
  }
  // Somigliana at 45 deg (independent closed form with the published constants).
  const double s2 = 0.5;
  const double ref45 = 9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - 6.69437999014e-3 * s2);
  EXPECT_NEAR(earth::gravity_t(kPi / 4, 0.0).norm(), ref45, 1e-9);
}

TEST(Earth, GravityFreeAirGradient) {
  // Normal free-air gradient ~0.3086 mGal/m = 3.086e-6 s^-2 (varies ~0.1 % with latitude).
  for (double lat_deg : {0.0, 30.0, 45.0, 60.0, 89.0}) {
    const double lat = lat_deg * kDeg;
    for (auto f : {&earth::gravity_t, &earth::gravity_t_geographiclib}) {
      const double grad = (f(lat, 0.0).z() - f(lat, 1000.0).z()) / 1000.0;
      EXPECT_NEAR(grad, 3.086e-6, 0.01e-6) << lat_deg;
    }
  }
  // On the ellipsoid normal gravity is along the ellipsoid normal: no north component.
  EXPECT_NEAR(earth::gravity_t(0.7, 0.0).x(), 0.0, 1e-15);
  EXPECT_NEAR(earth::gravity_t_geographiclib(0.7, 0.0).x(), 0.0, 1e-12);
}

// ---------------------------------------------------------------------------------------------------------------
// ECEF, C_e_t

TEST(Earth, EcefMatchesClosedFormAndRoundTrips) {
  std::mt19937_64 rng(22);
  const double e2 = kF * (2 - kF);
  for (int i = 0; i < 2000; ++i) {
    const Geodetic g{uniform(rng, -kPi / 2, kPi / 2), uniform(rng, -kPi, kPi), uniform(rng, -1000, 100000)};
    const Vec3 r = earth::ecef_from_geodetic(g);
    const double RE = ref_R_E(g.lat);
    const Vec3 ref((RE + g.h) * std::cos(g.lat) * std::cos(g.lon), (RE + g.h) * std::cos(g.lat) * std::sin(g.lon),
                   (RE * (1 - e2) + g.h) * std::sin(g.lat));
    EXPECT_LT((r - ref).norm(), 1e-6);
    const Geodetic b = earth::geodetic_from_ecef(r);
    EXPECT_NEAR(b.lat, g.lat, 1e-12);  // ~6 um
    if (std::abs(g.lat) < 89.999 * kDeg) {
      EXPECT_NEAR(std::remainder(b.lon - g.lon, 2 * kPi), 0.0, 1e-12);
    }
    EXPECT_NEAR(b.h, g.h, 1e-6);
    // mm-level in ECEF after the round trip.
    EXPECT_LT((earth::ecef_from_geodetic(b) - r).norm(), 1e-3);
  }
}

TEST(Earth, CetIsOrthonormalAndMatchesGeographicLib) {
  std::mt19937_64 rng(23);
  for (int i = 0; i < 1000; ++i) {
    const double lat = uniform(rng, -kPi / 2, kPi / 2), lon = uniform(rng, -kPi, kPi);
    const Mat3 C = earth::C_e_t(lat, lon);
    EXPECT_LT((C.transpose() * C - Mat3::Identity()).norm(), 1e-15);
    EXPECT_NEAR(C.determinant(), 1.0, 1e-15);
    EXPECT_LT((C - ref_C_e_t(lat, lon)).norm(), 1e-15);
  }
}

TEST(Earth, CetColumnsAreFiniteDifferencesOfEcef) {
  // d r/d lat = (R_N + h) north, d r/d lon = (R_E + h) cos(lat) east, d r/d h = -down.
  std::mt19937_64 rng(24);
  const double d = 1e-6, dh = 1.0;
  for (int i = 0; i < 300; ++i) {
    const Geodetic g{uniform(rng, -89, 89) * kDeg, uniform(rng, -180, 180) * kDeg, uniform(rng, -100, 9000)};
    auto at = [&](double dlat, double dlon, double ddh) {
      return earth::ecef_from_geodetic({g.lat + dlat, g.lon + dlon, g.h + ddh});
    };
    const Vec3 dlat = (at(d, 0, 0) - at(-d, 0, 0)) / (2 * d);
    const Vec3 dlon = (at(0, d, 0) - at(0, -d, 0)) / (2 * d);
    const Vec3 dhv = (at(0, 0, dh) - at(0, 0, -dh)) / (2 * dh);
    const Mat3 C = earth::C_e_t(g.lat, g.lon);
    EXPECT_LT((dlat.normalized() - C.col(0)).norm(), 1e-8);
    EXPECT_LT((dlon.normalized() - C.col(1)).norm(), 1e-8);
    EXPECT_LT((-dhv.normalized() - C.col(2)).norm(), 1e-8);
    EXPECT_NEAR(dlat.norm() / (ref_R_N(g.lat) + g.h), 1.0, 1e-8);
    EXPECT_NEAR(dlon.norm() / ((ref_R_E(g.lat) + g.h) * std::cos(g.lat)), 1.0, 1e-8);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Local offsets

TEST(Earth, NedExactMatchesLocalCartesian) {
  std::mt19937_64 rng(25);
  for (int i = 0; i < 500; ++i) {
    const Geodetic o{uniform(rng, -85, 85) * kDeg, uniform(rng, -180, 180) * kDeg, uniform(rng, -100, 3000)};
    const Geodetic p{o.lat + uniform(rng, -0.01, 0.01), o.lon + uniform(rng, -0.01, 0.01), uniform(rng, -100, 3000)};
    GeographicLib::LocalCartesian lc(o.lat / kDeg, o.lon / kDeg, o.h);
    double x, y, z;  // east, north, up
    lc.Forward(p.lat / kDeg, p.lon / kDeg, p.h, x, y, z);
    EXPECT_LT((earth::ned_exact(o, p) - Vec3(y, x, -z)).norm(), 1e-6);
  }
  const Geodetic o{0.5, 1.0, 10.0};
  EXPECT_EQ(earth::ned_exact(o, o).norm(), 0.0);
}

TEST(Earth, NedOffsetRoundTrip) {
  std::mt19937_64 rng(26);
  for (int i = 0; i < 2000; ++i) {
    const Geodetic o{uniform(rng, -89, 89) * kDeg, uniform(rng, -180, 180) * kDeg, uniform(rng, -100, 9000)};
    const Vec3 dr(uniform(rng, -1000, 1000), uniform(rng, -1000, 1000), uniform(rng, -300, 300));
    const Geodetic p = earth::offset_geodetic(o, dr);
    EXPECT_GT(p.lon, -kPi);
    EXPECT_LE(p.lon, kPi);
    EXPECT_LT((earth::ned_offset(o, p) - dr).norm(), 1e-6) << dr.transpose();
    // And the other way round: a geodetic point -> offset -> the same point.
    const Geodetic q = earth::offset_geodetic(o, earth::ned_offset(o, p));
    EXPECT_NEAR(q.lat, p.lat, 1e-13);
    EXPECT_NEAR(std::remainder(q.lon - p.lon, 2 * kPi), 0.0, 1e-12);
    EXPECT_NEAR(q.h, p.h, 1e-9);
  }
  // The error-state definition: lat = lat0 + dr_n/(R_N+h0), lon = lon0 + dr_e/((R_E+h0) cos lat0), h = h0 - dr_d.
  const Geodetic o{0.6, -2.0, 250.0};
  const Geodetic p = earth::offset_geodetic(o, Vec3(10, 20, 30));
  EXPECT_NEAR(p.lat, 0.6 + 10 / (ref_R_N(0.6) + 250), 1e-15);
  EXPECT_NEAR(p.lon, -2.0 + 20 / ((ref_R_E(0.6) + 250) * std::cos(0.6)), 1e-15);
  EXPECT_NEAR(p.h, 220.0, 1e-12);
}

TEST(Earth, NedOffsetAcrossTheAntimeridian) {
  const Geodetic o{0.3, (180.0 - 1e-4) * kDeg, 0.0};
  const Vec3 dr(50.0, 1000.0, 0.0);  // 1 km east crosses lon = 180 deg
  const Geodetic p = earth::offset_geodetic(o, dr);
  EXPECT_LT(p.lon, 0.0);  // wrapped to the western side
  EXPECT_LT((earth::ned_offset(o, p) - dr).norm(), 1e-6);
  EXPECT_LT((earth::ned_offset(o, p) - earth::ned_exact(o, p)).norm(), 1e-3 * dr.norm());
  const Geodetic o2{0.3, -kPi + 1e-6, 0.0};  // and westward across it
  const Geodetic p2 = earth::offset_geodetic(o2, Vec3(0, -500, 0));
  EXPECT_GT(p2.lon, 0.0);
  EXPECT_LT((earth::ned_offset(o2, p2) - Vec3(0, -500, 0)).norm(), 1e-6);
}

TEST(Earth, NedOffsetAgreesWithExactForOneKilometre) {
  // The curvature-based offset and the exact tangent-plane coordinates differ at second order,
  // ~ d^2 (1 + tan|lat|) / (2 R), i.e. < 1e-3 relative for 1 km up to |lat| = 80 deg.
  std::mt19937_64 rng(27);
  for (int i = 0; i < 3000; ++i) {
    const Geodetic o{uniform(rng, -80, 80) * kDeg, uniform(rng, -180, 180) * kDeg, uniform(rng, -100, 9000)};
    const double az = uniform(rng, -kPi, kPi);
    for (double dist : {1000.0, 100.0}) {
      const Vec3 dr(dist * std::cos(az), dist * std::sin(az), uniform(rng, -0.1, 0.1) * dist);
      const Geodetic p = earth::offset_geodetic(o, dr);
      const double rel = (earth::ned_offset(o, p) - earth::ned_exact(o, p)).norm() / dr.norm();
      EXPECT_LT(rel, dist * 1e-6) << "lat " << o.lat / kDeg << " dist " << dist;  // 1e-3 at 1 km, 1e-4 at 100 m
    }
  }
}

TEST(Earth, GravityDownIsGravityTsDownComponent) {
  // The same bits (one function computes both): the handling detector uses gravity_down per epoch.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> lat(-1.6, 1.6), h(-500.0, 9000.0);
  for (int i = 0; i < 100000; ++i) {
    const double la = lat(rng), hh = i % 3 ? h(rng) : std::round(h(rng));
    const double a = earth::gravity_t(la, hh).z(), b = earth::gravity_down(la, hh);
    ASSERT_EQ(std::memcmp(&a, &b, sizeof a), 0) << la << " " << hh;
  }
}

}  // namespace
