/* geometry.c - nuisance geometry: the parts of the spider's geometry that
 * no experiment measures (where the centre of mass lies, where each leg
 * joins the body, how a leg's points follow the leg's one DOF) as
 * parameters the fit can calibrate, and the point map that follows them.
 *
 * Design.  The description holds the geometry at every nuisance value 0;
 * the model keeps effective copies (body centres, anchor positions) and
 * rebuilds them, the connectors' lever arms and the point map whenever a
 * parameter is set.  That costs O(connectors + points x DOFs) per set, far
 * below one evaluation, and keeps the assembly and the solvers unaware of
 * it.  A pivoting leg maps its measured points linearly between the leg
 * DOF and the body's motion at the joint, by their fraction along the
 * joint-claw line (points beyond either end are clipped to it).
 *
 * A lever moves only where a joint's spring and damper act on the body,
 * not the pivot: a leg that pivots at its coxa with a rotational spring
 * there resists the angle between the leg and the body, i.e. the leg's
 * motion at the claw against the body's rigid extension out to the claw.
 * With the leg DOF at the claw (pivot 1) that is exactly a vertical
 * spring whose body end sits at the claw's place (lever 1); the paper's
 * vertical joint is lever 0.  Real joints lie between.
 */
#include <math.h>
#include <string.h>

#include "model_impl.h"

/* The vertical motion of body b at (x, y) per unit of its DOFs, added with
 * weight w into row. */
static void add_body_point(const mdl_model *m, int b, double x, double y, double w, double *row)
{
    double arm[3] = {1.0, y - m->body_xy[b][1], x - m->body_xy[b][0]};
    for (int r = 0; r < 3; r++)
        if (m->body_dof[b][r] >= 0)
            row[m->body_dof[b][r]] += w * arm[r];
}

/* The pivot share of leg mass i (0 when it does not pivot) and its joint
 * and claw. */
static double pivot_of(const mdl_model *m, int i, const mdl_geom **out)
{
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind == MDL_GEOM_PIVOT && g->target == i) {
            *out = g;
            return m->d.param[g->param].value;
        }
    }
    *out = NULL;
    return 0;
}

double mdl_mass_coupling(const mdl_model *m, int i, int *joint)
{
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind == MDL_GEOM_COUPLE && g->target == i) {
            *joint = g->joint;
            return m->d.param[g->param].value;
        }
    }
    *joint = -1;
    return 0;
}

int mdl_point_row(const mdl_model *m, const mdl_point *pt, double *row)
{
    memset(row, 0, (size_t)m->n * sizeof *row);
    if (!strcmp(pt->part, "leg")) {
        char letter[2] = {pt->name[0], '\0'};
        int leg = mdl_leg_index(letter), num = pt->name[1] - '0';
        if (leg < 0 || num < 1 || num > 9 || pt->name[2] != '\0')
            return -1;
        if (num > 5)
            num = 5;
        for (int i = 0; i < m->d.nmass; i++) {
            const mdl_mass *ms = &m->d.mass[i];
            if (strcmp(ms->leg, mdl_leg_names[leg]) || num < ms->pt_lo || num > ms->pt_hi)
                continue;
            const mdl_geom *g;
            double c = pivot_of(m, i, &g);
            row[m->mass_dof[i]] = 1.0;
            if (c != 0) {
                const double *J = m->pivot_xy[g->joint], *C = m->anchor_xy[g->ground][1];
                double dx = C[0] - J[0], dy = C[1] - J[1], L2 = dx * dx + dy * dy;
                double rho = L2 > 0 ? ((pt->x_m - J[0]) * dx + (pt->y_m - J[1]) * dy) / L2 : 1;
                rho = rho < 0 ? 0 : rho > 1 ? 1 : rho;
                double w = c * (1 - rho);
                row[m->mass_dof[i]] -= w;
                add_body_point(m, m->d.conn[g->joint].b.index, J[0], J[1], w, row);
            }
            /* the leg's own motion g is the DOF minus the coupling's share of
             * the body's motion at the pivot */
            int joint;
            double kappa = mdl_mass_coupling(m, i, &joint);
            if (kappa != 0) {
                const double *P = m->pivot_xy[joint];
                add_body_point(m, m->d.conn[joint].b.index, P[0], P[1],
                               -kappa * row[m->mass_dof[i]], row);
            }
            return 1;
        }
        return 0;
    }
    unsigned want = !strcmp(pt->part, "cephalothorax") ? MDL_PART_CEPH
                    : !strcmp(pt->part, "abdomen")     ? MDL_PART_ABD
                                                       : 0;
    for (int b = 0; b < m->d.nbody && want; b++)
        if (m->d.body[b].covers & want) {
            add_body_point(m, b, pt->x_m, pt->y_m, 1.0, row);
            return 1;
        }
    return 0;
}

void mdl_geom_apply(mdl_model *m)
{
    for (int b = 0; b < m->d.nbody; b++)
        m->body_xy[b][0] = m->d.body[b].x_m, m->body_xy[b][1] = m->d.body[b].y_m;
    for (int c = 0; c < m->d.nconn; c++) {
        m->anchor_xy[c][0][0] = m->d.conn[c].a.x_m, m->anchor_xy[c][0][1] = m->d.conn[c].a.y_m;
        m->anchor_xy[c][1][0] = m->d.conn[c].b.x_m, m->anchor_xy[c][1][1] = m->d.conn[c].b.y_m;
    }
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        double v = m->d.param[g->param].value;
        if (g->kind == MDL_GEOM_CENTRE_Y)
            m->body_xy[g->target][1] += v;
        else if (g->kind == MDL_GEOM_CENTRE_X)
            m->body_xy[g->target][0] += v;
        else if (g->kind == MDL_GEOM_ANCHOR)
            m->anchor_xy[g->target][1][0] += v * g->dx, m->anchor_xy[g->target][1][1] += v * g->dy;
    }
    for (int c = 0; c < m->d.nconn; c++)
        m->pivot_xy[c][0] = m->anchor_xy[c][1][0], m->pivot_xy[c][1] = m->anchor_xy[c][1][1];
    /* after the anchors: a lever is measured from the joint's place */
    for (int k = 0; k < m->d.ngeom; k++) {
        const mdl_geom *g = &m->d.geom[k];
        if (g->kind != MDL_GEOM_LEVER)
            continue;
        double v = m->d.param[g->param].value;
        const double *P = m->pivot_xy[g->target], *C = m->anchor_xy[g->ground][1];
        m->anchor_xy[g->target][1][0] += v * (C[0] - P[0]);
        m->anchor_xy[g->target][1][1] += v * (C[1] - P[1]);
    }
    for (int c = 0; c < m->d.nconn; c++)
        mdl_conn_geometry(m, c);
    if (!m->tmap)
        return;
    /* the rows were valid when the points were set, and stay so */
    for (int p = 0; p < m->npoint; p++) {
        double *row = m->tmap + (size_t)p * m->n;
        mdl_point_row(m, &m->pts[p], row);
        m->tnz[p] = 0;
        for (int i = 0; i < m->n && m->tnz[p] < MDL_ROW_NZ; i++)
            if (row[i] != 0)
                m->tidx[p][m->tnz[p]++] = i;
    }
}

int mdl_param_is_geometry(const mdl_model *m, int i)
{
    for (int k = 0; k < m->d.ngeom; k++)
        if (m->d.geom[k].param == i)
            return 1;
    return 0;
}
