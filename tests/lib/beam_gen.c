/* beam_gen.c - see beam_gen.h.  The theory: a uniform free-free beam of
 * length 1 and mass m has bending modes with phi_n(x) = cosh(b x) + cos(b x)
 * - s_n (sinh(b x) + sin(b x)), b = b_n the n-th positive root of
 * cos b cosh b = 1, s_n = (cosh b - cos b) / (sinh b - sin b), and
 * frequencies proportional to b_n^2; with the integral of phi_n^2 equal to
 * 1 (true of this form for every n) the modal mass is m.  The rigid modes
 * (translation 1 and rotation sqrt(12) (x - 1/2), same normalisation) add
 * (phi phi / m) to the accelerance at every line.  Receptance of a bending
 * mode phi(xr) phi(xi) / (m (w_n^2 - w^2 + 2 j zeta_n w_n w)); accelerance is
 * -w^2 times it. */
#include "beam_gen.h"

#include <math.h>
#include <stdlib.h>

/* splitmix64 and Box-Muller: the generator keeps its own noise source */
static double unit_rand(uint64_t *st)
{
    uint64_t z = (*st += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return ((double)(z >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

static double normal_rand(uint64_t *st)
{
    double u1 = unit_rand(st), u2 = unit_rand(st);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* n-th root (0-based) of cos b cosh b = 1 by bisection about (n + 3/2) pi. */
static double beam_root(int n)
{
    double c = (n + 1.5) * M_PI, lo = c - 0.5, hi = c + 0.5;
    /* cos b cosh b - 1 overflows for large b: divide by cosh b */
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi);
        double gl = cos(lo) - 1.0 / cosh(lo), gm = cos(mid) - 1.0 / cosh(mid);
        if ((gl < 0) == (gm < 0))
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

double beam_freq_hz(const beam_spec *s, int n)
{
    double r = beam_root(n) / beam_root(0);
    return s->f1_hz * r * r;
}

double beam_shape(int n, double x)
{
    double b = beam_root(n);
    /* the hyperbolic terms cancel to e^{-b x}-sized ones: written in that
     * form so large b does not lose every digit */
    double den = sinh(b) - sin(b), sg = (cosh(b) - cos(b)) / den;
    double one_m = (cos(b) - sin(b) - exp(-b)) / den, one_p = (exp(b) - sin(b) - cos(b)) / den;
    double bx = b * x;
    /* cosh bx - sg sinh bx = ((1 - sg) e^{bx} + (1 + sg) e^{-bx}) / 2 */
    return 0.5 * (one_m * exp(bx) + one_p * exp(-bx)) + cos(bx) - sg * sin(bx);
}

static double median_abs(const double complex *h, int n)
{
    double *a = malloc((size_t)n * sizeof *a), m = 0.0;
    if (!a)
        return 0.0;
    for (int k = 0; k < n; k++)
        a[k] = cabs(h[k]);
    for (int i = 1; i < n; i++)
        for (int k = i; k > 0 && a[k] < a[k - 1]; k--) {
            double t = a[k];
            a[k] = a[k - 1], a[k - 1] = t;
        }
    m = a[n / 2];
    free(a);
    return m;
}

void beam_frf(const beam_spec *s, double complex *H)
{
    uint64_t rng = s->seed;
    for (int i = 0; i < s->nref; i++) {
        double xr = s->x_resp, xi = s->x_ref[i];
        double rigid = (1.0 + 12.0 * (xr - 0.5) * (xi - 0.5)) / s->mass_kg;
        for (int k = 0; k < s->nf; k++) {
            double w = 2.0 * M_PI * s->df_hz * k;
            double complex a = rigid;
            for (int n = 0; n < BEAM_NFLEX; n++) {
                double wn = 2.0 * M_PI * beam_freq_hz(s, n) *
                            (1.0 + s->drift * (i - 0.5 * (s->nref - 1)));
                double z = s->zeta[n] > 0.0 ? s->zeta[n] : 1e-3;
                double pp = beam_shape(n, xr) * beam_shape(n, xi) / s->mass_kg;
                a += -w * w * pp / (wn * wn - w * w + 2.0 * I * z * wn * w);
            }
            H[(size_t)i * s->nf + k] = a;
        }
        if (s->noise > 0.0) {
            double sd = s->noise * median_abs(H + (size_t)i * s->nf, s->nf) / sqrt(2.0);
            for (int k = 0; k < s->nf; k++)
                H[(size_t)i * s->nf + k] += sd * (normal_rand(&rng) + I * normal_rand(&rng));
        }
    }
}
