"""The FMI master: ME and CS stepping, third-party FMUs through mappings, bad input."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, drive

from cosim.common.errors import CosimError, FMUError, MappingError
from cosim.fmu_build.cs_wrap import wrap_cosimulation
from cosim.plant import FMUPlant, MappedPlant, load_mapping, mapping_from_dict
from cosim.plant.openloop import simulate_open_loop

DATA = Path(__file__).resolve().parent / "data"
CS_MAPPING = ROOT / "cosim" / "data" / "vehicle_cs.mapping.toml"


@pytest.fixture(scope="module")
def vehicle_cs_fmu(tmp_path_factory, vehicle_fmu) -> Path:
    out = tmp_path_factory.mktemp("cs")
    return wrap_cosimulation(vehicle_fmu, out / "vehicle_cs.fmu", step_size=0.001)


def test_model_exchange_and_cosimulation_agree(vehicle_fmu, vehicle_cs_fmu):
    """Same model, CVode (rtol 1e-6) against the container's RK4 at 1 ms: a double lane
    change-like steering over 8 s must agree to 5 cm in position and 2 mrad in yaw."""
    law = lambda t: 0.04 * math.sin(0.8 * t) * (t < 7.85)  # noqa: E731
    me = drive(vehicle_fmu, law, speed=15.0, duration=8.0, interface="me")
    cs = drive(vehicle_cs_fmu, law, speed=15.0, duration=8.0, interface="cs", mapping=CS_MAPPING)
    assert np.max(np.abs(me.Y)) > 3.0
    assert np.max(np.abs(me.X - cs.X)) < 0.05
    assert np.max(np.abs(me.Y - cs.Y)) < 0.05
    assert np.max(np.abs(me.psi - cs.psi)) < 2e-3
    assert np.max(np.abs(me.ay - cs.ay)) < 0.05


@pytest.fixture(scope="module")
def jumping_steering_reference(vehicle_cs_fmu) -> pd.DataFrame:
    """The CS container (fixed-step RK4, 1 ms) on the steering law below."""
    return drive(vehicle_cs_fmu, _jumping_steering, interface="cs", mapping=CS_MAPPING,
                 speed=15.0, duration=10.0, dt=0.05)  # fmt: skip


def _jumping_steering(t: float) -> float:
    return 0.05 * math.sin(2.0 * t) * (1 if int(t / 0.5) % 2 else -1)


@pytest.mark.parametrize("integrator", ["native", "python"])
def test_model_exchange_reinitialises_after_input_changes(
    vehicle_fmu, jumping_steering_reference, monkeypatch, integrator
):
    """Steering that jumps at every 0.05 s step: CVode re-initialised at each jump agrees with
    the fixed-step RK4 (1 ms) of the CS container to micrometres (measured 7e-6 m native,
    5e-5 m FMPy's); CVode carrying its history across the jumps is off by decimetres
    (measured 0.22 m, 0.66 m). For both integrators: the native one (the default where it
    can be built) and FMPy's (its fallback, forced here as on a machine without a compiler)."""
    from fmpy.sundials import CVodeSolver

    from cosim.plant import model_exchange
    from cosim.plant.model_exchange import ModelExchangeStepper
    from cosim.plant.native_cvode import NativeCVode, unavailable_reason

    if integrator == "native" and unavailable_reason():
        pytest.skip(f"no native integrator: {unavailable_reason()}")
    if integrator == "python":
        monkeypatch.setattr(model_exchange, "me_solver", lambda *args, **kwargs: None)
    solver_class = NativeCVode if integrator == "native" else CVodeSolver
    used = []
    make = ModelExchangeStepper._make_solver
    monkeypatch.setattr(
        ModelExchangeStepper, "_make_solver", lambda self: used.append(make(self)) or used[-1]
    )
    ref = jumping_steering_reference
    common = dict(speed=15.0, duration=10.0, dt=0.05)
    me = drive(vehicle_fmu, _jumping_steering, interface="me", **common)  # the default plant
    assert used and all(type(s) is solver_class for s in used)
    assert np.max(np.abs(me.Y - ref.Y)) < 1e-4
    assert np.max(np.abs(me.psi - ref.psi)) < 1e-5

    monkeypatch.setattr(solver_class, "reset", lambda self, time: None)
    stale = drive(vehicle_fmu, _jumping_steering, interface="me", **common)
    assert np.max(np.abs(stale.Y - ref.Y)) > 0.01


def test_third_party_fmi2_cs_fmu_runs_through_mapping(third_party_fmu):
    mapping = load_mapping(DATA / "third_party.mapping.toml")
    with FMUPlant(str(third_party_fmu)) as plant:
        assert plant.interface == "cs" and plant.file.fmi_version == "2.0"
        mapped = MappedPlant(plant, mapping)
        assert mapped.reconstructed == ["vx", "vy", "r", "ay"]
        y = mapped.start(12.0)
        delta = 0.02
        for _ in range(300):
            mapped.apply(delta, 12.0)
            mapped.step(0.01)
            y = mapped.read()
    # kinematic bicycle: r = v tan(delta) / L, vx = v, vy = 0, ay = v r
    r_exact = 12.0 * math.tan(delta) / 2.7
    assert y[5] == pytest.approx(r_exact, rel=1e-3)
    assert y[3] == pytest.approx(12.0, rel=1e-3)
    assert abs(y[4]) < 1e-3
    assert y[6] == pytest.approx(12.0 * r_exact, rel=1e-2)
    assert y[2] == pytest.approx(r_exact * 3.0, rel=1e-2)


def test_open_loop_api_returns_dataframe(vehicle_fmu):
    inputs = pd.DataFrame(
        {"time": [0.0, 1.0], "steering": [0.0, 0.02], "longitudinal": [100.0, 100.0]}
    )
    df = simulate_open_loop(
        vehicle_fmu, inputs, step=0.02, duration=2.0, speed_mps=10.0, extra_outputs=["Fz_fl"]
    )
    assert list(df.columns) == ["time", "X", "Y", "psi", "vx", "vy", "r", "ay", "Fz_fl"]
    assert len(df) == 101 and df.time.iloc[-1] == pytest.approx(2.0)
    assert np.max(np.abs(df.r.iloc[:50])) < 1e-12  # no steering before 1 s
    assert df.r.iloc[-1] > 0.05


# --- bad input: one clear line each -------------------------------------------------------


def one_line(exc: pytest.ExceptionInfo) -> str:
    message = str(exc.value)
    assert "\n" not in message and isinstance(exc.value, CosimError)
    return message


def test_missing_file():
    with pytest.raises(FMUError) as exc:
        FMUPlant("does/not/exist.fmu")
    assert "FMU not found: does/not/exist.fmu" in one_line(exc)


def test_file_that_is_not_a_zip(tmp_path):
    path = tmp_path / "bad.fmu"
    path.write_text("hello")
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert "not a zip archive" in one_line(exc)


def test_zip_without_model_description(tmp_path):
    path = tmp_path / "empty.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("readme.txt", "nothing")
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert "no modelDescription.xml" in one_line(exc)


def test_fmu_without_binary_for_this_platform(tmp_path, vehicle_fmu):
    path = tmp_path / "nobinary.fmu"
    with zipfile.ZipFile(vehicle_fmu) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert "no binary for this platform" in one_line(exc)


def test_mapping_naming_a_missing_variable(vehicle_fmu):
    mapping = mapping_from_dict(
        {"inputs": {"steering": "SteerAngle"}, "outputs": {"X": "X", "Y": "Y", "psi": "yaw"}},
        "test.toml",
    )
    with FMUPlant(str(vehicle_fmu)) as plant, pytest.raises(MappingError) as exc:
        MappedPlant(plant, mapping)
    assert "SteerAngle, yaw" in one_line(exc)


def test_non_finite_parameter(vehicle_fmu):
    with FMUPlant(str(vehicle_fmu)) as plant, pytest.raises(FMUError) as exc:
        plant.start({"mu": float("nan")})
    assert "'mu' must be a finite number, got nan" in one_line(exc)


def test_unknown_parameter_suggests_close_names(vehicle_fmu):
    with FMUPlant(str(vehicle_fmu)) as plant, pytest.raises(FMUError) as exc:
        plant.start({"Izz": 4000.0})
    assert "did you mean Iz" in one_line(exc)


def test_malformed_mapping_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[inputs\nsteering = 1")
    with pytest.raises(MappingError) as exc:
        load_mapping(path)
    assert "malformed TOML" in one_line(exc)
    path.write_text('[inputs]\nlongitudinal = "torque"\n[outputs]\nX="X"\nY="Y"\npsi="psi"\n')
    with pytest.raises(MappingError, match="lacks 'steering'"):
        load_mapping(path)


@pytest.mark.slow
def test_cli_inspect_reports_interface_and_coverage(vehicle_fmu, third_party_fmu):
    from cosim.cli import main

    run = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "inspect", str(vehicle_fmu)],
        capture_output=True,
        text=True,
        check=True,
    )
    out = run.stdout
    assert "FMI version   3.0" in out and "Model Exchange: yes" in out
    assert "torque  Float64  N.m" in out
    assert "covers the controller: yes" in out
    run = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "inspect", str(third_party_fmu)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 1  # the built-in mapping does not fit this plant
    assert "FMI version   2.0" in run.stdout and "Co-Simulation: yes" in run.stdout
    assert "covers the controller: NO" in run.stdout
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim.cli",
            "inspect",
            str(third_party_fmu),
            "--mapping",
            str(DATA / "third_party.mapping.toml"),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "reconstructed from X, Y, psi" in run.stdout
    assert "covers the controller: yes" in run.stdout
    assert main(["inspect", "missing.fmu"]) == 2


def test_close_is_idempotent_and_a_closed_plant_refuses_use(vehicle_fmu):
    plant = FMUPlant(str(vehicle_fmu))
    plant.start({"v0": 10.0})
    plant.close()
    plant.close()
    with pytest.raises(FMUError, match="the plant is closed"):
        plant.step(0.01)


def test_restarted_plant_steps_from_its_new_start_time(vehicle_fmu):
    with FMUPlant(str(vehicle_fmu), interface="me") as plant:
        refs = plant.references(["X"])
        for _ in range(2):
            plant.start({"v0": 10.0})
            for _ in range(100):
                plant.step(0.01)  # no input set: the solver must start at t = 0 each time
            assert plant.get(refs)[0] == pytest.approx(10.0, rel=0.01)
        plant.start({"v0": 10.0}, start_time=5.0)
        for _ in range(100):
            plant.step(0.01)
        assert plant.time == pytest.approx(6.0)
        assert plant.get(refs)[0] == pytest.approx(10.0, rel=0.01)


def test_independent_variable_cannot_be_set(vehicle_fmu):
    with FMUPlant(str(vehicle_fmu)) as plant, pytest.raises(FMUError) as exc:
        plant.start({"time": 1.0})
    assert "'time' has no settable start value" in one_line(exc)


def test_corrupt_archive_member(tmp_path, vehicle_fmu):
    data = bytearray(vehicle_fmu.read_bytes())
    with zipfile.ZipFile(vehicle_fmu) as archive:
        info = archive.getinfo("binaries/x86_64-linux/Vehicle.so")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 100
    data[start : start + 200] = bytes(200)
    path = tmp_path / "crc.fmu"
    path.write_bytes(bytes(data))
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert "corrupt archive" in one_line(exc)


def test_mapping_tables_must_be_tables():
    with pytest.raises(MappingError, match=r"\[inputs\] must be a table"):
        mapping_from_dict({"inputs": 3, "outputs": {}}, "m.toml")
    with pytest.raises(MappingError, match="finite number, got True"):
        mapping_from_dict(
            {"inputs": {"steering": {"name": "d", "scale": True}},
             "outputs": {"X": "X", "Y": "Y", "psi": "psi"}},
            "m.toml",
        )  # fmt: skip


@pytest.mark.parametrize(
    "member", ["/etc/cosim-test", "../outside.txt", "resources/../../outside.txt",
               "resources\\evil.txt", "C:/evil.txt"],
)  # fmt: skip
def test_unsafe_member_names_are_refused_before_extraction(tmp_path, vehicle_fmu, member):
    """Absolute, drive-letter, backslash and '..' names are refused by name (zipfile would
    silently rewrite them; FMPy refuses the first three)."""
    path = tmp_path / "unsafe.fmu"
    with zipfile.ZipFile(vehicle_fmu) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr(member, b"x")
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert one_line(exc) == (
        f"{path}: unsafe member name {member!r} in the archive (absolute, with a drive letter, "
        "a backslash or '..'); refusing to extract it"
    )


def test_extracted_size_is_capped(tmp_path, vehicle_fmu, monkeypatch):
    """A member whose declared size would take the extracted FMU past the cap is refused
    before anything is written (a zip bomb: 64 MiB of zeros compress to 64 KiB)."""
    from cosim.plant import fmu_file

    path = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(vehicle_fmu) as src:
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                dst.writestr(item, src.read(item))
            dst.writestr("resources/zeros.bin", bytes(64 * 2**20))
    assert path.stat().st_size < 2 * 2**20
    monkeypatch.setattr(fmu_file, "MAX_EXTRACTED_BYTES", 32 * 2**20)
    with pytest.raises(FMUError) as exc:
        FMUPlant(str(path))
    assert one_line(exc).startswith(f"{path}: the archive would extract to 65.")
    assert one_line(exc).endswith("MiB, more than the 32 MiB allowed")
    monkeypatch.setattr(fmu_file, "MAX_EXTRACTED_BYTES", 128 * 2**20)
    FMUPlant(str(path)).close()  # under the cap it opens
