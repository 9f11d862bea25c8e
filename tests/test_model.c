/* test_model.c - the lumped model: closed-form 1- and 2-DOF cases, modal
 * superposition against the direct solve, assembly identities, symmetry,
 * the point source limit, the sign convention, and each extension reducing
 * to the baseline at its neutral value. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "harness.h"
#include "model.h"
#include "tune.h"

static const double two_pi = 6.283185307179586;

static mdl_param param(const char *name, const char *unit, double v)
{
    mdl_param p;
    memset(&p, 0, sizeof p);
    snprintf(p.name, sizeof p.name, "%s", name);
    snprintf(p.unit, sizeof p.unit, "%s", unit);
    p.value = v;
    p.lo = v / 10;
    p.hi = v * 10;
    p.log_scale = 1;
    return p;
}

static mdl_connector vconn(const char *name, mdl_anchor a, mdl_anchor b, int pk, int pc)
{
    mdl_connector c;
    memset(&c, 0, sizeof c);
    snprintf(c.name, sizeof c.name, "%s", name);
    c.kind = MDL_CONN_VERTICAL;
    c.a = a;
    c.b = b;
    c.p_k = pk;
    c.p_c = pc;
    c.p_eta = c.p_cfrac = c.p_alpha = -1;
    c.p_phase_slope = c.p_phase_curve = c.p_damper_slope = c.p_damper_curve = -1;
    return c;
}

/* A chain ground - k1,c1 - m1 - k2,c2 - m2 (nm = 1 or 2 masses); law adds
 * a loss factor (eta >= 0) or fractional term (cf > 0) to the first
 * spring. */
static mdl_model *chain(int nm, const double *m, const double *k, const double *c, double eta,
                        double cf, double alpha)
{
    ema_error e;
    mdl_desc *d = mdl_desc_create();
    int pm[2], pk[2], pc[2], pe = -1, pf = -1, pa = -1, mi[2];
    char nb[16];
    for (int i = 0; i < nm; i++) {
        snprintf(nb, sizeof nb, "m%d", i + 1);
        mdl_param p = param(nb, "kg", m[i]);
        mdl_desc_add_param(d, &p, &pm[i], &e);
        snprintf(nb, sizeof nb, "k%d", i + 1);
        p = param(nb, "N/m", k[i]);
        mdl_desc_add_param(d, &p, &pk[i], &e);
        snprintf(nb, sizeof nb, "c%d", i + 1);
        p = param(nb, "N s/m", c[i]);
        mdl_desc_add_param(d, &p, &pc[i], &e);
        mdl_mass ms;
        memset(&ms, 0, sizeof ms);
        snprintf(ms.name, sizeof ms.name, "mass%d", i + 1);
        ms.p_m = pm[i];
        mdl_desc_add_mass(d, &ms, &mi[i], &e);
    }
    if (eta >= 0) {
        mdl_param p = param("eta", "1", eta);
        p.log_scale = 0;
        p.lo = 0;
        p.hi = 1;
        mdl_desc_add_param(d, &p, &pe, &e);
    }
    if (cf > 0) {
        mdl_param p = param("cf", "N s^a/m", cf);
        mdl_desc_add_param(d, &p, &pf, &e);
        p = param("alpha", "1", alpha);
        mdl_desc_add_param(d, &p, &pa, &e);
    }
    mdl_anchor g = {MDL_AT_GROUND, 0, 0.0, 0.0};
    mdl_anchor a0 = {MDL_AT_MASS, mi[0], 0, 0};
    mdl_connector cn = vconn("ground", a0, g, pk[0], pc[0]);
    cn.p_eta = pe;
    cn.p_cfrac = pf;
    cn.p_alpha = pa;
    mdl_desc_add_connector(d, &cn, NULL, &e);
    if (nm == 2) {
        mdl_anchor a1 = {MDL_AT_MASS, mi[1], 0, 0};
        cn = vconn("link", a1, a0, pk[1], pc[1]);
        mdl_desc_add_connector(d, &cn, NULL, &e);
    }
    mdl_model *md = NULL;
    mdl_create(d, &md, &e);
    mdl_desc_free(d);
    return md;
}

static double rnd(uint64_t *s, double lo, double hi)
{
    return lo * pow(hi / lo, th_rand_uniform(s));
}

static void test_one_dof(uint64_t *seed)
{
    for (int trial = 0; trial < 5; trial++) {
        double m = rnd(seed, 1e-4, 1.0), k = rnd(seed, 10, 1e6);
        double zeta = rnd(seed, 0.005, 0.5), c = 2 * zeta * sqrt(k * m);
        mdl_model *md = chain(1, &m, &k, &c, -1, 0, 0);
        CHECK(md != NULL, "1-DOF model builds");
        if (!md)
            return;
        int nm;
        mdl_mode mo[1];
        ema_error e;
        CHECK(mdl_modes(md, &nm, mo, NULL, NULL, &e) == EMA_OK && nm == 1, "1-DOF: one mode");
        double wn = sqrt(k / m);
        CHECK_CLOSE(mo[0].f_hz, wn / two_pi, 1e-9 * wn, "1-DOF frequency sqrt(k/m)/2pi");
        CHECK_CLOSE(mo[0].zeta, zeta, 1e-9, "1-DOF damping ratio c/(2 sqrt(km))");
        double f[3] = {0.3 * wn / two_pi, wn / two_pi, 3 * wn / two_pi};
        double complex t[3];
        mdl_input in;
        mdl_input_default(&in);
        CHECK(mdl_transmissibility(md, &in, 3, f, t, NULL, &e) == EMA_OK, "1-DOF FRF solves");
        double worst = 0;
        for (int i = 0; i < 3; i++) {
            double w = two_pi * f[i];
            double complex ref = (k + I * w * c) / (k - w * w * m + I * w * c);
            worst = fmax(worst, cabs(t[i] - ref) / cabs(ref));
        }
        CHECK(worst < 1e-12, "1-DOF transmissibility (k+jwc)/(k-w^2m+jwc), rel err %.2g", worst);
        mdl_free(md);
    }
}

static void test_two_dof(uint64_t *seed)
{
    for (int trial = 0; trial < 5; trial++) {
        double m[2] = {rnd(seed, 1e-3, 1), rnd(seed, 1e-3, 1)};
        double k[2] = {rnd(seed, 100, 1e5), rnd(seed, 100, 1e5)};
        double beta = rnd(seed, 1e-5, 1e-3); /* proportional: C = beta K */
        double c[2] = {beta * k[0], beta * k[1]};
        mdl_model *md = chain(2, m, k, c, -1, 0, 0);
        int nm;
        mdl_mode mo[2];
        ema_error e;
        CHECK(md && mdl_modes(md, &nm, mo, NULL, NULL, &e) == EMA_OK, "2-DOF modes");
        if (!md)
            return;
        /* det(K - w^2 M) = 0: m1 m2 w^4 - (m1 k2 + m2 (k1 + k2)) w^2 + k1 k2 = 0 */
        double a = m[0] * m[1], b = -(m[0] * k[1] + m[1] * (k[0] + k[1])), cc = k[0] * k[1];
        double disc = sqrt(b * b - 4 * a * cc);
        double w2[2] = {(-b - disc) / (2 * a), (-b + disc) / (2 * a)};
        int nunder = 0;
        for (int r = 0; r < 2; r++) {
            double wr = sqrt(w2[r]), zr = beta * wr / 2;
            if (zr >= 1)
                continue;
            nunder++;
            CHECK_CLOSE(mo[r].f_hz, wr / two_pi, 1e-8 * wr, "2-DOF mode %d frequency", r + 1);
            CHECK_CLOSE(mo[r].zeta, zr, 1e-8, "2-DOF mode %d damping beta*w/2", r + 1);
        }
        CHECK(nm == nunder, "2-DOF: %d oscillating modes", nunder);
        double f[4], wn1 = sqrt(w2[0]) / two_pi, wn2 = sqrt(w2[1]) / two_pi;
        f[0] = 0.5 * wn1;
        f[1] = wn1;
        f[2] = sqrt(wn1 * wn2);
        f[3] = 2 * wn2;
        double complex t[2 * 4];
        mdl_input in;
        mdl_input_default(&in);
        CHECK(mdl_transmissibility(md, &in, 4, f, t, NULL, &e) == EMA_OK, "2-DOF FRF solves");
        double worst = 0;
        for (int i = 0; i < 4; i++) {
            double w = two_pi * f[i];
            double complex z11 = k[0] + k[1] - w * w * m[0] + I * w * (c[0] + c[1]);
            double complex z12 = -(k[1] + I * w * c[1]);
            double complex z22 = k[1] - w * w * m[1] + I * w * c[1];
            double complex f1 = k[0] + I * w * c[0], det = z11 * z22 - z12 * z12;
            double complex q1 = f1 * z22 / det, q2 = -z12 * f1 / det;
            worst = fmax(worst, cabs(t[0 * 4 + i] - q1) / cabs(q1));
            worst = fmax(worst, cabs(t[1 * 4 + i] - q2) / cabs(q2));
        }
        CHECK(worst < 1e-10, "2-DOF transmissibilities by Cramer's rule, rel err %.2g", worst);
        mdl_free(md);
    }
}

static void test_frequency_dependent_1dof(void)
{
    double m = 1e-3, k = 400, c = 0.01;
    /* hysteretic: m l^2 + j w c + k(1 + j eta) with w = Im l, exact fixed point */
    mdl_model *md = chain(1, &m, &k, &c, 0.3, 0, 0);
    int nm;
    mdl_mode mo[1];
    ema_error e;
    CHECK(md && mdl_modes(md, &nm, mo, NULL, NULL, &e) == EMA_OK && nm == 1,
          "hysteretic 1-DOF: one mode");
    double complex l = mo[0].lambda;
    /* the law at w = Im l: k + j w c + j k eta, i.e. equivalent viscous c + k eta / w */
    double w = cimag(l);
    double complex res = m * l * l + l * (c + k * 0.3 / w) + k;
    CHECK(cabs(res) < 1e-8 * k, "hysteretic 1-DOF: lambda solves the law at its own Im lambda "
                                "(residual %.2g)",
          cabs(res));
    CHECK(mdl_is_frequency_dependent(md), "a loss factor makes the model frequency dependent");
    mdl_free(md);
    md = chain(1, &m, &k, &c, -1, 0.05, 0.4);
    CHECK(md && mdl_modes(md, &nm, mo, NULL, NULL, &e) == EMA_OK && nm == 1,
          "fractional 1-DOF: one mode");
    l = mo[0].lambda;
    w = cimag(l);
    double complex kd = k + I * w * c + 0.05 * cpow(I * w, 0.4);
    res = m * l * l + l * cimag(kd) / w + creal(kd);
    CHECK(cabs(res) < 1e-8 * k, "fractional 1-DOF: lambda is a fixed point of the law "
                                "(residual %.2g)",
          cabs(res));
    double f = 50;
    double complex t;
    mdl_input in;
    mdl_input_default(&in);
    mdl_transmissibility(md, &in, 1, &f, &t, NULL, &e);
    double ww = two_pi * f;
    kd = k + I * ww * c + 0.05 * cpow(I * ww, 0.4);
    double complex ref = kd / (kd - ww * ww * m);
    CHECK(cabs(t - ref) < 1e-12 * cabs(ref), "fractional 1-DOF transmissibility kd/(kd - w^2 m)");
    mdl_free(md);
}

/* A new description of one mass m (parameter "m", mass "mass") over the
 * ground; *cn receives its contact `name` with spring "k" and damper "c",
 * for the caller to give a law and add.  Parameters come in that order,
 * so the caller's own follow from index 3. */
static mdl_desc *one_mass(double m, double k, double c, const char *name, mdl_connector *cn)
{
    ema_error e;
    mdl_desc *d = mdl_desc_create();
    int pm, pk, pc, mi;
    mdl_param p = param("m", "kg", m);
    mdl_desc_add_param(d, &p, &pm, &e);
    p = param("k", "N/m", k);
    mdl_desc_add_param(d, &p, &pk, &e);
    p = param("c", "N s/m", c);
    mdl_desc_add_param(d, &p, &pc, &e);
    mdl_mass ms;
    memset(&ms, 0, sizeof ms);
    snprintf(ms.name, sizeof ms.name, "mass");
    ms.p_m = pm;
    mdl_desc_add_mass(d, &ms, &mi, &e);
    mdl_anchor g = {MDL_AT_GROUND, 0, 0.0, 0.0}, a = {MDL_AT_MASS, mi, 0, 0};
    *cn = vconn(name, a, g, pk, pc);
    return d;
}

/* The damper's log-frequency shape on one mass over the ground, against
 * the law written out here: D = exp((s1 + j p1) u + (s2 + j p2) u^2),
 * u = U tanh(ln(w / w_m) / U) over the band 20-200 Hz, random shapes
 * within the builder's bounds.  Checks the transmissibility inside and
 * far outside the band, that the damper's loss never turns negative,
 * that the mode is a fixed point of its law, and that a flat shape gives
 * the viscous model's numbers bit for bit. */
static void test_logfreq_1dof(uint64_t *seed)
{
    const double m = 1e-3, k = 400, c = 0.05, lo = 20, hi = 200;
    const double half = 0.5 * log(hi / lo), wm = two_pi * sqrt(lo * hi);
    for (int trial = 0; trial < 6; trial++) {
        double q[4]; /* s1, s2, p1, p2 */
        double reach[4] = {log(20.0) / half, log(20.0) / (half * half), (two_pi / 8) / half,
                           (two_pi / 8) / (half * half)};
        for (int i = 0; i < 4; i++)
            q[i] = trial == 0 ? 0 : reach[i] * (2 * th_rand_uniform(seed) - 1);
        if (trial == 1) /* both phase terms at their limits, one way */
            q[2] = reach[2], q[3] = reach[3];
        ema_error e;
        mdl_connector cn;
        mdl_desc *d = one_mass(m, k, c, "ground", &cn);
        int ps[4];
        static const char *const names[4] = {"s1", "s2", "p1", "p2"};
        for (int i = 0; i < 4; i++) {
            mdl_param p = param(names[i], "1", q[i]);
            p.log_scale = 0, p.lo = -reach[i], p.hi = reach[i];
            mdl_desc_add_param(d, &p, &ps[i], &e);
        }
        cn.p_damper_slope = ps[0], cn.p_damper_curve = ps[1];
        cn.p_phase_slope = ps[2], cn.p_phase_curve = ps[3];
        cn.shape_band_hz[0] = lo, cn.shape_band_hz[1] = hi;
        CHECK(mdl_desc_add_connector(d, &cn, NULL, &e) == EMA_OK, "log-frequency 1-DOF: built");
        mdl_model *md = NULL;
        mdl_create(d, &md, &e);
        mdl_desc_free(d);
        if (!md) {
            CHECK(0, "log-frequency 1-DOF: model (%s)", e.message);
            continue;
        }
        enum { NF = 40 };
        double f[NF];
        double complex t[NF];
        for (int i = 0; i < NF; i++)
            f[i] = 1.0 * pow(4000.0, i / (NF - 1.0)); /* 1 Hz .. 4 kHz */
        mdl_input in;
        mdl_input_default(&in);
        mdl_transmissibility(md, &in, NF, f, t, NULL, &e);
        double worst = 0, loss_min = INFINITY;
        for (int i = 0; i < NF; i++) {
            double w = two_pi * f[i], u = half * tanh(log(w / wm) / half);
            double complex D = cexp((q[0] + I * q[2]) * u + (q[1] + I * q[3]) * u * u);
            double complex kd = k + I * w * c * D, ref = kd / (kd - w * w * m);
            worst = fmax(worst, cabs(t[i] - ref) / cabs(ref));
            loss_min = fmin(loss_min, cimag(kd));
        }
        CHECK(worst < 1e-11, "log-frequency 1-DOF, trial %d: transmissibility against the law "
                             "written out, 1 Hz-4 kHz (worst relative error %.2g)",
              trial, worst);
        CHECK(loss_min >= 0, "log-frequency 1-DOF, trial %d: the damper's loss never negative "
                             "within the bounds (smallest %.3g)",
              trial, loss_min);
        int nm;
        mdl_mode mo[1];
        if (mdl_modes(md, &nm, mo, NULL, NULL, &e) == EMA_OK && nm == 1) {
            double complex l = mo[0].lambda;
            double w = cimag(l), u = half * tanh(log(w / wm) / half);
            double complex kd =
                k + I * w * c * cexp((q[0] + I * q[2]) * u + (q[1] + I * q[3]) * u * u);
            double complex res = m * l * l + l * cimag(kd) / w + creal(kd);
            CHECK(cabs(res) < 1e-8 * k, "log-frequency 1-DOF, trial %d: the mode is a fixed "
                                        "point of its law (residual %.2g)",
                  trial, cabs(res));
        } else {
            CHECK(0, "log-frequency 1-DOF, trial %d: one mode", trial);
        }
        if (trial == 0) {
            double cc = c;
            mdl_model *vis = chain(1, &m, &k, &cc, -1, 0, 0);
            double complex tv[NF];
            mdl_transmissibility(vis, &in, NF, f, tv, NULL, &e);
            int same = 1;
            for (int i = 0; i < NF; i++)
                same &= creal(tv[i]) == creal(t[i]) && cimag(tv[i]) == cimag(t[i]);
            CHECK(same, "log-frequency 1-DOF: a flat shape gives the viscous numbers bit for bit");
            mdl_free(vis);
        }
        mdl_free(md);
    }
}

/* Im of the underdamped root of m l^2 + (Im kd / w) l + Re kd = 0 with
 * kd = k + j w c + cf (j w)^alpha at w (0 when overdamped there); the real
 * part into *re. */
static double sdof_root_im(double w, double m, double k, double c, double cf, double alpha,
                           double *re)
{
    double complex kd = k + I * w * c + cf * cpow(I * w, alpha);
    double ce = cimag(kd) / w, disc = creal(kd) / m - ce * ce / (4 * m * m);
    *re = -ce / (2 * m);
    return disc > 0 ? sqrt(disc) : 0;
}

/* Two unconnected masses on fractional contacts: the first mode solves its
 * law at its own frequency; the second has no such solution (its Im lambda
 * at any law frequency w lies below w: a soft spring whose stiffness and
 * damping come mostly from a fractional term of order 0.7), although it
 * oscillates with the laws at the first spectrum's 60 Hz.  Its iteration
 * walks to the real axis: the mode is left out as overdamped, not an
 * error (it was "became overdamped in the frequency-dependent iteration",
 * failing every fit of such a model). */
static void test_overdamped_fractional(void)
{
    const double m[2] = {1e-3, 1e-4}, k[2] = {400, 0.5}, c[2] = {0.01, 1e-6};
    const double cf[2] = {0.05, 0.2}, al[2] = {0.4, 0.7};
    ema_error e;
    mdl_desc *d = mdl_desc_create();
    mdl_anchor g = {MDL_AT_GROUND, 0, 0.0, 0.0};
    for (int i = 0; i < 2; i++) {
        int pm, pk, pc, pf, pa, mi;
        char nb[16];
        snprintf(nb, sizeof nb, "m%d", i + 1);
        mdl_param p = param(nb, "kg", m[i]);
        mdl_desc_add_param(d, &p, &pm, &e);
        snprintf(nb, sizeof nb, "k%d", i + 1);
        p = param(nb, "N/m", k[i]);
        mdl_desc_add_param(d, &p, &pk, &e);
        snprintf(nb, sizeof nb, "c%d", i + 1);
        p = param(nb, "N s/m", c[i]);
        mdl_desc_add_param(d, &p, &pc, &e);
        snprintf(nb, sizeof nb, "cf%d", i + 1);
        p = param(nb, "N s^a/m", cf[i]);
        mdl_desc_add_param(d, &p, &pf, &e);
        snprintf(nb, sizeof nb, "alpha%d", i + 1);
        p = param(nb, "1", al[i]);
        p.lo = 0.05, p.hi = 0.95;
        mdl_desc_add_param(d, &p, &pa, &e);
        mdl_mass ms;
        memset(&ms, 0, sizeof ms);
        snprintf(ms.name, sizeof ms.name, "mass%d", i + 1);
        ms.p_m = pm;
        mdl_desc_add_mass(d, &ms, &mi, &e);
        mdl_anchor a = {MDL_AT_MASS, mi, 0, 0};
        snprintf(nb, sizeof nb, "contact%d", i + 1);
        mdl_connector cn = vconn(nb, a, g, pk, pc);
        cn.p_cfrac = pf;
        cn.p_alpha = pa;
        mdl_desc_add_connector(d, &cn, NULL, &e);
    }
    mdl_model *md = NULL;
    mdl_create(d, &md, &e);
    mdl_desc_free(d);
    if (!md) {
        CHECK(0, "overdamped: model (%s)", e.message);
        return;
    }
    /* the premise, from the law alone: no fixed point for mass 2 on
     * 1e-2 .. 1e5 rad/s, and an oscillating mode at the 60 Hz start */
    double worst = 0, re;
    for (int i = 0; i <= 4000; i++) {
        double w = pow(10, -2 + 7.0 * i / 4000);
        worst = fmax(worst, sdof_root_im(w, m[1], k[1], c[1], cf[1], al[1], &re) / w);
    }
    double w60 = sdof_root_im(two_pi * 60, m[1], k[1], c[1], cf[1], al[1], &re);
    CHECK(worst < 0.9 && w60 > 0,
          "overdamped: mass 2's Im lambda stays below its law frequency (at most %.2f of it) "
          "and oscillates at the 60 Hz start (%.1f rad/s)",
          worst, w60);
    /* mass 1's mode by the fixed-point iteration of its own law */
    double w1 = sqrt(k[0] / m[0]), re1 = 0;
    for (int it = 0; it < 200; it++)
        w1 = sdof_root_im(w1, m[0], k[0], c[0], cf[0], al[0], &re1);
    double complex l1 = re1 + I * w1;
    int nm = -1;
    mdl_mode mo[2];
    ema_status st = mdl_modes(md, &nm, mo, NULL, NULL, &e);
    CHECK(st == EMA_OK && nm == 1 && mdl_modes_overdamped(md) == 1,
          "overdamped: one mode listed, one left out as overdamped (%s; %d listed, %d left out)",
          st ? e.message : "ok", nm, mdl_modes_overdamped(md));
    CHECK(st == EMA_OK && nm == 1 && cabs(mo[0].lambda - l1) < 1e-8 * cabs(l1),
          "overdamped: the other mode is its law's fixed point (%.6g%+.6gi, expected "
          "%.6g%+.6gi)",
          nm > 0 ? creal(mo[0].lambda) : 0, nm > 0 ? cimag(mo[0].lambda) : 0, creal(l1),
          cimag(l1));
    double complex dl[5 * 2]; /* [parameters][DOFs] */
    int which[5] = {0, 1, 2, 3, 4}, nd = 0;
    st = mdl_modes_deriv(md, 5, which, &nd, mo, NULL, dl, NULL, &e);
    CHECK(st == EMA_OK && nd == 1, "overdamped: the derivatives of the listed mode (%s)",
          st ? e.message : "ok");
    mdl_free(md);
}

/* One mass on a soft fractional contact (order 0.7, k = 3.2 N/m) whose
 * law has a fixed point w = Im lambda (found here by bisection of the
 * law's own root) where Im lambda changes with w at a rate near 1: a
 * fixed-point iteration on w settles there only in some hundred steps.
 * The mode is found, and is that fixed point (it was "did not settle in
 * 60 iterations" before the Newton steps took the laws' change with w into
 * account). */
static void test_slow_fixed_point(void)
{
    const double m = 1e-4, k = 3.2, c = 1e-6, cf = 0.2, al = 0.7;
    ema_error e;
    mdl_connector cn;
    mdl_desc *d = one_mass(m, k, c, "contact", &cn);
    int pf, pa;
    mdl_param p = param("cf", "N s^a/m", cf);
    mdl_desc_add_param(d, &p, &pf, &e);
    p = param("alpha", "1", al);
    p.lo = 0.05, p.hi = 0.95;
    mdl_desc_add_param(d, &p, &pa, &e);
    cn.p_cfrac = pf;
    cn.p_alpha = pa;
    mdl_desc_add_connector(d, &cn, NULL, &e);
    mdl_model *md = NULL;
    mdl_create(d, &md, &e);
    mdl_desc_free(d);
    if (!md) {
        CHECK(0, "slow fixed point: model (%s)", e.message);
        return;
    }
    /* the upper fixed point lies in (150, 180) rad/s: Im lambda - w changes sign */
    double lo = 150, hi = 180, re = 0;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi);
        if (sdof_root_im(mid, m, k, c, cf, al, &re) > mid)
            lo = mid;
        else
            hi = mid;
    }
    double w0 = 0.5 * (lo + hi), h = 1e-4 * w0, r1, r2;
    double rate = (sdof_root_im(w0 + h, m, k, c, cf, al, &r1) -
                   sdof_root_im(w0 - h, m, k, c, cf, al, &r2)) / (2 * h);
    sdof_root_im(w0, m, k, c, cf, al, &re);
    double complex l0 = re + I * w0;
    int nm = 0;
    mdl_mode mo[1];
    ema_status st = mdl_modes(md, &nm, mo, NULL, NULL, &e);
    CHECK(rate > 0.75 && st == EMA_OK && nm == 1 && cabs(mo[0].lambda - l0) < 1e-7 * cabs(l0),
          "slow fixed point (dIm lambda/dw %.2f): the mode is the law's fixed point "
          "(%s; %.8g%+.8gi, expected %.8g%+.8gi)",
          rate, st ? e.message : "ok", nm ? creal(mo[0].lambda) : 0,
          nm ? cimag(mo[0].lambda) : 0, creal(l0), cimag(l0));
    mdl_free(md);
}

/* A fractional spider from a diagnosis fit on GP-001 (a trial point of the
 * frequency-dependent candidate, saved by mdl_write_file) where two starts
 * of the 60 Hz spectrum iterate onto one eigenpair, with Newton steps and
 * with plain ones: it is listed once (before, the evaluation failed: "did
 * not settle in 60 iterations"), every listed mode is an
 * eigenvalue of the spectrum with the laws at its own Im lambda, each a
 * different one, and every start is accounted for. */
static void test_merged_modes(void)
{
    ema_error e;
    mdl_model *md = mdl_read_file("tests/data/model/merged_modes.json", &e);
    if (!md) {
        CHECK(0, "merged modes: model file (%s)", e.message);
        return;
    }
    int n = mdl_ndof(md), nm = 0, ok = 1;
    mdl_mode mo[32];
    static double complex lam[64];
    ema_status st = n <= 32 ? mdl_modes(md, &nm, mo, NULL, NULL, &e) : EMA_EARG;
    CHECK(st == EMA_OK && nm > 0 && mdl_modes_merged(md) >= 1,
          "merged modes: %d modes, %d start(s) merged into another's mode (%s)", nm,
          mdl_modes_merged(md), st ? e.message : "ok");
    for (int r = 0; st == EMA_OK && r < nm; r++) {
        int ne = 0;
        double best = INFINITY;
        mdl_eig(md, cimag(mo[r].lambda), &ne, lam, NULL, &e);
        for (int j = 0; j < ne; j++)
            best = fmin(best, cabs(lam[j] - mo[r].lambda));
        ok &= best < 1e-8 * cabs(mo[r].lambda);
        for (int q = 0; q < r; q++)
            ok &= cabs(mo[q].lambda - mo[r].lambda) > 1e-6 * cabs(mo[r].lambda);
    }
    int ne = 0, starts = 0;
    mdl_eig(md, two_pi * 60, &ne, lam, NULL, &e);
    for (int j = 0; j < ne; j++)
        starts += cimag(lam[j]) > 0;
    CHECK(st == EMA_OK && ok && nm + mdl_modes_overdamped(md) + mdl_modes_merged(md) == starts,
          "merged modes: each listed mode solves its own law, once; %d starts = %d listed + "
          "%d overdamped + %d merged",
          starts, nm, mdl_modes_overdamped(md), mdl_modes_merged(md));
    mdl_free(md);
}

static mdl_model *spider(const mdl_spider_options *o)
{
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    ema_error e;
    mdl_model *m = NULL;
    mdl_spider_create(&p, o, &m, &e);
    if (!m)
        printf("# spider_create: %s\n", e.message);
    return m;
}

static mdl_model *baseline(void)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    return spider(&o);
}

/* The 50 LDV points of GP-001 (points.csv, converted to metres). */
static int gp001_points(mdl_point *pts)
{
    static const struct {
        const char *n, *part;
        double x, y;
    } rows[] = {
        {"A1", "leg", -21.18, -28.40}, {"A2", "leg", -17.90, -23.72},
        {"A3", "leg", -14.26, -18.52}, {"A4", "leg", -10.62, -13.32},
        {"A5", "leg", -6.98, -8.12},   {"B1", "leg", -28.50, -8.00},
        {"B5", "leg", -9.00, -0.20},   {"C1", "leg", -30.28, 18.00},
        {"C5", "leg", -9.06, 10.20},   {"D1", "leg", -19.35, 37.35},
        {"D2", "leg", -16.38, 32.58},  {"D3", "leg", -13.08, 27.28},
        {"D5", "leg", -6.48, 16.68},   {"E1", "leg", 19.35, 37.35},
        {"E5", "leg", 6.48, 16.68},    {"F1", "leg", 30.28, 18.00},
        {"F5", "leg", 9.06, 10.20},    {"G1", "leg", 28.50, -8.00},
        {"G5", "leg", 9.00, -0.20},    {"H1", "leg", 21.18, -28.40},
        {"H5", "leg", 6.98, -8.12},    {"K0", "cephalothorax", 0.00, 8.00},
        {"K2", "cephalothorax", 0.00, 13.50}, {"K3", "cephalothorax", -4.50, 8.00},
        {"K4", "cephalothorax", 4.50, 8.00},  {"L0", "abdomen", 0.00, -8.00},
        {"L1", "abdomen", 0.00, -15.00},      {"L4", "abdomen", 5.00, -8.00},
    };
    int n = (int)(sizeof rows / sizeof rows[0]);
    for (int i = 0; i < n; i++) {
        memset(&pts[i], 0, sizeof pts[i]);
        snprintf(pts[i].name, sizeof pts[i].name, "%s", rows[i].n);
        snprintf(pts[i].part, sizeof pts[i].part, "%s", rows[i].part);
        pts[i].x_m = rows[i].x * 1e-3;
        pts[i].y_m = rows[i].y * 1e-3;
    }
    return n;
}

enum { NF = 46 };
static void band(double *f)
{
    for (int i = 0; i < NF; i++)
        f[i] = 20.0 + 4.0 * i;
}

static void test_superposition(void)
{
    mdl_model *m = baseline();
    if (!m)
        return;
    int n = mdl_ndof(m), ng = mdl_nground(m), neig;
    double complex lam[64], phi[64 * 32];
    ema_error e;
    CHECK(mdl_eig(m, 1.0, &neig, lam, phi, &e) == EMA_OK && neig == 2 * n,
          "baseline: all %d eigenvalues finite", 2 * n);
    int stable = 1;
    for (int r = 0; r < neig; r++)
        stable &= creal(lam[r]) < 0;
    CHECK(stable, "every eigenvalue has a negative real part");
    double kb[8 * 32], cb[8 * 32];
    mdl_matrices(m, 1.0, NULL, NULL, NULL, kb, cb);
    double f[NF];
    band(f);
    double complex t[32 * NF];
    mdl_input in;
    mdl_input_default(&in);
    mdl_transmissibility(m, &in, NF, f, t, NULL, &e);
    double worst = 0;
    for (int i = 0; i < NF; i++) {
        double w = two_pi * f[i];
        double complex force[32], q[32];
        for (int a = 0; a < n; a++) {
            force[a] = 0;
            for (int g = 0; g < ng; g++)
                force[a] += kb[g * n + a] + I * w * cb[g * n + a];
            q[a] = 0;
        }
        for (int r = 0; r < neig; r++) {
            const double complex *ph = phi + (size_t)r * n;
            double complex pf = 0;
            for (int a = 0; a < n; a++)
                pf += ph[a] * force[a];
            for (int a = 0; a < n; a++)
                q[a] += ph[a] * pf / (I * w - lam[r]);
        }
        for (int a = 0; a < n; a++)
            worst = fmax(worst, cabs(q[a] - t[a * NF + i]) / (cabs(t[a * NF + i]) + 1e-3));
    }
    CHECK(worst < 1e-9, "modal superposition over all 2N modes equals the direct solve "
                        "(rel err %.2g)",
          worst);
    mdl_free(m);
}

/* The connector of ground contact g (contacts follow the description). */
static const mdl_connector *ground_connector(const mdl_model *m, int g)
{
    for (int i = 0; i < mdl_nconnector(m); i++) {
        const mdl_connector *c = mdl_connector_info(m, i);
        if (c->b.kind == MDL_AT_GROUND && g-- == 0)
            return c;
    }
    return NULL;
}

/* Property: on random asymmetric spiders (every parameter scaled by a
 * log-uniform factor in [1/3, 3]) the modes are stable and the modal sum
 * equals the direct solve under a point source. */
static void test_random_spiders(uint64_t *seed)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.asymmetric = 1;
    for (int trial = 0; trial < 6; trial++) {
        mdl_model *m = spider(&o);
        if (!m)
            return;
        ema_error e;
        for (int i = 0; i < mdl_nparam(m); i++)
            mdl_param_set(m, i, mdl_param_get(m, i) * rnd(seed, 1.0 / 3, 3.0), &e);
        int n = mdl_ndof(m), ng = mdl_nground(m), neig;
        double complex lam[22], phi[22 * 11];
        int ok = mdl_eig(m, 1.0, &neig, lam, phi, &e) == EMA_OK && neig == 22;
        for (int r = 0; ok && r < neig; r++)
            ok = creal(lam[r]) < 0;
        CHECK(ok, "random spider %d: 22 eigenvalues, all stable", trial);
        double kb[8 * 11], cb[8 * 11], f[NF];
        band(f);
        mdl_matrices(m, 1.0, NULL, NULL, NULL, kb, cb);
        static double complex t[11 * NF];
        mdl_input in;
        mdl_input_point_source_default(&in);
        mdl_transmissibility(m, &in, NF, f, t, NULL, &e);
        double sx = in.r_m * sin(in.alpha_rad), sy = -in.r_m * cos(in.alpha_rad);
        double worst = 0;
        for (int i = 0; i < NF; i++) {
            double w = two_pi * f[i];
            double complex force[11], q[11];
            for (int a = 0; a < n; a++) {
                force[a] = 0;
                q[a] = 0;
            }
            for (int g = 0; g < ng; g++) {
                const mdl_connector *c = ground_connector(m, g);
                double r = hypot(c->b.x_m - sx, c->b.y_m - sy);
                double complex u = exp(-in.beta_per_m * r) * cexp(-I * w * r / in.v_mps);
                for (int a = 0; a < n; a++)
                    force[a] += (kb[g * n + a] + I * w * cb[g * n + a]) * u;
            }
            for (int r = 0; r < neig; r++) {
                double complex pf = 0;
                for (int a = 0; a < n; a++)
                    pf += phi[r * n + a] * force[a];
                for (int a = 0; a < n; a++)
                    q[a] += phi[r * n + a] * pf / (I * w - lam[r]);
            }
            for (int a = 0; a < n; a++)
                worst = fmax(worst, cabs(q[a] - t[a * NF + i]) / (cabs(t[a * NF + i]) + 1e-3));
        }
        CHECK(worst < 1e-9, "random spider %d: modal sum equals direct solve, point source "
                            "(%.2g)",
              trial, worst);
        mdl_free(m);
    }
}

static void test_assembly(void)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    for (int variant = 0; variant < 3; variant++) {
        o.body_split = variant == 1;
        o.leg_segments = variant == 2 ? 2 : 1;
        mdl_model *m = spider(&o);
        if (!m)
            return;
        int n = mdl_ndof(m), ng = mdl_nground(m);
        double mm[40 * 40], k[40 * 40], c[40 * 40], kb[8 * 40], cb[8 * 40];
        mdl_matrices(m, 1.0, mm, k, c, kb, cb);
        /* a unit rigid base shift: every bounce DOF 1, rotations 0 */
        double one[40];
        for (int a = 0; a < n; a++) {
            const char *nm = mdl_dof_name(m, a);
            one[a] = strstr(nm, "_pitch") || strstr(nm, "_roll") ? 0.0 : 1.0;
        }
        double worst = 0, scale = 0;
        for (int a = 0; a < n; a++) {
            double k1 = 0, c1 = 0, kbs = 0, cbs = 0;
            for (int b = 0; b < n; b++) {
                k1 += k[a * n + b] * one[b];
                c1 += c[a * n + b] * one[b];
            }
            for (int g = 0; g < ng; g++) {
                kbs += kb[g * n + a];
                cbs += cb[g * n + a];
            }
            worst = fmax(worst, fmax(fabs(k1 - kbs), 1e3 * fabs(c1 - cbs)));
            scale = fmax(scale, fabs(kbs));
        }
        CHECK(worst <= 1e-12 * scale, "variant %d: K 1 = k_b and C 1 = c_b (%.2g)", variant,
              worst);
        int sym = 1;
        for (int a = 0; a < n; a++)
            for (int b = 0; b < n; b++)
                sym &= k[a * n + b] == k[b * n + a] && c[a * n + b] == c[b * n + a];
        CHECK(sym, "variant %d: K and C symmetric", variant);
        CHECK_CLOSE(mm[0], mdl_param_get(m, 0), 0, "variant %d: M carries the first mass",
                    variant);
        mdl_point pts[64];
        int np = gp001_points(pts);
        ema_error e;
        CHECK(mdl_set_points(m, np, pts, &e) == EMA_OK, "variant %d: points map", variant);
        double f = 0.01;
        double complex tp[64], td[40];
        mdl_input in;
        mdl_input_default(&in);
        mdl_transmissibility(m, &in, 1, &f, td, tp, &e);
        double dev = 0;
        for (int p = 0; p < np; p++)
            dev = fmax(dev, cabs(tp[p] - 1));
        CHECK(dev < 1e-4, "variant %d: point transmissibility -> 1 at 0.01 Hz (%.2g)", variant,
              dev);
        int stable = 1, neig;
        double complex lam[80];
        CHECK(mdl_eig(m, 1.0, &neig, lam, NULL, &e) == EMA_OK, "variant %d: eig", variant);
        for (int r = 0; r < neig; r++)
            stable &= creal(lam[r]) < 0;
        CHECK(stable && neig == 2 * n, "variant %d: %d eigenvalues, all Re < 0", variant, neig);
        mdl_free(m);
    }
}

static double max_abs(const double complex *v, int n)
{
    double a = 0;
    for (int i = 0; i < n; i++)
        a = fmax(a, cabs(v[i]));
    return a;
}

static void test_symmetry_and_sources(void)
{
    mdl_model *m = baseline();
    if (!m)
        return;
    int n = mdl_ndof(m);
    int roll = mdl_dof_find(m, "body_roll"), bounce = mdl_dof_find(m, "body_bounce");
    int pitch = mdl_dof_find(m, "body_pitch");
    CHECK(roll == 2 && bounce == 0 && pitch == 1 && n == 11, "baseline DOFs: 11, body first");
    double f[NF];
    band(f);
    double complex t[11 * NF], t2[11 * NF];
    mdl_input in;
    mdl_input_default(&in);
    ema_error e;
    mdl_transmissibility(m, &in, NF, f, t, NULL, &e);
    double rb = max_abs(t + roll * NF, NF) * 0.02 / max_abs(t + bounce * NF, NF);
    CHECK(rb < 1e-12, "symmetric model, equal input: no roll (%.2g)", rb);
    /* point source straight behind (alpha = 0) is symmetric too */
    mdl_input ps;
    mdl_input_point_source_default(&ps);
    ps.alpha_rad = 0;
    mdl_transmissibility(m, &ps, NF, f, t2, NULL, &e);
    rb = max_abs(t2 + roll * NF, NF) * 0.02 / max_abs(t2 + bounce * NF, NF);
    CHECK(rb < 1e-12, "point source on the -y axis: no roll (%.2g)", rb);
    mdl_input_point_source_default(&ps);
    mdl_transmissibility(m, &ps, NF, f, t2, NULL, &e);
    rb = max_abs(t2 + roll * NF, NF) * 0.02 / max_abs(t2 + bounce * NF, NF);
    CHECK(rb > 1e-3, "point source at alpha = 10 deg: roll excited (%.2g)", rb);
    /* infinite speed and no decay: the same motion under every claw */
    ps.v_mps = 1e15;
    ps.beta_per_m = 0;
    mdl_transmissibility(m, &ps, NF, f, t2, NULL, &e);
    double d = 0;
    for (int i = 0; i < n * NF; i++)
        d = fmax(d, cabs(t2[i] - t[i]));
    CHECK(d < 1e-9, "point source, V -> inf, beta = 0 equals equal input (%.2g)", d);
    /* superposition of single-leg inputs equals equal input */
    double complex sum[11 * NF];
    memset(sum, 0, sizeof sum);
    for (int g = 0; g < mdl_nground(m); g++) {
        mdl_input s;
        mdl_input_default(&s);
        s.kind = MDL_IN_SINGLE;
        s.ground = g;
        mdl_transmissibility(m, &s, NF, f, t2, NULL, &e);
        for (int i = 0; i < n * NF; i++)
            sum[i] += t2[i];
    }
    d = 0;
    for (int i = 0; i < n * NF; i++)
        d = fmax(d, cabs(sum[i] - t[i]));
    CHECK(d < 1e-10, "sum of the eight single-leg inputs equals equal input (%.2g)", d);
    /* sign convention: lifting the front-left claw statically lifts the front
     * (pitch > 0) and the left side (roll < 0) */
    mdl_input s;
    mdl_input_default(&s);
    s.kind = MDL_IN_SINGLE;
    s.ground = mdl_ground_find(m, "lf1");
    double f0 = 0.01;
    double complex q[11];
    CHECK(s.ground == 3 && mdl_ground_find(m, "D") == 3, "leg lf1 is D, contact 3");
    mdl_transmissibility(m, &s, 1, &f0, q, NULL, &e);
    CHECK(creal(q[pitch]) > 0 && creal(q[roll]) < 0,
          "static lf1 input: pitch %.3g > 0 (front up), roll %.3g < 0 (left up)",
          creal(q[pitch]), creal(q[roll]));
    mdl_point pt[2];
    memset(pt, 0, sizeof pt);
    snprintf(pt[0].name, sizeof pt[0].name, "K2");
    snprintf(pt[0].part, sizeof pt[0].part, "cephalothorax");
    pt[0].x_m = 0.003;
    pt[0].y_m = 0.0135;
    snprintf(pt[1].name, sizeof pt[1].name, "D3");
    snprintf(pt[1].part, sizeof pt[1].part, "leg");
    CHECK(mdl_set_points(m, 2, pt, &e) == EMA_OK, "two points map");
    const double *tm = mdl_point_map(m);
    CHECK(tm[0] == 1 && tm[1] == 0.0135 && tm[2] == 0.003,
          "body point row: w + y phi + x theta");
    CHECK(tm[n + 3 + 3] == 1, "leg point D3 sees leg lf1");
    /* breaking symmetry excites roll */
    mdl_free(m);
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.asymmetric = 1;
    m = spider(&o);
    mdl_param_set(m, mdl_param_find(m, "k_leg_lf1"), 1.5 * mdl_param_get(m, mdl_param_find(m, "k_leg_lf1")), &e);
    mdl_transmissibility(m, &in, NF, f, t2, NULL, &e);
    rb = max_abs(t2 + roll * NF, NF) * 0.02 / max_abs(t2 + bounce * NF, NF);
    CHECK(rb > 1e-3, "k_leg_lf1 x1.5: equal input excites roll (%.2g)", rb);
    mdl_free(m);
}

/* Compare a model's lowest modes and point FRFs with the baseline's. */
static void compare(const char *what, mdl_model *x, double tol)
{
    mdl_model *b = baseline();
    if (!b || !x)
        return;
    mdl_point pts[64];
    int np = gp001_points(pts);
    ema_error e;
    mdl_set_points(b, np, pts, &e);
    CHECK(mdl_set_points(x, np, pts, &e) == EMA_OK, "%s: points map", what);
    int nb, nx;
    mdl_mode mb[40], mx[40];
    double complex sb[40 * 64], sx[40 * 64];
    CHECK(mdl_modes(b, &nb, mb, NULL, sb, &e) == EMA_OK, "%s: baseline modes", what);
    CHECK(mdl_modes(x, &nx, mx, NULL, sx, &e) == EMA_OK, "%s: modes (%s)", what,
          e.message);
    double df = 0, mac_min = 1;
    for (int r = 0; r < nb && r < nx; r++) {
        df = fmax(df, fabs(mx[r].f_hz - mb[r].f_hz) / mb[r].f_hz);
        df = fmax(df, fabs(mx[r].zeta - mb[r].zeta));
        double complex ab = 0;
        double aa = 0, bb = 0;
        for (int p = 0; p < np; p++) {
            ab += conj(sb[r * np + p]) * sx[r * np + p];
            aa += cabs(sb[r * np + p]) * cabs(sb[r * np + p]);
            bb += cabs(sx[r * np + p]) * cabs(sx[r * np + p]);
        }
        mac_min = fmin(mac_min, cabs(ab) * cabs(ab) / (aa * bb));
    }
    CHECK(nx >= nb && df <= tol, "%s: lowest %d modes as the baseline (%.2g)", what, nb, df);
    CHECK(1 - mac_min <= tol, "%s: point mode shapes as the baseline (1-MAC %.2g)", what,
          1 - mac_min);
    double f[NF];
    band(f);
    static double complex tb[64 * NF], tx[64 * NF];
    mdl_input in;
    mdl_input_point_source_default(&in);
    mdl_transmissibility(b, &in, NF, f, NULL, tb, &e);
    mdl_transmissibility(x, &in, NF, f, NULL, tx, &e);
    double d = 0;
    for (int i = 0; i < np * NF; i++)
        d = fmax(d, cabs(tx[i] - tb[i]) / (cabs(tb[i]) + 1e-3));
    CHECK(d <= tol, "%s: point-source point FRFs as the baseline (%.2g)", what, d);
    mdl_free(b);
}

static void scale_params(mdl_model *m, const char *prefix, double factor)
{
    ema_error e;
    for (int i = 0; i < mdl_nparam(m); i++)
        if (!strncmp(mdl_param_info(m, i)->name, prefix, strlen(prefix)))
            mdl_param_set(m, i, mdl_param_get(m, i) * factor, &e);
}

static void test_extensions(void)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.asymmetric = 1;
    mdl_model *m = spider(&o);
    /* body 3, per leg 5, nuisance geometry 5 + one joint position per leg */
    CHECK(m && mdl_nparam(m) == 3 + 8 * 5 + 5 + 8, "asymmetric: 56 parameters");
    compare("asymmetric, equal sides", m, 1e-12);
    mdl_free(m);
    static const char *const neutral_what[] = {"", "hysteretic, eta = 0",
                                               "fractional, c_frac = 0", "log-frequency, flat"};
    static const char *const moved_key[] = {"", "eta_leg_f1", "cf_leg_f1", "phase_slope_joint"};
    static const double moved_value[] = {0, 0.2, 0.05, 0.4};
    for (int law = MDL_LAW_HYSTERETIC; law <= MDL_LAW_LOGFREQ; law++) {
        mdl_spider_default_options(&o);
        o.law = (mdl_law)law;
        m = spider(&o);
        CHECK(m && mdl_is_frequency_dependent(m), "law %d: frequency dependent", law);
        compare(neutral_what[law], m, 1e-9);
        ema_error e;
        mdl_param_set(m, mdl_param_find(m, moved_key[law]), moved_value[law], &e);
        if (law == MDL_LAW_LOGFREQ)
            mdl_param_set(m, mdl_param_find(m, "damper_curve_ground"), -0.5, &e);
        int nm;
        mdl_mode mo[16];
        static double complex sh[16 * 11], lam[22], phi[22 * 11];
        CHECK(mdl_modes(m, &nm, mo, sh, NULL, &e) == EMA_OK && nm == 11,
              "law %d with a nonzero term: 11 modes iterate to their own frequency", law);
        /* slow reference: the full first-order spectrum with the laws at each
         * mode's own Im lambda holds that mode, with the same shape */
        double worst = 0, mac_min = 1;
        for (int r = 0; r < nm; r++) {
            int ne;
            mdl_eig(m, cimag(mo[r].lambda), &ne, lam, phi, &e);
            int best = 0;
            for (int k = 1; k < ne; k++)
                if (cabs(lam[k] - mo[r].lambda) < cabs(lam[best] - mo[r].lambda))
                    best = k;
            worst = fmax(worst, cabs(lam[best] - mo[r].lambda) / cabs(mo[r].lambda));
            double complex ab = 0;
            double aa = 0, bb = 0;
            for (int i = 0; i < 11; i++) {
                ab += conj(phi[best * 11 + i]) * sh[r * 11 + i];
                aa += cabs(phi[best * 11 + i]) * cabs(phi[best * 11 + i]);
                bb += cabs(sh[r * 11 + i]) * cabs(sh[r * 11 + i]);
            }
            mac_min = fmin(mac_min, cabs(ab) * cabs(ab) / (aa * bb));
        }
        CHECK(worst < 1e-8 && 1 - mac_min < 1e-10,
              "law %d: each mode is an eigenpair of dggev at its own frequency "
              "(rel %.2g, 1-MAC %.2g)",
              law, worst, 1 - mac_min);
        mdl_free(m);
    }
    mdl_spider_default_options(&o);
    o.base_gradient = 1;
    m = spider(&o);
    compare("base gradient 0", m, 1e-12);
    {
        ema_error e;
        double f = 60, fb = 60;
        double complex t[11], tb[11];
        mdl_input in;
        mdl_input_default(&in);
        mdl_model *b = baseline();
        mdl_transmissibility(b, &in, 1, &fb, tb, NULL, &e);
        mdl_param_set(m, mdl_param_find(m, "g_y"), 5.0, &e);
        mdl_transmissibility(m, &in, 1, &f, t, NULL, &e);
        CHECK(cabs(t[1] - tb[1]) > 1e-3 * cabs(tb[1]) && cabs(t[2]) < 1e-12,
              "g_y = 5/m: a rocking plate drives pitch, not roll");
        mdl_free(b);
    }
    mdl_free(m);
    mdl_spider_default_options(&o);
    o.body_split = 1;
    m = spider(&o);
    CHECK(m && mdl_ndof(m) == 14, "body split: 14 DOFs");
    if (m) {
        mdl_model *b = baseline();
        CHECK_CLOSE(mdl_total_mass(m), mdl_total_mass(b), 1e-15, "body split keeps the mass");
        mdl_free(b);
        scale_params(m, "k_ped", 1e5);
        scale_params(m, "kp_ped", 1e5);
        scale_params(m, "kr_ped", 1e5);
        compare("body split, rigid pedicel", m, 1e-3);
    }
    mdl_free(m);
    mdl_spider_default_options(&o);
    o.leg_segments = 2;
    m = spider(&o);
    CHECK(m && mdl_ndof(m) == 19, "two-segment legs: 19 DOFs");
    if (m) {
        scale_params(m, "k_knee", 1e5);
        compare("two-segment legs, rigid knee", m, 1e-3);
    }
    mdl_free(m);
}

/* The side factors against their slow reference: a model with separate
 * legs whose right legs' springs and dampers are scaled by hand. */
static void test_side_factors(void)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.side_factors = 1;
    o.law = MDL_LAW_HYSTERETIC;
    mdl_model *m = spider(&o);
    CHECK(m && mdl_nparam(m) == 3 + 4 * 5 + 4 * 2 + 5 + 4 + 4, "side factors: 4 parameters more");
    mdl_spider_default_options(&o);
    o.asymmetric = 1;
    o.law = MDL_LAW_HYSTERETIC;
    mdl_model *a = spider(&o);
    if (!m || !a) {
        mdl_free(m), mdl_free(a);
        return;
    }
    compare("side factors 1", m, 1e-9);
    static const char *const fname[4] = {"side_k_joint", "side_c_joint", "side_k_ground",
                                         "side_c_ground"};
    static const char *const pre[4] = {"k_leg_", "c_leg_", "k_ground_", "c_ground_"};
    static const double fac[4] = {1.3, 0.8, 1.6, 0.7};
    ema_error e;
    for (int k = 0; k < 4; k++)
        mdl_param_set(m, mdl_param_find(m, fname[k]), fac[k], &e);
    /* a loss factor on every element, so the factor on k is seen to carry k eta */
    for (int i = 0; i < mdl_nparam(m); i++)
        if (!strncmp(mdl_param_info(m, i)->name, "eta_", 4))
            mdl_param_set(m, i, 0.15, &e);
    for (int i = 0; i < mdl_nparam(a); i++)
        if (!strncmp(mdl_param_info(a, i)->name, "eta_", 4))
            mdl_param_set(a, i, 0.15, &e);
    for (int l = 0; l < MDL_NLEG; l++)
        for (int k = 0; k < 4; k++) {
            char nm[32];
            snprintf(nm, sizeof nm, "%s%s", pre[k], mdl_leg_names[l]);
            int j = mdl_param_find(a, nm);
            if (mdl_leg_names[l][0] == 'r')
                mdl_param_set(a, j, mdl_param_get(a, j) * fac[k], &e);
        }
    enum { NF2 = 40 };
    double f[NF2];
    for (int i = 0; i < NF2; i++)
        f[i] = 15 + 9.0 * i;
    mdl_input in;
    mdl_input_point_source_default(&in);
    int n = mdl_ndof(m);
    double complex *tm = malloc(sizeof *tm * n * NF2), *ta = malloc(sizeof *ta * n * NF2);
    double d = INFINITY;
    if (tm && ta && n == mdl_ndof(a) && !mdl_transmissibility(m, &in, NF2, f, tm, NULL, &e) &&
        !mdl_transmissibility(a, &in, NF2, f, ta, NULL, &e)) {
        d = 0;
        for (int i = 0; i < n * NF2; i++)
            d = fmax(d, cabs(tm[i] - ta[i]) / (cabs(ta[i]) + 1e-6));
    }
    CHECK(d < 1e-12, "side factors = the right legs scaled by hand: the same DOF FRFs (%.2g)", d);
    free(tm), free(ta);
    mdl_free(m);
    mdl_free(a);
    /* not with separate legs: the factors would scale what is already free */
    mdl_spider_default_options(&o);
    o.side_factors = 1;
    o.asymmetric = 1;
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    mdl_model *bad = NULL;
    CHECK(mdl_spider_create(&p, &o, &bad, &e) == EMA_EARG && !bad,
          "side factors with separate legs refused: %s", e.message);
}

/* The plate's curvature against superposition: under equal input with a
 * field f(x, y) the response is the sum over contacts of f at the claw
 * times the response to that contact alone. */
static void test_curvature(void)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.base_gradient = 2;
    mdl_model *m = spider(&o);
    if (!m)
        return;
    compare("curvature 0", m, 1e-12);
    static const char *const nm[5] = {"g_x", "g_y", "g_xx", "g_xy", "g_yy"};
    static const double val[5] = {2.0, -3.0, 150.0, -90.0, 60.0};
    ema_error e;
    for (int k = 0; k < 5; k++)
        CHECK(mdl_param_set(m, mdl_param_find(m, nm[k]), val[k], &e) == EMA_OK, "%s set",
              nm[k]);
    int n = mdl_ndof(m);
    double f[3] = {25, 70, 160};
    double complex t[3 * 20], ts[3 * 20], sum[3 * 20];
    memset(sum, 0, sizeof sum);
    mdl_input in;
    mdl_input_default(&in);
    mdl_transmissibility(m, &in, 3, f, t, NULL, &e);
    /* the single-contact responses without the field */
    mdl_model *plain = baseline();
    for (int g = 0; plain && g < mdl_nground(plain); g++) {
        /* the builder's contacts are legs A..H in order */
        char cn[32];
        snprintf(cn, sizeof cn, "ground_%s", mdl_leg_names[g]);
        const mdl_connector *c = mdl_connector_info(plain, mdl_connector_find(plain, cn));
        const mdl_anchor *a = c->a.kind == MDL_AT_GROUND ? &c->a : &c->b;
        double x = a->x_m, y = a->y_m;
        double fld = 1 + val[0] * x + val[1] * y + val[2] * x * x + val[3] * x * y + val[4] * y * y;
        mdl_input one;
        mdl_input_default(&one);
        one.kind = MDL_IN_SINGLE;
        one.ground = g;
        mdl_transmissibility(plain, &one, 3, f, ts, NULL, &e);
        for (int i = 0; i < 3 * n; i++)
            sum[i] += fld * ts[i];
    }
    double d = 0;
    for (int i = 0; i < 3 * n; i++)
        d = fmax(d, cabs(t[i] - sum[i]) / (cabs(sum[i]) + 1e-9));
    CHECK(plain && d < 1e-10, "gradient and curvature = the contacts' responses weighted by the "
          "field at each claw (%.2g)", d);
    mdl_free(plain);
    mdl_free(m);
    mdl_spider_default_options(&o);
    o.base_gradient = 3;
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    mdl_model *bad = NULL;
    CHECK(mdl_spider_create(&p, &o, &bad, &e) == EMA_EARG && !bad, "base_gradient 3 refused: %s",
          e.message);
}

static void test_defaults(void)
{
    mdl_model *m = baseline();
    if (!m)
        return;
    double f[8], z[8];
    ema_error e;
    int n = mdl_symmetric_modes(m, 5, f, z, &e);
    mdl_tune_params tp;
    mdl_tune_default_params(&tp);
    CHECK(n == 5, "defaults: five symmetric modes");
    for (int r = 0; r < n; r++) {
        CHECK(fabs(f[r] - tp.f_hz[r]) < 0.005 * tp.f_hz[r],
              "defaults: mode %d at %.2f Hz (Table 2: %.2f)", r + 1, f[r], tp.f_hz[r]);
        CHECK(fabs(z[r] - tp.zeta[r]) < 0.05 * tp.zeta[r],
              "defaults: mode %d zeta %.3f (Table 2: %.3f)", r + 1, z[r], tp.zeta[r]);
    }
    CHECK(fabs(mdl_total_mass(m) - 3.08e-3) < 0.1e-3, "defaults: total mass %.3f g",
          mdl_total_mass(m) * 1e3);
    mdl_free(m);
    /* the tuner run from the guesses lands on the defaults */
    mdl_spider_params p, d;
    mdl_spider_guess_params(&p);
    mdl_spider_default_params(&d);
    mdl_tune_report rep;
    CHECK(mdl_spider_tune(&p, &tp, &rep, &e) == EMA_OK, "tuner runs");
    double dev = fabs(p.i_pitch / d.i_pitch - 1);
    for (int q = 0; q < MDL_NPAIR; q++) {
        dev = fmax(dev, fabs(p.k_leg[q] / d.k_leg[q] - 1));
        dev = fmax(dev, fabs(p.c_ground[q] / d.c_ground[q] - 1));
    }
    /* the valley is flat along combinations the ten targets leave free, so
     * a different BLAS may stop a little elsewhere */
    CHECK(dev < 2e-2, "tuning the guesses reproduces the default set (%.2g)", dev);
}

static void test_bad_calls(void)
{
    mdl_model *m = baseline();
    ema_error e;
    double f = -1;
    double complex t[11];
    mdl_input in;
    mdl_input_default(&in);
    CHECK(mdl_transmissibility(m, &in, 1, &f, t, NULL, &e) == EMA_EARG,
          "negative frequency refused");
    f = 50;
    in.kind = MDL_IN_SINGLE;
    in.ground = 9;
    CHECK(mdl_transmissibility(m, &in, 1, &f, t, NULL, &e) == EMA_EARG,
          "single input on a missing contact refused");
    mdl_input_default(&in);
    CHECK(mdl_transmissibility(m, &in, 1, &f, NULL, t, &e) == EMA_EARG,
          "point FRFs before mdl_set_points refused");
    int nm;
    mdl_mode mo[11];
    double complex shp[11 * 4];
    CHECK(mdl_modes(m, &nm, mo, NULL, shp, &e) == EMA_EARG,
          "point shapes before mdl_set_points refused");
    mdl_point claw;
    memset(&claw, 0, sizeof claw);
    snprintf(claw.name, sizeof claw.name, "A0");
    snprintf(claw.part, sizeof claw.part, "claw");
    CHECK(mdl_set_points(m, 1, &claw, &e) == EMA_EARG && strstr(e.message, "A0"),
          "a claw row is refused, naming it: %s", e.message);
    CHECK(mdl_param_set(m, 0, -1.0, &e) == EMA_ERANGE, "negative mass refused by param_set");
    CHECK(mdl_param_set(m, 0, NAN, &e) == EMA_ERANGE, "NaN refused by param_set");
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.leg_segments = 3;
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    CHECK(mdl_spider_desc(&p, &o, &e) == NULL && e.code == EMA_EARG, "three segments refused");
    mdl_desc *d = mdl_desc_create();
    mdl_param pp = param("m", "kg", 1.0);
    int i;
    CHECK(mdl_desc_add_param(d, &pp, &i, &e) == EMA_OK, "add a parameter");
    CHECK(mdl_desc_add_param(d, &pp, &i, &e) == EMA_EARG, "a duplicate name is refused");
    pp = param("neg", "kg", 1.0);
    pp.value = -1;
    CHECK(mdl_desc_add_param(d, &pp, &i, &e) == EMA_ERANGE, "negative log-scale value refused");
    mdl_model *none = NULL;
    CHECK(mdl_create(d, &none, &e) == EMA_EARG && !none && e.code == EMA_EARG, "a model without DOFs is refused");
    mdl_desc_free(d);
    mdl_free(m);
}

static void test_geometry_and_copies(void)
{
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    const char *names[4] = {"D0", "D5", "K1", "H0"};
    double x[4] = {-0.030, -0.007, 0.0, 0.025}, y[4] = {0.045, 0.017, 0.003, -0.033};
    ema_error e;
    CHECK(mdl_spider_params_set_geometry(&p, 4, names, x, y, &e) == EMA_OK,
          "geometry from points");
    CHECK(p.claw_xy[3][0] == -0.030 && p.claw_xy[3][1] == 0.045 && p.joint_xy[3][0] == -0.007 &&
              p.claw_xy[7][1] == -0.033,
          "claw rows *0 set claws, proximal points *5 set joints");
    double bad = NAN;
    CHECK(mdl_spider_params_set_geometry(&p, 1, names, &bad, y, &e) == EMA_ERANGE,
          "a NaN coordinate is refused");
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    mdl_model *a = NULL;
    mdl_spider_create(&p, &o, &a, &e);
    int ic = mdl_connector_find(a, "ground_lf1");
    const mdl_connector *c = mdl_connector_info(a, ic);
    CHECK(c && c->b.kind == MDL_AT_GROUND && c->b.x_m == -0.030,
          "ground_lf1 sits at the new claw");
    mdl_model *b = NULL;
    mdl_copy(a, &b, &e);
    int pk = mdl_param_find(b, "k_leg_f1");
    mdl_param_set(b, pk, 2 * mdl_param_get(b, pk), &e);
    CHECK(mdl_param_get(a, pk) != mdl_param_get(b, pk), "a copy's parameters are its own");
    o.asymmetric = 1;
    mdl_model *asym = NULL;
    mdl_spider_create(&p, &o, &asym, &e);
    CHECK(mdl_params_copy_by_name(asym, b) == 8,
          "copy by name: only m_body, i_pitch, i_roll and the geometry shared by all legs "
          "(y_cm, x_cm, pivot, l_joint, kappa) share names with the asymmetric model");
    o.asymmetric = 0;
    o.base_gradient = 1;
    mdl_model *grad = NULL;
    mdl_spider_create(&p, &o, &grad, &e);
    CHECK(mdl_params_copy_by_name(grad, b) == mdl_nparam(b) &&
              mdl_param_get(grad, mdl_param_find(grad, "k_leg_f1")) == mdl_param_get(b, pk),
          "copy by name carries a calibrated baseline into an extension");
    mdl_free(a);
    mdl_free(b);
    mdl_free(asym);
    mdl_free(grad);
}

int main(void)
{
    uint64_t seed = th_seed("test_model", 20261213);
    test_one_dof(&seed);
    test_two_dof(&seed);
    test_frequency_dependent_1dof();
    test_logfreq_1dof(&seed);
    test_overdamped_fractional();
    test_slow_fixed_point();
    test_merged_modes();
    test_superposition();
    test_random_spiders(&seed);
    test_assembly();
    test_symmetry_and_sources();
    test_extensions();
    test_side_factors();
    test_curvature();
    test_defaults();
    test_bad_calls();
    test_geometry_and_copies();
    return th_done();
}
