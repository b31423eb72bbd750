"""``medvs sweep``: studies over parameter grids, random draws, controllers and seeds (docs/sweeps.md).

:mod:`.study` reads and expands a study; :mod:`.run` runs it on an executor of
:mod:`.executor` (the local process pool, or a Dask cluster) and writes its Parquet tables, resumably.

The package is ``medvs.study``, not ``medvs.sweep``: that name is the API's function
(:func:`medvs.api.sweep`), which a submodule of the same name would shadow once imported.
"""
from .study import Study, expand, load_study
from .run import run_study

__all__ = ["Study", "expand", "load_study", "run_study"]
