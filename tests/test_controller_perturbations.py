"""Perturbation sets (cosim/perturbations.py) and the robustness command (cosim/robustness.py)
on the vehicle FMU."""

import pandas as pd
import pytest

from cosim.cli import main
from cosim.closedloop import build_scenario
from cosim.common.errors import ScenarioError
from cosim.robustness.perturbations import EXAMPLE_FILE, load_perturbations, perturbations_from_dict
from cosim.robustness.study import run_robustness


def test_shipped_example_is_the_textbook_set():
    pset = load_perturbations()
    assert pset.source == str(EXAMPLE_FILE)
    values = {p.name: p.values for p in pset.perturbations}
    assert values["mu 0.5"]["mu"] == 0.5 and values["mass +20 %"]["mass_scale"] == 1.2
    assert values["tau_steer 0.2 s"]["tau_steer"] == 0.2
    assert values["cornering stiffness x0.8"]["cornering_scale"] == 0.8
    assert pset.parameters["cornering_stiffness"] == ("C_alpha_f", "C_alpha_r")


def test_values_and_scales_apply_to_the_named_plant_parameters():
    pset = perturbations_from_dict(
        {
            "parameters": {"cornering_stiffness": ["Cf", "Cr"], "mass": "M"},
            "perturbation": [{"name": "x", "mu": 0.6, "cornering_scale": 0.5,
                              "mass_scale": 1.1, "speed": 54}],
        }
    )  # fmt: skip
    base = build_scenario(speed_kmh=36.0, plant_parameters={"M": 1000.0})
    [(p, scenario)] = pset.scenarios(base, {"mu": 1.0, "Cf": 80.0, "Cr": 60.0, "M": 1500.0})
    assert scenario.speed_kmh == 54.0
    # the scenario's own value is the nominal one, before the FMU's start value
    assert scenario.plant_parameters == pytest.approx(
        {"mu": 0.6, "Cf": 40.0, "Cr": 30.0, "M": 1100.0}
    )


def test_speed_scale_is_a_factor_on_each_scenarios_speed():
    pset = perturbations_from_dict({"perturbation": [{"name": "fast", "speed_scale": 1.25}]})
    for kmh in (36.0, 54.0):
        [(_, scenario)] = pset.scenarios(build_scenario(speed_kmh=kmh), {})
        assert scenario.speed_kmh == pytest.approx(1.25 * kmh)
        assert scenario.speed_mps == pytest.approx(1.25 * kmh / 3.6)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "1.1"])
def test_bad_speed_scale_is_refused(bad):
    with pytest.raises(ScenarioError, match=r"speed_scale must be a finite number > 0, got"):
        perturbations_from_dict({"perturbation": [{"name": "a", "speed_scale": bad}]})


def test_speed_and_speed_scale_exclude_each_other():
    with pytest.raises(ScenarioError, match=r"speed = 54 and speed_scale = 1.1 exclude each"):
        perturbations_from_dict({"perturbation": [{"name": "a", "speed": 54, "speed_scale": 1.1}]})


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"perturbation": [{"name": "a", "friction": 0.5}]},
         "perturbation 1 ('a'): unknown key(s) friction; expected some of name, mu, tau_steer"),
        ({"perturbation": [{"mu": 0.0}]}, "mu must be a finite number > 0, got 0.0"),
        ({"perturbation": [{"tau_steer": -0.1}]}, "tau_steer must be a finite number >= 0"),
        ({"perturbation": [{"mass_scale": "big"}]}, "mass_scale must be a finite number > 0"),
        ({"perturbation": [{"speed": float("inf")}]}, "speed must be a finite number > 0"),
        ({"perturbation": []}, "no [[perturbation]] tables; expected at least one"),
        ({"perturbations": [{}]}, "unknown key(s) perturbations"),
        ({"perturbation": [{"name": "a"}, {"name": "a"}]}, "duplicate perturbation name(s) a"),
        ({"parameters": {"inertia": ["Iz"]}, "perturbation": [{}]},
         "[parameters] has unknown key(s) inertia"),
        ({"parameters": {"mu": []}, "perturbation": [{}]},
         "[parameters] mu must be a plant parameter name or a list of them"),
    ],
)  # fmt: skip
def test_bad_perturbation_sets_give_one_line_errors(data, message):
    with pytest.raises(ScenarioError) as exc:
        perturbations_from_dict(data, "set.toml")
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_parameter_the_plant_lacks_is_named_before_any_run(tmp_path):
    pset = perturbations_from_dict({"perturbation": [{"name": "lag", "tau_steer": 0.1}]})
    base = build_scenario()
    with pytest.raises(ScenarioError, match="perturbation 'lag' sets tau_steer, but vehicle.fmu"
                       " has no parameter 'tau_steer'"):  # fmt: skip
        pset.scenarios(base, {"mu": 1.0})


def test_robustness_runs_table_and_plot(tmp_path, capsys):
    """Two perturbations on the FMU: friction changes the error, a hopeless lateral limit
    marks a run failed, and the files name both."""
    path = tmp_path / "p.toml"
    path.write_text(
        '[[perturbation]]\nname = "nominal"\ntau_steer = 0.0\n'
        '[[perturbation]]\nname = "ice"\nmu = 0.2\ntau_steer = 0.0\n'
    )
    out = tmp_path / "out"
    code = main(["robustness", "--perturbations", str(path), "--maneuver", "dlc",
                 "--speed", "54", "--duration", "4.5", "--out", str(out)])  # fmt: skip
    assert code == 0
    table = pd.read_csv(out / "robustness.csv")
    assert list(table.perturbation) == ["nominal", "ice"]
    nominal, ice = table.iloc[0], table.iloc[1]
    assert nominal.completed and nominal.max_abs_lateral_error_m < 0.15
    assert ice.max_abs_lateral_error_m > 2 * nominal.max_abs_lateral_error_m
    assert ice.plant_parameters == "mu=0.2, tau_steer=0"
    md = (out / "robustness.md").read_text()
    assert "| ice | dlc | 54 | mu=0.2, tau_steer=0 |" in md
    assert (out / "robustness.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "2 runs" in printed
    assert printed.startswith("controller model: calibrated to vehicle.fmu (vehicle.toml, shipped)")


def test_robustness_marks_failed_runs(tmp_path):
    pset = perturbations_from_dict({"perturbation": [{"name": "ice", "mu": 0.1}]})
    base = build_scenario(maneuver="dlc", speed_kmh=54.0, max_lateral_error=0.5)
    table = run_robustness(base, pset, tmp_path)
    assert not table.completed.iloc[0] and "diverged" in table.reason.iloc[0]
    assert "**FAILED**: diverged" in (tmp_path / "robustness.md").read_text()
