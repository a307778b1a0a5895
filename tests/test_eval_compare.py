"""The comparison command: outputs recomputable from traces, --jobs invariance, bad arguments, figures.

Two tiny controllers of this file's own drive a short arc-shaped waypoint track, so the tests do
not depend on the real controllers and stay fast. They are registered for this module only, before
any run, so the forked workers of ``--jobs 2`` know them too.
"""
import json
import shutil
import math
import struct
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("envs.lane_following", reason="the env is not built yet")

import agents.base
from agents import Controller, register_controller
from eval import compare, io, metrics, outputs, plan, runner, table
from eval.__main__ import main


class _Proportional(Controller):
    """Curvature feed-forward plus proportional feedback on lateral and yaw error (test only)."""

    name = "test-proportional"

    def act(self, state, observation=None):
        p = self.path.project(state.x, state.y, state.heading)
        delta = math.atan(self.params.wheelbase_m * p.curvature) - 0.3 * p.lateral_error - 0.8 * p.yaw_error
        return self.params.steering_ratio * delta


class _FullLock(Controller):
    """Always full left lock: leaves the road (test only)."""

    name = "test-full-lock"

    def act(self, state, observation=None):
        return self.params.max_steering_wheel_angle_rad


@pytest.fixture(scope="module", autouse=True)
def _test_controllers():
    """Register the two test controllers for this module only (other tests list the registry)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(agents.base, "_REGISTRY", dict(agents.base._REGISTRY))
        register_controller("test-proportional", _Proportional)
        register_controller("test-full-lock", _FullLock)
        yield

# A 45 m track: 15 m straight, then a gentle left arc of radius 60 m.
_theta = np.linspace(0.0, 30.0 / 60.0, 31)
ARC = ("arc", np.vstack([np.c_[np.linspace(0.0, 15.0, 16), np.zeros(16)][:-1],
                         np.c_[15.0 + 60.0 * np.sin(_theta), 60.0 * (1.0 - np.cos(_theta))]]))
SPEED = [20.0]


@pytest.fixture(scope="module")
def one_comparison(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    rows = compare.run_comparison(tracks=[ARC], speeds_kph=SPEED,
                                  controllers=["test-proportional", "test-full-lock"],
                                  seeds=[0], jobs=1, out_dir=out, progress=False)
    return out, rows


def test_rows_and_files(one_comparison):
    out, rows = one_comparison
    saved = json.loads((out / "results.json").read_text())["rows"]
    assert [(r["controller"], r["track"], r["speed_kph"], r["seed"]) for r in saved] == [
        ("test-proportional", "arc", 20.0, 0), ("test-full-lock", "arc", 20.0, 0)]
    for r in saved:
        assert list(r) == runner.row_fields()  # the metrics define the row
        assert r["control_rate_hz"] == 100.0
    good, off = saved
    assert good["completed"] is True and good["outcome"] == "completed"
    assert good["max_lateral_m"] < 0.5
    # leaving the road is a result, with figures up to the exit
    assert off["completed"] is False and off["outcome"] == "left_road"
    assert off["max_lateral_m"] > 1.0 and off["steps"] > 0
    table = (out / "table.md").read_text()
    assert "## Track `arc`" in table and "test-proportional" in table and "†" in table


def test_results_recomputed_from_trace_csvs(one_comparison):
    out, _ = one_comparison
    rows = json.loads((out / "results.json").read_text())["rows"]
    for row in rows:
        trace = io.read_trace(out / row["trace"])
        assert list(trace) == list(runner.TRACE_COLUMNS)
        again = metrics.trace_metrics(trace)
        assert list(again) == list(metrics.METRIC_NAMES)
        for key, value in again.items():
            if value != value:  # NaN (no figure, e.g. a run that never settles) is null in JSON
                assert row[key] is None, key
            else:
                assert row[key] == pytest.approx(value, rel=1e-8, abs=1e-9), key
        assert row["steps"] == len(trace["time"]) - 1
        assert row["control_rate_hz"] == pytest.approx(1.0 / np.mean(np.diff(trace["time"])))
    reference = io.read_trace(out / "traces" / "arc_reference.csv")
    assert rows[0]["path_length_m"] == pytest.approx(reference["s"][-1], rel=1e-9)
    # the traces are gzip-compressed CSV that numpy reads as it is
    path = out / rows[0]["trace"]
    assert path.suffix == ".gz" and path.read_bytes()[:2] == b"\x1f\x8b"
    plain = np.loadtxt(path, delimiter=",", skiprows=2)  # the comment line, the header
    col = list(runner.TRACE_COLUMNS).index("lateral_error")
    np.testing.assert_array_equal(plain[:, col], io.read_trace(path)["lateral_error"])


def test_compressed_csv_is_byte_for_byte_reproducible(tmp_path):
    cols = {"a": np.arange(5.0), "b": np.linspace(0, 1, 5)}
    io.write_csv(tmp_path / "one.csv.gz", cols, comment="x")
    io.write_csv(tmp_path / "two.csv.gz", cols, comment="x")
    assert (tmp_path / "one.csv.gz").read_bytes() == (tmp_path / "two.csv.gz").read_bytes()
    back = io.read_trace(tmp_path / "one.csv.gz")
    assert list(back) == ["a", "b"] and np.array_equal(back["b"], cols["b"])


def test_figures_are_valid_pngs(one_comparison):
    out, _ = one_comparison
    pngs = sorted((out / "figures").glob("*.png"))
    assert [p.name for p in pngs] == ["arc_20kph.png", "arc_20kph_plan.png"]
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert data[12:16] == b"IHDR"
        width, height = struct.unpack(">II", data[16:24])
        assert width >= 400 and height >= 400
        assert len(data) > 10_000
    assert not list(out.rglob("*.tmp")), "a temp file was left behind"


def test_jobs_2_equals_jobs_1(tmp_path):
    kwargs = dict(tracks=[ARC], speeds_kph=SPEED, controllers=["test-proportional", "test-full-lock"],
                  seeds=[0, 1], overrides={"position_noise_std": 0.02}, figures=False, progress=False)
    serial = compare.run_comparison(jobs=1, out_dir=tmp_path / "j1", **kwargs)
    parallel = compare.run_comparison(jobs=2, out_dir=tmp_path / "j2", **kwargs)

    def strip(rows):
        return [{k: (None if v != v else v) for k, v in r.items() if k not in metrics.TIMING_METRICS} for r in rows]

    assert strip(serial) == strip(parallel)
    saved = [json.loads((tmp_path / d / "results.json").read_text())["rows"] for d in ("j1", "j2")]
    assert strip(saved[0]) == strip(saved[1])
    assert "`position_noise_std=0.02`" in (tmp_path / "j1" / "table.md").read_text()
    # the seeds matter (noise), so equality is not vacuous
    assert serial[0]["rms_lateral_m"] != serial[1]["rms_lateral_m"]
    for row in serial:
        a = io.read_trace(tmp_path / "j1" / row["trace"])
        b = io.read_trace(tmp_path / "j2" / row["trace"])
        for col in runner.TRACE_COLUMNS:
            if col != "cycle_time_s":
                np.testing.assert_array_equal(a[col], b[col], err_msg=col)


def test_cli_writes_outputs_and_prints_the_table(tmp_path, capsys):
    rc = main(["compare", "--track", "double-lane-change", "--speeds", "20", "--controllers", "test-proportional",
               "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "## Track `double-lane-change`" in printed
    assert (tmp_path / "table.md").read_text().strip() == printed.strip()
    assert (tmp_path / "traces" / "double-lane-change_20kph_test-proportional_seed0.csv.gz").is_file()
    assert (tmp_path / "figures" / "double-lane-change_20kph.png").is_file()
    assert "## Against the bound" in printed and "No physical bound is cached" not in printed
    rc = main(["compare", "--track", "double-lane-change", "--speeds", "20", "--controllers", "test-proportional",
               "--set", "comm_delay_s=0.05", "--out", str(tmp_path / "other"), "--no-progress", "--no-figures"])
    printed = capsys.readouterr().out
    assert rc == 0 and "## Against the bound" not in printed and "No physical bound is cached" in printed


@pytest.mark.parametrize("argv, expected", [
    (["--track", "no-such-track"], ["unknown track 'no-such-track'", "paper", "double-lane-change", "Norisring"]),
    (["--controllers", "no-such-ctrl"], ["unknown controller 'no-such-ctrl'", "pure-pursuit", "stanley"]),
    (["--set", "no_such_key=1"], ["no_such_key", "speed_limit_kph"]),
    (["--set", "track=paper"], ["--track"]),
    (["--set", "oops"], ["key=value"]),
    (["--speeds", "10", "-5"], ["bad speed", "-5"]),
    (["--speeds", "fast"], ["bad speed", "fast"]),
    (["--speeds", "1e-3"], ["bad speed", "1e-3", "from 2 to 150"]),  # positive, but hours of steps a lap
    (["--out", "/dev/null/x"], ["--out", "'/dev/null' is not a writable folder"]),  # refused before any run
    (["--seeds", "0"], ["--seeds"]),
    (["--jobs", "100000"], ["--jobs 100000: at most", "per CPU"]),  # a worker each would fill the memory
    (["--set", "comm_delay_s=" + "[" * 50_000 + "]" * 50_000], ["nested too deeply"]),  # not a RecursionError
    # a cross-check that fails only at the second speed, found before the first speed runs
    (["--speeds", "20", "10", "--set", "initial_speed_kph=15"], ["at 10 km/h", "initial_speed_kph"]),
])
def test_bad_arguments_exit_2_before_running(argv, expected, tmp_path, capsys):
    out = tmp_path / "out"
    if "--controllers" not in argv:
        argv = ["--controllers", "test-proportional", *argv]
    with pytest.raises(SystemExit) as exc:
        main(["compare", "--out", str(out), "--no-progress", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    for text in expected:
        assert text in err
    assert not out.exists(), "nothing may run (or be written) after a bad argument"


def test_track_resolution():
    from envs.tracks import CIRCUITS_DIR

    assert plan.resolve_track("double-lane-change")[0] == "double-lane-change"
    assert plan.resolve_track("norisring") == ("Norisring", "Norisring")  # a registered name, any case
    assert plan.resolve_track("Norisring.csv") == ("Norisring", "Norisring")
    label, spec = plan.resolve_track(str(CIRCUITS_DIR / "Norisring.csv"))  # a file path
    assert label == "Norisring" and Path(spec).is_file()
    with pytest.raises(ValueError, match="does not load"):
        plan.resolve_track(("bad", np.full((5, 2), np.nan)))


def test_parse_overrides():
    assert plan.parse_overrides(["a=1", "b=0.5", "c=true", "d=[1, 2]", "e=name", "f=x=y"]) == {
        "a": 1, "b": 0.5, "c": True, "d": [1, 2], "e": "name", "f": "x=y"}


def _row(controller, speed, seed, value, completed=True):
    return {"controller": controller, "track": "paper", "speed_kph": speed, "seed": seed, "completed": completed,
            "max_lateral_m": value, "rms_lateral_m": value, "max_yaw_rad": value, "rms_yaw_rad": value,
            "rms_steering_rate_rad_s": 0.0, "peak_lateral_accel_mps2": 0.0, "control_rate_hz": 100.0,
            "mean_cycle_time_s": 1e-4, "duration_s": 1.0, "distance_m": 1.0}


def test_table_layout_paper_reference_and_spread():
    rows = [_row("clothoid", 10.0, 0, 1.0), _row("clothoid", 10.0, 1, 3.0),
            _row("pure-pursuit", 10.0, 0, 0.5, completed=False), _row("pure-pursuit", 10.0, 1, 0.5)]
    text = table.format_table(rows)
    header = next(line for line in text.splitlines() if line.startswith("| Speed limit"))
    assert header.split(" | ")[1:3] == ["ε_d,max (m) clothoid", "ε_d,max (m) pure-pursuit"]
    line = next(line for line in text.splitlines() if line.startswith("| 10 |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == "2.0000 ± 1.4142 (*0.109*)"          # mean ± sample std, then the paper's value
    assert cells[2] == "0.5000 ± 0.0000 † (*0.381*)"        # a run that did not complete is marked
    assert cells[4] == "0.5000 ± 0.0000 † (*0.139*)"        # max yaw, PP at 10 km/h
    assert cells[8] == "0.5000 ± 0.0000 † (*0.03148*)"      # RMS yaw, PP at 10 km/h


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")

    def fail(fh):
        fh.write("half a fil")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        io.atomic_write(target, fail)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["results.json"]
    io.atomic_write(target, lambda fh: fh.write("new"))
    assert target.read_text() == "new" and (target.stat().st_mode & 0o777) == io.file_mode()


def test_stale_temporary_files_are_removed(tmp_path):
    dead = tmp_path / ".results.json.999999999.abc123.tmp"  # no such process
    dead.write_text("half")
    alive = tmp_path / f".results.json.{__import__('os').getpid()}.abc123.tmp"  # ours: in flight
    alive.write_text("half")
    other = tmp_path / ".notes.tmp"  # not ours
    other.write_text("x")
    assert io.remove_stale_temporaries(tmp_path) == [dead]
    assert alive.exists() and other.exists()


def test_results_csv_reads_with_pandas(tmp_path):
    pd = pytest.importorskip("pandas")
    rows = compare.run_comparison(tracks=[ARC], speeds_kph=SPEED, controllers=["test-proportional"], seeds=[0, 1],
                                  overrides={"position_noise_std": 0.02}, out_dir=tmp_path / "o", figures=False,
                                  progress=False)
    df = pd.read_csv(tmp_path / "o" / "results.csv")
    assert len(df) == 2 and list(df["seed"]) == [0, 1]
    assert list(df["position_noise_std"]) == [0.02, 0.02]  # the overrides are columns
    assert set(metrics.METRIC_NAMES) <= set(df.columns)
    assert df["rms_lateral_m"].tolist() == [r["rms_lateral_m"] for r in rows]  # round-trips exactly


def test_an_interrupted_comparison_leaves_the_old_outputs_whole(tmp_path, monkeypatch):
    out = tmp_path / "o"
    kwargs = dict(tracks=[ARC], speeds_kph=SPEED, controllers=["test-proportional"], figures=False, progress=False)
    compare.run_comparison(out_dir=out, **kwargs)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(compare, "format_table", interrupted)  # after the traces, before results.json
    with pytest.raises(KeyboardInterrupt):
        compare.run_comparison(out_dir=out, seeds=[5], **kwargs)
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before  # no new trace beside the old results.json
    assert [p.name for p in tmp_path.iterdir()] == ["o"]  # no staging folder left


def test_out_folders_that_cannot_be_written_are_refused_before_running(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    for bad, match in [("/dev/null/x", "not a writable folder"), (tmp_path / "mine", "not a comparison's outputs")]:
        with pytest.raises(ValueError, match=match):
            compare.run_comparison(tracks=[ARC], speeds_kph=SPEED, controllers=["test-proportional"], out_dir=bad,
                                   progress=False)


def test_a_folder_is_replaced_only_if_it_holds_a_comparison_and_nothing_else(tmp_path, monkeypatch):
    from eval.outputs import check_out_dir

    user = tmp_path / "user"
    user.mkdir()
    (user / "results.json").write_text('{"mine": 1}')
    (user / "thesis.tex").write_text("precious")
    with pytest.raises(ValueError, match=r"holds 'thesis.tex', which a comparison's outputs do not"):
        check_out_dir(user)
    (user / "thesis.tex").unlink()
    (user / "results.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="its results.json is not a comparison's"):
        check_out_dir(user)
    (user / "results.json").write_text("{half")
    with pytest.raises(ValueError, match="its results.json is not a comparison's"):
        check_out_dir(user)
    (user / "results.json").write_text('{"mine": 1}')
    with pytest.raises(ValueError, match="not a JSON object with 'rows', 'meta'"):
        check_out_dir(user)
    (user / "results.json").write_text('{"rows": [], "meta": {}}')
    assert check_out_dir(user) == user
    (user / "figures").mkdir()
    (user / "figures" / "plot.png").write_bytes(b"")
    assert check_out_dir(user) == user
    (user / "figures" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="holds 'figures/notes.txt'"):
        check_out_dir(user)
    (user / "figures" / "notes.txt").unlink()
    # a file browser's metadata files do not make the folder a user's, at the top or in figures/ ...
    (user / ".DS_Store").write_bytes(b"\0")
    (user / "figures" / "Thumbs.db").write_bytes(b"\0")
    assert check_out_dir(user) == user
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / ".DS_Store").write_bytes(b"\0")
    assert check_out_dir(fresh) == fresh  # only those: empty
    # ... but a folder of that name is not one of them, nor a user's file beside them
    (fresh / ".DS_Store").unlink()
    (fresh / ".DS_Store").mkdir()
    with pytest.raises(ValueError, match="no results.json"):
        check_out_dir(fresh)
    (user / ".DS_Store").unlink()
    (user / "._results.json").write_bytes(b"\0")  # macOS AppleDouble files, and any case of desktop.ini
    (user / "Desktop.ini").write_bytes(b"\0")
    assert check_out_dir(user) == user
    # an output's name is refused when it is not its kind of entry: a folder of the user's files named
    # like a file the comparison writes, or a file (or a link) where it writes a folder
    (user / "results.csv").mkdir()
    (user / "results.csv" / "mythesis.tex").write_text("precious")
    with pytest.raises(ValueError, match=r"holds 'results.csv/'"):
        check_out_dir(user)
    shutil.rmtree(user / "results.csv")
    shutil.rmtree(user / "figures")
    (user / "figures").write_text("user notes")
    with pytest.raises(ValueError, match=r"holds 'figures'"):
        check_out_dir(user)
    (user / "figures").unlink()
    (tmp_path / "mine").mkdir()
    (user / "traces").symlink_to(tmp_path / "mine", target_is_directory=True)
    with pytest.raises(ValueError, match=r"holds 'traces/'"):
        check_out_dir(user)
    (user / "traces").unlink()
    assert check_out_dir(user) == user
    monkeypatch.chdir(user)
    for out in (".", "..", str(tmp_path)):
        with pytest.raises(ValueError, match="is \\(or holds\\) the working folder"):
            check_out_dir(out)


def test_merge_refuses_to_write_over_a_folder_it_reads(tmp_path):
    from eval.compare import run_comparison
    from eval.merge import merge

    kw = dict(tracks=["double-lane-change"], speeds_kph=[20], figures=False, progress=False)
    run_comparison(controllers=["stanley"], out_dir=tmp_path / "runs" / "a", **kw)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    for out in (tmp_path / "runs" / "a", tmp_path / "runs" / "a" / ".." / "a"):
        with pytest.raises(ValueError, match="being merged"):
            merge([tmp_path / "runs" / "a"], out)
    (tmp_path / "runs" / "results.json").write_text('{"rows": [], "meta": {}}')  # so that runs/ looks replaceable
    with pytest.raises(ValueError, match="holds 'a/'|being merged"):
        merge([tmp_path / "runs" / "a"], tmp_path / "runs")
    (tmp_path / "runs" / "results.json").unlink()
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_tracks_whose_files_would_collide_are_refused(tmp_path):
    a, b = tmp_path / "a b.csv", tmp_path / "a-b.csv"
    for p in (a, b):
        p.write_text("x_m,y_m\n0,0\n10,0\n20,1\n30,3\n40,6\n")
    with pytest.raises(ValueError, match="same output files"):
        plan.plan_comparison(tracks=[str(a), str(b)], controllers=["test-proportional"])


def test_merge_gathers_comparisons_of_the_same_config(tmp_path):
    from eval.compare import run_comparison
    from eval.merge import merge

    kw = dict(tracks=["double-lane-change"], speeds_kph=[20], figures=False, progress=False)
    a = run_comparison(controllers=["stanley"], out_dir=tmp_path / "a", **kw)
    b = run_comparison(controllers=["pure-pursuit"], out_dir=tmp_path / "b", **kw)
    rows = merge([tmp_path / "a", tmp_path / "b"], tmp_path / "m")
    assert [r["controller"] for r in rows] == ["stanley", "pure-pursuit"]
    assert rows[0]["rms_lateral_m"] == a[0]["rms_lateral_m"] and rows[1]["rms_lateral_m"] == b[0]["rms_lateral_m"]
    assert "stanley" in (tmp_path / "m" / "table.md").read_text()
    assert (tmp_path / "m" / rows[0]["trace"]).resolve().is_file()
    again = merge([tmp_path / "m"], tmp_path / "mm")  # a merged folder merges again; its traces still resolve
    assert rows[0]["trace"].startswith("../") and (tmp_path / "mm" / again[0]["trace"]).resolve().is_file()
    run_comparison(controllers=["stanley"], out_dir=tmp_path / "c", overrides={"comm_delay_s": 0.2}, **kw)
    with pytest.raises(ValueError, match="same env config"):
        merge([tmp_path / "a", tmp_path / "c"], tmp_path / "m2")
    with pytest.raises(ValueError, match="not a comparison"):
        merge([tmp_path / "nothing"], tmp_path / "m3")
    (tmp_path / "bad").mkdir()
    good = json.loads((tmp_path / "a" / "results.json").read_text())
    (tmp_path / "bad" / "results.json").write_text(json.dumps({**good, "meta": [1]}))
    with pytest.raises(ValueError, match="'meta' is not a dict"):
        merge([tmp_path / "bad"], tmp_path / "m4")
    for text, says in (("{half", "is not JSON"), ("[1, 2]", "no 'rows' list"), ('{"rows": []}', "no 'rows' list"),
                       ('{"rows": [{"track": "paper"}], "meta": {}}', "row 0 lacks controller, model_seed, speed_kph"),
                       ('{"rows": [1]}', "row 0 lacks every field"), ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
                       (json.dumps({**good, "rows": [{**good["rows"][0], "rms_lateral_m": float("nan")}]}),
                        "rms_lateral_m is nan, not a finite number or null"),
                       (json.dumps({**good, "rows": [{**good["rows"][0], "model_seed": "0"}]}), "model_seed is '0'"),
                       (json.dumps({**good, "rows": [{**good["rows"][0], "speed_kph": "20"}]}), "speed_kph is '20'"),
                       (json.dumps({**good, "rows": [{**good["rows"][0], "trace": "/etc/passwd"}]}),
                        "trace '/etc/passwd' is not a path relative to its folder")):
        (tmp_path / "bad" / "results.json").write_text(text)
        with pytest.raises(ValueError, match=says):
            merge([tmp_path / "a", tmp_path / "bad"], tmp_path / "m4")
        assert not (tmp_path / "m4").exists()


def test_read_trace_is_bounded_after_decompression(tmp_path, monkeypatch):
    import gzip

    path = tmp_path / "t.csv.gz"
    io.write_csv(path, {"a": np.arange(3.0), "b": np.ones(3)}, comment="x")
    assert list(io.read_trace(path)) == ["a", "b"]
    with gzip.open(tmp_path / "bomb.csv.gz", "wt") as fh:  # small on disk, large unpacked
        fh.write("a\n" + "1\n" * 5000)
    monkeypatch.setattr(io, "MAX_TRACE_CHARS", 4096)
    with pytest.raises(ValueError, match=r"bomb.csv.gz' is over 4,096 characters"):
        io.read_trace(tmp_path / "bomb.csv.gz")
    (tmp_path / "empty.csv").write_text("# only a comment\n")
    with pytest.raises(ValueError, match="has no header line"):
        io.read_trace(tmp_path / "empty.csv")


def test_read_json_refuses_a_file_over_its_bound_unread(tmp_path, monkeypatch):
    f = tmp_path / "r.json"
    f.write_text('{"rows": []}')
    assert io.read_json(f) == {"rows": []}
    monkeypatch.setattr(io, "MAX_JSON_BYTES", 8)
    with pytest.raises(ValueError, match=r"r.json' is over 8 bytes"):
        io.read_json(f)
    f.write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match="is not JSON"):
        io.read_json(f)
