/*
 * MtapsController: tagline tension commands for the MTAPS (paper Eqs. 10-17, 25-28,
 * 51-52, 55-59, 69-72). The law is memoryless: every output is a function of the
 * current inputs, the parameters and the hand-back timer (below), so the core recomputes
 * it whenever they change (direct feedthrough); doStep only advances that timer and
 * never allocates.
 *
 * ---- Frames and taglines -------------------------------------------------
 * Everything is in the crane frame x2y2z2 (z2 up). Jib points from Eqs. 12-16:
 *   D = L_O2D [cos luff, 0, sin luff]                      (jib head, hoist rope)
 *   F = [L_O2E cos luff + L_EF cos b1, 0, L_O2E sin luff - L_EF sin b1]  tagline 1
 *   S = [(L_O2H + L_MN sin b2) cos luff, +(L_HM + L_MN cos b2), (L_O2H + L_MN sin b2) sin luff]  2
 *   N = same as S with y negated                                                               3
 *   K = L_O2K [cos luff, 0, sin luff]                                                          4
 * (Eq. 14 prints "-L_MN sin b2 sin luff" in z_N but "+" in z_S; the text calls the two
 * lateral jibs "completely symmetrical", so both use "+" here.) Tagline 2 goes to S as in
 * Eq. 26, tagline 3 to N as in Eq. 27.
 *
 * Hook position from the measured angles (Eq. 10 with the cos psi1 of Eq. 11):
 *   P1 = D + L1 [cos psi1 sin theta1, -sin psi1, -cos psi1 cos theta1]
 * Tagline j pulls the hook along u_j = (A_j - P1) / |A_j - P1| (Eqs. 17, 25-28).
 *
 * ---- Sign of the tension law (derived from the Eq. 10 convention) ---------
 * theta1 > 0 moves the hook toward +x2 (toward F, as section 5.2 states); psi1 > 0 moves it
 * toward -y2 (toward N). A law that opposes the swing therefore asks the taglines for an
 * extra horizontal force
 *     dFx = -(K theta1 + B theta1_dot),    dFy = +(K psi1 + B psi1_dot),
 * so that dF . v <= 0 for the B part (v = hook velocity; x2 follows theta1, y2 follows
 * -psi1). Eq. 51 as printed makes the active tagline's component (pretension - K angle -
 * B rate), which under Eq. 10 pushes along the swing and pumps energy in; we use the
 * opposite sign. Which tagline of each pair is active follows Eq. 51:
 *     theta1_dot > 0: tagline 1 (F) holds its pretension, tagline 4 (K) is active;
 *     theta1_dot <= 0: tagline 4 holds, tagline 1 is active;
 *     psi1_dot > 0:   tagline 3 (N) holds, tagline 2 (S) is active;
 *     psi1_dot <= 0:  tagline 2 holds, tagline 3 is active.
 *
 * ---- Components to magnitudes (Eq. 51 gives x/y components) ---------------
 * Let c_j > 0 be the direction cosine of tagline j along the axis its pair controls,
 * signed so that it is positive when the tagline pulls the right way: c_1 = u_1x,
 * c_4 = -u_4x, c_2 = u_2y, c_3 = -u_3y. The holding tagline keeps |F| = F_s. The active
 * one gets its own pretension component plus the demand, F_j c_j = F_s,j c_j + |dF|
 * (sign as above), hence the magnitude
 *     |F_active| = F_s + dF / c   (tagline on the + side),  F_s - dF / c  (on the - side).
 * Using the active tagline's own pretension component (rather than Eq. 51's "F1x" of the
 * holding tagline, which equals it only when both cosines are equal) keeps the commanded
 * force continuous when the branch switches: on the rig c_1 ~ 0.85 and c_4 ~ 0.31, and
 * the literal form would push along the swing at low speed. Every magnitude is then
 * clamped to [F_s - delta, F_s + delta] (Eq. 52). A tagline with c < C_MIN cannot act
 * along its axis and holds its pretension.
 *
 * ---- NFTSMC (mode 2) -------------------------------------------------------
 * Hook model re-derived from the Eq. 10 geometry (point mass m1 on a rope of length L1,
 * hoist tension eliminated by projecting on the tangent basis e_th, e_ps):
 *   theta1_dd = b_th + g_th fx,  g_th =  cos th / (m1 L1 cos ps)            (= Eq. 73)
 *   psi1_dd   = b_ps + g_ps fy,  g_ps = -cos ps / (m1 L1)                    (Eq. 74's sign
 *                                      is opposite because the paper's Eq. 30 flips y)
 *   b_th = [fz sin th + F_E.e_th - m1 g sin th] / (m1 L1 cos ps) + 2 tan ps th_d ps_d
 *   b_ps = [-fx sin ps sin th + fz sin ps cos th + F_E.e_ps - m1 g sin ps cos th] / (m1 L1)
 *          - sin ps cos ps th_d^2
 * with e_th = [cos th, 0, sin th], e_ps = [-sin ps sin th, -cos ps, sin ps cos th]; fx, fz
 * in the drift terms are from the measured tensions; F_E, the beam's pull on the hook, is
 * the quasi-static rope force of Eq. 41, m2 (g cos th2 cos ps2 + L2 (cos^2 ps2 th2_d^2 +
 * ps2_d^2)), along the beam axis. The jib-head acceleration is not measured on the rig and
 * is left to the robust switching term. Per axis (Eqs. 55, 59; Eq. 69's second term uses
 * the rate, as Eq. 55 does):
 *   s = e + k1 |e|^a sgn e + k2 |e_d|^b sgn e_d
 *   f = (1/g_in) [-b_drift - |e_d|^(2-b) (1 + a k1 |e|^(a-1)) sgn(e_d) / (b k2) - k s - eta sgn s]
 * The demanded f minus the all-at-pretension resultant is allocated to the pair as above,
 * the active tagline being the one that pulls in the demanded direction.
 *
 * ---- Faults -------------------------------------------------------------------
 * Any non-finite input, or one outside the credible ranges (angle_max, rate_max,
 * hoist_length_min/max, tension_meas_min/max), or a hook position on a tagline anchor,
 * sets fault = 1 and commands every tagline's pretension F_s. It clears on the first
 * evaluation with valid inputs.
 *
 * ---- Bumpless transfer ---------------------------------------------------------
 * A step between the law's commands and F_s kicks the swing: the law's active taglines sit
 * up to delta above F_s, so entering or leaving the safe state stepped a tagline by up to
 * 15 N, and a 0.5 s NaN burst left up to 1.3 x the uncontrolled swing (docs/rig.md). So
 * whenever fault changes, the commands ramp linearly over transfer_s from those output last
 * (last_cmd) to the new target, F_s while faulted or the law's once the inputs are valid:
 *     cmd_j = clamp(target_j + w (ramp_from_j - target_j)),   w = transfer_left / transfer_s
 * with target_j the law's command already clamped to its band (the command it would output),
 * The target is always evaluated from the present inputs, so the ramp hands over to the
 * live law (memoryless: nothing of it needs re-initialising), and a fault during a ramp
 * starts a new one from where the command is. The blend of two in-band commands is in band,
 * and the final clamp holds it there whatever the state holds. The fault output still says
 * exactly whether the present inputs are valid; F_s is reached transfer_s after a fault
 * begins (2 s by default), and a stale command fades to it linearly until then. The
 * transition is found in model_calculate (direct feedthrough: the output of a step's own
 * inputs already ramps) and committed by doStep; until the first doStep there is no last
 * output, and commands are the target at once.
 */
#include <math.h>

#include "model_core.h"

#define C_MIN 1.0e-3 /* smallest usable direction cosine of an active tagline */
#define MIN_TAGLINE_LENGTH 1.0e-9
/* The taglines' tables, their number and transfer_s's range come from variables.toml
 * ([[vectors]], [model] c_limits) through model_vars.h. */
#define NT N_cmd /* taglines: F, S, N, K (Eqs. 51/52 and the NFTSMC are written for four) */
#define TRANSFER_MAX MAX_transfer_s

#if NT != 4 || N_meas != NT || N_F_s != NT || N_delta != NT || DIM_ramp_from_1 != NT || \
    DIM_last_cmd_1 != NT
#error "variables.toml: the tension law needs four taglines' commands, measurements and bands"
#endif

typedef struct {
    double x, y, z;
} Vec3;

static Vec3 vec(double x, double y, double z) {
    Vec3 v;
    v.x = x;
    v.y = y;
    v.z = z;
    return v;
}

static double sgn(double x) { return (x > 0.0) - (x < 0.0); }

static double clamp(double x, double lo, double hi) {
    if (!(x >= lo)) return lo; /* also maps NaN to the band, never outside it */
    return x > hi ? hi : x;
}

static const unsigned CMD[NT] = VRS_cmd;
static const unsigned MEAS[NT] = VRS_meas;
static const unsigned FS[NT] = VRS_F_s;
static const unsigned DELTA[NT] = VRS_delta;

const char *model_check_parameters(const ModelInstance *m) {
    if (R(VR_delta_1) >= R(VR_F_s_1)) return "delta_1 >= F_s_1: the band of tagline 1 would reach 0 N (slack)";
    if (R(VR_delta_2) >= R(VR_F_s_2)) return "delta_2 >= F_s_2: the band of tagline 2 would reach 0 N (slack)";
    if (R(VR_delta_3) >= R(VR_F_s_3)) return "delta_3 >= F_s_3: the band of tagline 3 would reach 0 N (slack)";
    if (R(VR_delta_4) >= R(VR_F_s_4)) return "delta_4 >= F_s_4: the band of tagline 4 would reach 0 N (slack)";
    if (!(R(VR_hoist_length_max) > R(VR_hoist_length_min)))
        return "hoist_length_max must exceed hoist_length_min";
    if (!(R(VR_tension_meas_max) > R(VR_tension_meas_min)))
        return "tension_meas_max must exceed tension_meas_min";
    if (!(R(VR_nftsmc_alpha) >= R(VR_nftsmc_beta))) return "nftsmc_alpha must be >= nftsmc_beta";
    return 0;
}

const char *model_check_state(const ModelInstance *m) {
    int j;
    /* <= transfer_s's largest value, not transfer_s itself: it is tunable, and a state saved
     * right after lowering it mid-ramp is still a state the model can be in */
    if (!(R(VR_transfer_left) >= 0.0 && R(VR_transfer_left) <= TRANSFER_MAX))
        return "transfer_left must be in [0, 10] s (the largest transfer_s)";
    if ((I(VR_stepped) != 0 && I(VR_stepped) != 1) || (I(VR_last_fault) != 0 && I(VR_last_fault) != 1))
        return "stepped and last_fault must be 0 or 1";
    for (j = 0; j < NT; ++j) { /* outputs of this FMU, where in use: inside their bands */
        const double lo = R(FS[j]) - R(DELTA[j]), hi = R(FS[j]) + R(DELTA[j]);
        const double from = R(VR_ramp_from + (unsigned)j), last = R(VR_last_cmd + (unsigned)j);
        if (I(VR_stepped) && !(last >= lo && last <= hi))
            return "last_cmd must be inside the tension bands";
        if (R(VR_transfer_left) > 0.0 && !(from >= lo && from <= hi))
            return "ramp_from must be inside the tension bands";
    }
    return 0;
}

/* All inputs finite and credible? (Comparisons written so that NaN fails them.) */
static int inputs_valid(const ModelInstance *m) {
    const double amax = R(VR_angle_max), rmax = R(VR_rate_max);
    const double tmin = R(VR_tension_meas_min), tmax = R(VR_tension_meas_max);
    const double L1 = R(VR_hoist_length);
    int j;
    if (!(fabs(R(VR_theta1)) <= amax && fabs(R(VR_psi1)) <= amax && fabs(R(VR_theta2)) <= amax &&
          fabs(R(VR_psi2)) <= amax))
        return 0;
    if (!(fabs(R(VR_theta1_dot)) <= rmax && fabs(R(VR_psi1_dot)) <= rmax &&
          fabs(R(VR_theta2_dot)) <= rmax && fabs(R(VR_psi2_dot)) <= rmax))
        return 0;
    if (!(L1 >= R(VR_hoist_length_min) && L1 <= R(VR_hoist_length_max))) return 0;
    for (j = 0; j < NT; ++j)
        if (!(R(MEAS[j]) >= tmin && R(MEAS[j]) <= tmax)) return 0;
    return 1;
}

/* Unit vectors from the hook to the four anchors; 0 if the hook sits on an anchor. */
static int tagline_directions(const ModelInstance *m, Vec3 u[NT]) {
    const double cl = cos(R(VR_luff)), sl = sin(R(VR_luff));
    const double lat_x = R(VR_L_O2H) + R(VR_L_MN) * sin(R(VR_beta2));
    const double lat_y = R(VR_L_HM) + R(VR_L_MN) * cos(R(VR_beta2));
    const double th = R(VR_theta1), ps = R(VR_psi1), L1 = R(VR_hoist_length);
    const Vec3 d = vec(R(VR_L_O2D) * cl, 0.0, R(VR_L_O2D) * sl);
    const Vec3 p1 = vec(d.x + L1 * cos(ps) * sin(th), -L1 * sin(ps), d.z - L1 * cos(ps) * cos(th));
    Vec3 a[NT];
    int j;
    a[0] = vec(R(VR_L_O2E) * cl + R(VR_L_EF) * cos(R(VR_beta1)), 0.0,
               R(VR_L_O2E) * sl - R(VR_L_EF) * sin(R(VR_beta1)));
    a[1] = vec(lat_x * cl, lat_y, lat_x * sl);
    a[2] = vec(lat_x * cl, -lat_y, lat_x * sl);
    a[3] = vec(R(VR_L_O2K) * cl, 0.0, R(VR_L_O2K) * sl);
    for (j = 0; j < NT; ++j) {
        const Vec3 r = vec(a[j].x - p1.x, a[j].y - p1.y, a[j].z - p1.z);
        const double len = sqrt(r.x * r.x + r.y * r.y + r.z * r.z);
        if (!(len > MIN_TAGLINE_LENGTH)) return 0;
        u[j] = vec(r.x / len, r.y / len, r.z / len);
    }
    return 1;
}

/* Pair allocation: the holding tagline keeps F_s, the active one adds the demand dF along
 * the pair's axis (+ side: tension dF / c more; - side: dF / c less). */
static void allocate_pair(ModelInstance *m, int pos, int neg, double c_pos, double c_neg,
                          double dF, int pos_active, double t[NT]) {
    t[pos] = R(FS[pos]);
    t[neg] = R(FS[neg]);
    if (pos_active) {
        if (c_pos > C_MIN) t[pos] += dF / c_pos;
    } else {
        if (c_neg > C_MIN) t[neg] -= dF / c_neg;
    }
}

/* One NFTSMC axis (Eq. 59): demanded input for e_dd = b + g u. */
static double nftsmc_axis(const ModelInstance *m, double e, double e_d, double b, double g) {
    const double a = R(VR_nftsmc_alpha), be = R(VR_nftsmc_beta);
    const double k1 = R(VR_nftsmc_k1), k2 = R(VR_nftsmc_k2);
    const double s = e + k1 * pow(fabs(e), a) * sgn(e) + k2 * pow(fabs(e_d), be) * sgn(e_d);
    const double eq = pow(fabs(e_d), 2.0 - be) * (1.0 + a * k1 * pow(fabs(e), a - 1.0)) * sgn(e_d) /
                      (be * k2);
    return (-b - eq - R(VR_nftsmc_k) * s - R(VR_nftsmc_eta) * sgn(s)) / g;
}

static void nftsmc(ModelInstance *m, const Vec3 u[NT], double t[NT]) {
    const double th = R(VR_theta1), ps = R(VR_psi1), thd = R(VR_theta1_dot), psd = R(VR_psi1_dot);
    const double th2 = R(VR_theta2), ps2 = R(VR_psi2);
    const double th2d = R(VR_theta2_dot), ps2d = R(VR_psi2_dot);
    const double m1 = R(VR_m1), L1 = R(VR_hoist_length), g = R(VR_g);
    const double cth = cos(th), sth = sin(th), cps = cos(ps), sps = sin(ps);
    const double fe = R(VR_m2) * (g * cos(th2) * cos(ps2) +
                                  R(VR_L2) * (cos(ps2) * cos(ps2) * th2d * th2d + ps2d * ps2d));
    const Vec3 n2 = vec(cos(ps2) * sin(th2), -sin(ps2), -cos(ps2) * cos(th2));
    const double fe_th = fe * (n2.x * cth + n2.z * sth);
    const double fe_ps = fe * (-n2.x * sps * sth - n2.y * cps + n2.z * sps * cth);
    double fx_m = 0.0, fz_m = 0.0, f0x = 0.0, f0y = 0.0;
    double b_th, b_ps, g_th, g_ps, fx_dem, fy_dem;
    int j;
    for (j = 0; j < NT; ++j) {
        fx_m += R(MEAS[j]) * u[j].x;
        fz_m += R(MEAS[j]) * u[j].z;
        f0x += R(FS[j]) * u[j].x;
        f0y += R(FS[j]) * u[j].y;
    }
    g_th = cth / (m1 * L1 * cps);
    g_ps = -cps / (m1 * L1);
    b_th = (fz_m * sth + fe_th - m1 * g * sth) / (m1 * L1 * cps) + 2.0 * (sps / cps) * thd * psd;
    b_ps = (-fx_m * sps * sth + fz_m * sps * cth + fe_ps - m1 * g * sps * cth) / (m1 * L1) -
           sps * cps * thd * thd;
    fx_dem = nftsmc_axis(m, th, thd, b_th, g_th);
    fy_dem = nftsmc_axis(m, ps, psd, b_ps, g_ps);
    allocate_pair(m, 0, 3, u[0].x, -u[3].x, fx_dem - f0x, fx_dem - f0x > 0.0, t);
    allocate_pair(m, 1, 2, u[1].y, -u[2].y, fy_dem - f0y, fy_dem - f0y > 0.0, t);
}

static void tension_law(ModelInstance *m, const Vec3 u[NT], double t[NT]) {
    const double K = R(VR_K), B = R(VR_B);
    const double dFx = -(K * R(VR_theta1) + B * R(VR_theta1_dot));
    const double dFy = K * R(VR_psi1) + B * R(VR_psi1_dot);
    allocate_pair(m, 0, 3, u[0].x, -u[3].x, dFx, !(R(VR_theta1_dot) > 0.0), t);
    allocate_pair(m, 1, 2, u[1].y, -u[2].y, dFy, R(VR_psi1_dot) > 0.0, t);
}

void model_calculate(ModelInstance *m) {
    Vec3 u[NT];
    double t[NT];
    const int mode = I(VR_mode);
    int j, starts = 0, ok = inputs_valid(m) && tagline_directions(m, u) && mode >= 0 && mode <= 2;
    double w = 0.0;
    unsigned from;
    for (j = 0; j < NT; ++j) t[j] = R(FS[j]); /* mode 0 and the safe state */
    if (ok && mode == 1) tension_law(m, u, t);
    if (ok && mode == 2) nftsmc(m, u, t);
    /* bumpless transfer (see the top): w > 0 while a ramp runs, or when one starts now */
    if (I(VR_stepped) && R(VR_transfer_s) > 0.0) {
        starts = (!ok) != (I(VR_last_fault) != 0);
        w = starts ? 1.0 : clamp(R(VR_transfer_left) / R(VR_transfer_s), 0.0, 1.0);
    }
    from = starts ? VR_last_cmd : VR_ramp_from;
    R(VR_fx) = 0.0;
    R(VR_fy) = 0.0;
    for (j = 0; j < NT; ++j) {
        const double lo = R(FS[j]) - R(DELTA[j]), hi = R(FS[j]) + R(DELTA[j]);
        R(CMD[j]) = clamp(isfinite(t[j]) ? t[j] : R(FS[j]), lo, hi);
        if (w > 0.0) /* from the command where the ramp began to this one, in band */
            R(CMD[j]) = clamp(R(CMD[j]) + w * (R(from + (unsigned)j) - R(CMD[j])), lo, hi);
        if (ok) {
            R(VR_fx) += R(CMD[j]) * u[j].x;
            R(VR_fy) += R(CMD[j]) * u[j].y;
        }
    }
    I(VR_fault) = !ok;
}

int model_step(ModelInstance *m, double t, double h) {
    /* the law is memoryless; only the transfer ramp advances (the core has evaluated this
     * step's inputs, and so fault, before calling) */
    int j;
    (void)t;
    if (I(VR_stepped) && I(VR_fault) != I(VR_last_fault)) { /* a transfer starts here */
        for (j = 0; j < NT; ++j) R(VR_ramp_from + (unsigned)j) = R(VR_last_cmd + (unsigned)j);
        R(VR_transfer_left) = R(VR_transfer_s);
    }
    I(VR_last_fault) = I(VR_fault);
    I(VR_stepped) = 1;
    R(VR_transfer_left) = R(VR_transfer_left) > h ? R(VR_transfer_left) - h : 0.0;
    model_calculate(m); /* the outputs after this step: where a next transfer starts */
    for (j = 0; j < NT; ++j) R(VR_last_cmd + (unsigned)j) = R(CMD[j]);
    return 0;
}
