"""Monte Carlo studies: seeded random threat fields × methods → one tidy table → report.

``spec`` (study files), ``generate`` (random scenarios), ``runner`` (local processes or
Dask), ``storage`` (manifest and Parquet parts), ``report`` (statistics, figures,
markdown). Needs the extra ``[study]`` (pandas, pyarrow, tqdm); the Dask backends need
``[dask]``.
"""

from .generate import GenerationError, generate_scenario, scenario_digest, trial_rng
from .runner import run_batch, run_study, run_trial
from .spec import (
    GeneratorSpec,
    MethodSpec,
    StudySpec,
    load_study,
    loads_study,
    study_from_dict,
)
from .storage import COLUMNS, STATUSES, read_results

__all__ = [
    "StudySpec", "GeneratorSpec", "MethodSpec", "load_study", "loads_study", "study_from_dict",
    "generate_scenario", "scenario_digest", "trial_rng", "GenerationError",
    "run_study", "run_trial", "run_batch", "read_results", "COLUMNS", "STATUSES",
]
