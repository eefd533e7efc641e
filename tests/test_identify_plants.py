"""``identify_plant`` on FMUs with known answers, and its one-line refusals.

Known answers: the C test bicycle (the model's own structure, so every parameter exactly,
and a pure delay of 2 communication steps counted exactly, its undelayed build the negative
control); the planar FMU's cornering stiffnesses (66900 and 62700 N/rad per tyre, as built);
the default FMU's steering lag (its ``tau_steer``); a third-party pythonfmu bicycle with a
0.2 s lag and magic-formula axles (small-slip stiffness ``B C D / 2`` per tyre).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.commands.identify import add_parser
from cosim.common.errors import CosimError, FMUError, IdentificationError, MappingError, OutputError
from cosim.identify import identify_plant, load_controller_model
from cosim.identify.model_choice import SHIPPED_DIR
from cosim.identify.model_file import same_settings

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
BICYCLE_MAPPING = DATA / "c_bicycle.mapping.toml"
BICYCLE = {"m": 1500.0, "Iz": 2500.0, "lf": 1.1, "lr": 1.6, "Ccf": 60000.0, "Ccr": 70000.0}


def _value(model, name):
    return model.actuator_tau if name == "tau" else getattr(model.vehicle, name)


@pytest.mark.parametrize("name, delay", [("bicycle3", 0), ("bicycle_delay3", 2)])
def test_the_c_bicycle_is_identified_exactly(c_fmu, name, delay):
    model = identify_plant(c_fmu(name), BICYCLE_MAPPING, speeds_kmh=(36, 90),
                           validation_speed_kmh=60)  # fmt: skip
    assert model.delay_steps == delay
    for key, value in {**BICYCLE, "tau": 0.15}.items():
        assert _value(model, key) == pytest.approx(value, rel=2e-3), key
    assert model.sources["m"] == "FMU parameter 'mass' (mapping)"
    assert model.sources["Iz"] == "fitted"  # the FMU's J_yaw is not named in the mapping
    assert max(model.validation.nrmse.values()) < 1e-3
    assert model.speed_min_kmh == 36 and model.speed_max_kmh == 90
    # linear tyres: the limit test finds no peak below 1.5 g, the model keeps them linear
    assert math.isinf(model.vehicle.mu) and model.limit.peak_lateral_accel_mps2 > 14.0
    assert model.sources["mu"].endswith("; linear tyres")


def _bicycle_mapping(tmp_path: Path, drop: str = "", replace: tuple[str, str] = ("", "")) -> Path:
    text = BICYCLE_MAPPING.read_text()
    if drop:
        text = "\n".join(line for line in text.splitlines() if not line.startswith(drop))
    path = tmp_path / "edited.mapping.toml"
    path.write_text(text.replace(*replace))
    return path


def test_a_plant_that_does_not_reach_the_speed_is_refused(c_fmu, tmp_path):
    mapping = _bicycle_mapping(tmp_path, drop="v_init")  # it keeps its own 20 m/s
    with pytest.raises(
        IdentificationError,
        match="does not reach the speed asked: vx = 20.00 "
        "m/s after 1 s, asked 10.00 m/s .the plant has no longitudinal input",
    ):
        identify_plant(c_fmu("bicycle3"), mapping, speeds_kmh=(36,))  # fmt: skip


def test_a_plant_unstable_open_loop_is_refused(c_fmu):
    # rear tyres too weak: oversteer with a critical speed of 18.5 m/s
    with pytest.raises(IdentificationError, match="diverges open loop"):
        identify_plant(c_fmu("bicycle3"), BICYCLE_MAPPING, speeds_kmh=(90,),
                       parameters={"C_rear": 20000.0})  # fmt: skip


def test_a_plant_that_does_not_answer_the_steering_is_refused(c_fmu):
    with pytest.raises(IdentificationError, match="does not answer the steering"):
        identify_plant(c_fmu("bicycle3"), BICYCLE_MAPPING, speeds_kmh=(36,),
                       parameters={"C_front": 1e-3})  # fmt: skip


def test_missing_vehicle_data_and_steering_are_refused(c_fmu, tmp_path):
    with pytest.raises(IdentificationError, match="declares no axle distance lf and lr: give"):
        identify_plant(c_fmu("bicycle3"), _bicycle_mapping(tmp_path, drop="l"))
    with pytest.raises(IdentificationError, match="vehicle data Ccf cannot be given"):
        identify_plant(c_fmu("bicycle3"), BICYCLE_MAPPING, vehicle={"Ccf": 1.0})
    with pytest.raises(MappingError, match=r"lacks 'steering'"):
        identify_plant(c_fmu("bicycle3"), _bicycle_mapping(tmp_path, drop="steering"))
    with pytest.raises(MappingError, match="inputs.steering = 'x' .* has causality output"):
        identify_plant(c_fmu("bicycle3"), _bicycle_mapping(tmp_path, replace=('"steer"', '"x"')))
    with pytest.raises(FMUError, match="start value -1 for 'tau_steer' is outside its range"):
        identify_plant(c_fmu("bicycle3"), BICYCLE_MAPPING, parameters={"tau_steer": -1.0})
    with pytest.raises(MappingError, match="names variable.s. weight that bicycle3.fmu does not"):
        bad = _bicycle_mapping(tmp_path, replace=('m = "mass"', 'm = "weight"'))
        identify_plant(c_fmu("bicycle3"), bad)


def _command(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cosim")
    add_parser(parser.add_subparsers())
    args = parser.parse_args(["identify", *argv])
    return args.handler(args)


def test_the_command_prints_the_fit_and_writes_the_model(c_fmu, tmp_path, capsys):
    out = tmp_path / "model.toml"
    argv = ["--plant", str(c_fmu("bicycle_delay3")), "--mapping", str(BICYCLE_MAPPING),
            "--out", str(out), "--speeds", "36", "72", "--validation-speed", "54"]  # fmt: skip
    assert _command([*argv, "--no-limit"]) == 0
    printed = capsys.readouterr()
    assert "test 1/5: steering step at 36 km/h" in printed.err
    assert "limit test" not in printed.err and load_controller_model(out).limit is None
    assert "validation (random steps at 54 km/h, not used for fitting)" in printed.out
    assert load_controller_model(out).delay_steps == 2
    with pytest.raises(OutputError, match="exists; give --overwrite to replace it"):
        _command(argv)
    assert _command([*argv, "--overwrite", "--limit-speed", "54"]) == 0
    assert "limit test: ramp steer at 54 km/h" in capsys.readouterr().err
    assert load_controller_model(out).limit.speed_kmh == 54.0
    with pytest.raises(CosimError, match="--vehicle expects NAME=NUMBER"):
        _command([*argv, "--overwrite", "--vehicle", "m1500"])
    with pytest.raises(OutputError, match="is a folder"):
        _command([*argv[:4], "--out", str(tmp_path)])


@pytest.mark.slow
def test_the_planar_fmu_gives_the_stiffness_it_was_built_with(planar_fmu):
    model = identify_plant(planar_fmu)
    assert model.vehicle.Ccf == pytest.approx(66900.0, rel=0.05)
    assert model.vehicle.Ccr == pytest.approx(62700.0, rel=0.05)
    assert model.actuator_tau == 0.0 and model.delay_steps == 0  # it has no actuator


@pytest.mark.slow
@pytest.mark.parametrize("tau", [0.1, 0.2])
def test_the_default_fmu_gives_its_steering_lag(vehicle_fmu, tmp_path, tau):
    model = identify_plant(vehicle_fmu, parameters={"tau_steer": tau})
    assert model.actuator_tau == pytest.approx(tau, rel=0.1)
    assert model.delay_steps == 0
    # without the road-wheel angle the lag is read off vy and r alone (where the tyres'
    # relaxation, 0.5 m: 0.015-0.05 s over the speeds, blurs it)
    text = (ROOT / "cosim" / "data" / "vehicle.mapping.toml").read_text()
    mapping = tmp_path / "no_wheel.mapping.toml"
    mapping.write_text(text.replace("delta_wheel = {", "# delta_wheel = {"))
    blind = identify_plant(vehicle_fmu, mapping, parameters={"tau_steer": tau})
    assert "delta_wheel" not in blind.validation.nrmse
    assert blind.actuator_tau == pytest.approx(tau, rel=0.1)
    assert blind.delay_steps == 0


@pytest.fixture(scope="module")
def third_party_bicycle(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pythonfmu_bicycle")
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(DATA / "ThirdPartyBicycle.py"),
         "-d", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out / "ThirdPartyBicycle.fmu"


@pytest.mark.slow
def test_a_third_party_bicycle_with_a_lag(third_party_bicycle):
    model = identify_plant(third_party_bicycle, DATA / "third_party_bicycle.mapping.toml")
    m, a, b, g = 1500.0, 1.1, 1.6, 9.81
    bcd = 16.0 * 1.3 * 0.55 * m * g / (a + b)  # B C mu, times the axle load below
    assert model.vehicle.Ccf == pytest.approx(bcd * b / 2, rel=0.05)
    assert model.vehicle.Ccr == pytest.approx(bcd * a / 2, rel=0.05)
    assert model.vehicle.Iz == pytest.approx(2400.0, rel=0.05)
    assert model.actuator_tau == pytest.approx(0.2, rel=0.1)
    assert model.delay_steps == 0
    assert model.sources["lf"] == "FMU parameter 'CgToFrontAxle' (mapping)"
    # the limit: axle peaks mu Fz with mu 0.55 (measured 0.548, shape 1.37 for its 1.3: its
    # slip angles are atan2's, the model's their small-angle form); neutral at its limit,
    # it spins once past it
    assert model.vehicle.mu == pytest.approx(0.55, rel=0.05)
    assert model.vehicle.tyre_shape == pytest.approx(1.3, rel=0.1)
    assert model.limit.peak_lateral_accel_mps2 == pytest.approx(0.55 * g, rel=0.05)
    assert not model.limit.recovered


@pytest.mark.slow
def test_the_shipped_models_are_what_identify_gives_today(vehicle_fmu, planar_fmu):
    for fmu, name in ((vehicle_fmu, "vehicle"), (planar_fmu, "vehicle_planar")):
        shipped = load_controller_model(SHIPPED_DIR / f"{name}.toml")
        assert same_settings(identify_plant(fmu), shipped), (
            f"{name}: run python benchmarks/make_controller_models.py"
        )
