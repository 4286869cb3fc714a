"""Paper and toolkit experiments. Each module has a ``Config`` and ``run(cfg, *, key)``.

``REGISTRY`` maps an experiment's name to its module; ``binjax reproduce`` runs them all.
"""

from . import calibration as calibration
from . import handeye as handeye
from ._report import ExperimentResult as ExperimentResult
from ._report import write_report as write_report

REGISTRY = {"calibration": calibration, "handeye": handeye}

__all__ = ["REGISTRY", "ExperimentResult", "calibration", "handeye", "write_report"]
