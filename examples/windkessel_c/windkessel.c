/*
 * windkessel.c: a closed-loop left heart with a three-element Windkessel, a metacirc
 * example of a model in another language, run through the command route.
 *
 *   LV (time-varying elastance) -> aortic valve (diode, R_av) -> Z_c -> C_a -> R_p
 *      -> C_v (venous compliance) -> mitral valve (diode, R_mv) -> LV
 *
 * Units: pressure mmHg, volume mL, flow mL/s, time s, resistance mmHg s/mL, compliance
 * mL/mmHg, elastance mmHg/mL. Volumes in the two compliances are stressed volumes
 * (p = V/C); the loop's total stressed volume is conserved and is an input.
 *
 * States: V_lv, V_a, V_v (V_v = stressed_volume - V_lv + v0_lv - V_a at t = 0, then
 * integrated; the sum stays constant to rounding).
 *   p_lv = E(t) (V_lv - v0_lv),  E(t) = e_min + (e_max - e_min) a(t)
 *   a(t): half-cosine rise to 1 at t_s = 0.2 + 0.15 T, half-cosine fall to 0 at 1.5 t_s
 *         (t_s after Stergiopulos et al. 1996; T = 60 / heart_rate)
 *   p_a = V_a / c_arterial,  p_v = V_v / c_venous
 *   q_av = max(p_lv - p_a, 0) / (R_av + z_char)   (Z_c in series with the open valve)
 *   q_p  = (p_a - p_v) / r_peripheral
 *   q_mv = max(p_v - p_lv, 0) / R_mv
 *   dV_lv/dt = q_mv - q_av,  dV_a/dt = q_av - q_p,  dV_v/dt = q_p - q_mv
 *   aortic pressure (after Z_c): p_ao = p_a + z_char q_av
 *
 * Fixed-step RK4 with a whole number of steps per beat (step <= 0.5 ms), beat after beat
 * until the state at the start of a beat and one beat later differ by less than
 * --tol (relative to the stressed volume) in every volume, at most --max-beats beats.
 *
 * Usage: windkessel INPUTS.csv OUTPUTS.csv [--max-beats N] [--tol X] [--step S]
 * INPUTS.csv: header sample_id + input names (any order, extra columns ignored), one row a
 * sample. OUTPUTS.csv (written to OUTPUTS.csv.tmp, then renamed): sample_id, the outputs,
 * status (ok | invalid_input | not_converged), reason. A bad row never stops the others.
 * Exit status 0 when the table was written, 2 on a usage or input-table error (message on
 * stderr naming the problem), 1 when the output could not be written.
 *
 * Only libc and libm.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define N_INPUTS 10
#define N_OUTPUTS 6
#define MAX_LINE 65536
#define MAX_FIELDS 512

static const char *INPUT_NAMES[N_INPUTS] = {
    "heart_rate",      /* bpm */
    "e_max",           /* mmHg/mL, end-systolic elastance */
    "e_min",           /* mmHg/mL, diastolic elastance */
    "v0_lv",           /* mL, LV unstressed volume */
    "z_char",          /* mmHg s/mL, characteristic impedance */
    "c_arterial",      /* mL/mmHg, arterial compliance */
    "r_peripheral",    /* mmHg s/mL, peripheral resistance */
    "c_venous",        /* mL/mmHg, venous compliance */
    "stressed_volume", /* mL, total stressed blood volume of the loop */
    "r_valve",         /* mmHg s/mL, open-valve resistance (aortic and mitral) */
};

static const char *OUTPUT_NAMES[N_OUTPUTS] = {
    "systolic_pressure",  /* mmHg, max aortic pressure over the last beat */
    "diastolic_pressure", /* mmHg, min aortic pressure over the last beat */
    "mean_aortic_pressure", /* mmHg, time mean of the aortic pressure over the last beat */
    "stroke_volume",      /* mL, max - min LV volume over the last beat */
    "ejection_fraction",  /* 1, stroke volume / end-diastolic volume */
    "cardiac_output",     /* L/min, stroke volume x heart rate */
};

enum { HR, EMAX, EMIN, V0, ZC, CA, RP, CV, VS, RV };

typedef struct {
    double p[N_INPUTS];
    double period, t_s;
} Params;

static double activation(const Params *m, double t)
{
    double t_s = m->t_s, t_r = 0.5 * m->t_s;
    if (t < t_s)
        return 0.5 * (1.0 - cos(M_PI * t / t_s));
    if (t < t_s + t_r)
        return 0.5 * (1.0 + cos(M_PI * (t - t_s) / t_r));
    return 0.0;
}

/* Flows at time t (within the beat) and state y = (V_lv, V_a, V_v). */
static void flows(const Params *m, double t, const double *y, double *q_av, double *q_p,
                  double *q_mv, double *p_lv, double *p_a)
{
    const double *p = m->p;
    double e = p[EMIN] + (p[EMAX] - p[EMIN]) * activation(m, t);
    double plv = e * (y[0] - p[V0]);
    double pa = y[1] / p[CA];
    double pv = y[2] / p[CV];
    *q_av = plv > pa ? (plv - pa) / (p[RV] + p[ZC]) : 0.0;
    *q_p = (pa - pv) / p[RP];
    *q_mv = pv > plv ? (pv - plv) / p[RV] : 0.0;
    *p_lv = plv;
    *p_a = pa;
}

static void rhs(const Params *m, double t, const double *y, double *dy)
{
    double q_av, q_p, q_mv, plv, pa;
    flows(m, t, y, &q_av, &q_p, &q_mv, &plv, &pa);
    dy[0] = q_mv - q_av;
    dy[1] = q_av - q_p;
    dy[2] = q_p - q_mv;
}

static void rk4(const Params *m, double t, double h, double *y)
{
    double k1[3], k2[3], k3[3], k4[3], z[3];
    int i;
    rhs(m, t, y, k1);
    for (i = 0; i < 3; i++) z[i] = y[i] + 0.5 * h * k1[i];
    rhs(m, t + 0.5 * h, z, k2);
    for (i = 0; i < 3; i++) z[i] = y[i] + 0.5 * h * k2[i];
    rhs(m, t + 0.5 * h, z, k3);
    for (i = 0; i < 3; i++) z[i] = y[i] + h * k3[i];
    rhs(m, t + h, z, k4);
    for (i = 0; i < 3; i++) y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

typedef struct {
    double out[N_OUTPUTS];
    const char *status;
    char reason[256];
} Result;

/* Check the inputs of one sample; on a problem fill status and reason and return 0. */
static int check_inputs(const Params *m, Result *r)
{
    int i;
    for (i = 0; i < N_INPUTS; i++) {
        if (!isfinite(m->p[i])) {
            r->status = "invalid_input";
            snprintf(r->reason, sizeof r->reason, "input %s is not a finite number",
                     INPUT_NAMES[i]);
            return 0;
        }
        if (i != V0 && m->p[i] <= 0.0) {
            r->status = "invalid_input";
            snprintf(r->reason, sizeof r->reason, "input %s = %g must be > 0", INPUT_NAMES[i],
                     m->p[i]);
            return 0;
        }
    }
    if (m->p[V0] < 0.0) {
        r->status = "invalid_input";
        snprintf(r->reason, sizeof r->reason, "input v0_lv = %g must be >= 0", m->p[V0]);
        return 0;
    }
    if (m->p[EMIN] >= m->p[EMAX]) {
        r->status = "invalid_input";
        snprintf(r->reason, sizeof r->reason, "input e_min = %g must be below e_max = %g",
                 m->p[EMIN], m->p[EMAX]);
        return 0;
    }
    if (1.5 * (0.2 + 0.15 * 60.0 / m->p[HR]) >= 60.0 / m->p[HR]) {
        r->status = "invalid_input";
        snprintf(r->reason, sizeof r->reason,
                 "input heart_rate = %g bpm leaves no diastole (systole and relaxation "
                 "1.5 (0.2 + 0.15 T) s exceed the beat T)", m->p[HR]);
        return 0;
    }
    return 1;
}

static void simulate(Params *m, int max_beats, double tol, double max_step, Result *r)
{
    int i, k, beat, n;
    double y[3], y0[3], h, change;
    double p_max, p_min, p_sum, v_max, v_min;
    for (i = 0; i < N_OUTPUTS; i++) r->out[i] = NAN;
    r->status = "ok";
    r->reason[0] = '\0';
    if (!check_inputs(m, r)) return;
    m->period = 60.0 / m->p[HR];
    m->t_s = 0.2 + 0.15 * m->period;
    n = (int)ceil(m->period / max_step);
    h = m->period / n;
    /* Start: LV at 120 mL, arteries at 80 mmHg, the rest of the stressed volume in veins. */
    y[0] = 120.0;
    y[1] = 80.0 * m->p[CA];
    y[2] = m->p[VS] - (y[0] - m->p[V0]) - y[1];
    if (y[2] <= 0.0) {
        r->status = "invalid_input";
        snprintf(r->reason, sizeof r->reason,
                 "input stressed_volume = %g mL is too small for the initial state "
                 "(needs > %g mL)", m->p[VS], (y[0] - m->p[V0]) + y[1]);
        return;
    }
    for (beat = 1; beat <= max_beats; beat++) {
        memcpy(y0, y, sizeof y);
        p_max = -INFINITY;
        p_min = INFINITY;
        p_sum = 0.0;
        v_max = -INFINITY;
        v_min = INFINITY;
        for (k = 0; k < n; k++) {
            double q_av, q_p, q_mv, plv, pa, pao, t = k * h;
            flows(m, t, y, &q_av, &q_p, &q_mv, &plv, &pa);
            pao = pa + m->p[ZC] * q_av;
            if (pao > p_max) p_max = pao;
            if (pao < p_min) p_min = pao;
            p_sum += pao;
            if (y[0] > v_max) v_max = y[0];
            if (y[0] < v_min) v_min = y[0];
            rk4(m, t, h, y);
        }
        for (i = 0; i < 3; i++) {
            if (!isfinite(y[i])) {
                r->status = "not_converged";
                snprintf(r->reason, sizeof r->reason,
                         "state became non-finite in beat %d (step %g s)", beat, h);
                return;
            }
        }
        change = 0.0;
        for (i = 0; i < 3; i++) {
            double d = fabs(y[i] - y0[i]);
            if (d > change) change = d;
        }
        if (change <= tol * m->p[VS]) {
            double sv = v_max - v_min;
            r->out[0] = p_max;
            r->out[1] = p_min;
            r->out[2] = p_sum / n; /* periodic grid: the trapezoid rule is this mean */
            r->out[3] = sv;
            r->out[4] = sv / v_max;
            r->out[5] = sv * m->p[HR] / 1000.0;
            return;
        }
    }
    r->status = "not_converged";
    snprintf(r->reason, sizeof r->reason,
             "not periodic after %d beats: volumes changed by %.3g mL over the last beat "
             "(tolerance %.3g mL)", max_beats, change, tol * m->p[VS]);
}

/* Split a CSV line in place on commas (no quoted commas), trimming blanks and quotes. */
static int split(char *line, char **fields, int max_fields)
{
    int n = 0;
    char *s = line, *end;
    line[strcspn(line, "\r\n")] = '\0';
    while (n < max_fields) {
        char *comma = strchr(s, ',');
        if (comma) *comma = '\0';
        while (*s == ' ' || *s == '\t' || *s == '"') s++;
        end = s + strlen(s);
        while (end > s && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '"')) *--end = '\0';
        fields[n++] = s;
        if (!comma) break;
        s = comma + 1;
    }
    return n;
}

static double parse_number(const char *text)
{
    char *end;
    double v;
    if (*text == '\0') return NAN;
    errno = 0;
    v = strtod(text, &end);
    if (*end != '\0') return NAN;
    return v;
}

static int usage(const char *prog)
{
    fprintf(stderr, "usage: %s INPUTS.csv OUTPUTS.csv [--max-beats N] [--tol X] [--step S]\n",
            prog);
    return 2;
}

int main(int argc, char **argv)
{
    int max_beats = 500, i, j, n_fields, column[N_INPUTS], id_column = -1, row = 0;
    double tol = 1e-7, max_step = 5e-4;
    static char line[MAX_LINE];
    char *fields[MAX_FIELDS], tmp_path[4096];
    FILE *in, *out;

    if (argc < 3) return usage(argv[0]);
    for (i = 3; i < argc; i++) {
        if (i + 1 >= argc) return usage(argv[0]);
        if (!strcmp(argv[i], "--max-beats")) max_beats = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--tol")) tol = atof(argv[++i]);
        else if (!strcmp(argv[i], "--step")) max_step = atof(argv[++i]);
        else return usage(argv[0]);
    }
    if (max_beats < 1 || !(tol > 0.0) || !(max_step > 0.0)) {
        fprintf(stderr, "windkessel: --max-beats must be >= 1, --tol and --step > 0\n");
        return 2;
    }
    in = fopen(argv[1], "r");
    if (!in) {
        fprintf(stderr, "windkessel: cannot read the input table %s: %s\n", argv[1],
                strerror(errno));
        return 2;
    }
    if (!fgets(line, sizeof line, in)) {
        fprintf(stderr, "windkessel: the input table %s is empty (no header)\n", argv[1]);
        fclose(in);
        return 2;
    }
    n_fields = split(line, fields, MAX_FIELDS);
    for (i = 0; i < N_INPUTS; i++) column[i] = -1;
    for (j = 0; j < n_fields; j++) {
        if (!strcmp(fields[j], "sample_id")) id_column = j;
        for (i = 0; i < N_INPUTS; i++)
            if (!strcmp(fields[j], INPUT_NAMES[i])) column[i] = j;
    }
    for (i = 0; i < N_INPUTS; i++) {
        if (column[i] < 0) {
            fprintf(stderr, "windkessel: the input table %s has no column '%s' (needs "
                    "sample_id and", argv[1], INPUT_NAMES[i]);
            for (j = 0; j < N_INPUTS; j++) fprintf(stderr, " %s", INPUT_NAMES[j]);
            fprintf(stderr, ")\n");
            fclose(in);
            return 2;
        }
    }
    if (snprintf(tmp_path, sizeof tmp_path, "%s.tmp", argv[2]) >= (int)sizeof tmp_path) {
        fprintf(stderr, "windkessel: output path too long\n");
        fclose(in);
        return 2;
    }
    out = fopen(tmp_path, "w");
    if (!out) {
        fprintf(stderr, "windkessel: cannot write %s: %s\n", tmp_path, strerror(errno));
        fclose(in);
        return 1;
    }
    fprintf(out, "sample_id");
    for (i = 0; i < N_OUTPUTS; i++) fprintf(out, ",%s", OUTPUT_NAMES[i]);
    fprintf(out, ",status,reason\n");
    while (fgets(line, sizeof line, in)) {
        Params m;
        Result r;
        char id[64];
        if (line[strspn(line, " \t\r\n")] == '\0') continue; /* blank line */
        row++;
        n_fields = split(line, fields, MAX_FIELDS);
        if (id_column >= 0 && id_column < n_fields)
            snprintf(id, sizeof id, "%s", fields[id_column]);
        else
            snprintf(id, sizeof id, "%d", row - 1);
        for (i = 0; i < N_INPUTS; i++)
            m.p[i] = column[i] < n_fields ? parse_number(fields[column[i]]) : NAN;
        simulate(&m, max_beats, tol, max_step, &r);
        fprintf(out, "%s", id);
        for (i = 0; i < N_OUTPUTS; i++) {
            if (isfinite(r.out[i])) fprintf(out, ",%.17g", r.out[i]);
            else fprintf(out, ",");
        }
        fprintf(out, ",%s,%s\n", r.status, r.reason);
    }
    fclose(in);
    if (fclose(out) != 0 || rename(tmp_path, argv[2]) != 0) {
        fprintf(stderr, "windkessel: cannot write %s: %s\n", argv[2], strerror(errno));
        remove(tmp_path);
        return 1;
    }
    return 0;
}
