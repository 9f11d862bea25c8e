/* role.c - parameter roles: what each parameter of the spider builder is
 * (part, quantity, motion, leg pair, leg), derived from the names the
 * builder gives (model/spider.c), so that no other module parses them.
 * A name outside the scheme gets MDL_ROLE_OTHER.
 */
#include <stdio.h>
#include <string.h>

#include "model_impl.h"

const char *const mdl_pair_names[MDL_NPAIR] = {"f1", "f2", "r2", "r1"};
/* legs A..H: lr1 lr2 lf2 lf1 rf1 rf2 rr2 rr1 */
const int mdl_leg_pair[MDL_NLEG] = {MDL_PAIR_R1, MDL_PAIR_R2, MDL_PAIR_F2, MDL_PAIR_F1,
                                    MDL_PAIR_F1, MDL_PAIR_F2, MDL_PAIR_R2, MDL_PAIR_R1};

typedef struct {
    const char *name;
    mdl_part_role part;
    mdl_quantity q;
    unsigned motion;
} named_role;

/* Parameters named alone. */
static const named_role single[] = {
    {"m_body", MDL_ROLE_BODY, MDL_Q_MASS, MDL_DOF_BOUNCE},
    {"i_pitch", MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_PITCH},
    {"i_roll", MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_ROLL},
    {"m_ceph", MDL_ROLE_CEPH, MDL_Q_MASS, MDL_DOF_BOUNCE},
    {"m_abd", MDL_ROLE_ABD, MDL_Q_MASS, MDL_DOF_BOUNCE},
    {"i_pitch_ceph", MDL_ROLE_CEPH, MDL_Q_INERTIA, MDL_DOF_PITCH},
    {"i_pitch_abd", MDL_ROLE_ABD, MDL_Q_INERTIA, MDL_DOF_PITCH},
    {"i_roll_ceph", MDL_ROLE_CEPH, MDL_Q_INERTIA, MDL_DOF_ROLL},
    {"i_roll_abd", MDL_ROLE_ABD, MDL_Q_INERTIA, MDL_DOF_ROLL},
    {"k_ped", MDL_ROLE_PEDICEL, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE},
    {"c_ped", MDL_ROLE_PEDICEL, MDL_Q_DAMPING, MDL_DOF_BOUNCE},
    {"kp_ped", MDL_ROLE_PEDICEL, MDL_Q_STIFFNESS, MDL_DOF_PITCH},
    {"cp_ped", MDL_ROLE_PEDICEL, MDL_Q_DAMPING, MDL_DOF_PITCH},
    {"kr_ped", MDL_ROLE_PEDICEL, MDL_Q_STIFFNESS, MDL_DOF_ROLL},
    {"cr_ped", MDL_ROLE_PEDICEL, MDL_Q_DAMPING, MDL_DOF_ROLL},
    {"g_x", MDL_ROLE_BASE, MDL_Q_GRADIENT_X, MDL_DOF_BOUNCE},
    {"g_y", MDL_ROLE_BASE, MDL_Q_GRADIENT_Y, MDL_DOF_BOUNCE},
    {"g_xx", MDL_ROLE_BASE, MDL_Q_CURVATURE_XX, MDL_DOF_BOUNCE},
    {"g_xy", MDL_ROLE_BASE, MDL_Q_CURVATURE_XY, MDL_DOF_BOUNCE},
    {"g_yy", MDL_ROLE_BASE, MDL_Q_CURVATURE_YY, MDL_DOF_BOUNCE},
    {"y_cm", MDL_ROLE_BODY, MDL_Q_CENTRE, MDL_DOF_BOUNCE},
    {"x_cm", MDL_ROLE_BODY, MDL_Q_CENTRE, MDL_DOF_ROLL},
    {"pivot", MDL_ROLE_LEG, MDL_Q_PIVOT, MDL_DOF_BOUNCE},
    {"l_joint", MDL_ROLE_JOINT, MDL_Q_LEVER, MDL_DOF_BOUNCE},
    {"kappa", MDL_ROLE_LEG, MDL_Q_COUPLING, MDL_DOF_BOUNCE},
    {"side_k_joint", MDL_ROLE_JOINT, MDL_Q_SIDE_STIFFNESS, MDL_DOF_BOUNCE},
    {"side_c_joint", MDL_ROLE_JOINT, MDL_Q_SIDE_DAMPING, MDL_DOF_BOUNCE},
    {"side_k_ground", MDL_ROLE_GROUND, MDL_Q_SIDE_STIFFNESS, MDL_DOF_BOUNCE},
    {"side_c_ground", MDL_ROLE_GROUND, MDL_Q_SIDE_DAMPING, MDL_DOF_BOUNCE},
    {"phase_slope_joint", MDL_ROLE_JOINT, MDL_Q_PHASE_SLOPE, MDL_DOF_BOUNCE},
    {"phase_curve_joint", MDL_ROLE_JOINT, MDL_Q_PHASE_CURVE, MDL_DOF_BOUNCE},
    {"damper_slope_joint", MDL_ROLE_JOINT, MDL_Q_DAMPER_SLOPE, MDL_DOF_BOUNCE},
    {"damper_curve_joint", MDL_ROLE_JOINT, MDL_Q_DAMPER_CURVE, MDL_DOF_BOUNCE},
    {"phase_slope_ground", MDL_ROLE_GROUND, MDL_Q_PHASE_SLOPE, MDL_DOF_BOUNCE},
    {"phase_curve_ground", MDL_ROLE_GROUND, MDL_Q_PHASE_CURVE, MDL_DOF_BOUNCE},
    {"damper_slope_ground", MDL_ROLE_GROUND, MDL_Q_DAMPER_SLOPE, MDL_DOF_BOUNCE},
    {"damper_curve_ground", MDL_ROLE_GROUND, MDL_Q_DAMPER_CURVE, MDL_DOF_BOUNCE},
};

/* Parameters named prefix_KEY, KEY a pair ("f1") or a leg ("lf1"). */
static const named_role keyed[] = {
    {"m_leg", MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE},
    {"k_leg", MDL_ROLE_JOINT, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE},
    {"c_leg", MDL_ROLE_JOINT, MDL_Q_DAMPING, MDL_DOF_BOUNCE},
    {"eta_leg", MDL_ROLE_JOINT, MDL_Q_LOSS_FACTOR, MDL_DOF_BOUNCE},
    {"cf_leg", MDL_ROLE_JOINT, MDL_Q_FRAC_COEFF, MDL_DOF_BOUNCE},
    {"alpha_leg", MDL_ROLE_JOINT, MDL_Q_FRAC_ORDER, MDL_DOF_BOUNCE},
    {"k_ground", MDL_ROLE_GROUND, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE},
    {"c_ground", MDL_ROLE_GROUND, MDL_Q_DAMPING, MDL_DOF_BOUNCE},
    {"eta_ground", MDL_ROLE_GROUND, MDL_Q_LOSS_FACTOR, MDL_DOF_BOUNCE},
    {"cf_ground", MDL_ROLE_GROUND, MDL_Q_FRAC_COEFF, MDL_DOF_BOUNCE},
    {"alpha_ground", MDL_ROLE_GROUND, MDL_Q_FRAC_ORDER, MDL_DOF_BOUNCE},
    {"m_dist", MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE},
    {"k_knee", MDL_ROLE_KNEE, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE},
    {"c_knee", MDL_ROLE_KNEE, MDL_Q_DAMPING, MDL_DOF_BOUNCE},
    {"s_joint", MDL_ROLE_JOINT, MDL_Q_POSITION, MDL_DOF_BOUNCE},
};

mdl_role mdl_role_make(mdl_part_role part, mdl_quantity q, unsigned motion, int pair, int leg)
{
    mdl_role r = {part, q, motion, pair, leg};
    return r;
}

mdl_role mdl_role_of_name(const char *name)
{
    for (size_t i = 0; i < sizeof single / sizeof *single; i++)
        if (!strcmp(name, single[i].name))
            return mdl_role_make(single[i].part, single[i].q, single[i].motion, -1, -1);
    for (size_t i = 0; i < sizeof keyed / sizeof *keyed; i++) {
        size_t n = strlen(keyed[i].name);
        if (strncmp(name, keyed[i].name, n) || name[n] != '_')
            continue;
        const char *key = name + n + 1;
        for (int p = 0; p < MDL_NPAIR; p++)
            if (!strcmp(key, mdl_pair_names[p]))
                return mdl_role_make(keyed[i].part, keyed[i].q, keyed[i].motion, p, -1);
        for (int l = 0; l < MDL_NLEG; l++)
            if (!strcmp(key, mdl_leg_names[l]))
                return mdl_role_make(keyed[i].part, keyed[i].q, keyed[i].motion,
                                     mdl_leg_pair[l], l);
    }
    return mdl_role_make(MDL_ROLE_OTHER, MDL_Q_OTHER, MDL_DOF_BOUNCE, -1, -1);
}

static int same_role(const mdl_role *a, const mdl_role *b)
{
    return a->part == b->part && a->quantity == b->quantity && a->motion == b->motion &&
           a->pair == b->pair && a->leg == b->leg;
}

int mdl_param_find_role(const mdl_model *m, const mdl_role *r)
{
    if (r->part == MDL_ROLE_OTHER)
        return -1;
    for (int j = 0; j < mdl_nparam(m); j++)
        if (same_role(&mdl_param_info(m, j)->role, r))
            return j;
    return -1;
}

const char *mdl_role_text(const mdl_role *r, char *buf, int n)
{
    static const char *const part[] = {"other",  "body",       "cephalothorax", "abdomen",
                                       "pedicel", "leg",       "distal leg",    "joint",
                                       "ground contact", "knee", "base"};
    static const char *const q[] = {"other",       "mass",        "inertia",
                                    "stiffness",   "damping",     "loss factor",
                                    "fractional coefficient", "fractional order",
                                    "gradient x",  "gradient y",  "curvature xx",
                                    "curvature xy", "curvature yy", "centre of mass",
                                    "position",    "pivot",       "lever",
                                    "inertia coupling", "right side's stiffness factor",
                                    "right side's damping factor", "damper phase slope",
                                    "damper phase curvature", "damper scale slope",
                                    "damper scale curvature"};
    const char *motion = r->motion == MDL_DOF_PITCH ? " (pitch)"
                         : r->motion == MDL_DOF_ROLL ? " (roll)"
                                                     : "";
    if (r->leg >= 0)
        snprintf(buf, (size_t)n, "%s %s%s, leg %s", part[r->part], q[r->quantity], motion,
                 mdl_leg_names[r->leg]);
    else if (r->pair >= 0)
        snprintf(buf, (size_t)n, "%s %s%s, pair %s", part[r->part], q[r->quantity], motion,
                 mdl_pair_names[r->pair]);
    else
        snprintf(buf, (size_t)n, "%s %s%s", part[r->part], q[r->quantity], motion);
    return buf;
}
