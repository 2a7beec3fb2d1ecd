"""Studies: declarative sweeps and basins over grids of cells, run on Dask into a resumable Zarr store."""

from bundleimpact.studies.run import RunReport, run_study, study
from bundleimpact.studies.spec import KINDS, Axis, Study, StudyError, load_spec
from bundleimpact.studies.store import Store, open_result

__all__ = ["KINDS", "Axis", "RunReport", "Store", "Study", "StudyError", "load_spec", "open_result", "run_study",
           "study"]
