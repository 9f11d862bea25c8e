/* fit_io.c - loading the earlier stages' outputs for fit and diagnose.
 *
 * Points are taken from frf.uff in file order: the name is the first word
 * of ID line 1, the coordinates come from the node dataset by rsp_node.
 * The part is read from the name (K* cephalothorax, L* abdomen, letters
 * A-H legs), as points.csv names them.  Identified shapes are matched by
 * point name; a point a shape lacks gets 0 there.
 */
#include "fit_io.h"
#include "ema_input.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_file.h"
#include "acq_session.h"
#include "identify.h"
#include "json_out.h"
#include "uff.h"

void fit_inputs_free(fit_inputs *in)
{
    free(in->points), free(in->freq_hz), free(in->H), free(in->coh), free(in->point_coh);
    free(in->Hrep), free(in->rep_ok), free(in->shape);
    memset(in, 0, sizeof *in);
}

/* the model carries every name the point-name rule lets through */
_Static_assert(sizeof(((mdl_point *)0)->name) > EMA_POINT_NAME_MAX,
               "mdl_point.name holds EMA_POINT_NAME_MAX characters");

static void first_word(const char *s, char *out, size_t n)
{
    size_t k = 0;
    while (*s && isspace((unsigned char)*s))
        s++;
    while (*s && !isspace((unsigned char)*s) && k + 1 < n)
        out[k++] = *s++;
    out[k] = 0;
}

static const char *part_of(const char *name)
{
    if (name[0] == 'K')
        return "cephalothorax";
    if (name[0] == 'L')
        return "abdomen";
    return "leg";
}

static int find_point(const fit_inputs *in, const char *name)
{
    for (int i = 0; i < in->npoint; i++)
        if (!strcmp(in->points[i].name, name))
            return i;
    return -1;
}

/* Line indices of the FRF block from the first dataset's abscissa. */
static int choose_lines(const uff_58 *r, const double band[2], int max_lines, long *first,
                        long *step, int *n)
{
    long lo = -1, hi = -1;
    for (long k = 0; k < r->num_pts; k++) {
        double f = r->x[k];
        if (f > 0 && f >= band[0] && f <= band[1]) {
            if (lo < 0)
                lo = k;
            hi = k;
        }
    }
    if (lo < 0)
        return -1;
    long cnt = hi - lo + 1;
    *step = (cnt + max_lines - 1) / max_lines;
    *first = lo;
    *n = (int)((cnt + *step - 1) / *step);
    return 0;
}

/* The identified modes of m (read from path) on in's points. */
static ema_status take_modes(const char *path, const idf_modes_file *m, fit_inputs *in,
                             ema_error *err)
{
    const idf_result *r = &m->res;
    in->nmode = r->nmode > FIT_MAX_MODES ? FIT_MAX_MODES : r->nmode;
    in->shape = calloc((size_t)in->nmode * (size_t)in->npoint + 1, sizeof *in->shape);
    if (!in->shape)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    /* the shape's points in frf.uff order.  identify writes the shapes from
     * frf.uff, so the two lists are the same; any other list means the files
     * do not belong together, and a fit of them would be silently wrong */
    int *at = malloc(((size_t)r->no + 1) * sizeof *at);
    if (!at)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    ema_status st = EMA_OK;
    for (int q = 0; q < r->no && !st; q++)
        if ((at[q] = find_point(in, m->point[q])) < 0)
            st = ema_error_set(err, EMA_EFORMAT, path, 0,
                               "modes[].shape names point %s, which frf.uff lacks", m->point[q]);
    for (int o = 0; o < in->npoint && !st; o++) {
        int q = 0;
        while (q < r->no && at[q] != o)
            q++;
        if (q == r->no)
            st = ema_error_set(err, EMA_EMISSING, path, 0,
                               "modes[].shape lacks point %s, which frf.uff holds",
                               in->points[o].name);
    }
    for (int i = 0; i < in->nmode && st == EMA_OK; i++) {
        const idf_mode *md = &r->modes[i];
        in->f_hz[i] = md->freq_hz;
        in->zeta[i] = md->zeta;
        in->mpc[i] = md->mpc;
        if (!(in->f_hz[i] > 0) || !(in->zeta[i] > 0))
            st = ema_error_set(err, EMA_ERANGE, path, 0,
                               "modes[%d]: frequency %g Hz and damping ratio %g must be > 0", i,
                               in->f_hz[i], in->zeta[i]);
        for (int q = 0; q < r->no && st == EMA_OK; q++)
            if (at[q] >= 0)
                in->shape[(size_t)i * in->npoint + at[q]] = md->shape[q];
    }
    free(at);
    return st;
}

/* Points and H from frf.uff. */
static ema_status read_frf(const char *path, int max_lines, fit_inputs *in, long *first,
                           long *step, long *num_pts, ema_error *err)
{
    uff_file *u = NULL;
    ema_status st = uff_read_file(path, &u, err);
    if (st)
        return st;
    size_t n58 = uff_count_type(u, 58);
    in->points = calloc(n58 + 1, sizeof *in->points);
    if (!in->points) {
        uff_file_free(u);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    const uff_58 *r0 = NULL;
    for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
        const uff_58 *r = uff_get_58(u, (size_t)i);
        if (!r->is_complex || r->func_type != 5)
            continue;
        if (r->num_pts < 2) {
            st = ema_error_set(err, EMA_EFORMAT, path, uff_line(u, (size_t)i),
                               "a transmissibility with %ld line(s): at least two are needed",
                               r->num_pts);
            goto out;
        }
        if (!r0) {
            r0 = r;
            if (choose_lines(r, in->band_hz, max_lines, first, step, &in->nfreq) < 0) {
                st = ema_error_set(err, EMA_EDATA, path, uff_line(u, (size_t)i),
                                   "no line inside the band %g-%g Hz", in->band_hz[0],
                                   in->band_hz[1]);
                goto out;
            }
            *num_pts = r->num_pts;
        } else if (r->num_pts != r0->num_pts || fabs(r->x[1] - r0->x[1]) > 1e-9 * r0->x[1]) {
            st = ema_error_set(err, EMA_EFORMAT, path, uff_line(u, (size_t)i),
                               "datasets differ in line count or spacing");
            goto out;
        }
        mdl_point *p = &in->points[in->npoint];
        if ((st = ema_point_name_of_id(r->id[0], p->name, path, uff_line(u, (size_t)i), err)))
            goto out;
        snprintf(p->part, sizeof p->part, "%s", part_of(p->name));
        int found = 0;
        for (long j = uff_next(u, 2411, -1); j >= 0 && !found; j = uff_next(u, 2411, j)) {
            const uff_nodes *nd = uff_get_nodes(u, (size_t)j);
            for (long k = 0; k < nd->nnode; k++)
                if (nd->node[k].label == r->rsp_node) {
                    p->x_m = nd->node[k].x, p->y_m = nd->node[k].y, found = 1;
                    break;
                }
        }
        for (long j = uff_next(u, 15, -1); j >= 0 && !found; j = uff_next(u, 15, j)) {
            const uff_nodes *nd = uff_get_nodes(u, (size_t)j);
            for (long k = 0; k < nd->nnode; k++)
                if (nd->node[k].label == r->rsp_node) {
                    p->x_m = nd->node[k].x, p->y_m = nd->node[k].y, found = 1;
                    break;
                }
        }
        if (!found) {
            st = ema_error_set(err, EMA_EMISSING, path, uff_line(u, (size_t)i),
                               "point %s: node %d has no coordinates", p->name, r->rsp_node);
            goto out;
        }
        in->npoint++;
    }
    if (in->npoint == 0) {
        st = ema_error_set(err, EMA_EMISSING, path, 0, "no complex transmissibility dataset");
        goto out;
    }
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq;
    in->freq_hz = malloc(nf * sizeof *in->freq_hz);
    in->H = malloc(np * nf * sizeof *in->H);
    in->coh = calloc(np * nf, sizeof *in->coh);
    in->point_coh = calloc(np, sizeof *in->point_coh);
    if (!in->freq_hz || !in->H || !in->coh || !in->point_coh) {
        st = ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
        goto out;
    }
    for (size_t k = 0; k < nf; k++)
        in->freq_hz[k] = r0->x[*first + (long)k * *step];
    int o = 0;
    for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
        const uff_58 *r = uff_get_58(u, (size_t)i);
        if (!r->is_complex || r->func_type != 5)
            continue;
        for (size_t k = 0; k < nf; k++) {
            double complex h = r->y[*first + (long)k * *step];
            if (!isfinite(creal(h)) || !isfinite(cimag(h))) {
                st = ema_error_set(err, EMA_EDATA, path, uff_line(u, (size_t)i),
                                   "point %s: non-finite value", in->points[o].name);
                goto out;
            }
            in->H[(size_t)o * nf + k] = h;
        }
        o++;
    }
out:
    uff_file_free(u);
    return st;
}

static ema_status read_coherence(const char *path, long first, long step, long num_pts,
                                 fit_inputs *in, ema_error *err)
{
    uff_file *u = NULL;
    ema_status st = uff_read_file(path, &u, err);
    if (st)
        return st;
    size_t nf = (size_t)in->nfreq;
    for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
        const uff_58 *r = uff_get_58(u, (size_t)i);
        char name[64];
        first_word(r->id[0], name, sizeof name);
        int o = find_point(in, name);
        if (o < 0)
            continue;
        if (r->num_pts != num_pts) {
            st = ema_error_set(err, EMA_EFORMAT, path, uff_line(u, (size_t)i),
                               "point %s: %ld lines, frf.uff has %ld", name, r->num_pts, num_pts);
            break;
        }
        double s = 0;
        for (size_t k = 0; k < nf; k++) {
            double g = creal(r->y[first + (long)k * step]);
            g = isfinite(g) ? (g < 0 ? 0 : g > 1 ? 1 : g) : 0;
            in->coh[(size_t)o * nf + k] = g;
            s += g;
        }
        in->point_coh[o] = s / (double)nf;
    }
    uff_file_free(u);
    return st;
}

static ema_status read_repeats(const char *path, long first, long step, long num_pts,
                               fit_inputs *in, ema_error *err)
{
    uff_file *u = NULL;
    ema_status st = uff_read_file(path, &u, err);
    if (st)
        return st;
    int nrep = 0;
    for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
        const uff_58 *r = uff_get_58(u, (size_t)i);
        if (r->func_id > nrep)
            nrep = r->func_id;
    }
    if (nrep < 1 || nrep > FIT_MAX_REPEATS) {
        uff_file_free(u);
        return ema_error_set(err, EMA_EFORMAT, path, 0,
                             "repeat numbers (function id) must be 1..%d, found up to %d",
                             FIT_MAX_REPEATS, nrep);
    }
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq;
    in->nrep = nrep;
    in->Hrep = calloc(np * (size_t)nrep * nf, sizeof *in->Hrep);
    in->rep_ok = calloc(np * (size_t)nrep, 1);
    if (!in->Hrep || !in->rep_ok) {
        uff_file_free(u);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
        const uff_58 *r = uff_get_58(u, (size_t)i);
        char name[64];
        first_word(r->id[0], name, sizeof name);
        int o = find_point(in, name);
        if (o < 0 || !r->is_complex || r->func_id < 1)
            continue;
        if (r->num_pts != num_pts) {
            st = ema_error_set(err, EMA_EFORMAT, path, uff_line(u, (size_t)i),
                               "point %s repeat %d: %ld lines, frf.uff has %ld", name, r->func_id,
                               r->num_pts, num_pts);
            break;
        }
        size_t base = ((size_t)o * (size_t)nrep + (size_t)(r->func_id - 1)) * nf;
        for (size_t k = 0; k < nf; k++) {
            double complex h = r->y[first + (long)k * step];
            in->Hrep[base + k] = (isfinite(creal(h)) && isfinite(cimag(h))) ? h : 0;
        }
        in->rep_ok[(size_t)o * (size_t)nrep + (size_t)(r->func_id - 1)] = 1;
    }
    uff_file_free(u);
    return st;
}

/* Mass and claws from the session folder, when it can be read. */
static ema_status read_session(const char *dir, fit_inputs *in, ema_error *err)
{
    acq_session *s = NULL;
    ema_status st = acq_session_open(dir, &s, err);
    if (st)
        return st;
    const acq_manifest *m = acq_session_manifest(s);
    in->mass_kg = m->mass_kg > 0 ? m->mass_kg : 0;
    if (!in->specimen[0])
        snprintf(in->specimen, sizeof in->specimen, "%.255s", m->specimen);
    for (int i = 0; i < acq_session_npoint(s) && in->nclaw < 8; i++) {
        const acq_point *p = acq_session_point(s, i);
        if (p->measured || strcmp(p->part, "claw"))
            continue;
        snprintf(in->claw_name[in->nclaw], sizeof in->claw_name[0], "%.7s", p->name);
        in->claw_xy_m[in->nclaw][0] = p->xyz_m[0];
        in->claw_xy_m[in->nclaw][1] = p->xyz_m[1];
        in->nclaw++;
    }
    acq_session_free(s);
    return EMA_OK;
}

ema_status fit_inputs_load(const char *out_dir, const char *session_dir, int need_repeats,
                           int max_lines, fit_inputs *in, ema_error *err)
{
    memset(in, 0, sizeof *in);
    char path[EMA_PATH_MAX];
    long first = 0, step = 1, num_pts = 0;
    if (max_lines < 8)
        max_lines = 8;
    /* modes.json once: its band chooses the lines, its shapes go onto
     * frf.uff's points */
    idf_modes_file *modes = NULL;
    char modes_path[EMA_PATH_MAX];
    ema_status st = ema_path_join(modes_path, sizeof modes_path, out_dir, "modes.json", err);
    if (!st)
        st = idf_modes_read(modes_path, &modes, err);
    if (!st && modes->res.nmode == 0)
        st = ema_error_set(err, EMA_EDATA, modes_path, 0,
                           "no modes: nothing to fit (identify found none in the band; "
                           "ema identify --pick can force one)");
    if (!st) {
        snprintf(in->session_id, sizeof in->session_id, "%s", modes->session_id);
        in->band_hz[0] = modes->band_hz[0], in->band_hz[1] = modes->band_hz[1];
        if (!in->specimen[0])
            snprintf(in->specimen, sizeof in->specimen, "%s", modes->specimen);
        st = ema_path_join(path, sizeof path, out_dir, "frf.uff", err);
    }
    if (!st)
        st = read_frf(path, max_lines, in, &first, &step, &num_pts, err);
    if (!st)
        st = ema_path_join(path, sizeof path, out_dir, "coherence.uff", err);
    if (!st)
        st = read_coherence(path, first, step, num_pts, in, err);
    if (!st)
        st = take_modes(modes_path, modes, in, err);
    idf_modes_free(modes);
    if (!st && need_repeats) {
        st = ema_path_join(path, sizeof path, out_dir, "frf_repeats.uff", err);
        if (!st)
            st = read_repeats(path, first, step, num_pts, in, err);
    }
    if (!st) {
        if (session_dir && *session_dir)
            snprintf(in->session_dir, sizeof in->session_dir, "%s", session_dir);
        if (ema_path_join(path, sizeof path, out_dir, "acquire.json", NULL) == EMA_OK &&
            access(path, F_OK) == 0) {
            /* through acquisition's typed reader: an acquire.json that
             * cannot be read (cut, a key missing or mistyped, out of
             * memory) is an error naming the file and key, not a session
             * left unnamed; modes.json must be of the same session */
            acq_file *af = NULL;
            st = acq_file_read(path, &af, err);
            if (!st)
                st = ema_session_id_agree(path, af->session_id, modes_path, in->session_id, err);
            if (!st && !in->session_dir[0])
                snprintf(in->session_dir, sizeof in->session_dir, "%s", af->session);
            if (!st && af->session_id[0])
                snprintf(in->session_id, sizeof in->session_id, "%s", af->session_id);
            acq_file_free(af);
        }
        /* the session is optional when not named: without it the mass is
         * free and the claws keep the model's default geometry; running
         * out of memory reading it is no reason to go on without it */
        if (!st && in->session_dir[0]) {
            ema_error serr;
            ema_error_clear(&serr);
            st = read_session(in->session_dir, in, session_dir ? err : &serr);
            if (st == EMA_ENOMEM && !session_dir) {
                if (err)
                    *err = serr;
            } else if (st && !session_dir) {
                in->session_dir[0] = 0;
                st = EMA_OK;
            }
        }
    }
    if (st)
        fit_inputs_free(in);
    return st;
}

ema_status fit_inputs_model(const fit_inputs *in, const mdl_spider_options *o, mdl_model **out,
                            ema_error *err)
{
    mdl_spider_params sp;
    mdl_spider_default_params(&sp);
    /* the bounds follow from the weighed mass and the band of the test */
    sp.mass_kg = in->mass_kg;
    if (in->band_hz[1] > in->band_hz[0] && in->band_hz[0] > 0) {
        sp.band_hz[0] = in->band_hz[0];
        sp.band_hz[1] = in->band_hz[1];
    }
    int n = in->npoint + in->nclaw;
    const char **names = malloc(((size_t)n + 1) * sizeof *names);
    double *x = malloc(((size_t)n + 1) * sizeof *x), *y = malloc(((size_t)n + 1) * sizeof *y);
    *out = NULL;
    ema_status st;
    if (!names || !x || !y) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto out;
    }
    for (int i = 0; i < in->npoint; i++)
        names[i] = in->points[i].name, x[i] = in->points[i].x_m, y[i] = in->points[i].y_m;
    for (int c = 0; c < in->nclaw; c++) {
        names[in->npoint + c] = in->claw_name[c];
        x[in->npoint + c] = in->claw_xy_m[c][0];
        y[in->npoint + c] = in->claw_xy_m[c][1];
    }
    if ((st = mdl_spider_params_set_geometry(&sp, n, names, x, y, err)) == EMA_OK)
        st = mdl_spider_create(&sp, o, out, err);
out:
    free(names), free(x), free(y);
    return st;
}

void fit_inputs_data(const fit_inputs *in, const double complex *H, fit_data *d)
{
    memset(d, 0, sizeof *d);
    d->npoint = in->npoint;
    d->points = in->points;
    d->nmode = in->nmode;
    d->f_hz = in->f_hz;
    d->zeta = in->zeta;
    d->shape = in->shape;
    d->shape_w = in->point_coh;
    d->nfreq = in->nfreq;
    d->freq_hz = in->freq_hz;
    d->H = H;
    d->coh = in->coh;
    d->mass_kg = in->mass_kg;
}
