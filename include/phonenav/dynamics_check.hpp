// Checks of the vehicle-frame dynamics (vehicle_dynamics.hpp) against an independent reference on real drives:
// acc_lon against the time derivative of a wheel / CAN speed (docs/vehicle_dynamics.md, "Results"). One
// implementation for the test (tests/test_vehicle_dynamics.cpp) and the field study (studies/field.hpp, into
// docs/results.md).
//
// Method (both signals smoothed the same way, 1 s):
//  * the reference speed is averaged over whole 1-s bins [k-1, k) and [k, k+1) (k integer seconds of the trip's time
//    base, inside the speed record); its derivative at k is the difference of the two bin means over 1 s;
//  * that difference of 1-s means of speed is exactly a triangular-weighted mean of the acceleration over
//    [k-1, k+1) (weight 1 - |t - k|), so acc_lon gets that same weighted mean over its epochs in [k-1, k+1);
//  * a second k is compared when both bins hold speed samples and the epochs cover [k-1, k+1) with no gap above
//    max_gap_s and acc_lon computed at all of them (the filter initialized); it counts as *trusted* when every
//    epoch is (dynamics_trusted: status nav, i.e. the mount converged, no IMU gap).
// Statistics over the compared seconds: Pearson correlation, RMS and mean of acc_lon - d(speed)/dt.
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "phonenav/navigator.hpp"
#include "phonenav/types.hpp"

namespace phonenav {

/// One filter epoch as the check sees it.
struct AccLonSample {
  double time = 0.0;     ///< s
  double acc_lon = kNaN; ///< m/s^2; NaN where the dynamics are not computed (before initialization)
  bool trusted = false;  ///< dynamics_trusted(e) (events.hpp)
};
/// acc_lon where the filter is initialized and the dynamics valid, else NaN; trusted = dynamics_trusted(e).
AccLonSample acc_lon_sample(const NavEpoch& e);

struct SpeedDerivativeStats {
  long seconds = 0;           ///< compared seconds (one per k)
  double correlation = kNaN;  ///< Pearson, acc_lon vs d(speed)/dt
  double rms_diff = kNaN;     ///< m/s^2, RMS of acc_lon - d(speed)/dt
  double mean_diff = kNaN;    ///< m/s^2, mean of acc_lon - d(speed)/dt
};

struct SpeedDerivativeComparison {
  struct Pair {
    double time;   ///< k, s
    double a_ref;  ///< d(speed)/dt from the bin means, m/s^2
    double a_est;  ///< triangular-weighted mean of acc_lon, m/s^2
    bool trusted;  ///< every epoch in [k-1, k+1) trusted
  };
  std::vector<Pair> pairs;
  SpeedDerivativeStats all;      ///< every compared second (from initialization)
  SpeedDerivativeStats trusted;  ///< the trusted seconds only (mount converged)
  double a_ref_min = kNaN, a_ref_max = kNaN;  ///< range of d(speed)/dt over all compared seconds, m/s^2
  nlohmann::json to_json() const;             ///< the stats and the method, without the pairs
};

struct SpeedDerivativeOptions {
  double max_gap_s = 0.1;  ///< longest allowed gap between epochs (and at the window's ends), s
};

/// acc_lon (samples sorted by time) against the derivative of the reference speed (speed_time sorted, s; speed m/s),
/// by the method above.
SpeedDerivativeComparison compare_acc_lon_with_speed(const std::vector<AccLonSample>& est,
                                                     const std::vector<double>& speed_time,
                                                     const std::vector<double>& speed,
                                                     const SpeedDerivativeOptions& opt = {});

/// One-line description of the method (for reports).
const char* speed_derivative_method();

}  // namespace phonenav
