/* fit_calib.c - the calibration problem: residual vector, pairing rounds,
 * free-parameter choice, and the figures at the optimum.
 *
 * Design (docs/algorithms.md section 5).  The residual vector is
 *   r = [ (f_a - f_e) / (f_e s_f) ; (z_a - z_e) / (z_e s_z) ;
 *         (e^ - alpha a^) / s_phi ; w_H sqrt(w_ok) log(H_a / H_e)_{o,k} ;
 *         (M_a - M) / (M s_M) ]
 * per identified mode e paired with model mode a, per measured point o and
 * line k.  The shape term is the smooth MAC residual (|.|^2 = 1 - MAC, or
 * 1 - WMAC with the shape weights); the FRF term is the complex logarithm
 * of the ratio (log-magnitude and the phase difference in (-pi, pi]), which
 * treats peaks and valleys alike and needs no phase unwrapping; w_ok =
 * g / (1 - g) from the coherence g is the inverse relative variance of an
 * H1 estimate.  w_H balances the FRF block against the modal block (their
 * total weights in the ratio frf_share), so thousands of FRF lines do not
 * swamp a handful of modal numbers.  The pairing (Hungarian on
 * (1 - MAC) + 0.5 |df| / f) is frozen for a whole LM run, so the objective
 * is smooth inside it, and recomputed between runs until it stops changing.
 * Parameters the data do not see (zero sensitivity, such as roll inertia of
 * a symmetric model under equal input) are held at their values; otherwise
 * the Fisher information would be singular by construction.
 */
#include "fit_calib.h"
#include "fit_calib_impl.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

fit_calib_params fit_calib_default_params(void)
{
    fit_calib_params p = {.sigma_f_rel = 0.005,
                          .sigma_zeta_rel = 0.25,
                          .sigma_phi = 0.05,
                          .sigma_mass_rel = 0.005,
                          .frf_share = 1.0,
                          .coh_max = 0.99,
                          .mode_margin = 1.6,
                          .pair_rounds = 3,
                          .sens_min = 1e-6,
                          .bound_retry_starts = 6,
                          .bound_ok = fit_physical_bound_ok,
                          .exact_jacobian = 1};
    p.pair = fit_pair_default_params();
    p.lsq = fit_lsq_default_params();
    p.ident = fit_ident_default_params();
    return p;
}

void fit_calib_say(const fit_calib *c, const char *fmt, ...)
{
    if (!c->cp.lsq.progress)
        return;
    char line[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    c->cp.lsq.progress(line, c->cp.lsq.progress_user);
}

double fit_log_misfit2(double complex hm, double complex hx)
{
    if (hm == 0 || hx == 0)
        return 0;
    double complex q = clog(hm / hx);
    return creal(q) * creal(q) + cimag(q) * cimag(q);
}

double fit_coherence_weight(double g, double coh_max)
{
    if (!(g > 0))
        return 0;
    if (g > coh_max)
        g = coh_max;
    return g / (1 - g);
}

const double *fit_calib_optimum_jacobian(const fit_calib *c, int *nres, int *nfree)
{
    *nres = c->nres;
    *nfree = c->nfree;
    return c->J;
}

int fit_calib_frf_row(const fit_calib *c, int o, int k)
{
    const fit_data *d = c->d;
    if (o < 0 || o >= d->npoint || k < 0 || k >= d->nfreq || (d->frf_use && !d->frf_use[o]))
        return -1;
    int before = o;
    if (d->frf_use) {
        before = 0;
        for (int i = 0; i < o; i++)
            before += d->frf_use[i] != 0;
    }
    return c->nmodal + 2 * (before * d->nfreq + k);
}

void fit_calib_free(fit_calib *c)
{
    if (!c)
        return;
    fit_ident_free(&c->res.ident);
    free(c->values), free(c->modes), free(c->shape_pt), free(c->Hm), free(c->wline), free(c->ihx);
    free(c->dlam), free(c->dshape), free(c->dres);
    free(c->sres), free(c->ref_shape), free(c->J);
    free(c);
}

static fit_calib *calib_new(mdl_model *m, const fit_data *d, const fit_calib_params *cp,
                            ema_error *err)
{
    if (d->npoint < 1 || d->nmode < 0 || d->nmode > FIT_MAX_MODES || d->nfreq < 0 ||
        (d->nfreq > 0 && (!d->H || !d->freq_hz)) || (d->nmode > 0 && (!d->f_hz || !d->zeta ||
                                                                       !d->shape))) {
        ema_error_set(err, EMA_EARG, NULL, 0,
                      "calibration data: %d points, %d modes (at most %d), %d lines", d->npoint,
                      d->nmode, FIT_MAX_MODES, d->nfreq);
        return NULL;
    }
    for (int i = 0; i < d->nmode; i++)
        if (!(d->f_hz[i] > 0) || !(d->zeta[i] > 0)) {
            ema_error_set(err, EMA_ERANGE, NULL, 0,
                          "identified mode %d: frequency %g Hz and damping %g must be > 0",
                          i + 1, d->f_hz[i], d->zeta[i]);
            return NULL;
        }
    if (mdl_nparam(m) > FIT_MAX_PARAMS) {
        ema_error_set(err, EMA_ERANGE, NULL, 0, "model has %d parameters, at most %d fit",
                      mdl_nparam(m), FIT_MAX_PARAMS);
        return NULL;
    }
    fit_calib *c = calloc(1, sizeof *c);
    if (!c) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return NULL;
    }
    c->m = m;
    c->d = d;
    c->cp = cp ? *cp : fit_calib_default_params();
    if (mdl_set_points(m, d->npoint, d->points, err) != EMA_OK) {
        fit_calib_free(c);
        return NULL;
    }
    mdl_input_default(&c->input);
    c->ndof = mdl_ndof(m);
    c->nparam = mdl_nparam(m);
    size_t np = (size_t)d->npoint, nf = (size_t)(d->nfreq > 0 ? d->nfreq : 1);
    c->values = malloc((size_t)c->nparam * sizeof *c->values);
    c->modes = malloc((size_t)c->ndof * sizeof *c->modes);
    c->shape_pt = malloc((size_t)c->ndof * np * sizeof *c->shape_pt);
    c->Hm = malloc(np * nf * sizeof *c->Hm);
    c->wline = calloc(np * nf, sizeof *c->wline);
    c->ihx = calloc(np * nf, sizeof *c->ihx);
    size_t npar = (size_t)c->nparam + 1, nd = (size_t)c->ndof;
    c->dlam = malloc(npar * nd * sizeof *c->dlam);
    c->dshape = malloc(npar * nd * np * sizeof *c->dshape);
    c->dres = malloc(npar * np * sizeof *c->dres);
    for (int j = 0; j < c->nparam; j++)
        c->all_index[j] = j;
    c->sres = malloc(np * sizeof *c->sres);
    c->ref_shape = malloc(((size_t)d->nmode + 1) * np * sizeof *c->ref_shape);
    if (!c->ref_shape || !c->values || !c->modes || !c->shape_pt || !c->Hm || !c->wline || !c->ihx || !c->sres ||
        !c->dlam || !c->dshape || !c->dres) {
        fit_calib_free(c);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the calibration");
        return NULL;
    }
    for (size_t i = 0; i < np * (size_t)d->nfreq; i++)
        c->ihx[i] = d->H[i] != 0 ? 1.0 / d->H[i] : 0;
    /* FRF line weights and the balancing factor */
    double wsum = 0;
    for (int o = 0; o < d->npoint; o++) {
        if (d->nfreq == 0 || (d->frf_use && !d->frf_use[o]))
            continue;
        c->nuse++;
        for (int k = 0; k < d->nfreq; k++) {
            double w = d->coh ? fit_coherence_weight(d->coh[(size_t)o * nf + (size_t)k],
                                                     c->cp.coh_max)
                              : 1.0;
            c->wline[(size_t)o * nf + (size_t)k] = sqrt(w);
            wsum += 2 * w; /* real and imaginary part */
        }
    }
    c->nmodal = d->nmode * (2 + 2 * d->npoint);
    double modal_weight = c->nmodal > 0 ? c->nmodal : 1;
    c->frf_weight = wsum > 0 ? sqrt(c->cp.frf_share * modal_weight / wsum) : 0;
    c->nres = c->nmodal + 2 * c->nuse * d->nfreq + (d->mass_kg > 0 ? 1 : 0);
    for (int i = 0; i < d->nmode; i++)
        c->assign[i] = -1;
    return c;
}

/* The one constructor shape: status returned, object through out (NULL on
 * failure), the reason in err. */
ema_status fit_calib_create(mdl_model *m, const fit_data *d, const fit_calib_params *cp,
                            fit_calib **out, ema_error *err)
{
    ema_error local;
    ema_error *e = err ? err : &local;
    ema_error_clear(e);
    *out = calib_new(m, d, cp, e);
    if (*out)
        return EMA_OK;
    return e->code != EMA_OK ? e->code : ema_error_set(e, EMA_ENOMEM, NULL, 0, "out of memory");
}

/* Modes and FRFs at the model's current values. */
static ema_status evaluate(fit_calib *c, int *nm, ema_error *err)
{
    ema_status st = mdl_modes(c->m, nm, c->modes, NULL, c->shape_pt, err);
    if (st == EMA_OK && c->d->nfreq > 0)
        st = mdl_transmissibility(c->m, &c->input, c->d->nfreq, c->d->freq_hz, NULL, c->Hm,
                                  err);
    return st;
}

/* Pair identified modes with the model's current modes: assign[] gets
 * full-spectrum indices. */
static ema_status pair_now(fit_calib *c, int nm, int *assign, double *mac, int *acc,
                           ema_error *err)
{
    const fit_data *d = c->d;
    if (d->nmode == 0)
        return EMA_OK;
    double fmin = d->f_hz[0], fmax = d->f_hz[0];
    for (int i = 1; i < d->nmode; i++)
        fmin = fmin < d->f_hz[i] ? fmin : d->f_hz[i], fmax = fmax > d->f_hz[i] ? fmax : d->f_hz[i];
    int cand[FIT_MAX_PARAMS], nc = 0;
    double fa[FIT_MAX_PARAMS];
    for (int j = 0; j < nm && nc < FIT_MAX_PARAMS; j++)
        if (c->modes[j].f_hz >= fmin / c->cp.mode_margin &&
            c->modes[j].f_hz <= fmax * c->cp.mode_margin)
            cand[nc] = j, fa[nc++] = c->modes[j].f_hz;
    double complex *pa = malloc(((size_t)nc + 1) * (size_t)d->npoint * sizeof *pa);
    if (!pa)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for pairing");
    for (int j = 0; j < nc; j++)
        memcpy(pa + (size_t)j * d->npoint, c->shape_pt + (size_t)cand[j] * d->npoint,
               (size_t)d->npoint * sizeof *pa);
    int a[FIT_MAX_MODES];
    int n = fit_pair_modes(&c->cp.pair, d->nmode, d->f_hz, d->shape, nc, fa, pa, d->npoint, a,
                           mac, acc);
    free(pa);
    if (n < 0)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for pairing");
    for (int i = 0; i < d->nmode; i++)
        assign[i] = a[i] >= 0 ? cand[a[i]] : -1;
    return EMA_OK;
}

/* Remember the paired model modes, so that later evaluations follow the
 * same modes even when their frequency order changes. */
static void freeze_pairing(fit_calib *c)
{
    size_t np = (size_t)c->d->npoint;
    for (int i = 0; i < c->d->nmode; i++) {
        int j = c->assign[i];
        if (j < 0)
            continue;
        memcpy(c->ref_shape + (size_t)i * np, c->shape_pt + (size_t)j * np, np * sizeof(double complex));
        c->ref_f[i] = c->modes[j].f_hz;
    }
}

/* For each frozen pair, the current model mode closest to the frozen one
 * (same cost as the pairing), or -1. */
static void follow_pairing(fit_calib *c, int nm)
{
    size_t np = (size_t)c->d->npoint;
    double bb[nm > 0 ? nm : 1];
    for (int j = 0; j < nm; j++)
        bb[j] = creal(ema_wdot(c->shape_pt + (size_t)j * np, c->shape_pt + (size_t)j * np, NULL,
                               c->d->npoint));
    for (int i = 0; i < c->d->nmode; i++) {
        c->track[i] = -1;
        if (c->assign[i] < 0)
            continue;
        const double complex *ref = c->ref_shape + (size_t)i * np;
        double aa = creal(ema_wdot(ref, ref, NULL, c->d->npoint));
        double best = INFINITY;
        for (int j = 0; j < nm; j++) {
            double cost = 1 - fit_mac_normed(ref, aa, c->shape_pt + (size_t)j * np, bb[j],
                                             c->d->npoint) +
                          c->cp.pair.freq_weight * fabs(c->modes[j].f_hz - c->ref_f[i]) / c->ref_f[i];
            if (cost < best)
                best = cost, c->track[i] = j;
        }
    }
}

/* Fill the residual vector r [nres] from the current evaluation; block
 * sums of squares into blocks[5] when not NULL. */
static void residuals(fit_calib *c, int nm, double *r, double *blocks)
{
    const fit_data *d = c->d;
    size_t np = (size_t)d->npoint, nf = (size_t)(d->nfreq > 0 ? d->nfreq : 1);
    double b[5] = {0};
    int q = 0;
    follow_pairing(c, nm);
    for (int i = 0; i < d->nmode; i++) {
        int j = c->track[i];
        if (j < 0 || j >= nm) {
            for (int k = 0; k < 2 + 2 * d->npoint; k++)
                r[q++] = 0;
            continue;
        }
        double rf = (c->modes[j].f_hz - d->f_hz[i]) / (d->f_hz[i] * c->cp.sigma_f_rel);
        double rz = (c->modes[j].zeta - d->zeta[i]) / (d->zeta[i] * c->cp.sigma_zeta_rel);
        r[q++] = rf;
        r[q++] = rz;
        b[0] += rf * rf;
        b[1] += rz * rz;
        fit_mac_residual(d->shape + i * np, c->shape_pt + (size_t)j * np, d->shape_w,
                         d->npoint, c->sres);
        for (size_t o = 0; o < np; o++) {
            double re = creal(c->sres[o]) / c->cp.sigma_phi, im = cimag(c->sres[o]) / c->cp.sigma_phi;
            r[q++] = re;
            r[q++] = im;
            b[2] += re * re + im * im;
        }
    }
    for (size_t o = 0; o < np && d->nfreq > 0; o++) {
        if (d->frf_use && !d->frf_use[o])
            continue;
        for (size_t k = 0; k < (size_t)d->nfreq; k++) {
            /* log(hm / hx) as log|q| and arg q with qh = hm / hx: the same
             * value as clog, without its exactly rounded (and slow) |q|^2 - 1 */
            double complex qh = c->Hm[o * nf + k] * c->ihx[o * nf + k];
            double w = c->frf_weight * c->wline[o * nf + k];
            double qq = creal(qh) * creal(qh) + cimag(qh) * cimag(qh);
            double re = 0, im = 0;
            if (qq > 0) {
                re = w * 0.5 * log(qq);
                im = w * atan2(cimag(qh), creal(qh));
            }
            r[q++] = re;
            r[q++] = im;
            b[3] += re * re + im * im;
        }
    }
    if (d->mass_kg > 0) {
        double rm = (mdl_total_mass(c->m) - d->mass_kg) / (d->mass_kg * c->cp.sigma_mass_rel);
        r[q++] = rm;
        b[4] += rm * rm;
    }
    if (blocks)
        memcpy(blocks, b, sizeof b);
}

/* fit_lsq_fn over the free parameters. */
ema_status fit_calib_lsq_residual(const double *p, double *r, void *ctx, ema_error *err)
{
    fit_calib *c = ctx;
    for (int j = 0; j < c->nfree; j++)
        c->values[c->free_index[j]] = p[j];
    ema_status st = mdl_params_set(c->m, c->values, err);
    int nm = 0;
    if (st == EMA_OK)
        st = evaluate(c, &nm, err);
    if (st != EMA_OK)
        return st;
    residuals(c, nm, r, NULL);
    return EMA_OK;
}

/* The FRF rows of a Jacobian, filled line by line as the model solves
 * them (mdl_transmissibility_lines). */
typedef struct {
    fit_calib *c;
    int nw;
    const double *scale;
    double *J;
    int *row0; /* [npoint] J's row of each point's first line, -1 when its FRF is not used */
    int bad;   /* an entry was not finite */
} frf_rows;

static void frf_line(int k, const double complex *t, const double complex *dt, void *user)
{
    frf_rows *fr = user;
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

/* Residuals r and their exact Jacobian J [nres][nw] (row-major, per SI
 * unit) with respect to model parameters which[nw], at the model's current
 * values: the rows follow residuals() (same pairing, same order).  With
 * scale [nw], column t is multiplied by scale[t] as it is written (the
 * least squares' change of variable: one pass over the large J fewer) and
 * an entry that is not finite before it is EMA_ENUMERIC; NULL: no scaling
 * and no such check. */
static ema_status exact_jacobian(fit_calib *c, int nw, const int *which, const double *scale,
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
    ema_status st =
        mdl_modes_deriv(c->m, nw, which, &nm, c->modes, c->shape_pt, c->dlam, c->dshape, err);
    /* the FRF rows as each line is solved: its derivatives go straight
     * into J's two rows per point, in storage order */
    int row0[d->npoint > 0 ? d->npoint : 1];
    for (int o = 0, u = 0; o < d->npoint; o++)
        row0[o] = d->frf_use && !d->frf_use[o] ? -1 : c->nmodal + 2 * u++ * d->nfreq;
    frf_rows fr = {.c = c, .nw = nw, .scale = scale, .J = J, .row0 = row0};
    if (st == EMA_OK && d->nfreq > 0)
        st = mdl_transmissibility_lines(c->m, &c->input, d->nfreq, d->freq_hz, nw, which,
                                        frf_line, &fr, err);
    if (st != EMA_OK)
        return st;
    bad |= fr.bad;
    residuals(c, nm, r, NULL);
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

/* fit_lsq_jac_fn over the free parameters. */
ema_status fit_calib_lsq_jacobian(const double *p, const double *scale, double *r, double *J,
                                  void *ctx, ema_error *err)
{
    fit_calib *c = ctx;
    for (int j = 0; j < c->nfree; j++)
        c->values[c->free_index[j]] = p[j];
    ema_status st = mdl_params_set(c->m, c->values, err);
    if (st != EMA_OK)
        return st;
    return exact_jacobian(c, c->nfree, c->free_index, scale, r, J, err);
}

/* A Jacobian per SI unit into one per unit of ln p where is_log (in place). */
void fit_calib_log_columns(int nres, int n, const int *is_log, const double *p, double *J)
{
    for (int j = 0; j < n; j++)
        if (is_log[j])
            for (int i = 0; i < nres; i++)
                J[(size_t)i * n + j] *= p[j];
}

/* fit_lsq_clone_fn: a calibration of a copy of the model with the same
 * data, settings, free parameters and frozen pairing, for one thread. */
void *fit_calib_clone(void *ctx, ema_error *err)
{
    const fit_calib *c = ctx;
    mdl_model *m = NULL;
    fit_calib *k = NULL;
    if (mdl_copy(c->m, &m, err) != EMA_OK)
        return NULL;
    if (fit_calib_create(m, c->d, &c->cp, &k, err) != EMA_OK) {
        mdl_free(m);
        return NULL;
    }
    memcpy(k->values, c->values, (size_t)c->nparam * sizeof *k->values);
    k->nfree = c->nfree;
    memcpy(k->free_index, c->free_index, sizeof k->free_index);
    memcpy(k->islog, c->islog, sizeof k->islog);
    memcpy(k->lo, c->lo, sizeof k->lo);
    memcpy(k->hi, c->hi, sizeof k->hi);
    memcpy(k->p, c->p, sizeof k->p);
    memcpy(k->assign, c->assign, sizeof k->assign);
    memcpy(k->ref_f, c->ref_f, sizeof k->ref_f);
    memcpy(k->ref_shape, c->ref_shape,
           ((size_t)c->d->nmode + 1) * (size_t)c->d->npoint * sizeof *k->ref_shape);
    k->paired = c->paired;
    return k;
}

void fit_calib_unclone(void *copy)
{
    fit_calib *k = copy;
    mdl_model *m = k->m;
    fit_calib_free(k);
    mdl_free(m);
}

/* Residuals over ALL parameters, for the sensitivity screen. */
typedef struct {
    fit_calib *c;
} all_ctx;

static ema_status all_residual(const double *p, double *r, void *ctx, ema_error *err)
{
    fit_calib *c = ((all_ctx *)ctx)->c;
    ema_status st = mdl_params_set(c->m, p, err);
    int nm = 0;
    if (st == EMA_OK)
        st = evaluate(c, &nm, err);
    if (st != EMA_OK)
        return st;
    residuals(c, nm, r, NULL);
    return EMA_OK;
}

/* Choose the free parameters: sensitive ones with a usable box. */
static ema_status choose_free(fit_calib *c, ema_error *err)
{
    int n = c->nparam;
    double *J = malloc((size_t)c->nres * n * sizeof *J), *r = malloc((size_t)c->nres * sizeof *r);
    int islog[FIT_MAX_PARAMS];
    for (int j = 0; j < n; j++) {
        const mdl_param *pi = mdl_param_info(c->m, j);
        islog[j] = pi->log_scale;
    }
    if (!J || !r) {
        free(J), free(r);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for sensitivities");
    }
    all_ctx ac = {c};
    /* linear parameters at 0 (neutral) need a step in absolute terms: the
     * central difference uses max(1e-3, |p|) as their scale */
    ema_status st;
    if (c->cp.exact_jacobian) {
        st = exact_jacobian(c, n, c->all_index, NULL, r, J, err);
        if (st == EMA_OK)
            fit_calib_log_columns(c->nres, n, islog, c->values, J);
    } else {
        st = fit_lsq_jacobian_log(n, c->nres, all_residual, &ac, c->values, islog, J, r, err);
    }
    if (st == EMA_OK) {
        double norm[FIT_MAX_PARAMS], nmax = 0;
        for (int j = 0; j < n; j++) {
            const mdl_param *pi = mdl_param_info(c->m, j);
            double s = 0;
            for (int i = 0; i < c->nres; i++)
                s += J[(size_t)i * n + j] * J[(size_t)i * n + j];
            /* a linear parameter's column is per unit of p: scale by its box */
            norm[j] = sqrt(s) * (pi->log_scale ? 1.0 : 0.5 * (pi->hi - pi->lo));
            nmax = norm[j] > nmax ? norm[j] : nmax;
        }
        c->nfree = 0;
        c->res.nfixed_insensitive = 0;
        for (int j = 0; j < n; j++) {
            const mdl_param *pi = mdl_param_info(c->m, j);
            if (!(pi->hi > pi->lo) || (pi->log_scale && !(pi->lo > 0)))
                continue;
            if (!(norm[j] > c->cp.sens_min * nmax)) {
                c->res.nfixed_insensitive++;
                continue;
            }
            int k = c->nfree++;
            c->free_index[k] = j;
            c->islog[k] = pi->log_scale;
            c->lo[k] = pi->lo;
            c->hi[k] = pi->hi;
            double v = c->values[j];
            c->p[k] = v < pi->lo ? pi->lo : v > pi->hi ? pi->hi : v;
        }
        if (c->nfree == 0)
            st = ema_error_set(err, EMA_EDATA, NULL, 0,
                               "no model parameter is sensitive to the measured data");
    }
    mdl_params_set(c->m, c->values, NULL);
    free(J), free(r);
    return st;
}

static int same_assign(const int *a, const int *b, int n)
{
    for (int i = 0; i < n; i++)
        if (a[i] != b[i])
            return 0;
    return 1;
}

ema_status fit_calib_compare_modes(fit_calib *c, fit_pair_result *pr, ema_error *err)
{
    const fit_data *d = c->d;
    int nm = 0, assign[FIT_MAX_MODES], acc[FIT_MAX_MODES];
    double mac[FIT_MAX_MODES];
    ema_status st = mdl_modes(c->m, &nm, c->modes, NULL, c->shape_pt, err);
    if (st == EMA_OK)
        st = pair_now(c, nm, assign, mac, acc, err);
    if (st != EMA_OK)
        return st;
    size_t np = (size_t)d->npoint;
    for (int i = 0; i < d->nmode; i++) {
        fit_pair_result *x = &pr[i];
        memset(x, 0, sizeof *x);
        x->model_mode = assign[i];
        if (assign[i] < 0)
            continue;
        int j = assign[i];
        x->accepted = acc[i];
        x->mac = mac[i];
        x->wmac = ema_wmac(d->shape + i * np, c->shape_pt + (size_t)j * np, d->shape_w,
                           d->npoint);
        x->f_model_hz = c->modes[j].f_hz;
        x->zeta_model = c->modes[j].zeta;
        x->f_err_rel = (x->f_model_hz - d->f_hz[i]) / d->f_hz[i];
        x->zeta_err_rel = (x->zeta_model - d->zeta[i]) / d->zeta[i];
    }
    return EMA_OK;
}

ema_status fit_calib_frf_error(fit_calib *c, const double complex *Hx, const double *cx,
                               double complex *Hm, double *e_pt, double *e_line,
                               double *e_total, ema_error *err)
{
    const fit_data *d = c->d;
    *e_total = 0;
    if (d->nfreq == 0)
        return EMA_OK;
    ema_status st = mdl_transmissibility(c->m, &c->input, d->nfreq, d->freq_hz, NULL, c->Hm, err);
    if (st != EMA_OK)
        return st;
    size_t nf = (size_t)d->nfreq;
    double tot = 0;
    int nuse = 0;
    for (size_t o = 0; o < (size_t)d->npoint; o++) {
        double s = 0, ws = 0;
        for (size_t k = 0; k < nf; k++) {
            double w = cx ? fit_coherence_weight(cx[o * nf + k], c->cp.coh_max) : 1.0;
            double e = w * fit_log_misfit2(c->Hm[o * nf + k], Hx[o * nf + k]);
            if (e_line)
                e_line[o * nf + k] = e;
            s += e;
            ws += w;
        }
        double eo = ws > 0 ? s / ws : 0;
        if (e_pt)
            e_pt[o] = eo;
        if (!d->frf_use || d->frf_use[o])
            tot += eo, nuse++;
    }
    if (Hm)
        memcpy(Hm, c->Hm, (size_t)d->npoint * nf * sizeof *Hm);
    *e_total = nuse ? tot / nuse : 0;
    return EMA_OK;
}

/* An LM workspace with settings lp over the free parameters, with the exact
 * Jacobian when asked for and a calibration copy per thread. */
static ema_status new_solver(fit_calib *c, const fit_lsq_params *lp, fit_lsq **w,
                             ema_error *err)
{
    ema_status st = fit_lsq_create(c->nfree, c->nres, lp, w, err);
    if (st != EMA_OK)
        return st;
    if (c->cp.exact_jacobian)
        fit_lsq_set_jacobian(*w, fit_calib_lsq_jacobian);
    fit_lsq_set_parallel(*w, fit_calib_clone, fit_calib_unclone);
    return EMA_OK;
}

/* The cost and its blocks at the optimum (nm model modes evaluated), and
 * the identifiability from J [nres][nfree] and r [nres] (overwritten). A
 * singular fit does not fail the run: it is reported in the result. */
/* EMA_ENOMEM when identifiability could not be computed for want of
 * memory: that is no finding about the parameters to write in fit.json. */
static ema_status costs_and_identifiability(fit_calib *c, int nm, const double *J, double *r,
                                            ema_error *err)
{
    double blocks[5];
    residuals(c, nm, r, blocks);
    c->res.cost_freq = blocks[0];
    c->res.cost_damp = blocks[1];
    c->res.cost_shape = blocks[2];
    c->res.cost_frf = blocks[3];
    c->res.cost_mass = blocks[4];
    c->res.cost = blocks[0] + blocks[1] + blocks[2] + blocks[3] + blocks[4];
    const char *names[FIT_MAX_PARAMS];
    for (int j = 0; j < c->nfree; j++)
        names[j] = mdl_param_info(c->m, c->free_index[j])->name;
    ema_error ierr;
    ema_error_clear(&ierr);
    /* a parameter the data do not see at all at the optimum (on a bound
     * where the box's mapping is flat) has no interval, and the others
     * keep theirs */
    c->res.ident_status = fit_ident_compute_seen(&c->cp.ident, c->nfree, c->nres, J, r, names,
                                                 &c->res.ident, &ierr);
    snprintf(c->res.ident_message, sizeof c->res.ident_message, "%s", ierr.message);
    if (c->res.ident_status == EMA_ENOMEM && err)
        *err = ierr;
    return c->res.ident_status == EMA_ENOMEM ? EMA_ENOMEM : EMA_OK;
}

ema_status fit_calib_run(fit_calib *c, const fit_calib_result **result, ema_error *err)
{
    const fit_data *d = c->d;
    fit_ident_free(&c->res.ident);
    memset(&c->res, 0, sizeof c->res);
    mdl_params_get(c->m, c->values);
    int nm = 0;
    ema_status st = evaluate(c, &nm, err);
    double mac[FIT_MAX_MODES];
    if (st == EMA_OK)
        st = pair_now(c, nm, c->assign, mac, NULL, err);
    if (st == EMA_OK) {
        freeze_pairing(c);
        c->paired = 1;
        st = choose_free(c, err);
    }
    if (st != EMA_OK)
        return st;
    fit_calib_say(c, "fitting %d of %d parameters (%d held: the data do not see them), %d residuals",
        c->nfree, c->nparam, c->res.nfixed_insensitive, c->nres);
    fit_lsq *w = NULL;
    if ((st = new_solver(c, &c->cp.lsq, &w, err)) != EMA_OK)
        return st;
    double pbest[FIT_MAX_PARAMS];
    int round = 0;
    for (; round < (c->cp.pair_rounds > 0 ? c->cp.pair_rounds : 1); round++) {
        if (round == 1) {
            /* later rounds refine from the optimum: one start */
            fit_lsq_free(w);
            fit_lsq_params one = c->cp.lsq;
            one.n_starts = 1;
            if ((st = new_solver(c, &one, &w, err)) != EMA_OK)
                return st;
        }
        st = fit_lsq_run(w, fit_calib_lsq_residual, c, c->p, c->lo, c->hi, c->islog, pbest, &c->res.lsq,
                         err);
        if (st != EMA_OK)
            break;
        if (round == 0)
            c->res.lsq_first = c->res.lsq;
        c->res.n_evals += c->res.lsq.n_evals;
        c->res.n_jac += c->res.lsq.n_jac;
        memcpy(c->p, pbest, (size_t)c->nfree * sizeof *pbest);
        for (int j = 0; j < c->nfree; j++)
            c->values[c->free_index[j]] = pbest[j];
        if ((st = mdl_params_set(c->m, c->values, err)) != EMA_OK ||
            (st = evaluate(c, &nm, err)) != EMA_OK)
            break;
        int a[FIT_MAX_MODES];
        if ((st = pair_now(c, nm, a, mac, NULL, err)) != EMA_OK)
            break;
        int same = same_assign(a, c->assign, d->nmode);
        fit_calib_say(c, "pairing round %d: cost %.6g, pairing %s", round + 1, c->res.lsq.cost,
            same ? "unchanged" : "changed");
        memcpy(c->assign, a, sizeof a);
        freeze_pairing(c);
        if (same)
            break;
    }
    fit_lsq_free(w);
    if (st != EMA_OK)
        return st;
    c->res.rounds = round + 1 > c->cp.pair_rounds ? c->cp.pair_rounds : round + 1;
    c->res.nfree = c->nfree;
    memcpy(c->res.free_index, c->free_index, sizeof c->free_index);
    c->res.nres = c->nres;
    c->res.frf_weight = c->frf_weight;

    /* figures at the optimum, with the final pairing */
    free(c->J);
    c->J = malloc((size_t)c->nres * c->nfree * sizeof *c->J);
    double *J = c->J;
    double *r = malloc((size_t)c->nres * sizeof *r);
    if (!J || !r) {
        free(r);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the Jacobian");
    }
    st = fit_calib_jacobian_at_optimum(c, J, r, err);
    if (st == EMA_OK && c->cp.bound_retry_starts > 0 &&
        fit_calib_mark_bounds(c, J, r, c->res.on_bound, NULL, NULL, NULL) > 0) {
        c->res.bound_retried = 1;
        if ((st = fit_calib_retry_off_bounds(c, err)) == EMA_OK)
            st = fit_calib_jacobian_at_optimum(c, J, r, err);
    }
    if (st == EMA_OK)
        c->res.n_on_bound = fit_calib_mark_bounds(c, J, r, c->res.on_bound, c->res.bound_neutral,
                                                  c->res.bound_material, c->res.bound_drop);
    if (st == EMA_OK)
        st = evaluate(c, &nm, err);
    if (st == EMA_OK)
        st = costs_and_identifiability(c, nm, J, r, err);
    free(r);
    if (st == EMA_OK)
        st = fit_calib_compare_modes(c, c->res.pair, err);
    if (st == EMA_OK && d->nfreq > 0)
        st = fit_calib_frf_error(c, d->H, d->coh, NULL, NULL, NULL, &c->res.frf_err, err);
    c->res.mass_model_kg = mdl_total_mass(c->m);
    if (st == EMA_OK)
        *result = &c->res;
    return st;
}

int fit_calib_nres(const fit_calib *c) { return c->nres; }

ema_status fit_calib_jacobian(fit_calib *c, int exact, double *r, double *J, ema_error *err)
{
    int n = c->nparam, nm = 0;
    mdl_params_get(c->m, c->values);
    ema_status st = EMA_OK;
    if (!c->paired) {
        if ((st = evaluate(c, &nm, err)) != EMA_OK)
            return st;
        double mac[FIT_MAX_MODES];
        if ((st = pair_now(c, nm, c->assign, mac, NULL, err)) != EMA_OK)
            return st;
        freeze_pairing(c);
        c->paired = 1;
    }
    if (exact && c->cp.exact_jacobian)
        return exact_jacobian(c, n, c->all_index, NULL, r, J, err);
    int islog[FIT_MAX_PARAMS];
    for (int j = 0; j < n; j++)
        islog[j] = mdl_param_info(c->m, j)->log_scale;
    all_ctx ac = {c};
    st = fit_lsq_jacobian_log(n, c->nres, all_residual, &ac, c->values, islog, J, r, err);
    mdl_params_set(c->m, c->values, NULL);
    if (st == EMA_OK)
        for (int j = 0; j < n; j++)
            if (islog[j])
                for (int i = 0; i < c->nres; i++)
                    J[(size_t)i * n + j] /= c->values[j];
    return st;
}
