/* diag_locate.c - where the calibrated baseline fails (its held-out
 * misfit per mode, per group of points and per frequency range) and
 * model-free patterns of the identified shapes and measured FRFs (rigidity
 * of the body points, left-right differences, spread along each leg, roll
 * content, the trend of the damping error with frequency).
 */
#include "diag_impl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- model-free patterns of the identified shapes ----------------------- */

/* Least-squares rigid plane w + y phi + x theta through points idx[n] of
 * shape v; returns the relative residual |v - fit| / |v| and the three
 * complex coefficients. */
static double rigid_fit(const fit_inputs *in, const double complex *v, const int *idx, int n,
                        double complex coef[3])
{
    double A[3][3] = {{0}};
    double complex b[3] = {0};
    double vv = 0;
    for (int i = 0; i < n; i++) {
        const mdl_point *p = &in->points[idx[i]];
        double row[3] = {1, p->y_m, p->x_m};
        for (int a = 0; a < 3; a++) {
            for (int c = 0; c < 3; c++)
                A[a][c] += row[a] * row[c];
            b[a] += row[a] * v[idx[i]];
        }
        vv += creal(v[idx[i]] * conj(v[idx[i]]));
    }
    /* Cramer's rule on the 3x3 normal equations (real matrix, complex rhs) */
    double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) -
                 A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                 A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    if (fabs(det) < 1e-30 || vv <= 0) {
        coef[0] = coef[1] = coef[2] = 0;
        return 0;
    }
    for (int c = 0; c < 3; c++) {
        double complex M[3][3];
        for (int a = 0; a < 3; a++)
            for (int e = 0; e < 3; e++)
                M[a][e] = e == c ? b[a] : A[a][e];
        coef[c] = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
                   M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                   M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) /
                  det;
    }
    double rr = 0;
    for (int i = 0; i < n; i++) {
        const mdl_point *p = &in->points[idx[i]];
        double complex f = coef[0] + coef[1] * p->y_m + coef[2] * p->x_m;
        double complex d = v[idx[i]] - f;
        rr += creal(d * conj(d));
    }
    return sqrt(rr / vv);
}

static int mirror_of(const fit_inputs *in, int o)
{
    for (int i = 0; i < in->npoint; i++)
        if (fabs(in->points[i].x_m + in->points[o].x_m) < 1.5e-3 &&
            fabs(in->points[i].y_m - in->points[o].y_m) < 1.5e-3 && i != o)
            return i;
    return -1;
}

/* Leg letter A..H of a point, -1 for body points; its number 1..5 in *n. */
static int leg_of(const mdl_point *p, int *n)
{
    if (strcmp(p->part, "leg") || p->name[0] < 'A' || p->name[0] > 'H')
        return -1;
    *n = atoi(p->name + 1);
    return p->name[0] - 'A';
}

/* Mean weighted log misfit between two measured FRF sets of points a, b. */
static double pair_misfit(const fit_inputs *in, const fit_calib_params *cp, int a, int b)
{
    size_t nf = (size_t)in->nfreq;
    double s = 0, ws = 0;
    for (size_t k = 0; k < nf; k++) {
        double w = fit_coherence_weight(fmin(in->coh[(size_t)a * nf + k], in->coh[(size_t)b * nf + k]),
                                        cp->coh_max);
        s += w * fit_log_misfit2(in->H[(size_t)a * nf + k], in->H[(size_t)b * nf + k]);
        ws += w;
    }
    return ws > 0 ? s / ws : 0;
}

/* The rigid-body, roll and pitch content of shape v over the body points. */
static void body_pattern(const fit_inputs *in, const double complex *v, diag_shape_pattern *sp)
{
    int body[64], nb = 0, ceph[32], nc = 0, abd[32], na = 0;
    for (int o = 0; o < in->npoint && nb < 64; o++) {
        if (!strcmp(in->points[o].part, "cephalothorax") && nc < 32)
            ceph[nc++] = o, body[nb++] = o;
        else if (!strcmp(in->points[o].part, "abdomen") && na < 32)
            abd[na++] = o, body[nb++] = o;
    }
    sp->has_body = nb >= 4;
    if (!sp->has_body)
        return;
    double complex cf[3], cc[3], ca[3];
    double rj = rigid_fit(in, v, body, nb, cf);
    double rc = nc >= 3 ? rigid_fit(in, v, ceph, nc, cc) : 0;
    double ra = na >= 3 ? rigid_fit(in, v, abd, na, ca) : 0;
    sp->body_rigid = rj;
    sp->ceph_abd_separate = sqrt(0.5 * (rc * rc + ra * ra));
    /* roll content: |theta| x half-width against bounce and pitch over the body */
    double L = 0.005;
    double wr = cabs(cf[2]) * L, wb = cabs(cf[0]), wp = cabs(cf[1]) * L;
    sp->roll_fraction = (wr + wb + wp) > 0 ? wr / (wr + wb + wp) : 0;
    sp->pitch_fraction = (wr + wb + wp) > 0 ? wp / (wr + wb + wp) : 0;
}

/* The model-free patterns of one identified shape v. */
static void shape_pattern(const fit_inputs *in, const double complex *v, diag_shape_pattern *sp)
{
    body_pattern(in, v, sp);
    /* left-right difference of the shape over mirrored pairs */
    double dn = 0, nn = 0;
    for (int o = 0; o < in->npoint; o++) {
        int m = mirror_of(in, o);
        if (m < 0 || in->points[o].x_m >= 0)
            continue;
        double complex d = v[o] - v[m];
        dn += creal(d * conj(d));
        nn += 0.5 * (creal(v[o] * conj(v[o])) + creal(v[m] * conj(v[m])));
    }
    sp->left_right = nn > 0 ? sqrt(dn / nn) : 0;
    /* spread along each leg: how far the five points are from moving as one */
    double spr = 0, sn = 0;
    for (int leg = 0; leg < 8; leg++) {
        double complex mean = 0;
        int cnt = 0, idx[8];
        for (int o = 0; o < in->npoint && cnt < 8; o++) {
            int n;
            if (leg_of(&in->points[o], &n) == leg)
                idx[cnt++] = o, mean += v[o];
        }
        if (cnt < 2)
            continue;
        mean /= cnt;
        for (int k = 0; k < cnt; k++) {
            double complex d = v[idx[k]] - mean;
            spr += creal(d * conj(d));
            sn += creal(v[idx[k]] * conj(v[idx[k]]));
        }
    }
    sp->along_leg_spread = sn > 0 ? sqrt(spr / sn) : 0;
}

double diag_along_leg_spread_max(const fit_inputs *in)
{
    double top = 0;
    for (int i = 0; i < in->nmode; i++) {
        diag_shape_pattern sp;
        memset(&sp, 0, sizeof sp);
        shape_pattern(in, in->shape + (size_t)i * (size_t)in->npoint, &sp);
        top = sp.along_leg_spread > top ? sp.along_leg_spread : top;
    }
    return top;
}

void diag_find_patterns(const fit_inputs *in, const diag_split *s, const model_run *base,
                        const fit_calib_params *cp, diag_patterns *pat)
{
    memset(pat, 0, sizeof *pat);
    size_t np = (size_t)in->npoint;
    pat->nmode = in->nmode;
    for (int i = 0; i < in->nmode; i++) {
        pat->mode[i].f_hz = in->f_hz[i];
        shape_pattern(in, in->shape + (size_t)i * np, &pat->mode[i]);
    }

    /* measured FRFs: left-right and distal-proximal differences against the
     * repeat noise (ratio 1 = within noise) */
    double lr = 0, lrn = 0;
    for (int o = 0; o < in->npoint; o++) {
        int m = mirror_of(in, o);
        if (m < 0 || in->points[o].x_m >= 0 || !s->test_ok[o] || !s->test_ok[m])
            continue;
        lr += pair_misfit(in, cp, o, m);
        lrn += s->floor_pt[o] + s->floor_pt[m];
    }
    pat->frf_left_right_over_noise = lrn > 0 ? lr / lrn : 0;
    for (int leg = 0; leg < MDL_NLEG; leg++) {
        int d1 = -1, d5 = -1;
        for (int o = 0; o < in->npoint; o++) {
            int n;
            if (leg_of(&in->points[o], &n) == leg) {
                if (n == 1)
                    d1 = o;
                if (n == 5)
                    d5 = o;
            }
        }
        if (d1 < 0 || d5 < 0 || !s->test_ok[d1] || !s->test_ok[d5])
            continue;
        double fl = s->floor_pt[d1] + s->floor_pt[d5];
        pat->has_leg[leg] = 1;
        pat->leg_distal_proximal_over_noise[leg] = fl > 0 ? pair_misfit(in, cp, d1, d5) / fl : 0;
    }

    /* damping error trend with frequency (baseline, paired modes) */
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    for (int i = 0; i < in->nmode; i++)
        if (base->pr[i].accepted) {
            double x = in->f_hz[i] / 100, y = base->pr[i].zeta_err_rel;
            sx += x, sy += y, sxx += x * x, sxy += x * y, n++;
        }
    double det = n * sxx - sx * sx;
    pat->damping_slope_per_100hz = (n >= 2 && det > 0) ? (n * sxy - sx * sy) / det : 0;
}

/* --- where the baseline fails ------------------------------------------- */
typedef struct {
    const char *name;
    int (*member)(const mdl_point *p, int arg);
    int arg;
} group_def;

static int in_part(const mdl_point *p, int which)
{
    return which == 0 ? !strcmp(p->part, "cephalothorax") : !strcmp(p->part, "abdomen");
}

static int in_side(const mdl_point *p, int right)
{
    int n;
    int leg = leg_of(p, &n);
    return leg >= 0 && (right ? leg >= 4 : leg < 4);
}

static int in_leg(const mdl_point *p, int leg)
{
    int n;
    return leg_of(p, &n) == leg;
}

/* The baseline's modes against the identified ones, with why each fails. */
static void mode_failures(const fit_inputs *in, const model_run *base, diag_failures *f)
{
    f->nmode = in->nmode;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &base->pr[i];
        diag_mode_failure *o = &f->mode[i];
        o->f_hz = in->f_hz[i];
        o->paired = pr->accepted;
        o->f_err = pr->f_err_rel;
        o->zeta_err = pr->zeta_err_rel;
        o->mac = pr->mac;
        o->fails = 0;
        if (!pr->accepted)
            o->fails |= DIAG_FAIL_UNPAIRED;
        if (fabs(pr->f_err_rel) > 0.02)
            o->fails |= DIAG_FAIL_FREQ;
        if (fabs(pr->zeta_err_rel) > 0.2)
            o->fails |= DIAG_FAIL_DAMP;
        if (pr->accepted && pr->mac < 0.9)
            o->fails |= DIAG_FAIL_MAC;
    }
}

/* One group's held-out error over the noise, overall and per frequency
 * range (cells beyond twice the noise are appended to f). */
static void group_failure(const fit_inputs *in, const diag_split *s, const model_run *base,
                          const group_def *gd, diag_failures *f)
{
    size_t nf = (size_t)in->nfreq;
    double lo_hz = in->freq_hz[0], hi_hz = in->freq_hz[nf - 1];
    double e = 0, fl = 0;
    double re[DIAG_NRANGE] = {0}, rf[DIAG_NRANGE] = {0};
    int cnt = 0;
    for (int o = 0; o < in->npoint; o++) {
        if (!s->test_ok[o] || !gd->member(&in->points[o], gd->arg))
            continue;
        e += base->e_pt[o], fl += s->floor_pt[o], cnt++;
        for (size_t k = 0; k < nf; k++) {
            int r = (int)((in->freq_hz[k] - lo_hz) / (hi_hz - lo_hz + 1e-9) * DIAG_NRANGE);
            re[r] += base->e_line[(size_t)o * nf + k];
            rf[r] += s->floor_line[(size_t)o * nf + k];
        }
    }
    if (!cnt)
        return;
    diag_group *g = &f->group[f->ngroup++];
    snprintf(g->name, sizeof g->name, "%s", gd->name);
    g->points = cnt;
    g->ratio = fl > 0 ? e / fl : 0;
    g->nalong = 0;
    if (gd->member == in_leg) {
        /* distal (1) to proximal (5) */
        for (int n = 1; n <= 5; n++)
            for (int o = 0; o < in->npoint && g->nalong < DIAG_ALONG_MAX; o++) {
                int nn;
                if (s->test_ok[o] && leg_of(&in->points[o], &nn) == gd->arg && nn == n)
                    g->along[g->nalong++] = s->floor_pt[o] > 0 ? base->e_pt[o] / s->floor_pt[o] : 0;
            }
    }
    for (int r = 0; r < DIAG_NRANGE; r++)
        if (rf[r] > 0 && re[r] / rf[r] > 2) {
            diag_cell *c = &f->cell[f->ncell++];
            snprintf(c->group, sizeof c->group, "%s", gd->name);
            c->lo_hz = lo_hz + (hi_hz - lo_hz) * r / DIAG_NRANGE;
            c->hi_hz = lo_hz + (hi_hz - lo_hz) * (r + 1) / DIAG_NRANGE;
            c->ratio = re[r] / rf[r];
        }
}

void diag_locate_failures(const fit_inputs *in, const diag_split *s, const model_run *base,
                          diag_failures *f)
{
    memset(f, 0, sizeof *f);
    mode_failures(in, base, f);
    /* groups of points: held-out error over the noise floor */
    static const char *const leg_names[MDL_NLEG] = {"leg A", "leg B", "leg C", "leg D",
                                                    "leg E", "leg F", "leg G", "leg H"};
    group_def groups[DIAG_NGROUP_MAX] = {{"cephalothorax", in_part, 0},
                                         {"abdomen", in_part, 1},
                                         {"left legs", in_side, 0},
                                         {"right legs", in_side, 1}};
    int ng = 4;
    for (int l = 0; l < MDL_NLEG; l++)
        groups[ng++] = (group_def){leg_names[l], in_leg, l};
    for (int gi = 0; gi < ng; gi++)
        group_failure(in, s, base, &groups[gi], f);
}

double diag_leg_gain_share(const fit_inputs *in, const diag_split *s, const double *e_base,
                           const double *e_cand, int *leg)
{
    double tot = 0, by_leg[MDL_NLEG] = {0};
    for (int o = 0; o < in->npoint; o++) {
        if (!s->test_ok[o])
            continue;
        double g = e_base[o] - e_cand[o];
        int n, l = leg_of(&in->points[o], &n);
        tot += g;
        if (l >= 0)
            by_leg[l] += g;
    }
    *leg = -1;
    double best = 0;
    for (int l = 0; l < MDL_NLEG; l++)
        if (by_leg[l] > best)
            best = by_leg[l], *leg = l;
    return tot > 0 ? best / tot : 0;
}

int diag_contact_top(const diag_failures *f)
{
    if (!f->has_contact)
        return -1;
    const double *sh = f->contact_share, *fa = f->contact_factor;
    int top = 0;
    for (int l = 1; l < MDL_NLEG; l++)
        if (sh[l] > sh[top] * (1 + 1e-9) || (sh[l] >= sh[top] * (1 - 1e-9) && fa[l] < fa[top]))
            top = l;
    return top;
}

int diag_located_leg(const diag_failures *f, double min_share, double max_factor)
{
    int top = diag_contact_top(f);
    if (top < 0 || !(f->contact_share[top] >= min_share) || !(f->contact_factor[top] <= max_factor))
        return -1;
    return top;
}

void diag_format_factor(double factor, char *buf, size_t n)
{
    if (factor < 0.01)
        snprintf(buf, n, "< 0.01");
    else if (factor > 100)
        snprintf(buf, n, "> 100");
    else
        snprintf(buf, n, "%.2g", factor);
}

int diag_worst_part(const diag_failures *f, double *median_leg)
{
    int worst = -1, nleg = 0;
    double legs[DIAG_NGROUP_MAX];
    for (int g = 0; g < f->ngroup; g++) {
        const diag_group *gr = &f->group[g];
        size_t n = strlen(gr->name);
        /* a side is several legs, not one place */
        if (gr->points <= 0 || (n > 4 && !strcmp(gr->name + n - 4, "legs")))
            continue;
        if (!strncmp(gr->name, "leg ", 4))
            legs[nleg++] = gr->ratio;
        if (worst < 0 || gr->ratio > f->group[worst].ratio)
            worst = g;
    }
    /* insertion sort: eight legs at most */
    for (int i = 1; i < nleg; i++)
        for (int j = i; j > 0 && legs[j] < legs[j - 1]; j--) {
            double t = legs[j];
            legs[j] = legs[j - 1], legs[j - 1] = t;
        }
    *median_leg = nleg == 0 ? NAN
                  : nleg % 2 ? legs[nleg / 2]
                             : 0.5 * (legs[nleg / 2 - 1] + legs[nleg / 2]);
    return worst;
}

/* A column kept in a span must keep more than this share of its norm once
 * the columns before it are removed (else it adds no direction). */
static const double SPAN_TOL = 1e-8;

static double dot(const double *a, const double *b, int n)
{
    double s = 0;
    for (int i = 0; i < n; i++)
        s += a[i] * b[i];
    return s;
}

/* Remove from v [n] its parts along the k orthonormal columns of Q
 * ([k][n]); twice, which keeps it orthogonal to working precision. */
static void orth_against(const double *Q, int k, int n, double *v)
{
    for (int pass = 0; pass < 2; pass++)
        for (int j = 0; j < k; j++) {
            const double *q = Q + (size_t)j * n;
            double s = dot(q, v, n);
            for (int i = 0; i < n; i++)
                v[i] -= s * q[i];
        }
}

/* Orthogonalise v against Q's k columns and append it as column k when it
 * adds a direction; returns the new count. */
static int span_add(double *Q, int k, int n, double *v)
{
    double n0 = sqrt(dot(v, v, n));
    if (!(n0 > 0))
        return k;
    orth_against(Q, k, n, v);
    double n1 = sqrt(dot(v, v, n));
    if (!(n1 > SPAN_TOL * n0))
        return k;
    double *q = Q + (size_t)k * n;
    for (int i = 0; i < n; i++)
        q[i] = v[i] / n1;
    return k + 1;
}

/* Column i of J [n][np] into v. */
static void column(const double *J, int n, int np, int i, double *v)
{
    for (int row = 0; row < n; row++)
        v[row] = J[(size_t)row * np + i];
}

/* 1 when separate-leg parameter role ri is (a leg's share of) baseline role rb. */
static int part_of(const mdl_role *ri, const mdl_role *rb)
{
    return ri->part == rb->part && ri->quantity == rb->quantity && ri->motion == rb->motion &&
           ri->pair == rb->pair && (ri->leg == rb->leg || rb->leg < 0);
}

ema_status diag_contact_shares(const fit_inputs *in, const fit_data *d, const fit_calib_params *cp,
                               const mdl_model *base, double share[MDL_NLEG],
                               double factor[MDL_NLEG], ema_error *err)
{
    for (int l = 0; l < MDL_NLEG; l++)
        share[l] = 0, factor[l] = 1;
    mdl_model *m = NULL;
    fit_calib *c = NULL;
    double *J = NULL, *r = NULL, *Q = NULL, *v = NULL, *col = NULL;
    ema_status st = diag_separate_legs_at(in, base, &m, err);
    if (st == EMA_OK)
        st = fit_calib_create(m, d, cp, &c, err);
    if (st != EMA_OK)
        goto out;
    int n = fit_calib_nres(c), np = mdl_nparam(m), nb = mdl_nparam(base);
    J = malloc((size_t)n * np * sizeof *J);
    r = malloc((size_t)n * sizeof *r);
    Q = malloc((size_t)(nb + 2) * n * sizeof *Q);
    v = malloc((size_t)n * sizeof *v);
    col = malloc((size_t)n * sizeof *col);
    if (!J || !r || !Q || !v || !col) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the one-leg contact test");
        goto out;
    }
    if ((st = fit_calib_jacobian(c, 1, r, J, err)) != EMA_OK)
        goto out;
    /* the baseline's span: each of its parameters moves all the legs it
     * stands for at once */
    int k = 0;
    for (int j = 0; j < nb; j++) {
        const mdl_role *rb = &mdl_param_info(base, j)->role;
        memset(v, 0, (size_t)n * sizeof *v);
        for (int i = 0; i < np; i++) {
            if (!part_of(&mdl_param_info(m, i)->role, rb))
                continue;
            column(J, n, np, i, col);
            for (int row = 0; row < n; row++)
                v[row] += col[row];
        }
        k = span_add(Q, k, n, v);
    }
    /* the misfit the baseline's own directions cannot take */
    orth_against(Q, k, n, r);
    double rr = dot(r, r, n);
    static const mdl_quantity contact[2] = {MDL_Q_STIFFNESS, MDL_Q_DAMPING};
    for (int l = 0; l < MDL_NLEG && rr > 0; l++) {
        int kk = k;
        for (int q = 0; q < 2; q++) {
            mdl_role rl = mdl_role_make(MDL_ROLE_GROUND, contact[q], MDL_DOF_BOUNCE, mdl_leg_pair[l], l);
            int i = mdl_param_find_role(m, &rl);
            if (i < 0)
                continue;
            column(J, n, np, i, v);
            if (q == 0) {
                /* the spring's own step in ln k: r + J dk = min over dk, with J
                 * per ln k and the baseline's span removed */
                double kv = mdl_param_get(m, i);
                for (int row = 0; row < n; row++)
                    col[row] = v[row] * kv;
                orth_against(Q, k, n, col);
                double uu = dot(col, col, n);
                if (uu > 0) {
                    /* the step stops at the spring's physical range: a spring
                     * the data barely move asks for a step beyond any range
                     * (an overflow, not a factor) */
                    const mdl_param *pi = mdl_param_info(m, i);
                    double step = -dot(col, r, n) / uu;
                    step = fmin(fmax(step, log(pi->lo / kv)), log(pi->hi / kv));
                    factor[l] = exp(step);
                }
            }
            kk = span_add(Q, kk, n, v);
        }
        double drop = 0;
        for (int j = k; j < kk; j++) {
            double s = dot(Q + (size_t)j * n, r, n);
            drop += s * s;
        }
        share[l] = drop / rr;
    }
out:
    free(J), free(r), free(Q), free(v), free(col);
    fit_calib_free(c);
    mdl_free(m);
    return st;
}
