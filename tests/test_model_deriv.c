/* test_model_deriv.c - the exact derivatives of transmissibilities, modes
 * and the total mass against central differences of the functions
 * themselves, for every part and damping law: viscous, hysteretic,
 * fractional (c (jw)^alpha), body split, left/right asymmetry, two-segment
 * legs, base gradient; uniform, single-contact and point-source inputs;
 * and the nuisance geometry (centre of mass, joint anchors, pivoting legs,
 * joint levers, legs' inertia coupling)
 * in symmetric, asymmetric, two-segment and split-body models.
 * Parameters are moved off their neutral values (a loss factor, gradient
 * or pivot at 0 would hide its terms).  A pivoting leg's point map clips
 * its fraction along the leg to [0, 1], a kink where central differences
 * do not apply: the geometry is set so that no point lies within a step of
 * a kink (a joint's s_joint at least 0.03 from 0, where point 5 sits at
 * the joint), and the kink itself is checked one-sided (the inner side's
 * derivative).  Complex-step differences do not apply: the outputs are
 * complex already.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "harness.h"
#include "model.h"

static double rnd(uint64_t *s, double lo, double hi)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * (double)(*s >> 11) / 9007199254740992.0;
}

/* A few points on every part: legs A..H (distal and proximal), both body
 * parts. */
static int points(mdl_point *pts)
{
    static const struct {
        const char *n, *part;
        double x, y;
    } rows[] = {
        {"A1", "leg", -21.2, -28.4}, {"A5", "leg", -7.0, -8.1},  {"B1", "leg", -28.5, -8.0},
        {"B4", "leg", -20.0, -4.0},  {"C2", "leg", -25.0, 16.0}, {"D1", "leg", -19.4, 37.4},
        {"D5", "leg", -6.5, 16.7},   {"E1", "leg", 19.4, 37.4},  {"E3", "leg", 13.0, 27.0},
        {"F1", "leg", 30.3, 18.0},   {"G5", "leg", 9.0, -0.2},   {"H1", "leg", 21.2, -28.4},
        {"K0", "cephalothorax", 0.0, 8.0},  {"K3", "cephalothorax", -4.5, 8.0},
        {"K2", "cephalothorax", 1.0, 13.5}, {"L1", "abdomen", 0.0, -15.0},
        {"L4", "abdomen", 5.0, -8.0},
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

/* Move every parameter off its default: positive ones by up to +-25%,
 * signed ones (loss factors, fractional coefficients and orders,
 * gradients, log-frequency shapes) into the inner part of their box. */
static void perturb(mdl_model *m, uint64_t *seed)
{
    for (int i = 0; i < mdl_nparam(m); i++) {
        const mdl_param *p = mdl_param_info(m, i);
        double v;
        if (p->log_scale)
            v = p->value * exp(rnd(seed, -0.25, 0.25));
        else if (!strncmp(p->name, "g_", 2))
            v = rnd(seed, -6, 6);
        else if (!strncmp(p->name, "eta_", 4))
            v = rnd(seed, 0.03, 0.12);
        else if (!strncmp(p->name, "cf_", 3))
            v = rnd(seed, 0.2, 0.8); /* N s^a/m: well inside underdamped, whatever the box */
        else if (!strncmp(p->name, "s_joint", 7))
            /* either way along the leg, clear of 0 (point 5 at the joint: a kink) */
            v = (rnd(seed, 0, 1) < 0.5 ? p->lo : p->hi) * rnd(seed, 0.15, 0.6);
        else if (!strncmp(p->name, "pivot", 5))
            v = rnd(seed, 0.3, 1.5) * (rnd(seed, 0, 1) < 0.2 ? -0.3 : 1.0);
        else if (!strncmp(p->name, "l_joint", 7))
            v = rnd(seed, -0.3, 1.3); /* a vertical joint to a rotational spring, and beyond */
        else if (!strncmp(p->name, "kappa", 5))
            v = rnd(seed, -0.2, 1.2);
        else if (!strncmp(p->name, "spring_", 7) || !strncmp(p->name, "damper_", 7))
            v = rnd(seed, -0.5, 0.5) * p->hi; /* log-frequency shapes, either way */
        else if (!strcmp(p->name, "y_cm"))
            v = rnd(seed, -0.4, 0.4) * p->hi;
        else
            v = p->lo + (p->hi - p->lo) * rnd(seed, 0.1, 0.4);
        mdl_param_set(m, i, v, NULL);
    }
}

/* Central-difference step of parameter i: relative for positive ones. */
static double step(const mdl_model *m, int i, double rel)
{
    const mdl_param *p = mdl_param_info(m, i);
    return rel * (p->log_scale ? p->value : fmax(fabs(p->value), 1e-2 * (p->hi - p->lo)));
}

enum { NFQ = 12, MAXP = 128, MAXPT = 32, MAXN = 40 };

typedef struct {
    const char *what;
    mdl_spider_options o;
    mdl_input in;
} variant;

static double col_err(const double complex *a, const double complex *b, size_t n, double *scale)
{
    double e = 0, s = 0;
    for (size_t i = 0; i < n; i++) {
        e = fmax(e, cabs(a[i] - b[i]));
        s = fmax(s, cabs(b[i]));
    }
    *scale = s;
    return e;
}

static void check_frf(const variant *v, mdl_model *m, int np)
{
    double f[NFQ];
    for (int k = 0; k < NFQ; k++)
        f[k] = 18.0 + 15.0 * k + 0.37 * k * k;
    int npar = mdl_nparam(m), which[MAXP];
    for (int j = 0; j < npar; j++)
        which[j] = j;
    static double complex t0[MAXPT * NFQ], tp[MAXPT * NFQ], tm[MAXPT * NFQ], fd[MAXPT * NFQ];
    static double complex dt[MAXP * MAXPT * NFQ], tref[MAXPT * NFQ];
    ema_error e;
    ema_status st = mdl_transmissibility_deriv(m, &v->in, NFQ, f, npar, which, t0, dt, &e);
    CHECK(st == EMA_OK, "%s: transmissibility derivatives (%s)", v->what, st ? e.message : "");
    if (st)
        return;
    mdl_transmissibility(m, &v->in, NFQ, f, NULL, tref, &e);
    CHECK(!memcmp(t0, tref, sizeof(double complex) * np * NFQ),
          "%s: the derivative call's response is mdl_transmissibility's, bit for bit", v->what);
    size_t len = (size_t)np * NFQ;
    /* errors per relative change of each parameter, against the largest
     * column (a parameter the outputs hardly see has only rounding noise) */
    double ej[MAXP], sj[MAXP], big = 0;
    for (int j = 0; j < npar; j++) {
        double p0 = mdl_param_get(m, j), h = step(m, j, 1e-5);
        mdl_param_set(m, j, p0 + h, NULL);
        mdl_transmissibility(m, &v->in, NFQ, f, NULL, tp, &e);
        mdl_param_set(m, j, p0 - h, NULL);
        mdl_transmissibility(m, &v->in, NFQ, f, NULL, tm, &e);
        mdl_param_set(m, j, p0, NULL);
        for (size_t i = 0; i < len; i++)
            fd[i] = (tp[i] - tm[i]) / (2 * h);
        /* parameter j's derivatives sit side by side with the others' */
        for (size_t i = 0; i < len; i++)
            tp[i] = dt[i * npar + j];
        double sc, err = col_err(tp, fd, len, &sc);
        ej[j] = err * h, sj[j] = sc * h;
        big = fmax(big, sj[j]);
    }
    double worst = 0;
    int wj = -1, nseen = 0;
    for (int j = 0; j < npar; j++) {
        double rel = ej[j] / fmax(sj[j], 1e-4 * big);
        nseen += sj[j] > 1e-4 * big;
        if (rel > worst)
            worst = rel, wj = j;
    }
    CHECK(worst < 1e-5 && nseen > 0,
          "%s: dH/dp of %d parameters (%d seen) match central differences (worst %.2g, %s)",
          v->what, npar, nseen, worst, wj >= 0 ? mdl_param_info(m, wj)->name : "-");
    /* the geometry on its own: every such parameter seen and matched */
    int ngeo = 0, gseen = 0;
    double gworst = 0;
    for (int j = 0; j < npar; j++)
        if (mdl_param_is_geometry(m, j)) {
            ngeo++;
            gseen += sj[j] > 1e-4 * big;
            gworst = fmax(gworst, ej[j] / fmax(sj[j], 1e-4 * big));
        }
    if (ngeo > 0)
        CHECK(gworst < 1e-5 && gseen == ngeo,
              "%s: dH/dp of the %d geometry parameters (%d seen) match (worst %.2g)", v->what,
              ngeo, gseen, gworst);
}

/* The point shape divided by its entry k: invariant to the shape's scale. */
static void ratio(const double complex *s, int np, int k, double complex *out)
{
    for (int p = 0; p < np; p++)
        out[p] = s[p] / s[k];
}

static void check_modes(const variant *v, mdl_model *m, int np)
{
    int n = mdl_ndof(m), npar = mdl_nparam(m), which[MAXP];
    for (int j = 0; j < npar; j++)
        which[j] = j;
    static mdl_mode md[MAXN];
    static double complex sh[MAXN * MAXPT];
    static double complex dl[MAXP * MAXN], ds[MAXP * MAXN * MAXPT];
    ema_error e;
    int nm = 0;
    ema_status st = mdl_modes_deriv(m, npar, which, &nm, md, sh, dl, ds, &e);
    CHECK(st == EMA_OK && nm > 0, "%s: mode derivatives (%d modes) (%s)", v->what, nm,
          st ? e.message : "");
    if (st)
        return;
    /* iterated (frequency-dependent) modes settle to 1e-10 only: a larger
     * step, and the fourth-order stencil keeps its truncation error small */
    int fdep = mdl_is_frequency_dependent(m);
    double rel = fdep ? 2e-4 : 1e-4, tol_l = fdep ? 1e-6 : 1e-7, tol_s = fdep ? 2e-5 : 1e-5;
    double worst_l = 0, worst_s = 0, geo_l = 0, geo_s = 0;
    int wl = -1, ws = -1, order_ok = 1, ngeo = 0;
    static mdl_mode mq[4][MAXN];
    static double complex shq[4][MAXN * MAXPT];
    static const double at[4] = {1, -1, 2, -2};
    for (int j = 0; j < npar; j++) {
        double p0 = mdl_param_get(m, j), h = step(m, j, rel);
        int ok = 1, geo = mdl_param_is_geometry(m, j);
        ngeo += geo;
        for (int t = 0; t < 4 && ok; t++) {
            int nq = 0;
            mdl_param_set(m, j, p0 + at[t] * h, NULL);
            ok = mdl_modes(m, &nq, mq[t], NULL, shq[t], &e) == EMA_OK && nq == nm;
        }
        mdl_param_set(m, j, p0, NULL);
        if (!ok) {
            order_ok = 0;
            continue;
        }
        for (int r = 0; r < nm; r++) {
            double complex fdl = (8 * (mq[0][r].lambda - mq[1][r].lambda) -
                                  (mq[2][r].lambda - mq[3][r].lambda)) / (12 * h);
            double complex an = dl[(size_t)j * n + r];
            double el = cabs(an - fdl) / cabs(md[r].lambda) * fabs(p0 != 0 ? p0 : 1);
            if (el > worst_l)
                worst_l = el, wl = j;
            if (geo)
                geo_l = fmax(geo_l, el);
            /* shapes through the scale-free ratio to the largest entry */
            const double complex *s0 = sh + (size_t)r * np;
            int k = 0;
            for (int p = 1; p < np; p++)
                if (cabs(s0[p]) > cabs(s0[k]))
                    k = p;
            double complex q0[MAXPT], qt[4][MAXPT];
            ratio(s0, np, k, q0);
            for (int t = 0; t < 4; t++)
                ratio(shq[t] + (size_t)r * np, np, k, qt[t]);
            const double complex *d = ds + ((size_t)j * n + r) * np;
            for (int p = 0; p < np; p++) {
                double complex an_s = (d[p] - q0[p] * d[k]) / s0[k];
                double complex fd_s =
                    (8 * (qt[0][p] - qt[1][p]) - (qt[2][p] - qt[3][p])) / (12 * h);
                double es = cabs(an_s - fd_s) * fabs(p0 != 0 ? p0 : 1);
                if (es > worst_s)
                    worst_s = es, ws = j;
                if (geo)
                    geo_s = fmax(geo_s, es);
            }
        }
    }
    CHECK(order_ok, "%s: perturbed models keep their %d modes", v->what, nm);
    CHECK(worst_l < tol_l, "%s: dlambda/dp match central differences (worst %.2g relative, %s)",
          v->what, worst_l, wl >= 0 ? mdl_param_info(m, wl)->name : "-");
    CHECK(worst_s < tol_s,
          "%s: d shape/dp match central differences up to scale (worst %.2g, %s)", v->what,
          worst_s, ws >= 0 ? mdl_param_info(m, ws)->name : "-");
    if (ngeo > 0)
        CHECK(order_ok && geo_l < tol_l && geo_s < tol_s,
              "%s: the %d geometry parameters' dlambda/dp and d shape/dp match (worst %.2g, "
              "%.2g)",
              v->what, ngeo, geo_l, geo_s);
}

/* Everything one evaluation gives (modes, their derivatives, the lines and
 * theirs) for comparing two models bit for bit. */
typedef struct {
    int nm;
    mdl_mode md[MAXN];
    double complex sh[MAXN * MAXPT], dl[MAXP * MAXN], t[MAXPT * NFQ];
    double complex *ds, *dt;
} outputs;

static int evaluate_all(mdl_model *m, const mdl_input *in, int modes_first, outputs *o)
{
    int npar = mdl_nparam(m), which[MAXP], nm0 = 0;
    for (int j = 0; j < npar; j++)
        which[j] = j;
    double f[NFQ];
    for (int k = 0; k < NFQ; k++)
        f[k] = 18.0 + 15.0 * k + 0.37 * k * k;
    ema_error e;
    memset(o->md, 0, sizeof o->md);
    memset(o->ds, 0, sizeof(double complex) * MAXP * MAXN * MAXPT);
    /* the residuals' evaluation first: modes and lines kept for the derivatives */
    if (modes_first && (mdl_modes(m, &nm0, o->md, NULL, o->sh, &e) ||
                        mdl_transmissibility(m, in, NFQ, f, NULL, o->t, &e)))
        return -1;
    if (mdl_modes_deriv(m, npar, which, &o->nm, o->md, o->sh, o->dl, o->ds, &e) ||
        (modes_first && nm0 != o->nm))
        return -1;
    return mdl_transmissibility_deriv(m, in, NFQ, f, npar, which, o->t, o->dt, &e) ? -1 : 0;
}

static int same_outputs(const mdl_model *m, const outputs *a, const outputs *b)
{
    int n = mdl_ndof(m), np = mdl_npoint(m), npar = mdl_nparam(m);
    if (a->nm != b->nm || memcmp(a->md, b->md, sizeof a->md[0] * a->nm) ||
        memcmp(a->sh, b->sh, sizeof a->sh[0] * a->nm * np) ||
        memcmp(a->t, b->t, sizeof a->t[0] * np * NFQ) ||
        memcmp(a->dt, b->dt, sizeof a->dt[0] * npar * np * NFQ))
        return 0;
    for (int j = 0; j < npar; j++)
        if (memcmp(a->dl + (size_t)j * n, b->dl + (size_t)j * n, sizeof a->dl[0] * a->nm) ||
            memcmp(a->ds + (size_t)j * n * np, b->ds + (size_t)j * n * np,
                   sizeof a->ds[0] * a->nm * np))
            return 0;
    return 1;
}

/* 1 when a copy of m made now (which has evaluated nothing) gives what m
 * gave into a, bit for bit. */
static int fresh_copy_agrees(mdl_model *m, const mdl_input *in, const outputs *a, outputs *b)
{
    ema_error e;
    mdl_model *c = NULL;
    if (mdl_copy(m, &c, &e))
        return 0;
    int ok = !evaluate_all(c, in, 0, b) && same_outputs(m, a, b);
    mdl_free(c);
    return ok;
}

/* A model keeps its modes and the geometry's partials for as long as its
 * values, geometry and points stay the same: a fit asks for the modes and
 * then for their derivatives at one point.  What it gives then is what a
 * copy that never evaluated gives, bit for bit, and so it is after each
 * kind of change (a value changed and set back, an anchor moved, new
 * points). */
static void check_kept(const variant *v, mdl_model *m, const mdl_point *pts, int np)
{
    static outputs a, b;
    size_t nds = (size_t)MAXP * MAXN * MAXPT, ndt = (size_t)MAXP * MAXPT * NFQ;
    a.ds = malloc(nds * sizeof *a.ds), b.ds = malloc(nds * sizeof *b.ds);
    a.dt = malloc(ndt * sizeof *a.dt), b.dt = malloc(ndt * sizeof *b.dt);
    ema_error e;
    if (!a.ds || !b.ds || !a.dt || !b.dt) {
        CHECK(0, "%s: kept results: out of memory", v->what);
        goto out;
    }
    int ok[5];
    /* 0: the modes, then their derivatives at the same point */
    ok[0] = !evaluate_all(m, &v->in, 1, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    /* 1: a value changed (results kept there) and set back to the same bits */
    double vals[MAXP];
    mdl_params_get(m, vals);
    mdl_param_set(m, 0, 1.3 * vals[0], &e);
    evaluate_all(m, &v->in, 1, &a);
    mdl_params_set(m, vals, &e);
    ok[1] = !evaluate_all(m, &v->in, 1, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    /* 2: an anchor moved: the first body end of a connector, 1 mm along x */
    int ic = 0, end = 0;
    for (; ic < mdl_nconnector(m); ic++) {
        const mdl_connector *cn = mdl_connector_info(m, ic);
        if (cn->a.kind == MDL_AT_BODY || cn->b.kind == MDL_AT_BODY) {
            end = cn->a.kind != MDL_AT_BODY;
            break;
        }
    }
    ok[2] = 0;
    if (ic < mdl_nconnector(m)) {
        const mdl_connector *cn = mdl_connector_info(m, ic);
        const mdl_anchor *an = end ? &cn->b : &cn->a;
        mdl_connector_move(m, ic, end, an->x_m + 1e-3, an->y_m, &e);
        ok[2] = !evaluate_all(m, &v->in, 1, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    }
    /* 3: fewer points */
    mdl_set_points(m, np - 3, pts, &e);
    ok[3] = !evaluate_all(m, &v->in, 1, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    /* 4: lines kept for another input, or other lines, than the derivatives' */
    mdl_input other;
    mdl_input_default(&other);
    other.kind = MDL_IN_SINGLE;
    other.ground = v->in.kind == MDL_IN_SINGLE && v->in.ground == 1 ? 0 : 1;
    double f1[NFQ], f2[NFQ];
    for (int k = 0; k < NFQ; k++) {
        f1[k] = 18.0 + 15.0 * k + 0.37 * k * k; /* evaluate_all's */
        f2[k] = f1[k] + (k == NFQ - 1);
    }
    mdl_transmissibility(m, &other, NFQ, f1, NULL, a.t, &e);
    ok[4] = !evaluate_all(m, &v->in, 0, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    mdl_transmissibility(m, &v->in, NFQ, f2, NULL, a.t, &e);
    ok[4] = ok[4] && !evaluate_all(m, &v->in, 0, &a) && fresh_copy_agrees(m, &v->in, &a, &b);
    CHECK(ok[0] && ok[1] && ok[2] && ok[3] && ok[4],
          "%s: kept modes, lines and geometry partials give a fresh copy's results bit for bit "
          "(at one point %d, value set back %d, anchor moved %d, new points %d, lines of "
          "another input or frequencies %d)",
          v->what, ok[0], ok[1], ok[2], ok[3], ok[4]);
out:
    free(a.ds), free(b.ds), free(a.dt), free(b.dt);
}

static void check_mass(const variant *v, mdl_model *m)
{
    int bad = 0;
    for (int j = 0; j < mdl_nparam(m); j++) {
        double p0 = mdl_param_get(m, j), h = step(m, j, 1e-6);
        mdl_param_set(m, j, p0 + h, NULL);
        double a = mdl_total_mass(m);
        mdl_param_set(m, j, p0 - h, NULL);
        double b = mdl_total_mass(m);
        mdl_param_set(m, j, p0, NULL);
        bad += fabs((a - b) / (2 * h) - mdl_total_mass_deriv(m, j)) > 1e-6;
    }
    CHECK(bad == 0, "%s: d total mass / dp (%d wrong)", v->what, bad);
}

/* At s_joint = 0 a point placed at its leg's joint has rho = 0 exactly, the
 * kink of the clipped map: the derivative by s_joint is the inner side's
 * (s_joint > 0 moves the joint inward, the point onto the leg), so it
 * matches forward differences there, and not backward ones (rho stays
 * clipped at 0 that way). */
static void check_kink(void)
{
    mdl_spider_params sp;
    mdl_spider_default_params(&sp);
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.geometry = 1;
    mdl_model *m = NULL;
    ema_error e;
    if (mdl_spider_create(&sp, &o, &m, &e) != EMA_OK) {
        CHECK(0, "kink: model (%s)", e.message);
        return;
    }
    mdl_point pt[2];
    memset(pt, 0, sizeof pt);
    snprintf(pt[0].name, sizeof pt[0].name, "C5");
    snprintf(pt[0].part, sizeof pt[0].part, "leg");
    pt[0].x_m = sp.joint_xy[2][0], pt[0].y_m = sp.joint_xy[2][1];
    snprintf(pt[1].name, sizeof pt[1].name, "C3");
    snprintf(pt[1].part, sizeof pt[1].part, "leg");
    pt[1].x_m = (sp.joint_xy[2][0] + sp.claw_xy[2][0]) / 2;
    pt[1].y_m = (sp.joint_xy[2][1] + sp.claw_xy[2][1]) / 2;
    mdl_set_points(m, 2, pt, &e);
    int js = mdl_param_find(m, "s_joint_f2");
    mdl_param_set(m, mdl_param_find(m, "pivot"), 0.9, &e);
    double f[3] = {30, 70, 140}, h = 1e-7;
    static double complex t0[2 * 3], dt[2 * 3], tp[2 * 3], tm[2 * 3];
    mdl_input in;
    mdl_input_default(&in);
    ema_status st = mdl_transmissibility_deriv(m, &in, 3, f, 1, &js, t0, dt, &e);
    mdl_param_set(m, js, h, &e);
    mdl_transmissibility(m, &in, 3, f, NULL, tp, &e);
    mdl_param_set(m, js, -h, &e);
    mdl_transmissibility(m, &in, 3, f, NULL, tm, &e);
    double efw = 0, ebw = 0, sc = 0;
    for (int i = 0; i < 3; i++) { /* point C5 */
        efw = fmax(efw, cabs(dt[i] - (tp[i] - t0[i]) / h));
        ebw = fmax(ebw, cabs(dt[i] - (t0[i] - tm[i]) / h));
        sc = fmax(sc, cabs(dt[i]));
    }
    CHECK(st == EMA_OK && efw < 1e-4 * sc && ebw > 1e-2 * sc,
          "kink: at s_joint = 0 the derivative at the joint's point is the inner side's "
          "(forward %.2g, backward %.2g of %.2g)",
          efw, ebw, sc);
    mdl_free(m);
}

int main(void)
{
    uint64_t seed = th_seed("test_model_deriv", 20261215);
    enum { NV = 16 };
    variant vs[NV];
    memset(vs, 0, sizeof vs);
    for (int i = 0; i < NV; i++) {
        mdl_spider_default_options(&vs[i].o);
        mdl_input_default(&vs[i].in);
    }
    vs[0].what = "baseline viscous, uniform input";
    vs[1].what = "hysteretic, body split";
    vs[1].o.law = MDL_LAW_HYSTERETIC;
    vs[1].o.body_split = 1;
    vs[2].what = "fractional, asymmetric";
    vs[2].o.law = MDL_LAW_FRACTIONAL;
    vs[2].o.asymmetric = 1;
    vs[3].what = "two-segment legs, base gradient";
    vs[3].o.leg_segments = 2;
    vs[3].o.base_gradient = 1;
    vs[4].what = "fractional, two segments, single-contact input";
    vs[4].o.law = MDL_LAW_FRACTIONAL;
    vs[4].o.leg_segments = 2;
    vs[4].in.kind = MDL_IN_SINGLE;
    vs[4].in.ground = 3;
    vs[5].what = "hysteretic, gradient, point source referred to a contact";
    vs[5].o.law = MDL_LAW_HYSTERETIC;
    vs[5].o.base_gradient = 1;
    mdl_input_point_source_default(&vs[5].in);
    vs[5].in.ref_ground = 2;
    vs[6].what = "body split, asymmetric, point source";
    vs[6].o.body_split = 1;
    vs[6].o.asymmetric = 1;
    mdl_input_point_source_default(&vs[6].in);
    vs[7].what = "geometry, symmetric viscous";
    vs[7].o.geometry = 1;
    vs[8].what = "geometry, asymmetric, fractional, single-contact input";
    vs[8].o.geometry = 1;
    vs[8].o.asymmetric = 1;
    vs[8].o.law = MDL_LAW_FRACTIONAL;
    vs[8].in.kind = MDL_IN_SINGLE;
    vs[8].in.ground = 5;
    vs[9].what = "geometry, two-segment legs, hysteretic, base gradient";
    vs[9].o.geometry = 1;
    vs[9].o.leg_segments = 2;
    vs[9].o.law = MDL_LAW_HYSTERETIC;
    vs[9].o.base_gradient = 1;
    vs[10].what = "geometry, body split, asymmetric, point source";
    vs[10].o.geometry = 1;
    vs[10].o.body_split = 1;
    vs[10].o.asymmetric = 1;
    mdl_input_point_source_default(&vs[10].in);
    vs[11].what = "geometry, side factors, hysteretic, point source";
    vs[11].o.side_factors = 1;
    vs[11].o.law = MDL_LAW_HYSTERETIC;
    mdl_input_point_source_default(&vs[11].in);
    vs[12].what = "side factors, fractional, single-contact input";
    vs[12].o.side_factors = 1;
    vs[12].o.law = MDL_LAW_FRACTIONAL;
    vs[12].in.kind = MDL_IN_SINGLE;
    vs[12].in.ground = 6;
    vs[13].what = "geometry, plate gradient and curvature, point source";
    vs[13].o.base_gradient = 2;
    mdl_input_point_source_default(&vs[13].in);
    vs[14].what = "log-frequency shapes, point source";
    vs[14].o.law = MDL_LAW_LOGFREQ;
    mdl_input_point_source_default(&vs[14].in);
    vs[15].what = "geometry, two-segment legs, log-frequency shapes, single-contact input";
    vs[15].o.geometry = 1;
    vs[15].o.leg_segments = 2;
    vs[15].o.law = MDL_LAW_LOGFREQ;
    vs[15].in.kind = MDL_IN_SINGLE;
    vs[15].in.ground = 1;
    mdl_point pts[MAXPT];
    int np = points(pts);
    for (int i = 0; i < NV; i++) {
        mdl_spider_params sp;
        mdl_spider_default_params(&sp);
        ema_error e;
        mdl_model *m = NULL;
        mdl_spider_create(&sp, &vs[i].o, &m, &e);
        CHECK(m != NULL, "%s: model (%s)", vs[i].what, m ? "" : e.message);
        if (!m)
            continue;
        if (mdl_nparam(m) > MAXP || mdl_ndof(m) > MAXN) {
            CHECK(0, "%s: test buffers too small", vs[i].what);
            mdl_free(m);
            continue;
        }
        CHECK(mdl_set_points(m, np, pts, &e) == EMA_OK, "%s: points", vs[i].what);
        perturb(m, &seed);
        check_frf(&vs[i], m, np);
        check_modes(&vs[i], m, np);
        check_mass(&vs[i], m);
        check_kept(&vs[i], m, pts, np);
        mdl_free(m);
    }
    check_kink();
    /* bad calls */
    {
        mdl_spider_params sp;
        mdl_spider_default_params(&sp);
        mdl_spider_options o;
        mdl_spider_default_options(&o);
        ema_error e;
        mdl_model *m = NULL;
        mdl_spider_create(&sp, &o, &m, &e);
        double f = 50;
        int which = mdl_nparam(m);
        static double complex t[MAXPT], dt[MAXPT];
        mdl_input in;
        mdl_input_default(&in);
        CHECK(mdl_transmissibility_deriv(m, &in, 1, &f, 0, &which, t, dt, &e) == EMA_EARG,
              "point derivatives before mdl_set_points refused");
        mdl_set_points(m, np, pts, &e);
        CHECK(mdl_transmissibility_deriv(m, &in, 1, &f, 1, &which, t, dt, &e) == EMA_EARG,
              "a parameter index out of range refused: %s", e.message);
        mdl_free(m);
    }
    return th_done();
}
