/* conn_law.c - a connector's dynamic stiffness k_dyn(w) and its partial
 * derivatives: the law of docs/model.md "Parts", with the connector's
 * factors (mdl_scale) on its spring and damper terms. */
#include <math.h>

#include "model_impl.h"

static const double two_pi = 6.283185307179586;

/* (j w)^a for w > 0 */
static double complex jw_pow(double w, double a)
{
    return pow(w, a) * cexp(I * a * (two_pi / 4));
}

/* Connector c's factors (mdl_scale) and their parameters (-1 without):
 * the callers pass connectors of m's own description. */
static void conn_factors(const mdl_model *m, const mdl_connector *c, int *pk, int *pc, double *sk,
                         double *sc)
{
    size_t ic = (size_t)(c - m->d.conn);
    *pk = m->conn_sk[ic], *pc = m->conn_sc[ic];
    *sk = *pk >= 0 ? m->d.param[*pk].value : 1.0;
    *sc = *pc >= 0 ? m->d.param[*pc].value : 1.0;
}

/* The damper's log-frequency shape D = exp(z), z = (s1 + j p1) u + (s2 +
 * j p2) u^2, u = U tanh(ln(w / w_m) / U), at w (1 without): s scale the
 * damper, p turn its force's phase.  *u receives u and *dz dz/dw (0
 * without). */
static double complex shape(const mdl_param *p, const mdl_connector *c, double w, double *u,
                            double complex *dz)
{
    *u = 0, *dz = 0;
    if (c->p_damper_slope < 0)
        return 1.0;
    double lo = c->shape_band_hz[0], hi = c->shape_band_hz[1];
    double half = 0.5 * log(hi / lo), t = tanh(log(w / (two_pi * sqrt(lo * hi))) / half);
    double du = (1 - t * t) / w;
    *u = half * t;
    double complex a1 = p[c->p_damper_slope].value + I * p[c->p_phase_slope].value;
    double complex a2 = p[c->p_damper_curve].value + I * p[c->p_phase_curve].value;
    *dz = (a1 + 2 * a2 * *u) * du;
    return cexp(a1 * *u + a2 * *u * *u);
}

/* The elastic part of k_dyn before its factor: k (1 + j eta). */
static double complex elastic(const mdl_param *p, const mdl_connector *c)
{
    double k = p[c->p_k].value;
    return c->p_eta >= 0 ? k * (1.0 + I * p[c->p_eta].value) : k;
}

/* The dissipative part of k_dyn before its factor: j w c D + c_frac (j w)^alpha. */
static double complex dissipative(const mdl_param *p, const mdl_connector *c, double w)
{
    double u;
    double complex dz;
    double complex z = c->p_c >= 0 ? I * w * p[c->p_c].value : 0.0;
    if (c->p_c >= 0 && c->p_damper_slope >= 0)
        z *= shape(p, c, w, &u, &dz);
    if (c->p_cfrac >= 0)
        z += p[c->p_cfrac].value * jw_pow(w, p[c->p_alpha].value);
    return z;
}

double complex mdl_conn_kdyn(const mdl_model *m, const mdl_connector *c, double w)
{
    const mdl_param *p = m->d.param;
    int pk, pc;
    double sk, sc;
    conn_factors(m, c, &pk, &pc, &sk, &sc);
    return sk * elastic(p, c) + sc * dissipative(p, c, w);
}

double complex mdl_conn_kdyn_dw(const mdl_model *m, const mdl_connector *c, double w)
{
    const mdl_param *p = m->d.param;
    int pk, pc;
    double sk, sc;
    conn_factors(m, c, &pk, &pc, &sk, &sc);
    double complex d = c->p_c >= 0 ? I * p[c->p_c].value : 0.0;
    if (c->p_c >= 0 && c->p_damper_slope >= 0) {
        double u;
        double complex dz, D = shape(p, c, w, &u, &dz);
        d *= D * (1 + w * dz);
    }
    if (c->p_cfrac >= 0) {
        double a = p[c->p_alpha].value;
        d += p[c->p_cfrac].value * a * jw_pow(w, a) / w;
    }
    return sc * d;
}

void mdl_law_partials(const mdl_model *m, const mdl_connector *c, double w,
                      int pidx[MDL_LAW_NROLE], double complex dk[MDL_LAW_NROLE],
                      double complex *dkw)
{
    const mdl_param *p = m->d.param;
    double sk, sc;
    conn_factors(m, c, &pidx[MDL_LAW_SK], &pidx[MDL_LAW_SC], &sk, &sc);
    pidx[MDL_LAW_K] = c->p_k;
    pidx[MDL_LAW_C] = c->p_c;
    pidx[MDL_LAW_ETA] = c->p_eta;
    pidx[MDL_LAW_CF] = c->p_cfrac;
    pidx[MDL_LAW_ALPHA] = c->p_cfrac >= 0 ? c->p_alpha : -1;
    int shaped = c->p_c >= 0 && c->p_damper_slope >= 0;
    pidx[MDL_LAW_DAMPER_SLOPE] = shaped ? c->p_damper_slope : -1;
    pidx[MDL_LAW_DAMPER_CURVE] = shaped ? c->p_damper_curve : -1;
    pidx[MDL_LAW_PHASE_SLOPE] = shaped ? c->p_phase_slope : -1;
    pidx[MDL_LAW_PHASE_CURVE] = shaped ? c->p_phase_curve : -1;
    double eta = c->p_eta >= 0 ? p[c->p_eta].value : 0.0, k = p[c->p_k].value;
    dk[MDL_LAW_K] = sk * (1.0 + I * eta);
    dk[MDL_LAW_C] = sc * I * w;
    double complex damper = 0, dz;
    double u = 0;
    if (shaped) {
        dk[MDL_LAW_C] *= shape(p, c, w, &u, &dz);
        damper = dk[MDL_LAW_C] * p[c->p_c].value;
    }
    dk[MDL_LAW_ETA] = sk * I * k;
    dk[MDL_LAW_DAMPER_SLOPE] = damper * u;
    dk[MDL_LAW_DAMPER_CURVE] = damper * u * u;
    dk[MDL_LAW_PHASE_SLOPE] = damper * I * u;
    dk[MDL_LAW_PHASE_CURVE] = damper * I * u * u;
    *dkw = mdl_conn_kdyn_dw(m, c, w);
    dk[MDL_LAW_CF] = dk[MDL_LAW_ALPHA] = 0;
    if (c->p_cfrac >= 0) {
        double a = p[c->p_alpha].value, cf = p[c->p_cfrac].value;
        double complex jwa = jw_pow(w, a);
        dk[MDL_LAW_CF] = sc * jwa;
        dk[MDL_LAW_ALPHA] = sc * cf * jwa * (log(w) + I * (two_pi / 4));
    }
    dk[MDL_LAW_SK] = elastic(p, c);
    dk[MDL_LAW_SC] = dissipative(p, c, w);
}
