/* uff_read_58.c - datasets 58 (ASCII) and 58b (binary): functions at a DOF.
 *
 * 58b.  The binary block follows the 11 ASCII header lines.  Writers
 * differ in the line ends around the block, so the reader tries the
 * natural start (right after the header line's terminator) and up to two
 * extra CR/LF bytes, and accepts the first start after which the block is
 * followed by optional white space and the closing -1.  A byte count
 * smaller than the points need (pyuff writes 8 bytes per complex value)
 * is tolerated when the points' size does end at a closing -1.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "uff_lex.h"
#include "uff_read_58.h"

/* Records 8-11: I10,3I5,2(1X,20A1). */
static ema_status read_axis(reader *r, long start, const char *what, uff_axis *a)
{
    line_t ln;
    ema_status st = uffr_header_line(r, 58, start, what, &ln);
    if (st)
        return st;
    long v[4];
    static const size_t c[5] = {0, 10, 15, 20, 25};
    for (int k = 0; k < 4; k++) {
        if (uffr_parse_int(uffr_columns(&ln, c[k], c[k + 1]), &v[k]) < 0) {
            char tmp[64];
            return uffr_fail(
                r, ln.no, "dataset 58: %s: '%s' is not an integer", what,
                uffr_show(uffr_trim(uffr_columns(&ln, c[k], c[k + 1])), tmp, sizeof tmp));
        }
    }
    a->data_type = (int)v[0];
    a->length_exp = (int)v[1];
    a->force_exp = (int)v[2];
    a->temp_exp = (int)v[3];
    uffr_copy_text(uffr_trim(uffr_columns(&ln, 25, 46)), a->label, sizeof a->label, 1);
    uffr_copy_text(uffr_trim(uffr_columns(&ln, 46, 67)), a->unit, sizeof a->unit, 1);
    return EMA_OK;
}

/* Record 6: 2(I5,I10),2(1X,10A1,I10,I4). */
static ema_status read_rec6(reader *r, long start, uff_58 *rec)
{
    line_t ln;
    ema_status st = uffr_header_line(r, 58, start, "record 6", &ln);
    if (st)
        return st;
    static const size_t ci[8][2] = {{0, 5},   {5, 15},  {15, 20}, {20, 30},
                                    {41, 51}, {51, 55}, {66, 76}, {76, 80}};
    long v[8];
    int ok = 1;
    for (int k = 0; k < 8; k++)
        ok &= uffr_parse_int(uffr_columns(&ln, ci[k][0], ci[k][1]), &v[k]) >= 0;
    span rsp = uffr_columns(&ln, 31, 41), ref = uffr_columns(&ln, 56, 66);
    if (!ok || uffr_trim(uffr_columns(&ln, 80, SIZE_MAX)).len) {
        /* Not in the standard columns: blank-separated fields, the
         * reference's (entity, node, direction) possibly left blank at the
         * line's end, as some exporters do for a response without one. */
        span tok[11];
        int nt = uffr_tokens(uffr_whole(&ln), tok, 10);
        static const int ti[8] = {0, 1, 2, 3, 5, 6, 8, 9};
        ok = nt >= 7 && nt <= 10;
        for (int k = 0; ok && k < 8; k++)
            ok = ti[k] >= nt ? (v[k] = 0, 1) : uffr_parse_int(tok[ti[k]], &v[k]) == 0;
        if (!ok) {
            char tmp[64];
            return uffr_fail(r, ln.no, "dataset 58: record 6 (function and DOF): cannot read '%s'",
                             uffr_show(uffr_trim(uffr_whole(&ln)), tmp, sizeof tmp));
        }
        rsp = tok[4];
        ref = nt > 7 ? tok[7] : (span){tok[6].s + tok[6].len, 0};
    }
    rec->func_type = (int)v[0];
    rec->func_id = (int)v[1];
    rec->version = (int)v[2];
    rec->load_case = (int)v[3];
    rec->rsp_node = (int)v[4];
    rec->rsp_dir = (int)v[5];
    rec->ref_node = (int)v[6];
    rec->ref_dir = (int)v[7];
    uffr_copy_text(uffr_trim(rsp), rec->rsp_entity, sizeof rec->rsp_entity, 1);
    uffr_copy_text(uffr_trim(ref), rec->ref_entity, sizeof rec->ref_entity, 1);
    return EMA_OK;
}

/* Record 7: 3I10,3E13.5.  Returns the line number in *no. */
static ema_status read_rec7(reader *r, long start, uff_58 *rec, long *no)
{
    line_t ln;
    ema_status st = uffr_header_line(r, 58, start, "record 7", &ln);
    if (st)
        return st;
    *no = ln.no;
    long iv[3];
    double dv[3];
    int ok = 1;
    for (int k = 0; k < 3; k++)
        ok &=
            uffr_parse_int(uffr_columns(&ln, (size_t)(10 * k), (size_t)(10 * k + 10)), &iv[k]) >= 0;
    for (int k = 0; k < 3; k++)
        ok &= uffr_parse_real(uffr_columns(&ln, (size_t)(30 + 13 * k), (size_t)(43 + 13 * k)),
                              &dv[k]) >= 0;
    if (!ok || uffr_trim(uffr_columns(&ln, 69, SIZE_MAX)).len) {
        span tok[7];
        int nt = uffr_tokens(uffr_whole(&ln), tok, 6);
        ok = nt >= 3 && nt <= 6;
        for (int k = 0; ok && k < 3; k++)
            ok = uffr_parse_int(tok[k], &iv[k]) == 0;
        for (int k = 0; ok && k < 3; k++)
            ok = k + 3 >= nt ? (dv[k] = 0.0, 1) : uffr_parse_real(tok[k + 3], &dv[k]) == 0;
        if (!ok) {
            char tmp[64];
            return uffr_fail(r, ln.no, "dataset 58: record 7 (data form): cannot read '%s'",
                             uffr_show(uffr_trim(uffr_whole(&ln)), tmp, sizeof tmp));
        }
    }
    if (iv[0] != 2 && iv[0] != 4 && iv[0] != 5 && iv[0] != 6)
        return uffr_fail(r, ln.no, "dataset 58: ordinate data type %ld is not 2, 4, 5 or 6", iv[0]);
    if (iv[1] < 1)
        return uffr_fail(r, ln.no, "dataset 58: number of points %ld is not positive", iv[1]);
    if (iv[2] != 0 && iv[2] != 1)
        return uffr_fail(r, ln.no, "dataset 58: abscissa spacing %ld is not 0 (uneven) or 1 (even)",
                         iv[2]);
    rec->ord_data_type = (int)iv[0];
    rec->num_pts = iv[1];
    rec->even = (int)iv[2];
    rec->abscissa_min = dv[0];
    rec->abscissa_inc = dv[1];
    rec->z_value = dv[2];
    rec->is_complex = iv[0] >= 5;
    return EMA_OK;
}

typedef struct {
    uff_58 *rec;
    int per_point; /* values per point: 1-3 */
} sink58;

/* Value j of the data block: the abscissa first when uneven, then re, im. */
static void sink_58(void *ctx, long j, double v)
{
    sink58 *s = ctx;
    long p = j / s->per_point;
    int c = (int)(j % s->per_point);
    double *y = (double *)s->rec->y; /* a double complex is double[2] (C11 6.2.5) */
    if (!s->rec->even) {
        if (c == 0) {
            s->rec->x[p] = v;
            return;
        }
        c--;
    }
    y[2 * p + c] = v;
}

/* Decode one IEEE value of `size` bytes in the given byte order. */
static double decode(const unsigned char *b, int size, int little)
{
    uint64_t u = 0;
    for (int k = 0; k < size; k++)
        u |= (uint64_t)b[little ? k : size - 1 - k] << (8 * k);
    if (size == 4) {
        uint32_t u32 = (uint32_t)u;
        float f;
        memcpy(&f, &u32, sizeof f);
        return f;
    }
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}


static ema_status read_58_binary(reader *r, long start, long num_line, const bin_header *h,
                                 long rec7_line, uff_58 *rec)
{
    /* The header's last line was read up to its raw end by the caller. */
    size_t e = uffr_raw_line_end(r);
    if (e >= r->size)
        return uffr_fail(r, uffr_last_line(r),
                         "dataset 58b (line %ld): file ends before the binary block", start);
    int size = rec->ord_data_type == 2 || rec->ord_data_type == 5 ? 4 : 8;
    long per = (rec->is_complex ? 2 : 1) + (rec->even ? 0 : 1);
    size_t left = r->size - e - 1;
    if ((size_t)h->nbytes > left)
        return uffr_fail(r, num_line,
                         "dataset 58b: byte count %ld is larger than the %zu bytes left "
                         "in the file",
                         h->nbytes, left);
    if ((size_t)rec->num_pts > left / (size_t)(per * size))
        return uffr_fail(r, rec7_line,
                         "dataset 58b: %ld points need %ld bytes, only %zu left in the "
                         "file",
                         rec->num_pts, rec->num_pts * per * size, left);
    size_t need = (size_t)(rec->num_pts * per * size), after = 0, s = 0;
    if ((size_t)h->nbytes >= need)
        s = uffr_find_block(r, e, (size_t)h->nbytes, &after);
    if (!s && (size_t)h->nbytes < need)
        s = uffr_find_block(r, e, need, &after);
    if (!s) {
        if ((size_t)h->nbytes < need)
            return uffr_fail(r, num_line,
                             "dataset 58b: byte count %ld is less than the %zu bytes of "
                             "%ld points",
                             h->nbytes, need, rec->num_pts);
        return uffr_fail(r, num_line, "dataset 58b: no closing -1 after the %ld-byte binary block",
                         h->nbytes);
    }
    rec->x = malloc((size_t)rec->num_pts * sizeof *rec->x);
    rec->y = malloc((size_t)rec->num_pts * sizeof *rec->y);
    if (!rec->x || !rec->y)
        return uffr_oom(r);
    sink58 sk = {rec, (int)per};
    const unsigned char *b = r->buf + s;
    int little = h->byte_order == UFF_LITTLE_ENDIAN;
    for (long j = 0; j < rec->num_pts * per; j++) {
        double v = decode(b + (size_t)j * (size_t)size, size, little);
        if (!isfinite(v))
            return uffr_fail(r, num_line, "dataset 58b: binary value %ld is not finite", j + 1);
        sink_58(&sk, j, v);
    }
    if (!rec->is_complex)
        for (long p = 0; p < rec->num_pts; p++)
            ((double *)rec->y)[2 * p + 1] = 0.0;
    uffr_skip_to(r, after);
    return EMA_OK;
}

ema_status uffr_read_58(reader *r, long start, const line_t *num, span rest, uff_file *f)
{
    uff_58 *rec = calloc(1, sizeof *rec);
    if (!rec)
        return uffr_oom(r);
    uff_58_init(rec);
    rec->x = NULL;
    rec->y = NULL;
    ema_status st = EMA_OK;
    bin_header h = {0, 0, 0, 0};
    int binary = rest.len && (rest.s[0] == 'b' || rest.s[0] == 'B');
    if (binary) {
        rest.s++;
        rest.len--;
        if (uffr_parse_bin_header(rest, &h) != 0) {
            char tmp[64];
            st = uffr_fail(r, num->no,
                           "dataset 58b: cannot read byte order, format, line and byte "
                           "counts from '%s'",
                           uffr_show(uffr_trim(rest), tmp, sizeof tmp));
        } else if (h.byte_order != UFF_LITTLE_ENDIAN && h.byte_order != UFF_BIG_ENDIAN) {
            st = uffr_fail(r, num->no,
                           "dataset 58b: byte order %ld is not 1 (little) or 2 (big "
                           "endian)",
                           h.byte_order);
        } else if (h.fp_format != 2) {
            st = uffr_fail(r, num->no, "dataset 58b: floating-point format %ld is not 2 (IEEE 754)",
                           h.fp_format);
        } else if (h.nlines != 11) {
            st =
                uffr_fail(r, num->no, "dataset 58b: %ld ASCII header lines, expected 11", h.nlines);
        } else if (h.nbytes < 0) {
            st = uffr_fail(r, num->no, "dataset 58b: negative byte count %ld", h.nbytes);
        }
        rec->binary = 1;
        rec->byte_order = (int)h.byte_order;
        rec->float_format = (int)h.fp_format;
        rec->nbytes = h.nbytes;
    }
    line_t ln;
    for (int k = 0; !st && k < 5; k++) {
        char what[32];
        snprintf(what, sizeof what, "ID line %d", k + 1);
        st = uffr_header_line(r, 58, start, what, &ln);
        if (!st)
            uffr_copy_text(uffr_columns(&ln, 0, 80), rec->id[k], sizeof rec->id[k], 1);
    }
    long rec7_line = 0;
    if (!st)
        st = read_rec6(r, start, rec);
    if (!st)
        st = read_rec7(r, start, rec, &rec7_line);
    if (!st)
        st = read_axis(r, start, "record 8 (abscissa)", &rec->abscissa);
    if (!st)
        st = read_axis(r, start, "record 9 (ordinate numerator)", &rec->numerator);
    if (!st)
        st = read_axis(r, start, "record 10 (ordinate denominator)", &rec->denominator);
    if (!st && binary) {
        /* Record 11 ends where the binary block begins: parse it on a view
         * that stops at its raw end (first CR or LF), since the block's
         * first byte may look like a line end. */
        reader sub = *r;
        sub.size = uffr_raw_line_end(r);
        st = read_axis(&sub, start, "record 11 (z axis)", &rec->zaxis);
        if (!st)
            st = read_58_binary(r, start, num->no, &h, rec7_line, rec);
    } else if (!st) {
        st = read_axis(r, start, "record 11 (z axis)", &rec->zaxis);
        long per = (rec->is_complex ? 2 : 1) + (rec->even ? 0 : 1);
        size_t left = r->size - r->pos;
        if (!st && (size_t)rec->num_pts > left / (size_t)(2 * per))
            st = uffr_fail(r, rec7_line,
                           "dataset 58: %ld points cannot fit in the %zu bytes left in "
                           "the file",
                           rec->num_pts, left);
        if (!st) {
            rec->x = malloc((size_t)rec->num_pts * sizeof *rec->x);
            rec->y = calloc((size_t)rec->num_pts, sizeof *rec->y);
            if (!rec->x || !rec->y)
                st = uffr_oom(r);
        }
        if (!st) {
            static const int w_single[1] = {13}, w_double[1] = {20}, w_real_uneven[2] = {13, 20},
                             w_cplx_uneven[3] = {13, 20, 20};
            const int *w = w_single;
            int nw = 1;
            if (rec->ord_data_type == 4 || rec->ord_data_type == 6) {
                if (rec->even)
                    w = w_double;
                else if (rec->ord_data_type == 4)
                    w = w_real_uneven, nw = 2;
                else
                    w = w_cplx_uneven, nw = 3;
            }
            sink58 sk = {rec, (int)per};
            st = uffr_read_numbers(r, 58, "values", rec7_line, w, nw, sink_58, &sk,
                                   rec->num_pts * per);
        }
        if (!st)
            st = uffr_expect_end(r, 58, start);
    }
    if (!st && rec->even)
        for (long p = 0; p < rec->num_pts; p++)
            rec->x[p] = rec->abscissa_min + (double)p * rec->abscissa_inc;
    if (st) {
        uff_entry_free(58, rec);
        return st;
    }
    return uff_file_append(f, 58, start, rec) ? uffr_oom(r) : EMA_OK;
}
