"""Every study runs at a small size (--quick) and writes what it promises."""

import json
import math
import os
import subprocess
import sys

import pytest

import chainode as cn
from chainode.study import STUDIES
from chainode.study.__main__ import main

KEYS = {
    "verification": ["wave_speed_numerical", "wave_speed_theory"],
    "normal_force": ["cases"],
    "friction_coefficient": ["cases"],
    "depth": ["cases", "exponent", "exponent_floor", "exponent_dominance_spread"],
    "wave_law": ["cases"],
    "energy_balance": ["dissipated_fraction", "energy_residual", "cutoff_sphere"],
    "accuracy": ["orders", "crossover", "references"],
    "extensions": ["variants"],
    "depth_map": ["exponent", "exponent_floor", "exponent_dominance_spread",
                  "velocity_exponent", "collapse_fit", "crest_gap_min_widths"],
    "contact_laws": ["friction_case", "exponent", "exponent_change"],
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
    # in this process (--jobs 1): its kernels are compiled once, here, not again in
    # each worker of a pool (the studies' pool is tested by test_lost_runs)
    assert main(["all", "--quick", "--out", str(d), "--jobs", "1", "--quiet"]) == 0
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
    # the study reports the run it made: the same chain simulated here (the
    # quick study: N = 30, mu = 0.3, F_y = 6 N, 3 ms, rtol 1e-10)
    # (in a worker process: code compiled elsewhere may take other steps, so
    # the fraction to its integration error at rtol 1e-10, ~1e-9, and the
    # residual, which moves with rounding, to its size)
    r = cn.simulate(cn.Chain(n=30, mu=0.3, normal_force=6.0), 3e-3, rtol=1e-10, n_out=601)
    assert s["dissipated_fraction"] == pytest.approx(r.dissipated_fraction, rel=1e-8)
    assert 0.2 < s["energy_residual"] / r.energy_residual < 5.0
    # and most of the input goes to friction (Fig. 12): 0.979 in the full study
    assert 0.9 < s["dissipated_fraction"] < 1.0
    shares = s["final_shares"]
    assert abs(sum(shares.values()) - 1.0) < 1e-6


def test_committed_headline_values():
    # the committed full studies (studies/, python -m chainode.study all):
    # the paper calls the depth "roughly inverse" to mu F_y (Fig. 8); formula
    # (7) within 2 % of the numerical speed (Fig. 3, the paper has 1.2 %)
    root = os.path.join(os.path.dirname(__file__), os.pardir, "studies")
    depth = json.load(open(os.path.join(root, "depth", "summary.json")))
    # measured -1.009 +- 0.004 (the spread of the 15 pairs about the fit)
    assert abs(depth["exponent"] + 1.0) < 0.05
    assert depth["exponent_stderr"] < 0.02
    ver = json.load(open(os.path.join(root, "verification", "summary.json")))
    assert ver["wave_speed_numerical"] == pytest.approx(694.6, rel=0.015)
    law = json.load(open(os.path.join(root, "wave_law", "summary.json")))
    by_fy = law["stage3_slope_by_normal_force"]
    # stage 3 is a new straight line, flatter than formula (7)'s 1/6, and
    # flatter the larger F_y (Fig. 10; measured 0.149, 0.137, 0.129, 0.121)
    slopes = [by_fy[k] for k in sorted(by_fy, key=float)]
    assert len(slopes) == 4 and all(sl < 1.0 / 6.0 for sl in slopes)
    assert all(a > b for a, b in zip(slopes, slopes[1:]))
    # the depth map (40 mu F_y x 6 V0): measured b = -0.951 +- 0.009 (main
    # wave), g = 1.165 +- 0.007, b over the dominance readings -1.051 .. -0.904,
    # the later crest at least 2.5 pulse widths behind the leading one
    dm = json.load(open(os.path.join(root, "depth_map", "summary.json")))
    assert dm["cases"] == 240 and dm["failed"] == 0 and not dm["end_reached_any"]
    assert dm["alive_at_t_end"] == 0
    assert -1.1 < dm["exponent"] < -0.85 and 1.0 < dm["velocity_exponent"] < 1.35
    lo, hi = dm["exponent_dominance_spread"]
    assert lo <= dm["exponent"] <= hi
    assert dm["crest_gap_min_widths"] > 1.0


def test_contact_laws_shares_follow_the_yield_pressure(out):
    s = json.loads((out / "contact_laws" / "summary.json").read_text())
    rows = {r["law"]: r for r in s["friction_case"]}
    assert rows["hertz"]["plastic_fraction"] == 0.0
    # softer contacts (a lower yield pressure) take more of the impact's energy; at
    # 1.5 GPa the striker's 0.88 m/s is below the yield velocity (V0 / V_y = 0.83)
    assert rows["thornton_1.5GPa"]["v0_over_v_yield"] < 1.0
    assert rows["thornton_1.5GPa"]["plastic_fraction"] == 0.0
    assert 0.0 < rows["thornton_1GPa"]["plastic_fraction"] \
        < rows["thornton_0.5GPa"]["plastic_fraction"] < 1.0
    # microslip only with Mindlin-Deresiewicz walls, and there with any contact law
    assert rows["hertz"]["microslip_fraction"] == 0.0
    assert rows["mindlin_deresiewicz"]["microslip_fraction"] > 0.0
    assert "thornton_1GPa+md" not in rows  # (--quick leaves the combination out)
    for r in rows.values():  # every run's ledger closed, plastic work a term of it
        assert r["energy_residual"] < 1e-6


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


def test_case_cache_key_covers_the_code(monkeypatch):
    # an edit to any source (the physics included) must not reuse a cached case
    from chainode.study import _runner

    case = _runner.Case(cn.Chain(n=10), 1e-4, label="x")
    before = _runner.case_params(case)
    monkeypatch.setattr(_runner, "SOURCE_HASH", "0" * 64)
    assert _runner.case_params(case) != before


def test_cache_entry_with_wrong_contents_is_recomputed(tmp_path):
    # damage that keeps the npz readable (the zip's own CRC cannot see it):
    # only the checksum of the arrays catches it
    import numpy as np

    args = ["energy_balance", "--quick", "--out", str(tmp_path), "--quiet", "--jobs", "1"]
    assert main(args) == 0
    summary = tmp_path / "energy_balance" / "summary.json"
    first = json.loads(summary.read_text())["dissipated_fraction"]
    entry = sorted((tmp_path / ".cache").glob("*.npz"))[0]
    with np.load(entry, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["friction_work_sphere"] = arrays["friction_work_sphere"] * 2.0
    with open(entry, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    assert main(args) == 0
    s = json.loads(summary.read_text())
    assert s["solver_statistics"]["damaged_recomputed"] == 1
    assert s["dissipated_fraction"] == first


@pytest.mark.parametrize("flag", ["--out", "--cache"])
def test_output_that_cannot_be_written_is_one_line(tmp_path, flag):
    afile = tmp_path / "a_file"
    afile.write_text("x")
    p = subprocess.run([sys.executable, "-m", "chainode.study", "energy_balance", "--quick",
                        flag, str(afile / "sub")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and p.stdout == ""
    line = p.stderr.strip()
    assert len(line.splitlines()) == 1 and flag in line and "is a file" in line


def test_temporary_names_are_never_shared(tmp_path):
    from chainode.study._output import _tmp_name

    names = {_tmp_name(str(tmp_path / "energy_shares.csv")) for _ in range(1000)}
    assert len(names) == 1000 and all(str(os.getpid()) in n for n in names)


def test_a_killed_write_leaves_no_litter_for_the_next_run(tmp_path):
    # a write killed before its rename leaves <name>.<pid>.tmp (the pid of a
    # process that no longer runs); the next Runner removes it, and keeps the
    # temporary file of a writer that still runs
    from chainode.study import Runner

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stale = tmp_path / f"abc.npz.{int(dead.stdout)}.tmp"
    live = tmp_path / f"def.npz.{os.getpid()}.tmp"
    stale.write_bytes(b"half")
    live.write_bytes(b"half")
    runner = Runner(str(tmp_path), quiet=True)
    assert runner.litter == 1 and not stale.exists() and live.exists()
