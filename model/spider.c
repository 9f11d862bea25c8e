/* spider.c - the spider description: the paper's 11-DOF baseline and its
 * extensions as options that add parts and parameters.
 *
 * Design.  The baseline (paper section 3) is one rigid body (bounce, pitch,
 * roll) at the origin, eight leg masses (bounce), a Kelvin-Voigt joint
 * from each leg mass to the body at (x_ijn, y_ijn) and a Kelvin-Voigt
 * contact from each leg mass to the plate at its claw (x^s, y^s).  Mirrored
 * legs share one parameter (pairs f1, f2, r2, r1) unless `asymmetric`.
 * Extensions reuse the same part types:
 *   body_split    two bodies, "ceph" (carries every leg joint, as in the
 *                 animal) and "abd", at +d and -d on the y axis, joined at
 *                 the pedicel (0, 0) by a vertical, a pitch and a roll
 *                 connector.  The defaults split the one body so that
 *                 total mass, centre and both inertias are unchanged;
 *                 a rigid pedicel gives back the baseline.
 *   leg_segments  2: a proximal mass (the joint) and a distal mass (the
 *                 claw) joined by a knee connector; the leg mass is split
 *                 60/40 so a rigid knee gives back the baseline.
 *   law           adds eta or (c_frac, alpha) to every joint and contact,
 *                 or a log-frequency shape (scale and phase) of every
 *                 joint's and every contact's damper (one material for all legs);
 *                 eta = 0, c_frac = 0 and flat shapes give back the baseline.
 *   base_gradient adds g_x, g_y (2: and g_xx, g_xy, g_yy, the plate's
 *                 curvature); 0 gives back the baseline.
 *   side_factors  with mirrored legs, four factors on the right legs'
 *                 joint and contact springs and dampers; 1 gives back the
 *                 baseline.
 *
 * Bounds.  Every parameter's range follows from what a spider can be, not
 * from the defaults (docs/model.md "Bounds"): masses from the weighed mass
 * and the body's proportions, inertias from the body's length and width
 * with a radius of gyration between 5 % and 60 % of them, and every
 * spring and damper from an element that may resonate from half the
 * band's lowest frequency to twice its highest, with a damping ratio
 * between 0.001 and 2, on any mass it can carry.  A fit that ends on one
 * of these bounds is a calibration failure, not a result.
 *
 * Default parameters: the paper's table S1 is not at hand.  Geometry is
 * GP-001's (joints at the proximal points *5, claws at A0..H0).  Masses
 * follow a ~3 g immature tarantula (body 2.4 g, legs 0.07-0.09 g) and
 * inertias a 25 mm body made of two lumps.  The stiffnesses and dampers
 * were found by mdl_spider_tune() (model/tune.c, run by `ema model tune`):
 * a GSL least-squares solve that matches the five lowest modes excited by
 * equal input (the symmetric ones) to the frequencies and damping ratios
 * of the calibrated model of Table 2, regularised towards the physical
 * starting guesses.  docs/model.md gives the resulting figures.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_impl.h"

/* Parameter names are prefix_KEY with KEY a pair (mdl_pair_names) or a leg
 * (mdl_leg_names); model/role.c reads the roles back from them. */

/* Share of a leg's mass in its proximal segment (two-segment legs). */
static const double proximal_share = 0.6;
/* Natural frequency and damping ratio that set the default pedicel and knee
 * connectors: well above the band of the test, lightly damped. */
static const double pedicel_hz = 250.0, knee_hz = 300.0, joint_zeta = 0.1;
/* Largest centre offset of the split bodies (K0 and L0 of GP-001). */
static const double split_offset_max_m = 0.008;

void mdl_spider_default_params(mdl_spider_params *p)
{
    static const mdl_spider_params def = {
        .m_body = 2.4e-3,
        /* tuned by mdl_spider_tune from mdl_spider_guess_params (ema model tune) */
        .i_pitch = 9.01537e-08,
        .i_roll = 3.0e-8,
        .m_leg = {0.09e-3, 0.08e-3, 0.08e-3, 0.09e-3},
        .k_leg = {10.2429, 29.7729, 112.714, 26.0709},
        .c_leg = {0.00381612, 0.00723501, 0.0106724, 0.00462975},
        .k_ground = {2.65037, 24.5251, 108.083, 12.4915},
        .c_ground = {0.0214747, 0.00760073, 0.0107836, 0.00617272},
        .joint_xy = {{-6.98e-3, -8.12e-3},
                     {-9.00e-3, -0.20e-3},
                     {-9.06e-3, 10.20e-3},
                     {-6.48e-3, 16.68e-3},
                     {6.48e-3, 16.68e-3},
                     {9.06e-3, 10.20e-3},
                     {9.00e-3, -0.20e-3},
                     {6.98e-3, -8.12e-3}},
        .claw_xy = {{-23e-3, -31e-3},
                    {-31e-3, -9e-3},
                    {-33e-3, 19e-3},
                    {-21e-3, 40e-3},
                    {21e-3, 40e-3},
                    {33e-3, 19e-3},
                    {31e-3, -9e-3},
                    {23e-3, -31e-3}},
        .mass_kg = 0.0,
        .band_hz = {20.0, 200.0},
        .body_length_m = 25e-3,
        .body_width_m = 12e-3,
    };
    *p = def;
}

void mdl_spider_default_options(mdl_spider_options *o)
{
    memset(o, 0, sizeof *o);
    o->law = MDL_LAW_VISCOUS;
    o->leg_segments = 1;
    /* what no experiment measures is fitted (docs/model.md "Nuisance
     * geometry"): without it a no-effect spider whose centre of mass or
     * coxae are not where the points put them cannot reach the noise */
    o->geometry = 1;
}

ema_status mdl_spider_params_set_geometry(mdl_spider_params *p, int npoint,
                                          const char *const *names, const double *x,
                                          const double *y, ema_error *err)
{
    if (npoint < 0 || (npoint > 0 && (!names || !x || !y)))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad point list");
    /* extent of the body points and the joints: legs attach at the body's edge */
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    int nbody = 0;
    for (int i = 0; i < npoint; i++) {
        const char *s = names[i];
        if (!s)
            continue;
        int body = s[0] == 'K' || s[0] == 'L';
        int joint = s[0] >= 'A' && s[0] <= 'H' && s[1] == '5' && s[2] == '\0';
        int claw = s[0] >= 'A' && s[0] <= 'H' && s[1] == '0' && s[2] == '\0';
        if (!body && !joint && !claw)
            continue;
        if (!isfinite(x[i]) || !isfinite(y[i]))
            return ema_error_set(err, EMA_ERANGE, NULL, 0, "point %s: bad coordinates", s);
        if (body || joint) {
            xlo = fmin(xlo, x[i]), xhi = fmax(xhi, x[i]);
            ylo = fmin(ylo, y[i]), yhi = fmax(yhi, y[i]);
            nbody++;
        }
        if (body)
            continue;
        double *dst = claw ? p->claw_xy[s[0] - 'A'] : p->joint_xy[s[0] - 'A'];
        dst[0] = x[i];
        dst[1] = y[i];
    }
    if (nbody >= 2 && xhi > xlo && yhi > ylo) {
        p->body_length_m = yhi - ylo;
        p->body_width_m = xhi - xlo;
    }
    return EMA_OK;
}

/* Physical ranges (docs/model.md "Bounds"). */
static const double zeta_lo = 0.001, zeta_hi = 2.0; /* damping ratio of any element */
static const double band_reach = 2.0;  /* an element may resonate this factor outside the band */
static const double body_share[2] = {0.3, 0.97};          /* body / total mass */
/* one leg / total mass: a lumped leg is an effective mass that may carry
 * its coxa and part of the body, up to a fifth of the animal */
static const double leg_share[2] = {1.0 / 2000, 1.0 / 5};
static const double part_share[2] = {0.1, 0.9}; /* cephalothorax or abdomen / body */
/* radius of gyration / body length (pitch) or width (roll): up to the whole
 * length, since the lumped legs only bounce and the body carries their
 * share of the rotational inertia; up to twice the width for roll, since
 * the legs reach two to three body widths to either side (a coupled leg,
 * kappa, leaves the body the inertia of the mass near its coxa) */
static const double gyration[2] = {0.05, 1.0};
static const double roll_gyration_hi = 2.0;
static const double mass_unknown = 10.0; /* total-mass range without a weighed mass */
static const double alpha_range[2] = {0.05, 0.95}; /* fractional order: nearly a spring
                                                      to nearly a damper */
/* a damper's log-frequency shape: each term alone may scale the damper by
 * up to 20 either way, or turn its force's phase by up to 45 degrees,
 * where the shape levels off (u = +-U, half the band's width in ln w
 * beyond its middle); the two phase terms together stay within 90
 * degrees, so the damper never gives energy back */
static const double shape_scale_reach = 20.0, shape_phase_reach = M_PI / 4;
/* Nuisance geometry: the centre of mass within a quarter of the body length
 * (along y) and width (along x) of the points' origin; a joint from a fifth of its span outward of point
 * 5 to nine tenths of the way to the body's midline; a leg's points from
 * half against the body's motion at the joint to twice its pivoting. */
static const double com_reach = 0.25;
static const double joint_out = 0.2, joint_in = 0.9;
static const double pivot_range[2] = {-0.5, 2.0};
/* a joint's spring from the pivot (0) to a rotational spring (1), and a
 * little beyond either */
static const double lever_range[2] = {-0.5, 1.5};
/* a leg's inertia coupling (the cross term of a rigid link's mass over
 * its tip share): 0 a tip mass, 0.5 a uniform link, more when the mass
 * lies near the coxa; no mass spread along a link makes it negative */
static const double coupling_range[2] = {0.0, 2.0};
/* a side's factor on its joints' or contacts' springs or dampers: up to
 * four times either way (a side held stiffer by its muscles, a side whose
 * claws grip less), far beyond the few percent legs scatter by */
static const double side_range[2] = {0.25, 4.0};

typedef struct {
    double w_lo, w_hi;                /* rad/s, the elements' frequency range */
    double body[2], leg[2], part[2];  /* kg: whole body, one leg, one body part */
    double ip[2], ir[2];              /* kg m^2: whole body pitch, roll */
    double ip_part[2], ir_part[2];    /* kg m^2: one body part */
    double g_max;                     /* 1/m, largest plate gradient */
    double f_band[2];                 /* Hz, the band of the test */
} phys_range;

static void phys_ranges(const mdl_spider_params *p, phys_range *r)
{
    double mdef = p->m_body;
    for (int k = 0; k < MDL_NPAIR; k++)
        mdef += 2 * p->m_leg[k];
    double M[2] = {p->mass_kg, p->mass_kg};
    if (!(p->mass_kg > 0))
        M[0] = mdef / mass_unknown, M[1] = mdef * mass_unknown;
    double flo = p->band_hz[0] > 0 ? p->band_hz[0] : 20.0;
    double fhi = p->band_hz[1] > flo ? p->band_hz[1] : 10 * flo;
    r->f_band[0] = flo, r->f_band[1] = fhi;
    r->w_lo = 2 * M_PI * flo / band_reach;
    r->w_hi = 2 * M_PI * fhi * band_reach;
    double L = p->body_length_m > 0 ? p->body_length_m : 25e-3;
    double W = p->body_width_m > 0 ? p->body_width_m : 12e-3;
    for (int e = 0; e < 2; e++) {
        r->body[e] = M[e] * body_share[e];
        r->leg[e] = M[e] * leg_share[e];
        r->part[e] = r->body[e] * part_share[e];
        r->ip[e] = r->body[e] * (gyration[e] * L) * (gyration[e] * L);
        double gr = e ? roll_gyration_hi : gyration[0];
        r->ir[e] = r->body[e] * (gr * W) * (gr * W);
        r->ip_part[e] = r->part[e] * (gyration[e] * L) * (gyration[e] * L);
        r->ir_part[e] = r->part[e] * (gr * W) * (gr * W);
    }
    double rmax = 0;
    for (int l = 0; l < MDL_NLEG; l++)
        rmax = fmax(rmax, hypot(p->claw_xy[l][0], p->claw_xy[l][1]));
    /* beyond 1 / r the plate under the farthest claw would move against the input */
    r->g_max = rmax > 0 ? 1 / rmax : 20.0;
}

/* Spring and damper ranges of an element carrying a mass (or inertia) in
 * [mref[0], mref[1]]: k = m w^2, c = 2 zeta m w over the frequency and
 * damping-ratio ranges. */
typedef struct {
    double k[2], c[2];
} conn_range;

static conn_range conn_ranges(const phys_range *r, double mlo, double mhi)
{
    conn_range c = {{mlo * r->w_lo * r->w_lo, mhi * r->w_hi * r->w_hi},
                    {2 * zeta_lo * mlo * r->w_lo, 2 * zeta_hi * mhi * r->w_hi}};
    return c;
}

/* Add a parameter named prefix_suffix (suffix may be "") with bounds
 * [lo, hi]; the value is clipped into them. */
static ema_status addp(mdl_desc *d, const char *prefix, const char *suffix, const char *unit,
                       double v, int log_scale, double lo, double hi, int *idx, ema_error *err)
{
    mdl_param p;
    memset(&p, 0, sizeof p);
    snprintf(p.name, sizeof p.name, "%s%s%s", prefix, suffix[0] ? "_" : "", suffix);
    snprintf(p.unit, sizeof p.unit, "%s", unit);
    p.value = v < lo ? lo : v > hi ? hi : v;
    p.log_scale = log_scale;
    p.lo = lo;
    p.hi = hi;
    return mdl_desc_add_param(d, &p, idx, err);
}

static mdl_connector connector(const char *name, const char *leg, mdl_conn_kind kind,
                               mdl_anchor a, mdl_anchor b, int pk, int pc)
{
    mdl_connector c;
    memset(&c, 0, sizeof c);
    snprintf(c.name, sizeof c.name, "%s", name);
    snprintf(c.leg, sizeof c.leg, "%s", leg);
    c.kind = kind;
    c.a = a;
    c.b = b;
    c.p_k = pk;
    c.p_c = pc;
    c.p_eta = c.p_cfrac = c.p_alpha = -1;
    c.p_phase_slope = c.p_phase_curve = c.p_damper_slope = c.p_damper_curve = -1;
    return c;
}

/* Damping-law parameters of one joint or contact group (group "leg" or
 * "ground", key "f1" or "lf1"), or -1s for viscous. */
typedef struct {
    int eta, cf, alpha;
} law_params;

static ema_status add_law(mdl_desc *d, mdl_law law, const char *group, const char *key,
                          const conn_range *cr, law_params *lp, ema_error *err)
{
    char pre[MDL_NAME_MAX];
    ema_status st = EMA_OK;
    lp->eta = lp->cf = lp->alpha = -1;
    if (law == MDL_LAW_HYSTERETIC) {
        snprintf(pre, sizeof pre, "eta_%s", group);
        /* loss factor eta = 2 zeta of a hysteretic element */
        st = addp(d, pre, key, "1", 0.0, 0, 0.0, 2 * zeta_hi, &lp->eta, err);
    } else if (law == MDL_LAW_FRACTIONAL) {
        snprintf(pre, sizeof pre, "cf_%s", group);
        /* c_f (jw)^alpha lies between a spring (alpha 0) and a damper (1): its
         * coefficient is bounded by the geometric mean of the stiffest spring
         * and the largest damper, in N s^alpha/m exactly at alpha 1/2 */
        st = addp(d, pre, key, "N s^a/m", 0.0, 0, 0.0, sqrt(cr->k[1] * cr->c[1]), &lp->cf, err);
        snprintf(pre, sizeof pre, "alpha_%s", group);
        if (!st)
            st = addp(d, pre, key, "1", 0.5, 0, alpha_range[0], alpha_range[1], &lp->alpha,
                      err);
    }
    return st;
}

static void apply_law(mdl_connector *c, const law_params *lp)
{
    c->p_eta = lp->eta;
    c->p_cfrac = lp->cf;
    c->p_alpha = lp->alpha;
}

/* The dampers' log-frequency shape of every joint (group "joint") or
 * every contact ("ground"): one material for all legs, so one shape for
 * all of them.  idx: phase slope, phase curve, scale slope, scale curve. */
static ema_status add_shapes(mdl_desc *d, const char *group, const phys_range *r, int idx[4],
                             ema_error *err)
{
    static const char *const what[4] = {"phase_slope", "phase_curve", "damper_slope",
                                        "damper_curve"};
    double half = 0.5 * log(r->f_band[1] / r->f_band[0]);
    double reach[4] = {shape_phase_reach / half, shape_phase_reach / (half * half),
                       log(shape_scale_reach) / half, log(shape_scale_reach) / (half * half)};
    ema_status st = EMA_OK;
    for (int q = 0; q < 4 && !st; q++)
        st = addp(d, what[q], group, "1", 0.0, 0, -reach[q], reach[q], &idx[q], err);
    return st;
}

static void apply_shapes(mdl_connector *c, const int idx[4], const phys_range *r)
{
    if (idx[0] < 0)
        return;
    c->p_phase_slope = idx[0], c->p_phase_curve = idx[1];
    c->p_damper_slope = idx[2], c->p_damper_curve = idx[3];
    c->shape_band_hz[0] = r->f_band[0], c->shape_band_hz[1] = r->f_band[1];
}

#define TRY(call)                                                                        \
    do {                                                                                 \
        if ((st = (call)) != EMA_OK)                                                     \
            goto fail;                                                                   \
    } while (0)

mdl_desc *mdl_spider_desc(const mdl_spider_params *p, const mdl_spider_options *o,
                          ema_error *err)
{
    if (o->side_factors && o->asymmetric) {
        ema_error_set(err, EMA_EARG, NULL, 0,
                      "side factors scale mirrored legs: not with separate left/right legs");
        return NULL;
    }
    if (o->base_gradient < 0 || o->base_gradient > 2) {
        ema_error_set(err, EMA_EARG, NULL, 0, "base_gradient is 0, 1 or 2, not %d",
                      o->base_gradient);
        return NULL;
    }
    if (o->leg_segments != 1 && o->leg_segments != 2) {
        ema_error_set(err, EMA_EARG, NULL, 0, "legs have 1 or 2 segments, not %d",
                      o->leg_segments);
        return NULL;
    }
    if (o->law != MDL_LAW_VISCOUS && o->law != MDL_LAW_HYSTERETIC &&
        o->law != MDL_LAW_FRACTIONAL && o->law != MDL_LAW_LOGFREQ) {
        ema_error_set(err, EMA_EARG, NULL, 0, "unknown damping law %d", (int)o->law);
        return NULL;
    }
    mdl_desc *d = mdl_desc_create();
    if (!d) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return NULL;
    }
    ema_status st;
    int leg_body = 0; /* body index carrying the leg joints */
    phys_range R;
    phys_ranges(p, &R);
    int nbodies = 0;
    if (!o->body_split) {
        int pm, pix, piy, b;
        TRY(addp(d, "m_body", "", "kg", p->m_body, 1, R.body[0], R.body[1], &pm, err));
        TRY(addp(d, "i_pitch", "", "kg m^2", p->i_pitch, 1, R.ip[0], R.ip[1], &pix, err));
        TRY(addp(d, "i_roll", "", "kg m^2", p->i_roll, 1, R.ir[0], R.ir[1], &piy, err));
        mdl_body body = {"body", MDL_DOF_BOUNCE | MDL_DOF_PITCH | MDL_DOF_ROLL,
                         MDL_PART_CEPH | MDL_PART_ABD, 0.0, 0.0, pm, pix, piy};
        TRY(mdl_desc_add_body(d, &body, &b, err));
        leg_body = b;
        nbodies = 1;
    } else {
        /* two equal halves at +-s keep the centre; their own inertias make
         * up the rest of the pitch inertia and split the roll inertia */
        double half = p->m_body / 2;
        double s = fmin(split_offset_max_m, sqrt(0.5 * p->i_pitch / p->m_body));
        double ip = (p->i_pitch - p->m_body * s * s) / 2, ir = p->i_roll / 2;
        int pmc, pma, pic, pia, prc, pra, bc, ba;
        TRY(addp(d, "m_ceph", "", "kg", half, 1, R.part[0], R.part[1], &pmc, err));
        TRY(addp(d, "m_abd", "", "kg", half, 1, R.part[0], R.part[1], &pma, err));
        TRY(addp(d, "i_pitch_ceph", "", "kg m^2", ip, 1, R.ip_part[0], R.ip_part[1], &pic,
                 err));
        TRY(addp(d, "i_pitch_abd", "", "kg m^2", ip, 1, R.ip_part[0], R.ip_part[1], &pia, err));
        TRY(addp(d, "i_roll_ceph", "", "kg m^2", ir, 1, R.ir_part[0], R.ir_part[1], &prc, err));
        TRY(addp(d, "i_roll_abd", "", "kg m^2", ir, 1, R.ir_part[0], R.ir_part[1], &pra, err));
        unsigned all = MDL_DOF_BOUNCE | MDL_DOF_PITCH | MDL_DOF_ROLL;
        mdl_body ceph = {"ceph", all, MDL_PART_CEPH, 0.0, s, pmc, pic, prc};
        mdl_body abd = {"abd", all, MDL_PART_ABD, 0.0, -s, pma, pia, pra};
        TRY(mdl_desc_add_body(d, &ceph, &bc, err));
        TRY(mdl_desc_add_body(d, &abd, &ba, err));
        leg_body = bc;
        nbodies = 2;
        /* pedicel: each mode of the abdomen about the pedicel at pedicel_hz */
        double wp = 2 * M_PI * pedicel_hz;
        double mred = half / 2, iabd = ip + half * s * s;
        double kv = mred * wp * wp, kp = iabd * wp * wp, kr = ir * wp * wp;
        int pkv, pcv, pkp, pcp, pkr, pcr;
        /* the pedicel carries the abdomen: its reduced mass against the
         * cephalothorax, its pitch and roll inertias about the pedicel */
        conn_range cv = conn_ranges(&R, R.part[0] / 2, R.body[1] / 4);
        conn_range cpp = conn_ranges(&R, R.ip_part[0], R.ip[1]);
        conn_range cpr = conn_ranges(&R, R.ir_part[0], R.ir[1]);
        TRY(addp(d, "k_ped", "", "N/m", kv, 1, cv.k[0], cv.k[1], &pkv, err));
        TRY(addp(d, "c_ped", "", "N s/m", 2 * joint_zeta * sqrt(kv * mred), 1, cv.c[0], cv.c[1],
                 &pcv, err));
        TRY(addp(d, "kp_ped", "", "N m/rad", kp, 1, cpp.k[0], cpp.k[1], &pkp, err));
        TRY(addp(d, "cp_ped", "", "N m s/rad", 2 * joint_zeta * sqrt(kp * iabd), 1, cpp.c[0],
                 cpp.c[1], &pcp, err));
        TRY(addp(d, "kr_ped", "", "N m/rad", kr, 1, cpr.k[0], cpr.k[1], &pkr, err));
        TRY(addp(d, "cr_ped", "", "N m s/rad", 2 * joint_zeta * sqrt(kr * ir), 1, cpr.c[0],
                 cpr.c[1], &pcr, err));
        mdl_anchor ac = {MDL_AT_BODY, bc, 0.0, 0.0}, aa = {MDL_AT_BODY, ba, 0.0, 0.0};
        mdl_connector c = connector("pedicel", "", MDL_CONN_VERTICAL, ac, aa, pkv, pcv);
        TRY(mdl_desc_add_connector(d, &c, NULL, err));
        c = connector("pedicel_pitch", "", MDL_CONN_PITCH, ac, aa, pkp, pcp);
        TRY(mdl_desc_add_connector(d, &c, NULL, err));
        c = connector("pedicel_roll", "", MDL_CONN_ROLL, ac, aa, pkr, pcr);
        TRY(mdl_desc_add_connector(d, &c, NULL, err));
    }
    /* how every leg's points, joint spring and mass follow it: one value for
     * all legs (one kind of limb), so that the data, which see each leg's
     * mechanics only through a few modes, fix it */
    int ppv = -1, plv = -1, pkc = -1;
    if (o->geometry) {
        TRY(addp(d, "pivot", "", "1", 0.0, 0, pivot_range[0], pivot_range[1], &ppv, err));
        TRY(addp(d, "l_joint", "", "1", 0.0, 0, lever_range[0], lever_range[1], &plv, err));
        TRY(addp(d, "kappa", "", "1", 0.0, 0, coupling_range[0], coupling_range[1], &pkc, err));
    }
    if (o->geometry) {
        /* the centre of mass of the body (both parts when split) moves along
         * y and x: off the points' midline it couples roll to bounce */
        int py, px;
        double L = p->body_length_m > 0 ? p->body_length_m : 25e-3;
        double W = p->body_width_m > 0 ? p->body_width_m : 12e-3;
        TRY(addp(d, "y_cm", "", "m", 0.0, 0, -com_reach * L, com_reach * L, &py, err));
        TRY(addp(d, "x_cm", "", "m", 0.0, 0, -com_reach * W, com_reach * W, &px, err));
        for (int b = 0; b < nbodies; b++) {
            mdl_geom ge = {MDL_GEOM_CENTRE_Y, py, b, 0, 0, -1, -1};
            TRY(mdl_desc_add_geom(d, &ge, err));
            ge.kind = MDL_GEOM_CENTRE_X, ge.param = px;
            TRY(mdl_desc_add_geom(d, &ge, err));
        }
    }
    /* leg parameters: per pair (symmetric) or per leg */
    int nkey = o->asymmetric ? MDL_NLEG : MDL_NPAIR;
    int pm[MDL_NLEG], pk[MDL_NLEG], pc[MDL_NLEG], pkg[MDL_NLEG], pcg[MDL_NLEG];
    int pmd[MDL_NLEG], pkk[MDL_NLEG], pck[MDL_NLEG], psj[MDL_NLEG];
    law_params lj[MDL_NLEG], lg[MDL_NLEG];
    /* a joint or contact carries its leg, or at most an eighth of the body */
    conn_range cl = conn_ranges(&R, R.leg[0], R.body[1] / MDL_NLEG);
    /* a knee carries the distal segment, down to a tenth of the lightest leg */
    conn_range ck = conn_ranges(&R, R.leg[0] / 10, R.leg[1]);
    for (int kidx = 0; kidx < nkey; kidx++) {
        /* pair of this key: the pair itself, or the pair of leg kidx */
        int pr = o->asymmetric ? mdl_leg_pair[kidx] : kidx;
        const char *key = o->asymmetric ? mdl_leg_names[kidx] : mdl_pair_names[kidx];
        double ml = p->m_leg[pr] * (o->leg_segments == 2 ? proximal_share : 1.0);
        double mlo = R.leg[0] / (o->leg_segments == 2 ? 10 : 1);
        TRY(addp(d, "m_leg", key, "kg", ml, 1, mlo, R.leg[1], &pm[kidx], err));
        TRY(addp(d, "k_leg", key, "N/m", p->k_leg[pr], 1, cl.k[0], cl.k[1], &pk[kidx], err));
        TRY(addp(d, "c_leg", key, "N s/m", p->c_leg[pr], 1, cl.c[0], cl.c[1], &pc[kidx], err));
        TRY(addp(d, "k_ground", key, "N/m", p->k_ground[pr], 1, cl.k[0], cl.k[1], &pkg[kidx],
                 err));
        TRY(addp(d, "c_ground", key, "N s/m", p->c_ground[pr], 1, cl.c[0], cl.c[1], &pcg[kidx],
                 err));
        TRY(add_law(d, o->law, "leg", key, &cl, &lj[kidx], err));
        TRY(add_law(d, o->law, "ground", key, &cl, &lg[kidx], err));
        if (o->geometry) {
            /* inward reach: the joint of this key's legs nearest the midline */
            double s_in = 1.0;
            for (int leg = 0; leg < MDL_NLEG; leg++) {
                if ((o->asymmetric ? leg : mdl_leg_pair[leg]) != kidx)
                    continue;
                double dx = fabs(p->joint_xy[leg][0] - p->claw_xy[leg][0]);
                if (dx > 0)
                    s_in = fmin(s_in, fabs(p->joint_xy[leg][0]) / dx);
            }
            TRY(addp(d, "s_joint", key, "1", 0.0, 0, -joint_out, joint_in * s_in, &psj[kidx],
                     err));
        }
        if (o->leg_segments == 2) {
            double md = p->m_leg[pr] * (1 - proximal_share);
            double wk = 2 * M_PI * knee_hz, kk = md * wk * wk;
            TRY(addp(d, "m_dist", key, "kg", md, 1, R.leg[0] / 10, R.leg[1], &pmd[kidx], err));
            TRY(addp(d, "k_knee", key, "N/m", kk, 1, ck.k[0], ck.k[1], &pkk[kidx], err));
            TRY(addp(d, "c_knee", key, "N s/m", 2 * joint_zeta * sqrt(kk * md), 1, ck.c[0], ck.c[1],
                     &pck[kidx], err));
        }
    }
    int side[4] = {-1, -1, -1, -1}; /* side_k_joint, side_c_joint, side_k_ground, side_c_ground */
    if (o->side_factors) {
        static const char *const side_names[4] = {"side_k_joint", "side_c_joint",
                                                  "side_k_ground", "side_c_ground"};
        for (int k = 0; k < 4; k++)
            TRY(addp(d, side_names[k], "", "1", 1.0, 1, side_range[0], side_range[1], &side[k],
                     err));
    }
    int shape_joint[4] = {-1, -1, -1, -1}, shape_ground[4] = {-1, -1, -1, -1};
    if (o->law == MDL_LAW_LOGFREQ) {
        TRY(add_shapes(d, "joint", &R, shape_joint, err));
        TRY(add_shapes(d, "ground", &R, shape_ground, err));
    }
    for (int leg = 0; leg < MDL_NLEG; leg++) {
        int kidx = o->asymmetric ? leg : mdl_leg_pair[leg];
        const char *ln = mdl_leg_names[leg];
        const double *jx = p->joint_xy[leg], *cx = p->claw_xy[leg];
        mdl_mass ms;
        memset(&ms, 0, sizeof ms);
        snprintf(ms.name, sizeof ms.name, "leg_%s", ln);
        snprintf(ms.leg, sizeof ms.leg, "%s", ln);
        ms.pt_lo = o->leg_segments == 2 ? 3 : 1;
        ms.pt_hi = 5;
        ms.x_m = (jx[0] + cx[0]) / 2;
        ms.y_m = (jx[1] + cx[1]) / 2;
        ms.p_m = pm[kidx];
        int prox, claw_mass;
        TRY(mdl_desc_add_mass(d, &ms, &prox, err));
        claw_mass = prox;
        char cname[MDL_NAME_MAX];
        if (o->leg_segments == 2) {
            snprintf(ms.name, sizeof ms.name, "leg_%s_dist", ln);
            ms.pt_lo = 1;
            ms.pt_hi = 2;
            ms.x_m = (jx[0] + 3 * cx[0]) / 4;
            ms.y_m = (jx[1] + 3 * cx[1]) / 4;
            ms.p_m = pmd[kidx];
            TRY(mdl_desc_add_mass(d, &ms, &claw_mass, err));
            snprintf(cname, sizeof cname, "knee_%s", ln);
            mdl_anchor a = {MDL_AT_MASS, prox, 0, 0}, b = {MDL_AT_MASS, claw_mass, 0, 0};
            mdl_connector c = connector(cname, ln, MDL_CONN_VERTICAL, a, b, pkk[kidx],
                                        pck[kidx]);
            TRY(mdl_desc_add_connector(d, &c, NULL, err));
        }
        snprintf(cname, sizeof cname, "joint_%s", ln);
        mdl_anchor am = {MDL_AT_MASS, prox, 0, 0};
        mdl_anchor ab = {MDL_AT_BODY, leg_body, jx[0], jx[1]};
        mdl_connector c = connector(cname, ln, MDL_CONN_VERTICAL, am, ab, pk[kidx], pc[kidx]);
        apply_law(&c, &lj[kidx]);
        apply_shapes(&c, shape_joint, &R);
        int cj, cg;
        TRY(mdl_desc_add_connector(d, &c, &cj, err));
        snprintf(cname, sizeof cname, "ground_%s", ln);
        mdl_anchor ac = {MDL_AT_MASS, claw_mass, 0, 0};
        mdl_anchor ag = {MDL_AT_GROUND, 0, cx[0], cx[1]};
        c = connector(cname, ln, MDL_CONN_VERTICAL, ac, ag, pkg[kidx], pcg[kidx]);
        apply_law(&c, &lg[kidx]);
        apply_shapes(&c, shape_ground, &R);
        TRY(mdl_desc_add_connector(d, &c, &cg, err));
        if (o->side_factors && ln[0] == 'r') {
            mdl_scale sj = {cj, side[0], side[1]}, sg = {cg, side[2], side[3]};
            TRY(mdl_desc_add_scale(d, &sj, err));
            TRY(mdl_desc_add_scale(d, &sg, err));
        }
        if (o->geometry) {
            /* the joint moves along the leg's line, away from the claw */
            mdl_geom ge = {MDL_GEOM_ANCHOR, psj[kidx], cj, jx[0] - cx[0], jx[1] - cx[1], -1, -1};
            TRY(mdl_desc_add_geom(d, &ge, err));
            mdl_geom gl = {MDL_GEOM_LEVER, plv, cj, 0, 0, -1, cg};
            TRY(mdl_desc_add_geom(d, &gl, err));
            mdl_geom gc = {MDL_GEOM_COUPLE, pkc, prox, 0, 0, cj, -1};
            TRY(mdl_desc_add_geom(d, &gc, err));
            mdl_geom gp = {MDL_GEOM_PIVOT, ppv, prox, 0, 0, cj, cg};
            TRY(mdl_desc_add_geom(d, &gp, err));
            if (claw_mass != prox) {
                gp.target = claw_mass;
                TRY(mdl_desc_add_geom(d, &gp, err));
            }
        }
    }
    if (o->base_gradient) {
        int gx, gy;
        TRY(addp(d, "g_x", "", "1/m", 0.0, 0, -R.g_max, R.g_max, &gx, err));
        TRY(addp(d, "g_y", "", "1/m", 0.0, 0, -R.g_max, R.g_max, &gy, err));
        TRY(mdl_desc_set_base_gradient(d, gx, gy, err));
    }
    if (o->base_gradient == 2) {
        /* beyond 1 / r^2 a curvature alone would stop the plate under the
         * farthest claw */
        double c = R.g_max * R.g_max;
        int gxx, gxy, gyy;
        TRY(addp(d, "g_xx", "", "1/m^2", 0.0, 0, -c, c, &gxx, err));
        TRY(addp(d, "g_xy", "", "1/m^2", 0.0, 0, -c, c, &gxy, err));
        TRY(addp(d, "g_yy", "", "1/m^2", 0.0, 0, -c, c, &gyy, err));
        TRY(mdl_desc_set_base_curvature(d, gxx, gxy, gyy, err));
    }
    return d;
fail:
    mdl_desc_free(d);
    return NULL;
}

ema_status mdl_spider_create(const mdl_spider_params *p, const mdl_spider_options *o,
                             mdl_model **out, ema_error *err)
{
    *out = NULL;
    mdl_desc *d = mdl_spider_desc(p, o, err);
    if (!d)
        return err && err->code ? err->code : EMA_ENOMEM;
    ema_status st = mdl_create(d, out, err);
    mdl_desc_free(d);
    return st;
}
