"""``binjax synth bin | conveyor | calib``: the synthetic world on disk, with truth."""

from ._synth_bin import add_synth_bin_parsers
from ._synth_calib import add_synth_calib_parser


def add_synth_parsers(sub) -> None:
    """Add ``synth`` and its verbs to binjax's argparse subparsers."""
    syn = sub.add_parser("synth", help="render synthetic bins, conveyors and calibration captures")
    synsub = syn.add_subparsers(dest="synth_command", required=True)
    add_synth_bin_parsers(synsub)
    add_synth_calib_parser(synsub)
