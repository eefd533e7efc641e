"""The controller-model file: round trip, strict reading, the settings it gives a run, and
which model a run picks (shipped, the paper's, a file)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from controller import MPCConfig, VehicleParams
from cosim.common.errors import ScenarioError
from cosim.identify import IdentifiedModel, load_controller_model
from cosim.identify.model_choice import (
    PAPER,
    SHIPPED_DIR,
    describe_model,
    merge_controller_settings,
    resolve_controller_model,
    shipped_model_for,
    shipped_models,
)
from cosim.identify.model_records import LimitRecord, PlantInfo, SpeedFit, Validation
from cosim.plant.mapping import DEFAULT_MAPPING

ROOT = Path(__file__).resolve().parent.parent


def _model(**changes) -> IdentifiedModel:
    model = IdentifiedModel(
        vehicle=VehicleParams(m=1500.0, Iz=2400.5, Ccf=50123.25, Ccr=41000.0, lf=1.1, lr=1.6),
        actuator_tau=0.123456789,
        delay_steps=2,
        sample_time_s=0.05,
        speed_min_kmh=36.0,
        speed_max_kmh=120.0,
        lateral_accel_max_mps2=2.1,
        sources={"m": "given", "Ccf": "fitted"},
        std={"Ccf": 12.5, "Iz": float("inf")},
        residual_rms=0.0123,
        delay_residual_rms=(0.3, 0.1, 0.0123),
        at_bound=(),
        per_speed=(SpeedFit(36.0, 50000.0, 41000.0, 2400.0, 0.12, 0.01),),
        validation=Validation(
            "random steps", 90.0, {"vy": 0.02, "r": 0.01}, {"vy": 0.003}, {"vy": 0.3, "r": 0.4}
        ),  # fmt: skip
        plant=PlantInfo(
            "car.fmu", "ab" * 32, "car.mapping.toml", "cd" * 32, "cs", {"tau_steer": 0.2}
        ),  # fmt: skip
    )
    return replace(model, **changes)


def test_round_trip_is_exact(tmp_path):
    model = _model()
    path = model.write(tmp_path / "m.toml", header="a header\nof two lines")
    assert path.read_text().startswith("# a header\n# of two lines\n")
    assert load_controller_model(path) == model
    bare = _model(plant=None, at_bound=("Ccf",))
    assert load_controller_model(bare.write(tmp_path / "b.toml")) == bare


def test_the_settings_build_an_mpc_config():
    settings = _model().controller_settings()
    config = MPCConfig.from_dict(settings)
    assert config.actuator_tau == 0.123456789 and config.delay_steps == 2
    assert config.vehicle.Ccf == 50123.25 and config.vehicle.lr == 1.6


def test_the_delay_is_converted_to_the_run_sample_time():
    model = _model()
    assert model.controller_settings(0.025)["delay_steps"] == 4
    assert model.controller_settings(0.1)["delay_steps"] == 1
    with pytest.raises(ScenarioError, match="not a whole number of samples of T = 0.03 s"):
        model.controller_settings(0.03)
    assert _model(delay_steps=0).controller_settings(0.03)["delay_steps"] == 0


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            ("actuator_tau = ", "actuator_taux = "),
            r"\[controller\] has unknown key 'actuator_taux'",
        ),
        (("Ccf = 50123.25", "Cff = 50123.25"), r"unknown key 'Cff'; did you mean 'Ccf'\?"),
        (("delay_steps = 2", "delay_steps = 1.5"), "delay_steps must be an integer, got 1.5"),
        (("Ccr = 41000.0", "Ccr = -41000.0"), "VehicleParams.Ccr must be"),
        (("speed_min_kmh = 36.0\n", ""), r"\[validity\] lacks speed_min_kmh"),
        (('format = "mpc-cosim controller model 1"', 'format = "other"'), "expected 'mpc-cosim"),
        (('test = "random steps"', "test = 3"), "test must be a string, got 3"),
        (("actuator_tau = 0.123456789", "actuator_tau = -0.1"), "must be >= 0"),
    ],
)
def test_bad_files_are_refused_with_one_line(tmp_path, edit, message):
    _assert_refused(_model().write(tmp_path / "m.toml"), edit, message)


def _assert_refused(path, edit: tuple[str, str], message: str) -> None:
    """The model file at ``path`` with ``edit`` (old, new) applied is refused in one line."""
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ScenarioError, match=message) as info:
        load_controller_model(path)
    assert "\n" not in str(info.value)


def test_a_missing_or_malformed_file_is_one_line(tmp_path):
    with pytest.raises(ScenarioError, match="controller model file not found"):
        load_controller_model(tmp_path / "none.toml")
    (tmp_path / "bad.toml").write_text("[controller\n")
    with pytest.raises(ScenarioError, match="malformed TOML"):
        load_controller_model(tmp_path / "bad.toml")


def test_explicit_settings_win_over_the_model():
    model = _model()
    merged = merge_controller_settings({"np": 12, "actuator_tau": 0.0, "vehicle": {"m": 1900.0}},
                                       model)  # fmt: skip
    assert merged["np"] == 12 and merged["actuator_tau"] == 0.0 and merged["delay_steps"] == 2
    assert merged["vehicle"]["m"] == 1900.0 and merged["vehicle"]["Ccf"] == 50123.25
    assert merge_controller_settings({"np": 12}, None) == {"np": 12}  # the paper's: untouched


def test_shipped_models_match_the_shipped_plants():
    """A rebuilt FMU or a changed built-in mapping needs new shipped models: run
    python benchmarks/make_controller_models.py."""
    files = {f.name for f, _ in shipped_models()}
    assert files == {"vehicle.toml", "vehicle_planar.toml"}
    for name in ("vehicle", "vehicle_planar"):
        found = shipped_model_for(ROOT / "fmus" / f"{name}.fmu")
        assert found is not None, f"fmus/{name}.fmu has no shipped model: regenerate them"
        assert found[0] == SHIPPED_DIR / f"{name}.toml"
        assert found[1].plant.mapping == "built-in"
        assert found[1].validation.nrmse["r"] < 0.05  # the model predicts its plant


def test_auto_picks_the_shipped_model_paper_none_and_a_file_itself(tmp_path):
    plant = ROOT / "fmus" / "vehicle.fmu"
    shipped = resolve_controller_model(None, plant)
    assert shipped is not None and shipped.actuator_tau > 0.05  # the 0.1 s steering lag
    assert resolve_controller_model("auto", plant) == shipped
    assert resolve_controller_model(PAPER, plant) is None
    path = _model().write(tmp_path / "m.toml")
    assert resolve_controller_model(str(path), plant) == _model()
    copy = tmp_path / "copy.fmu"
    copy.write_bytes(plant.read_bytes() + b"\0")  # other bytes: no shipped model
    assert resolve_controller_model(None, copy) is None
    other_mapping = tmp_path / "m.mapping.toml"
    other_mapping.write_text(DEFAULT_MAPPING.read_text() + "\n# changed\n")
    assert resolve_controller_model(None, plant, other_mapping) is None


def test_describe_model_says_what_the_run_uses_and_how_to_calibrate(tmp_path):
    plant = ROOT / "fmus" / "vehicle.fmu"
    assert "calibrated to vehicle.fmu (vehicle.toml, shipped)" in describe_model(None, plant)
    assert describe_model(PAPER, plant) == "controller model: the paper's (uncalibrated)"
    copy = tmp_path / "mine.fmu"
    copy.write_bytes(plant.read_bytes() + b"\0")
    assert "cosim identify --plant" in describe_model("auto", copy)
    path = _model().write(tmp_path / "m.toml")
    assert "identified on another plant, car.fmu" in describe_model(str(path), plant)


def test_describe_model_notes_speeds_and_plant_parameters_beyond_the_models_record():
    """The shipped model was identified at 36-120 km/h with the FMU's own parameters: a run
    at 150 km/h or with another mu is told so; within the record nothing is added."""
    plant = ROOT / "fmus" / "vehicle.fmu"
    plain = describe_model(None, plant)
    assert describe_model(None, plant, speeds_kmh=[36, 120], plant_parameters={}) == plain
    noted = describe_model(None, plant, speeds_kmh=[54, 150, 20], plant_parameters={"mu": 0.5})
    assert noted == (
        f"{plain}; note: 20, 150 km/h beyond the speeds it was identified at, 36-120 km/h; "
        "note: plant parameter(s) mu set otherwise than when it was identified (cosim "
        "identify --plant-parameter NAME=VALUE calibrates to them)"
    )
    assert "note" not in describe_model(PAPER, plant, speeds_kmh=[150])


def test_a_steering_range_is_kept_and_sets_the_controller_bound(tmp_path):
    model = _model(delta_max=math.radians(30.0))
    path = model.write(tmp_path / "m.toml")
    again = load_controller_model(path)
    assert again == model and again.controller_settings()["delta_max"] == math.radians(30.0)
    assert MPCConfig.from_dict(again.controller_settings()).delta_max == math.radians(30.0)
    assert "delta_max" not in _model().controller_settings()  # none: the controller's own
    path.write_text(path.read_text().replace("delta_max = 0.5235987755982988", "delta_max = 2.0"))
    with pytest.raises(ScenarioError, match=r"delta_max must be in \(0, pi/2\) rad, got 2.0"):
        load_controller_model(path)


def _limited() -> IdentifiedModel:
    base = _model()
    return _model(
        vehicle=replace(base.vehicle, mu=0.875, tyre_shape=1.85),
        limit=LimitRecord("ramp steer", 72.0, 8.59, 0.009),
    )


def test_the_tyres_limit_round_trips_and_sets_the_controller(tmp_path):
    model = _limited()
    again = load_controller_model(model.write(tmp_path / "m.toml"))
    assert again == model and again.limit.peak_lateral_accel_mps2 == 8.59
    vehicle = MPCConfig.from_dict(again.controller_settings()).vehicle
    assert (vehicle.mu, vehicle.tyre_shape) == (0.875, 1.85)
    linear = _model()  # no limit identified: linear tyres, written as mu = inf
    assert "mu = inf" in linear.to_toml()
    assert math.isinf(load_controller_model(linear.write(tmp_path / "l.toml")).vehicle.mu)


def test_a_file_without_the_tyres_limit_is_read_as_linear_tyres(tmp_path):
    """Model files written before the limit was identified (no mu, tyre_shape, [limit])."""
    path = _model().write(tmp_path / "m.toml")
    text = path.read_text().replace("mu = inf\n", "").replace("tyre_shape = 1.3\n", "")
    path.write_text(text)
    assert "mu" not in text.split("[plant]")[0]
    model = load_controller_model(path)
    assert math.isinf(model.vehicle.mu) and model.limit is None
    assert math.isinf(MPCConfig.from_dict(model.controller_settings()).vehicle.mu)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("mu = 0.875", "mu = -0.5"), r"VehicleParams.mu must be a number > 0 \(inf allowed\)"),
        (("mu = 0.875", "mus = 0.875"), r"unknown key 'mus'; did you mean 'mu'\?"),
        (("tyre_shape = 1.85", "tyre_shape = 2.5"), r"tyre_shape must be a number in \(1, 2\)"),
        (("peak_lateral_accel_mps2 = 8.59", "peak_lateral_accel_mps2 = \"8\""),
         r"\[limit\] peak_lateral_accel_mps2 must be a finite number"),
        (("residual_rms = 0.009\n", ""), r"\[limit\] lacks residual_rms"),
    ],
)  # fmt: skip
def test_bad_limit_values_are_refused_with_one_line(tmp_path, edit, message):
    _assert_refused(_limited().write(tmp_path / "m.toml"), edit, message)


def test_a_discretisation_is_kept_and_sets_the_controller(tmp_path):
    model = _limited()
    model = replace(model, discretization="zoh")
    again = load_controller_model(model.write(tmp_path / "m.toml"))
    assert (
        again == model and MPCConfig.from_dict(again.controller_settings()).discretization == "zoh"
    )
    assert "discretization" not in _model().controller_settings()  # none: the controller's own
    path = tmp_path / "m.toml"
    path.write_text(path.read_text().replace('discretization = "zoh"', 'discretization = "rk4"'))
    with pytest.raises(ScenarioError, match=r"discretization must be one of euler, zoh, got 'rk4'"):
        load_controller_model(path)
