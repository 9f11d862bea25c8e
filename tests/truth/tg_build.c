/* tg_build.c - one independent-truth spider from a cause, a size and a seed.
 *
 * Anatomy first, conventions second: the prosoma and the opisthosoma are
 * ellipsoids with their own masses, so the centre of mass falls where the
 * mass puts it and the points.csv origin is placed at a chosen offset from
 * it (a lab marks the origin by eye); coxa joints sit between the carapace
 * edge and the first measured point of each leg, at a chosen fraction.  The
 * individual differs from seed to seed (size, stiffness and damping level,
 * segment masses), each leg scatters by a few percent on its own, and every
 * effect that is not the hidden one stays at a realistic background level:
 * pedicel and knee modes near 700 and 900 Hz, a tenth of the damping in
 * Maxwell branches, a plate tilt of 0.4 1/m with a slight dish.  The hidden
 * effect moves one of them to a size in [0, 1] (tg_truth_describe says in
 * physical units what that size is).
 */
#include "tg_build.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const char *const cause_names[] = {
    "none", "body-split", "bilateral-asymmetry", "frequency-dependent-damping",
    "leg-flexibility", "non-uniform-input", "lost-contact", "added-mass", NULL};

int tg_cause_from_name(const char *name)
{
    for (int i = 0; cause_names[i]; i++)
        if (!strcmp(name, cause_names[i]))
            return i;
    return -1;
}

const char *tg_cause_name(int c)
{
    return c >= 0 && c < TG_NCAUSE ? cause_names[c] : "?";
}

int tg_cause_listed(int c)
{
    return c >= TG_NONE && c <= TG_NONUNIFORM;
}

tg_options tg_default_options(void)
{
    tg_options o;
    memset(&o, 0, sizeof o);
    o.com_dx_mm = o.com_dy_mm = o.coxa_frac = NAN;
    o.also = -1;
    return o;
}

/* Right legs E F G H: where they leave the carapace (angle on its outline
 * from +x, anticlockwise), the direction they reach out in, their span from
 * the carapace edge to the claw (mm), mass (g) and the equivalent vertical
 * stiffness (N/m) and damping (N s/m) at the tip of the coxa joint and of
 * the foot.  The left legs D C B A mirror them. */
static const struct {
    double edge_deg, dir_deg, span_mm, mass_g, coxa_k, coxa_c, foot_k, foot_c;
} pair_data[4] = {
    {62, 57, 31, 0.150, 45, 0.0030, 5.5, 0.0250},  /* front (rf1) */
    {22, 17, 25, 0.130, 75, 0.0040, 16, 0.0150},   /* second (rf2) */
    {-20, -24, 23, 0.120, 150, 0.0040, 32, 0.0180}, /* third (rr2) */
    {-52, -58, 29, 0.140, 62, 0.0030, 10, 0.0120}, /* back (rr1) */
};

/* Measured points 5 (proximal) .. 1 (distal) and the knee, as fractions of
 * the span from the carapace edge. */
static const double pt_frac[5] = {0.90, 0.72, 0.53, 0.34, 0.15};
static const double knee_frac = 0.45;

static tg_law kv(double k, double c)
{
    tg_law l = {k, c, 0, 0};
    return l;
}

/* Move a share of an element's damping into a Maxwell branch relaxing at
 * tau (a standard linear solid): its loss at 1/tau stays where it was and
 * its static stiffness stays the spring's, so the branch stiffens it above
 * 1/tau.  (Until 2026-12-18 the storage at 1/tau was kept instead, by
 * taking half the branch's stiffness off the spring; for a heavily damped
 * contact that left a negative static stiffness, which no passive material
 * has: a front foot at share 0.5 relaxing above 70 Hz.) */
static void maxwellise(tg_law *l, double share, double tau)
{
    double wt = 1 / tau;
    l->km = 2 * share * l->c * wt;
    l->c *= 1 - share;
    l->tau = tau;
}

/* Frequency (Hz) between a background value f0 at size 0 and f1 at size 1,
 * interpolating the compliance 1/f^2. */
static double compliance_mix(double f0, double f1, double size)
{
    return 1 / sqrt((1 - size) / (f0 * f0) + size / (f1 * f1));
}

static double scatter(tg_rng *r, double rel)
{
    return exp(rel * tg_normal(r));
}

static void segment(tg_segment *sg, double m_kg, tg_xy c, double a, double b, double h)
{
    sg->mass = m_kg;
    sg->cg = c;
    sg->jx = m_kg * (b * b + h * h) / 5; /* solid ellipsoid, semi-axes a (x), b (y), h (z) */
    sg->jy = m_kg * (a * a + h * h) / 5;
}

/* Set the pedicel elements for a split mode near f_hz (bounce against the
 * reduced mass, bending against the reduced inertias about the waist). */
static void set_waist(tg_spider *s, double f_hz, double zeta)
{
    double w = 2 * M_PI * f_hz;
    const tg_segment *p = &s->pro, *o = &s->opi;
    double mr = p->mass * o->mass / (p->mass + o->mass);
    double dp = p->cg.y - s->waist.y, dq = o->cg.y - s->waist.y;
    double jp = p->jx + p->mass * dp * dp, jo = o->jx + o->mass * dq * dq;
    double jr = jp * jo / (jp + jo), jrr = p->jy * o->jy / (p->jy + o->jy);
    s->waist_v = kv(mr * w * w, 2 * zeta * mr * w);
    s->waist_p = kv(jr * w * w, 2 * zeta * jr * w);
    s->waist_r = kv(jrr * w * w, 2 * zeta * jrr * w);
}

typedef struct {
    tg_xy edge, dir;
    double span;
} leg_geom;

static void make_points(tg_truth *t, const leg_geom *lg, const double *frac_pt, double coxa)
{
    static const char *const body[10][2] = {
        {"K0", "cephalothorax"}, {"K1", "cephalothorax"}, {"K2", "cephalothorax"},
        {"K3", "cephalothorax"}, {"K4", "cephalothorax"}, {"L0", "abdomen"},
        {"L1", "abdomen"},       {"L2", "abdomen"},       {"L3", "abdomen"},
        {"L4", "abdomen"}};
    int n = 0;
    for (int i = 0; i < TG_NLEG; i++) {
        const leg_geom *g = &lg[i];
        double p0 = coxa * frac_pt[i * 5 + 4] * g->span; /* pivot, from the edge */
        for (int j = 0; j < 5; j++) {
            tg_point *p = &t->pt[n++];
            double d = frac_pt[i * 5 + j] * g->span;
            snprintf(p->name, sizeof p->name, "%c%d", 'A' + i, j + 1);
            snprintf(p->part, sizeof p->part, "leg");
            p->at.x = g->edge.x + d * g->dir.x;
            p->at.y = g->edge.y + d * g->dir.y;
            p->leg = i;
            p->s = (d - p0) / (g->span - p0);
        }
        t->s.leg[i].pivot.x = g->edge.x + p0 * g->dir.x;
        t->s.leg[i].pivot.y = g->edge.y + p0 * g->dir.y;
        t->s.leg[i].tip.x = g->edge.x + g->span * g->dir.x;
        t->s.leg[i].tip.y = g->edge.y + g->span * g->dir.y;
        t->s.leg[i].knee = (knee_frac * g->span - p0) / (g->span - p0);
    }
    for (int j = 0; j < 10; j++) {
        tg_point *p = &t->pt[n++];
        snprintf(p->name, sizeof p->name, "%s", body[j][0]);
        snprintf(p->part, sizeof p->part, "%s", body[j][1]);
        p->leg = -1;
    }
    for (int i = 0; i < TG_NLEG; i++) {
        tg_point *p = &t->pt[n++];
        snprintf(p->name, sizeof p->name, "%c0", 'A' + i);
        snprintf(p->part, sizeof p->part, "claw");
        p->at = t->s.leg[i].tip;
        p->leg = i;
        p->s = 1;
    }
    t->npt = n;
}

/* Body point positions (mm, before the origin shift): K on the prosoma
 * around its centre, L on the opisthosoma. */
static void body_points(tg_truth *t, tg_rng *r, double S, double yp, double yo)
{
    static const double k[5][2] = {{0, 0}, {0, -5}, {0, 5.5}, {-4.5, 0}, {4.5, 0}};
    static const double l[5][2] = {{0, 0}, {0, -6}, {0, 6}, {-4.5, 0}, {4.5, 0}};
    for (int j = 0; j < 5; j++) {
        tg_point *p = &t->pt[40 + j], *q = &t->pt[45 + j];
        p->at.x = 1e-3 * (S * k[j][0] + 0.3 * tg_normal(r));
        p->at.y = 1e-3 * (yp + S * k[j][1] + 0.3 * tg_normal(r));
        q->at.x = 1e-3 * (S * l[j][0] + 0.3 * tg_normal(r));
        q->at.y = 1e-3 * (yo + S * l[j][1] + 0.3 * tg_normal(r));
    }
}

static void shift(tg_truth *t, tg_xy d)
{
    tg_spider *s = &t->s;
    tg_xy *xy[] = {&s->pro.cg, &s->opi.cg, &s->waist, &s->acc};
    for (size_t j = 0; j < sizeof xy / sizeof *xy; j++)
        xy[j]->x += d.x, xy[j]->y += d.y;
    for (int i = 0; i < TG_NLEG; i++) {
        s->leg[i].pivot.x += d.x, s->leg[i].pivot.y += d.y;
        s->leg[i].tip.x += d.x, s->leg[i].tip.y += d.y;
    }
    for (int j = 0; j < t->npt; j++)
        t->pt[j].at.x += d.x, t->pt[j].at.y += d.y;
}

static void legs(tg_truth *t, const tg_options *o, tg_rng *r, double S, double kscale,
                 double cscale, leg_geom *lg, double *frac_pt)
{
    const double yp = 8 * S, ap = 6.5 * S, bp = 8 * S;
    double leg_sc = o->no_scatter ? 0 : 0.03;
    for (int i = 0; i < TG_NLEG; i++) {
        int right = i >= 4, pr = right ? i - 4 : 3 - i;
        double sx = right ? 1 : -1;
        double ea = pair_data[pr].edge_deg * M_PI / 180;
        double da = pair_data[pr].dir_deg * M_PI / 180 + (o->no_scatter ? 0 : 0.03 * tg_normal(r));
        lg[i].edge.x = 1e-3 * sx * ap * cos(ea);
        lg[i].edge.y = 1e-3 * (yp + bp * sin(ea));
        lg[i].dir.x = sx * cos(da);
        lg[i].dir.y = sin(da);
        lg[i].span = 1e-3 * S * pair_data[pr].span_mm * scatter(r, leg_sc);
        for (int j = 0; j < 5; j++)
            frac_pt[i * 5 + j] = pt_frac[j] + (o->no_scatter ? 0 : 0.015 * tg_normal(r));
        tg_leg *l = &t->s.leg[i];
        l->mass = 1e-3 * pair_data[pr].mass_g * S * S * S * scatter(r, leg_sc);
        l->lumped = o->lumped_legs;
        double ck = pair_data[pr].coxa_k * kscale * scatter(r, leg_sc);
        double cc = pair_data[pr].coxa_c * cscale * scatter(r, leg_sc);
        double fk = pair_data[pr].foot_k * kscale * scatter(r, leg_sc);
        double fc = pair_data[pr].foot_c * cscale * scatter(r, leg_sc);
        l->foot = kv(fk, fc);
        /* rotational coxa: the vertical equivalent at the tip times the
         * lever squared (set once the pivot is known, below) */
        l->coxa = kv(ck, cc);
    }
}

static void finish_legs(tg_truth *t, const tg_options *o, double knee_hz)
{
    for (int i = 0; i < TG_NLEG; i++) {
        tg_leg *l = &t->s.leg[i];
        double L = hypot(l->tip.x - l->pivot.x, l->tip.y - l->pivot.y);
        if (!l->lumped) {
            l->coxa.k *= L * L;
            l->coxa.c *= L * L;
        }
        /* knee: the distal link's inertia about the knee times (2 pi f)^2 */
        double a = l->knee, jd = 0;
        for (int q = 0; q < 200; q++) {
            double f = a + (1 - a) * (q + 0.5) / 200;
            jd += l->mass * (1.5 - f) * (1 - a) / 200 * (f - a) * (f - a) * L * L;
        }
        double w = 2 * M_PI * knee_hz;
        l->hinge = kv(jd * w * w, 2 * 0.12 * jd * w);
        (void)o;
    }
}

/* 1 when effect c is hidden (the cause or the second effect); *z its size. */
static int hidden(const tg_options *o, int c, double *z)
{
    if (o->cause == c)
        return *z = o->size, 1;
    if (o->also == c)
        return *z = o->also_size, 1;
    return 0;
}

/* The hidden effects (or their background levels) and the plate. */
static void effects(tg_truth *t, const tg_options *o, tg_rng *fx, double S, char *d, size_t room)
{
    tg_spider *s = &t->s;
    int bg = !o->no_background;
    double z = o->size, n = 0;
    /* pedicel */
    double fw = bg ? 700 * scatter(fx, 0.1) : 8000;
    if (hidden(o, TG_SPLIT, &z))
        fw = compliance_mix(fw, 70, z);
    set_waist(s, fw, 0.15);
    /* knees */
    double fk = bg ? 900 * scatter(fx, 0.1) : 8000;
    if (hidden(o, TG_FLEX, &z))
        fk = compliance_mix(fk, 80, z);
    finish_legs(t, o, fk);
    /* left/right */
    double asym = hidden(o, TG_ASYM, &z) ? 0.4 * z : 0;
    for (int i = 4; i < TG_NLEG; i++) {
        tg_leg *l = &s->leg[i];
        l->coxa.k *= 1 + asym, l->coxa.c *= 1 + asym;
        l->foot.k *= 1 + asym, l->foot.c *= 1 + asym;
    }
    /* a leg off the plate */
    int lost = -1;
    z = o->size;
    if (o->cause == TG_LOST_CONTACT) {
        lost = (int)(tg_uniform(fx) * TG_NLEG);
        double keep = fmax(1 - z, 1e-3);
        s->leg[lost].foot.k *= keep, s->leg[lost].foot.c *= keep;
    }
    /* viscoelastic share of the joint and contact damping */
    double share = bg ? 0.1 : 0, ftau = exp(log(30) + tg_uniform(fx) * log(200.0 / 30));
    if (hidden(o, TG_FDD, &z))
        share += 0.8 * z;
    if (share > 0)
        for (int i = 0; i < TG_NLEG; i++) {
            maxwellise(&s->leg[i].coxa, share, 1 / (2 * M_PI * ftau));
            maxwellise(&s->leg[i].foot, share, 1 / (2 * M_PI * ftau));
        }
    /* plate: tilt and dish relative to the accelerometer near the origin */
    double tilt = bg ? 0.4 : 0, dish = bg ? 5 : 0, ang = 2 * M_PI * tg_uniform(fx);
    if (hidden(o, TG_NONUNIFORM, &z))
        tilt += 9.6 * z, dish += 60 * z;
    s->tilt.x = tilt * cos(ang), s->tilt.y = tilt * sin(ang);
    s->dish = tg_uniform(fx) < 0.5 ? -dish : dish;
    s->acc.x = 2e-3 * (2 * tg_uniform(fx) - 1), s->acc.y = 2e-3 * (2 * tg_uniform(fx) - 1);
    /* a mass stuck to one side of the body */
    if (o->cause == TG_ADDED_MASS) {
        int seg = tg_uniform(fx) < 0.5, side = tg_uniform(fx) < 0.5 ? -1 : 1;
        const tg_segment *g = seg ? &s->opi : &s->pro;
        s->lump[0].segment = seg;
        s->lump[0].at.x = g->cg.x + side * 4.5e-3 * S;
        s->lump[0].at.y = g->cg.y + (seg ? -2e-3 : 3e-3) * S;
        s->lump[0].mass = 0.25 * z * (s->pro.mass + s->opi.mass);
        s->nlump = 1;
        n = s->lump[0].mass;
    }
    snprintf(d, room,
             "pedicel %.0f Hz, knees %.0f Hz, right legs %+.0f %%, Maxwell share %.2f at %.0f Hz, "
             "tilt %.2f 1/m at %.0f deg, dish %+.1f 1/m^2%s",
             fw, fk, 100 * asym, share, ftau, tilt, ang * 180 / M_PI, s->dish,
             o->cause == TG_LOST_CONTACT ? ", lost contact: leg " : "");
    if (lost >= 0)
        snprintf(d + strlen(d), room - strlen(d), "%c (foot x %.3g)", 'A' + lost, fmax(1 - z, 1e-3));
    if (n > 0)
        snprintf(d + strlen(d), room - strlen(d), ", added %.3g g on the %s at (%.1f, %.1f) mm",
                 1e3 * n, s->lump[0].segment ? "opisthosoma" : "prosoma", 1e3 * s->lump[0].at.x,
                 1e3 * s->lump[0].at.y);
}

void tg_truth_build(const tg_options *o, tg_truth *t)
{
    memset(t, 0, sizeof *t);
    tg_rng r = {o->seed * 0x2545f4914f6cdd1dULL + 17};
    tg_rng fx = {(o->seed + 1000003ULL * (uint64_t)(o->cause + 1)) ^ 0x6a09e667f3bcc909ULL};
    double S = scatter(&r, 0.06);
    double kscale = scatter(&r, 0.15), cscale = scatter(&r, 0.15);
    const double yp = 8 * S, yo = -9.5 * S;
    tg_xy cp = {0, 1e-3 * yp}, co = {0, 1e-3 * yo};
    segment(&t->s.pro, 0.95e-3 * S * S * S * scatter(&r, 0.08), cp, 6.5e-3 * S, 8e-3 * S,
            3.5e-3 * S);
    segment(&t->s.opi, 1.15e-3 * S * S * S * scatter(&r, 0.12), co, 6e-3 * S, 8e-3 * S,
            5.5e-3 * S);
    t->s.waist.x = 0, t->s.waist.y = -0.75e-3 * S;
    leg_geom lg[TG_NLEG];
    double frac_pt[TG_NLEG * 5];
    legs(t, o, &r, S, kscale, cscale, lg, frac_pt);
    double coxa = isnan(o->coxa_frac) ? 0.2 + 0.6 * tg_uniform(&r) : o->coxa_frac;
    make_points(t, lg, frac_pt, coxa);
    body_points(t, &r, S, yp, yo);
    /* where the lab's origin is relative to the body's centre of mass */
    double mb = t->s.pro.mass + t->s.opi.mass;
    tg_xy g = {(t->s.pro.mass * cp.x + t->s.opi.mass * co.x) / mb,
               (t->s.pro.mass * cp.y + t->s.opi.mass * co.y) / mb};
    double dx = isnan(o->com_dx_mm) ? 0.6 * (2 * tg_uniform(&r) - 1) : o->com_dx_mm;
    double dy = isnan(o->com_dy_mm) ? 3.0 * (2 * tg_uniform(&r) - 1) : o->com_dy_mm;
    tg_xy sh = {1e-3 * dx - g.x, 1e-3 * dy - g.y};
    shift(t, sh);
    char fxd[512], also_size[32] = "";
    if (o->also >= 0)
        snprintf(also_size, sizeof also_size, " size %.3g", o->also_size);
    effects(t, o, &fx, S, fxd, sizeof fxd);
    snprintf(t->describe, sizeof t->describe,
             "cause %s size %.3g%s%s%s seed %llu: mass %.3f g, body centre of mass at (%.2f, "
             "%.2f) mm, coxa joints at %.2f of the way from the carapace edge to point 5%s%s%s; %s",
             tg_cause_name(o->cause), o->size, o->also >= 0 ? " and " : "",
             o->also >= 0 ? tg_cause_name(o->also) : "", also_size, (unsigned long long)o->seed,
             1e3 * tg_total_mass(&t->s), dx, dy, coxa, o->lumped_legs ? ", lumped legs" : "",
             o->no_scatter ? ", no scatter" : "", o->no_background ? ", no background" : "", fxd);
}
