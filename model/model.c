/* model.c - compiling a description into M, K(w), C(w); complex modes;
 * transmissibilities; the point->DOF mapping.
 *
 * Design.  Every connector contributes through one sparse vector d (the
 * relative motion of its two anchors per unit of each DOF, at most six
 * entries: bounce, pitch and roll lever arms of each end) and, when one
 * end is on the plate, a sign s for the plate motion u there:
 *     relative motion = d^T q + s u,   stiffness  k d d^T,   force  -s k d u.
 * A connector's law k + jwc + jk*eta + c_f (jw)^alpha is split at each w
 * into an equivalent real stiffness Re(k_dyn) and damping Im(k_dyn)/w, so
 * viscous and frequency-dependent models share the same assembly.
 *
 * Complex modes (docs/algorithms.md 6): the Duncan pencil (-B, A) with
 * A = [[C, M], [M, 0]], B = [[K, 0], [0, -M]] solved by LAPACK dggev,
 * eigenvectors A-normalised with the unconjugated transpose, so the
 * residues are phi phi^T.  Frequency-dependent laws: each mode of a first
 * spectrum is refined by a Newton / inverse iteration on the quadratic
 * eigenproblem with the laws evaluated at the mode's own Im lambda
 * (mode_iter.c).
 *
 * Transmissibilities: the dynamic stiffness Z(w) = sum k_dyn d d^T - w^2 M
 * is complex symmetric; one Bunch-Kaufman factorisation (zsysv) per line
 * and one solve for the base forcing; never an explicit inverse.
 * Every LAPACK call uses the column-major *_work interface with workspace
 * sized in mdl_create, so no evaluation allocates.
 */
#include <assert.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model_impl.h"

static const double two_pi = 6.283185307179586;

/* The DOFs through which anchor an (at the effective position x, y) of a
 * connector of kind kind moves, with sign sg, added to the sparse vector
 * of connector ic. */
static void add_entry(mdl_model *m, int ic, int dof, double v)
{
    int *nz = &m->snnz[ic];
    for (int a = 0; a < *nz; a++)
        if (m->sidx[ic][a] == dof) {
            m->sval[ic][a] += v;
            return;
        }
    m->sidx[ic][*nz] = dof;
    m->sval[ic][*nz] = v;
    ++*nz;
}

/* The vertical motion of body b at (x, y) with weight w. */
static void add_body_at(mdl_model *m, int ic, int b, const double *xy, double w)
{
    const double *bc = m->body_xy[b];
    const int *bd = m->body_dof[b];
    double arm[3] = {1.0, xy[1] - bc[1], xy[0] - bc[0]};
    for (int r = 0; r < 3; r++)
        if (bd[r] >= 0)
            add_entry(m, ic, bd[r], w * arm[r]);
}

/* The DOFs through which anchor an (at the effective position x, y) of a
 * connector of kind kind moves, with sign sg, added to the sparse vector
 * of connector ic (one entry per DOF: a coupled leg mass and the body end
 * of its joint share the body's DOFs). */
static void add_end(mdl_model *m, int ic, mdl_conn_kind kind, const mdl_anchor *an,
                    const double *xy, double sg)
{
    if (an->kind == MDL_AT_GROUND)
        return;
    if (an->kind == MDL_AT_MASS) {
        add_entry(m, ic, m->mass_dof[an->index], sg);
        /* entries even at kappa 0: the structure must not depend on values
         * (the derivatives read their rates at these entries) */
        int joint;
        double kappa = mdl_mass_coupling(m, an->index, &joint);
        if (joint >= 0)
            add_body_at(m, ic, m->d.conn[joint].b.index, m->pivot_xy[joint], -kappa * sg);
        return;
    }
    if (kind == MDL_CONN_PITCH || kind == MDL_CONN_ROLL) {
        add_entry(m, ic, m->body_dof[an->index][kind == MDL_CONN_PITCH ? 1 : 2], sg);
        return;
    }
    add_body_at(m, ic, an->index, xy, sg);
}

void mdl_conn_geometry(mdl_model *m, int ic)
{
    const mdl_connector *c = &m->d.conn[ic];
    m->snnz[ic] = 0;
    add_end(m, ic, c->kind, &c->a, m->anchor_xy[ic][0], 1.0);
    add_end(m, ic, c->kind, &c->b, m->anchor_xy[ic][1], -1.0);
    m->gsign[ic] = c->a.kind == MDL_AT_GROUND ? 1.0 : c->b.kind == MDL_AT_GROUND ? -1.0 : 0.0;
}

void mdl_free(mdl_model *m)
{
    if (!m)
        return;
    mdl_desc_clear(&m->d);
    free(m->body_dof);
    free(m->mass_dof);
    free(m->dof_name);
    free(m->ground_conn);
    free(m->conn_ground);
    free(m->gsign);
    free(m->pts);
    free(m->tmap);
    free(m->tidx);
    free(m->tnz);
    free(m->mm);
    free(m->kk);
    free(m->cc);
    free(m->pa);
    free(m->pb);
    free(m->vr);
    free(m->alphar);
    free(m->alphai);
    free(m->beta);
    free(m->dwork);
    free(m->lines_f);
    free(m->lines_z);
    free(m->lines_ipiv);
    free(m->lines_v);
    free(m->z);
    free(m->rhs);
    free(m->zwork);
    free(m->ipiv);
    free(m->kdyn);
    free(m->conn_sk);
    free(m->conn_sc);
    free(m->u);
    free(m->lam2);
    free(m->phi2);
    free(m->tpx);
    free(m->xmode);
    free(m->mlam);
    free(m->mphi);
    free(m->mfrom);
    free(m->xstart);
    mdl_dwork_free(m->dw);
    free(m->order);
    free(m->scale);
    free(m->snnz);
    free(m->sidx);
    free(m->sval);
    free(m->body_xy);
    free(m->anchor_xy);
    free(m->pivot_xy);
    free(m);
}

static void dof_label(char *out, const char *base, const char *suffix)
{
    size_t nb = strlen(base), ns = strlen(suffix);
    if (nb + ns >= MDL_NAME_MAX)
        nb = MDL_NAME_MAX - 1 - ns;
    memcpy(out, base, nb);
    memcpy(out + nb, suffix, ns + 1);
}

static mdl_model *mdl_new(const mdl_desc *d, ema_error *err)
{
    mdl_model *m = calloc(1, sizeof *m);
    if (!m) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return NULL;
    }
    if (mdl_desc_copy_into(&m->d, d, err)) {
        free(m);
        return NULL;
    }
    int n = 0;
    for (int b = 0; b < d->nbody; b++)
        n += 1 + !!(d->body[b].dofs & MDL_DOF_PITCH) + !!(d->body[b].dofs & MDL_DOF_ROLL);
    n += d->nmass;
    if (n == 0) {
        ema_error_set(err, EMA_EARG, NULL, 0, "model has no degree of freedom");
        mdl_free(m);
        return NULL;
    }
    m->n = n;
    int nc = d->nconn, n2 = 2 * n;
    m->body_dof = calloc((size_t)d->nbody + 1, sizeof *m->body_dof);
    m->mass_dof = calloc((size_t)d->nmass + 1, sizeof *m->mass_dof);
    m->dof_name = calloc((size_t)n, sizeof *m->dof_name);
    m->ground_conn = calloc((size_t)nc + 1, sizeof *m->ground_conn);
    m->conn_ground = calloc((size_t)nc + 1, sizeof *m->conn_ground);
    m->gsign = calloc((size_t)nc + 1, sizeof *m->gsign);
    m->snnz = calloc((size_t)nc + 1, sizeof *m->snnz);
    m->sidx = calloc((size_t)nc + 1, sizeof *m->sidx);
    m->sval = calloc((size_t)nc + 1, sizeof *m->sval);
    m->kdyn = calloc((size_t)nc + 1, sizeof *m->kdyn);
    m->conn_sk = malloc(((size_t)nc + 1) * sizeof *m->conn_sk);
    m->conn_sc = malloc(((size_t)nc + 1) * sizeof *m->conn_sc);
    m->u = calloc((size_t)nc + 1, sizeof *m->u);
    m->mm = calloc((size_t)n * n, sizeof *m->mm);
    m->kk = calloc((size_t)n * n, sizeof *m->kk);
    m->cc = calloc((size_t)n * n, sizeof *m->cc);
    m->pa = calloc((size_t)n2 * n2, sizeof *m->pa);
    m->pb = calloc((size_t)n2 * n2, sizeof *m->pb);
    m->vr = calloc((size_t)n2 * n2, sizeof *m->vr);
    m->alphar = calloc((size_t)n2, sizeof *m->alphar);
    m->alphai = calloc((size_t)n2, sizeof *m->alphai);
    m->beta = calloc((size_t)n2, sizeof *m->beta);
    m->z = calloc((size_t)n * n, sizeof *m->z);
    m->rhs = calloc((size_t)n, sizeof *m->rhs);
    m->ipiv = calloc((size_t)n, sizeof *m->ipiv);
    m->lam2 = calloc((size_t)n2, sizeof *m->lam2);
    m->phi2 = calloc((size_t)n2 * n, sizeof *m->phi2);
    m->tpx = calloc((size_t)n, sizeof *m->tpx);
    m->xmode = calloc((size_t)n, sizeof *m->xmode);
    m->mlam = calloc((size_t)n, sizeof *m->mlam);
    m->mphi = calloc((size_t)n * n, sizeof *m->mphi);
    m->mfrom = calloc((size_t)n, sizeof *m->mfrom);
    m->xstart = calloc((size_t)n, sizeof *m->xstart);
    m->order = calloc((size_t)n2, sizeof *m->order);
    m->scale = calloc((size_t)n, sizeof *m->scale);
    m->body_xy = calloc((size_t)d->nbody + 1, sizeof *m->body_xy);
    m->anchor_xy = calloc((size_t)nc + 1, sizeof *m->anchor_xy);
    m->pivot_xy = calloc((size_t)nc + 1, sizeof *m->pivot_xy);
    if (!m->body_xy || !m->anchor_xy || !m->pivot_xy || !m->body_dof || !m->mass_dof || !m->dof_name || !m->ground_conn || !m->conn_ground ||
        !m->gsign || !m->snnz || !m->sidx || !m->sval || !m->kdyn || !m->conn_sk ||
        !m->conn_sc || !m->u || !m->mm || !m->kk || !m->cc || !m->pa || !m->pb || !m->vr || !m->alphar || !m->alphai ||
        !m->beta || !m->z || !m->rhs || !m->ipiv || !m->lam2 || !m->phi2 || !m->tpx ||
        !m->xmode || !m->mlam || !m->mphi || !m->mfrom || !m->xstart || !m->order ||
        !m->scale) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        mdl_free(m);
        return NULL;
    }
    for (int c = 0; c < nc; c++)
        m->conn_sk[c] = m->conn_sc[c] = -1;
    for (int i = 0; i < d->nscale; i++) {
        m->conn_sk[d->scale[i].conn] = d->scale[i].p_k;
        m->conn_sc[d->scale[i].conn] = d->scale[i].p_c;
    }
    int q = 0;
    static const char *const rname[3] = {"_bounce", "_pitch", "_roll"};
    for (int b = 0; b < d->nbody; b++)
        for (int r = 0; r < 3; r++) {
            m->body_dof[b][r] = -1;
            if (d->body[b].dofs & (1u << r)) {
                dof_label(m->dof_name[q], d->body[b].name, rname[r]);
                m->body_dof[b][r] = q++;
            }
        }
    for (int i = 0; i < d->nmass; i++) {
        dof_label(m->dof_name[q], d->mass[i].name, "");
        m->mass_dof[i] = q++;
    }
    for (int c = 0; c < nc; c++) {
        const mdl_connector *cn = &d->conn[c];
        m->conn_ground[c] = -1;
        if (cn->a.kind == MDL_AT_GROUND || cn->b.kind == MDL_AT_GROUND) {
            m->conn_ground[c] = m->nground;
            m->ground_conn[m->nground++] = c;
        }
        if (cn->p_eta >= 0 || cn->p_cfrac >= 0 || cn->p_phase_slope >= 0)
            m->freqdep = 1;
    }
    mdl_geom_apply(m);
    /* workspace queries */
    double wq;
    lapack_int info = LAPACKE_dggev_work(LAPACK_COL_MAJOR, 'N', 'V', n2, m->pa, n2, m->pb, n2,
                                         m->alphar, m->alphai, m->beta, NULL, 1, m->vr, n2,
                                         &wq, -1);
    m->ldwork = info == 0 ? (int)wq + 1 : 16 * n2;
    double complex zq;
    info = LAPACKE_zsysv_work(LAPACK_COL_MAJOR, 'L', n, 1, m->z, n, m->ipiv, m->rhs, n, &zq,
                              -1);
    m->lzwork = info == 0 ? (int)creal(zq) + 1 : 16 * n;
    m->dwork = malloc((size_t)m->ldwork * sizeof *m->dwork);
    m->zwork = malloc((size_t)m->lzwork * sizeof *m->zwork);
    if (!m->dwork || !m->zwork) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        mdl_free(m);
        return NULL;
    }
    return m;
}

/* The one constructor shape: status returned, object through out (NULL on
 * failure), the reason in err. */
ema_status mdl_create(const mdl_desc *d, mdl_model **out, ema_error *err)
{
    ema_error local, *e = ema_error_use(err, &local);
    *out = mdl_new(d, e);
    return ema_created(*out, e);
}

ema_status mdl_set_points(mdl_model *m, int npoint, const mdl_point *pts, ema_error *err)
{
    if (npoint < 0 || (npoint > 0 && !pts))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad point list");
    int n = m->n;
    mdl_point *np = malloc((size_t)(npoint ? npoint : 1) * sizeof *np);
    double *t = calloc((size_t)(npoint ? npoint : 1) * n, sizeof *t);
    if (!np || !t) {
        free(np);
        free(t);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    for (int p = 0; p < npoint; p++) {
        const mdl_point *pt = &pts[p];
        np[p] = *pt;
        int found = mdl_point_row(m, pt, t + (size_t)p * n);
        if (found < 0 || (found == 0 && strcmp(pt->part, "leg") &&
                          strcmp(pt->part, "cephalothorax") && strcmp(pt->part, "abdomen"))) {
            free(np);
            free(t);
            return found < 0 ? ema_error_set(err, EMA_EARG, NULL, 0,
                                             "point %s: a leg point is named A1..H9", pt->name)
                             : ema_error_set(err, EMA_EARG, NULL, 0,
                                             "point %s: part '%s' is not leg, cephalothorax or "
                                             "abdomen",
                                             pt->name, pt->part);
        }
        if (!found) {
            free(np);
            free(t);
            return ema_error_set(err, EMA_EMISSING, NULL, 0,
                                 "point %s (%s): no body or leg mass of the model carries it",
                                 pt->name, pt->part);
        }
    }
    int (*ti)[MDL_ROW_NZ] = malloc((size_t)(npoint ? npoint : 1) * sizeof *ti);
    int *tn = calloc((size_t)(npoint ? npoint : 1), sizeof *tn);
    if (!ti || !tn) {
        free(np);
        free(t);
        free(ti);
        free(tn);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    /* a point sits on one body (bounce, pitch, roll), or one mass and the
     * body at that leg's joint */
    for (int p = 0; p < npoint; p++)
        for (int i = 0; i < n; i++)
            if (t[(size_t)p * n + i] != 0) {
                assert(tn[p] < MDL_ROW_NZ);
                ti[p][tn[p]++] = i;
            }
    free(m->pts);
    free(m->tmap);
    free(m->tidx);
    free(m->tnz);
    m->pts = np;
    m->tmap = t;
    m->tidx = ti;
    m->tnz = tn;
    m->npoint = npoint;
    m->state++;
    return EMA_OK;
}

ema_status mdl_copy(const mdl_model *src, mdl_model **out, ema_error *err)
{
    ema_status st = mdl_create(&src->d, out, err);
    if (st == EMA_OK && src->tmap &&
        (st = mdl_set_points(*out, src->npoint, src->pts, err)) != EMA_OK) {
        mdl_free(*out);
        *out = NULL;
    }
    return st;
}

int mdl_ndof(const mdl_model *m) { return m->n; }

const char *mdl_dof_name(const mdl_model *m, int i)
{
    return i >= 0 && i < m->n ? m->dof_name[i] : NULL;
}

int mdl_dof_find(const mdl_model *m, const char *name)
{
    for (int i = 0; i < m->n; i++)
        if (!strcmp(m->dof_name[i], name))
            return i;
    return -1;
}

int mdl_nparam(const mdl_model *m) { return m->d.nparam; }

const mdl_param *mdl_param_info(const mdl_model *m, int i)
{
    return i >= 0 && i < m->d.nparam ? &m->d.param[i] : NULL;
}

int mdl_param_find(const mdl_model *m, const char *name)
{
    for (int i = 0; i < m->d.nparam; i++)
        if (!strcmp(m->d.param[i].name, name))
            return i;
    return -1;
}

double mdl_param_get(const mdl_model *m, int i) { return m->d.param[i].value; }

ema_status mdl_param_set(mdl_model *m, int i, double v, ema_error *err)
{
    if (i < 0 || i >= m->d.nparam)
        return ema_error_set(err, EMA_EARG, NULL, 0, "no parameter %d", i);
    const mdl_param *p = &m->d.param[i];
    if (!isfinite(v) || (p->log_scale && v <= 0))
        return ema_error_set(err, EMA_ERANGE, NULL, 0, "parameter %s: bad value %g", p->name,
                             v);
    if (memcmp(&m->d.param[i].value, &v, sizeof v))
        m->state++;
    m->d.param[i].value = v;
    if (m->d.ngeom)
        mdl_geom_apply(m);
    return EMA_OK;
}

void mdl_params_get(const mdl_model *m, double *v)
{
    for (int i = 0; i < m->d.nparam; i++)
        v[i] = m->d.param[i].value;
}

ema_status mdl_params_set(mdl_model *m, const double *v, ema_error *err)
{
    for (int i = 0; i < m->d.nparam; i++) {
        const mdl_param *p = &m->d.param[i];
        if (!isfinite(v[i]) || (p->log_scale && v[i] <= 0))
            return ema_error_set(err, EMA_ERANGE, NULL, 0, "parameter %s: bad value %g",
                                 p->name, v[i]);
    }
    /* the same bits again (a Jacobian at the point just evaluated) keep
     * what was computed there */
    for (int i = 0; i < m->d.nparam; i++) {
        if (memcmp(&m->d.param[i].value, &v[i], sizeof v[i]))
            m->state++;
        m->d.param[i].value = v[i];
    }
    if (m->d.ngeom)
        mdl_geom_apply(m);
    return EMA_OK;
}

int mdl_params_copy_by_name(mdl_model *dst, const mdl_model *src)
{
    int copied = 0;
    for (int i = 0; i < dst->d.nparam; i++) {
        int j = mdl_param_find(src, dst->d.param[i].name);
        if (j >= 0) {
            dst->d.param[i].value = src->d.param[j].value;
            copied++;
        }
    }
    dst->state++;
    if (dst->d.ngeom)
        mdl_geom_apply(dst);
    return copied;
}

double mdl_total_mass(const mdl_model *m)
{
    double t = 0;
    for (int b = 0; b < m->d.nbody; b++)
        t += m->d.param[m->d.body[b].p_m].value;
    for (int i = 0; i < m->d.nmass; i++)
        t += m->d.param[m->d.mass[i].p_m].value;
    return t;
}

int mdl_is_frequency_dependent(const mdl_model *m) { return m->freqdep; }

int mdl_modes_overdamped(const mdl_model *m) { return m->noverdamped; }

int mdl_modes_merged(const mdl_model *m) { return m->nmerged; }

int mdl_nconnector(const mdl_model *m) { return m->d.nconn; }

const mdl_connector *mdl_connector_info(const mdl_model *m, int i)
{
    return i >= 0 && i < m->d.nconn ? &m->d.conn[i] : NULL;
}

int mdl_connector_find(const mdl_model *m, const char *name)
{
    for (int i = 0; i < m->d.nconn; i++)
        if (!strcmp(m->d.conn[i].name, name))
            return i;
    return -1;
}

ema_status mdl_connector_move(mdl_model *m, int i, int end, double x, double y, ema_error *err)
{
    if (i < 0 || i >= m->d.nconn || (end != 0 && end != 1) || !isfinite(x) || !isfinite(y))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad connector move");
    mdl_anchor *a = end ? &m->d.conn[i].b : &m->d.conn[i].a;
    a->x_m = x;
    a->y_m = y;
    m->state++;
    mdl_geom_apply(m);
    return EMA_OK;
}

int mdl_nground(const mdl_model *m) { return m->nground; }

int mdl_ground_find(const mdl_model *m, const char *leg)
{
    int li = mdl_leg_index(leg);
    if (li < 0)
        return -1;
    for (int g = 0; g < m->nground; g++)
        if (!strcmp(m->d.conn[m->ground_conn[g]].leg, mdl_leg_names[li]))
            return g;
    return -1;
}

int mdl_npoint(const mdl_model *m) { return m->npoint; }

const double *mdl_point_map(const mdl_model *m) { return m->tmap; }

void mdl_assemble(mdl_model *m, double w)
{
    int n = m->n;
    memset(m->mm, 0, (size_t)n * n * sizeof *m->mm);
    memset(m->kk, 0, (size_t)n * n * sizeof *m->kk);
    memset(m->cc, 0, (size_t)n * n * sizeof *m->cc);
    const mdl_param *p = m->d.param;
    for (int b = 0; b < m->d.nbody; b++) {
        const mdl_body *bd = &m->d.body[b];
        int pm[3] = {bd->p_m, bd->p_ix, bd->p_iy};
        for (int r = 0; r < 3; r++) {
            int q = m->body_dof[b][r];
            if (q >= 0)
                m->mm[q * n + q] = p[pm[r]].value;
        }
    }
    for (int i = 0; i < m->d.nmass; i++) {
        int q = m->mass_dof[i];
        m->mm[q * n + q] = p[m->d.mass[i].p_m].value;
    }
    for (int c = 0; c < m->d.nconn; c++) {
        double complex kd = mdl_conn_kdyn(m, &m->d.conn[c], w);
        double kr = creal(kd), ce = cimag(kd) / w;
        for (int a = 0; a < m->snnz[c]; a++)
            for (int b = 0; b < m->snnz[c]; b++) {
                int ij = m->sidx[c][a] * n + m->sidx[c][b];
                double v = m->sval[c][a] * m->sval[c][b];
                m->kk[ij] += kr * v;
                m->cc[ij] += ce * v;
            }
    }
}

void mdl_matrices(mdl_model *m, double w, double *mass, double *k, double *c, double *kb,
                  double *cb)
{
    int n = m->n;
    if (!(w > 0))
        w = 1.0;
    mdl_assemble(m, w);
    size_t nn = (size_t)n * n * sizeof(double);
    if (mass)
        memcpy(mass, m->mm, nn);
    if (k)
        memcpy(k, m->kk, nn);
    if (c)
        memcpy(c, m->cc, nn);
    for (int g = 0; g < m->nground; g++) {
        int ic = m->ground_conn[g];
        double complex kd = mdl_conn_kdyn(m, &m->d.conn[ic], w);
        if (kb)
            memset(kb + (size_t)g * n, 0, n * sizeof *kb);
        if (cb)
            memset(cb + (size_t)g * n, 0, n * sizeof *cb);
        for (int a = 0; a < m->snnz[ic]; a++) {
            int q = m->sidx[ic][a];
            double v = -m->gsign[ic] * m->sval[ic][a];
            if (kb)
                kb[(size_t)g * n + q] = creal(kd) * v;
            if (cb)
                cb[(size_t)g * n + q] = cimag(kd) / w * v;
        }
    }
}

/* The full spectrum at law frequency w into lam [2n], phi [2n][n].
 * Masses (kg) and inertias (kg m^2) differ by 1e4 and stiffness by 1e6
 * from damping, which costs dggev digits; so the pencil is solved for
 * mass-normalised coordinates q = S p (S = M^-1/2, diagonal M) and a
 * scaled eigenvalue mu = lambda / s (s^2 the largest K/M ratio), where
 * every block is O(1), and the eigenvectors are mapped back. */
static ema_status eig_into(mdl_model *m, double w, int *neig, double complex *lam,
                           double complex *phi, ema_error *err)
{
    int n = m->n, n2 = 2 * n;
    mdl_assemble(m, w);
    double *sc = m->scale, s2 = 0;
    for (int i = 0; i < n; i++) {
        if (!(m->mm[i * n + i] > 0))
            return ema_error_set(err, EMA_ERANGE, NULL, 0,
                                 "DOF %s has no positive mass or inertia", m->dof_name[i]);
        sc[i] = 1.0 / sqrt(m->mm[i * n + i]);
        s2 = fmax(s2, m->kk[i * n + i] * sc[i] * sc[i]);
    }
    double ls = s2 > 0 ? sqrt(s2) : 1.0; /* eigenvalue scale, rad/s */
    memset(m->pa, 0, (size_t)n2 * n2 * sizeof *m->pa);
    memset(m->pb, 0, (size_t)n2 * n2 * sizeof *m->pb);
    /* column-major; every block is symmetric, so (i, j) and (j, i) agree */
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            m->pa[j * n2 + i] = -m->kk[i * n + j] * sc[i] * sc[j] / (ls * ls);
            m->pb[j * n2 + i] = m->cc[i * n + j] * sc[i] * sc[j] / ls;
        }
        m->pa[(i + n) * n2 + (i + n)] = 1.0;
        m->pb[(i + n) * n2 + i] = 1.0;
        m->pb[i * n2 + (i + n)] = 1.0;
    }
    lapack_int info = LAPACKE_dggev_work(LAPACK_COL_MAJOR, 'N', 'V', n2, m->pa, n2, m->pb, n2,
                                         m->alphar, m->alphai, m->beta, NULL, 1, m->vr, n2,
                                         m->dwork, m->ldwork);
    if (info != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "dggev failed (info %d)", (int)info);
    int ne = 0;
    for (int j = 0; j < n2; j++) {
        int pair = m->alphai[j] > 0 && j + 1 < n2;
        /* A = [[C, I], [I, 0]] is never singular, so beta_j != 0 */
        for (int s = 0; s < 1 + pair; s++) {
            double sg = s ? -1.0 : 1.0;
            double complex l =
                ls * (m->alphar[j] + I * sg * fabs(m->alphai[j])) / m->beta[j];
            double complex *ph = phi + (size_t)ne * n;
            for (int i = 0; i < n; i++)
                ph[i] = sc[i] * (pair ? m->vr[j * n2 + i] + I * sg * m->vr[(j + 1) * n2 + i]
                                      : m->vr[j * n2 + i]);
            /* a_r = phi^T (2 lambda M + C) phi, unconjugated */
            double complex a = 0;
            for (int i = 0; i < n; i++) {
                double complex row = 0;
                for (int k = 0; k < n; k++)
                    row += (2 * l * m->mm[i * n + k] + m->cc[i * n + k]) * ph[k];
                a += ph[i] * row;
            }
            if (cabs(a) == 0)
                return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                     "defective eigenvector (a_r = 0) at %g%+gi rad/s",
                                     creal(l), cimag(l));
            double complex sa = csqrt(a);
            for (int i = 0; i < n; i++)
                ph[i] /= sa;
            if (creal(l) > 1e-9 * cabs(l))
                return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                     "unstable eigenvalue %g%+gi rad/s: the assembly is wrong "
                                     "or a parameter is negative",
                                     creal(l), cimag(l));
            lam[ne++] = l;
        }
        j += pair;
    }
    *neig = ne;
    return EMA_OK;
}

ema_status mdl_eig(mdl_model *m, double w, int *neig, double complex *lam, double complex *phi,
                   ema_error *err)
{
    if (!(w > 0))
        w = 1.0;
    int ne = 0;
    ema_status st = eig_into(m, w, &ne, m->lam2, m->phi2, err);
    if (st)
        return st;
    if (lam)
        memcpy(lam, m->lam2, (size_t)ne * sizeof *lam);
    if (phi)
        memcpy(phi, m->phi2, (size_t)ne * m->n * sizeof *phi);
    *neig = ne;
    return EMA_OK;
}

/* Law frequency for the first spectrum of a frequency-dependent model: the
 * middle of the band of interest; each mode then iterates to its own. */
static const double freqdep_start_hz = 60.0;

/* The oscillating modes at the model's state into m->mlam, mphi (*nm of
 * them, in the order of m->order), kept for mdl_modes calls at the same
 * state. */
static ema_status modes_solve(mdl_model *m, int *nmode, ema_error *err)
{
    int n = m->n, ne = 0, nm = 0;
    m->modes_kept = 0;
    m->noverdamped = m->nmerged = 0;
    ema_status st = eig_into(m, m->freqdep ? two_pi * freqdep_start_hz : 1.0, &ne, m->lam2,
                             m->phi2, err);
    if (st)
        return st;
    for (int j = 0; j < ne; j++) {
        if (!(cimag(m->lam2[j]) > 0))
            continue;
        double complex l = m->lam2[j];
        const double complex *ph = m->phi2 + (size_t)j * n;
        if (m->freqdep) {
            double complex *x = m->xmode;
            memcpy(x, ph, (size_t)n * sizeof *x);
            int over;
            if ((st = mdl_refine_mode(m, &l, x, 1, &over, err)))
                return st;
            if (over) {
                m->noverdamped++;
                continue;
            }
            ph = x;
        }
        m->mlam[nm] = l;
        m->mfrom[nm] = j;
        memcpy(m->mphi + (size_t)nm * n, ph, (size_t)n * sizeof *ph);
        nm++;
    }
    if (m->freqdep && (st = mdl_resolve_merged(m, &nm, err)))
        return st;
    /* insertion sort by |lambda| (n is small) */
    for (int i = 0; i < nm; i++)
        m->order[i] = i;
    for (int i = 1; i < nm; i++)
        for (int k = i; k > 0 && cabs(m->mlam[m->order[k]]) < cabs(m->mlam[m->order[k - 1]]);
             k--) {
            int t = m->order[k];
            m->order[k] = m->order[k - 1];
            m->order[k - 1] = t;
        }
    m->modes_kept = 1;
    m->modes_state = m->state;
    m->modes_n = nm;
    *nmode = nm;
    return EMA_OK;
}

ema_status mdl_modes(mdl_model *m, int *nmode, mdl_mode *modes, double complex *shape_dof,
                     double complex *shape_pt, ema_error *err)
{
    int n = m->n, nm = m->modes_n;
    if (shape_pt && !m->tmap)
        return ema_error_set(err, EMA_EARG, NULL, 0, "point shapes need mdl_set_points first");
    if (!m->modes_kept || m->modes_state != m->state) {
        ema_status st = modes_solve(m, &nm, err);
        if (st)
            return st;
    }
    for (int r = 0; r < nm; r++) {
        int s = m->order[r];
        double complex l = m->mlam[s];
        modes[r].lambda = l;
        modes[r].f_hz = cabs(l) / two_pi;
        modes[r].zeta = -creal(l) / cabs(l);
        const double complex *ph = m->mphi + (size_t)s * n;
        if (shape_dof)
            memcpy(shape_dof + (size_t)r * n, ph, (size_t)n * sizeof *ph);
        if (shape_pt)
            for (int p = 0; p < m->npoint; p++) {
                double complex v = 0;
                for (int i = 0; i < n; i++)
                    v += m->tmap[(size_t)p * n + i] * ph[i];
                shape_pt[(size_t)r * m->npoint + p] = v;
            }
    }
    *nmode = nm;
    return EMA_OK;
}

static int same_input(const mdl_input *a, const mdl_input *b)
{
    return a->kind == b->kind && a->ground == b->ground && a->ref_ground == b->ref_ground &&
           !memcmp(&a->r_m, &b->r_m, sizeof a->r_m) &&
           !memcmp(&a->alpha_rad, &b->alpha_rad, sizeof a->alpha_rad) &&
           !memcmp(&a->v_mps, &b->v_mps, sizeof a->v_mps) &&
           !memcmp(&a->beta_per_m, &b->beta_per_m, sizeof a->beta_per_m);
}

/* Room to keep nfreq lines; 0 when there is none (then none are kept:
 * keeping them only saves the derivatives a solve). */
static int lines_room(mdl_model *m, int nfreq)
{
    if (nfreq <= m->lines_cap)
        return 1;
    size_t n = (size_t)m->n, nf = (size_t)nfreq;
    double *f = realloc(m->lines_f, nf * sizeof *f);
    if (f)
        m->lines_f = f;
    double complex *z = realloc(m->lines_z, nf * n * n * sizeof *z);
    if (z)
        m->lines_z = z;
    int *ip = realloc(m->lines_ipiv, nf * n * sizeof *ip);
    if (ip)
        m->lines_ipiv = ip;
    double complex *v = realloc(m->lines_v, nf * LINE_KEPT(m) * sizeof *v);
    if (v)
        m->lines_v = v;
    if (!f || !z || !ip || !v)
        return 0;
    m->lines_cap = nfreq;
    return 1;
}

int mdl_lines_kept(const mdl_model *m, const mdl_input *in, int nfreq, const double *f_hz)
{
    return nfreq > 0 && m->lines_n == nfreq && m->lines_state == m->state &&
           same_input(&m->lines_in, in) &&
           !memcmp(m->lines_f, f_hz, (size_t)nfreq * sizeof *f_hz);
}

void mdl_line_load(mdl_model *m, int f, double complex *u0)
{
    size_t n = (size_t)m->n, nc = (size_t)m->d.nconn, ng = (size_t)m->nground;
    const double complex *v = m->lines_v + (size_t)f * LINE_KEPT(m);
    memcpy(m->z, m->lines_z + (size_t)f * n * n, n * n * sizeof *m->z);
    memcpy(m->ipiv, m->lines_ipiv + (size_t)f * n, n * sizeof *m->ipiv);
    memcpy(m->rhs, v, n * sizeof *m->rhs);
    memcpy(m->kdyn, v + n, nc * sizeof *m->kdyn);
    memcpy(m->u, v + n + nc, ng * sizeof *m->u);
    memcpy(u0, v + n + nc + ng, ng * sizeof *u0);
}

ema_status mdl_transmissibility(mdl_model *m, const mdl_input *in, int nfreq,
                                const double *f_hz, double complex *t_dof,
                                double complex *t_pt, ema_error *err)
{
    int n = m->n;
    ema_status st = mdl_input_check(m, in, nfreq, f_hz, t_pt != NULL, err);
    if (st)
        return st;
    m->lines_n = 0;
    int keep = lines_room(m, nfreq);
    size_t nc = (size_t)m->d.nconn, ng = (size_t)m->nground;
    for (int f = 0; f < nfreq; f++) {
        double w = two_pi * f_hz[f];
        double complex *kv = keep ? m->lines_v + (size_t)f * LINE_KEPT(m) : NULL;
        mdl_line_system(m, in, w, kv ? kv + n + nc + ng : NULL);
        lapack_int info = LAPACKE_zsysv_work(LAPACK_COL_MAJOR, 'L', n, 1, m->z, n, m->ipiv,
                                             m->rhs, n, m->zwork, m->lzwork);
        if (info != 0)
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                 "dynamic stiffness singular at %g Hz (zsysv info %d)",
                                 f_hz[f], (int)info);
        if (kv) {
            memcpy(m->lines_z + (size_t)f * n * n, m->z, (size_t)n * n * sizeof *m->z);
            memcpy(m->lines_ipiv + (size_t)f * n, m->ipiv, (size_t)n * sizeof *m->ipiv);
            memcpy(kv, m->rhs, (size_t)n * sizeof *kv);
            memcpy(kv + n, m->kdyn, nc * sizeof *kv);
            memcpy(kv + n + nc, m->u, ng * sizeof *kv);
        }
        if (t_dof)
            for (int i = 0; i < n; i++)
                t_dof[(size_t)i * nfreq + f] = m->rhs[i];
        if (t_pt)
            for (int p = 0; p < m->npoint; p++) {
                const double *row = m->tmap + (size_t)p * n;
                double complex v = 0;
                for (int a = 0; a < m->tnz[p]; a++)
                    v += row[m->tidx[p][a]] * m->rhs[m->tidx[p][a]];
                t_pt[(size_t)p * nfreq + f] = v;
            }
    }
    if (keep) {
        m->lines_n = nfreq;
        m->lines_state = m->state;
        m->lines_in = *in;
        memcpy(m->lines_f, f_hz, (size_t)nfreq * sizeof *f_hz);
    }
    return EMA_OK;
}
