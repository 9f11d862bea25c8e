/* idf_stage.c - the `ema identify` stage on a folder: frf.uff in; modes.json,
 * modes.uff and stabilisation.csv out, in one group commit.
 *
 * Input rules (docs/outputs.md, docs/outputs-extra.md): FRFs are dataset 58
 * of function type 5 (transmissibility) or 4 (FRF); each distinct
 * (rsp_node, rsp_dir) is an output, each distinct (ref_node, ref_dir) a
 * reference, both in order of first appearance; every pair must be present
 * once, with one common even abscissa.  The point name is the first word of
 * ID line 1.  A line that is exactly zero in some FRF was masked upstream
 * (acquire writes masked lines as 0) and is given weight 0 for all, because
 * the LSCF weights are common to the outputs.  Beside frf.uff, when present:
 * frf_sigma.uff (the noise of H1, which weights the maximum-likelihood
 * refinement), frf_repeats.uff (the bootstrap over repeats, and the noise
 * when frf_sigma.uff is absent) and the window time constant of each point
 * from frf.uff's ID line 5 (the poles' exponential-window correction).
 */
#include "identify.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_file.h"
#include "atomic_file.h"
#include "uff.h"

typedef idf_dof dof;

typedef struct {
    char path[EMA_PATH_MAX];
    int no, ni, nf;
    dof *out, *ref;                /* [no], [ni] */
    char (*name)[IDF_NAME_LEN];    /* [no] point names */
    double *f, *w;                 /* [nf] Hz, weights */
    double complex *H;             /* [no][ni][nf] */
    double *tau;                   /* [no] exponential-window time constant, s (0 none) */
    double *sigma;                 /* [no][ni][nf] sd of H (frf_sigma.uff or repeats), or NULL */
    double sigma_dof;
    int nrep, *nrep_of;            /* repeats (frf_repeats.uff): [no] present per output */
    double complex *Hrep;          /* [no][ni][nrep][nf], or NULL */
    const uff_nodes *nodes;        /* the first node dataset, or NULL */
    char specimen[256];
    char session_id[32];           /* acquire.json's, copied into modes.json */
} stage_data;

static void stage_free(stage_data *d)
{
    free(d->out), free(d->ref), free(d->name), free(d->f), free(d->w), free(d->H), free(d->tau);
    free(d->sigma), free(d->nrep_of), free(d->Hrep);
}

static int find_dof(const dof *v, int n, int node, int dir)
{
    for (int i = 0; i < n; i++)
        if (v[i].node == node && v[i].dir == dir)
            return i;
    return -1;
}

static int is_frf(const uff_58 *r)
{
    return r->func_type == UFF_FUNC_TRANSMISSIBILITY || r->func_type == UFF_FUNC_FRF;
}

static ema_status read_frfs(stage_data *d, const uff_file *uf, ema_error *err)
{
    const char *path = d->path;
    size_t n58 = 0;
    for (long i = uff_next(uf, 58, -1); i >= 0; i = uff_next(uf, 58, i))
        if (is_frf(uff_get_58(uf, (size_t)i)))
            n58++;
    if (n58 == 0)
        return ema_error_set(err, EMA_EMISSING, path, 0,
                             "no FRF (dataset 58, function type 4 or 5) in the file");
    d->out = malloc(n58 * sizeof *d->out);
    d->ref = malloc(n58 * sizeof *d->ref);
    d->name = calloc(n58, sizeof *d->name);
    if (!d->out || !d->ref || !d->name)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    const uff_58 *first = NULL;
    long first_line = 0;
    for (long i = uff_next(uf, 58, -1); i >= 0; i = uff_next(uf, 58, i)) {
        const uff_58 *r = uff_get_58(uf, (size_t)i);
        long line = uff_line(uf, (size_t)i);
        if (!is_frf(r))
            continue;
        if (!r->even)
            return ema_error_set(err, EMA_EFORMAT, path, line,
                                 "uneven abscissa spacing is not supported for identification");
        if (!first) {
            first = r, first_line = line;
            if (r->num_pts < 2 || !(r->abscissa_inc > 0.0))
                return ema_error_set(err, EMA_EFORMAT, path, line,
                                     "FRF has %ld points at spacing %g Hz", r->num_pts,
                                     r->abscissa_inc);
        } else if (r->num_pts != first->num_pts ||
                   fabs(r->abscissa_min - first->abscissa_min) > 1e-9 * first->abscissa_inc ||
                   fabs(r->abscissa_inc - first->abscissa_inc) > 1e-9 * first->abscissa_inc) {
            return ema_error_set(err, EMA_EFORMAT, path, line,
                                 "FRF abscissa (%ld points from %g Hz step %g) differs from the "
                                 "first FRF's at line %ld", r->num_pts, r->abscissa_min,
                                 r->abscissa_inc, first_line);
        }
        if (find_dof(d->out, d->no, r->rsp_node, r->rsp_dir) < 0) {
            d->out[d->no].node = r->rsp_node, d->out[d->no].dir = r->rsp_dir;
            const char *id = r->id[0];
            while (*id == ' ')
                id++;
            size_t len = strcspn(id, " \t");
            if (len == 0 || !strcmp(id, "NONE"))
                snprintf(d->name[d->no], IDF_NAME_LEN, "%d", r->rsp_node);
            else
                snprintf(d->name[d->no], IDF_NAME_LEN, "%.*s", (int)(len < 60 ? len : 60), id);
            d->no++;
        }
        if (find_dof(d->ref, d->ni, r->ref_node, r->ref_dir) < 0)
            d->ref[d->ni].node = r->ref_node, d->ref[d->ni].dir = r->ref_dir, d->ni++;
        if (!d->specimen[0] && strcmp(r->id[3], "NONE") && r->id[3][0])
            snprintf(d->specimen, sizeof d->specimen, "%.200s", r->id[3]);
    }
    if ((size_t)d->no * d->ni != n58)
        return ema_error_set(err, EMA_EMISSING, path, 0,
                             "%zu FRFs for %d outputs x %d references: some output/reference "
                             "pairs are missing or repeated", n58, d->no, d->ni);
    d->nf = (int)first->num_pts;
    size_t nf = (size_t)d->nf;
    d->f = malloc(nf * sizeof *d->f);
    d->w = malloc(nf * sizeof *d->w);
    d->H = malloc((size_t)d->no * d->ni * nf * sizeof *d->H);
    d->tau = calloc((size_t)d->no, sizeof *d->tau);
    char *seen = calloc((size_t)d->no * d->ni, 1);
    if (!d->f || !d->w || !d->H || !d->tau || !seen) {
        free(seen);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    for (size_t k = 0; k < nf; k++)
        d->f[k] = first->abscissa_min + (double)k * first->abscissa_inc, d->w[k] = 1.0;
    for (long i = uff_next(uf, 58, -1); i >= 0; i = uff_next(uf, 58, i)) {
        const uff_58 *r = uff_get_58(uf, (size_t)i);
        if (!is_frf(r))
            continue;
        int o = find_dof(d->out, d->no, r->rsp_node, r->rsp_dir);
        int c = find_dof(d->ref, d->ni, r->ref_node, r->ref_dir);
        size_t at = (size_t)o * d->ni + c;
        if (seen[at]) {
            free(seen);
            return ema_error_set(err, EMA_EFORMAT, path, uff_line(uf, (size_t)i),
                                 "second FRF for node %d dir %d, reference %d dir %d",
                                 r->rsp_node, r->rsp_dir, r->ref_node, r->ref_dir);
        }
        seen[at] = 1;
        /* acquire's ID line 5: "window exponential tau T s; ..." */
        double tau = 0.0;
        if (sscanf(r->id[4], "window exponential tau %lf", &tau) == 1 && tau > 0.0)
            d->tau[o] = tau;
        for (size_t k = 0; k < nf; k++) {
            double complex v = r->y[k];
            if (!isfinite(creal(v)) || !isfinite(cimag(v))) {
                free(seen);
                return ema_error_set(err, EMA_EDATA, path, uff_line(uf, (size_t)i),
                                     "FRF of %s is not finite at %g Hz", d->name[o], d->f[k]);
            }
            d->H[at * nf + k] = v;
            if (v == 0.0)
                d->w[k] = 0.0;
        }
    }
    free(seen);
    for (long i = 0; i < (long)uff_count(uf) && !d->nodes; i++)
        if (uff_type(uf, (size_t)i) == 15 || uff_type(uf, (size_t)i) == 2411)
            d->nodes = uff_get_nodes(uf, (size_t)i);
    return EMA_OK;
}

/* The output/reference slot of dataset r of an extra file, checked against
 * frf.uff's abscissa; -1 with err set when it does not fit. */
static long extra_slot(const stage_data *d, const uff_58 *r, const char *path, long line,
                       ema_error *err)
{
    int o = find_dof(d->out, d->no, r->rsp_node, r->rsp_dir);
    int i = find_dof(d->ref, d->ni, r->ref_node, r->ref_dir);
    if (o < 0 || i < 0) {
        ema_error_set(err, EMA_EFORMAT, path, line,
                      "node %d dir %d, reference %d dir %d is not an FRF of frf.uff", r->rsp_node,
                      r->rsp_dir, r->ref_node, r->ref_dir);
        return -1;
    }
    double inc = d->nf > 1 ? d->f[1] - d->f[0] : 1.0;
    if (!r->even || r->num_pts != d->nf || fabs(r->abscissa_min - d->f[0]) > 1e-9 * inc ||
        fabs(r->abscissa_inc - inc) > 1e-9 * inc) {
        ema_error_set(err, EMA_EFORMAT, path, line, "abscissa differs from frf.uff's");
        return -1;
    }
    for (long k = 0; k < r->num_pts; k++)
        if (!isfinite(creal(r->y[k])) || !isfinite(cimag(r->y[k]))) {
            ema_error_set(err, EMA_EDATA, path, line, "value at line %ld is not finite", k + 1);
            return -1;
        }
    return (long)o * d->ni + i;
}

/* Open an optional file of out_dir; *uf NULL when it does not exist (any
 * other reason it cannot be opened, out of memory included, is the
 * reader's error, not an absent file). */
static ema_status open_extra(const char *out_dir, const char *name, char *path, uff_file **uf,
                             ema_error *err)
{
    *uf = NULL;
    ema_status st = ema_path_join(path, EMA_PATH_MAX, out_dir, name, err);
    if (st)
        return st;
    if (access(path, F_OK) != 0 && errno == ENOENT)
        return EMA_OK;
    return uff_read_file(path, uf, err);
}

/* frf_repeats.uff (acquire): each FRF's accepted repeats, for the bootstrap
 * and, without frf_sigma.uff, the noise (standard error of the mean). */
static ema_status read_repeats(stage_data *d, const char *out_dir, ema_error *err)
{
    char path[EMA_PATH_MAX];
    uff_file *uf;
    ema_status st = open_extra(out_dir, "frf_repeats.uff", path, &uf, err);
    if (st || !uf)
        return st;
    size_t nj = (size_t)d->no * d->ni, nf = (size_t)d->nf;
    int *cnt = calloc(nj, sizeof *cnt);
    if (!cnt) {
        uff_file_free(uf);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    for (int pass = 0; pass < 2 && !st; pass++) {
        memset(cnt, 0, nj * sizeof *cnt);
        for (long i = uff_next(uf, 58, -1); i >= 0 && !st; i = uff_next(uf, 58, i)) {
            const uff_58 *r = uff_get_58(uf, (size_t)i);
            long at = is_frf(r) ? extra_slot(d, r, path, uff_line(uf, (size_t)i), err) : -2;
            if (at == -1)
                st = err ? err->code : EMA_EFORMAT;
            if (at < 0)
                continue;
            if (pass == 1 && cnt[at] < d->nrep)
                for (size_t k = 0; k < nf; k++)
                    d->Hrep[((size_t)at * d->nrep + cnt[at]) * nf + k] = r->y[k];
            cnt[at]++;
        }
        if (pass == 0 && !st) {
            for (size_t j = 0; j < nj; j++)
                d->nrep = cnt[j] > d->nrep ? cnt[j] : d->nrep;
            d->Hrep = calloc(nj * (size_t)d->nrep * nf + 1, sizeof *d->Hrep);
            d->nrep_of = calloc((size_t)d->no, sizeof *d->nrep_of);
            if (!d->Hrep || !d->nrep_of)
                st = ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
        }
    }
    /* an output's repeats count only when every reference has them */
    for (int o = 0; o < d->no && !st; o++) {
        d->nrep_of[o] = d->nrep;
        for (int i = 0; i < d->ni; i++)
            d->nrep_of[o] = cnt[o * d->ni + i] < d->nrep_of[o] ? cnt[o * d->ni + i] : d->nrep_of[o];
    }
    free(cnt);
    uff_file_free(uf);
    return st;
}

/* The noise of H: frf_sigma.uff (acquire: jackknife sd of H1, function id
 * 1), else the standard error of the mean of the repeats, else unknown. */
static ema_status read_noise(stage_data *d, const char *out_dir, ema_error *err)
{
    char path[EMA_PATH_MAX];
    uff_file *uf;
    size_t nj = (size_t)d->no * d->ni, nf = (size_t)d->nf;
    ema_status st = open_extra(out_dir, "frf_sigma.uff", path, &uf, err);
    if (st)
        return st;
    int nmin = 0, nr;
    if (!(d->sigma = calloc(nj * nf, sizeof *d->sigma))) {
        uff_file_free(uf);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    size_t got = 0;
    for (long i = uf ? uff_next(uf, 58, -1) : -1; i >= 0 && !st; i = uff_next(uf, 58, i)) {
        const uff_58 *r = uff_get_58(uf, (size_t)i);
        if (r->func_type != UFF_FUNC_GENERAL || r->func_id != 1)
            continue;
        long at = extra_slot(d, r, path, uff_line(uf, (size_t)i), err);
        if (at < 0)
            st = err ? err->code : EMA_EFORMAT;
        for (size_t k = 0; at >= 0 && k < nf; k++)
            d->sigma[(size_t)at * nf + k] = fabs(creal(r->y[k]));
        /* a point with one accepted repeat has sd 0: no estimate, not no noise */
        if (at >= 0 && sscanf(r->id[1], "sd H1, jackknife over %d", &nr) == 1 && nr >= 2)
            nmin = nmin == 0 || nr < nmin ? nr : nmin;
        got += at >= 0;
    }
    uff_file_free(uf);
    if (st)
        return st;
    if (got == nj && nmin >= 2) {
        d->sigma_dof = 2.0 * (nmin - 1);
        return EMA_OK;
    }
    if (got > 0)
        return ema_error_set(err, EMA_EMISSING, path, 0,
                             "%zu of %zu FRFs have a standard deviation of H1 (function id 1) "
                             "with its repeat count", got, nj);
    int n = 0;
    for (int o = 0; o < d->no; o++)
        n = o == 0 || (d->nrep_of && d->nrep_of[o] < n) ? (d->nrep_of ? d->nrep_of[o] : 0) : n;
    if (n < 2) {
        free(d->sigma), d->sigma = NULL;
        return EMA_OK;
    }
    for (size_t j = 0; j < nj; j++)
        for (size_t k = 0; k < nf; k++) {
            int m = d->nrep_of[j / d->ni];
            double complex mean = 0.0;
            double ss = 0.0;
            for (int r = 0; r < m; r++)
                mean += d->Hrep[(j * d->nrep + r) * nf + k];
            mean /= m;
            for (int r = 0; r < m; r++) {
                double complex e = d->Hrep[(j * d->nrep + r) * nf + k] - mean;
                ss += creal(e * conj(e));
            }
            d->sigma[j * nf + k] = sqrt(ss / (m * (m - 1.0)));
        }
    d->sigma_dof = 2.0 * (n - 1);
    return EMA_OK;
}

/* Specimen: acquire.json (through acquire's reader: a file it refuses
 * stops the stage, naming the file and key), else the UFF ID line 4, else
 * the folder name. */
static ema_status find_specimen(stage_data *d, const char *out_dir, ema_error *err)
{
    char p[EMA_PATH_MAX];
    ema_status st = ema_path_join(p, sizeof p, out_dir, "acquire.json", err);
    if (st)
        return st;
    if (access(p, F_OK) == 0) {
        acq_file *f = NULL;
        if ((st = acq_file_read(p, &f, err)))
            return st;
        if (f->specimen[0])
            snprintf(d->specimen, sizeof d->specimen, "%.*s", (int)sizeof d->specimen - 1,
                     f->specimen);
        snprintf(d->session_id, sizeof d->session_id, "%s", f->session_id);
        int found = f->specimen[0] != '\0';
        acq_file_free(f);
        if (found)
            return EMA_OK;
    }
    if (d->specimen[0])
        return EMA_OK;
    size_t n = strlen(out_dir);
    while (n > 1 && out_dir[n - 1] == '/')
        n--;
    size_t b = n;
    while (b > 0 && out_dir[b - 1] != '/')
        b--;
    snprintf(d->specimen, sizeof d->specimen, "%.*s", (int)(n - b), out_dir + b);
    return EMA_OK;
}

/* The modes.json view of a run: borrowed pointers, nothing to free. */
static idf_modes_file modes_view(const stage_data *d, const idf_params *par, const idf_result *r)
{
    idf_modes_file mf;
    memset(&mf, 0, sizeof mf);
    snprintf(mf.specimen, sizeof mf.specimen, "%s", d->specimen);
    snprintf(mf.session_id, sizeof mf.session_id, "%s", d->session_id);
    mf.band_hz[0] = par->f_lo_hz, mf.band_hz[1] = par->f_hi_hz;
    mf.orders[0] = par->p_min, mf.orders[1] = par->p_max, mf.orders[2] = par->p_step;
    snprintf(mf.method, sizeof mf.method, "%s%s",
             "PolyMAX (poly-reference LSCF, all orders from one build), 3-stage clustering, "
             "transmissibility LSFD",
             r->refinement.done ? "; maximum-likelihood refinement from several start sets, "
                                  "number of poles by BIC"
             : r->refine_failed   ? "; the maximum-likelihood refinement failed from every start "
                                    "set, so the modes are unrefined and have no intervals"
                                  : "");
    mf.point = d->name;
    mf.ref = d->ref;
    mf.ndrop = par->ndrop;
    memcpy(mf.drop_hz, par->drop_hz, sizeof mf.drop_hz);
    mf.res = *r;
    mf.res.nstab = 0, mf.res.stab = NULL, mf.res.f_line_hz = NULL, mf.res.H_syn = NULL;
    return mf;
}

static ema_status write_modes_uff(FILE *fp, const char *name, const stage_data *d,
                                  const idf_result *r, ema_error *err)
{
    ema_status st;
    uff_node *nodes = malloc((size_t)d->no * sizeof *nodes);
    if (!nodes)
        return ema_error_set(err, EMA_ENOMEM, name, 0, "out of memory");
    /* the response nodes, with the input file's coordinates when it had them */
    for (int o = 0; o < d->no; o++) {
        uff_node nd = {d->out[o].node, 1, 1, 1, 0.0, 0.0, 0.0};
        for (long k = 0; d->nodes && k < d->nodes->nnode; k++)
            if (d->nodes->node[k].label == d->out[o].node)
                nd = d->nodes->node[k];
        nodes[o] = nd;
    }
    int nuniq = 0;
    for (int o = 0; o < d->no; o++) {
        int dup = 0;
        for (int q = 0; q < nuniq; q++)
            dup |= nodes[q].label == nodes[o].label;
        if (!dup)
            nodes[nuniq++] = nodes[o];
    }
    st = uff_write_2411(fp, name, nodes, (size_t)nuniq, err);
    free(nodes);
    if (st)
        return st;
    uff_55 m;
    uff_55_init(&m);
    m.nnode = d->no;
    m.node = malloc((size_t)d->no * sizeof *m.node);
    m.value = calloc((size_t)d->no * 3, sizeof *m.value);
    if (!m.node || !m.value) {
        free(m.node), free(m.value);
        return ema_error_set(err, EMA_ENOMEM, name, 0, "out of memory");
    }
    m.spec_data_type = UFF_DATA_ACCELERATION;
    for (int q = 0; q < r->nmode && !st; q++) {
        const idf_mode *md = &r->modes[q];
        snprintf(m.id[0], sizeof m.id[0], "Mode %d %.4f Hz zeta %.4f", q + 1, md->freq_hz, md->zeta);
        snprintf(m.id[1], sizeof m.id[1], "%s", d->specimen);
        snprintf(m.id[2], sizeof m.id[2], "unit-scaled complex shape (max |phi| = 1)");
        m.mode_number = q + 1;
        m.eigenvalue = md->lambda;
        m.frequency_hz = md->freq_hz;
        m.damping_ratio = md->zeta;
        m.modal_a = 0.0, m.modal_b = 0.0;
        memset(m.value, 0, (size_t)d->no * 3 * sizeof *m.value);
        for (int o = 0; o < d->no; o++) {
            m.node[o] = d->out[o].node;
            int dir = d->out[o].dir, comp = abs(dir) - 1;
            if (comp < 0 || comp > 2)
                comp = 2;
            m.value[(size_t)o * 3 + comp] = dir < 0 ? -md->shape[o] : md->shape[o];
        }
        st = uff_write_55(fp, name, &m, err);
    }
    free(m.node), free(m.value);
    return st;
}

static ema_status write_stab_csv(FILE *fp, const char *name, const idf_result *r, ema_error *err)
{
    if (fprintf(fp, "order,f_hz,zeta,class,selected,mode,mpc\n") < 0)
        return ema_error_set(err, EMA_EIO, name, 0, "write failed: %s", strerror(errno));
    for (int i = 0; i < r->nstab; i++) {
        const idf_stab_pole *s = &r->stab[i];
        if (!isfinite(s->freq_hz) || !isfinite(s->zeta))
            return ema_error_set(err, EMA_ENUMERIC, name, 0,
                                 "stabilisation pole %d (order %d) is not finite", i, s->order);
        if (fprintf(fp, "%d,%.6f,%.6f,%c,%d,%d,%.4f\n", s->order, s->freq_hz, s->zeta,
                    s->cls, s->selected, s->mode >= 0 ? s->mode + 1 : 0, s->mpc) < 0)
            return ema_error_set(err, EMA_EIO, name, 0, "write failed: %s", strerror(errno));
    }
    return EMA_OK;
}

ema_status idf_stage_run(const char *out_dir, const idf_params *par, int *nmode_out,
                         ema_error *err)
{
    stage_data d;
    memset(&d, 0, sizeof d);
    ema_status st = ema_path_join(d.path, sizeof d.path, out_dir, "frf.uff", err);
    if (st)
        return st;
    uff_file *uf = NULL;
    if ((st = uff_read_file(d.path, &uf, err)))
        return st;
    idf *h = NULL;
    ema_atomic_file af[3];
    memset(af, 0, sizeof af);
    if ((st = read_frfs(&d, uf, err)))
        goto done;
    /* a band past the lines would be identified and recorded as asked, as if
       the data reached it */
    double line = d.nf > 1 ? d.f[1] - d.f[0] : 0.0;
    if (par->f_lo_hz < d.f[0] - line || par->f_hi_hz > d.f[d.nf - 1] + line) {
        st = ema_error_set(err, EMA_EARG, d.path, 0,
                           "the band [%g, %g] Hz reaches beyond the data (%g to %g Hz): "
                           "give a --band within it", par->f_lo_hz, par->f_hi_hz, d.f[0],
                           d.f[d.nf - 1]);
        goto done;
    }
    if ((st = find_specimen(&d, out_dir, err)) || (st = read_repeats(&d, out_dir, err)) ||
        (st = read_noise(&d, out_dir, err)))
        goto done;
    if ((st = idf_create(d.nf, d.no, d.ni, par, &h, err)))
        goto done;
    if ((st = idf_set_noise(h, d.sigma, d.sigma_dof, err)) ||
        (st = idf_set_repeats(h, d.Hrep ? d.nrep : 0, d.nrep_of, d.Hrep, err)) ||
        (st = idf_set_window(h, d.tau, err)))
        goto done;
    if ((st = idf_run(h, d.f, d.H, d.w, err))) {
        if (err && !err->file[0])
            snprintf(err->file, sizeof err->file, "%.1000s", d.path);
        goto done;
    }
    const idf_result *r = idf_get_result(h);
    idf_modes_file mf = modes_view(&d, par, r);
    const char *names[3] = {"modes.json", "modes.uff", "stabilisation.csv"};
    for (int k = 0; k < 3 && !st; k++) {
        char p[EMA_PATH_MAX];
        if (!(st = ema_path_join(p, sizeof p, out_dir, names[k], err)))
            st = ema_atomic_open(&af[k], p, err);
    }
    if (!st)
        st = idf_modes_dump(&mf, &af[0], err);
    if (!st)
        st = write_modes_uff(af[1].fp, af[1].final_path, &d, r, err);
    if (!st)
        st = write_stab_csv(af[2].fp, af[2].final_path, r, err);
    if (!st)
        st = ema_atomic_commit_all(af, 3, err);
    else
        for (int k = 0; k < 3; k++)
            ema_atomic_abort(&af[k]);
    if (!st && nmode_out)
        *nmode_out = r->nmode;
done:
    idf_free(h);
    uff_file_free(uf);
    stage_free(&d);
    return st;
}
