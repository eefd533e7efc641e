/* One LTV-MPC step from the sampled reference to the QP data (controller/native_kernel.py).
 *
 * Mirrors the NumPy path of controller/mpc.py operation by operation: the reference branch of
 * the yaw, linearisation of the bicycle model (controller/model.py), Euler or zero-order-hold
 * discretisation with the optional first-order actuator (controller/actuator.py,
 * controller/discretize.py), prediction over the commands in flight, the condensed free
 * response and Markov parameters (controller/prediction.py, here by plain recursion instead of
 * doubling), the Theta rows and free-response errors of both outputs, the scaled cost (H, f)
 * and this step's bounds. No allocation; every buffer belongs to the caller (mpc_kernel.h). */
#include <string.h>

#include "common.h"
#include "mpc_kernel.h"

#define NV 6 /* vehicle states: ydot, xdot, phi, phidot, Y, X */
#define NMAX 7 /* with the actuator state */
#define PHI 2
#define YPOS 4
#define XPOS 5

/* force of one axle at slip angle alpha and its slope: stiffness k, peak force (inf: linear),
 * shape factor (controller/tyres.py axle_force) */
static double axle_force(double alpha, double k, double peak, double shape, double *slope) {
    if (isinf(peak)) {
        *slope = k;
        return k * alpha;
    }
    double b = k / (shape * peak), x = b * alpha, angle = shape * atan(x);
    *slope = peak * cos(angle) * shape * b / (1.0 + x * x);
    return peak * sin(angle);
}

/* F, dF/dx (row-major 6x6), dF/ddelta of the bicycle model (controller/model.py) */
static void bicycle(const mpc_kernel *k, const double *x, double d, double *f, double *jx,
                    double *ju) {
    double vy = x[0], vx = x[1], phi = x[2], r = x[3];
    double m = k->m, iz = k->iz, lf = k->lf, lr = k->lr, sgn = k->sgn;
    double inv_vx = 1.0 / vx, inv_vx2 = inv_vx * inv_vx;
    double af = d - (vy + lf * r) * inv_vx, ar = (lr * r - vy) * inv_vx;
    double kf, kr;
    double fyf = axle_force(af, 2.0 * k->ccf, k->peak_f, k->shape, &kf);
    double fyr = axle_force(ar, 2.0 * k->ccr, k->peak_r, k->shape, &kr);
    double c = cos(phi), s = sin(phi);
    f[0] = -vx * r + (fyf + fyr) / m;
    f[1] = vy * r + (k->fx_long + sgn * fyf * d) / m;
    f[2] = r;
    f[3] = (lf * fyf - lr * fyr) / iz;
    f[4] = vx * s + vy * c;
    f[5] = vx * c - vy * s;
    double daf_dvy = -inv_vx, daf_dvx = (vy + lf * r) * inv_vx2, daf_dr = -lf * inv_vx;
    double dar_dvy = -inv_vx, dar_dvx = -(lr * r - vy) * inv_vx2, dar_dr = lr * inv_vx;
    /* d(Fyf delta)/d delta: kf (af + d) with linear tyres, in the order of the paper's model */
    double dfd = isinf(k->peak_f) ? kf * (af + d) : kf * d + fyf;
    double row[NV][NV] = {
        {(kf * daf_dvy + kr * dar_dvy) / m, -r + (kf * daf_dvx + kr * dar_dvx) / m, 0.0,
         -vx + (kf * daf_dr + kr * dar_dr) / m, 0.0, 0.0},
        {r + sgn * kf * daf_dvy * d / m, sgn * kf * daf_dvx * d / m, 0.0,
         vy + sgn * kf * daf_dr * d / m, 0.0, 0.0},
        {0.0, 0.0, 0.0, 1.0, 0.0, 0.0},
        {(lf * kf * daf_dvy - lr * kr * dar_dvy) / iz, (lf * kf * daf_dvx - lr * kr * dar_dvx) / iz,
         0.0, (lf * kf * daf_dr - lr * kr * dar_dr) / iz, 0.0, 0.0},
        {c, s, vx * c - vy * s, 0.0, 0.0, 0.0},
        {-s, c, -vx * s - vy * c, 0.0, 0.0, 0.0},
    };
    memcpy(jx, row, sizeof row);
    ju[0] = kf / m;
    ju[1] = sgn * dfd / m;
    ju[2] = 0.0;
    ju[3] = lf * kf / iz;
    ju[4] = 0.0;
    ju[5] = 0.0;
}

/* c = f0 - jx x0 - ju u0 (n states, jx row-major n x n) */
static void affine_offset(int n, const double *f0, const double *jx, const double *ju,
                          const double *x0, double u0, double *c) {
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++) acc += jx[i * n + j] * x0[j];
        c[i] = f0[i] - acc - ju[i] * u0;
    }
}

static void matmul(int n, const double *a, const double *b, double *out) {
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double acc = 0.0;
            for (int l = 0; l < n; l++) acc += a[i * n + l] * b[l * n + j];
            out[i * n + j] = acc;
        }
}

/* exp(m) for n <= NMAX + 2: Taylor degree 8 after scaling the 1-norm to <= 1/8, then squaring
 * (controller/discretize.py expm_small) */
static void expm_small(int n, const double *m, double *e) {
    double norm = 0.0, x[(NMAX + 2) * (NMAX + 2)], t[(NMAX + 2) * (NMAX + 2)];
    for (int j = 0; j < n; j++) {
        double col = 0.0;
        for (int i = 0; i < n; i++) col += fabs(m[i * n + j]);
        if (col > norm) norm = col;
    }
    int s = 0;
    if (norm > 0.125) {
        s = (int)ceil(log2(norm * 8.0));
        if (s < 0) s = 0;
    }
    double scale = pow(0.5, s);
    for (int i = 0; i < n * n; i++) x[i] = m[i] * scale;
    for (int i = 0; i < n * n; i++) e[i] = x[i] * 0.125;
    for (int i = 0; i < n; i++) e[i * n + i] += 1.0;
    for (int kk = 7; kk >= 1; kk--) {
        matmul(n, x, e, t);
        double inv = 1.0 / kk;
        for (int i = 0; i < n * n; i++) e[i] = t[i] * inv;
        for (int i = 0; i < n; i++) e[i * n + i] += 1.0;
    }
    for (int q = 0; q < s; q++) {
        matmul(n, e, e, t);
        memcpy(e, t, sizeof(double) * n * n);
    }
}

/* (A, B, d) of the discrete model with n = 6 or 7 states (controller/actuator.py) */
static int discrete_model(const mpc_kernel *k, const double *x, double wheel, double acting,
                          double *a, double *b, double *d) {
    double f0[NV], jx[NV * NV], ju[NV], c[NMAX];
    int n = k->tau > 0.0 ? NV + 1 : NV;
    bicycle(k, x, wheel, f0, jx, ju);
    if (!k->zoh) { /* Euler on the vehicle rows; the actuator row exact */
        affine_offset(NV, f0, jx, ju, x, wheel, c);
        memset(a, 0, sizeof(double) * n * n);
        for (int i = 0; i < NV; i++) {
            for (int j = 0; j < NV; j++) a[i * n + j] = jx[i * NV + j] * k->T;
            a[i * n + i] += 1.0;
            b[i] = ju[i] * k->T;
            d[i] = c[i] * k->T;
        }
        if (n > NV) {
            for (int i = 0; i < NV; i++) a[i * n + NV] = b[i];
            for (int i = 0; i < NV; i++) b[i] = 0.0;
            a[NV * n + NV] = k->pole;
            b[NV] = 1.0 - k->pole;
            d[NV] = 0.0;
        }
        return n;
    }
    /* ZOH: exp(T [[J, Ju, c], [0, 0, 0], [0, 0, 0]]) */
    double j7[NMAX * NMAX], ju7[NMAX], f7[NMAX], x7[NMAX], u0;
    int w = n + 2;
    double mm[(NMAX + 2) * (NMAX + 2)], e[(NMAX + 2) * (NMAX + 2)];
    memset(j7, 0, sizeof j7);
    for (int i = 0; i < NV; i++) {
        for (int j = 0; j < NV; j++) j7[i * n + j] = jx[i * NV + j];
        ju7[i] = ju[i];
        f7[i] = f0[i];
        x7[i] = x[i];
    }
    if (n > NV) {
        for (int i = 0; i < NV; i++) {
            j7[i * n + NV] = ju[i];
            ju7[i] = 0.0;
        }
        j7[NV * n + NV] = -1.0 / k->tau;
        ju7[NV] = 1.0 / k->tau;
        f7[NV] = (acting - wheel) / k->tau;
        x7[NV] = wheel;
        u0 = acting;
    } else {
        u0 = wheel;
    }
    affine_offset(n, f7, j7, ju7, x7, u0, c);
    memset(mm, 0, sizeof mm);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) mm[i * w + j] = j7[i * n + j] * k->T;
        mm[i * w + n] = ju7[i] * k->T;
        mm[i * w + n + 1] = c[i] * k->T;
    }
    expm_small(w, mm, e);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) a[i * n + j] = e[i * w + j];
        b[i] = e[i * w + n];
        d[i] = e[i * w + n + 1];
    }
    return n;
}

/* y = A x + B u + d, n states (y may not alias x) */
static void affine_step(int n, const double *a, const double *b, const double *d,
                        const double *x, double u, double *y) {
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++) acc += a[i * n + j] * x[j];
        y[i] = acc + b[i] * u + d[i];
    }
}

/* The state the plan starts from (yaw on the reference's branch, speed floored, the commands
 * in flight applied), the free response (du = 0: u_prev held) in free_x and the Markov
 * parameters of the increment form in markov */
static void predict(const mpc_kernel *k, double *free_x, double *markov) {
    const int np = k->np;
    const double *in = k->in;
    double x[NMAX], a[NMAX * NMAX], b[NMAX], d[NMAX], zero[NMAX] = {0.0};
    double wheel = in[6], acting = in[7], u_prev = in[8];

    memcpy(x, in, sizeof(double) * NV);
    double phi0 = k->ref[2]; /* the yaw on the reference's branch */
    x[PHI] = phi0 + wrap_angle(x[PHI] - phi0);
    if (x[1] < k->v_min) x[1] = k->v_min;
    int n = discrete_model(k, x, wheel, acting, a, b, d);
    if (n > NV) x[NV] = wheel;
    for (int i = 0; i < k->delay; i++) { /* commands in flight reach the plant first */
        double y[NMAX];
        affine_step(n, a, b, d, x, in[9 + i], y);
        memcpy(x, y, sizeof(double) * n);
    }
    memcpy(free_x, x, sizeof(double) * n);
    for (int s = 1; s <= np; s++)
        affine_step(n, a, b, d, free_x + (s - 1) * NMAX, u_prev, free_x + s * NMAX);
    memcpy(markov, b, sizeof(double) * n);
    for (int s = 1; s < np; s++)
        affine_step(n, a, b, zero, markov + (s - 1) * NMAX, 1.0, markov + s * NMAX);
}

/* Theta rows and free-response errors: yaw, then lateral (path: cross-track; paper: Y) */
static void outputs(const mpc_kernel *k, const double *free_x, const double *markov) {
    const int np = k->np, nc = k->nc;
    double *th_phi = k->th, *th_lat = k->th + np * nc, *e_phi = k->e, *e_lat = k->e + np;
    for (int s = 0; s < np; s++) {
        const double *r = k->ref + 4 * s, *fr = free_x + (s + 1) * NMAX;
        double cr = cos(r[2]), sr = sin(r[2]);
        for (int j = 0; j < nc; j++) {
            if (j > s) { /* move j acts from step j + 1 on */
                th_phi[s * nc + j] = th_lat[s * nc + j] = 0.0;
                continue;
            }
            const double *mk = markov + (s - j) * NMAX;
            th_phi[s * nc + j] = mk[PHI];
            th_lat[s * nc + j] = k->path_mode ? cr * mk[YPOS] - sr * mk[XPOS] : mk[YPOS];
        }
        e_phi[s] = fr[PHI] - r[2];
        e_lat[s] = k->path_mode ? cr * (fr[YPOS] - r[1]) - sr * (fr[XPOS] - r[0])
                                : fr[YPOS] - r[1];
    }
}

/* cost 0.5 z'Hz + f'z: H = Theta' 2Q Theta + 2r I, f = Theta' 2Q e, scaled by 1 / max diag;
 * returns the scale. th_w: scratch for the weighted Theta */
static double cost(const mpc_kernel *k, double *th_w) {
    const int np = k->np, nc = k->nc, rows = 2 * np;
    double *h = k->h, *f = k->f;
    for (int s = 0; s < rows; s++) {
        double q = s < np ? k->q2_phi : k->q2_lat;
        for (int j = 0; j < nc; j++) th_w[s * nc + j] = q * k->th[s * nc + j];
    }
    /* the upper triangle, mirrored after; every H entry sums its terms in the order of the
     * rows, as the dense product would. Four rows at a time, over the columns any of them
     * has non-zero (moves up to that step): the other terms are exact zeros */
    memset(h, 0, sizeof(double) * nc * nc);
    int s = 0;
    for (; s + 4 <= rows; s += 4) {
        int cols = 0;
        for (int r = s; r < s + 4; r++) {
            int c = (r < np ? r : r - np) + 1;
            if (c > cols) cols = c;
        }
        if (cols > nc) cols = nc;
        const double *t = k->th + s * nc, *w = th_w + s * nc;
        for (int i = 0; i < cols; i++) {
            double a0 = t[i], a1 = t[nc + i], a2 = t[2 * nc + i], a3 = t[3 * nc + i];
            double *hi = h + i * nc;
            for (int j = i; j < cols; j++)
                hi[j] = (((hi[j] + a0 * w[j]) + a1 * w[nc + j]) + a2 * w[2 * nc + j]) +
                        a3 * w[3 * nc + j];
        }
    }
    for (; s < rows; s++) {
        int step = s < np ? s : s - np, cols = step + 1 < nc ? step + 1 : nc;
        const double *t = k->th + s * nc, *w = th_w + s * nc;
        for (int i = 0; i < cols; i++) {
            double ti = t[i], *hi = h + i * nc;
            for (int j = i; j < cols; j++) hi[j] += ti * w[j];
        }
    }
    for (int i = 1; i < nc; i++)
        for (int j = 0; j < i; j++) h[i * nc + j] = h[j * nc + i];
    for (int j = 0; j < nc; j++) {
        double acc = 0.0;
        for (int s = 0; s < rows; s++) acc += k->e[s] * th_w[s * nc + j];
        f[j] = acc;
    }
    double hmax = -INFINITY;
    for (int i = 0; i < nc; i++) {
        h[i * nc + i] += k->r2;
        if (h[i * nc + i] > hmax) hmax = h[i * nc + i];
    }
    double scale = 1.0 / hmax;
    for (int i = 0; i < nc * nc; i++) h[i] *= scale;
    for (int j = 0; j < nc; j++) f[j] *= scale;
    return scale;
}

/* bounds: commands, soft corridors, and a slack bound that keeps du = 0 feasible */
static void bounds(const mpc_kernel *k) {
    const int np = k->np, nc = k->nc;
    double u_prev = k->in[8];
    const double *e_phi = k->e, *e_lat = k->e + np;
    for (int j = 0; j < nc; j++) {
        k->lower[k->row_angle + j] = -k->delta_max - u_prev;
        k->upper[k->row_angle + j] = k->delta_max - u_prev;
    }
    double needed = 0.0;
    for (int c = 0; c < k->n_soft; c++) {
        const double *err = k->channel[c] ? e_lat : e_phi;
        double bound = k->bound[c], big = -INFINITY;
        int up = k->row_soft + 2 * c * np, lo = up + np;
        for (int s = 0; s < np; s++) {
            k->upper[up + s] = bound - err[s];
            k->lower[lo + s] = -bound - err[s];
            if (err[s] > big) big = err[s];
            if (-err[s] > big) big = -err[s];
        }
        if (big - bound > needed) needed = big - bound;
    }
    double eps_ub = 1.001 * needed + 1e-6;
    k->upper[k->row_eps] = k->eps_max > eps_ub ? k->eps_max : eps_ub;
}

/* Fill the QP data; returns the cost scale 1 / max diag of the unscaled H */
double mpc_kernel_run(const mpc_kernel *k) {
    double *free_x = k->work, *markov = k->work + (k->np + 1) * NMAX;
    double *th_w = markov + k->np * NMAX;
    predict(k, free_x, markov);
    outputs(k, free_x, markov);
    double scale = cost(k, th_w);
    bounds(k);
    return scale;
}
