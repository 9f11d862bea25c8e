/* test_model_geometry.c - nuisance geometry of the spider (model/geometry.c):
 * value 0 is the model without it, a moved centre of mass and a pivoting
 * leg give the point map their definitions say, a joint parameter equals
 * moving the joint by hand, and files carry it. */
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
    CHECK(mdl_nparam(g) == mdl_nparam(plain) + 1 + 2 * MDL_NPAIR,
          "geometry adds y_cm and s_joint, pivot per pair (%d -> %d)", mdl_nparam(plain),
          mdl_nparam(g));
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
    set(g, "pivot_f1", 0.8);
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

    /* files carry the geometry and its values */
    char dir[] = "/tmp/ema_test_geom_XXXXXX", path[128];
    CHECK(mkdtemp(dir) != NULL, "temporary folder");
    snprintf(path, sizeof path, "%s/m.json", dir);
    set(g, "y_cm", -0.001);
    CHECK(mdl_write_file(g, path, &e) == EMA_OK, "written with geometry");
    mdl_model *r = mdl_read_file(path, &e);
    CHECK(r && mdl_set_points(r, np, pts, &e) == EMA_OK, "read back");
    CHECK(r && max_rel_diff(r, g) < 1e-12, "the read model has the same FRFs (%.3g)",
          r ? max_rel_diff(r, g) : INFINITY);
    mdl_free(r);
    remove(path);
    rmdir(dir);
    mdl_free(g);
    mdl_free(plain);
    return th_done();
}
