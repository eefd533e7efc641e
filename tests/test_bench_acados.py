"""The optional acados benchmark: without acados it prints one line and exits 0."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_bench(monkeypatch):
    spec = importlib.util.spec_from_file_location(
        "bench_acados", ROOT / "benchmarks" / "bench_acados.py"
    )
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_acados", module)  # dataclasses look it up
    spec.loader.exec_module(module)
    return module


def test_without_acados_prints_one_line_and_exits_0(monkeypatch, capsys):
    bench = _load_bench(monkeypatch)
    real_find_spec = importlib.util.find_spec

    def no_acados(name, *args):
        return None if name.split(".")[0] == "acados" else real_find_spec(name, *args)

    monkeypatch.setattr(bench.importlib.util, "find_spec", no_acados)
    monkeypatch.setattr(sys, "argv", ["bench_acados.py"])
    assert not bench.acados_available()
    assert bench.main() == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "acados is not installed" in out[0]


@pytest.mark.parametrize(
    "args", [["--interfaces", "cffi"], ["--steps", "0"], ["--repeats", "-1"], ["--cond-n", "0"]]
)
def test_bad_arguments_are_usage_errors(monkeypatch, args):
    bench = _load_bench(monkeypatch)
    monkeypatch.setattr(bench, "acados_available", lambda: True)
    monkeypatch.setattr(sys, "argv", ["bench_acados.py", *args])
    with pytest.raises(SystemExit) as exc:
        bench.main()
    assert exc.value.code == 2
