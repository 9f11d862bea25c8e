/* acq_stage.c - the acquisition stage: records -> checked repeats ->
 * acceleration transmissibilities.
 *
 * Design.  Points are processed one at a time so only one point's records
 * are in memory (the per-repeat spectra of the written band are kept for
 * the whole session, ~12 MB for GP-001).  Per point: read and check each
 * repeat (acq_session), drop dropouts (acq_reject), check the decay and
 * choose the window, transform each repeat once, form the per-repeat
 * transmissibilities and their distances to the median.  Whether a repeat
 * is "moved" is then decided against a session-wide robust floor (median +
 * moved_z * 1.4826 MAD of all distances), so the test adapts to the noise of
 * the session instead of a fixed number.  Last, the accepted repeats are
 * averaged (acq_frf), masked, converted to acceleration and
 * delay-compensated.
 */
#include "acq_stage.h"
#include "ema_memory.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_frf.h"
#include "atomic_file.h"
#include "acq_reject.h"

struct acq_stage {
    acq_session *s;
    acq_params p;
    acq_result res;
    int nrep;                 /* repeats per point from the manifest */
    acq_fft *fft;
    acq_dropout *drop;
    double *tref, *tresp;     /* [nrep][nframes] calibrated records of one point */
    double *win;              /* [nframes] exponential window */
    double complex *F, *V;    /* [npoint][nrep][nline] spectra of every repeat */
    double complex *Fa, *Va;  /* [nrep][nline] accepted repeats of one point, packed */
    double *gff;              /* [nline] */
    double *dist;             /* [max(npoint * nrep, nline)] moved distances, session-wide */
    double *scratch;          /* [max(npoint * nrep, nline)] */
    void *block;              /* one allocation holding the per-point result arrays */
};

acq_params acq_default_params(void)
{
    acq_params p;
    p.band_hi_hz = 1000;
    p.mask_floor = 1e-3;
    p.alias_fraction = 0.39;
    p.decay_tail = 0.05;
    p.decay_limit = 0.01;
    p.exp_end = 0.01;
    p.dropout_ratio = 100;
    p.moved_ratio = 3;
    p.moved_z = 6;
    p.moved_lo_hz = 20;
    p.moved_hi_hz = 250;
    p.quality_lo_hz = 20;
    p.quality_hi_hz = 200;
    p.strict = 0;
    return p;
}

static ema_status check_params(const acq_params *p, double fs, ema_error *err)
{
    if (!(p->band_hi_hz >= 1000 && p->band_hi_hz <= fs / 2))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "band top %g Hz must be within [1000, %g] Hz (half the rate)",
                             p->band_hi_hz, fs / 2);
    if (!(p->mask_floor >= 0 && p->mask_floor < 1) ||
        !(p->alias_fraction > 0 && p->alias_fraction <= 0.5) ||
        !(p->decay_tail > 0 && p->decay_tail < 1) || !(p->decay_limit > 0) ||
        !(p->exp_end > 0 && p->exp_end < 1) || !(p->dropout_ratio > 1) ||
        !(p->moved_ratio > 1) || !(p->moved_z >= 0) ||
        !(p->moved_lo_hz >= 0 && p->moved_hi_hz > p->moved_lo_hz) ||
        !(p->quality_lo_hz >= 0 && p->quality_hi_hz > p->quality_lo_hz))
        return ema_error_set(err, EMA_EARG, NULL, 0, "acquisition parameters out of range");
    return EMA_OK;
}

ema_status acq_stage_create(acq_session *s, const acq_params *p, acq_stage **out,
                            ema_error *err)
{
    *out = NULL;
    const acq_manifest *m = acq_session_manifest(s);
    int n = acq_session_nframes(s);
    if (n < ACQ_MIN_FRAMES) {
        const char *why = NULL, *bad = acq_session_first_unusable(s, &why);
        if (bad)
            return ema_error_set(err, EMA_EDATA, acq_session_dir(s), 0,
                                 "no readable record at %g Hz with at least %d frames; "
                                 "the first unusable record, %s: %s",
                                 m->sample_rate_hz, ACQ_MIN_FRAMES, bad, why);
        return ema_error_set(err, EMA_EDATA, acq_session_dir(s), 0,
                             "no readable record at %g Hz with at least %d frames",
                             m->sample_rate_hz, ACQ_MIN_FRAMES);
    }
    ema_status st = check_params(p, m->sample_rate_hz, err);
    if (st)
        return st;
    acq_stage *h = calloc(1, sizeof *h);
    if (!h)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    h->s = s;
    h->p = *p;
    h->nrep = m->repeats;
    acq_result *r = &h->res;
    r->nframes = n;
    r->fs_hz = m->sample_rate_hz;
    r->df_hz = r->fs_hz / (double)n;
    /* band_hi_hz <= fs / 2 and alias_fraction <= 0.5 (check_params): both
       within n / 2 + 1 */
    r->nline = (int)floor(p->band_hi_hz / r->df_hz + 1e-9) + 1;
    if (r->nline > n / 2 + 1)
        r->nline = n / 2 + 1;
    r->alias_line = (int)ceil(p->alias_fraction * r->fs_hz / r->df_hz - 1e-9);
    r->npoint = acq_session_nmeasured(s);
    /* sizes and offsets in size_t: points x repeats x lines can pass INT_MAX */
    size_t R = (size_t)h->nrep, L = (size_t)r->nline, P = (size_t)r->npoint, N = (size_t)n;

    st = acq_fft_create(n, r->nline, &h->fft, err);
    if (!st)
        st = acq_dropout_create(n, h->nrep, &h->drop, err);
    if (st) {
        acq_stage_free(h);
        return st;
    }
    h->tref = malloc(R * N * sizeof *h->tref);
    h->tresp = malloc(R * N * sizeof *h->tresp);
    h->win = malloc(N * sizeof *h->win);
    h->F = malloc(P * R * L * sizeof *h->F);
    h->V = malloc(P * R * L * sizeof *h->V);
    h->Fa = malloc(R * L * sizeof *h->Fa);
    h->Va = malloc(R * L * sizeof *h->Va);
    h->gff = malloc(L * sizeof *h->gff);
    size_t nscr = P * R > L ? P * R : L;
    h->dist = malloc(nscr * sizeof *h->dist);
    h->scratch = malloc(nscr * sizeof *h->scratch);
    r->point = calloc(P, sizeof *r->point);
    /* per point: h1, h2, hrep (complex), coh, sigma, sd_h1, sd_h2, gff (double), repeat
     * states, valid */
    size_t per = (2 + R) * L * sizeof(double complex) + 5 * L * sizeof(double) +
                 R * sizeof(acq_repeat_state) + L;
    /* each point's block starts aligned for any type (valid[] has odd sizes) */
    per = (per + _Alignof(max_align_t) - 1) / _Alignof(max_align_t) * _Alignof(max_align_t);
    h->block = calloc(P ? P : 1, per);
    if (!h->tref || !h->tresp || !h->win || !h->F || !h->V || !h->Fa || !h->Va || !h->gff ||
        !h->dist || !h->scratch || !r->point || !h->block) {
        acq_stage_free(h);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for %zu points", P);
    }
    char *b = h->block;
    int ip = 0;
    for (int i = 0; i < acq_session_npoint(s); i++) {
        const acq_point *pt = acq_session_point(s, i);
        if (!pt->measured)
            continue;
        acq_point_result *pr = &r->point[ip++];
        pr->point = pt;
        /* complex arrays first keep every array aligned for its type */
        pr->h1 = (double complex *)b;
        pr->h2 = pr->h1 + L;
        pr->hrep = pr->h2 + L;
        pr->coh = (double *)(pr->hrep + R * L);
        pr->sigma = pr->coh + L;
        pr->sd_h1 = pr->sigma + L;
        pr->sd_h2 = pr->sd_h1 + L;
        pr->gff = pr->sd_h2 + L;
        pr->repeat = (acq_repeat_state *)(pr->gff + L);
        pr->valid = (unsigned char *)(pr->repeat + R);
        b += per;
    }
    *out = h;
    return EMA_OK;
}

void acq_stage_free(acq_stage *h)
{
    if (!h)
        return;
    acq_fft_free(h->fft);
    acq_dropout_free(h->drop);
    free(h->tref);
    free(h->tresp);
    free(h->win);
    free(h->F);
    free(h->V);
    free(h->Fa);
    free(h->Va);
    free(h->gff);
    free(h->dist);
    free(h->scratch);
    free(h->res.point);
    free(h->block);
    free(h);
}

const acq_result *acq_stage_result(const acq_stage *h) { return &h->res; }
const acq_session *acq_stage_session(const acq_stage *h) { return h->s; }
const acq_params *acq_stage_params(const acq_stage *h) { return &h->p; }

static void reject(acq_repeat_state *rs, acq_reason why, double stat, const char *msg)
{
    rs->reason = why;
    rs->statistic = stat;
    snprintf(rs->message, sizeof rs->message, "%s", msg);
}

/* Report a dropped repeat: a note, or in strict mode the error. */
static ema_status tell(acq_stage *h, int ip, int r, acq_note_fn note, void *user,
                       ema_error *err)
{
    acq_point_result *pr = &h->res.point[ip];
    char path[EMA_PATH_MAX];
    int row = 0;
    for (int i = 0; i < acq_session_npoint(h->s); i++)
        if (acq_session_point(h->s, i) == pr->point)
            row = i;
    ema_status st = acq_session_record_path(h->s, row, r + 1, path, sizeof path, err);
    if (st)
        return st;
    const acq_repeat_state *rs = &pr->repeat[r];
    if (h->p.strict)
        return ema_error_set(err, rs->reason == ACQ_MISSING ? EMA_EMISSING : EMA_EDATA, path, 0,
                             "%s", rs->message);
    if (note) {
        char msg[320];
        snprintf(msg, sizeof msg, "%s; repeat %d left out", rs->message, r + 1);
        note(user, path, 0, msg);
    }
    return EMA_OK;
}

/* Per-repeat acceleration transmissibility of every accepted repeat of
 * point ip, given its mask. */
static void repeat_frfs(acq_stage *h, int ip)
{
    acq_result *res = &h->res;
    acq_point_result *pr = &res->point[ip];
    size_t L = (size_t)res->nline, R = (size_t)h->nrep, P = (size_t)ip;
    const acq_manifest *m = acq_session_manifest(h->s);
    for (size_t r = 0; r < R; r++) {
        double complex *hr = pr->hrep + r * L;
        const double complex *F = h->F + (P * R + r) * L, *V = h->V + (P * R + r) * L;
        for (size_t k = 0; k < L; k++)
            hr[k] = (pr->repeat[r].reason == ACQ_OK && pr->valid[k] && F[k] != 0) ? V[k] / F[k]
                                                                                 : 0;
        acq_frf_convert(res->nline, res->df_hz, m->response.quantity, m->response.delay_s, hr);
    }
}

/* A standard deviation of a response/acceleration ratio in acceleration
 * units: the magnitude of the conversion factor (the delay is a phase). */
static void convert_sd(int L, double df_hz, acq_quantity q, double *sd, double complex *tmp)
{
    for (int k = 0; k < L; k++)
        tmp[k] = sd[k];
    acq_frf_convert(L, df_hz, q, 0.0, tmp);
    for (int k = 0; k < L; k++)
        sd[k] = cabs(tmp[k]);
}

/* Pack the accepted repeats' spectra of point ip and average them. */
static int average_accepted(acq_stage *h, int ip)
{
    acq_result *res = &h->res;
    acq_point_result *pr = &res->point[ip];
    size_t L = (size_t)res->nline, R = (size_t)h->nrep, P = (size_t)ip;
    int na = 0;
    for (size_t r = 0; r < R; r++) {
        if (pr->repeat[r].reason != ACQ_OK)
            continue;
        memcpy(h->Fa + (size_t)na * L, h->F + (P * R + r) * L, L * sizeof *h->Fa);
        memcpy(h->Va + (size_t)na * L, h->V + (P * R + r) * L, L * sizeof *h->Va);
        na++;
    }
    if (na)
        acq_frf_average(na, res->nline, h->Fa, h->Va, pr->h1, pr->h2, pr->coh, h->gff);
    return na;
}

/* The line at f_hz, rounded up (up) or down, limited to 0..nline. */
static int line_at(const acq_result *res, double f_hz, int up)
{
    double k = up ? ceil(f_hz / res->df_hz) : floor(f_hz / res->df_hz);
    return k <= 0 ? 0 : k >= res->nline ? res->nline : (int)k;
}

/* First pass over one point: read, check, dropouts, window, spectra,
 * moved distances. */
static ema_status first_pass(acq_stage *h, int row, int ip, acq_note_fn note, void *user,
                             ema_error *err)
{
    acq_result *res = &h->res;
    acq_point_result *pr = &res->point[ip];
    size_t n = (size_t)res->nframes, L = (size_t)res->nline, R = (size_t)h->nrep,
           P = (size_t)ip;
    const double *vptr[ACQ_MAX_REPEATS];
    int idx[ACQ_MAX_REPEATS], na = 0, nmissing = 0;
    for (size_t r = 0; r < R; r++) {
        acq_issue is;
        ema_status st = acq_record_read(h->s, row, (int)r + 1, h->tref + r * n,
                                        h->tresp + r * n, &is, err);
        if (st)
            return st;
        if (is.reason) {
            reject(&pr->repeat[r], is.reason, is.statistic, is.message);
            nmissing += is.reason == ACQ_MISSING;
            continue;
        }
        vptr[na] = h->tresp + r * n;
        idx[na++] = (int)r;
    }
    /* a point with no record at all is one note (from the session), not R */
    for (size_t r = 0; r < R && nmissing < (int)R; r++)
        if (pr->repeat[r].reason != ACQ_OK) {
            ema_status st = tell(h, ip, (int)r, note, user, err);
            if (st)
                return st;
        }
    double stat[ACQ_MAX_REPEATS];
    acq_dropout_run(h->drop, na, vptr, stat);
    int nkeep = 0;
    for (int a = 0; a < na; a++) {
        acq_repeat_state *rs = &pr->repeat[idx[a]];
        rs->dropout_ratio = stat[a];
        if (stat[a] > h->p.dropout_ratio) {
            char msg[200];
            snprintf(msg, sizeof msg,
                     "LDV dropout: a burst with %.3g times the broadband energy of the other "
                     "repeats (limit %g)",
                     stat[a], h->p.dropout_ratio);
            reject(rs, ACQ_DROPOUT, stat[a], msg);
            ema_status st = tell(h, ip, idx[a], note, user, err);
            if (st)
                return st;
        } else {
            idx[nkeep++] = idx[a];
        }
    }
    /* decay check over the kept repeats: one window for the whole point */
    pr->decay_ratio = 0;
    for (int a = 0; a < nkeep; a++) {
        double q =
            acq_decay_ratio(h->tresp + (size_t)idx[a] * n, res->nframes, h->p.decay_tail);
        if (q > pr->decay_ratio)
            pr->decay_ratio = q;
    }
    const double *w = NULL;
    pr->tau_s = 0;
    if (nkeep && pr->decay_ratio > h->p.decay_limit) {
        const double *ref = h->tref + (size_t)idx[0] * n;
        int i0 = 0;
        for (int i = 1; i < res->nframes; i++)
            if (fabs(ref[i]) > fabs(ref[i0]))
                i0 = i;
        pr->tau_s = (double)(res->nframes - i0) / res->fs_hz / log(1.0 / h->p.exp_end);
        acq_exp_window(res->nframes, res->fs_hz, i0, pr->tau_s, h->win);
        w = h->win;
    }
    for (int a = 0; a < nkeep; a++) {
        size_t r = (size_t)idx[a];
        acq_fft_run(h->fft, h->tref + r * n, w, h->F + (P * R + r) * L);
        acq_fft_run(h->fft, h->tresp + r * n, w, h->V + (P * R + r) * L);
    }
    pr->naccepted = nkeep;
    if (nkeep >= 3) {
        average_accepted(h, ip);
        acq_frf_mask(res->nline, h->gff, h->p.mask_floor, res->alias_line, pr->valid);
        repeat_frfs(h, ip);
        double complex *packed = h->Fa; /* reuse: accepted rows of hrep */
        for (int a = 0; a < nkeep; a++)
            memcpy(packed + (size_t)a * L, pr->hrep + (size_t)idx[a] * L, L * sizeof *packed);
        double d[ACQ_MAX_REPEATS];
        int lo = line_at(res, h->p.moved_lo_hz, 1), hi = line_at(res, h->p.moved_hi_hz, 0) + 1;
        acq_moved_distance(nkeep, res->nline, packed, pr->valid, lo, hi, d);
        for (int a = 0; a < nkeep; a++) {
            pr->repeat[idx[a]].moved_distance = d[a];
            pr->repeat[idx[a]].moved_tested = 1;
        }
    }
    return EMA_OK;
}

static void quality(acq_stage *h, acq_point_result *pr)
{
    const acq_result *res = &h->res;
    int lo = line_at(res, h->p.quality_lo_hz, 1), hi = line_at(res, h->p.quality_hi_hz, 0);
    double s = 0;
    int n = 0, good = 0;
    for (int k = lo; k <= hi && k < res->nline; k++) {
        if (!pr->valid[k])
            continue;
        s += pr->coh[k];
        good += pr->coh[k] >= 0.9;
        n++;
    }
    pr->mean_coh = n ? s / (double)n : 0;
    pr->frac_coh_090 = n ? (double)good / (double)n : 0;
}

ema_status acq_stage_process(acq_stage *h, acq_note_fn note, void *user, ema_error *err)
{
    acq_session *s = h->s;
    acq_result *res = &h->res;
    size_t L = (size_t)res->nline, R = (size_t)h->nrep;
    const acq_manifest *m = acq_session_manifest(s);
    for (int i = 0; i < acq_session_nnote(s); i++) {
        const acq_note *nt = acq_session_note(s, i);
        if (h->p.strict)
            return ema_error_set(err, EMA_EDATA, nt->file, nt->line, "%s", nt->message);
        if (note)
            note(user, nt->file, nt->line, nt->message);
    }
    int ip = 0;
    for (int row = 0; row < acq_session_npoint(s); row++) {
        if (!acq_session_point(s, row)->measured)
            continue;
        ema_status st = first_pass(h, row, ip, note, user, err);
        if (st)
            return st;
        ip++;
    }
    /* moved: session-wide floor from every distance measured */
    int nd = 0; /* at most ACQ_MAX_POINTS x ACQ_MAX_REPEATS */
    for (int p = 0; p < res->npoint; p++)
        if (res->point[p].naccepted >= 3)
            for (size_t r = 0; r < R; r++)
                if (res->point[p].repeat[r].reason == ACQ_OK)
                    h->dist[nd++] = res->point[p].repeat[r].moved_distance;
    double scale, med = acq_robust_stats(h->dist, nd, h->scratch, &scale);
    res->moved_floor = med + h->p.moved_z * scale;
    for (int p = 0; p < res->npoint; p++) {
        acq_point_result *pr = &res->point[p];
        if (pr->naccepted < 3)
            continue;
        double d[ACQ_MAX_REPEATS], ratio;
        int idx[ACQ_MAX_REPEATS], na = 0;
        for (size_t r = 0; r < R; r++)
            if (pr->repeat[r].reason == ACQ_OK) {
                d[na] = pr->repeat[r].moved_distance;
                idx[na++] = (int)r;
            }
        int bad = acq_moved_pick(na, d, h->p.moved_ratio, res->moved_floor, &ratio);
        if (bad < 0)
            continue;
        char msg[200];
        snprintf(msg, sizeof msg,
                 "moved: transmissibility %.3g (relative) from the median, %.3g times the next "
                 "repeat (limits %g, %.3g)",
                 d[bad], ratio, h->p.moved_ratio, res->moved_floor);
        reject(&pr->repeat[idx[bad]], ACQ_MOVED, d[bad], msg);
        pr->naccepted--;
        ema_status st = tell(h, p, idx[bad], note, user, err);
        if (st)
            return st;
    }
    /* final estimates from the accepted repeats */
    for (int p = 0; p < res->npoint; p++) {
        acq_point_result *pr = &res->point[p];
        int na = average_accepted(h, p);
        pr->naccepted = na;
        acq_frf_jackknife(na, res->nline, h->Fa, h->Va, pr->sd_h1, pr->sd_h2);
        if (!na) {
            pr->excluded = 1;
            snprintf(pr->excluded_why, sizeof pr->excluded_why, "no good repeat of %d", h->nrep);
            res->nexcluded++;
            memset(pr->valid, 0, L);
            pr->nmasked = res->nline;
            char path[EMA_PATH_MAX];
            ema_status st = ema_path_join(path, sizeof path, acq_session_dir(s), m->points, err);
            if (st)
                return st;
            if (h->p.strict)
                return ema_error_set(err, EMA_EDATA, path, pr->point->line,
                                     "point %s: %s", pr->point->name, pr->excluded_why);
            if (note) {
                char msg[400];
                snprintf(msg, sizeof msg, "point %s excluded: %s", pr->point->name,
                         pr->excluded_why);
                note(user, path, pr->point->line, msg);
            }
            continue;
        }
        int nl = res->nline;
        pr->nmasked = acq_frf_mask(nl, h->gff, h->p.mask_floor, res->alias_line, pr->valid);
        memcpy(pr->gff, h->gff, L * sizeof *pr->gff);
        acq_frf_convert(nl, res->df_hz, m->response.quantity, m->response.delay_s, pr->h1);
        acq_frf_convert(nl, res->df_hz, m->response.quantity, m->response.delay_s, pr->h2);
        convert_sd(nl, res->df_hz, m->response.quantity, pr->sd_h1, h->Fa);
        convert_sd(nl, res->df_hz, m->response.quantity, pr->sd_h2, h->Fa);
        for (size_t k = 0; k < L; k++)
            if (!pr->valid[k]) {
                pr->h1[k] = pr->h2[k] = 0;
                pr->coh[k] = 0;
                pr->sd_h1[k] = pr->sd_h2[k] = 0;
            }
        repeat_frfs(h, p);
        int np = 0;
        for (size_t r = 0; r < R; r++)
            if (pr->repeat[r].reason == ACQ_OK)
                memcpy(h->Fa + (size_t)np++ * L, pr->hrep + r * L, L * sizeof *h->Fa);
        acq_frf_sigma(np, nl, h->Fa, pr->sigma);
        quality(h, pr);
    }
    if (res->nexcluded == res->npoint)
        return ema_error_set(err, EMA_EDATA, acq_session_dir(s), 0,
                             "no point has a good repeat; nothing to write");
    /* where the mean plate spectrum drops 20 dB below its plateau */
    int lo = line_at(res, h->p.quality_lo_hz, 1), hi = line_at(res, h->p.quality_hi_hz, 0);
    for (size_t k = 0; k < L; k++) {
        double g = 0;
        int nr = 0;
        for (int p = 0; p < res->npoint; p++)
            for (size_t r = 0; r < R; r++)
                if (res->point[p].repeat[r].reason == ACQ_OK) {
                    double complex f = h->F[((size_t)p * R + r) * L + k];
                    g += creal(f) * creal(f) + cimag(f) * cimag(f);
                    nr++;
                }
        h->gff[k] = nr ? g / (double)nr : 0;
    }
    int nq = 0;
    for (int k = lo; k <= hi && k < res->nline; k++)
        h->scratch[nq++] = h->gff[k];
    double sc, plateau = acq_robust_stats(h->scratch, nq, h->dist, &sc);
    res->plate_drop_hz = 0;
    for (int k = hi; k < res->nline; k++)
        if (h->gff[k] < 0.01 * plateau) {
            res->plate_drop_hz = (double)k * res->df_hz;
            break;
        }
    return EMA_OK;
}

/* The address space acquire needs for session s, MB: a fixed part, about
 * 34 kB a measured point (its transmissibilities, repeats and figures) and
 * 80 bytes a frame of the record length (one record's samples, windows
 * and spectra in flight), fitted to what runs needed under ulimit -v:
 * 218 MB for GP-001 (50 points, 32 768 frames), about 560 MB for 10 000
 * points, 1.44 GB for 150 records of 2^24 frames. */
static double acquire_need_mb(const acq_session *s)
{
    return 215.0 + 0.034 * acq_session_nmeasured(s) + 80e-6 * acq_session_nframes(s);
}

ema_status acq_stage_run(const char *session_dir, const char *out_dir, const acq_params *p,
                         acq_note_fn note, void *user, ema_error *err)
{
    acq_session *s = NULL;
    acq_stage *h = NULL;
    ema_status st = acq_session_open(session_dir, &s, err);
    if (!st) {
        /* refused before the records are read, not part-way */
        char what[160];
        snprintf(what, sizeof what, "acquire of %d points x %d repeats of %d frames",
                 acq_session_nmeasured(s), acq_session_manifest(s)->repeats,
                 acq_session_nframes(s));
        st = ema_memory_check(acquire_need_mb(s), what, session_dir, err);
    }
    if (!st)
        st = acq_stage_create(s, p, &h, err);
    if (!st)
        st = acq_stage_process(h, note, user, err);
    if (!st)
        st = acq_stage_write(h, out_dir, err);
    acq_stage_free(h);
    acq_session_free(s);
    return st;
}
