"""Resume: a tuning killed (Ctrl-C or SIGKILL) and run again never simulates a stored point twice.

The tuning runs in a subprocess over the toy task, which leaves one marker file per real
simulation.  The optimizer is the stand-in random local search, whose path depends on the
fitness values, so a resumed run only reproduces the uninterrupted result if the store gives
back exactly what was computed.
"""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from tuning_doubles import markers

TESTS = Path(__file__).resolve().parent
# the script imports this checkout's cosim and the test doubles next to this file
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(TESTS.parent)])}

SCRIPT = textwrap.dedent(
    """
    import signal
    import sys
    # Ctrl-C as in a terminal: a job started in the background by a non-interactive shell
    # (nohup ... &) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from cosim.tuning import EvaluationStore, HorizonSpace, LocalExecutor, StoredObjective
    from tuning_doubles import rs, toy_factory
    from cosim.tuning.tune import tune

    store_path, out_dir, marker_dir = sys.argv[1:4]
    space = HorizonSpace((1, 30), (1, 8))
    context = {"plant_sha256": "toy", "scenario": {"speed_kmh": 54, "manoeuvre": "dlc"}}
    if __name__ == "__main__":
        factory = toy_factory(sleep=0.1, marker_dir=marker_dir)
        with EvaluationStore(store_path) as store, LocalExecutor(factory, workers=2) as ex:
            objective = StoredObjective(store, context, ex, space.to_candidate)
            try:
                tune(objective, space, optimizer=rs,
                     popsize=8, maxiter=8, seed=5, out_dir=out_dir, show_progress=False)
            except KeyboardInterrupt:
                sys.exit(130)
    """
)


def run_tuning(tmp_path, name, store, kill_after=None, sig=None):
    """Run the tuning; with ``kill_after``, send ``sig`` once that many rows are stored."""
    script = tmp_path / "run_tuning.py"
    script.write_text(SCRIPT)
    marks = tmp_path / f"marks_{name}"
    marks.mkdir()
    out = tmp_path / f"out_{name}"
    proc = subprocess.Popen(
        [sys.executable, str(script), str(store), str(out), str(marks)], env=ENV
    )
    try:
        if kill_after is not None:
            deadline = time.monotonic() + 60
            while rows(store) < kill_after:
                assert proc.poll() is None, "the tuning ended before it could be interrupted"
                assert time.monotonic() < deadline
                time.sleep(0.02)
            # 64 candidates of 0.1 s on 2 workers: over 3 s, the signal comes after about 1 s
            assert proc.poll() is None, "the tuning ended before it could be interrupted"
            proc.send_signal(sig)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, marks


def alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"  # zombies are dead
    except FileNotFoundError:
        return False


def rows(store):
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(store, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    except sqlite3.OperationalError:  # table not created yet
        return 0


def stored_candidates(store):
    with sqlite3.connect(store) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        found = [json.loads(c) for (c,) in conn.execute("SELECT candidate FROM evaluations")]
    return {f"sim_{c['np']}_{c['nc']}" for c in found}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("reference")
    code, out, marks = run_tuning(tmp_path, "ref", tmp_path / "ref.sqlite")
    assert code == 0
    sims = markers(marks)
    assert len(sims) == len(set(sims))  # an uninterrupted run simulates each candidate once
    return json.loads((out / "result.json").read_text())


COMPARED = ["best_np", "best_nc", "best_fitness", "nfev", "nit", "unique_evaluations"]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_interrupted_tuning_resumes_without_rework(tmp_path, reference, sig):
    store = tmp_path / "evals.sqlite"
    code, out, marks_first = run_tuning(tmp_path, "first", store, kill_after=15, sig=sig)
    if sig == signal.SIGINT:
        assert code == 130
        partial = json.loads((out / "result.json").read_text())
        assert partial["interrupted"] is True
        assert partial["simulations"] == rows(store)  # everything finished was committed
    else:
        assert code == -signal.SIGKILL
        # The orphaned workers notice that their parent is gone and exit.
        pids = {int(p.name.split("__")[1]) for p in marks_first.iterdir()}
        deadline = time.monotonic() + 20
        while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in pids if alive(pid)], "orphaned worker processes"
    done_before = stored_candidates(store)
    assert 15 <= len(done_before) < reference["unique_evaluations"]
    assert done_before <= set(markers(marks_first))

    code, out, marks_second = run_tuning(tmp_path, "second", store)
    assert code == 0
    second = markers(marks_second)
    assert not done_before & set(second), "a stored evaluation was simulated again"
    assert len(second) == len(set(second))
    result = json.loads((out / "result.json").read_text())
    assert result["interrupted"] is False
    assert result["store_hits"] == len(done_before)
    assert (
        result["simulations"] == len(second) == reference["unique_evaluations"] - len(done_before)
    )
    for key in COMPARED:
        assert result[key] == reference[key], key
    assert result["convergence"] == reference["convergence"]
    assert result["best_history"] == reference["best_history"]
