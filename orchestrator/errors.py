"""The exit statuses of the ``mtaps`` command line and the error that means "bad input".

One home for both, imported by orchestrator/cli.py and every command module (*_cli.py), so no
command module imports orchestrator.cli (which imports them: that was an import circle).

Exit status: 0 success, 1 a check failed (or, for `mtaps run`, a valid scenario's simulation
failed during a step), 2 bad input or a missing tool (one clear message, no traceback),
130 interrupted (results so far written, marked partial).
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """Bad input from the user: reported in one line with exit status 2."""
