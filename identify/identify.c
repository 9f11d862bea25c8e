/* identify.c - the identification stage as a library: band selection and
 * checks, LSCF over all orders, clustering, technician overrides, LSFD
 * pruning, pole refinement, final shapes and indicators.
 *
 * Sequence: band lines -> idf_lscf (every order from one build) ->
 * idf_select (classes, clusters, representatives) -> --pick / --drop ->
 * LSFD pruning -> output-error refinement -> --drop again -> final LSFD.
 *
 * Design.  The physical poles come from the clusters of idf_select.c.  Step
 * H of algorithms.md section 3 is done here because it needs the data: the
 * representatives are re-fitted by LSFD (idf_lsfd.c) and, greedily, the mode
 * whose removal raises the mean normalised synthesis error the least is
 * removed while that rise stays below prune_gain (it explains less than that
 * share of the measured FRF energy), as is any mode with MPC < 0.7 and a
 * residue under 1 % of the largest.  --pick modes are exempt.  The final
 * shapes are the LSFD residues (a transmissibility's residue is proportional
 * to the mode shape, see idf_lsfd.c); with several references the dominant
 * singular pair of the [outputs x references] residue matrix gives shape and
 * participation.
 */
#include "identify.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ema_mac.h"
#include "idf_lscf.h"
#include "idf_lsfd.h"
#include "idf_select.h"

/* Fewest band lines worth fitting. */
#define IDF_MIN_LINES 8
/* Step H: a weakly collinear mode with a residue this small relative to the
 * largest is numerical, not physical. */
#define PRUNE_MPC 0.7
#define PRUNE_RES 0.01

struct idf {
    idf_params par;
    int nf, no, ni;
    int nl;                         /* band lines in use */
    double *fb, *wb;                /* [nf] band lines (Hz) and weights */
    double complex *Hb;             /* [no][ni][nf] band data, compact */
    idf_lscf *lscf;
    idf_lsfd *lsfd;
    int npole_max, npole;
    idf_pole *poles;                /* [npole_max] */
    double complex *pshape;         /* [npole_max][no] */
    idf_cluster *cl;                /* [npole_max] */
    int nm_max;
    int *cand;                      /* [nm_max] candidate pole index */
    int *cand_cl;                   /* [nm_max] its cluster or -1 */
    int *cand_forced;               /* [nm_max] */
    double complex *cand_lam;       /* [nm_max] candidate pole (refined), rad/s */
    double *cand_sef, *cand_sez;    /* [nm_max] refinement standard errors of f (Hz), zeta */
    double complex *lam;            /* [nm_max] */
    double complex *R;              /* [no*ni][nm_max] residues */
    double complex *Hs;             /* [no*ni][nf] synthesis */
    double complex *rmat;           /* [no][ni] residue matrix for the SVD */
    double complex *u, *vt;         /* SVD vectors */
    double *sv, *superb;
    idf_result res;
};

idf_params idf_default_params(void)
{
    idf_params p;
    memset(&p, 0, sizeof p);
    p.f_lo_hz = 20.0, p.f_hi_hz = 200.0;
    p.p_min = 2, p.p_max = 120, p.p_step = 2;
    p.tol_f = 0.01, p.tol_zeta = 0.05, p.tol_mac = 0.98;
    p.zeta_max = 0.5;
    p.prune_gain = 0.005;
    p.residuals = IDF_RES_UPPER | IDF_RES_LOWER;
    p.refine = 1;
    p.pick_tol = 0.1;
    return p;
}

static ema_status check_params(const idf_params *p, ema_error *err)
{
    if (!(isfinite(p->f_lo_hz) && isfinite(p->f_hi_hz)) || !(p->f_lo_hz > 0.0) ||
        !(p->f_hi_hz > p->f_lo_hz))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "empty or invalid band [%g, %g] Hz (need 0 < f_lo < f_hi)",
                             p->f_lo_hz, p->f_hi_hz);
    if (p->p_min < 1 || p->p_step < 1 || p->p_max < p->p_min)
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad model orders %d..%d step %d",
                             p->p_min, p->p_max, p->p_step);
    if (!(p->tol_f > 0.0) || !(p->tol_zeta > 0.0) || !(p->tol_mac > 0.0 && p->tol_mac < 1.0) ||
        !(p->zeta_max > 0.0 && p->zeta_max < 1.0) || !(p->prune_gain >= 0.0) ||
        !(p->pick_tol > 0.0))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad stabilisation or selection criteria");
    if (p->npick < 0 || p->npick > IDF_MAX_LIST || p->ndrop < 0 || p->ndrop > IDF_MAX_LIST)
        return ema_error_set(err, EMA_EARG, NULL, 0, "at most %d --pick and --drop values",
                             IDF_MAX_LIST);
    for (int i = 0; i < p->npick; i++)
        if (!(p->pick_hz[i] >= p->f_lo_hz && p->pick_hz[i] <= p->f_hi_hz))
            return ema_error_set(err, EMA_EARG, NULL, 0, "--pick %g Hz is outside the band",
                                 p->pick_hz[i]);
    return EMA_OK;
}

void idf_free(idf *h)
{
    if (!h)
        return;
    idf_lscf_free(h->lscf);
    idf_lsfd_free(h->lsfd);
    free(h->fb), free(h->wb), free(h->Hb), free(h->poles), free(h->pshape), free(h->cl);
    free(h->cand), free(h->cand_cl), free(h->cand_forced), free(h->cand_lam), free(h->cand_sef), free(h->cand_sez), free(h->lam), free(h->R), free(h->Hs);
    free(h->rmat), free(h->u), free(h->vt), free(h->sv), free(h->superb);
    if (h->res.modes)
        free(h->res.modes[0].shape), free(h->res.modes[0].participation);
    free(h->res.modes), free(h->res.automac), free(h->res.stab), free(h->res.frac);
    free(h->res.fit_err), free(h->res.f_line_hz), free(h->res.H_syn);
    free(h);
}

idf *idf_create(int nf, int no, int ni, const idf_params *par, ema_error *err)
{
    if (nf < 1 || no < 1 || ni < 1) {
        ema_error_set(err, EMA_EARG, NULL, 0, "identify: %d lines, %d outputs, %d references",
                      nf, no, ni);
        return NULL;
    }
    if (check_params(par, err))
        return NULL;
    idf *h = calloc(1, sizeof *h);
    if (!h) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
        return NULL;
    }
    h->par = *par, h->nf = nf, h->no = no, h->ni = ni;
    long np = 0;
    for (int p = par->p_min; p <= par->p_max; p += par->p_step)
        np += (long)p * ni / 2 + 1;
    h->npole_max = (int)np;
    h->nm_max = par->p_max * ni / 2 + 1 + IDF_MAX_LIST;
    size_t noi = (size_t)no * ni, nm = (size_t)h->nm_max;
    h->fb = malloc((size_t)nf * sizeof(double));
    h->wb = malloc((size_t)nf * sizeof(double));
    h->Hb = malloc(noi * nf * sizeof(double complex));
    h->poles = malloc((size_t)np * sizeof(idf_pole));
    h->pshape = malloc((size_t)np * no * sizeof(double complex));
    h->cl = malloc((size_t)np * sizeof(idf_cluster));
    h->cand = malloc(nm * sizeof(int));
    h->cand_cl = malloc(nm * sizeof(int));
    h->cand_forced = malloc(nm * sizeof(int));
    h->cand_lam = malloc(nm * sizeof(double complex));
    h->cand_sef = calloc(nm, sizeof(double));
    h->cand_sez = calloc(nm, sizeof(double));
    h->lam = malloc(nm * sizeof(double complex));
    h->R = malloc(noi * nm * sizeof(double complex));
    h->Hs = malloc(noi * nf * sizeof(double complex));
    h->rmat = malloc(noi * sizeof(double complex));
    h->u = malloc((size_t)no * no * sizeof(double complex));
    h->vt = malloc((size_t)ni * ni * sizeof(double complex));
    h->sv = malloc((size_t)(no < ni ? ni : no) * sizeof(double));
    h->superb = malloc((size_t)(no < ni ? ni : no) * sizeof(double));
    idf_result *r = &h->res;
    r->modes = calloc(nm, sizeof(idf_mode));
    r->automac = malloc(nm * nm * sizeof(double));
    r->stab = malloc((size_t)np * sizeof(idf_stab_pole));
    r->frac = malloc((size_t)no * sizeof(double));
    r->fit_err = malloc((size_t)no * sizeof(double));
    r->f_line_hz = malloc((size_t)nf * sizeof(double));
    r->H_syn = malloc(noi * nf * sizeof(double complex));
    double complex *shp = r->modes ? malloc(nm * no * sizeof(double complex)) : NULL;
    double complex *prt = r->modes ? malloc(nm * ni * sizeof(double complex)) : NULL;
    if (r->modes) {
        r->modes[0].shape = shp, r->modes[0].participation = prt;
        for (size_t i = 1; shp && prt && i < nm; i++)
            r->modes[i].shape = shp + i * no, r->modes[i].participation = prt + i * ni;
    }
    if (!h->fb || !h->wb || !h->Hb || !h->poles || !h->pshape || !h->cl || !h->cand ||
        !h->cand_cl || !h->cand_forced || !h->cand_lam || !h->cand_sef || !h->cand_sez || !h->lam || !h->R || !h->Hs || !h->rmat || !h->u ||
        !h->vt || !h->sv || !h->superb || !r->modes || !r->automac || !r->stab || !r->frac ||
        !r->fit_err || !r->f_line_hz || !r->H_syn || !shp || !prt) {
        if (r->modes && (!shp || !prt))
            free(shp), free(prt), r->modes[0].shape = NULL, r->modes[0].participation = NULL;
        idf_free(h);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
        return NULL;
    }
    r->no = no, r->ni = ni;
    h->lscf = idf_lscf_create(nf, no, ni, par->p_max, err);
    if (!h->lscf) {
        idf_free(h);
        return NULL;
    }
    h->lsfd = idf_lsfd_create(nf, (int)noi, h->nm_max, par->residuals, err);
    if (!h->lsfd) {
        idf_free(h);
        return NULL;
    }
    return h;
}

const idf_result *idf_get_result(const idf *h) { return &h->res; }

/* Select the band lines and check the data in them. */
static ema_status take_band(idf *h, const double *f, const double complex *H, const double *w,
                            ema_error *err)
{
    const idf_params *p = &h->par;
    int nf = h->nf, no = h->no, ni = h->ni, nl = 0;
    for (int k = 0; k < nf; k++) {
        if (!isfinite(f[k]))
            return ema_error_set(err, EMA_EDATA, NULL, 0, "frequency of line %d is not finite",
                                 k + 1);
        if (w && !(isfinite(w[k]) && w[k] >= 0.0))
            return ema_error_set(err, EMA_EDATA, NULL, 0, "weight of line %d is not >= 0", k + 1);
        if (f[k] < p->f_lo_hz || f[k] > p->f_hi_hz || (w && w[k] == 0.0))
            continue;
        if (f[k] <= 0.0)
            continue;
        h->fb[nl] = f[k];
        h->wb[nl] = w ? w[k] : 1.0;
        nl++;
    }
    if (nl < IDF_MIN_LINES)
        return ema_error_set(err, EMA_EDATA, NULL, 0,
                             "too few lines in the band [%g, %g] Hz: %d (need %d)", p->f_lo_hz,
                             p->f_hi_hz, nl, IDF_MIN_LINES);
    /* each output's numerator has (p+1) ni real unknowns against 2 nl real equations */
    if ((long)(p->p_max + 1) * ni >= 2L * nl)
        return ema_error_set(err, EMA_ERANGE, NULL, 0,
                             "model order %d is larger than the data allow: it needs more than "
                             "%d band lines, the band [%g, %g] Hz has %d",
                             p->p_max, (p->p_max + 1) * ni / 2, p->f_lo_hz, p->f_hi_hz, nl);
    h->nl = nl;
    for (int o = 0; o < no; o++)
        for (int i = 0; i < ni; i++) {
            const double complex *src = H + ((size_t)o * ni + i) * nf;
            double complex *dst = h->Hb + ((size_t)o * ni + i) * nl;
            int q = 0;
            for (int k = 0; k < nf; k++) {
                if (f[k] < p->f_lo_hz || f[k] > p->f_hi_hz || (w && w[k] == 0.0) || f[k] <= 0.0)
                    continue;
                if (!isfinite(creal(src[k])) || !isfinite(cimag(src[k])))
                    return ema_error_set(err, EMA_EDATA, NULL, 0,
                                         "FRF of output %d, reference %d is not finite at %g Hz",
                                         o + 1, i + 1, f[k]);
                dst[q++] = src[k];
            }
        }
    return EMA_OK;
}

/* Mean over outputs of sum|H - Hs|^2 / sum|H|^2 after an LSFD with the
 * candidates whose mask is set; fills h->R and h->Hs. */
static ema_status lsfd_error(idf *h, int nc, const int *mask, double *e, int *nm_out,
                             ema_error *err)
{
    int nm = 0;
    for (int c = 0; c < nc; c++)
        if (mask[c])
            h->lam[nm++] = h->cand_lam[c];
    ema_status st = idf_lsfd_run(h->lsfd, h->nl, h->fb, h->wb, h->Hb, nm, h->lam, h->R, h->Hs, err);
    if (st)
        return st;
    int nl = h->nl, no = h->no, ni = h->ni;
    double tot = 0.0;
    for (int o = 0; o < no; o++) {
        double num = 0.0, den = 0.0;
        for (int i = 0; i < ni; i++)
            for (int k = 0; k < nl; k++) {
                size_t at = ((size_t)o * ni + i) * nl + k;
                double complex d = h->Hb[at] - h->Hs[at];
                num += h->wb[k] * creal(d * conj(d));
                den += h->wb[k] * creal(h->Hb[at] * conj(h->Hb[at]));
            }
        tot += den > 0.0 ? num / den : 0.0;
    }
    *e = tot / no;
    if (nm_out)
        *nm_out = nm;
    return EMA_OK;
}

/* Index of the candidate nearest f (relative window tol), -1 when none. */
static int nearest_cand(const idf *h, int nc, const int *mask, double f, double tol)
{
    int best = -1;
    double bd = INFINITY;
    for (int c = 0; c < nc; c++) {
        if (mask && !mask[c])
            continue;
        double d = fabs(h->poles[h->cand[c]].f_hz - f) / f;
        if (d <= tol && d < bd)
            bd = d, best = c;
    }
    return best;
}

static int class_rank(char c)
{
    return c == 's' ? 4 : c == 'v' ? 3 : c == 'd' ? 2 : c == 'f' ? 1 : 0;
}

/* --pick: a mode near f is kept; when the selection has none, the largest
 * cluster near f, else the most stable pole near f (highest order on ties). */
static ema_status apply_pick(idf *h, int ncl, int *nc, double f, ema_error *err)
{
    double tol = h->par.pick_tol;
    int c = nearest_cand(h, *nc, NULL, f, tol);
    if (c >= 0) {
        h->cand_forced[c] = 1;
        return EMA_OK;
    }
    int best = -1, bcl = -1;
    for (int k = 0; k < ncl; k++) {
        const idf_pole *pp = &h->poles[h->cl[k].rep];
        if (fabs(pp->f_hz - f) / f > tol)
            continue;
        if (bcl < 0 || h->cl[k].size > h->cl[bcl].size ||
            (h->cl[k].size == h->cl[bcl].size &&
             fabs(pp->f_hz - f) < fabs(h->poles[h->cl[bcl].rep].f_hz - f)))
            bcl = k;
    }
    if (bcl >= 0) {
        best = h->cl[bcl].rep;
    } else {
        for (int i = 0; i < h->npole; i++) {
            const idf_pole *pp = &h->poles[i];
            if (fabs(pp->f_hz - f) / f > tol)
                continue;
            if (best < 0) {
                best = i;
                continue;
            }
            const idf_pole *pb = &h->poles[best];
            int rk = class_rank(pp->cls), rb = class_rank(pb->cls);
            if (rk > rb || (rk == rb && pp->order > pb->order) ||
                (rk == rb && pp->order == pb->order && fabs(pp->f_hz - f) < fabs(pb->f_hz - f)))
                best = i;
        }
    }
    if (best < 0)
        return ema_error_set(err, EMA_EDATA, NULL, 0,
                             "--pick %g Hz: no stable pole within %g %% of it", f, 100.0 * tol);
    if (*nc >= h->nm_max)
        return ema_error_set(err, EMA_ERANGE, NULL, 0, "too many modes for --pick %g Hz", f);
    h->cand[*nc] = best, h->cand_cl[*nc] = bcl, h->cand_forced[*nc] = 1;
    h->cand_lam[*nc] = h->poles[best].lambda;
    h->cand_sef[*nc] = h->cand_sez[*nc] = 0.0;
    (*nc)++;
    return EMA_OK;
}

static ema_status prune(idf *h, int nc, int *mask, ema_error *err)
{
    double e_all;
    int nm;
    ema_status st = lsfd_error(h, nc, mask, &e_all, &nm, err);
    if (st)
        return st;
    for (;;) {
        /* residue-based rule on the current fit */
        double rmax = 0.0;
        for (int j = 0; j < nm; j++) {
            double ss = 0.0;
            for (int o = 0; o < h->no * h->ni; o++)
                ss += creal(h->R[(size_t)o * nm + j] * conj(h->R[(size_t)o * nm + j]));
            rmax = fmax(rmax, sqrt(ss));
        }
        int removed = 0;
        for (int c = 0, j = 0; c < nc; c++) {
            if (!mask[c])
                continue;
            double ss = 0.0;
            for (int o = 0; o < h->no * h->ni; o++)
                ss += creal(h->R[(size_t)o * nm + j] * conj(h->R[(size_t)o * nm + j]));
            if (!h->cand_forced[c] && h->poles[h->cand[c]].mpc < PRUNE_MPC &&
                sqrt(ss) < PRUNE_RES * rmax)
                mask[c] = 0, removed = 1;
            j++;
        }
        if (removed) {
            if ((st = lsfd_error(h, nc, mask, &e_all, &nm, err)))
                return st;
            continue;
        }
        int worst = -1;
        double best_e = INFINITY;
        for (int c = 0; c < nc; c++) {
            if (!mask[c] || h->cand_forced[c])
                continue;
            mask[c] = 0;
            double e;
            st = lsfd_error(h, nc, mask, &e, NULL, err);
            mask[c] = 1;
            if (st)
                return st;
            if (e < best_e)
                best_e = e, worst = c;
        }
        if (worst < 0 || best_e - e_all >= h->par.prune_gain)
            break;
        mask[worst] = 0;
        if ((st = lsfd_error(h, nc, mask, &e_all, &nm, err)))
            return st;
    }
    return EMA_OK;
}

/* Pole refinement (output error).  LSCF is an equation-error estimator:
 * noise on H enters its normal equations quadratically and biases the
 * poles, most for heavily damped modes (at 5 % noise the 137 Hz mode's
 * damping comes out a third low).  The selected poles are therefore refined
 * by variable projection: minimise sum_o c_o^2 sum_k w_k^2 |H_o - Hs_o(lambda)|^2
 * over the poles, the residues being the LSFD solution for each trial set
 * (gsl_multifit_nlinear, trust region, finite-difference Jacobian) on the
 * data's leading singular components (virtual_outputs below).  For
 * white noise on H this is the least-squares output-error estimate, which is
 * consistent.  A refined set is kept only if every pole stays stable, in band,
 * below zeta_max and distinct (two poles converging onto one mean the pair was
 * not resolvable); otherwise the LSCF poles stand.  The Jacobian at the
 * optimum gives standard errors of f and zeta under that white-noise model
 * (measured on the 5-mode tests: the truth lies within 2.3 of them); they do
 * not include model error, which the cluster spread over orders reflects. */
typedef struct {
    idf *h;
    int nm, nv;                 /* poles; virtual outputs */
    double wref;
    const double complex *Hv;   /* [nv][nl] virtual data */
    double complex *Rv, *Hsv;   /* [nv][nm] residues, [nv][nl] synthesis */
    ema_status st;
    ema_error *err;
} refine_ctx;

enum { REFINE_MAX_ITER = 40 };
/* Converged when no pole coordinate moves by more than this (relative):
 * far below the 1e-3 scatter between orders, so finer costs time for nothing. */
#define REFINE_XTOL 1e-6
/* Two refined poles closer than this (relative) have merged. */
#define REFINE_MERGED 1e-3

static int refine_f(const gsl_vector *x, void *params, gsl_vector *fv)
{
    refine_ctx *c = params;
    idf *h = c->h;
    for (int r = 0; r < c->nm; r++)
        h->lam[r] = c->wref * (gsl_vector_get(x, 2 * (size_t)r) + I * gsl_vector_get(x, 2 * (size_t)r + 1));
    ema_status st = idf_lsfd_run_n(h->lsfd, h->nl, c->nv, h->fb, h->wb, c->Hv, c->nm, h->lam, c->Rv,
                                 c->Hsv, c->err);
    if (st) {
        c->st = st;
        return GSL_EFAILED;
    }
    size_t q = 0;
    for (int v = 0; v < c->nv; v++)
        for (int k = 0; k < h->nl; k++) {
            size_t at = (size_t)v * h->nl + k;
            double complex d = h->wb[k] * (c->Hv[at] - c->Hsv[at]);
            gsl_vector_set(fv, q++, creal(d));
            gsl_vector_set(fv, q++, cimag(d));
        }
    return GSL_SUCCESS;
}

/* Virtual outputs for the refinement.  With the residues eliminated, the
 * output-error cost is ||P_A^perp Y||_F^2 for the weighted, real-stacked data
 * Y = [c_o w (Re H_o; Im H_o)] (2nl x no ni), so it depends on Y only through
 * its column space: with Y = U S V^T it equals sum_j s_j^2 ||P^perp u_j||^2.
 * The model A X has rank at most ncol = 2 nm + residual terms, so the ncol
 * leading singular pairs carry the modal content and the rest is noise the
 * model cannot follow; refining on them (s_j u_j as virtual FRFs) costs
 * ncol instead of no ni LSFD right-hand sides. */
static ema_status virtual_outputs(idf *h, int ncol, double complex **Hv_out, int *nv_out,
                                  ema_error *err)
{
    int nl = h->nl, rows = 2 * nl, noi = h->no * h->ni, kmin = rows < noi ? rows : noi;
    int nv = ncol < kmin ? ncol : kmin;
    const double *c = idf_lscf_weights(h->lscf);
    double *Y = malloc((size_t)rows * noi * sizeof *Y), *U = malloc((size_t)rows * kmin * sizeof *U);
    double *sv = malloc((size_t)kmin * sizeof *sv), *sup = malloc((size_t)kmin * sizeof *sup);
    double complex *Hv = malloc((size_t)nv * nl * sizeof *Hv);
    if (!Y || !U || !sv || !sup || !Hv) {
        free(Y), free(U), free(sv), free(sup), free(Hv);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    }
    for (int o = 0; o < h->no; o++)
        for (int i = 0; i < h->ni; i++)
            for (int k = 0; k < nl; k++) {
                size_t oi = (size_t)o * h->ni + i;
                double complex v = c[o] * h->wb[k] * h->Hb[oi * nl + k];
                Y[oi * rows + k] = creal(v), Y[oi * rows + nl + k] = cimag(v);
            }
    lapack_int info = LAPACKE_dgesvd(LAPACK_COL_MAJOR, 'S', 'N', rows, noi, Y, rows, sv, U, rows,
                                     NULL, 1, sup);
    if (info == 0)
        for (int j = 0; j < nv; j++)
            for (int k = 0; k < nl; k++)
                Hv[(size_t)j * nl + k] =
                    sv[j] * (U[(size_t)j * rows + k] + I * U[(size_t)j * rows + nl + k]) / h->wb[k];
    free(Y), free(U), free(sv), free(sup);
    if (info != 0) {
        free(Hv);
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "identify: SVD of the data failed");
    }
    *Hv_out = Hv, *nv_out = nv;
    return EMA_OK;
}

static ema_status refine(idf *h, int nc, const int *mask, ema_error *err)
{
    int nm = 0, *map = malloc((size_t)(nc + 1) * sizeof *map);
    if (!map)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    for (int c = 0; c < nc; c++)
        if (mask[c])
            map[nm++] = c;
    if (nm == 0) {
        free(map);
        return EMA_OK;
    }
    int ncol = 2 * nm + (h->par.residuals & IDF_RES_UPPER ? 2 : 0) +
               (h->par.residuals & IDF_RES_LOWER ? 2 : 0);
    double complex *Hv = NULL;
    int nv = 0;
    ema_status st = virtual_outputs(h, ncol, &Hv, &nv, err);
    if (st) {
        free(map);
        return st;
    }
    double complex *Rv = malloc((size_t)nv * nm * sizeof *Rv), *Hsv = malloc((size_t)nv * h->nl * sizeof *Hsv);
    refine_ctx ctx = {h, nm, nv, 2.0 * M_PI * h->par.f_hi_hz, Hv, Rv, Hsv, EMA_OK, err};
    size_t n = 2 * (size_t)nv * h->nl, np = 2 * (size_t)nm;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    gsl_multifit_nlinear_workspace *w =
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, n, np);
    gsl_vector *x = gsl_vector_alloc(np);
    if (!w || !x || !Rv || !Hsv) {
        gsl_multifit_nlinear_free(w);
        gsl_vector_free(x);
        free(map), free(Hv), free(Rv), free(Hsv);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    }
    for (int r = 0; r < nm; r++) {
        gsl_vector_set(x, 2 * (size_t)r, creal(h->cand_lam[map[r]]) / ctx.wref);
        gsl_vector_set(x, 2 * (size_t)r + 1, cimag(h->cand_lam[map[r]]) / ctx.wref);
    }
    gsl_multifit_nlinear_fdf fdf;
    memset(&fdf, 0, sizeof fdf);
    fdf.f = refine_f;
    fdf.n = n;
    fdf.p = np;
    fdf.params = &ctx;
    gsl_error_handler_t *old = gsl_set_error_handler_off();
    int info = 0, ok = gsl_multifit_nlinear_init(x, &fdf, w) == GSL_SUCCESS;
    if (ok) {
        int gs = gsl_multifit_nlinear_driver(REFINE_MAX_ITER, REFINE_XTOL, 1e-8, 1e-8, NULL, NULL,
                                             &info, w);
        ok = gs == GSL_SUCCESS || gs == GSL_EMAXITER || gs == GSL_ENOPROG;
    }
    gsl_set_error_handler(old);
    st = ctx.st;
    if (ok && !st) {
        const gsl_vector *xf = gsl_multifit_nlinear_position(w);
        for (int r = 0; r < nm && ok; r++) {
            double complex l = ctx.wref * (gsl_vector_get(xf, 2 * (size_t)r) +
                                           I * gsl_vector_get(xf, 2 * (size_t)r + 1));
            double fn = cabs(l) / (2.0 * M_PI), z = -creal(l) / cabs(l);
            ok = cimag(l) > 0.0 && z > 0.0 && z <= h->par.zeta_max && fn >= h->par.f_lo_hz &&
                 fn <= h->par.f_hi_hz;
            h->lam[r] = l;
        }
        for (int a = 0; a < nm && ok; a++)
            for (int b = a + 1; b < nm && ok; b++)
                ok = idf_dlambda(h->lam[a], h->lam[b]) > REFINE_MERGED;
        gsl_matrix *cov = ok ? gsl_matrix_alloc(np, np) : NULL;
        double chi2 = 0.0;
        const gsl_vector *res = gsl_multifit_nlinear_residual(w);
        for (size_t q = 0; q < n; q++)
            chi2 += gsl_vector_get(res, q) * gsl_vector_get(res, q);
        double s2 = n > np ? chi2 / (double)(n - np) : 0.0;
        if (cov && gsl_multifit_nlinear_covar(gsl_multifit_nlinear_jac(w), 0.0, cov) != GSL_SUCCESS)
            gsl_matrix_free(cov), cov = NULL;
        for (int r = 0; r < nm && ok; r++) {
            h->cand_lam[map[r]] = h->lam[r];
            h->cand_sef[map[r]] = h->cand_sez[map[r]] = 0.0;
            if (!cov)
                continue;
            /* first-order propagation of the (sigma, omega_d) covariance to f_n and zeta */
            double complex l = h->lam[r];
            double a = cabs(l), sg = creal(l), om = cimag(l), wr = ctx.wref;
            double gf[2] = {sg / a / (2.0 * M_PI) * wr, om / a / (2.0 * M_PI) * wr};
            double gz[2] = {(-1.0 / a + sg * sg / (a * a * a)) * wr, sg * om / (a * a * a) * wr};
            double vf = 0.0, vz = 0.0;
            for (int u = 0; u < 2; u++)
                for (int v = 0; v < 2; v++) {
                    double c = s2 * gsl_matrix_get(cov, 2 * (size_t)r + u, 2 * (size_t)r + v);
                    vf += gf[u] * c * gf[v], vz += gz[u] * c * gz[v];
                }
            h->cand_sef[map[r]] = sqrt(fmax(0.0, vf));
            h->cand_sez[map[r]] = sqrt(fmax(0.0, vz));
        }
        gsl_matrix_free(cov);
    }
    gsl_multifit_nlinear_free(w);
    gsl_vector_free(x);
    free(map), free(Hv), free(Rv), free(Hsv);
    return st;
}

typedef struct {
    double f;
    int c;
} fkey;

static int by_freq(const void *a, const void *b)
{
    double fa = ((const fkey *)a)->f, fb = ((const fkey *)b)->f;
    return fa < fb ? -1 : fa > fb;
}

/* Final LSFD with the kept candidates (sorted by frequency), shapes and
 * indicators into h->res. */
static ema_status finish(idf *h, int nc, const int *mask, ema_error *err)
{
    int no = h->no, ni = h->ni, nl = h->nl;
    idf_result *r = &h->res;
    fkey *keys = malloc((size_t)(nc + 1) * sizeof *keys);
    int *tmp = malloc(3 * (size_t)(nc + 1) * sizeof *tmp);
    double complex *ltmp = malloc((size_t)(nc + 1) * sizeof *ltmp);
    double *etmp = malloc(2 * (size_t)(nc + 1) * sizeof *etmp);
    if (!keys || !tmp || !ltmp || !etmp) {
        free(keys), free(tmp), free(ltmp), free(etmp);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
    }
    int nm = 0;
    for (int c = 0; c < nc; c++)
        if (mask[c])
            keys[nm].f = cabs(h->cand_lam[c]), keys[nm].c = c, nm++;
    qsort(keys, (size_t)nm, sizeof *keys, by_freq);
    /* the candidate list in frequency order, so the LSFD columns follow it */
    for (int q = 0; q < nm; q++) {
        tmp[q] = h->cand[keys[q].c];
        tmp[nm + q] = h->cand_cl[keys[q].c];
        tmp[2 * nm + q] = h->cand_forced[keys[q].c];
        ltmp[q] = h->cand_lam[keys[q].c];
        etmp[q] = h->cand_sef[keys[q].c], etmp[nm + q] = h->cand_sez[keys[q].c];
    }
    for (int q = 0; q < nm; q++)
        h->cand[q] = tmp[q], h->cand_cl[q] = tmp[nm + q], h->cand_forced[q] = tmp[2 * nm + q],
        h->cand_lam[q] = ltmp[q], h->cand_sef[q] = etmp[q], h->cand_sez[q] = etmp[nm + q];
    for (int q = 0; q <= nm; q++)
        tmp[q] = 1;
    double e;
    ema_status st = lsfd_error(h, nm, tmp, &e, NULL, err);
    free(keys), free(tmp), free(ltmp), free(etmp);
    if (st)
        return st;
    r->nmode = nm;
    for (int q = 0; q < nm; q++) {
        idf_mode *m = &r->modes[q];
        m->lambda = h->cand_lam[q];
        m->freq_hz = cabs(m->lambda) / (2.0 * M_PI);
        m->zeta = -creal(m->lambda) / cabs(m->lambda);
        m->forced = h->cand_forced[q];
        m->se_f_hz = h->cand_sef[q], m->se_zeta = h->cand_sez[q];
        int c = h->cand_cl[q];
        if (c >= 0) {
            m->std_f_hz = h->cl[c].std_f_hz, m->std_zeta = h->cl[c].std_zeta;
            m->min_mac = h->cl[c].min_mac, m->cluster_size = h->cl[c].size;
        } else {
            m->std_f_hz = m->std_zeta = 0.0, m->min_mac = 1.0, m->cluster_size = 1;
        }
        if (ni == 1) {
            for (int o = 0; o < no; o++)
                m->shape[o] = h->R[(size_t)o * nm + q];
            m->participation[0] = 1.0;
        } else {
            /* rank-1 part of the residue matrix: R ~ s u v^H -> shape s u, part. conj(v) */
            for (int o = 0; o < no; o++)
                for (int i = 0; i < ni; i++)
                    h->rmat[(size_t)o * ni + i] = h->R[((size_t)o * ni + i) * nm + q];
            lapack_int info = LAPACKE_zgesvd(LAPACK_ROW_MAJOR, 'S', 'S', no, ni, h->rmat, ni, h->sv,
                                             h->u, no < ni ? no : ni, h->vt, ni, h->superb);
            if (info != 0)
                return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                     "identify: SVD of the residues failed at %g Hz", m->freq_hz);
            int ku = no < ni ? no : ni;
            for (int o = 0; o < no; o++)
                m->shape[o] = h->sv[0] * h->u[(size_t)o * ku];
            for (int i = 0; i < ni; i++)
                m->participation[i] = h->vt[i]; /* row 0 of V^H = conj(v) */
        }
        int imax = 0;
        for (int o = 1; o < no; o++)
            if (cabs(m->shape[o]) > cabs(m->shape[imax]))
                imax = o;
        double complex before = m->shape[imax];
        idf_unit_scale(m->shape, no);
        if (cabs(before) > 0.0) {
            double complex k = m->shape[imax] / before;
            for (int i = 0; i < ni; i++)
                m->participation[i] /= k;
        }
        m->mpc = idf_mpc(m->shape, no);
        m->mpd_deg = idf_mpd_deg(m->shape, no);
    }
    for (int a = 0; a < nm; a++)
        for (int b = 0; b < nm; b++)
            r->automac[(size_t)a * nm + b] = ema_mac(r->modes[a].shape, r->modes[b].shape, no);
    for (int o = 0; o < no; o++) {
        double complex cross = 0.0;
        double hh = 0.0, ss = 0.0, dd = 0.0;
        for (int i = 0; i < ni; i++)
            for (int k = 0; k < nl; k++) {
                size_t at = ((size_t)o * ni + i) * nl + k;
                double complex x = h->Hb[at], y = h->Hs[at];
                cross += conj(x) * y;
                hh += creal(x * conj(x)), ss += creal(y * conj(y));
                dd += creal((x - y) * conj(x - y));
            }
        r->frac[o] = hh > 0.0 && ss > 0.0 ? creal(cross * conj(cross)) / (hh * ss) : 0.0;
        r->fit_err[o] = hh > 0.0 ? dd / hh : 0.0;
    }
    r->nline = nl;
    memcpy(r->f_line_hz, h->fb, (size_t)nl * sizeof(double));
    memcpy(r->H_syn, h->Hs, (size_t)no * ni * nl * sizeof(double complex));
    /* diagram: map clusters to final modes */
    r->nstab = h->npole;
    for (int i = 0; i < h->npole; i++) {
        const idf_pole *pp = &h->poles[i];
        idf_stab_pole *sp = &r->stab[i];
        sp->order = pp->order, sp->freq_hz = pp->f_hz, sp->zeta = pp->zeta, sp->cls = pp->cls;
        sp->mpc = pp->mpc;
        sp->mode = -1, sp->selected = 0;
        for (int q = 0; q < nm; q++) {
            if (h->cand[q] == i)
                sp->mode = q, sp->selected = 1;
            else if (pp->cluster >= 0 && h->cand_cl[q] == pp->cluster)
                sp->mode = q;
        }
    }
    return EMA_OK;
}

/* --drop: every candidate near a drop frequency, or a neighbouring cluster
 * of the same mode would stand in for it. */
static void drop_near(const idf *h, int nc, int *mask)
{
    const idf_params *par = &h->par;
    for (int i = 0; i < par->ndrop; i++)
        for (int c = 0; c < nc; c++) {
            double f = cabs(h->cand_lam[c]) / (2.0 * M_PI);
            if (fabs(f - par->drop_hz[i]) <= par->pick_tol * par->drop_hz[i])
                mask[c] = 0;
        }
}

ema_status idf_run(idf *h, const double *f_hz, const double complex *H, const double *w,
                   ema_error *err)
{
    const idf_params *par = &h->par;
    idf_result *r = &h->res;
    r->nmode = r->nstab = r->nline = 0;
    h->npole = 0;
    ema_status st = take_band(h, f_hz, H, w, err);
    if (st)
        return st;
    for (int k = 1; k < h->nl; k++)
        if (!(h->fb[k] > h->fb[k - 1]))
            return ema_error_set(err, EMA_EDATA, NULL, 0,
                                 "line frequencies do not increase at %g Hz", h->fb[k]);
    if ((st = idf_lscf_build(h->lscf, h->nl, h->fb, h->Hb, h->wb, par->f_hi_hz, err)))
        return st;
    int no = h->no;
    for (int p = par->p_min; p <= par->p_max; p += par->p_step) {
        idf_lscf_poles lp;
        if ((st = idf_lscf_order(h->lscf, p, par->f_lo_hz, par->f_hi_hz, par->zeta_max, &lp, err)))
            return st;
        for (int e = 0; e < lp.n && h->npole < h->npole_max; e++) {
            idf_pole *pp = &h->poles[h->npole];
            double complex *shape = h->pshape + (size_t)h->npole * no;
            memcpy(shape, lp.shape + (size_t)e * no, (size_t)no * sizeof *shape);
            pp->order = p;
            pp->lambda = lp.lambda[e];
            pp->f_hz = cabs(lp.lambda[e]) / (2.0 * M_PI);
            pp->zeta = -creal(lp.lambda[e]) / cabs(lp.lambda[e]);
            pp->mpc = idf_mpc(shape, no);
            pp->mpd_deg = idf_mpd_deg(shape, no);
            pp->shape = shape;
            h->npole++;
        }
    }
    int ncl;
    double dc;
    if ((st = idf_select(h->poles, h->npole, no, par, h->cl, &ncl, &dc, err)))
        return st;
    int nc = 0;
    for (int c = 0; c < ncl && nc < h->nm_max - IDF_MAX_LIST; c++)
        if (h->cl[c].keep)
            h->cand[nc] = h->cl[c].rep, h->cand_cl[nc] = c, h->cand_forced[nc] = 0, nc++;
    for (int c = 0; c < nc; c++)
        h->cand_lam[c] = h->poles[h->cand[c]].lambda, h->cand_sef[c] = h->cand_sez[c] = 0.0;
    for (int i = 0; i < par->npick; i++)
        if ((st = apply_pick(h, ncl, &nc, par->pick_hz[i], err)))
            return st;
    int *mask = malloc((size_t)(nc + 1) * sizeof *mask);
    if (!mask)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
    for (int c = 0; c < nc; c++)
        mask[c] = 1;
    drop_near(h, nc, mask);
    st = prune(h, nc, mask, err);
    if (!st && par->refine) {
        st = refine(h, nc, mask, err);
        /* a refined pole may have moved onto a dropped mode (the data still
         * hold it): the technician's word stands */
        drop_near(h, nc, mask);
    }
    if (!st)
        st = finish(h, nc, mask, err);
    free(mask);
    return st;
}
