"""The index of YAML names → modules is the registry: a scenario imports only what it names."""
import subprocess
import sys
from pathlib import Path

import pytest

from medvs import registry
from medvs.errors import ConfigError
from medvs.scenario.load import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_the_index_names_every_registered_component_with_its_module_and_nothing_else():
    registry.load_all()
    for seam, package in registry.SEAMS.items():
        registered = {name: e.cls.__module__ for name, e in registry._REGISTRY[seam].items()}
        indexed = {name: f"{package}.{module}" for name, module in registry.INDEX[seam].items()}
        assert indexed == registered, seam


def test_validating_the_quickstart_imports_only_the_components_it_names():
    code = ("import sys; from medvs.scenario.load import load_scenario; from medvs.sim.build import build; "
            "scn = load_scenario('scenarios/quickstart.yaml'); build(scn); "
            "print(' '.join(m for m in sys.modules if m.startswith('medvs.')))")
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                cwd=ROOT).stdout.split())
    components = {f"{registry.SEAMS[seam]}.{module}" for seam, index in registry.INDEX.items()
                  for module in index.values()}
    assert loaded & components == {"medvs.modality.camera.endoscope", "medvs.feature.camera.point",
                                   "medvs.controller.proportional", "medvs.robot.ideal"}


def test_an_unknown_type_is_answered_with_every_name_of_its_seam_not_only_the_named_ones():
    with pytest.raises(ConfigError) as err:
        load_scenario(ROOT / "scenarios" / "quickstart.yaml", ["features.0.type=us_aera"])
    assert err.value.path == "features.0.type" and err.value.found == "us_aera"
    assert all(repr(name) in err.value.expected for name in registry.names("feature"))
    assert "did you mean 'us_area'?" in str(err.value)
