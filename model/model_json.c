/* model_json.c - a model (description + values, with units) to and from
 * JSON: the parameter file of `ema study --model` and the "model" object
 * that the fit stage embeds in fit.json.
 *
 * Parts refer to parameters, bodies and masses by name, so a file reads
 * like the description that made it and can be edited by hand.  The reader
 * checks every key and value and names the file and the key at fault.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "model_json.h"
#include "model_impl.h"

static const char *const format_tag = "ema-model-1";
static const char *const kind_names[3] = {"vertical", "pitch", "roll"};
static const char *const at_names[3] = {"ground", "body", "mass"};
static const char *const dof_names[3] = {"bounce", "pitch", "roll"};
static const char *const geom_names[6] = {"centre_y", "anchor", "pivot",
                                          "lever",    "couple", "centre_x"};

static json_t *pname(const mdl_desc *d, int i)
{
    return i >= 0 ? json_string(d->param[i].name) : json_null();
}

static json_t *anchor_json(const mdl_desc *d, const mdl_anchor *a, ema_json_guard *g)
{
    json_t *o = json_object();
    ema_jset(g, o, "at", json_string(at_names[a->kind]));
    if (a->kind == MDL_AT_BODY)
        ema_jset(g, o, "part", json_string(d->body[a->index].name));
    else if (a->kind == MDL_AT_MASS)
        ema_jset(g, o, "part", json_string(d->mass[a->index].name));
    if (a->kind != MDL_AT_MASS) {
        ema_jset(g, o, "x_m", ema_jreal(g, "anchor x", a->x_m));
        ema_jset(g, o, "y_m", ema_jreal(g, "anchor y", a->y_m));
    }
    return o;
}

json_t *mdl_to_json(const mdl_model *m, ema_json_guard *g)
{
    const mdl_desc *d = &m->d;
    json_t *root = json_object();
    ema_jset(g, root, "format", json_string(format_tag));
    json_t *ps = json_array();
    for (int i = 0; i < d->nparam; i++) {
        const mdl_param *p = &d->param[i];
        json_t *o = json_object();
        ema_jset(g, o, "name", json_string(p->name));
        ema_jset(g, o, "unit", json_string(p->unit));
        ema_jset(g, o, "value", ema_jreal(g, p->name, p->value));
        ema_jset(g, o, "lo", ema_jreal(g, p->name, p->lo));
        ema_jset(g, o, "hi", ema_jreal(g, p->name, p->hi));
        ema_jset(g, o, "log", json_boolean(p->log_scale));
        ema_jappend(g, ps, "ps", o);
    }
    ema_jset(g, root, "parameters", ps);
    json_t *bs = json_array();
    for (int b = 0; b < d->nbody; b++) {
        const mdl_body *bd = &d->body[b];
        json_t *o = json_object(), *dofs = json_array(), *cov = json_array();
        ema_jset(g, o, "name", json_string(bd->name));
        for (int r = 0; r < 3; r++)
            if (bd->dofs & (1u << r))
                ema_jappend(g, dofs, "dofs", json_string(dof_names[r]));
        ema_jset(g, o, "dofs", dofs);
        if (bd->covers & MDL_PART_CEPH)
            ema_jappend(g, cov, "cov", json_string("cephalothorax"));
        if (bd->covers & MDL_PART_ABD)
            ema_jappend(g, cov, "cov", json_string("abdomen"));
        ema_jset(g, o, "covers", cov);
        ema_jset(g, o, "x_m", ema_jreal(g, bd->name, bd->x_m));
        ema_jset(g, o, "y_m", ema_jreal(g, bd->name, bd->y_m));
        ema_jset(g, o, "m", pname(d, bd->p_m));
        ema_jset(g, o, "i_pitch", pname(d, bd->p_ix));
        ema_jset(g, o, "i_roll", pname(d, bd->p_iy));
        ema_jappend(g, bs, "bs", o);
    }
    ema_jset(g, root, "bodies", bs);
    json_t *ms = json_array();
    for (int i = 0; i < d->nmass; i++) {
        const mdl_mass *mm = &d->mass[i];
        json_t *o = json_object();
        ema_jset(g, o, "name", json_string(mm->name));
        ema_jset(g, o, "leg", json_string(mm->leg));
        ema_jset(g, o, "points", json_pack("[ii]", mm->pt_lo, mm->pt_hi));
        ema_jset(g, o, "x_m", ema_jreal(g, mm->name, mm->x_m));
        ema_jset(g, o, "y_m", ema_jreal(g, mm->name, mm->y_m));
        ema_jset(g, o, "m", pname(d, mm->p_m));
        ema_jappend(g, ms, "ms", o);
    }
    ema_jset(g, root, "masses", ms);
    json_t *cs = json_array();
    for (int i = 0; i < d->nconn; i++) {
        const mdl_connector *c = &d->conn[i];
        json_t *o = json_object();
        ema_jset(g, o, "name", json_string(c->name));
        ema_jset(g, o, "leg", json_string(c->leg));
        ema_jset(g, o, "kind", json_string(kind_names[c->kind]));
        ema_jset(g, o, "a", anchor_json(d, &c->a, g));
        ema_jset(g, o, "b", anchor_json(d, &c->b, g));
        ema_jset(g, o, "k", pname(d, c->p_k));
        ema_jset(g, o, "c", pname(d, c->p_c));
        ema_jset(g, o, "eta", pname(d, c->p_eta));
        ema_jset(g, o, "c_frac", pname(d, c->p_cfrac));
        ema_jset(g, o, "alpha", pname(d, c->p_alpha));
        if (c->p_phase_slope >= 0) {
            ema_jset(g, o, "phase_slope", pname(d, c->p_phase_slope));
            ema_jset(g, o, "phase_curve", pname(d, c->p_phase_curve));
            ema_jset(g, o, "damper_slope", pname(d, c->p_damper_slope));
            ema_jset(g, o, "damper_curve", pname(d, c->p_damper_curve));
            ema_jset(g, o, "shape_lo_hz", ema_jreal(g, "shape band", c->shape_band_hz[0]));
            ema_jset(g, o, "shape_hi_hz", ema_jreal(g, "shape band", c->shape_band_hz[1]));
        }
        ema_jappend(g, cs, "cs", o);
    }
    ema_jset(g, root, "connectors", cs);
    if (d->p_gx >= 0) {
        json_t *bg = json_pack("{soso}", "g_x", pname(d, d->p_gx), "g_y", pname(d, d->p_gy));
        if (bg && d->p_gxx >= 0) {
            ema_jset(g, bg, "g_xx", pname(d, d->p_gxx));
            ema_jset(g, bg, "g_xy", pname(d, d->p_gxy));
            ema_jset(g, bg, "g_yy", pname(d, d->p_gyy));
        }
        ema_jset(g, root, "base_gradient", bg);
    }
    else
        ema_jset(g, root, "base_gradient", json_null());
    json_t *gs = json_array();
    for (int k = 0; k < d->ngeom; k++) {
        const mdl_geom *ge = &d->geom[k];
        json_t *o = json_object();
        ema_jset(g, o, "kind", json_string(geom_names[ge->kind]));
        ema_jset(g, o, "parameter", pname(d, ge->param));
        if (ge->kind == MDL_GEOM_CENTRE_Y || ge->kind == MDL_GEOM_CENTRE_X) {
            ema_jset(g, o, "body", json_string(d->body[ge->target].name));
        } else if (ge->kind == MDL_GEOM_ANCHOR) {
            ema_jset(g, o, "connector", json_string(d->conn[ge->target].name));
            ema_jset(g, o, "dx_m", ema_jreal(g, "dx", ge->dx));
            ema_jset(g, o, "dy_m", ema_jreal(g, "dy", ge->dy));
        } else if (ge->kind == MDL_GEOM_LEVER) {
            ema_jset(g, o, "connector", json_string(d->conn[ge->target].name));
            ema_jset(g, o, "ground", json_string(d->conn[ge->ground].name));
        } else if (ge->kind == MDL_GEOM_COUPLE) {
            ema_jset(g, o, "mass", json_string(d->mass[ge->target].name));
            ema_jset(g, o, "joint", json_string(d->conn[ge->joint].name));
        } else {
            ema_jset(g, o, "mass", json_string(d->mass[ge->target].name));
            ema_jset(g, o, "joint", json_string(d->conn[ge->joint].name));
            ema_jset(g, o, "ground", json_string(d->conn[ge->ground].name));
        }
        ema_jappend(g, gs, "geometry", o);
    }
    ema_jset(g, root, "geometry", gs);
    json_t *ss = json_array();
    for (int k = 0; k < d->nscale; k++) {
        const mdl_scale *sc = &d->scale[k];
        json_t *o = json_object();
        ema_jset(g, o, "connector", json_string(d->conn[sc->conn].name));
        ema_jset(g, o, "k", pname(d, sc->p_k));
        ema_jset(g, o, "c", pname(d, sc->p_c));
        ema_jappend(g, ss, "factors", o);
    }
    ema_jset(g, root, "factors", ss);
    return root;
}

/* ---- reading ---- */

typedef struct {
    const char *file;
    ema_error *err;
    mdl_desc *d;
} reader;

static ema_status bad(reader *r, ema_status code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static ema_status bad(reader *r, ema_status code, const char *fmt, ...)
{
    char msg[EMA_ERROR_TEXT_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return ema_error_set(r->err, code, r->file, 0, "%s", msg);
}

static ema_status get_key(reader *r, const json_t *o, const char *key, const char *where,
                          json_t **out)
{
    char what[128];
    snprintf(what, sizeof what, "%s.%s", where, key);
    *out = json_object_get(o, key);
    if (!*out)
        return bad(r, EMA_EMISSING, "missing key %s", what);
    return EMA_OK;
}

static ema_status get_number(reader *r, const json_t *o, const char *key, const char *where,
                             double *v)
{
    json_t *j;
    ema_status st = get_key(r, o, key, where, &j);
    if (st)
        return st;
    char what[128];
    snprintf(what, sizeof what, "%s.%s", where, key);
    if (!json_is_number(j))
        return bad(r, EMA_EFORMAT, "%s: not a number", what);
    *v = json_number_value(j);
    if (!isfinite(*v))
        return bad(r, EMA_ERANGE, "%s: not finite", what);
    return EMA_OK;
}

static ema_status get_string(reader *r, const json_t *o, const char *key, const char *where,
                             char *out, size_t n)
{
    json_t *j;
    ema_status st = get_key(r, o, key, where, &j);
    if (st)
        return st;
    char what[128];
    snprintf(what, sizeof what, "%s.%s", where, key);
    if (!json_is_string(j))
        return bad(r, EMA_EFORMAT, "%s: not a string", what);
    if (strlen(json_string_value(j)) >= n)
        return bad(r, EMA_ERANGE, "%s: too long", what);
    snprintf(out, n, "%s", json_string_value(j));
    return EMA_OK;
}

/* A parameter reference: a name (required) or null (optional -> -1). */
static ema_status get_pref(reader *r, const json_t *o, const char *key, const char *where,
                           int required, int *idx)
{
    json_t *j;
    char what[128];
    snprintf(what, sizeof what, "%s.%s", where, key);
    *idx = -1;
    j = json_object_get(o, key);
    if (!j || json_is_null(j)) {
        if (required)
            return bad(r, EMA_EMISSING, "missing key %s", what);
        return EMA_OK;
    }
    if (!json_is_string(j))
        return bad(r, EMA_EFORMAT, "%s: not a parameter name", what);
    for (int i = 0; i < r->d->nparam; i++)
        if (!strcmp(r->d->param[i].name, json_string_value(j))) {
            *idx = i;
            return EMA_OK;
        }
    return bad(r, EMA_EMISSING, "%s: no parameter named %s", what, json_string_value(j));
}

static ema_status get_array(reader *r, const json_t *o, const char *key, json_t **out)
{
    ema_status st = get_key(r, o, key, "model", out);
    if (st)
        return st;
    if (!json_is_array(*out))
        return bad(r, EMA_EFORMAT, "model.%s: not an array", key);
    return EMA_OK;
}

static int find_name(const char *name, const void *arr, int n, size_t sz)
{
    for (int i = 0; i < n; i++)
        if (!strcmp((const char *)arr + (size_t)i * sz, name))
            return i;
    return -1;
}

static ema_status read_anchor(reader *r, const json_t *o, const char *where, mdl_anchor *a)
{
    char at[16], part[MDL_NAME_MAX];
    ema_status st = get_string(r, o, "at", where, at, sizeof at);
    if (st)
        return st;
    memset(a, 0, sizeof *a);
    int k = -1;
    for (int i = 0; i < 3; i++)
        if (!strcmp(at, at_names[i]))
            k = i;
    if (k < 0)
        return bad(r, EMA_EFORMAT, "%s.at: '%s' is not ground, body or mass", where, at);
    a->kind = (mdl_anchor_kind)k;
    if (a->kind != MDL_AT_GROUND) {
        if ((st = get_string(r, o, "part", where, part, sizeof part)))
            return st;
        a->index = a->kind == MDL_AT_BODY
                       ? find_name(part, r->d->body, r->d->nbody, sizeof *r->d->body)
                       : find_name(part, r->d->mass, r->d->nmass, sizeof *r->d->mass);
        if (a->index < 0)
            return bad(r, EMA_EMISSING, "%s.part: no body or mass named %s", where, part);
    }
    if (a->kind != MDL_AT_MASS) {
        if ((st = get_number(r, o, "x_m", where, &a->x_m)) ||
            (st = get_number(r, o, "y_m", where, &a->y_m)))
            return st;
    }
    return EMA_OK;
}

/* The value a parameter needs for the role it plays. */
static ema_status check_value(reader *r, int idx, const char *role, double lo, int lo_open,
                              double hi)
{
    if (idx < 0)
        return EMA_OK;
    const mdl_param *p = &r->d->param[idx];
    if ((lo_open ? p->value <= lo : p->value < lo) || p->value > hi) {
        char detail[160];
        snprintf(detail, sizeof detail, "%s = %g is not a valid %s", p->name, p->value, role);
        return bad(r, EMA_ERANGE, "parameter %s", detail);
    }
    return EMA_OK;
}

static ema_status read_desc(reader *r, const json_t *root)
{
    json_t *arr, *it;
    size_t i;
    char where[64];
    ema_status st;
    if (!json_is_object(root))
        return bad(r, EMA_EFORMAT, "a model is a JSON object");
    char fmt[32];
    if ((st = get_string(r, root, "format", "model", fmt, sizeof fmt)))
        return st;
    if (strcmp(fmt, format_tag))
        return bad(r, EMA_EFORMAT, "model.format: '%s' is not " "ema-model-1", fmt);
    if ((st = get_array(r, root, "parameters", &arr)))
        return st;
    json_array_foreach(arr, i, it) {
        mdl_param p;
        memset(&p, 0, sizeof p);
        snprintf(where, sizeof where, "parameters[%zu]", i);
        json_t *lg;
        if ((st = get_string(r, it, "name", where, p.name, sizeof p.name)) ||
            (st = get_string(r, it, "unit", where, p.unit, sizeof p.unit)) ||
            (st = get_number(r, it, "value", where, &p.value)) ||
            (st = get_number(r, it, "lo", where, &p.lo)) ||
            (st = get_number(r, it, "hi", where, &p.hi)) ||
            (st = get_key(r, it, "log", where, &lg)))
            return st;
        if (!json_is_boolean(lg))
            return bad(r, EMA_EFORMAT, "%s.log: not true or false", where);
        p.log_scale = json_is_true(lg);
        ema_error e;
        if (mdl_desc_add_param(r->d, &p, NULL, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", where, e.message);
    }
    if ((st = get_array(r, root, "bodies", &arr)))
        return st;
    json_array_foreach(arr, i, it) {
        mdl_body b;
        memset(&b, 0, sizeof b);
        snprintf(where, sizeof where, "bodies[%zu]", i);
        json_t *dofs, *cov, *v;
        size_t k;
        if ((st = get_string(r, it, "name", where, b.name, sizeof b.name)) ||
            (st = get_key(r, it, "dofs", where, &dofs)) ||
            (st = get_key(r, it, "covers", where, &cov)) ||
            (st = get_number(r, it, "x_m", where, &b.x_m)) ||
            (st = get_number(r, it, "y_m", where, &b.y_m)) ||
            (st = get_pref(r, it, "m", where, 1, &b.p_m)) ||
            (st = get_pref(r, it, "i_pitch", where, 0, &b.p_ix)) ||
            (st = get_pref(r, it, "i_roll", where, 0, &b.p_iy)))
            return st;
        if (!json_is_array(dofs) || !json_is_array(cov))
            return bad(r, EMA_EFORMAT, "%s: dofs and covers are arrays", where);
        json_array_foreach(dofs, k, v) {
            int f = -1;
            for (int q = 0; q < 3; q++)
                if (json_is_string(v) && !strcmp(json_string_value(v), dof_names[q]))
                    f = q;
            if (f < 0)
                return bad(r, EMA_EFORMAT, "%s.dofs: bounce, pitch or roll", where);
            b.dofs |= 1u << f;
        }
        json_array_foreach(cov, k, v) {
            const char *s = json_is_string(v) ? json_string_value(v) : "";
            if (!strcmp(s, "cephalothorax"))
                b.covers |= MDL_PART_CEPH;
            else if (!strcmp(s, "abdomen"))
                b.covers |= MDL_PART_ABD;
            else
                return bad(r, EMA_EFORMAT, "%s.covers: cephalothorax or abdomen", where);
        }
        if ((st = check_value(r, b.p_m, "mass", 0, 1, INFINITY)) ||
            (st = check_value(r, b.p_ix, "inertia", 0, 1, INFINITY)) ||
            (st = check_value(r, b.p_iy, "inertia", 0, 1, INFINITY)))
            return st;
        ema_error e;
        if (mdl_desc_add_body(r->d, &b, NULL, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", where, e.message);
    }
    if ((st = get_array(r, root, "masses", &arr)))
        return st;
    json_array_foreach(arr, i, it) {
        mdl_mass ms;
        memset(&ms, 0, sizeof ms);
        snprintf(where, sizeof where, "masses[%zu]", i);
        json_t *pts;
        if ((st = get_string(r, it, "name", where, ms.name, sizeof ms.name)) ||
            (st = get_string(r, it, "leg", where, ms.leg, sizeof ms.leg)) ||
            (st = get_key(r, it, "points", where, &pts)) ||
            (st = get_number(r, it, "x_m", where, &ms.x_m)) ||
            (st = get_number(r, it, "y_m", where, &ms.y_m)) ||
            (st = get_pref(r, it, "m", where, 1, &ms.p_m)))
            return st;
        if (!json_is_array(pts) || json_array_size(pts) != 2 ||
            !json_is_integer(json_array_get(pts, 0)) || !json_is_integer(json_array_get(pts, 1)))
            return bad(r, EMA_EFORMAT, "%s.points: [first, last] integers", where);
        ms.pt_lo = (int)json_integer_value(json_array_get(pts, 0));
        ms.pt_hi = (int)json_integer_value(json_array_get(pts, 1));
        if ((st = check_value(r, ms.p_m, "mass", 0, 1, INFINITY)))
            return st;
        ema_error e;
        if (mdl_desc_add_mass(r->d, &ms, NULL, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", where, e.message);
    }
    if ((st = get_array(r, root, "connectors", &arr)))
        return st;
    json_array_foreach(arr, i, it) {
        mdl_connector c;
        memset(&c, 0, sizeof c);
        snprintf(where, sizeof where, "connectors[%zu]", i);
        char kind[16], wa[80], wb[80];
        json_t *ja, *jb;
        snprintf(wa, sizeof wa, "%s.a", where);
        snprintf(wb, sizeof wb, "%s.b", where);
        if ((st = get_string(r, it, "name", where, c.name, sizeof c.name)) ||
            (st = get_string(r, it, "leg", where, c.leg, sizeof c.leg)) ||
            (st = get_string(r, it, "kind", where, kind, sizeof kind)) ||
            (st = get_key(r, it, "a", where, &ja)) || (st = get_key(r, it, "b", where, &jb)) ||
            (st = read_anchor(r, ja, wa, &c.a)) || (st = read_anchor(r, jb, wb, &c.b)) ||
            (st = get_pref(r, it, "k", where, 1, &c.p_k)) ||
            (st = get_pref(r, it, "c", where, 0, &c.p_c)) ||
            (st = get_pref(r, it, "eta", where, 0, &c.p_eta)) ||
            (st = get_pref(r, it, "c_frac", where, 0, &c.p_cfrac)) ||
            (st = get_pref(r, it, "alpha", where, 0, &c.p_alpha)) ||
            (st = get_pref(r, it, "phase_slope", where, 0, &c.p_phase_slope)) ||
            (st = get_pref(r, it, "phase_curve", where, 0, &c.p_phase_curve)) ||
            (st = get_pref(r, it, "damper_slope", where, 0, &c.p_damper_slope)) ||
            (st = get_pref(r, it, "damper_curve", where, 0, &c.p_damper_curve)))
            return st;
        /* the band a shape varies across comes with the shape */
        if (c.p_phase_slope >= 0 &&
            ((st = get_number(r, it, "shape_lo_hz", where, &c.shape_band_hz[0])) ||
             (st = get_number(r, it, "shape_hi_hz", where, &c.shape_band_hz[1]))))
            return st;
        int k = -1;
        for (int q = 0; q < 3; q++)
            if (!strcmp(kind, kind_names[q]))
                k = q;
        if (k < 0)
            return bad(r, EMA_EFORMAT, "%s.kind: '%s' is not vertical, pitch or roll", where,
                       kind);
        c.kind = (mdl_conn_kind)k;
        if ((st = check_value(r, c.p_k, "stiffness", 0, 0, INFINITY)) ||
            (st = check_value(r, c.p_c, "damping", 0, 0, INFINITY)) ||
            (st = check_value(r, c.p_eta, "loss factor", 0, 0, INFINITY)) ||
            (st = check_value(r, c.p_cfrac, "fractional coefficient", 0, 0, INFINITY)) ||
            (st = check_value(r, c.p_alpha, "fractional order", 0, 1, 1.0)))
            return st;
        ema_error e;
        if (mdl_desc_add_connector(r->d, &c, NULL, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", where, e.message);
    }
    json_t *bg = json_object_get(root, "base_gradient");
    if (bg && !json_is_null(bg)) {
        int gx, gy;
        if (!json_is_object(bg))
            return bad(r, EMA_EFORMAT, "model.base_gradient: an object or null");
        if ((st = get_pref(r, bg, "g_x", "base_gradient", 1, &gx)) ||
            (st = get_pref(r, bg, "g_y", "base_gradient", 1, &gy)))
            return st;
        ema_error e;
        if (mdl_desc_set_base_gradient(r->d, gx, gy, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "base_gradient: %s", e.message);
        /* the curvature: optional, all three or none */
        if (json_object_get(bg, "g_xx") || json_object_get(bg, "g_xy") ||
            json_object_get(bg, "g_yy")) {
            int gxx, gxy, gyy;
            if ((st = get_pref(r, bg, "g_xx", "base_gradient", 1, &gxx)) ||
                (st = get_pref(r, bg, "g_xy", "base_gradient", 1, &gxy)) ||
                (st = get_pref(r, bg, "g_yy", "base_gradient", 1, &gyy)))
                return st;
            if (mdl_desc_set_base_curvature(r->d, gxx, gxy, gyy, &e))
                return ema_error_set(r->err, e.code, r->file, 0, "base_gradient: %s",
                                     e.message);
        }
    }
    /* nuisance geometry: optional (files written before it have none) */
    json_t *ga = json_object_get(root, "geometry");
    if (ga && !json_is_array(ga))
        return bad(r, EMA_EFORMAT, "model.geometry: not an array");
    size_t gi;
    json_t *go;
    json_array_foreach(ga, gi, go)
    {
        char gwhere[64], kind[16], name[MDL_NAME_MAX];
        snprintf(gwhere, sizeof gwhere, "geometry[%zu]", gi);
        mdl_geom ge;
        memset(&ge, 0, sizeof ge);
        if ((st = get_string(r, go, "kind", gwhere, kind, sizeof kind)) ||
            (st = get_pref(r, go, "parameter", gwhere, 1, &ge.param)))
            return st;
        int kd = -1;
        for (int k = 0; k < 6; k++)
            if (!strcmp(kind, geom_names[k]))
                kd = k;
        if (kd < 0)
            return bad(r, EMA_EFORMAT,
                       "%s.kind: '%s' is not centre_y, centre_x, anchor, pivot, lever or couple",
                       gwhere, kind);
        ge.kind = (mdl_geom_kind)kd;
        if (kd == MDL_GEOM_CENTRE_Y || kd == MDL_GEOM_CENTRE_X) {
            if ((st = get_string(r, go, "body", gwhere, name, sizeof name)))
                return st;
            ge.target = find_name(name, r->d->body, r->d->nbody, sizeof *r->d->body);
        } else if (kd == MDL_GEOM_ANCHOR) {
            if ((st = get_string(r, go, "connector", gwhere, name, sizeof name)) ||
                (st = get_number(r, go, "dx_m", gwhere, &ge.dx)) ||
                (st = get_number(r, go, "dy_m", gwhere, &ge.dy)))
                return st;
            ge.target = find_name(name, r->d->conn, r->d->nconn, sizeof *r->d->conn);
        } else if (kd == MDL_GEOM_LEVER) {
            char gn[MDL_NAME_MAX];
            if ((st = get_string(r, go, "connector", gwhere, name, sizeof name)) ||
                (st = get_string(r, go, "ground", gwhere, gn, sizeof gn)))
                return st;
            ge.target = find_name(name, r->d->conn, r->d->nconn, sizeof *r->d->conn);
            ge.ground = find_name(gn, r->d->conn, r->d->nconn, sizeof *r->d->conn);
        } else if (kd == MDL_GEOM_COUPLE) {
            char jn[MDL_NAME_MAX];
            if ((st = get_string(r, go, "mass", gwhere, name, sizeof name)) ||
                (st = get_string(r, go, "joint", gwhere, jn, sizeof jn)))
                return st;
            ge.target = find_name(name, r->d->mass, r->d->nmass, sizeof *r->d->mass);
            ge.joint = find_name(jn, r->d->conn, r->d->nconn, sizeof *r->d->conn);
        } else {
            char jn[MDL_NAME_MAX], gn[MDL_NAME_MAX];
            if ((st = get_string(r, go, "mass", gwhere, name, sizeof name)) ||
                (st = get_string(r, go, "joint", gwhere, jn, sizeof jn)) ||
                (st = get_string(r, go, "ground", gwhere, gn, sizeof gn)))
                return st;
            ge.target = find_name(name, r->d->mass, r->d->nmass, sizeof *r->d->mass);
            ge.joint = find_name(jn, r->d->conn, r->d->nconn, sizeof *r->d->conn);
            ge.ground = find_name(gn, r->d->conn, r->d->nconn, sizeof *r->d->conn);
        }
        ema_error e;
        if (mdl_desc_add_geom(r->d, &ge, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", gwhere, e.message);
    }
    /* connector factors: optional (files written before them have none) */
    json_t *fa = json_object_get(root, "factors");
    if (fa && !json_is_array(fa))
        return bad(r, EMA_EFORMAT, "model.factors: not an array");
    json_array_foreach(fa, gi, go)
    {
        char fwhere[64], name[MDL_NAME_MAX];
        snprintf(fwhere, sizeof fwhere, "factors[%zu]", gi);
        mdl_scale sc;
        if ((st = get_string(r, go, "connector", fwhere, name, sizeof name)) ||
            (st = get_pref(r, go, "k", fwhere, 0, &sc.p_k)) ||
            (st = get_pref(r, go, "c", fwhere, 0, &sc.p_c)))
            return st;
        sc.conn = find_name(name, r->d->conn, r->d->nconn, sizeof *r->d->conn);
        if (sc.conn < 0)
            return bad(r, EMA_EFORMAT, "%s.connector: no connector named %s", fwhere, name);
        ema_error e;
        if (mdl_desc_add_scale(r->d, &sc, &e))
            return ema_error_set(r->err, e.code, r->file, 0, "%s: %s", fwhere, e.message);
    }
    return EMA_OK;
}

mdl_model *mdl_from_json(const json_t *root, const char *file, ema_error *err)
{
    const json_t *obj = root;
    const json_t *tag = json_object_get(root, "format");
    int is_model = json_is_string(tag) && !strcmp(json_string_value(tag), format_tag);
    if (json_is_object(root) && !is_model && json_is_object(json_object_get(root, "model")))
        obj = json_object_get(root, "model");
    reader r = {file, err, mdl_desc_create()};
    if (!r.d) {
        ema_error_set(err, EMA_ENOMEM, file, 0, "out of memory");
        return NULL;
    }
    mdl_model *m = NULL;
    if (read_desc(&r, obj) == EMA_OK) {
        ema_error e;
        mdl_create(r.d, &m, &e);
        if (!m)
            ema_error_set(err, e.code, file, 0, "%s", e.message);
    }
    mdl_desc_free(r.d);
    return m;
}

ema_status mdl_write_file(const mdl_model *m, const char *path, ema_error *err)
{
    ema_json_guard g = {0};
    json_t *root = mdl_to_json(m, &g);
    if (!root)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    ema_status st = ema_json_write(root, &g, path, err);
    json_decref(root);
    return st;
}

mdl_model *mdl_read_file(const char *path, ema_error *err)
{
    json_t *root = ema_json_read(path, err);
    if (!root)
        return NULL;
    mdl_model *m = mdl_from_json(root, path, err);
    json_decref(root);
    return m;
}
