/* idf_coverage.c - see idf_coverage.h. */
#include "idf_coverage.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"
#include "tmpdir.h"

static const char *ema_bin(void)
{
    const char *b = getenv("EMA_BIN");
    return b && *b ? b : "build/ema";
}

static int read_poles(const char *path, cov_tally *t)
{
    FILE *fp = fopen(path, "r");
    char line[256];
    t->npole = 0;
    if (!fp || !fgets(line, sizeof line, fp)) {
        if (fp)
            fclose(fp);
        return -1;
    }
    double f, z;
    while (fgets(line, sizeof line, fp) && t->npole < COV_MAX_MODES)
        if (sscanf(line, "%lf,%lf", &f, &z) == 2 && f < 400.0)
            t->f_true[t->npole] = f, t->z_true[t->npole++] = z;
    fclose(fp);
    return t->npole > 0 ? 0 : -1;
}

static void tally_modes(const idf_modes_file *m, cov_tally *t)
{
    for (int q = 0; q < m->res.nmode; q++) {
        const idf_mode *md = &m->res.modes[q];
        int b = -1;
        for (int p = 0; p < t->npole; p++)
            if (b < 0 || fabs(t->f_true[p] - md->freq_hz) < fabs(t->f_true[b] - md->freq_hz))
                b = p;
        if (b < 0 || fabs(md->freq_hz / t->f_true[b] - 1.0) > 0.05) {
            t->unpaired++;
            continue;
        }
        if (!(md->int_f_hz > 0.0 && md->int_zeta > 0.0)) {
            t->no_interval++;
            continue;
        }
        double ef = fabs(md->freq_hz - t->f_true[b]) / md->int_f_hz;
        double ez = fabs(md->zeta - t->z_true[b]) / md->int_zeta;
        t->found[b]++, t->hold_f[b] += ef <= 1.0, t->hold_z[b] += ez <= 1.0;
        t->ratio_f[b] += ef, t->ratio_z[b] += ez;
        t->worst_f[b] = fmax(t->worst_f[b], ef), t->worst_z[b] = fmax(t->worst_z[b], ez);
        t->sum_rel_f[b] += md->freq_hz / t->f_true[b] - 1.0;
        t->sum_rel_z[b] += md->zeta / t->z_true[b] - 1.0;
    }
}

static int one_session(const char *gen, const char *tmp, unsigned animal, uint64_t seed,
                       cov_tally *t)
{
    char dir[1024], cmd[12288], errp[1100], msg[400];
    snprintf(dir, sizeof dir, "%.900s/a%u_n%llu", tmp, animal, (unsigned long long)seed);
    snprintf(errp, sizeof errp, "%s.err", dir);
    snprintf(cmd, sizeof cmd,
             "(mkdir -p '%s' && '%.1000s' --cause none --size 0 --seed %u --noise-seed %llu "
             "-o '%s/session' --poles '%s/poles.csv' && '%.1000s' acquire '%s/session' -o "
             "'%s/out' --quiet && '%.1000s' identify '%s/out' --quiet)",
             dir, gen, animal, (unsigned long long)seed, dir, dir, ema_bin(), dir, dir, ema_bin(),
             dir);
    if (tmpdir_run(cmd, errp, msg, sizeof msg) != 0) {
        if (!t->why[0])
            snprintf(t->why, sizeof t->why, "animal %u noise %llu: %.400s", animal,
                     (unsigned long long)seed, msg);
        tmpdir_remove(dir);
        return -1;
    }
    char path[4200];
    snprintf(path, sizeof path, "%s/poles.csv", dir);
    int st = t->npole == 0 ? read_poles(path, t) : 0;
    idf_modes_file *m = NULL;
    ema_error err;
    snprintf(path, sizeof path, "%s/out/modes.json", dir);
    if (!st && idf_modes_read(path, &m, &err) == EMA_OK)
        tally_modes(m, t);
    else
        st = -1;
    idf_modes_free(m);
    if (!getenv("EMA_TRUTH_KEEP"))
        tmpdir_remove(dir);
    return st;
}

void cov_run(const char *truthgen, const char *tmp, unsigned animal, uint64_t seed0, int nseed,
             cov_tally *t)
{
    memset(t, 0, sizeof *t);
    /* the poles are the animal's: read from the first session that runs */
    for (int i = 0; i < nseed; i++) {
        if (one_session(truthgen, tmp, animal, seed0 + (uint64_t)i, t))
            t->failed++;
        else
            t->sessions++;
    }
}

void cov_print(const cov_tally *t, unsigned animal)
{
    printf("# animal %u: %d sessions (%d failed), %d unpaired modes, %d without interval\n",
           animal, t->sessions, t->failed, t->unpaired, t->no_interval);
    for (int p = 0; p < t->npole; p++) {
        int n = t->found[p];
        if (!n)
            continue;
        printf("#   %7.2f Hz zeta %.4f: found %d; f held %d (%.0f %%), mean |e|/hw %.2f, worst %.2f, "
               "bias %+.3f %%; zeta held %d (%.0f %%), mean |e|/hw %.2f, worst %.2f, bias %+.2f %%\n",
               t->f_true[p], t->z_true[p], n, t->hold_f[p], 100.0 * t->hold_f[p] / n,
               t->ratio_f[p] / n, t->worst_f[p], 100.0 * t->sum_rel_f[p] / n, t->hold_z[p],
               100.0 * t->hold_z[p] / n, t->ratio_z[p] / n, t->worst_z[p],
               100.0 * t->sum_rel_z[p] / n);
    }
}
