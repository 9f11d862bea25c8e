/* fit_bounds.c - a calibration that ends on a bound: which parameters sit
 * on one, whether the data push against it (one Gauss-Newton step through
 * the bound against the 95 % chi^2 level), the search again from starts
 * spread around it, and the report of it in fit.json and diagnosis.json
 * (docs/diagnosis.md, "Bounds from physics"). */
#include "fit_calib_impl.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* A parameter closer to a bound than this fraction of its box (in ln p for
 * a log-scale one) has ended on it: the tanh mapping approaches a bound
 * only asymptotically, so an optimum beyond the box stops just inside. */
static const double BOUND_EDGE = 1e-3;

/* chi^2 with one degree of freedom at 95 %: releasing a bound is worth it
 * when it would lower the cost by more than this many residual variances */
static const double BOUND_CHI2 = 3.84;

/* Mark the free parameters at c->p that sit on a bound (side: -1 lower,
 * +1 upper, 0 inside; neutral: 1 where bound_ok allows it, may be NULL;
 * drop: the cost the one Gauss-Newton step below would shed, 0 inside or
 * pushed inward, may be NULL).
 * Returns how many of the others are MATERIAL: with J [nres][nfree] and r
 * [nres] at c->p, the cost would fall by more than BOUND_CHI2 residual
 * variances s^2 = |r|^2 / (n - p) if that one parameter were let through
 * its bound (one Gauss-Newton step, (J_j . r)^2 / |J_j|^2, with the
 * gradient pointing out of the box).  A bound the data do not push against
 * (a weakly identified roll inertia, fit_calib_say) is no failure.  Without J every
 * bound reached counts. */
int fit_calib_mark_bounds(const fit_calib *c, const double *J, const double *r, signed char *side,
                       unsigned char *neutral, unsigned char *material, double *drop)
{
    int bad = 0, n = c->nres, np = c->nfree;
    double rr = 0;
    if (J)
        for (int i = 0; i < n; i++)
            rr += r[i] * r[i];
    double s2 = n > np ? rr / (n - np) : rr;
    for (int k = 0; k < np; k++) {
        double v = c->p[k], lo = c->lo[k], hi = c->hi[k];
        double t = c->islog[k] ? (log(v) - log(lo)) / (log(hi) - log(lo)) : (v - lo) / (hi - lo);
        side[k] = t < BOUND_EDGE ? -1 : t > 1 - BOUND_EDGE ? 1 : 0;
        const mdl_param *pi = mdl_param_info(c->m, c->free_index[k]);
        int ok = side[k] && c->cp.bound_ok && c->cp.bound_ok(pi, side[k] > 0);
        if (neutral)
            neutral[k] = (unsigned char)ok;
        if (material)
            material[k] = 0;
        if (drop)
            drop[k] = 0;
        if (!side[k] || ok)
            continue;
        if (J) {
            double g = 0, jj = 0;
            for (int i = 0; i < n; i++)
                g += J[(size_t)i * np + k] * r[i], jj += J[(size_t)i * np + k] * J[(size_t)i * np + k];
            /* d cost / d p_k = 2 g: outward means g > 0 on the lower bound */
            int outward = side[k] < 0 ? g > 0 : g < 0;
            if (drop && outward && jj > 0)
                drop[k] = g * g / jj;
            if (!(outward && jj > 0 && g * g / jj > BOUND_CHI2 * s2))
                continue;
        }
        if (material)
            material[k] = 1;
        bad++;
    }
    return bad;
}

int fit_physical_bound_ok(const mdl_param *pi, int upper)
{
    return !upper && (pi->role.quantity == MDL_Q_DAMPING || pi->role.quantity == MDL_Q_COUPLING);
}

/* J [nres][nfree] and r [nres] at c->p; the model is left at c->p. */
ema_status fit_calib_jacobian_at_optimum(fit_calib *c, double *J, double *r, ema_error *err)
{
    ema_status st;
    if (c->cp.exact_jacobian) {
        st = fit_calib_lsq_jacobian(c->p, NULL, r, J, c, err);
        if (st == EMA_OK)
            fit_calib_log_columns(c->nres, c->nfree, c->islog, c->p, J);
    } else {
        st = fit_lsq_jacobian_log(c->nfree, c->nres, fit_calib_lsq_residual, c, c->p, c->islog, J, r,
                                  err);
    }
    /* back to the optimum itself: the Jacobian left the model at a perturbed point */
    for (int j = 0; j < c->nfree; j++)
        c->values[c->free_index[j]] = c->p[j];
    ema_status st2 = mdl_params_set(c->m, c->values, st == EMA_OK ? err : NULL);
    return st != EMA_OK ? st : st2;
}

/* The fit ended on a bound: search again from starts spread a decade
 * around it (other basins), keep the result if it costs less or costs
 * the same off the bounds. */
ema_status fit_calib_retry_off_bounds(fit_calib *c, ema_error *err)
{
    fit_lsq_params rp = c->cp.lsq;
    rp.n_starts = c->cp.bound_retry_starts;
    rp.n_polish = rp.n_starts > 2 ? 2 : 0;
    rp.start_spread = 10;
    fit_lsq *w = NULL;
    ema_status st = fit_lsq_create(c->nfree, c->nres, &rp, &w, err);
    if (st != EMA_OK)
        return st;
    if (c->cp.exact_jacobian)
        fit_lsq_set_jacobian(w, fit_calib_lsq_jacobian);
    fit_lsq_set_parallel(w, fit_calib_clone, fit_calib_unclone);
    double pnew[FIT_MAX_PARAMS], pold[FIT_MAX_PARAMS];
    memcpy(pold, c->p, (size_t)c->nfree * sizeof *pold);
    signed char side[FIT_MAX_PARAMS];
    int bad_old = fit_calib_mark_bounds(c, NULL, NULL, side, NULL, NULL, NULL);
    fit_lsq_result res;
    st = fit_lsq_run(w, fit_calib_lsq_residual, c, c->p, c->lo, c->hi, c->islog, pnew, &res, err);
    fit_lsq_free(w);
    if (st != EMA_OK)
        return st;
    c->res.n_evals += res.n_evals;
    c->res.n_jac += res.n_jac;
    memcpy(c->p, pnew, (size_t)c->nfree * sizeof *pnew);
    int bad_new = fit_calib_mark_bounds(c, NULL, NULL, side, NULL, NULL, NULL);
    double old_cost = c->res.lsq.cost;
    if (res.cost < old_cost * (1 - 1e-6) || (res.cost <= old_cost * (1 + 1e-3) && bad_new < bad_old)) {
        fit_calib_say(c, "bound retry: cost %.6g (was %.6g), %d parameters on a bound (were %d)", res.cost,
            old_cost, bad_new, bad_old);
        c->res.lsq = res;
    } else {
        fit_calib_say(c, "bound retry: no better optimum (cost %.6g against %.6g)", res.cost, old_cost);
        memcpy(c->p, pold, (size_t)c->nfree * sizeof *pold);
    }
    for (int j = 0; j < c->nfree; j++)
        c->values[c->free_index[j]] = c->p[j];
    return mdl_params_set(c->m, c->values, err);
}

void fit_bound_report_make(const fit_calib_result *r, const mdl_model *m, fit_bound_report *b)
{
    memset(b, 0, sizeof *b);
    b->failed = r->n_on_bound > 0;
    b->retried = r->bound_retried;
    for (int k = 0; k < r->nfree; k++) {
        if (!r->on_bound[k])
            continue;
        const mdl_param *pi = mdl_param_info(m, r->free_index[k]);
        fit_bound_entry *e = &b->p[b->n++];
        snprintf(e->name, sizeof e->name, "%s", pi->name);
        e->side = r->on_bound[k];
        e->value = pi->value, e->lo = pi->lo, e->hi = pi->hi;
        e->neutral = r->bound_neutral[k];
        e->material = r->bound_material[k];
    }
}
