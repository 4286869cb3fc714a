"""Paper and toolkit experiments. Each module has a ``Config`` and ``run(cfg, *, key)``.

``REGISTRY`` maps an experiment's name to its module; ``binjax reproduce`` runs them all.
"""

from . import calibration as calibration
from . import dualarm as dualarm
from . import faibish as faibish
from . import handeye as handeye
from . import hema_cobra as hema_cobra
from . import hema_scara as hema_scara
from . import joint as joint
from . import soft_segment as soft_segment
from ._report import ExperimentResult as ExperimentResult
from ._report import check_report_dir as check_report_dir
from ._report import code_digest as code_digest
from ._report import fingerprint as fingerprint
from ._report import git_commit as git_commit
from ._report import resumable as resumable
from ._report import write_experiment as write_experiment
from ._report import write_index as write_index
from ._report import write_report as write_report

REGISTRY = {
    "calibration": calibration,
    "handeye": handeye,
    "dualarm": dualarm,
    "hema-cobra": hema_cobra,
    "hema-scara": hema_scara,
    "joint": joint,
    "soft-segment": soft_segment,
    "faibish": faibish,
}

__all__ = [
    "REGISTRY",
    "ExperimentResult",
    "check_report_dir",
    "code_digest",
    "fingerprint",
    "git_commit",
    "resumable",
    "write_experiment",
    "write_index",
    "calibration",
    "dualarm",
    "faibish",
    "handeye",
    "hema_cobra",
    "hema_scara",
    "joint",
    "soft_segment",
    "write_report",
]
