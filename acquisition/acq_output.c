/* acq_output.c - the acquisition stage's files: frf.uff, coherence.uff,
 * frf_repeats.uff, frf_h2.uff, frf_sigma.uff (UFF 58 after a 2411 node
 * dataset) and acquire.json, written as one group commit so a failure
 * leaves none of them. */
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_file.h"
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
        acq_file *f = NULL;
        ema_json_guard g = {0};
        st = acq_file_make(h, &f, err);
        json_t *root = st ? NULL : acq_file_json(f, &g);
        if (!st)
            st = root ? ema_json_dump(root, &g, &af[3], err)
                      : ema_error_set(err, EMA_ENOMEM, af[3].final_path, 0, "out of memory");
        json_decref(root);
        acq_file_free(f);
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
