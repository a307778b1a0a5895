"""Track sources (envs/tracks.py): names, arrays, CSV files, and clear errors for bad ones."""
import math
import os

import numpy as np
import pytest

from envs.path import ReferencePath
from envs.tracks import CIRCUITS_DIR, available_tracks, make_track, random_track, register_track, track_entry

TRACK_DIR = str(CIRCUITS_DIR)
CIRCUITS = {"Norisring": 2290.0, "BrandsHatch": 3900.0, "Zandvoort": 4310.0}


def test_names():
    assert available_tracks()[:3] == ["paper", "double-lane-change", "random"]
    assert set(CIRCUITS) <= set(available_tracks())  # the shipped circuits are registered names
    for name in ("paper", "double-lane-change", "random"):
        p = make_track(name, seed=1)
        assert isinstance(p, ReferencePath) and p.length > 100.0
        assert np.all(np.isfinite(p.curvature))
    assert make_track(None).name == "paper"
    assert track_entry("random").redrawn and not track_entry("paper").redrawn
    with pytest.raises(ValueError, match="valid names: paper, double-lane-change, random, "):
        make_track("nowhere")


def test_the_circuits_ship_with_their_license():
    text = (CIRCUITS_DIR / "README.md").read_text()
    assert "LGPL-3.0" in text and "TUMFTM" in text
    assert "GNU LESSER GENERAL PUBLIC LICENSE" in (CIRCUITS_DIR / "LICENSE").read_text()


def test_a_registered_track_reaches_the_env(monkeypatch):
    import gymnasium as gym

    import envs
    from envs import tracks

    monkeypatch.setattr(tracks, "_TRACKS", dict(tracks._TRACKS))
    straight = make_track(np.array([[0.0, 0.0], [30.0, 0.0]]))
    register_track("test-straight", lambda seed=None: straight, "a 30 m straight")
    env = gym.make(envs.ENV_ID, config={"track": "test-straight"})
    assert env.unwrapped.path is straight


def test_paper_geometry():
    p = make_track("paper")
    k = np.asarray(p.curvature)
    assert np.max(np.abs(k)) == pytest.approx(0.168)
    assert np.min(k) == pytest.approx(-0.168)  # right turns are negative
    # two separate right-angle right turns at full curvature
    turning = np.abs(k + 0.168) < 1e-9
    starts = np.flatnonzero(np.diff(turning.astype(int)) == 1)
    assert len(starts) == 2
    assert p.heading[-1] - p.heading[0] == pytest.approx(-math.pi, abs=1e-6)
    assert 255.0 < p.length < 270.0
    # S-curve of R = 40 m arcs and a lane change: small curvature elsewhere
    assert np.sum(np.abs(np.abs(k) - 1 / 40) < 1e-9) > 100


def test_double_lane_change_offset():
    p = make_track("double-lane-change")
    y = np.asarray(p.y)
    assert np.max(y) == pytest.approx(3.5, abs=1e-6)
    assert y[-1] == pytest.approx(0.0, abs=1e-6)
    offset_lane = np.asarray(p.x)[np.abs(y - 3.5) < 1e-6]
    assert offset_lane.max() - offset_lane.min() == pytest.approx(25.0, abs=0.3)


def test_random_is_seeded():
    a, b, c = make_track("random", seed=5), make_track("random", seed=5), make_track("random", seed=6)
    assert np.array_equal(a.x, b.x) and not (len(a) == len(c) and np.array_equal(a.x, c.x))
    assert np.max(np.abs(a.curvature)) <= 1 / 8 + 1e-9


def test_random_radius_range():
    # the default range gives the roads of before the radius arguments; a tighter one reaches R = 5.8 m
    assert np.array_equal(random_track(5, min_radius_m=8.0, max_radius_m=60.0).x, make_track("random", seed=5).x)
    kmax = [np.max(np.abs(random_track(s, min_radius_m=5.8, max_radius_m=6.5).curvature)) for s in range(8)]
    assert max(kmax) <= 1 / 5.8 + 1e-9 and max(kmax) >= 1 / 6.5 - 1e-9
    with pytest.raises(ValueError, match="min_radius_m <= max_radius_m"):
        random_track(0, min_radius_m=10.0, max_radius_m=9.0)


def test_random_roads_are_pinned():
    """The random roads of a seed never change (training, validation and the held-out roads are drawn
    from them): fingerprints of three, as the bound cache takes them."""
    from eval.bound import path_fingerprint

    assert path_fingerprint(random_track(0)) == "66d3bef487278ee1f17a6cdbe1ecc0f1"
    assert path_fingerprint(random_track(7, min_radius_m=5.8, max_radius_m=8.0, bends=False)) == \
        "33816edbb7566803178e456460732a6c"
    assert path_fingerprint(random_track(3, survey_noise_m=0.02)) == "b826d21a65e3a1658a22a412fe9d84dc"


@pytest.mark.parametrize("seed", [-1, 1.0, 1.5, "3", math.nan, True, [1, 2]])
def test_procedural_roads_refuse_odd_seeds(seed):
    from envs.tracks import corners_track

    for build, what in ((random_track, "random"), (corners_track, "corners")):
        with pytest.raises(ValueError, match=f"{what} track seed must be None or an integer >= 0"):
            build(seed)
    assert make_track("corners", seed=np.int64(3)).name == "corners-3"


@pytest.mark.parametrize("radii", [(5.8, math.inf), (5.8, 1e300), (math.nan, 8.0), (5.8, math.nan), (0.0, 8.0),
                                   (1e-9, 1e-9), (0.5, 8.0)])
def test_procedural_roads_refuse_radii_out_of_bounds(radii):
    from envs.tracks import MAX_ARC_RADIUS_M, corners_track

    for build in (random_track, corners_track):
        with pytest.raises(ValueError, match=f"max_radius_m <= {MAX_ARC_RADIUS_M:g} m"):
            build(0, min_radius_m=radii[0], max_radius_m=radii[1])


def test_corners_road_is_right_angle_turns_at_the_drawn_radii():
    """``corners``: seeded; every turn is a right angle (the heading changes by multiples of pi/2 between
    straights) at a radius inside the range; the straights between turns are 25-45 m; the env redraws it
    from its radius keys; bad radii are refused by name."""
    from envs.tracks import CORNERS_STRAIGHT_M, corners_track

    a, b, c = corners_track(5, min_radius_m=5.8, max_radius_m=6.2), make_track("corners", seed=5), corners_track(6)
    assert np.array_equal(make_track("corners", seed=5).x, b.x) and not (len(a) == len(c) and np.array_equal(a.x, c.x))
    for road, (r_lo, r_hi) in ((a, (5.8, 6.2)), (b, (8.0, 60.0))):
        k = np.abs(np.asarray(road.curvature))
        assert np.max(k) <= 1 / r_lo + 1e-9 and road.length >= 200.0
        turning = k > 1e-9
        edges = np.flatnonzero(np.diff(turning.astype(int)))  # joints between straights and turns
        starts, ends = edges[::2] + 1, edges[1::2] + 1
        assert len(starts) == len(ends) >= 3
        for i, j in zip(starts, ends):
            turned = abs(np.asarray(road.heading)[j] - np.asarray(road.heading)[i - 1])
            assert turned == pytest.approx(math.pi / 2, abs=0.02)
            assert 1 / r_hi - 1e-9 <= np.median(k[i:j]) <= 1 / r_lo + 1e-9
        gaps = (np.asarray(road.s)[starts[1:]] - np.asarray(road.s)[ends[:-1]])
        assert np.all(gaps >= CORNERS_STRAIGHT_M[0] - 0.2) and np.all(gaps <= CORNERS_STRAIGHT_M[1] + 0.2)
    assert corners_track(5, survey_noise_m=0.02).name == "corners-5-surveyed"
    with pytest.raises(ValueError, match="corners track radii"):
        corners_track(0, min_radius_m=7.0, max_radius_m=6.0)
    with pytest.raises(ValueError, match="corners track survey_noise_m"):
        corners_track(0, survey_noise_m=-1.0)


@pytest.mark.parametrize("name", sorted(CIRCUITS))
def test_circuit_csv(name):
    p = make_track(os.path.join(TRACK_DIR, f"{name}.csv"))
    assert p.loop and p.name == name
    assert p.length == pytest.approx(CIRCUITS[name], rel=0.01)
    assert (p.x[-1], p.y[-1]) == pytest.approx((p.x[0], p.y[0]))
    assert 0.03 < np.max(np.abs(p.curvature)) < 0.12


def test_array_and_path_passthrough():
    pts = np.column_stack([np.linspace(0, 50, 26), 0.01 * np.linspace(0, 50, 26) ** 2])
    p = make_track(pts)
    assert p.length == pytest.approx(np.sum(np.hypot(*np.diff(pts, axis=0).T)), rel=1e-3)
    assert make_track(p) is p


def test_csv_with_header_comments_and_extra_columns(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("x_m,y_m,width\n# a comment\n0,0,3\n10,0,3\n20,1,3  # trailing comment\n30,3,3\n")
    p = make_track(str(f))
    assert not p.loop and p.length == pytest.approx(30.2, abs=0.3)


@pytest.mark.parametrize("content, msg", [
    ("# only a comment\n", "no x_m,y_m points"),
    ("0,0\n1,abc\n", "line 2"),
    ("5\n6\n", "two columns"),
    ("0,0\nnan,1\n", "NaN"),
    ("1,1\n", "at least 2 distinct"),
    ("1,1\n1,1\n", "at least 2 distinct"),
])
def test_bad_csv(tmp_path, content, msg):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(ValueError, match=msg):
        make_track(str(f))


def test_bad_specs(tmp_path):
    with pytest.raises(ValueError, match="valid names: paper, double-lane-change, random"):
        make_track("monza")
    with pytest.raises(ValueError, match="does not exist"):
        make_track(str(tmp_path / "missing.csv"))
    with pytest.raises(ValueError, match="NaN"):
        make_track(np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="at least 2 distinct"):
        make_track(np.array([[0.0, 0.0]]))
    with pytest.raises(ValueError):
        make_track(object())
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(ValueError):
        make_track(str(binary))


# ----------------------------------------------------------------------------------------------
# hardening: refused coordinates, the smoothing of a track spec, the fast CSV reader
# ----------------------------------------------------------------------------------------------
import warnings  # noqa: E402

from envs import tracks as tracks_mod  # noqa: E402
from envs.path import WaypointDeviationWarning  # noqa: E402

ZIGZAG = np.column_stack([np.arange(30) * 5.0, 3.0 * (-1.0) ** np.arange(30)])


@pytest.mark.parametrize("spec, msg", [
    (np.array([[0.0, 0.0], [10.0, 1j], [20.0, 0.0]]), "complex"),
    (np.array([["0", "0"], ["10", "1"], ["20", "0"]]), "strings"),
    (np.array([[0.0, 0.0], [10.0, 1.0], [20.0, 0.0]], dtype=object), "object array"),
    ([[0.0, 0.0], [10.0, None], [20.0, 0.0]], "object array"),
])
def test_track_arrays_that_are_not_real_are_refused(spec, msg):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused before numpy would drop an imaginary part
        with pytest.raises(ValueError, match=f"track waypoints must be real.*{msg}"):
            make_track(spec)


def test_a_track_too_long_for_its_spacing_is_refused():
    for end in (1e308, 1e200):
        with pytest.raises(ValueError, match="too long for the point spacing"):
            make_track(np.array([[0.0, 0.0], [end, 0.0]]))


def test_the_smoothing_of_a_waypoint_track_can_be_set(tmp_path):
    with pytest.warns(WaypointDeviationWarning):
        make_track(ZIGZAG)
    f = tmp_path / "zigzag.csv"
    np.savetxt(f, ZIGZAG, delimiter=",")
    with warnings.catch_warnings():
        warnings.simplefilter("error", WaypointDeviationWarning)
        for spec in (ZIGZAG, str(f)):
            p = make_track(spec, smoothing=0.0)  # interpolates: through every waypoint
            dist = np.min(np.hypot(ZIGZAG[:, None, 0] - p.x[None], ZIGZAG[:, None, 1] - p.y[None]), axis=1)
            assert dist.max() < 0.125
    # a circuit by name, smoothed harder than GCV chose, and the default left as it is
    default = make_track("Norisring")
    smooth = make_track("Norisring", smoothing=50.0)
    assert smooth is not default and make_track("Norisring") is default
    assert smooth.loop and smooth.length < default.length  # a smoothed lap cuts its corners
    with pytest.raises(ValueError, match="built exactly"):
        make_track("paper", smoothing=1.0)
    with pytest.raises(ValueError, match="smoothing must be a finite real number"):
        make_track(ZIGZAG, smoothing="a lot")


def test_a_smoothed_track_reaches_the_env():
    import gymnasium as gym

    import envs

    path = make_track(ZIGZAG, smoothing=0.0)
    env = gym.make(envs.ENV_ID, config={"track": path})
    assert env.unwrapped.path is path


def test_a_track_file_over_the_size_bound_is_refused_before_it_is_read(tmp_path, monkeypatch):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: 4 GiB of NULs on one line, no disk used
        fh.truncate(4 * 1024 ** 3)
    with pytest.raises(ValueError, match=r"track file .*big.csv' is over 134,217,728 bytes"):
        tracks_mod.read_track_csv(big)
    small = tmp_path / "small.csv"
    small.write_text("0,0\n1,0\n2,1\n3,3\n")
    assert small.stat().st_size == 16
    monkeypatch.setattr(tracks_mod, "MAX_TRACK_FILE_BYTES", 16)
    assert tracks_mod.read_track_csv(small).shape == (4, 2)  # 16 bytes: at the bound
    small.write_text("0,0\n1,0\n2,1\n3,3\n4,4\n")
    with pytest.raises(ValueError, match="is over 16 bytes"):
        tracks_mod.read_track_csv(small)


def test_the_fast_csv_reader_reads_what_the_line_reader_reads(tmp_path, monkeypatch):
    f = tmp_path / "t.csv"
    f.write_text("# a comment\nx_m;y_m;w\n0;0;3\n10.5,0.25,3,4\n\n20,1  # trailing comment\n30,3\n")
    fast = tracks_mod.read_track_csv(str(f))
    monkeypatch.setattr(tracks_mod, "_read_fast", lambda lines: None)
    slow = tracks_mod.read_track_csv(str(f))
    assert fast.shape == (4, 2) and np.array_equal(fast, slow)


@pytest.mark.parametrize("content, msg", [
    ("5\n6,7\n8,9\n", "line 1: expected at least two columns"),  # not taken for a header
    ("x,y\n0,0\nx,y\n", "line 3"),
    ("0,0\n1,1+2j\n", "line 2"),
    ("0,0\n1,1e999\n", "NaN or inf"),
])
def test_the_fast_csv_reader_leaves_bad_lines_to_the_line_reader(tmp_path, content, msg):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    with pytest.raises(ValueError, match=msg):
        make_track(str(f))
