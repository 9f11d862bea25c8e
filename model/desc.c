/* desc.c - building a model description from parts and parameters. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model_impl.h"

const char *const mdl_leg_names[MDL_NLEG] = {"lr1", "lr2", "lf2", "lf1",
                                             "rf1", "rf2", "rr2", "rr1"};

int mdl_leg_index(const char *s)
{
    if (!s)
        return -1;
    if (s[0] >= 'A' && s[0] <= 'H' && s[1] == '\0')
        return s[0] - 'A';
    for (int i = 0; i < MDL_NLEG; i++)
        if (!strcmp(s, mdl_leg_names[i]))
            return i;
    return -1;
}

mdl_desc *mdl_desc_create(void)
{
    mdl_desc *d = calloc(1, sizeof *d);
    if (d)
        d->p_gx = d->p_gy = d->p_gxx = d->p_gxy = d->p_gyy = -1;
    return d;
}

void mdl_desc_clear(mdl_desc *d)
{
    free(d->param);
    free(d->body);
    free(d->mass);
    free(d->conn);
    free(d->geom);
    free(d->scale);
    memset(d, 0, sizeof *d);
    d->p_gx = d->p_gy = d->p_gxx = d->p_gxy = d->p_gyy = -1;
}

void mdl_desc_free(mdl_desc *d)
{
    if (!d)
        return;
    mdl_desc_clear(d);
    free(d);
}

/* Grow *arr (elements of size sz) so that one more fits. */
static int grow(void **arr, int *cap, int n, size_t sz)
{
    if (n < *cap)
        return 0;
    int nc = *cap ? 2 * *cap : 16;
    void *p = realloc(*arr, (size_t)nc * sz);
    if (!p)
        return -1;
    *arr = p;
    *cap = nc;
    return 0;
}

static void *dup_array(const void *src, int n, size_t sz)
{
    if (n == 0)
        return NULL;
    void *p = malloc((size_t)n * sz);
    if (p)
        memcpy(p, src, (size_t)n * sz);
    return p;
}

ema_status mdl_desc_copy_into(mdl_desc *dst, const mdl_desc *src, ema_error *err)
{
    memset(dst, 0, sizeof *dst);
    dst->nparam = dst->cap_param = src->nparam;
    dst->nbody = dst->cap_body = src->nbody;
    dst->nmass = dst->cap_mass = src->nmass;
    dst->nconn = dst->cap_conn = src->nconn;
    dst->p_gx = src->p_gx;
    dst->p_gy = src->p_gy;
    dst->p_gxx = src->p_gxx;
    dst->p_gxy = src->p_gxy;
    dst->p_gyy = src->p_gyy;
    dst->param = dup_array(src->param, src->nparam, sizeof *src->param);
    dst->body = dup_array(src->body, src->nbody, sizeof *src->body);
    dst->mass = dup_array(src->mass, src->nmass, sizeof *src->mass);
    dst->conn = dup_array(src->conn, src->nconn, sizeof *src->conn);
    dst->ngeom = dst->cap_geom = src->ngeom;
    dst->geom = dup_array(src->geom, src->ngeom, sizeof *src->geom);
    dst->nscale = dst->cap_scale = src->nscale;
    dst->scale = dup_array(src->scale, src->nscale, sizeof *src->scale);
    if ((src->nparam && !dst->param) || (src->nbody && !dst->body) ||
        (src->nmass && !dst->mass) || (src->nconn && !dst->conn) || (src->ngeom && !dst->geom) ||
        (src->nscale && !dst->scale)) {
        mdl_desc_clear(dst);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory copying a model");
    }
    return EMA_OK;
}

static int param_ok(const mdl_desc *d, int i)
{
    return i >= 0 && i < d->nparam;
}

ema_status mdl_desc_add_param(mdl_desc *d, const mdl_param *p, int *index, ema_error *err)
{
    if (!p->name[0] || memchr(p->name, '\0', MDL_NAME_MAX) == NULL)
        return ema_error_set(err, EMA_EARG, NULL, 0, "parameter without a name");
    for (int i = 0; i < d->nparam; i++)
        if (!strcmp(d->param[i].name, p->name))
            return ema_error_set(err, EMA_EARG, NULL, 0, "parameter %s defined twice",
                                 p->name);
    if (!isfinite(p->value) || !isfinite(p->lo) || !isfinite(p->hi) || p->lo > p->hi)
        return ema_error_set(err, EMA_ERANGE, NULL, 0,
                             "parameter %s: value and bounds must be finite with lo <= hi",
                             p->name);
    if (p->log_scale && (p->value <= 0 || p->lo <= 0))
        return ema_error_set(err, EMA_ERANGE, NULL, 0,
                             "parameter %s must be positive (value %g, lo %g)", p->name,
                             p->value, p->lo);
    if (grow((void **)&d->param, &d->cap_param, d->nparam, sizeof *d->param))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->param[d->nparam] = *p;
    d->param[d->nparam].role = mdl_role_of_name(p->name);
    if (index)
        *index = d->nparam;
    d->nparam++;
    return EMA_OK;
}

ema_status mdl_desc_add_body(mdl_desc *d, const mdl_body *b, int *index, ema_error *err)
{
    if (!(b->dofs & MDL_DOF_BOUNCE) || (b->dofs & ~7u))
        return ema_error_set(err, EMA_EARG, NULL, 0, "body %s: needs bounce, dofs mask %u",
                             b->name, b->dofs);
    if (!param_ok(d, b->p_m) || ((b->dofs & MDL_DOF_PITCH) && !param_ok(d, b->p_ix)) ||
        ((b->dofs & MDL_DOF_ROLL) && !param_ok(d, b->p_iy)))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "body %s: mass or inertia parameter missing", b->name);
    if (!isfinite(b->x_m) || !isfinite(b->y_m))
        return ema_error_set(err, EMA_ERANGE, NULL, 0, "body %s: bad centre", b->name);
    if (grow((void **)&d->body, &d->cap_body, d->nbody, sizeof *d->body))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->body[d->nbody] = *b;
    if (!(b->dofs & MDL_DOF_PITCH))
        d->body[d->nbody].p_ix = -1;
    if (!(b->dofs & MDL_DOF_ROLL))
        d->body[d->nbody].p_iy = -1;
    if (index)
        *index = d->nbody;
    d->nbody++;
    return EMA_OK;
}

ema_status mdl_desc_add_mass(mdl_desc *d, const mdl_mass *ms, int *index, ema_error *err)
{
    if (!param_ok(d, ms->p_m))
        return ema_error_set(err, EMA_EARG, NULL, 0, "mass %s: mass parameter missing",
                             ms->name);
    if (ms->leg[0] && (mdl_leg_index(ms->leg) < 0 || ms->pt_lo < 1 || ms->pt_hi > 5 ||
                       ms->pt_lo > ms->pt_hi))
        return ema_error_set(err, EMA_EARG, NULL, 0, "mass %s: bad leg %s or points %d..%d",
                             ms->name, ms->leg, ms->pt_lo, ms->pt_hi);
    if (grow((void **)&d->mass, &d->cap_mass, d->nmass, sizeof *d->mass))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->mass[d->nmass] = *ms;
    if (index)
        *index = d->nmass;
    d->nmass++;
    return EMA_OK;
}

static int anchor_ok(const mdl_desc *d, const mdl_anchor *a)
{
    switch (a->kind) {
    case MDL_AT_GROUND:
        return isfinite(a->x_m) && isfinite(a->y_m);
    case MDL_AT_BODY:
        return a->index >= 0 && a->index < d->nbody && isfinite(a->x_m) && isfinite(a->y_m);
    case MDL_AT_MASS:
        return a->index >= 0 && a->index < d->nmass;
    }
    return 0;
}

/* The damper's log-frequency shape: all four parameters or none; with
 * them a damper to shape and a band to vary across. */
static int shape_ok(const mdl_desc *d, const mdl_connector *c)
{
    const int q[4] = {c->p_phase_slope, c->p_phase_curve, c->p_damper_slope,
                      c->p_damper_curve};
    int n = 0;
    for (int i = 0; i < 4; i++) {
        if (q[i] == -1)
            continue;
        if (!param_ok(d, q[i]))
            return 0;
        n++;
    }
    if (n == 0)
        return 1;
    double lo = c->shape_band_hz[0], hi = c->shape_band_hz[1];
    return n == 4 && c->p_c != -1 && isfinite(lo) && isfinite(hi) && lo > 0 && hi > lo;
}

ema_status mdl_desc_add_connector(mdl_desc *d, const mdl_connector *c, int *index,
                                  ema_error *err)
{
    if (!anchor_ok(d, &c->a) || !anchor_ok(d, &c->b))
        return ema_error_set(err, EMA_EARG, NULL, 0, "connector %s: bad anchor", c->name);
    if (c->a.kind == MDL_AT_GROUND && c->b.kind == MDL_AT_GROUND)
        return ema_error_set(err, EMA_EARG, NULL, 0, "connector %s: ground to ground",
                             c->name);
    if (c->kind != MDL_CONN_VERTICAL) {
        if (c->kind != MDL_CONN_PITCH && c->kind != MDL_CONN_ROLL)
            return ema_error_set(err, EMA_EARG, NULL, 0, "connector %s: bad kind", c->name);
        unsigned need = c->kind == MDL_CONN_PITCH ? MDL_DOF_PITCH : MDL_DOF_ROLL;
        if (c->a.kind != MDL_AT_BODY || c->b.kind != MDL_AT_BODY ||
            !(d->body[c->a.index].dofs & need) || !(d->body[c->b.index].dofs & need))
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "connector %s: a rotational connector joins two bodies "
                                 "that have that rotation",
                                 c->name);
    }
    if (!param_ok(d, c->p_k) || (c->p_c != -1 && !param_ok(d, c->p_c)) ||
        (c->p_eta != -1 && !param_ok(d, c->p_eta)) ||
        (c->p_cfrac != -1 && (!param_ok(d, c->p_cfrac) || !param_ok(d, c->p_alpha))) ||
        (c->p_cfrac == -1 && c->p_alpha != -1))
        return ema_error_set(err, EMA_EARG, NULL, 0, "connector %s: bad law parameters",
                             c->name);
    if (!shape_ok(d, c))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "connector %s: a log-frequency shape needs all four of its "
                             "parameters, a damper and a band 0 < lo < hi Hz",
                             c->name);
    if (c->leg[0] && mdl_leg_index(c->leg) < 0)
        return ema_error_set(err, EMA_EARG, NULL, 0, "connector %s: unknown leg %s", c->name,
                             c->leg);
    if (grow((void **)&d->conn, &d->cap_conn, d->nconn, sizeof *d->conn))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->conn[d->nconn] = *c;
    if (index)
        *index = d->nconn;
    d->nconn++;
    return EMA_OK;
}

ema_status mdl_desc_add_geom(mdl_desc *d, const mdl_geom *g, ema_error *err)
{
    int ok = param_ok(d, g->param) && !d->param[g->param].log_scale;
    switch (g->kind) {
    case MDL_GEOM_CENTRE_Y:
    case MDL_GEOM_CENTRE_X:
        ok = ok && g->target >= 0 && g->target < d->nbody;
        break;
    case MDL_GEOM_ANCHOR:
        ok = ok && g->target >= 0 && g->target < d->nconn &&
             d->conn[g->target].b.kind == MDL_AT_BODY && isfinite(g->dx) && isfinite(g->dy);
        break;
    case MDL_GEOM_PIVOT:
        ok = ok && g->target >= 0 && g->target < d->nmass && g->joint >= 0 &&
             g->joint < d->nconn && g->ground >= 0 && g->ground < d->nconn &&
             d->conn[g->joint].b.kind == MDL_AT_BODY &&
             d->conn[g->ground].b.kind == MDL_AT_GROUND;
        break;
    case MDL_GEOM_COUPLE:
        ok = ok && g->target >= 0 && g->target < d->nmass && g->joint >= 0 &&
             g->joint < d->nconn && d->conn[g->joint].b.kind == MDL_AT_BODY;
        break;
    case MDL_GEOM_LEVER:
        ok = ok && g->target >= 0 && g->target < d->nconn && g->ground >= 0 &&
             g->ground < d->nconn && d->conn[g->target].b.kind == MDL_AT_BODY &&
             d->conn[g->ground].b.kind == MDL_AT_GROUND;
        break;
    default:
        ok = 0;
    }
    if (!ok)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "geometry %d: bad kind, parameter (linear) or target", d->ngeom);
    if (grow((void **)&d->geom, &d->cap_geom, d->ngeom, sizeof *d->geom))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->geom[d->ngeom++] = *g;
    return EMA_OK;
}

ema_status mdl_desc_add_scale(mdl_desc *d, const mdl_scale *s, ema_error *err)
{
    int ok = s->conn >= 0 && s->conn < d->nconn && (s->p_k >= 0 || s->p_c >= 0);
    const int pp[2] = {s->p_k, s->p_c};
    for (int k = 0; k < 2 && ok; k++)
        ok = pp[k] == -1 || (param_ok(d, pp[k]) && d->param[pp[k]].log_scale);
    for (int i = 0; i < d->nscale && ok; i++)
        ok = d->scale[i].conn != s->conn;
    if (!ok)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "factor %d: bad connector, parameter (log-scale) or a second "
                             "factor on one connector", d->nscale);
    if (grow((void **)&d->scale, &d->cap_scale, d->nscale, sizeof *d->scale))
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    d->scale[d->nscale++] = *s;
    return EMA_OK;
}

ema_status mdl_desc_set_base_gradient(mdl_desc *d, int p_gx, int p_gy, ema_error *err)
{
    if (!param_ok(d, p_gx) || !param_ok(d, p_gy))
        return ema_error_set(err, EMA_EARG, NULL, 0, "base gradient: bad parameters");
    d->p_gx = p_gx;
    d->p_gy = p_gy;
    return EMA_OK;
}

ema_status mdl_desc_set_base_curvature(mdl_desc *d, int p_gxx, int p_gxy, int p_gyy,
                                       ema_error *err)
{
    if (d->p_gx < 0 || !param_ok(d, p_gxx) || !param_ok(d, p_gxy) || !param_ok(d, p_gyy))
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "base curvature: bad parameters or no base gradient");
    d->p_gxx = p_gxx;
    d->p_gxy = p_gxy;
    d->p_gyy = p_gyy;
    return EMA_OK;
}
