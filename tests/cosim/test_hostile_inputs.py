"""What a hostile user found with the CLI, the Python API and the run folders (each test
reproduces one finding): a clear error naming the setting, its value and the allowed range; no
traceback; nothing already computed lost; run.json never left "running" by a run that has ended;
bounded sizes; a run folder's settings complete enough to repeat the run exactly."""
from __future__ import annotations

import errno
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cosim
import cosim.api as api
from cosim.cli import main
from cosim.scenario import SettingsError
from cosim.store import LOCK_FILE, RunFolder, read_parquet, row_count
from rows_helpers import to_old_layout

ROOT = Path(__file__).resolve().parents[2]


def _status(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


def _file(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- 2: campaign.toml is the complete settings, [experiment] t_max included ---------------------------
SHORT_CAMPAIGN = """
[experiment]
t_max = 0.2
[campaign]
controllers = ["nominal"]
throws_per_point = 2
[campaign.grid]
"nominal_model.scale" = [0.8]
"""


def test_a_campaign_run_again_from_its_campaign_toml_gives_the_same_rows(tmp_path, fmu_file):
    """t_max = 0.2 s ends each throw before its release ("not released"); campaign.toml left it
    out, so a campaign run from it had t_max = 2 s and released every throw."""
    first = api.run_campaign(_file(tmp_path, SHORT_CAMPAIGN), out=tmp_path / "a", workers=1, progress=False,
                             fmu=fmu_file)
    written = (first.folder / "campaign.toml").read_text()
    assert "[experiment]" in written and "t_max = 0.2" in written
    again = api.run_campaign(first.folder / "campaign.toml", out=tmp_path / "b", workers=1, progress=False,
                             fmu=fmu_file)
    a, b = read_parquet(first.folder / "results.parquet"), read_parquet(again.folder / "results.parquet")
    assert [r["flight_status"] for r in a] == ["not released"] * 2
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_resume_notices_a_changed_t_max(tmp_path, fmu_file, capsys):
    path = _file(tmp_path, SHORT_CAMPAIGN)
    out = tmp_path / "out"
    assert main(["campaign", "--config", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    (out / "run.json").write_text(json.dumps({"status": "interrupted"}))
    path.write_text(SHORT_CAMPAIGN.replace("t_max = 0.2", "t_max = 2.0"))
    assert main(["campaign", "--config", str(path), "--out", str(out), "--workers", "1", "--no-progress",
                 "--resume"]) == 2
    assert "other settings" in capsys.readouterr().err


def test_an_old_campaign_toml_without_experiment_still_resumes(tmp_path, fmu_file):
    """campaign.toml written before it held [experiment]: compared without it."""
    path = _file(tmp_path, SHORT_CAMPAIGN.replace("[experiment]\nt_max = 0.2\n", ""))
    out = tmp_path / "out"
    assert main(["campaign", "--config", str(path), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    text = (out / "campaign.toml").read_text()
    (out / "campaign.toml").write_text(text.replace("[experiment]\nt_max = 2.0\n", ""))
    (out / "run.json").write_text(json.dumps({"status": "interrupted"}))
    assert main(["campaign", "--config", str(path), "--out", str(out), "--workers", "1", "--no-progress",
                 "--resume"]) == 0


# --- 3: a t_max before the release ------------------------------------------------------------------
def test_a_t_max_before_the_release_is_refused_at_configuration(tmp_path, capsys, fmu_file):
    """It printed actual release nan and "landed" (the plant let the object go at t_max), exit 0."""
    assert main(["throw", "--config", str(_file(tmp_path, "[experiment]\nt_max = 0.1\n"))]) == 2
    err = capsys.readouterr().err
    assert "experiment.t_max = 0.1 s ends a throw before the controller's release" in err
    assert "allowed: [0.354, 60] s" in err and "nan" not in err


def test_a_throw_cut_before_its_release_says_not_released(fmu_file):
    r = cosim.simulate_throw(t_max=0.2, fmu=fmu_file)
    assert r.flight["status"] == "not released" and math.isnan(r.release_time) and math.isnan(r.target_error)
    assert r.data.shape[0] == round(0.2 / 0.006)


# --- 4: the Python API checks its arguments ---------------------------------------------------------
@pytest.mark.parametrize("kw, words", [
    (dict(parameters={"mode": 1.5}), "parameters.mode = 1.5 must be an integer in [0, 2] (got float)"),
    (dict(parameters={"mode": True}), "parameters.mode = True must be an integer"),
    (dict(parameters={"mode": "3"}), "parameters.mode = '3' must be an integer"),
    (dict(parameters={"adapt_robust": 1}), "parameters.adapt_robust = 1 must be true or false"),
    (dict(parameters={"tau_max1": "40"}), "parameters.tau_max1 [N.m] = '40' must be a number"),
    (dict(parameters={"tau_max1": math.nan}), "parameters.tau_max1 [N.m] = nan must be finite"),
    (dict(parameters={"no_such": 1}), "unknown key 'no_such' in parameters; allowed: mode,"),
    (dict(parameters=[("mode", 1)]), "parameters = [('mode', 1)] must be a dict"),
    (dict(t_max=1e7), "t_max [s] = 10000000.0 is out of range [0.1, 60]"),
    (dict(t_max=3000), "t_max [s] = 3000 is out of range [0.1, 60]"),
    (dict(t_max=math.nan), "t_max [s] = nan must be finite, in [0.1, 60]"),
    (dict(t_max=-1), "t_max [s] = -1 is out of range [0.1, 60]"),
    (dict(t_max=0), "t_max [s] = 0 is out of range [0.1, 60]"),
    (dict(t_max="2"), "t_max [s] = '2' must be a number"),
    (dict(config=5), "config = 5 must be None (the paper scenario), a path"),
    (dict(config=["plant"]), "config = ['plant'] must be None"),
    (dict(config={"plant": 5}), "a dict of settings maps table names to tables"),
    (dict(controller=["proposed"]), "controller = ['proposed']; allowed: nominal"),
    (dict(record="yes"), "record = 'yes' must be True or False"),
])
def test_simulate_throw_refuses_bad_arguments_naming_them(fmu_file, monkeypatch, kw, words):
    from cosim import master
    monkeypatch.setattr(master, "run_throw", lambda *a, **k: pytest.fail("a throw ran"))
    with pytest.raises(ValueError) as info:
        cosim.simulate_throw(fmu=fmu_file, **kw)
    assert words in str(info.value), str(info.value)


def test_set_values_checks_the_model_description_types(fmu_file):
    from cosim.controller_fmu import ControllerFMU
    with ControllerFMU(fmu_file) as c:
        for name, value, words in [("mode", 1.5, "must be an integer (Integer), not float"),
                                   ("mode", True, "must be an integer (Integer), not bool"),
                                   ("mode", "1", "must be an integer (Integer), not str"),
                                   ("adapt_robust", 1, "must be true or false (Boolean), not int"),
                                   ("tau_max1", True, "must be a number (Real), not bool"),
                                   ("tau_max1", "40", "must be a number (Real), not str")]:
            with pytest.raises(ValueError, match=rf"controller parameter {name} = .*{re.escape(words)}"):
                c.set_values({name: value})
        c.set_values({"mode": np.int64(1), "tau_max1": np.float64(40.0), "adapt_robust": np.bool_(True)})


def test_run_campaign_and_run_experiment_refuse_a_config_of_the_wrong_shape(tmp_path, fmu_file):
    with pytest.raises(ValueError, match="config = 5 must be the path of a campaign file"):
        cosim.run_campaign(5, out=tmp_path / "o", fmu=fmu_file)
    with pytest.raises(ValueError, match="out = 3 must be a folder path"):
        cosim.run_campaign(tmp_path / "c.toml", out=3, fmu=fmu_file)
    with pytest.raises(ValueError, match="config = 5 must be None"):
        cosim.run_experiment(5, out=tmp_path / "o", fmu=fmu_file)
    assert not (tmp_path / "o").exists()


# --- 7: a damaged row file ---------------------------------------------------------------------------
@pytest.fixture
def interrupted_run(tmp_path, fmu_file):
    out = tmp_path / "run"
    assert main(["experiment", "--throws", "2", "--no-progress", "--out", str(out)]) == 0
    (out / "run.json").write_text(json.dumps({"status": "interrupted", "fmi_version": 2}))
    return out


@pytest.mark.parametrize("content, why", [
    (b"{}", "no point, controller, throw"),
    (b"", "empty"),
    (b'{"point": 0, "controller": "nominal", "thr', "not valid JSON"),
    (b"[1, 2]", "a JSON list, not an object"),
    (b"\xff\xfe{}", "not UTF-8 text"),
])
def test_resume_over_a_damaged_row_file_names_it_and_leaves_the_status(interrupted_run, capsys, content, why):
    """An old run folder (one JSON file per row; the new layout's damage: test_store_layout.py)."""
    victim = to_old_layout(interrupted_run)[2]
    victim.write_bytes(content)
    assert main(["experiment", "--resume", "--no-progress", "--out", str(interrupted_run)]) == 2
    err = capsys.readouterr().err
    assert str(victim) in err and why in err and "Traceback" not in err, err
    assert _status(interrupted_run)["status"] == "interrupted"
    assert not (interrupted_run / LOCK_FILE).exists()


# --- 9: a full disk ------------------------------------------------------------------------------------
def test_a_full_disk_names_the_file_and_marks_the_run_failed(tmp_path, fmu_file, capsys, monkeypatch):
    calls = []
    real = np.savetxt

    def savetxt(f, *a, **k):                        # the trace CSVs: the 5th finds the disk full
        calls.append(1)
        if len(calls) >= 5:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(f, *a, **k)
    monkeypatch.setattr(np, "savetxt", savetxt)
    out = tmp_path / "run"
    assert main(["experiment", "--throws", "3", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"cannot write {out}/traces/" in err and "No space left on device" in err, err
    assert "free some space" in err and "--resume" in err
    status = _status(out)
    assert status["status"] == "failed" and status["done"] == 4 and "No space left" in status["message"]
    assert not (out / LOCK_FILE).exists()
    monkeypatch.setattr(np, "savetxt", real)
    assert main(["experiment", "--resume", "--no-progress", "--out", str(out)]) == 0
    assert _status(out)["status"] == "complete" and row_count(out) == 9


def test_run_json_is_written_in_place_when_the_disk_has_no_room_for_a_new_file(tmp_path, monkeypatch):
    from cosim import store
    from cosim.files import write_error
    folder = RunFolder(tmp_path / "run")
    with folder.open("[experiment]\n"):
        def full(path, text):
            raise write_error(path, OSError(errno.ENOSPC, "No space left on device"))
        monkeypatch.setattr(store, "write_text", full)
        folder.set_status("failed", done=3, total=9, message="cannot write x: No space left on device")
    assert _status(tmp_path / "run")["status"] == "failed"


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_a_real_full_disk(tmp_path, fmu_file):
    """A 2 MB tmpfs (root only): the traces fill it within a few throws."""
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "2m"):
        pytest.skip("mounting a tmpfs needs root")
    try:
        out = disk / "run"
        proc = subprocess.run([sys.executable, "-m", "cosim.cli", "experiment", "--throws", "5", "--no-progress",
                               "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert proc.returncode == 2, proc.stderr
        assert f"cannot write {out}/" in proc.stderr and "No space left on device" in proc.stderr
        assert "Traceback" not in proc.stderr
        status = _status(out)
        assert status["status"] == "failed" and status["done"] >= 1
        assert not (out / LOCK_FILE).exists()
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# --- 11: bounded messages ----------------------------------------------------------------------------
def test_a_file_with_many_unknown_keys_gives_a_short_message(tmp_path, capsys, fmu_file):
    """It wrote 2.1 GB to stderr for 2 million keys, each line repeating the 85 allowed names."""
    lines = ["[controller]"] + [f"k{i} = 1" for i in range(200_000)] + ["[plant]"] + \
            [f"p{i} = 1" for i in range(50_000)]
    path = _file(tmp_path, "\n".join(lines) + "\n")
    assert main(["throw", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err) < 8000, len(err)
    assert "unknown keys 'k0', 'k1'" in err and "and 199990 more in [controller]" in err
    assert "and 49990 more in [plant]" in err
    assert err.count("adapt_robust") == 1, "the allowed names are listed once per table"


def test_a_huge_value_is_not_echoed_whole(tmp_path, capsys, fmu_file):
    path = _file(tmp_path, f'[plant]\nobject_mass_kg = "{"x" * 5_000_000}"\n[controller]\ntau_max1 = "{"y" * 5_000_000}"\n')
    assert main(["throw", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err) < 6000 and "characters" in err and "object_mass_kg" in err and "tau_max1" in err


def test_a_settings_file_too_large_is_refused(tmp_path, capsys):
    path = tmp_path / "big.toml"
    with open(path, "w") as f:
        f.write("[controller]\n")
        f.write("# " + "z" * (17 * 2**20) + "\n")
    assert main(["throw", "--config", str(path)]) == 2
    assert "a settings file is at most 16777216 bytes" in capsys.readouterr().err


def test_many_errors_are_counted_not_all_listed():
    err = SettingsError("f.toml", [f"problem {i}" for i in range(1000)])
    text = str(err)
    assert "1000 errors" in text and "... and 970 more" in text and len(err.errors) == 1000 and len(text) < 2000


# --- 8 at the command: a plant step refused at configuration -----------------------------------------
@pytest.mark.parametrize("text, words", [
    ("[plant]\ninternal_step_s = 1e-8\n", "PlantConfig.internal_step_s = 1e-08 is out of range"),
    ("[plant]\nbelt_stiffness_Nm_per_rad = 1e-9\n", "belt_stiffness_Nm_per_rad = 1e-09 is out of range; allowed: [1,"),
])
def test_plant_numerics_that_cannot_run_are_refused_before_any_throw(tmp_path, capsys, fmu_file, text, words):
    assert main(["throw", "--config", str(_file(tmp_path, text))]) == 2
    err = capsys.readouterr().err
    assert words in err and "--resume" not in err and "Traceback" not in err


# --- 12: smaller ones ---------------------------------------------------------------------------------
def test_a_settings_file_that_is_not_utf8_is_named(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes('[plant]\n# Gewicht in Kilogramm (ca. 10 g, gemessen mit der Küchenwaage)\n'.encode("latin-1"))
    assert main(["throw", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "not UTF-8 text" in err and "byte 0xfc" in err


@pytest.mark.parametrize("target, words", [("dir", "is a folder"), ("/dev/null", "is not a regular file"),
                                           ("missing.toml", "not found")])
def test_config_that_is_not_a_file_says_what_it_is(tmp_path, capsys, target, words):
    path = tmp_path if target == "dir" else Path(target) if target.startswith("/") else tmp_path / target
    assert main(["throw", "--config", str(path)]) == 2
    assert words in capsys.readouterr().err
    assert main(["campaign", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    assert words in capsys.readouterr().err


def test_resume_on_a_missing_folder_does_not_create_it(tmp_path, capsys, fmu_file):
    out = tmp_path / "nothing" / "here"
    assert main(["experiment", "--resume", "--no-progress", "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.exists() and not out.parent.exists()


def test_a_key_outside_any_table_is_called_that(tmp_path, capsys):
    assert main(["throw", "--config", str(_file(tmp_path, "a = 1\n[plant]\nobject_mass_kg = 0.02\n"))]) == 2
    err = capsys.readouterr().err
    assert "key outside any table: a = 1" in err and "unknown table [a]" not in err


def test_cosim_plan_names_itself_once(capsys):
    assert main(["plan", "--no-figures", "--snap", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("cosim plan") == 1 and "--snap [s] = 5.0 is out of range" in err


def test_resume_with_another_fmi_version_is_refused(tmp_path, capsys, fmu_file):
    out = tmp_path / "run"
    assert main(["experiment", "--throws", "1", "--no-progress", "--out", str(out)]) == 0
    assert _status(out)["fmi_version"] == 2
    (out / "run.json").write_text(json.dumps({**_status(out), "status": "interrupted"}))
    assert main(["experiment", "--resume", "--fmi", "3", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "fmi_version = 2" in err and "--fmi 2" in err
    assert _status(out)["status"] == "interrupted"
    assert main(["experiment", "--resume", "--fmi", "2", "--no-progress", "--out", str(out)]) == 0
