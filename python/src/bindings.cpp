// phonenav._phonenav: the C++ library for Python (pybind11). The pure-Python package python/phonenav/ wraps these
// functions (DataFrames, config dicts, docstrings); docs/python.md is the user's page.
//
// Rules kept here:
//  * Arrays in and out without per-element Python work: input columns are read from the numpy buffers (any
//    strides) in C++, outputs are numpy arrays filled from C++ buffers.
//  * The GIL is released while the library runs (filter, simulator, readers, batch), so Python threads process
//    trips in parallel.
//  * Library errors become phonenav.InputError / ConfigError / OutputError (subclasses of phonenav.Error, itself a
//    RuntimeError) whose str() is the C++ what(), the text the CLI prints after "phonenav: input error: ".
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "phonenav/batch.hpp"
#include "phonenav/config.hpp"
#include "phonenav/error.hpp"
#include "phonenav/events.hpp"
#include "phonenav/io/atomic_file.hpp"
#include "phonenav/io/csv.hpp"
#include "phonenav/io/formats.hpp"
#include "phonenav/io/trip_formats.hpp"
#include "phonenav/nav_output.hpp"
#include "phonenav/navigator.hpp"
#include "phonenav/run_stream.hpp"
#include "phonenav/sim/simulator.hpp"
#include "phonenav/trip.hpp"

namespace py = pybind11;
using namespace phonenav;

namespace {

// ---- exceptions ---------------------------------------------------------------------------------------------------

py::object& exc_error() {
  static py::object o;
  return o;
}
py::object& exc_input() {
  static py::object o;
  return o;
}
py::object& exc_config() {
  static py::object o;
  return o;
}
py::object& exc_output() {
  static py::object o;
  return o;
}

void raise_py(const py::object& type, const char* what, const std::vector<std::pair<const char*, py::object>>& attrs) {
  py::object inst = type(py::str(what));
  for (const auto& [k, v] : attrs) inst.attr(k) = v;
  PyErr_SetObject(type.ptr(), inst.ptr());
}

void register_exceptions(py::module_& m) {
  // Created once per process (the module is imported once); the objects are kept alive by the module too.
  exc_error() = py::reinterpret_steal<py::object>(
      PyErr_NewExceptionWithDoc("phonenav.Error", "Base of every phonenav error (a RuntimeError).", PyExc_RuntimeError,
                                nullptr));
  exc_input() = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
      "phonenav.InputError",
      "Malformed or unusable input. str() is 'FILE:LINE:COL: MESSAGE'; attributes file, line, column, message.",
      exc_error().ptr(), nullptr));
  exc_config() = py::reinterpret_steal<py::object>(
      PyErr_NewExceptionWithDoc("phonenav.ConfigError", "Invalid configuration (YAML key or value, scenario).",
                                exc_error().ptr(), nullptr));
  exc_output() = py::reinterpret_steal<py::object>(PyErr_NewExceptionWithDoc(
      "phonenav.OutputError", "An output file could not be written. str() is 'PATH: MESSAGE'; attributes path, message.",
      exc_error().ptr(), nullptr));
  m.attr("Error") = exc_error();
  m.attr("InputError") = exc_input();
  m.attr("ConfigError") = exc_config();
  m.attr("OutputError") = exc_output();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      raise_py(exc_input(), e.what(),
               {{"file", py::str(e.file())},
                {"line", py::int_(e.line())},
                {"column", py::int_(e.column())},
                {"message", py::str(e.message())}});
    } catch (const ConfigError& e) {
      raise_py(exc_config(), e.what(), {});
    } catch (const io::OutputError& e) {
      raise_py(exc_output(), e.what(), {{"path", py::str(e.path())}, {"message", py::str(e.message())}});
    } catch (const Error& e) {
      raise_py(exc_error(), e.what(), {});
    }
  });
}

// ---- configuration ------------------------------------------------------------------------------------------------

/// path (a YAML file) or text (YAML, JSON is fine) or neither (defaults); filter "" keeps the config's.
FilterConfig make_config(const std::string& path, const std::string& text, const std::string& name,
                         const std::string& filter) {
  FilterConfig c = !path.empty()   ? load_config_yaml(path)
                   : !text.empty() ? config_from_yaml_string(text, name.empty() ? "<config>" : name)
                                   : default_config();
  if (filter == "aligned") c.filter = FilterKind::Aligned;
  else if (filter == "standard") c.filter = FilterKind::Standard;
  else if (!filter.empty()) throw ConfigError("filter: expected 'aligned' or 'standard', got '" + filter + "'");
  return c;
}

// ---- columns in ---------------------------------------------------------------------------------------------------

/// A table given as columns (1-D float arrays of one length, or None for an absent optional column).
struct Columns {
  std::vector<py::array_t<double, py::array::forcecast>> arrays;
  std::vector<bool> present;
  std::size_t rows = 0;

  Columns(const py::list& cols, const std::string& what) {
    bool first = true;
    for (const py::handle h : cols) {
      if (h.is_none()) {
        arrays.emplace_back();
        present.push_back(false);
        continue;
      }
      auto a = py::array_t<double, py::array::forcecast>::ensure(h);
      if (!a) throw py::type_error(what + ": columns must be float arrays");
      if (a.ndim() != 1) throw py::value_error(what + ": columns must be 1-D");
      const std::size_t n = static_cast<std::size_t>(a.shape(0));
      if (first) rows = n;
      else if (n != rows) throw py::value_error(what + ": columns of different lengths");
      first = false;
      arrays.push_back(std::move(a));
      present.push_back(true);
    }
  }
  /// Raw column access (pointer + stride in elements), usable without the GIL.
  struct View {
    const double* p = nullptr;
    std::ptrdiff_t stride = 0;
    double operator[](std::size_t i) const { return p ? p[static_cast<std::ptrdiff_t>(i) * stride] : kNaN; }
  };
  std::vector<View> views() const {
    std::vector<View> v(arrays.size());
    for (std::size_t k = 0; k < arrays.size(); ++k) {
      if (!present[k]) continue;
      v[k].p = arrays[k].data();
      v[k].stride = arrays[k].strides(0) / static_cast<std::ptrdiff_t>(sizeof(double));
    }
    return v;
  }
};

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

[[noreturn]] void fail_row(const std::string& what, std::size_t row, const std::string& col, const std::string& msg) {
  throw InputError(what, 0, 0, "row " + std::to_string(row) + ", column '" + col + "': " + msg);
}

void check_time(const std::string& what, std::size_t i, double t, double prev) {
  if (!std::isfinite(t)) fail_row(what, i, "time", "expected a finite number");
  if (i > 0 && !(t > prev))
    fail_row(what, i, "time",
             "time " + g17(t) + (t == prev ? " repeats" : " goes backwards after") + " the previous row's time " +
                 g17(prev) + "; times must increase strictly");
}

const char* kImuNames[7] = {"time", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"};
const char* kGnssNames[10] = {"time", "lat", "lon", "alt", "speed", "course", "h_acc", "v_acc", "speed_acc", "course_acc"};

/// imu.csv semantics (docs/formats.md); runs without the GIL.
ImuSeries imu_from(const std::vector<Columns::View>& c, std::size_t n, const std::string& what) {
  ImuSeries s;
  s.samples.resize(n);
  double prev = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = c[static_cast<std::size_t>(k)][i];
    check_time(what, i, v[0], prev);
    prev = v[0];
    for (int k = 1; k < 7; ++k)
      if (!std::isfinite(v[k])) fail_row(what, i, kImuNames[k], "expected a finite number, got " + g17(v[k]));
    ImuSample& x = s.samples[i];
    x.time = v[0];
    x.f_is_s = Vec3(v[1], v[2], v[3]);
    x.omega_is_s = Vec3(v[4], v[5], v[6]);
  }
  return s;
}

/// gnss.csv semantics: degrees in, radians in memory, NaN = empty.
GnssSeries gnss_from(const std::vector<Columns::View>& c, std::size_t n, const std::string& what) {
  GnssSeries s;
  s.fixes.resize(n);
  double prev = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    double v[10];
    for (int k = 0; k < 10; ++k) v[k] = c[static_cast<std::size_t>(k)][i];
    check_time(what, i, v[0], prev);
    prev = v[0];
    for (int k = 1; k < 10; ++k)
      if (std::isinf(v[k])) fail_row(what, i, kGnssNames[k], "is infinite (expected a finite number or NaN)");
    GnssFix& g = s.fixes[i];
    g.time = v[0];
    const bool has[3] = {!std::isnan(v[1]), !std::isnan(v[2]), !std::isnan(v[3])};
    if (has[0] || has[1] || has[2]) {
      for (int k = 0; k < 3; ++k)
        if (!has[k])
          fail_row(what, i, kGnssNames[1 + k],
                   "is NaN but the fix has a position: lat, lon and alt must be given together or all NaN");
      if (!(v[1] >= -90.0 && v[1] <= 90.0)) fail_row(what, i, "lat", "latitude " + g17(v[1]) + " deg is outside [-90, 90]");
      if (!(v[2] >= -180.0 && v[2] < 360.0))
        fail_row(what, i, "lon", "longitude " + g17(v[2]) + " deg is outside [-180, 360)");
      g.lat = v[1] * kDeg;
      double lon = v[2];
      if (lon >= 180.0) lon -= 360.0;
      g.lon = lon * kDeg;
      g.alt = v[3];
    }
    if (v[4] < 0.0) fail_row(what, i, "speed", "speed " + g17(v[4]) + " m/s is negative (expected >= 0 or NaN)");
    g.speed = v[4];
    g.course = v[5] * kDeg;
    for (int k = 6; k < 10; ++k)
      if (v[k] < 0.0) fail_row(what, i, kGnssNames[k], "accuracy is negative (expected >= 0 or NaN)");
    g.h_acc = v[6];
    g.v_acc = v[7];
    g.speed_acc = v[8];
    g.course_acc = v[9] * kDeg;
  }
  return s;
}

// ---- arrays out ---------------------------------------------------------------------------------------------------

/// A (rows x cols) Fortran-order float array (each column contiguous: pandas takes it without a copy).
py::array_t<double> farray(std::size_t rows, std::size_t cols) {
  return py::array_t<double, py::array::f_style>({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(cols)});
}

py::array_t<double> imu_array(const ImuSeries& s) {
  const std::size_t n = s.samples.size();
  auto a = farray(n, 7);
  double* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) {
    const ImuSample& x = s.samples[i];
    const double v[7] = {x.time, x.f_is_s(0), x.f_is_s(1), x.f_is_s(2), x.omega_is_s(0), x.omega_is_s(1), x.omega_is_s(2)};
    for (std::size_t k = 0; k < 7; ++k) p[k * n + i] = v[k];
  }
  return a;
}

/// Degrees like gnss.csv (the writer's rad2deg).
py::array_t<double> gnss_array(const GnssSeries& s) {
  const std::size_t n = s.fixes.size();
  auto a = farray(n, 10);
  double* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) {
    const GnssFix& g = s.fixes[i];
    const double v[10] = {g.time,  rad2deg(g.lat),   rad2deg(g.lon), g.alt,       g.speed, rad2deg(g.course),
                          g.h_acc, g.v_acc, g.speed_acc, rad2deg(g.course_acc)};
    for (std::size_t k = 0; k < 10; ++k) p[k * n + i] = v[k];
  }
  return a;
}

py::array_t<double> truth_array(const std::vector<TruthSample>& s) {
  const std::size_t n = s.size();
  auto a = farray(n, 14);
  double* p = a.mutable_data();
  for (std::size_t i = 0; i < n; ++i) {
    const TruthSample& t = s[i];
    const double v[14] = {t.time,        rad2deg(t.lat),   rad2deg(t.lon), t.alt,      t.v_tb_t(0),
                          t.v_tb_t(1),   t.v_tb_t(2),      rad2deg(t.roll), rad2deg(t.pitch), rad2deg(t.yaw),
                          t.acc_lon,     t.acc_lat,        t.acc_vert,     rad2deg(t.yaw_rate)};
    for (std::size_t k = 0; k < 14; ++k) p[k * n + i] = v[k];
  }
  return a;
}

py::object json_to_py(const nlohmann::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

py::dict stats_dict(const io::ImportStats& s) {
  py::dict d;
  d["records"] = s.records;
  d["imu"] = s.imu;
  d["gnss"] = s.gnss;
  d["skipped_unknown"] = s.skipped_unknown;
  d["skipped_partial"] = s.skipped_partial;
  d["skipped_checksum"] = s.skipped_checksum;
  d["skipped_invalid"] = s.skipped_invalid;
  d["skipped_filtered"] = s.skipped_filtered;
  d["skipped_duplicate"] = s.skipped_duplicate;
  d["unknown_types"] = s.unknown_types;
  d["warnings"] = s.warnings;
  return d;
}

py::tuple import_tuple(const io::ImportResult& r) {
  return py::make_tuple(imu_array(r.imu), gnss_array(r.gnss), stats_dict(r.stats));
}

// ---- run ----------------------------------------------------------------------------------------------------------

// Status text of nav.csv: status_name, plus "|imu_gap". Code = status + 5 * imu_gap.
const std::vector<std::string>& status_categories() {
  static const std::vector<std::string> c = {"uninit",         "bank",         "aligning",         "nav",
                                             "handling",       "uninit|imu_gap", "bank|imu_gap", "aligning|imu_gap",
                                             "nav|imu_gap",    "handling|imu_gap"};
  return c;
}
std::int8_t status_code(const NavEpoch& e) {
  return static_cast<std::int8_t>(static_cast<int>(e.status) + (e.imu_gap ? 5 : 0));
}

/// The speed columns (time, speed_mps) as a SpeedSeries, checked like speed.csv (InputError "speed", row).
SpeedSeries speed_from(const py::object& cols) {
  SpeedSeries s;
  if (cols.is_none()) return s;
  const Columns c(cols.cast<py::list>(), "speed");
  if (c.arrays.size() != 2 || !c.present[0] || !c.present[1]) throw py::value_error("speed: expected 2 columns");
  const auto v = c.views();
  s.time.resize(c.rows);
  s.speed.resize(c.rows);
  for (std::size_t i = 0; i < c.rows; ++i) s.time[i] = v[0][i], s.speed[i] = v[1][i];
  const io::SpeedRowProblem p = io::first_bad_speed_row(s.time, s.speed);
  if (p.row >= 0)
    throw InputError("speed", p.row + 1, 0, std::string(p.column) + ": " + p.reason + " (row " +
                                               std::to_string(p.row) + ", 0-based)");
  return s;
}

py::tuple run_impl(const py::list& imu_cols, const py::list& gnss_cols, const std::string& cfg_path,
                   const std::string& cfg_text, const std::string& cfg_name, const std::string& filter, double rate,
                   bool keep_uninitialized, bool smooth, const py::object& speed_cols) {
  const FilterConfig cfg = make_config(cfg_path, cfg_text, cfg_name, filter);
  const Columns ic(imu_cols, "imu"), gc(gnss_cols, "gnss");
  if (ic.arrays.size() != 7) throw py::value_error("imu: expected 7 columns");
  if (gc.arrays.size() != 10) throw py::value_error("gnss: expected 10 columns");
  const auto iv = ic.views(), gv = gc.views();
  const SpeedSeries speed = speed_from(speed_cols);
  const std::size_t ncol = nav_columns().size();
  std::vector<double> rows;
  std::vector<std::int8_t> codes;
  nlohmann::json summary;
  {
    py::gil_scoped_release nogil;
    const ImuSeries imu = imu_from(iv, ic.rows, "imu");
    const GnssSeries gnss = gnss_from(gv, gc.rows, "gnss");
    if (imu.samples.empty()) throw InputError("imu", 0, 0, "no IMU samples");
    rows.reserve(imu.samples.size() * ncol);
    codes.reserve(imu.samples.size());
    TripRunOptions o;
    o.output_rate_hz = rate;
    o.keep_uninitialized = keep_uninitialized;
    o.smooth = smooth;
    if (!speed.empty()) o.speed = &speed;
    summary = run_trip(imu, gnss, cfg, o, [&](const NavEpoch& e) {
                const std::size_t at = rows.size();
                rows.resize(at + ncol);
                nav_row(e, rows.data() + at);
                codes.push_back(status_code(e));
              }).summary;
  }
  const std::size_t n = codes.size();
  auto nav = farray(n, ncol);
  double* p = nav.mutable_data();
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < ncol; ++k) p[k * n + i] = rows[i * ncol + k];
  py::array_t<std::int8_t> st(static_cast<py::ssize_t>(n));
  std::copy(codes.begin(), codes.end(), st.mutable_data());
  return py::make_tuple(nav, st, status_categories(), json_to_py(summary));
}

// ---- streaming navigator ------------------------------------------------------------------------------------------

class PyNavigator {
 public:
  explicit PyNavigator(const FilterConfig& cfg) : cfg_(cfg), nav_(cfg) {}

  void push_imu(double t, const std::array<double, 3>& acc, const std::array<double, 3>& gyro) {
    ImuSample s;
    s.time = t;
    s.f_is_s = Vec3(acc[0], acc[1], acc[2]);
    s.omega_is_s = Vec3(gyro[0], gyro[1], gyro[2]);
    py::gil_scoped_release nogil;
    nav_.push_imu(s);
  }
  void push_gnss(double t, double lat_deg, double lon_deg, double alt, double speed, double course_deg, double h_acc,
                 double v_acc, double speed_acc, double course_acc_deg) {
    GnssFix g;
    g.time = t;
    if (std::isfinite(lat_deg) && std::isfinite(lon_deg) && std::isfinite(alt)) {
      g.lat = lat_deg * kDeg;
      if (lon_deg >= 180.0) lon_deg -= 360.0;
      g.lon = lon_deg * kDeg;
      g.alt = alt;
    }
    g.speed = speed;
    g.course = course_deg * kDeg;
    g.h_acc = h_acc;
    g.v_acc = v_acc;
    g.speed_acc = speed_acc;
    g.course_acc = course_acc_deg * kDeg;
    py::gil_scoped_release nogil;
    nav_.push_gnss(g);
  }
  void push_speed(double t, double speed_mps) {
    py::gil_scoped_release nogil;
    nav_.push_speed(t, speed_mps);
  }
  /// Pushes whole arrays in time order, merged as run() does (the GNSS time offset looked for ahead when nothing
  /// was pushed yet, each fix handed over at the time it describes); returns the number of IMU samples.
  std::size_t push_arrays(const py::list& imu_cols, const py::object& gnss_cols) {
    ImuSeries imu;
    GnssSeries gnss;
    tables(imu_cols, gnss_cols, imu, gnss);
    py::gil_scoped_release nogil;
    seed_time_offset_ahead(nav_, imu, gnss);
    std::size_t g = 0;
    for (const ImuSample& s : imu.samples) {
      const double d = std::max(0.0, nav_.time_offset());
      while (g < gnss.fixes.size() && gnss.fixes[g].time - d <= s.time) nav_.push_gnss(gnss.fixes[g++]);
      nav_.push_imu(s);
    }
    while (g < gnss.fixes.size()) nav_.push_gnss(gnss.fixes[g++]);
    return imu.samples.size();
  }
  /// The GNSS time offset looked for over the tables' first minutes, as run() does (before the first push; a
  /// replay that then pushes fix t once the IMU reaches t - time_offset gets run()'s rows). Returns the offset in use.
  double look_ahead(const py::list& imu_cols, const py::object& gnss_cols) {
    ImuSeries imu;
    GnssSeries gnss;
    tables(imu_cols, gnss_cols, imu, gnss);
    py::gil_scoped_release nogil;
    seed_time_offset_ahead(nav_, imu, gnss);
    return nav_.time_offset();
  }
  double time_offset() const { return nav_.time_offset(); }
  static void tables(const py::list& imu_cols, const py::object& gnss_cols, ImuSeries& imu, GnssSeries& gnss) {
    const Columns ic(imu_cols, "imu");
    if (ic.arrays.size() != 7) throw py::value_error("imu: expected 7 columns");
    std::unique_ptr<Columns> gc;
    if (!gnss_cols.is_none()) {
      gc = std::make_unique<Columns>(gnss_cols.cast<py::list>(), "gnss");
      if (gc->arrays.size() != 10) throw py::value_error("gnss: expected 10 columns");
    }
    const auto iv = ic.views();
    const auto gv = gc ? gc->views() : std::vector<Columns::View>{};
    py::gil_scoped_release nogil;
    imu = imu_from(iv, ic.rows, "imu");
    if (gc) gnss = gnss_from(gv, gc->rows, "gnss");
  }
  py::dict current() const {
    const NavEpoch& e = nav_.current();
    std::vector<double> v(nav_columns().size());
    nav_row(e, v.data());
    py::dict d;
    for (std::size_t k = 0; k < v.size(); ++k) d[py::str(nav_columns()[k])] = v[k];
    d["status"] = status_categories()[static_cast<std::size_t>(status_code(e))];
    d["gnss_update"] = e.gnss_update;
    // While handling: the event's estimated start (rows from it on belong to the event; docs/handling.md).
    d["handling_onset"] = e.handling_onset;
    return d;
  }
  py::object summary() const { return json_to_py(summary_json(nav_.summary(), nav_.current(), cfg_)); }
  bool initialized() const { return nav_.initialized(); }
  py::array_t<double> covariance() const {
    const int n = nav_.state_dim();
    const std::vector<double> c = nav_.covariance();
    // Before initialization there is no filter: an n x n array of NaN, never uninitialized memory.
    py::array_t<double> a({n, n});
    std::fill(a.mutable_data(), a.mutable_data() + static_cast<std::size_t>(n) * n, kNaN);
    if (c.size() == static_cast<std::size_t>(n) * n) std::copy(c.begin(), c.end(), a.mutable_data());
    return a;
  }
  int state_dim() const { return nav_.state_dim(); }
  std::string filter() const { return cfg_.filter == FilterKind::Aligned ? "aligned" : "standard"; }

 private:
  FilterConfig cfg_;
  Navigator nav_;
};

// ---- batch --------------------------------------------------------------------------------------------------------

py::dict spec_dict(const batch::TripSpec& t) {
  py::dict d;
  d["name"] = t.name;
  d["path"] = t.path;
  d["format"] = t.format;
  return d;
}

py::dict row_dict(const batch::TripRow& r) {
  py::dict d;
  const auto& cols = batch::batch_columns();
  const auto cells = batch::row_cells(r);
  for (std::size_t k = 0; k < cols.size(); ++k) {
    const auto& [name, kind] = cols[k];
    const batch::Cell& c = cells[k];
    if (const auto* s = std::get_if<std::string>(&c)) {
      d[py::str(name)] = *s;
      continue;
    }
    const double v = std::get<double>(c);
    if (kind == batch::CellKind::Real) d[py::str(name)] = v;
    else if (!std::isfinite(v)) d[py::str(name)] = py::none();
    else if (kind == batch::CellKind::Bool) d[py::str(name)] = py::bool_(v != 0.0);
    else d[py::str(name)] = py::int_(static_cast<long long>(v));
  }
  return d;
}

batch::TripRow row_from_dict(const py::handle& h) {
  const py::dict d = py::reinterpret_borrow<py::dict>(h);
  std::vector<batch::Cell> cells;
  for (const auto& [name, kind] : batch::batch_columns()) {
    const py::str key(name);
    if (!d.contains(key) || d[key].is_none()) {
      if (kind == batch::CellKind::Text) cells.emplace_back(std::string());
      else cells.emplace_back(kNaN);
      continue;
    }
    const py::object v = d[key];
    if (kind == batch::CellKind::Text) cells.emplace_back(py::str(v).cast<std::string>());
    else if (kind == batch::CellKind::Bool) cells.emplace_back(v.cast<bool>() ? 1.0 : 0.0);
    else cells.emplace_back(v.cast<double>());
  }
  return batch::row_from_cells(cells);
}

/// The readers' options from Python's keywords (the generic format's KEY=VALUE settings, as read_trip).
io::TripReadOptions read_options(const std::map<std::string, std::string>& generic, bool ios_standardised) {
  io::TripReadOptions o;
  for (const auto& [k, v] : generic) io::set_generic_option(o.generic, k, v);
  o.sensorlogger.ios_standardised = ios_standardised;
  return o;
}

batch::DiscoverOptions discover_options(const std::string& format, const std::string& pattern) {
  batch::DiscoverOptions d;
  d.format = format;
  if (!pattern.empty()) d.pattern = pattern;
  return d;
}

batch::TripOptions trip_options(const std::string& cfg_path, const std::string& cfg_text, const std::string& cfg_name,
                                const std::string& filter, double rate, bool resume, bool events,
                                const std::string& ev_path, const std::string& ev_text, const std::string& ev_name) {
  batch::TripOptions o;
  o.config = make_config(cfg_path, cfg_text, cfg_name, filter);
  o.output_rate_hz = rate;
  o.resume = resume;
  o.detect_events = events;
  if (!ev_path.empty()) o.events = load_event_config_yaml(ev_path);
  else if (!ev_text.empty()) o.events = event_config_from_yaml_string(ev_text, ev_name.empty() ? "<events>" : ev_name);
  return o;
}

}  // namespace

PYBIND11_MODULE(_phonenav, m) {
  m.doc() = "phonenav C++ core (use the phonenav package, not this module)";
  m.attr("__version__") = PHONENAV_VERSION;
  register_exceptions(m);

  m.def("nav_columns", &nav_columns, "The numeric nav.csv columns, in order (the text column 'status' follows).");
  m.def("status_categories", &status_categories);
  m.def(
      "config_yaml",
      [](const std::string& path, const std::string& text, const std::string& name, const std::string& filter) {
        return config_to_yaml(make_config(path, text, name, filter));
      },
      py::arg("path") = "", py::arg("text") = "", py::arg("name") = "", py::arg("filter") = "");

  m.def(
      "events_config_yaml",
      [](const std::string& path, const std::string& text, const std::string& name) {
        const EventConfig c = !path.empty()   ? load_event_config_yaml(path)
                              : !text.empty() ? event_config_from_yaml_string(text, name.empty() ? "<events>" : name)
                                              : default_event_config();
        return event_config_to_yaml(c);
      },
      py::arg("path") = "", py::arg("text") = "", py::arg("name") = "");

  m.def("run", &run_impl, py::arg("imu"), py::arg("gnss"), py::arg("config_path") = "", py::arg("config_text") = "",
        py::arg("config_name") = "", py::arg("filter") = "", py::arg("rate") = 0.0,
        py::arg("keep_uninitialized") = true, py::arg("smooth") = false, py::arg("speed") = py::none());
  m.attr("smooth") = true;  // the smoother is built in: run(..., smooth=True) (python/tests check for it)

  m.def(
      "simulate",
      [](const std::string& path, const std::string& text, std::uint64_t seed, bool perfect, double duration) {
        sim::SimOutput out;
        {
          py::gil_scoped_release nogil;
          sim::Scenario sc = !path.empty()   ? sim::load_scenario_yaml(path)
                             : !text.empty() ? sim::scenario_from_yaml_string(text)
                                             : sim::default_scenario();
          if (perfect) sc.perfect_sensors = true;
          if (duration > 0) sc.duration_s = duration;
          out = sim::simulate(sc, seed);
        }
        return py::make_tuple(imu_array(out.imu), gnss_array(out.gnss), truth_array(out.truth),
                              json_to_py(out.scenario_json));
      },
      py::arg("path") = "", py::arg("text") = "", py::arg("seed") = 1, py::arg("perfect_sensors") = false,
      py::arg("duration") = 0.0);

  // ---- readers (arrays in the CSV units) ----
  m.def(
      "read_imu_csv",
      [](const std::string& path, bool unsorted) {
        ImuSeries s;
        {
          py::gil_scoped_release nogil;
          s = io::read_imu_csv(path, io::ReadOptions{unsorted});
        }
        return imu_array(s);
      },
      py::arg("path"), py::arg("allow_unsorted") = false);
  m.def(
      "read_gnss_csv",
      [](const std::string& path, bool unsorted) {
        GnssSeries s;
        {
          py::gil_scoped_release nogil;
          s = io::read_gnss_csv(path, io::ReadOptions{unsorted});
        }
        return gnss_array(s);
      },
      py::arg("path"), py::arg("allow_unsorted") = false);
  m.def(
      "read_truth_csv",
      [](const std::string& path, bool unsorted) {
        std::vector<TruthSample> s;
        {
          py::gil_scoped_release nogil;
          s = io::read_truth_csv(path, io::ReadOptions{unsorted});
        }
        return truth_array(s);
      },
      py::arg("path"), py::arg("allow_unsorted") = false);
  m.def(
      "read_gnsslogger",
      [](const std::string& path, const std::string& provider, const std::string& time_base, bool uncal) {
        io::GnssLoggerOptions o;
        o.provider = provider;
        if (time_base == "utc_unix") o.time_base = io::GnssLoggerTimeBase::UtcUnix;
        else if (time_base != "elapsed_realtime")
          throw ConfigError("time_base: expected 'elapsed_realtime' or 'utc_unix', got '" + time_base + "'");
        o.prefer_uncalibrated = uncal;
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_gnsslogger(path, o);
        }
        return import_tuple(r);
      },
      py::arg("path"), py::arg("provider") = "gps", py::arg("time_base") = "elapsed_realtime",
      py::arg("prefer_uncalibrated") = true);
  m.def(
      "read_nmea",
      [](const std::string& path, const std::string& time_base, bool strict, double uere_m) {
        io::NmeaOptions o;
        if (time_base == "utc_unix") o.time_base = io::NmeaTimeBase::UtcUnix;
        else if (time_base == "gps_seconds") o.time_base = io::NmeaTimeBase::GpsSeconds;
        else if (time_base != "seconds_of_day")
          throw ConfigError("time_base: expected 'seconds_of_day', 'utc_unix' or 'gps_seconds', got '" + time_base + "'");
        o.strict = strict;
        o.uere_m = uere_m;
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_nmea(path, o);
        }
        return import_tuple(r);
      },
      py::arg("path"), py::arg("time_base") = "seconds_of_day", py::arg("strict") = false, py::arg("uere_m") = 0.0);
  auto time_scale = [](const std::string& s) {
    if (s == "gps_seconds") return io::GpsTimeScale::GpsSeconds;
    if (s == "gpst_unix") return io::GpsTimeScale::GpstUnix;
    if (s == "utc_unix") return io::GpsTimeScale::UtcUnix;
    throw ConfigError("time_scale: expected 'gps_seconds', 'gpst_unix' or 'utc_unix', got '" + s + "'");
  };
  m.def(
      "read_rtklib_pos",
      [time_scale](const std::string& path, const std::string& ts, int max_q, double decimate_hz) {
        io::RtklibPosOptions o;
        o.time_scale = time_scale(ts);
        o.max_q = max_q;
        o.decimate_hz = decimate_hz;
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_rtklib_pos(path, o);
        }
        return import_tuple(r);
      },
      py::arg("path"), py::arg("time_scale") = "gps_seconds", py::arg("max_q") = 6, py::arg("decimate_hz") = 0.0);
  m.def(
      "read_comma2k19",
      [](const std::string& dir, const std::string& gnss, double decimate_hz) {
        io::Comma2k19Options o;
        if (gnss == "qcom") o.gnss = io::Comma2k19Gnss::Qcom;
        else if (gnss != "ublox") throw ConfigError("gnss: expected 'ublox' or 'qcom', got '" + gnss + "'");
        o.decimate_hz = decimate_hz;
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_comma2k19(dir, o);
        }
        return import_tuple(r);
      },
      py::arg("dir"), py::arg("gnss") = "ublox", py::arg("decimate_hz") = 0.0);
  m.def(
      "read_rtklibexplorer",
      [time_scale](const std::string& dir, const std::string& ts, double decimate_hz) {
        io::RtklibExplorerOptions o;
        o.time_scale = time_scale(ts);
        o.gnss_decimate_hz = decimate_hz;
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_rtklibexplorer(dir, o);
        }
        return import_tuple(r);
      },
      py::arg("dir"), py::arg("time_scale") = "gps_seconds", py::arg("gnss_decimate_hz") = 0.0);

  // ---- any trip format (io/trip_formats.hpp: the table phonenav run --format and batch use) ----
  m.def("trip_formats", [] {
    std::vector<std::string> n;
    for (const auto& f : io::trip_formats()) n.push_back(f.name);
    return n;
  });
  m.def("detect_trip_format", [](const std::string& path) { return io::detect_trip_format(path); }, py::arg("path"));
  m.def(
      "read_trip",
      [](const std::string& format, const std::string& imu, const std::string& gnss,
         const std::map<std::string, std::string>& generic, bool ios_standardised) {
        const io::TripReadOptions o = read_options(generic, ios_standardised);
        io::ImportResult r;
        {
          py::gil_scoped_release nogil;
          r = io::read_trip(format, imu, gnss, o);
        }
        return import_tuple(r);
      },
      py::arg("format"), py::arg("imu"), py::arg("gnss") = "", py::arg("generic") = std::map<std::string, std::string>{},
      py::arg("ios_standardised") = false);
  m.def(
      "read_trip_truth",
      [](const std::string& format, const std::string& path) {
        std::vector<TruthSample> t;
        {
          py::gil_scoped_release nogil;
          t = io::read_trip_truth(format, path);
        }
        return truth_array(t);
      },
      py::arg("format"), py::arg("path"));

  // ---- writers: columns written as given (shortest round-trip text, NaN empty, atomic) ----
  m.def(
      "write_csv",
      [](const std::string& path, const std::vector<std::string>& names, const py::list& cols) {
        const Columns c(cols, path);
        if (c.arrays.size() != names.size()) throw py::value_error("write_csv: one name per column");
        for (bool p : c.present)
          if (!p) throw py::value_error("write_csv: None column");
        const auto v = c.views();
        py::gil_scoped_release nogil;
        io::CsvWriter w(path);
        w.write_header(names);
        std::vector<double> row(names.size());
        for (std::size_t i = 0; i < c.rows; ++i) {
          for (std::size_t k = 0; k < row.size(); ++k) row[k] = v[k][i];
          w.row(row);
        }
        w.commit();
      },
      py::arg("path"), py::arg("names"), py::arg("columns"));

  py::class_<PyNavigator>(m, "Navigator")
      .def(py::init([](const std::string& path, const std::string& text, const std::string& name,
                       const std::string& filter) { return PyNavigator(make_config(path, text, name, filter)); }),
           py::arg("config_path") = "", py::arg("config_text") = "", py::arg("config_name") = "",
           py::arg("filter") = "")
      .def("push_imu", &PyNavigator::push_imu, py::arg("t"), py::arg("acc"), py::arg("gyro"))
      .def("push_gnss", &PyNavigator::push_gnss, py::arg("t"), py::arg("lat_deg"), py::arg("lon_deg"), py::arg("alt"),
           py::arg("speed") = kNaN, py::arg("course_deg") = kNaN, py::arg("h_acc") = kNaN, py::arg("v_acc") = kNaN,
           py::arg("speed_acc") = kNaN, py::arg("course_acc_deg") = kNaN)
      .def("push_speed", &PyNavigator::push_speed, py::arg("t"), py::arg("speed_mps"))
      .def("push_arrays", &PyNavigator::push_arrays, py::arg("imu"), py::arg("gnss") = py::none())
      .def("look_ahead", &PyNavigator::look_ahead, py::arg("imu"), py::arg("gnss") = py::none())
      .def_property_readonly("time_offset", &PyNavigator::time_offset)
      .def("current", &PyNavigator::current)
      .def("summary", &PyNavigator::summary)
      .def("covariance", &PyNavigator::covariance)
      .def_property_readonly("initialized", &PyNavigator::initialized)
      .def_property_readonly("state_dim", &PyNavigator::state_dim)
      .def_property_readonly("filter", &PyNavigator::filter);

  // ---- batch ----
  m.def("batch_columns", [] {
    std::vector<std::string> n;
    for (const auto& c : batch::batch_columns()) n.push_back(c.first);
    return n;
  });
  m.def(
      "discover_trips",
      [](const std::string& input_dir, const std::string& exclude, const std::string& format,
         const std::string& pattern) {
        std::vector<batch::TripSpec> t;
        {
          py::gil_scoped_release nogil;
          t = batch::discover_trips(input_dir, exclude, discover_options(format, pattern));
        }
        py::list l;
        for (const auto& s : t) l.append(spec_dict(s));
        return l;
      },
      py::arg("input_dir"), py::arg("exclude") = "", py::arg("format") = "", py::arg("pattern") = "");
  m.def(
      "trip_spec", [](const std::string& path, const std::string& name) { return spec_dict(batch::trip_spec(path, name)); },
      py::arg("path"), py::arg("name") = "");
  m.def(
      "process_trip",
      [](const std::string& path, const std::string& out_dir, const std::string& name, const std::string& cfg_path,
         const std::string& cfg_text, const std::string& cfg_name, const std::string& filter, double rate, bool resume,
         bool events, const std::string& ev_path, const std::string& ev_text, const std::string& ev_name,
         const std::string& format, const std::map<std::string, std::string>& generic, bool ios_standardised) {
        batch::TripOptions o =
            trip_options(cfg_path, cfg_text, cfg_name, filter, rate, resume, events, ev_path, ev_text, ev_name);
        o.read = read_options(generic, ios_standardised);
        batch::TripRow r;
        {
          py::gil_scoped_release nogil;
          batch::TripSpec spec;
          try {
            spec = batch::trip_spec(path, name, format);
          } catch (const InputError& e) {
            // Not a trip at all: a failed row, like any other trip problem.
            r.trip = name.empty() ? path : name;
            r.source = path;
            r.status = "failed";
            r.error = std::string("input error: ") + e.what();
          }
          if (r.status.empty()) r = batch::process_trip(spec, out_dir, o);
        }
        return row_dict(r);
      },
      py::arg("path"), py::arg("out_dir"), py::arg("name") = "", py::arg("config_path") = "",
      py::arg("config_text") = "", py::arg("config_name") = "", py::arg("filter") = "", py::arg("rate") = 0.0,
      py::arg("resume") = true, py::arg("events") = true, py::arg("events_path") = "", py::arg("events_text") = "",
      py::arg("events_name") = "", py::arg("format") = "",
      py::arg("generic") = std::map<std::string, std::string>{}, py::arg("ios_standardised") = false);
  m.def(
      "write_batch_csv",
      [](const std::string& path, const py::list& rows) {
        std::vector<batch::TripRow> v;
        for (const py::handle h : rows) v.push_back(row_from_dict(h));
        py::gil_scoped_release nogil;
        batch::write_batch_csv(path, v);
      },
      py::arg("path"), py::arg("rows"));
  m.def(
      "run_batch",
      [](const std::string& input_dir, const std::string& out_dir, int jobs, const std::string& cfg_path,
         const std::string& cfg_text, const std::string& cfg_name, const std::string& filter, double rate, bool resume,
         bool events, const std::string& ev_path, const std::string& ev_text, const std::string& ev_name,
         const py::object& progress, const std::string& format, const std::string& pattern,
         const std::map<std::string, std::string>& generic, bool ios_standardised) {
        batch::BatchOptions o;
        o.trip = trip_options(cfg_path, cfg_text, cfg_name, filter, rate, resume, events, ev_path, ev_text, ev_name);
        o.trip.read = read_options(generic, ios_standardised);
        o.discover = discover_options(format, pattern);
        o.jobs = jobs;
        if (!progress.is_none()) {
          o.progress = [progress](const batch::BatchProgress& p) {
            py::gil_scoped_acquire gil;
            try {
              progress(p.done, p.total, p.failed, p.skipped, p.elapsed_s);
            } catch (py::error_already_set& e) {
              e.discard_as_unraisable("phonenav.batch progress callback");
            }
          };
        }
        batch::BatchResult r;
        {
          py::gil_scoped_release nogil;
          r = batch::run_batch(input_dir, out_dir, o);
        }
        py::list rows;
        for (const auto& row : r.rows) rows.append(row_dict(row));
        return rows;
      },
      py::arg("input_dir"), py::arg("out_dir"), py::arg("jobs") = 0, py::arg("config_path") = "",
      py::arg("config_text") = "", py::arg("config_name") = "", py::arg("filter") = "", py::arg("rate") = 0.0,
      py::arg("resume") = true, py::arg("events") = true, py::arg("events_path") = "", py::arg("events_text") = "",
      py::arg("events_name") = "", py::arg("progress") = py::none(), py::arg("format") = "", py::arg("pattern") = "",
      py::arg("generic") = std::map<std::string, std::string>{}, py::arg("ios_standardised") = false);
}
