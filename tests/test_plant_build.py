"""The Modelica-to-FMU builder: sync with the source, validity, attributes, clear errors."""

from __future__ import annotations

import math
import zipfile

import pytest
from conftest import PLANAR_FMU, PLANAR_MO, VEHICLE_FMU, VEHICLE_MO, drive
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.common.errors import BuildError
from cosim.fmu_build import build_fmu, file_sha256, fmu_source_hash

BASE = """model Toy "toy"
  parameter Real k(unit = "1/s") = 2 "rate";
  input Real u(unit = "1") "input";
  output Real x(unit = "1", start = 1, fixed = true) "state";
{extra_decl}
equation
  der(x) = -k * x + u;
{extra_eq}
end Toy;
"""


def toy(tmp_path, extra_decl="", extra_eq=""):
    path = tmp_path / "Toy.mo"
    path.write_text(BASE.format(extra_decl=extra_decl, extra_eq=extra_eq))
    return path


COMMITTED = pytest.mark.parametrize(
    ("fmu", "source"), [(VEHICLE_FMU, VEHICLE_MO), (PLANAR_FMU, PLANAR_MO)], ids=["3d", "planar"]
)


@COMMITTED
def test_committed_fmu_is_built_from_current_source(fmu, source):
    assert fmu_source_hash(fmu) == file_sha256(source), (
        f"fmus/{fmu.name} is stale: run "
        f"`cosim build-fmu modelica/{source.name} --out fmus/{fmu.name}`"
    )


@COMMITTED
def test_committed_fmu_passes_fmi_validation(fmu, source):
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(str(fmu)).fmiVersion == "3.0"


@pytest.mark.slow
def test_rebuild_gives_same_interface_with_units_and_descriptions(tmp_path):
    out = build_fmu(VEHICLE_MO, tmp_path / "v.fmu")
    assert validate_fmu(str(out)) == []
    new = {v.name: v for v in read_model_description(str(out)).modelVariables}
    old = {v.name: v for v in read_model_description(str(VEHICLE_FMU)).modelVariables}
    assert new.keys() == old.keys()
    for name in ("delta", "torque", "X", "Y", "psi", "vx", "vy", "r", "ax", "ay", "m", "mu"):
        assert new[name].unit, name
        assert new[name].description, name
        assert new[name].causality == old[name].causality
    assert new["delta"].causality == "input" and new["delta"].unit == "rad"
    assert new["m"].causality == "parameter" and float(new["m"].start) == 1723.0
    assert new["lf"].start == "1.468" or float(new["lf"].start) == 1.468
    with zipfile.ZipFile(out) as archive:
        assert "extra/org.mpc-cosim/Vehicle.mo" in archive.namelist()


def test_parameters_and_start_values_take_effect(vehicle_fmu):
    base = drive(vehicle_fmu, lambda t: 0.02, speed=15.0, duration=3.0)
    heavy = drive(
        vehicle_fmu, lambda t: 0.02, speed=15.0, duration=3.0, parameters={"Iz": 2 * 4175.0}
    )
    assert abs(base.vx.iloc[0] - 15.0) < 1e-12
    # doubling the yaw inertia slows the yaw-rate build-up
    assert heavy.r.iloc[20] < 0.8 * base.r.iloc[20]


def test_unsupported_construct_names_it_and_its_line(tmp_path):
    path = toy(tmp_path, extra_eq="  when x < 0.5 then\n  end when;")
    with pytest.raises(BuildError, match=r"Toy.mo:8: unsupported Modelica construct 'when'"):
        build_fmu(path, tmp_path / "t.fmu")


def test_algebraic_loop_is_refused_with_variables_and_lines(tmp_path):
    path = toy(
        tmp_path,
        extra_decl='  Real a(unit = "1") "a";\n  Real b(unit = "1") "b";',
        extra_eq="  a = x + b / 2;\n  b = a - u;",
    )
    with pytest.raises(BuildError, match=r"algebraic loop between .*a.*b.*line 9.*line 10"):
        build_fmu(path, tmp_path / "t.fmu")


def test_nonlinear_implicit_equation_is_refused(tmp_path):
    path = toy(tmp_path, extra_decl='  Real a(unit = "1") "a";', extra_eq="  a * a = x;")
    with pytest.raises(BuildError, match=r"line 8: equation is nonlinear in its unknown a"):
        build_fmu(path, tmp_path / "t.fmu")


def test_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(BuildError, match="not found"):
        build_fmu(tmp_path / "nope.mo", tmp_path / "t.fmu")
    bad = tmp_path / "Bad.mo"
    bad.write_text("model Bad\n  Real x;\nequation\n  der(x) = ;\nend Bad;\n")
    with pytest.raises(BuildError, match="Bad.mo"):
        build_fmu(bad, tmp_path / "t.fmu")


def test_small_model_builds_and_runs(tmp_path):
    out = build_fmu(toy(tmp_path), tmp_path / "toy.fmu")
    assert validate_fmu(str(out)) == []
    from fmpy import simulate_fmu

    result = simulate_fmu(
        str(out), stop_time=1.0, start_values={"k": 1.0}, output=["x"], relative_tolerance=1e-9
    )
    # exact solution of der(x) = -x with x(0) = 1
    assert result["x"][-1] == pytest.approx(math.exp(-1.0), rel=1e-4)


def test_two_builds_of_the_same_source_are_byte_identical(tmp_path):
    source = toy(tmp_path)
    first = build_fmu(source, tmp_path / "a" / "toy.fmu")
    second = build_fmu(source, tmp_path / "b" / "toy.fmu")
    assert first.read_bytes() == second.read_bytes()
    token = read_model_description(str(first)).instantiationToken
    source.write_text(source.read_text().replace("= 2", "= 3"))
    changed = build_fmu(source, tmp_path / "c" / "toy.fmu")
    # a different source gives a different token (and bytes)
    assert read_model_description(str(changed)).instantiationToken != token
    with zipfile.ZipFile(first) as archive:
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_parameter_bounds_reach_the_model_description():
    variables = {v.name: v for v in read_model_description(str(VEHICLE_FMU)).modelVariables}
    assert float(variables["tau_steer"].min) == 0.0
    assert float(variables["mu"].min) > 0.0
    assert float(variables["chi_f"].min) == 0.0 and float(variables["chi_f"].max) == 1.0
    assert float(variables["h_cg"].min) == 0.0
    assert float(variables["m"].min) > 0.0


@COMMITTED
def test_every_variable_has_unit_and_description(fmu, source):
    for var in read_model_description(str(fmu)).modelVariables:
        assert var.unit and var.description, var.name


# Magic-Formula coefficients of a variation with load or slip: either sign is physical
UNBOUNDED = {"pDy2", "pEy2", "pDx2", "pEx2", "pEx3", "pKx2", "pKx3", "rBx2", "rBy2", "qBz2", "qBz3",
             "qDz2", "qEz2"}  # fmt: skip


@COMMITTED
def test_every_parameter_has_a_lower_or_upper_bound(fmu, source):
    for var in read_model_description(str(fmu)).modelVariables:
        if var.causality == "parameter" and var.name not in UNBOUNDED:
            assert var.min is not None or var.max is not None, var.name
