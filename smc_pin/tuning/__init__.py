"""Gain tuning over a campaign: Optuna on Dask, judged on episodes it never saw.

`tune(spec, trials, out)` searches factors of the `auto` gains of `JointSMC` (or `CartesianSMC`)
over the episodes of a campaign spec, writes `best_gains.toml` (`JointSMC.from_gains`), the
study and a train / held-out report. `smc-pin tune SPEC.toml --trials N --out DIR`.
"""

from smc_pin.tuning.evaluate import (
    TRIAL_COLUMNS,
    TrialController,
    posture_gain,
    run_trial_batch,
    run_trial_episode,
    trial_gains,
)
from smc_pin.tuning.spec import (
    CARTESIAN_PARAMETERS,
    DRIVE_PARAMETERS,
    JOINT_PARAMETERS,
    OBJECTIVES,
    OBSERVER_PARAMETER,
    TUNING_KEYS,
    TuningSpec,
)
from smc_pin.tuning.study import (
    HeldOutChoice,
    TrialSummary,
    TuningResult,
    choose_on_held_out,
    summarize_rows,
    tune,
)

__all__ = [
    "CARTESIAN_PARAMETERS",
    "DRIVE_PARAMETERS",
    "JOINT_PARAMETERS",
    "OBJECTIVES",
    "OBSERVER_PARAMETER",
    "TRIAL_COLUMNS",
    "TUNING_KEYS",
    "HeldOutChoice",
    "TrialController",
    "TrialSummary",
    "TuningResult",
    "TuningSpec",
    "choose_on_held_out",
    "posture_gain",
    "run_trial_batch",
    "run_trial_episode",
    "summarize_rows",
    "trial_gains",
    "tune",
]
