"""A tuning worker's closed-loop run reads its summary without importing pandas or
matplotlib; the pandas table of a run is built only when asked for."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.closedloop import build_scenario, run_closed_loop
from cosim.closedloop import timeseries as ts

ROOT = Path(__file__).resolve().parent.parent  # this checkout's cosim
PLANAR_FMU = ROOT / "fmus" / "vehicle_planar.fmu"
WORKER = """
import json, sys
from cosim.closedloop import build_scenario, run_closed_loop
from cosim.horizons.task import FitnessWeights, horizon_task_factory
from cosim.tuning.evaluation import Penalty
heavy = lambda: sorted(m for m in ("pandas", "matplotlib") if m in sys.modules)
scenario = build_scenario(maneuver="dlc", speed_kmh=36.0, plant=sys.argv[1])
factory = horizon_task_factory([scenario], FitnessWeights(), "sum", Penalty(8.0))
task = factory()  # what a worker process builds once
evaluation = task({"np": 20, "nc": 5})  # and runs per candidate
task.close()
after_worker = heavy()
solvers = sorted(m for m in ("osqp", "scipy") if m in sys.modules)  # DAQP needs neither
if len(sys.argv) > 2:  # negative control: reading a run's table imports pandas
    run_closed_loop(scenario.with_horizons(20, 5)).timeseries
print(json.dumps({"completed": evaluation.completed, "fitness": evaluation.fitness,
                  "after_worker": after_worker, "after_table": heavy(),
                  "solvers": solvers}))
"""


def _worker(*args: str) -> dict:
    run = subprocess.run(
        [sys.executable, "-c", WORKER, str(PLANAR_FMU), *args],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


def test_worker_evaluation_imports_neither_pandas_nor_matplotlib():
    out = _worker()
    assert out["completed"] and 0 < out["fitness"] < 0.1  # the candidate really ran
    assert out["after_worker"] == []
    assert out["solvers"] == []  # nor OSQP and scipy, on the default DAQP


@pytest.mark.slow
def test_negative_control_the_check_sees_pandas_once_a_table_is_read():
    out = _worker("--table")
    assert out["after_worker"] == [] and out["after_table"] == ["pandas"]


def test_timeseries_is_built_once_from_the_record():
    result = run_closed_loop(build_scenario(maneuver="dlc", speed_kmh=36.0, duration=1.0))
    assert result._frame is None
    frame = result.timeseries
    assert result.timeseries is frame
    assert list(frame.columns) == [*ts.NAMES, "qp_status"]
    numeric = [n for n in ts.NAMES if n not in ts.BOOLEAN_COLUMNS]
    np.testing.assert_array_equal(
        frame[numeric].to_numpy(), result.record[:, [ts.INDEX[n] for n in numeric]]
    )
    assert frame.saturated.dtype == bool and frame.qp_solved.iloc[:-1].all()


REJECTS = """
import contextlib, io, json, sys
from cosim.cli import main
bad = [
    ["run", "--speed", "-5", "--out", "o1"], ["run", "--path", "nope.csv", "--out", "o2"],
    ["robustness", "--speed", "-5", "--out", "o3"], ["inspect-path", "nope.csv"],
    ["grid", "--np-range", "40", "5", "--nc-range", "1", "5", "--out", "o4"],
    ["tune", "--np-range", "40", "5", "--out", "o5"],
    ["compare", "--pop", "0", "--out", "o6"], ["compare", "--optimizer", "nope", "--out", "o7"],
    ["tune", "--iters", "0", "--out", "o8"],
    ["bench-optimizers", "--functions", "nope", "--out", "o9"],
]
codes = []
for argv in [["--help"], *bad]:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            codes.append(main(argv))
        except SystemExit as stop:
            codes.append(stop.code)
heavy = [m for m in ("pandas", "matplotlib") if m in sys.modules]
print(json.dumps({"codes": codes, "heavy": heavy}))
"""


def test_cli_rejects_bad_arguments_before_importing_pandas_or_matplotlib(tmp_path):
    run = subprocess.run(
        [sys.executable, "-c", REJECTS], capture_output=True, text=True, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.splitlines()[-1])
    assert out["codes"] == [0, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2]
    assert out["heavy"] == []
    assert not any(tmp_path.iterdir())  # nothing written for a rejected command
