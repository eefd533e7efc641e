"""Evaluation store: round trip, keys, DataFrame view, survival of a killed writer."""

import hashlib
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pandas as pd
import pytest

from cosim.tuning import Evaluation, EvaluationStore, TuningError, TuningInputError, file_sha256
from cosim.tuning.store import context_key, evaluation_key

CONTEXT = {"plant_sha256": "ab" * 32, "scenario": {"speed_kmh": 36, "manoeuvre": "dlc"}}


def test_round_trip_and_dataframe(tmp_path):
    path = tmp_path / "evals.sqlite"
    ok = Evaluation(fitness=0.0773, completed=True, metrics={"rms_y": 0.05, "peaks": [1, 2]})
    bad = Evaluation(fitness=2e6, completed=False, reason="ValueError: boom", wall_time_s=1.5)
    with EvaluationStore(path) as store:
        assert len(store) == 0
        assert store.get(CONTEXT, {"np": 16, "nc": 3}) is None
        store.put(CONTEXT, {"np": 16, "nc": 3}, ok)
        store.put(CONTEXT, {"np": 5, "nc": 5}, bad)
        store.put({"other": 1}, {"np": 16, "nc": 3}, ok)
        assert len(store) == 3
        assert store.get(CONTEXT, {"np": 16, "nc": 3}) == ok
        assert store.get(CONTEXT, {"np": 5, "nc": 5}) == bad
        assert (CONTEXT, {"np": 5, "nc": 5}) in store
        assert (CONTEXT, {"np": 5, "nc": 4}) not in store
        df = store.all(CONTEXT)
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns[:3]) == ["np", "nc", "fitness"]
    assert len(df) == 2
    row = df.set_index(["np", "nc"]).loc[(5, 5)]
    assert row["fitness"] == 2e6 and not row["completed"] and row["reason"] == "ValueError: boom"
    assert row["wall_time_s"] == 1.5
    assert df.set_index(["np", "nc"]).loc[(16, 3), "metrics"] == {"rms_y": 0.05, "peaks": [1, 2]}
    assert df["context"].iloc[0] == CONTEXT
    # Reopening gives the same rows: they were committed by put.
    with EvaluationStore(path) as store:
        assert len(store) == 3
        assert len(store.all()) == 3
        assert store.get({"other": 1}, {"np": 16, "nc": 3}) == ok


def test_keys_are_canonical():
    a = evaluation_key({"x": 1, "scenario": {"speed_kmh": 36}}, {"np": 12, "nc": 3})
    b = evaluation_key({"scenario": {"speed_kmh": 36.0}, "x": 1}, {"nc": 3, "np": 12})
    assert a == b
    assert a != evaluation_key({"x": 1, "scenario": {"speed_kmh": 54}}, {"np": 12, "nc": 3})
    assert a != evaluation_key({"x": 1, "scenario": {"speed_kmh": 36}}, {"np": 12, "nc": 4})
    # A bool is not the integer 1.
    assert context_key({"flag": True}) != context_key({"flag": 1})
    expected = hashlib.sha256(b'{"a":[1,2.5],"b":"s"}').hexdigest()
    assert context_key({"b": "s", "a": (1, 2.5)}) == expected
    # a setting that is off (linear tyres: mu = inf) is keyed, and not as a finite value
    linear = context_key({"vehicle": {"mu": float("inf")}})
    assert linear == hashlib.sha256(b'{"vehicle":{"mu":"inf"}}').hexdigest()
    assert linear != context_key({"vehicle": {"mu": 1e308}})


def test_put_replaces_and_rejects_bad_values(tmp_path):
    with EvaluationStore(tmp_path / "s.sqlite") as store:
        store.put(CONTEXT, {"np": 3, "nc": 1}, Evaluation(1.0, True))
        store.put(CONTEXT, {"np": 3, "nc": 1}, Evaluation(2.0, True))
        assert len(store) == 1 and store.get(CONTEXT, {"np": 3, "nc": 1}).fitness == 2.0
        with pytest.raises(TuningInputError, match="NaN fitness"):
            store.put(CONTEXT, {"np": 3, "nc": 2}, Evaluation(float("nan"), True))
        with pytest.raises(TuningInputError, match="JSON-able"):
            store.put(CONTEXT, {"np": 3, "nc": 2}, Evaluation(1.0, True, metrics={"f": object()}))
        with pytest.raises(TuningInputError, match="context"):
            store.get({"speed": float("nan")}, {"np": 3, "nc": 2})
        assert len(store) == 1
    with pytest.raises(TuningError, match="closed"):
        store.get(CONTEXT, {"np": 3, "nc": 1})


def test_bad_paths(tmp_path):
    with pytest.raises(TuningInputError, match="is a directory"):
        EvaluationStore(tmp_path)
    with pytest.raises(TuningInputError, match="does not exist"):
        EvaluationStore(tmp_path / "missing" / "s.sqlite")
    garbage = tmp_path / "garbage.sqlite"
    garbage.write_bytes(b"this is not a database" * 100)
    with pytest.raises(TuningError, match="cannot open evaluation store"):
        EvaluationStore(garbage)


def test_file_sha256(tmp_path):
    path = tmp_path / "plant.fmu"
    path.write_bytes(b"abc")
    # FIPS 180-2 test vector for "abc".
    assert file_sha256(path) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    with pytest.raises(TuningInputError, match="no such file"):
        file_sha256(tmp_path / "none.fmu")


WRITER = textwrap.dedent(
    """
    import sys
    from cosim.tuning import Evaluation, EvaluationStore
    with EvaluationStore(sys.argv[1]) as store:
        i = 0
        while True:
            store.put({"run": "kill"}, {"np": i, "nc": 1},
                      Evaluation(fitness=i / 7, completed=True, metrics={"i": i}))
            i += 1
            print(i, flush=True)
    """
)


def test_reopen_after_killed_writer(tmp_path):
    path = tmp_path / "killed.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    acknowledged = 0
    try:
        for line in proc.stdout:
            acknowledged = int(line)
            if acknowledged >= 200:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert acknowledged >= 200
    with sqlite3.connect(path) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with EvaluationStore(path) as store:
        n = len(store)
        assert n >= acknowledged  # every put that returned is in the file
        df = store.all({"run": "kill"})
        assert sorted(df["np"]) == list(range(n))
        for i in range(n):
            assert store.get({"run": "kill"}, {"np": i, "nc": 1}) == Evaluation(
                fitness=i / 7, completed=True, metrics={"i": i}
            )
        store.put({"run": "kill"}, {"np": -1, "nc": 1}, Evaluation(0.0, True))
        assert len(store) == n + 1
