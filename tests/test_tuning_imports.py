"""A tuning worker imports what its task needs, not the plotting stack."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

WORKER = """
import json, sys
import cosim.tuning.executors
from cosim.closedloop import build_scenario
from cosim.horizons.task import FitnessWeights, horizon_task_factory
from cosim.tuning.evaluation import Penalty
factory = horizon_task_factory([build_scenario(maneuver="dlc", speed_kmh=36.0)], FitnessWeights(),
                               "sum", Penalty(8.0))
task = factory()  # what a worker process runs once: loads the FMU
print(json.dumps(sorted(m for m in ("matplotlib", "tqdm", "dask", "distributed")
                        if m in sys.modules)))
task.close()
"""


@pytest.mark.slow
def test_worker_task_does_not_import_matplotlib():
    root = Path(__file__).resolve().parent.parent  # this checkout's cosim
    run = subprocess.run([sys.executable, "-c", WORKER], capture_output=True, text=True, cwd=root)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.splitlines()[-1]) == []


def test_write_run_is_still_importable_from_the_package():
    from cosim.closedloop import write_run
    from cosim.closedloop.outputs import write_run as direct

    assert write_run is direct


def test_engines_and_commands_import_light():
    """A local worker imports neither Dask's asyncio nor the plotting stack; a script that
    imports the commands (its workers re-import it) pulls in no pandas either."""
    code = (
        "import sys\n"
        "import cosim.tuning.executors, cosim.tuning.local_pool\n"
        "dask = ('asyncio', 'distributed')\n"
        "heavy = [m for m in (*dask, 'pandas', 'matplotlib') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "from cosim.horizons import run_grid, run_tune, study_from_options\n"
        "import cosim.tuning.store, cosim.tuning.margin\n"
        "heavy = [m for m in ('pandas', 'matplotlib') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    root = Path(__file__).resolve().parent.parent
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root)
    assert run.returncode == 0, run.stderr
