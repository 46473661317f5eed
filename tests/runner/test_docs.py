"""What users copy from the README and the built-in experiments stays true to the code."""

import dataclasses
import re
import tomllib
from pathlib import Path

from runner.experiment.schema import parse_experiment
from runner.truck.sensor_config import SensorConfig

README = Path(__file__).resolve().parents[2] / "README.md"


def _readme_experiment() -> dict:
    text = README.read_text()
    section = text[text.index("## The experiment file"):]
    block = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    return tomllib.loads(block)


def test_the_readme_experiment_example_is_a_valid_experiment():
    experiment = parse_experiment(_readme_experiment(), "README.md", Path.cwd())
    assert experiment.name == "my_study"
    assert [(v.name, v.kind, v.mass_source) for v in experiment.estimators] == [
        ("mffrls", "mffrls", "mffrls"), ("imm_fast", "imm_ckf", "mffrls")]


def test_the_readme_lists_every_sensor_level_with_its_default():
    documented = dict(_readme_experiment()["sensors"])
    assert documented.pop("preset") == "standard"
    defaults = {f.name: f.default for f in dataclasses.fields(SensorConfig)}
    assert documented == defaults


def test_the_readme_cli_table_names_every_command():
    from runner.cli.main import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    text = README.read_text()
    for command in commands:
        assert f"`massgrade {command}" in text, command
