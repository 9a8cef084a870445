#include "phonenav/run.hpp"

#include "phonenav/run_stream.hpp"

namespace phonenav {

RunResult run_filter(const ImuSeries& imu, const GnssSeries& gnss, const FilterConfig& cfg, const RunOptions& opt,
                     const std::function<void(const NavEpoch&)>& sink) {
  SeriesSource src{imu.samples};
  return run_filter_stream(src, gnss, cfg, opt, sink);
}

}  // namespace phonenav
