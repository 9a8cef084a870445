"""The streaming Navigator: push-style use gives run()'s numbers."""
import math

import numpy as np
import pytest

import phonenav
from conftest import same


def test_push_equals_run(sim_trip):
    imu, gnss = sim_trip["imu"].to_numpy(), sim_trip["gnss"].to_numpy()
    ref, ref_summary = phonenav.run(imu, gnss, as_frame=False)
    nav = phonenav.Navigator()
    assert nav.filter == "aligned" and nav.state_dim == 18
    P0 = nav.covariance()  # nothing initialized yet: NaN, not uninitialized memory
    assert P0.shape == (18, 18) and np.isnan(P0).all()
    nav.look_ahead(sim_trip["imu"], sim_trip["gnss"])  # as run(): the offset looked for ahead, fixes on time
    g = 0
    rows = []
    for k in range(len(imu)):
        d = max(0.0, nav.time_offset)  # the offset in use (it may change once estimated online)
        while g < len(gnss) and gnss[g, 0] - d <= imu[k, 0]:
            nav.push_gnss(*gnss[g])
            g += 1
        nav.push_imu(imu[k, 0], imu[k, 1:4], imu[k, 4:7])
        if k % 200 == 0 or k == len(imu) - 1:
            rows.append((k, nav.current()))
    for k, cur in rows:
        for c in phonenav.nav_columns():
            a, b = cur[c], ref[c][k]
            assert (a == b) or (math.isnan(a) and math.isnan(b)), (k, c, a, b)
        assert cur["status"] == ref["status"][k]
    assert nav.initialized
    s = nav.summary()
    assert s["mount"] == ref_summary["mount"] and s["bank"] == ref_summary["bank"]
    P = nav.covariance()
    assert P.shape == (18, 18) and np.array_equal(P, P.T) and np.all(np.linalg.eigvalsh(P) > 0)


def test_push_arrays_equals_run(sim_trip):
    ref, ref_summary = phonenav.run(sim_trip["imu"], sim_trip["gnss"], filter="standard", as_frame=False)
    nav = phonenav.Navigator(filter="standard")
    n = nav.push_arrays(sim_trip["imu"], sim_trip["gnss"])
    assert n == len(sim_trip["imu"])
    cur = nav.current()
    assert same([cur[c] for c in phonenav.nav_columns()], [ref[c][-1] for c in phonenav.nav_columns()])
    # run()'s summary adds what only a whole-trip run knows (input checks, warnings, smoothed); the rest is equal
    s = nav.summary()
    for k in s:
        if k not in ("imu", "gnss"):
            assert s[k] == ref_summary[k], k
    for k in ("imu", "gnss"):
        for kk, v in s[k].items():
            assert ref_summary[k][kk] == v, (k, kk)


def test_push_defaults_and_errors():
    nav = phonenav.Navigator(config={"bank": {"hypotheses": 4}})
    nav.push_gnss(0.0, 59.0, 18.0, 30.0)  # speed/course/accuracies default NaN
    nav.push_imu(0.0, [0, 0, 9.8], (0, 0, 0))
    assert nav.current()["status"] == "uninit" and not nav.initialized
    with pytest.raises(TypeError):
        nav.push_imu(0.1, [0, 0], [0, 0, 0])
    with pytest.raises(phonenav.ConfigError):
        phonenav.Navigator(config={"bank": {"hypotheses": 0}})


def test_handling_onset_lets_push_users_remark_their_rows():
    # A handling event is detected 0.1-0.8 s after the phone starts to move; current()["handling_onset"] says when
    # it began, and re-marking the rows from then on gives run()'s statuses (run() does it with a delay line).
    imu, gnss, truth, sc = phonenav.simulate({"handling_count_min": 1, "handling_count_max": 1, "duration_s": 300,
                                              "handling_earliest_s": 150}, seed=1001, as_frame=False)
    ref, ref_summary = phonenav.run(imu, gnss, as_frame=False)
    assert ref_summary["handling"]["events"] == 1
    ev = ref_summary["handling"]["list"][0]
    assert ev["t_onset"] < ev["t_start"] <= ev["t_onset"] + 1.5
    nav = phonenav.Navigator()
    g = 0
    status, onsets = [], []
    for k in range(len(imu)):
        while g < len(gnss) and gnss[g, 0] <= imu[k, 0]:
            nav.push_gnss(*gnss[g])
            g += 1
        nav.push_imu(imu[k, 0], imu[k, 1:4], imu[k, 4:7])
        cur = nav.current()
        if cur["status"] == "handling" and status and status[-1] != "handling":
            j = len(status) - 1
            while j >= 0 and imu[j, 0] >= cur["handling_onset"]:
                if status[j] != "uninit":
                    status[j] = "handling"
                j -= 1
        status.append(cur["status"])
        onsets.append(cur["handling_onset"])
    assert list(ref["status"]) == status
    on = [o for o in onsets if not math.isnan(o)]
    assert on and all(o == ev["t_onset"] for o in on)
    # no row of the true event is reported valid
    h = sc["handling"][0]
    inside = (ref["time"] >= h["t_start"]) & (ref["time"] < h["t_end"])
    assert set(np.asarray(ref["status"])[inside]) == {"handling"}
