"""Export bundles: a fitted pipeline, its cameras and transforms, for the runtime.

See ``docs/bundle.md``. Reading is ``binjax.runtime.read_bundle`` (numpy only).
"""

from ..runtime import SCHEMA_VERSION as SCHEMA_VERSION
from ..runtime import read_bundle as read_bundle
from ._export import export_from_run as export_from_run
from ._export import reference_pick as reference_pick
from ._export import write_bundle as write_bundle

__all__ = ["SCHEMA_VERSION", "read_bundle", "export_from_run", "reference_pick", "write_bundle"]
