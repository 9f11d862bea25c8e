/* cues.c - the legs' sensed signals of a substrate wave and the Cramer-Rao
 * bound on the source's azimuth (cues.h, docs/cues.md).
 *
 * Design.  The sensed signal of leg i is the relative motion of its joint
 * connector, d_i^T q with the connector's lever arms d_i (leg end +1, body
 * end -1), so every extension that keeps the spider builder's joint_<leg>
 * connectors (a split body, two-segment legs, the nuisance geometry) is
 * sensed the same way.  By linearity s(w, a) = G(w) u(w, a): G is solved
 * once per line from eight single-claw inputs (mdl_transmissibility), and
 * the azimuth enters only through the plate motion u under the claws and
 * its exact derivative
 *   du_j / da = -(beta + w/(2QV) + j w/V) u_j dr_j/da,
 *   dr_j/da = (S - c_j) . dS/da / r_j,  S = R (sin a, cos a).
 * The Fisher information of one line with an unknown complex source
 * amplitude A (mean A s(a), noise variance N^2 per complex sample) is
 * (2/N^2) |A|^2 ds^H P ds with P the projector off s; |A| = 1 here because
 * u is referred to the wave's motion at the body's centre.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cues.h"
#include "model_impl.h"

static const double two_pi = 6.283185307179586;

struct mdl_cues {
    mdl_cues_params p;
    int nf;
    double *f;               /* [nf] Hz */
    double complex *g;       /* [nf][8][8]: sensed at leg i per unit motion of claw j, [f][i][j] */
    double complex *ws;      /* [2][8][nf]: s and ds of mdl_cues_fisher */
    double claw[MDL_NLEG][2]; /* m */
};

void mdl_cues_default_params(mdl_cues_params *p)
{
    p->speed_m_s = 80.0;
    p->distance_m = 0.2;
    p->attenuation_per_m = 6.977;
    p->q = 0.0;
    p->band_hz[0] = 20.0;
    p->band_hz[1] = 200.0;
    p->df_hz = 1.0;
    p->noise = 1.0;
}

int mdl_cues_line_count(const mdl_cues_params *p)
{
    return (int)floor((p->band_hz[1] - p->band_hz[0]) / p->df_hz + 1e-9) + 1;
}

ema_status mdl_cues_check_params(const mdl_cues_params *p, ema_error *err)
{
    const char *bad = !(p->speed_m_s > 0 && isfinite(p->speed_m_s))   ? "speed"
                      : !(p->distance_m > 0 && isfinite(p->distance_m)) ? "distance"
                      : !(p->attenuation_per_m >= 0 && isfinite(p->attenuation_per_m))
                          ? "attenuation"
                      : !(p->q >= 0 && isfinite(p->q))                 ? "quality factor"
                      : !(p->noise > 0 && isfinite(p->noise))          ? "noise"
                      : !(p->df_hz > 0 && isfinite(p->df_hz))          ? "line spacing"
                      : !(p->band_hz[0] > 0 && p->band_hz[1] > p->band_hz[0] &&
                          isfinite(p->band_hz[1]))
                          ? "band"
                          : NULL;
    if (bad)
        return ema_error_set(err, EMA_EARG, NULL, 0, "cues: the %s is out of range", bad);
    if ((p->band_hz[1] - p->band_hz[0]) / p->df_hz >= MDL_CUES_MAX_LINES)
        return ema_error_set(err, EMA_EARG, NULL, 0, "cues: more than %d lines in the band",
                             MDL_CUES_MAX_LINES);
    return EMA_OK;
}

static ema_status alloc_cues(const mdl_cues_params *p, mdl_cues **out, ema_error *err)
{
    *out = NULL;
    ema_status st = mdl_cues_check_params(p, err);
    if (st)
        return st;
    mdl_cues *c = calloc(1, sizeof *c);
    int nf = mdl_cues_line_count(p);
    if (c) {
        c->f = malloc((size_t)nf * sizeof *c->f);
        c->g = calloc((size_t)nf * MDL_NLEG * MDL_NLEG, sizeof *c->g);
        c->ws = malloc(2 * (size_t)MDL_NLEG * nf * sizeof *c->ws);
    }
    if (!c || !c->f || !c->g || !c->ws) {
        mdl_cues_free(c);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    }
    c->p = *p;
    c->nf = nf;
    for (int k = 0; k < nf; k++)
        c->f[k] = p->band_hz[0] + k * p->df_hz;
    *out = c;
    return EMA_OK;
}

ema_status mdl_cues_create_propagation(const double claw_xy[MDL_NLEG][2],
                                       const mdl_cues_params *p, mdl_cues **out, ema_error *err)
{
    mdl_cues *c;
    ema_status st = alloc_cues(p, &c, err);
    if (st)
        return st;
    memcpy(c->claw, claw_xy, sizeof c->claw);
    for (int k = 0; k < c->nf; k++)
        for (int i = 0; i < MDL_NLEG; i++)
            c->g[((size_t)k * MDL_NLEG + i) * MDL_NLEG + i] = 1.0;
    *out = c;
    return EMA_OK;
}

/* The connector named prefix_<leg> of m, -1 if absent. */
static int leg_connector(const mdl_model *m, const char *prefix, int leg)
{
    char nm[MDL_NAME_MAX];
    snprintf(nm, sizeof nm, "%s_%s", prefix, mdl_leg_names[leg]);
    return mdl_connector_find(m, nm);
}

/* G of every line into c from x (a copy of the caller's model, changed). */
static ema_status solve_g(mdl_cues *c, mdl_model *x, const int joint[MDL_NLEG],
                          const int ground[MDL_NLEG], ema_error *err)
{
    int n = mdl_ndof(x);
    double complex *t = malloc((size_t)n * c->nf * sizeof *t);
    if (!t)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    ema_status st = EMA_OK;
    for (int j = 0; j < MDL_NLEG && !st; j++) {
        mdl_input in;
        mdl_input_default(&in);
        in.kind = MDL_IN_SINGLE;
        in.ground = ground[j];
        st = mdl_transmissibility(x, &in, c->nf, c->f, t, NULL, err);
        for (int i = 0; i < MDL_NLEG && !st; i++) {
            int ic = joint[i];
            for (int k = 0; k < c->nf; k++) {
                double complex v = 0;
                for (int a = 0; a < x->snnz[ic]; a++)
                    v += x->sval[ic][a] * t[(size_t)x->sidx[ic][a] * c->nf + k];
                c->g[((size_t)k * MDL_NLEG + i) * MDL_NLEG + j] = v;
            }
        }
    }
    free(t);
    return st;
}

ema_status mdl_cues_create(const mdl_model *m, const mdl_cues_params *p, mdl_cues **out,
                           ema_error *err)
{
    *out = NULL;
    int joint[MDL_NLEG], ground[MDL_NLEG];
    for (int i = 0; i < MDL_NLEG; i++) {
        joint[i] = leg_connector(m, "joint", i);
        int gc = leg_connector(m, "ground", i);
        ground[i] = mdl_ground_find(m, mdl_leg_names[i]);
        if (joint[i] < 0 || gc < 0 || ground[i] < 0 || m->d.conn[joint[i]].kind != MDL_CONN_VERTICAL)
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "cues: the model has no joint_%s or ground_%s connector",
                                 mdl_leg_names[i], mdl_leg_names[i]);
    }
    mdl_cues *c;
    ema_status st = alloc_cues(p, &c, err);
    if (st)
        return st;
    for (int i = 0; i < MDL_NLEG; i++) {
        const mdl_connector *gc = &m->d.conn[leg_connector(m, "ground", i)];
        const mdl_anchor *a = gc->a.kind == MDL_AT_GROUND ? &gc->a : &gc->b;
        c->claw[i][0] = a->x_m;
        c->claw[i][1] = a->y_m;
    }
    mdl_model *x = NULL;
    st = mdl_copy(m, &x, err);
    for (int i = 0; i < mdl_nparam(m) && !st; i++)
        if (mdl_param_info(m, i)->role.part == MDL_ROLE_BASE)
            st = mdl_param_set(x, i, 0.0, err);
    if (!st)
        st = solve_g(c, x, joint, ground, err);
    mdl_free(x);
    if (st) {
        mdl_cues_free(c);
        return st;
    }
    *out = c;
    return EMA_OK;
}

void mdl_cues_free(mdl_cues *c)
{
    if (!c)
        return;
    free(c->f);
    free(c->g);
    free(c->ws);
    free(c);
}

int mdl_cues_nfreq(const mdl_cues *c)
{
    return c->nf;
}

const double *mdl_cues_freq(const mdl_cues *c)
{
    return c->f;
}

const double (*mdl_cues_claws(const mdl_cues *c))[2]
{
    return (const double (*)[2])c->claw;
}

void mdl_cues_signal(const mdl_cues *c, double az_rad, double complex *s, double complex *ds)
{
    const mdl_cues_params *p = &c->p;
    double R = p->distance_m, sx = R * sin(az_rad), sy = R * cos(az_rad);
    double dsx = R * cos(az_rad), dsy = -R * sin(az_rad);
    double r[MDL_NLEG], dr[MDL_NLEG];
    for (int j = 0; j < MDL_NLEG; j++) {
        double ex = sx - c->claw[j][0], ey = sy - c->claw[j][1];
        r[j] = hypot(ex, ey);
        dr[j] = (ex * dsx + ey * dsy) / r[j];
    }
    for (int k = 0; k < c->nf; k++) {
        double w = two_pi * c->f[k];
        double complex gam = p->attenuation_per_m + (p->q > 0 ? w / (2 * p->q * p->speed_m_s) : 0) +
                             I * w / p->speed_m_s;
        double complex u[MDL_NLEG], du[MDL_NLEG];
        for (int j = 0; j < MDL_NLEG; j++) {
            u[j] = cexp(-gam * (r[j] - R));
            du[j] = -gam * dr[j] * u[j];
        }
        const double complex *g = c->g + (size_t)k * MDL_NLEG * MDL_NLEG;
        for (int i = 0; i < MDL_NLEG; i++) {
            double complex v = 0, dv = 0;
            for (int j = 0; j < MDL_NLEG; j++) {
                v += g[i * MDL_NLEG + j] * u[j];
                dv += g[i * MDL_NLEG + j] * du[j];
            }
            s[(size_t)i * c->nf + k] = v;
            if (ds)
                ds[(size_t)i * c->nf + k] = dv;
        }
    }
}

double mdl_cues_fisher(mdl_cues *c, double az_rad, double *j_line)
{
    double complex *s = c->ws;
    double complex *ds = s + (size_t)MDL_NLEG * c->nf;
    mdl_cues_signal(c, az_rad, s, ds);
    double total = 0, scale = 2.0 / (c->p.noise * c->p.noise);
    for (int k = 0; k < c->nf; k++) {
        double ss = 0, dd = 0;
        double complex sd = 0;
        for (int i = 0; i < MDL_NLEG; i++) {
            double complex a = s[(size_t)i * c->nf + k], b = ds[(size_t)i * c->nf + k];
            ss += creal(a * conj(a));
            dd += creal(b * conj(b));
            sd += conj(a) * b;
        }
        double jk = ss > 0 ? scale * fmax(dd - creal(sd * conj(sd)) / ss, 0.0) : 0.0;
        if (j_line)
            j_line[k] = jk;
        total += jk;
    }
    return total;
}

double mdl_cues_bound_deg(double j, double cap_deg)
{
    double cap = cap_deg * two_pi / 360.0;
    if (!(j > 1.0 / (cap * cap)))
        return cap_deg;
    return 360.0 / two_pi / sqrt(j);
}
