"""A study: a base scenario, swept parameters, controllers and seeds, expanded into runs.

Every run is one (point, controller, seed). A point gives a value to every swept
parameter: the grid and values axes are crossed, and the random parameters,
drawn from the study's ``seed``, form one more axis of ``n`` joint draws.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator, model_validator

from ..errors import ConfigError

__all__ = ["Study", "Run", "load_study", "expand"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Grid(_Strict):
    grid: list[Any] = Field(min_length=1)


class Values(_Strict):
    values: list[Any] = Field(min_length=1)


class _Draw(_Strict):
    n: int = Field(ge=1, le=1_000_000)


def _ordered(v):
    if not v[0] < v[1]:
        raise ValueError("bounds [lo, hi] with lo < hi")
    return v


class Uniform(_Draw):
    uniform: tuple[float, float]

    @field_validator("uniform")
    @classmethod
    def _bounds(cls, v):
        return _ordered(v)

    def draw(self, rng):
        return rng.uniform(*self.uniform, self.n)


class Normal(_Draw):
    normal: tuple[float, float]

    @field_validator("normal")
    @classmethod
    def _sigma(cls, v):
        if not v[1] > 0:
            raise ValueError("[mu, sigma] with sigma > 0")
        return v

    def draw(self, rng):
        return rng.normal(*self.normal, self.n)


class LogUniform(_Draw):
    loguniform: tuple[float, float]

    @field_validator("loguniform")
    @classmethod
    def _positive(cls, v):
        if not v[0] > 0:
            raise ValueError("bounds [lo, hi] with 0 < lo")
        return _ordered(v)

    def draw(self, rng):
        import numpy as np

        return np.exp(rng.uniform(np.log(self.loguniform[0]), np.log(self.loguniform[1]), self.n))


_KINDS = {"grid": Grid, "values": Values, "uniform": Uniform, "normal": Normal, "loguniform": LogUniform}


def _kind(v):
    if isinstance(v, BaseModel):  # when dumped
        return next(k for k, m in _KINDS.items() if isinstance(v, m))
    keys = [k for k in _KINDS if k in v] if isinstance(v, dict) else []
    return keys[0] if len(keys) == 1 else None


#: a parameter's axis, told apart by its key (so an error names that kind's field, not all five)
Axis = Annotated[Union[tuple(Annotated[m, Tag(k)] for k, m in _KINDS.items())],
                 Discriminator(_kind, custom_error_type="axis", custom_error_message=(
                     "one of {grid: [...]}, {values: [...]}, {uniform|normal|loguniform: [a, b], n: N}"))]


class Study(_Strict):
    """The study file's fields (see docs/sweeps.md)."""

    scenario: str = Field(description="the base scenario, relative to the study file")
    parameters: dict[str, Axis] = Field(default_factory=dict, description="--set path → grid, values or a draw")
    controllers: list[str] = Field(default_factory=list, description="controller names (default: the scenario's)")
    seeds: Union[int, list[int]] = Field(1, description="seeds per point: N (scenario seed, +1, …) or a list")
    seed: int = Field(0, description="the seed of the random parameters' draws")
    name: str = Field("", description="the study's name (default: the file's stem)")
    metric: str = Field("", description="the metric the plots show (default: tracking_rms_error_mm for a "
                                        "moving target or stop_error 0, else final_feature_error)")

    @field_validator("metric")
    @classmethod
    def _metric(cls, v):
        from .plots import METRICS

        if v and v not in METRICS:
            import difflib

            near = difflib.get_close_matches(v, METRICS, 3, 0.5)  # the closest few, not all of them: a cut list
            raise ValueError(f"one of the {len(METRICS)} scalar metrics of metrics.json (docs/results.md)"
                             + (f"; did you mean {' or '.join(map(repr, near))}?" if near else ""))
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, int) and v < 1 or isinstance(v, list) and (not v or len(set(v)) != len(v)):
            raise ValueError("a whole number ≥ 1 or a non-empty list of distinct seeds")
        return v

    @model_validator(mode="after")
    def _one_draw_size(self):
        sizes = {k: a.n for k, a in self.parameters.items() if isinstance(a, _Draw)}
        if len(set(sizes.values())) > 1:
            raise ValueError(f"the random parameters are drawn jointly and need the same n; found {sizes}")
        return self


class Run(BaseModel):
    """One run of a study: its index, stable id, point (``--set`` path → value), controller and seed."""

    index: int
    run_id: str
    point: dict[str, Any]
    point_index: int
    controller: str
    seed: int


def load_study(source, file=None):
    """The study, its file name, base folder and base scenario, every parameter path and value checked.

    Parameters
    ----------
    source : str, Path or dict
        A study YAML file, or its mapping (its ``scenario`` then resolves from the working folder).

    Returns
    -------
    study : Study
    file : str
    base : medvs.Scenario
        The base scenario, loaded.

    Raises
    ------
    ConfigError
        Naming the study file and the field (``parameters.<path>``, ``controllers``...): a bad
        parameter path or value is found by validating the base scenario with that override.

    Examples
    --------
    >>> study, file, base = load_study({"scenario": "scenarios/quickstart.yaml", "seeds": 2,
    ...                                 "parameters": {"controller.lambda": {"grid": [0.5, 1.0]}}})
    >>> len(expand(study, base)), base.name
    (4, 'quickstart')
    >>> load_study({"scenario": "scenarios/quickstart.yaml",
    ...             "parameters": {"controller.lamda": {"grid": [0.5]}}})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    medvs.errors.ConfigError: <dict>: parameters.controller.lamda: ...
    """
    from ..api import load
    from ..comparison import controller_variants
    from ..scenario.load import read_yaml
    from ..scenario.validate import raise_first_error

    if isinstance(source, dict):
        raw, file, folder = source, file or "<dict>", Path.cwd()
    else:
        raw, file, folder = read_yaml(Path(source)), file or str(source), Path(source).parent
    try:
        study = Study.model_validate(raw)
    except ValidationError as exc:
        try:
            raise_first_error(exc, file, Study)
        except ConfigError as ce:  # the same words, but keep the parameter's key (dots and all) and drop the tag
            loc = exc.errors()[0]["loc"]
            loc = loc[:2] + loc[3:] if loc[0] == "parameters" and len(loc) > 2 and loc[2] in _KINDS else loc
            raise ConfigError(file, ".".join(map(str, loc)), ce.expected, ce.found, ce.hint) from None
    if not study.name:
        study = study.model_copy(update={"name": Path(file).stem if not isinstance(source, dict) else "study"})
    path = folder / study.scenario
    if not path.is_file():
        raise ConfigError(file, "scenario", "a scenario file (relative to the study file)", str(path))
    base = load(path)
    try:
        laws = [{"controller": p.model_dump(by_alias=True)} for _, p in
                controller_variants(base.model, study.controllers, file)] or [{}]
    except ConfigError as exc:
        raise ConfigError(file, "controllers", exc.expected, exc.found, exc.hint) from None
    if "seed" in study.parameters:
        raise ConfigError(file, "parameters.seed", "no 'seed' parameter: the study's 'seeds' sets each run's seed")
    for key, values in _axes(study).items():
        for v in values if isinstance(study.parameters[key], (Grid, Values)) else {min(values), max(values)}:
            for law in laws:  # as the runs apply it: the law, then the point
                try:
                    base.with_set({**law, key: v})
                except ConfigError as exc:
                    raise ConfigError(file, f"parameters.{key}", f"{exc.expected} at {exc.path}", v, "; ".join(
                        filter(None, [exc.hint, f"checked as --set {key}=… on {base.file}"]))) from None
    return study, file, base


def _axes(study: Study) -> dict:
    """Each parameter's values: its grid or list, or its ``n`` draws (from the study's seed, in the file's order)."""
    import numpy as np

    rng = np.random.default_rng(study.seed)
    return {k: [float(x) for x in a.draw(rng)] if isinstance(a, _Draw) else (a.grid if isinstance(a, Grid) else a.values)
            for k, a in study.parameters.items()}


def _points(study: Study) -> list[dict]:
    import itertools

    axes = _axes(study)
    grids = {k: v for k, v in axes.items() if isinstance(study.parameters[k], (Grid, Values))}
    drawn = {k: v for k, v in axes.items() if k not in grids}
    joint = [dict(zip(drawn, vals)) for vals in zip(*drawn.values())] or [{}]  # the draws go together
    return [{**dict(zip(grids, combo)), **d} for combo in itertools.product(*grids.values()) for d in joint]


def run_id(point: dict, controller: str, seed: int) -> str:
    """A run's id: a hash of what it runs, so it survives reordering and resumes.

    Examples
    --------
    >>> run_id({"controller.lambda": 0.5}, "p", 3) == run_id({"controller.lambda": 0.5}, "p", 3)
    True
    """
    text = json.dumps([point, controller, seed], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def expand(study: Study, base) -> list[Run]:
    """The study's runs: points × controllers × seeds, in that nesting (the last varies fastest).

    ``controllers`` empty → the scenario's own controller, named by its type; ``seeds: N`` →
    the scenario's seed, seed + 1, …, seed + N − 1.
    """
    controllers = study.controllers or [base.model.controller.type]
    seeds = study.seeds if isinstance(study.seeds, list) else [base.model.seed + i for i in range(study.seeds)]
    runs = []
    for p, point in enumerate(_points(study)):
        for c in controllers:
            for s in seeds:
                runs.append(Run(index=len(runs), run_id=run_id(point, c, s), point=point, point_index=p,
                                controller=c, seed=s))
    return runs


def study_hash(study: Study, base) -> str:
    """sha256 of the study and its resolved base scenario: what ``--resume`` must find unchanged.

    The ``metric`` is left out: it changes the plots, not the runs.
    """
    text = json.dumps([study.model_dump(mode="json", exclude={"metric"}),
                       base.model.model_dump(mode="json", by_alias=True)],
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()
