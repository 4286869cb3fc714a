"""The ``binjax`` command line: every subcommand, its summaries and its output-folder helpers.

The top floor of the house: it imports every package below and nothing imports it.
"""

from ._main import build_parser as build_parser
from ._main import main as main

__all__ = ["build_parser", "main"]
