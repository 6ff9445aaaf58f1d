"""`mtaps validate FMU [--rig FILE] [--out DIR]` (being written; see issue 6)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps validate`."""
