/* acq_reject.h - finding bad repeats from the data: LDV speckle dropouts
 * and repeats in which the spider moved.
 *
 * Both tests compare a point's repeats with each other through medians, so
 * one bad repeat cannot hide itself by shifting the reference.  Clipping and
 * non-finite samples are found where records are read (acq_session.h).
 */
#ifndef EMA_ACQ_REJECT_H
#define EMA_ACQ_REJECT_H

#include <complex.h>

#include "ema_error.h"

enum { ACQ_DROPOUT_WINDOW = 64 }; /* frames per energy window (2.5 ms at 25.6 kHz) */

/* Workspace for the dropout statistic on records of nframes, up to maxrep
 * repeats. */
typedef struct acq_dropout acq_dropout;

ema_status acq_dropout_create(int nframes, int maxrep, acq_dropout **out, ema_error *err);
void acq_dropout_free(acq_dropout *h);

/* Dropout statistic of each repeat.  v: nrep pointers to [nframes]
 * response records.  For each window of ACQ_DROPOUT_WINDOW frames, E_r is
 * the mean square first difference (broadband energy, which garbage bursts
 * have and the smooth decay does not); stat[r] = max over windows of
 * E_r / (median over the other repeats' E + the median noise floor).  A
 * burst in one repeat gives a ratio of many orders of magnitude; clean
 * repeats stay near 1.  With one repeat nothing can be compared: stat = 0.
 * No allocation. */
void acq_dropout_run(acq_dropout *h, int nrep, const double *const *v, double *stat);

/* Disagreement of each repeat with the point's median transmissibility:
 * d[r] = ||H_r - median_r H|| / ||median_r H|| over lines lo..hi-1 with
 * valid[k] set (median of real and imaginary parts separately).
 * Hr: [nrep][nline]; nrep <= 64. */
void acq_moved_distance(int nrep, int nline, const double complex *Hr,
                        const unsigned char *valid, int lo, int hi, double *d);

/* Which repeat (if any) disagrees: the one with the largest d when it is
 * more than `ratio` times the next largest and above `floor` (a session-wide
 * robust threshold).  Returns its index or -1; *ratio_out gets the ratio.
 * Needs nrep >= 3 (with two repeats, which one is wrong cannot be told). */
int acq_moved_pick(int nrep, const double *d, double ratio, double floor, double *ratio_out);

/* Robust spread of x[n]: median and 1.4826 * MAD (scratch: [n]).  Returns
 * the median; *scale gets the MAD scale. */
double acq_robust_stats(const double *x, int n, double *scratch, double *scale);

#endif
