/* Reader of the controller FMU's resource file (resources.h). Numbers are parsed here, not
 * by strtod, so that the host's locale cannot change them: a decimal integer, a hexadecimal
 * float written as "[-]0xMANTISSApEXPONENT" (an integer mantissa of at most 53 bits, so
 * ldexp is exact), inf, -inf or nan. */
#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "resources.h"

typedef struct {
    const char *name;
    int is_int;
    size_t offset;
} scalar;

#define D(m) {#m, 0, offsetof(ctrl_settings, m)}
#define I(m) {#m, 1, offsetof(ctrl_settings, m)}
static const scalar SCALARS[] = {
    I(mpc.np), I(mpc.nc), I(mpc.delay_steps), I(mpc.zoh), I(mpc.path_mode), I(mpc.iter_limit),
    D(mpc.T), D(mpc.q_phi), D(mpc.q_lat), D(mpc.r), D(mpc.rho), D(mpc.delta_max),
    D(mpc.ddelta_max), D(mpc.eps_max), D(mpc.e_lat_max), D(mpc.e_phi_max),
    D(mpc.actuator_tau), D(mpc.v_min), D(mpc.primal_tol), D(mpc.m), D(mpc.iz), D(mpc.ccf),
    D(mpc.ccr), D(mpc.lf), D(mpc.lr), D(mpc.front_force_x_sign), D(mpc.fx_long), D(mpc.mu),
    D(mpc.tyre_shape),
    D(path.length), D(path.turn), D(path.window), I(path.closed), D(profile.period),
    I(speed.mode), D(speed.T), D(speed.kp), D(speed.ki), D(speed.a_lo), D(speed.a_hi),
    D(speed.mass), D(speed.wheel_radius), D(speed.c_drag), D(speed.c_roll), D(speed.v_lo),
    D(speed.v_hi), D(hysteresis_kmh), I(measured_wheel),
};
#undef D
#undef I
enum { N_SCALARS = sizeof SCALARS / sizeof SCALARS[0] };

enum { A_PATH_S, A_PATH_TABLE, A_PATH_DIR, A_PATH_SEG, A_PROFILE_S, A_PROFILE_V, A_BAND_NP,
       A_BAND_NC, A_BAND_LO, A_BAND_HI, A_START_POSE, A_INPUT_START, A_WIDTHS, N_ARRAYS };
static const char *const ARRAYS[N_ARRAYS] = {
    "path.s", "path.table", "path.dir", "path.seg", "profile.s", "profile.v", "band.np",
    "band.nc", "band.lo_kmh", "band.hi_kmh", "frame.start_pose", "input.start", "path.widths"};

typedef struct {
    char *text, *at;
    char *err;
    size_t n;
} reader;

static int fail(reader *rd, const char *what, const char *name) {
    snprintf(rd->err, rd->n, "resource file: %s%s%s", what, name ? " " : "", name ? name : "");
    return -1;
}

/* the next white-space separated token ('#' starts a comment), NULL at the end */
static char *token(reader *rd) {
    char *s = rd->at;
    for (;;) {
        while (*s && isspace((unsigned char)*s)) s++;
        if (*s != '#') break;
        while (*s && *s != '\n') s++;
    }
    if (!*s) {
        rd->at = s;
        return NULL;
    }
    char *start = s;
    while (*s && !isspace((unsigned char)*s)) s++;
    if (*s) *s++ = '\0';
    rd->at = s;
    return start;
}

/* a number as the file writes it; 0 if `t` is not one */
static int number(const char *t, double *v) {
    if (!strcmp(t, "inf") || !strcmp(t, "-inf") || !strcmp(t, "nan")) {
        *v = t[0] == '-' ? -INFINITY : t[0] == 'i' ? INFINITY : NAN;
        return 1;
    }
    int negative = *t == '-';
    if (*t == '-' || *t == '+') t++;
    char *end;
    errno = 0;
    if (t[0] == '0' && (t[1] == 'x' || t[1] == 'X')) {
        if (!isxdigit((unsigned char)t[2])) return 0;
        unsigned long long m = strtoull(t + 2, &end, 16);
        if (errno || m >> 53 || (*end != 'p' && *end != 'P')) return 0;
        const char *e = end + 1;
        long exponent = strtol(e, &end, 10);
        if (errno || end == e || *end || exponent < -1200 || exponent > 1100) return 0;
        *v = ldexp((double)m, (int)exponent);
    } else {
        if (!isdigit((unsigned char)*t)) return 0;
        long long i = strtoll(t, &end, 10);
        if (errno || *end || i > (1LL << 53)) return 0;
        *v = (double)i;
    }
    if (negative) *v = -*v;
    return 1;
}

static int find(const char *name, const char *const *names, size_t count, size_t stride) {
    for (size_t i = 0; i < count; i++)
        if (!strcmp(name, *(const char *const *)((const char *)names + i * stride))) return (int)i;
    return -1;
}

static int read_file(const char *file, reader *rd) {
    FILE *f = fopen(file, "rb");
    if (!f) return fail(rd, "cannot open", file);
    long size = -1;
    if (!fseek(f, 0, SEEK_END)) size = ftell(f);
    rewind(f);
    rd->text = size >= 0 ? malloc((size_t)size + 1) : NULL;
    if (!rd->text || fread(rd->text, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(rd->text);
        rd->text = NULL;
        return fail(rd, "cannot read", file);
    }
    fclose(f);
    rd->text[size] = '\0';
    rd->at = rd->text;
    return 0;
}

static int header(reader *rd, fmu_resources *r) {
    const char *magic = token(rd), *version = token(rd);
    double v;
    if (!magic || strcmp(magic, "mpc-cosim-controller"))
        return fail(rd, "does not start with", "mpc-cosim-controller");
    if (!version || !number(version, &v) || v != FMU_RESOURCES_VERSION) {
        char what[96];
        snprintf(what, sizeof what, "version %s; this binary reads version %d",
                 version ? version : "missing", FMU_RESOURCES_VERSION);
        return fail(rd, what, NULL);
    }
    const char *key = token(rd), *value = token(rd);
    if (!key || strcmp(key, "token") || !value || strlen(value) >= sizeof r->token)
        return fail(rd, "has no instantiation token", NULL);
    strcpy(r->token, value);
    return 0;
}

/* every entry: scalars into the settings, arrays into r->data (count[i], start[i]) */
static int entries(reader *rd, fmu_resources *r, size_t *count, size_t *start, int *seen) {
    size_t used = 0;
    for (const char *name; (name = token(rd)) && strcmp(name, "end");) {
        const char *c = token(rd);
        double n;
        if (!c || !number(c, &n) || n < 0 || n != floor(n)) return fail(rd, "bad count of", name);
        int s = find(name, &SCALARS[0].name, N_SCALARS, sizeof(scalar));
        int a = s < 0 ? find(name, ARRAYS, N_ARRAYS, sizeof(char *)) : -1;
        if (s < 0 && a < 0) return fail(rd, "unknown entry", name);
        if ((s >= 0 && seen[s]) || (a >= 0 && seen[N_SCALARS + a]))
            return fail(rd, "repeats", name);
        if (s >= 0 && n != 1) return fail(rd, "needs one value:", name);
        if (a >= 0) count[a] = (size_t)n, start[a] = used;
        for (size_t i = 0; i < (size_t)n; i++) {
            const char *t = token(rd);
            double v;
            if (!t || !number(t, &v)) return fail(rd, "bad value in", name);
            if (a >= 0) {
                r->data[used++] = v;
            } else if (SCALARS[s].is_int) {
                if (!(fabs(v) <= INT_MAX) || v != floor(v)) return fail(rd, "needs an integer:", name);
                *(int *)((char *)&r->settings + SCALARS[s].offset) = (int)v;
            } else {
                *(double *)((char *)&r->settings + SCALARS[s].offset) = v;
            }
        }
        seen[s >= 0 ? s : N_SCALARS + a] = 1;
    }
    for (int s = 0; s < N_SCALARS; s++)
        if (!seen[s]) return fail(rd, "misses", SCALARS[s].name);
    for (int a = A_PATH_S; a <= A_INPUT_START; a++)
        if (!seen[N_SCALARS + a] && (a < A_BAND_NP || a > A_START_POSE))
            return fail(rd, "misses", ARRAYS[a]);
    return 0;
}

/* the tables' sizes agree; the settings point into r->data */
static int tables(reader *rd, fmu_resources *r, const size_t *count, const size_t *start) {
    ctrl_settings *s = &r->settings;
    size_t nseg = count[A_PATH_SEG];
    if (nseg < 1 || nseg > INT_MAX / 4 || count[A_PATH_S] != nseg + 1 ||
        count[A_PATH_TABLE] != 4 * (nseg + 1) || count[A_PATH_DIR] != 2 * nseg)
        return fail(rd, "has path tables of inconsistent sizes", NULL);
    if (count[A_PROFILE_S] < 1 || count[A_PROFILE_S] != count[A_PROFILE_V] ||
        count[A_PROFILE_S] > INT_MAX)
        return fail(rd, "has a speed profile of inconsistent sizes", NULL);
    size_t bands = count[A_BAND_NP];
    if (count[A_BAND_NC] != bands || count[A_BAND_LO] != bands || count[A_BAND_HI] != bands ||
        bands > 64)
        return fail(rd, "has band tables of inconsistent sizes", NULL);
    if (count[A_START_POSE] != 0 && count[A_START_POSE] != 3)
        return fail(rd, "needs three values (X, Y, yaw) or none in", "frame.start_pose");
    if (count[A_WIDTHS] != 0 && count[A_WIDTHS] != 2 * (nseg + 1))
        return fail(rd, "needs two values a path node (left, right) or none in", "path.widths");
    if (count[A_INPUT_START] != sizeof r->input_start / sizeof(double))
        return fail(rd, "needs a value per input in", "input.start");
    const double *d = r->data;
    s->path.s = d + start[A_PATH_S];
    s->path.table = d + start[A_PATH_TABLE];
    s->path.dir = d + start[A_PATH_DIR];
    s->path.seg = d + start[A_PATH_SEG];
    s->path.nseg = (int)nseg;
    s->profile.s = d + start[A_PROFILE_S];
    s->profile.v = d + start[A_PROFILE_V];
    s->profile.n = (int)count[A_PROFILE_S];
    s->n_bands = (int)bands;
    r->ints = calloc(2 * bands + 1, sizeof(int));
    if (!r->ints) return fail(rd, "out of memory", NULL);
    for (size_t i = 0; i < 2 * bands; i++) {
        double v = d[start[i < bands ? A_BAND_NP : A_BAND_NC] + i % bands];
        if (!(v >= 1 && v <= 10000) || v != floor(v)) return fail(rd, "bad horizon in", "band");
        r->ints[i] = (int)v;
    }
    s->band_np = r->ints;
    s->band_nc = r->ints + bands;
    s->band_lo_kmh = d + start[A_BAND_LO];
    s->band_hi_kmh = d + start[A_BAND_HI];
    for (size_t i = 0; i < count[A_INPUT_START]; i++)
        r->input_start[i] = d[start[A_INPUT_START] + i];
    r->has_start_pose = count[A_START_POSE] == 3;
    for (int i = 0; r->has_start_pose && i < 3; i++)
        r->start_pose[i] = d[start[A_START_POSE] + i];
    /* no supervision stops in the FMU; the first progress is found at the first sample */
    s->s_start = 0.0;
    s->lateral_stop = INFINITY;
    s->stop_s_ref = 0.0;
    s->stop_s_span = INFINITY;
    return 0;
}

int fmu_read_resources(const char *file, fmu_resources *r, char *err, size_t n) {
    memset(r, 0, sizeof *r);
    reader rd = {NULL, NULL, err, n};
    if (read_file(file, &rd)) return -1;
    size_t tokens = 1;
    for (const char *p = rd.text; *p; p++) tokens += isspace((unsigned char)*p) != 0;
    r->data = malloc(sizeof(double) * tokens);
    size_t count[N_ARRAYS] = {0}, start[N_ARRAYS] = {0};
    int seen[N_SCALARS + N_ARRAYS] = {0};
    int status = !r->data ? fail(&rd, "out of memory", NULL) : header(&rd, r);
    if (!status) status = entries(&rd, r, count, start, seen);
    if (!status) status = tables(&rd, r, count, start);
    free(rd.text);
    if (status) fmu_free_resources(r);
    return status;
}

void fmu_free_resources(fmu_resources *r) {
    free(r->data);
    free(r->ints);
    r->data = NULL;
    r->ints = NULL;
}
