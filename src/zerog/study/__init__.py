"""Studies: many scenarios from one file, run on Dask, kept as Parquet, analysed into requirements.

- :mod:`zerog.study.spec`: study files (TOML) → :class:`Study`;
- :mod:`zerog.study.keys`: scenario keys (``rig.suspension[2].unloading_error``) set on the base's TOML;
- :mod:`zerog.study.sampling`: grid, random, Latin hypercube, Sobol, Saltelli;
- :mod:`zerog.study.objectives`: the fixed list of objectives and requirements;
- :mod:`zerog.study.engine`: one task, a chunk of scenarios → rows;
- :mod:`zerog.study.batched`: the fixed-step batched arm + rig integrator;
- :mod:`zerog.study.execute`: Dask (LocalCluster or a scheduler address), chunk files, resume;
- :mod:`zerog.study.results`: the study folder;
- :mod:`zerog.study.analysis`, :mod:`zerog.study.figures`: summary.json and figures.

>>> from zerog.study import load_study
>>> st = load_study("paper-rig-requirements")
>>> st.plan, len(st.parameters)
('grid', 2)
"""

from .._lazy import lazy_names
from ..errors import StudyError, ZerogError

#: Where each name lives; imported on first use (PEP 562), so ``zerog study --help`` and ``zerog studies`` load
#: neither Dask nor the engines.
_LAZY = {"run": ".execute", "StudyStopped": ".execute", "OBJECTIVES": ".objectives", "Requirement": ".objectives",
         **{n: ".spec" for n in ("Distribution", "Parameter", "Study", "builtin_studies", "load_study",
                                 "loads_study")}}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = ["run", "StudyStopped", "Study", "Parameter", "Distribution", "load_study", "loads_study",
           "builtin_studies", "OBJECTIVES", "Requirement", "check"]


def check(study, *, first_only: bool = False) -> "tuple[Study, int]":
    """Load and validate a study and every one of its scenarios; (study, number of scenarios).

    ``first_only``: validate the first scenario only (what ``zerog study`` does before it runs: the
    workers build every scenario anyway, and one that is invalid becomes a row with its message).

    Raises :class:`zerog.errors.StudyError` naming the first invalid sample.
    """
    # lazy: not loaded by zerog --help, listings, check, run paper
    from .engine import scenario_of
    from .sampling import sample_values
    from .spec import Study, load_study

    st = study if isinstance(study, Study) else load_study(study)
    vals = sample_values(st)
    for i, v in enumerate(vals[:1] if first_only else vals):
        try:
            scenario_of(st, v)
        except ZerogError as e:
            what = ", ".join(f"{p.name} = {x:g}" for p, x in zip(st.parameters, v))
            raise StudyError(f"{st.file}: scenario {i} ({what}) is invalid: {e}", file=st.file) from None
    return st, len(vals)
