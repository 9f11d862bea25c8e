/* tg_record.c - a recording session of an independent-truth spider, as the
 * lab's set-up writes it (session.ini, points.csv, one FLAC record per point
 * and repeat), made the way a real test makes it rather than the way the
 * pipeline reads it back.
 *
 * Each record is a stretch of a continuous experiment: the drive is a
 * 0.2 ms rectangular voltage pulse; the plate's acceleration is that pulse
 * through the shaker (suspension high-pass near 11 Hz, armature resonance
 * near 3.5 kHz); the spider's points move by the truth's transmissibility;
 * the LDV decoder adds its stated group delay and a low-pass above 2 kHz.
 * The signals are computed on a grid twice the record length and the
 * record is its first half, starting 25 ms before the pulse (so the record
 * is not periodic, as a real one is not).  Per repeat: pulse amplitude
 * spread (5 %), trigger jitter common to both channels (15 us), a stance
 * a little stiffer or softer (0.3 % of the stiffnesses, from a quadratic
 * interpolation between three solved stances).  Noise: white on the
 * accelerometer, white on the LDV at a level that differs from point to
 * point (dark hairy points return less light), mains hum at 50 and 150 Hz
 * in random phase.  Artefacts: one repeat in which the spider moved (a
 * softer stance) and one LDV dropout.
 */
#include "tg_record.h"

#include <errno.h>
#include <fftw3.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

enum { NREC = 32768, NGEN = 2 * NREC, NLINE = NGEN / 2 + 1, REPEATS = 3 };

static const double FS = 25600;
static const double PRE_S = 0.025;         /* pulse start in the record */
static const double PULSE_S = 0.2e-3;
static const double PEAK_MS2 = 25;         /* peak plate acceleration */
static const double F_CUT = 2400;          /* transmissibility solved up to here, Hz */
static const double DECODER_DELAY_US = 14; /* stated in session.ini */
static const double REF_SENS = 0.00102, REF_FS = 0.1, RESP_SENS = 40, RESP_FS = 10;
static const double STANCE_STEP = 0.01;    /* stiffness steps of the three solved stances */

tg_record_options tg_record_default_options(void)
{
    tg_record_options o;
    o.amp_spread = 0.05;
    o.jitter_s = 15e-6;
    o.stance_rel = 0.003;
    o.noise_ref_ms2 = 1.5e-3;
    o.noise_ldv_ms = 8e-6;
    o.hum_ms = 2e-6;
    o.artefacts = 1;
    o.drift = 0;
    return o;
}

/* "file: reason" into msg; returns -1. */
static int fail(char *msg, size_t len, const char *file, const char *reason)
{
    snprintf(msg, len, "%s: %s", file, reason);
    return -1;
}

static int write_text(const char *dir, const char *name, const char *text, char *msg, size_t len)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *fp = fopen(path, "w");
    if (!fp)
        return fail(msg, len, path, strerror(errno));
    int bad = fputs(text, fp) == EOF;
    bad |= fclose(fp) != 0;
    return bad ? fail(msg, len, path, "write failed") : 0;
}

static int write_meta(const tg_truth *t, const char *dir, uint64_t seed, double mass_g,
                      char *msg, size_t len)
{
    static char text[8192];
    snprintf(text, sizeof text,
             "; laser-vibrometer modal test\n[session]\nspecimen = IT-%04llu\n"
             "species = Grammostola pulchra\ndate = 2026-12-15\nmass_g = %.4f\n"
             "sample_rate = 25600\nrepeats = %d\nrecords = records/{point}_{repeat}.flac\n"
             "points = points.csv\n\n[reference]\nchannel = 1\nquantity = acceleration\n"
             "unit = m/s^2\nsensitivity = %g\nfull_scale = %g\n\n[response]\nchannel = 2\n"
             "quantity = velocity\nunit = m/s\nsensitivity = %g\nfull_scale = %g\ndelay_us = %g\n",
             (unsigned long long)seed, mass_g, REPEATS, REF_SENS, REF_FS, RESP_SENS, RESP_FS,
             DECODER_DELAY_US);
    if (write_text(dir, "session.ini", text, msg, len))
        return -1;
    size_t n = (size_t)snprintf(text, sizeof text, "point,part,x_mm,y_mm,z_mm\n");
    for (int i = 0; i < t->npt && n < sizeof text; i++)
        n += (size_t)snprintf(text + n, sizeof text - n, "%s,%s,%.2f,%.2f,0.00\n", t->pt[i].name,
                              t->pt[i].part, 1e3 * t->pt[i].at.x, 1e3 * t->pt[i].at.y);
    return write_text(dir, "points.csv", text, msg, len);
}

/* Plate acceleration per unit drive at angular frequency w (the pulse at
 * t = 0 through the shaker). */
static double complex plate_spectrum(double w)
{
    double x = w * PULSE_S / 2;
    double complex P = PULSE_S * (fabs(x) < 1e-12 ? 1 : sin(x) / x) * cexp(-I * x);
    double ws = 2 * M_PI * 11, wa = 2 * M_PI * 3500;
    double complex sus = -w * w / (ws * ws - w * w + 2 * I * 0.55 * ws * w);
    double complex arm = 1 / (1 - (w / wa) * (w / wa) + 2 * I * 0.25 * w / wa);
    return P * sus * arm;
}

typedef struct {
    size_t nsolve;             /* lines solved, 0 .. F_CUT */
    double *f;                 /* [nsolve] Hz */
    double complex *T[4];      /* [npt][nsolve]: stance -1, 0, +1 and the moved stance */
    double complex *X;         /* [NLINE] work spectrum */
    double *x;                 /* [NGEN] */
    fftw_plan plan;
    double *rec;               /* [NREC][2] */
    double gain;               /* drive giving PEAK_MS2 */
} rec_ctx;

static void inverse(rec_ctx *c)
{
    fftw_execute(c->plan);
    for (size_t i = 0; i < NGEN; i++)
        c->x[i] /= NGEN;
}

static int solve_stances(const tg_truth *t, rec_ctx *c)
{
    tg_spider s;
    static const double fac[4] = {1 - STANCE_STEP, 1, 1 + STANCE_STEP, 0.8};
    for (int j = 0; j < 4; j++) {
        s = t->s;
        tg_stiffen(&s, fac[j]);
        if (tg_transmissibility(&s, t->pt, (size_t)t->npt, c->f, c->nsolve, c->T[j]))
            return -1;
    }
    return 0;
}

/* Transmissibility of point p on line k for a stance eps (relative
 * stiffness change) or the moved stance. */
static double complex stance_T(const rec_ctx *c, int p, size_t k, double eps, int moved)
{
    size_t i = (size_t)p * c->nsolve + k;
    if (moved)
        return c->T[3][i];
    double complex tm = c->T[0][i], t0 = c->T[1][i], tp = c->T[2][i];
    double u = eps / STANCE_STEP;
    return t0 + 0.5 * u * (tp - tm) + 0.5 * u * u * (tp - 2 * t0 + tm);
}

/* Taper of the decoder's low-pass between 0.83 F_CUT and F_CUT. */
static double lowpass(double f)
{
    double a = 0.83 * F_CUT;
    if (f <= a)
        return 1;
    if (f >= F_CUT)
        return 0;
    return 0.5 * (1 + cos(M_PI * (f - a) / (F_CUT - a)));
}

static int write_flac(const char *path, const double *rec, char *msg, size_t len)
{
    SF_INFO info;
    memset(&info, 0, sizeof info);
    info.samplerate = (int)FS;
    info.channels = 2;
    info.format = SF_FORMAT_FLAC | SF_FORMAT_PCM_24;
    SNDFILE *f = sf_open(path, SFM_WRITE, &info);
    if (!f)
        return fail(msg, len, path, sf_strerror(NULL));
    sf_command(f, SFC_SET_CLIPPING, NULL, SF_TRUE);
    int bad = sf_writef_double(f, rec, NREC) != NREC;
    bad |= sf_close(f) != 0;
    return bad ? fail(msg, len, path, "write failed") : 0;
}

/* One record of point p: both channels in volts over full scale. */
static void make_record(rec_ctx *c, const tg_record_options *o, tg_rng *r, int p, double noise,
                        double eps, int moved, int dropout)
{
    double g = c->gain * (1 + o->amp_spread * tg_normal(r));
    double t0 = PRE_S + o->jitter_s * tg_normal(r);
    double tau = DECODER_DELAY_US * 1e-6;
    for (int ch = 0; ch < 2; ch++) {
        for (size_t k = 0; k < NLINE; k++) {
            double f = (double)k * FS / NGEN, w = 2 * M_PI * f;
            double complex a = g * plate_spectrum(w) * cexp(-I * w * t0);
            if (ch == 0) {
                c->X[k] = a;
            } else if (k == 0 || k >= c->nsolve) {
                c->X[k] = 0;
            } else {
                double complex T = stance_T(c, p, k, eps, moved);
                c->X[k] = a * T / (I * w) * cexp(-I * w * tau) * lowpass(f);
            }
        }
        c->X[NLINE - 1] = creal(c->X[NLINE - 1]);
        inverse(c);
        double fsu = ch == 0 ? REF_FS / REF_SENS : RESP_FS / RESP_SENS;
        double sd = ch == 0 ? o->noise_ref_ms2 : o->noise_ldv_ms * noise;
        double ph1 = 2 * M_PI * tg_uniform(r), ph3 = 2 * M_PI * tg_uniform(r);
        for (size_t i = 0; i < NREC; i++) {
            double v = c->x[i] + sd * tg_normal(r);
            if (ch == 1 && o->hum_ms > 0) {
                double tt = (double)i / FS;
                v += o->hum_ms * (sin(2 * M_PI * 50 * tt + ph1) + 0.5 * sin(2 * M_PI * 150 * tt + ph3));
            }
            c->rec[2 * i + (size_t)ch] = v / fsu;
        }
    }
    if (dropout) {
        /* the decoder loses the carrier: a burst of correlated garbage */
        size_t len = 160, at = (size_t)((0.2 + 0.6 * tg_uniform(r)) * (NREC - len));
        double prev = 0;
        for (size_t i = 0; i < len; i++) {
            prev = 0.6 * prev + 0.4 * (0.8 * (2 * tg_uniform(r) - 1));
            c->rec[2 * (at + i) + 1] = 2 * prev;
        }
    }
}

static void free_ctx(rec_ctx *c)
{
    if (c->plan)
        fftw_destroy_plan(c->plan);
    fftw_free(c->X);
    fftw_free(c->x);
    for (int j = 0; j < 4; j++)
        free(c->T[j]);
    free(c->f);
    free(c->rec);
}

static int setup(rec_ctx *c, const tg_truth *t)
{
    memset(c, 0, sizeof *c);
    c->nsolve = (size_t)(F_CUT * NGEN / FS) + 1;
    c->f = malloc(c->nsolve * sizeof *c->f);
    for (int j = 0; j < 4; j++)
        c->T[j] = malloc((size_t)t->npt * c->nsolve * sizeof **c->T);
    c->X = fftw_malloc(NLINE * sizeof *c->X);
    c->x = fftw_malloc(NGEN * sizeof *c->x);
    c->rec = malloc(2 * NREC * sizeof *c->rec);
    if (!c->f || !c->T[0] || !c->T[1] || !c->T[2] || !c->T[3] || !c->X || !c->x || !c->rec)
        return -1;
    c->plan = fftw_plan_dft_c2r_1d(NGEN, c->X, c->x, FFTW_ESTIMATE);
    if (!c->plan)
        return -1;
    for (size_t k = 0; k < c->nsolve; k++)
        c->f[k] = (double)k * FS / NGEN;
    /* drive for the wanted peak plate acceleration */
    for (size_t k = 0; k < NLINE; k++) {
        double w = 2 * M_PI * (double)k * FS / NGEN;
        c->X[k] = plate_spectrum(w) * cexp(-I * w * PRE_S);
    }
    c->X[NLINE - 1] = creal(c->X[NLINE - 1]);
    inverse(c);
    double peak = 0;
    for (size_t i = 0; i < NREC; i++)
        peak = fmax(peak, fabs(c->x[i]));
    c->gain = PEAK_MS2 / peak;
    return 0;
}

static int write_truth(const char *path, const tg_truth *t, const rec_ctx *c, char *msg,
                       size_t len)
{
    FILE *fp = fopen(path, "w");
    if (!fp)
        return fail(msg, len, path, strerror(errno));
    fprintf(fp, "# %s\npoint,f_hz,re,im\n", t->describe);
    /* the record's lines (every other line of the generation grid) to 300 Hz */
    for (int p = 0; p < t->npt; p++) {
        if (!strcmp(t->pt[p].part, "claw"))
            continue;
        for (size_t k = 0; k < c->nsolve && c->f[k] <= 300; k += 2) {
            double complex T = c->T[1][(size_t)p * c->nsolve + k];
            fprintf(fp, "%s,%.6f,%.9g,%.9g\n", t->pt[p].name, c->f[k], creal(T), cimag(T));
        }
    }
    return fclose(fp) ? fail(msg, len, path, "write failed") : 0;
}

int tg_record_session(const tg_truth *t, const tg_record_options *o, uint64_t seed,
                      const char *dir, const char *truth_path, char *msg, size_t len)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/records", dir);
    if ((mkdir(dir, 0777) && errno != EEXIST) || (mkdir(path, 0777) && errno != EEXIST))
        return fail(msg, len, path, strerror(errno));
    rec_ctx c;
    int rc = -1;
    if (setup(&c, t)) {
        snprintf(msg, len, "out of memory");
        goto out;
    }
    if (solve_stances(t, &c)) {
        snprintf(msg, len, "singular dynamic stiffness");
        goto out;
    }
    tg_rng r = {seed ^ 0xbb67ae8584caa73bULL};
    double mass_g = 1e3 * tg_total_mass(&t->s) * (1 + 0.005 * tg_normal(&r));
    if (write_meta(t, dir, seed, mass_g, msg, len))
        goto out;
    if (truth_path && write_truth(truth_path, t, &c, msg, len))
        goto out;
    int nmeas = 0;
    for (int p = 0; p < t->npt; p++)
        nmeas += strcmp(t->pt[p].part, "claw") != 0;
    int moved = (int)(tg_uniform(&r) * nmeas * REPEATS), drop = moved;
    while (drop / REPEATS == moved / REPEATS)
        drop = (int)(tg_uniform(&r) * nmeas * REPEATS);
    int m = 0;
    for (int p = 0; p < t->npt; p++) {
        if (!strcmp(t->pt[p].part, "claw"))
            continue;
        double noise = exp(log(0.7) + tg_uniform(&r) * log(3 / 0.7));
        for (int k = 1; k <= REPEATS; k++, m++) {
            /* drift: the stance creeps over the session (points are measured in turn) */
            double eps = o->stance_rel * tg_normal(&r) + o->drift * ((double)m / (nmeas * REPEATS) - 0.5);
            make_record(&c, o, &r, p, noise, eps, o->artefacts && m == moved,
                        o->artefacts && m == drop);
            snprintf(path, sizeof path, "%s/records/%s_%d.flac", dir, t->pt[p].name, k);
            if (write_flac(path, c.rec, msg, len))
                goto out;
        }
    }
    rc = 0;
out:
    free_ctx(&c);
    return rc;
}
