/* uff_write.c - UFF writers: datasets 58, 58b, 15, 2411, 55, 82, 151, 164.
 *
 * Each writer validates the whole record before writing a byte (fields
 * that fit their Fortran widths, text within its columns and free of line
 * breaks, every number finite), so a refused record leaves nothing
 * behind; then it writes and checks every write.  Layouts follow what
 * pyuff and I-DEAS write: 80-column ID lines, E13.5 header reals, and for
 * double precision data E20.12 (13 significant digits, so a value reads
 * back within 5e-13 relative).
 */
#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <string.h>

#include "uff_impl.h"

typedef struct {
    FILE *fp;
    const char *name;
    ema_error *err;
    int ds;      /* dataset number, for messages */
    int failed;  /* a write failed */
    int saved;   /* its errno */
} writer;

static void out(writer *w, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void out(writer *w, const char *fmt, ...)
{
    if (w->failed)
        return;
    va_list ap;
    va_start(ap, fmt);
    int n = vfprintf(w->fp, fmt, ap);
    va_end(ap);
    if (n < 0) {
        w->failed = 1;
        w->saved = errno;
    }
}

static ema_status finish(writer *w)
{
    if (!w->failed && ferror(w->fp)) {
        w->failed = 1;
        w->saved = errno;
    }
    if (w->failed)
        return ema_error_set(w->err, EMA_EIO, w->name, 0, "writing UFF dataset %d: %s", w->ds,
                             strerror(w->saved ? w->saved : EIO));
    return EMA_OK;
}

static ema_status bad_arg(const writer *w, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static ema_status bad_arg(const writer *w, const char *fmt, ...)
{
    char msg[EMA_ERROR_TEXT_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return ema_error_set(w->err, EMA_EARG, w->name, 0, "UFF dataset %d: %s", w->ds, msg);
}

static ema_status not_finite(const writer *w, const char *what, long k)
{
    return ema_error_set(w->err, EMA_ENUMERIC, w->name, 0,
                         "UFF dataset %d: %s %ld is not finite; refusing to write it", w->ds,
                         what, k);
}

/* Text for a field of `cols` characters: valid UTF-8, no control characters. */
static ema_status check_text(const writer *w, const char *s, size_t cols, const char *what)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t n = strlen(s);
    for (size_t i = 0; i < n;) {
        size_t k = uff_utf8_seq(p + i, n - i);
        if (!k)
            return bad_arg(w, "%s is not valid UTF-8", what);
        if (p[i] < 0x20 || p[i] == 0x7F)
            return bad_arg(w, "%s contains a control character", what);
        i += k;
    }
    if (uff_utf8_chars(s) > cols)
        return bad_arg(w, "%s '%s' is longer than %zu characters", what, s, cols);
    return EMA_OK;
}

/* A whole-line text field (ID line, header record) that is not the -1
 * framing line, which a reader would take for the dataset's end. */
static ema_status check_line_text(const writer *w, const char *s, const char *what)
{
    ema_status st = check_text(w, s, 80, what);
    if (st)
        return st;
    size_t n = strlen(s), b = 0;
    while (n && s[n - 1] == ' ')
        n--;
    while (b < n && s[b] == ' ')
        b++;
    if (n <= 6 && n - b == 2 && s[b] == '-' && s[b + 1] == '1')
        return bad_arg(w, "%s '%s' would read as the -1 that ends a dataset", what, s);
    return EMA_OK;
}

/* Text left-justified in `cols` characters; empty text is written NONE. */
static void out_text(writer *w, const char *s, size_t cols)
{
    if (!s[0])
        s = "NONE";
    out(w, "%s%*s", s, (int)(cols - uff_utf8_chars(s)), "");
}

/* An integer fits an I`width` field. */
static ema_status check_int(const writer *w, long v, int width, const char *what)
{
    char b[32];
    if (snprintf(b, sizeof b, "%ld", v) > width)
        return bad_arg(w, "%s %ld does not fit %d columns", what, v, width);
    return EMA_OK;
}

static ema_status check_ids(const writer *w, const char (*id)[UFF_ID_MAX])
{
    for (int k = 0; k < 5; k++) {
        char what[16];
        snprintf(what, sizeof what, "ID line %d", k + 1);
        ema_status st = check_line_text(w, id[k], what);
        if (st)
            return st;
    }
    return EMA_OK;
}

static void out_ids(writer *w, const char (*id)[UFF_ID_MAX])
{
    for (int k = 0; k < 5; k++) {
        out_text(w, id[k], 80);
        out(w, "\n");
    }
}

/* ---- dataset 58 ---- */

static ema_status check_axis(const writer *w, const uff_axis *a, const char *what)
{
    char t[64];
    ema_status st = check_int(w, a->data_type, 10, what);
    if (!st)
        st = check_int(w, a->length_exp, 5, what);
    if (!st)
        st = check_int(w, a->force_exp, 5, what);
    if (!st)
        st = check_int(w, a->temp_exp, 5, what);
    snprintf(t, sizeof t, "%s label", what);
    if (!st)
        st = check_text(w, a->label, 20, t);
    snprintf(t, sizeof t, "%s unit label", what);
    if (!st)
        st = check_text(w, a->unit, 20, t);
    return st;
}

static ema_status check_58(const writer *w, const uff_58 *r)
{
    int t = r->ord_data_type;
    if (t != 2 && t != 4 && t != 5 && t != 6)
        return bad_arg(w, "ordinate data type %d is not 2, 4, 5 or 6", t);
    if (!!r->is_complex != (t >= 5))
        return bad_arg(w, "is_complex %d disagrees with ordinate data type %d", r->is_complex, t);
    if (r->even != 0 && r->even != 1)
        return bad_arg(w, "abscissa spacing %d is not 0 or 1", r->even);
    if (r->num_pts < 1 || !r->y || (!r->even && !r->x))
        return bad_arg(w, "no data (%ld points, y %s, x %s)", r->num_pts, r->y ? "set" : "NULL",
                       r->x ? "set" : "NULL");
    ema_status st = check_ids(w, r->id);
    const struct {
        long v;
        int width;
        const char *what;
    } ints[] = {{r->func_type, 5, "function type"}, {r->func_id, 10, "function id"},
                {r->version, 5, "version"},         {r->load_case, 10, "load case"},
                {r->rsp_node, 10, "response node"}, {r->rsp_dir, 4, "response direction"},
                {r->ref_node, 10, "reference node"}, {r->ref_dir, 4, "reference direction"},
                {r->num_pts, 10, "number of points"}};
    for (size_t k = 0; !st && k < sizeof ints / sizeof ints[0]; k++)
        st = check_int(w, ints[k].v, ints[k].width, ints[k].what);
    if (!st)
        st = check_text(w, r->rsp_entity, 10, "response entity name");
    if (!st)
        st = check_text(w, r->ref_entity, 10, "reference entity name");
    if (!st)
        st = check_axis(w, &r->abscissa, "abscissa");
    if (!st)
        st = check_axis(w, &r->numerator, "ordinate numerator");
    if (!st)
        st = check_axis(w, &r->denominator, "ordinate denominator");
    if (!st)
        st = check_axis(w, &r->zaxis, "z axis");
    if (st)
        return st;
    if (!isfinite(r->abscissa_min) || !isfinite(r->abscissa_inc) || !isfinite(r->z_value))
        return not_finite(w, "abscissa minimum, increment or z value", 0);
    for (long p = 0; p < r->num_pts; p++) {
        double re = creal(r->y[p]), im = cimag(r->y[p]);
        if (!isfinite(re) || !isfinite(im))
            return not_finite(w, "ordinate value", p);
        if (!r->is_complex && im != 0.0)
            return bad_arg(w, "real data, but value %ld has an imaginary part", p);
        if (!r->even && !isfinite(r->x[p]))
            return not_finite(w, "abscissa value", p);
    }
    return EMA_OK;
}

/* Value j of the data block in file order (see the reader's sink_58). */
static double value_58(const uff_58 *r, int per, long j)
{
    long p = j / per;
    int c = (int)(j % per);
    if (!r->even) {
        if (c == 0)
            return r->x[p];
        c--;
    }
    return c ? cimag(r->y[p]) : creal(r->y[p]);
}

static void out_header_58(writer *w, const uff_58 *r)
{
    out_ids(w, r->id);
    out(w, "%5d%10d%5d%10d ", r->func_type, r->func_id, r->version, r->load_case);
    out_text(w, r->rsp_entity, 10);
    out(w, "%10d%4d ", r->rsp_node, r->rsp_dir);
    out_text(w, r->ref_entity, 10);
    out(w, "%10d%4d\n", r->ref_node, r->ref_dir);
    out(w, "%10d%10ld%10d%13.5E%13.5E%13.5E\n", r->ord_data_type, r->num_pts, r->even,
        r->abscissa_min, r->abscissa_inc, r->z_value);
    const uff_axis *ax[4] = {&r->abscissa, &r->numerator, &r->denominator, &r->zaxis};
    for (int k = 0; k < 4; k++) {
        out(w, "%10d%5d%5d%5d ", ax[k]->data_type, ax[k]->length_exp, ax[k]->force_exp,
            ax[k]->temp_exp);
        out_text(w, ax[k]->label, 20);
        out(w, " ");
        out_text(w, ax[k]->unit, 20);
        out(w, "\n");
    }
}

static int per_point(const uff_58 *r)
{
    return (r->is_complex ? 2 : 1) + (r->even ? 0 : 1);
}

ema_status uff_write_58(FILE *fp, const char *name, const uff_58 *r, ema_error *err)
{
    writer w = {fp, name, err, 58, 0, 0};
    ema_status st = check_58(&w, r);
    if (st)
        return st;
    int per = per_point(r);
    int dbl = r->ord_data_type == 4 || r->ord_data_type == 6;
    /* Per-line layouts: 6E13.5; 4E20.12; 2(E13.5,E20.12); E13.5,2E20.12. */
    static const int w_single[6] = {13, 13, 13, 13, 13, 13}, w_double[4] = {20, 20, 20, 20},
                     w_real_uneven[4] = {13, 20, 13, 20}, w_cplx_uneven[3] = {13, 20, 20};
    const int *wd = w_single;
    int nper = 6;
    if (dbl && r->even)
        wd = w_double, nper = 4;
    else if (dbl && r->ord_data_type == 4)
        wd = w_real_uneven, nper = 4;
    else if (dbl)
        wd = w_cplx_uneven, nper = 3;
    out(&w, "%6d\n%6d\n", -1, 58);
    out_header_58(&w, r);
    long nval = r->num_pts * per;
    for (long j = 0; j < nval && !w.failed; j++) {
        int col = (int)(j % nper);
        double v = value_58(r, per, j);
        if (wd[col] == 13)
            out(&w, "%13.5E", v);
        else
            out(&w, "%20.12E", v);
        if (col == nper - 1 || j == nval - 1)
            out(&w, "\n");
    }
    out(&w, "%6d\n", -1);
    return finish(&w);
}

/* Store v as an IEEE value of `size` bytes in the given byte order. */
static void encode(unsigned char *b, double v, int size, int little)
{
    uint64_t u;
    if (size == 4) {
        float f = (float)v;
        uint32_t u32;
        memcpy(&u32, &f, sizeof u32);
        u = u32;
    } else {
        memcpy(&u, &v, sizeof u);
    }
    for (int k = 0; k < size; k++)
        b[little ? k : size - 1 - k] = (unsigned char)(u >> (8 * k));
}

ema_status uff_write_58b(FILE *fp, const char *name, const uff_58 *r, int byte_order,
                         ema_error *err)
{
    writer w = {fp, name, err, 58, 0, 0};
    if (byte_order != UFF_LITTLE_ENDIAN && byte_order != UFF_BIG_ENDIAN)
        return bad_arg(&w, "byte order %d is not 1 (little) or 2 (big endian)", byte_order);
    ema_status st = check_58(&w, r);
    if (st)
        return st;
    int per = per_point(r);
    int size = r->ord_data_type == 2 || r->ord_data_type == 5 ? 4 : 8;
    long nval = r->num_pts * per;
    if (size == 4)
        for (long j = 0; j < nval; j++)
            if (fabs(value_58(r, per, j)) > FLT_MAX)
                return ema_error_set(err, EMA_ERANGE, name, 0,
                                     "UFF dataset 58b: value %ld overflows single precision",
                                     j / per);
    if (nval > LONG_MAX / size)
        return bad_arg(&w, "%ld points are too many for one binary block", r->num_pts);
    long nbytes = nval * size;
    if (check_int(&w, nbytes, 12, "byte count"))
        return EMA_EARG;
    out(&w, "%6d\n%6d%c%6d%6d%12d%12ld%6d%6d%12d%12d\n", -1, 58, 'b', byte_order, 2, 11, nbytes,
        0, 0, 0, 0);
    out_header_58(&w, r);
    unsigned char buf[4096];
    long written = 0;
    size_t fill = 0;
    for (long j = 0; j < nval && !w.failed; j++) {
        encode(buf + fill, value_58(r, per, j), size, byte_order == UFF_LITTLE_ENDIAN);
        fill += (size_t)size;
        if (fill + (size_t)size > sizeof buf || j == nval - 1) {
            size_t n = fwrite(buf, 1, fill, fp);
            written += (long)n;
            if (n != fill) {
                w.failed = 1;
                w.saved = errno;
            }
            fill = 0;
        }
    }
    /* The header promised nbytes; what went out must be exactly that. */
    if (!w.failed && written != nbytes) {
        w.failed = 1;
        w.saved = EIO;
    }
    out(&w, "\n%6d\n", -1);
    return finish(&w);
}

/* ---- nodes ---- */

static ema_status check_nodes(const writer *w, const uff_node *node, size_t n)
{
    if (!node || n == 0)
        return bad_arg(w, "no nodes");
    for (size_t k = 0; k < n; k++) {
        if (!isfinite(node[k].x) || !isfinite(node[k].y) || !isfinite(node[k].z))
            return not_finite(w, "coordinate of node", node[k].label);
    }
    return EMA_OK;
}

ema_status uff_write_15(FILE *fp, const char *name, const uff_node *node, size_t n,
                        ema_error *err)
{
    writer w = {fp, name, err, 15, 0, 0};
    ema_status st = check_nodes(&w, node, n);
    if (st)
        return st;
    out(&w, "%6d\n%6d\n", -1, 15);
    for (size_t k = 0; k < n; k++)
        out(&w, "%10d%10d%10d%10d%13.5E%13.5E%13.5E\n", node[k].label, node[k].def_cs,
            node[k].disp_cs, node[k].color, node[k].x, node[k].y, node[k].z);
    out(&w, "%6d\n", -1);
    return finish(&w);
}

/* One D25.16 (or D25.17) field: C has no D exponent, so print E and
 * change the letter. */
static void out_d25(writer *w, double v, int digits)
{
    char b[40];
    snprintf(b, sizeof b, "%25.*E", digits, v);
    char *e = strchr(b, 'E');
    if (e)
        *e = 'D';
    out(w, "%s", b);
}

ema_status uff_write_2411(FILE *fp, const char *name, const uff_node *node, size_t n,
                          ema_error *err)
{
    writer w = {fp, name, err, 2411, 0, 0};
    ema_status st = check_nodes(&w, node, n);
    if (st)
        return st;
    out(&w, "%6d\n%6d\n", -1, 2411);
    for (size_t k = 0; k < n; k++) {
        out(&w, "%10d%10d%10d%10d\n", node[k].label, node[k].def_cs, node[k].disp_cs,
            node[k].color);
        out_d25(&w, node[k].x, 16);
        out_d25(&w, node[k].y, 16);
        out_d25(&w, node[k].z, 16);
        out(&w, "\n");
    }
    out(&w, "%6d\n", -1);
    return finish(&w);
}

/* ---- dataset 55 ---- */

/* Reals in lines of 6E13.5 or 4E20.12. */
static void out_reals(writer *w, const double *v, int n, int wide)
{
    int nper = wide ? 4 : 6;
    for (int k = 0; k < n; k++) {
        out(w, wide ? "%20.12E" : "%13.5E", v[k]);
        if (k % nper == nper - 1 || k == n - 1)
            out(w, "\n");
    }
}

ema_status uff_write_55(FILE *fp, const char *name, const uff_55 *m, ema_error *err)
{
    writer w = {fp, name, err, 55, 0, 0};
    int t = m->data_type;
    if (m->analysis_type != UFF_ANALYSIS_NORMAL_MODE &&
        m->analysis_type != UFF_ANALYSIS_COMPLEX_MODE)
        return bad_arg(&w, "analysis type %d is not 2 (normal) or 3 (complex mode)",
                       m->analysis_type);
    if (t != 2 && t != 4 && t != 5 && t != 6)
        return bad_arg(&w, "data type %d is not 2, 4, 5 or 6", t);
    if (m->ndv < 1 || m->ndv > UFF_55_MAX_NDV)
        return bad_arg(&w, "%d values per node, expected 1 to %d", m->ndv, UFF_55_MAX_NDV);
    if (m->nnode < 1 || !m->node || !m->value)
        return bad_arg(&w, "no nodes");
    ema_status st = check_ids(&w, m->id);
    const long ints[] = {m->model_type, m->analysis_type, m->data_char, m->spec_data_type,
                         m->load_case,  m->mode_number};
    for (size_t k = 0; !st && k < sizeof ints / sizeof ints[0]; k++)
        st = check_int(&w, ints[k], 10, "record 6/7 field");
    for (long k = 0; !st && k < m->nnode; k++)
        st = check_int(&w, m->node[k], 10, "node number");
    if (st)
        return st;
    int cplx = t == 5 || t == 6, wide = t == 4 || t == 6;
    double par[6];
    int npar;
    if (m->analysis_type == UFF_ANALYSIS_NORMAL_MODE) {
        par[0] = m->frequency_hz;
        par[1] = m->modal_mass;
        par[2] = m->damping_ratio;
        par[3] = m->hysteretic_damping;
        npar = 4;
    } else {
        par[0] = creal(m->eigenvalue);
        par[1] = cimag(m->eigenvalue);
        par[2] = creal(m->modal_a);
        par[3] = cimag(m->modal_a);
        par[4] = creal(m->modal_b);
        par[5] = cimag(m->modal_b);
        npar = 6;
    }
    for (int k = 0; k < npar; k++)
        if (!isfinite(par[k]))
            return not_finite(&w, "modal parameter", k + 1);
    long nv = m->nnode * m->ndv;
    for (long k = 0; k < nv; k++) {
        if (!isfinite(creal(m->value[k])) || !isfinite(cimag(m->value[k])))
            return not_finite(&w, "value of node", m->node[k / m->ndv]);
        if (!cplx && cimag(m->value[k]) != 0.0)
            return bad_arg(&w, "real data, but node %d has an imaginary part",
                           m->node[k / m->ndv]);
    }
    out(&w, "%6d\n%6d\n", -1, 55);
    out_ids(&w, m->id);
    out(&w, "%10d%10d%10d%10d%10d%10d\n", m->model_type, m->analysis_type, m->data_char,
        m->spec_data_type, t, m->ndv);
    out(&w, "%10d%10d%10d%10d\n", 2, npar, m->load_case, m->mode_number);
    out_reals(&w, par, npar, wide);
    double v[2 * UFF_55_MAX_NDV];
    for (long n = 0; n < m->nnode && !w.failed; n++) {
        out(&w, "%10d\n", m->node[n]);
        for (int k = 0; k < m->ndv; k++) {
            double complex z = m->value[n * m->ndv + k];
            if (cplx) {
                v[2 * k] = creal(z);
                v[2 * k + 1] = cimag(z);
            } else {
                v[k] = creal(z);
            }
        }
        out_reals(&w, v, m->ndv * (cplx ? 2 : 1), wide);
    }
    out(&w, "%6d\n", -1);
    return finish(&w);
}

/* ---- datasets 82 and 151 ---- */

ema_status uff_write_82(FILE *fp, const char *name, const uff_82 *t, ema_error *err)
{
    writer w = {fp, name, err, 82, 0, 0};
    if (t->nnode < 1 || !t->node)
        return bad_arg(&w, "trace line %d has no nodes", t->trace);
    ema_status st = check_line_text(&w, t->id, "ID line");
    if (st)
        return st;
    out(&w, "%6d\n%6d\n", -1, 82);
    out(&w, "%10d%10ld%10d\n", t->trace, t->nnode, t->color);
    out_text(&w, t->id, 80);
    out(&w, "\n");
    for (long k = 0; k < t->nnode; k++)
        out(&w, "%10d%s", t->node[k], k % 8 == 7 || k == t->nnode - 1 ? "\n" : "");
    out(&w, "%6d\n", -1);
    return finish(&w);
}

ema_status uff_write_151(FILE *fp, const char *name, const uff_151 *h, ema_error *err)
{
    writer w = {fp, name, err, 151, 0, 0};
    const char *field[7] = {h->model_name, h->description, h->db_program, h->db_created,
                            h->db_saved,   h->program,     h->written};
    for (int k = 0; k < 7; k++) {
        char what[16];
        snprintf(what, sizeof what, "record %d", k + 1);
        ema_status st = check_line_text(&w, field[k], what);
        if (st)
            return st;
    }
    out(&w, "%6d\n%6d\n", -1, 151);
    for (int k = 0; k < 7; k++) {
        out_text(&w, field[k], 80);
        out(&w, "\n");
    }
    out(&w, "%6d\n", -1);
    return finish(&w);
}

void uff_164_si(uff_164 *u)
{
    memset(u, 0, sizeof *u);
    u->code = 1;
    snprintf(u->description, sizeof u->description, "SI - mks (Newton)");
    u->temp_mode = 2;
    u->length = u->force = u->temperature = 1.0;
    u->temperature_offset = 273.15;
}

ema_status uff_write_164(FILE *fp, const char *name, const uff_164 *u, ema_error *err)
{
    writer w = {fp, name, err, 164, 0, 0};
    ema_status st = check_text(&w, u->description, 20, "units description");
    if (!st)
        st = check_int(&w, u->code, 10, "units code");
    if (!st)
        st = check_int(&w, u->temp_mode, 10, "temperature mode");
    if (st)
        return st;
    const double f[4] = {u->length, u->force, u->temperature, u->temperature_offset};
    for (int k = 0; k < 4; k++)
        if (!isfinite(f[k]))
            return not_finite(&w, "unit factor", k + 1);
    /* A factor of 0 would make every value in the file infinite in SI. */
    if (f[0] == 0.0 || f[1] == 0.0 || f[2] == 0.0)
        return bad_arg(&w, "unit factors must not be zero");
    out(&w, "%6d\n%6d\n%10d", -1, 164, u->code);
    out_text(&w, u->description, 20);
    out(&w, "%10d\n", u->temp_mode);
    for (int k = 0; k < 3; k++)
        out_d25(&w, f[k], 17);
    out(&w, "\n");
    out_d25(&w, f[3], 17);
    out(&w, "\n%6d\n", -1);
    return finish(&w);
}
