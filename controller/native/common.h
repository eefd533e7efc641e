/* Helpers shared by the controller's C files: Python's float semantics where the NumPy
 * reference depends on them (modulo, min/max, angle wrapping), and a monotonic clock. */
#ifndef MPC_COMMON_H
#define MPC_COMMON_H

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define G_ACCEL 9.81 /* m/s^2 (controller.tyres.G) */

/* Python's float modulo (the sign of the divisor) */
static inline double py_mod(double a, double b) {
    double r = fmod(a, b);
    if (r != 0.0) {
        if ((b < 0.0) != (r < 0.0)) r += b;
    } else {
        r = copysign(0.0, b);
    }
    return r;
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond */
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }

/* min(max(v, lo), hi), as the Python code clips */
static inline double clip(double v, double lo, double hi) { return py_min(py_max(v, lo), hi); }

/* controller.paths.wrap_angle: to (-pi, pi] */
static inline double wrap_angle(double a) { return M_PI - py_mod(M_PI - a, 2.0 * M_PI); }

/* seconds of a monotonic clock (clock.c) */
double clock_s(void);

#endif
