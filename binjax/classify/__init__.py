"""Paper 003's classification and decision (Faibish et al., "Eye-hand system for automated
paper recycling"): paper vs non-paper, classes A..E, from shape + texture features.

- Classifiers the paper compares: Fisher's linear discriminant (``fit_lda``, as sklearn's
  ``LinearDiscriminantAnalysis(solver="eigen")``; the paper's best), nearest neighbour
  (``fit_knn``), Hart's condensed nearest neighbour (``fit_condensed_nn``) and the
  perceptron (``fit_perceptron``, as sklearn's ``Perceptron(shuffle=False)``); and the
  non-linear boundary of its Fig. 8 (``fit_mlp_classifier``, a head on ``binjax.depth``'s
  bipolar MLP).
- The decision: a cost (``decision_cost``, 1 on the class border) below 1.2 sends the object
  to the ultrasonic test (behaviour ``ALPHA``); ``decide`` gives each object its behaviour.
- The ultrasonic delay's maximum-slew-rate filter (``msr_filter``, 10 samples at 2 Hz), the
  fusion of vision and ultrasound into PAPER / NON_PAPER / REJECT (``fuse``) and the vacuum
  gripper's cells (``choose_cells``).

Fitted models are immutable pytrees; fits check their input on the host, then run jitted;
predictions are pure JAX (jit / vmap). Float64. ``docs/classify.md`` has the readings.
"""

from .. import _jax  # noqa: F401
from ._common import UNKNOWN as UNKNOWN
from ._decide import ALPHA as ALPHA
from ._decide import BETA as BETA
from ._decide import COST_THRESHOLD as COST_THRESHOLD
from ._decide import GAMMA as GAMMA
from ._decide import NO_ACTION as NO_ACTION
from ._decide import Decision as Decision
from ._decide import decide as decide
from ._decide import decision_cost as decision_cost
from ._fusion import CELL_MM as CELL_MM
from ._fusion import NON_PAPER as NON_PAPER
from ._fusion import PAPER as PAPER
from ._fusion import PAPER_DELAY_WINDOW_NS as PAPER_DELAY_WINDOW_NS
from ._fusion import REJECT as REJECT
from ._fusion import GripCells as GripCells
from ._fusion import choose_cells as choose_cells
from ._fusion import delay_window_ns as delay_window_ns
from ._fusion import fuse as fuse
from ._knn import KNN as KNN
from ._knn import fit_condensed_nn as fit_condensed_nn
from ._knn import fit_knn as fit_knn
from ._knn import predict_knn as predict_knn
from ._lda import LDA as LDA
from ._lda import decision_lda as decision_lda
from ._lda import fisher_distances as fisher_distances
from ._lda import fit_lda as fit_lda
from ._lda import predict_lda as predict_lda
from ._lda import proba_lda as proba_lda
from ._lda import transform_lda as transform_lda
from ._mlp_head import MLPClassifier as MLPClassifier
from ._mlp_head import decision_mlp as decision_mlp
from ._mlp_head import fit_mlp_classifier as fit_mlp_classifier
from ._mlp_head import predict_mlp as predict_mlp
from ._msr import MSR_RATE_HZ as MSR_RATE_HZ
from ._msr import MSR_WINDOW as MSR_WINDOW
from ._msr import MSRResult as MSRResult
from ._msr import msr_filter as msr_filter
from ._perceptron import Perceptron as Perceptron
from ._perceptron import decision_perceptron as decision_perceptron
from ._perceptron import fit_perceptron as fit_perceptron
from ._perceptron import predict_perceptron as predict_perceptron

__all__ = [
    "UNKNOWN",
    "ALPHA",
    "BETA",
    "COST_THRESHOLD",
    "GAMMA",
    "NO_ACTION",
    "Decision",
    "decide",
    "decision_cost",
    "CELL_MM",
    "NON_PAPER",
    "PAPER",
    "PAPER_DELAY_WINDOW_NS",
    "REJECT",
    "GripCells",
    "choose_cells",
    "delay_window_ns",
    "fuse",
    "KNN",
    "fit_condensed_nn",
    "fit_knn",
    "predict_knn",
    "LDA",
    "decision_lda",
    "fisher_distances",
    "fit_lda",
    "predict_lda",
    "proba_lda",
    "transform_lda",
    "MLPClassifier",
    "decision_mlp",
    "fit_mlp_classifier",
    "predict_mlp",
    "MSR_RATE_HZ",
    "MSR_WINDOW",
    "MSRResult",
    "msr_filter",
    "Perceptron",
    "decision_perceptron",
    "fit_perceptron",
    "predict_perceptron",
]
