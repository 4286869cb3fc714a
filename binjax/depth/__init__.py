"""Depth of the topmost object by "unified stereo imaging" (Hema et al., papers 000 / 001).

The segmented pair is added (``unify``: binary union or saturating sum of the masked grays),
edged (``canny``: cv2.Canny on the paper path; ``soft_edges`` on the differentiable path),
reduced to its 10 largest singular values (``svd_features``) and mapped to a depth by the
papers' 10-H-1 bipolar-sigmoid MLP (``init_mlp``, ``train_backprop``, ``train_lm``).
``hema_pipeline`` / ``hema_locate`` run the whole chain; ``binjax.runtime._hema_np`` is the
numpy + OpenCV twin (and holds the JSON config's keys). Float64; depths in metres.
"""

from .. import _jax  # noqa: F401
from ._features import canny as canny
from ._features import fit_feature_scale as fit_feature_scale
from ._features import scale_features as scale_features
from ._features import sobel as sobel
from ._features import soft_edges as soft_edges
from ._features import svd_features as svd_features
from ._features import target_to_z as target_to_z
from ._features import unify as unify
from ._features import z_to_target as z_to_target
from ._mlp import MLPParams as MLPParams
from ._mlp import TrainResult as TrainResult
from ._mlp import backprop_step as backprop_step
from ._mlp import bipolar_sigmoid as bipolar_sigmoid
from ._mlp import init_mlp as init_mlp
from ._mlp import mlp_forward as mlp_forward
from ._mlp import normalize_incoming as normalize_incoming
from ._mlp import sse as sse
from ._mlp import train_backprop as train_backprop
from ._mlp import train_lm as train_lm
from ._pipeline import REASONS as REASONS
from ._pipeline import HemaConfig as HemaConfig
from ._pipeline import HemaOutput as HemaOutput
from ._pipeline import hema_config as hema_config
from ._pipeline import hema_locate as hema_locate
from ._pipeline import hema_pipeline as hema_pipeline
from ._pipeline import params_to_weights as params_to_weights
from ._pipeline import preprocess as preprocess
from ._pipeline import weights_to_params as weights_to_params

__all__ = [
    "canny",
    "fit_feature_scale",
    "scale_features",
    "sobel",
    "soft_edges",
    "svd_features",
    "target_to_z",
    "unify",
    "z_to_target",
    "MLPParams",
    "TrainResult",
    "backprop_step",
    "bipolar_sigmoid",
    "init_mlp",
    "mlp_forward",
    "normalize_incoming",
    "sse",
    "train_backprop",
    "train_lm",
    "REASONS",
    "HemaConfig",
    "HemaOutput",
    "hema_config",
    "hema_locate",
    "hema_pipeline",
    "params_to_weights",
    "preprocess",
    "weights_to_params",
]
