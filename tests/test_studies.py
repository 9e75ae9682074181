"""Every study runs at a small size (--quick) and writes what it promises."""

import json
import math
import os
import subprocess
import sys

import pytest

from chainode.study import STUDIES
from chainode.study.__main__ import main

KEYS = {
    "verification": ["wave_speed_numerical", "wave_speed_theory"],
    "normal_force": ["cases"],
    "friction_coefficient": ["cases"],
    "depth": ["cases", "exponent"],
    "wave_law": ["cases"],
    "energy_balance": ["dissipated_fraction", "energy_residual", "cutoff_sphere"],
    "accuracy": ["orders", "crossover", "references"],
}


def _finite(x):
    if isinstance(x, dict):
        return all(_finite(v) for v in x.values())
    if isinstance(x, list):
        return all(_finite(v) for v in x)
    if isinstance(x, float):
        return math.isfinite(x)
    return True


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("studies")
    assert main(["all", "--quick", "--out", str(d), "--jobs", "2", "--quiet"]) == 0
    return d


@pytest.mark.parametrize("name", STUDIES)
def test_quick_study_writes_summary_report_data_and_figures(out, name):
    d = out / name
    s = json.loads((d / "summary.json").read_text())
    for k in KEYS[name]:
        assert k in s, k
        assert _finite(s[k]), (k, s[k])
    assert s["versions"]["chainode"]
    assert s["solver_statistics"]["cases"] >= (0 if name == "accuracy" else 1)
    files = os.listdir(d)
    assert "report.md" in files
    assert any(f.endswith(".csv") for f in files)
    pngs = [f for f in files if f.endswith(".png")]
    assert pngs and all(f[:-4] + ".svg" in files for f in pngs)
    report = (d / "report.md").read_text()
    for png in pngs:
        assert png in report


def test_index_report_links_every_study(out):
    idx = (out / "report.md").read_text()
    for name in STUDIES:
        assert f"({name}/report.md)" in idx
    s = json.loads((out / "summary.json").read_text())
    assert set(s["studies"]) == set(STUDIES)


def test_verification_numbers_agree(out):
    s = json.loads((out / "verification" / "summary.json").read_text())
    # formula (7) is a long-wave approximation; the paper's pair differs by 1.2 %
    assert abs(s["wave_speed_numerical"] / s["wave_speed_theory"] - 1) < 0.02


def test_energy_balance_ledger(out):
    s = json.loads((out / "energy_balance" / "summary.json").read_text())
    assert 0.5 < s["dissipated_fraction"] < 1.0
    assert s["energy_residual"] < 1e-7  # rtol 1e-10 in this study; measured ~3e-9
    shares = s["final_shares"]
    assert abs(sum(shares.values()) - 1.0) < 1e-6


def test_rerun_comes_from_the_cache_and_damage_is_detected(tmp_path):
    args = ["energy_balance", "--quick", "--out", str(tmp_path), "--quiet", "--jobs", "1"]
    assert main(args) == 0
    summary = tmp_path / "energy_balance" / "summary.json"
    st = json.loads(summary.read_text())["solver_statistics"]
    assert st["computed"] == st["cases"] == 2 and st["from_cache"] == 0
    first = json.loads(summary.read_text())["dissipated_fraction"]
    # warm: nothing computed, same numbers
    assert main(args) == 0
    s = json.loads(summary.read_text())
    assert s["solver_statistics"]["computed"] == 0 and s["solver_statistics"]["from_cache"] == 2
    assert s["dissipated_fraction"] == first
    # damage one entry (truncate it) and flip a byte in the other
    a, b = sorted((tmp_path / ".cache").glob("*.npz"))
    a.write_bytes(a.read_bytes()[:100])
    raw = bytearray(b.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    b.write_bytes(bytes(raw))
    assert main(args) == 0
    s = json.loads(summary.read_text())
    st = s["solver_statistics"]
    assert st["damaged_recomputed"] == 2 and st["computed"] == 2
    assert s["dissipated_fraction"] == first


@pytest.mark.parametrize("argv", [["nonsense"], ["energy_balance", "--jobs", "0"],
                                  ["energy_balance", "--method", "euler"], [],
                                  ["energy_balance", "--bogus"]])
def test_bad_name_or_option_exits_2_with_one_line(argv):
    p = subprocess.run([sys.executable, "-m", "chainode.study", *argv], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in p.stderr


def test_list():
    p = subprocess.run([sys.executable, "-m", "chainode.study", "--list"], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0
    names = [line.split()[0] for line in p.stdout.splitlines()]
    assert names == STUDIES + ["all"]
