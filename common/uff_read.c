/* uff_read.c - a tolerant, bounded reader for UFF files.
 *
 * Design.  The whole file is held in memory and walked line by line
 * (LF or CR LF; a stray CR at a line's end is dropped).  A dataset is
 * framed by a line holding only -1 (columns 1-6) and its number on the
 * next line; known datasets are parsed record by record, unknown ones are
 * skipped to their closing -1 (binary ones, "NNNNb", by their byte count).
 *
 * Numbers are read by the Fortran column widths of the format (E13.5,
 * E20.12, D25.16, I10 ...), so fields that touch each other are split
 * correctly; when a line does not fit its columns (a writer that used
 * other widths) the reader falls back to whitespace-separated numbers,
 * and so it does when fields touch but the line also reads as blank-
 * separated numbers (values wider than their columns, cut in two: packed
 * Fortran fields never read that way, each token would hold two numbers).
 * Fortran quirks are accepted: D exponents, 3-digit exponents, and the
 * exponent letter dropped for |exp| > 99 ("1.0-100").  Text fields are
 * counted in characters, and invalid UTF-8 bytes are taken as Latin-1 so
 * every string handed out is valid UTF-8.
 *
 * Bounds.  No read goes past the buffer: every field is clipped to its
 * line.  No allocation follows a count from the file unchecked: a point
 * count is capped by what the remaining bytes could hold (2 bytes per
 * ASCII value, the exact width for binary), and open-ended lists (nodes)
 * grow with what is actually read.
 *
 * 58b.  The binary block follows the 11 ASCII header lines.  Writers
 * differ in the line ends around the block, so the reader tries the
 * natural start (right after the header line's terminator) and up to two
 * extra CR/LF bytes, and accepts the first start after which the block is
 * followed by optional white space and the closing -1.  A byte count
 * smaller than the points need (pyuff writes 8 bytes per complex value)
 * is tolerated when the points' size does end at a closing -1.
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "uff_impl.h"

/* Longest number field accepted (D25.17 plus slack). */
enum { NUM_MAX = 64 };
/* Most header integers or reals a record may announce (dataset 55 record 7/8). */
enum { HDR_MAX = 64 };

typedef struct {
    const char *name;
    const unsigned char *buf;
    size_t size;
    size_t pos;  /* offset of the next unread line */
    long line;   /* 1-based number of the next unread line */
    ema_error *err;
} reader;

typedef struct {
    const unsigned char *s; /* line text without its terminator */
    size_t len;
    long no;                /* 1-based line number */
} line_t;

typedef struct {
    const unsigned char *s;
    size_t len;
} span;

static ema_status fail(reader *r, long line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static ema_status fail(reader *r, long line, const char *fmt, ...)
{
    char msg[EMA_ERROR_TEXT_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return ema_error_set(r->err, EMA_EFORMAT, r->name, line > 0 ? line : 1, "%s", msg);
}

static ema_status oom(reader *r)
{
    return ema_error_set(r->err, EMA_ENOMEM, r->name, 0, "out of memory reading UFF");
}

/* The last line that exists, for errors at the end of the file. */
static long last_line(const reader *r)
{
    long n = r->line - 1;
    return n > 0 ? n : 1;
}

/* A printable excerpt of s for messages (quotes left to the caller). */
static const char *show(span s, char *out, size_t n)
{
    size_t k = 0, i = 0;
    for (; i < s.len && k + 4 < n && k < 40; i++)
        out[k++] = s.s[i] >= 0x20 && s.s[i] < 0x7F ? (char)s.s[i] : '?';
    if (i < s.len && k + 4 < n) {
        memcpy(out + k, "...", 3);
        k += 3;
    }
    out[k] = '\0';
    return out;
}

static int next_line(reader *r, line_t *ln)
{
    if (r->pos >= r->size)
        return 0;
    const unsigned char *s = r->buf + r->pos;
    size_t rem = r->size - r->pos;
    const unsigned char *nl = memchr(s, '\n', rem);
    size_t len = nl ? (size_t)(nl - s) : rem;
    r->pos += nl ? len + 1 : len;
    while (len > 0 && s[len - 1] == '\r')
        len--;
    ln->s = s;
    ln->len = len;
    ln->no = r->line++;
    return 1;
}

static int is_space(unsigned c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

static span trim(span s)
{
    while (s.len && is_space(s.s[0])) {
        s.s++;
        s.len--;
    }
    while (s.len && is_space(s.s[s.len - 1]))
        s.len--;
    return s;
}

static span whole(const line_t *ln)
{
    span s = {ln->s, ln->len};
    return s;
}

static int is_blank(const line_t *ln)
{
    return trim(whole(ln)).len == 0;
}

/* The -1 that opens and closes a dataset: right-justified in columns 1-6. */
static int is_delim(const line_t *ln)
{
    span t = trim(whole(ln));
    size_t right = ln->len;
    while (right && is_space(ln->s[right - 1]))
        right--;
    return t.len == 2 && t.s[0] == '-' && t.s[1] == '1' && right <= 6;
}

/* Characters [c0, c1) of the line, counting UTF-8 sequences as one column
 * and any invalid byte as one. */
static span columns(const line_t *ln, size_t c0, size_t c1)
{
    size_t i = 0, col = 0;
    while (i < ln->len && col < c0) {
        size_t k = uff_utf8_seq(ln->s + i, ln->len - i);
        i += k ? k : 1;
        col++;
    }
    size_t b0 = i;
    while (i < ln->len && col < c1) {
        size_t k = uff_utf8_seq(ln->s + i, ln->len - i);
        i += k ? k : 1;
        col++;
    }
    span s = {ln->s + b0, i - b0};
    return s;
}

/* Copy text into out (size n) as valid UTF-8 (invalid bytes read as
 * Latin-1), trailing blanks removed; empty text becomes "NONE" when
 * none_if_empty. */
static void copy_text(span s, char *out, size_t n, int none_if_empty)
{
    while (s.len && is_space(s.s[s.len - 1]))
        s.len--;
    size_t k = 0, i = 0;
    while (i < s.len) {
        size_t q = uff_utf8_seq(s.s + i, s.len - i);
        unsigned char tmp[2];
        const unsigned char *src = s.s + i;
        if (q == 0) {
            tmp[0] = (unsigned char)(0xC0 | (s.s[i] >> 6));
            tmp[1] = (unsigned char)(0x80 | (s.s[i] & 0x3F));
            src = tmp;
            q = 2;
            i++;
        } else {
            i += q;
        }
        if (src[0] < 0x20 && src[0] != '\t')
            continue; /* control characters have no place in a label */
        if (k + q >= n)
            break;
        if (src[0] == '\t')
            out[k] = ' ';
        else
            memcpy(out + k, src, q);
        k += q;
    }
    out[k] = '\0';
    if (k == 0 && none_if_empty)
        snprintf(out, n, "NONE");
}

/* Integer field: 0 ok, 1 blank (value 0), -1 not an integer. */
static int parse_int(span s, long *out)
{
    s = trim(s);
    *out = 0;
    if (!s.len)
        return 1;
    size_t i = 0;
    int neg = 0;
    if (s.s[0] == '+' || s.s[0] == '-') {
        neg = s.s[0] == '-';
        i = 1;
    }
    if (i == s.len)
        return -1;
    long v = 0;
    for (; i < s.len; i++) {
        if (s.s[i] < '0' || s.s[i] > '9')
            return -1;
        if (v > (INT_MAX - (s.s[i] - '0')) / 10)
            return -1;
        v = v * 10 + (s.s[i] - '0');
    }
    *out = neg ? -v : v;
    return 0;
}

/* Clinger's fast path for a normalised number [sign]digits[.digits][E[sign]digits]:
 * when the significant digits form an integer m < 2^53 and the decimal
 * exponent e has |e| <= 22, m and 10^|e| are exact doubles and one IEEE
 * multiplication or division rounds correctly, giving strtod's result.
 * Returns 1 with *out set, or 0 to leave the number to strtod (any other
 * shape, more digits, larger exponents). */
static int fast_real(const char *b, double *out)
{
    static const double p10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                   1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                   1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    const char *p = b;
    int neg = *p == '-';
    if (*p == '-' || *p == '+')
        p++;
    uint64_t m = 0;
    int nd = 0, scale = 0, any = 0;
    for (; *p >= '0' && *p <= '9'; p++, any = 1) {
        if (m || *p != '0') {
            if (++nd > 15)
                return 0;
            m = m * 10 + (uint64_t)(*p - '0');
        }
    }
    if (*p == '.') {
        for (p++; *p >= '0' && *p <= '9'; p++, any = 1) {
            scale--;
            if (m || *p != '0') {
                if (++nd > 15)
                    return 0;
                m = m * 10 + (uint64_t)(*p - '0');
            }
        }
    }
    if (!any)
        return 0;
    int e = 0;
    if (*p == 'E') {
        p++;
        int eneg = *p == '-';
        if (*p == '-' || *p == '+')
            p++;
        if (!(*p >= '0' && *p <= '9'))
            return 0;
        for (; *p >= '0' && *p <= '9'; p++) {
            e = e * 10 + (*p - '0');
            if (e > 9999)
                return 0;
        }
        if (eneg)
            e = -e;
    }
    if (*p)
        return 0;
    e += scale;
    double v = (double)m;
    if (m == 0)
        v = 0.0;
    else if (e >= 0 && e <= 22)
        v *= p10[e];
    else if (e < 0 && e >= -22)
        v /= p10[-e];
    else
        return 0;
    *out = neg ? -v : v;
    return 1;
}

/* Real field in Fortran E/D/F form: 0 ok, 1 blank (value 0), -1 bad. */
static int parse_real(span s, double *out)
{
    s = trim(s);
    *out = 0.0;
    if (!s.len)
        return 1;
    if (s.len >= NUM_MAX - 1)
        return -1;
    char b[NUM_MAX + 1];
    size_t k = 0;
    int has_exp = 0, digits = 0;
    for (size_t i = 0; i < s.len; i++) {
        unsigned c = s.s[i];
        if (c >= '0' && c <= '9') {
            digits++;
            b[k++] = (char)c;
        } else if (c == '.') {
            b[k++] = '.';
        } else if (c == 'E' || c == 'e' || c == 'D' || c == 'd') {
            if (has_exp)
                return -1;
            has_exp = 1;
            b[k++] = 'E';
        } else if (c == '+' || c == '-') {
            /* A sign after a mantissa digit without an exponent letter is
             * Fortran's form for 3-digit exponents: 1.0-100 = 1.0E-100. */
            if (i > 0 && !has_exp && (b[k - 1] == '.' || (b[k - 1] >= '0' && b[k - 1] <= '9'))) {
                has_exp = 1;
                b[k++] = 'E';
            }
            b[k++] = (char)c;
        } else {
            return -1;
        }
    }
    b[k] = '\0';
    if (!digits)
        return -1;
    if (fast_real(b, out))
        return 0;
    char *end;
    errno = 0;
    double v = strtod(b, &end);
    if (end != b + k || !isfinite(v) || (errno == ERANGE && fabs(v) > 1.0))
        return -1;
    *out = v;
    return 0;
}

/* Whitespace-separated tokens of a span, at most max. */
static int tokens(span s, span *tok, int max)
{
    int n = 0;
    size_t i = 0;
    while (i < s.len) {
        while (i < s.len && (is_space(s.s[i]) || s.s[i] == '\n'))
            i++;
        if (i >= s.len)
            break;
        size_t b = i;
        while (i < s.len && !is_space(s.s[i]) && s.s[i] != '\n')
            i++;
        if (n == max)
            return max + 1;
        tok[n].s = s.s + b;
        tok[n].len = i - b;
        n++;
    }
    return n;
}

/* ---- number streams across lines ---- */

/* Where read values go: value j of a stream into its destination. */
typedef void (*sink_fn)(void *ctx, long j, double v);

static void sink_array(void *ctx, long j, double v)
{
    ((double *)ctx)[j] = v;
}

/* The values of one line by fixed column widths (cycled from the line's
 * start).  Returns the number of fields, storing those below `room`, or
 * -1 when a field is not a number (bad set to it).  *touch tells whether
 * some cut fell between two non-blank characters. */
static long line_fixed(const line_t *ln, const int *w, int nw, sink_fn put, void *ctx, long j0,
                       long room, span *bad, int *touch)
{
    *touch = 0;
    size_t pos = 0, len = ln->len;
    while (len && is_space(ln->s[len - 1]))
        len--;
    long n = 0;
    for (int k = 0; pos < len; k = (k + 1) % nw) {
        size_t end = pos + (size_t)w[k] < len ? pos + (size_t)w[k] : len;
        span f = {ln->s + pos, end - pos};
        double v;
        if (parse_real(f, &v) != 0) {
            *bad = f;
            return -1; /* a blank field mid-line is no fixed layout either */
        }
        if (n < room)
            put(ctx, j0 + n, v);
        n++;
        if (end < len && !is_space(ln->s[end - 1]) && !is_space(ln->s[end]))
            *touch = 1;
        pos = end;
    }
    return n;
}

/* The same by whitespace-separated numbers. */
static long line_free(const line_t *ln, sink_fn put, void *ctx, long j0, long room, span *bad)
{
    long n = 0;
    size_t i = 0;
    while (i < ln->len) {
        while (i < ln->len && is_space(ln->s[i]))
            i++;
        if (i >= ln->len)
            break;
        size_t b = i;
        while (i < ln->len && !is_space(ln->s[i]))
            i++;
        span f = {ln->s + b, i - b};
        double v;
        if (parse_real(f, &v) != 0) {
            *bad = f;
            return -1;
        }
        if (n < room)
            put(ctx, j0 + n, v);
        n++;
    }
    return n;
}

/* Read `need` numbers from the following lines into put().  Blank lines
 * are passed over.  `what` names the values in messages; `hdr_line` is
 * the line announcing the count.  Stops at the line holding the last
 * value. */
static ema_status read_numbers(reader *r, int ds, const char *what, long hdr_line, const int *w,
                               int nw, sink_fn put, void *ctx, long need)
{
    long got = 0;
    line_t ln;
    char tmp[64];
    while (got < need) {
        if (!next_line(r, &ln))
            return fail(r, last_line(r),
                        "dataset %d: file ends after %ld of the %ld %s announced at line %ld", ds,
                        got, need, what, hdr_line);
        if (is_delim(&ln))
            return fail(r, ln.no,
                        "dataset %d: closing -1 after %ld of the %ld %s announced at line %ld", ds,
                        got, need, what, hdr_line);
        if (is_blank(&ln))
            continue;
        span bad;
        int touch;
        long c = line_fixed(&ln, w, nw, put, ctx, got, need - got, &bad, &touch);
        if (c < 0 || touch) {
            /* Fields that touch are either Fortran's packed columns, which
             * never also read as blank-separated numbers, or values wider
             * than the format cut in two, which do: then the blanks rule. */
            span bad2;
            long c2 = line_free(&ln, put, ctx, got, need - got, &bad2);
            if (c2 >= 0)
                c = c2;
            else if (c >= 0) /* line_free overwrote values before failing */
                c = line_fixed(&ln, w, nw, put, ctx, got, need - got, &bad, &touch);
            else
                bad = bad2; /* name the blank-separated token at fault */
        }
        if (c < 0)
            return fail(r, ln.no, "dataset %d: '%s' is not a number", ds, show(bad, tmp, sizeof tmp));
        if (c > need - got)
            return fail(r, ln.no, "dataset %d: more than the %ld %s announced at line %ld", ds,
                        need, what, hdr_line);
        got += c;
    }
    return EMA_OK;
}

/* Integers of one header line: fixed columns of width w, else tokens.
 * Blank fields read 0; n fields are wanted, fewer on the line read 0. */
static ema_status header_ints(reader *r, int ds, const line_t *ln, int w, long *out, int n,
                              const char *what)
{
    int ok = 1;
    for (int k = 0; k < n; k++) {
        span f = columns(ln, (size_t)(k * w), (size_t)((k + 1) * w));
        if (parse_int(f, &out[k]) < 0)
            ok = 0;
    }
    span rest = columns(ln, (size_t)(n * w), SIZE_MAX);
    if (ok && trim(rest).len == 0)
        return EMA_OK;
    span tok[HDR_MAX];
    int nt = tokens(whole(ln), tok, HDR_MAX);
    if (nt <= n) {
        int k = 0;
        for (; k < nt; k++)
            if (parse_int(tok[k], &out[k]) != 0)
                break;
        if (k == nt) {
            for (; k < n; k++)
                out[k] = 0;
            return EMA_OK;
        }
    }
    char tmp[64];
    return fail(r, ln->no, "dataset %d: %s: expected %d integers, found '%s'", ds, what, n,
                show(trim(whole(ln)), tmp, sizeof tmp));
}

/* Next line of a dataset's header, which must exist and not be the -1. */
static ema_status header_line(reader *r, int ds, long start, const char *what, line_t *ln)
{
    if (!next_line(r, ln))
        return fail(r, last_line(r), "dataset %d (line %ld): file ends before %s", ds, start,
                    what);
    if (is_delim(ln))
        return fail(r, ln->no, "dataset %d (line %ld): closing -1 before %s", ds, start, what);
    return EMA_OK;
}

/* After a dataset's last record: blank lines, then its closing -1. */
static ema_status expect_end(reader *r, int ds, long start)
{
    line_t ln;
    while (next_line(r, &ln)) {
        if (is_delim(&ln))
            return EMA_OK;
        if (is_blank(&ln))
            continue;
        char tmp[64];
        return fail(r, ln.no, "dataset %d (line %ld): expected the closing -1, found '%s'", ds,
                    start, show(trim(whole(&ln)), tmp, sizeof tmp));
    }
    return fail(r, last_line(r), "dataset %d (line %ld): missing closing -1", ds, start);
}

/* ---- dataset 58 / 58b ---- */

/* Records 8-11: I10,3I5,2(1X,20A1). */
static ema_status read_axis(reader *r, long start, const char *what, uff_axis *a)
{
    line_t ln;
    ema_status st = header_line(r, 58, start, what, &ln);
    if (st)
        return st;
    long v[4];
    static const size_t c[5] = {0, 10, 15, 20, 25};
    for (int k = 0; k < 4; k++) {
        if (parse_int(columns(&ln, c[k], c[k + 1]), &v[k]) < 0) {
            char tmp[64];
            return fail(r, ln.no, "dataset 58: %s: '%s' is not an integer", what,
                        show(trim(columns(&ln, c[k], c[k + 1])), tmp, sizeof tmp));
        }
    }
    a->data_type = (int)v[0];
    a->length_exp = (int)v[1];
    a->force_exp = (int)v[2];
    a->temp_exp = (int)v[3];
    copy_text(trim(columns(&ln, 25, 46)), a->label, sizeof a->label, 1);
    copy_text(trim(columns(&ln, 46, 67)), a->unit, sizeof a->unit, 1);
    return EMA_OK;
}

/* Record 6: 2(I5,I10),2(1X,10A1,I10,I4). */
static ema_status read_rec6(reader *r, long start, uff_58 *rec)
{
    line_t ln;
    ema_status st = header_line(r, 58, start, "record 6", &ln);
    if (st)
        return st;
    static const size_t ci[8][2] = {{0, 5},   {5, 15},  {15, 20}, {20, 30},
                                    {41, 51}, {51, 55}, {66, 76}, {76, 80}};
    long v[8];
    int ok = 1;
    for (int k = 0; k < 8; k++)
        ok &= parse_int(columns(&ln, ci[k][0], ci[k][1]), &v[k]) >= 0;
    span rsp = columns(&ln, 31, 41), ref = columns(&ln, 56, 66);
    if (!ok || trim(columns(&ln, 80, SIZE_MAX)).len) {
        /* Not in the standard columns: ten blank-separated fields. */
        span tok[11];
        int nt = tokens(whole(&ln), tok, 10);
        static const int ti[8] = {0, 1, 2, 3, 5, 6, 8, 9};
        ok = nt == 10;
        for (int k = 0; ok && k < 8; k++)
            ok = parse_int(tok[ti[k]], &v[k]) == 0;
        if (!ok) {
            char tmp[64];
            return fail(r, ln.no, "dataset 58: record 6 (function and DOF): cannot read '%s'",
                        show(trim(whole(&ln)), tmp, sizeof tmp));
        }
        rsp = tok[4];
        ref = tok[7];
    }
    rec->func_type = (int)v[0];
    rec->func_id = (int)v[1];
    rec->version = (int)v[2];
    rec->load_case = (int)v[3];
    rec->rsp_node = (int)v[4];
    rec->rsp_dir = (int)v[5];
    rec->ref_node = (int)v[6];
    rec->ref_dir = (int)v[7];
    copy_text(trim(rsp), rec->rsp_entity, sizeof rec->rsp_entity, 1);
    copy_text(trim(ref), rec->ref_entity, sizeof rec->ref_entity, 1);
    return EMA_OK;
}

/* Record 7: 3I10,3E13.5.  Returns the line number in *no. */
static ema_status read_rec7(reader *r, long start, uff_58 *rec, long *no)
{
    line_t ln;
    ema_status st = header_line(r, 58, start, "record 7", &ln);
    if (st)
        return st;
    *no = ln.no;
    long iv[3];
    double dv[3];
    int ok = 1;
    for (int k = 0; k < 3; k++)
        ok &= parse_int(columns(&ln, (size_t)(10 * k), (size_t)(10 * k + 10)), &iv[k]) >= 0;
    for (int k = 0; k < 3; k++)
        ok &= parse_real(columns(&ln, (size_t)(30 + 13 * k), (size_t)(43 + 13 * k)), &dv[k]) >= 0;
    if (!ok || trim(columns(&ln, 69, SIZE_MAX)).len) {
        span tok[7];
        int nt = tokens(whole(&ln), tok, 6);
        ok = nt >= 3 && nt <= 6;
        for (int k = 0; ok && k < 3; k++)
            ok = parse_int(tok[k], &iv[k]) == 0;
        for (int k = 0; ok && k < 3; k++)
            ok = k + 3 >= nt ? (dv[k] = 0.0, 1) : parse_real(tok[k + 3], &dv[k]) == 0;
        if (!ok) {
            char tmp[64];
            return fail(r, ln.no, "dataset 58: record 7 (data form): cannot read '%s'",
                        show(trim(whole(&ln)), tmp, sizeof tmp));
        }
    }
    if (iv[0] != 2 && iv[0] != 4 && iv[0] != 5 && iv[0] != 6)
        return fail(r, ln.no, "dataset 58: ordinate data type %ld is not 2, 4, 5 or 6", iv[0]);
    if (iv[1] < 1)
        return fail(r, ln.no, "dataset 58: number of points %ld is not positive", iv[1]);
    if (iv[2] != 0 && iv[2] != 1)
        return fail(r, ln.no, "dataset 58: abscissa spacing %ld is not 0 (uneven) or 1 (even)",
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

/* After a binary block ending at offset t: optional white space and a -1
 * line.  Returns the offset after that line, or 0 when absent. */
static size_t trailer(const reader *r, size_t t)
{
    const unsigned char *b = r->buf;
    while (t < r->size && (is_space(b[t]) || b[t] == '\n'))
        t++;
    if (t + 2 > r->size || b[t] != '-' || b[t + 1] != '1')
        return 0;
    t += 2;
    while (t < r->size && (b[t] == ' ' || b[t] == '\t'))
        t++;
    if (t < r->size && b[t] != '\r' && b[t] != '\n')
        return 0;
    while (t < r->size && b[t] == '\r')
        t++;
    if (t < r->size && b[t] == '\n')
        t++;
    return t;
}

/* Locate a binary block of `len` bytes after the header line ending at
 * offset e (the first CR or LF).  Returns the block's start, or 0. */
static size_t find_block(const reader *r, size_t e, size_t len, size_t *after)
{
    const unsigned char *b = r->buf;
    size_t natural = e + (e + 1 < r->size && b[e] == '\r' && b[e + 1] == '\n' ? 2 : 1);
    size_t cand[4] = {natural, e + 1, e + 2, e + 3};
    for (int k = 0; k < 4; k++) {
        size_t s = cand[k];
        if (k > 0 && s == natural)
            continue;
        int ok = s <= r->size && len <= r->size - s;
        for (size_t q = e; ok && q < s; q++)
            ok = b[q] == '\r' || b[q] == '\n';
        if (!ok)
            continue;
        size_t t = trailer(r, s + len);
        if (t) {
            *after = t;
            return s;
        }
    }
    return 0;
}

/* Move the reader to offset `to`, counting the lines passed. */
static void skip_to(reader *r, size_t to)
{
    for (size_t q = r->pos; q < to; q++)
        r->line += r->buf[q] == '\n';
    r->pos = to;
}

/* The raw end (first CR or LF) of the line starting at the reader's position. */
static size_t raw_line_end(const reader *r)
{
    size_t e = r->pos;
    while (e < r->size && r->buf[e] != '\r' && r->buf[e] != '\n')
        e++;
    return e;
}

/* The 58b fields after "58b": byte order, float format, ASCII lines, bytes. */
typedef struct {
    long byte_order, fp_format, nlines, nbytes;
} bin_header;

static int parse_bin_header(span rest, bin_header *h)
{
    span tok[11];
    int nt = tokens(rest, tok, 10);
    if (nt < 4 || nt > 10)
        return -1;
    long v[4];
    for (int k = 0; k < 4; k++)
        if (parse_int(tok[k], &v[k]) != 0)
            return -1;
    h->byte_order = v[0];
    h->fp_format = v[1];
    h->nlines = v[2];
    h->nbytes = v[3];
    return 0;
}

static ema_status read_58_binary(reader *r, long start, long num_line, const bin_header *h,
                                 long rec7_line, uff_58 *rec)
{
    /* The header's last line was read up to its raw end by the caller. */
    size_t e = raw_line_end(r);
    if (e >= r->size)
        return fail(r, last_line(r), "dataset 58b (line %ld): file ends before the binary block",
                    start);
    int size = rec->ord_data_type == 2 || rec->ord_data_type == 5 ? 4 : 8;
    long per = (rec->is_complex ? 2 : 1) + (rec->even ? 0 : 1);
    size_t left = r->size - e - 1;
    if ((size_t)h->nbytes > left)
        return fail(r, num_line, "dataset 58b: byte count %ld is larger than the %zu bytes left "
                    "in the file", h->nbytes, left);
    if ((size_t)rec->num_pts > left / (size_t)(per * size))
        return fail(r, rec7_line, "dataset 58b: %ld points need %ld bytes, only %zu left in the "
                    "file", rec->num_pts, rec->num_pts * per * size, left);
    size_t need = (size_t)(rec->num_pts * per * size), after = 0, s = 0;
    if ((size_t)h->nbytes >= need)
        s = find_block(r, e, (size_t)h->nbytes, &after);
    if (!s && (size_t)h->nbytes < need)
        s = find_block(r, e, need, &after);
    if (!s) {
        if ((size_t)h->nbytes < need)
            return fail(r, num_line, "dataset 58b: byte count %ld is less than the %zu bytes of "
                        "%ld points", h->nbytes, need, rec->num_pts);
        return fail(r, num_line, "dataset 58b: no closing -1 after the %ld-byte binary block",
                    h->nbytes);
    }
    rec->x = malloc((size_t)rec->num_pts * sizeof *rec->x);
    rec->y = malloc((size_t)rec->num_pts * sizeof *rec->y);
    if (!rec->x || !rec->y)
        return oom(r);
    sink58 sk = {rec, (int)per};
    const unsigned char *b = r->buf + s;
    int little = h->byte_order == UFF_LITTLE_ENDIAN;
    for (long j = 0; j < rec->num_pts * per; j++) {
        double v = decode(b + (size_t)j * (size_t)size, size, little);
        if (!isfinite(v))
            return fail(r, num_line, "dataset 58b: binary value %ld is not finite", j + 1);
        sink_58(&sk, j, v);
    }
    if (!rec->is_complex)
        for (long p = 0; p < rec->num_pts; p++)
            ((double *)rec->y)[2 * p + 1] = 0.0;
    skip_to(r, after);
    return EMA_OK;
}

static ema_status read_58(reader *r, long start, const line_t *num, span rest, uff_file *f)
{
    uff_58 *rec = calloc(1, sizeof *rec);
    if (!rec)
        return oom(r);
    uff_58_init(rec);
    rec->x = NULL;
    rec->y = NULL;
    ema_status st = EMA_OK;
    bin_header h = {0, 0, 0, 0};
    int binary = rest.len && (rest.s[0] == 'b' || rest.s[0] == 'B');
    if (binary) {
        rest.s++;
        rest.len--;
        if (parse_bin_header(rest, &h) != 0) {
            char tmp[64];
            st = fail(r, num->no, "dataset 58b: cannot read byte order, format, line and byte "
                      "counts from '%s'", show(trim(rest), tmp, sizeof tmp));
        } else if (h.byte_order != UFF_LITTLE_ENDIAN && h.byte_order != UFF_BIG_ENDIAN) {
            st = fail(r, num->no, "dataset 58b: byte order %ld is not 1 (little) or 2 (big "
                      "endian)", h.byte_order);
        } else if (h.fp_format != 2) {
            st = fail(r, num->no, "dataset 58b: floating-point format %ld is not 2 (IEEE 754)",
                      h.fp_format);
        } else if (h.nlines != 11) {
            st = fail(r, num->no, "dataset 58b: %ld ASCII header lines, expected 11", h.nlines);
        } else if (h.nbytes < 0) {
            st = fail(r, num->no, "dataset 58b: negative byte count %ld", h.nbytes);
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
        st = header_line(r, 58, start, what, &ln);
        if (!st)
            copy_text(columns(&ln, 0, 80), rec->id[k], sizeof rec->id[k], 1);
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
        sub.size = raw_line_end(r);
        st = read_axis(&sub, start, "record 11 (z axis)", &rec->zaxis);
        if (!st)
            st = read_58_binary(r, start, num->no, &h, rec7_line, rec);
    } else if (!st) {
        st = read_axis(r, start, "record 11 (z axis)", &rec->zaxis);
        long per = (rec->is_complex ? 2 : 1) + (rec->even ? 0 : 1);
        size_t left = r->size - r->pos;
        if (!st && (size_t)rec->num_pts > left / (size_t)(2 * per))
            st = fail(r, rec7_line, "dataset 58: %ld points cannot fit in the %zu bytes left in "
                      "the file", rec->num_pts, left);
        if (!st) {
            rec->x = malloc((size_t)rec->num_pts * sizeof *rec->x);
            rec->y = calloc((size_t)rec->num_pts, sizeof *rec->y);
            if (!rec->x || !rec->y)
                st = oom(r);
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
            st = read_numbers(r, 58, "values", rec7_line, w, nw, sink_58, &sk,
                              rec->num_pts * per);
        }
        if (!st)
            st = expect_end(r, 58, start);
    }
    if (!st && rec->even)
        for (long p = 0; p < rec->num_pts; p++)
            rec->x[p] = rec->abscissa_min + (double)p * rec->abscissa_inc;
    if (st) {
        uff_entry_free(58, rec);
        return st;
    }
    return uff_file_append(f, 58, start, rec) ? oom(r) : EMA_OK;
}

/* ---- nodes, mode shapes, trace lines, header, units ---- */

/* One record of integers ('i') and reals ('r'): the fixed columns of the
 * given widths, or failing that exactly as many blank-separated fields.
 * Returns 0, or -1 when neither reading works. */
static int parse_record(const line_t *ln, const char *kinds, const int *w, long *iv, double *dv)
{
    int n = (int)strlen(kinds), ni = 0, nr = 0, ok = 1;
    size_t col = 0;
    for (int k = 0; k < n; k++) {
        span f = columns(ln, col, col + (size_t)w[k]);
        col += (size_t)w[k];
        if (kinds[k] == 'i')
            ok &= parse_int(f, &iv[ni++]) >= 0;
        else
            ok &= parse_real(f, &dv[nr++]) >= 0;
    }
    if (ok && trim(columns(ln, col, SIZE_MAX)).len == 0)
        return 0;
    span tok[17];
    if (tokens(whole(ln), tok, 16) != n)
        return -1;
    ni = nr = 0;
    for (int k = 0; k < n; k++) {
        if (kinds[k] == 'i' ? parse_int(tok[k], &iv[ni++]) != 0
                            : parse_real(tok[k], &dv[nr++]) != 0)
            return -1;
    }
    return 0;
}

static ema_status bad_record(reader *r, int ds, const line_t *ln, const char *what)
{
    char tmp[64];
    return fail(r, ln->no, "dataset %d: cannot read %s from '%s'", ds, what,
                show(trim(whole(ln)), tmp, sizeof tmp));
}

/* Grow an array of n elements of `size` bytes to hold one more. */
static int grow(void **p, size_t *cap, size_t n, size_t size)
{
    if (n < *cap)
        return 0;
    size_t c = *cap ? 2 * *cap : 64;
    void *q = realloc(*p, c * size);
    if (!q)
        return -1;
    *p = q;
    *cap = c;
    return 0;
}

static ema_status read_nodes(reader *r, int ds, long start, uff_file *f)
{
    uff_nodes *ns = calloc(1, sizeof *ns);
    if (!ns)
        return oom(r);
    ns->dataset = ds;
    size_t cap = 0;
    ema_status st = EMA_OK;
    line_t ln;
    for (;;) {
        if (!next_line(r, &ln)) {
            st = fail(r, last_line(r), "dataset %d (line %ld): missing closing -1", ds, start);
            break;
        }
        if (is_delim(&ln))
            break;
        if (is_blank(&ln))
            continue;
        long iv[4];
        double dv[3];
        if (ds == 15) {
            static const int w15[7] = {10, 10, 10, 10, 13, 13, 13};
            if (parse_record(&ln, "iiiirrr", w15, iv, dv)) {
                st = bad_record(r, ds, &ln, "a node (4I10,3E13.5)");
                break;
            }
        } else {
            static const int w1[4] = {10, 10, 10, 10}, w2[3] = {25, 25, 25};
            if (parse_record(&ln, "iiii", w1, iv, dv)) {
                st = bad_record(r, ds, &ln, "record 1 of a node (4I10)");
                break;
            }
            st = header_line(r, ds, start, "the coordinates of a node", &ln);
            if (st)
                break;
            if (parse_record(&ln, "rrr", w2, iv, dv)) {
                st = bad_record(r, ds, &ln, "node coordinates (3D25.16)");
                break;
            }
        }
        if (grow((void **)&ns->node, &cap, (size_t)ns->nnode, sizeof *ns->node)) {
            st = oom(r);
            break;
        }
        uff_node *n = &ns->node[ns->nnode++];
        n->label = (int)iv[0];
        n->def_cs = (int)iv[1];
        n->disp_cs = (int)iv[2];
        n->color = (int)iv[3];
        n->x = dv[0];
        n->y = dv[1];
        n->z = dv[2];
    }
    if (st) {
        uff_entry_free(ds, ns);
        return st;
    }
    return uff_file_append(f, ds, start, ns) ? oom(r) : EMA_OK;
}

/* Skip to the closing -1 of a dataset this reader does not keep. */
static ema_status skip_text(reader *r, int ds, long start)
{
    line_t ln;
    while (next_line(r, &ln))
        if (is_delim(&ln))
            return EMA_OK;
    return fail(r, last_line(r), "dataset %d (line %ld): missing closing -1", ds, start);
}

static ema_status read_55(reader *r, long start, uff_file *f)
{
    uff_55 *m = calloc(1, sizeof *m);
    if (!m)
        return oom(r);
    uff_55_init(m);
    ema_status st = EMA_OK;
    line_t ln;
    for (int k = 0; !st && k < 5; k++) {
        char what[32];
        snprintf(what, sizeof what, "ID line %d", k + 1);
        st = header_line(r, 55, start, what, &ln);
        if (!st)
            copy_text(columns(&ln, 0, 80), m->id[k], sizeof m->id[k], 1);
    }
    long iv[8];
    double dv[1];
    if (!st)
        st = header_line(r, 55, start, "record 6", &ln);
    if (!st) {
        static const int w6[6] = {10, 10, 10, 10, 10, 10};
        if (parse_record(&ln, "iiiiii", w6, iv, dv))
            st = bad_record(r, 55, &ln, "record 6 (6I10)");
        else if (iv[4] != 2 && iv[4] != 4 && iv[4] != 5 && iv[4] != 6)
            st = fail(r, ln.no, "dataset 55: data type %ld is not 2, 4 (real) or 5, 6 (complex)",
                      iv[4]);
        else if (iv[5] < 1 || iv[5] > UFF_55_MAX_NDV)
            st = fail(r, ln.no, "dataset 55: %ld values per node, expected 1 to %d", iv[5],
                      UFF_55_MAX_NDV);
    }
    if (!st) {
        m->model_type = (int)iv[0];
        m->analysis_type = (int)iv[1];
        m->data_char = (int)iv[2];
        m->spec_data_type = (int)iv[3];
        m->data_type = (int)iv[4];
        m->ndv = (int)iv[5];
        st = header_line(r, 55, start, "record 7", &ln);
    }
    long rec7 = 0;
    if (!st) {
        rec7 = ln.no;
        st = header_ints(r, 55, &ln, 10, iv, 8, "record 7");
    }
    if (!st && (iv[1] < 1 || iv[1] > HDR_MAX))
        st = fail(r, ln.no, "dataset 55: %ld real parameters, expected 1 to %d", iv[1], HDR_MAX);
    double par[HDR_MAX];
    int wide = m->data_type == 4 || m->data_type == 6;
    const int w13[1] = {13}, w20[1] = {20};
    if (!st) {
        m->load_case = (int)iv[2];
        m->mode_number = (int)iv[3];
        st = read_numbers(r, 55, "real parameters", rec7, wide ? w20 : w13, 1, sink_array, par,
                          iv[1]);
    }
    if (!st && m->analysis_type == UFF_ANALYSIS_NORMAL_MODE) {
        if (iv[1] < 3)
            st = fail(r, rec7, "dataset 55: normal mode with %ld real parameters, expected 4",
                      iv[1]);
        else {
            m->frequency_hz = par[0];
            m->modal_mass = par[1];
            m->damping_ratio = par[2];
            m->hysteretic_damping = iv[1] > 3 ? par[3] : 0.0;
        }
    } else if (!st && (m->analysis_type == UFF_ANALYSIS_COMPLEX_MODE || m->analysis_type == 7)) {
        if (iv[1] < 6)
            st = fail(r, rec7, "dataset 55: complex mode with %ld real parameters, expected 6",
                      iv[1]);
        else {
            m->eigenvalue = par[0] + I * par[1];
            m->modal_a = par[2] + I * par[3];
            m->modal_b = par[4] + I * par[5];
            double w = cabs(m->eigenvalue);
            m->frequency_hz = w / (2.0 * M_PI);
            m->damping_ratio = w > 0.0 ? -par[0] / w : 0.0;
        }
    } else if (!st) {
        /* Other analyses (static, frequency response, ...) are not mode
         * shapes: pass over them like an unknown dataset. */
        uff_entry_free(55, m);
        st = skip_text(r, 55, start);
        if (!st)
            f->skipped++;
        return st;
    }
    int cplx = m->data_type == 5 || m->data_type == 6;
    long nval = m->ndv * (cplx ? 2 : 1);
    size_t cap = 0;
    while (!st) {
        if (!next_line(r, &ln)) {
            st = fail(r, last_line(r), "dataset 55 (line %ld): missing closing -1", start);
            break;
        }
        if (is_delim(&ln))
            break;
        if (is_blank(&ln))
            continue;
        static const int w9[1] = {10};
        long node;
        double vals[2 * UFF_55_MAX_NDV];
        if (parse_record(&ln, "i", w9, &node, dv)) {
            st = bad_record(r, 55, &ln, "a node number (record 9, I10)");
            break;
        }
        st = read_numbers(r, 55, "values of a node", ln.no, wide ? w20 : w13, 1, sink_array, vals,
                          nval);
        if (st)
            break;
        size_t c0 = cap;
        if (grow((void **)&m->node, &c0, (size_t)m->nnode, sizeof *m->node) ||
            grow((void **)&m->value, &cap, (size_t)m->nnode,
                 (size_t)m->ndv * sizeof *m->value)) {
            st = oom(r);
            break;
        }
        m->node[m->nnode] = (int)node;
        for (int k = 0; k < m->ndv; k++)
            m->value[m->nnode * m->ndv + k] = cplx ? vals[2 * k] + I * vals[2 * k + 1] : vals[k];
        m->nnode++;
    }
    if (st) {
        uff_entry_free(55, m);
        return st;
    }
    return uff_file_append(f, 55, start, m) ? oom(r) : EMA_OK;
}

static ema_status read_82(reader *r, long start, uff_file *f)
{
    uff_82 *t = calloc(1, sizeof *t);
    if (!t)
        return oom(r);
    line_t ln;
    long iv[3];
    double dv[1], *tmp = NULL;
    static const int w1[3] = {10, 10, 10}, w3[1] = {10};
    ema_status st = header_line(r, 82, start, "record 1", &ln);
    long rec1 = st ? 0 : ln.no;
    if (!st && parse_record(&ln, "iii", w1, iv, dv))
        st = bad_record(r, 82, &ln, "record 1 (3I10)");
    if (!st && iv[1] < 0)
        st = fail(r, ln.no, "dataset 82: negative node count %ld", iv[1]);
    if (!st && (size_t)iv[1] > (r->size - r->pos) / 2)
        st = fail(r, ln.no, "dataset 82: %ld nodes cannot fit in the rest of the file", iv[1]);
    if (!st) {
        t->trace = (int)iv[0];
        t->nnode = iv[1];
        t->color = (int)iv[2];
        st = header_line(r, 82, start, "the ID line", &ln);
    }
    if (!st) {
        copy_text(columns(&ln, 0, 80), t->id, sizeof t->id, 1);
        t->node = malloc(((size_t)t->nnode + 1) * sizeof *t->node);
        tmp = malloc(((size_t)t->nnode + 1) * sizeof *tmp);
        if (!t->node || !tmp)
            st = oom(r);
    }
    if (!st)
        st = read_numbers(r, 82, "nodes", rec1, w3, 1, sink_array, tmp, t->nnode);
    for (long k = 0; !st && k < t->nnode; k++) {
        if (tmp[k] != floor(tmp[k]) || fabs(tmp[k]) > INT_MAX)
            st = fail(r, r->line - 1, "dataset 82: node %ld of the trace line is not an integer",
                      k + 1);
        else
            t->node[k] = (int)tmp[k];
    }
    free(tmp);
    if (!st)
        st = expect_end(r, 82, start);
    if (st) {
        uff_entry_free(82, t);
        return st;
    }
    return uff_file_append(f, 82, start, t) ? oom(r) : EMA_OK;
}

static ema_status read_151(reader *r, long start, uff_file *f)
{
    uff_151 *h = calloc(1, sizeof *h);
    if (!h)
        return oom(r);
    char *field[7] = {h->model_name, h->description, h->db_program, h->db_created,
                      h->db_saved,   h->program,     h->written};
    for (int k = 0; k < 7; k++)
        strcpy(field[k], "NONE");
    line_t ln;
    int k = 0;
    for (;;) {
        if (!next_line(r, &ln)) {
            uff_entry_free(151, h);
            return fail(r, last_line(r), "dataset 151 (line %ld): missing closing -1", start);
        }
        if (is_delim(&ln))
            break;
        if (k < 7)
            copy_text(columns(&ln, 0, 80), field[k], UFF_ID_MAX, 1);
        k++; /* later I-DEAS versions add records; they are not kept */
    }
    return uff_file_append(f, 151, start, h) ? oom(r) : EMA_OK;
}

static ema_status read_164(reader *r, long start, uff_file *f)
{
    uff_164 *u = calloc(1, sizeof *u);
    if (!u)
        return oom(r);
    line_t ln;
    long iv[2];
    double dv[3];
    static const int w2[3] = {25, 25, 25}, w3[1] = {25};
    ema_status st = header_line(r, 164, start, "record 1", &ln);
    if (!st) {
        span desc = columns(&ln, 10, 30);
        int ok = parse_int(columns(&ln, 0, 10), &iv[0]) >= 0 &&
                 parse_int(columns(&ln, 30, 40), &iv[1]) >= 0 &&
                 trim(columns(&ln, 40, SIZE_MAX)).len == 0;
        if (!ok) {
            /* code, description words, temperature mode */
            span tok[17];
            int nt = tokens(whole(&ln), tok, 16);
            ok = nt >= 2 && nt <= 16 && parse_int(tok[0], &iv[0]) == 0 &&
                 parse_int(tok[nt - 1], &iv[1]) == 0;
            if (ok) {
                desc.s = tok[0].s + tok[0].len;
                desc.len = (size_t)(tok[nt - 1].s - desc.s);
            }
        }
        if (!ok)
            st = bad_record(r, 164, &ln, "record 1 (I10,20A1,I10)");
        else {
            u->code = (int)iv[0];
            u->temp_mode = (int)iv[1];
            copy_text(trim(desc), u->description, sizeof u->description, 1);
        }
    }
    if (!st)
        st = header_line(r, 164, start, "record 2", &ln);
    if (!st && parse_record(&ln, "rrr", w2, iv, dv))
        st = bad_record(r, 164, &ln, "the unit factors (3D25.17)");
    if (!st) {
        u->length = dv[0];
        u->force = dv[1];
        u->temperature = dv[2];
        st = header_line(r, 164, start, "record 3", &ln);
    }
    if (!st && parse_record(&ln, "r", w3, iv, dv))
        st = bad_record(r, 164, &ln, "the temperature offset (D25.17)");
    if (!st) {
        u->temperature_offset = dv[0];
        st = expect_end(r, 164, start);
    }
    if (st) {
        uff_entry_free(164, u);
        return st;
    }
    return uff_file_append(f, 164, start, u) ? oom(r) : EMA_OK;
}

/* An unknown "NNNNb" dataset: skip its ASCII lines and its block by the
 * byte count; when the header does not parse, scan for the -1. */
static ema_status skip_binary(reader *r, int ds, long start, const line_t *num, span rest)
{
    bin_header h;
    if (parse_bin_header(rest, &h) == 0 && h.nlines >= 0 && h.nbytes >= 0) {
        size_t keep_pos = r->pos;
        long keep_line = r->line;
        size_t last = (size_t)(num->s - r->buf);
        line_t ln;
        long k = 0;
        for (; k < h.nlines; k++) {
            last = r->pos;
            if (!next_line(r, &ln) || is_delim(&ln))
                break;
        }
        if (k == h.nlines) {
            r->pos = last;
            size_t e = raw_line_end(r), after;
            r->pos = keep_pos;
            r->line = keep_line;
            if (e < r->size && find_block(r, e, (size_t)h.nbytes, &after)) {
                skip_to(r, after);
                return EMA_OK;
            }
        }
        r->pos = keep_pos;
        r->line = keep_line;
    }
    return skip_text(r, ds, start);
}

ema_status uff_read_buffer(const char *name, const void *data, size_t size, uff_file **out,
                           ema_error *err)
{
    *out = NULL;
    uff_file *f = calloc(1, sizeof *f);
    if (!f)
        return ema_error_set(err, EMA_ENOMEM, name, 0, "out of memory reading UFF");
    reader r = {name ? name : "(buffer)", data, data ? size : 0, 0, 1, err};
    /* Windows tools may start a UTF-8 text file with a byte order mark. */
    if (r.size >= 3 && !memcmp(r.buf, "\xEF\xBB\xBF", 3))
        r.pos = 3;
    ema_status st = EMA_OK;
    line_t ln, num;
    char tmp[64];
    while (!st && next_line(&r, &ln)) {
        if (is_blank(&ln))
            continue;
        if (!is_delim(&ln)) {
            st = fail(&r, ln.no, "expected the -1 that opens a dataset, found '%s'",
                      show(trim(whole(&ln)), tmp, sizeof tmp));
            break;
        }
        long start = ln.no;
        if (!next_line(&r, &num)) {
            st = fail(&r, last_line(&r), "file ends after the -1 at line %ld", start);
            break;
        }
        span t = trim(whole(&num));
        size_t i = 0;
        long ds = 0;
        while (i < t.len && i < 7 && t.s[i] >= '0' && t.s[i] <= '9')
            ds = ds * 10 + (t.s[i++] - '0');
        span rest = {t.s + i, t.len - i};
        int bin = rest.len && (rest.s[0] == 'b' || rest.s[0] == 'B');
        if (i == 0 || i == 7 || (rest.len && !bin && !is_space(rest.s[0]))) {
            st = fail(&r, num.no, "'%s' is not a dataset number", show(t, tmp, sizeof tmp));
            break;
        }
        switch (bin && ds != 58 ? -1 : ds) {
        case 58:
            st = read_58(&r, start, &num, rest, f);
            break;
        case 15:
        case 2411:
            st = read_nodes(&r, (int)ds, start, f);
            break;
        case 55:
            st = read_55(&r, start, f);
            break;
        case 82:
            st = read_82(&r, start, f);
            break;
        case 151:
            st = read_151(&r, start, f);
            break;
        case 164:
            st = read_164(&r, start, f);
            break;
        default:
            if (bin) {
                rest.s++;
                rest.len--;
                st = skip_binary(&r, (int)ds, start, &num, rest);
            } else {
                st = skip_text(&r, (int)ds, start);
            }
            if (!st)
                f->skipped++;
            break;
        }
    }
    if (st) {
        uff_file_free(f);
        return st;
    }
    *out = f;
    return EMA_OK;
}

ema_status uff_read_file(const char *path, uff_file **out, ema_error *err)
{
    *out = NULL;
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return ema_error_set(err, EMA_EIO, path, 0, "cannot open: %s", strerror(errno));
    size_t cap = 1 << 16, n = 0;
    struct stat sb;
    if (fstat(fileno(fp), &sb) == 0 && S_ISREG(sb.st_mode) && sb.st_size > 0)
        cap = (size_t)sb.st_size + 1;
    unsigned char *buf = malloc(cap);
    if (!buf) {
        fclose(fp);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory reading the file");
    }
    for (;;) {
        if (n == cap) {
            unsigned char *b = cap < SIZE_MAX / 2 ? realloc(buf, 2 * cap) : NULL;
            if (!b) {
                free(buf);
                fclose(fp);
                return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory reading the file");
            }
            buf = b;
            cap *= 2;
        }
        size_t got = fread(buf + n, 1, cap - n, fp);
        n += got;
        if (got == 0)
            break;
    }
    int bad = ferror(fp);
    int saved = errno;
    fclose(fp);
    if (bad) {
        free(buf);
        return ema_error_set(err, EMA_EIO, path, 0, "read failed: %s", strerror(saved));
    }
    ema_status st = uff_read_buffer(path, buf, n, out, err);
    free(buf);
    return st;
}
