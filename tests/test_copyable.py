"""Shipped scenarios are starting points a user copies: each one must work alone in a folder of its own."""
import shutil
from pathlib import Path

import pytest

from medvs.cli import main

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.stem)
def test_a_shipped_scenario_copied_alone_into_an_empty_folder_validates(scenario, tmp_path, capsys):
    # Alone: a shipped phantom must be named by name, not by a path into the repository.
    copy = tmp_path / scenario.name
    shutil.copy(scenario, copy)
    code = main(["validate", str(copy)])  # validate builds the world: phantom, meshes, devices
    assert code == 0, capsys.readouterr().err
    assert f"valid scenario '{copy.stem}'" in capsys.readouterr().out
