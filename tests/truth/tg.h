/* tg.h - the independent test truth: a spider written from the paper's
 * description in another formulation than model/, and the sessions it
 * records.  Test-only: nothing here is linked into libema, and nothing here
 * uses libema (no shared code, parameter names or geometry), so a test that
 * fits the pipeline's model to these sessions cannot nest its own truth.
 *
 * Formulation (tg_mech.c).  Generalised coordinates: the prosoma
 * (cephalothorax) and the opisthosoma (abdomen) are two rigid bodies, each
 * with the vertical motion of its own centre of mass and its two slopes;
 * they are joined at the pedicel by a vertical and two bending elements
 * (stiff in the background).  Each leg is a chain of two rigid links, the
 * proximal one pivoting at a coxa joint on the prosoma (a point that is not
 * measured), the distal one hinged to it at a knee (stiff in the
 * background); a leg's coordinates are the two link angles, so a point on
 * the leg moves with the prosoma at the pivot plus the links' rotation
 * times its distance along them.  Leg mass is distributed along the links
 * (heavier proximally) and enters the mass matrix by quadrature, which
 * couples legs and body inertially.  Claws touch the plate through
 * vertical contact elements.  Every element is k + j w c plus a Maxwell
 * (standard-linear-solid) branch k_m j w tau / (1 + j w tau); rotational
 * elements act on relative angles (coxa: link angle minus the prosoma's
 * slope along the leg).  The dynamic stiffness is assembled from
 * "kinematic rows" B (deformation = B q - plate motion) as
 * Z = -w^2 M + sum k_e(w) B^T B and solved per frequency by Gaussian
 * elimination; a measured point's transmissibility is its displacement over
 * the plate displacement at the accelerometer (equal to the acceleration
 * ratio).
 */
#ifndef EMA_TESTS_TG_H
#define EMA_TESTS_TG_H

#include <complex.h>
#include <stddef.h>
#include <stdint.h>

enum { TG_NLEG = 8, TG_MAXDOF = 6 + 2 * TG_NLEG, TG_MAXPT = 64, TG_MAXLUMP = 2 };

typedef struct {
    double x, y; /* metres; points.csv axes: x to the right, y forward */
} tg_xy;

/* Element law k(w) = k + j w c + km j w tau / (1 + j w tau).  Units: N/m and
 * N s/m for vertical elements, N m/rad and N m s/rad for rotational ones. */
typedef struct {
    double k, c, km, tau;
} tg_law;

double complex tg_law_at(const tg_law *l, double w);

typedef struct {
    tg_xy pivot;       /* coxa joint (not a measured point) */
    tg_xy tip;         /* claw contact with the plate */
    double knee;       /* knee position as a fraction of pivot -> tip */
    double mass;       /* kg, both links */
    tg_law coxa;       /* rotational, link angle against the prosoma's slope */
    tg_law hinge;      /* rotational, distal against proximal link angle */
    tg_law foot;       /* vertical, tip against the plate under it */
    int lumped;        /* control truth: one bouncing mass on vertical coxa and foot
                          elements, every point of the leg moving alike */
} tg_leg;

typedef struct {
    double mass;       /* kg */
    tg_xy cg;          /* centre of mass */
    double jx, jy;     /* kg m^2: inertia for the slope along y (nose up) and along x */
} tg_segment;

typedef struct {
    int segment;       /* 0 prosoma, 1 opisthosoma */
    tg_xy at;
    double mass;       /* kg */
} tg_lump;

typedef struct {
    tg_segment pro, opi;
    tg_xy waist;                     /* pedicel */
    tg_law waist_v, waist_p, waist_r; /* vertical (N/m), bending about x and about y (N m/rad) */
    tg_leg leg[TG_NLEG];             /* A..H order: lr1 lr2 lf2 lf1 rf1 rf2 rr2 rr1 */
    tg_lump lump[TG_MAXLUMP];
    int nlump;
    /* plate motion under the spider relative to the accelerometer at acc:
     * z = 1 + tilt . (r - acc) + dish |r - acc|^2 */
    tg_xy tilt;                      /* 1/m */
    double dish;                     /* 1/m^2 */
    tg_xy acc;
} tg_spider;

/* A measured point: where it sits on the structure. */
typedef struct {
    char name[8];
    char part[16];     /* leg, cephalothorax, abdomen, claw */
    tg_xy at;          /* written to points.csv (mm there) */
    int leg;           /* 0..7 for leg points and claws, else -1 */
    double s;          /* fraction pivot -> tip for leg points */
} tg_point;

/* Transmissibility (displacement / plate displacement at the accelerometer)
 * of every non-claw point at nf frequencies.  T: [npt][nf]; claws get the
 * plate motion under them.  Returns 0, or -1 for a singular system. */
int tg_transmissibility(const tg_spider *s, const tg_point *pt, size_t npt, const double *f_hz,
                        size_t nf, double complex *T);

/* Scale every stiffness and Maxwell branch of the legs and pedicel by fac
 * (a stance that is a little stiffer or softer). */
void tg_stiffen(tg_spider *s, double fac);

double tg_total_mass(const tg_spider *s);

/* Underdamped modes with every law frozen at f_law_hz, by frequency:
 * f (Hz), zeta: [max]; returns how many. */
int tg_modes(const tg_spider *s, double f_law_hz, double *f, double *zeta, int max);

/* The system's exact underdamped poles (each law at the complex pole itself,
 * k + s c + km s tau / (1 + s tau), not frozen at a real frequency): the
 * roots of det(s^2 M + sum k_e(s) B^T B) found by the secant method from
 * the frozen-law modes, by frequency: f = |s| / (2 pi) (Hz) and
 * zeta = -Re s / |s|: [max]; returns how many. */
int tg_poles(const tg_spider *s, double *f, double *zeta, int max);

/* Random numbers (splitmix64), independent of any library generator. */
typedef struct {
    uint64_t s;
} tg_rng;
double tg_uniform(tg_rng *r);
double tg_normal(tg_rng *r);

#endif
