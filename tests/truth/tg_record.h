/* tg_record.h - write an independent-truth spider's recording session in
 * the lab's on-disk format (tg_record.c). */
#ifndef EMA_TESTS_TG_RECORD_H
#define EMA_TESTS_TG_RECORD_H

#include "tg_build.h"

typedef struct {
    double amp_spread;    /* relative std. dev. of the pulse amplitude per repeat */
    double jitter_s;      /* std. dev. of the trigger delay per repeat */
    double stance_rel;    /* std. dev. of the relative stiffness change per repeat */
    double noise_ref_ms2; /* accelerometer white noise, m/s^2 rms */
    double noise_ldv_ms;  /* LDV white noise at a typical point, m/s rms */
    double hum_ms;        /* 50 Hz mains hum on the LDV, m/s */
    int artefacts;        /* one moved repeat and one LDV dropout */
    double drift;         /* relative stiffness change from the first to the last record */
} tg_record_options;

tg_record_options tg_record_default_options(void);

/* Write session.ini, points.csv and records/ into dir (created), and when
 * truth_path is not NULL the noise-free transmissibilities there (CSV).
 * Returns 0, or -1 with a message naming the file. */
int tg_record_session(const tg_truth *t, const tg_record_options *o, uint64_t seed,
                      const char *dir, const char *truth_path, char *msg, size_t len);

#endif
