/* cues.h - what the eight legs of a spider model sense of a substrate wave
 * from a point source, and how well those signals tell the source's
 * direction (docs/cues.md).
 *
 * The sensed signal of a leg is the deformation of its joint: the leg's
 * motion minus the body's motion where the joint acts on it (the relative
 * motion of the model's joint connector "joint_<leg>"), the strain the slit
 * sense organs at the leg's base respond to.  The model is linear, so the
 * eight sensed signals at angular frequency w are G(w) u(w), with G [8][8]
 * the sensed signal of leg i per unit plate motion under claw j alone and
 * u the plate motion under the eight claws; G is solved once per line
 * (eight single-claw inputs), and every azimuth is then a product with u.
 *
 * The wave: a source at distance R from the body's centre at azimuth a (0
 * straight ahead along +y, positive towards the spider's right, +x) sits at
 * R (sin a, cos a); a claw at distance r from it moves by
 *   u = exp(-(beta + w/(2 Q V) + j w/V) (r - R)),
 * i.e. relative to the wave's motion where it would pass the body's centre
 * (beta the constant attenuation, 1/m; Q the substrate's quality factor, 0
 * for none; V the wave speed).
 *
 * Acuity: each leg's sensed signal at each line carries independent
 * circular complex Gaussian noise of variance noise^2 (in units of the
 * wave's motion at the centre), and the source's complex amplitude at each
 * line is unknown.  The Fisher information of the azimuth from one line is
 *   J(w) = (2 / noise^2) (|ds|^2 - |s^H ds|^2 / |s|^2),  ds = d s / d a,
 * the lines add, and the Cramer-Rao bound on the azimuth's standard
 * deviation is 1 / sqrt(sum J).
 */
#ifndef EMA_MODEL_CUES_H
#define EMA_MODEL_CUES_H

#include <complex.h>

#include "model.h"

typedef struct {
    double speed_m_s;         /* wave speed V (80, the paper's table 3) */
    double distance_m;        /* source distance R from the body's centre (0.2) */
    double attenuation_per_m; /* constant amplitude decay beta, 1/m (6.977) */
    double q;                 /* substrate quality factor; 0: no frequency-dependent loss (0) */
    double band_hz[2];        /* lines of the acuity, Hz (20, 200) */
    double df_hz;             /* their spacing, Hz (1: the lines of a one-second record) */
    double noise;             /* sensory noise per leg and line, rms, in units of the wave's
                                 motion at the body's centre (1) */
} mdl_cues_params;

void mdl_cues_default_params(mdl_cues_params *p);

/* EMA_EARG naming the field when p is not usable (V, R, noise, df > 0, beta,
 * Q >= 0, 0 < band lo < hi, at most MDL_CUES_MAX_LINES lines). */
ema_status mdl_cues_check_params(const mdl_cues_params *p, ema_error *err);

enum { MDL_CUES_MAX_LINES = 20001 };

/* The number of lines of p's band, band_hz[0] + k df_hz up to band_hz[1]. */
int mdl_cues_line_count(const mdl_cues_params *p);

typedef struct mdl_cues mdl_cues;

/* The sensing of model m (borrowed during the call only): its eight joint
 * connectors joint_<leg> and ground contacts ground_<leg> (the spider
 * builder's), G at every line of p's band.  A base gradient or curvature
 * (the shaker plate's own motion, not the animal's) is set to its neutral
 * 0 for the substrate wave.  EMA_EARG for a model without those parts. */
ema_status mdl_cues_create(const mdl_model *m, const mdl_cues_params *p, mdl_cues **out,
                           ema_error *err);

/* The reference of a sensor frame that does not move: each leg senses the
 * plate's motion under its own claw (G = identity), the rigid, massless
 * legs on a still body that earlier work assumes.  claw_xy: [8][2], m. */
ema_status mdl_cues_create_propagation(const double claw_xy[MDL_NLEG][2],
                                       const mdl_cues_params *p, mdl_cues **out, ema_error *err);

void mdl_cues_free(mdl_cues *c);

/* The lines (Hz) and their count. */
int mdl_cues_nfreq(const mdl_cues *c);
const double *mdl_cues_freq(const mdl_cues *c);
/* Claw positions, m: [8][2]. */
const double (*mdl_cues_claws(const mdl_cues *c))[2];

/* Sensed signals for a source at azimuth az_rad:
 *   s:  [8][nfreq] complex, joint deformation / wave motion at the centre
 *   ds: [8][nfreq] complex, d s / d az per radian, or NULL */
void mdl_cues_signal(const mdl_cues *c, double az_rad, double complex *s, double complex *ds);

/* The azimuth's Fisher information, 1/rad^2: of each line into j_line
 * [nfreq] (may be NULL), the band's sum returned.  Uses c's workspace (no
 * allocation; one thread per mdl_cues). */
double mdl_cues_fisher(mdl_cues *c, double az_rad, double *j_line);

/* The Cramer-Rao bound, degrees, of a Fisher information j; cap_deg when
 * j is so small that the bound would pass it (a local bound says nothing
 * beyond it). */
double mdl_cues_bound_deg(double j, double cap_deg);

#endif
