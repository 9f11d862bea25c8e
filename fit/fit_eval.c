/* fit_eval.c - one evaluation of the calibration's model: the modes and
 * the FRF lines for the residuals, and with their exact derivatives the
 * Jacobian, whose FRF rows are filled line by line as the model solves
 * them.
 *
 * Design.  The lines and the modes are independent, and so are the lines
 * among themselves: the second half of the lines is solved on a copy of
 * the model and offered to the thread pool (ema_pool_offer), so that a
 * thread with no task of its own left (the other geometry family done, the
 * diagnosis's last candidates) takes it while this one solves the modes
 * and the first half; else this thread solves it too.  Each line's values
 * do not depend on which model copy or thread solves it, and each writes
 * only its own entries of Hm and rows of J, so the results are the same,
 * bit for bit, for any number of threads.
 */
#include "fit_calib_impl.h"

#include "ema_pool.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void fit_calib_halves(fit_calib *c)
{
    const fit_data *d = c->d;
    ema_error err;
    if (ema_threads() < 2 || d->nfreq < 2 || mdl_copy(c->m, &c->half, &err) != EMA_OK)
        return;
    c->half_from = d->nfreq / 2;
    c->Hpart = malloc((size_t)d->npoint * d->nfreq * sizeof *c->Hpart);
    if (!c->Hpart) {
        mdl_free(c->half);
        c->half = NULL;
    }
}

/* The FRF rows of a Jacobian, filled line by line as the model solves
 * them (mdl_transmissibility_lines): line k of the call is line k0 + k. */
typedef struct {
    fit_calib *c;
    int nw, k0;
    const double *scale;
    double *J;
    const int *row0; /* [npoint] J's row of each point's first line, -1 when its FRF is not used */
    int bad;         /* an entry was not finite */
} frf_rows;

static void frf_line(int k, const double complex *t, const double complex *dt, void *user);

/* Lines k0 .. k1 - 1 on model m: their responses into Hm, and with fr
 * (rows of J) their derivatives by which[nw] into J. */
static ema_status lines_on(fit_calib *c, mdl_model *m, int k0, int k1, int nw, const int *which,
                           frf_rows *fr, ema_error *err)
{
    const fit_data *d = c->d;
    int nk = k1 - k0;
    if (fr) {
        fr->k0 = k0;
        return mdl_transmissibility_lines(m, &c->input, nk, d->freq_hz + k0, nw, which, frf_line,
                                          fr, err);
    }
    double complex *t = c->Hpart ? c->Hpart + (size_t)k0 * d->npoint : c->Hm;
    ema_status st = mdl_transmissibility(m, &c->input, nk, d->freq_hz + k0, NULL, t, err);
    for (int o = 0; st == EMA_OK && c->Hpart && o < d->npoint; o++)
        memcpy(c->Hm + (size_t)o * d->nfreq + k0, t + (size_t)o * nk, (size_t)nk * sizeof *t);
    return st;
}

/* The second half of the lines, on the copy at the values of the model. */
typedef struct {
    fit_calib *c;
    double v[FIT_MAX_PARAMS];
    int nw;
    const int *which;
    frf_rows *fr;
    ema_status st;
    ema_error err;
} half_job;

static void half_lines(void *arg)
{
    half_job *h = arg;
    fit_calib *c = h->c;
    ema_error_clear(&h->err);
    h->st = mdl_params_set(c->half, h->v, &h->err);
    if (h->st == EMA_OK)
        h->st = lines_on(c, c->half, c->half_from, c->d->nfreq, h->nw, h->which, h->fr, &h->err);
}

/* The lines' part of an evaluation: modes(c) between offering the second
 * half to the pool and solving the first; errors in the serial order (the
 * modes', then the first failing line's). */
static ema_status with_lines(fit_calib *c, int nw, const int *which, frf_rows *fr,
                             ema_status (*modes)(fit_calib *, void *, ema_error *), void *mu,
                             ema_error *err)
{
    int nf = c->d->nfreq;
    if (!c->half || nf < 2) {
        ema_status st = modes(c, mu, err);
        return st != EMA_OK || nf < 1 ? st : lines_on(c, c->m, 0, nf, nw, which, fr, err);
    }
    half_job h = {.c = c, .nw = nw, .which = which};
    frf_rows fr2;
    if (fr) {
        fr2 = *fr;
        h.fr = &fr2;
    }
    mdl_params_get(c->m, h.v);
    ema_help help;
    ema_pool_offer(&help, half_lines, &h);
    ema_status st = modes(c, mu, err);
    if (st == EMA_OK)
        st = lines_on(c, c->m, 0, c->half_from, nw, which, fr, err);
    ema_pool_collect(&help);
    if (fr)
        fr->bad |= fr2.bad;
    if (st == EMA_OK && h.st != EMA_OK) {
        if (err)
            *err = h.err;
        st = h.st;
    }
    return st;
}

typedef struct {
    int *nm;
} modes_out;

static ema_status plain_modes(fit_calib *c, void *mu, ema_error *err)
{
    return mdl_modes(c->m, ((modes_out *)mu)->nm, c->modes, NULL, c->shape_pt, err);
}

ema_status fit_calib_evaluate(fit_calib *c, int *nm, ema_error *err)
{
    modes_out mo = {nm};
    return with_lines(c, 0, NULL, NULL, plain_modes, &mo, err);
}

static void frf_line(int kl, const double complex *t, const double complex *dt, void *user)
{
    frf_rows *fr = user;
    int k = fr->k0 + kl;
    fit_calib *c = fr->c;
    const fit_data *d = c->d;
    int nw = fr->nw;
    const double *scale = fr->scale;
    size_t nf = (size_t)d->nfreq;
    for (int o = 0; o < d->npoint; o++) {
        double complex hm = t[o];
        c->Hm[o * nf + k] = hm;
        if (fr->row0[o] < 0)
            continue;
        double *jre = fr->J + ((size_t)fr->row0[o] + 2 * (size_t)k) * nw, *jim = jre + nw;
        if (hm == 0 || c->ihx[o * nf + k] == 0) {
            /* the residual is held at 0 there */
            for (int j = 0; j < nw; j++)
                jre[j] = jim[j] = 0.0 * scale[j];
            continue;
        }
        /* d log(hm / hx) = dhm / hm */
        double complex whl = c->frf_weight * c->wline[o * nf + k] / hm;
        const double complex *dh = dt + (size_t)o * nw;
        for (int j = 0; j < nw; j++) {
            double complex g = whl * dh[j];
            double vr = creal(g), vi = cimag(g);
            fr->bad |= !isfinite(vr) || !isfinite(vi);
            jre[j] = vr * scale[j];
            jim[j] = vi * scale[j];
        }
    }
}

typedef struct {
    int nw;
    const int *which;
    int *nm;
} deriv_modes;

static ema_status modes_and_derivs(fit_calib *c, void *mu, ema_error *err)
{
    const deriv_modes *dm = mu;
    return mdl_modes_deriv(c->m, dm->nw, dm->which, dm->nm, c->modes, c->shape_pt, c->dlam,
                           c->dshape, err);
}

ema_status fit_calib_exact_jacobian(fit_calib *c, int nw, const int *which, const double *scale,
                                    double *r, double *J, ema_error *err)
{
    const fit_data *d = c->d;
    int nm = 0, nd = c->ndof, bad = 0, check = scale != NULL;
    size_t np = (size_t)d->npoint;
    double one[nw > 0 ? nw : 1];
    if (!scale) {
        for (int t = 0; t < nw; t++)
            one[t] = 1.0;
        scale = one;
    }
    /* the FRF rows as each line is solved: its derivatives go straight
     * into J's two rows per point, in storage order */
    int row0[d->npoint > 0 ? d->npoint : 1];
    for (int o = 0, u = 0; o < d->npoint; o++)
        row0[o] = d->frf_use && !d->frf_use[o] ? -1 : c->nmodal + 2 * u++ * d->nfreq;
    frf_rows fr = {.c = c, .nw = nw, .scale = scale, .J = J, .row0 = row0};
    deriv_modes dm = {nw, which, &nm};
    ema_status st = with_lines(c, nw, which, &fr, modes_and_derivs, &dm, err);
    if (st != EMA_OK)
        return st;
    bad |= fr.bad;
    fit_calib_residuals(c, nm, r, NULL);
    /* every row is written below, zeros included: J is large, so it is not
     * cleared first */
#define PUT(at, v, t) (bad |= !isfinite(v), (at) = (v) * scale[t])
    size_t q = 0;
    for (int i = 0; i < d->nmode; i++) {
        int j = c->track[i];
        if (j < 0 || j >= nm) {
            for (size_t e = 0; e < (2 + 2 * np); e++)
                for (int t = 0; t < nw; t++)
                    J[(q + e) * nw + t] = 0.0 * scale[t];
            q += 2 + 2 * np;
            continue;
        }
        double complex l = c->modes[j].lambda;
        double al = cabs(l);
        const double complex *a = c->shape_pt + (size_t)j * np;
        /* the shape residual's derivatives by every parameter at once */
        fit_mac_residual_deriv(d->shape + i * np, a, nw, c->dshape + (size_t)j * np,
                               (size_t)nd * np, d->shape_w, d->npoint, c->dres);
        for (int t = 0; t < nw; t++) {
            double complex dl = c->dlam[(size_t)t * nd + j];
            double dal = creal(conj(l) * dl) / al;
            double vf = dal / (2 * M_PI) / (d->f_hz[i] * c->cp.sigma_f_rel);
            PUT(J[q * nw + t], vf, t);
            double dz = -(creal(dl) * al - creal(l) * dal) / (al * al);
            double vz = dz / (d->zeta[i] * c->cp.sigma_zeta_rel);
            PUT(J[(q + 1) * nw + t], vz, t);
            const double complex *dr = c->dres + (size_t)t * np;
            for (size_t o = 0; o < np; o++) {
                double vr = creal(dr[o]) / c->cp.sigma_phi;
                double vi = cimag(dr[o]) / c->cp.sigma_phi;
                PUT(J[(q + 2 + 2 * o) * nw + t], vr, t);
                PUT(J[(q + 3 + 2 * o) * nw + t], vi, t);
            }
        }
        q += 2 + 2 * np;
    }
    q += 2 * (size_t)c->nuse * (size_t)(d->nfreq > 0 ? d->nfreq : 0);
    if (d->mass_kg > 0) {
        for (int t = 0; t < nw; t++) {
            double v = mdl_total_mass_deriv(c->m, which[t]) / (d->mass_kg * c->cp.sigma_mass_rel);
            PUT(J[q * nw + t], v, t);
        }
        q++;
    }
#undef PUT
    if (check && bad)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "the Jacobian is not finite");
    return EMA_OK;
}
