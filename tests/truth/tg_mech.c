/* tg_mech.c - equations of motion of the independent test spider (tg.h has
 * the formulation) and its transmissibilities.
 *
 * Everything is assembled from kinematic rows: a row N with u = N q gives
 * the vertical displacement of a material point, a row B with
 * deformation = B q - (plate motion) an element's deformation.  The mass
 * matrix is sum m N^T N over the mass elements (the two segments' own
 * inertias, point lumps, and three Gauss points per leg link carrying the
 * distributed leg mass), so legs and body couple through inertia as a real
 * limb does.  Per frequency Z = -w^2 M + sum k_e(w) B^T B and the plate
 * forcing f = sum k_e(w) B^T z_e are built and Z q = f is solved by
 * Gaussian elimination with partial pivoting (at most 22 unknowns).
 */
#include "tg.h"

#include <lapacke.h>
#include <math.h>
#include <string.h>

enum { MAXEL = 3 * TG_NLEG + 3 };

double complex tg_law_at(const tg_law *l, double w)
{
    double complex z = l->k + I * w * l->c;
    if (l->km != 0)
        z += l->km * I * w * l->tau / (1 + I * w * l->tau);
    return z;
}

double tg_uniform(tg_rng *r)
{
    uint64_t z = (r->s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return ((double)(z >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

double tg_normal(tg_rng *r)
{
    double u1 = tg_uniform(r), u2 = tg_uniform(r);
    return sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
}

typedef struct {
    int n;                      /* unknowns */
    int off[TG_NLEG];           /* first coordinate of each leg */
    double M[TG_MAXDOF][TG_MAXDOF];
    int nel;
    double B[MAXEL][TG_MAXDOF]; /* kinematic row of each element */
    double zc[MAXEL];           /* plate motion under the element (0: internal) */
    const tg_law *law[MAXEL];
} system_t;

/* Row of a point (x, y) fixed on segment g (0 prosoma, 1 opisthosoma). */
static void body_row(const tg_spider *s, int g, tg_xy p, double *N)
{
    const tg_segment *sg = g ? &s->opi : &s->pro;
    int b = 3 * g;
    N[b] += 1;
    N[b + 1] += p.y - sg->cg.y;
    N[b + 2] += p.x - sg->cg.x;
}

static double leg_length(const tg_leg *l)
{
    return hypot(l->tip.x - l->pivot.x, l->tip.y - l->pivot.y);
}

/* Row of the point at fraction f from pivot to tip of leg i. */
static void leg_row(const tg_spider *s, const system_t *sy, int i, double f, double *N)
{
    const tg_leg *l = &s->leg[i];
    int o = sy->off[i];
    if (l->lumped) {
        N[o] += 1;
        return;
    }
    double L = leg_length(l);
    body_row(s, 0, l->pivot, N);
    N[o] += L * fmin(f, l->knee);
    N[o + 1] += L * fmax(f - l->knee, 0);
}

static double plate_at(const tg_spider *s, tg_xy p)
{
    double dx = p.x - s->acc.x, dy = p.y - s->acc.y;
    return 1 + s->tilt.x * dx + s->tilt.y * dy + s->dish * (dx * dx + dy * dy);
}

static void add_mass(system_t *sy, const double *N, double m)
{
    for (int a = 0; a < sy->n; a++)
        if (N[a] != 0)
            for (int b = 0; b < sy->n; b++)
                sy->M[a][b] += m * N[a] * N[b];
}

static double *new_element(system_t *sy, const tg_law *law, double zc)
{
    double *B = sy->B[sy->nel];
    memset(B, 0, sizeof sy->B[0]);
    sy->zc[sy->nel] = zc;
    sy->law[sy->nel++] = law;
    return B;
}

/* Distributed mass of one link [a, b] of leg i: density m (1.5 - f) on the
 * leg's unit length, three Gauss-Legendre points (exact: the integrand is a
 * cubic in f). */
static void link_mass(const tg_spider *s, system_t *sy, int i, double a, double b)
{
    static const double xg[3] = {-0.7745966692414834, 0, 0.7745966692414834};
    static const double wg[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
    for (int q = 0; q < 3; q++) {
        double f = 0.5 * (a + b) + 0.5 * (b - a) * xg[q];
        double m = s->leg[i].mass * (1.5 - f) * 0.5 * (b - a) * wg[q];
        double N[TG_MAXDOF] = {0};
        leg_row(s, sy, i, f, N);
        add_mass(sy, N, m);
    }
}

static void assemble(const tg_spider *s, system_t *sy)
{
    memset(sy, 0, sizeof *sy);
    int n = 6;
    for (int i = 0; i < TG_NLEG; i++) {
        sy->off[i] = n;
        n += s->leg[i].lumped ? 1 : 2;
    }
    sy->n = n;
    const tg_segment *sg[2] = {&s->pro, &s->opi};
    for (int g = 0; g < 2; g++) {
        sy->M[3 * g][3 * g] += sg[g]->mass;
        sy->M[3 * g + 1][3 * g + 1] += sg[g]->jx;
        sy->M[3 * g + 2][3 * g + 2] += sg[g]->jy;
    }
    for (int j = 0; j < s->nlump; j++) {
        double N[TG_MAXDOF] = {0};
        body_row(s, s->lump[j].segment, s->lump[j].at, N);
        add_mass(sy, N, s->lump[j].mass);
    }
    /* pedicel: relative bounce at the waist and relative slopes */
    double *B = new_element(sy, &s->waist_v, 0);
    double Nb[TG_MAXDOF] = {0};
    body_row(s, 0, s->waist, B);
    body_row(s, 1, s->waist, Nb);
    for (int a = 0; a < n; a++)
        B[a] -= Nb[a];
    B = new_element(sy, &s->waist_p, 0);
    B[1] = 1, B[4] = -1;
    B = new_element(sy, &s->waist_r, 0);
    B[2] = 1, B[5] = -1;
    for (int i = 0; i < TG_NLEG; i++) {
        const tg_leg *l = &s->leg[i];
        int o = sy->off[i];
        if (l->lumped) {
            sy->M[o][o] += l->mass;
            B = new_element(sy, &l->coxa, 0);
            B[o] = 1;
            double Np[TG_MAXDOF] = {0};
            body_row(s, 0, l->pivot, Np);
            for (int a = 0; a < n; a++)
                B[a] -= Np[a];
        } else {
            link_mass(s, sy, i, 0, l->knee);
            link_mass(s, sy, i, l->knee, 1);
            double L = leg_length(l);
            double dx = (l->tip.x - l->pivot.x) / L, dy = (l->tip.y - l->pivot.y) / L;
            B = new_element(sy, &l->coxa, 0); /* link angle minus prosoma slope along the leg */
            B[o] = 1, B[1] = -dy, B[2] = -dx;
            B = new_element(sy, &l->hinge, 0);
            B[o + 1] = 1, B[o] = -1;
        }
        B = new_element(sy, &l->foot, plate_at(s, l->tip));
        leg_row(s, sy, i, 1.0, B);
    }
}

/* Solve A x = b (n x n, row-major, destroyed) by partial pivoting. */
static int solve(int n, double complex A[TG_MAXDOF][TG_MAXDOF], double complex *b)
{
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (cabs(A[r][c]) > cabs(A[p][c]))
                p = r;
        if (!(cabs(A[p][c]) > 0))
            return -1;
        if (p != c) {
            for (int k = 0; k < n; k++) {
                double complex t = A[c][k];
                A[c][k] = A[p][k], A[p][k] = t;
            }
            double complex t = b[c];
            b[c] = b[p], b[p] = t;
        }
        for (int r = c + 1; r < n; r++) {
            double complex m = A[r][c] / A[c][c];
            if (m == 0)
                continue;
            for (int k = c; k < n; k++)
                A[r][k] -= m * A[c][k];
            b[r] -= m * b[c];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        double complex v = b[r];
        for (int k = r + 1; k < n; k++)
            v -= A[r][k] * b[k];
        b[r] = v / A[r][r];
    }
    return 0;
}

int tg_transmissibility(const tg_spider *s, const tg_point *pt, size_t npt, const double *f_hz,
                        size_t nf, double complex *T)
{
    static system_t sy; /* large; the generator is single-threaded */
    assemble(s, &sy);
    int n = sy.n;
    static double rows[TG_MAXPT][TG_MAXDOF];
    for (size_t p = 0; p < npt && p < TG_MAXPT; p++) {
        memset(rows[p], 0, sizeof rows[p]);
        if (pt[p].leg >= 0)
            leg_row(s, &sy, pt[p].leg, pt[p].s, rows[p]);
        else
            body_row(s, !strcmp(pt[p].part, "abdomen"), pt[p].at, rows[p]);
    }
    for (size_t k = 0; k < nf; k++) {
        double w = 2 * M_PI * f_hz[k];
        double complex Z[TG_MAXDOF][TG_MAXDOF], q[TG_MAXDOF];
        for (int a = 0; a < n; a++) {
            q[a] = 0;
            for (int b = 0; b < n; b++)
                Z[a][b] = -w * w * sy.M[a][b];
        }
        for (int e = 0; e < sy.nel; e++) {
            double complex ke = tg_law_at(sy.law[e], w);
            const double *B = sy.B[e];
            for (int a = 0; a < n; a++) {
                if (B[a] == 0)
                    continue;
                q[a] += ke * B[a] * sy.zc[e];
                for (int b = 0; b < n; b++)
                    Z[a][b] += ke * B[a] * B[b];
            }
        }
        if (solve(n, Z, q))
            return -1;
        for (size_t p = 0; p < npt; p++) {
            if (!strcmp(pt[p].part, "claw")) {
                T[p * nf + k] = plate_at(s, pt[p].at);
                continue;
            }
            double complex u = 0;
            for (int a = 0; a < n; a++)
                u += rows[p][a] * q[a];
            T[p * nf + k] = u;
        }
    }
    return 0;
}

static void stiffen_law(tg_law *l, double fac)
{
    l->k *= fac;
    l->km *= fac;
}

void tg_stiffen(tg_spider *s, double fac)
{
    for (int i = 0; i < TG_NLEG; i++) {
        stiffen_law(&s->leg[i].coxa, fac);
        stiffen_law(&s->leg[i].hinge, fac);
        stiffen_law(&s->leg[i].foot, fac);
    }
    stiffen_law(&s->waist_v, fac);
    stiffen_law(&s->waist_p, fac);
    stiffen_law(&s->waist_r, fac);
}

double tg_total_mass(const tg_spider *s)
{
    double m = s->pro.mass + s->opi.mass;
    for (int i = 0; i < TG_NLEG; i++)
        m += s->leg[i].mass;
    for (int j = 0; j < s->nlump; j++)
        m += s->lump[j].mass;
    return m;
}

/* Modes with every law frozen at f_law_hz: eigenvalues of the first-order
 * form [0 I; -M^-1 K  -M^-1 C] (LAPACK dgeev), sorted by frequency, the
 * underdamped ones only.  f, zeta: [max]; returns how many. */
int tg_modes(const tg_spider *s, double f_law_hz, double *f, double *zeta, int max)
{
    static system_t sy;
    assemble(s, &sy);
    int n = sy.n, n2 = 2 * n;
    double w = 2 * M_PI * f_law_hz;
    static double K[TG_MAXDOF][TG_MAXDOF], C[TG_MAXDOF][TG_MAXDOF];
    memset(K, 0, sizeof K), memset(C, 0, sizeof C);
    for (int e = 0; e < sy.nel; e++) {
        double complex ke = tg_law_at(sy.law[e], w);
        for (int a = 0; a < n; a++)
            for (int b = 0; b < n; b++) {
                K[a][b] += creal(ke) * sy.B[e][a] * sy.B[e][b];
                C[a][b] += cimag(ke) / w * sy.B[e][a] * sy.B[e][b];
            }
    }
    /* M^-1 [K C] column by column through the complex solver */
    static double A[2 * TG_MAXDOF * 2 * TG_MAXDOF];
    memset(A, 0, sizeof A);
    for (int j = 0; j < n2; j++) {
        double complex Mc[TG_MAXDOF][TG_MAXDOF], x[TG_MAXDOF];
        for (int a = 0; a < n; a++) {
            for (int b = 0; b < n; b++)
                Mc[a][b] = sy.M[a][b];
            x[a] = j < n ? K[a][j] : C[a][j - n];
        }
        if (solve(n, Mc, x))
            return 0;
        for (int a = 0; a < n; a++)
            A[(size_t)(n + a) * n2 + j] = -creal(x[a]); /* row-major */
    }
    for (int a = 0; a < n; a++)
        A[(size_t)a * n2 + n + a] = 1;
    static double wr[2 * TG_MAXDOF], wi[2 * TG_MAXDOF];
    if (LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'N', n2, A, n2, wr, wi, NULL, 1, NULL, 1))
        return 0;
    int m = 0;
    for (int i = 0; i < n2 && m < max; i++) {
        if (!(wi[i] > 0))
            continue;
        double mag = hypot(wr[i], wi[i]);
        int at = m++;
        while (at > 0 && f[at - 1] > mag / (2 * M_PI)) {
            f[at] = f[at - 1], zeta[at] = zeta[at - 1];
            at--;
        }
        f[at] = mag / (2 * M_PI);
        zeta[at] = -wr[i] / mag;
    }
    return m;
}

/* det(s^2 M + sum k_e(s) B^T B) by Gaussian elimination with partial pivoting. */
static double complex det_at(const system_t *sy, double complex sp)
{
    int n = sy->n;
    double complex Z[TG_MAXDOF][TG_MAXDOF];
    for (int a = 0; a < n; a++)
        for (int b = 0; b < n; b++)
            Z[a][b] = sp * sp * sy->M[a][b];
    for (int e = 0; e < sy->nel; e++) {
        const tg_law *l = sy->law[e];
        double complex ke = l->k + sp * l->c;
        if (l->km != 0)
            ke += l->km * sp * l->tau / (1 + sp * l->tau);
        for (int a = 0; a < n; a++)
            for (int b = 0; b < n; b++)
                Z[a][b] += ke * sy->B[e][a] * sy->B[e][b];
    }
    double complex d = 1;
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (cabs(Z[r][c]) > cabs(Z[p][c]))
                p = r;
        if (p != c) {
            for (int k = 0; k < n; k++) {
                double complex t = Z[c][k];
                Z[c][k] = Z[p][k], Z[p][k] = t;
            }
            d = -d;
        }
        d *= Z[c][c];
        if (Z[c][c] == 0)
            return 0;
        for (int r = c + 1; r < n; r++) {
            double complex m = Z[r][c] / Z[c][c];
            for (int k = c; k < n; k++)
                Z[r][k] -= m * Z[c][k];
        }
    }
    return d;
}

int tg_poles(const tg_spider *s, double *f, double *zeta, int max)
{
    static system_t sy;
    double f0[2 * TG_MAXDOF], z0[2 * TG_MAXDOF];
    int m = tg_modes(s, 80, f0, z0, 2 * TG_MAXDOF);
    assemble(s, &sy);
    int out = 0;
    for (int r = 0; r < m && out < max; r++) {
        /* the frozen-law mode at its own frequency first, then the secant */
        double fr = f0[r], zr = z0[r];
        for (int it = 0; it < 30; it++) {
            double fm[2 * TG_MAXDOF], zm[2 * TG_MAXDOF];
            int nm = tg_modes(s, fr, fm, zm, 2 * TG_MAXDOF), best = -1;
            for (int q = 0; q < nm; q++)
                if (best < 0 || fabs(fm[q] - fr) < fabs(fm[best] - fr))
                    best = q;
            if (best < 0)
                break;
            double moved = fabs(fm[best] - fr);
            fr = fm[best], zr = zm[best];
            if (moved < 1e-12 * fr)
                break;
        }
        double w = 2 * M_PI * fr;
        double complex x0 = w * (-zr + I * sqrt(fmax(1 - zr * zr, 0))), x1 = x0 * (1 + 1e-6);
        double complex g0 = det_at(&sy, x0), g1 = det_at(&sy, x1);
        for (int it = 0; it < 100 && g1 != g0; it++) {
            double complex x2 = x1 - g1 * (x1 - x0) / (g1 - g0);
            x0 = x1, g0 = g1, x1 = x2, g1 = det_at(&sy, x1);
            if (cabs(x1 - x0) < 1e-13 * cabs(x1))
                break;
        }
        if (!(cimag(x1) > 0))
            continue;
        double fx = cabs(x1) / (2 * M_PI), zx = -creal(x1) / cabs(x1);
        int at = out++;
        while (at > 0 && f[at - 1] > fx) {
            f[at] = f[at - 1], zeta[at] = zeta[at - 1];
            at--;
        }
        f[at] = fx, zeta[at] = zx;
    }
    return out;
}
