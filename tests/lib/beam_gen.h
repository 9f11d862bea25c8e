/* beam_gen.h - FRFs of a free-free Euler-Bernoulli beam, written for the
 * identification tests from the continuous beam's own theory, not from
 * identify/'s pole-residue model: mass-normalised bending shapes from the
 * roots of cos(bL) cosh(bL) = 1, the two rigid-body modes, viscous modal
 * damping in second-order form and the flexible modes up to far above the
 * band (the out-of-band modes a real measurement holds).  One response at
 * one point, roving-hammer references at others, accelerance (m/s^2)/N. */
#ifndef EMA_TEST_BEAM_GEN_H
#define EMA_TEST_BEAM_GEN_H

#include <complex.h>
#include <stdint.h>

enum { BEAM_MAX_REF = 8, BEAM_NFLEX = 40 };

typedef struct {
    double f1_hz;               /* first bending frequency, Hz */
    double zeta[BEAM_NFLEX];    /* damping ratio of each bending mode (0: 1e-3) */
    double x_resp;              /* response point, 0..1 of the length */
    int nref;
    double x_ref[BEAM_MAX_REF]; /* hammer points, 0..1 of the length */
    double mass_kg;             /* beam mass */
    double df_hz;               /* line spacing; lines 0, df, ... */
    int nf;                     /* lines */
    double noise;               /* complex Gaussian noise, sd as a fraction of each FRF's
                                   median |H| over its lines (0: none) */
    uint64_t seed;              /* of the noise */
    double drift;               /* relative frequency change from one reference's
                                   measurement to the next (temperature drift of a
                                   roving-hammer test): reference i's frequencies are
                                   scaled by 1 + drift (i - (nref - 1) / 2) */
} beam_spec;

/* The natural frequency of bending mode n (0-based), Hz. */
double beam_freq_hz(const beam_spec *s, int n);

/* Unit-length shape of bending mode n at x (0..1), normalised so that
 * the integral of its square over the length is 1. */
double beam_shape(int n, double x);

/* H: [nref][nf] accelerance of the response to each reference. */
void beam_frf(const beam_spec *s, double complex *H);

#endif
