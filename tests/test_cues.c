/* test_cues.c - the legs' sensed signals and the azimuth's Cramer-Rao bound
 * (model/cues.h), each against a slow reference written here:
 *   - the superposition of eight single-claw solves equals a direct solve of
 *     the model's own point source, with the joint's deformation computed
 *     by hand from the DOFs;
 *   - d s / d az equals central differences;
 *   - the propagation reference has the delays of the claws' distances over
 *     V (and, far away, of their distance along the wave over V);
 *   - a spider with massless legs held to the plate under a still body
 *     senses what the propagation reference senses;
 *   - the Fisher information equals a brute-force 3 x 3 Fisher matrix with
 *     the source's amplitude as nuisance, and the bound is what a
 *     Monte-Carlo maximum-likelihood estimator reaches;
 *   - a mirror-symmetric spider has mirror-symmetric acuity and cues, also
 *     with a split body; a base gradient of the shaker plate is left out;
 *   - acuity grows in proportion to the noise, and with the wave speed
 *     (in proportion to V where the delays are short against a period);
 *   - bad parameters are refused. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cues.h"
#include "harness.h"
#include "model.h"

static const double two_pi = 6.283185307179586;
static uint64_t rng;

static mdl_model *baseline(void)
{
    mdl_spider_params p;
    mdl_spider_options o;
    mdl_spider_default_params(&p);
    mdl_spider_default_options(&o);
    mdl_model *m = NULL;
    ema_error err;
    if (mdl_spider_create(&p, &o, &m, &err))
        printf("# %s\n", err.message);
    return m;
}

static mdl_cues *cues_of(const mdl_model *m, const mdl_cues_params *p)
{
    mdl_cues *c = NULL;
    ema_error err;
    if (mdl_cues_create(m, p, &c, &err))
        printf("# %s\n", err.message);
    return c;
}

static void claws_of(double claw[MDL_NLEG][2])
{
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    memcpy(claw, p.claw_xy, sizeof p.claw_xy);
}

/* Joint i's deformation from the DOFs of the one-body baseline: leg bounce
 * minus the body's motion at the joint, w + (y - y_c) phi + (x - x_c) theta. */
static double complex joint_by_hand(const mdl_model *m, const double complex *t, int nf, int k,
                                    int leg)
{
    char nm[32];
    snprintf(nm, sizeof nm, "joint_%s", mdl_leg_names[leg]);
    const mdl_connector *c = mdl_connector_info(m, mdl_connector_find(m, nm));
    const mdl_anchor *b = c->a.kind == MDL_AT_BODY ? &c->a : &c->b;
    snprintf(nm, sizeof nm, "leg_%s", mdl_leg_names[leg]);
    double complex w = t[(size_t)mdl_dof_find(m, "body_bounce") * nf + k];
    double complex ph = t[(size_t)mdl_dof_find(m, "body_pitch") * nf + k];
    double complex th = t[(size_t)mdl_dof_find(m, "body_roll") * nf + k];
    double complex g = t[(size_t)mdl_dof_find(m, nm) * nf + k];
    return g - (w + b->y_m * ph + b->x_m * th); /* the default body's centre is the origin */
}

static void test_superposition(void)
{
    mdl_model *m = baseline();
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 7.0;
    mdl_cues *c = cues_of(m, &p);
    CHECK(m && c, "baseline cues created");
    if (!m || !c)
        return;
    int nf = mdl_cues_nfreq(c), n = mdl_ndof(m);
    double complex *s = malloc(sizeof *s * MDL_NLEG * nf), *t = malloc(sizeof *t * n * nf);
    double worst = 0;
    for (int trial = 0; trial < 5; trial++) {
        double az = two_pi * th_rand_uniform(&rng);
        mdl_cues_signal(c, az, s, NULL);
        mdl_input in;
        mdl_input_point_source_default(&in);
        in.r_m = p.distance_m;
        in.alpha_rad = two_pi / 2 - az; /* the model's angle runs from -y, anticlockwise */
        in.v_mps = p.speed_m_s;
        in.beta_per_m = p.attenuation_per_m;
        ema_error err;
        if (mdl_transmissibility(m, &in, nf, mdl_cues_freq(c), t, NULL, &err)) {
            CHECK(0, "direct point-source solve: %s", err.message);
            break;
        }
        for (int k = 0; k < nf; k++) {
            double w = two_pi * mdl_cues_freq(c)[k];
            /* the model refers to the source; cues to the wave at the centre */
            double complex back = cexp((p.attenuation_per_m + I * w / p.speed_m_s) * p.distance_m);
            for (int i = 0; i < MDL_NLEG; i++) {
                double complex ref = joint_by_hand(m, t, nf, k, i) * back;
                double e = cabs(s[(size_t)i * nf + k] - ref) / fmax(cabs(ref), 1e-12);
                worst = fmax(worst, e);
            }
        }
    }
    CHECK(worst < 1e-9, "eight single-claw solves = the model's point source, joints by hand "
                        "(worst relative error %.2e)", worst);
    free(s);
    free(t);
    mdl_cues_free(c);
    mdl_free(m);
}

static void test_derivative(void)
{
    mdl_model *m = baseline();
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 9.0;
    p.q = 18;
    mdl_cues *c = cues_of(m, &p);
    if (!c) {
        CHECK(0, "cues created");
        mdl_free(m);
        return;
    }
    int nf = mdl_cues_nfreq(c);
    size_t nv = (size_t)MDL_NLEG * nf;
    double complex *s = malloc(sizeof *s * nv * 4);
    double complex *ds = s + nv, *sp = s + 2 * nv, *sm = s + 3 * nv;
    double az = two_pi * th_rand_uniform(&rng), h = 1e-5, worst = 0;
    mdl_cues_signal(c, az, s, ds);
    mdl_cues_signal(c, az + h, sp, NULL);
    mdl_cues_signal(c, az - h, sm, NULL);
    double scale = 0;
    for (size_t v = 0; v < nv; v++)
        scale = fmax(scale, cabs(ds[v]));
    for (size_t v = 0; v < nv; v++)
        worst = fmax(worst, cabs(ds[v] - (sp[v] - sm[v]) / (2 * h)) / scale);
    CHECK(worst < 1e-7, "d s / d az = central differences (az %.4f rad, worst %.2e)", az, worst);
    free(s);
    mdl_cues_free(c);
    mdl_free(m);
}

/* Delays -arg(s_i)/w of the propagation reference against the geometry. */
static void test_propagation_delays(void)
{
    double claw[MDL_NLEG][2];
    claws_of(claw);
    for (int far = 0; far < 2; far++) {
        mdl_cues_params p;
        mdl_cues_default_params(&p);
        p.band_hz[0] = 20;
        p.band_hz[1] = 60;
        p.df_hz = 20;
        p.distance_m = far ? 1e4 : 0.2;
        mdl_cues *c = NULL;
        ema_error err;
        mdl_cues_create_propagation(claw, &p, &c, &err);
        int nf = mdl_cues_nfreq(c);
        double complex *s = malloc(sizeof *s * MDL_NLEG * nf);
        double worst = 0, amp = 0;
        for (int trial = 0; trial < 8; trial++) {
            double az = two_pi * th_rand_uniform(&rng);
            double src[2] = {p.distance_m * sin(az), p.distance_m * cos(az)};
            double kx = -sin(az), ky = -cos(az); /* the wave travels from the source inward */
            mdl_cues_signal(c, az, s, NULL);
            for (int k = 0; k < nf; k++)
                for (int i = 0; i < MDL_NLEG; i++)
                    for (int j = 0; j < MDL_NLEG; j++) {
                        double w = two_pi * mdl_cues_freq(c)[k];
                        double dt = -carg(s[(size_t)i * nf + k] / s[(size_t)j * nf + k]) / w;
                        double want;
                        if (far)
                            want = ((claw[i][0] - claw[j][0]) * kx +
                                    (claw[i][1] - claw[j][1]) * ky) / p.speed_m_s;
                        else
                            want = (hypot(src[0] - claw[i][0], src[1] - claw[i][1]) -
                                    hypot(src[0] - claw[j][0], src[1] - claw[j][1])) /
                                   p.speed_m_s;
                        worst = fmax(worst, fabs(dt - want));
                        double ra = cabs(s[(size_t)i * nf + k] / s[(size_t)j * nf + k]);
                        double rw = exp(-p.attenuation_per_m * want * p.speed_m_s);
                        amp = fmax(amp, fabs(ra / rw - 1));
                    }
        }
        CHECK(worst < (far ? 1e-8 : 1e-12),
              "propagation: inter-leg time differences = %s / V (worst %.2e s)",
              far ? "claw distance along the wave (source 10 km away)"
                  : "difference of the claws' distances from the source",
              worst);
        CHECK(amp < (far ? 1e-5 : 1e-12),
              "propagation: inter-leg amplitude ratios exp(-beta dr), dr as the delays' (%.2e)",
              amp);
        free(s);
        mdl_cues_free(c);
    }
}

/* Massless legs held to the plate under a still body (every leg's joint
 * deformation = its claw's motion): the model's cues become the
 * propagation reference's. */
static void test_rigid_legs(void)
{
    mdl_model *m = baseline();
    ema_error err;
    const char *heavy[] = {"m_body", "i_pitch", "i_roll"};
    for (int i = 0; i < 3; i++) {
        int pi = mdl_param_find(m, heavy[i]);
        mdl_param_set(m, pi, mdl_param_get(m, pi) * 1e9, &err);
    }
    for (int pr = 0; pr < MDL_NPAIR; pr++) {
        char nm[32];
        snprintf(nm, sizeof nm, "m_leg_%s", mdl_pair_names[pr]);
        int pi = mdl_param_find(m, nm);
        mdl_param_set(m, pi, mdl_param_get(m, pi) * 1e-6, &err);
        snprintf(nm, sizeof nm, "k_ground_%s", mdl_pair_names[pr]);
        pi = mdl_param_find(m, nm);
        mdl_param_set(m, pi, mdl_param_get(m, pi) * 1e6, &err);
    }
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 5;
    mdl_cues *c = cues_of(m, &p), *r = NULL;
    double claw[MDL_NLEG][2];
    claws_of(claw);
    mdl_cues_create_propagation(claw, &p, &r, &err);
    int nf = mdl_cues_nfreq(c);
    double complex *s = malloc(sizeof *s * MDL_NLEG * nf * 2), *q = s + MDL_NLEG * nf;
    double worst = 0, worst_acuity = 0;
    for (int a = 0; a < 72; a += 5) {
        double az = a * two_pi / 72;
        mdl_cues_signal(c, az, s, NULL);
        mdl_cues_signal(r, az, q, NULL);
        for (int v = 0; v < MDL_NLEG * nf; v++)
            worst = fmax(worst, cabs(s[v] - q[v]) / cabs(q[v]));
        double ac = mdl_cues_bound_deg(mdl_cues_fisher(c, az, NULL), 180);
        double ar = mdl_cues_bound_deg(mdl_cues_fisher(r, az, NULL), 180);
        worst_acuity = fmax(worst_acuity, fabs(ac / ar - 1));
    }
    CHECK(worst < 1e-3, "massless legs on the plate under a still body: the sensed signals are "
                        "the propagation reference's (worst relative %.2e)", worst);
    CHECK(worst_acuity < 1e-3, "... and so is the acuity (worst relative %.2e)", worst_acuity);
    free(s);
    mdl_cues_free(c);
    mdl_cues_free(r);
    mdl_free(m);
}

/* The 3 x 3 real Fisher matrix of (az, Re A, Im A) for mean A s(az), from
 * central differences of s, with A's rows taken out (Schur complement). */
static double fisher_brute(mdl_cues *c, double az, double noise, int k)
{
    int nf = mdl_cues_nfreq(c);
    double complex *s = malloc(sizeof *s * MDL_NLEG * nf * 3);
    double complex *sp = s + MDL_NLEG * nf, *sm = sp + MDL_NLEG * nf;
    double h = 1e-6;
    mdl_cues_signal(c, az, s, NULL);
    mdl_cues_signal(c, az + h, sp, NULL);
    mdl_cues_signal(c, az - h, sm, NULL);
    /* d mean / d theta for theta = (az, Re A, Im A) at A = 1 */
    double complex d[3][MDL_NLEG];
    for (int i = 0; i < MDL_NLEG; i++) {
        size_t v = (size_t)i * nf + k;
        d[0][i] = (sp[v] - sm[v]) / (2 * h);
        d[1][i] = s[v];
        d[2][i] = I * s[v];
    }
    double F[3][3];
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            double complex acc = 0;
            for (int i = 0; i < MDL_NLEG; i++)
                acc += conj(d[a][i]) * d[b][i];
            F[a][b] = 2.0 / (noise * noise) * creal(acc);
        }
    double det = F[1][1] * F[2][2] - F[1][2] * F[2][1];
    double inv[2][2] = {{F[2][2] / det, -F[1][2] / det}, {-F[2][1] / det, F[1][1] / det}};
    double schur = F[0][0];
    for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++)
            schur -= F[0][1 + a] * inv[a][b] * F[1 + b][0];
    free(s);
    return schur;
}

/* The concentrated log-likelihood of az for lines y [8][nf]: the source's
 * amplitude at each line at its best, sum |s^H y|^2 / |s|^2. */
static double loglik(const mdl_cues *c, double az, const double complex *y, double complex *s)
{
    int nf = mdl_cues_nfreq(c);
    mdl_cues_signal(c, az, s, NULL);
    double l = 0;
    for (int k = 0; k < nf; k++) {
        double complex sy = 0;
        double ss = 0;
        for (int i = 0; i < MDL_NLEG; i++) {
            size_t v = (size_t)i * nf + k;
            sy += conj(s[v]) * y[v];
            ss += creal(conj(s[v]) * s[v]);
        }
        l += creal(sy * conj(sy)) / ss;
    }
    return l;
}

static void test_crb(void)
{
    mdl_model *m = baseline();
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.band_hz[0] = 60;
    p.band_hz[1] = 140;
    p.df_hz = 20;
    p.noise = 0.02;
    mdl_cues *c = cues_of(m, &p);
    int nf = mdl_cues_nfreq(c);
    double az0 = two_pi * (0.1 + 0.3 * th_rand_uniform(&rng));
    double *jl = malloc(sizeof *jl * nf);
    double J = mdl_cues_fisher(c, az0, jl), worst = 0;
    for (int k = 0; k < nf; k++)
        worst = fmax(worst, fabs(fisher_brute(c, az0, p.noise, k) / jl[k] - 1));
    CHECK(worst < 1e-6, "Fisher information of each line = the brute-force 3 x 3 Fisher matrix "
                        "with the amplitude as nuisance (worst relative %.2e)", worst);
    double crb = 1 / sqrt(J);
    size_t nv = (size_t)MDL_NLEG * nf;
    double complex *s0 = malloc(sizeof *s0 * nv * 3), *y = s0 + nv, *ws = y + nv;
    mdl_cues_signal(c, az0, s0, NULL);
    int trials = 400;
    double sum = 0, sum2 = 0;
    for (int t = 0; t < trials; t++) {
        for (int k = 0; k < nf; k++) {
            /* an unknown source amplitude and phase per line */
            double complex A = (0.5 + th_rand_uniform(&rng)) * cexp(I * two_pi * th_rand_uniform(&rng));
            for (int i = 0; i < MDL_NLEG; i++) {
                size_t v = (size_t)i * nf + k;
                double complex n = p.noise / sqrt(2.0) *
                                   (th_rand_normal(&rng) + I * th_rand_normal(&rng));
                y[v] = A * s0[v] + n;
            }
        }
        /* amplitudes drawn in 0.5..1.5 instead of 1: the bound scales as 1/|A|, so the
           estimator is compared with the bound of its mean information below */
        double best = az0, lb = -1;
        for (int g = -60; g <= 60; g++) {
            double a = az0 + g * 0.1 * crb;
            double l = loglik(c, a, y, ws);
            if (l > lb) {
                lb = l;
                best = a;
            }
        }
        double lo = best - 0.1 * crb, hi = best + 0.1 * crb; /* golden section */
        const double gr = 0.6180339887498949;
        for (int it = 0; it < 40; it++) {
            double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
            if (loglik(c, x1, y, ws) > loglik(c, x2, y, ws))
                hi = x2;
            else
                lo = x1;
        }
        double e = 0.5 * (lo + hi) - az0;
        sum += e;
        sum2 += e * e;
    }
    /* E|A|^2 of U(0.5, 1.5) is 13/12: the information of an average trial */
    double want = crb / sqrt(13.0 / 12.0);
    double mean = sum / trials, sd = sqrt(sum2 / trials - mean * mean);
    printf("# CRB %.4f deg, Monte-Carlo ML sd %.4f deg over %d trials (az %.1f deg)\n",
           want * 360 / two_pi, sd * 360 / two_pi, trials, az0 * 360 / two_pi);
    CHECK(fabs(sd / want - 1) < 0.15, "Monte-Carlo ML azimuth estimates' sd = the CRB within 15 %% "
                                      "(%.4f vs %.4f deg)", sd * 360 / two_pi, want * 360 / two_pi);
    CHECK(fabs(mean) < 4 * sd / sqrt(trials), "... and unbiased (mean error %.2e rad)", mean);
    free(jl);
    free(s0);
    mdl_cues_free(c);
    mdl_free(m);
}

static void test_mirror(void)
{
    mdl_model *m = baseline();
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 4;
    mdl_cues *c = cues_of(m, &p);
    int nf = mdl_cues_nfreq(c);
    double complex *s = malloc(sizeof *s * MDL_NLEG * nf * 2), *q = s + MDL_NLEG * nf;
    double worst = 0, worst_cue = 0;
    for (int a = 1; a < 36; a++) {
        double az = a * two_pi / 72;
        double l = mdl_cues_fisher(c, az, NULL), r = mdl_cues_fisher(c, -az, NULL);
        worst = fmax(worst, fabs(l / r - 1));
        mdl_cues_signal(c, az, s, NULL);
        mdl_cues_signal(c, -az, q, NULL);
        for (int i = 0; i < MDL_NLEG; i++)
            for (int k = 0; k < nf; k++)
                worst_cue = fmax(worst_cue, cabs(s[(size_t)i * nf + k] -
                                                 q[(size_t)(MDL_NLEG - 1 - i) * nf + k]) /
                                                cabs(s[(size_t)i * nf + k]));
    }
    CHECK(worst < 1e-9, "symmetric spider: acuity at +az = at -az (worst relative %.2e)", worst);
    CHECK(worst_cue < 1e-9, "... and each leg senses at +az what its mirror senses at -az (%.2e)",
          worst_cue);
    free(s);
    mdl_cues_free(c);
    mdl_free(m);
}

/* The extensions: a split body is still mirror-symmetric; the shaker
 * plate's base gradient does not enter the substrate wave. */
static void test_extensions(void)
{
    mdl_spider_params sp;
    mdl_spider_options o;
    mdl_spider_default_params(&sp);
    mdl_spider_default_options(&o);
    o.body_split = 1;
    o.base_gradient = 1;
    mdl_model *m = NULL, *flat = NULL;
    ema_error err;
    if (mdl_spider_create(&sp, &o, &m, &err) || mdl_copy(m, &flat, &err)) {
        CHECK(0, "split model with a gradient: %s", err.message);
        return;
    }
    mdl_param_set(m, mdl_param_find(m, "g_x"), 3.0, &err);
    mdl_param_set(m, mdl_param_find(m, "g_y"), -2.0, &err);
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 6;
    mdl_cues *c = cues_of(m, &p), *f = cues_of(flat, &p);
    double worst_mirror = 0, worst_flat = 0;
    for (int a = 1; c && f && a < 36; a += 3) {
        double az = a * two_pi / 72;
        double l = mdl_cues_fisher(c, az, NULL), r = mdl_cues_fisher(c, -az, NULL);
        worst_mirror = fmax(worst_mirror, fabs(l / r - 1));
        worst_flat = fmax(worst_flat, fabs(l / mdl_cues_fisher(f, az, NULL) - 1));
    }
    CHECK(c && f && worst_mirror < 1e-9,
          "split body: acuity mirror-symmetric about the body axis (%.2e)", worst_mirror);
    CHECK(c && f && worst_flat < 1e-12,
          "a base gradient (g_x 3, g_y -2 1/m) leaves the cues as without it (%.2e)", worst_flat);
    mdl_cues_free(c);
    mdl_cues_free(f);
    mdl_free(m);
    mdl_free(flat);
}

/* Mean band acuity over the 72 azimuths. */
static double mean_acuity(const mdl_model *m, const mdl_cues_params *p)
{
    mdl_cues *c = NULL;
    ema_error err;
    if (m)
        c = cues_of(m, p);
    else {
        double claw[MDL_NLEG][2];
        claws_of(claw);
        mdl_cues_create_propagation(claw, p, &c, &err);
    }
    if (!c)
        return NAN;
    double sum = 0;
    for (int a = 0; a < 72; a++)
        sum += mdl_cues_bound_deg(mdl_cues_fisher(c, a * two_pi / 72, NULL), 1e9);
    mdl_cues_free(c);
    return sum / 72;
}

static void test_trends(void)
{
    mdl_model *m = baseline();
    mdl_cues_params p;
    mdl_cues_default_params(&p);
    p.df_hz = 5;
    for (int which = 0; which < 2; which++) {
        const mdl_model *x = which ? m : NULL;
        const char *nm = which ? "baseline" : "propagation";
        double base = mean_acuity(x, &p);
        mdl_cues_params q = p;
        q.noise = 3 * p.noise;
        CHECK_CLOSE(mean_acuity(x, &q) / base, 3.0, 1e-9, "%s: acuity x3 with noise x3", nm);
        double prev = 0;
        int up = 1;
        for (double v = 20; v <= 320; v *= 2) {
            q = p;
            q.speed_m_s = v;
            double a = mean_acuity(x, &q);
            printf("# %s: V %g m/s, mean acuity %.3f deg\n", nm, v, a);
            up &= a > prev;
            prev = a;
        }
        CHECK(up, "%s: acuity worsens at every doubling of V from 20 to 320 m/s", nm);
        /* delays short against a period: the phase differences are w dt, so the
           information falls as 1/V^2 */
        q = p;
        q.band_hz[0] = 1;
        q.band_hz[1] = 3;
        q.df_hz = 1;
        q.attenuation_per_m = 0;
        double a1 = mean_acuity(x, &q);
        q.speed_m_s *= 2;
        CHECK_CLOSE(mean_acuity(x, &q) / a1, 2.0, 2e-3,
                    "%s: at 1-3 Hz acuity doubles when V doubles", nm);
    }
    mdl_free(m);
}

static void test_bad(void)
{
    mdl_cues_params p;
    ema_error err;
    mdl_cues *c = NULL;
    double claw[MDL_NLEG][2] = {{0}};
    double *fields[] = {&p.speed_m_s, &p.distance_m, &p.noise, &p.df_hz};
    for (int i = 0; i < 4; i++) {
        mdl_cues_default_params(&p);
        *fields[i] = 0;
        CHECK(mdl_cues_create_propagation(claw, &p, &c, &err) == EMA_EARG && !c,
              "parameter %d at 0 refused: %s", i, err.message);
    }
    mdl_cues_default_params(&p);
    p.band_hz[1] = p.band_hz[0];
    CHECK(mdl_cues_check_params(&p, &err) == EMA_EARG, "an empty band refused");
    mdl_cues_default_params(&p);
    p.df_hz = 1e-4;
    CHECK(mdl_cues_check_params(&p, &err) == EMA_EARG, "too many lines refused");
    mdl_cues_default_params(&p);
    p.attenuation_per_m = NAN;
    CHECK(mdl_cues_check_params(&p, &err) == EMA_EARG, "a NaN attenuation refused");
    /* a model without the spider's joints */
    mdl_desc *d = mdl_desc_create();
    mdl_param pm = {.name = "m", .unit = "kg", .value = 1, .lo = 0.1, .hi = 10, .log_scale = 1};
    int im;
    mdl_desc_add_param(d, &pm, &im, &err);
    mdl_mass ms = {.name = "mass", .pt_lo = 1, .pt_hi = 5, .p_m = im};
    mdl_desc_add_mass(d, &ms, NULL, &err);
    mdl_model *m = NULL;
    mdl_create(d, &m, &err);
    mdl_desc_free(d);
    mdl_cues_default_params(&p);
    CHECK(m && mdl_cues_create(m, &p, &c, &err) == EMA_EARG && !c,
          "a model without joint_<leg> connectors refused: %s", err.message);
    mdl_free(m);
}

int main(void)
{
    rng = th_seed("test_cues", 27);
    test_superposition();
    test_derivative();
    test_propagation_delays();
    test_rigid_legs();
    test_crb();
    test_mirror();
    test_extensions();
    test_trends();
    test_bad();
    return th_done();
}
