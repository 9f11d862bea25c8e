/* model.h - the lumped spider model built from parts: assembly, complex
 * modes, transmissibilities, point mapping, parameter files.
 *
 * A model is a DESCRIPTION (mdl_desc) made of parts that refer to entries
 * of a named parameter vector:
 *   - rigid bodies with chosen DOFs (bounce w, pitch phi, roll theta),
 *     mass and inertias about their centre (x_c, y_c);
 *   - point masses with a bounce DOF (leg segments);
 *   - connectors between two anchors (a body point, a mass, or the ground
 *     at a claw position), vertical or rotational, with a damping law
 *     k + j*w*c + j*k*eta*sign(w) + c_frac*(j*w)^alpha (absent terms are
 *     neutral: viscous Kelvin-Voigt is k and c only);
 *   - an optional base-gradient part: the plate under the spider moves as
 *     u(x, y) = 1 + g_x*x + g_y*y times the applied input field.
 * The baseline 11-DOF spider (paper section 3) is one description made by
 * mdl_spider_desc(); each extension (body split, left/right asymmetry,
 * frequency-dependent damping, two-segment legs, base gradient) is an
 * option of that builder that adds a few parts or parameters, all going
 * through the same assembly and solvers.
 *
 * mdl_create() compiles a description into a model (mdl_model) holding a
 * copy of the description, the parameter values and every workspace, so
 * evaluation (mdl_modes, mdl_transmissibility) does not allocate.  A model
 * is not thread-safe; use mdl_copy() for one model per thread.
 *
 * Conventions (SI inside: m, kg, kg m^2, N/m, N s/m, rad, rad/s, Hz):
 *   - Axes as points.csv: x to the spider's right, y forward, z up, origin
 *     at the body centre of mass.
 *   - The vertical displacement of a point (x, y) on a rigid body with
 *     centre (x_c, y_c) is  w + (y - y_c)*phi + (x - x_c)*theta:  positive
 *     pitch phi lifts the front, positive roll theta lifts the right side.
 *   - A leg mass has bounce g only.  Measured leg points n = 1 (distal) ..
 *     5 (proximal) see the bounce of the leg mass whose point range
 *     [pt_lo, pt_hi] holds n (one-segment legs: 1..5; two-segment legs:
 *     distal mass 1..2, proximal mass 3..5, no interpolation).
 *   - Cephalothorax points K* and abdomen points L* see the rigid-body
 *     motion of the body that covers that part.
 *   - Transmissibility = output acceleration / reference plate
 *     acceleration = output displacement / reference plate displacement.
 *     The reference is the uniform plate motion (equal input), the moving
 *     claw (single-leg input) or the plate motion at the source (point
 *     source: a claw at distance r from the source moves by
 *     exp(-beta*r) * exp(-j*w*r/V)).
 *   - Leg names follow the paper: lr1 lr2 lf2 lf1 rf1 rf2 rr2 rr1 are the
 *     legs A..H of points.csv.
 */
#ifndef EMA_MODEL_H
#define EMA_MODEL_H

#include <complex.h>

#include "ema_error.h"

enum {
    MDL_NAME_MAX = 32,  /* part and parameter names, including the NUL */
    MDL_UNIT_MAX = 16,  /* unit strings */
    MDL_NLEG = 8        /* legs of the spider builder, order A..H */
};

/* Leg names in points.csv order A..H: "lr1", "lr2", "lf2", "lf1", "rf1",
 * "rf2", "rr2", "rr1". */
extern const char *const mdl_leg_names[MDL_NLEG];

/* Index 0..7 of a leg given its paper name ("lf1") or letter ("D"); -1 if
 * neither. */
int mdl_leg_index(const char *name_or_letter);

/* Leg pairs of the symmetric model: f1 = lf1/rf1, f2 = lf2/rf2, r2, r1. */
enum { MDL_PAIR_F1, MDL_PAIR_F2, MDL_PAIR_R2, MDL_PAIR_R1, MDL_NPAIR };

/* Pair names "f1", "f2", "r2", "r1" and the pair of each leg A..H. */
extern const char *const mdl_pair_names[MDL_NPAIR];
extern const int mdl_leg_pair[MDL_NLEG];

/* ------------------------------------------------------------------ */
/* Parameters                                                          */

/* What a parameter is, as structured data: modules that map parameters
 * between models (the diagnosis's starts, tuning, printing) use roles and
 * never parse names.  model/role.c is the one place that knows how the
 * spider builder names them. */
typedef enum {
    MDL_ROLE_OTHER,    /* not a part of the spider builder's scheme */
    MDL_ROLE_BODY,     /* the one rigid body */
    MDL_ROLE_CEPH,     /* split body: cephalothorax */
    MDL_ROLE_ABD,      /* split body: abdomen */
    MDL_ROLE_PEDICEL,  /* the connector between them */
    MDL_ROLE_LEG,      /* a leg's mass (the proximal one with two segments) */
    MDL_ROLE_LEG_DIST, /* a two-segment leg's distal mass */
    MDL_ROLE_JOINT,    /* leg-body joint */
    MDL_ROLE_GROUND,   /* claw-ground contact */
    MDL_ROLE_KNEE,     /* between a leg's two segments */
    MDL_ROLE_BASE      /* the plate's input field under the spider */
} mdl_part_role;

typedef enum {
    MDL_Q_OTHER,
    MDL_Q_MASS,        /* kg */
    MDL_Q_INERTIA,     /* kg m^2, about the axis of `motion` */
    MDL_Q_STIFFNESS,   /* N/m, or N m/rad for pitch and roll */
    MDL_Q_DAMPING,     /* viscous, N s/m or N m s/rad */
    MDL_Q_LOSS_FACTOR, /* hysteretic eta */
    MDL_Q_FRAC_COEFF,  /* fractional c_frac */
    MDL_Q_FRAC_ORDER,  /* fractional alpha */
    MDL_Q_GRADIENT_X,  /* base gradient g_x, 1/m */
    MDL_Q_GRADIENT_Y,  /* base gradient g_y, 1/m */
    MDL_Q_CURVATURE_XX, /* base curvature g_xx, 1/m^2 */
    MDL_Q_CURVATURE_XY, /* base curvature g_xy, 1/m^2 */
    MDL_Q_CURVATURE_YY, /* base curvature g_yy, 1/m^2 */
    MDL_Q_CENTRE,      /* nuisance geometry: the body's centre of mass along y, m */
    MDL_Q_POSITION,    /* nuisance geometry: a joint's place along its leg, 1 */
    MDL_Q_PIVOT,       /* nuisance geometry: how a leg's points pivot at the joint, 1 */
    MDL_Q_LEVER,       /* nuisance geometry: where a joint's spring acts on the body, 1 */
    MDL_Q_COUPLING,    /* nuisance geometry: a leg's inertia coupling to the body, 1 */
    MDL_Q_SIDE_STIFFNESS, /* the right side's factor on its springs, 1 */
    MDL_Q_SIDE_DAMPING,   /* the right side's factor on its dampers, 1 */
    MDL_Q_PHASE_SLOPE,    /* log-frequency shape of the dampers: p1 of D, rad */
    MDL_Q_PHASE_CURVE,    /* p2 of D, rad */
    MDL_Q_DAMPER_SLOPE,   /* s1 of D, 1 */
    MDL_Q_DAMPER_CURVE    /* s2 of D, 1 */
} mdl_quantity;

typedef struct {
    mdl_part_role part;
    mdl_quantity quantity;
    unsigned motion;   /* MDL_DOF_BOUNCE, _PITCH or _ROLL the quantity acts in (inertias,
                          pedicel springs); MDL_DOF_BOUNCE otherwise */
    int pair;          /* MDL_PAIR_* of a leg parameter, -1 otherwise */
    int leg;           /* 0..7 (A..H) when the parameter belongs to one leg (asymmetric
                          models), -1 when to both legs of its pair or to none */
} mdl_role;

typedef struct {
    char name[MDL_NAME_MAX];  /* e.g. "k_leg_f1", "m_body", "eta_leg_f1" */
    char unit[MDL_UNIT_MAX];  /* "kg", "kg m^2", "N/m", "N s/m", "1", "1/m", ... */
    double value;             /* current value, SI */
    double lo, hi;            /* default bounds for a fitter, lo <= value <= hi */
    int log_scale;            /* 1: strictly positive, fit ln(value); 0: may be 0 or
                                 negative (loss factors, gradients), fit linearly */
    mdl_role role;            /* set by mdl_desc_add_param from the name (the caller's value
                                 is ignored) */
} mdl_param;

/* ------------------------------------------------------------------ */
/* Parts of a description                                              */

enum {
    MDL_DOF_BOUNCE = 1u, /* vertical translation w of the centre, m */
    MDL_DOF_PITCH = 2u,  /* rotation phi about x, rad, positive lifts the front */
    MDL_DOF_ROLL = 4u    /* rotation theta about y, rad, positive lifts the right */
};
enum {
    MDL_PART_CEPH = 1u,  /* measured points of part "cephalothorax" (K*) sit on this body */
    MDL_PART_ABD = 2u    /* measured points of part "abdomen" (L*) sit on this body */
};

typedef struct {
    char name[MDL_NAME_MAX];  /* "body", or "ceph" / "abd" for a split body */
    unsigned dofs;            /* MDL_DOF_* mask; at least MDL_DOF_BOUNCE */
    unsigned covers;          /* MDL_PART_* mask */
    double x_m, y_m;          /* centre of mass, m */
    int p_m;                  /* parameter index: mass, kg */
    int p_ix;                 /* parameter index: pitch inertia about x through the centre,
                                 kg m^2 (required when MDL_DOF_PITCH, else -1) */
    int p_iy;                 /* parameter index: roll inertia about y, kg m^2
                                 (required when MDL_DOF_ROLL, else -1) */
} mdl_body;

typedef struct {
    char name[MDL_NAME_MAX];  /* e.g. "leg_lf1", "leg_lf1_distal" */
    char leg[8];              /* leg this mass belongs to ("lf1"), "" if none */
    int pt_lo, pt_hi;         /* measured points n on that leg mapped to this mass, 1..5 */
    double x_m, y_m;          /* position (display and documentation only), m */
    int p_m;                  /* parameter index: mass, kg */
} mdl_mass;

typedef enum {
    MDL_AT_GROUND, /* the plate at (x_m, y_m); its motion is the input field there */
    MDL_AT_BODY,   /* point (x_m, y_m) of body `index` */
    MDL_AT_MASS    /* point mass `index` (x_m, y_m ignored) */
} mdl_anchor_kind;

typedef struct {
    mdl_anchor_kind kind;
    int index;                /* body or mass index; ignored for the ground */
    double x_m, y_m;          /* m */
} mdl_anchor;

typedef enum {
    MDL_CONN_VERTICAL, /* force along z from the relative vertical motion of a and b */
    MDL_CONN_PITCH,    /* moment from the relative pitch of bodies a and b (N m/rad) */
    MDL_CONN_ROLL      /* moment from the relative roll of bodies a and b (N m/rad) */
} mdl_conn_kind;

/* The connector's complex dynamic stiffness at angular frequency w > 0:
 *   k_dyn(w) = k + j*k*eta + j*w*c D(w) + c_frac*(j*w)^alpha
 * Terms whose parameter index is -1 are absent.  The damper's
 * log-frequency shape D(w) = exp((s1 + j p1) u + (s2 + j p2) u^2) (1
 * without) scales it (s) and turns its phase (p) smoothly across the band
 * shape_band_hz: u = U tanh(ln(w/w_m)/U) with w_m the band's geometric
 * middle and U its half-width in ln w, so it levels off beyond the band
 * (docs/model.md "Damping laws").  For a rotational connector the same law
 * holds per radian. */
typedef struct {
    char name[MDL_NAME_MAX];  /* e.g. "joint_lf1", "ground_lf1", "pedicel" */
    char leg[8];              /* leg it belongs to ("lf1"), "" if none */
    mdl_conn_kind kind;
    mdl_anchor a, b;          /* rotational: both MDL_AT_BODY */
    int p_k;                  /* stiffness, N/m (N m/rad); required */
    int p_c;                  /* viscous damping, N s/m (N m s/rad), or -1 */
    int p_eta;                /* hysteretic loss factor, 1, or -1 */
    int p_cfrac;              /* fractional coefficient, N s^alpha/m, or -1 */
    int p_alpha;              /* fractional order 0 < alpha < 1, required with p_cfrac */
    int p_damper_slope, p_damper_curve; /* s1, s2 of D, 1, or -1 (all four or none) */
    int p_phase_slope, p_phase_curve;   /* p1, p2 of D, rad, or -1 */
    double shape_band_hz[2];  /* Hz, 0 < lo < hi, where the shapes vary (with them) */
} mdl_connector;

typedef struct mdl_desc mdl_desc;

mdl_desc *mdl_desc_create(void);
void mdl_desc_free(mdl_desc *d);

/* Append a parameter; *index receives its position.  EMA_EARG for a
 * duplicate or empty name, value outside [lo, hi] or a log-scale
 * parameter <= 0. */
ema_status mdl_desc_add_param(mdl_desc *d, const mdl_param *p, int *index, ema_error *err);

/* Append parts; *index (may be NULL) receives the part's index.  Parameter
 * and body/mass indices must already exist (EMA_EARG otherwise). */
ema_status mdl_desc_add_body(mdl_desc *d, const mdl_body *b, int *index, ema_error *err);
ema_status mdl_desc_add_mass(mdl_desc *d, const mdl_mass *m, int *index, ema_error *err);
ema_status mdl_desc_add_connector(mdl_desc *d, const mdl_connector *c, int *index,
                                  ema_error *err);

/* The plate under the spider moves as (1 + g_x*x + g_y*y) times the input
 * field (g in 1/m, parameters p_gx, p_gy, neutral value 0). */
ema_status mdl_desc_set_base_gradient(mdl_desc *d, int p_gx, int p_gy, ema_error *err);

/* And the next terms of the plate's field about the origin: it moves as
 * (1 + g_x x + g_y y + g_xx x^2 + g_xy x y + g_yy y^2) times the input
 * (1/m^2, neutral 0; a plate bending under the spider).  Needs the
 * gradient. */
ema_status mdl_desc_set_base_curvature(mdl_desc *d, int p_gxx, int p_gxy, int p_gyy,
                                       ema_error *err);

/* Nuisance geometry: a parameter (linear, neutral value 0) that moves what
 * no one measures.  The description keeps the geometry at value 0; the
 * model applies the parameters' values whenever they are set. */
typedef enum {
    MDL_GEOM_CENTRE_Y, /* body `target`'s centre of mass moves by value along y, m (its
                          points and anchors stay where they are) */
    MDL_GEOM_ANCHOR,   /* the body end (b) of connector `target` moves by value x (dx, dy),
                          m per unit (a joint along its leg) */
    MDL_GEOM_PIVOT,    /* the measured points of leg mass `target` see the leg pivot at the
                          body end of connector `joint`: a point at fraction rho of the way
                          from that joint to the claw of connector `ground` moves by
                          g + value (1 - rho) (u_J - g), u_J the body's motion at the joint
                          (0: the whole leg moves as g; 1: a rigid link pivoting at the
                          joint, g at the claw) */
    MDL_GEOM_LEVER,    /* the spring and damper of joint connector `target` act on the body
                          at a point moved from the pivot (the joint's body end after
                          MDL_GEOM_ANCHOR) towards the claw of connector `ground` by value
                          times that span; the pivot of MDL_GEOM_PIVOT stays (0: a vertical
                          joint at the pivot; 1: the leg's motion at the claw against the
                          body's rigid extension there, i.e. a rotational spring at the
                          pivot) */
    MDL_GEOM_COUPLE,   /* leg mass `target`'s DOF h is not the leg's own motion g but
                          g + value u_J, u_J the body's motion at the pivot of connector
                          `joint`: every connector end on the mass and its points see
                          h - value u_J.  A rigid link whose mass is spread along it has
                          the kinetic energy of masses at the pivot and the tip coupled by
                          a cross term; in h that cross term vanishes (value = the cross
                          term over the tip's share, 0.5 for a uniform link, 0 for a tip
                          mass) and the body's own mass and inertias take the rest */
    MDL_GEOM_CENTRE_X  /* body `target`'s centre of mass moves by value along x, m (the roll
                          axis; its points and anchors stay where they are) */
} mdl_geom_kind;

typedef struct {
    mdl_geom_kind kind;
    int param;                /* parameter index (linear, 0 = the description's geometry) */
    int target;               /* body, connector or mass index, as kind says */
    double dx, dy;            /* MDL_GEOM_ANCHOR: displacement per unit value, m */
    int joint, ground;        /* MDL_GEOM_PIVOT: connector indices; MDL_GEOM_LEVER: ground;
                                 MDL_GEOM_COUPLE: joint */
} mdl_geom;

ema_status mdl_desc_add_geom(mdl_desc *d, const mdl_geom *g, ema_error *err);

/* A factor on one connector: its spring (k, and the hysteretic k eta) times
 * the value of parameter p_k, its dampers (c, and c_frac) times that of p_c
 * (log-scale parameters, neutral 1; either may be -1).  The spider builder
 * puts one pair of factors on all the right legs' joints and one on their
 * contacts: a side that differs from the other as a whole (a bilateral
 * asymmetry) without every leg differing on its own. */
typedef struct {
    int conn;                 /* connector index */
    int p_k, p_c;             /* parameter indices, or -1 */
} mdl_scale;

/* EMA_EARG for a bad connector, a parameter that is not log-scale, both
 * -1, or a connector that already has a factor. */
ema_status mdl_desc_add_scale(mdl_desc *d, const mdl_scale *s, ema_error *err);

/* ------------------------------------------------------------------ */
/* The spider builder (paper section 3 and the extensions)             */



typedef struct {
    double m_body;              /* kg, whole body (cephalothorax + abdomen) */
    double i_pitch, i_roll;     /* kg m^2 about x and y through the centre of mass */
    double m_leg[MDL_NPAIR];    /* kg, one leg */
    double k_leg[MDL_NPAIR];    /* N/m, leg-body joint */
    double c_leg[MDL_NPAIR];    /* N s/m, leg-body joint */
    double k_ground[MDL_NPAIR]; /* N/m, claw-ground contact */
    double c_ground[MDL_NPAIR]; /* N s/m, claw-ground contact */
    double joint_xy[MDL_NLEG][2]; /* m, leg-body joints, legs A..H */
    double claw_xy[MDL_NLEG][2];  /* m, claw contacts, legs A..H */
    /* What sets the parameters' bounds (docs/model.md "Bounds"): */
    double mass_kg;             /* weighed total mass, kg; <= 0 when unknown (the
                                   bounds then allow a spider 10 times lighter or
                                   heavier than the default masses' sum) */
    double band_hz[2];          /* band of the test, Hz (20, 200) */
    double body_length_m;       /* length and width of the body, m (set from the body */
    double body_width_m;        /* points and joints by ..._set_geometry; 25 and 12 mm) */
} mdl_spider_params;

typedef enum {
    MDL_LAW_VISCOUS,    /* Kelvin-Voigt k, c */
    MDL_LAW_HYSTERETIC, /* adds eta per joint and contact, neutral 0 */
    MDL_LAW_FRACTIONAL, /* adds c_frac (neutral 0) and alpha per joint and contact */
    MDL_LAW_LOGFREQ     /* adds the dampers' log-frequency shape, one for every joint
                           and one for every contact (neutral 0) */
} mdl_law;

typedef struct {
    int body_split;     /* 1: cephalothorax and abdomen as two bodies joined at the
                           pedicel (bounce, pitch, roll springs and dampers) */
    int asymmetric;     /* 1: separate left/right parameters per leg ("k_leg_lf1");
                           0: mirrored legs tied to one ("k_leg_f1") */
    mdl_law law;        /* damping law of leg joints and ground contacts */
    int leg_segments;   /* 1 or 2 masses per leg (two: distal and proximal, knee
                           joint between them, the claw on the distal mass) */
    int base_gradient;  /* 1: adds g_x, g_y (1/m, neutral 0); 2: and g_xx, g_xy, g_yy (1/m^2,
                           neutral 0), mdl_desc_set_base_curvature */
    int geometry;       /* 1: nuisance geometry, neutral 0 (docs/model.md): y_cm (m, the
                           body's centre of mass along y), per leg pair (per leg when
                           asymmetric) s_joint_P (the joint moved inward along the leg by
                           that fraction of its span) and pivot_P (how much the leg's
                           points follow the body at the joint, mdl_geom's PIVOT) */
    int side_factors;   /* 1: the right legs' joints and contacts scaled as a side
                           (mdl_scale): side_k_joint, side_c_joint, side_k_ground,
                           side_c_ground (1, neutral 1); with mirrored legs only */
} mdl_spider_options;

/* The default parameter set: a ~3 g immature tarantula (GP-001 geometry)
 * tuned to the paper's Table 2 frequencies and damping ratios; see
 * docs/model.md and model/spider.c for how it was found. */
void mdl_spider_default_params(mdl_spider_params *p);

/* The baseline: 11-DOF, symmetric, viscous, one segment, no gradient,
 * without the nuisance geometry (geometry = 0). */
void mdl_spider_default_options(mdl_spider_options *o);

/* Joints from the proximal points *5 and claws from the claw rows A0..H0
 * of a points.csv, given as names and coordinates in METRES; the body's
 * length and width from the extent of the body points K*, L* and the
 * joints.  Points that are absent leave the defaults; EMA_EARG for a bad
 * argument. */
ema_status mdl_spider_params_set_geometry(mdl_spider_params *p, int npoint,
                                          const char *const *names, const double *x_m,
                                          const double *y_m, ema_error *err);

/* The description for params and options.  Parameter names (symmetric):
 *   m_body i_pitch i_roll, m_leg_P k_leg_P c_leg_P k_ground_P c_ground_P
 *   for P in f1 f2 r2 r1 (asymmetric: P = lr1 .. rr1);
 *   hysteretic: eta_leg_P eta_ground_P; fractional: cf_leg_P cf_ground_P
 *   alpha_leg_P alpha_ground_P;  body split: m_ceph m_abd i_pitch_ceph
 *   i_pitch_abd i_roll_ceph i_roll_abd k_ped c_ped kp_ped cp_ped kr_ped
 *   cr_ped (the split parameters replace m_body, i_pitch, i_roll; the
 *   defaults keep the total mass, centre and inertias of the one body);
 *   two segments: m_dist_P k_knee_P c_knee_P (m_leg_P is then the
 *   proximal mass); gradient: g_x g_y.
 * DOF order: body bounce, pitch, roll (split: ceph then abd), then the leg
 * masses, legs A..H (two segments: proximal then distal per leg). */
mdl_desc *mdl_spider_desc(const mdl_spider_params *p, const mdl_spider_options *o,
                          ema_error *err);

/* ------------------------------------------------------------------ */
/* The compiled model                                                  */

typedef struct mdl_model mdl_model;

/* Compile a description (copied; d stays the caller's) into *out.  EMA_EARG
 * when the description is inconsistent (no DOF, a connector to nothing);
 * *out is NULL on failure. */
ema_status mdl_create(const mdl_desc *d, mdl_model **out, ema_error *err);
ema_status mdl_copy(const mdl_model *m, mdl_model **out, ema_error *err);
void mdl_free(mdl_model *m);

/* Convenience: mdl_spider_desc + mdl_create. */
ema_status mdl_spider_create(const mdl_spider_params *p, const mdl_spider_options *o,
                             mdl_model **out, ema_error *err);

/* DOFs: count and names ("body_bounce", "body_pitch", "body_roll",
 * "leg_lf1", ...; split: "ceph_bounce" ..., "abd_bounce" ...). */
int mdl_ndof(const mdl_model *m);
const char *mdl_dof_name(const mdl_model *m, int i);
/* Index of a DOF by name, -1 if absent. */
int mdl_dof_find(const mdl_model *m, const char *name);

/* The parameter vector. */
int mdl_nparam(const mdl_model *m);
const mdl_param *mdl_param_info(const mdl_model *m, int i);
int mdl_param_find(const mdl_model *m, const char *name); /* -1 if absent */
/* 1 when parameter i is nuisance geometry (mdl_geom), else 0. */
int mdl_param_is_geometry(const mdl_model *m, int i);
/* The parameter with role r (part, quantity, motion, pair, leg all equal),
 * -1 if absent. */
int mdl_param_find_role(const mdl_model *m, const mdl_role *r);
/* A role from its parts (pair and leg -1 when not a leg parameter). */
mdl_role mdl_role_make(mdl_part_role part, mdl_quantity q, unsigned motion, int pair, int leg);
/* The role the spider builder's naming gives name (MDL_ROLE_OTHER when the
 * name is not one of its). */
mdl_role mdl_role_of_name(const char *name);
/* "k_leg_f1"-style text of a role for messages ("joint stiffness, pair f1"). */
const char *mdl_role_text(const mdl_role *r, char *buf, int n);
double mdl_param_get(const mdl_model *m, int i);
/* Set one value; EMA_ERANGE when not finite or (log_scale) <= 0.  Bounds
 * are advisory for fitters and not enforced here. */
ema_status mdl_param_set(mdl_model *m, int i, double value, ema_error *err);
/* values: [nparam], SI. */
void mdl_params_get(const mdl_model *m, double *values);
ema_status mdl_params_set(mdl_model *m, const double *values, ema_error *err);
/* Copy every parameter whose name also exists in src (extending a
 * calibrated baseline); returns how many were copied. */
int mdl_params_copy_by_name(mdl_model *dst, const mdl_model *src);

/* Total mass of the spider, kg: every body and point mass. */
double mdl_total_mass(const mdl_model *m);

/* 1 when some connector has a frequency-dependent law (eta, c_frac, shapes). */
int mdl_is_frequency_dependent(const mdl_model *m);

/* Parts, for studies that move geometry (leg angle and span). */
int mdl_nconnector(const mdl_model *m);
const mdl_connector *mdl_connector_info(const mdl_model *m, int i);
int mdl_connector_find(const mdl_model *m, const char *name); /* -1 if absent */
/* Move an anchor (end 0 = a, 1 = b) of connector i; only x_m, y_m change. */
ema_status mdl_connector_move(mdl_model *m, int i, int end, double x_m, double y_m,
                              ema_error *err);
/* Ground contacts: connectors with an anchor on the ground, in the order
 * of the description (the spider builder: legs A..H). */
int mdl_nground(const mdl_model *m);
/* Ground contact index of a leg ("lf1" or "D"), -1 if absent. */
int mdl_ground_find(const mdl_model *m, const char *leg);

/* ------------------------------------------------------------------ */
/* Measurement points                                                  */

typedef struct {
    char name[8];   /* "A1".."H5" (up to "H9": 6-9 sit where 5 does), "K0".., "L0".. */
    char part[16];  /* "leg", "cephalothorax", "abdomen" */
    double x_m, y_m;
} mdl_point;

/* Build the point->DOF mapping T ([npoint][ndof], real) so that point
 * displacements = T q.  Claw rows are rejected (they carry no record);
 * EMA_EMISSING when a point has no body or leg mass to sit on. */
ema_status mdl_set_points(mdl_model *m, int npoint, const mdl_point *pts, ema_error *err);
int mdl_npoint(const mdl_model *m);
/* T: [npoint][ndof], m/m and m/rad; NULL before mdl_set_points. */
const double *mdl_point_map(const mdl_model *m);

/* ------------------------------------------------------------------ */
/* Complex modes                                                       */

typedef struct {
    double complex lambda; /* eigenvalue, rad/s, Im > 0 */
    double f_hz;           /* |lambda| / 2 pi */
    double zeta;           /* -Re lambda / |lambda| */
} mdl_mode;

/* The full first-order spectrum of the pencil (-B, A) (docs/algorithms.md 6)
 * with the connector laws evaluated at omega_law (rad/s, > 0; ignored by
 * viscous models).  All 2N eigenvalues; *neig receives their count (2N).
 * Every DOF needs a positive mass or inertia (EMA_ERANGE otherwise).
 *   lam: [2*ndof] complex, rad/s
 *   phi: [2*ndof][ndof] complex, A-normalised (phi^T (2 lam M + C) phi = 1)
 * Either buffer may be NULL.  EMA_ENUMERIC if LAPACK fails or an
 * eigenvalue has Re > 0 (an assembly fault). */
ema_status mdl_eig(mdl_model *m, double omega_law, int *neig, double complex *lam,
                   double complex *phi, ema_error *err);

/* The oscillating modes (Im lambda > 0), sorted by f_hz.  Viscous models:
 * one dggev.  Frequency-dependent models: one dggev with the laws at 60 Hz,
 * then each mode is iterated (Newton step on lambda, inverse iteration on
 * the shape) with the laws evaluated at the mode's own Im lambda, until
 * lambda changes by less than 1e-10 relative (EMA_ENUMERIC when neither 30
 * Newton steps nor 60 plain ones settle); the result is an eigenpair of
 * mdl_eig(m, Im lambda).  Overdamped
 * modes are not listed: real eigenvalues of the first spectrum, and modes
 * whose iteration walks down to the real axis (no oscillating solution at
 * their own frequency, as a fractional damper of low order allows;
 * counted by mdl_modes_overdamped).  Two starts that iterate onto one mode
 * give it once (mdl_modes_merged).  *nmode <= ndof.
 *   modes:     [ndof]
 *   shape_dof: [ndof][ndof] complex, mode r at [r][.], A-normalised, or NULL
 *   shape_pt:  [ndof][npoint] complex, T * shape_dof, or NULL (EMA_EARG
 *              before mdl_set_points) */
ema_status mdl_modes(mdl_model *m, int *nmode, mdl_mode *modes, double complex *shape_dof,
                     double complex *shape_pt, ema_error *err);

/* The number of modes the last mdl_modes call left out because their
 * frequency-dependent iteration found them overdamped at their own
 * frequency (0 for viscous models and before any call). */
int mdl_modes_overdamped(const mdl_model *m);
/* The number of starting modes of the last mdl_modes call whose iteration
 * ended on a mode another start had reached, with Newton steps and again
 * with plain ones (listed once, from the start nearer to it; the other
 * start's mode, if any, is not listed). */
int mdl_modes_merged(const mdl_model *m);

/* ------------------------------------------------------------------ */
/* Transmissibilities                                                  */

typedef enum {
    MDL_IN_UNIFORM,      /* the same motion under every claw (the modal test) */
    MDL_IN_SINGLE,       /* only ground contact `ground` moves */
    MDL_IN_POINT_SOURCE  /* a wave from a point source (paper table 3) */
} mdl_input_kind;

typedef struct {
    mdl_input_kind kind;
    int ground;          /* MDL_IN_SINGLE: ground contact index (mdl_ground_find) */
    double r_m;          /* source distance from the origin, m */
    double alpha_rad;    /* source angle from the -y axis, anticlockwise (seen from
                            above) positive: source at r*(sin a, -cos a) */
    double v_mps;        /* wave speed, m/s */
    double beta_per_m;   /* amplitude decay, 1/m */
    int ref_ground;      /* MDL_IN_POINT_SOURCE: -1 (default) refers the outputs to the
                            plate motion at the source; a ground contact index refers
                            them to the plate motion under that contact (the paper's
                            "from leg lf1 input" in section 4.2) */
} mdl_input;

/* Uniform input (ground = -1, ref_ground = -1). */
void mdl_input_default(mdl_input *in);
/* Point source of table 3: V = 80 m/s, beta = 6.977 1/m, R = 0.2 m,
 * alpha = 10 degrees. */
void mdl_input_point_source_default(mdl_input *in);

/* Transmissibilities at f_hz[nfreq] (> 0) by a direct solve of the
 * dynamic stiffness Z(w) = K(w) - w^2 M + j w C(w) per line (zsysv, one
 * factorisation per line):
 *   t_dof: [ndof][nfreq] complex, DOF motion / reference plate motion
 *          (acceleration / acceleration), or NULL
 *   t_pt:  [npoint][nfreq] complex, the same at the measurement points
 *          (T t_dof), or NULL (needs mdl_set_points)
 * EMA_ENUMERIC if Z is singular at a line. */
ema_status mdl_transmissibility(mdl_model *m, const mdl_input *in, int nfreq,
                                const double *f_hz, double complex *t_dof,
                                double complex *t_pt, ema_error *err);

/* Assembled matrices at omega_law (for tests and sensitivities):
 *   mass, k, c: [ndof][ndof] real, SI (any may be NULL)
 *   kb, cb:     [nground][ndof]: force on each DOF per unit motion of each
 *               ground anchor (stiffness and damping parts), or NULL */
void mdl_matrices(mdl_model *m, double omega_law, double *mass, double *k, double *c,
                  double *kb, double *cb);

/* ------------------------------------------------------------------ */
/* Exact derivatives (model_deriv.c)                                   */

/* Point transmissibilities as mdl_transmissibility (t_pt, may be NULL) and
 * their derivatives with respect to parameters which[nwhich] (indices, no
 * repeats), per SI unit of each parameter:
 *   dt_pt: [npoint][nfreq][nwhich]: every parameter's derivative of one point's
 *          line side by side, as a row of a Jacobian takes them
 * Each line's factorisation serves the response and every derivative
 * (dq/dp = Z^-1 (db/dp - dZ/dp q)).  Needs mdl_set_points. */
ema_status mdl_transmissibility_deriv(mdl_model *m, const mdl_input *in, int nfreq,
                                      const double *f_hz, int nwhich, const int *which,
                                      double complex *t_pt, double complex *dt_pt,
                                      ema_error *err);

/* One line of mdl_transmissibility_lines: f its index, t [npoint] the
 * point transmissibilities, dt [npoint][nwhich] their derivatives (valid
 * during the call only). */
typedef void (*mdl_line_fn)(int f, const double complex *t, const double complex *dt,
                            void *user);

/* As mdl_transmissibility_deriv, but each line goes to fn as soon as it is
 * solved instead of into an array of all lines: a caller that turns the
 * derivatives into something else (a Jacobian's rows) need not store and
 * read back npoint x nfreq x nwhich values. */
ema_status mdl_transmissibility_lines(mdl_model *m, const mdl_input *in, int nfreq,
                                      const double *f_hz, int nwhich, const int *which,
                                      mdl_line_fn fn, void *user, ema_error *err);

/* The modes as mdl_modes (modes, shape_pt may be NULL) and their
 * derivatives with respect to parameters which[nwhich]:
 *   dlam:      [nwhich][ndof], d lambda / d p of each mode (order of modes)
 *   dshape_pt: [nwhich][ndof][npoint], or NULL: a derivative of each point
 *              shape that is exact up to a multiple of the shape itself
 *              (the change of the normalisation is left out), which is all
 *              that a scale-invariant comparison (MAC) sees.
 * Laws that depend on frequency are differentiated with their frequency
 * following the mode's Im lambda.  EMA_ENUMERIC for a repeated eigenvalue
 * (no shape derivative). */
ema_status mdl_modes_deriv(mdl_model *m, int nwhich, const int *which, int *nmode,
                           mdl_mode *modes, double complex *shape_pt, double complex *dlam,
                           double complex *dshape_pt, ema_error *err);

/* d mdl_total_mass / d parameter i (the number of parts whose mass it is). */
double mdl_total_mass_deriv(const mdl_model *m, int i);

/* ------------------------------------------------------------------ */
/* Parameter files                                                     */

/* The model as JSON (json_t) for files that embed it: model_json.h. */

/* Write atomically / read a model file. */
ema_status mdl_write_file(const mdl_model *m, const char *path, ema_error *err);
mdl_model *mdl_read_file(const char *path, ema_error *err);

#endif
