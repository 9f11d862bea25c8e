/* test_fit_jacobian.c - the calibration's exact Jacobian (frequency,
 * damping, MAC-residual, log-FRF and mass rows) against central
 * differences of its residual vector, for models with every damping law
 * and part, at points away from any optimum (the data come from another,
 * perturbed structure with noise, so no residual is zero).  This checks
 * derivatives, not a fit: any data would do.  Models with the nuisance
 * geometry too: its joints are set clear of s_joint = 0, where a point at
 * its joint meets the clipped end of the point map (a kink; see
 * tests/test_model_deriv.c).
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fit_calib.h"
#include "harness.h"
#include "model.h"

static double rnd(uint64_t *s, double lo, double hi)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * (double)(*s >> 11) / 9007199254740992.0;
}

static const struct {
    const char *n, *part;
    double x, y;
} rows[] = {
    {"A1", "leg", -21.2, -28.4}, {"A3", "leg", -14.3, -18.5}, {"A5", "leg", -7.0, -8.1},
    {"B1", "leg", -28.5, -8.0},  {"B4", "leg", -14.0, -2.2},  {"C2", "leg", -25.4, 16.2},
    {"C5", "leg", -9.1, 10.2},   {"D1", "leg", -19.4, 37.4},  {"D4", "leg", -9.8, 22.0},
    {"E1", "leg", 19.4, 37.4},   {"E5", "leg", 6.5, 16.7},    {"F2", "leg", 25.4, 16.2},
    {"F5", "leg", 9.1, 10.2},    {"G1", "leg", 28.5, -8.0},   {"G3", "leg", 19.0, -4.2},
    {"H2", "leg", 17.9, -23.7},  {"H5", "leg", 7.0, -8.1},    {"K0", "cephalothorax", 0, 8},
    {"K2", "cephalothorax", 0, 13.5}, {"K3", "cephalothorax", -4.5, 8},
    {"L1", "abdomen", 0, -15},   {"L3", "abdomen", -5, -8},   {"L4", "abdomen", 5, -8},
};
enum { NP = sizeof rows / sizeof rows[0], NF = 30, MAXM = 6 };

static void perturb(mdl_model *m, uint64_t *seed, double spread)
{
    for (int i = 0; i < mdl_nparam(m); i++) {
        const mdl_param *p = mdl_param_info(m, i);
        double v;
        if (p->log_scale)
            v = p->value * exp(rnd(seed, -spread, spread));
        else if (!strncmp(p->name, "g_", 2))
            v = rnd(seed, -4, 4);
        else if (!strncmp(p->name, "eta_", 4))
            v = rnd(seed, 0.03, 0.12);
        else if (!strncmp(p->name, "cf_", 3))
            v = rnd(seed, 0.2, 0.8); /* N s^a/m: well inside underdamped, whatever the box */
        else if (!strncmp(p->name, "s_joint", 7))
            v = (rnd(seed, 0, 1) < 0.5 ? p->lo : p->hi) * rnd(seed, 0.15, 0.6);
        else if (!strncmp(p->name, "pivot", 5))
            v = rnd(seed, 0.3, 1.2);
        else if (!strncmp(p->name, "l_joint", 7))
            v = rnd(seed, 0.2, 1.1);
        else if (!strncmp(p->name, "kappa", 5))
            v = rnd(seed, 0.1, 0.9);
        else if (!strcmp(p->name, "y_cm"))
            v = rnd(seed, -0.4, 0.4) * p->hi;
        else
            v = p->lo + (p->hi - p->lo) * rnd(seed, 0.1, 0.4);
        mdl_param_set(m, i, v, NULL);
    }
}

int main(void)
{
    uint64_t seed = th_seed("test_fit_jacobian", 77);
    static mdl_point pts[NP];
    for (int i = 0; i < NP; i++) {
        memset(&pts[i], 0, sizeof pts[i]);
        snprintf(pts[i].name, sizeof pts[i].name, "%s", rows[i].n);
        snprintf(pts[i].part, sizeof pts[i].part, "%s", rows[i].part);
        pts[i].x_m = rows[i].x * 1e-3;
        pts[i].y_m = rows[i].y * 1e-3;
    }
    /* the data: a split, asymmetric structure with noise */
    mdl_spider_params sp;
    mdl_spider_default_params(&sp);
    mdl_spider_options to;
    mdl_spider_default_options(&to);
    to.body_split = 1;
    to.asymmetric = 1;
    to.geometry = 0; /* the data as this test was written for; the variants below vary it */
    ema_error err;
    mdl_model *truth = NULL;
    mdl_spider_create(&sp, &to, &truth, &err);
    mdl_set_points(truth, NP, pts, &err);
    perturb(truth, &seed, 0.2);
    static double freq[NF], coh[NP * NF], shape_w[NP], fe[MAXM], ze[MAXM];
    static double complex H[NP * NF], shape[MAXM * NP];
    for (int k = 0; k < NF; k++)
        freq[k] = 20 + 6.0 * k;
    mdl_input in;
    mdl_input_default(&in);
    mdl_transmissibility(truth, &in, NF, freq, NULL, H, &err);
    for (int i = 0; i < NP * NF; i++) {
        H[i] *= (1 + rnd(&seed, -0.05, 0.05)) * cexp(I * rnd(&seed, -0.05, 0.05));
        coh[i] = rnd(&seed, 0.5, 0.999);
    }
    for (int o = 0; o < NP; o++)
        shape_w[o] = rnd(&seed, 0.5, 1.5);
    mdl_mode md[64];
    static double complex sh[64 * NP];
    int nm = 0;
    mdl_modes(truth, &nm, md, NULL, sh, &err);
    int ne = 0;
    for (int r = 0; r < nm && ne < MAXM; r++)
        if (md[r].f_hz > 20 && md[r].f_hz < 200) {
            fe[ne] = md[r].f_hz * (1 + rnd(&seed, -0.02, 0.02));
            ze[ne] = md[r].zeta * (1 + rnd(&seed, -0.2, 0.2));
            for (int o = 0; o < NP; o++)
                shape[ne * NP + o] = sh[r * NP + o] * (1 + 0.05 * rnd(&seed, -1, 1));
            ne++;
        }
    fit_data d = {.npoint = NP, .points = pts, .nmode = ne, .f_hz = fe, .zeta = ze,
                  .shape = shape, .shape_w = shape_w, .nfreq = NF, .freq_hz = freq, .H = H,
                  .coh = coh, .frf_use = NULL, .mass_kg = mdl_total_mass(truth) * 1.01};
    CHECK(ne >= 3, "%d identified-like modes in the band", ne);

    static const struct {
        const char *what;
        mdl_law law;
        int split, asym, seg, grad, geom, side;
    } vs[] = {
        {"baseline viscous", MDL_LAW_VISCOUS, 0, 0, 1, 0, 0, 0},
        {"hysteretic, asymmetric", MDL_LAW_HYSTERETIC, 0, 1, 1, 0, 0, 0},
        {"fractional, body split", MDL_LAW_FRACTIONAL, 1, 0, 1, 0, 0, 0},
        {"two segments, base gradient", MDL_LAW_VISCOUS, 0, 0, 2, 1, 0, 0},
        {"geometry, viscous", MDL_LAW_VISCOUS, 0, 0, 1, 0, 1, 0},
        {"geometry, fractional, asymmetric, body split", MDL_LAW_FRACTIONAL, 1, 1, 1, 0, 1, 0},
        {"geometry, two segments, hysteretic", MDL_LAW_HYSTERETIC, 0, 0, 2, 0, 1, 0},
        {"geometry, side factors, fractional", MDL_LAW_FRACTIONAL, 0, 0, 1, 0, 1, 1},
    };
    for (size_t v = 0; v < sizeof vs / sizeof vs[0]; v++) {
        mdl_spider_options o;
        mdl_spider_default_options(&o);
        o.law = vs[v].law;
        o.body_split = vs[v].split;
        o.asymmetric = vs[v].asym;
        o.leg_segments = vs[v].seg;
        o.base_gradient = vs[v].grad;
        o.geometry = vs[v].geom;
        o.side_factors = vs[v].side;
        mdl_model *m = NULL;
        mdl_spider_create(&sp, &o, &m, &err);
        perturb(m, &seed, 0.15);
        fit_calib_params cp = fit_calib_default_params();
        fit_calib *c = NULL;
        fit_calib_create(m, &d, &cp, &c, &err);
        CHECK(c != NULL, "%s: calibration (%s)", vs[v].what, c ? "" : err.message);
        if (!c) {
            mdl_free(m);
            continue;
        }
        int nr = fit_calib_nres(c), n = mdl_nparam(m);
        double *r1 = malloc((size_t)nr * sizeof *r1), *r2 = malloc((size_t)nr * sizeof *r2);
        double *J1 = malloc((size_t)nr * n * sizeof *J1), *J2 = malloc((size_t)nr * n * sizeof *J2);
        ema_status s1 = fit_calib_jacobian(c, 1, r1, J1, &err);
        ema_status s2 = s1 ? s1 : fit_calib_jacobian(c, 0, r2, J2, &err);
        CHECK(s1 == EMA_OK && s2 == EMA_OK, "%s: both Jacobians (%s)", vs[v].what,
              s1 || s2 ? err.message : "");
        if (s1 == EMA_OK && s2 == EMA_OK) {
            double rd = 0, rs = 0;
            for (int i = 0; i < nr; i++)
                rd = fmax(rd, fabs(r1[i] - r2[i])), rs = fmax(rs, fabs(r1[i]));
            CHECK(rd <= 1e-12 * rs, "%s: the same residual vector (%d residuals)", vs[v].what,
                  nr);
            /* per relative change of each parameter, against the largest column */
            double big = 0, worst = 0;
            double *ej = calloc((size_t)n, sizeof *ej), *sj = calloc((size_t)n, sizeof *sj);
            for (int j = 0; j < n; j++) {
                const mdl_param *p = mdl_param_info(m, j);
                double sc = p->log_scale ? p->value : fmax(fabs(p->value), 1e-2 * (p->hi - p->lo));
                for (int i = 0; i < nr; i++) {
                    ej[j] = fmax(ej[j], fabs(J1[(size_t)i * n + j] - J2[(size_t)i * n + j]) * sc);
                    sj[j] = fmax(sj[j], fabs(J2[(size_t)i * n + j]) * sc);
                }
                big = fmax(big, sj[j]);
            }
            int wj = 0;
            for (int j = 0; j < n; j++) {
                double e = ej[j] / fmax(sj[j], 1e-4 * big);
                if (e > worst)
                    worst = e, wj = j;
            }
            double tol = mdl_is_frequency_dependent(m) ? 1e-4 : 1e-5;
            CHECK(worst < tol, "%s: exact Jacobian of %d parameters = central differences "
                  "(worst %.2g relative, %s)", vs[v].what, n, worst, mdl_param_info(m, wj)->name);
            if (vs[v].geom) {
                /* the geometry's columns on their own, and proof that the exact
                 * path ran (differences would agree bit for bit) */
                double gw = 0, dmax = 0;
                int ng = 0;
                for (int j = 0; j < n; j++) {
                    for (int i = 0; i < nr; i++)
                        dmax = fmax(dmax, fabs(J1[(size_t)i * n + j] - J2[(size_t)i * n + j]));
                    if (mdl_param_is_geometry(m, j))
                        ng++, gw = fmax(gw, ej[j] / fmax(sj[j], 1e-4 * big));
                }
                CHECK(ng > 0 && gw < tol && dmax > 0,
                      "%s: the %d geometry columns are exact (worst %.2g relative; exact and "
                      "differenced Jacobians differ by %.2g)",
                      vs[v].what, ng, gw, dmax);
            }
            free(ej), free(sj);
        }
        free(r1), free(r2), free(J1), free(J2);
        fit_calib_free(c);
        mdl_free(m);
    }
    mdl_free(truth);
    return th_done();
}
