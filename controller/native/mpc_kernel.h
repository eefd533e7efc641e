/* The per-step QP data of one LTV-MPC (mpc_kernel.c): settings, and pointers to the caller's
 * buffers. Mirrored by controller/native_kernel.py (_Kernel): keep the two in step. */
#ifndef MPC_KERNEL_H
#define MPC_KERNEL_H

typedef struct {
    /* inputs: x (6), wheel, acting, u_prev, then the commands in flight (delay) */
    const double *in;
    const double *ref;   /* np rows [X, Y, phi, kappa] */
    /* outputs */
    double *th;          /* (2 np, nc): yaw rows, then lateral rows */
    double *e;           /* (2 np): free-response errors, same order */
    double *h;           /* (nc, nc), scaled */
    double *f;           /* (nc), scaled */
    double *lower, *upper; /* QP bounds, one per constraint row */
    double *work;        /* scratch: (np + 1) NMAX free states, np NMAX Markov, 2 np nc */
    /* settings */
    double T, tau, pole, v_min;
    double m, iz, ccf, ccr, lf, lr, sgn, fx_long;
    double q2_phi, q2_lat, r2, delta_max, eps_max;
    double bound[2];
    int np, nc, delay, zoh, path_mode, n_soft;
    int channel[2];      /* per soft channel: 0 yaw, 1 lateral */
    int row_angle, row_eps, row_soft;
    double peak_f, peak_r, shape; /* axle peak forces [N] (inf: linear tyres), shape factor */
} mpc_kernel;

/* doubles of scratch the kernel needs in `work` */
#define MPC_KERNEL_WORK(np, nc) (((np) + 1) * 7 + (np) * 7 + 2 * (np) * (nc))

/* Fill the QP data; returns the cost scale 1 / max diag of the unscaled H */
double mpc_kernel_run(const mpc_kernel *k);

#endif
