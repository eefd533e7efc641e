/* One LTV-MPC as a C object (mpc_step.c): built once from its settings, then one call a
 * sample from the measured state to the applied steering command. It does what
 * controller.mpc.LTVMPC.step does with the native kernel and DAQP: projection (when no
 * progress is given), reference sampling, the kernel (mpc_kernel.c), DAQP's solve, the plan
 * fallback on a failed solve, clipping into the hard bounds, and the updates of the commands
 * in flight and of the actuator model. Mirrored by controller/native_step.py. */
#ifndef MPC_STEP_H
#define MPC_STEP_H

#include "path.h"

typedef struct {
    int np, nc, delay_steps;           /* horizons, whole samples of command delay */
    int zoh, path_mode;                /* discretisation ZOH (else Euler); path outputs */
    int iter_limit;                    /* DAQP's iteration limit */
    double T;                          /* sample time [s] */
    double q_phi, q_lat, r, rho;       /* weights */
    double delta_max, ddelta_max;      /* hard bounds [rad], [rad per step] */
    double eps_max;                    /* slack bound (may be inf) */
    double e_lat_max, e_phi_max;       /* soft corridors [m], [rad]; inf: none */
    double actuator_tau, v_min;        /* [s], [m/s] */
    double primal_tol;                 /* DAQP's primal tolerance */
    double m, iz, ccf, ccr, lf, lr;    /* prediction model (controller.params.VehicleParams) */
    double front_force_x_sign, fx_long; /* sign of Fyf delta in xdot; 2 (Clf sf + Clr sr) [N] */
    double mu, tyre_shape;             /* saturating tyres (inf: linear), their shape factor */
} mpc_settings;

/* what may change between steps (an FMU's tunable parameters): weights and bounds; a corridor
 * stays on (finite) or off (inf) as built */
typedef struct {
    double q_phi, q_lat, r, rho, delta_max, ddelta_max, eps_max, e_lat_max, e_phi_max;
} mpc_tuning;

typedef struct mpc_ctrl mpc_ctrl;

/* input record (doubles): the state [ydot, xdot, phi, phidot, Y, X], then s0 [m], delta_prev
 * [rad], delta_wheel [rad] and the bits saying which of the three are given */
enum { MPC_IN_STATE = 0, MPC_IN_S0 = 6, MPC_IN_DELTA_PREV = 7, MPC_IN_WHEEL = 8,
       MPC_IN_GIVEN = 9, MPC_IN_N = 10 };
enum { MPC_GIVEN_S0 = 1, MPC_GIVEN_DELTA_PREV = 2, MPC_GIVEN_WHEEL = 4 };

/* output record (doubles), then the nc planned increments */
enum { MPC_OUT_DELTA = 0, MPC_OUT_DU, MPC_OUT_QP_FLAG, MPC_OUT_SOLVED, MPC_OUT_ITERATIONS,
       MPC_OUT_SOLVE_TIME, MPC_OUT_STEP_TIME, MPC_OUT_SLACK, MPC_OUT_SATURATED,
       MPC_OUT_RATE_SATURATED, MPC_OUT_S0, MPC_OUT_N };

/* what mpc_step returns: 0, or why the input was refused (the command is then held) */
enum { MPC_OK = 0, MPC_BAD_STATE = -1, MPC_BAD_SPEED = -2, MPC_BAD_S0 = -3,
       MPC_BAD_DELTA_PREV = -4, MPC_BAD_WHEEL = -5 };

/* state for a hand-over (mpc_export_state / mpc_import_state), doubles: last command, wheel
 * angle of the actuator model, progress, whether there is one, then the delay_steps commands
 * in flight (oldest first) */
enum { MPC_STATE_U_PREV = 0, MPC_STATE_WHEEL, MPC_STATE_S_LAST, MPC_STATE_HAS_S,
       MPC_STATE_SENT };

/* where the object keeps its records and QP data (read-only outside, except `input`) */
typedef struct {
    double *input, *output, *plan; /* MPC_IN_N, MPC_OUT_N, nc */
    double *ref;                   /* (np, 4) reference rows of the last step */
    double *th, *e;                /* (2 np, nc), (2 np): yaw rows then lateral rows */
    double *h, *f;                 /* (nc, nc), (nc): the kernel's scaled cost */
    double *qp_h, *qp_f, *qp_a;    /* the QP as DAQP gets it: (n, n), (n), (m - n, n) */
    double *lower, *upper, *qp_x;  /* (m), (m), (n) */
    int n, m;
} mpc_views;

/* NULL if the settings are out of range or memory runs out */
mpc_ctrl *mpc_create(const mpc_settings *s);
void mpc_free(mpc_ctrl *c);
/* forget the last command, commands in flight, actuator state, plan, progress, counters */
void mpc_reset(mpc_ctrl *c);
/* new weights and bounds from the next step on; -1 (nothing changed) if out of range or if
 * a corridor would be switched on or off */
int mpc_tune(mpc_ctrl *c, const mpc_tuning *t);
/* whether mpc_tune would accept t */
int mpc_tuning_ok(const mpc_ctrl *c, const mpc_tuning *t);
/* one sample on `input` -> `output`; the path supplies reference and projection */
int mpc_step(mpc_ctrl *c, const path_data *path);
void mpc_views_of(mpc_ctrl *c, mpc_views *v);

/* counters: steps taken, failed solves (the previous plan applied) */
long mpc_steps(const mpc_ctrl *c);
long mpc_failures(const mpc_ctrl *c);
/* the wheel angle the model expects at the next step (LTVMPC.delta_wheel) */
double mpc_wheel_next(const mpc_ctrl *c);
int mpc_delay(const mpc_ctrl *c);
void mpc_horizons(const mpc_ctrl *c, int *np, int *nc);
void mpc_export_state(const mpc_ctrl *c, double *state);
/* continue from `state` (LTVMPC.take_over): plan restarts */
void mpc_import_state(mpc_ctrl *c, const double *state);
/* mpc_import_state of the other's state; -1 if their delays differ */
int mpc_take_over(mpc_ctrl *c, const mpc_ctrl *other);

#endif
