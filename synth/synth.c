/* synth.c - synthetic sessions: known transmissibility -> records on disk.
 *
 * Design.  Everything is built on the record's own DFT grid (f_k = k fs/N)
 * and brought to time by one inverse real FFT, so a record is exactly the
 * periodic signal whose spectrum is the model: the estimator's output can
 * then be compared with the truth line by line, with no leakage term.
 * Plate acceleration: A(w) = g P(w) S(w) e^{-j w (t0 + delta_r)}, with P the
 * 0.2 ms pulse (closed-form spectrum of a half-sine or rectangle), S a
 * high-pass suspension resonance -w^2 / (ws^2 - w^2 + 2j zeta ws w) (a
 * shaker plate has no net displacement at DC), g the amplitude of this
 * repeat and delta_r its trigger jitter (common to both channels, as in a
 * real DAQ).  LDV velocity: V(w) = A(w) T(w) / (j w) e^{-j w tau_d}.
 * Transmissibilities must decay inside the record (checked: the noise-free
 * response's last 5 % against its peak), otherwise the periodic extension
 * would wrap the tail onto the pulse.
 */
#include "synth.h"

#include <errno.h>
#include <fftw3.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"

enum { SYNTH_DROPOUT_FRAMES = 120 }; /* ~4.7 ms at 25.6 kHz, as LDV dropouts last */

synth_params synth_default_params(void)
{
    synth_params p;
    memset(&p, 0, sizeof p);
    p.points = synth_gp001_points(&p.npoint);
    p.specimen = "SYNTH";
    p.fs_hz = 25600;
    p.nframes = 32768;
    p.repeats = 3;
    p.pulse = SYNTH_PULSE_HALF_SINE;
    p.pulse_s = 0.2e-3;
    p.pulse_t0_s = 0.02;
    p.plate_peak_ms2 = 20;
    p.plate_hp_hz = 8;
    p.plate_hp_zeta = 0.5;
    p.amp_spread = 0.05;
    p.ref_sensitivity = 0.00102;
    p.ref_full_scale = 0.1;
    p.resp_sensitivity = 40;
    p.resp_full_scale = 10;
    p.noise_ref_ms2 = 1e-3;
    p.noise_resp_ms = 1e-5;
    p.jitter_s = 10e-6;
    p.seed = 1;
    p.format = SYNTH_FLAC24;
    p.max_tail = 1e-3;
    return p;
}

void synth_2dof_tf(void *user, int point, const double *f_hz, size_t nf, double complex *T)
{
    const synth_2dof *s = user;
    for (size_t k = 0; k < nf; k++) {
        double w = 2 * M_PI * f_hz[k];
        double complex z1 = s->k1 + I * w * s->c1, z2 = s->k2 + I * w * s->c2;
        /* [z1+z2-w^2 m1, -z2; -z2, z2-w^2 m2] x = [z1; 0] xb */
        double complex a = z1 + z2 - w * w * s->m1, b = -z2, d = z2 - w * w * s->m2;
        double complex det = a * d - b * b;
        double complex x1 = z1 * d / det, x2 = -b * z1 / det;
        T[k] = (point % 2) ? x2 : x1;
    }
}

/* Spectrum of the unit pulse starting at t = 0 (continuous FT). */
static double complex pulse_spectrum(synth_pulse kind, double tp, double w)
{
    if (kind == SYNTH_PULSE_RECT) {
        double x = w * tp / 2;
        double sinc = fabs(x) < 1e-12 ? 1 : sin(x) / x;
        return tp * sinc * cexp(-I * w * tp / 2);
    }
    double a = M_PI / tp;
    if (fabs(a * a - w * w) < 1e-9 * a * a)
        return -I * tp / 2; /* the removable singularity at w = pi / tp */
    return a * (1 + cexp(-I * w * tp)) / (a * a - w * w);
}

typedef struct {
    const synth_params *p;
    size_t n, nl;
    double *f;              /* f: [nl] line frequencies, Hz */
    double complex *plate;  /* plate: [nl] unit-amplitude plate spectrum, no delay */
    double complex *T;      /* T: [3][nl] transmissibility of the current point, work
                               spectrum, transmissibility of a moved repeat */
    double complex *spec;   /* spec: [nl] work spectrum (destroyed by c2r) */
    double *a, *v;          /* a, v: [n] plate acceleration m/s^2, velocity m/s */
    float *fbuf;            /* fbuf: [n][2] interleaved record for writing */
    double *dbuf;           /* dbuf: [n][2] */
    fftw_plan plan;
    double gain;            /* scales the unit plate spectrum to the requested peak */
    gsl_rng *rng;
} synth_ctx;

/* x = inverse DFT of spec (Hermitian half spectrum, lines 0..n/2). */
static void inverse(synth_ctx *c, const double complex *X, double *x)
{
    memcpy(c->spec, X, c->nl * sizeof *X);
    c->spec[0] = creal(c->spec[0]);
    c->spec[c->nl - 1] = creal(c->spec[c->nl - 1]); /* Nyquist line of an even n is real */
    fftw_execute_dft_c2r(c->plan, c->spec, x);
    for (size_t i = 0; i < c->n; i++)
        x[i] /= (double)c->n;
}

/* Noise-free plate and velocity of one repeat with amplitude g and delay. */
static void make_repeat(synth_ctx *c, double g, double delay_s, const double complex *T,
                        double complex *work)
{
    const synth_params *p = c->p;
    for (size_t k = 0; k < c->nl; k++)
        work[k] = c->gain * g * c->plate[k] * cexp(-I * 2 * M_PI * c->f[k] * delay_s);
    inverse(c, work, c->a);
    double tau = p->delay_us * 1e-6;
    for (size_t k = 0; k < c->nl; k++) {
        double w = 2 * M_PI * c->f[k];
        work[k] = k == 0 ? 0 : work[k] * T[k] / (I * w) * cexp(-I * w * tau);
    }
    inverse(c, work, c->v);
}

static double peak_abs(const double *x, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++)
        if (fabs(x[i]) > m)
            m = fabs(x[i]);
    return m;
}

static ema_status write_text(const char *path, const char *text, ema_error *err)
{
    FILE *fp = fopen(path, "w");
    if (!fp)
        return ema_error_set(err, EMA_EIO, path, 0, "cannot create: %s", strerror(errno));
    int bad = fputs(text, fp) == EOF;
    bad |= fclose(fp) != 0;
    return bad ? ema_error_set(err, EMA_EIO, path, 0, "write failed") : EMA_OK;
}

static ema_status write_manifest(const char *dir, const synth_params *p, ema_error *err)
{
    char path[EMA_PATH_MAX], text[4096];
    ema_status st = ema_path_join(path, sizeof path, dir, "session.ini", err);
    if (st)
        return st;
    snprintf(text, sizeof text,
             "; synthetic session written by synth_write_session (seed %llu)\n"
             "[session]\nspecimen = %s\nspecies = synthetic\ndate = 2026-12-01\n"
             "sample_rate = %.17g\nrepeats = %d\nrecords = records/{point}_{repeat}.%s\n"
             "points = points.csv\n\n"
             "[reference]\nchannel = 1\nquantity = acceleration\nunit = m/s^2\n"
             "sensitivity = %.17g\nfull_scale = %.17g\n\n"
             "[response]\nchannel = 2\nquantity = velocity\nunit = m/s\n"
             "sensitivity = %.17g\nfull_scale = %.17g\ndelay_us = %.17g\n",
             (unsigned long long)p->seed, p->specimen ? p->specimen : "SYNTH", p->fs_hz,
             p->repeats, p->format == SYNTH_FLAC24 ? "flac" : "wav", p->ref_sensitivity,
             p->ref_full_scale, p->resp_sensitivity, p->resp_full_scale, p->delay_us);
    return write_text(path, text, err);
}

static ema_status write_points(const char *dir, const synth_params *p, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, dir, "points.csv", err);
    if (st)
        return st;
    FILE *fp = fopen(path, "w");
    if (!fp)
        return ema_error_set(err, EMA_EIO, path, 0, "cannot create: %s", strerror(errno));
    int bad = fputs("point,part,x_mm,y_mm,z_mm\n", fp) == EOF;
    for (size_t i = 0; i < p->npoint; i++)
        bad |= fprintf(fp, "%s,%s,%.2f,%.2f,%.2f\n", p->points[i].name, p->points[i].part,
                       p->points[i].x_mm, p->points[i].y_mm, p->points[i].z_mm) < 0;
    bad |= fclose(fp) != 0;
    return bad ? ema_error_set(err, EMA_EIO, path, 0, "write failed") : EMA_OK;
}

static const synth_artefact *find_artefact(const synth_params *p, int point, int repeat,
                                           synth_artefact_kind kind)
{
    for (size_t i = 0; i < p->nartefact; i++)
        if (p->artefact[i].point == point && p->artefact[i].repeat == repeat &&
            p->artefact[i].kind == kind)
            return &p->artefact[i];
    return NULL;
}

static double amount_or(const synth_artefact *a, double dflt)
{
    return a && a->amount != 0 ? a->amount : dflt;
}

/* Write one record: a and v in physical units, artefacts applied. */
static ema_status write_record(synth_ctx *c, const char *path, int point, int repeat,
                               ema_error *err)
{
    const synth_params *p = c->p;
    if (find_artefact(p, point, repeat, SYNTH_MISSING))
        return EMA_OK;
    size_t n = c->n;
    double fs_ref = p->ref_full_scale / p->ref_sensitivity;    /* m/s^2 at full scale */
    double fs_resp = p->resp_full_scale / p->resp_sensitivity; /* m/s at full scale */
    const synth_artefact *art;
    if ((art = find_artefact(p, point, repeat, SYNTH_CLIP))) {
        double g = amount_or(art, 2.0) * fs_resp / peak_abs(c->v, n);
        for (size_t i = 0; i < n; i++)
            c->v[i] *= g;
    }
    if ((art = find_artefact(p, point, repeat, SYNTH_DROPOUT))) {
        size_t len = SYNTH_DROPOUT_FRAMES;
        size_t start = (size_t)((0.3 + 0.6 * gsl_rng_uniform(c->rng)) * (double)(n - len));
        double amp = amount_or(art, 0.3) * fs_resp, prev = 0;
        for (size_t i = 0; i < len; i++) {
            /* garbage with some correlation, as a decoder losing the carrier gives */
            double u = amp * (2 * gsl_rng_uniform(c->rng) - 1);
            prev = 0.5 * (prev + u);
            c->v[start + i] = 2 * prev;
        }
    }
    int nch = find_artefact(p, point, repeat, SYNTH_MONO) ? 1 : 2;
    size_t nfr = find_artefact(p, point, repeat, SYNTH_SHORT) ? n / 2 : n;
    for (size_t i = 0; i < nfr; i++) {
        double s[2] = {c->a[i] / fs_ref, c->v[i] / fs_resp};
        for (int ch = 0; ch < 2; ch++)
            s[ch] = s[ch] > 1 ? 1 : s[ch] < -1 ? -1 : s[ch]; /* the ADC clips at full scale */
        for (int ch = 0; ch < nch; ch++) {
            c->dbuf[i * (size_t)nch + (size_t)ch] = s[ch];
            c->fbuf[i * (size_t)nch + (size_t)ch] = (float)s[ch];
        }
    }
    int nan_mark = find_artefact(p, point, repeat, SYNTH_NAN) != NULL;
    int inf_mark = find_artefact(p, point, repeat, SYNTH_INF) != NULL;
    if (nan_mark || inf_mark) {
        size_t at = nfr / 2 * (size_t)nch + (size_t)(nch - 1);
        c->fbuf[at] = nan_mark ? NAN : INFINITY;
        c->fbuf[at + (size_t)nch] = nan_mark ? NAN : -INFINITY;
        c->dbuf[at] = c->fbuf[at];
        c->dbuf[at + (size_t)nch] = c->fbuf[at + (size_t)nch];
    }
    SF_INFO info;
    memset(&info, 0, sizeof info);
    info.samplerate = (int)lround(p->fs_hz) * (find_artefact(p, point, repeat, SYNTH_WRONG_RATE)
                                                   ? 2 : 1);
    info.channels = nch;
    info.format = p->format == SYNTH_FLAC24      ? (SF_FORMAT_FLAC | SF_FORMAT_PCM_24)
                  : p->format == SYNTH_WAV_FLOAT ? (SF_FORMAT_WAV | SF_FORMAT_FLOAT)
                                                 : (SF_FORMAT_WAV | SF_FORMAT_DOUBLE);
    SNDFILE *f = sf_open(path, SFM_WRITE, &info);
    if (!f)
        return ema_error_set(err, EMA_EIO, path, 0, "cannot create: %s", sf_strerror(NULL));
    sf_command(f, SFC_SET_CLIPPING, NULL, SF_TRUE);
    sf_count_t put = p->format == SYNTH_WAV_FLOAT
                         ? sf_writef_float(f, c->fbuf, (sf_count_t)nfr)
                         : sf_writef_double(f, c->dbuf, (sf_count_t)nfr);
    int bad = put != (sf_count_t)nfr;
    bad |= sf_close(f) != 0;
    return bad ? ema_error_set(err, EMA_EIO, path, 0, "write failed") : EMA_OK;
}

static ema_status check_params(const synth_params *p, ema_error *err)
{
    if (!p->tf || !p->points || !p->npoint)
        return ema_error_set(err, EMA_EARG, NULL, 0, "synth: no points or no transmissibility");
    if (!(p->fs_hz > 0) || p->nframes < 1024 || p->nframes % 2 || p->repeats < 1 ||
        !(p->pulse_s > 0) || !(p->pulse_t0_s >= 0) || !(p->plate_peak_ms2 > 0) ||
        !(p->ref_sensitivity > 0) || !(p->ref_full_scale > 0) || !(p->resp_sensitivity > 0) ||
        !(p->resp_full_scale > 0) || !(p->noise_ref_ms2 >= 0) || !(p->noise_resp_ms >= 0) ||
        !(p->jitter_s >= 0) || !(p->amp_spread >= 0) || !(p->plate_hp_hz > 0) ||
        !(p->plate_hp_zeta > 0) || !(p->max_tail > 0))
        return ema_error_set(err, EMA_EARG, NULL, 0, "synth: a setting is out of range");
    for (size_t i = 0; i < p->nartefact; i++) {
        const synth_artefact *a = &p->artefact[i];
        if (a->point < 0 || (size_t)a->point >= p->npoint || a->repeat < 1 ||
            a->repeat > p->repeats)
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "synth: artefact %zu at point %d repeat %d is outside the session",
                                 i, a->point, a->repeat);
        if ((a->kind == SYNTH_NAN || a->kind == SYNTH_INF) && p->format == SYNTH_FLAC24)
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "synth: FLAC holds integers, it cannot carry NaN or Inf");
    }
    return EMA_OK;
}

static void ctx_free(synth_ctx *c)
{
    if (c->plan)
        fftw_destroy_plan(c->plan);
    fftw_free(c->spec);
    fftw_free(c->a);
    fftw_free(c->v);
    free(c->f);
    free(c->plate);
    free(c->T);
    free(c->fbuf);
    free(c->dbuf);
    if (c->rng)
        gsl_rng_free(c->rng);
}

ema_status synth_write_session(const char *dir, const synth_params *p, ema_error *err)
{
    ema_status st = check_params(p, err);
    if (st)
        return st;
    char recdir[EMA_PATH_MAX];
    if ((st = ema_path_join(recdir, sizeof recdir, dir, "records", err)) ||
        (st = ema_mkdir_p(recdir, err)) || (st = write_manifest(dir, p, err)) ||
        (st = write_points(dir, p, err)))
        return st;

    synth_ctx c;
    memset(&c, 0, sizeof c);
    c.p = p;
    c.n = p->nframes;
    c.nl = c.n / 2 + 1;
    c.f = malloc(c.nl * sizeof *c.f);
    c.plate = malloc(c.nl * sizeof *c.plate);
    c.T = malloc(3 * c.nl * sizeof *c.T); /* T, then the work spectrum, then T moved */
    c.spec = fftw_malloc(c.nl * sizeof *c.spec);
    c.a = fftw_malloc(c.n * sizeof *c.a);
    c.v = fftw_malloc(c.n * sizeof *c.v);
    c.fbuf = malloc(2 * c.n * sizeof *c.fbuf);
    c.dbuf = malloc(2 * c.n * sizeof *c.dbuf);
    c.rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!(c.f && c.plate && c.T && c.spec && c.a && c.v && c.fbuf && c.dbuf && c.rng)) {
        ctx_free(&c);
        return ema_error_set(err, EMA_ENOMEM, dir, 0, "out of memory");
    }
    c.plan = fftw_plan_dft_c2r_1d((int)c.n, c.spec, c.a, FFTW_ESTIMATE);
    if (!c.plan) {
        ctx_free(&c);
        return ema_error_set(err, EMA_ENOMEM, dir, 0, "cannot make an FFT plan");
    }
    gsl_rng_set(c.rng, (unsigned long)p->seed);
    double ws = 2 * M_PI * p->plate_hp_hz;
    for (size_t k = 0; k < c.nl; k++) {
        c.f[k] = (double)k * p->fs_hz / (double)c.n;
        double w = 2 * M_PI * c.f[k];
        double complex S = -w * w / (ws * ws - w * w + 2 * I * p->plate_hp_zeta * ws * w);
        /* DFT of the sampled pulse ~ fs x its continuous spectrum */
        c.plate[k] = p->fs_hz * pulse_spectrum(p->pulse, p->pulse_s, w) * S *
                     cexp(-I * w * p->pulse_t0_s);
    }
    double complex *work = c.T + c.nl;
    c.gain = 1;
    for (size_t k = 0; k < c.nl; k++)
        work[k] = c.plate[k];
    inverse(&c, work, c.a);
    c.gain = p->plate_peak_ms2 / peak_abs(c.a, c.n);

    for (size_t i = 0; i < p->npoint && !st; i++) {
        if (!strcmp(p->points[i].part, "claw"))
            continue;
        p->tf(p->tf_user, (int)i, c.f, c.nl, c.T);
        /* the noise-free response must have decayed by the record's end */
        make_repeat(&c, 1.0, 0.0, c.T, work);
        size_t tail = c.n / 20;
        double s = 0;
        for (size_t k = c.n - tail; k < c.n; k++)
            s += c.v[k] * c.v[k];
        double ratio = sqrt(s / (double)tail) / peak_abs(c.v, c.n);
        if (!(ratio <= p->max_tail)) {
            st = ema_error_set(err, EMA_EARG, NULL, 0,
                               "synth: response of point %s does not decay in the record "
                               "(tail/peak %.3g > %.3g)",
                               p->points[i].name, ratio, p->max_tail);
            break;
        }
        for (int r = 1; r <= p->repeats && !st; r++) {
            double g = 1 + p->amp_spread * gsl_ran_gaussian(c.rng, 1.0);
            double delay = gsl_ran_gaussian(c.rng, 1.0) * p->jitter_s;
            const synth_artefact *mv = find_artefact(p, (int)i, r, SYNTH_MOVED);
            if (mv) {
                /* the moved stance: resonances shifted by the factor, amplitude 0.8 */
                double fac = amount_or(mv, 1.15);
                double *fs = (double *)c.dbuf; /* free until write_record */
                for (size_t k = 0; k < c.nl; k++)
                    fs[k] = c.f[k] / fac;
                double complex *Tm = c.T + 2 * c.nl;
                p->tf(p->tf_user, (int)i, fs, c.nl, Tm);
                for (size_t k = 0; k < c.nl; k++)
                    Tm[k] *= 0.8;
                make_repeat(&c, g, delay, Tm, work);
            } else {
                make_repeat(&c, g, delay, c.T, work);
            }
            for (size_t k = 0; k < c.n; k++) {
                c.a[k] += gsl_ran_gaussian(c.rng, p->noise_ref_ms2);
                c.v[k] += gsl_ran_gaussian(c.rng, p->noise_resp_ms);
            }
            char name[128], path[EMA_PATH_MAX];
            snprintf(name, sizeof name, "%s_%d.%s", p->points[i].name, r,
                     p->format == SYNTH_FLAC24 ? "flac" : "wav");
            st = ema_path_join(path, sizeof path, recdir, name, err);
            if (!st)
                st = write_record(&c, path, (int)i, r, err);
        }
    }
    ctx_free(&c);
    return st;
}
