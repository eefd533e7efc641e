"""The controller FMU itself: export, validation, archive, resources, bad input at export
and at run time, tunable parameters, inspect."""

from __future__ import annotations

import math
import random
import shutil
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from controller import sample_record as sr
from cosim.cli import main
from cosim.closedloop import build_scenario
from cosim.common.errors import FMUError, ScenarioError
from cosim.controller_fmu.archive import RESOURCE, read_summary
from cosim.controller_fmu.describe import describe_controller_fmu
from cosim.controller_fmu.export import export_controller
from cosim.controller_fmu.resources import hex_double, parse_double, read_resources
from cosim.controller_fmu.slave import ControllerSlave
from cosim.controller_fmu.variables import TUNABLES, VR_TUNABLE

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("controller_fmus")
    return {fmi: export_controller(build_scenario(), folder / f"mpc{fmi}.fmu", fmi).path
            for fmi in ("2", "3")}  # fmt: skip


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_the_fmu_passes_fmpys_validation_and_carries_its_sources(fmus, fmi):
    assert validate_fmu(str(fmus[fmi])) == []
    with zipfile.ZipFile(fmus[fmi]) as archive:
        names = set(archive.namelist())
    platform = {"2": "linux64", "3": "x86_64-linux"}[fmi]
    assert f"binaries/{platform}/mpc{fmi}.so" in names
    assert {RESOURCE, "documentation/licenses/DAQP-LICENSE.txt", "sources/BUILD.txt",
            "sources/daqp/src/daqp.c", "sources/controller/controller.c",
            f"sources/fmu/fmi{fmi}.c", "sources/fmu/resources.c"} <= names  # fmt: skip


def test_the_export_is_reproducible_and_its_token_follows_the_settings(fmus, tmp_path):
    again = export_controller(build_scenario(), tmp_path / "mpc3.fmu", "3").path
    assert again.read_bytes() == fmus["3"].read_bytes()
    other = export_controller(build_scenario(np=12), tmp_path / "mpc3.fmu", "3").path
    tokens = [read_resources(zipfile.ZipFile(f).read(RESOURCE).decode())["token"]
              for f in (fmus["3"], other)]  # fmt: skip
    assert tokens[0] != tokens[1]


def test_resource_numbers_are_exact():
    rng = random.Random(1)
    values = [0.0, -0.0, 1.0, -2.5, math.pi, 5e-324, 2.2250738585072014e-308, math.inf,
              1.7976931348623157e308, -math.inf]  # fmt: skip
    values += [rng.uniform(-1e3, 1e3) * 10 ** rng.randint(-300, 300) for _ in range(2000)]
    for v in values:
        back = parse_double(hex_double(v))
        assert back == v and math.copysign(1, back) == math.copysign(1, v)
    assert math.isnan(parse_double(hex_double(math.nan)))
    assert hex_double(0.75) == "0x3p-2"


def test_the_resource_file_holds_the_settings_of_the_c_step(fmus):
    entries = read_resources(zipfile.ZipFile(fmus["3"]).read(RESOURCE).decode())
    assert entries["mpc.np"] == [20] and entries["mpc.T"] == [0.05]
    assert len(entries["path.s"]) == len(entries["path.seg"]) + 1 > 1000
    assert entries["frame.start_pose"] == []  # a manoeuvre: the frames coincide


def test_a_path_files_track_widths_are_carried(tmp_path):
    path = ROOT / "cosim" / "data" / "paths" / "raceway.csv"
    fmu = export_controller(build_scenario(path=str(path)), tmp_path / "track.fmu").path
    entries = read_resources(zipfile.ZipFile(fmu).read(RESOURCE).decode())
    nodes = len(entries["path.s"])
    widths = entries["path.widths"]
    assert len(widths) == 2 * nodes and min(widths) > 1.0
    assert len(entries["frame.start_pose"]) == 3 and read_summary(fmu)["track_widths"]
    slave = ControllerSlave(fmu)  # the C reader takes them
    slave.close()


def _tampered(fmu: Path, tmp_path: Path, old: str, new: str) -> Path:
    out = tmp_path / "tampered.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            dst.writestr(name, data.replace(old.encode(), new.encode(), 1) if name == RESOURCE
                         else data)  # fmt: skip
    return out


@pytest.mark.parametrize(("old", "new", "message"), [
    ("mpc-cosim-controller 1", "mpc-cosim-controller 2", "version 2; this binary reads version 1"),
    ("mpc.np 1 20", "mpc.np 1 0x29p-1", "needs an integer: mpc.np"),  # 20.5
    ("mpc.np 1 20", "mpc.np 1 20.5", "bad value in mpc.np"),  # decimals: hex floats only
    ("mpc.nc 1 5", "mpc.nz 1 5", "unknown entry mpc.nz"),
    ("mpc.r 1 ", "mpc.r 1 x", "bad value in mpc.r"),
])  # fmt: skip
def test_a_bad_resource_file_is_refused_at_instantiation(fmus, tmp_path, old, new, message):
    with pytest.raises(FMUError, match=message):
        ControllerSlave(_tampered(fmus["3"], tmp_path, old, new))


def test_nonfinite_inputs_and_failed_solves_give_the_last_command_and_a_status(tmp_path):
    """Euler at 1.2 m/s (the calibrated model's ZOH solves this one) makes the QP
    infeasible."""
    euler = build_scenario(controller={"discretization": "euler"})
    slave = ControllerSlave(export_controller(euler, tmp_path / "euler.fmu", "2").path)
    slave.start()
    failed = slave.sample([0.0, 2.0, 0.3, 1.2, 0.0, 0.0])
    slave.step()
    assert failed[sr.STOP] == sr.STEPPED and failed[sr.QP_SOLVED] == 0 and failed[sr.QP_FLAG] < 0
    assert failed[sr.DELTA] == 0.0  # no plan yet: the increment is 0
    assert slave.messages[-1][1].endswith("the QP failed (DAQP exit flag -1); the previous plan's "
                                          "next move is applied")  # fmt: skip
    good = slave.sample([0.5, 0.5, 0.0, 10.0, 0.0, 0.0])
    slave.step()
    assert good[sr.STOP] == sr.STEPPED and good[sr.QP_SOLVED] == 1 and good[sr.DELTA] != 0
    for bad in (math.nan, math.inf, -math.inf):
        rec = slave.sample([bad, 0.5, 0.0, 10.0, 0.0, 0.0])
        slave.step()
        assert rec[sr.STOP] == sr.BAD_INPUT and rec[sr.DELTA] == good[sr.DELTA]
        assert rec[sr.LONGITUDINAL] == good[sr.LONGITUDINAL] and math.isnan(rec[sr.LATERAL_ERROR])
    assert slave.messages[-1] == (
        1,
        "t = 0.2 s: input X = -inf, expected a finite number; the last commands hold",
    )
    again = slave.sample([1.0, 0.5, 0.0, 10.0, 0.0, 0.0])
    assert again[sr.STOP] == sr.STEPPED and again[sr.QP_SOLVED] == 1
    slave.close()


def test_inputs_never_set_are_their_start_values(fmus):
    """A doStep with no input set computes from the start values the model description
    declares (vx at the start speed): the MPC steps."""
    slave = ControllerSlave(fmus["3"])
    slave.start()
    slave.step()
    rec = slave.outputs()
    slave.close()
    assert rec[sr.STOP] == sr.STEPPED and rec[sr.QP_SOLVED] == 1 and rec[sr.V_TARGET] == 10.0


def test_a_communication_step_other_than_t_is_refused(fmus):
    slave = ControllerSlave(fmus["3"])
    slave.start()
    slave.T = 0.01
    with pytest.raises(FMUError, match=r"communication step 0.01 s: this controller steps at its "
                       r"sample time T = 0.05 s only"):  # fmt: skip
        slave.step()
    slave.close()


def _records(fmu: Path, tunables: dict[int, float] | None, samples: int) -> list[list[float]]:
    slave = ControllerSlave(fmu)
    slave.start(tunables)
    out = []
    for k in range(samples):
        rec = slave.sample([0.5 * k, 0.3, 0.0, 10.0, 0.0, 0.0])
        out.append(rec[: sr.SOLVE_TIME_MS] + rec[sr.STEP_TIME_MS + 1 :])  # without the clocks
        slave.step()
    slave.close()
    return out


def test_a_tunable_weight_acts_as_an_exported_one(fmus, tmp_path):
    """mpc.q_lat set at initialisation gives the records of an FMU exported with it; a
    negative weight is refused by name."""
    q = build_scenario().mpc_config().q
    other = export_controller(build_scenario(controller={"q": [q[0], 3 * q[1]]}),
                              tmp_path / "q.fmu", "3").path  # fmt: skip
    tuned = _records(fmus["3"], {VR_TUNABLE + TUNABLES.index("q_lat"): 3 * q[1]}, 5)
    assert tuned == _records(other, None, 5) != _records(fmus["3"], None, 5)
    with pytest.raises(FMUError, match=r"q_lat = -1 refused: expected a finite number >= 0; "
                       r"it stays 10"):  # fmt: skip
        _records(fmus["3"], {VR_TUNABLE + TUNABLES.index("q_lat"): -1.0}, 1)
    with pytest.raises(FMUError, match=r"e_lat_max = inf refused: expected a finite number > 0 "
                       r"\(this corridor is on\); it stays 1"):  # fmt: skip
        _records(fmus["3"], {VR_TUNABLE + TUNABLES.index("e_lat_max"): math.inf}, 1)


def test_exports_the_c_step_cannot_run_are_refused(tmp_path, capsys):
    assert main(["export-controller", "--qp-solver", "osqp", "--out", str(tmp_path / "x.fmu")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("error: qp_solver 'osqp' cannot be exported: the controller FMU is the C step, "
                   "which solves with DAQP (qp_solver = \"daqp\")")  # fmt: skip
    assert not (tmp_path / "x.fmu").exists()


def test_a_mapping_a_plain_master_cannot_reproduce_is_refused(tmp_path):
    mapping = tmp_path / "m.toml"
    mapping.write_text(
        "[inputs]\nsteering = \"delta\"\nlongitudinal = { name = \"torque\", kind = \"torque\" }\n"
        "[outputs]\nX = \"X\"\nY = { name = \"Y\", scale = 2.0 }\npsi = \"psi\"\nvx = \"vx\"\n"
        "vy = \"vy\"\nr = \"r\"\n[initial_speed]\nv0 = \"v\"\n"
    )  # fmt: skip
    with pytest.raises(ScenarioError, match=r"the mapping converts Y \(scale 2, offset 0\)"):
        export_controller(build_scenario(mapping=str(mapping)), tmp_path / "x.fmu")
    mapping.write_text(mapping.read_text().replace('vx = "vx"\n', ""))
    with pytest.raises(ScenarioError, match="the plant has no vx output"):
        export_controller(build_scenario(mapping=str(mapping)), tmp_path / "x.fmu")


def test_a_run_that_does_not_fit_the_fmu_is_refused(fmus):
    from cosim.closedloop import run_closed_loop

    with pytest.raises(ScenarioError, match="was exported for another path"):
        run_closed_loop(build_scenario(maneuver="lane_change", controller_fmu=str(fmus["3"])))
    with pytest.raises(ScenarioError, match=r"steps at T = 0.05 s, the run at 0.1 s"):
        run_closed_loop(build_scenario(T=0.1, controller_fmu=str(fmus["3"])))
    with pytest.raises(ScenarioError, match=r"exported with Np/Nc 20/5, the run asks 12/3"):
        run_closed_loop(build_scenario(np=12, nc=3, controller_fmu=str(fmus["3"])))


def test_cosim_run_with_the_fmu_on_the_model_exchange_plant(fmus, tmp_path, capsys):
    """The default plant (CVode, the measured wheel angle an input of the FMU): the run's
    files as without the FMU, the same trace."""
    from cosim.closedloop import run_closed_loop

    assert main(["run", "--controller-fmu", str(fmus["3"]), "--duration", "1.5", "--no-plots",
                 "--out", str(tmp_path / "run")]) == 0  # fmt: skip
    assert (tmp_path / "run" / "timeseries.csv").is_file()
    slave = ControllerSlave(fmus["3"])
    assert "delta_wheel" in slave.inputs
    slave.close()
    plain = run_closed_loop(build_scenario(duration=1.5)).timeseries
    fmu = run_closed_loop(build_scenario(duration=1.5, controller_fmu=str(fmus["3"]))).timeseries
    assert len(plain) == len(fmu) == 31
    assert (plain.lateral_error - fmu.lateral_error).abs().max() <= 1e-9


def test_inspect_describes_a_controller_fmu(fmus, tmp_path, capsys):
    assert main(["inspect", str(fmus["2"])]) == 0
    report = capsys.readouterr().out
    assert "a controller FMU" in report and "mpc.q_lat" in report
    assert report.rstrip().endswith("runs as a controller FMU: yes")
    broken = _tampered(fmus["2"], tmp_path, "mpc-cosim-controller 1", "mpc-cosim-controller 7")
    report = describe_controller_fmu(broken, read_summary(broken))
    assert report.endswith("reads version 1)") and "runs as a controller FMU: NO" in report
    shutil.rmtree(tmp_path, ignore_errors=True)


def test_export_controller_writes_the_fmu_and_libcosims_system_structure(tmp_path, capsys):
    from fmu_loops import CS_MAPPING, cs_plant

    out, osp = tmp_path / "mpc.fmu", tmp_path / "loop.xml"
    assert main(["export-controller", "--out", str(out), "--system-structure", str(osp)]) == 2
    assert "add --fmi 2" in capsys.readouterr().err
    args = ["export-controller", "--fmi", "2", "--out", str(out), "--system-structure", str(osp)]
    assert main(args) == 2
    assert capsys.readouterr().err.strip() == (
        "error: the plant vehicle.fmu is FMI 3.0 without Co-Simulation; libcosim runs FMI 2.0 "
        "Co-Simulation FMUs (cosim build-fmu --cs-out ... --cs-fmi 2)"
    )
    assert not out.exists()
    plant = cs_plant(tmp_path, "2")
    assert main([*args, "--plant", str(plant), "--mapping", str(CS_MAPPING)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (FMI 2.0 Co-Simulation" in printed
    assert printed.startswith("controller model: the paper's (uncalibrated: no model identified")
    text = osp.read_text()
    assert 'source="mpc.fmu"' in text and '<InitialValue variable="vehicle.v0">' in text
    assert main([*args, "--plant", str(plant), "--mapping", str(CS_MAPPING)]) == 2
    assert "exists; give --overwrite" in capsys.readouterr().err
