"""compare: steady states, phi_min and Gamma_min, rescaled overlays and the report.

Works from the tables of DESIGN section 7 (``taps.csv``, ``phi.csv``,
``sweep.csv``), so it needs none of the other packages' internals. The entry
point for a whole report is `build_report`; the pieces it is made of are
public too:

- `load_simulation`, `load_experiment`: read the folders; `load_run`: one
  ``phi.csv`` or ``taps.csv`` as a DataFrame with the contract's columns;
- `steady_state`, `combine_runs`, `mser_truncation`, `integrated_autocorr_time`,
  `block_sem`: statistics of tap series;
- `simulation_series`, `experiment_series`, `build_states`, `history_segments`:
  tap tables -> steady states per (nu, Gamma);
- `fit_minimum`, `curve_minima`, `zero_crossing`, `count_minima`: turning points;
- `rescale`, `rescaled_curves`, `collapse_metric`: the rescaled overlay;
- `evaluate_claims`: the paper's claims with verdicts.
"""

from ._claims import (NOT_ENOUGH, NOT_SUPPORTED, SUPPORTED, Claim, curve_minima,
                      evaluate_claims, rescaled_curves)
from ._collapse import Collapse, Curve, collapse_metric, rescale
from ._figures import FigureFile
from ._io import (EXP_COLUMNS, SIM_COLUMNS, ExperimentData, SimulationData, load_experiment,
                  load_run, load_simulation)
from ._minimum import MinimumFit, ZeroCrossing, count_minima, fit_minimum, zero_crossing
from ._report import Report, build_report
from ._states import (EXP_QUANTITIES, SIM_QUANTITIES, Series, States, build_states,
                      experiment_series, history_segments, simulation_series)
from ._steady import (RunEnsemble, SteadyState, block_sem, combine_runs,
                      integrated_autocorr_time, mser_truncation, steady_state)

__all__ = [
    "build_report", "Report", "FigureFile",
    "load_simulation", "load_experiment", "load_run", "SimulationData", "ExperimentData",
    "SIM_COLUMNS", "EXP_COLUMNS",
    "steady_state", "combine_runs", "mser_truncation", "integrated_autocorr_time", "block_sem",
    "SteadyState", "RunEnsemble",
    "simulation_series", "experiment_series", "build_states", "history_segments",
    "Series", "States", "SIM_QUANTITIES", "EXP_QUANTITIES",
    "fit_minimum", "curve_minima", "zero_crossing", "count_minima", "MinimumFit",
    "ZeroCrossing",
    "rescale", "rescaled_curves", "collapse_metric", "Curve", "Collapse",
    "evaluate_claims", "Claim", "SUPPORTED", "NOT_SUPPORTED", "NOT_ENOUGH",
]
