"""`mtaps gateway` and `mtaps rig-sim` (being written; see issue 6)."""

from __future__ import annotations

import argparse


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps gateway` and `mtaps rig-sim`."""
