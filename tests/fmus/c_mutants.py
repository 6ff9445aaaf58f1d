"""Hand-written mutants of the C FMUs, built from the real sources.

Like tests/variants.py: a mutant is a copy of one source folder (a model's or fmus/common)
with exact text edits applied, each of which must match its file exactly once (so a refactor
cannot silently turn a mutant into the real code: the catalogue then fails to build and says
which edit no longer matches), compiled with the real build code (fmus.build.build_fmu).

A mutant FMU folder is a complete FMU folder (every file `mtaps build-fmus` writes, copied
from a build of the real sources) in which only the mutant's FMUs are rebuilt. Its C GUIDs
differ from the real sources' (the sources differ), so the tests are pointed at it with
MTAPS_FMU_DIR and MTAPS_FMU_DIR_UNCHECKED=1 (tests/conftest.py then skips the GUID check).
bench/c_mutants.py builds every mutant and runs its tests; each mutant must be killed.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import fmus.build
from fmus.build import FMUS_DIR, build_fmu

#: what a complete FMU folder holds (tests/conftest.py's BUILT_FMUS)
C_FMUS = {
    "MtapsController": "controller",
    "MtapsPositioner": "positioner",
    "ShipMotion": "ship_motion",
}
ALL_BUILDS = (
    *(f"{n}.fmu" for n in C_FMUS),
    *(f"fmi3/{n}.fmu" for n in C_FMUS),
    "Crane.fmu",
)

# Test selections, fastest and most direct first (the runner stops at the first failure).
T = "tests/fmus/"
CTRL = (
    T + "test_controller_cases.py",
    T + "test_controller.py",
    T + "test_controller_properties.py",
)
CORE = (T + "test_fmu_contract.py", T + "test_fmi_core.py", T + "test_state_restore.py")
SHIP = (T + "test_ship_motion.py", T + "test_fmu_contract.py")
POS = (T + "test_positioner.py",)
SHIP_IRR = (T + "test_ship_irregular.py",)
CRANE = tuple(  # the shim's contract, not the plant (no Exudyn comparison, no rebuild test)
    T + "test_crane_fmu.py::" + name
    for name in (
        "test_fixed_parameter_after_initialisation_is_refused",
        "test_bad_configuration_is_fmi2_error_in_fmpy",
        "test_nan_input_during_a_step_names_input_and_time",
        "test_bad_configuration_in_libcosim_reports_an_error_and_the_host_lives",
    )
)


@dataclass(frozen=True)
class CMutant:
    """One deliberate bug: ``edits`` (exact snippet -> replacement) in ``source`` (a path
    below fmus/), rebuilt into ``builds`` (FMU paths inside an FMU folder), run against
    ``tests`` (pytest arguments)."""

    name: str
    source: str
    edits: Mapping[str, str]
    builds: tuple[str, ...]
    tests: tuple[str, ...]
    bug: str
    extra: tuple[str, ...] = field(default=())  # more pytest arguments (e.g. -k)


def _m(name, source, edits, builds, tests, bug, extra=()) -> CMutant:
    return CMutant(name, source, dict(edits), tuple(builds), tuple(tests), bug, tuple(extra))


CTL, POSI, SHP = "controller/model.c", "positioner/model.c", "ship_motion/model.c"
CORE_C, FMI2_C, FMI3_C = "common/model_core.c", "common/fmi2_layer.c", "common/fmi3_layer.c"
C2, C3 = ("MtapsController.fmu",), ("fmi3/MtapsController.fmu",)
S2, S3 = ("ShipMotion.fmu",), ("fmi3/ShipMotion.fmu",)
P2 = ("MtapsPositioner.fmu",)
SHIM, CR = "crane/status_shim.c", ("Crane.fmu",)

_DFX = "const double dFx = -(K * R(VR_theta1) + B * R(VR_theta1_dot));"
_DFY = "const double dFy = K * R(VR_psi1) + B * R(VR_psi1_dot);"
_TH_BRANCH = "dFx, !(R(VR_theta1_dot) > 0.0), t);"
_PS_BRANCH = "dFy, R(VR_psi1_dot) > 0.0, t);"
_CLAMP = "R(CMD[j]) = clamp(isfinite(t[j]) ? t[j] : R(FS[j]), lo, hi);"
_BAND = "const double lo = R(FS[j]) - R(DELTA[j]), hi = R(FS[j]) + R(DELTA[j]);\n        R(CMD"
_ANGLES = (
    "if (!(fabs(R(VR_theta1)) <= amax && fabs(R(VR_psi1)) <= amax && "
    "fabs(R(VR_theta2)) <= amax &&\n          fabs(R(VR_psi2)) <= amax))"
)
_ANGLES_NAN_PASSES = (
    "if (fabs(R(VR_theta1)) > amax || fabs(R(VR_psi1)) > amax || "
    "fabs(R(VR_theta2)) > amax ||\n          fabs(R(VR_psi2)) > amax)"
)
_RAMP = "+ w * (R(from + (unsigned)j) - R(CMD[j]))"
_KEEP_LAST = (
    "{ const double keep = m->v.real[N_VARIABLES - 1]; m->v = s->v; "
    "m->v.real[N_VARIABLES - 1] = keep; }"
)
_FIXED = "!(m->state & (CORE_ST_INSTANTIATED | CORE_ST_INIT))) {"
_STEP2 = 'core_do_step(M(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize)'
_STEP3 = 'core_do_step(m, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);'
_HEAVE = "harmonic(R(VR_heave_amplitude), R(VR_heave_period),"
_BC = "for (k = 0; k < NE; ++k) s += BC(i, k) * e[k];"
_POS_CLAMP = "clamp(isfinite(u[j]) ? u[j] : safe, lo, hi);"
_POS_BAD = "advance_ramp(m, 1, h);\n        reset_state(m);\n        return 0;\n    }\n    /* e ="
_RESTORE = "m->v = s->v; /* commit: every check passed */"

CATALOGUE: tuple[CMutant, ...] = (
    # ---- MtapsController: the tension law (Eq. 51 with the swing-opposing sign) -------------
    _m(
        "ctrl_dfx_sign",
        CTL,
        {_DFX: _DFX.replace("= -(", "= +(")},
        C2,
        CTRL,
        "dFx with Eq. 51's printed sign (pumps energy into theta1)",
    ),
    _m(
        "ctrl_dfy_sign",
        CTL,
        {_DFY: "const double dFy = -(K * R(VR_psi1) + B * R(VR_psi1_dot));"},
        C2,
        CTRL,
        "dFy with the printed sign (pumps energy into psi1)",
    ),
    _m(
        "ctrl_dfx_stiffness_sign",
        CTL,
        {_DFX: "const double dFx = -(-K * R(VR_theta1) + B * R(VR_theta1_dot));"},
        C2,
        CTRL,
        "the K (angle) term of dFx with the wrong sign, B right",
    ),
    _m(
        "ctrl_theta_branch",
        CTL,
        {_TH_BRANCH: "dFx, R(VR_theta1_dot) > 0.0, t);"},
        C2,
        CTRL,
        "the wrong tagline of the 1/4 pair is active",
    ),
    _m(
        "ctrl_psi_branch",
        CTL,
        {_PS_BRANCH: "dFy, !(R(VR_psi1_dot) > 0.0), t);"},
        C2,
        CTRL,
        "the wrong tagline of the 2/3 pair is active",
    ),
    _m(
        "ctrl_alloc_neg_sign",
        CTL,
        {"if (c_neg > C_MIN) t[neg] -= dF / c_neg;": "if (c_neg > C_MIN) t[neg] += dF / c_neg;"},
        C2,
        CTRL,
        "the - side tagline adds the demand instead of taking it off",
    ),
    _m(
        "ctrl_alloc_wrong_cosine",
        CTL,
        {"if (c_pos > C_MIN) t[pos] += dF / c_pos;": "if (c_pos > C_MIN) t[pos] += dF / c_neg;"},
        C2,
        CTRL,
        "the + side tagline divides by the other tagline's direction cosine",
    ),
    _m(
        "ctrl_cmin_guard_removed",
        CTL,
        {"if (c_pos > C_MIN) t[pos] += dF / c_pos;": "t[pos] += dF / c_pos;"},
        C2,
        CTRL,
        "a tagline that cannot act along its axis (c < C_MIN) is still commanded",
    ),
    _m(
        "ctrl_vr_swap_cmd",
        CTL,
        {
            "static const unsigned CMD[NT] = VRS_cmd;": (
                "static const unsigned CMD[NT] = {VR_tension_cmd_1, VR_tension_cmd_3, "
                "VR_tension_cmd_2, VR_tension_cmd_4};"
            )
        },
        C2,
        CTRL,
        "a hand-written command table with tension_cmd_2 and _3 swapped",
    ),
    _m(
        "ctrl_vr_swap_fs",
        CTL,
        {
            "static const unsigned FS[NT] = VRS_F_s;": (
                "static const unsigned FS[NT] = {VR_F_s_4, VR_F_s_2, VR_F_s_3, VR_F_s_1};"
            )
        },
        C2,
        CTRL,
        "a hand-written band table: tagline 1 uses F_s_4 and 4 uses F_s_1 (equal at the rig "
        "defaults)",
    ),
    # ---- the band (Eq. 52) ---------------------------------------------------------------
    _m(
        "ctrl_clamp_swapped",
        CTL,
        {_CLAMP: _CLAMP.replace("lo, hi)", "hi, lo)")},
        C2,
        CTRL,
        "clamp bounds swapped",
    ),
    _m(
        "ctrl_clamp_removed",
        CTL,
        {_CLAMP: "R(CMD[j]) = isfinite(t[j]) ? t[j] : R(FS[j]); (void)lo; (void)hi;"},
        C2,
        CTRL,
        "Eq. 52 missing: commands leave the band",
    ),
    _m(
        "ctrl_band_off_by_one",
        CTL,
        {_BAND: _BAND.replace("DELTA[j]", "DELTA[(j + 1) % 4]")},
        C2,
        CTRL,
        "each tagline's band uses the next tagline's delta",
    ),
    _m(
        "ctrl_band_to_zero_accepted",
        CTL,
        {"if (R(VR_delta_1) >= R(VR_F_s_1))": "if (R(VR_delta_1) > R(VR_F_s_1))"},
        C2,
        CTRL,
        "delta_1 = F_s_1 accepted: tagline 1's band reaches 0 N (a slack command)",
    ),
    _m(
        "ctrl_band_upper_is_fs",
        CTL,
        {_BAND: _BAND.replace("hi = R(FS[j]) + R(DELTA[j])", "hi = R(FS[j])")},
        C2,
        CTRL,
        "upper band edge F_s instead of F_s + delta",
    ),
    # ---- faults ----------------------------------------------------------------------------
    _m(
        "ctrl_nan_angle_not_flagged",
        CTL,
        {_ANGLES: _ANGLES_NAN_PASSES},
        C2,
        CTRL,
        "angle check written so that NaN passes it",
    ),
    _m(
        "ctrl_psi2_dot_unchecked",
        CTL,
        {" && fabs(R(VR_psi2_dot)) <= rmax))": "))"},
        C2,
        CTRL,
        "psi2_dot (unused by the law) not checked: NaN there is not flagged",
    ),
    _m(
        "ctrl_angle_threshold_strict",
        CTL,
        {_ANGLES: _ANGLES.replace("fabs(R(VR_theta1)) <= amax", "fabs(R(VR_theta1)) < amax")},
        C2,
        CTRL,
        "theta1 exactly at angle_max is flagged (threshold off by one comparison)",
    ),
    _m(
        "ctrl_tension_max_threshold",
        CTL,
        {"R(MEAS[j]) <= tmax)) return 0;": "R(MEAS[j]) <= 10.0 * tmax)) return 0;"},
        C2,
        CTRL,
        "tension credibility threshold 10x too high",
    ),
    _m(
        "ctrl_anchor_not_a_fault",
        CTL,
        {"if (!(len > MIN_TAGLINE_LENGTH)) return 0;": "if (!(len >= 0.0)) return 0;"},
        C2,
        CTRL,
        "the hook on a tagline anchor is not a fault",
    ),
    _m(
        "ctrl_fault_not_cleared",
        CTL,
        {"I(VR_fault) = !ok;": "I(VR_fault) = I(VR_fault) || !ok;"},
        C2,
        CTRL,
        "fault latches: never clears when the inputs are valid again",
    ),
    _m(
        "ctrl_ramp_not_started",
        CTL,
        {"R(VR_transfer_left) = R(VR_transfer_s);": "R(VR_transfer_left) = 0.0;"},
        C2,
        CTRL,
        "bumpless transfer: a fault change starts no ramp after the first step",
    ),
    _m(
        "ctrl_ramp_never_ends",
        CTL,
        {"R(VR_transfer_left) - h : 0.0;": "R(VR_transfer_left) : 0.0;"},
        C2,
        CTRL,
        "the transfer timer does not count the communication steps down: the ramp never ends",
    ),
    _m(
        "ctrl_ramp_reversed",
        CTL,
        {_RAMP: _RAMP.replace("+ w *", "+ (1.0 - w) *")},
        C2,
        CTRL,
        "the transfer ramp runs backwards",
    ),
    # ---- NFTSMC (mode 2) --------------------------------------------------------------------
    _m(
        "nftsmc_g_ps_sign",
        CTL,
        {"g_ps = -cps / (m1 * L1);": "g_ps = cps / (m1 * L1);"},
        C2,
        CTRL,
        "psi input gain with Eq. 74's printed sign",
    ),
    _m(
        "nftsmc_eta_sign",
        CTL,
        {"- R(VR_nftsmc_eta) * sgn(s)) / g;": "+ R(VR_nftsmc_eta) * sgn(s)) / g;"},
        C2,
        CTRL,
        "switching term pushes away from the sliding surface",
    ),
    _m(
        "nftsmc_surface_rate_sign",
        CTL,
        {"+ k2 * pow(fabs(e_d), be) * sgn(e_d);": "- k2 * pow(fabs(e_d), be) * sgn(e_d);"},
        C2,
        CTRL,
        "sliding surface with the rate term's sign flipped",
    ),
    _m(
        "nftsmc_alloc_direction",
        CTL,
        {"fx_dem - f0x, fx_dem - f0x > 0.0, t);": "fx_dem - f0x, fx_dem - f0x < 0.0, t);"},
        C2,
        CTRL,
        "NFTSMC x demand given to the tagline pulling the other way",
    ),
    _m(
        "nftsmc_gravity_sign",
        CTL,
        {"+ fe_th - m1 * g * sth)": "+ fe_th + m1 * g * sth)"},
        C2,
        CTRL,
        "gravity's drift on theta1 with the wrong sign",
    ),
    # ---- the core: communication point, start time, value references, FMU state --------------
    _m(
        "core_time_accumulates",
        CORE_C,
        {"m->v.time = t + h;": "m->v.time += h;"},
        S2 + S3 + C2,
        SHIP,
        "FMU time accumulates += h instead of following the master's communication point",
    ),
    _m(
        "core_start_time_ignored",
        CORE_C,
        {"m->v.time = start_time;": "m->v.time = 0.0; (void)start_time;"},
        S2 + S3,
        SHIP,
        "setupExperiment's start time ignored",
    ),
    _m(
        "core_get_real_vr_plus_one",
        CORE_C,
        {"value[k] = m->v.real[vr[k]];": "value[k] = m->v.real[vr[k] + 1];"},
        S2 + C2,
        CORE + SHIP,
        "fmi2GetReal reads the variable after the one asked for",
    ),
    _m(
        "core_set_real_vr_plus_one",
        CORE_C,
        {"m->v.real[vr[k]] = value[k];": "m->v.real[vr[k] + 1] = value[k];"},
        S2 + C2,
        CORE + SHIP,
        "fmi2SetReal writes the variable after the one asked for",
    ),
    _m(
        "core_get_integer_vr_plus_one",
        CORE_C,
        {"value[k] = m->v.integer[vr[k]];": "value[k] = m->v.integer[vr[k] + 1];"},
        C2,
        CORE + CTRL,
        "fmi2GetInteger reads the variable after the one asked for",
    ),
    # (vr > N_VARIABLES in check_vr is not here: it reads core_variables[N], past the table,
    # whose bytes decide the outcome; on these builds they match no type, so every call
    # with N is still refused, and no test can tell it from the real code without a
    # sanitizer. The two below are the observable value-reference bugs next to it.)
    _m(
        "core_set_real_not_dirty",
        CORE_C,
        {
            "for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];\n    m->dirty = 1;": (
                "for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];"
            )
        },
        C2,
        CTRL,
        "fmi2SetReal does not mark the outputs stale: direct feedthrough answers the old inputs",
    ),
    _m(
        "core_step_outputs_not_recomputed",
        CORE_C,
        {"m->v.time = t + h;\n    model_calculate(m);": "m->v.time = t + h;"},
        S2,
        SHIP,
        "after doStep the outputs are those of the step's start, not of t + h",
    ),
    _m(
        "core_vr_type_unchecked",
        CORE_C,
        {"if (core_variables[vr].type != type) {": "if (((void)type, 0)) {"},
        C2,
        CORE,
        "a value reference of the other type accepted (getReal of an Integer variable)",
    ),
    _m(
        "fmi3_time_vr_off_by_one",
        FMI3_C,
        {"#define VR_TIME N_VARIABLES": "#define VR_TIME (N_VARIABLES - 1)"},
        S3,
        SHIP,
        "FMI 3.0's `time` at the last model variable's reference (one too low)",
    ),
    _m(
        "core_restore_omits_time",
        CORE_C,
        {_RESTORE: "{ const double keep = m->v.time; m->v = s->v; m->v.time = keep; }"},
        S2 + C2,
        CORE,
        "fmi2SetFMUstate restores everything but the time",
    ),
    _m(
        "core_restore_omits_last_variable",
        CORE_C,
        {_RESTORE: _KEEP_LAST},
        C2,
        CORE,
        "fmi2SetFMUstate restores every variable but the last (controller: last_cmd[4])",
    ),
    _m(
        "core_deserialize_drops_time",
        CORE_C,
        {"memcpy(*state, &tmp, sizeof tmp);": "memcpy(*state, &tmp, sizeof tmp - sizeof(double));"},
        S2 + C2,
        CORE,
        "a deserialized state loses its time",
    ),
    _m(
        "core_fixed_settable_while_stepping",
        CORE_C,
        {_FIXED: _FIXED.replace("CORE_ST_INIT)", "CORE_ST_INIT | CORE_ST_STEP)")},
        C2,
        CORE,
        "fixed parameters can be set after initialization",
    ),
    _m(
        "core_min_exclusive",
        CORE_C,
        {"if ((var->has_min && !(value >= var->min))": "if ((var->has_min && !(value > var->min))"},
        C2,
        CORE + CTRL,
        "a parameter exactly at its min is refused",
    ),
    _m(
        "core_refused_value_written",
        CORE_C,
        {
            "|| !settable(m, vr[k], value[k], function))\n            return CORE_ERROR;\n"
            "    for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];": (
                "|| (m->v.real[vr[k]] = value[k], !settable(m, vr[k], value[k], function)))\n"
                "            return CORE_ERROR;\n"
                "    for (k = 0; k < nvr; ++k) m->v.real[vr[k]] = value[k];"
            )
        },
        C2,
        CORE,
        "fmi2SetReal writes a value before refusing it (a parameter outside its range is used)",
    ),
    _m(
        "core_max_exclusive",
        CORE_C,
        {
            "(var->has_max && !(value <= var->max)) ||\n            !isfinite(value)": (
                "(var->has_max && !(value < var->max)) ||\n            !isfinite(value)"
            )
        },
        C2,
        CORE,
        "a parameter exactly at its max is refused",
    ),
    # ---- the layers: the communication point passed through -----------------------------------
    _m(
        "fmi2_step_ignores_point",
        FMI2_C,
        {
            _STEP2: _STEP2.replace(
                "currentCommunicationPoint", "((void)currentCommunicationPoint, M(c)->v.time)"
            )
        },
        S2,
        SHIP,
        "fmi2DoStep steps from the FMU's own time, not the master's point",
    ),
    _m(
        "fmi3_step_ignores_point",
        FMI3_C,
        {
            _STEP3: _STEP3.replace(
                "currentCommunicationPoint", "((void)currentCommunicationPoint, m->v.time)"
            )
        },
        S3,
        SHIP,
        "fmi3DoStep steps from the FMU's own time, not the master's point",
    ),
    _m(
        "fmi3_time_variable",
        FMI3_C,
        {"values[k] = m->v.time;": "values[k] = m->stop_time;"},
        S3,
        SHIP,
        "FMI 3.0's independent variable `time` reads the stop time",
    ),
    # ---- ShipMotion -----------------------------------------------------------------------
    _m(
        "ship_pitch_uses_roll_amplitude",
        SHP,
        {"harmonic(R(VR_pitch_amplitude),": "harmonic(R(VR_roll_amplitude),"},
        S2,
        SHIP,
        "pitch amplitude taken from roll",
    ),
    _m(
        "ship_phase_sign",
        SHP,
        {"const double arg = w * t + phase;": "const double arg = w * t - phase;"},
        S2,
        SHIP,
        "phase with the wrong sign",
    ),
    _m(
        "ship_heave_uses_roll_period",
        SHP,
        {_HEAVE: _HEAVE.replace("VR_heave_period", "VR_roll_period")},
        S2,
        SHIP,
        "heave period taken from roll",
    ),
    _m(
        "ship_rate_sign",
        SHP,
        {"*xd = a * w * c;": "*xd = -a * w * c;"},
        S2,
        SHIP,
        "rate of the wrong sign (inconsistent with the angle)",
    ),
    _m(
        "ship_frequency_not_angular",
        SHP,
        {"const double w = TWO_PI / period;": "const double w = 1.0 / period;"},
        S2,
        SHIP,
        "frequency in Hz used as rad/s",
    ),
    # ---- ShipMotion's irregular sea (sea = 1) ----------------------------------------------
    _m(
        "ship_irregular_rate_sign",
        SHP,
        {"xd[d] += w * (p[2 + 2 * d]": "xd[d] -= w * (p[2 + 2 * d]"},
        S2,
        SHIP_IRR,
        "irregular sea: every rate with the wrong sign (not the derivative of its angle)",
    ),
    _m(
        "ship_phase_draw_off_by_one",
        SHP,
        {"uniform(seed, 2u * (uint64_t)k + 1u)": "uniform(seed, 2u * (uint64_t)k + 2u)"},
        S2,
        SHIP_IRR,
        "component k's phase from draw 2k+2 (component k+1's frequency draw), not 2k+1",
    ),
    _m(
        "ship_jonswap_sigma_swapped",
        SHP,
        {"w <= wp ? 0.07 : 0.09": "w <= wp ? 0.09 : 0.07"},
        S2,
        SHIP_IRR,
        "JONSWAP peak width sigma: 0.09 below the peak and 0.07 above (DNV: the reverse)",
    ),
    _m(
        "ship_roll_rao_sign",
        SHP,
        {"roll_static = {0.0, -k * sb": "roll_static = {0.0, k * sb"},
        S2,
        SHIP_IRR,
        "parametric roll RAO with the wrong sign (starboard up for a wave rising to port)",
    ),
    _m(
        "ship_table_phase_long_arc",
        SHP,
        {"remainder(PHASE(d, j + 1) - PHASE(d, j), TWO_PI)": ("(PHASE(d, j + 1) - PHASE(d, j))")},
        S2,
        SHIP_IRR,
        "tabulated RAO phase interpolated the long way round across the +-pi wrap",
    ),
    # ---- Crane.fmu's status shim (fmus/crane/status_shim.c, in front of pythonfmu) --------
    _m(
        "shim_error_not_settled",
        SHIM,
        {"    if (s->errors > 0 && status < fmi2Error) return fmi2Error;\n": ""},
        CR,
        CRANE,
        "an error the slave logs during a call no longer makes the call's status fmi2Error",
    ),
    _m(
        "shim_errors_not_reset",
        SHIM,
        {"s->errors = 0;": "(void)0;     "},
        CR,
        CRANE,
        "the error count is not reset per call: after one error every later call fails",
    ),
    _m(
        "shim_errors_need_logging_on",
        SHIM,
        {"(status >= fmi2Warning || s->logging_on)": "(s->logging_on)"},
        CR,
        CRANE,
        "warnings and errors reach the host only with logging on (fmpy's default is off)",
    ),
    _m(
        "shim_deferred_error_fails_at_once",
        SHIM,
        {
            "if (status >= fmi2Error && !deferred) s->errors++;": (
                "if (status >= fmi2Error) s->errors++;"
            )
        },
        CR,
        CRANE,
        "an error deferred for libcosim fails its own call (libcosim then ends the process)",
    ),
    # ---- MtapsPositioner --------------------------------------------------------------------
    _m(
        "pos_output_gain_sign",
        POSI,
        {"u[0] += CC(0, i) * xi;": "u[0] -= CC(0, i) * xi;"},
        P2,
        POS,
        "the output gain Cc of tagline 1 with the wrong sign",
    ),
    _m(
        "pos_input_gain_sign",
        POSI,
        {_BC: _BC.replace("s +=", "s -=")},
        P2,
        POS,
        "the input gain Bc with the wrong sign (rows after the blocks of four)",
    ),
    _m(
        "pos_error_sign",
        POSI,
        {"e[k] = R(Y[k]) - R(VR_y0 + (unsigned)k);": "e[k] = R(VR_y0 + (unsigned)k) - R(Y[k]);"},
        P2,
        POS,
        "measurement deviation y0 - y instead of y - y0",
    ),
    _m(
        "pos_tension_check_off_by_one",
        POSI,
        {"R(Y[TENSIONS[k]]);": "R(Y[TENSIONS[k] - 1]);"},
        P2,
        POS,
        "tension credibility checked on y[11..14] (pitch_dot .. tension_meas_3): tagline 4's "
        "measurement never checked",
    ),
    _m(
        "pos_band_to_zero_accepted",
        POSI,
        {"if (R(DELTA[j]) >= R(FS[j])) return": "if (R(DELTA[j]) > R(FS[j])) return"},
        P2,
        POS,
        "delta_j = F_s_j accepted: a band reaches 0 N (a slack command)",
    ),
    _m(
        "pos_ramp_reversed",
        POSI,
        {
            "cmd = clamp(cmd + w * (from - cmd), lo, hi);": (
                "cmd = clamp(cmd + (1.0 - w) * (from - cmd), lo, hi);"
            )
        },
        P2,
        POS,
        "the transfer ramp runs backwards (a step at the fault, then a ramp back)",
    ),
    _m(
        "pos_clamp_swapped",
        POSI,
        {_POS_CLAMP: _POS_CLAMP.replace("lo, hi", "hi, lo")},
        P2,
        POS,
        "clamp bounds swapped",
    ),
    _m(
        "pos_fault_not_set",
        POSI,
        {_POS_BAD: _POS_BAD.replace("advance_ramp(m, 1, h);", "advance_ramp(m, 0, h);")},
        P2,
        POS,
        "a bad input resets the state but does not raise fault",
    ),
    _m(
        "pos_fault_not_cleared",
        POSI,
        {"I(VR_fault) = fault;": "I(VR_fault) = fault || I(VR_fault);"},
        P2,
        POS,
        "fault latches: never clears",
    ),
    _m(
        "pos_safe_command_fs",
        POSI,
        {"return clamp(R(VR_u0 + (unsigned)j),": "return clamp(R(FS[j]),"},
        P2,
        POS,
        "safe command F_s instead of the operating point u0",
    ),
    _m(
        "pos_y_table_reordered",
        POSI,
        {
            "static const unsigned Y[NY] = VRS_y;": (
                "static const unsigned Y[NY] = {VR_theta1, VR_psi1, VR_theta2, VR_psi2, "
                "VR_theta1_dot, VR_psi1_dot, VR_theta2_dot, VR_psi2_dot, VR_tension_meas_1, "
                "VR_pitch, VR_roll_dot, VR_pitch_dot, VR_roll, VR_tension_meas_2, "
                "VR_tension_meas_3, VR_tension_meas_4};"
            )
        },
        P2,
        (T + "test_controller_layout.py", *POS),
        "a hand-written measurement table with roll and tension_meas_1 swapped: the deployed "
        "law reads roll as a tension (the design's Bc columns are in variables.toml's order)",
    ),
    _m(
        "pos_state_kept_on_fault",
        POSI,
        {_POS_BAD: _POS_BAD.replace("        reset_state(m);\n", "")},
        P2,
        POS,
        "a bad input leaves the controller state as it was",
    ),
)


def _apply(path: Path, edits: Mapping[str, str], name: str) -> None:
    text = path.read_text()
    for old, new in edits.items():
        if text.count(old) != 1:
            raise AssertionError(
                f"mutant {name}: edit does not match {path.name} exactly once: {old!r}"
            )
        text = text.replace(old, new)
    path.write_text(text)


def build_mutant(mutant: CMutant, base: Path, out: Path) -> Path:
    """A complete FMU folder ``out/fmus``: ``base``'s FMUs with ``mutant.builds`` rebuilt from
    the mutated copy of the sources (in ``out/src``). Returns the FMU folder."""
    fmu_dir, src = Path(out) / "fmus", Path(out) / "src"
    shutil.rmtree(out, ignore_errors=True)
    for rel in ALL_BUILDS:
        (fmu_dir / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(Path(base) / rel, fmu_dir / rel)
    folder, filename = mutant.source.split("/")
    shutil.copytree(FMUS_DIR / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__"))
    _apply(src / folder / filename, mutant.edits, mutant.name)
    if folder == "crane":  # Crane.fmu: pythonfmu's slave behind status_shim.c (fmus/crane)
        import fmus.crane.build as crane_build

        if mutant.builds != ("Crane.fmu",):
            raise AssertionError(f"mutant {mutant.name}: fmus/crane builds Crane.fmu only")
        # build_crane_fmu reads the shim and the slave's sources from its HERE: the copy
        with mock.patch.object(crane_build, "HERE", src / "crane"):
            crane_build.build_crane_fmu(fmu_dir)
        return fmu_dir
    common = src / "common" if folder == "common" else fmus.build.COMMON_DIR
    # build_fmu takes the shared core from fmus.build.COMMON_DIR: point it at the copy
    with mock.patch.object(fmus.build, "COMMON_DIR", common):
        for rel in mutant.builds:
            version = "3.0" if rel.startswith("fmi3/") else "2.0"
            name = Path(rel).stem
            model_dir = src / folder if folder != "common" else FMUS_DIR / C_FMUS[name]
            built = build_fmu(model_dir, (fmu_dir / rel).parent, version)
            if built.path != (fmu_dir / rel).resolve():
                raise AssertionError(f"mutant {mutant.name}: built {built.path}, expected {rel}")
    return fmu_dir
