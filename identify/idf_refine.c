/* idf_refine.c - maximum-likelihood refinement of the PolyMAX poles.
 *
 * Design.  PolyMAX (an equation-error estimator) gives good starting poles
 * for light, separated modes; for heavily damped overlapping pairs it gives
 * a broad pole where there are two, and the output-error cost around it has
 * several local minima (on GP-001 a single refinement from its poles stays in
 * a worse one).  So the refinement (idf_mle.c: the noise-weighted output-error
 * cost with the residues projected out) is started from several pole sets:
 *   - the selected poles;
 *   - each selected pole replaced by its cluster's pole at the lowest and the
 *     highest order (the diagram's spread is the pole's uncertainty);
 *   - each broad pole (zeta >= SPLIT_ZETA) split into two at f (1 -+ zeta/2),
 *     each with half its damping (two modes seen as one);
 *   - each close pair (spacing below the sum of their half-power half
 *     bandwidths) merged into one (one mode seen as two);
 * and each of the best distinct results is then offered heavily damped
 * background pole pairs (below, inside and above the band) one at a time.
 * Broad dynamics the residual terms cannot follow (modes far outside the
 * band, the support) are then absorbed by poles that are reported as
 * background, never as modes: a pole is background when, after the fit, its
 * damping ratio exceeds zeta_max, it is overdamped, or it lies outside the band.
 *
 * Which model: the Bayesian information criterion on the likelihood of the
 * measured noise, BIC = 2 C + k ln N (C the weighted cost, whose weighted real
 * and imaginary parts have variance 1/2; k real parameters: 2 per pole pair,
 * 2 per residue and FRF, the residual terms; N real data).  Each pole pair
 * costs 2 + 2 nrhs parameters, so a pole is kept only when it explains much
 * more than the noise would by chance; the criterion is consistent, unlike a
 * fixed number of modes.  Without a measured noise level the noise variance
 * is a free parameter and BIC = N ln(C/N) + k ln N.
 *
 * Noise model: the weights are 1/sigma with sigma_jk ~ s_j t_k (an FRF part
 * and a line part) fitted to the measured standard deviations by two-way
 * least squares on log sigma^2, with the known bias of the log of a variance
 * estimate with nu degrees of freedom, E ln(chi2_nu/nu) = psi(nu/2) -
 * ln(nu/2), removed.  The separable form keeps one basis for all FRFs
 * (idf_mle.c); it averages each factor over many estimates, where a
 * per-value weight from three repeats would be noisier than the noise.
 *
 * Without repeats (FRFs from another tool) each FRF's noise level is
 * estimated from its own second line differences (line_difference_weights).
 *
 * Admissible poles: after each search step a pole the data cannot hold is
 * dropped and the model refitted (inadmissible, prune): a background pole
 * that is not broad, a mode whose bandwidth the lines cannot resolve, a
 * pole fitted twice, a mode split in two.
 *
 * Uncertainty: the Cramer-Rao covariance of the pole pairs (the inverse Fisher
 * information with the residues profiled out), propagated to f and zeta;
 * when the fit's chi^2 per degree of freedom exceeds 1 (model error) the
 * variances are scaled by it.  The bootstrap resamples each output's repeats
 * with replacement, refits from the optimum and takes the spread of f and
 * zeta, scaled by sqrt(n/(n-1)) for n repeats (the bootstrap of a mean of n
 * values underestimates its variance by (n-1)/n).  Both are lower bounds
 * where the model is not exact; the 95 % interval (sandwich, weight_shift)
 * adds the cluster sandwich over groups of outputs and the model error.
 */
#include "idf_refine.h"
#include "idf_refine_impl.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"
#include "idf_select.h"

/* A pole at least this damped is broad: it may be two modes. */
#define SPLIT_ZETA 0.1
/* Start damping of a background pole pair. */
#define BG_ZETA 0.8
/* At most this many background pole pairs. */
#define MAX_BG 3
/* Iterations for the start sets (the background steps and polish:
 * ITER_FULL of idf_refine_impl.h). */
#define ITER_START 25
/* Start sets kept for the background search. */
#define KEEP_BEST 2
/* Two results with every pole within this relative distance are the same
 * basin (for the search; the optimum itself is polished). */
#define SAME_TOL 1e-2
/* Admissible poles (see the design note).  A background pole stands for
 * broad dynamics: below this damping ratio it is a light mode outside the
 * band, which the residual terms represent without a free pole. */
#define BG_MIN_ZETA 0.05
/* A mode's half-power bandwidth 2 zeta f below this fraction of the line
 * spacing changes the FRF at the nearest lines by about that fraction
 * relative: the lines cannot tell it from an undamped pole. */
#define BW_FLOOR 1e-3
/* Two background poles this close (relative, in a and in b) are one pole
 * fitted twice. */
#define COINCIDE_TOL 1e-3
/* Two modes closer than the line spacing whose shapes have at least this
 * MAC are one mode split in two. */
#define SPLIT_MAC 0.9
/* Two modes further apart than the lines but within the sum of their
 * half-power half-bandwidths (overlapping) are one mode seen as two only
 * when their shapes are the same to this MAC: distinct overlapping modes
 * (GP-001's first two: MAC 0.78) stay. */
#define SPLIT_MAC_OVERLAP 0.99
/* With one reference, two modes closer than this fraction of the narrower
 * one's half-power half-bandwidth (zeta f) are one, whatever their shapes. */
#define SPLIT_BW 0.25

void idf_refine_free(idf_refine *h)
{
    if (!h)
        return;
    idf_mle_free(h->mle);
    free(h->g), free(h->c), free(h->R);
    free(h);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* qsort: the line differences of a long foreign FRF are many thousands */
static void sort_doubles(double *v, int n)
{
    if (n > 1)
        qsort(v, (size_t)n, sizeof *v, cmp_double);
}

/* Without a measured noise, each FRF's noise level from its own lines: the
 * second difference d_k = H_{k-1} - 2 H_k + H_{k+1} of white complex noise
 * of variance s^2 has variance 6 s^2 and |d_k|^2 / (6 s^2) is exponential,
 * whose median is ln 2, so s^2 = median |d_k|^2 / (6 ln 2).  The median
 * passes over the few lines where a resonance bends the FRF faster than the
 * noise does; on smooth noise-free data it measures that bending instead,
 * and chi^2 per degree of freedom far above 1 then says that the misfit is
 * model error.  Weights c_j = 1/s_j; an FRF without an estimate (constant,
 * or fewer than 3 even lines) gets the median of the others. */
static ema_status line_difference_weights(const idf_refine_in *in, double *c, ema_error *err)
{
    int nl = in->nl, nj = in->nrhs, nhave = 0;
    double *d2 = malloc((size_t)(nl > 2 ? nl : 1) * sizeof *d2);
    double *s2 = malloc((size_t)nj * sizeof *s2), *tmp = malloc((size_t)nj * sizeof *tmp);
    if (!d2 || !s2 || !tmp) {
        free(d2), free(s2), free(tmp);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (noise weights)");
    }
    for (int j = 0; j < nj; j++) {
        const double complex *H = in->H + (size_t)j * nl;
        int n = 0;
        for (int k = 1; k + 1 < nl; k++) {
            double h0 = in->f_hz[k] - in->f_hz[k - 1], h1 = in->f_hz[k + 1] - in->f_hz[k];
            if (fabs(h1 - h0) <= 1e-6 * h0) {
                double complex dd = H[k - 1] - 2.0 * H[k] + H[k + 1];
                d2[n++] = creal(dd * conj(dd));
            }
        }
        sort_doubles(d2, n);
        s2[j] = n ? d2[n / 2] / (6.0 * M_LN2) : 0.0;
        if (s2[j] > 0.0)
            tmp[nhave++] = s2[j];
    }
    sort_doubles(tmp, nhave);
    double med = nhave ? tmp[nhave / 2] : 1.0;
    for (int j = 0; j < nj; j++)
        c[j] = 1.0 / sqrt(s2[j] > 0.0 ? s2[j] : med);
    free(d2), free(s2), free(tmp);
    return EMA_OK;
}

/* Two-way least squares on ln sigma^2 = u_j + v_k over the finite, positive
 * values, bias-corrected; weights c_j = exp(-u_j/2), g_k = exp(-v_k/2).
 * EMA_ENOMEM when its scratch cannot be had: unit weights instead would
 * give other modes silently. */
static ema_status noise_weights(const idf_refine_in *in, double *g, double *c, ema_error *err)
{
    int nl = in->nl, nj = in->nrhs;
    for (int k = 0; k < nl; k++)
        g[k] = 1.0;
    for (int j = 0; j < nj; j++)
        c[j] = 1.0;
    if (!in->sigma)
        return line_difference_weights(in, c, err);
    double nu = in->sigma_dof > 0.0 ? in->sigma_dof : 1e9;
    /* psi(nu/2) - ln(nu/2) by the asymptotic series (nu >= 2: error < 1e-3) */
    double x = nu / 2.0, bias = -1.0 / (2 * x) - 1.0 / (12 * x * x) + 1.0 / (120 * x * x * x * x);
    if (nu <= 2.0)
        bias = -0.5772156649; /* psi(1) - ln 1 */
    double *u = calloc((size_t)nj, sizeof *u), *v = calloc((size_t)nl, sizeof *v);
    char *has = calloc((size_t)nj, 1);
    double *tmp = malloc((size_t)nj * sizeof *tmp), med = 0.0;
    if (!u || !v || !has || !tmp) {
        free(u), free(v), free(has), free(tmp);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (noise weights)");
    }
    for (int it = 0; it < 20; it++) {
        for (int k = 0; k < nl; k++) {
            double s = 0.0;
            int n = 0;
            for (int j = 0; j < nj; j++) {
                double sg = in->sigma[(size_t)j * nl + k];
                if (sg > 0.0 && isfinite(sg))
                    s += log(sg * sg) - bias - u[j], n++;
            }
            v[k] = n ? s / n : 0.0;
        }
        for (int j = 0; j < nj; j++) {
            double s = 0.0;
            int n = 0;
            for (int k = 0; k < nl; k++) {
                double sg = in->sigma[(size_t)j * nl + k];
                if (sg > 0.0 && isfinite(sg))
                    s += log(sg * sg) - bias - v[k], n++;
            }
            u[j] = n ? s / n : 0.0, has[j] = n > 0;
        }
    }
    /* an FRF without any estimate (one repeat) gets the median FRF level */
    int nhave = 0;
    for (int j = 0; j < nj; j++)
        if (has[j])
            tmp[nhave++] = u[j];
    sort_doubles(tmp, nhave);
    if (nhave)
        med = tmp[nhave / 2];
    free(tmp);
    for (int k = 0; k < nl; k++)
        g[k] = exp(-0.5 * v[k]);
    for (int j = 0; j < nj; j++)
        c[j] = exp(-0.5 * (has[j] ? u[j] : med));
    free(u), free(v), free(has);
    return EMA_OK;
}

static double bic_of(const idf_refine *h, double cost, int n)
{
    double N = (double)idf_mle_ndata(h->mle), k = (double)idf_mle_nparam(h->mle, n);
    if (!isfinite(cost))
        return INFINITY;
    if (h->noise_known)
        return 2.0 * cost + k * log(N);
    return N * log(fmax(cost, 1e-300) / N) + k * log(N);
}

/* A --pick pole that the fit moves out of the technician's window is held
 * at the picked pole and the fit repeated: the technician's word stands. */
void idf_rf_optimise(idf_refine *h, model *m, int max_iter)
{
    m->cost = INFINITY, m->bic = INFINITY;
    if (m->n < 1)
        return;
    double cost;
    for (int pass = 0; pass < 2; pass++) {
        model start = *m;
        if (idf_mle_optimise(h->mle, m->n, m->p, m->fixed, max_iter, &cost, NULL) != EMA_OK)
            return;
        int moved = 0;
        for (int r = 0; r < m->n; r++)
            if (m->forced[r] && !m->fixed[r] &&
                fabs(idf_pair_f_hz(m->p[r]) / idf_pair_f_hz(m->anchor[r]) - 1.0) > h->in.pick_tol)
                moved = 1, m->fixed[r] = 1;
        if (!moved)
            break;
        for (int r = 0; r < m->n; r++)
            m->p[r] = m->fixed[r] ? m->anchor[r] : start.p[r];
    }
    m->cost = cost, m->bic = bic_of(h, cost, m->n);
}

static idf_pair pair_fz(double f_hz, double zeta)
{
    double w = 2.0 * M_PI * f_hz;
    idf_pair p = {2.0 * zeta * w, w * w};
    return p;
}

static void add_pole(model *m, idf_pair p, int forced)
{
    if (m->n < IDF_REFINE_MAX)
        m->p[m->n] = p, m->anchor[m->n] = p, m->fixed[m->n] = 0, m->forced[m->n++] = forced;
}

/* The start sets from the selected poles (see the design note). */
static int start_sets(const idf_start_pole *s, int n, model *sets, int max_sets)
{
    int ns = 0;
    model base = {0};
    for (int i = 0; i < n; i++)
        add_pole(&base, idf_pair_of(s[i].lam), s[i].forced);
    sets[ns++] = base;
    for (int i = 0; i < n; i++)
        for (int a = 0; a < s[i].nalt && ns < max_sets; a++) {
            if (idf_dlambda(s[i].alt[a], s[i].lam) < SAME_TOL)
                continue;
            sets[ns] = base;
            sets[ns].p[i] = sets[ns].anchor[i] = idf_pair_of(s[i].alt[a]);
            ns++;
        }
    for (int i = 0; i < n && ns < max_sets; i++) {
        double f = idf_pair_f_hz(base.p[i]), z = idf_pair_zeta(base.p[i]);
        if (s[i].forced || z < SPLIT_ZETA || n + 1 > IDF_REFINE_MAX)
            continue;
        model m = {0};
        for (int k = 0; k < n; k++)
            if (k != i)
                add_pole(&m, base.p[k], base.forced[k]);
        add_pole(&m, pair_fz(f * (1.0 - 0.5 * z), 0.5 * z), 0);
        add_pole(&m, pair_fz(f * (1.0 + 0.5 * z), 0.5 * z), 0);
        sets[ns++] = m;
    }
    for (int i = 0; i < n && ns < max_sets; i++)
        for (int k = 0; k < n && ns < max_sets; k++) {
            double fi = idf_pair_f_hz(base.p[i]), fk = idf_pair_f_hz(base.p[k]);
            double zi = idf_pair_zeta(base.p[i]), zk = idf_pair_zeta(base.p[k]);
            if (s[i].forced || s[k].forced || !(fk > fi) || fk - fi >= zi * fi + zk * fk)
                continue;
            int between = 0;
            for (int q = 0; q < n; q++) {
                double fq = idf_pair_f_hz(base.p[q]);
                between |= q != i && q != k && fq > fi && fq < fk;
            }
            if (between || n < 2)
                continue;
            model m = {0};
            for (int q = 0; q < n; q++)
                if (q != i && q != k)
                    add_pole(&m, base.p[q], base.forced[q]);
            add_pole(&m, pair_fz(0.5 * (fi + fk), fmax(zi, zk)), 0);
            sets[ns++] = m;
        }
    return ns;
}

/* 1 when a and b hold the same poles (in any order). */
static int same_model(const model *a, const model *b)
{
    if (a->n != b->n)
        return 0;
    for (int i = 0; i < a->n; i++) {
        int found = 0;
        for (int k = 0; k < b->n && !found; k++)
            found = fabs(a->p[i].a - b->p[k].a) <= SAME_TOL * sqrt(a->p[i].b) + 1e-12 &&
                    fabs(a->p[i].b - b->p[k].b) <= SAME_TOL * a->p[i].b;
        if (!found)
            return 0;
    }
    return 1;
}

int idf_rf_is_background(const idf_refine_in *in, idf_pair p, int forced)
{
    double f = idf_pair_f_hz(p), z = idf_pair_zeta(p);
    return !forced && (z > in->zeta_max || z >= 1.0 || f < in->f_lo_hz || f > in->f_hi_hz);
}

/* The first pole of m that is not admissible, -1 when all are (forced
 * poles always are): a background pole at a light damping, a mode whose
 * damping the lines cannot resolve, a background pole fitted twice, or a
 * mode split in two (then *partner is the other half, else -1).  The
 * residues for the split test come from h->R; without them (no memory
 * for the scratch) the split test is not made. */
static int inadmissible(idf_refine *h, const model *m, int *partner)
{
    const idf_refine_in *in = &h->in;
    *partner = -1;
    for (int r = 0; r < m->n; r++) {
        double f = idf_pair_f_hz(m->p[r]), z = idf_pair_zeta(m->p[r]);
        if (m->forced[r])
            continue;
        if (idf_rf_is_background(in, m->p[r], 0) ? z < BG_MIN_ZETA : 2.0 * z * f < BW_FLOOR * h->df_hz)
            return r;
        for (int s = 0; s < r; s++)
            if (!m->forced[s] && idf_rf_is_background(in, m->p[r], 0) && idf_rf_is_background(in, m->p[s], 0) &&
                fabs(m->p[r].a - m->p[s].a) <= COINCIDE_TOL * m->p[r].a &&
                fabs(m->p[r].b - m->p[s].b) <= COINCIDE_TOL * m->p[r].b)
                return r;
    }
    int ni = in->nrhs / in->no, n = m->n;
    if (!h->R || idf_mle_residues(h->mle, n, m->p, h->R, NULL, NULL, NULL) != EMA_OK)
        return -1;
    for (int r = 0; r < n; r++)
        for (int s = r + 1; s < n; s++) {
            double fr = idf_pair_f_hz(m->p[r]), fs = idf_pair_f_hz(m->p[s]);
            double gap = fabs(fr - fs);
            double overlap = idf_pair_zeta(m->p[r]) * fr + idf_pair_zeta(m->p[s]) * fs;
            if ((m->forced[r] && m->forced[s]) || idf_rf_is_background(in, m->p[r], 0) ||
                idf_rf_is_background(in, m->p[s], 0) || (gap >= h->df_hz && gap >= overlap))
                continue;
            /* one reference: two poles much closer than their bandwidths are
             * one mode whose frequency differs a little from output to output
             * (the pair fits that as a derivative term), whatever the shapes */
            double narrow = fmin(idf_pair_zeta(m->p[r]) * fr, idf_pair_zeta(m->p[s]) * fs);
            int one = ni == 1 && gap < SPLIT_BW * narrow;
            /* the MAC of the shapes over the outputs, pooled over the
             * references: sum_i |a_i^H b_i|^2 / sum_i |a_i|^2 |b_i|^2 with
             * a_i, b_i the two modes' residues of reference i; 1 when the
             * shapes agree whatever the participations (and with one output) */
            double num = 0.0, den = 0.0;
            for (int i = 0; i < ni; i++) {
                double complex ab = 0.0;
                double aa = 0.0, bb = 0.0;
                for (int o = 0; o < in->no; o++) {
                    size_t j = (size_t)o * ni + i;
                    double complex x = h->R[j * n + r], y = h->R[j * n + s];
                    ab += conj(x) * y, aa += creal(x * conj(x)), bb += creal(y * conj(y));
                }
                num += creal(ab * conj(ab)), den += aa * bb;
            }
            double mac_min = gap < h->df_hz ? SPLIT_MAC : SPLIT_MAC_OVERLAP;
            if (one || (den > 0.0 && num >= mac_min * den)) {
                /* a forced half stays: the other is the one to drop */
                *partner = m->forced[r] || m->forced[s] ? -1 : s;
                return m->forced[r] ? s : r;
            }
        }
    return -1;
}

static model without(const model *m, int r)
{
    model t = *m;
    for (int k = r; k < t.n - 1; k++)
        t.p[k] = t.p[k + 1], t.forced[k] = t.forced[k + 1], t.fixed[k] = t.fixed[k + 1],
        t.anchor[k] = t.anchor[k + 1];
    t.n--;
    return t;
}

/* Drop inadmissible poles one at a time and refit; of a split pair the
 * half whose removal leaves the lower cost goes. */
static void prune(idf_refine *h, model *m)
{
    for (int it = 0; it < IDF_REFINE_MAX && m->n > 1; it++) {
        int partner, r = inadmissible(h, m, &partner);
        if (r < 0)
            return;
        model a = without(m, r);
        idf_rf_optimise(h, &a, ITER_FULL);
        if (partner >= 0) {
            model b = without(m, partner);
            idf_rf_optimise(h, &b, ITER_FULL);
            if (b.cost < a.cost)
                a = b;
        }
        if (!isfinite(a.cost))
            return;
        *m = a;
    }
}

/* Offer background pole pairs to m one at a time while the criterion falls. */
static void add_background(idf_refine *h, model *m)
{
    const idf_refine_in *in = &h->in;
    const double fbg[3] = {0.5 * in->f_lo_hz, sqrt(in->f_lo_hz * in->f_hi_hz), 1.5 * in->f_hi_hz};
    for (int round = 0; round < MAX_BG && m->n < IDF_REFINE_MAX; round++) {
        model best = *m;
        for (int b = 0; b < 3; b++) {
            model t = *m;
            add_pole(&t, pair_fz(fbg[b], BG_ZETA), 0);
            idf_rf_optimise(h, &t, ITER_FULL);
            /* an offered pole that ends as a mode has no support in the
             * stabilisation diagram: it fits model error, not a mode */
            int partner;
            if (t.bic < best.bic && idf_rf_is_background(in, t.p[t.n - 1], 0) &&
                inadmissible(h, &t, &partner) < 0)
                best = t;
        }
        if (!(best.bic < m->bic))
            return;
        *m = best;
    }
}

/* Modes (by frequency) first, then background; h->nmode. */
static void order_poles(idf_refine *h)
{
    model *m = &h->best, t = *m;
    int n = 0;
    h->nmode = 0;
    int at[IDF_REFINE_MAX];
    for (int pass = 0; pass < 2; pass++)
        for (int i = 0; i < t.n; i++)
            if (idf_rf_is_background(&h->in, t.p[i], t.forced[i]) == pass)
                at[n++] = i, h->nmode += !pass;
    for (int i = 1; i < h->nmode; i++)
        for (int k = i; k > 0 && t.p[at[k]].b < t.p[at[k - 1]].b; k--) {
            int x = at[k];
            at[k] = at[k - 1], at[k - 1] = x;
        }
    for (int i = 0; i < t.n; i++)
        m->p[i] = t.p[at[i]], m->forced[i] = t.forced[at[i]], m->fixed[i] = t.fixed[at[i]],
        m->anchor[i] = t.anchor[at[i]];
}

/* The modes' start poles: each start pole to the nearest unclaimed mode. */
static void map_sources(const idf_start_pole *s, int n, idf_refine_out *out)
{
    for (int r = 0; r < out->nmode; r++)
        out->src[r] = -1;
    for (int i = 0; i < n; i++) {
        int best = -1;
        double bd = 0.1;
        for (int r = 0; r < out->nmode; r++) {
            double d = idf_dlambda(out->lam[r], s[i].lam);
            if (out->src[r] < 0 && d < bd)
                bd = d, best = r;
        }
        if (best >= 0)
            out->src[best] = i;
    }
}

/* Search the start sets and background poles for the lowest criterion. */
static ema_status search(idf_refine *h, const idf_start_pole *start, int n, idf_refine_out *out,
                         ema_error *err)
{
    int max_sets = 1 + 3 * n + n * n;
    model *sets = malloc((size_t)max_sets * sizeof *sets);
    if (!sets)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    int ns = start_sets(start, n, sets, max_sets);
    out->nstart = ns;
    for (int i = 0; i < ns; i++) {
        idf_rf_optimise(h, &sets[i], ITER_START);
    }
    /* the best distinct results, each offered background poles */
    model keep[KEEP_BEST];
    int nk = 0;
    for (int k = 0; k < KEEP_BEST; k++) {
        int bi = -1;
        for (int i = 0; i < ns; i++) {
            int dup = 0;
            for (int q = 0; q < nk; q++)
                dup |= same_model(&sets[i], &keep[q]);
            if (!dup && isfinite(sets[i].bic) && (bi < 0 || sets[i].bic < sets[bi].bic))
                bi = i;
        }
        if (bi >= 0)
            keep[nk++] = sets[bi];
    }
    free(sets);
    if (nk == 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "identify: the refinement failed from every start set");
    h->best.bic = INFINITY;
    for (int k = 0; k < nk; k++) {
        idf_rf_optimise(h, &keep[k], ITER_FULL);
        int dup = 0;
        for (int q = 0; q < k; q++)
            dup |= same_model(&keep[k], &keep[q]);
        if (dup)
            continue; /* polished onto an earlier result: its search is done */
        prune(h, &keep[k]);
        add_background(h, &keep[k]);
        prune(h, &keep[k]);
        if (keep[k].bic < h->best.bic)
            h->best = keep[k];
    }
    return isfinite(h->best.bic) ? EMA_OK
                                 : ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                                 "identify: the refinement did not converge");
}

ema_status idf_refine_run(const idf_refine_in *in, const idf_start_pole *start, int n,
                          idf_refine **h_out, idf_refine_out *out, ema_error *err)
{
    *h_out = NULL;
    memset(out, 0, sizeof *out);
    if (n < 1 || n > IDF_REFINE_MAX - MAX_BG - 2)
        return ema_error_set(err, EMA_EARG, NULL, 0, "identify: %d poles to refine", n);
    idf_refine *h = calloc(1, sizeof *h);
    if (!h)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    h->in = *in;
    h->noise_known = in->sigma != NULL;
    h->g = malloc((size_t)in->nl * sizeof *h->g);
    h->c = malloc((size_t)in->nrhs * sizeof *h->c);
    h->R = malloc((size_t)in->nrhs * IDF_REFINE_MAX * sizeof *h->R);
    h->df_hz = INFINITY;
    for (int k = 1; k < in->nl; k++)
        if (in->f_hz[k] > in->f_hz[k - 1])
            h->df_hz = fmin(h->df_hz, in->f_hz[k] - in->f_hz[k - 1]);
    if (!h->g || !h->c || !h->R) {
        idf_refine_free(h);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    }
    if (noise_weights(in, h->g, h->c, err) != EMA_OK) {
        idf_refine_free(h);
        return EMA_ENOMEM;
    }
    h->mle = idf_mle_create(in->nl, in->nrhs, IDF_REFINE_MAX, in->residuals, in->f_hz, in->H, h->g,
                            h->c, in->shift, err);
    ema_status st = h->mle ? search(h, start, n, out, err) : err ? err->code : EMA_ENOMEM;
    if (!st) {
        order_poles(h);
        const model *m = &h->best;
        out->nmode = h->nmode, out->nbg = m->n - h->nmode;
        for (int r = 0; r < m->n; r++) {
            if (r < h->nmode)
                out->lam[r] = idf_pair_lambda(m->p[r]), out->forced[r] = m->forced[r];
            else
                out->bg[r - h->nmode] = m->p[r];
        }
        map_sources(start, n, out);
        out->cost = m->cost, out->bic = m->bic, out->noise_known = in->sigma != NULL;
        out->ndata = idf_mle_ndata(h->mle), out->nparam = idf_mle_nparam(h->mle, m->n);
        double r = 2.0 * m->cost / (double)(out->ndata - out->nparam);
        out->chi2_dof = r;
        h->var_scale = in->sigma ? fmax(1.0, r) : r;
        st = idf_rf_crb(h, out, err);
    }
    if (!st)
        st = idf_rf_bootstrap(h, out, err);
    if (!st)
        st = idf_rf_intervals(h, out, err);
    out->evals = h->mle ? idf_mle_evals(h->mle) : 0;
    if (st) {
        idf_refine_free(h);
        return st;
    }
    *h_out = h;
    return EMA_OK;
}

ema_status idf_refine_residues(idf_refine *h, double complex *R, double *se, double complex *Hs,
                               ema_error *err)
{
    int n = h->best.n, nm = h->nmode, nj = h->in.nrhs;
    double complex *Ra = malloc((size_t)nj * (n ? n : 1) * sizeof *Ra);
    double *sa = malloc((size_t)nj * (n ? n : 1) * sizeof *sa);
    if (!Ra || !sa) {
        free(Ra), free(sa);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (residues)");
    }
    ema_status st = idf_mle_residues(h->mle, n, h->best.p, Ra, Hs, sa, err);
    for (int j = 0; j < nj && !st; j++)
        for (int r = 0; r < nm; r++) {
            if (R)
                R[(size_t)j * nm + r] = Ra[(size_t)j * n + r];
            if (se)
                se[(size_t)j * nm + r] = sa[(size_t)j * n + r] * sqrt(h->var_scale);
        }
    free(Ra), free(sa);
    return st;
}

unsigned idf_refine_drop(idf_refine *h, idf_refine_out *out, const double *drop_hz, int ndrop,
                         double tol)
{
    unsigned hit = 0;
    for (int r = 0; r < out->nmode; r++) {
        double f = idf_pair_f_hz(h->best.p[r]);
        unsigned drop = 0;
        for (int i = 0; i < ndrop; i++)
            if (fabs(f - drop_hz[i]) <= tol * drop_hz[i])
                drop |= 1u << i;
        if (!drop)
            continue;
        hit |= drop;
        /* move pole r behind the modes: the arrays shift down by one */
        idf_pair p = h->best.p[r];
        for (int k = r; k < h->best.n - 1; k++)
            h->best.p[k] = h->best.p[k + 1], h->best.forced[k] = h->best.forced[k + 1],
            h->best.fixed[k] = h->best.fixed[k + 1], h->best.anchor[k] = h->best.anchor[k + 1];
        h->best.p[h->best.n - 1] = p, h->best.forced[h->best.n - 1] = 0;
        h->best.fixed[h->best.n - 1] = 0;
        for (int k = r; k < out->nmode - 1; k++) {
            out->lam[k] = out->lam[k + 1], out->src[k] = out->src[k + 1];
            out->forced[k] = out->forced[k + 1];
            out->se_f_hz[k] = out->se_f_hz[k + 1], out->se_zeta[k] = out->se_zeta[k + 1];
            out->boot_f_hz[k] = out->boot_f_hz[k + 1], out->boot_zeta[k] = out->boot_zeta[k + 1];
            out->int_f_hz[k] = out->int_f_hz[k + 1], out->int_zeta[k] = out->int_zeta[k + 1];
        }
        for (int b = out->nbg; b > 0; b--)
            out->bg[b] = out->bg[b - 1];
        out->bg[0] = p, out->nbg++, out->nmode--, h->nmode--;
        r--;
    }
    return hit;
}
