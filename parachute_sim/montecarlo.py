"""Monte Carlo drops, the public API: ``parachute_sim.montecarlo.run(spec, cases, seed, client=None)``.

A thin module over :mod:`parachute_sim.analysis.montecarlo` (the SPEC, the sampling, the chunks, the
outputs and the summary): :func:`run` returns a pandas DataFrame, one row per case; with a Dask
``Client`` the chunks run on that cluster.
"""

from parachute_sim.analysis.montecarlo import (
    OUTPUT_COLUMNS,
    STATUSES,
    Spec,
    SpecError,
    load_spec,
    parse_spec,
    run,
    run_cases,
    summary,
    write_outputs,
)

__all__ = ["OUTPUT_COLUMNS", "STATUSES", "Spec", "SpecError", "load_spec", "parse_spec", "run",
           "run_cases", "summary", "write_outputs"]
