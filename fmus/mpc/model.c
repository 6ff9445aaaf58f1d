/*
 * MtapsMpc: a model predictive controller that positions and damps inside the tension bands.
 *
 * Measurement y (variables.toml's [[vectors]] y, MtapsPositioner's order): theta1, psi1,
 * theta2, psi2 and their rates, ship roll, pitch and their rates (IMU), tension_meas_1..4.
 * Per communication step k, with u_k the command output during the step:
 *
 *   x_{k+1} = Ae x_k + Be [y_k - y0; u_k - u0]          Kalman predictor (first nx states)
 *   U*      = argmin 1/2 U' H U + f' U,   f = F x_{k+1} + G (u_k - u0)
 *             s.t. lo_j <= U_{b,j} <= hi_j               lo/hi = F_s -+ delta - u0 (the bands)
 *                  |U_{b,j} - U_{b-1,j}| <= du_max       U_{-1} = u_k - u0 (the winch's rate)
 *   u_{k+1} = clamp(u0 + U*_0)                          output after the step
 *
 * U holds nb blocks of the four commands (block b for block_len[b] steps). The QP is solved by
 * the vendored DAQP (dual active set) as its least-distance problem: with H = R'R and
 * v = R^-T f, u = R U + v, the problem is min ||u||^2 s.t. the bounds on U (simple bounds,
 * rows of R^-1) and the moves (rows of M = A R^-1), each row normalised (DAQP's scaling).
 * R^-1, M and the scaling depend on the fixed parameters only: they are formed once (after
 * initialization or a restored state) in the instance's private memory, like DAQP's own
 * setup does but without malloc; each step then forms v and the row bounds (O(nd^2)) and
 * calls daqp_ldp, warm-started from the previous step's working set. At most iter_limit
 * iterations: a QP not solved (iteration cap, cycling, infeasible, a non-finite result)
 * leaves qp_status = 0 and the previous plan is used shifted by one step (the block holding
 * the step plan_age after the solve; beyond the horizon its last block), clamped to the band:
 * it keeps the moves the solved plan respects (du_max between its blocks). The next solve
 * then starts cold.
 *
 * Faults, safe state and bumpless transfer are MtapsPositioner's: a non-finite or implausible
 * input (angle_max, rate_max, [tension_meas_min, tension_meas_max]) or a non-finite estimator
 * state sets fault = 1, resets x and the plan to 0 and commands clamp(u0) until the next step
 * with valid inputs; whenever fault changes the commands ramp linearly over transfer_s from
 * those output during that step. The estimator restarts from x = 0 on the real measurements.
 *
 * Everything that is state lives in ModelValues (x, plan, plan_age, the outputs), so the FMU
 * state functions capture it; DAQP's workspace (derived data and the warm-start working set)
 * lives in the instance's private memory (MODEL_PRIVATE_REALS), which the core invalidates on
 * a restore: the restored instance re-forms it and starts its next solve cold (the same
 * optimum, to DAQP's tolerances). doStep never allocates; every loop is bounded by the
 * compile-time sizes.
 */
#include <math.h>
#include <stddef.h>

#include "daqp.h"
#include "model_core.h"

#define NX_MAX DIM_x_1
#define NB_MAX DIM_block_len_1
#define ND_MAX DIM_H_1
#define NY N_y
#define NU N_u
#define NE (NY + NU)
#define NG_MAX (ND_MAX - NU) /* move rows: blocks 1..nb-1 against the block before */
#define M_MAX (ND_MAX + NG_MAX)
#define TRANSFER_MAX MAX_transfer_s

#if DIM_Ae_1 != NX_MAX || DIM_Ae_2 != NX_MAX || DIM_Be_1 != NX_MAX || DIM_Be_2 != NE || \
    DIM_H_2 != ND_MAX || DIM_F_1 != ND_MAX || DIM_F_2 != NX_MAX || DIM_G_1 != ND_MAX ||    \
    DIM_G_2 != NU || N_plan != ND_MAX || ND_MAX != NU * NB_MAX || DIM_y0_1 != NY ||        \
    DIM_u0_1 != NU || DIM_ramp_from_1 != NU || N_F_s != NU || N_delta != NU
#error "variables.toml: array shapes do not match the MPC"
#endif

#define AE(i, j) R(VR_Ae + (unsigned)(i) * DIM_Ae_2 + (unsigned)(j))
#define BE(i, j) R(VR_Be + (unsigned)(i) * DIM_Be_2 + (unsigned)(j))
#define HM(i, j) R(VR_H + (unsigned)(i) * DIM_H_2 + (unsigned)(j))
#define FM(i, j) R(VR_F + (unsigned)(i) * DIM_F_2 + (unsigned)(j))
#define GM(i, j) R(VR_G + (unsigned)(i) * DIM_G_2 + (unsigned)(j))
#define X(i) R(VR_x + (unsigned)(i))
#define PLAN(i) R(VR_plan + (unsigned)(i))

static const unsigned Y[NY] = VRS_y;
static const unsigned CMD[NU] = VRS_u;
static const unsigned FS[NU] = VRS_F_s;
static const unsigned DELTA[NU] = VRS_delta;
static const int ANGLES[N_y_angles] = IN_y_angles;
static const int RATES[N_y_rates] = IN_y_rates;
static const int TENSIONS[N_y_tensions] = IN_y_tensions;

/* DAQP's workspace and every array it points into: the instance's private memory. */
typedef struct {
    DAQPWorkspace w;
    DAQPSettings s;
    int nd, ng;
    double rinv[ND_MAX * (ND_MAX + 1) / 2]; /* R^-1, rows normalised, packed by rows */
    double M[NG_MAX * ND_MAX];              /* move rows of A R^-1, normalised */
    double scaling[M_MAX];
    double dupper[M_MAX], dlower[M_MAX];
    double v[ND_MAX], u[ND_MAX], xold[ND_MAX];
    double lam[ND_MAX + 1], lam_star[ND_MAX + 1], D[ND_MAX + 1];
    double xldl[ND_MAX + 1], zldl[ND_MAX + 1];
    double L[(ND_MAX + 1) * (ND_MAX + 2) / 2];
    double full[ND_MAX * ND_MAX]; /* setup scratch: R, then R^-1 (dense, upper) */
    int WS[ND_MAX + 1];
    int sense[M_MAX];
    int prox_mask[ND_MAX];
} MpcWork;

/* C99 has no static assert: a negative array size fails the build if the memory is short. */
typedef char mpc_work_fits[(sizeof(MpcWork) <= sizeof(double) * MODEL_PRIVATE_REALS) ? 1 : -1];

static MpcWork *work_of(ModelInstance *m) { return (MpcWork *)(void *)m->private_real; }

static double clamp(double x, double lo, double hi) {
    if (!(x >= lo)) return lo; /* also maps NaN into the band, never outside it */
    return x > hi ? hi : x;
}

static int states(const ModelInstance *m) {
    const int n = I(VR_nx);
    return n < 1 ? 1 : (n > NX_MAX ? NX_MAX : n);
}

static int blocks(const ModelInstance *m) {
    const int n = I(VR_nb);
    return n < 2 ? 2 : (n > NB_MAX ? NB_MAX : n);
}

/* Packed position of (i, j), j >= i, of an upper-triangular n x n matrix stored by rows. */
static int packed(int i, int j, int n) { return i * n - i * (i - 1) / 2 + (j - i); }

/* Cholesky H = R'R of the leading nd x nd block into full (upper, dense); 0 if not positive
 * definite (a pivot <= 1e-12 of the largest diagonal entry) or not symmetric. */
static int cholesky(const ModelInstance *m, int nd, double *full) {
    double hmax = 0.0;
    int i, j, k;
    for (i = 0; i < nd; ++i) hmax = HM(i, i) > hmax ? HM(i, i) : hmax;
    if (!(hmax > 0.0) || !isfinite(hmax)) return 0;
    for (i = 0; i < nd; ++i) {
        for (j = i; j < nd; ++j) {
            double s = HM(i, j);
            if (!(fabs(s - HM(j, i)) <= 1e-9 * hmax)) return 0;
            for (k = 0; k < i; ++k) s -= full[k * ND_MAX + i] * full[k * ND_MAX + j];
            if (j == i) {
                if (!(s > 1e-12 * hmax)) return 0;
                full[i * ND_MAX + i] = sqrt(s);
            } else {
                full[i * ND_MAX + j] = s / full[i * ND_MAX + i];
            }
        }
    }
    return 1;
}

/* full: R -> R^-1 in place (upper triangular, by columns from the diagonal up). */
static void invert_upper(int nd, double *full) {
    int i, j, k;
    for (j = nd - 1; j >= 0; --j) {
        const double rjj = full[j * ND_MAX + j];
        full[j * ND_MAX + j] = 1.0 / rjj;
        for (i = j - 1; i >= 0; --i) {
            double s = 0.0;
            for (k = i + 1; k <= j; ++k) s += full[i * ND_MAX + k] * full[k * ND_MAX + j];
            full[i * ND_MAX + j] = -s / full[i * ND_MAX + i];
        }
    }
}

static void default_settings(DAQPSettings *s, int iter_limit) {
    s->primal_tol = DAQP_DEFAULT_PRIM_TOL;
    s->dual_tol = DAQP_DEFAULT_DUAL_TOL;
    s->zero_tol = DAQP_DEFAULT_ZERO_TOL;
    s->pivot_tol = DAQP_DEFAULT_PIVOT_TOL;
    s->progress_tol = DAQP_DEFAULT_PROG_TOL;
    s->cycle_tol = DAQP_DEFAULT_CYCLE_TOL;
    s->iter_limit = iter_limit + 1; /* daqp_ldp counts from 1 and stops below the limit */
    s->fval_bound = DAQP_INF;
    s->eps_prox = 0.0;
    s->eta_prox = DAQP_DEFAULT_ETA;
    s->rho_soft = DAQP_DEFAULT_RHO_SOFT;
    s->rel_subopt = DAQP_DEFAULT_REL_SUBOPT;
    s->abs_subopt = DAQP_DEFAULT_ABS_SUBOPT;
    s->sing_tol = DAQP_DEFAULT_SING_TOL;
    s->refactor_tol = DAQP_DEFAULT_REFACTOR_TOL;
    s->time_limit = 0.0;
}

/* Point DAQP's workspace at the arrays of wk (no solver state yet: a cold start). */
static void wire(MpcWork *wk) {
    DAQPWorkspace *w = &wk->w;
    w->qp = NULL;
    w->n = wk->nd, w->m = wk->nd + wk->ng, w->ms = wk->nd;
    w->M = wk->M, w->dupper = wk->dupper, w->dlower = wk->dlower;
    w->Rinv = wk->rinv, w->RinvD = NULL, w->v = wk->v;
    w->sense = wk->sense, w->scaling = wk->scaling;
    w->u = wk->u, w->x = wk->u, w->xold = wk->xold; /* x aliases u, as in DAQP's own setup */
    w->lam = wk->lam, w->lam_star = wk->lam_star, w->fval = 0.0;
    w->L = wk->L, w->D = wk->D, w->xldl = wk->xldl, w->zldl = wk->zldl;
    w->WS = wk->WS, w->iterations = 0;
    w->prox_mask = wk->prox_mask, w->n_prox = 0, w->soft_slack = 0.0;
    w->settings = &wk->s;
    w->bnb = NULL, w->nh = 1, w->break_points = NULL, w->avi = NULL, w->eq = NULL;
    w->timer = NULL, w->Mu = NULL;
}

static void cold_start(MpcWork *wk) {
    int i;
    for (i = 0; i < wk->nd + wk->ng; ++i) wk->sense[i] = 0;
    for (i = 0; i < wk->nd; ++i) wk->u[i] = 0.0;
    reset_daqp_workspace(&wk->w);
}

/* Form the least-distance problem's fixed data from H (once per parameter set). */
static int setup(ModelInstance *m) {
    MpcWork *wk = work_of(m);
    const int nd = NU * blocks(m), ng = nd - NU;
    int i, j, k;
    wk->nd = nd, wk->ng = ng;
    if (!cholesky(m, nd, wk->full)) return 0;
    invert_upper(nd, wk->full);
    /* move rows (block b, tagline j): row 4b+j of R^-1 minus row 4(b-1)+j */
    for (k = 0; k < ng; ++k) {
        double s = 0.0;
        for (j = 0; j < nd; ++j) {
            const double a = j >= k + NU ? wk->full[(k + NU) * ND_MAX + j] : 0.0;
            const double b = j >= k ? wk->full[k * ND_MAX + j] : 0.0;
            wk->M[k * nd + j] = a - b;
            s += (a - b) * (a - b);
        }
        wk->scaling[nd + k] = 1.0 / sqrt(s);
        for (j = 0; j < nd; ++j) wk->M[k * nd + j] *= wk->scaling[nd + k];
    }
    for (i = 0; i < nd; ++i) { /* simple bounds: rows of R^-1, normalised */
        double s = 0.0;
        for (j = i; j < nd; ++j) s += wk->full[i * ND_MAX + j] * wk->full[i * ND_MAX + j];
        wk->scaling[i] = 1.0 / sqrt(s);
        for (j = i; j < nd; ++j) wk->rinv[packed(i, j, nd)] = wk->full[i * ND_MAX + j] * wk->scaling[i];
    }
    default_settings(&wk->s, I(VR_iter_limit));
    wire(wk);
    cold_start(wk);
    return 1;
}

const char *model_check_state(const ModelInstance *m) {
    int j;
    if (I(VR_fault) != 0 && I(VR_fault) != 1) return "fault must be 0 or 1";
    if (I(VR_qp_status) < -1 || I(VR_qp_status) > 1) return "qp_status must be -1, 0 or 1";
    if (I(VR_qp_iterations) < 0 || I(VR_qp_iterations) > MAX_iter_limit)
        return "qp_iterations must be in 0..10000";
    if (I(VR_plan_age) < 0) return "plan_age must be >= 0";
    if (!(R(VR_transfer_left) >= 0.0 && R(VR_transfer_left) <= TRANSFER_MAX))
        return "transfer_left must be in [0, 10] s (the largest transfer_s)";
    for (j = 0; j < NU && R(VR_transfer_left) > 0.0; ++j) {
        const double from = R(VR_ramp_from + (unsigned)j);
        if (!(from >= R(FS[j]) - R(DELTA[j]) && from <= R(FS[j]) + R(DELTA[j])))
            return "ramp_from must be inside the tension bands";
    }
    return 0;
}

const char *model_check_parameters(const ModelInstance *m) {
    double scratch[ND_MAX * ND_MAX]; /* 32 KB on the stack, once per initialization */
    int j, b;
    if (I(VR_nx) < 1 || I(VR_nx) > NX_MAX)
        return "nx must be in 1..32 (the estimator has 32 state slots)";
    if (I(VR_nb) < 2 || I(VR_nb) > NB_MAX) return "nb must be in 2..16 (the plan's block slots)";
    if (!(R(VR_sample_time) > 0.0)) return "sample_time must be > 0";
    for (j = 0; j < NU; ++j) {
        if (R(DELTA[j]) >= R(FS[j])) return "delta_j >= F_s_j: a band would reach 0 N (slack)";
        if (!(R(VR_u0 + (unsigned)j) >= R(FS[j]) - R(DELTA[j]) &&
              R(VR_u0 + (unsigned)j) <= R(FS[j]) + R(DELTA[j])))
            return "u0_j must lie inside the band [F_s_j - delta_j, F_s_j + delta_j]";
    }
    if (!(R(VR_tension_meas_max) > R(VR_tension_meas_min)))
        return "tension_meas_max must exceed tension_meas_min";
    for (b = 0; b < I(VR_nb); ++b)
        if (I(VR_block_len + (unsigned)b) < 1) return "block_len must be >= 1 for every block in use";
    if (!cholesky(m, NU * I(VR_nb), scratch))
        return "H (its first 4 nb rows and columns) must be symmetric positive definite";
    return 0;
}

/* Every input finite and credible? (Comparisons written so that NaN fails them.) */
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

static double lo_band(const ModelInstance *m, int j) { return R(FS[j]) - R(DELTA[j]); }
static double hi_band(const ModelInstance *m, int j) { return R(FS[j]) + R(DELTA[j]); }

/* The safe command (fault = 1): the operating point u0, clamped into the band (see
 * MtapsPositioner: the design's DC, independent of every input). */
static double safe_command(const ModelInstance *m, int j) {
    return clamp(R(VR_u0 + (unsigned)j), lo_band(m, j), hi_band(m, j));
}

/* The plan's command of tagline j (deviation) for the step `age` steps after its first. */
static double planned(const ModelInstance *m, int j, int age) {
    const int nb = blocks(m);
    int b, end = 0;
    for (b = 0; b < nb; ++b) {
        end += I(VR_block_len + (unsigned)b);
        if (age < end) break;
    }
    if (b >= nb) b = nb - 1;
    return PLAN(NU * b + j);
}

void model_calculate(ModelInstance *m) {
    int j;
    for (j = 0; j < NU; ++j) {
        const double lo = lo_band(m, j), hi = hi_band(m, j), safe = safe_command(m, j);
        double cmd = safe;
        if (!I(VR_fault) && I(VR_qp_status) >= 0) {
            const double u = R(VR_u0 + (unsigned)j) + planned(m, j, I(VR_plan_age));
            cmd = clamp(isfinite(u) ? u : safe, lo, hi);
        }
        if (R(VR_transfer_left) > 0.0 && R(VR_transfer_s) > 0.0) {
            const double w = clamp(R(VR_transfer_left) / R(VR_transfer_s), 0.0, 1.0);
            const double from = R(VR_ramp_from + (unsigned)j);
            if (isfinite(from)) cmd = clamp(cmd + w * (from - cmd), lo, hi);
        }
        R(CMD[j]) = cmd;
    }
}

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
    for (i = 0; i < ND_MAX; ++i) PLAN(i) = 0.0;
    I(VR_plan_age) = 0;
    I(VR_qp_status) = -1;
    I(VR_qp_iterations) = 0;
}

/* x <- Ae x + Be [y - y0; u - u0]; 0 if the result is not finite (x then unchanged). */
static int estimate(ModelInstance *m) {
    const int n = states(m);
    double e[NE], xn[NX_MAX];
    int i, k, ok = 1;
    for (k = 0; k < NY; ++k) e[k] = R(Y[k]) - R(VR_y0 + (unsigned)k);
    for (k = 0; k < NU; ++k) e[NY + k] = R(CMD[k]) - R(VR_u0 + (unsigned)k);
    for (i = 0; i < n; ++i) {
        double s = 0.0;
        for (k = 0; k < n; ++k) s += AE(i, k) * X(k);
        for (k = 0; k < NE; ++k) s += BE(i, k) * e[k];
        xn[i] = s;
        ok &= isfinite(s) != 0;
    }
    if (!ok) return 0;
    for (i = 0; i < n; ++i) X(i) = xn[i];
    return 1;
}

/* The QP's row bounds (before scaling) for the present command p (deviations). */
static void row_bounds(ModelInstance *m, const double *p, double *lo, double *hi) {
    const MpcWork *wk = work_of(m);
    const double du = R(VR_du_max);
    int i;
    for (i = 0; i < wk->nd; ++i) {
        const int j = i % NU;
        const double u0 = R(VR_u0 + (unsigned)j);
        lo[i] = lo_band(m, j) - u0;
        hi[i] = hi_band(m, j) - u0;
        if (i < NU) { /* the first block: also within du_max of the command now */
            lo[i] = p[j] - du > lo[i] ? p[j] - du : lo[i];
            hi[i] = p[j] + du < hi[i] ? p[j] + du : hi[i];
        }
    }
    for (i = 0; i < wk->ng; ++i) lo[wk->nd + i] = -du, hi[wk->nd + i] = du;
}

/* Solve this step's QP into the plan; the DAQP exit flag (> 0: solved). */
static int solve(ModelInstance *m) {
    MpcWork *wk = work_of(m);
    DAQPWorkspace *w = &wk->w;
    const int nd = wk->nd, mm = nd + wk->ng, n = states(m);
    double f[ND_MAX], p[NU], lo[M_MAX], hi[M_MAX];
    int i, j, flag;
    for (j = 0; j < NU; ++j) p[j] = R(CMD[j]) - R(VR_u0 + (unsigned)j);
    for (i = 0; i < nd; ++i) {
        double s = 0.0;
        for (j = 0; j < n; ++j) s += FM(i, j) * X(j);
        for (j = 0; j < NU; ++j) s += GM(i, j) * p[j];
        f[i] = s;
    }
    /* v = R^-T f with R^-1 = diag(1 / scaling) * rinv (DAQP's daqp_update_v) */
    for (i = 0; i < nd; ++i) {
        double s = 0.0;
        for (j = 0; j <= i; ++j) s += wk->rinv[packed(j, i, nd)] * f[j] / wk->scaling[j];
        wk->v[i] = s;
    }
    /* d = b scaled + (row) . v (DAQP's daqp_update_d) */
    row_bounds(m, p, lo, hi);
    for (i = 0; i < mm; ++i) {
        double s = 0.0;
        if (i < nd) {
            for (j = i; j < nd; ++j) s += wk->rinv[packed(i, j, nd)] * wk->v[j];
        } else {
            for (j = 0; j < nd; ++j) s += wk->M[(i - nd) * nd + j] * wk->v[j];
        }
        wk->dupper[i] = hi[i] * wk->scaling[i] + s;
        wk->dlower[i] = lo[i] * wk->scaling[i] + s;
    }
    w->reuse_ind = 0;
    w->sing_ind = DAQP_EMPTY_IND;
    flag = daqp_ldp(w);
    I(VR_qp_iterations) = w->iterations;
    if (flag > 0) {
        ldp2qp_solution(w);
        for (i = 0; i < nd; ++i) flag = isfinite(w->x[i]) ? flag : -100;
    }
    if (flag > 0) {
        for (i = 0; i < nd; ++i) PLAN(i) = w->x[i];
        for (; i < ND_MAX; ++i) PLAN(i) = 0.0;
    } else {
        cold_start(wk);
    }
    return flag;
}

static int fail(ModelInstance *m, double t, double h, const char *what) {
    if (!I(VR_fault))
        core_log(m, CORE_WARNING, "t = %g s: %s: fault, x and the plan reset, safe command clamp(u0)", t, what);
    advance_ramp(m, 1, h);
    reset_state(m);
    return 0;
}

int model_step(ModelInstance *m, double t, double h) {
    const double ts = R(VR_sample_time);
    if (!(fabs(h - ts) <= 1e-9 * ts)) {
        core_log(m, CORE_ERROR,
                 "%sDoStep: step size h = %.17g s at t = %g s differs from sample_time = %.17g s "
                 "(the controller is designed for one sample time)",
                 m->api, h, t, ts);
        return 1;
    }
    if (!m->private_valid) {
        if (!setup(m)) {
            core_log(m, CORE_ERROR, "%sDoStep: H is not positive definite", m->api);
            return 1;
        }
        m->private_valid = 1;
    }
    if (!inputs_valid(m)) return fail(m, t, h, "non-finite or implausible input");
    if (!estimate(m)) return fail(m, t, h, "estimator state not finite");
    if (solve(m) > 0) {
        I(VR_qp_status) = 1;
        I(VR_plan_age) = 0;
    } else {
        I(VR_qp_status) = I(VR_qp_status) >= 0 && !I(VR_fault) ? 0 : -1;
        if (I(VR_plan_age) < 1000000000) I(VR_plan_age) += 1;
    }
    advance_ramp(m, 0, h);
    return 0;
}
