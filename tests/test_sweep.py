"""Sweeps: plans, the store, resuming after SIGKILL, failures recorded, Dask = local."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import chainode as cn
from chainode.sweep import case_key, load_table, run_case

# small cases (about 0.05 s each once compiled)
FIXED = {"n": 40, "t_end": 4e-4, "rtol": 1e-8, "n_out": 41}
AXES = {"mu": [0.3, 0.5], "normal_force": [2.0, 4.0]}
PAIRED = {"v0": [0.5, 0.88]}
#: what two runs of one case agree on exactly (switch counts, depths, status)
EXACT = ("depth_slip", "depth_main_wave", "events", "status")
#: and to the integration error: the same computation, but a worker may run
#: code compiled elsewhere (another cache, another CPU), whose last bits move
#: CVODE's step choices.  At rtol 1e-8 the dissipated fraction's own error is
#: ~4e-7 (benchmarks/bench_restart.py), the residuals are ~1e-7 and peak
#: velocities ~1e-7 v0: 1e-6 bounds each difference
CLOSE = ("dissipated_fraction", "energy_residual", "momentum_residual")


def test_plan_is_the_product_of_axes_and_the_zip_of_paired():
    plan = cn.sweep_grid(FIXED, AXES, {"v0": [0.5, 0.88], "end_gap": [0.0, 1e-6]})
    cases = plan.cases()
    assert len(cases) == 2 * 2 * 2 and plan.dims == [("mu", 2), ("normal_force", 2),
                                                     ("paired", 2)]
    assert {(c["v0"], c["end_gap"]) for c in cases} == {(0.5, 0.0), (0.88, 1e-6)}
    assert all(c["n"] == 40 for c in cases)
    assert len({case_key(c) for c in cases}) == 8


@pytest.mark.parametrize("kw, text", [
    ({"axes": {"muu": [0.1]}}, "unknown key"),
    ({"paired": {"mu": [0.1], "v0": [1.0, 2.0]}}, "equal lengths"),
    ({"fixed": {"mu": 0.1}, "axes": {"mu": [0.2]}}, "more than one"),
    ({"axes": {"mu": 0.2}}, "non-empty list")])
def test_bad_plans_are_named(kw, text):
    with pytest.raises(ValueError, match=text):
        cn.sweep_grid(**kw)


def test_failing_cases_are_recorded_and_the_sweep_goes_on(tmp_path):
    cases = [dict(FIXED, mu=0.3, normal_force=4.0), dict(FIXED, mu=-1.0),
             dict(FIXED, mu=0.3, normal_force=4.0, max_events=1)]
    res = cn.sweep(cases, tmp_path / "s", jobs=1, quiet=True)
    st = [r["status"] for r in res.records]
    assert st == ["ok", "failed", "failed"] and res.failed == 2
    assert "mu" in res.records[1]["error"] and "bad parameters" in res.records[1]["error"]
    assert "max_events=1" in res.records[2]["error"]
    assert "2 failed" in res.summary()
    rows = load_table(tmp_path / "s")
    assert [r["status"] for r in rows] == st
    # a second run reuses all three (failed cases are not retried unless asked)
    again = cn.sweep(cases, tmp_path / "s", jobs=1, quiet=True)
    assert again.computed == 0 and again.reused == 3


def test_local_processes_and_a_dask_cluster_give_the_same_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    plan = cn.sweep_grid(FIXED, AXES, PAIRED)
    a = cn.sweep(plan, tmp_path / "local", jobs=2, quiet=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        b = cn.sweep(plan, tmp_path / "dask", client=client, quiet=True)
    assert a.computed == b.computed == 8 and a.failed == b.failed == 0
    for ra, rb in zip(a.records, b.records):
        assert ra["case"] == rb["case"]
        for k in EXACT:
            assert ra[k] == rb[k], k
        for k in CLOSE:
            assert ra[k] == pytest.approx(rb[k], rel=0, abs=1e-6), k
        np.testing.assert_allclose(ra["peak_velocity"], rb["peak_velocity"], rtol=0,
                                   atol=1e-6 * ra["case"]["v0"])
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(a.table_nc, engine="h5netcdf") as ds:
        assert ds["depth_slip"].dims == ("mu", "normal_force", "paired")
        assert ds["peak_velocity"].shape == (2, 2, 2, 40)
        np.testing.assert_array_equal(ds["mu"].values, AXES["mu"])
        np.testing.assert_array_equal(ds["v0"].values, PAIRED["v0"])
        rows = {row["key"]: row for row in load_table(a.out)}
        for rec in a.records:  # each case's values at its own coordinates
            c = rec["case"]
            at = (AXES["mu"].index(c["mu"]), AXES["normal_force"].index(c["normal_force"]),
                  PAIRED["v0"].index(c["v0"]))
            row = rows[rec["key"]]
            for k in ("depth_slip", "events", "dissipated_fraction", "energy_residual"):
                assert float(ds[k].values[at]) == rec[k] == float(row[k]), (k, c)
            np.testing.assert_array_equal(ds["peak_velocity"].values[at], rec["peak_velocity"])
            assert float(row["mu"]) == c["mu"] and float(row["v0"]) == c["v0"]


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_sigkilled_sweep_leaves_no_workers_and_resumes(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text("[fixed]\nn = 60\nt_end = 2e-3\nrtol = 1e-9\nn_out = 41\n"
                   "[axes]\nmu = [0.2, 0.3, 0.4, 0.5]\nnormal_force = [1.0, 2.0, 3.0, 4.0, 5.0]\n")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "chainode.sweep", str(cfg), "--out", str(out), "--jobs", "2",
           "--quiet"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    folder = out / "cases"
    deadline = time.time() + 300
    while time.time() < deadline:
        n = len(list(folder.glob("*.json"))) if folder.is_dir() else 0
        if n >= 3:
            break
        time.sleep(0.05)
    workers = _children(p.pid)
    assert p.poll() is None and workers, "the sweep ended before it could be killed"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    time.sleep(2.0)  # the workers notice their parent's death (PR_SET_PDEATHSIG / watchdog)
    assert not [w for w in workers if _alive(w)], "orphan workers"
    done = {f.stem for f in folder.glob("*.json")}
    assert 3 <= len(done) < 20
    for f in folder.glob("*.json"):  # every record is whole
        json.loads(f.read_text())
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{20 - len(done)} computed, {len(done)} from the store, 0 failed" in r.stdout
    assert r.stderr == ""
    names = sorted(f.name for f in folder.iterdir())
    assert len(names) == 20 and all(n.endswith(".json") for n in names)  # no litter
    rows = load_table(out)
    assert len(rows) == 20 and len({r["key"] for r in rows}) == 20


def test_the_command_rejects_bad_configs_in_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    for text, msg in [("[fixed]\nmuu = 1\n", "unknown key(s) muu"),
                      ("[axis]\nmu = [1]\n", "unknown table(s) or key(s) axis"),
                      ("[fixed\n", "not valid TOML")]:
        bad.write_text(text)
        r = subprocess.run([sys.executable, "-m", "chainode.sweep", str(bad), "--dry-run"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1, r.stderr
    file_out = tmp_path / "a-file"
    file_out.write_text("")
    ok = tmp_path / "ok.toml"
    ok.write_text("[fixed]\nn = 10\nt_end = 1e-5\n")
    r = subprocess.run([sys.executable, "-m", "chainode.sweep", str(ok), "--out",
                        str(file_out), "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "is a file" in r.stderr, r.stderr


def test_dry_run_lists_the_cases_and_runs_nothing(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text("[fixed]\nn = 10\nt_end = 1e-5\n[axes]\nmu = [0.1, 0.2, 0.3]\n")
    r = subprocess.run([sys.executable, "-m", "chainode.sweep", str(cfg), "--out",
                        str(tmp_path / "o"), "--dry-run"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and r.stdout.startswith("3 cases (mu (3)); 0 in ")
    assert r.stdout.count("todo ") == 3 and not (tmp_path / "o").exists()


def test_run_case_never_raises_and_prints_nothing(capfd):
    rec = run_case({"n": 10})  # no t_end
    assert rec["status"] == "failed" and "t_end is required" in rec["error"]
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_a_case_listed_twice_runs_once_and_failed_cases_can_be_retried(tmp_path):
    good = dict(FIXED, mu=0.3, normal_force=4.0)
    bad = dict(FIXED, mu=0.3, normal_force=4.0, max_events=1)
    res = cn.sweep([good, good, bad], tmp_path / "s", jobs=1, quiet=True)
    assert res.computed == 2 and res.records[0] is res.records[1]
    assert len(list((tmp_path / "s" / "cases").glob("*.json"))) == 2
    again = cn.sweep([good, bad], tmp_path / "s", jobs=1, quiet=True, retry_failed=True)
    assert again.computed == 1 and again.reused == 1 and again.failed == 1
