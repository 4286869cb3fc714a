"""binjax's picker runtime: bundle -> pick pose -> robot link. numpy + OpenCV only, no JAX.

See ``docs/bundle.md`` (the export bundle) and ``docs/protocol.md`` (the robot link).
"""

from ..base import check_pick as check_pick
from ..base import judge_pick as judge_pick
from ._bundle import MANIFEST as MANIFEST
from ._bundle import MAX_BUNDLE_BYTES as MAX_BUNDLE_BYTES
from ._bundle import SCHEMA_VERSION as SCHEMA_VERSION
from ._bundle import SIGNATURE as SIGNATURE
from ._bundle import Bundle as Bundle
from ._bundle import BundleError as BundleError
from ._bundle import canonical_manifest as canonical_manifest
from ._bundle import check_signature as check_signature
from ._bundle import load_key as load_key
from ._bundle import load_weights_npz as load_weights_npz
from ._bundle import read_bundle as read_bundle
from ._bundle import sha256_hex as sha256_hex
from ._bundle import sign_manifest as sign_manifest
from ._bundle import validate_manifest as validate_manifest
from ._camera_np import CameraNP as CameraNP
from ._camera_np import parse_cameramodel as parse_cameramodel
from ._camera_np import parse_opencv_yaml as parse_opencv_yaml
from ._camera_np import project_np as project_np
from ._camera_np import unproject_to_depth_np as unproject_to_depth_np
from ._journal import Journal as Journal
from ._journal import JournalError as JournalError
from ._link import PROTOCOL_VERSION as PROTOCOL_VERSION
from ._link import PickServer as PickServer
from ._picker import Picker as Picker
from ._picker import check_envelope as check_envelope
from ._pipelines import COLOUR_KINDS as COLOUR_KINDS
from ._pipelines import PIPELINES as PIPELINES
from ._pipelines import MidpointNP as MidpointNP
from ._pipelines import get_pipeline as get_pipeline
from ._pipelines import register_pipeline as register_pipeline
from ._pipelines import triangulate_midpoint as triangulate_midpoint
from ._poses import POSE_FORMATS as POSE_FORMATS
from ._poses import check_pose_format as check_pose_format
from ._poses import legacy_line as legacy_line
from ._poses import pose_from_wire as pose_from_wire
from ._poses import pose_to_wire as pose_to_wire
from ._robot_sim import RobotSim as RobotSim
from ._robot_sim import load_truth as load_truth
from ._service import PickService as PickService
from ._source import DirectorySource as DirectorySource
from ._source import read_gray as read_gray
from ._source import read_image as read_image

__all__ = [
    "MANIFEST",
    "MAX_BUNDLE_BYTES",
    "SCHEMA_VERSION",
    "SIGNATURE",
    "Bundle",
    "BundleError",
    "canonical_manifest",
    "check_signature",
    "load_key",
    "load_weights_npz",
    "read_bundle",
    "sha256_hex",
    "sign_manifest",
    "validate_manifest",
    "CameraNP",
    "parse_cameramodel",
    "parse_opencv_yaml",
    "project_np",
    "unproject_to_depth_np",
    "Journal",
    "JournalError",
    "PROTOCOL_VERSION",
    "PickServer",
    "PickService",
    "Picker",
    "check_envelope",
    "COLOUR_KINDS",
    "PIPELINES",
    "MidpointNP",
    "get_pipeline",
    "register_pipeline",
    "triangulate_midpoint",
    "POSE_FORMATS",
    "check_pose_format",
    "legacy_line",
    "pose_from_wire",
    "pose_to_wire",
    "RobotSim",
    "check_pick",
    "judge_pick",
    "load_truth",
    "DirectorySource",
    "read_gray",
    "read_image",
]
