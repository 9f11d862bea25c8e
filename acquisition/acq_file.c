/* acq_file.c - acquire.json: the acquisition's result as plain structs
 * (acq_file_make), written (acq_file_json), read back with every key
 * checked (acq_file_read).  Writer and reader sit side by side, one pair
 * per part of the file; test_acq_file checks write -> read -> write.
 */
#include "acq_file.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_session_impl.h" /* ACQ_MAX_NOTES, ACQ_MAX_EXTRA */
#include "json_in.h"

static const char ESTIMATOR[] = "H1 over repeats, one block per repeat";

void acq_file_free(acq_file *f)
{
    if (!f)
        return;
    /* a reader that could not allocate the points has npoint set and no point */
    for (int i = 0; f->point && i < f->npoint; i++) {
        free(f->point[i].range);
        free(f->point[i].repeat);
    }
    free(f->point);
    free(f->note);
    free(f->extra);
    free(f);
}

static const char *quantity_name(acq_quantity q)
{
    return q == ACQ_VELOCITY ? "velocity" : q == ACQ_DISPLACEMENT ? "displacement" : "acceleration";
}

/* --- from a processed acquisition ----------------------------------------- */

static int row_of(const acq_session *s, const acq_point *pt)
{
    for (int i = 0; i < acq_session_npoint(s); i++)
        if (acq_session_point(s, i) == pt)
            return i;
    return 0;
}

/* The masked runs of valid[nline] into p->range. */
static ema_status make_ranges(const acq_point_result *pr, int nline, acq_file_point *p)
{
    for (int pass = 0; pass < 2; pass++) {
        int n = 0;
        for (int k = 0; k < nline;) {
            if (pr->valid[k]) {
                k++;
                continue;
            }
            int e = k;
            while (e + 1 < nline && !pr->valid[e + 1])
                e++;
            if (pass)
                p->range[n][0] = k, p->range[n][1] = e;
            n++;
            k = e + 1;
        }
        if (!pass && !(p->range = malloc((size_t)(n ? n : 1) * sizeof *p->range)))
            return EMA_ENOMEM;
        p->nrange = n;
    }
    return EMA_OK;
}

static ema_status make_point(const acq_stage *h, const acq_point_result *pr, acq_file_point *p,
                             acq_file *f)
{
    const acq_session *s = acq_stage_session(h);
    const acq_result *res = acq_stage_result(h);
    int nrep = acq_session_manifest(s)->repeats;
    snprintf(p->name, sizeof p->name, "%s", pr->point->name);
    snprintf(p->part, sizeof p->part, "%s", pr->point->part);
    p->row = pr->point->row;
    p->excluded = pr->excluded;
    snprintf(p->excluded_why, sizeof p->excluded_why, "%s", pr->excluded ? pr->excluded_why : "");
    p->accepted = pr->naccepted;
    p->tau_s = pr->tau_s > 0 ? pr->tau_s : 0;
    p->decay_ratio = pr->decay_ratio, p->mean_coh = pr->mean_coh;
    p->frac_coh_090 = pr->frac_coh_090, p->masked_lines = pr->nmasked;
    if (make_ranges(pr, res->nline, p) ||
        !(p->repeat = calloc((size_t)(nrep ? nrep : 1), sizeof *p->repeat)))
        return EMA_ENOMEM;
    p->nrepeat = nrep;
    for (int r = 0; r < nrep; r++) {
        const acq_repeat_state *rs = &pr->repeat[r];
        acq_file_repeat *o = &p->repeat[r];
        o->repeat = r + 1;
        o->has_file = acq_session_record_path(s, row_of(s, pr->point), r + 1, o->file,
                                              sizeof o->file, NULL) == EMA_OK;
        o->reason = rs->reason;
        if (rs->reason) {
            o->statistic = rs->statistic;
            snprintf(o->message, sizeof o->message, "%s", rs->message);
            f->repeats_rejected++;
            f->rejected_by_reason[rs->reason]++;
        } else {
            f->repeats_accepted++;
        }
        o->dropout_ratio = rs->dropout_ratio;
        o->moved_tested = rs->moved_tested;
        o->moved_distance = rs->moved_tested ? rs->moved_distance : 0;
    }
    return EMA_OK;
}

static ema_status make_lists(const acq_session *s, acq_file *f)
{
    int nn = acq_session_nnote(s), ne = acq_session_nextra(s);
    f->note = calloc((size_t)(nn ? nn : 1), sizeof *f->note);
    f->extra = calloc((size_t)(ne ? ne : 1), sizeof *f->extra);
    if (!f->note || !f->extra)
        return EMA_ENOMEM;
    for (int i = 0; i < nn; i++)
        f->note[i] = *acq_session_note(s, i);
    for (int i = 0; i < ne; i++)
        f->extra[i] = *acq_session_extra(s, i);
    f->nnote = nn, f->nextra = ne;
    return EMA_OK;
}

ema_status acq_file_make(const acq_stage *h, acq_file **out, ema_error *err)
{
    *out = NULL;
    const acq_result *res = acq_stage_result(h);
    const acq_session *s = acq_stage_session(h);
    const acq_params *p = acq_stage_params(h);
    const acq_manifest *m = acq_session_manifest(s);
    acq_file *f = calloc(1, sizeof *f);
    if (!f || !(f->point = calloc((size_t)(res->npoint ? res->npoint : 1), sizeof *f->point))) {
        free(f);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for acquire.json");
    }
    snprintf(f->specimen, sizeof f->specimen, "%s", m->specimen);
    snprintf(f->session, sizeof f->session, "%s", acq_session_dir(s));
    snprintf(f->session_id, sizeof f->session_id, "%s", acq_session_id(s));
    f->fs_hz = res->fs_hz, f->df_hz = res->df_hz;
    f->frames = res->nframes, f->lines = res->nline;
    f->band_hi_hz = (double)(res->nline - 1) * res->df_hz;
    f->alias_free_hz = (double)res->alias_line * res->df_hz;
    f->plate_drop_hz = res->plate_drop_hz;
    f->quantity = m->response.quantity;
    f->delay_us = m->response.delay_s * 1e6;
    f->mask_floor = p->mask_floor, f->dropout_ratio = p->dropout_ratio;
    f->moved_ratio = p->moved_ratio, f->moved_floor = res->moved_floor;
    f->moved_band_hz[0] = p->moved_lo_hz, f->moved_band_hz[1] = p->moved_hi_hz;
    f->decay_limit = p->decay_limit, f->clip_level = ACQ_CLIP_LEVEL, f->clip_run = ACQ_CLIP_RUN;
    f->quality_band_hz[0] = p->quality_lo_hz, f->quality_band_hz[1] = p->quality_hi_hz;
    ema_status st = EMA_OK;
    double coh_sum = 0;
    int coh_n = 0;
    for (int i = 0; i < res->npoint && !st; i++) {
        const acq_point_result *pr = &res->point[i];
        f->npoint = i + 1; /* freed up to here on failure */
        st = make_point(h, pr, &f->point[i], f);
        f->points_excluded += pr->excluded;
        if (!pr->excluded)
            coh_sum += pr->mean_coh, coh_n++;
    }
    f->mean_coh = coh_n ? coh_sum / coh_n : 0;
    if (!st)
        st = make_lists(s, f);
    if (st) {
        acq_file_free(f);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for acquire.json");
    }
    *out = f;
    return EMA_OK;
}

/* --- writing ------------------------------------------------------------- */

static json_t *pair(ema_json_guard *g, const char *what, double a, double b)
{
    json_t *v = json_array();
    ema_jappend(g, v, what, ema_jreal(g, what, a));
    ema_jappend(g, v, what, ema_jreal(g, what, b));
    return v;
}

static json_t *repeat_json(const acq_file_repeat *r, ema_json_guard *g)
{
    json_t *o = json_object();
    ema_jset(g, o, "repeat", json_integer(r->repeat));
    if (r->has_file)
        ema_jset(g, o, "file", json_string(r->file));
    ema_jset(g, o, "status", json_string(r->reason ? "rejected" : "accepted"));
    if (r->reason) {
        ema_jset(g, o, "reason", json_string(acq_reason_name(r->reason)));
        ema_jset(g, o, "statistic", ema_jreal(g, "statistic", r->statistic));
        ema_jset(g, o, "message", json_string(r->message));
    }
    ema_jset(g, o, "dropout_ratio", ema_jreal(g, "dropout_ratio", r->dropout_ratio));
    if (r->moved_tested)
        ema_jset(g, o, "moved_distance", ema_jreal(g, "moved_distance", r->moved_distance));
    return o;
}

static json_t *point_json(const acq_file_point *p, ema_json_guard *g)
{
    json_t *o = json_object();
    ema_jset(g, o, "name", json_string(p->name));
    ema_jset(g, o, "row", json_integer(p->row));
    ema_jset(g, o, "part", json_string(p->part));
    ema_jset(g, o, "status", json_string(p->excluded ? "excluded" : "ok"));
    if (p->excluded)
        ema_jset(g, o, "reason", json_string(p->excluded_why));
    ema_jset(g, o, "accepted", json_integer(p->accepted));
    json_t *win = json_object();
    ema_jset(g, win, "type", json_string(p->tau_s > 0 ? "exponential" : "rectangular"));
    if (p->tau_s > 0)
        ema_jset(g, win, "tau_s", ema_jreal(g, "tau_s", p->tau_s));
    ema_jset(g, o, "window", win);
    ema_jset(g, o, "decay_ratio", ema_jreal(g, "decay_ratio", p->decay_ratio));
    ema_jset(g, o, "mean_coherence_quality_band", ema_jreal(g, "mean_coherence", p->mean_coh));
    ema_jset(g, o, "fraction_coherence_ge_0_9",
             ema_jreal(g, "fraction_coherence", p->frac_coh_090));
    ema_jset(g, o, "masked_lines", json_integer(p->masked_lines));
    json_t *ranges = json_array();
    for (int k = 0; k < p->nrange; k++)
        ema_jappend(g, ranges, "a",
                    json_pack("[I,I]", (json_int_t)p->range[k][0], (json_int_t)p->range[k][1]));
    ema_jset(g, o, "masked_ranges", ranges);
    json_t *reps = json_array();
    for (int r = 0; r < p->nrepeat; r++)
        ema_jappend(g, reps, "reps", repeat_json(&p->repeat[r], g));
    ema_jset(g, o, "repeats", reps);
    return o;
}

static void head_json(json_t *root, const acq_file *f, ema_json_guard *g)
{
    ema_jset(g, root, "specimen", json_string(f->specimen));
    ema_jset(g, root, "session", json_string(f->session));
    if (f->session_id[0])
        ema_jset(g, root, "session_id", json_string(f->session_id));
    ema_jset(g, root, "sample_rate_hz", ema_jreal(g, "sample_rate_hz", f->fs_hz));
    ema_jset(g, root, "frames", json_integer(f->frames));
    ema_jset(g, root, "line_spacing_hz", ema_jreal(g, "line_spacing_hz", f->df_hz));
    ema_jset(g, root, "band_hz", pair(g, "band", 0.0, f->band_hi_hz));
    ema_jset(g, root, "lines", json_integer(f->lines));
    ema_jset(g, root, "alias_free_hz", ema_jreal(g, "alias_free_hz", f->alias_free_hz));
    ema_jset(g, root, "plate_minus_20db_hz", ema_jreal(g, "plate_minus_20db_hz", f->plate_drop_hz));
    ema_jset(g, root, "response_quantity", json_string(quantity_name(f->quantity)));
    ema_jset(g, root, "delay_us", ema_jreal(g, "delay_us", f->delay_us));
    ema_jset(g, root, "estimator", json_string(ESTIMATOR));
    json_t *th = json_object();
    ema_jset(g, th, "mask_floor", ema_jreal(g, "mask_floor", f->mask_floor));
    ema_jset(g, th, "dropout_ratio", ema_jreal(g, "dropout_ratio", f->dropout_ratio));
    ema_jset(g, th, "moved_ratio", ema_jreal(g, "moved_ratio", f->moved_ratio));
    ema_jset(g, th, "moved_floor", ema_jreal(g, "moved_floor", f->moved_floor));
    ema_jset(g, th, "moved_band_hz",
             pair(g, "moved_band", f->moved_band_hz[0], f->moved_band_hz[1]));
    ema_jset(g, th, "decay_limit", ema_jreal(g, "decay_limit", f->decay_limit));
    ema_jset(g, th, "clip_level", ema_jreal(g, "clip_level", f->clip_level));
    ema_jset(g, th, "clip_run", json_integer(f->clip_run));
    ema_jset(g, root, "thresholds", th);
}

json_t *acq_file_json(const acq_file *f, ema_json_guard *g)
{
    json_t *root = json_object();
    head_json(root, f, g);
    json_t *points = json_array(), *excluded = json_array();
    for (int i = 0; i < f->npoint; i++) {
        const acq_file_point *p = &f->point[i];
        ema_jappend(g, points, "points", point_json(p, g));
        if (p->excluded)
            ema_jappend(g, excluded, "excluded",
                        json_pack("{s:s,s:s}", "name", p->name, "reason", p->excluded_why));
    }
    json_t *sum = json_object();
    ema_jset(g, sum, "points", json_integer(f->npoint));
    ema_jset(g, sum, "points_excluded", json_integer(f->points_excluded));
    ema_jset(g, sum, "repeats_accepted", json_integer(f->repeats_accepted));
    ema_jset(g, sum, "repeats_rejected", json_integer(f->repeats_rejected));
    json_t *br = json_object();
    for (int k = 1; k < ACQ_NREASONS; k++)
        if (f->rejected_by_reason[k])
            ema_jset(g, br, acq_reason_name((acq_reason)k), json_integer(f->rejected_by_reason[k]));
    ema_jset(g, sum, "rejected_by_reason", br);
    ema_jset(g, sum, "quality_band_hz",
             pair(g, "quality_band", f->quality_band_hz[0], f->quality_band_hz[1]));
    ema_jset(g, sum, "mean_coherence_quality_band", ema_jreal(g, "mean_coherence", f->mean_coh));
    ema_jset(g, root, "summary", sum);
    ema_jset(g, root, "points", points);
    ema_jset(g, root, "excluded_points", excluded);
    json_t *notes = json_array();
    for (int i = 0; i < f->nnote; i++)
        ema_jappend(g, notes, "notes",
                    json_pack("{s:s,s:I,s:s}", "file", f->note[i].file, "line",
                              (json_int_t)f->note[i].line, "message", f->note[i].message));
    ema_jset(g, root, "notes", notes);
    json_t *extra = json_array();
    for (int i = 0; i < f->nextra; i++) {
        const acq_extra *e = &f->extra[i];
        ema_jappend(g, extra, "extra",
                    json_pack("{s:s,s:s,s:s,s:I}", "section", e->section, "key", e->key, "value",
                              e->value, "line", (json_int_t)e->line));
    }
    ema_jset(g, root, "manifest_extra", extra);
    return root;
}

/* --- reading --------------------------------------------------------------- */

typedef ema_jin_ctx rd;

#define REAL(o, key, at, v) ema_jin_real(o, key, c->file, at, v, c->err)
#define INT(o, key, at, v) ema_jin_int(o, key, c->file, at, v, c->err)
#define STR(o, key, at, buf) ema_jin_string(o, key, c->file, at, buf, sizeof buf, c->err)
#define OBJ(o, key, at, v) ema_jin_object(o, key, c->file, at, v, c->err)
#define ELEM(a, i, at, key, ai, o) ema_jin_item(a, i, c->file, at, key, ai, sizeof ai, o, c->err)
#define BAD(at, key, ...) ema_jin_bad(c->file, at, key, c->err, __VA_ARGS__)

/* A reason word back to its value; ACQ_NREASONS when unknown. */
static acq_reason reason_of(const char *w)
{
    int r = 1;
    while (r < ACQ_NREASONS && strcmp(w, acq_reason_name((acq_reason)r)))
        r++;
    return (acq_reason)r;
}

static ema_status read_repeat(const rd *c, const json_t *o, const char *ai, int i,
                              acq_file_repeat *r)
{
    char status[16], why[32];
    EMA_TRY(INT(o, "repeat", ai, &r->repeat));
    if (r->repeat != i + 1)
        return BAD(ai, "repeat", "%d, expected %d", r->repeat, i + 1);
    if ((r->has_file = json_object_get(o, "file") != NULL))
        EMA_TRY(STR(o, "file", ai, r->file));
    EMA_TRY(STR(o, "status", ai, status));
    if (strcmp(status, "accepted") && strcmp(status, "rejected"))
        return BAD(ai, "status", "\"%s\", expected accepted or rejected", status);
    r->reason = ACQ_OK;
    if (status[0] == 'r') {
        EMA_TRY(STR(o, "reason", ai, why));
        if ((r->reason = reason_of(why)) == ACQ_NREASONS)
            return BAD(ai, "reason", "\"%s\" is not a reason", why);
        EMA_TRY(REAL(o, "statistic", ai, &r->statistic));
        EMA_TRY(STR(o, "message", ai, r->message));
    } else if (json_object_get(o, "reason") || json_object_get(o, "message")) {
        return BAD(ai, "reason", "given for an accepted repeat");
    }
    EMA_TRY(REAL(o, "dropout_ratio", ai, &r->dropout_ratio));
    if ((r->moved_tested = json_object_get(o, "moved_distance") != NULL))
        EMA_TRY(REAL(o, "moved_distance", ai, &r->moved_distance));
    return EMA_OK;
}

/* The masked runs: increasing, disjoint, within the lines. */
static ema_status read_ranges(const rd *c, const json_t *o, const char *ai, int nline,
                              acq_file_point *p)
{
    const json_t *a;
    char ap[600];
    EMA_TRY(
        ema_jin_array_max(o, "masked_ranges", c->file, ai, (size_t)nline, &a, &p->nrange, c->err));
    if (!(p->range = malloc((size_t)(p->nrange ? p->nrange : 1) * sizeof *p->range)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    ema_jin_path(ap, sizeof ap, ai, "masked_ranges", 0);
    int masked = 0;
    for (int k = 0; k < p->nrange; k++) {
        const json_t *r = json_array_get(a, (size_t)k);
        json_t *lo = json_array_get(r, 0), *hi = json_array_get(r, 1);
        if (json_array_size(r) != 2 || !json_is_integer(lo) || !json_is_integer(hi))
            return BAD(ap, NULL, "element %d is not a [first, last] pair of lines", k);
        p->range[k][0] = (int)json_integer_value(lo), p->range[k][1] = (int)json_integer_value(hi);
        if (json_integer_value(lo) < (k ? p->range[k - 1][1] + 2 : 0) ||
            json_integer_value(hi) < json_integer_value(lo) || json_integer_value(hi) >= nline)
            return BAD(ap, NULL, "[%lld, %lld] is not a run of lines after the previous one",
                       (long long)json_integer_value(lo), (long long)json_integer_value(hi));
        masked += p->range[k][1] - p->range[k][0] + 1;
    }
    if (masked != p->masked_lines)
        return BAD(ai, "masked_lines", "%d, the ranges hold %d", p->masked_lines, masked);
    return EMA_OK;
}

static ema_status read_point(const rd *c, const json_t *o, const char *ai, int nline,
                             acq_file_point *p)
{
    const json_t *win, *reps, *ro;
    char status[16], type[16], at[600], aj[700];
    EMA_TRY(STR(o, "name", ai, p->name));
    EMA_TRY(INT(o, "row", ai, &p->row));
    EMA_TRY(STR(o, "part", ai, p->part));
    EMA_TRY(STR(o, "status", ai, status));
    if (strcmp(status, "ok") && strcmp(status, "excluded"))
        return BAD(ai, "status", "\"%s\", expected ok or excluded", status);
    if ((p->excluded = status[0] == 'e'))
        EMA_TRY(STR(o, "reason", ai, p->excluded_why));
    else if (json_object_get(o, "reason"))
        return BAD(ai, "reason", "given for a point that is not excluded");
    EMA_TRY(INT(o, "accepted", ai, &p->accepted));
    EMA_TRY(OBJ(o, "window", ai, &win));
    ema_jin_path(at, sizeof at, ai, "window", 0);
    EMA_TRY(STR(win, "type", at, type));
    if (!strcmp(type, "exponential")) {
        EMA_TRY(REAL(win, "tau_s", at, &p->tau_s));
        if (!(p->tau_s > 0))
            return BAD(at, "tau_s", "%g is not a time constant", p->tau_s);
    } else if (strcmp(type, "rectangular") || json_object_get(win, "tau_s")) {
        return BAD(at, "type", "\"%s\", expected exponential (with tau_s) or rectangular", type);
    }
    EMA_TRY(REAL(o, "decay_ratio", ai, &p->decay_ratio));
    EMA_TRY(REAL(o, "mean_coherence_quality_band", ai, &p->mean_coh));
    EMA_TRY(REAL(o, "fraction_coherence_ge_0_9", ai, &p->frac_coh_090));
    EMA_TRY(INT(o, "masked_lines", ai, &p->masked_lines));
    EMA_TRY(read_ranges(c, o, ai, nline, p));
    EMA_TRY(
        ema_jin_array_max(o, "repeats", c->file, ai, ACQ_MAX_REPEATS, &reps, &p->nrepeat, c->err));
    if (!(p->repeat = calloc((size_t)(p->nrepeat ? p->nrepeat : 1), sizeof *p->repeat)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    int accepted = 0;
    for (int r = 0; r < p->nrepeat; r++) {
        EMA_TRY(ELEM(reps, r, ai, "repeats", aj, &ro));
        EMA_TRY(read_repeat(c, ro, aj, r, &p->repeat[r]));
        accepted += p->repeat[r].reason == ACQ_OK;
    }
    if (accepted != p->accepted)
        return BAD(ai, "accepted", "%d, but %d repeats are accepted", p->accepted, accepted);
    return EMA_OK;
}

static ema_status read_head(const rd *c, const json_t *root, acq_file *f)
{
    const json_t *th;
    double band[2];
    char q[16];
    EMA_TRY(STR(root, "specimen", "", f->specimen));
    EMA_TRY(STR(root, "session", "", f->session));
    EMA_TRY(ema_jin_session_id(root, c->file, f->session_id, c->err));
    EMA_TRY(REAL(root, "sample_rate_hz", "", &f->fs_hz));
    EMA_TRY(INT(root, "frames", "", &f->frames));
    EMA_TRY(REAL(root, "line_spacing_hz", "", &f->df_hz));
    EMA_TRY(ema_jin_pair(root, "band_hz", c->file, "", band, c->err));
    if (band[0] != 0 || !(band[1] > 0))
        return BAD("", "band_hz", "[%g, %g], expected [0, top]", band[0], band[1]);
    f->band_hi_hz = band[1];
    EMA_TRY(INT(root, "lines", "", &f->lines));
    if (f->lines < 2 || f->lines > ACQ_MAX_FRAMES / 2 + 1)
        return BAD("", "lines", "%d is not a line count 2..%d", f->lines, ACQ_MAX_FRAMES / 2 + 1);
    EMA_TRY(REAL(root, "alias_free_hz", "", &f->alias_free_hz));
    EMA_TRY(REAL(root, "plate_minus_20db_hz", "", &f->plate_drop_hz));
    EMA_TRY(STR(root, "response_quantity", "", q));
    int k = ACQ_DISPLACEMENT;
    while (k <= ACQ_ACCELERATION && strcmp(q, quantity_name((acq_quantity)k)))
        k++;
    if (k > ACQ_ACCELERATION)
        return BAD("", "response_quantity", "\"%s\" is not a quantity", q);
    f->quantity = (acq_quantity)k;
    EMA_TRY(REAL(root, "delay_us", "", &f->delay_us));
    EMA_TRY(ema_jin_word(root, "estimator", c->file, "", ESTIMATOR, c->err));
    EMA_TRY(OBJ(root, "thresholds", "", &th));
    const char *at = "thresholds";
    EMA_TRY(REAL(th, "mask_floor", at, &f->mask_floor));
    EMA_TRY(REAL(th, "dropout_ratio", at, &f->dropout_ratio));
    EMA_TRY(REAL(th, "moved_ratio", at, &f->moved_ratio));
    EMA_TRY(REAL(th, "moved_floor", at, &f->moved_floor));
    EMA_TRY(ema_jin_pair(th, "moved_band_hz", c->file, at, f->moved_band_hz, c->err));
    EMA_TRY(REAL(th, "decay_limit", at, &f->decay_limit));
    EMA_TRY(REAL(th, "clip_level", at, &f->clip_level));
    return INT(th, "clip_run", at, &f->clip_run);
}

/* The summary and the list of excluded points, checked against the points. */
static ema_status read_summary(const rd *c, const json_t *root, acq_file *f)
{
    const json_t *s, *br, *ex, *x;
    const char *at = "summary";
    int n, tally[ACQ_NREASONS] = {0}, excluded = 0, acc = 0, rej = 0;
    for (int i = 0; i < f->npoint; i++) {
        excluded += f->point[i].excluded;
        for (int r = 0; r < f->point[i].nrepeat; r++) {
            acq_reason why = f->point[i].repeat[r].reason;
            acc += why == ACQ_OK, rej += why != ACQ_OK;
            tally[why]++;
        }
    }
    EMA_TRY(OBJ(root, "summary", "", &s));
    EMA_TRY(INT(s, "points", at, &n));
    if (n != f->npoint)
        return BAD(at, "points", "%d, but %d points are listed", n, f->npoint);
    EMA_TRY(INT(s, "points_excluded", at, &f->points_excluded));
    EMA_TRY(INT(s, "repeats_accepted", at, &f->repeats_accepted));
    EMA_TRY(INT(s, "repeats_rejected", at, &f->repeats_rejected));
    if (f->points_excluded != excluded || f->repeats_accepted != acc || f->repeats_rejected != rej)
        return BAD(at, NULL, "%d excluded, %d accepted, %d rejected; the points say %d, %d, %d",
                   f->points_excluded, f->repeats_accepted, f->repeats_rejected, excluded, acc,
                   rej);
    EMA_TRY(OBJ(s, "rejected_by_reason", at, &br));
    for (int k = 1; k < ACQ_NREASONS; k++) {
        const char *w = acq_reason_name((acq_reason)k);
        f->rejected_by_reason[k] = 0;
        if (json_object_get(br, w))
            EMA_TRY(INT(br, w, "summary.rejected_by_reason", &f->rejected_by_reason[k]));
        if (f->rejected_by_reason[k] != tally[k] || (tally[k] && !json_object_get(br, w)))
            return BAD("summary.rejected_by_reason", w, "%d, the repeats say %d",
                       f->rejected_by_reason[k], tally[k]);
    }
    size_t listed = 0;
    for (int k = 1; k < ACQ_NREASONS; k++)
        listed += tally[k] > 0;
    if (json_object_size(br) != listed)
        return BAD(at, "rejected_by_reason", "names a reason no repeat was rejected for");
    EMA_TRY(ema_jin_pair(s, "quality_band_hz", c->file, at, f->quality_band_hz, c->err));
    EMA_TRY(REAL(s, "mean_coherence_quality_band", at, &f->mean_coh));
    EMA_TRY(ema_jin_array_max(root, "excluded_points", c->file, "", (size_t)f->npoint, &ex, &n,
                              c->err));
    if (n != excluded)
        return BAD("", "excluded_points", "%d listed, %d points are excluded", n, excluded);
    char ai[64], name[ACQ_NAME_MAX], why[256];
    for (int i = 0, k = 0; i < f->npoint; i++) {
        if (!f->point[i].excluded)
            continue;
        EMA_TRY(ELEM(ex, k, "", "excluded_points", ai, &x));
        EMA_TRY(STR(x, "name", ai, name));
        EMA_TRY(STR(x, "reason", ai, why));
        if (strcmp(name, f->point[i].name) || strcmp(why, f->point[i].excluded_why))
            return BAD(ai, NULL, "does not match point %s", f->point[i].name);
        k++;
    }
    return EMA_OK;
}

static ema_status read_lists(const rd *c, const json_t *root, acq_file *f)
{
    const json_t *a, *o;
    char ai[64];
    int line;
    EMA_TRY(ema_jin_array_max(root, "notes", c->file, "", ACQ_MAX_NOTES, &a, &f->nnote, c->err));
    if (!(f->note = calloc((size_t)(f->nnote ? f->nnote : 1), sizeof *f->note)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    for (int i = 0; i < f->nnote; i++) {
        EMA_TRY(ELEM(a, i, "", "notes", ai, &o));
        EMA_TRY(STR(o, "file", ai, f->note[i].file));
        EMA_TRY(INT(o, "line", ai, &line));
        f->note[i].line = line;
        EMA_TRY(STR(o, "message", ai, f->note[i].message));
    }
    EMA_TRY(ema_jin_array_max(root, "manifest_extra", c->file, "", ACQ_MAX_EXTRA, &a, &f->nextra,
                              c->err));
    if (!(f->extra = calloc((size_t)(f->nextra ? f->nextra : 1), sizeof *f->extra)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    for (int i = 0; i < f->nextra; i++) {
        acq_extra *e = &f->extra[i];
        EMA_TRY(ELEM(a, i, "", "manifest_extra", ai, &o));
        EMA_TRY(STR(o, "section", ai, e->section));
        EMA_TRY(STR(o, "key", ai, e->key));
        EMA_TRY(STR(o, "value", ai, e->value));
        EMA_TRY(INT(o, "line", ai, &line));
        e->line = line;
    }
    return EMA_OK;
}

static ema_status read_root(const rd *c, const json_t *root, void *out)
{
    acq_file *f = out;
    const json_t *a, *o;
    char ai[64];
    EMA_TRY(read_head(c, root, f));
    EMA_TRY(ema_jin_array_max(root, "points", c->file, "", ACQ_MAX_POINTS, &a, &f->npoint, c->err));
    if (!(f->point = calloc((size_t)(f->npoint ? f->npoint : 1), sizeof *f->point)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    for (int i = 0; i < f->npoint; i++) {
        EMA_TRY(ELEM(a, i, "", "points", ai, &o));
        EMA_TRY(read_point(c, o, ai, f->lines, &f->point[i]));
    }
    EMA_TRY(read_summary(c, root, f));
    return read_lists(c, root, f);
}

static void release(void *r)
{
    acq_file_free(r);
}

ema_status acq_file_read(const char *path, acq_file **out, ema_error *err)
{
    static const ema_jin_reader reader = {sizeof(acq_file), read_root, release};
    void *r;
    ema_status st = ema_jin_read_file(path, &reader, &r, err);
    *out = r;
    return st;
}
