/* idf_select.h - stabilisation classes and automatic pole selection by
 * three-stage clustering.  Internal to identify/; exposed for the tests. */
#ifndef EMA_IDF_SELECT_H
#define EMA_IDF_SELECT_H

#include <complex.h>

#include "ema_error.h"
#include "identify.h"

/* One pole of the diagram. */
typedef struct {
    int order;
    double complex lambda;          /* rad/s */
    double f_hz, zeta;
    double mpc, mpd_deg;            /* of the numerator shape */
    const double complex *shape;    /* shape: [no] numerator vector (not owned) */
    /* filled by idf_select */
    char cls;                       /* 'o', 'f', 'd', 'v', 's' against the previous order */
    int match;                      /* matched pole of the previous order, -1 none */
    int soft_ok;                    /* 1 when stage 1 kept it as possibly physical */
    int cluster;                    /* stage-2 cluster index, -1 when soft-rejected */
} idf_pole;

typedef struct {
    int rep;                        /* representative pole (medoid), index into poles */
    int size;                       /* members after one-per-order */
    double std_f_hz, std_zeta, min_mac;
    int keep;                       /* 1 when stage 3 and the duplicate merge kept it */
} idf_cluster;

/* Classify, validate and cluster n poles sorted by order (ascending), each
 * with a shape of no components.  Fills the pole fields above, cl[0..*ncl)
 * (cl must hold n entries) and *dc (the data-driven cut-off).  Allocates its
 * O(n^2) distance matrix per call. */
ema_status idf_select(idf_pole *poles, int n, int no, const idf_params *par, idf_cluster *cl,
                      int *ncl, double *dc, ema_error *err);

/* Relative pole distance |a - b| / max(|a|, |b|). */
double idf_dlambda(double complex a, double complex b);

#endif
