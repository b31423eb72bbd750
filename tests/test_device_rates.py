"""rate_hz is declared once, on DeviceParams: every device keeps its own default, in the schema too."""
import pytest

from medvs import registry
from medvs.scenario.model import scenario_model

#: The defaults each device had when it declared its own rate_hz field.
OLD_DEFAULTS = {"endoscope": 30.0, "force_sensor": 100.0, "needle_tracker": 100.0, "slice": 5.0, "us2d": 30.0,
                "us3d": 10.0, "oct": 30.0, "confocal": 30.0}


def test_every_device_is_listed():
    assert {e.name for e in registry.entries("modality")} == set(OLD_DEFAULTS)


@pytest.mark.parametrize("name, rate", OLD_DEFAULTS.items())
def test_each_device_keeps_its_default_rate(name, rate):
    params = registry.get("modality", name).params
    assert params().rate_hz == rate
    assert params(rate_hz=rate / 2).rate_hz == rate / 2
    schema = scenario_model().model_json_schema(by_alias=True)["$defs"][params.__name__]
    assert schema["properties"]["rate_hz"]["default"] == rate


@pytest.mark.parametrize("bad", [0.0, -1.0, 10_001.0])
def test_the_rate_bound_holds_for_every_device(bad):
    for e in registry.entries("modality"):
        with pytest.raises(ValueError, match="rate_hz"):
            e.params(rate_hz=bad)
