/* tg_build.h - one independent-truth spider and its measured points from a
 * cause, a size in [0, 1] and a seed (tg_build.c). */
#ifndef EMA_TESTS_TG_BUILD_H
#define EMA_TESTS_TG_BUILD_H

#include "tg.h"

/* The five listed causes and none (the pipeline's words), then effects on
 * no candidate list (their right answer is unexplained). */
enum {
    TG_NONE,
    TG_SPLIT,
    TG_ASYM,
    TG_FDD,
    TG_FLEX,
    TG_NONUNIFORM,
    TG_LOST_CONTACT,
    TG_ADDED_MASS,
    TG_NCAUSE
};

int tg_cause_from_name(const char *name); /* -1 for an unknown name */
const char *tg_cause_name(int c);
int tg_cause_listed(int c);               /* 1 for none and the five causes */

typedef struct {
    int cause;
    double size;          /* 0 = background level, 1 = the largest size */
    int also;             /* a second hidden effect at once (a listed cause), -1 none */
    double also_size;     /* its size */
    uint64_t seed;        /* the individual; the effect's own draws use cause and seed */
    double com_dx_mm, com_dy_mm; /* centre of mass in points.csv coordinates (NAN: from the seed) */
    double coxa_frac;     /* coxa joint between the carapace edge (0) and point 5 (1);
                             NAN: from the seed */
    /* ablations for the investigation (control = all of them): */
    int lumped_legs;      /* legs as bouncing point masses (every leg point alike) */
    int no_scatter;       /* no per-leg scatter */
    int no_background;    /* no background effects (rigid pedicel and knees, viscous, flat plate) */
} tg_options;

tg_options tg_default_options(void);

typedef struct {
    tg_spider s;
    tg_point pt[TG_MAXPT]; /* 40 leg points A1..H5, K0..K4, L0..L4, claws A0..H0 */
    int npt;
    char describe[1024];   /* what was built, in physical units (for logs, never in the session) */
} tg_truth;

void tg_truth_build(const tg_options *o, tg_truth *t);

#endif
