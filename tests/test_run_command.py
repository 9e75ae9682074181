"""``python -m chainode run``: flags, TOML, summary, JSON, saving, figures, exit codes."""

import json
import os
import subprocess
import sys

import pytest

import chainode as cn


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "chainode", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=600, cwd=cwd)


def test_flags_json_save_and_plot(tmp_path):
    p = run("--n", 30, "--mu", 0.3, "--normal-force", 4, "--v0", 0.88, "--t-end", 1e-3,
            "--method", "cvode", "--rtol", 1e-9, "--json", "--save", tmp_path / "r.nc",
            "--plot", tmp_path / "fig")
    assert p.returncode == 0 and p.stderr == "", p.stderr
    s = json.loads(p.stdout)
    # the command reports the run the library makes with the same inputs
    # (another process: the switch sequence and depth exactly, the fraction
    # to its integration error at rtol 1e-9, ~1e-8; docs/accuracy.md)
    r = cn.simulate(cn.Chain(n=30, mu=0.3, normal_force=4.0), 1e-3, rtol=1e-9)
    assert s["dissipated_fraction"] == pytest.approx(r.dissipated_fraction, rel=1e-7)
    assert s["depth"] == r.depth and s["events"] == r.events.size
    saved = cn.load(tmp_path / "r.nc")  # the command's own run, written by it: exact
    assert saved.dissipated_fraction == s["dissipated_fraction"]
    assert saved.energy_residual == s["energy_residual"]
    assert sorted(os.listdir(tmp_path / "fig")) == ["along_chain.png", "energy_ledger.png",
                                                     "spacetime_velocity.png"]


def test_toml_with_flags_overriding(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text('n = 20\nmu = 0.5\nnormal_force = 6.0\nt_end = 5e-4\n'
                    'method = "central_difference"\ndt = 2e-8\n')
    p = run(case, "--mu", 0.3)
    assert p.returncode == 0, p.stderr
    r = cn.simulate(cn.Chain(n=20, mu=0.3, normal_force=6.0), 5e-4, "central_difference",
                    dt=2e-8)
    assert f"dissipated fraction {r.dissipated_fraction:.6f}" in p.stdout
    assert p.stdout.startswith("central_difference to t = 0.0005 s: depth")


@pytest.mark.parametrize("args, text, word", [
    (["--t-end", 1e-3, "--bogus", 1], None, "--bogus"),
    (["--t-end", 1e-3, "--mu", -1], None, "mu"),
    (["--t-end", 1e-3, "--method", "rk4"], None, "method"),
    (["--t-end", 1e-3, "--dt", 1e-8], None, "dt"),  # not a cvode option
    (["--n", 10], None, "t_end"),
    (["--t-end", 1e-3, "--rtol", "fast"], None, "rtol"),
    (["--t-end", 1e-3, "--save", "/no/such/dir/r.nc"], None, "save"),
    ([], "n = 10\nt_end = 1e-3\nspeed = 3\n", "speed"),
    ([], "n = 10\nt_end = [1e-3\n", "TOML"),
    ([], "[chain]\nn = 10\n", "flat"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, text, word):
    if text is not None:
        (tmp_path / "c.toml").write_text(text)
        args = [tmp_path / "c.toml", *args]
    p = run(*args)
    assert p.returncode == 2 and p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in p.stderr


def test_a_failed_run_exits_1_and_saves_the_partial_result(tmp_path):
    p = run("--n", 30, "--t-end", 1e-3, "--max-events", 3, "--save", tmp_path / "p.nc")
    assert p.returncode == 1 and p.stdout == ""
    line = p.stderr.strip()
    assert "ChatteringError" in line and "t=" in line and "sphere" in line and "p.nc" in line
    part = cn.load(tmp_path / "p.nc")
    assert part.events.size == 4 and part.t_end < 1e-3
