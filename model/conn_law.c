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

/* A log-frequency shape S = exp(s1 u + s2 u^2) of connector c at w: the
 * spring's (damper 0) or the damper's (1), 1 without.  *u receives u and
 * *du its rate du/dw. */
static double shape(const mdl_param *p, const mdl_connector *c, int damper, double w, double *u,
                    double *du)
{
    int ps = damper ? c->p_damper_slope : c->p_spring_slope;
    int pq = damper ? c->p_damper_curve : c->p_spring_curve;
    *u = *du = 0;
    if (ps < 0)
        return 1.0;
    double lo = c->shape_band_hz[0], hi = c->shape_band_hz[1];
    double half = 0.5 * log(hi / lo), t = tanh(log(w / (two_pi * sqrt(lo * hi))) / half);
    *u = half * t;
    *du = (1 - t * t) / w;
    return exp(p[ps].value * *u + p[pq].value * *u * *u);
}

/* The slope and curvature parameters of a shape, for its rate by w. */
static double shape_rate(const mdl_param *p, const mdl_connector *c, int damper, double u)
{
    int ps = damper ? c->p_damper_slope : c->p_spring_slope;
    int pq = damper ? c->p_damper_curve : c->p_spring_curve;
    return ps < 0 ? 0.0 : p[ps].value + 2 * p[pq].value * u;
}

/* The elastic part of k_dyn before its factor and shape: k (1 + j eta). */
static double complex elastic(const mdl_param *p, const mdl_connector *c)
{
    double k = p[c->p_k].value;
    return c->p_eta >= 0 ? k * (1.0 + I * p[c->p_eta].value) : k;
}

/* The dissipative part of k_dyn before its factor: j w c S_c + c_frac (j w)^alpha. */
static double complex dissipative(const mdl_param *p, const mdl_connector *c, double w)
{
    double u, du;
    double complex z = c->p_c >= 0 ? I * w * p[c->p_c].value * shape(p, c, 1, w, &u, &du) : 0.0;
    if (c->p_cfrac >= 0)
        z += p[c->p_cfrac].value * jw_pow(w, p[c->p_alpha].value);
    return z;
}

double complex mdl_conn_kdyn(const mdl_model *m, const mdl_connector *c, double w)
{
    const mdl_param *p = m->d.param;
    int pk, pc;
    double sk, sc, u, du;
    conn_factors(m, c, &pk, &pc, &sk, &sc);
    return sk * elastic(p, c) * shape(p, c, 0, w, &u, &du) + sc * dissipative(p, c, w);
}

double complex mdl_conn_kdyn_dw(const mdl_model *m, const mdl_connector *c, double w)
{
    const mdl_param *p = m->d.param;
    int pk, pc;
    double sk, sc, uk, duk, uc, duc;
    conn_factors(m, c, &pk, &pc, &sk, &sc);
    double Sk = shape(p, c, 0, w, &uk, &duk), Sc = shape(p, c, 1, w, &uc, &duc);
    double complex d = c->p_c >= 0
                           ? I * p[c->p_c].value * Sc * (1 + w * shape_rate(p, c, 1, uc) * duc)
                           : 0.0;
    if (c->p_cfrac >= 0) {
        double a = p[c->p_alpha].value;
        d += p[c->p_cfrac].value * a * jw_pow(w, a) / w;
    }
    return sc * d + sk * elastic(p, c) * Sk * shape_rate(p, c, 0, uk) * duk;
}

void mdl_law_partials(const mdl_model *m, const mdl_connector *c, double w,
                      int pidx[MDL_LAW_NROLE], double complex dk[MDL_LAW_NROLE],
                      double complex *dkw)
{
    const mdl_param *p = m->d.param;
    double sk, sc, uk, duk, uc, duc;
    conn_factors(m, c, &pidx[MDL_LAW_SK], &pidx[MDL_LAW_SC], &sk, &sc);
    pidx[MDL_LAW_K] = c->p_k;
    pidx[MDL_LAW_C] = c->p_c;
    pidx[MDL_LAW_ETA] = c->p_eta;
    pidx[MDL_LAW_CF] = c->p_cfrac;
    pidx[MDL_LAW_ALPHA] = c->p_cfrac >= 0 ? c->p_alpha : -1;
    pidx[MDL_LAW_SPRING_SLOPE] = c->p_spring_slope;
    pidx[MDL_LAW_SPRING_CURVE] = c->p_spring_slope >= 0 ? c->p_spring_curve : -1;
    pidx[MDL_LAW_DAMPER_SLOPE] = c->p_c >= 0 ? c->p_damper_slope : -1;
    pidx[MDL_LAW_DAMPER_CURVE] = c->p_c >= 0 && c->p_damper_slope >= 0 ? c->p_damper_curve : -1;
    double Sk = shape(p, c, 0, w, &uk, &duk), Sc = shape(p, c, 1, w, &uc, &duc);
    double eta = c->p_eta >= 0 ? p[c->p_eta].value : 0.0, k = p[c->p_k].value;
    double complex spring = sk * elastic(p, c) * Sk;
    double complex damper = c->p_c >= 0 ? sc * I * w * p[c->p_c].value * Sc : 0.0;
    dk[MDL_LAW_K] = sk * (1.0 + I * eta) * Sk;
    dk[MDL_LAW_C] = sc * I * w * Sc;
    dk[MDL_LAW_ETA] = sk * I * k * Sk;
    dk[MDL_LAW_SPRING_SLOPE] = spring * uk;
    dk[MDL_LAW_SPRING_CURVE] = spring * uk * uk;
    dk[MDL_LAW_DAMPER_SLOPE] = damper * uc;
    dk[MDL_LAW_DAMPER_CURVE] = damper * uc * uc;
    *dkw = mdl_conn_kdyn_dw(m, c, w);
    dk[MDL_LAW_CF] = dk[MDL_LAW_ALPHA] = 0;
    if (c->p_cfrac >= 0) {
        double a = p[c->p_alpha].value, cf = p[c->p_cfrac].value;
        double complex jwa = jw_pow(w, a);
        dk[MDL_LAW_CF] = sc * jwa;
        dk[MDL_LAW_ALPHA] = sc * cf * jwa * (log(w) + I * (two_pi / 4));
    }
    dk[MDL_LAW_SK] = elastic(p, c) * Sk;
    dk[MDL_LAW_SC] = dissipative(p, c, w);
}
