/* fit_modal.c - MAC, weighted MAC, the MAC residual and mode pairing.
 *
 * Design: pairing follows docs/algorithms.md section 5.  The cost of pairing
 * identified mode i with model mode j is (1 - MAC_ij) + w_f |fa_j - fe_i| / fe_i
 * and the one-to-one assignment minimising the total cost is found with the
 * Hungarian method (potentials form, O(ne^2 na)), which is exact for any
 * size; pairs whose MAC is below the acceptance threshold are then reported
 * unpaired rather than forced.
 */
#include "fit_modal.h"

#include <assert.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>

void fit_mac_residual(const double complex *e, const double complex *a, const double *w, int n,
                      double complex *r)
{
    double ee = sqrt(creal(ema_wdot(e, e, w, n))), aa = sqrt(creal(ema_wdot(a, a, w, n)));
    /* alpha = a^^H e^ in the same inner product */
    double complex alpha = (ee > 0 && aa > 0) ? ema_wdot(a, e, w, n) / (ee * aa) : 0;
    for (int i = 0; i < n; i++) {
        double complex eh = ee > 0 ? e[i] / ee : 0, ah = aa > 0 ? a[i] / aa : 0;
        r[i] = (eh - alpha * ah) * sqrt(w ? w[i] : 1.0);
    }
}

double fit_mac_normed(const double complex *a, double aa, const double complex *b, double bb,
                      int n)
{
    if (!(aa > 0) || !(bb > 0))
        return 0;
    double complex ab = ema_wdot(a, b, NULL, n);
    double m = (creal(ab) * creal(ab) + cimag(ab) * cimag(ab)) / (aa * bb);
    return m > 1 ? 1 : m;
}

/* With s = a^H W a, t = a^H W e and |e|_W: r = sqrt(w) (e - a t / s) / |e|_W,
 * so dr = -sqrt(w) (da t / s + a dt / s - a t ds / s^2) / |e|_W with
 * dt = da^H W e and ds = 2 Re a^H W da. */
void fit_mac_residual_deriv(const double complex *e, const double complex *a, int nda,
                            const double complex *da, size_t ld, const double *w, int n,
                            double complex *dr)
{
    double ee = sqrt(creal(ema_wdot(e, e, w, n))), s = creal(ema_wdot(a, a, w, n));
    if (!(ee > 0) || !(s > 0)) {
        for (size_t i = 0; i < (size_t)nda * n; i++)
            dr[i] = 0;
        return;
    }
    double complex t = ema_wdot(a, e, w, n);
    for (int k = 0; k < nda; k++) {
        const double complex *dk = da + k * ld;
        double complex *rk = dr + (size_t)k * n;
        double complex dt = ema_wdot(dk, e, w, n);
        double ds = 2 * creal(ema_wdot(a, dk, w, n));
        double complex ca = dt / s - t * ds / (s * s), cd = t / s;
        for (int i = 0; i < n; i++)
            rk[i] = -(dk[i] * cd + a[i] * ca) * sqrt(w ? w[i] : 1.0) / ee;
    }
}

fit_pair_params fit_pair_default_params(void)
{
    fit_pair_params p = {.mac_accept = 0.8, .freq_weight = 0.5};
    return p;
}

/* Hungarian method for a rows x cols cost matrix with rows <= cols
 * (cost: [rows][cols]); row_to_col: [rows] out. */
static int hungarian(int rows, int cols, const double *cost, int *row_to_col)
{
    assert(rows <= cols);
    double *u = calloc((size_t)rows + 1, sizeof *u), *v = calloc((size_t)cols + 1, sizeof *v);
    double *minv = malloc(((size_t)cols + 1) * sizeof *minv);
    int *p = calloc((size_t)cols + 1, sizeof *p), *way = calloc((size_t)cols + 1, sizeof *way);
    char *used = malloc((size_t)cols + 1);
    if (!u || !v || !minv || !p || !way || !used) {
        free(u), free(v), free(minv), free(p), free(way), free(used);
        return -1;
    }
    for (int i = 1; i <= rows; i++) {
        p[0] = i;
        int j0 = 0;
        for (int j = 0; j <= cols; j++)
            minv[j] = DBL_MAX, used[j] = 0;
        do {
            used[j0] = 1;
            int i0 = p[j0], j1 = 0;
            double delta = DBL_MAX;
            for (int j = 1; j <= cols; j++) {
                if (used[j])
                    continue;
                double cur = cost[(size_t)(i0 - 1) * cols + (j - 1)] - u[i0] - v[j];
                if (cur < minv[j])
                    minv[j] = cur, way[j] = j0;
                if (minv[j] < delta)
                    delta = minv[j], j1 = j;
            }
            for (int j = 0; j <= cols; j++) {
                if (used[j])
                    u[p[j]] += delta, v[j] -= delta;
                else
                    minv[j] -= delta;
            }
            j0 = j1;
        } while (p[j0] != 0);
        do {
            int j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
        } while (j0);
    }
    for (int j = 1; j <= cols; j++)
        if (p[j])
            row_to_col[p[j] - 1] = j - 1;
    free(u), free(v), free(minv), free(p), free(way), free(used);
    return 0;
}

int fit_pair_modes(const fit_pair_params *pp, int ne, const double *fe,
                   const double complex *phie, int na, const double *fa,
                   const double complex *phia, int n, int *assign, double *mac, int *accepted)
{
    for (int i = 0; i < ne; i++) {
        assign[i] = -1;
        mac[i] = 0;
        if (accepted)
            accepted[i] = 0;
    }
    if (ne == 0 || na == 0)
        return 0;
    /* The Hungarian solver wants rows <= cols: transpose when the model has
     * fewer modes than were identified. */
    int tr = ne > na, rows = tr ? na : ne, cols = tr ? ne : na;
    double *cost = malloc((size_t)rows * cols * sizeof *cost);
    double *macm = malloc((size_t)ne * na * sizeof *macm);
    int *r2c = malloc((size_t)rows * sizeof *r2c);
    if (!cost || !macm || !r2c) {
        free(cost), free(macm), free(r2c);
        return -1;
    }
    for (int i = 0; i < ne; i++)
        for (int j = 0; j < na; j++) {
            double m = ema_mac(phie + (size_t)i * n, phia + (size_t)j * n, n);
            double c = (1 - m) + pp->freq_weight * fabs(fa[j] - fe[i]) / fe[i];
            macm[(size_t)i * na + j] = m;
            if (tr)
                cost[(size_t)j * cols + i] = c;
            else
                cost[(size_t)i * cols + j] = c;
        }
    int nacc = -1;
    if (hungarian(rows, cols, cost, r2c) == 0) {
        nacc = 0;
        for (int r = 0; r < rows; r++) {
            int i = tr ? r2c[r] : r, j = tr ? r : r2c[r];
            assign[i] = j;
            mac[i] = macm[(size_t)i * na + j];
        }
        for (int i = 0; i < ne; i++)
            if (assign[i] >= 0 && mac[i] >= pp->mac_accept) {
                nacc++;
                if (accepted)
                    accepted[i] = 1;
            }
    }
    free(cost), free(macm), free(r2c);
    return nacc;
}
