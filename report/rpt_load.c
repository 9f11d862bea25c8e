/* rpt_load.c - the report's inputs, read once from OUT_DIR.
 *
 * Transmissibilities, coherence and the accepted repeats come from the UFF
 * files acquire wrote; the geometry from the session's points.csv when the
 * session named in acquire.json can still be opened (it has the claws, so
 * the legs can be drawn to their tips), else from the node dataset of
 * frf.uff.  Any subset of the standard points, and points with other names,
 * are accepted: a point the lumped model cannot place is shown without
 * model curves, a group without points is left out.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_session.h"
#include "ema_input.h"
#include "rpt_int.h"

const char *const rpt_group_title[RPT_GROUPS] = {
    "leg A (lr1)", "leg B (lr2)", "leg C (lf2)", "leg D (lf1)",   "leg E (rf1)",  "leg F (rf2)",
    "leg G (rr2)", "leg H (rr1)", "cephalothorax", "abdomen",      "other points"};

int rpt_point_group(const char *name, const char *part)
{
    if (part && !strcmp(part, "cephalothorax"))
        return 8;
    if (part && !strcmp(part, "abdomen"))
        return 9;
    if (part && *part && strcmp(part, "leg") && strcmp(part, "claw"))
        return RPT_GROUP_OTHER;
    if (name[0] >= 'A' && name[0] <= 'H' && name[1] >= '0' && name[1] <= '9' && !name[2])
        return name[0] - 'A';
    if (!part || !*part) {
        if (name[0] == 'K' && name[1] >= '0' && name[1] <= '9' && !name[2])
            return 8;
        if (name[0] == 'L' && name[1] >= '0' && name[1] <= '9' && !name[2])
            return 9;
    }
    return RPT_GROUP_OTHER;
}

static void first_word(const char *s, char *out, size_t n)
{
    while (*s == ' ')
        s++;
    size_t k = strcspn(s, " \t");
    snprintf(out, n, "%.*s", (int)(k < n ? k : n - 1), s);
}

static const char *guess_part(const char *name)
{
    int g = rpt_point_group(name, NULL);
    return g < 8 ? "leg" : g == 8 ? "cephalothorax" : g == 9 ? "abdomen" : "other";
}

/* "30-Nov-26 00:00:00" (UFF ID line 3) -> "30 Nov 2026"; "" otherwise. */
static void uff_date_text(const char *id, char *out, size_t n)
{
    int d, y;
    char mon[4];
    out[0] = '\0';
    if (sscanf(id, "%2d-%3[A-Za-z]-%2d", &d, mon, &y) == 3)
        snprintf(out, n, "%d %s %d", d, mon, y < 70 ? 2000 + y : 1900 + y);
}

static ema_status attach(rpt_ctx *c, uff_file *uf, int repeats)
{
    for (long i = uff_next(uf, 58, -1); i >= 0; i = uff_next(uf, 58, i)) {
        const uff_58 *r = uff_get_58(uf, (size_t)i);
        char name[RPT_NAME_MAX];
        first_word(r->id[0], name, sizeof name);
        for (size_t p = 0; p < c->npts; p++) {
            rpt_point *pt = &c->pts[p];
            if (strcmp(pt->name, name) || r->num_pts != pt->n)
                continue;
            if (repeats && pt->nrep < RPT_MAX_REPEATS)
                pt->rep[pt->nrep++] = r->y;
            else if (!repeats)
                pt->coh = r->y, pt->ncoh = r->num_pts;
        }
    }
    return EMA_OK;
}

/* A companion UFF file of acquire (coherence, repeats): absent is fine. */
static ema_status load_companion(rpt_ctx *c, const char *name, uff_file **uf, int repeats,
                                 ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, name, err);
    if (st || access(path, R_OK) != 0)
        return st;
    if ((st = uff_read_file(path, uf, err)))
        return st;
    return attach(c, *uf, repeats);
}

static void node_xyz(rpt_ctx *c, rpt_point *pt, long node)
{
    for (long k = uff_next(c->frf_file, 2411, -1); k >= 0 && !pt->has_xy;
         k = uff_next(c->frf_file, 2411, k)) {
        const uff_nodes *nd = uff_get_nodes(c->frf_file, (size_t)k);
        for (long q = 0; q < nd->nnode; q++)
            if (nd->node[q].label == node) {
                pt->x_mm = 1e3 * nd->node[q].x;
                pt->y_mm = 1e3 * nd->node[q].y;
                pt->z_mm = 1e3 * nd->node[q].z;
                pt->has_xy = 1;
            }
    }
}

ema_status rpt_load_frfs(rpt_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "frf.uff", err);
    if (st)
        return st;
    if (access(path, R_OK) != 0)
        return ema_error_set(err, EMA_EMISSING, path, 0,
                             "no transmissibilities to report (run ema acquire first)");
    if ((st = uff_read_file(path, &c->frf_file, err)))
        return st;
    size_t n58 = uff_count_type(c->frf_file, 58);
    c->pts = calloc(n58 ? n58 : 1, sizeof *c->pts);
    if (!c->pts)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    for (long i = uff_next(c->frf_file, 58, -1); i >= 0; i = uff_next(c->frf_file, 58, i)) {
        const uff_58 *r = uff_get_58(c->frf_file, (size_t)i);
        if (r->func_type != UFF_FUNC_TRANSMISSIBILITY && r->func_type != UFF_FUNC_FRF)
            continue;
        rpt_point *pt = &c->pts[c->npts++];
        /* frf.uff may come from another tool: its names pass the rule the
           session's points.csv does before they reach the page and plots */
        if ((st = ema_point_name_of_id(r->id[0], pt->name, path,
                                       uff_line(c->frf_file, (size_t)i), err)))
            return st;
        /* one line is no transmissibility to plot, whatever its frequency */
        if (r->num_pts < 2)
            return ema_error_set(err, EMA_EFORMAT, path, uff_line(c->frf_file, (size_t)i),
                                 "dataset 58 of point %s: %ld line(s), at least two are needed",
                                 pt->name, r->num_pts);
        snprintf(pt->part, sizeof pt->part, "%s", guess_part(pt->name));
        pt->f = r->x;
        pt->t = r->y;
        pt->n = r->num_pts;
        node_xyz(c, pt, r->rsp_node);
        if (!c->date[0])
            uff_date_text(r->id[2], c->date, sizeof c->date);
        if (!c->specimen[0] && strcmp(r->id[3], "NONE"))
            snprintf(c->specimen, sizeof c->specimen, "%.127s", r->id[3]);
    }
    if (!c->npts)
        return ema_error_set(err, EMA_EMISSING, path, 0, "no transmissibility datasets");
    if ((st = load_companion(c, "coherence.uff", &c->coh_file, 0, err)))
        return st;
    return load_companion(c, "frf_repeats.uff", &c->rep_file, 1, err);
}

static long point_index(const rpt_ctx *c, const char *name)
{
    for (size_t p = 0; p < c->npts; p++)
        if (!strcmp(c->pts[p].name, name))
            return (long)p;
    return -1;
}

/* Geometry from the session (claws included) when acquire.json names a
 * session folder that still opens; its manifest gives the date and species. */
static int geometry_from_session(rpt_ctx *c, size_t *n_out)
{
    const char *dir = c->acq->session;
    acq_session *s = NULL;
    ema_error e2;
    ema_error_clear(&e2);
    /* a session that cannot be read leaves the node dataset's geometry; one
     * that cannot be read for want of memory stops the report */
    if (!dir[0] || acq_session_open(dir, &s, &e2) != EMA_OK)
        return e2.code == EMA_ENOMEM ? -1 : 0;
    const acq_manifest *m = acq_session_manifest(s);
    if (c->specimen[0] && strcmp(c->specimen, m->specimen)) {
        acq_session_free(s); /* a folder of that name, but another specimen's */
        return 0;
    }
    int n = acq_session_npoint(s);
    size_t k = 0;
    c->geo = calloc((size_t)n + c->npts + 1, sizeof *c->geo);
    if (!c->geo) {
        acq_session_free(s);
        return -1;
    }
    for (int i = 0; i < n; i++) {
        const acq_point *ap = acq_session_point(s, i);
        rpt_geo *g = &c->geo[k++];
        snprintf(g->name, sizeof g->name, "%.31s", ap->name);
        snprintf(g->part, sizeof g->part, "%.31s", ap->part);
        for (int d = 0; d < 3; d++)
            g->xyz_mm[d] = 1e3 * ap->xyz_m[d];
        g->point = point_index(c, g->name);
        if (g->point >= 0)
            snprintf(c->pts[g->point].part, sizeof c->pts[0].part, "%s", g->part);
    }
    if (m->date[0])
        snprintf(c->date, sizeof c->date, "%.31s", m->date);
    snprintf(c->species, sizeof c->species, "%.127s", m->species);
    if (m->specimen[0])
        snprintf(c->specimen, sizeof c->specimen, "%.127s", m->specimen);
    c->mass_g = m->mass_kg > 0 ? 1e3 * m->mass_kg : -1;
    acq_session_free(s);
    *n_out = k;
    return 1;
}

ema_status rpt_load_geometry(rpt_ctx *c, ema_error *err)
{
    size_t n = 0;
    int got = c->acq ? geometry_from_session(c, &n) : 0;
    if (got < 0)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    c->ngeo = n;
    c->geo_from_session = got;
    if (!got && !(c->geo = calloc(c->npts, sizeof *c->geo)))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    /* measured points the session's points.csv does not list (or every
       point, without a session) are drawn where the node dataset puts them */
    for (size_t p = 0; p < c->npts; p++) {
        const rpt_point *pt = &c->pts[p];
        int listed = 0;
        for (size_t q = 0; q < c->ngeo && !listed; q++)
            listed = c->geo[q].point == (long)p;
        if (listed || !pt->has_xy)
            continue;
        rpt_geo *g = &c->geo[c->ngeo++];
        snprintf(g->name, sizeof g->name, "%s", pt->name);
        snprintf(g->part, sizeof g->part, "%s", pt->part);
        g->xyz_mm[0] = pt->x_mm, g->xyz_mm[1] = pt->y_mm, g->xyz_mm[2] = pt->z_mm;
        g->point = (long)p;
    }
    for (size_t p = 0; p < c->npts; p++) {
        rpt_point *pt = &c->pts[p];
        int g = rpt_point_group(pt->name, pt->part);
        /* the lumped model places leg points A1..H5 and the body points */
        pt->in_model = pt->has_xy && (g == 8 || g == 9 || (g < 8 && pt->name[1] >= '1' &&
                                                          pt->name[1] <= '5'));
    }
    return EMA_OK;
}

/* acquire.json, fit.json and diagnosis.json through their stages' typed
 * readers, which check every key and name the file and key on a fault
 * (modes.json: rpt_load_modes).  Each file is optional: a stage that has
 * not run leaves its part of the page empty. */
ema_status rpt_load_json_inputs(rpt_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "acquire.json", err);
    if (!st && access(path, R_OK) == 0)
        st = acq_file_read(path, &c->acq, err);
    if (!st && !(st = ema_path_join(path, sizeof path, c->out_dir, "fit.json", err)) &&
        access(path, R_OK) == 0)
        st = fit_result_read(path, &c->fit, err);
    if (!st && !(st = ema_path_join(path, sizeof path, c->out_dir, "diagnosis.json", err)) &&
        access(path, R_OK) == 0)
        st = diag_result_read(path, &c->diag, err);
    return st;
}

/* modes.json through identify's typed reader (every key checked there, the
 * file and key named on error); the shapes are lined up with the points of
 * frf.uff, and a shape point frf.uff does not have is left out. */
ema_status rpt_load_modes(rpt_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "modes.json", err);
    if (st || access(path, R_OK) != 0)
        return st;
    if ((st = idf_modes_read(path, &c->mf, err)))
        return st;
    const idf_result *r = &c->mf->res;
    c->modes = calloc(r->nmode ? (size_t)r->nmode : 1, sizeof *c->modes);
    if (!c->modes)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    for (int m = 0; m < r->nmode; m++) {
        const idf_mode *im = &r->modes[m];
        rpt_mode *mi = &c->modes[c->nmodes++];
        if (!(mi->shape = calloc(c->npts, sizeof *mi->shape)))
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        mi->f_hz = im->freq_hz, mi->zeta = im->zeta, mi->mpc = im->mpc;
        mi->mpd_deg = im->mpd_deg, mi->se_f_hz = im->se_f_hz, mi->se_zeta = im->se_zeta;
        mi->boot_f_hz = im->boot_f_hz, mi->boot_zeta = im->boot_zeta;
        mi->forced = im->forced;
        for (int q = 0; q < r->no; q++) {
            long p = point_index(c, c->mf->point[q]);
            if (p >= 0)
                mi->shape[p] = im->shape[q];
        }
    }
    return EMA_OK;
}

ema_status rpt_load_check_session(const rpt_ctx *c, ema_error *err)
{
    const char *name[4] = {"acquire.json", "modes.json", "fit.json", "diagnosis.json"};
    const char *id[4] = {c->acq ? c->acq->session_id : "", c->mf ? c->mf->session_id : "",
                         c->fit ? c->fit->session_id : "", c->diag ? c->diag->session_id : ""};
    int first = -1;
    for (int k = 0; k < 4; k++) {
        if (!id[k][0])
            continue;
        if (first < 0) {
            first = k;
            continue;
        }
        char a[EMA_PATH_MAX], b[EMA_PATH_MAX];
        ema_status st = ema_path_join(a, sizeof a, c->out_dir, name[first], err);
        if (!st)
            st = ema_path_join(b, sizeof b, c->out_dir, name[k], err);
        if (!st)
            st = ema_session_id_agree(a, id[first], b, id[k], err);
        if (st)
            return st;
    }
    return EMA_OK;
}

static int csv_split(char *line, char **f, int max)
{
    int n = 0;
    char *save;
    for (char *tok = strtok_r(line, ",\r\n", &save); tok && n < max;
         tok = strtok_r(NULL, ",\r\n", &save))
        f[n++] = tok;
    return n;
}

static int col_of(char **names, int n, const char *a, const char *b)
{
    for (int k = 0; k < n; k++)
        if (!strcmp(names[k], a) || (b && !strcmp(names[k], b)))
            return k;
    return -1;
}

/* stabilisation.csv, columns found by their header names so that added
 * columns do not break the report. */
ema_status rpt_load_poles(rpt_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "stabilisation.csv", err);
    if (st)
        return st;
    if (access(path, F_OK) != 0)
        return EMA_OK;
    FILE *in;
    if ((st = ema_fopen_regular(path, &in, err)))
        return st;
    char line[1024], *f[16];
    int nf = fgets(line, sizeof line, in) ? csv_split(line, f, 16) : 0;
    int co = col_of(f, nf, "order", NULL), cf = col_of(f, nf, "f_hz", "frequency_hz"),
        cz = col_of(f, nf, "zeta", "damping_ratio"), cc = col_of(f, nf, "class", NULL),
        cs = col_of(f, nf, "selected", NULL), cm = col_of(f, nf, "mode", NULL),
        cp = col_of(f, nf, "mpc", NULL);
    if (co < 0 || cf < 0) {
        fclose(in);
        return ema_error_set(err, EMA_EFORMAT, path, 1, "needs 'order' and 'f_hz' columns");
    }
    c->poles_have_mpc = cp >= 0;
    size_t cap = 0;
    long lineno = 1;
    while (fgets(line, sizeof line, in)) {
        lineno++;
        nf = csv_split(line, f, 16);
        if (nf <= co || nf <= cf)
            continue;
        if (c->npoles == cap) {
            size_t ncap = cap ? 2 * cap : 512;
            rpt_pole *np = realloc(c->poles, ncap * sizeof *np);
            if (!np) {
                fclose(in);
                return ema_error_set(err, EMA_ENOMEM, path, lineno, "out of memory");
            }
            c->poles = np, cap = ncap;
        }
        rpt_pole *p = &c->poles[c->npoles];
        char *end;
        p->f_hz = strtod(f[cf], &end);
        p->order = atoi(f[co]);
        if (end == f[cf] || !isfinite(p->f_hz)) {
            fclose(in);
            return ema_error_set(err, EMA_EFORMAT, path, lineno, "f_hz '%s' is not a number",
                                 f[cf]);
        }
        p->zeta = cz >= 0 && cz < nf ? atof(f[cz]) : NAN;
        p->mpc = cp >= 0 && cp < nf ? atof(f[cp]) : NAN;
        p->cls = cc >= 0 && cc < nf ? f[cc][0] : 'o';
        p->selected = cs >= 0 && cs < nf && (atoi(f[cs]) == 1 || !strcmp(f[cs], "true"));
        p->mode = cm >= 0 && cm < nf ? atoi(f[cm]) : 0;
        c->npoles++;
    }
    fclose(in);
    return EMA_OK;
}

/* Lines of the plotted band, shared by synthesis and models. */
ema_status rpt_set_band(rpt_ctx *c, ema_error *err)
{
    const rpt_point *p0 = &c->pts[0];
    c->band_k0 = -1;
    for (size_t p = 1; p < c->npts; p++)
        if (c->pts[p].n != p0->n)
            return ema_error_set(err, EMA_EFORMAT, "frf.uff", 0,
                                 "points %s and %s have different frequency axes", p0->name,
                                 c->pts[p].name);
    for (long k = 0; k < p0->n; k++)
        if (p0->f[k] >= c->p.f_lo_hz && p0->f[k] <= c->p.f_hi_hz && p0->f[k] > 0) {
            if (c->band_k0 < 0)
                c->band_k0 = k;
            c->nband++;
        }
    if (!c->nband)
        return ema_error_set(err, EMA_ERANGE, "frf.uff", 0, "no line in %g-%g Hz", c->p.f_lo_hz,
                             c->p.f_hi_hz);
    c->band_f = malloc(c->nband * sizeof *c->band_f);
    if (!c->band_f)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    for (size_t k = 0; k < c->nband; k++)
        c->band_f[k] = p0->f[c->band_k0 + (long)k];
    return EMA_OK;
}
