"""Registers the rig-side subcommands (validate, gateway, rig-sim) with the `mtaps` parser.

Each command's module owns its own parser and handler; this file only lists them, so
orchestrator/cli.py does not import the gateway's dependencies until a command runs.
"""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:
    from gateway import gateway_cli, validate_cli

    validate_cli.add_parser(sub)
    gateway_cli.add_parsers(sub)
