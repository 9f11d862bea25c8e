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

/* The dissipative part of k_dyn before its factor: j w c + c_frac (j w)^alpha. */
static double complex dissipative(const mdl_param *p, const mdl_connector *c, double w)
{
    double complex z = c->p_c >= 0 ? I * w * p[c->p_c].value : 0.0;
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
    double k = p[c->p_k].value;
    double complex z = k;
    if (c->p_eta >= 0)
        z += I * k * p[c->p_eta].value;
    return sk * z + sc * dissipative(p, c, w);
}

double complex mdl_conn_kdyn_dw(const mdl_model *m, const mdl_connector *c, double w)
{
    const mdl_param *p = m->d.param;
    int pk, pc;
    double sk, sc;
    conn_factors(m, c, &pk, &pc, &sk, &sc);
    double complex d = c->p_c >= 0 ? I * p[c->p_c].value : 0.0;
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
    double eta = c->p_eta >= 0 ? p[c->p_eta].value : 0.0, k = p[c->p_k].value;
    dk[MDL_LAW_K] = sk * (1.0 + I * eta);
    dk[MDL_LAW_C] = sc * I * w;
    dk[MDL_LAW_ETA] = sk * I * k;
    *dkw = mdl_conn_kdyn_dw(m, c, w);
    dk[MDL_LAW_CF] = dk[MDL_LAW_ALPHA] = 0;
    if (c->p_cfrac >= 0) {
        double a = p[c->p_alpha].value, cf = p[c->p_cfrac].value;
        double complex jwa = jw_pow(w, a);
        dk[MDL_LAW_CF] = sc * jwa;
        dk[MDL_LAW_ALPHA] = sc * cf * jwa * (log(w) + I * (two_pi / 4));
    }
    dk[MDL_LAW_SK] = k * (1.0 + I * eta);
    dk[MDL_LAW_SC] = dissipative(p, c, w);
}
