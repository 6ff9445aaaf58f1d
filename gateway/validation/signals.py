"""The crane signals the validation uses: orchestrator.signals, the one home of the signal
names, re-exported for the validation modules that import them from here."""

from __future__ import annotations

from orchestrator.signals import ANGLES, N_TAGLINES, RATES, SENSED, TENSIONS

__all__ = ["ANGLES", "N_TAGLINES", "RATES", "SENSED", "TENSIONS"]
