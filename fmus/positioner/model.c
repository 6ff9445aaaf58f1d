/*
 * MtapsPositioner: a linear discrete-time controller that positions and damps.
 *
 * Measurement y (variables.toml's [[vectors]] y, in that order): theta1, psi1, theta2, psi2
 * and their rates (crane frame, Eq. 10), ship roll, pitch and their rates (IMU on the crane
 * base), tension_meas_1..4. With the
 * state x (nx <= NX_MAX elements of the local array x) the law per communication step k is
 *
 *   u_k     = clamp(u0 + Cc x_k, F_s - delta, F_s + delta)     (output during step k)
 *   x_{k+1} = Ac x_k + Bc [y_k - y0; u_k - u0]
 *
 * The outputs depend on x only (strictly proper): a Jacobi master applies u_{k+1}, computed
 * from y_k, one step later, which the design (mtaps design-controller) models. The update
 * uses the clamped command u_k, the tension actually asked for, so an estimator or integral
 * state inside (Ac, Bc) sees the saturation and does not wind up.
 *
 * Faults: an input that is non-finite or outside the credible ranges (angle_max for the six
 * angles, rate_max for the six rates, [tension_meas_min, tension_meas_max]) at a step, or a
 * state update that is not finite, sets fault = 1, resets x to 0 and commands the safe
 * command clamp(u0) (the operating point; see safe_command) until the next step with valid
 * inputs. The decision is made in doStep, so it is part of the state and the outputs still
 * do not depend on the inputs directly.
 *
 * Bumpless transfer: whenever fault changes at a step, the commands ramp linearly over
 * transfer_s from those output during that step to the new target (the safe command, or
 * the law's u0 + Cc x), w = transfer_left / transfer_s:
 *     u_j = clamp(target_j + w (ramp_from_j - target_j))
 * The law restarts from x = 0 (the operating point) and runs on the real measurements and
 * on the commands actually output during the ramp, so its state settles from the
 * measurements while its authority grows; nothing else needs re-initialising (Ac, Bc, Cc are
 * a generic realisation: the FMU cannot solve x from y). Measured in docs/rig.md.
 *
 * Everything lives in ModelValues (x included), so the FMU state functions capture it; doStep
 * works on two stack arrays and never allocates. Every loop is bounded by nx.
 */
#include <math.h>

#include "model_core.h"

/* Sizes, orders and limits come from variables.toml ([[vectors]], [model] c_limits) through
 * model_vars.h: the same lists the design (mtaps design-controller) builds Bc, Cc and y0 on. */
#define NX_MAX DIM_x_1
#define NY N_y
#define NU N_u
#define NE (NY + NU) /* columns of Bc: y, then u */
#define TRANSFER_MAX MAX_transfer_s

#if DIM_Ac_1 != NX_MAX || DIM_Ac_2 != NX_MAX || DIM_Bc_1 != NX_MAX || DIM_Bc_2 != NE || \
    DIM_Cc_1 != NU || DIM_Cc_2 != NX_MAX || DIM_y0_1 != NY || DIM_u0_1 != NU || \
    DIM_ramp_from_1 != NU || N_F_s != NU || N_delta != NU
#error "variables.toml: array shapes do not match the law"
#endif

#define AC(i, j) R(VR_Ac + (unsigned)(i) * DIM_Ac_2 + (unsigned)(j))
#define BC(i, j) R(VR_Bc + (unsigned)(i) * DIM_Bc_2 + (unsigned)(j))
#define CC(i, j) R(VR_Cc + (unsigned)(i) * DIM_Cc_2 + (unsigned)(j))
#define X(i) R(VR_x + (unsigned)(i))

static const unsigned Y[NY] = VRS_y;
static const unsigned CMD[NU] = VRS_u;
static const unsigned FS[NU] = VRS_F_s;
static const unsigned DELTA[NU] = VRS_delta;

/* Positions in y of the angles, the rates and the measured tensions. */
static const int ANGLES[N_y_angles] = IN_y_angles;
static const int RATES[N_y_rates] = IN_y_rates;
static const int TENSIONS[N_y_tensions] = IN_y_tensions;

static double clamp(double x, double lo, double hi) {
    if (!(x >= lo)) return lo; /* also maps NaN into the band, never outside it */
    return x > hi ? hi : x;
}

/* The states in use, kept inside [0, NX_MAX] even before the parameter check has run. */
static int states(const ModelInstance *m) {
    const int n = I(VR_nx);
    return n < 0 ? 0 : (n > NX_MAX ? NX_MAX : n);
}

const char *model_check_state(const ModelInstance *m) {
    int j;
    if (I(VR_fault) != 0 && I(VR_fault) != 1) return "fault must be 0 or 1";
    /* <= transfer_s's largest value: transfer_s is tunable (see MtapsController) */
    if (!(R(VR_transfer_left) >= 0.0 && R(VR_transfer_left) <= TRANSFER_MAX))
        return "transfer_left must be in [0, 10] s (the largest transfer_s)";
    for (j = 0; j < NU && R(VR_transfer_left) > 0.0; ++j) { /* outputs of this FMU: in band */
        const double from = R(VR_ramp_from + (unsigned)j);
        if (!(from >= R(FS[j]) - R(DELTA[j]) && from <= R(FS[j]) + R(DELTA[j])))
            return "ramp_from must be inside the tension bands";
    }
    return 0;
}

const char *model_check_parameters(const ModelInstance *m) {
    int j;
    if (I(VR_nx) < 0 || I(VR_nx) > NX_MAX)
        return "nx must be in 0..32 (the controller has 32 state slots)";
    if (!(R(VR_sample_time) > 0.0)) return "sample_time must be > 0";
    for (j = 0; j < NU; ++j)
        if (R(DELTA[j]) >= R(FS[j])) return "delta_j >= F_s_j: a band would reach 0 N (slack)";
    if (!(R(VR_tension_meas_max) > R(VR_tension_meas_min)))
        return "tension_meas_max must exceed tension_meas_min";
    return 0;
}

/* All inputs finite and credible? (Comparisons written so that NaN fails them.) */
static int inputs_valid(const ModelInstance *m) {
    const double amax = R(VR_angle_max), rmax = R(VR_rate_max);
    const double tmin = R(VR_tension_meas_min), tmax = R(VR_tension_meas_max);
    int k;
    for (k = 0; k < N_y_angles; ++k)
        if (!(fabs(R(Y[ANGLES[k]])) <= amax)) return 0;
    for (k = 0; k < N_y_rates; ++k)
        if (!(fabs(R(Y[RATES[k]])) <= rmax)) return 0;
    for (k = 0; k < N_y_tensions; ++k) {
        const double t = R(Y[TENSIONS[k]]);
        if (!(t >= tmin && t <= tmax)) return 0;
    }
    return 1;
}

/* The safe command of tagline j (while fault = 1): the operating point u0, clamped into the
 * band. Not F_s: the design holds the hook at its operating point with u0, up to 12 N away
 * from F_s on the rig (15/27.5/27.5/.. N against 30/25/25/30 N), so dropping to F_s on a
 * sensor fault was itself a step that kicked the beam (docs/rig.md). u0 is as safe a
 * constant: inside the band, and independent of every input. */
static double safe_command(const ModelInstance *m, int j) {
    return clamp(R(VR_u0 + (unsigned)j), R(FS[j]) - R(DELTA[j]), R(FS[j]) + R(DELTA[j]));
}

void model_calculate(ModelInstance *m) {
    const int n = states(m);
    double u[NU];
    int j, i;
    for (j = 0; j < NU; ++j) u[j] = R(VR_u0 + (unsigned)j);
    for (i = 0; i < n; ++i) { /* the four sums side by side, each in state order */
        const double xi = X(i);
        u[0] += CC(0, i) * xi;
        u[1] += CC(1, i) * xi;
        u[2] += CC(2, i) * xi;
        u[3] += CC(3, i) * xi;
    }
    for (j = 0; j < NU; ++j) {
        const double lo = R(FS[j]) - R(DELTA[j]), hi = R(FS[j]) + R(DELTA[j]);
        const double safe = safe_command(m, j);
        double cmd = I(VR_fault) ? safe : clamp(isfinite(u[j]) ? u[j] : safe, lo, hi);
        if (R(VR_transfer_left) > 0.0 && R(VR_transfer_s) > 0.0) {
            const double w = clamp(R(VR_transfer_left) / R(VR_transfer_s), 0.0, 1.0);
            const double from = R(VR_ramp_from + (unsigned)j);
            if (isfinite(from)) cmd = clamp(cmd + w * (from - cmd), lo, hi);
        }
        R(CMD[j]) = cmd;
    }
}

/* Advance the transfer ramp: a change of fault at this step starts one from the commands
 * output during the step. */
static void advance_ramp(ModelInstance *m, int fault, double h) {
    int j;
    if (fault != I(VR_fault)) {
        for (j = 0; j < NU; ++j) R(VR_ramp_from + (unsigned)j) = R(CMD[j]);
        R(VR_transfer_left) = R(VR_transfer_s);
    }
    R(VR_transfer_left) = R(VR_transfer_left) > h ? R(VR_transfer_left) - h : 0.0;
    I(VR_fault) = fault;
}

static void reset_state(ModelInstance *m) {
    int i;
    for (i = 0; i < NX_MAX; ++i) X(i) = 0.0;
}

int model_step(ModelInstance *m, double t, double h) {
    const double ts = R(VR_sample_time);
    const int n = states(m);
    double e[NE], xn[NX_MAX];
    int i, k, ok = 1;
    if (!(fabs(h - ts) <= 1e-9 * ts)) {
        core_log(m, CORE_ERROR,
                 "%sDoStep: step size h = %.17g s at t = %g s differs from sample_time = %.17g s "
                 "(the controller is designed for one sample time)",
                 m->api, h, t, ts);
        return 1;
    }
    if (!inputs_valid(m)) {
        if (!I(VR_fault))
            core_log(m, CORE_WARNING, "t = %g s: non-finite or implausible input: fault, x reset, safe command clamp(u0)", t);
        advance_ramp(m, 1, h);
        reset_state(m);
        return 0;
    }
    /* e = [y - y0; u - u0] with u the command output during this step (already clamped). */
    for (k = 0; k < NY; ++k) e[k] = R(Y[k]) - R(VR_y0 + (unsigned)k);
    for (k = 0; k < NU; ++k) e[NY + k] = R(CMD[k]) - R(VR_u0 + (unsigned)k);
    /* Four rows at a time: four independent sums keep the adder busy (one sum alone waits
     * on each add's latency); every row still adds its terms in column order, so the result
     * is the same as the plain row-by-row loop's. */
    for (i = 0; i + 4 <= n; i += 4) {
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (k = 0; k < n; ++k) {
            const double xk = X(k);
            s0 += AC(i, k) * xk;
            s1 += AC(i + 1, k) * xk;
            s2 += AC(i + 2, k) * xk;
            s3 += AC(i + 3, k) * xk;
        }
        for (k = 0; k < NE; ++k) {
            const double ek = e[k];
            s0 += BC(i, k) * ek;
            s1 += BC(i + 1, k) * ek;
            s2 += BC(i + 2, k) * ek;
            s3 += BC(i + 3, k) * ek;
        }
        xn[i] = s0, xn[i + 1] = s1, xn[i + 2] = s2, xn[i + 3] = s3;
    }
    for (; i < n; ++i) {
        double s = 0.0;
        for (k = 0; k < n; ++k) s += AC(i, k) * X(k);
        for (k = 0; k < NE; ++k) s += BC(i, k) * e[k];
        xn[i] = s;
    }
    for (i = 0; i < n; ++i) ok &= isfinite(xn[i]) != 0;
    if (!ok) {
        if (!I(VR_fault))
            core_log(m, CORE_WARNING, "t = %g s: controller state not finite: fault, x reset, safe command clamp(u0)", t);
        advance_ramp(m, 1, h);
        reset_state(m);
        return 0;
    }
    for (i = 0; i < n; ++i) X(i) = xn[i];
    advance_ramp(m, 0, h);
    return 0;
}
