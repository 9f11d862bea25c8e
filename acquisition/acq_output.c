/* acq_output.c - the acquisition stage's files: frf.uff, coherence.uff,
 * frf_repeats.uff, frf_h2.uff, frf_sigma.uff (UFF 58 after a 2411 node
 * dataset) and acquire.json, written as one group commit so a failure
 * leaves none of them. */
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_stage.h"
#include "atomic_file.h"
#include "json_out.h"
#include "uff.h"

/* "2026-11-30" -> "30-Nov-26 00:00:00" (UFF ID line 3); "NONE" otherwise. */
static void uff_date(const char *iso, char *out, size_t n)
{
    static const char *const mon[12] = {"Jan", "Feb", "Mar", "Apr", "May", "Jun",
                                        "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"};
    int y, mo, d;
    char tail;
    if (sscanf(iso, "%4d-%2d-%2d%c", &y, &mo, &d, &tail) == 3 && mo >= 1 && mo <= 12 && d >= 1 &&
        d <= 31 && y >= 0)
        snprintf(out, n, "%02d-%s-%02d 00:00:00", d, mon[mo - 1], y % 100);
    else
        snprintf(out, n, "NONE");
}

static ema_status write_nodes(FILE *fp, const char *name, const acq_result *res,
                              ema_error *err)
{
    uff_node node[1024];
    size_t n = 0;
    for (int p = 0; p < res->npoint; p++) {
        if (n == sizeof node / sizeof node[0]) {
            ema_status st = uff_write_2411(fp, name, node, n, err);
            if (st)
                return st;
            n = 0;
        }
        const acq_point *pt = res->point[p].point;
        uff_node *nd = &node[n++];
        memset(nd, 0, sizeof *nd);
        nd->label = pt->row;
        nd->def_cs = 1;
        nd->disp_cs = 1;
        nd->color = 1;
        nd->x = pt->xyz_m[0];
        nd->y = pt->xyz_m[1];
        nd->z = pt->xyz_m[2];
    }
    return n ? uff_write_2411(fp, name, node, n, err) : EMA_OK;
}

/* Fill the dataset 58 header shared by the three files. */
static void header(uff_58 *r, const acq_result *res, const acq_manifest *m,
                   const acq_point_result *pr, int func_type, int func_id)
{
    uff_58_init(r);
    r->func_type = func_type;
    r->func_id = func_id;
    snprintf(r->rsp_entity, sizeof r->rsp_entity, "%.40s", pr->point->name);
    r->rsp_node = pr->point->row;
    r->rsp_dir = 3;
    snprintf(r->ref_entity, sizeof r->ref_entity, "PLATE");
    r->ref_node = 0;
    r->ref_dir = 3;
    r->num_pts = (long)res->nline;
    r->abscissa_min = 0;
    r->abscissa_inc = res->df_hz;
    uff_date(m->date, r->id[2], sizeof r->id[2]);
    snprintf(r->id[3], sizeof r->id[3], "%.300s", m->specimen[0] ? m->specimen : "NONE");
    if (pr->tau_s > 0)
        snprintf(r->id[4], sizeof r->id[4], "window exponential tau %.6g s; %d lines masked (0)",
                 pr->tau_s, pr->nmasked);
    else
        snprintf(r->id[4], sizeof r->id[4], "window rectangular; %d lines masked (0)",
                 pr->nmasked);
    r->numerator.data_type = UFF_DATA_ACCELERATION;
    r->numerator.length_exp = 1;
    snprintf(r->numerator.label, sizeof r->numerator.label, "Acceleration");
    snprintf(r->numerator.unit, sizeof r->numerator.unit, "m/s^2");
    r->denominator = r->numerator;
}

/* What the one dataset per point of frf.uff, coherence.uff and frf_h2.uff
 * holds. */
typedef enum { OUT_H1, OUT_COHERENCE, OUT_H2 } point_output;

/* A line buffer for the real-valued datasets (coherence, standard
 * deviations), from the heap: a wide band of long records has millions of
 * lines. */
static double complex *line_buffer(const acq_result *res, const char *name, ema_error *err)
{
    double complex *y = malloc((size_t)(res->nline > 0 ? res->nline : 1) * sizeof *y);
    if (!y)
        ema_error_set(err, EMA_ENOMEM, name, 0, "out of memory");
    return y;
}

static ema_status write_frf(FILE *fp, const char *name, const acq_result *res,
                            const acq_manifest *m, point_output what, ema_error *err)
{
    static const char *const title[3] = {"H1 acceleration transmissibility point/plate",
                                         "coherence of H1",
                                         "H2 acceleration transmissibility point/plate"};
    double complex *y = what == OUT_COHERENCE ? line_buffer(res, name, err) : NULL;
    if (what == OUT_COHERENCE && !y)
        return EMA_ENOMEM;
    ema_status st = write_nodes(fp, name, res, err);
    for (int p = 0; p < res->npoint && !st; p++) {
        const acq_point_result *pr = &res->point[p];
        if (pr->excluded)
            continue;
        uff_58 r;
        header(&r, res, m, pr,
               what == OUT_COHERENCE ? UFF_FUNC_COHERENCE : UFF_FUNC_TRANSMISSIBILITY,
               pr->point->row);
        snprintf(r.id[0], sizeof r.id[0], "%s %s", pr->point->name, title[what]);
        snprintf(r.id[1], sizeof r.id[1], "%s, %d repeat(s)", pr->point->part, pr->naccepted);
        if (what == OUT_COHERENCE) {
            r.ord_data_type = UFF_REAL_DOUBLE;
            r.is_complex = 0;
            for (int k = 0; k < res->nline; k++)
                y[k] = pr->coh[k];
            r.y = y;
        } else {
            r.y = what == OUT_H1 ? pr->h1 : pr->h2;
        }
        st = uff_write_58(fp, name, &r, err);
    }
    free(y);
    return st;
}

/* frf_sigma.uff: per point the jackknife standard deviations of H1
 * (function id 1) and H2 (function id 2) over its accepted repeats. */
static ema_status write_sigma(FILE *fp, const char *name, const acq_result *res,
                              const acq_manifest *m, ema_error *err)
{
    double complex *y = line_buffer(res, name, err);
    if (!y)
        return EMA_ENOMEM;
    ema_status st = write_nodes(fp, name, res, err);
    for (int p = 0; p < res->npoint && !st; p++) {
        const acq_point_result *pr = &res->point[p];
        for (int e = 1; e <= 2 && !st && !pr->excluded; e++) {
            uff_58 r;
            header(&r, res, m, pr, UFF_FUNC_GENERAL, e);
            snprintf(r.id[0], sizeof r.id[0], "%s standard deviation of H%d", pr->point->name, e);
            snprintf(r.id[1], sizeof r.id[1], "sd H%d, jackknife over %d repeat(s)", e,
                     pr->naccepted);
            r.ord_data_type = UFF_REAL_DOUBLE;
            r.is_complex = 0;
            const double *sd = e == 1 ? pr->sd_h1 : pr->sd_h2;
            for (int k = 0; k < res->nline; k++)
                y[k] = sd[k];
            r.y = y;
            st = uff_write_58(fp, name, &r, err);
        }
    }
    free(y);
    return st;
}

static ema_status write_repeats(FILE *fp, const char *name, const acq_result *res,
                                const acq_manifest *m, ema_error *err)
{
    ema_status st = write_nodes(fp, name, res, err);
    for (int p = 0; p < res->npoint && !st; p++) {
        const acq_point_result *pr = &res->point[p];
        for (int r = 0; r < m->repeats && !st; r++) {
            if (pr->excluded || pr->repeat[r].reason != ACQ_OK)
                continue;
            uff_58 d;
            header(&d, res, m, pr, UFF_FUNC_TRANSMISSIBILITY, r + 1);
            snprintf(d.id[0], sizeof d.id[0], "%s V/F acceleration transmissibility of one repeat",
                     pr->point->name);
            snprintf(d.id[1], sizeof d.id[1], "repeat %d", r + 1);
            d.y = pr->hrep + (size_t)r * res->nline;
            st = uff_write_58(fp, name, &d, err);
        }
    }
    return st;
}

static const char *quantity_name(acq_quantity q)
{
    return q == ACQ_VELOCITY ? "velocity" : q == ACQ_DISPLACEMENT ? "displacement" : "acceleration";
}

/* Masked lines of one point as [first, last] line ranges. */
static json_t *mask_ranges(const acq_point_result *pr, int nline, ema_json_guard *g)
{
    json_t *a = json_array();
    for (int k = 0; k < nline;) {
        if (pr->valid[k]) {
            k++;
            continue;
        }
        int e = k;
        while (e + 1 < nline && !pr->valid[e + 1])
            e++;
        ema_jappend(g, a, "a", json_pack("[I,I]", (json_int_t)k, (json_int_t)e));
        k = e + 1;
    }
    return a;
}

static int row_of(const acq_session *s, const acq_point *pt)
{
    for (int i = 0; i < acq_session_npoint(s); i++)
        if (acq_session_point(s, i) == pt)
            return i;
    return 0;
}

static json_t *build_json(const acq_stage *h, ema_json_guard *g)
{
    const acq_result *res = acq_stage_result(h);
    const acq_session *s = acq_stage_session(h);
    const acq_params *p = acq_stage_params(h);
    const acq_manifest *m = acq_session_manifest(s);
    json_t *root = json_object();
    ema_jset(g, root, "specimen", json_string(m->specimen));
    ema_jset(g, root, "session", json_string(acq_session_dir(s)));
    ema_jset(g, root, "sample_rate_hz", ema_jreal(g, "sample_rate_hz", res->fs_hz));
    ema_jset(g, root, "frames", json_integer((json_int_t)res->nframes));
    ema_jset(g, root, "line_spacing_hz", ema_jreal(g, "line_spacing_hz", res->df_hz));
    json_t *band = json_array();
    ema_jappend(g, band, "band", ema_jreal(g, "band", 0.0));
    ema_jappend(g, band, "band", ema_jreal(g, "band", (double)(res->nline - 1) * res->df_hz));
    ema_jset(g, root, "band_hz", band);
    ema_jset(g, root, "lines", json_integer((json_int_t)res->nline));
    ema_jset(g, root, "alias_free_hz",
                        ema_jreal(g, "alias_free_hz", (double)res->alias_line * res->df_hz));
    ema_jset(g, root, "plate_minus_20db_hz",
                        ema_jreal(g, "plate_minus_20db_hz", res->plate_drop_hz));
    ema_jset(g, root, "response_quantity",
                        json_string(quantity_name(m->response.quantity)));
    ema_jset(g, root, "delay_us", ema_jreal(g, "delay_us", m->response.delay_s * 1e6));
    ema_jset(g, root, "estimator", json_string("H1 over repeats, one block per repeat"));
    json_t *th = json_object();
    ema_jset(g, th, "mask_floor", ema_jreal(g, "mask_floor", p->mask_floor));
    ema_jset(g, th, "dropout_ratio", ema_jreal(g, "dropout_ratio", p->dropout_ratio));
    ema_jset(g, th, "moved_ratio", ema_jreal(g, "moved_ratio", p->moved_ratio));
    ema_jset(g, th, "moved_floor", ema_jreal(g, "moved_floor", res->moved_floor));
    ema_jset(g, th, "moved_band_hz",
                        json_pack("[o,o]", ema_jreal(g, "moved_band", p->moved_lo_hz),
                                  ema_jreal(g, "moved_band", p->moved_hi_hz)));
    ema_jset(g, th, "decay_limit", ema_jreal(g, "decay_limit", p->decay_limit));
    ema_jset(g, th, "clip_level", ema_jreal(g, "clip_level", ACQ_CLIP_LEVEL));
    ema_jset(g, th, "clip_run", json_integer(ACQ_CLIP_RUN));
    ema_jset(g, root, "thresholds", th);

    json_t *points = json_array(), *excluded = json_array();
    int nacc = 0, nrej = 0;
    int by_reason[ACQ_NREASONS] = {0};
    double coh_sum = 0;
    int coh_n = 0;
    for (int i = 0; i < res->npoint; i++) {
        const acq_point_result *pr = &res->point[i];
        json_t *o = json_object();
        ema_jset(g, o, "name", json_string(pr->point->name));
        ema_jset(g, o, "row", json_integer(pr->point->row));
        ema_jset(g, o, "part", json_string(pr->point->part));
        ema_jset(g, o, "status", json_string(pr->excluded ? "excluded" : "ok"));
        if (pr->excluded)
            ema_jset(g, o, "reason", json_string(pr->excluded_why));
        ema_jset(g, o, "accepted", json_integer(pr->naccepted));
        json_t *win = json_object();
        ema_jset(g, win, "type", json_string(pr->tau_s > 0 ? "exponential" : "rectangular"));
        if (pr->tau_s > 0)
            ema_jset(g, win, "tau_s", ema_jreal(g, "tau_s", pr->tau_s));
        ema_jset(g, o, "window", win);
        ema_jset(g, o, "decay_ratio", ema_jreal(g, "decay_ratio", pr->decay_ratio));
        ema_jset(g, o, "mean_coherence_quality_band",
                            ema_jreal(g, "mean_coherence", pr->mean_coh));
        ema_jset(g, o, "fraction_coherence_ge_0_9",
                            ema_jreal(g, "fraction_coherence", pr->frac_coh_090));
        ema_jset(g, o, "masked_lines", json_integer((json_int_t)pr->nmasked));
        ema_jset(g, o, "masked_ranges", mask_ranges(pr, res->nline, g));
        json_t *reps = json_array();
        for (int r = 0; r < m->repeats; r++) {
            const acq_repeat_state *rs = &pr->repeat[r];
            json_t *ro = json_object();
            ema_jset(g, ro, "repeat", json_integer(r + 1));
            char rel[EMA_PATH_MAX];
            if (acq_session_record_path(s, row_of(s, pr->point), r + 1, rel, sizeof rel, NULL) ==
                EMA_OK)
                ema_jset(g, ro, "file", json_string(rel));
            ema_jset(g, ro, "status", json_string(rs->reason ? "rejected" : "accepted"));
            if (rs->reason) {
                ema_jset(g, ro, "reason", json_string(acq_reason_name(rs->reason)));
                ema_jset(g, ro, "statistic", ema_jreal(g, "statistic", rs->statistic));
                ema_jset(g, ro, "message", json_string(rs->message));
                nrej++;
                by_reason[rs->reason]++;
            } else {
                nacc++;
            }
            ema_jset(g, ro, "dropout_ratio",
                                ema_jreal(g, "dropout_ratio", rs->dropout_ratio));
            if (rs->moved_tested)
                ema_jset(g, ro, "moved_distance",
                                    ema_jreal(g, "moved_distance", rs->moved_distance));
            ema_jappend(g, reps, "reps", ro);
        }
        ema_jset(g, o, "repeats", reps);
        ema_jappend(g, points, "points", o);
        if (pr->excluded)
            ema_jappend(g, excluded, "excluded", json_pack("{s:s,s:s}", "name", pr->point->name,
                                                      "reason", pr->excluded_why));
        else {
            coh_sum += pr->mean_coh;
            coh_n++;
        }
    }
    json_t *sum = json_object();
    ema_jset(g, sum, "points", json_integer((json_int_t)res->npoint));
    ema_jset(g, sum, "points_excluded", json_integer((json_int_t)res->nexcluded));
    ema_jset(g, sum, "repeats_accepted", json_integer(nacc));
    ema_jset(g, sum, "repeats_rejected", json_integer(nrej));
    json_t *br = json_object();
    for (int k = 1; k < ACQ_NREASONS; k++)
        if (by_reason[k])
            ema_jset(g, br, acq_reason_name((acq_reason)k), json_integer(by_reason[k]));
    ema_jset(g, sum, "rejected_by_reason", br);
    ema_jset(g, sum, "quality_band_hz",
                        json_pack("[o,o]", ema_jreal(g, "quality_band", p->quality_lo_hz),
                                  ema_jreal(g, "quality_band", p->quality_hi_hz)));
    ema_jset(g, sum, "mean_coherence_quality_band",
                        ema_jreal(g, "mean_coherence", coh_n ? coh_sum / coh_n : 0));
    ema_jset(g, root, "summary", sum);
    ema_jset(g, root, "points", points);
    ema_jset(g, root, "excluded_points", excluded);
    json_t *notes = json_array();
    for (int i = 0; i < acq_session_nnote(s); i++) {
        const acq_note *nt = acq_session_note(s, i);
        ema_jappend(g, notes, "notes", json_pack("{s:s,s:I,s:s}", "file", nt->file, "line",
                                               (json_int_t)nt->line, "message", nt->message));
    }
    ema_jset(g, root, "notes", notes);
    json_t *extra = json_array();
    for (int i = 0; i < acq_session_nextra(s); i++) {
        const acq_extra *e = acq_session_extra(s, i);
        ema_jappend(g, extra, "extra", json_pack("{s:s,s:s,s:s,s:I}", "section", e->section, "key",
                                               e->key, "value", e->value, "line",
                                               (json_int_t)e->line));
    }
    ema_jset(g, root, "manifest_extra", extra);
    return root;
}

ema_status acq_stage_write(const acq_stage *h, const char *out_dir, ema_error *err)
{
    enum { NFILE = 6 };
    static const char *const names[NFILE] = {"frf.uff",     "coherence.uff", "frf_repeats.uff",
                                             "acquire.json", "frf_h2.uff",    "frf_sigma.uff"};
    const acq_result *res = acq_stage_result(h);
    const acq_manifest *m = acq_session_manifest(acq_stage_session(h));
    ema_status st = ema_mkdir_p(out_dir, err);
    if (st)
        return st;
    ema_atomic_file af[NFILE];
    int nopen = 0;
    for (; nopen < NFILE; nopen++) {
        char path[EMA_PATH_MAX];
        st = ema_path_join(path, sizeof path, out_dir, names[nopen], err);
        if (!st)
            st = ema_atomic_open(&af[nopen], path, err);
        if (st)
            break;
    }
    if (!st)
        st = write_frf(af[0].fp, af[0].final_path, res, m, OUT_H1, err);
    if (!st)
        st = write_frf(af[1].fp, af[1].final_path, res, m, OUT_COHERENCE, err);
    if (!st)
        st = write_repeats(af[2].fp, af[2].final_path, res, m, err);
    if (!st) {
        ema_json_guard g = {0};
        json_t *root = build_json(h, &g);
        st = root ? ema_json_dump(root, &g, &af[3], err)
                  : ema_error_set(err, EMA_ENOMEM, af[3].final_path, 0, "out of memory");
        json_decref(root);
    }
    if (!st)
        st = write_frf(af[4].fp, af[4].final_path, res, m, OUT_H2, err);
    if (!st)
        st = write_sigma(af[5].fp, af[5].final_path, res, m, err);
    if (st) {
        for (int i = 0; i < nopen; i++)
            ema_atomic_abort(&af[i]);
        return st;
    }
    return ema_atomic_commit_all(af, NFILE, err);
}
