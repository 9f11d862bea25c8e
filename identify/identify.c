/* identify.c - the identification stage as a library: band selection and
 * checks, LSCF over all orders, clustering, technician overrides, LSFD
 * pruning, pole refinement, final shapes and indicators.
 *
 * Sequence: band lines -> idf_lscf (every order from one build) ->
 * idf_select (classes, clusters, representatives) -> --pick / --drop ->
 * LSFD pruning -> maximum-likelihood refinement (idf_refine.c: several start
 * sets, background poles, number of poles by BIC) -> final residues.
 *
 * Design.  The candidate poles come from the clusters of idf_select.c.  The
 * pruning is done here because it needs the data: the representatives are
 * re-fitted by LSFD (idf_lsfd.c) and, greedily, the mode whose removal raises
 * the mean normalised synthesis error the least is removed while that rise
 * stays below prune_gain (it explains less than that share of the measured
 * FRF energy), as is any mode with MPC < 0.7 and a residue under 1 % of the
 * largest.  --pick modes are exempt.  The refinement then decides the modes
 * (and background poles) on the likelihood of the measured noise.  The final
 * shapes are the refined model's residues (LSFD ones without the refinement;
 * a transmissibility's residue is proportional to the mode shape, see
 * idf_lsfd.c); with several references the dominant singular pair of the
 * [outputs x references] residue matrix gives shape and participation.
 */
#include "identify.h"

#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ema_mac.h"
#include "idf_lscf.h"
#include "idf_lsfd.h"
#include "idf_refine.h"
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
    double *cand_bf, *cand_bz;      /* [nm_max] bootstrap standard errors of f (Hz), zeta */
    double *cand_if, *cand_iz;      /* [nm_max] 95 % interval half-widths of f (Hz), zeta */
    double complex *lam;            /* [nm_max] */
    double complex *R;              /* [no*ni][nm_max] residues */
    double complex *Hs;             /* [no*ni][nf] synthesis */
    double complex *rmat;           /* [no][ni] residue matrix for the SVD */
    double complex *u, *vt;         /* SVD vectors */
    double *sv, *superb;
    int *kb;                        /* [nf] full-line index of each band line */
    double *rse;                    /* [no*ni][nm_max] residue standard errors (refined) */
    const double *sigma;            /* caller's noise [no][ni][nf], or NULL */
    double sigma_dof;
    int nrep;                       /* caller's repeats: Hrep [no][ni][nrep][nf] */
    const int *nrep_of;
    const double complex *Hrep;
    const double *tau_s;            /* caller's window time constants [no], or NULL */
    double shift_mean;              /* mean window decay 1/tau over the FRFs, 1/s */
    idf_refine *rf;                 /* the refinement of this run, or NULL */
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
    free(h->cand), free(h->cand_cl), free(h->cand_forced), free(h->cand_lam), free(h->cand_sef), free(h->cand_sez), free(h->cand_bf), free(h->cand_bz), free(h->cand_if), free(h->cand_iz), free(h->lam), free(h->R), free(h->Hs);
    free(h->rmat), free(h->u), free(h->vt), free(h->sv), free(h->superb), free(h->kb);
    free(h->rse);
    idf_refine_free(h->rf);
    if (h->res.modes)
        free(h->res.modes[0].shape), free(h->res.modes[0].participation),
            free(h->res.modes[0].shape_se);
    free(h->res.modes), free(h->res.automac), free(h->res.stab), free(h->res.frac), free(h->res.bg);
    free(h->res.fit_err), free(h->res.f_line_hz), free(h->res.H_syn);
    free(h);
}

static idf *idf_new(int nf, int no, int ni, const idf_params *par, ema_error *err)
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
    h->cand_bf = calloc(nm, sizeof(double));
    h->cand_bz = calloc(nm, sizeof(double));
    h->cand_if = calloc(nm, sizeof(double)), h->cand_iz = calloc(nm, sizeof(double));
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
    r->stab = malloc(((size_t)np + IDF_REFINE_MAX) * sizeof(idf_stab_pole));
    r->bg = malloc(IDF_REFINE_MAX * sizeof(idf_background));
    h->kb = malloc((size_t)nf * sizeof(int));
    h->rse = malloc(noi * nm * sizeof(double));
    r->frac = malloc((size_t)no * sizeof(double));
    r->fit_err = malloc((size_t)no * sizeof(double));
    r->f_line_hz = malloc((size_t)nf * sizeof(double));
    r->H_syn = malloc(noi * nf * sizeof(double complex));
    double complex *shp = r->modes ? malloc(nm * no * sizeof(double complex)) : NULL;
    double complex *prt = r->modes ? malloc(nm * ni * sizeof(double complex)) : NULL;
    double *sse = r->modes ? calloc(nm * no, sizeof(double)) : NULL;
    if (r->modes) {
        r->modes[0].shape = shp, r->modes[0].participation = prt, r->modes[0].shape_se = sse;
        for (size_t i = 1; shp && prt && sse && i < nm; i++)
            r->modes[i].shape = shp + i * no, r->modes[i].participation = prt + i * ni,
            r->modes[i].shape_se = sse + i * no;
    }
    if (!h->fb || !h->wb || !h->Hb || !h->poles || !h->pshape || !h->cl || !h->cand ||
        !h->cand_cl || !h->cand_forced || !h->cand_lam || !h->cand_sef || !h->cand_sez || !h->cand_bf || !h->cand_bz || !h->cand_if || !h->cand_iz || !h->lam || !h->R || !h->Hs || !h->rmat || !h->u ||
        !h->vt || !h->sv || !h->superb || !r->modes || !r->automac || !r->stab || !r->frac ||
        !r->fit_err || !r->f_line_hz || !r->H_syn || !shp || !prt || !sse || !r->bg || !h->kb ||
        !h->rse) {
        if (r->modes && (!shp || !prt || !sse))
            free(shp), free(prt), free(sse), r->modes[0].shape = NULL,
                                             r->modes[0].participation = NULL,
                                             r->modes[0].shape_se = NULL;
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

/* The one constructor shape: status returned, object through out (NULL on
 * failure), the reason in err. */
ema_status idf_create(int nf, int no, int ni, const idf_params *par, idf **out, ema_error *err)
{
    ema_error local, *e = ema_error_use(err, &local);
    *out = idf_new(nf, no, ni, par, e);
    return ema_created(*out, e);
}

const idf_result *idf_get_result(const idf *h) { return &h->res; }

ema_status idf_set_noise(idf *h, const double *sigma, double dof, ema_error *err)
{
    if (sigma && !(dof > 0.0))
        return ema_error_set(err, EMA_EARG, NULL, 0, "identify: noise with %g degrees of freedom",
                             dof);
    h->sigma = sigma, h->sigma_dof = dof;
    return EMA_OK;
}

ema_status idf_set_repeats(idf *h, int nrep, const int *nrep_of, const double complex *Hrep,
                           ema_error *err)
{
    if (nrep < 0 || (nrep > 0 && (!nrep_of || !Hrep)))
        return ema_error_set(err, EMA_EARG, NULL, 0, "identify: %d repeats without data", nrep);
    for (int o = 0; o < h->no && nrep > 0; o++)
        if (nrep_of[o] < 0 || nrep_of[o] > nrep)
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "identify: output %d has %d of %d repeats", o + 1, nrep_of[o],
                                 nrep);
    h->nrep = nrep, h->nrep_of = nrep_of, h->Hrep = Hrep;
    return EMA_OK;
}

ema_status idf_set_window(idf *h, const double *tau_s, ema_error *err)
{
    for (int o = 0; tau_s && o < h->no; o++)
        if (!(tau_s[o] >= 0.0) || !isfinite(tau_s[o]))
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "identify: window time constant %g s of output %d", tau_s[o],
                                 o + 1);
    h->tau_s = tau_s;
    return EMA_OK;
}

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
        h->kb[nl] = k;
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

/* Window decay of each FRF (1/tau of its output), with values within
 * WINDOW_POOL of each other pooled to their mean so the refinement needs
 * few bases; returns the mean over the FRFs (the LSCF poles' correction). */
#define WINDOW_POOL 0.01
static double window_shifts(const idf *h, double *shift)
{
    int nj = h->no * h->ni;
    double mean = 0.0;
    for (int j = 0; j < nj; j++) {
        double t = h->tau_s ? h->tau_s[j / h->ni] : 0.0;
        shift[j] = t > 0.0 ? 1.0 / t : 0.0;
    }
    for (int j = 0; j < nj; j++) {
        double s = 0.0;
        int n = 0;
        for (int q = 0; q < nj; q++)
            if (fabs(shift[q] - shift[j]) <= WINDOW_POOL * shift[j])
                s += shift[q], n++;
        mean += shift[j];
        shift[j] = n ? s / n : shift[j];
    }
    return mean / nj;
}

/* The refinement's start poles: the kept candidates (window-corrected) and
 * their clusters' poles at the lowest and highest order. */
static int start_poles(const idf *h, int nc, const int *mask, idf_start_pole *sp, int *from)
{
    int n = 0;
    for (int c = 0; c < nc; c++) {
        if (!mask[c])
            continue;
        idf_start_pole *s = &sp[n];
        s->lam = h->cand_lam[c] + h->shift_mean, s->forced = h->cand_forced[c], s->nalt = 0;
        int lo = -1, hi = -1;
        for (int i = 0; h->cand_cl[c] >= 0 && i < h->npole; i++)
            if (h->poles[i].cluster == h->cand_cl[c]) {
                if (lo < 0 || h->poles[i].order < h->poles[lo].order)
                    lo = i;
                if (hi < 0 || h->poles[i].order > h->poles[hi].order)
                    hi = i;
            }
        if (lo >= 0)
            s->alt[s->nalt++] = h->poles[lo].lambda + h->shift_mean;
        if (hi >= 0 && hi != lo)
            s->alt[s->nalt++] = h->poles[hi].lambda + h->shift_mean;
        from[n++] = c;
    }
    return n;
}

/* Band copies of the caller's noise and repeats for the refinement. */
static ema_status band_inputs(const idf *h, double **sig, double complex **Hr, ema_error *err)
{
    int nl = h->nl, nj = h->no * h->ni, nf = h->nf;
    *sig = NULL, *Hr = NULL;
    if (h->sigma && !(*sig = malloc((size_t)nj * nl * sizeof **sig)))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    if (h->nrep > 0 && !(*Hr = malloc((size_t)nj * h->nrep * nl * sizeof **Hr)))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (refinement)");
    for (int j = 0; j < nj; j++)
        for (int k = 0; k < nl; k++) {
            if (*sig)
                (*sig)[(size_t)j * nl + k] = h->sigma[(size_t)j * nf + h->kb[k]];
            for (int r = 0; r < h->nrep; r++)
                (*Hr)[((size_t)j * h->nrep + r) * nl + k] =
                    h->Hrep[((size_t)j * h->nrep + r) * nf + h->kb[k]];
        }
    return EMA_OK;
}

/* The maximum-likelihood refinement (idf_refine.c): replaces the kept
 * candidates by the refined modes (the background poles go to the result)
 * and keeps the fit in h->rf for the final residues. */
static ema_status refine(idf *h, int *nc, int *mask, ema_error *err)
{
    int nj = h->no * h->ni, n = 0;
    idf_start_pole *sp = malloc((size_t)(*nc + 1) * sizeof *sp);
    int *from = malloc((size_t)(*nc + 1) * sizeof *from);
    double *shift = malloc((size_t)nj * sizeof *shift), *sig = NULL;
    double complex *Hr = NULL;
    idf_refine_out *out = malloc(sizeof *out);
    ema_status st = sp && from && shift && out ? band_inputs(h, &sig, &Hr, err)
                                               : ema_error_set(err, EMA_ENOMEM, NULL, 0,
                                                               "identify: out of memory");
    if (!st && (n = start_poles(h, *nc, mask, sp, from)) > 0) {
        window_shifts(h, shift);
        idf_refine_in in = {h->nl, nj, h->no, h->fb, h->Hb, sig, h->sigma_dof, shift, h->nrep,
                            h->nrep_of, Hr, h->par.f_lo_hz, h->par.f_hi_hz, h->par.zeta_max,
                            h->par.pick_tol, h->par.residuals, 0x5eed};
        st = idf_refine_run(&in, sp, n, &h->rf, out, err);
        if (st == EMA_ENUMERIC) /* no start reached a finite likelihood: unrefined modes */
            ema_error_clear(err), st = EMA_OK, n = 0, h->res.refine_failed = 1;
    }
    if (!st && n > 0) {
        h->res.drop_hit |= idf_refine_drop(h->rf, out, h->par.drop_hz, h->par.ndrop, h->par.pick_tol);
        int *old = malloc(3 * (size_t)(*nc + 1) * sizeof *old);
        if (!old || out->nmode > h->nm_max) {
            free(old);
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
        } else {
            for (int c = 0; c < *nc; c++)
                old[c] = h->cand[c], old[*nc + c] = h->cand_cl[c];
            for (int q = 0; q < out->nmode; q++) {
                int c = out->src[q] >= 0 ? from[out->src[q]] : -1;
                h->cand[q] = c >= 0 ? old[c] : -1, h->cand_cl[q] = c >= 0 ? old[*nc + c] : -1;
                h->cand_forced[q] = out->forced[q], h->cand_lam[q] = out->lam[q];
                h->cand_sef[q] = out->se_f_hz[q], h->cand_sez[q] = out->se_zeta[q];
                h->cand_bf[q] = out->boot_f_hz[q], h->cand_bz[q] = out->boot_zeta[q];
                h->cand_if[q] = out->int_f_hz[q], h->cand_iz[q] = out->int_zeta[q];
                mask[q] = 1;
            }
            *nc = out->nmode;
            free(old);
            idf_result *r = &h->res;
            r->nbg = out->nbg;
            for (int b = 0; b < out->nbg; b++)
                r->bg[b] = (idf_background){idf_pair_f_hz(out->bg[b]), idf_pair_zeta(out->bg[b]),
                                            out->bg[b].a, out->bg[b].b};
            r->refinement = (idf_refinement){1, out->noise_known, out->cost, out->chi2_dof,
                                             out->bic, out->ndata, out->nparam, out->evals,
                                             out->nstart, out->nboot, !out->noise_known,
                                             out->interval, out->ngroup};
        }
    }
    free(sp), free(from), free(shift), free(sig), free(Hr), free(out);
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

/* The kept candidates in frequency order (so the LSFD columns follow it)
 * and their residues into h->R, h->Hs: from the refinement when it ran,
 * else by LSFD.  Returns the number of modes in *nm. */
static ema_status final_residues(idf *h, int nc, const int *mask, int *nm_out, ema_error *err)
{
    if (h->rf) {
        *nm_out = nc;
        return idf_refine_residues(h->rf, h->R, h->rse, h->Hs, err);
    }
    fkey *keys = malloc((size_t)(nc + 1) * sizeof *keys);
    int *tmp = malloc(3 * (size_t)(nc + 1) * sizeof *tmp);
    double complex *ltmp = malloc((size_t)(nc + 1) * sizeof *ltmp);
    if (!keys || !tmp || !ltmp) {
        free(keys), free(tmp), free(ltmp);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
    }
    int nm = 0;
    for (int c = 0; c < nc; c++)
        if (mask[c])
            keys[nm].f = cabs(h->cand_lam[c]), keys[nm].c = c, nm++;
    qsort(keys, (size_t)nm, sizeof *keys, by_freq);
    for (int q = 0; q < nm; q++) {
        tmp[q] = h->cand[keys[q].c];
        tmp[nm + q] = h->cand_cl[keys[q].c];
        tmp[2 * nm + q] = h->cand_forced[keys[q].c];
        ltmp[q] = h->cand_lam[keys[q].c];
    }
    for (int q = 0; q < nm; q++) {
        h->cand[q] = tmp[q], h->cand_cl[q] = tmp[nm + q], h->cand_forced[q] = tmp[2 * nm + q];
        h->cand_lam[q] = ltmp[q];
        h->cand_sef[q] = h->cand_sez[q] = h->cand_bf[q] = h->cand_bz[q] = 0.0;
        h->cand_if[q] = h->cand_iz[q] = 0.0;
    }
    for (int q = 0; q <= nm; q++)
        tmp[q] = 1;
    double e;
    ema_status st = lsfd_error(h, nm, tmp, &e, NULL, err);
    free(keys), free(tmp), free(ltmp);
    *nm_out = nm;
    return st;
}

/* Shape (and participation, shape standard errors) of mode q of nm from
 * the residues: for one reference the residues themselves, for several the
 * rank-1 part of the [outputs x references] residue matrix, R ~ s u v^H ->
 * shape s u, participation conj(v); then unit scaling. */
static ema_status mode_shape(idf *h, int q, int nm, idf_mode *m, ema_error *err)
{
    int no = h->no, ni = h->ni;
    if (ni == 1) {
        for (int o = 0; o < no; o++)
            m->shape[o] = h->R[(size_t)o * nm + q];
        m->participation[0] = 1.0;
    } else {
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
    double scale = cabs(before) > 0.0 ? 1.0 / cabs(before) : 0.0;
    if (cabs(before) > 0.0) {
        double complex k = m->shape[imax] / before;
        for (int i = 0; i < ni; i++)
            m->participation[i] /= k;
    }
    /* the residues' errors through the same projection onto v and scale */
    for (int o = 0; o < no; o++) {
        double v = 0.0;
        for (int i = 0; h->rf && i < ni; i++) {
            double s = h->rse[((size_t)o * ni + i) * nm + q];
            double vi = ni == 1 ? 1.0 : cabs(h->vt[i]);
            v += s * s * vi * vi;
        }
        m->shape_se[o] = sqrt(v) * scale;
    }
    m->mpc = idf_mpc(m->shape, no);
    m->mpd_deg = idf_mpd_deg(m->shape, no);
    return EMA_OK;
}

/* Correlation and error of synthesis and data per output, the lines. */
static void fit_figures(idf *h)
{
    int no = h->no, ni = h->ni, nl = h->nl;
    idf_result *r = &h->res;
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
}

/* The diagram: PolyMAX poles (window-corrected like the modes) mapped to
 * the final modes through their clusters, then the refined poles at order
 * p_max + p_step: class 'm' for a mode, 'b' for a background pole. */
static void stab_diagram(idf *h, int nm)
{
    idf_result *r = &h->res;
    r->nstab = 0;
    for (int i = 0; i < h->npole; i++) {
        const idf_pole *pp = &h->poles[i];
        idf_stab_pole *sp = &r->stab[r->nstab++];
        double complex l = pp->lambda + h->shift_mean;
        sp->order = pp->order, sp->cls = pp->cls, sp->mpc = pp->mpc;
        sp->freq_hz = cabs(l) / (2.0 * M_PI), sp->zeta = -creal(l) / cabs(l);
        sp->mode = -1, sp->selected = 0;
        for (int q = 0; q < nm; q++) {
            if (h->cand[q] == i)
                sp->mode = q, sp->selected = 1;
            else if (pp->cluster >= 0 && h->cand_cl[q] == pp->cluster)
                sp->mode = q;
        }
    }
    if (!h->rf)
        return;
    int top = h->par.p_max + h->par.p_step;
    for (int q = 0; q < nm; q++)
        r->stab[r->nstab++] = (idf_stab_pole){.order = top, .freq_hz = r->modes[q].freq_hz,
                                              .zeta = r->modes[q].zeta, .cls = 'm', .mode = q,
                                              .selected = 0, .mpc = r->modes[q].mpc};
    for (int b = 0; b < r->nbg && r->bg[b].zeta < 1.0; b++)
        r->stab[r->nstab++] = (idf_stab_pole){.order = top, .freq_hz = r->bg[b].freq_hz,
                                              .zeta = r->bg[b].zeta, .cls = 'b', .mode = -1,
                                              .selected = 0, .mpc = 0.0};
}

/* Final residues, shapes and indicators into h->res. */
static ema_status finish(idf *h, int nc, const int *mask, ema_error *err)
{
    idf_result *r = &h->res;
    int nm = 0;
    ema_status st = final_residues(h, nc, mask, &nm, err);
    if (st)
        return st;
    r->nmode = nm;
    for (int q = 0; q < nm; q++) {
        idf_mode *m = &r->modes[q];
        m->lambda = h->cand_lam[q] + (h->rf ? 0.0 : h->shift_mean);
        m->freq_hz = cabs(m->lambda) / (2.0 * M_PI);
        m->zeta = -creal(m->lambda) / cabs(m->lambda);
        m->forced = h->cand_forced[q];
        m->se_f_hz = h->cand_sef[q], m->se_zeta = h->cand_sez[q];
        m->boot_f_hz = h->cand_bf[q], m->boot_zeta = h->cand_bz[q];
        m->int_f_hz = h->cand_if[q], m->int_zeta = h->cand_iz[q];
        int c = h->cand_cl[q];
        if (c >= 0) {
            m->std_f_hz = h->cl[c].std_f_hz, m->std_zeta = h->cl[c].std_zeta;
            m->min_mac = h->cl[c].min_mac, m->cluster_size = h->cl[c].size;
        } else {
            m->std_f_hz = m->std_zeta = 0.0, m->min_mac = 1.0, m->cluster_size = 0;
        }
        if ((st = mode_shape(h, q, nm, m, err)))
            return st;
    }
    for (int a = 0; a < nm; a++)
        for (int b = 0; b < nm; b++)
            r->automac[(size_t)a * nm + b] = ema_mac(r->modes[a].shape, r->modes[b].shape, h->no);
    fit_figures(h);
    r->window_tau_s = h->shift_mean > 0.0 ? 1.0 / h->shift_mean : 0.0;
    stab_diagram(h, nm);
    return EMA_OK;
}

/* Unrefined, a pole the exponential window alone damped is no mode. */
static void drop_undamped(const idf *h, int nc, int *mask)
{
    for (int c = 0; c < nc; c++)
        mask[c] = mask[c] && creal(h->cand_lam[c] + h->shift_mean) < 0.0;
}

/* --drop: every candidate near a drop frequency (a nearby cluster of the mode would stand in) */
static void drop_near(idf *h, int nc, int *mask)
{
    const idf_params *par = &h->par;
    for (int i = 0; i < par->ndrop; i++)
        for (int c = 0; c < nc; c++) {
            double f = cabs(h->cand_lam[c]) / (2.0 * M_PI);
            if (fabs(f - par->drop_hz[i]) <= par->pick_tol * par->drop_hz[i])
                mask[c] = 0, h->res.drop_hit |= 1u << i;
        }
}

ema_status idf_run(idf *h, const double *f_hz, const double complex *H, const double *w,
                   ema_error *err)
{
    const idf_params *par = &h->par;
    idf_result *r = &h->res;
    r->nmode = r->nstab = r->nline = r->nbg = 0, r->drop_hit = 0;
    memset(&r->refinement, 0, sizeof r->refinement);
    h->npole = 0;
    idf_refine_free(h->rf);
    h->rf = NULL;
    h->shift_mean = 0.0;
    for (int o = 0; h->tau_s && o < h->no; o++)
        h->shift_mean += h->tau_s[o] > 0.0 ? 1.0 / (h->tau_s[o] * h->no) : 0.0;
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
    int *mask = malloc((size_t)h->nm_max * sizeof *mask);
    if (!mask)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory");
    for (int c = 0; c < nc; c++)
        mask[c] = 1;
    drop_near(h, nc, mask);
    st = prune(h, nc, mask, err);
    if (!st && par->refine)
        st = refine(h, &nc, mask, err);
    if (!st && !h->rf)
        drop_undamped(h, nc, mask);
    st = st ? st : finish(h, nc, mask, err);
    free(mask);
    return st;
}
