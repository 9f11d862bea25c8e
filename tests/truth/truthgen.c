/* truthgen.c - write one independent-truth session (test-only).
 *
 *   truthgen --cause CAUSE --size S --seed N -o DIR [--truth FILE]
 *            [--also CAUSE2 [--also-size S2]] [--com DX,DY] [--coxa F] [--lumped-legs]
 *            [--no-scatter] [--no-background] [--control] [--clean] [--drift D] [--peaks]
 *            [--noise-seed M] [--poles FILE]
 *
 * CAUSE is none, one of the pipeline's five causes, or an effect on no
 * candidate list (lost-contact, added-mass).  --also hides a second listed
 * cause at once (at S2, default S): real animals depart from a model in
 * more than one way.  --control builds the paper's
 * topology and conventions in this formulation (lumped legs, joints at
 * point 5, centre of mass at the origin, no scatter, no background, no
 * artefacts): a truth the baseline can represent exactly, for telling a
 * fault of the chain from a fault of the model.  The description of what
 * was built goes to stdout, never into the session.  --noise-seed records
 * the same animal (built from --seed) with another realisation of the
 * noise, the repeats' stances and the artefacts; --poles writes the
 * animal's exact poles (f_hz,zeta, the laws at the pole itself) to FILE,
 * for tests of the identification's intervals.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tg_record.h"

static int usage(void)
{
    fprintf(stderr, "usage: truthgen --cause CAUSE --size S --seed N -o DIR [--truth FILE] "
                    "[--also CAUSE2 [--also-size S2]] [--com DX,DY] [--coxa F] [--lumped-legs] "
                    "[--no-scatter] [--no-background] [--control] [--clean] [--drift D] [--peaks] "
                    "[--noise-seed M] [--poles FILE]\n");
    return 2;
}

/* Peaks of the mean |T| over the measured points, 15-300 Hz (for tuning). */
static void peaks(const tg_truth *t)
{
    enum { NF = 1143 };
    static double f[NF];
    static double complex T[TG_MAXPT * NF];
    for (int k = 0; k < NF; k++)
        f[k] = 15 + 0.25 * k;
    if (tg_transmissibility(&t->s, t->pt, (size_t)t->npt, f, NF, T))
        return;
    static double m[NF];
    for (int k = 0; k < NF; k++) {
        m[k] = 0;
        for (int p = 0; p < 50; p++)
            m[k] += cabs(T[p * NF + k]) / 50;
    }
    /* how far the points of a leg part: rms over 20-200 Hz of ln(|T1| / |T5|) per leg */
    printf("along-leg ln|T1/T5| rms:");
    for (int i = 0; i < TG_NLEG; i++) {
        double s2 = 0;
        int n = 0;
        for (int k = 0; k < NF; k++)
            if (f[k] >= 20 && f[k] <= 200) {
                double q = log(cabs(T[(i * 5) * NF + k]) / cabs(T[(i * 5 + 4) * NF + k]));
                s2 += q * q, n++;
            }
        printf(" %c %.2f", 'A' + i, sqrt(s2 / n));
    }
    printf("\n");
    printf("peaks of mean |T| (Hz):");
    for (int k = 1; k + 1 < NF; k++)
        if (m[k] > m[k - 1] && m[k] >= m[k + 1])
            printf(" %.1f (%.2f)", f[k], m[k]);
    printf("\n");
    const tg_spider *s = &t->s;
    printf("prosoma %.4g g jx %.4g jy %.4g kg m^2 at (%.2f, %.2f) mm; opisthosoma %.4g g jx %.4g "
           "jy %.4g at (%.2f, %.2f) mm\n",
           1e3 * s->pro.mass, s->pro.jx, s->pro.jy, 1e3 * s->pro.cg.x, 1e3 * s->pro.cg.y,
           1e3 * s->opi.mass, s->opi.jx, s->opi.jy, 1e3 * s->opi.cg.x, 1e3 * s->opi.cg.y);
    for (int i = 0; i < TG_NLEG; i++) {
        const tg_leg *l = &s->leg[i];
        printf("leg %c: %.4g g, coxa k %.4g c %.4g, foot k %.4g c %.4g%s\n", 'A' + i, 1e3 * l->mass,
               l->coxa.k, l->coxa.c, l->foot.k, l->foot.c,
               l->lumped ? " (vertical, N/m)" : " (coxa rotational, N m/rad)");
    }
    double fm[2 * TG_MAXDOF], zm[2 * TG_MAXDOF];
    int nm = tg_modes(&t->s, 80, fm, zm, 2 * TG_MAXDOF);
    printf("modes (laws at 80 Hz):");
    for (int i = 0; i < nm && fm[i] < 400; i++)
        printf(" %.1f/%.3f", fm[i], zm[i]);
    printf("\n");
}

static int write_poles(const tg_truth *t, const char *path)
{
    double f[2 * TG_MAXDOF], z[2 * TG_MAXDOF];
    int n = tg_poles(&t->s, f, z, 2 * TG_MAXDOF);
    FILE *fp = fopen(path, "w");
    if (!fp) {
        fprintf(stderr, "truthgen: %s: cannot write\n", path);
        return 1;
    }
    fprintf(fp, "f_hz,zeta\n");
    for (int i = 0; i < n; i++)
        fprintf(fp, "%.12g,%.12g\n", f[i], z[i]);
    if (fclose(fp)) {
        fprintf(stderr, "truthgen: %s: write failed\n", path);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    tg_options o = tg_default_options();
    tg_record_options ro = tg_record_default_options();
    const char *out = NULL, *truth = NULL, *poles = NULL;
    int have_cause = 0, want_peaks = 0, have_noise_seed = 0, also_size_set = 0;
    uint64_t noise_seed = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--cause") && v) {
            if ((o.cause = tg_cause_from_name(v)) < 0) {
                fprintf(stderr, "truthgen: unknown cause '%s'\n", v);
                return 2;
            }
            have_cause = 1, i++;
        } else if (!strcmp(a, "--also") && v) {
            if ((o.also = tg_cause_from_name(v)) < 0 || !tg_cause_listed(o.also) ||
                o.also == 0) {
                fprintf(stderr, "truthgen: --also takes a listed cause, not '%s'\n", v);
                return 2;
            }
            i++;
        } else if (!strcmp(a, "--also-size") && v) {
            o.also_size = atof(v), also_size_set = 1, i++;
        } else if (!strcmp(a, "--size") && v) {
            o.size = atof(v), i++;
        } else if (!strcmp(a, "--seed") && v) {
            o.seed = strtoull(v, NULL, 0), i++;
        } else if (!strcmp(a, "-o") && v) {
            out = v, i++;
        } else if (!strcmp(a, "--truth") && v) {
            truth = v, i++;
        } else if (!strcmp(a, "--poles") && v) {
            poles = v, i++;
        } else if (!strcmp(a, "--noise-seed") && v) {
            noise_seed = strtoull(v, NULL, 0), have_noise_seed = 1, i++;
        } else if (!strcmp(a, "--com") && v) {
            if (sscanf(v, "%lf,%lf", &o.com_dx_mm, &o.com_dy_mm) != 2)
                return usage();
            i++;
        } else if (!strcmp(a, "--coxa") && v) {
            o.coxa_frac = atof(v), i++;
        } else if (!strcmp(a, "--drift") && v) {
            ro.drift = atof(v), i++;
        } else if (!strcmp(a, "--lumped-legs")) {
            o.lumped_legs = 1;
        } else if (!strcmp(a, "--no-scatter")) {
            o.no_scatter = 1;
        } else if (!strcmp(a, "--no-background")) {
            o.no_background = 1;
        } else if (!strcmp(a, "--clean")) {
            ro.artefacts = 0;
        } else if (!strcmp(a, "--control")) {
            o.lumped_legs = o.no_scatter = o.no_background = 1;
            o.com_dx_mm = o.com_dy_mm = 0;
            o.coxa_frac = 1;
            ro.artefacts = 0;
        } else if (!strcmp(a, "--peaks")) {
            want_peaks = 1;
        } else {
            return usage();
        }
    }
    if (!have_cause || (!out && !want_peaks && !poles) || !(o.size >= 0 && o.size <= 1) ||
        !(isnan(o.coxa_frac) || (o.coxa_frac >= 0 && o.coxa_frac <= 1)))
        return usage();
    if (!also_size_set)
        o.also_size = o.size;
    if (o.also >= 0 && (o.also == o.cause || !tg_cause_listed(o.cause) ||
                        !(o.also_size >= 0 && o.also_size <= 1)))
        return usage();
    static tg_truth t;
    tg_truth_build(&o, &t);
    printf("%s\n", t.describe);
    if (want_peaks)
        peaks(&t);
    if (poles && write_poles(&t, poles))
        return 1;
    if (!out)
        return 0;
    char msg[4200];
    if (tg_record_session(&t, &ro, have_noise_seed ? noise_seed : o.seed, out, truth, msg,
                          sizeof msg)) {
        fprintf(stderr, "truthgen: %s\n", msg);
        return 1;
    }
    return 0;
}
