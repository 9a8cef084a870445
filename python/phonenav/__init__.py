"""phonenav: smartphone GNSS/INS navigation with phone-to-vehicle alignment (Python interface).

The numbers come from the C++ library (the same code as the ``phonenav`` command line tool); this package converts
numpy arrays / pandas DataFrames in and out and releases the GIL while the library runs, so Python threads can
process trips in parallel. See docs/python.md.

Units are those of phonenav's CSV files (docs/formats.md): seconds, m/s^2, rad/s for the IMU; degrees for latitude,
longitude, course and attitude angles; NaN for an empty field.

    import phonenav
    imu, gnss, truth, scenario = phonenav.simulate(seed=3)
    nav, summary = phonenav.run(imu, gnss)
    print(summary["mount"]["mount_deg"], nav[["time", "mount_yaw"]].tail())
"""

from __future__ import annotations

import json as _json
import os as _os
from collections.abc import Mapping as _Mapping

import numpy as _np

from . import _phonenav
from ._phonenav import ConfigError, Error, InputError, OutputError  # noqa: F401  (re-exported)

try:  # pandas is optional: without it, tables are numpy arrays / dicts of numpy arrays
    import pandas as _pd
except ImportError:  # pragma: no cover - exercised only where pandas is missing
    _pd = None

__version__ = _phonenav.__version__

__all__ = [
    "Error", "InputError", "ConfigError", "OutputError", "ConfigText",
    "run", "simulate", "Navigator", "nav_columns", "config_yaml", "events_config_yaml",
    "read_imu_csv", "read_gnss_csv", "read_truth_csv", "read_gnsslogger", "read_nmea", "read_rtklib_pos",
    "trip_formats", "detect_trip_format", "read_trip", "read_trip_truth",
    "read_comma2k19", "read_rtklibexplorer", "write_imu_csv", "write_gnss_csv", "write_truth_csv",
    "process_trip", "discover_trips", "batch", "batch_columns", "write_batch_csv", "HAVE_PANDAS",
]

HAVE_PANDAS = _pd is not None

IMU_COLUMNS = ("time", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
GNSS_COLUMNS = ("time", "lat", "lon", "alt", "speed", "course", "h_acc", "v_acc", "speed_acc", "course_acc")
SPEED_COLUMNS = ("time", "speed_mps")
TRUTH_COLUMNS = ("time", "lat", "lon", "alt", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw",
                 "acc_lon", "acc_lat", "acc_vert", "yaw_rate")


def nav_columns():
    """The numeric nav.csv columns in order (run() adds the text column ``status`` after them)."""
    return list(_phonenav.nav_columns())


def batch_columns():
    """The columns of batch.csv / the keys of a process_trip() row, in order."""
    return list(_phonenav.batch_columns())


# ---- configuration --------------------------------------------------------------------------------------------


class ConfigText(str):
    """YAML (or JSON) configuration text, to pass as ``config=`` where a plain str would be read as a path."""

    def __new__(cls, text, name="<text>"):
        s = super().__new__(cls, text)
        s.name = name
        return s


def _config_kwargs(config):
    """config: None, a YAML path (str / PathLike), a dict (sections as in configs/*.yaml) or a ConfigText."""
    if config is None:
        return {}
    if isinstance(config, ConfigText):
        return {"config_text": str(config), "config_name": config.name}
    if isinstance(config, (str, _os.PathLike)):
        return {"config_path": _os.fspath(config)}
    if isinstance(config, _Mapping):
        # JSON is YAML: the dict goes through the same YAML reader as a file (config_from_yaml_string).
        return {"config_text": _json.dumps(config, allow_nan=True), "config_name": "<dict>"}
    raise TypeError(f"config: expected None, a YAML path, a dict or ConfigText, got {type(config).__name__}")


def _filter_arg(filter):
    return "" if filter is None else str(filter)


def config_yaml(config=None, filter=None):
    """The effective configuration as YAML (``phonenav run --print-config``)."""
    return _phonenav.config_yaml(**_rename_cfg(_config_kwargs(config)), filter=_filter_arg(filter))


def events_config_yaml(events_config=None):
    """The effective driving-event detector configuration as YAML (an 'events:' section)."""
    kw = _events_kwargs(True, events_config)
    kw.pop("events")
    return _phonenav.events_config_yaml(**{k.replace("events_", ""): v for k, v in kw.items()})


def _rename_cfg(kw):
    return {k.replace("config_", ""): v for k, v in kw.items()}


# ---- tables in and out ----------------------------------------------------------------------------------------


def _want_frame(as_frame):
    if as_frame is None:
        return HAVE_PANDAS
    if as_frame and not HAVE_PANDAS:
        raise ImportError("as_frame=True needs pandas")
    return bool(as_frame)


def _table(arr, names, as_frame):
    """A Fortran-order (rows x len(names)) array -> DataFrame (no copy) or the array itself."""
    if _want_frame(as_frame):
        return _pd.DataFrame(arr, columns=list(names), copy=False)
    return arr


def _columns(data, names, n_required, what):
    """Input table -> list of 1-D float arrays (None for an absent optional column), without per-element work.

    data: a pandas DataFrame or a mapping with the CSV column names, or a 2-D array whose columns are `names`
    (at least the n_required first ones)."""
    if data is None:
        raise TypeError(f"{what}: no data")
    if HAVE_PANDAS and isinstance(data, _pd.DataFrame) or isinstance(data, _Mapping):
        keys = set(data.keys())
        out = []
        for k, name in enumerate(names):
            if name in keys:
                col = data[name]
                col = col.to_numpy(dtype=_np.float64, na_value=_np.nan) if hasattr(col, "to_numpy") else col
                out.append(_np.asarray(col, dtype=_np.float64))
            elif k < n_required:
                raise InputError(f"{what}: no column '{name}' (expected columns {','.join(names[:n_required])}"
                                 f"{'[,' + ','.join(names[n_required:]) + ']' if len(names) > n_required else ''})")
            else:
                out.append(None)
        return out
    a = _np.asarray(data, dtype=_np.float64)
    if a.ndim != 2 or not (n_required <= a.shape[1] <= len(names)):
        allowed = f"{n_required}" if n_required == len(names) else f"{n_required} to {len(names)}"
        raise InputError(f"{what}: expected a 2-D array with {allowed} columns ({','.join(names)}), "
                         f"got shape {a.shape}")
    return [a[:, k] if k < a.shape[1] else None for k in range(len(names))]


def _gnss_columns(gnss):
    if gnss is None:
        return [_np.empty(0)] * 6 + [None] * 4
    return _columns(gnss, GNSS_COLUMNS, 6, "gnss")


def _nav_result(nav, codes, categories, as_frame):
    cols = list(_phonenav.nav_columns())
    if _want_frame(as_frame):
        df = _pd.DataFrame(nav, columns=cols, copy=False)
        df["status"] = _pd.Categorical.from_codes(codes, categories=categories)
        return df
    out = {c: nav[:, k] for k, c in enumerate(cols)}
    out["status"] = _np.asarray(categories)[codes]
    return out


# ---- the filter -----------------------------------------------------------------------------------------------


def run(imu, gnss, config=None, filter="aligned", smooth=False, rate=0.0, as_frame=None, speed=None):
    """Runs the filter on one trip, exactly as ``phonenav run`` does on the same imu.csv / gnss.csv.

    imu: N x 7 array [time, acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z] (s, m/s^2, rad/s, phone frame), or a
        DataFrame / dict with those column names. Times must increase strictly.
    gnss: M x 6 or M x 10 array [time, lat, lon, alt, speed, course, (h_acc, v_acc, speed_acc, course_acc)]
        (s, deg, deg, m, m/s, deg, m, m, m/s, deg; NaN = not available), or a DataFrame / dict (accuracy columns
        optional), or None (no GNSS: the trip never initializes).
    config: None (defaults), a YAML path, a dict with the YAML's sections, or ConfigText.
    filter: "aligned" (the paper's 18-state filter) or "standard" (15 states); overrides the configuration's,
        like the CLI's --filter. None keeps the configuration's.
    smooth: smooth over the whole trip (RTS backward pass, like ``phonenav run --smooth``; docs/smoother.md):
        the same columns with smoothed states and SDs; summary["smoothed"] is True.
    rate: output rate in Hz (0: every IMU epoch), like ``--rate``.
    as_frame: None (DataFrame when pandas is installed), True or False (dict of numpy arrays).
    speed: None, or the vehicle speed (wheel / CAN / OBD-II), K x 2 [time, speed_mps] (s on the IMU's clock,
        m/s >= 0) or a DataFrame / dict with those names, like ``phonenav run --speed speed.csv`` (config speed_aid).

    Returns (nav, summary): nav has the nav.csv columns (nav_columns() and 'status'); summary is summary.json
    as a dict. Raises InputError / ConfigError with the CLI's messages.
    """
    if smooth and not getattr(_phonenav, "smooth", False):
        _smooth_unavailable()
    kw = {"smooth": True} if smooth else {}
    if speed is not None:
        kw["speed"] = _columns(speed, SPEED_COLUMNS, 2, "speed")
    nav, codes, categories, summary = _phonenav.run(
        _columns(imu, IMU_COLUMNS, 7, "imu"), _gnss_columns(gnss), **_config_kwargs(config),
        filter=_filter_arg(filter), rate=float(rate), **kw)
    return _nav_result(nav, codes, categories, as_frame), summary


def _smooth_unavailable():
    raise NotImplementedError(
        "phonenav.run(smooth=True): the smoother is not part of this build of phonenav yet "
        "(no phonenav/smoother.hpp when the Python module was built); run with smooth=False")


class Navigator(_phonenav.Navigator):
    """The streaming filter, push-style (a phone app in real time, or a replay):

        nav = phonenav.Navigator()
        nav.push_imu(t, (ax, ay, az), (gx, gy, gz))          # m/s^2, rad/s, phone frame, time increasing
        nav.push_gnss(t, lat_deg, lon_deg, alt, speed, course_deg, h_acc, v_acc, speed_acc, course_acc_deg)
        nav.push_speed(t, speed_mps)                           # optional: the car's wheel / CAN speed, m/s
        nav.current()   # dict: the nav.csv columns of the latest epoch + 'status' + 'gnss_update'
        nav.summary()   # dict: summary.json so far

    Fixes are queued until the IMU reaches their time (late ones apply at once, up to gnss.max_lag_s old).
    push_arrays(imu, gnss) pushes whole tables (merged like run(): the GNSS time offset looked for ahead, each fix
    handed over at the time it describes). A replay of tables that pushes them itself gets run()'s rows by calling
    look_ahead(imu, gnss) first and pushing fix t once the IMU reaches t - max(0, time_offset).
    """

    def __init__(self, config=None, filter="aligned"):
        super().__init__(**_config_kwargs(config), filter=_filter_arg(filter))

    def push_arrays(self, imu, gnss=None):
        return super().push_arrays(_columns(imu, IMU_COLUMNS, 7, "imu"),
                                   None if gnss is None else _gnss_columns(gnss))

    def look_ahead(self, imu, gnss=None):
        """The GNSS time offset looked for over the tables' first minutes, as run() does; before the first push.
        Returns the offset in use (s)."""
        return super().look_ahead(_columns(imu, IMU_COLUMNS, 7, "imu"),
                                  None if gnss is None else _gnss_columns(gnss))


# ---- simulator ------------------------------------------------------------------------------------------------


def simulate(scenario=None, seed=1, perfect_sensors=False, duration=None, as_frame=None):
    """Simulates a drive (``phonenav simulate``): returns (imu, gnss, truth, scenario).

    scenario: None (scenarios/default.yaml's values), a YAML path, or a dict of scenario keys (docs/simulator.md),
    e.g. {"duration_s": 120, "imu_rate_hz": 20}. duration overrides duration_s. imu/gnss/truth are DataFrames
    (or arrays when pandas is absent / as_frame=False) in the CSV units; scenario is scenario.json as a dict.
    """
    kw = {}
    if scenario is None:
        pass
    elif isinstance(scenario, (str, _os.PathLike)):
        kw["path"] = _os.fspath(scenario)
    elif isinstance(scenario, _Mapping):
        kw["text"] = _json.dumps(scenario)
    else:
        raise TypeError(f"scenario: expected None, a YAML path or a dict, got {type(scenario).__name__}")
    imu, gnss, truth, sc = _phonenav.simulate(**kw, seed=int(seed), perfect_sensors=bool(perfect_sensors),
                                              duration=float(duration or 0.0))
    return (_table(imu, IMU_COLUMNS, as_frame), _table(gnss, GNSS_COLUMNS, as_frame),
            _table(truth, TRUTH_COLUMNS, as_frame), sc)


# ---- readers and writers --------------------------------------------------------------------------------------


def read_imu_csv(path, allow_unsorted=False, as_frame=None):
    """imu.csv -> DataFrame (or N x 7 array) with its columns."""
    return _table(_phonenav.read_imu_csv(_os.fspath(path), allow_unsorted), IMU_COLUMNS, as_frame)


def read_gnss_csv(path, allow_unsorted=False, as_frame=None):
    """gnss.csv -> DataFrame (or M x 10 array); absent accuracy columns are NaN."""
    return _table(_phonenav.read_gnss_csv(_os.fspath(path), allow_unsorted), GNSS_COLUMNS, as_frame)


def read_truth_csv(path, allow_unsorted=False, as_frame=None):
    """truth.csv -> DataFrame (or K x 14 array); absent kinematics columns are NaN."""
    return _table(_phonenav.read_truth_csv(_os.fspath(path), allow_unsorted), TRUTH_COLUMNS, as_frame)


def _import(result, as_frame):
    imu, gnss, stats = result
    return _table(imu, IMU_COLUMNS, as_frame), _table(gnss, GNSS_COLUMNS, as_frame), stats


def read_gnsslogger(path, provider="gps", time_base="elapsed_realtime", prefer_uncalibrated=True, as_frame=None):
    """Android GnssLogger log -> (imu, gnss, stats). time_base: 'elapsed_realtime' or 'utc_unix'."""
    return _import(_phonenav.read_gnsslogger(_os.fspath(path), provider, time_base, prefer_uncalibrated), as_frame)


def read_nmea(path, time_base="seconds_of_day", strict=False, uere_m=0.0, as_frame=None):
    """NMEA 0183 -> (imu (empty), gnss, stats). time_base: 'seconds_of_day', 'utc_unix', 'gps_seconds'."""
    return _import(_phonenav.read_nmea(_os.fspath(path), time_base, strict, uere_m), as_frame)


def read_rtklib_pos(path, time_scale="gps_seconds", max_q=6, decimate_hz=0.0, as_frame=None):
    """RTKLIB .pos -> (imu (empty), gnss, stats). time_scale: 'gps_seconds', 'gpst_unix', 'utc_unix'."""
    return _import(_phonenav.read_rtklib_pos(_os.fspath(path), time_scale, max_q, decimate_hz), as_frame)


def trip_formats():
    """The --format names of ``phonenav run`` (the one format table of io/trip_formats.hpp)."""
    return list(_phonenav.trip_formats())


def detect_trip_format(path):
    """The format of a file or folder as ``phonenav batch`` and ``phonenav inspect`` see it ('' when none)."""
    return _phonenav.detect_trip_format(_os.fspath(path))


def read_trip(path, format=None, gnss=None, columns=None, ios_standardised=False, as_frame=None, **units):
    """Any trip format -> (imu, gnss, stats), with the reader ``phonenav run --format`` uses (docs/readers.md).

    format: a name of trip_formats(); None detects it (as batch does). gnss: the second file of the formats that
    take one (csv: gnss.csv, nmea, rtklib-pos; generic: optional). For format='generic': columns, a dict
    {'time': 'ts', 'acc_x': 'ax', ..., 'lat': ..., 'lon': ...} (the --columns keys), and the unit keywords
    time_unit, time_offset, acc_unit, acc_sign, gyro_unit, angle_unit, speed_unit, delimiter (the CLI options'
    names with '_'). ios_standardised: a Sensor Logger iOS export recorded with the app's "Standardise Units &
    Frames" on (--ios-standardised). Run the result with run(imu, gnss)."""
    path = _os.fspath(path)
    if format is None:
        format = _phonenav.detect_trip_format(path)
        if not format:
            raise InputError(path + ": not a recording of a known format (" + ", ".join(trip_formats()) + ")")
        if format == "csv" and gnss is None:
            path, gnss = _os.path.join(path, "imu.csv"), _os.path.join(path, "gnss.csv")
    generic = _generic_options(format, columns, units)
    return _import(_phonenav.read_trip(format, path, "" if gnss is None else _os.fspath(gnss), generic,
                                       bool(ios_standardised)), as_frame)


def _generic_options(format, columns, units):
    """The generic format's KEY=VALUE settings from columns (a dict) and the unit keywords; ConfigError when they
    are given with another format."""
    generic = {}
    if columns:
        generic.update({str(k): str(v) for k, v in dict(columns).items()})
    generic.update({str(k): str(v) for k, v in units.items()})
    if generic and format != "generic":
        this = "'" + format + "'" if format else "no format: each trip's format detected"
        raise ConfigError("columns and unit options apply to format='generic' only (this is " + this + ")")
    return generic


def read_trip_truth(path, format="csv", as_frame=None):
    """A reference trajectory (csv, comma2k19, rtklibexplorer, rtklib-pos, gsdc) -> DataFrame / array."""
    return _table(_phonenav.read_trip_truth(format, _os.fspath(path)), TRUTH_COLUMNS, as_frame)


def read_comma2k19(dir, gnss="ublox", decimate_hz=0.0, as_frame=None):
    """comma2k19 example segment folder -> (imu, gnss, stats). gnss: 'ublox' or 'qcom'."""
    return _import(_phonenav.read_comma2k19(_os.fspath(dir), gnss, decimate_hz), as_frame)


def read_rtklibexplorer(dir, time_scale="gps_seconds", gnss_decimate_hz=0.0, as_frame=None):
    """rtklibexplorer drive_0708 folder -> (imu, gnss, stats)."""
    return _import(_phonenav.read_rtklibexplorer(_os.fspath(dir), time_scale, gnss_decimate_hz), as_frame)


def _write(path, data, names, n_required, what, drop_empty_optional):
    cols = _columns(data, names, n_required, what)
    keep = []
    for k, c in enumerate(cols):
        if c is None:
            continue
        if k >= n_required and drop_empty_optional and not _np.isfinite(c).any():
            continue
        keep.append(k)
    _phonenav.write_csv(_os.fspath(path), [names[k] for k in keep], [cols[k] for k in keep])


def write_imu_csv(path, imu):
    """Writes imu.csv (atomically; numbers in the shortest form that reads back bit-identical)."""
    _write(path, imu, IMU_COLUMNS, 7, "imu", False)


def write_gnss_csv(path, gnss):
    """Writes gnss.csv; the accuracy columns only when some value is finite (as the C++ writer)."""
    _write(path, gnss, GNSS_COLUMNS, 6, "gnss", True)


def write_truth_csv(path, truth):
    """Writes truth.csv; the kinematics columns only when some value is finite."""
    _write(path, truth, TRUTH_COLUMNS, 10, "truth", True)


# ---- batch ----------------------------------------------------------------------------------------------------


def discover_trips(input_dir, exclude=None, format=None, pattern=None):
    """The trips under input_dir as ``phonenav batch`` finds them: list of {'name', 'path', 'format'}.
    format: only that format's trips (``batch --format``); 'generic': every folder with imu.csv + gnss.csv and
    every file matching pattern (default '*.csv')."""
    return list(_phonenav.discover_trips(_os.fspath(input_dir), "" if exclude is None else _os.fspath(exclude),
                                         format or "", pattern or ""))


def _events_kwargs(events, events_config):
    kw = {"events": bool(events)}
    if events_config is None:
        return kw
    if isinstance(events_config, _Mapping) and "events" not in events_config:
        events_config = {"events": dict(events_config)}
    kw.update({k.replace("config_", "events_"): v for k, v in _config_kwargs(events_config).items()})
    return kw


def process_trip(in_dir_or_file, out_dir, config=None, filter=None, name=None, rate=0.0, resume=True, events=True,
                 events_config=None, format=None, columns=None, ios_standardised=False, **units):
    """Processes one trip (any format detect_trip_format() recognises: a folder with imu.csv + gnss.csv, a Sensor
    Logger export, a GSDC phone folder, a GnssLogger .txt, a SensorLog .csv) into out_dir (nav.csv,
    events.csv, summary.json), exactly as one trip of ``phonenav batch``; returns its batch.csv row as a dict.

    config / filter / rate: as run(). events: detect driving events (events.csv, the row's harsh_* counts);
    events_config: None, a YAML path with an 'events:' section, a dict of its keys, or ConfigText.
    Never raises for the trip's own problems (they are in row['status'] / row['error']); raises ConfigError for a
    bad configuration. With resume, a trip whose out_dir already holds a complete summary.json is not run again
    (status 'skipped', the row read back). format: the trip's format instead of detecting it (e.g. 'generic',
    with columns and the unit keywords as read_trip)."""
    generic = _generic_options(format, columns, units)
    return _phonenav.process_trip(_os.fspath(in_dir_or_file), _os.fspath(out_dir), name or "",
                                  **_config_kwargs(config), filter=_filter_arg(filter), rate=float(rate),
                                  resume=bool(resume), **_events_kwargs(events, events_config),
                                  format=format or "", generic=generic, ios_standardised=bool(ios_standardised))


def write_batch_csv(path, rows):
    """Writes batch.csv (atomically) from process_trip() rows, in the given order."""
    _phonenav.write_batch_csv(_os.fspath(path), list(rows))


def batch(input_dir, out_dir, jobs=None, config=None, filter=None, rate=0.0, resume=True, events=True,
          events_config=None, progress=None, as_frame=None, format=None, pattern=None, columns=None,
          ios_standardised=False, **units):
    """``phonenav batch`` from Python: every trip under input_dir on `jobs` threads (default: all cores) into
    out_dir/<trip>/, plus out_dir/batch.csv. progress: None or a callable(done, total, failed, skipped,
    elapsed_s). format / pattern: as discover_trips (``batch --format``, ``--pattern``); columns and the unit
    keywords: the generic format's, as read_trip. Returns the rows (a DataFrame, or a list of dicts)."""
    generic = _generic_options(format, columns, units)
    if pattern and format != "generic":
        raise ConfigError("pattern applies to format='generic' only")
    rows = _phonenav.run_batch(_os.fspath(input_dir), _os.fspath(out_dir), int(jobs or 0), **_config_kwargs(config),
                               filter=_filter_arg(filter), rate=float(rate), resume=bool(resume),
                               **_events_kwargs(events, events_config), progress=progress, format=format or "",
                               pattern=pattern or "", generic=generic, ios_standardised=bool(ios_standardised))
    return rows_table(rows, as_frame)


def rows_table(rows, as_frame=None):
    """process_trip() rows -> DataFrame with the batch.csv columns (or the list itself without pandas)."""
    rows = list(rows)
    if _want_frame(as_frame):
        return _pd.DataFrame(rows, columns=batch_columns())
    return rows
