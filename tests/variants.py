"""Deliberately altered controller FMUs, compiled in the test from the real sources.

A test that must see a bad controller rejected (wrong sign, missing clamp, an FMU that returns
an error) builds one here: the real ``fmus/controller`` folder is copied, exact text edits are
applied to its C source (each edit must match, so a refactor of model.c cannot silently turn
the variant into the good controller), and the copy is built with the same build code.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

from fmus.build import FMUS_DIR, build_fmu

# Named variants. Each maps an exact snippet of fmus/controller/model.c to its replacement.
_DFX = "const double dFx = -(K * R(VR_theta1) + B * R(VR_theta1_dot));"
_DFY = "const double dFy = K * R(VR_psi1) + B * R(VR_psi1_dot);"
_CLAMP = "R(CMD[j]) = clamp(isfinite(t[j]) ? t[j] : R(FS[j]), lo, hi);"

WRONG_SIGN = {  # the printed Eq. 51 sign: pumps energy into the swing
    _DFX: _DFX.replace("= -(", "= +("),
    _DFY: _DFY.replace("= K", "= -K").replace("+ B", "- B"),
}
NO_CLAMP = {  # Eq. 52 missing: commands leave the tension bands
    _CLAMP: "R(CMD[j]) = isfinite(t[j]) ? t[j] : R(FS[j]); (void)lo; (void)hi; (void)clamp;",
}


def build_controller_variant(out_dir: Path, edits: Mapping[str, str], extra_c: str = "") -> Path:
    """Build MtapsController.fmu from the real sources with ``edits`` applied to model.c
    (and ``extra_c`` appended) into ``out_dir``; return the FMU path."""
    src = Path(out_dir) / "src" / "controller"
    shutil.copytree(FMUS_DIR / "controller", src, dirs_exist_ok=True)
    model = src / "model.c"
    text = model.read_text()
    for old, new in edits.items():
        if text.count(old) != 1:
            raise AssertionError(f"variant edit does not match model.c exactly once: {old!r}")
        text = text.replace(old, new)
    model.write_text(text + extra_c)
    return build_fmu(src, Path(out_dir)).path


# fmi2DoStep returns fmi2Error while the measured hoist length exceeds 3 m (inside the rig map's
# credible range 0.1..5 m, outside anything the rig's 1.2 m rope reaches): the gateway test
# injects hoist_length = 3.25 m for a while and expects the safe state, then recovery.
ERROR_TRIGGER_HOIST_LENGTH_M = 3.0
STEP_ERROR_ON_TRIGGER = {
    "int model_step(ModelInstance *m, double t, double h) {\n": (
        "int model_step(ModelInstance *m, double t, double h) {\n"
        f"    if (R(VR_hoist_length) > {ERROR_TRIGGER_HOIST_LENGTH_M!r}) return 1; /* variant */\n"
    ),
}

# A controller that pushes the payload off its pretension equilibrium without much oscillation:
# the tension law's commands of the pair 1 (F) / 3 (N) biased by +/- 16 N, still clamped into the
# bands (8 N moved theta1 by 1.6-3.0 deg through the gateway, too close to the real law's 0.1-1.0
# deg run-to-run spread), with a half peak-to-peak that still passes a swing gate.
OFFSET_BIAS_N = 16.0
BIASED_PAIR = {
    _CLAMP: (
        "R(CMD[j]) = clamp((isfinite(t[j]) ? t[j] : R(FS[j]))"
        f" + (j == 0 ? {OFFSET_BIAS_N!r} : j == 2 ? -{OFFSET_BIAS_N!r} : 0.0), lo, hi);"
    ),
}
