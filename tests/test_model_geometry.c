/* test_model_geometry.c - nuisance geometry of the spider (model/geometry.c):
 * value 0 is the model without it, a moved centre of mass and a pivoting
 * leg give the point map their definitions say, a joint parameter equals
 * moving the joint by hand, a lever equals moving the joint spring's body
 * end by hand while the pivot stays, an inertia coupling gives the
 * stiffness matrix assembled by hand from the coupled coordinate, and
 * files carry it. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "harness.h"
#include "model.h"

enum { NF = 40 };

/* The model's transmissibilities at the 50 GP-001-like points. */
static double max_rel_diff(mdl_model *a, mdl_model *b)
{
    static double complex Ha[64 * NF], Hb[64 * NF];
    double f[NF];
    for (int k = 0; k < NF; k++)
        f[k] = 20 + 180.0 * k / (NF - 1);
    mdl_input in;
    mdl_input_default(&in);
    ema_error e;
    if (mdl_transmissibility(a, &in, NF, f, NULL, Ha, &e) ||
        mdl_transmissibility(b, &in, NF, f, NULL, Hb, &e))
        return INFINITY;
    double d = 0;
    for (int i = 0; i < mdl_npoint(a) * NF; i++)
        d = fmax(d, cabs(Ha[i] - Hb[i]) / fmax(cabs(Hb[i]), 1e-12));
    return d;
}

/* Points: five along each leg from its claw to its joint, two body points. */
static int points(const mdl_spider_params *p, mdl_point *pts)
{
    int n = 0;
    for (int leg = 0; leg < MDL_NLEG; leg++)
        for (int k = 1; k <= 5; k++) {
            mdl_point *q = &pts[n++];
            memset(q, 0, sizeof *q);
            snprintf(q->name, sizeof q->name, "%c%d", 'A' + leg, k);
            snprintf(q->part, sizeof q->part, "leg");
            double t = (k - 1) / 4.0; /* 0 at the claw, 1 at the joint */
            q->x_m = p->claw_xy[leg][0] + t * (p->joint_xy[leg][0] - p->claw_xy[leg][0]);
            q->y_m = p->claw_xy[leg][1] + t * (p->joint_xy[leg][1] - p->claw_xy[leg][1]);
        }
    mdl_point k0 = {"K0", "cephalothorax", 0.001, 0.008}, l0 = {"L0", "abdomen", -0.002, -0.008};
    pts[n++] = k0;
    pts[n++] = l0;
    return n;
}

static mdl_model *make(const mdl_spider_params *p, int geometry, const mdl_point *pts, int np)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.geometry = geometry;
    ema_error e;
    mdl_model *m = NULL;
    if (mdl_spider_create(p, &o, &m, &e) != EMA_OK)
        return NULL;
    if (mdl_set_points(m, np, pts, &e)) {
        mdl_free(m);
        return NULL;
    }
    return m;
}

static void set(mdl_model *m, const char *name, double v)
{
    ema_error e;
    mdl_param_set(m, mdl_param_find(m, name), v, &e);
}

int main(void)
{
    th_seed("test_model_geometry", 1);
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    mdl_point pts[64];
    int np = points(&p, pts);
    mdl_model *g = make(&p, 1, pts, np), *plain = make(&p, 0, pts, np);
    CHECK(g && plain, "models with and without nuisance geometry");
    if (!g || !plain)
        return th_done();
    CHECK(mdl_nparam(g) == mdl_nparam(plain) + 5 + MDL_NPAIR,
          "geometry adds y_cm, x_cm, pivot, l_joint, kappa and s_joint per pair (%d -> %d)",
          mdl_nparam(plain), mdl_nparam(g));
    CHECK(max_rel_diff(g, plain) == 0, "at 0 the nuisance geometry is the model without it");

    /* centre of mass: a body point's row is [1, y - y_cm, x] */
    int n = mdl_ndof(g);
    set(g, "y_cm", 0.002);
    const double *row = mdl_point_map(g) + (size_t)(np - 2) * n;
    int wb = mdl_dof_find(g, "body_bounce"), wp = mdl_dof_find(g, "body_pitch"),
        wr = mdl_dof_find(g, "body_roll");
    CHECK(fabs(row[wb] - 1) < 1e-15 && fabs(row[wp] - (0.008 - 0.002)) < 1e-15 &&
              fabs(row[wr] - 0.001) < 1e-15,
          "K0 sees bounce + (y - y_cm) pitch + x roll about the moved centre");
    CHECK(max_rel_diff(g, plain) > 1e-3, "moving the centre of mass changes the FRFs (%.3g)",
          max_rel_diff(g, plain));
    set(g, "y_cm", 0);
    CHECK(max_rel_diff(g, plain) == 0, "and moving it back restores them");

    /* a joint parameter equals moving the joints by hand */
    set(g, "s_joint_f2", 0.15);
    ema_error e;
    for (int leg = 0; leg < MDL_NLEG; leg++) {
        if (strcmp(mdl_leg_names[leg] + 1, "f2"))
            continue;
        char cname[MDL_NAME_MAX];
        snprintf(cname, sizeof cname, "joint_%s", mdl_leg_names[leg]);
        int ic = mdl_connector_find(plain, cname);
        const double *J = p.joint_xy[leg], *C = p.claw_xy[leg];
        mdl_connector_move(plain, ic, 1, J[0] + 0.15 * (J[0] - C[0]), J[1] + 0.15 * (J[1] - C[1]),
                           &e);
    }
    double djoint = max_rel_diff(g, plain);
    CHECK(djoint < 1e-12, "s_joint_f2 = 0.15 equals both f2 joints moved 15 %% of the span "
                          "inward by hand (%.3g)", djoint);

    /* a pivoting leg: point k of leg D sees g + c (1 - rho) (u_J - g) */
    set(g, "pivot", 0.8);
    int leg = 3; /* D = lf1 */
    int gd = mdl_dof_find(g, "leg_lf1");
    const double *map = mdl_point_map(g);
    double Jx = p.joint_xy[leg][0], Jy = p.joint_xy[leg][1]; /* f1 joints did not move */
    int ok = 1;
    for (int k = 1; k <= 5; k++) {
        const double *rw = map + (size_t)(leg * 5 + k - 1) * n;
        double rho = 1 - (k - 1) / 4.0; /* fraction from the joint towards the claw */
        double w = 0.8 * (1 - rho);
        ok &= fabs(rw[gd] - (1 - w)) < 1e-12 && fabs(rw[wb] - w) < 1e-12 &&
              fabs(rw[wp] - w * Jy) < 1e-12 && fabs(rw[wr] - w * Jx) < 1e-12;
    }
    CHECK(ok, "leg D's points interpolate between its DOF (claw) and the body at its joint");
    CHECK(fabs(map[(size_t)(leg * 5) * n + gd] - 1) < 1e-12,
          "the claw end sees the leg DOF alone");

    /* a lever moves the joint spring's body end towards the claw; the
     * pivot of the point map stays at the joint */
    mdl_model *gl = make(&p, 1, pts, np), *hand = make(&p, 0, pts, np);
    CHECK(gl && hand, "fresh models for the lever");
    if (!gl || !hand)
        return th_done();
    set(gl, "l_joint", 0.7);
    set(gl, "pivot", 1.0);
    for (int l = 0; l < MDL_NLEG; l++) {
        char cname[MDL_NAME_MAX];
        snprintf(cname, sizeof cname, "joint_%s", mdl_leg_names[l]);
        const double *J = p.joint_xy[l], *C = p.claw_xy[l];
        mdl_connector_move(hand, mdl_connector_find(hand, cname), 1, J[0] + 0.7 * (C[0] - J[0]),
                           J[1] + 0.7 * (C[1] - J[1]), &e);
    }
    {
        int nn = mdl_ndof(gl);
        double Kl[32 * 32], Kh[32 * 32], dk = 0;
        mdl_matrices(gl, 100.0, NULL, Kl, NULL, NULL, NULL);
        mdl_matrices(hand, 100.0, NULL, Kh, NULL, NULL, NULL);
        for (int i = 0; i < nn * nn; i++)
            dk = fmax(dk, fabs(Kl[i] - Kh[i]) / fmax(fabs(Kh[i]), 1e-300));
        CHECK(nn <= 32 && dk < 1e-12,
              "l_joint = 0.7 gives the stiffness of every joint's spring moved 70 %% of the "
              "way to its claw by hand (%.3g)", dk);
        /* the point map still pivots at the joint: leg B's point 3 halfway */
        int gb = mdl_dof_find(gl, "leg_lr2");
        const double *rw = mdl_point_map(gl) + (size_t)(1 * 5 + 2) * nn;
        double bx = p.joint_xy[1][0], by = p.joint_xy[1][1];
        CHECK(fabs(rw[gb] - 0.5) < 1e-12 && fabs(rw[wb] - 0.5) < 1e-12 &&
                  fabs(rw[wp] - 0.5 * by) < 1e-12 && fabs(rw[wr] - 0.5 * bx) < 1e-12,
              "with a lever, leg B's middle point still pivots at the joint");
    }
    mdl_free(hand);
    mdl_free(gl);

    /* an inertia coupling: leg mass D's DOF h is g + kappa u_J, so the
     * ground contact deforms by h - kappa u_J and the joint by
     * h - (1 + kappa) u_J; K is rebuilt from those vectors by hand */
    mdl_model *gc = make(&p, 1, pts, np), *g0 = make(&p, 1, pts, np);
    CHECK(gc && g0, "fresh models for the coupling");
    if (!gc || !g0)
        return th_done();
    const double kappa = 0.6;
    set(gc, "kappa", kappa);
    {
        int nn = mdl_ndof(gc);
        double Kc[32 * 32], K0[32 * 32], Kx[32 * 32];
        mdl_matrices(gc, 100.0, NULL, Kc, NULL, NULL, NULL);
        mdl_matrices(g0, 100.0, NULL, K0, NULL, NULL, NULL);
        memcpy(Kx, K0, sizeof Kx);
        for (int l = 0; l < MDL_NLEG; l++) {
            char dn[MDL_NAME_MAX], kn[MDL_NAME_MAX];
            snprintf(kn, sizeof kn, "k_leg_%s", mdl_pair_names[mdl_leg_pair[l]]);
            double kj = mdl_param_info(g0, mdl_param_find(g0, kn))->value;
            snprintf(kn, sizeof kn, "k_ground_%s", mdl_pair_names[mdl_leg_pair[l]]);
            double kg = mdl_param_info(g0, mdl_param_find(g0, kn))->value;
            snprintf(dn, sizeof dn, "leg_%s", mdl_leg_names[l]);
            int h = mdl_dof_find(gc, dn);
            double a[32] = {0}, dj0[32] = {0}, djc[32] = {0}, dg0[32] = {0}, dgc[32] = {0};
            a[wb] = 1, a[wp] = p.joint_xy[l][1], a[wr] = p.joint_xy[l][0];
            for (int i = 0; i < nn; i++) {
                double eh = i == h;
                dj0[i] = eh - a[i], djc[i] = eh - (1 + kappa) * a[i];
                dg0[i] = eh, dgc[i] = eh - kappa * a[i];
            }
            for (int i = 0; i < nn; i++)
                for (int k = 0; k < nn; k++)
                    Kx[i * nn + k] += kj * (djc[i] * djc[k] - dj0[i] * dj0[k]) +
                                      kg * (dgc[i] * dgc[k] - dg0[i] * dg0[k]);
        }
        double dk = 0, scale = 0;
        for (int i = 0; i < nn * nn; i++)
            scale = fmax(scale, fabs(K0[i]));
        for (int i = 0; i < nn * nn; i++)
            dk = fmax(dk, fabs(Kc[i] - Kx[i]) / scale);
        CHECK(dk < 1e-12, "kappa = 0.6: K equals the hand assembly in the coupled coordinate "
                          "(%.3g of its largest entry)", dk);
        /* the claw end of leg D sees h - kappa u_J */
        int h = mdl_dof_find(gc, "leg_lf1");
        const double *rw = mdl_point_map(gc) + (size_t)(3 * 5) * nn;
        CHECK(fabs(rw[h] - 1) < 1e-12 && fabs(rw[wb] + kappa) < 1e-12 &&
                  fabs(rw[wp] + kappa * p.joint_xy[3][1]) < 1e-12 &&
                  fabs(rw[wr] + kappa * p.joint_xy[3][0]) < 1e-12,
              "leg D's claw point sees its DOF minus kappa times the body at the joint");
        CHECK(max_rel_diff(gc, g0) > 1e-3, "the coupling changes the FRFs (%.3g)",
              max_rel_diff(gc, g0));
    }
    mdl_free(g0);

    /* files carry the geometry and its values */
    char dir[] = "/tmp/ema_test_geom_XXXXXX", path[128];
    CHECK(mkdtemp(dir) != NULL, "temporary folder");
    snprintf(path, sizeof path, "%s/m.json", dir);
    set(g, "y_cm", -0.001);
    set(g, "l_joint", 0.4);
    set(g, "kappa", 0.3);
    CHECK(mdl_write_file(g, path, &e) == EMA_OK, "written with geometry");
    mdl_model *r = mdl_read_file(path, &e);
    CHECK(r && mdl_set_points(r, np, pts, &e) == EMA_OK, "read back");
    CHECK(r && max_rel_diff(r, g) < 1e-12, "the read model has the same FRFs (%.3g)",
          r ? max_rel_diff(r, g) : INFINITY);
    mdl_free(r);
    mdl_free(gc);
    remove(path);
    rmdir(dir);
    mdl_free(g);
    mdl_free(plain);
    return th_done();
}
