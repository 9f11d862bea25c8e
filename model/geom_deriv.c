/* geom_deriv.c - the nuisance geometry's partial derivatives: d' (how a
 * connector's lever arms move with a geometry parameter) and row' (how a
 * measured point's row of the point map does), for the exact derivatives
 * of model_deriv.c, whose header comment gives the formulas.
 */
#include <assert.h>
#include <string.h>

#include "model_impl.h"

/* y (kind MDL_GEOM_CENTRE_Y) or x (MDL_GEOM_CENTRE_X) of body b's centre
 * per unit of parameter p. */
static double centre_rate(const mdl_model *m, mdl_geom_kind kind, int b, int p)
{
    double r = 0;
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        r += g->kind == kind && g->param == p && g->target == b;
    }
    return r;
}

/* The pivot of connector ic (its body end before a lever moves it) per
 * unit of parameter p into v[2] (end a and ground ends never move). */
static void anchor_rate(const mdl_model *m, int ic, int p, double v[2])
{
    v[0] = v[1] = 0;
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind == MDL_GEOM_ANCHOR && g->param == p && g->target == ic)
            v[0] += g->dx, v[1] += g->dy;
    }
}

/* The effective body end of connector ic per unit of p into v[2]: the
 * pivot P moved by a lever l towards the claw C, A = P + l (C - P). */
static void lever_end_rate(const mdl_model *m, int ic, int p, double v[2])
{
    anchor_rate(m, ic, p, v);
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind != MDL_GEOM_LEVER || g->target != ic)
            continue;
        double l = m->d.param[g->param].value, dl = g->param == p;
        const double *P = m->pivot_xy[ic], *C = m->anchor_xy[g->ground][1];
        v[0] = (1 - l) * v[0] + dl * (C[0] - P[0]);
        v[1] = (1 - l) * v[1] + dl * (C[1] - P[1]);
    }
}

/* Add w times the rate of body b's vertical motion at a point moving at
 * dxy per unit of p, plus dw times its motion at xy, into the dense row. */
static void add_body_rate(const mdl_model *m, int b, int p, const double *xy,
                          const double *dxy, double w, double dw, double *row)
{
    const double *bc = m->body_xy[b];
    double arm[3] = {1.0, xy[1] - bc[1], xy[0] - bc[0]};
    double darm[3] = {0, dxy[1] - centre_rate(m, MDL_GEOM_CENTRE_Y, b, p),
                      dxy[0] - centre_rate(m, MDL_GEOM_CENTRE_X, b, p)};
    for (int r = 0; r < 3; r++)
        if (m->body_dof[b][r] >= 0)
            row[m->body_dof[b][r]] += w * darm[r] + dw * arm[r];
}

/* A leg mass's coupling (MDL_GEOM_COUPLE): its value, its rate by p and
 * its joint; 0 and -1 when it has none. */
static double coupling_of(const mdl_model *m, int mass, int p, double *dkappa, int *joint)
{
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind == MDL_GEOM_COUPLE && g->target == mass) {
            *dkappa = g->param == p;
            *joint = g->joint;
            return m->d.param[g->param].value;
        }
    }
    *dkappa = 0;
    *joint = -1;
    return 0;
}

/* A coupled leg mass's DOF enters with weight wm (rate dwm) and so does
 * -kappa wm times the body at its pivot: that term's rate into row. */
static void add_coupling_rate(const mdl_model *m, int mass, int p, double wm, double dwm,
                              double *row)
{
    int joint;
    double dk, kappa = coupling_of(m, mass, p, &dk, &joint);
    if (joint < 0)
        return;
    double dP[2];
    anchor_rate(m, joint, p, dP);
    add_body_rate(m, m->d.conn[joint].b.index, p, m->pivot_xy[joint], dP, -kappa * wm,
                  -(dk * wm + kappa * dwm), row);
}

/* d' of connector ic by parameter p on the entries mdl_conn_geometry
 * makes, in its order, into dv; 1 when any is not zero.  Built dense on
 * the DOFs (a coupled mass and the joint's body end share the body's),
 * then read at the connector's entries, which do not depend on values. */
static int conn_rate(const mdl_model *m, int ic, int p, double *dv)
{
    const mdl_connector *c = &m->d.conn[ic];
    const mdl_anchor *end[2] = {&c->a, &c->b};
    double *dd = m->dw->dconn;
    memset(dd, 0, (size_t)m->n * sizeof *dd);
    for (int e = 0; e < 2; e++) {
        const mdl_anchor *an = end[e];
        double sg = e ? -1.0 : 1.0;
        if (an->kind == MDL_AT_MASS) {
            add_coupling_rate(m, an->index, p, sg, 0, dd);
        } else if (an->kind == MDL_AT_BODY && c->kind == MDL_CONN_VERTICAL) {
            double dxy[2] = {0, 0};
            if (e)
                lever_end_rate(m, ic, p, dxy);
            add_body_rate(m, an->index, p, m->anchor_xy[ic][e], dxy, sg, 0, dd);
        }
    }
    int any = 0;
    for (int a = 0; a < m->snnz[ic]; a++) {
        dv[a] = dd[m->sidx[ic][a]];
        dd[m->sidx[ic][a]] = 0;
        any |= dv[a] != 0;
    }
    for (int i = 0; i < m->n; i++)
        assert(dd[i] == 0); /* every rate sits on an entry of the connector */
    return any;
}

/* row' of point pt by parameter p into row [n] (zeroed first), following
 * mdl_point_row. */
static void point_rate(const mdl_model *m, const mdl_point *pt, int p, double *row)
{
    memset(row, 0, (size_t)m->n * sizeof *row);
    int b = -1, mass = -1;
    if (!strcmp(pt->part, "leg")) {
        char letter[2] = {pt->name[0], '\0'};
        int leg = mdl_leg_index(letter), num = pt->name[1] - '0';
        num = num > 5 ? 5 : num;
        for (int i = 0; i < m->d.nmass && mass < 0; i++) {
            const mdl_mass *ms = &m->d.mass[i];
            if (!strcmp(ms->leg, mdl_leg_names[leg]) && num >= ms->pt_lo && num <= ms->pt_hi)
                mass = i;
        }
    } else {
        unsigned want = !strcmp(pt->part, "cephalothorax") ? MDL_PART_CEPH : MDL_PART_ABD;
        for (int i = 0; i < m->d.nbody && b < 0; i++)
            if (m->d.body[i].covers & want)
                b = i;
        /* a body point: pitch arm y - y_centre, roll arm x - x_centre */
        if (m->body_dof[b][1] >= 0)
            row[m->body_dof[b][1]] = -centre_rate(m, MDL_GEOM_CENTRE_Y, b, p);
        if (m->body_dof[b][2] >= 0)
            row[m->body_dof[b][2]] = -centre_rate(m, MDL_GEOM_CENTRE_X, b, p);
        return;
    }
    const mdl_geom *g = NULL;
    for (int k = 0; k < m->d.ngeom && !g; k++)
        if (m->d.geom[k].kind == MDL_GEOM_PIVOT && m->d.geom[k].target == mass)
            g = &m->d.geom[k];
    double wm = 1, dwm = 0; /* the mass DOF's weight in the row and its rate */
    if (g) {
        double c = m->d.param[g->param].value, dc = g->param == p;
        const double *J = m->pivot_xy[g->joint], *C = m->anchor_xy[g->ground][1];
        double dJ[2], dC[2];
        anchor_rate(m, g->joint, p, dJ);
        anchor_rate(m, g->ground, p, dC);
        double D[2] = {C[0] - J[0], C[1] - J[1]}, dD[2] = {dC[0] - dJ[0], dC[1] - dJ[1]};
        double L2 = D[0] * D[0] + D[1] * D[1], rho = 1, drho = 0;
        if (L2 > 0) {
            double PJ[2] = {pt->x_m - J[0], pt->y_m - J[1]};
            rho = (PJ[0] * D[0] + PJ[1] * D[1]) / L2;
            /* clipped: constant beyond the ends; at an end, the inner side */
            if (rho >= 0 && rho <= 1)
                drho = (PJ[0] * dD[0] + PJ[1] * dD[1] - dJ[0] * D[0] - dJ[1] * D[1] -
                        2 * rho * (D[0] * dD[0] + D[1] * dD[1])) / L2;
            rho = rho < 0 ? 0 : rho > 1 ? 1 : rho;
        }
        double w = c * (1 - rho), dwp = dc * (1 - rho) - c * drho;
        wm = 1 - w, dwm = -dwp;
        row[m->mass_dof[mass]] = dwm;
        add_body_rate(m, m->d.conn[g->joint].b.index, p, J, dJ, w, dwp, row);
    }
    add_coupling_rate(m, mass, p, wm, dwm, row);
}

/* d' of every connector and row' of every point for the geometry
 * parameters in `which`, at the model's current values: O(geometry
 * parameters x (connectors + points) x DOFs) per call, once for all lines
 * or modes. */
void mdl_geom_partials(mdl_model *m)
{
    struct mdl_dwork *dw = m->dw;
    int nc = m->d.nconn, n = m->n;
    for (int g = 0; g < dw->ngp; g++) {
        if (dw->gcol[g] < 0 || dw->gp_at[g] == m->state + 1)
            continue;
        dw->gp_at[g] = m->state + 1;
        int p = dw->gpar[g];
        for (int c = 0; c < nc; c++) {
            size_t gc = (size_t)g * nc + c;
            dw->dcon[gc] = (unsigned char)conn_rate(m, c, p, dw->dsv[gc]);
        }
        for (int q = 0; q < m->npoint && m->tmap; q++) {
            size_t at = (size_t)g * dw->cap_pt + q;
            point_rate(m, &m->pts[q], p, dw->drow);
            dw->drn[at] = 0;
            for (int i = 0; i < n; i++)
                if (dw->drow[i] != 0) {
                    assert(dw->drn[at] < MDL_ROW_NZ);
                    dw->dri[at][dw->drn[at]] = i;
                    dw->drv[at][dw->drn[at]++] = dw->drow[i];
                }
        }
    }
}
