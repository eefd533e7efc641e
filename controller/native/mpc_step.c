/* One LTV-MPC step in C (mpc_step.h), the same operations in the same order as
 * controller.mpc.LTVMPC with the native kernel and DAQP, so that the two give the same
 * commands. All memory is allocated by mpc_create; a step allocates nothing. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "common.h"
#include "mpc_kernel.h"
#include "mpc_step.h"
#include "qp_daqp.h"

#define TOL 1e-9 /* saturation flags: within this of the bound */

struct mpc_ctrl {
    mpc_settings set;
    mpc_kernel k;
    qp_dense qp;
    double *block;                /* every buffer below, one allocation */
    double *input, *output, *kin; /* records; the kernel's inputs (9 + delay) */
    double *t_ref, *s_ref, *ref;  /* np, np, (np, 4) */
    double *th, *e, *h, *f, *work, *plan, *sent;
    double pole, u_prev, delta_wheel, s_last;
    int has_s_last, plan_pos, n_soft, lat_channel[2];
    long steps, failures;
};

static int settings_ok(const mpc_settings *s) {
    const double *pos[] = {&s->T, &s->r, &s->rho, &s->delta_max, &s->ddelta_max, &s->eps_max,
                           &s->e_lat_max, &s->e_phi_max, &s->v_min, &s->primal_tol, &s->m,
                           &s->iz, &s->mu};
    for (size_t i = 0; i < sizeof pos / sizeof pos[0]; i++)
        if (!(*pos[i] > 0.0)) return 0; /* also refuses NaN */
    return s->np >= 1 && s->nc >= 1 && s->nc <= s->np && s->delay_steps >= 0 &&
           s->iter_limit >= 1 && s->q_phi >= 0.0 && s->q_lat >= 0.0 &&
           s->actuator_tau >= 0.0 && isfinite(s->T) && isfinite(s->actuator_tau) &&
           s->tyre_shape > 1.0 && s->tyre_shape < 2.0;
}

/* the QP's fixed rows: increment and slack bounds, command rows, the slack columns */
static void fixed_rows(mpc_ctrl *c) {
    int nc = c->set.nc, np = c->set.np, n = nc + 1;
    qp_dense *q = &c->qp;
    for (int j = 0; j < nc; j++) {
        q->lower[j] = -c->set.ddelta_max;
        q->upper[j] = c->set.ddelta_max;
        for (int i = 0; i <= j; i++) q->A[j * n + i] = 1.0; /* u_prev + sum du_i, i <= j */
    }
    q->lower[nc] = 0.0;
    for (int ch = 0; ch < c->n_soft; ch++) {
        int up = 2 * nc + 1 + 2 * ch * np, lo = up + np;
        for (int s = 0; s < np; s++) {
            q->lower[up + s] = -INFINITY;
            q->upper[lo + s] = INFINITY;
            q->A[(up - n + s) * n + nc] = -1.0;
            q->A[(lo - n + s) * n + nc] = 1.0;
        }
    }
}

/* the kernel's settings and buffers (controller/native_kernel.py NativeKernel does the same) */
static void bind_kernel(mpc_ctrl *c) {
    const mpc_settings *s = &c->set;
    mpc_kernel *k = &c->k;
    k->in = c->kin;
    k->ref = c->ref;
    k->th = c->th;
    k->e = c->e;
    k->h = c->h;
    k->f = c->f;
    k->lower = c->qp.lower;
    k->upper = c->qp.upper;
    k->work = c->work;
    k->T = s->T;
    k->tau = s->actuator_tau;
    k->pole = c->pole;
    k->v_min = s->v_min;
    k->m = s->m;
    k->iz = s->iz;
    k->ccf = s->ccf;
    k->ccr = s->ccr;
    k->lf = s->lf;
    k->lr = s->lr;
    k->sgn = s->front_force_x_sign;
    k->fx_long = s->fx_long;
    double weight = s->mu * s->m * G_ACCEL / (s->lf + s->lr); /* axle peaks: mu times the loads */
    k->peak_f = weight * s->lr;
    k->peak_r = weight * s->lf;
    k->shape = s->tyre_shape;
    k->q2_phi = 2.0 * s->q_phi;
    k->q2_lat = 2.0 * s->q_lat;
    k->r2 = 2.0 * s->r;
    k->delta_max = s->delta_max;
    k->eps_max = s->eps_max;
    k->np = s->np;
    k->nc = s->nc;
    k->delay = s->delay_steps;
    k->zoh = s->zoh;
    k->path_mode = s->path_mode;
    k->n_soft = c->n_soft;
    for (int ch = 0; ch < c->n_soft; ch++) {
        k->channel[ch] = c->lat_channel[ch];
        k->bound[ch] = c->lat_channel[ch] ? s->e_lat_max : s->e_phi_max;
    }
    k->row_angle = s->nc + 1;
    k->row_eps = s->nc;
    k->row_soft = 2 * s->nc + 1;
}

mpc_ctrl *mpc_create(const mpc_settings *s) {
    if (!settings_ok(s)) return NULL;
    mpc_ctrl *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->set = *s;
    int np = s->np, nc = s->nc, d = s->delay_steps;
    if (isfinite(s->e_lat_max)) c->lat_channel[c->n_soft++] = 1; /* QP order: lateral, yaw */
    if (isfinite(s->e_phi_max)) c->lat_channel[c->n_soft++] = 0;
    size_t sizes[] = {MPC_IN_N, MPC_OUT_N + nc, 9 + d, np, np, 4 * np, 2 * np * nc, 2 * np,
                      nc * nc, nc, MPC_KERNEL_WORK(np, nc), nc, d + 1};
    double **bufs[] = {&c->input, &c->output, &c->kin, &c->t_ref, &c->s_ref, &c->ref, &c->th,
                       &c->e, &c->h, &c->f, &c->work, &c->plan, &c->sent};
    size_t total = 0;
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) total += sizes[i];
    c->block = calloc(total, sizeof(double));
    int m = 2 * nc + 1 + 2 * c->n_soft * np;
    if (!c->block || qp_dense_init(&c->qp, nc + 1, m, s->primal_tol, s->iter_limit) != 0) {
        mpc_free(c);
        return NULL;
    }
    double *p = c->block;
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        *bufs[i] = p;
        p += sizes[i];
    }
    for (int k = 0; k < np; k++) c->t_ref[k] = (double)(k + 1 + d) * s->T;
    c->pole = s->actuator_tau > 0.0 ? exp(-s->T / s->actuator_tau) : 0.0;
    fixed_rows(c);
    bind_kernel(c);
    mpc_reset(c);
    return c;
}

/* c's settings with the tuning t in *out; whether they are valid (corridors as built) */
static int tuned(const mpc_ctrl *c, const mpc_tuning *t, mpc_settings *out) {
    mpc_settings s = c->set;
    s.q_phi = t->q_phi;
    s.q_lat = t->q_lat;
    s.r = t->r;
    s.rho = t->rho;
    s.delta_max = t->delta_max;
    s.ddelta_max = t->ddelta_max;
    s.eps_max = t->eps_max;
    s.e_lat_max = t->e_lat_max;
    s.e_phi_max = t->e_phi_max;
    *out = s;
    return settings_ok(&s) && isfinite(s.e_lat_max) == isfinite(c->set.e_lat_max) &&
           isfinite(s.e_phi_max) == isfinite(c->set.e_phi_max);
}

int mpc_tuning_ok(const mpc_ctrl *c, const mpc_tuning *t) {
    mpc_settings s;
    return tuned(c, t, &s);
}

int mpc_tune(mpc_ctrl *c, const mpc_tuning *t) {
    mpc_settings s;
    if (!tuned(c, t, &s)) return -1;
    c->set = s;
    fixed_rows(c); /* both rewrite what depends on the settings, nothing else */
    bind_kernel(c);
    return 0;
}

void mpc_free(mpc_ctrl *c) {
    if (!c) return;
    qp_dense_free(&c->qp);
    free(c->block);
    free(c);
}

void mpc_reset(mpc_ctrl *c) {
    c->failures = c->steps = 0;
    c->u_prev = c->delta_wheel = 0.0;
    memset(c->sent, 0, sizeof(double) * (c->set.delay_steps + 1));
    memset(c->plan, 0, sizeof(double) * c->set.nc);
    c->plan_pos = 0;
    c->has_s_last = 0;
    c->s_last = 0.0;
}

/* the MPC_GIVEN_* bits of the input record (none if the field holds anything else) */
static int given_bits(const double *in) {
    double g = in[MPC_IN_GIVEN];
    return g >= 0.0 && g <= 7.0 ? (int)g : 0;
}

/* checked inputs (the wheel angle only where the actuator model uses it); 0 or the reason
 * they are refused */
static int check_input(const double *in, int uses_wheel) {
    int given = given_bits(in);
    for (int i = 0; i < 6; i++)
        if (!isfinite(in[MPC_IN_STATE + i])) return MPC_BAD_STATE;
    if (!(in[MPC_IN_STATE + 1] > 0.0)) return MPC_BAD_SPEED;
    if ((given & MPC_GIVEN_S0) && !isfinite(in[MPC_IN_S0])) return MPC_BAD_S0;
    if ((given & MPC_GIVEN_DELTA_PREV) && !isfinite(in[MPC_IN_DELTA_PREV]))
        return MPC_BAD_DELTA_PREV;
    if (uses_wheel && (given & MPC_GIVEN_WHEEL) && !isfinite(in[MPC_IN_WHEEL]))
        return MPC_BAD_WHEEL;
    return MPC_OK;
}

/* the output record of a step that applies `delta` after the increment du */
static void record(mpc_ctrl *c, double delta, double du, int flag, int solved, int iterations,
                   double slack, double s0) {
    const mpc_settings *s = &c->set;
    double *out = c->output;
    out[MPC_OUT_DELTA] = delta;
    out[MPC_OUT_DU] = du;
    out[MPC_OUT_QP_FLAG] = flag;
    out[MPC_OUT_SOLVED] = solved;
    out[MPC_OUT_ITERATIONS] = iterations;
    out[MPC_OUT_SLACK] = slack;
    out[MPC_OUT_SATURATED] = fabs(delta) >= s->delta_max - TOL;
    out[MPC_OUT_RATE_SATURATED] = fabs(du) >= s->ddelta_max - TOL;
    out[MPC_OUT_S0] = s0;
    memcpy(out + MPC_OUT_N, c->plan, sizeof(double) * s->nc);
}

/* the QP of this step from the kernel's data, solved; returns DAQP's flag and whether the
 * solution is usable (finite) in *ok */
static int solve_qp(mpc_ctrl *c, double scale, int *iterations, int *ok) {
    const mpc_settings *s = &c->set;
    int nc = s->nc, np = s->np, n = nc + 1;
    qp_dense *q = &c->qp;
    for (int i = 0; i < nc; i++) memcpy(q->H + i * n, c->h + i * nc, sizeof(double) * nc);
    q->H[nc * n + nc] = 2.0 * s->rho * scale;
    memcpy(q->f, c->f, sizeof(double) * nc);
    for (int ch = 0; ch < c->n_soft; ch++) { /* both row sets of the channel: its Theta */
        const double *theta = c->lat_channel[ch] ? c->th + np * nc : c->th;
        double *rows = q->A + (nc + 2 * ch * np) * n;
        for (int r = 0; r < 2 * np; r++) memcpy(rows + r * n, theta + (r % np) * nc,
                                                sizeof(double) * nc);
    }
    int flag = qp_dense_solve(q, iterations);
    double sq = 0.0;
    for (int i = 0; i < n; i++) sq += q->x[i] * q->x[i];
    *ok = flag == 1 && isfinite(sq);
    return flag;
}

/* accept the solution or fall back on the previous plan; the move clipped into the bounds;
 * the commands in flight and the actuator model advanced */
static void apply(mpc_ctrl *c, int flag, int ok, int iterations, double u_prev, double wheel,
                  double s0) {
    const mpc_settings *s = &c->set;
    int nc = s->nc, d = s->delay_steps;
    double slack = 0.0;
    if (ok) {
        memcpy(c->plan, c->qp.x, sizeof(double) * nc);
        slack = py_max(c->qp.x[nc], 0.0);
    } else { /* the rest of the previous plan, then zeros */
        c->failures++;
        int rest = nc - c->plan_pos;
        memmove(c->plan, c->plan + c->plan_pos, sizeof(double) * rest);
        memset(c->plan + rest, 0, sizeof(double) * (nc - rest));
    }
    c->plan_pos = 1;
    double du = clip(c->plan[0], -s->ddelta_max, s->ddelta_max);
    double delta = u_prev + du;
    if (fabs(delta) > s->delta_max) {
        delta = copysign(s->delta_max, delta);
        du = clip(delta - u_prev, -s->ddelta_max, s->ddelta_max);
    }
    c->u_prev = delta;
    double acting = delta;
    if (d > 0) { /* the oldest command in flight reaches the plant, this one joins the queue */
        acting = c->sent[0];
        memmove(c->sent, c->sent + 1, sizeof(double) * (d - 1));
        c->sent[d - 1] = delta;
    }
    c->delta_wheel = c->pole * wheel + (1.0 - c->pole) * acting;
    c->steps++;
    record(c, delta, du, flag, ok, iterations, slack, s0);
}

int mpc_step(mpc_ctrl *c, const path_data *path) {
    double t0 = clock_s();
    const mpc_settings *s = &c->set;
    const double *in = c->input;
    int np = s->np, d = s->delay_steps, given = given_bits(in);
    int code = check_input(in, s->actuator_tau > 0.0);
    if (code != MPC_OK) { /* hold the last command */
        double held = clip(c->u_prev, -s->delta_max, s->delta_max);
        record(c, held, 0.0, 0, 0, 0, 0.0, NAN);
        c->output[MPC_OUT_SOLVE_TIME] = 0.0;
        c->output[MPC_OUT_STEP_TIME] = clock_s() - t0;
        return code;
    }
    const double *x = in + MPC_IN_STATE;
    double s0 = (given & MPC_GIVEN_S0) ? in[MPC_IN_S0]
                                       : path_project(path, x[5], x[4], c->has_s_last,
                                                      c->s_last, NULL);
    c->s_last = s0;
    c->has_s_last = 1;
    if (given & MPC_GIVEN_DELTA_PREV) c->u_prev = in[MPC_IN_DELTA_PREV];
    double u_prev = clip(c->u_prev, -s->delta_max, s->delta_max);
    double acting = d > 0 ? c->sent[0] : u_prev; /* the command the plant holds now */
    double wheel = acting; /* an ideal actuator: the wheel holds it */
    if (s->actuator_tau > 0.0)
        wheel = (given & MPC_GIVEN_WHEEL) ? in[MPC_IN_WHEEL] : c->delta_wheel;
    for (int k = 0; k < np; k++) c->s_ref[k] = s0 + x[1] * c->t_ref[k]; /* true speed */
    path_sample(path, c->s_ref, np, c->ref);
    memcpy(c->kin, x, sizeof(double) * 6);
    c->kin[6] = wheel;
    c->kin[7] = acting;
    c->kin[8] = u_prev;
    memcpy(c->kin + 9, c->sent, sizeof(double) * d);
    double scale = mpc_kernel_run(&c->k);
    int iterations, ok;
    double t_solve = clock_s();
    int flag = solve_qp(c, scale, &iterations, &ok);
    double solve_time = clock_s() - t_solve;
    apply(c, flag, ok, iterations, u_prev, wheel, s0);
    c->output[MPC_OUT_SOLVE_TIME] = solve_time;
    c->output[MPC_OUT_STEP_TIME] = clock_s() - t0;
    return MPC_OK;
}

void mpc_views_of(mpc_ctrl *c, mpc_views *v) {
    v->input = c->input;
    v->output = c->output;
    v->plan = c->plan;
    v->ref = c->ref;
    v->th = c->th;
    v->e = c->e;
    v->h = c->h;
    v->f = c->f;
    v->qp_h = c->qp.H;
    v->qp_f = c->qp.f;
    v->qp_a = c->qp.A;
    v->lower = c->qp.lower;
    v->upper = c->qp.upper;
    v->qp_x = c->qp.x;
    v->n = c->qp.n;
    v->m = c->qp.m;
}

long mpc_steps(const mpc_ctrl *c) { return c->steps; }
long mpc_failures(const mpc_ctrl *c) { return c->failures; }
int mpc_delay(const mpc_ctrl *c) { return c->set.delay_steps; }

void mpc_horizons(const mpc_ctrl *c, int *np, int *nc) {
    *np = c->set.np;
    *nc = c->set.nc;
}

double mpc_wheel_next(const mpc_ctrl *c) {
    if (c->set.actuator_tau > 0.0) return c->delta_wheel;
    return c->set.delay_steps > 0 ? c->sent[0] : c->u_prev;
}

void mpc_export_state(const mpc_ctrl *c, double *state) {
    state[MPC_STATE_U_PREV] = c->u_prev;
    state[MPC_STATE_WHEEL] = c->delta_wheel;
    state[MPC_STATE_S_LAST] = c->s_last;
    state[MPC_STATE_HAS_S] = c->has_s_last;
    memcpy(state + MPC_STATE_SENT, c->sent, sizeof(double) * c->set.delay_steps);
}

/* continue from another controller's command, wheel angle, progress and commands in flight */
static void hand_over(mpc_ctrl *c, double u_prev, double wheel, double s_last, int has_s_last,
                      const double *sent) {
    c->u_prev = u_prev;
    c->delta_wheel = wheel;
    c->s_last = s_last;
    c->has_s_last = has_s_last;
    memmove(c->sent, sent, sizeof(double) * c->set.delay_steps);
    memset(c->plan, 0, sizeof(double) * c->set.nc);
    c->plan_pos = 0;
}

void mpc_import_state(mpc_ctrl *c, const double *state) {
    hand_over(c, state[MPC_STATE_U_PREV], state[MPC_STATE_WHEEL], state[MPC_STATE_S_LAST],
              state[MPC_STATE_HAS_S] != 0.0, state + MPC_STATE_SENT);
}

int mpc_take_over(mpc_ctrl *c, const mpc_ctrl *other) {
    if (other->set.delay_steps != c->set.delay_steps) return -1;
    hand_over(c, other->u_prev, other->delta_wheel, other->s_last, other->has_s_last,
              other->sent);
    return 0;
}
