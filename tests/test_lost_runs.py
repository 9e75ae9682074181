"""Every traceback and lost run of issue 16: one line naming the parameter or file,
a recorded failure that lets the rest go on, or a note that says what a number is."""

import json
import os
import signal
import stat
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

import chainode as cn
from chainode import _pool, integrators


def run(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "chainode", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd)


SMALL = ("--n", 10, "--t-end", 5e-5, "--quiet")


# ---------------------------------------------------------------- the run command


def test_outputs_are_checked_before_the_run(tmp_path):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    for args, text in [(("--save", tmp_path / "adir"), "is a directory"),
                       (("--save", tmp_path / "none" / "r.nc"), "does not exist"),
                       (("--plot", tmp_path / "afile"), "is a file")]:
        p = run(*SMALL, *args)
        assert p.returncode == 2 and p.stdout == "", (args, p.stdout)
        line = p.stderr.strip()
        assert "\n" not in line and text in line and args[0][2:] in line, line


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_folder_is_named_before_the_run(tmp_path):  # pragma: no cover
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    p = run(*SMALL, "--save", ro / "r.nc")
    assert p.returncode == 2 and "not writable" in p.stderr


def test_a_binary_config_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"n = 10\n\xff\xfe\n")
    p = run(bad)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "not UTF-8" in p.stderr


def test_absurd_output_count_is_named():
    p = run(*SMALL, "--n-out", 1_000_000_000_000)
    assert p.returncode == 2 and "n_out" in p.stderr and p.stderr.count("\n") == 1


def test_depth_equal_to_n_is_a_lower_bound(tmp_path):
    r = cn.simulate(cn.Chain(n=20, mu=0.3, normal_force=4.0), 1e-3, n_out=3)
    assert r.depth == 20 and any("lower bound" in s for s in r.notes)
    p = run("--n", 20, "--t-end", 1e-3, "--quiet")
    assert p.returncode == 0 and "depth >= 20" in p.stdout
    free = cn.simulate(cn.Chain(n=60, mu=0.3, normal_force=4.0), 1e-3, n_out=3)
    assert free.depth < 60 and not any("lower bound" in s for s in free.notes)


# ---------------------------------------------------------------- inputs


@pytest.mark.parametrize("make, name", [
    (lambda: cn.Chain(radius=1e-200), "radius"),
    (lambda: cn.Chain(radius=1e200), "radius"),
    (lambda: cn.Chain.tapered(40, 0.02), "radius"),
    (lambda: cn.Chain(n=10).with_striker(mass=1e-300), "density"),
    (lambda: cn.Chain(n=10**12), "n"),
    (lambda: cn.Chain(mu=10**400), "mu"),
    (lambda: cn.simulate(cn.Chain(n=10), 1e-3, max_step=1e-30), "max_step"),
    (lambda: cn.simulate(cn.Chain(n=10), 1e-3, "central_difference", dt=1e-30), "dt"),
])
def test_absurd_but_finite_inputs_are_named(make, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            make()


def test_zero_dimensional_arrays_are_scalars():
    a = cn.Chain(n=np.array(12), mu=np.array(0.3), normal_force=np.float32(4.0))
    b = cn.Chain(n=12, mu=0.3, normal_force=4.0)
    assert a == b and a.kn_contacts.tolist() == b.kn_contacts.tolist()


def test_frames_are_estimated_before_they_are_allocated(monkeypatch):
    monkeypatch.setattr(integrators, "physical_memory", lambda: 2**30)  # a 1 GiB machine
    big = cn.Chain(n=100_000)
    # refused before the run, not after: the integration itself must not start
    monkeypatch.setattr(cn.CvodeIntegrator, "integrate",
                        lambda self: pytest.fail("the run started"))
    with pytest.raises(ValueError, match="record="):  # 1000 x 1e5 x 25 B = 2.3 GiB
        cn.simulate(big, 1e-4, record="all", n_out=1000)
    monkeypatch.setattr(integrators, "physical_memory", lambda: 64 * 2**30)
    with pytest.warns(cn.LargeResultWarning, match="GiB"):
        integ = cn.CvodeIntegrator(big, 1e-4, np.linspace(0, 1e-4, 1000),
                                   cn.CvodeOptions(), record="all")
    assert integ.frame_columns_estimate() == 100_000


def test_run_time_estimates_count_the_spheres_the_wave_may_reach():
    # 10^6 spheres, 1 ms: the wave reaches ~100 (issue: the estimate said
    # 0.4 h for a run of 1.4 s)
    chain = cn.Chain(n=10**6)
    t = np.linspace(0, 1e-3, 3)
    cd = cn.CentralDifferenceIntegrator(chain, 1e-3, t, cn.CentralDifferenceOptions())
    # (a formula, not a timing: reach 99, estimate 0.02 s)
    assert cd.reach() < 200 and cd.estimated_seconds() < 10
    full = cn.CentralDifferenceIntegrator(chain, 1e-3, t, cn.CentralDifferenceOptions(
        window=False))
    assert full.reach() == 10**6


# ---------------------------------------------------------------- results and files


def test_a_partial_result_says_so_also_in_its_file(tmp_path):
    with pytest.raises(cn.ChatteringError) as info:
        cn.simulate(cn.Chain(n=40), 2e-3, max_events=5, n_out=21)
    p = info.value.partial
    assert any(s.startswith("partial result") for s in p.notes)
    back = cn.load(p.save(tmp_path / "p.nc"))
    assert any(s.startswith("partial result") for s in back.notes)
    whole = cn.simulate(cn.Chain(n=10), 5e-5, n_out=3)
    assert not any(s.startswith("partial result") for s in whole.notes)


def test_a_file_whose_chain_does_not_match_its_arrays_is_refused(tmp_path):
    xr = pytest.importorskip("xarray")
    path = tmp_path / "r.nc"
    cn.simulate(cn.Chain(n=10), 5e-5, n_out=3).save(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds = ds.load()
    chain = json.loads(ds.attrs["chain"])
    chain["n"] = 20
    ds.attrs["chain"] = json.dumps(chain)
    ds.to_netcdf(tmp_path / "bad.nc", engine="h5netcdf")
    with pytest.raises(cn.ResultFileError, match="n = 20"):
        cn.load(tmp_path / "bad.nc")


def test_saved_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = cn.simulate(cn.Chain(n=10), 5e-5, n_out=3).save(tmp_path / "r.nc")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o644


# ---------------------------------------------------------------- sweeps


def _kill_on_three(item):
    if item == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer does
    return item * 10


def test_a_killed_worker_is_a_failed_item_and_the_rest_go_on():
    out = dict(_pool.run_all(_kill_on_three, range(8), jobs=2,
                             on_crash=lambda item, msg: ("died", item, msg)))
    assert sorted(out) == list(range(8))
    assert out[3][:2] == ("died", 3) and "died" in out[3][2]
    assert all(out[i] == i * 10 for i in range(8) if i != 3)
    with pytest.raises(_pool.WorkerDied):
        dict(_pool.run_all(_kill_on_three, range(8), jobs=2))


def test_an_empty_record_and_stale_table_temporaries(tmp_path):
    case = {"n": 10, "t_end": 5e-5, "n_out": 3}
    out = tmp_path / "s"
    first = cn.sweep([case], out, jobs=1, quiet=True)
    key = first.records[0]["key"]
    (out / "cases" / f"{key}.json").write_text("{}")  # the KeyError
    stale = out / "table.csv.99999999.tmp"  # a table write killed before its rename
    stale.write_text("half")
    again = cn.sweep([case], out, jobs=1, quiet=True)
    assert again.computed == 1 and again.records[0]["status"] == "ok"
    assert not stale.exists()


def test_dry_run_writes_nothing(tmp_path):
    out = tmp_path / "s"
    cases = out / "cases"
    cases.mkdir(parents=True)
    (cases / "x.99999999.tmp").write_text("litter")
    cfg = tmp_path / "plan.toml"
    cfg.write_text('[fixed]\nn = 10\nt_end = 5e-5\n[axes]\nmu = [0.1, 0.2]\n')
    before = sorted(p.name for p in out.rglob("*"))
    p = subprocess.run([sys.executable, "-m", "chainode.sweep", str(cfg), "--out", str(out),
                        "--dry-run"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and "2 to run" in p.stdout, p.stderr
    assert sorted(q.name for q in out.rglob("*")) == before


def test_a_scheduler_without_workers_times_out_with_a_message(monkeypatch, tmp_path):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(_pool, "WORKER_WAIT", 1.0)
    with distributed.LocalCluster(n_workers=0, dashboard_address=":0") as cluster:
        t0 = time.perf_counter()
        with pytest.raises(ValueError, match="no Dask worker joined"):
            cn.sweep([{"n": 10, "t_end": 5e-5}], tmp_path / "s",
                     scheduler=cluster.scheduler_address, quiet=True)
        assert time.perf_counter() - t0 < 30  # waits 1 s: 30 says only that it does not hang


def _sigint_default():
    """In the child: Ctrl-C as at a terminal, whatever this process inherited (a shell
    without job control starts a background command, the suite, with SIGINT ignored,
    and a Python started so ignores it too)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_a_sweep_at_once_and_keeps_what_finished(tmp_path):
    cfg = tmp_path / "plan.toml"
    # 48 cases of 0.15-0.2 s each (compiled) on 2 workers: seconds of work left when
    # the first is in (16 cases of 40 spheres finished before the signal came)
    cfg.write_text('[fixed]\nn = 200\nt_end = 5e-3\nrtol = 1e-10\n[axes]\n'
                   'mu = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]\n'
                   'normal_force = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0]\n')
    out = tmp_path / "s"
    proc = subprocess.Popen([sys.executable, "-m", "chainode.sweep", str(cfg), "--out",
                             str(out), "--jobs", "2", "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)
    folder = out / "cases"
    deadline = time.time() + 300
    while time.time() < deadline and not (folder.is_dir() and any(folder.glob("*.json"))):
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.time() - t0 < 10  # the "a few seconds" (was 49 s); a shared machine
    assert proc.returncode == 130 and err.strip().count("\n") == 0, err
    assert "interrupted" in err
    kept = list(folder.glob("*.json"))
    assert kept  # what finished is in the store; running it again goes on from there
    p = subprocess.run([sys.executable, "-m", "chainode.sweep", str(cfg), "--out", str(out),
                        "--dry-run"], capture_output=True, text=True, timeout=600)
    assert f"{len(kept)} in" in p.stdout


def test_ctrl_c_stops_a_study_at_once_and_keeps_what_finished(tmp_path):
    out = tmp_path / "out"
    # every study (tens of seconds): work left when the first case is in (the quick
    # depth_map alone could finish before the signal came); two groups in a pool
    proc = subprocess.Popen([sys.executable, "-m", "chainode.study", "all", "--quick",
                             "--jobs", "2", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)
    cache = out / ".cache"

    def kept():
        return [p for p in cache.rglob("*") if p.suffix in (".json", ".npz")] \
            if cache.is_dir() else []

    deadline = time.time() + 300
    while time.time() < deadline and not kept() and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.time() - t0 < 10, err  # as for the sweep above
    assert proc.returncode == 130 and "interrupted" in err and err.strip().count("\n") == 0
    assert kept()


def test_an_interrupted_tool_leaves_at_once_whatever_its_exit_would_wait_for():
    # Python's exit joins what is left of a process pool (its manager thread,
    # its workers), and after workers were ended mid-run that join can wait
    # forever (CPython issues 83386, 94777; once in CI, a sweep said
    # "interrupted" and had not ended 60 s later).  A thread that never ends
    # stands for it here: sys.exit would wait for it, exit_interrupted must not.
    code = ("import sys, threading\n"
            "threading.Thread(target=threading.Event().wait).start()\n"
            "print('interrupted', file=sys.stderr)\n"
            "from chainode._pool import exit_interrupted\n"
            "exit_interrupted(130)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 130 and p.stderr.strip() == "interrupted" and p.stdout == ""
