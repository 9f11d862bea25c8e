/* idf_select.c - stabilisation diagram classes and automatic selection of
 * physical poles without per-data-set thresholds.
 *
 * Design (docs/algorithms.md section 3, after Reynders, Houbrechts & De Roeck,
 * MSSP 2012, as pyOMA2 implements it; code written from the description):
 *  C. Each order's poles are matched one-to-one to the previous order's
 *     (closest pair first by d_lambda = |l_i - l_j|/max|l|) and classed
 *     'o' / 'f' / 'd' / 'v' / 's' with the stated tolerances.
 *  D. Stage 1, soft validation: features [d_lambda, d_f, d_zeta, 1 - MAC,
 *     1 - MPC, MPD/90] (the first four to the matched pole, 1 when none),
 *     each column scaled to [0, 1]; 2-means with centroids started at the
 *     column minima and maxima; the cluster of the minima is kept.
 *  E. Stage 2: average-linkage agglomeration of the kept poles with
 *     d_ij = d_lambda(i, j) + 1 - MAC(phi_i, phi_j), by the nearest-neighbour
 *     chain (O(n^2)); the tree is cut at d_c = mean + 2 std of the kept
 *     poles' own (d_lambda + d_phi) to their previous-order match, i.e. the
 *     scatter a physical pole shows between orders sets the cut.  Average
 *     linkage is monotone, so the clusters at d_c are the components joined
 *     by merges of height <= d_c.
 *  F. Stage 3: at most one pole per order per cluster (the one nearest the
 *     medoid); clusters of one pole are noise.  Representative: the medoid
 *     (least summed distance); the members' spread is the uncertainty.
 *     The recipe's 2-means on cluster sizes is deliberately not used: on the
 *     5-mode test at 5 % noise it discarded the heavily damped 37.65 Hz mode,
 *     which stabilises in only 23 of 60 orders against 55 for the light
 *     modes.  Size says how easy a mode is to see, not whether it is real;
 *     the LSFD test of step H (identify.c) decides that from the data.
 *  G. Duplicates: clusters whose medoids are closer than d_c and have
 *     MAC > DUP_MAC are merged into the larger; close modes with different
 *     shapes stay apart.
 * The LSFD-based pruning (step H) needs the data and lives in identify.c.
 */
#include "idf_select.h"

#include "ema_mac.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Shapes this similar with poles closer than d_c describe the same mode. */
#define DUP_MAC 0.9
/* Lloyd iterations for the 2-means steps (they converge in a handful). */
#define KMEANS_ITER 50
enum { NFEAT = 6 };

double idf_dlambda(double complex a, double complex b)
{
    double m = fmax(cabs(a), cabs(b));
    return m > 0.0 ? cabs(a - b) / m : 0.0;
}

static int find_root(int *parent, int i)
{
    while (parent[i] != i)
        i = parent[i] = parent[parent[i]];
    return i;
}

/* 1-D or k-D 2-means started at c0 (low) and c1 (high); label 0/1 per row. */
static void two_means(const double *x, int n, int dim, double *c0, double *c1, int *label)
{
    for (int i = 0; i < n; i++)
        label[i] = -1;
    for (int it = 0; it < KMEANS_ITER; it++) {
        int changed = 0;
        for (int i = 0; i < n; i++) {
            double d0 = 0.0, d1 = 0.0;
            for (int k = 0; k < dim; k++) {
                double a = x[(size_t)i * dim + k] - c0[k], b = x[(size_t)i * dim + k] - c1[k];
                d0 += a * a, d1 += b * b;
            }
            int l = d1 < d0 ? 1 : 0;
            if (l != label[i])
                label[i] = l, changed = 1;
        }
        if (!changed)
            break;
        double s0[NFEAT] = {0}, s1[NFEAT] = {0};
        int n0 = 0, n1 = 0;
        for (int i = 0; i < n; i++) {
            double *sum = label[i] ? s1 : s0;
            for (int k = 0; k < dim; k++)
                sum[k] += x[(size_t)i * dim + k];
            label[i] ? n1++ : n0++;
        }
        for (int k = 0; k < dim; k++) {
            if (n0)
                c0[k] = s0[k] / n0;
            if (n1)
                c1[k] = s1[k] / n1;
        }
    }
}

/* Stage C: classes and nearest-match features.  feat: [n][NFEAT]. */
static ema_status classify(idf_pole *p, int n, int no, const idf_params *par,
                           const double complex *u, double *feat, ema_error *err)
{
    int *used = calloc((size_t)n, sizeof(int)), *match = malloc((size_t)n * sizeof(int));
    if (!used || !match) {
        free(used), free(match);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "select: out of memory");
    }
    for (int i = 0; i < n; i++)
        match[i] = -1;
    int prev0 = 0, prev1 = 0; /* previous order's pole range [prev0, prev1) */
    for (int a0 = 0; a0 < n;) {
        int a1 = a0;
        while (a1 < n && p[a1].order == p[a0].order)
            a1++;
        /* closest pair first, both removed, until one side runs out */
        for (;;) {
            double best = INFINITY;
            int bi = -1, bj = -1;
            for (int i = a0; i < a1; i++) {
                if (match[i] >= 0)
                    continue;
                for (int j = prev0; j < prev1; j++) {
                    if (used[j])
                        continue;
                    double d = idf_dlambda(p[i].lambda, p[j].lambda);
                    if (d < best)
                        best = d, bi = i, bj = j;
                }
            }
            if (bi < 0)
                break;
            match[bi] = bj, used[bj] = 1;
        }
        prev0 = a0, prev1 = a1;
        a0 = a1;
    }
    for (int i = 0; i < n; i++) {
        double *x = feat + (size_t)i * NFEAT;
        int j = p[i].match = match[i];
        if (j < 0) {
            x[0] = x[1] = x[2] = x[3] = 1.0;
            p[i].cls = 'o';
        } else {
            x[0] = fmin(1.0, idf_dlambda(p[i].lambda, p[j].lambda));
            x[1] = fmin(1.0, fabs(p[i].f_hz - p[j].f_hz) / p[j].f_hz);
            x[2] = fmin(1.0, fabs(p[i].zeta - p[j].zeta) / p[j].zeta);
            x[3] = fmin(1.0, fmax(0.0, 1.0 - ema_mac(u + (size_t)i * no, u + (size_t)j * no, no)));
            int sf = x[1] < par->tol_f, sz = x[2] < par->tol_zeta, sv = 1.0 - x[3] > par->tol_mac;
            p[i].cls = !sf ? 'o' : sz && sv ? 's' : sv ? 'v' : sz ? 'd' : 'f';
        }
        x[4] = 1.0 - p[i].mpc;
        x[5] = p[i].mpd_deg / 90.0;
    }
    free(used), free(match);
    return EMA_OK;
}

/* Stage 1, soft validation: two-means on the normalised features; the
 * poles of the "physical" group with a match at the previous order go to
 * idx[0..nk).  Returns nk; *dc the data-driven linkage cut-off. */
static int soft_validate(idf_pole *p, int n, double *feat, int *label, int *idx, double *dc)
{
    double lo[NFEAT], hi[NFEAT];
    for (int k = 0; k < NFEAT; k++) {
        lo[k] = INFINITY, hi[k] = -INFINITY;
        for (int i = 0; i < n; i++)
            lo[k] = fmin(lo[k], feat[(size_t)i * NFEAT + k]), hi[k] = fmax(hi[k], feat[(size_t)i * NFEAT + k]);
        for (int i = 0; i < n; i++)
            feat[(size_t)i * NFEAT + k] =
                hi[k] > lo[k] ? (feat[(size_t)i * NFEAT + k] - lo[k]) / (hi[k] - lo[k]) : 0.0;
    }
    double c0[NFEAT], c1[NFEAT];
    for (int k = 0; k < NFEAT; k++)
        c0[k] = 0.0, c1[k] = 1.0;
    two_means(feat, n, NFEAT, c0, c1, label);
    int nk = 0;
    double sum = 0.0, sum2 = 0.0;
    for (int i = 0; i < n; i++)
        if (label[i] == 0 && p[i].match >= 0) {
            /* an unmatched pole has no between-order scatter to judge it by */
            p[i].soft_ok = 1;
            idx[nk++] = i;
            double v = feat[(size_t)i * NFEAT + 0] * (hi[0] - lo[0]) + lo[0] +
                       feat[(size_t)i * NFEAT + 3] * (hi[3] - lo[3]) + lo[3];
            sum += v, sum2 += v * v;
        }
    double mean = nk ? sum / nk : 0.0, var = nk ? fmax(0.0, sum2 / nk - mean * mean) : 0.0;
    *dc = mean + 2.0 * sqrt(var);
    return nk;
}

/* Stage 2 workspace: distances D (overwritten by the linkage) and D0 (kept),
 * union-find parent, and scratch, all for nk poles. */
typedef struct {
    int nk;
    double *D, *D0;
    int *parent, *size, *chain, *members, *mlab;
} link_ws;

static void link_free(link_ws *w)
{
    free(w->D), free(w->D0), free(w->parent), free(w->size), free(w->chain), free(w->members);
    free(w->mlab);
}

/* Stage 2: average linkage by nearest-neighbour chain; merges closer than
 * dc join the same component (parent). */
static void link_poles(link_ws *w, double dc)
{
    int nk = w->nk, *parent = w->parent, *size = w->size, *chain = w->chain, *mlab = w->mlab;
    double *D = w->D;
    for (int a = 0; a < nk; a++)
        parent[a] = a, size[a] = 1, mlab[a] = 1; /* mlab: slot active */
    int nactive = nk, top = 0;
    while (nactive > 1) {
        if (top == 0) {
            int a = 0;
            while (!mlab[a])
                a++;
            chain[top++] = a;
        }
        int x = chain[top - 1], prev = top >= 2 ? chain[top - 2] : -1;
        int y = -1;
        double best = INFINITY;
        for (int b = 0; b < nk; b++) {
            if (!mlab[b] || b == x)
                continue;
            double d = D[(size_t)x * nk + b];
            if (d < best || (d == best && b == prev))
                best = d, y = b;
        }
        if (y == prev) {
            top -= 2;
            /* merge slot y into x (Lance-Williams for average linkage) */
            for (int b = 0; b < nk; b++) {
                if (!mlab[b] || b == x || b == y)
                    continue;
                double d = (size[x] * D[(size_t)x * nk + b] + size[y] * D[(size_t)y * nk + b]) /
                           (size[x] + size[y]);
                D[(size_t)x * nk + b] = D[(size_t)b * nk + x] = d;
            }
            size[x] += size[y];
            mlab[y] = 0;
            nactive--;
            if (best <= dc) {
                int rx = find_root(parent, x), ry = find_root(parent, y);
                parent[ry] = rx;
            }
        } else {
            chain[top++] = y;
        }
    }
}

/* Stage 3 for cluster c: medoid, one pole per order, spread into cl[c]. */
static void cluster_stats(idf_pole *p, const int *idx, link_ws *w, const double complex *u, int no,
                          int c, idf_cluster *cl)
{
    int nk = w->nk, nm = 0, *members = w->members;
    const double *D0 = w->D0;
    for (int a = 0; a < nk; a++)
        if (p[idx[a]].cluster == c)
            members[nm++] = a;
    int med = members[0];
    for (int pass = 0; pass < 2; pass++) {
        double bestsum = INFINITY;
        for (int q = 0; q < nm; q++) {
            double s = 0.0;
            for (int r = 0; r < nm; r++)
                s += D0[(size_t)members[q] * nk + members[r]];
            if (s < bestsum)
                bestsum = s, med = members[q];
        }
        if (pass == 1)
            break;
        /* one pole per order: keep the member nearest the medoid */
        int kept = 0;
        for (int q = 0; q < nm; q++) {
            int a = members[q], dup = 0;
            for (int r = 0; r < nm; r++) {
                int b = members[r];
                if (b == a || p[idx[b]].order != p[idx[a]].order)
                    continue;
                double da = D0[(size_t)a * nk + med], db = D0[(size_t)b * nk + med];
                if (db < da || (db == da && b < a))
                    dup = 1;
            }
            if (dup)
                p[idx[a]].cluster = -1; /* removed from the cluster */
            else
                members[kept++] = a;
        }
        nm = kept;
    }
    double mf = 0.0, mz = 0.0, minmac = 1.0;
    for (int q = 0; q < nm; q++)
        mf += p[idx[members[q]]].f_hz, mz += p[idx[members[q]]].zeta;
    mf /= nm, mz /= nm;
    double vf = 0.0, vz = 0.0;
    for (int q = 0; q < nm; q++) {
        const idf_pole *pq = &p[idx[members[q]]];
        vf += (pq->f_hz - mf) * (pq->f_hz - mf), vz += (pq->zeta - mz) * (pq->zeta - mz);
        minmac = fmin(minmac, ema_mac(u + (size_t)idx[members[q]] * no, u + (size_t)idx[med] * no, no));
    }
    cl[c].rep = idx[med];
    cl[c].size = nm;
    cl[c].std_f_hz = nm > 1 ? sqrt(vf / (nm - 1)) : 0.0;
    cl[c].std_zeta = nm > 1 ? sqrt(vz / (nm - 1)) : 0.0;
    cl[c].min_mac = minmac;
    cl[c].keep = nm >= 2;
}

/* G: of two kept clusters with close, collinear representatives the
 * smaller goes. */
static void drop_duplicates(const int *idx, const link_ws *w, const double complex *u, int no,
                            double dc, idf_cluster *cl, int nc)
{
    int nk = w->nk;
    for (int a = 0; a < nc; a++)
        for (int b = 0; b < nc; b++) {
            if (a == b || !cl[a].keep || !cl[b].keep)
                continue;
            int ia = cl[a].rep, ib = cl[b].rep;
            int sa = -1, sb = -1;
            for (int q = 0; q < nk; q++) {
                if (idx[q] == ia)
                    sa = q;
                if (idx[q] == ib)
                    sb = q;
            }
            double mac = ema_mac(u + (size_t)ia * no, u + (size_t)ib * no, no);
            if (w->D0[(size_t)sa * nk + sb] < dc && mac > DUP_MAC) {
                int lose = cl[a].size < cl[b].size || (cl[a].size == cl[b].size && a > b) ? a : b;
                cl[lose].keep = 0;
            }
        }
}

/* Stages 2 and 3 on the nk soft-validated poles idx. */
static ema_status cluster_poles(idf_pole *p, const int *idx, int nk, const double complex *u,
                                int no, double dc, idf_cluster *cl, int *ncl, ema_error *err)
{
    link_ws w = {nk, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
    size_t n2 = (size_t)nk * nk, n1 = (size_t)nk;
    w.D = malloc(n2 * sizeof *w.D), w.D0 = malloc(n2 * sizeof *w.D0);
    w.parent = malloc(n1 * sizeof(int)), w.size = malloc(n1 * sizeof(int));
    w.chain = malloc(n1 * sizeof(int)), w.members = malloc(n1 * sizeof(int));
    w.mlab = malloc(n1 * sizeof(int));
    if (!w.D || !w.D0 || !w.parent || !w.size || !w.chain || !w.members || !w.mlab) {
        link_free(&w);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "select: out of memory for %d poles", nk);
    }
    for (int a = 0; a < nk; a++) {
        w.D[(size_t)a * nk + a] = 0.0;
        for (int b = a + 1; b < nk; b++) {
            int i = idx[a], j = idx[b];
            double d = idf_dlambda(p[i].lambda, p[j].lambda) + 1.0 -
                       ema_mac(u + (size_t)i * no, u + (size_t)j * no, no);
            w.D[(size_t)a * nk + b] = w.D[(size_t)b * nk + a] = d;
        }
    }
    /* the linkage overwrites D; keep the pole-to-pole distances for the medoids */
    memcpy(w.D0, w.D, n2 * sizeof *w.D0);
    link_poles(&w, dc);
    /* components -> clusters */
    int nc = 0;
    for (int a = 0; a < nk; a++)
        w.mlab[a] = -1;
    for (int a = 0; a < nk; a++) {
        int r = find_root(w.parent, a);
        if (w.mlab[r] < 0)
            w.mlab[r] = nc++;
        p[idx[a]].cluster = w.mlab[r];
    }
    for (int c = 0; c < nc; c++)
        cluster_stats(p, idx, &w, u, no, c, cl);
    drop_duplicates(idx, &w, u, no, dc, cl, nc);
    *ncl = nc;
    link_free(&w);
    return EMA_OK;
}

ema_status idf_select(idf_pole *p, int n, int no, const idf_params *par, idf_cluster *cl,
                      int *ncl, double *dc_out, ema_error *err)
{
    *ncl = 0;
    *dc_out = 0.0;
    for (int i = 0; i < n; i++)
        p[i].cls = 'o', p[i].soft_ok = 0, p[i].cluster = -1;
    if (n == 0)
        return EMA_OK;
    double complex *u = malloc((size_t)n * no * sizeof *u);
    double *feat = malloc((size_t)n * NFEAT * sizeof *feat);
    int *label = malloc((size_t)n * sizeof *label), *idx = malloc((size_t)n * sizeof *idx);
    if (!u || !feat || !label || !idx) {
        free(u), free(feat), free(label), free(idx);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "select: out of memory for %d poles", n);
    }
    /* the shapes side by side, unit-norm, for the pairwise MACs */
    for (int i = 0; i < n; i++) {
        double ss = 0.0;
        for (int o = 0; o < no; o++)
            ss += creal(p[i].shape[o] * conj(p[i].shape[o]));
        double sc = ss > 0.0 ? 1.0 / sqrt(ss) : 0.0;
        for (int o = 0; o < no; o++)
            u[(size_t)i * no + o] = p[i].shape[o] * sc;
    }
    ema_status st = classify(p, n, no, par, u, feat, err);
    if (!st) {
        double dc;
        int nk = soft_validate(p, n, feat, label, idx, &dc);
        if (nk >= 2) {
            *dc_out = dc;
            st = cluster_poles(p, idx, nk, u, no, dc, cl, ncl, err);
        }
    }
    free(u), free(feat), free(label), free(idx);
    return st;
}
