/* model_impl.h - the description and compiled-model structures shared by
 * the model/ sources (not part of the public API). */
#ifndef EMA_MODEL_IMPL_H
#define EMA_MODEL_IMPL_H

#include "model.h"

struct mdl_desc {
    int nparam, cap_param;
    mdl_param *param;
    int nbody, cap_body;
    mdl_body *body;
    int nmass, cap_mass;
    mdl_mass *mass;
    int nconn, cap_conn;
    mdl_connector *conn;
    int p_gx, p_gy; /* base gradient parameters, -1 when the plate is uniform */
    int p_gxx, p_gxy, p_gyy; /* base curvature parameters, -1 without */
    int ngeom, cap_geom;
    mdl_geom *geom; /* nuisance geometry (geometry.c) */
    int nscale, cap_scale;
    mdl_scale *scale; /* connector factors (mdl_desc_add_scale) */
};

/* Deep copy of src into dst (dst zeroed first); EMA_ENOMEM on failure. */
ema_status mdl_desc_copy_into(mdl_desc *dst, const mdl_desc *src, ema_error *err);
/* Free the arrays of a description held by value. */
void mdl_desc_clear(mdl_desc *d);

/* Nonzeros of a point-map row: one body's bounce, pitch and roll, or a leg
 * mass and the body at its joint (a pivoting leg). */
enum { MDL_ROW_NZ = 4 };

struct mdl_model {
    mdl_desc d;
    int n;                    /* DOFs */
    int (*body_dof)[3];       /* [nbody][bounce, pitch, roll], -1 when absent */
    int *mass_dof;            /* [nmass] */
    char (*dof_name)[MDL_NAME_MAX]; /* [n] */
    int nground;
    int *ground_conn;         /* [nground] connector index of each ground contact */
    int *conn_ground;         /* [nconn] ground contact index, -1 when none */
    int freqdep;
    int noverdamped;          /* modes the last mdl_modes left out as overdamped at their
                                 own frequency (refine_mode) */
    int nmerged;              /* and starts that iterated onto another start's mode */
    /* connector geometry, rebuilt when an anchor moves:
     * relative motion = sum sval*q[sidx] + gsign * u_ground */
    double *gsign;            /* [nconn]: +1 ground at a, -1 ground at b, 0 none */
    /* measurement points */
    int npoint;
    mdl_point *pts;           /* [npoint] */
    double *tmap;             /* [npoint][n] */
    int (*tidx)[MDL_ROW_NZ];  /* [npoint]: the nonzero columns of each row */
    int *tnz;                 /* [npoint] */
    /* workspaces, sized in mdl_create */
    double *mm, *kk, *cc;     /* [n][n] */
    double *pa, *pb, *vr;     /* [2n][2n] */
    double *alphar, *alphai, *beta; /* [2n] */
    double *dwork;
    int ldwork;
    double complex *z;        /* [n][n] */
    double complex *rhs;      /* [n] */
    double complex *zwork;
    int lzwork;
    int *ipiv;                /* [n] */
    double complex *kdyn;     /* [nconn] dynamic stiffness at one line */
    int *conn_sk, *conn_sc;   /* [nconn] factor parameters of each connector (d.scale), -1 */
    double complex *u;        /* [nground] input at one line */
    double complex *lam2, *phi2; /* [2n], [2n][n]: one full spectrum */
    double complex *tpx, *xmode; /* [n], [n]: T' x and the shape in the mode iteration */
    double complex *mlam, *mphi; /* [n], [n][n]: modes found by the iteration */
    int *mfrom;               /* [n] the first-spectrum eigenvalue each started from, -1:
                                 left out */
    double complex *xstart;   /* [n] a start's shape, kept for the second iteration */
    /* sparse dvec per connector for the per-line assembly */
    int *snnz;                /* [nconn] */
    int (*sidx)[6];           /* [nconn][6] */
    double (*sval)[6];        /* [nconn][6] */
    int *order;               /* [2n] */
    double *scale;            /* [n] M^-1/2 of each DOF */
    /* geometry with the nuisance parameters applied (geometry.c); the
     * description keeps it at their value 0 */
    double (*body_xy)[2];     /* [nbody] centres of mass */
    double (*anchor_xy)[2][2];/* [nconn][end a, b] anchor positions (lever arms) */
    double (*pivot_xy)[2];    /* [nconn] the body end before MDL_GEOM_LEVER moves it: where
                                 a leg pivots */
    struct mdl_dwork *dw;     /* derivative workspace, made on first use (model_deriv.c) */
    /* What the model computes depends only on its values, its geometry and
     * its points; state changes whenever one of them does (model.c's
     * setters), so a result kept with the state it was computed at can be
     * used again while the state stands.  A fit evaluates the modes at a
     * point and then their derivatives there. */
    unsigned long state;
    int modes_kept;           /* 1: mlam, mphi, order hold mdl_modes's result at modes_state */
    unsigned long modes_state;
    int modes_n;              /* its number of modes */
    /* The lines of the last mdl_transmissibility at lines_state, lines_in
     * and lines_f (Z factorised with its pivots, the response, the laws
     * and the plate motion of each line), for the derivatives there. */
    int lines_n, lines_cap;   /* lines kept (0: none), room */
    unsigned long lines_state;
    mdl_input lines_in;
    double *lines_f;          /* [lines_cap] */
    double complex *lines_z;  /* [lines_cap][n][n] */
    int *lines_ipiv;          /* [lines_cap][n] */
    double complex *lines_v;  /* [lines_cap][LINE_KEPT]: response, k_dyn, u, u0 */
};

/* Complex values kept per line: the response (n), each connector's k_dyn
 * (nconn), the plate motion under each contact with and without the base
 * gradient (nground each). */
#define LINE_KEPT(m) ((size_t)(m)->n + (size_t)(m)->d.nconn + 2 * (size_t)(m)->nground)

/* 1 when the kept lines are those of this state, input and frequency
 * list, else 0. */
int mdl_lines_kept(const mdl_model *m, const mdl_input *in, int nfreq, const double *f_hz);
/* Kept line f into the model's line workspace (z, ipiv, rhs, kdyn, u) and
 * u0, as mdl_line_system and zsysv make it. */
void mdl_line_load(mdl_model *m, int f, double complex *u0);

/* Recompute the effective geometry from the description and the nuisance
 * parameters' values, then every connector's lever arms and every
 * measured point's row of the point map. */
void mdl_geom_apply(mdl_model *m);

/* The inertia coupling of leg mass i (MDL_GEOM_COUPLE's value, 0 when it
 * has none) and the connector whose pivot it couples to (geometry.c). */
double mdl_mass_coupling(const mdl_model *m, int i, int *joint);

/* Lever arms of connector ic from the effective geometry (model.c). */
void mdl_conn_geometry(mdl_model *m, int ic);

/* Row [n] of the point map for point pt (zeroed first).  Returns 1 when a
 * body or leg mass of the model carries the point, 0 when none does, -1
 * when a leg point is not named A1..H9 (points beyond 5, a lab's extra
 * proximal ones, sit on the leg's most proximal mass, as point 5 does). */
int mdl_point_row(const mdl_model *m, const mdl_point *pt, double *row);

/* Connector law at angular frequency w > 0 from the model's values, and
 * its derivative by w. */
/* A connector's law (conn_law.c): its parameters by role and their partials. */
enum { MDL_LAW_K, MDL_LAW_C, MDL_LAW_ETA, MDL_LAW_CF, MDL_LAW_ALPHA, MDL_LAW_SK, MDL_LAW_SC,
       MDL_LAW_PHASE_SLOPE, MDL_LAW_PHASE_CURVE, MDL_LAW_DAMPER_SLOPE, MDL_LAW_DAMPER_CURVE,
       MDL_LAW_NROLE };
/* Partial derivatives of k_dyn(w) of connector c (one of m's own) by each
 * role's parameter (role -> parameter index in pidx, -1 when absent) and
 * by w. */
void mdl_law_partials(const mdl_model *m, const mdl_connector *c, double w,
                      int pidx[MDL_LAW_NROLE], double complex dk[MDL_LAW_NROLE],
                      double complex *dkw);
double complex mdl_conn_kdyn(const mdl_model *m, const mdl_connector *c, double w);
double complex mdl_conn_kdyn_dw(const mdl_model *m, const mdl_connector *c, double w);

/* The checks mdl_transmissibility makes on its arguments (need_pts: point
 * outputs are wanted). */
ema_status mdl_input_check(const mdl_model *m, const mdl_input *in, int nfreq,
                           const double *f_hz, int need_pts, ema_error *err);

/* One line of the forced response at w > 0: the plate motion under each
 * ground contact into m->u (base gradient applied; before it into u0
 * [nground] when not NULL), each connector's k_dyn into m->kdyn, Z(w) into
 * m->z (column-major, full) and the base forcing into m->rhs. */
void mdl_line_system(mdl_model *m, const mdl_input *in, double w, double complex *u0);

/* The derivatives' workspace (model_deriv.c), made once per model and
 * sized for every parameter. */
struct mdl_dwork {
    int *jof;              /* [nparam] position of a parameter in `which`, -1 if absent */
    double complex *b;     /* [nparam][n] right-hand sides / solutions, column-major */
    double complex *u0;    /* [nground] plate motion before the base gradient */
    double complex *sdof;  /* [n][n] sorted DOF shapes */
    double complex *s;     /* [nconn] d^T phi (modes) or d^T q + s u (lines) */
    double complex *tp;    /* [n] dT/dlambda phi */
    double complex *tw;    /* [n] dT/dw phi */
    double complex *t;     /* [n-1][n-1] T without one row and column */
    double complex *work;  /* [lwork] */
    int lwork;
    int *ipiv;             /* [n] */
    int *keep;             /* [n] */
    /* nuisance geometry, at the model's current values (geom_partials) */
    int ngp;               /* geometry parameters of the model */
    int *gpar;             /* [ngp] their parameter indices */
    int *gcol;             /* [ngp] their position in `which`, -1 if absent */
    double (*dsv)[6];      /* [ngp][nconn] d' on the entries of sval */
    unsigned char *dcon;   /* [ngp][nconn] 1 when d' is not zero */
    int cap_pt;            /* points the row' arrays hold */
    int *drn;              /* [ngp][cap_pt] nonzeros of row' */
    int (*dri)[MDL_ROW_NZ];    /* [ngp][cap_pt] their columns */
    double (*drv)[MDL_ROW_NZ]; /* [ngp][cap_pt] their values */
    double *drow;          /* [n] one dense row' */
    double *dconn;         /* [n] one dense d' (zero between uses) */
    int cap_line;          /* points the line buffers hold */
    double complex *lt;    /* [cap_line] one line's point responses */
    double complex *ldt;   /* [cap_line][nparam] and their derivatives */
    unsigned long *gp_at;  /* [ngp] 1 + the model state dsv, dcon, drn.. of a parameter were
                              made at, 0 never: the modes' and the lines' derivatives at
                              one point share them */
};

void mdl_dwork_free(struct mdl_dwork *dw);

/* d' of every connector and row' of every point for the geometry
 * parameters in the workspace's parameter list, at the model's state
 * (geom_deriv.c; once per state and parameter). */
void mdl_geom_partials(mdl_model *m);

/* row' . v of point q by geometry slot g. */
static inline double complex mdl_row_rate_dot(const struct mdl_dwork *dw, int g, int q,
                                              const double complex *v)
{
    size_t at = (size_t)g * dw->cap_pt + q;
    double complex s = 0;
    for (int a = 0; a < dw->drn[at]; a++)
        s += dw->drv[at][a] * v[dw->dri[at][a]];
    return s;
}

/* M, K(w), C(w) into the model's row-major workspaces mm, kk, cc. */
void mdl_assemble(mdl_model *m, double w);

/* One mode of a frequency-dependent model from the first spectrum's
 * (*lam, x): Newton steps (newton != 0), then plain ones from the start
 * again (mode_iter.c).  *overdamped set: no oscillating solution, not a
 * result. */
ema_status mdl_refine_mode(mdl_model *m, double complex *lam, double complex *x, int newton,
                           int *overdamped, ema_error *err);

/* Starts whose iterations ended on one eigenpair, among the nm modes in
 * m->mlam, mphi, mfrom: kept once, the others iterated again (mode_iter.c);
 * nm updated. */
ema_status mdl_resolve_merged(mdl_model *m, int *nm, ema_error *err);

#endif
