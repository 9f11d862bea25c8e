/* model_deriv.c - the connector laws, one line of the forced response, and
 * the exact derivatives of transmissibilities and complex modes with
 * respect to the parameters.
 *
 * Design.  A parameter enters the model in few places: a body or mass
 * parameter adds -w^2 to one diagonal entry of Z(w) (lambda^2 in the
 * quadratic eigenproblem), a connector parameter scales one rank-one term
 * k_dyn(w) d d^T (and the forcing -s k_dyn d u of a ground contact), and the
 * base gradient scales the plate motion under each contact.  So:
 *   - transmissibility: Z q = b gives  Z dq/dp = db/dp - (dZ/dp) q, where
 *     the right-hand side of a connector parameter is -dk_dyn/dp d (d^T q +
 *     s u), i.e. the derivative of the law times the connector's relative
 *     motion.  The line's factorisation serves the response and every
 *     derivative: one extra pair of triangular solves per parameter.
 *   - modes: T(lambda, w) phi = 0 with T = lambda^2 M + sum_c e_c d d^T,
 *     e_c = Re k_dyn(w) + lambda Im k_dyn(w) / w, and phi A-normalised
 *     (phi^T dT/dlambda phi = 1).  Differentiating phi^T T phi = 0 (T is
 *     complex symmetric, so the shape's own change drops out) gives
 *         dlambda + g Im(dlambda) = -phi^T (dT/dp) phi,   g = phi^T dT/dw phi,
 *     where the Im term appears for frequency-dependent laws, whose w is
 *     the mode's own Im lambda (g = 0 for viscous laws).  Solved as two
 *     real equations.  The shape derivative is Nelson's: T v = -(dT/dlambda
 *     dlambda + dT/dw dw + dT/dp) phi with the component of phi's largest
 *     entry held at zero (T minus that row and column is regular for a
 *     simple eigenvalue).  The true derivative differs from v by a multiple
 *     of phi only (the normalisation's change), which no scale-invariant
 *     use of a shape (MAC, MAC residual) sees, so it is not computed.
 *   - nuisance geometry (geometry.c) enters elsewhere: it moves connectors'
 *     lever arms, so d itself depends on p, and the point map's rows.
 *     Every lever arm is affine in the geometry parameters (an arm is an
 *     anchor's position minus its body's centre, each moved linearly), so
 *     d' = dd/dp is a constant vector on d's own entries:
 *         bounce 0, pitch s (y_anchor' - y_centre'), roll s (x_anchor' - x_centre')
 *     (s = +1 at end a, -1 at end b).  Then dZ/dp = k_dyn (d' d^T + d d'^T)
 *     and db/dp = -s k_dyn d' u, so the right-hand side is
 *         -k_dyn (d' (d^T q + s u) + d (d'^T q))
 *     and for a mode dT/dp = e_c (d' d^T + d d'^T): phi^T dT/dp phi =
 *     2 e_c (d^T phi)(d'^T phi), dT/dp phi = e_c (d' (d^T phi) + d (d'^T phi)).
 *     An output is row . q, so its derivative is row' . q + row . dq/dp
 *     (row' . phi + row . v for a shape).  A body point's row has pitch arm
 *     y - y_centre, so row' = -y_centre' at pitch.  A pivoting leg's point
 *     at fraction rho = (P - J).D / D.D along D = C - J (joint J, claw C)
 *     has w = c (1 - rho), row = e_g (1 - w) + w (body row at J), so with
 *         rho' = ((P - J).D' - J'.D - 2 rho D.D') / D.D,   w' = c'(1 - rho) - c rho'
 *     row' = -w' e_g + w' (body row at J) + w (0, J_y' - y_centre', J_x').
 *     rho is clipped to [0, 1]; beyond either end it is constant, rho' = 0,
 *     and at the ends themselves (a joint at its point 5 when s_joint = 0)
 *     the derivative taken is the inner side's, where rho is not clipped.
 * Complex-step checking does not apply here: the outputs are complex already.
 * The tests compare against central differences instead.
 */
#include <assert.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model_impl.h"

static const double two_pi = 6.283185307179586;


ema_status mdl_input_check(const mdl_model *m, const mdl_input *in, int nfreq,
                           const double *f_hz, int need_pts, ema_error *err)
{
    if (nfreq < 0 || (nfreq > 0 && !f_hz))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad frequency list");
    if (need_pts && !m->tmap)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "point transmissibilities need mdl_set_points first");
    if (in->kind == MDL_IN_SINGLE && (in->ground < 0 || in->ground >= m->nground))
        return ema_error_set(err, EMA_EARG, NULL, 0, "single input: no ground contact %d",
                             in->ground);
    if (in->kind == MDL_IN_POINT_SOURCE && !(in->v_mps > 0 && in->beta_per_m >= 0 &&
                                             isfinite(in->r_m) && isfinite(in->alpha_rad)))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "point source needs V > 0, beta >= 0, finite R and alpha");
    int pref = in->kind == MDL_IN_POINT_SOURCE ? in->ref_ground : -1;
    if (pref < -1 || pref >= m->nground)
        return ema_error_set(err, EMA_EARG, NULL, 0, "point source: no reference contact %d",
                             pref);
    for (int f = 0; f < nfreq; f++)
        if (!(f_hz[f] > 0))
            return ema_error_set(err, EMA_EARG, NULL, 0, "frequency %g Hz is not positive",
                                 f_hz[f]);
    return EMA_OK;
}

void mdl_input_default(mdl_input *in)
{
    memset(in, 0, sizeof *in);
    in->kind = MDL_IN_UNIFORM;
    in->ground = -1;
    in->ref_ground = -1;
}

void mdl_input_point_source_default(mdl_input *in)
{
    mdl_input_default(in);
    in->kind = MDL_IN_POINT_SOURCE;
    in->r_m = 0.20;
    in->alpha_rad = 10.0 * two_pi / 360.0;
    in->v_mps = 80.0;
    in->beta_per_m = 6.977;
}

static const mdl_anchor *ground_anchor(const mdl_connector *c)
{
    return c->a.kind == MDL_AT_GROUND ? &c->a : &c->b;
}

enum { NFIELD = 5 };

/* The plate field's parameters (g_x, g_y, g_xx, g_xy, g_yy; -1 absent) and
 * their monomials at (x, y). */
static void field_terms(const mdl_model *m, double x, double y, int p[NFIELD],
                        double mono[NFIELD])
{
    p[0] = m->d.p_gx, p[1] = m->d.p_gy;
    p[2] = m->d.p_gxx, p[3] = m->d.p_gxy, p[4] = m->d.p_gyy;
    mono[0] = x, mono[1] = y, mono[2] = x * x, mono[3] = x * y, mono[4] = y * y;
}

void mdl_line_system(mdl_model *m, const mdl_input *in, double w, double complex *u0)
{
    int n = m->n;
    int pref = in->kind == MDL_IN_POINT_SOURCE ? in->ref_ground : -1;
    double sx = in->r_m * sin(in->alpha_rad), sy = -in->r_m * cos(in->alpha_rad);
    double complex uref = 1.0;
    if (pref >= 0) {
        /* refer to the wave (not the spider-modified plate) under that claw */
        const mdl_anchor *ga = ground_anchor(&m->d.conn[m->ground_conn[pref]]);
        double r = hypot(ga->x_m - sx, ga->y_m - sy);
        uref = exp(-in->beta_per_m * r) * cexp(-I * w * r / in->v_mps);
    }
    for (int g = 0; g < m->nground; g++) {
        const mdl_anchor *ga = ground_anchor(&m->d.conn[m->ground_conn[g]]);
        double complex u = 1.0;
        if (in->kind == MDL_IN_SINGLE)
            u = g == in->ground;
        else if (in->kind == MDL_IN_POINT_SOURCE) {
            double r = hypot(ga->x_m - sx, ga->y_m - sy);
            u = exp(-in->beta_per_m * r) * cexp(-I * w * r / in->v_mps);
        }
        if (pref >= 0)
            u /= uref;
        if (u0)
            u0[g] = u;
        int pf[NFIELD];
        double mono[NFIELD], field = 1.0;
        field_terms(m, ga->x_m, ga->y_m, pf, mono);
        for (int k = 0; k < NFIELD; k++)
            if (pf[k] >= 0)
                field += m->d.param[pf[k]].value * mono[k];
        m->u[g] = u * field;
    }
    memset(m->z, 0, (size_t)n * n * sizeof *m->z);
    memset(m->rhs, 0, (size_t)n * sizeof *m->rhs);
    for (int i = 0; i < m->d.nbody; i++) {
        const mdl_body *bd = &m->d.body[i];
        int pm[3] = {bd->p_m, bd->p_ix, bd->p_iy};
        for (int r = 0; r < 3; r++) {
            int q = m->body_dof[i][r];
            if (q >= 0)
                m->z[q * n + q] -= w * w * m->d.param[pm[r]].value;
        }
    }
    for (int i = 0; i < m->d.nmass; i++) {
        int q = m->mass_dof[i];
        m->z[q * n + q] -= w * w * m->d.param[m->d.mass[i].p_m].value;
    }
    for (int c = 0; c < m->d.nconn; c++) {
        double complex kd = mdl_conn_kdyn(m, &m->d.conn[c], w);
        m->kdyn[c] = kd;
        int nz = m->snnz[c];
        for (int a = 0; a < nz; a++)
            for (int b = 0; b < nz; b++)
                m->z[m->sidx[c][a] * n + m->sidx[c][b]] += kd * m->sval[c][a] * m->sval[c][b];
        int g = m->conn_ground[c];
        if (g >= 0)
            for (int a = 0; a < nz; a++)
                m->rhs[m->sidx[c][a]] -= m->gsign[c] * kd * m->sval[c][a] * m->u[g];
    }
}

/* ------------------------------------------------------------------ */
/* Workspace                                                           */

void mdl_dwork_free(struct mdl_dwork *dw)
{
    if (!dw)
        return;
    free(dw->jof), free(dw->b), free(dw->u0), free(dw->sdof), free(dw->s), free(dw->tp);
    free(dw->tw), free(dw->t), free(dw->work), free(dw->ipiv), free(dw->keep);
    free(dw->gpar), free(dw->gcol), free(dw->dsv), free(dw->dcon), free(dw->drn);
    free(dw->dri), free(dw->drv), free(dw->drow), free(dw->dconn), free(dw->gp_at);
    free(dw->lt), free(dw->ldt);
    free(dw);
}

/* The workspace (made once per model, sized for every parameter) with jof
 * set for which[nwhich]. */
static ema_status dwork_get(mdl_model *m, int nwhich, const int *which, ema_error *err)
{
    int n = m->n, np = m->d.nparam;
    if (nwhich < 0 || (nwhich > 0 && !which))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad parameter list");
    if (!m->dw) {
        struct mdl_dwork *dw = calloc(1, sizeof *dw);
        if (!dw)
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        size_t nn = (size_t)n * n, np1 = (size_t)np + 1;
        dw->jof = malloc(np1 * sizeof *dw->jof);
        dw->b = malloc(np1 * n * sizeof *dw->b);
        dw->u0 = malloc(((size_t)m->nground + 1) * sizeof *dw->u0);
        dw->sdof = malloc(nn * sizeof *dw->sdof);
        dw->s = malloc(((size_t)m->d.nconn + 1) * sizeof *dw->s);
        dw->tp = malloc((size_t)n * sizeof *dw->tp);
        dw->tw = malloc((size_t)n * sizeof *dw->tw);
        dw->t = malloc(nn * sizeof *dw->t);
        dw->ipiv = malloc((size_t)n * sizeof *dw->ipiv);
        dw->keep = malloc((size_t)n * sizeof *dw->keep);
        for (int i = 0; i < np; i++)
            dw->ngp += mdl_param_is_geometry(m, i);
        size_t ng1 = (size_t)dw->ngp + 1, nc1 = (size_t)m->d.nconn + 1;
        dw->gpar = malloc(ng1 * sizeof *dw->gpar);
        dw->gcol = malloc(ng1 * sizeof *dw->gcol);
        dw->dsv = malloc(ng1 * nc1 * sizeof *dw->dsv);
        dw->dcon = malloc(ng1 * nc1 * sizeof *dw->dcon);
        dw->drow = malloc((size_t)n * sizeof *dw->drow);
        dw->dconn = calloc((size_t)n, sizeof *dw->dconn);
        dw->gp_at = calloc(ng1, sizeof *dw->gp_at);
        if (dw->gpar)
            for (int i = 0, g = 0; i < np; i++)
                if (mdl_param_is_geometry(m, i))
                    dw->gpar[g++] = i;
        double complex q;
        lapack_int info = LAPACKE_zsytrf_work(LAPACK_COL_MAJOR, 'L', n, dw->t, n, dw->ipiv, &q, -1);
        dw->lwork = info == 0 ? (int)creal(q) + n + 1 : 16 * n;
        dw->work = malloc((size_t)dw->lwork * sizeof *dw->work);
        m->dw = dw;
        if (!dw->jof || !dw->b || !dw->u0 || !dw->sdof || !dw->s || !dw->tp || !dw->tw ||
            !dw->t || !dw->ipiv || !dw->keep || !dw->work || !dw->gpar || !dw->gcol ||
            !dw->dsv || !dw->dcon || !dw->drow || !dw->dconn || !dw->gp_at) {
            mdl_dwork_free(dw);
            m->dw = NULL;
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        }
    }
    for (int i = 0; i < np; i++)
        m->dw->jof[i] = -1;
    for (int j = 0; j < nwhich; j++) {
        if (which[j] < 0 || which[j] >= np)
            return ema_error_set(err, EMA_EARG, NULL, 0, "no parameter %d", which[j]);
        m->dw->jof[which[j]] = j;
    }
    struct mdl_dwork *dw = m->dw;
    for (int g = 0; g < dw->ngp; g++)
        dw->gcol[g] = dw->jof[dw->gpar[g]];
    /* the point map's derivative rows, for as many points as are set
     * (mdl_set_points may grow them; not in an evaluation) */
    if (dw->ngp > 0 && m->npoint > dw->cap_pt) {
        size_t cnt = (size_t)dw->ngp * m->npoint;
        int *drn = malloc(cnt * sizeof *drn);
        int(*dri)[MDL_ROW_NZ] = malloc(cnt * sizeof *dri);
        double(*drv)[MDL_ROW_NZ] = malloc(cnt * sizeof *drv);
        if (!drn || !dri || !drv) {
            free(drn), free(dri), free(drv);
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        }
        free(dw->drn), free(dw->dri), free(dw->drv);
        dw->drn = drn, dw->dri = dri, dw->drv = drv;
        dw->cap_pt = m->npoint;
        memset(dw->gp_at, 0, (size_t)dw->ngp * sizeof *dw->gp_at);
    }
    if (m->npoint > dw->cap_line) {
        double complex *lt = malloc((size_t)m->npoint * sizeof *lt);
        double complex *ldt = malloc((size_t)m->npoint * ((size_t)np + 1) * sizeof *ldt);
        if (!lt || !ldt) {
            free(lt), free(ldt);
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        }
        free(dw->lt), free(dw->ldt);
        dw->lt = lt, dw->ldt = ldt;
        dw->cap_line = m->npoint;
    }
    return EMA_OK;
}

/* out[j] = row . x_j for the nj columns x_j = x + j ld (a point's row of
 * the point map, nonzero at ti[tn], times each derivative solve), each sum
 * from 0 in the order of ti as in the plain loop.  Written out for each
 * count of nonzeros, so that a column's terms are summed in registers and
 * the columns' sums proceed side by side. */
static void row_times(const double *row, const int *ti, int tn, const double complex *x,
                      size_t ld, int nj, double complex *out)
{
    if (tn < 1) {
        for (int j = 0; j < nj; j++)
            out[j] = 0;
        return;
    }
    /* the terms past tn repeat the first and are not used */
    const double complex *x0 = x + ti[0], *x1 = x + ti[tn > 1], *x2 = x + ti[tn > 2 ? 2 : 0],
                         *x3 = x + ti[tn > 3 ? 3 : 0];
    double r0 = row[ti[0]], r1 = row[ti[tn > 1]], r2 = row[ti[tn > 2 ? 2 : 0]],
           r3 = row[ti[tn > 3 ? 3 : 0]];
    switch (tn) {
    case 1:
        for (size_t j = 0; j < (size_t)nj; j++) {
            double complex s = 0;
            s += r0 * x0[j * ld];
            out[j] = s;
        }
        break;
    case 2:
        for (size_t j = 0; j < (size_t)nj; j++) {
            double complex s = 0;
            s += r0 * x0[j * ld];
            s += r1 * x1[j * ld];
            out[j] = s;
        }
        break;
    case 3:
        for (size_t j = 0; j < (size_t)nj; j++) {
            double complex s = 0;
            s += r0 * x0[j * ld];
            s += r1 * x1[j * ld];
            s += r2 * x2[j * ld];
            out[j] = s;
        }
        break;
    default:
        assert(tn == 4 && MDL_ROW_NZ == 4);
        for (size_t j = 0; j < (size_t)nj; j++) {
            double complex s = 0;
            s += r0 * x0[j * ld];
            s += r1 * x1[j * ld];
            s += r2 * x2[j * ld];
            s += r3 * x3[j * ld];
            out[j] = s;
        }
        break;
    }
}

/* Column j of the mass-parameter term: for each body or mass DOF q whose
 * parameter is in `which`, add coef * v[q] at q of column jof. */
static void add_mass_terms(const mdl_model *m, double complex coef, const double complex *v,
                           double complex *b)
{
    const int *jof = m->dw->jof;
    int n = m->n;
    for (int i = 0; i < m->d.nbody; i++) {
        const mdl_body *bd = &m->d.body[i];
        int pm[3] = {bd->p_m, bd->p_ix, bd->p_iy};
        for (int r = 0; r < 3; r++) {
            int q = m->body_dof[i][r];
            if (q >= 0 && jof[pm[r]] >= 0)
                b[(size_t)jof[pm[r]] * n + q] += coef * v[q];
        }
    }
    for (int i = 0; i < m->d.nmass; i++) {
        int q = m->mass_dof[i], j = jof[m->d.mass[i].p_m];
        if (j >= 0)
            b[(size_t)j * n + q] += coef * v[q];
    }
}

/* ------------------------------------------------------------------ */
/* Transmissibilities                                                  */

ema_status mdl_transmissibility_lines(mdl_model *m, const mdl_input *in, int nfreq,
                                      const double *f_hz, int nwhich, const int *which,
                                      mdl_line_fn fn, void *user, ema_error *err)
{
    int n = m->n, np = m->npoint;
    ema_status st = mdl_input_check(m, in, nfreq, f_hz, 1, err);
    if (st || (st = dwork_get(m, nwhich, which, err)))
        return st;
    struct mdl_dwork *dw = m->dw;
    const int *jof = dw->jof;
    int any_field = 0;
    {
        int pf[NFIELD];
        double mono[NFIELD];
        field_terms(m, 0, 0, pf, mono);
        for (int k = 0; k < NFIELD; k++)
            any_field |= pf[k] >= 0 && jof[pf[k]] >= 0;
    }
    mdl_geom_partials(m);
    /* the lines mdl_transmissibility just solved at this point, or anew */
    int kept = mdl_lines_kept(m, in, nfreq, f_hz);
    for (int f = 0; f < nfreq; f++) {
        double w = two_pi * f_hz[f];
        lapack_int info = 0;
        if (kept) {
            mdl_line_load(m, f, dw->u0);
        } else {
            mdl_line_system(m, in, w, dw->u0);
            info = LAPACKE_zsysv_work(LAPACK_COL_MAJOR, 'L', n, 1, m->z, n, m->ipiv, m->rhs, n,
                                      m->zwork, m->lzwork);
        }
        if (info != 0)
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                 "dynamic stiffness singular at %g Hz (zsysv info %d)",
                                 f_hz[f], (int)info);
        const double complex *q = m->rhs;
        double complex *b = dw->b;
        memset(b, 0, (size_t)nwhich * n * sizeof *b);
        /* -dZ/dp q for masses: +w^2 q at the parameter's DOF */
        add_mass_terms(m, w * w, q, b);
        for (int c = 0; c < m->d.nconn; c++) {
            const mdl_connector *cn = &m->d.conn[c];
            int nz = m->snnz[c], g = m->conn_ground[c];
            double complex rel = g >= 0 ? m->gsign[c] * m->u[g] : 0;
            for (int a = 0; a < nz; a++)
                rel += m->sval[c][a] * q[m->sidx[c][a]];
            int pidx[MDL_LAW_NROLE];
            double complex dk[MDL_LAW_NROLE], dkw;
            mdl_law_partials(m, cn, w, pidx, dk, &dkw);
            for (int r = 0; r < MDL_LAW_NROLE; r++) {
                int j = pidx[r] >= 0 ? jof[pidx[r]] : -1;
                if (j < 0)
                    continue;
                for (int a = 0; a < nz; a++)
                    b[(size_t)j * n + m->sidx[c][a]] -= dk[r] * m->sval[c][a] * rel;
            }
            /* geometry: -k_dyn (d' rel + d (d'^T q)) */
            for (int gi = 0; gi < dw->ngp; gi++) {
                size_t gc = (size_t)gi * m->d.nconn + c;
                int j = dw->gcol[gi];
                if (j < 0 || !dw->dcon[gc])
                    continue;
                const double *dv = dw->dsv[gc];
                double complex dq = 0;
                for (int a = 0; a < nz; a++)
                    dq += dv[a] * q[m->sidx[c][a]];
                for (int a = 0; a < nz; a++)
                    b[(size_t)j * n + m->sidx[c][a]] -=
                        m->kdyn[c] * (dv[a] * rel + m->sval[c][a] * dq);
            }
            if (g >= 0 && any_field) {
                /* db/dg: the forcing of this contact scales with the field's
                 * monomial at its claw */
                const mdl_anchor *ga = ground_anchor(cn);
                double complex fu = -m->gsign[c] * m->kdyn[c] * dw->u0[g];
                int pf[NFIELD];
                double mono[NFIELD];
                field_terms(m, ga->x_m, ga->y_m, pf, mono);
                for (int k = 0; k < NFIELD; k++) {
                    int j = pf[k] >= 0 ? jof[pf[k]] : -1;
                    if (j < 0)
                        continue;
                    for (int a = 0; a < nz; a++)
                        b[(size_t)j * n + m->sidx[c][a]] += fu * mono[k] * m->sval[c][a];
                }
            }
        }
        if (nwhich > 0) {
            info = LAPACKE_zsytrs2_work(LAPACK_COL_MAJOR, 'L', n, nwhich, m->z, n, m->ipiv, b,
                                        n, m->zwork);
            if (info != 0)
                return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "zsytrs2 failed (info %d)",
                                     (int)info);
        }
        for (int p = 0; p < np; p++) {
            const double *row = m->tmap + (size_t)p * n;
            const int *ti = m->tidx[p];
            int tn = m->tnz[p];
            double complex v = 0;
            for (int a = 0; a < tn; a++)
                v += row[ti[a]] * q[ti[a]];
            dw->lt[p] = v;
            double complex *dtp = dw->ldt + (size_t)p * nwhich;
            row_times(row, ti, tn, b, (size_t)n, nwhich, dtp);
            for (int g = 0; g < dw->ngp; g++)
                if (dw->gcol[g] >= 0)
                    dtp[dw->gcol[g]] += mdl_row_rate_dot(dw, g, p, q);
        }
        fn(f, dw->lt, dw->ldt, user);
    }
    return EMA_OK;
}

typedef struct {
    int np, nfreq, nwhich;
    double complex *t_pt, *dt_pt;
} line_store;

static void store_line(int f, const double complex *t, const double complex *dt, void *user)
{
    const line_store *ls = user;
    for (int p = 0; p < ls->np; p++) {
        if (ls->t_pt)
            ls->t_pt[(size_t)p * ls->nfreq + f] = t[p];
        if (ls->dt_pt)
            memcpy(ls->dt_pt + ((size_t)p * ls->nfreq + f) * ls->nwhich,
                   dt + (size_t)p * ls->nwhich, (size_t)ls->nwhich * sizeof *dt);
    }
}

ema_status mdl_transmissibility_deriv(mdl_model *m, const mdl_input *in, int nfreq,
                                      const double *f_hz, int nwhich, const int *which,
                                      double complex *t_pt, double complex *dt_pt,
                                      ema_error *err)
{
    line_store ls = {m->npoint, nfreq, nwhich, t_pt, dt_pt};
    return mdl_transmissibility_lines(m, in, nfreq, f_hz, nwhich, which, store_line, &ls, err);
}

/* ------------------------------------------------------------------ */
/* Modes                                                               */

/* Derivatives of one mode (lambda l, DOF shape phi, A-normalised at the
 * law frequency of its laws) into dl[j * ldl] and, when dphi is not NULL,
 * the DOF-shape derivatives into the columns of dw->b. */
static ema_status mode_deriv(mdl_model *m, int nwhich, double complex l,
                             const double complex *phi, double complex *dl, size_t ldl,
                             int want_shape, ema_error *err)
{
    int n = m->n;
    struct mdl_dwork *dw = m->dw;
    const int *jof = dw->jof;
    double w = m->freqdep ? cimag(l) : 1.0;
    double complex *b = dw->b, *tp = dw->tp, *tw = dw->tw;
    /* F_j = phi^T dT/dp_j phi into dl; b_j = dT/dp_j phi */
    memset(b, 0, (size_t)nwhich * n * sizeof *b);
    add_mass_terms(m, l * l, phi, b);
    for (int j = 0; j < nwhich; j++)
        dl[j * ldl] = 0;
    /* the mass terms' scalar: phi^T b_j before the connector terms join */
    for (int j = 0; j < nwhich; j++) {
        double complex s = 0;
        for (int i = 0; i < n; i++)
            s += phi[i] * b[(size_t)j * n + i];
        dl[j * ldl] = s;
    }
    double complex g = 0;
    for (int i = 0; i < n; i++)
        tp[i] = 2 * l * m->mm[i * n + i] * phi[i], tw[i] = 0;
    for (int c = 0; c < m->d.nconn; c++) {
        const mdl_connector *cn = &m->d.conn[c];
        int nz = m->snnz[c];
        double complex s = 0;
        for (int a = 0; a < nz; a++)
            s += m->sval[c][a] * phi[m->sidx[c][a]];
        int pidx[MDL_LAW_NROLE];
        double complex dk[MDL_LAW_NROLE], dkw, kd = mdl_conn_kdyn(m, cn, w);
        mdl_law_partials(m, cn, w, pidx, dk, &dkw);
        /* e = Re kd + l Im kd / w: its partials */
        double complex ew = m->freqdep ? creal(dkw) + l * (cimag(dkw) / w - cimag(kd) / (w * w))
                                       : 0;
        g += ew * s * s;
        for (int a = 0; a < nz; a++) {
            tp[m->sidx[c][a]] += cimag(kd) / w * m->sval[c][a] * s;
            tw[m->sidx[c][a]] += ew * m->sval[c][a] * s;
        }
        for (int r = 0; r < MDL_LAW_NROLE; r++) {
            int j = pidx[r] >= 0 ? jof[pidx[r]] : -1;
            if (j < 0)
                continue;
            double complex ep = creal(dk[r]) + l * cimag(dk[r]) / w;
            dl[j * ldl] += ep * s * s;
            for (int a = 0; a < nz; a++)
                b[(size_t)j * n + m->sidx[c][a]] += ep * m->sval[c][a] * s;
        }
        /* geometry: e (d' d^T + d d'^T) */
        double complex e = creal(kd) + l * cimag(kd) / w;
        for (int gi = 0; gi < dw->ngp; gi++) {
            size_t gc = (size_t)gi * m->d.nconn + c;
            int j = dw->gcol[gi];
            if (j < 0 || !dw->dcon[gc])
                continue;
            const double *dv = dw->dsv[gc];
            double complex ds = 0;
            for (int a = 0; a < nz; a++)
                ds += dv[a] * phi[m->sidx[c][a]];
            dl[j * ldl] += 2 * e * s * ds;
            for (int a = 0; a < nz; a++)
                b[(size_t)j * n + m->sidx[c][a]] += e * (dv[a] * s + m->sval[c][a] * ds);
        }
    }
    /* dl + g Im dl = -F as two real equations */
    for (int j = 0; j < nwhich; j++) {
        double complex F = dl[j * ldl];
        double y = -cimag(F) / (1 + cimag(g));
        double x = -creal(F) - creal(g) * y;
        dl[j * ldl] = x + I * y;
    }
    if (!want_shape)
        return EMA_OK;
    /* Nelson: T v = -(tp dl + tw Im dl + b_j), v_k = 0 at phi's largest entry */
    int k = 0;
    for (int i = 1; i < n; i++)
        if (cabs(phi[i]) > cabs(phi[k]))
            k = i;
    int nk = n - 1;
    for (int i = 0, r = 0; i < n; i++)
        if (i != k)
            dw->keep[r++] = i;
    /* T(l) = l^2 M + l C(w) + K(w) from the assembled matrices */
    for (int a = 0; a < nk; a++)
        for (int c2 = 0; c2 < nk; c2++) {
            int i = dw->keep[a], i2 = dw->keep[c2];
            dw->t[(size_t)c2 * nk + a] = l * l * m->mm[i * n + i2] + l * m->cc[i * n + i2] +
                                         m->kk[i * n + i2];
        }
    for (int j = 0; j < nwhich; j++) {
        double complex *bj = b + (size_t)j * n;
        double complex dlj = dl[j * ldl];
        for (int i = 0; i < n; i++)
            bj[i] = -(tp[i] * dlj + tw[i] * cimag(dlj) + bj[i]);
        /* compact out entry k (rows keep[] in order, k is dropped) */
        for (int a = 0; a < nk; a++)
            bj[a] = bj[dw->keep[a]];
    }
    if (nk > 0 && nwhich > 0) {
        lapack_int info = LAPACKE_zsytrf_work(LAPACK_COL_MAJOR, 'L', nk, dw->t, nk, dw->ipiv,
                                              dw->work, dw->lwork);
        /* column-major b with leading dimension n: the compacted nk rows */
        if (info == 0)
            info = LAPACKE_zsytrs_work(LAPACK_COL_MAJOR, 'L', nk, nwhich, dw->t, nk, dw->ipiv, b,
                                       n);
        if (info != 0)
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                 "mode near %.2f Hz is not simple: no shape derivative "
                                 "(info %d)",
                                 cabs(l) / two_pi, (int)info);
    }
    /* expand back: entry k is 0 */
    for (int j = 0; j < nwhich; j++) {
        double complex *bj = b + (size_t)j * n;
        for (int a = nk - 1; a >= 0; a--)
            bj[dw->keep[a]] = bj[a];
        bj[k] = 0;
    }
    return EMA_OK;
}

ema_status mdl_modes_deriv(mdl_model *m, int nwhich, const int *which, int *nmode,
                           mdl_mode *modes, double complex *shape_pt, double complex *dlam,
                           double complex *dshape_pt, ema_error *err)
{
    int n = m->n, np = m->npoint;
    if (dshape_pt && !m->tmap)
        return ema_error_set(err, EMA_EARG, NULL, 0, "point shapes need mdl_set_points first");
    ema_status st = dwork_get(m, nwhich, which, err);
    if (st || (st = mdl_modes(m, nmode, modes, m->dw->sdof, shape_pt, err)))
        return st;
    struct mdl_dwork *dw = m->dw;
    mdl_geom_partials(m);
    double wa = 0;
    for (int r = 0; r < *nmode; r++) {
        double complex l = modes[r].lambda;
        /* the laws at the mode's own frequency (viscous: any, so once) */
        double w = m->freqdep ? cimag(l) : 1.0;
        if (r == 0 || w != wa)
            mdl_assemble(m, w);
        wa = w;
        if ((st = mode_deriv(m, nwhich, l, dw->sdof + (size_t)r * n, dlam + r, (size_t)n,
                             dshape_pt != NULL, err)))
            return st;
        for (int j = 0; dshape_pt && j < nwhich; j++) {
            const double complex *bj = dw->b + (size_t)j * n;
            for (int p = 0; p < np; p++) {
                const double *row = m->tmap + (size_t)p * n;
                double complex v = 0;
                for (int a = 0; a < m->tnz[p]; a++)
                    v += row[m->tidx[p][a]] * bj[m->tidx[p][a]];
                dshape_pt[((size_t)j * n + r) * np + p] = v;
            }
        }
        /* row' phi: the geometry's own change of the point map */
        for (int g = 0; dshape_pt && g < dw->ngp; g++)
            if (dw->gcol[g] >= 0)
                for (int p = 0; p < np; p++)
                    dshape_pt[((size_t)dw->gcol[g] * n + r) * np + p] +=
                        mdl_row_rate_dot(dw, g, p, dw->sdof + (size_t)r * n);
    }
    return EMA_OK;
}

double mdl_total_mass_deriv(const mdl_model *m, int i)
{
    double d = 0;
    for (int b = 0; b < m->d.nbody; b++)
        d += m->d.body[b].p_m == i;
    for (int k = 0; k < m->d.nmass; k++)
        d += m->d.mass[k].p_m == i;
    return d;
}
