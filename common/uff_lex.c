/* uff_lex.c - lines, Fortran fields and number streams for the UFF reader.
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
 */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "uff_lex.h"

ema_status uffr_fail(reader *r, long line, const char *fmt, ...)
{
    char msg[EMA_ERROR_TEXT_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return ema_error_set(r->err, EMA_EFORMAT, r->name, line > 0 ? line : 1, "%s", msg);
}

ema_status uffr_oom(reader *r)
{
    return ema_error_set(r->err, EMA_ENOMEM, r->name, 0, "out of memory reading UFF");
}

/* The last line that exists, for errors at the end of the file. */
long uffr_last_line(const reader *r)
{
    long n = r->line - 1;
    return n > 0 ? n : 1;
}

/* A printable excerpt of s for messages (quotes left to the caller). */
const char *uffr_show(span s, char *out, size_t n)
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

int uffr_next_line(reader *r, line_t *ln)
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

int uffr_is_space(unsigned c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

span uffr_trim(span s)
{
    while (s.len && uffr_is_space(s.s[0])) {
        s.s++;
        s.len--;
    }
    while (s.len && uffr_is_space(s.s[s.len - 1]))
        s.len--;
    return s;
}

span uffr_whole(const line_t *ln)
{
    span s = {ln->s, ln->len};
    return s;
}

int uffr_is_blank(const line_t *ln)
{
    return uffr_trim(uffr_whole(ln)).len == 0;
}

/* The -1 that opens and closes a dataset: right-justified in columns 1-6. */
int uffr_is_delim(const line_t *ln)
{
    span t = uffr_trim(uffr_whole(ln));
    size_t right = ln->len;
    while (right && uffr_is_space(ln->s[right - 1]))
        right--;
    return t.len == 2 && t.s[0] == '-' && t.s[1] == '1' && right <= 6;
}

/* Characters [c0, c1) of the line, counting UTF-8 sequences as one column
 * and any invalid byte as one. */
span uffr_columns(const line_t *ln, size_t c0, size_t c1)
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
void uffr_copy_text(span s, char *out, size_t n, int none_if_empty)
{
    while (s.len && uffr_is_space(s.s[s.len - 1]))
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
int uffr_parse_int(span s, long *out)
{
    s = uffr_trim(s);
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
int uffr_parse_real(span s, double *out)
{
    s = uffr_trim(s);
    *out = 0.0;
    if (!s.len)
        return 1;
    if (s.len >= UFFR_NUM_MAX - 1)
        return -1;
    char b[UFFR_NUM_MAX + 1];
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
int uffr_tokens(span s, span *tok, int max)
{
    int n = 0;
    size_t i = 0;
    while (i < s.len) {
        while (i < s.len && (uffr_is_space(s.s[i]) || s.s[i] == '\n'))
            i++;
        if (i >= s.len)
            break;
        size_t b = i;
        while (i < s.len && !uffr_is_space(s.s[i]) && s.s[i] != '\n')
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

void uffr_sink_array(void *ctx, long j, double v)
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
    while (len && uffr_is_space(ln->s[len - 1]))
        len--;
    long n = 0;
    for (int k = 0; pos < len; k = (k + 1) % nw) {
        size_t end = pos + (size_t)w[k] < len ? pos + (size_t)w[k] : len;
        span f = {ln->s + pos, end - pos};
        double v;
        if (uffr_parse_real(f, &v) != 0) {
            *bad = f;
            return -1; /* a blank field mid-line is no fixed layout either */
        }
        if (n < room)
            put(ctx, j0 + n, v);
        n++;
        if (end < len && !uffr_is_space(ln->s[end - 1]) && !uffr_is_space(ln->s[end]))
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
        while (i < ln->len && uffr_is_space(ln->s[i]))
            i++;
        if (i >= ln->len)
            break;
        size_t b = i;
        while (i < ln->len && !uffr_is_space(ln->s[i]))
            i++;
        span f = {ln->s + b, i - b};
        double v;
        if (uffr_parse_real(f, &v) != 0) {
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
ema_status uffr_read_numbers(reader *r, int ds, const char *what, long hdr_line, const int *w,
                             int nw, sink_fn put, void *ctx, long need)
{
    long got = 0;
    line_t ln;
    char tmp[64];
    while (got < need) {
        if (!uffr_next_line(r, &ln))
            return uffr_fail(r, uffr_last_line(r),
                             "dataset %d: file ends after %ld of the %ld %s announced at line %ld",
                             ds, got, need, what, hdr_line);
        if (uffr_is_delim(&ln))
            return uffr_fail(r, ln.no,
                             "dataset %d: closing -1 after %ld of the %ld %s announced at line %ld",
                             ds, got, need, what, hdr_line);
        if (uffr_is_blank(&ln))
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
            return uffr_fail(r, ln.no, "dataset %d: '%s' is not a number", ds,
                             uffr_show(bad, tmp, sizeof tmp));
        if (c > need - got)
            return uffr_fail(r, ln.no, "dataset %d: more than the %ld %s announced at line %ld", ds,
                             need, what, hdr_line);
        got += c;
    }
    return EMA_OK;
}

/* Integers of one header line: fixed columns of width w, else tokens.
 * Blank fields read 0; n fields are wanted, fewer on the line read 0. */
ema_status uffr_header_ints(reader *r, int ds, const line_t *ln, int w, long *out, int n,
                            const char *what)
{
    int ok = 1;
    for (int k = 0; k < n; k++) {
        span f = uffr_columns(ln, (size_t)(k * w), (size_t)((k + 1) * w));
        if (uffr_parse_int(f, &out[k]) < 0)
            ok = 0;
    }
    span rest = uffr_columns(ln, (size_t)(n * w), SIZE_MAX);
    if (ok && uffr_trim(rest).len == 0)
        return EMA_OK;
    span tok[UFFR_HDR_MAX];
    int nt = uffr_tokens(uffr_whole(ln), tok, UFFR_HDR_MAX);
    if (nt <= n) {
        int k = 0;
        for (; k < nt; k++)
            if (uffr_parse_int(tok[k], &out[k]) != 0)
                break;
        if (k == nt) {
            for (; k < n; k++)
                out[k] = 0;
            return EMA_OK;
        }
    }
    char tmp[64];
    return uffr_fail(r, ln->no, "dataset %d: %s: expected %d integers, found '%s'", ds, what, n,
                     uffr_show(uffr_trim(uffr_whole(ln)), tmp, sizeof tmp));
}

/* Next line of a dataset's header, which must exist and not be the -1. */
ema_status uffr_header_line(reader *r, int ds, long start, const char *what, line_t *ln)
{
    if (!uffr_next_line(r, ln))
        return uffr_fail(r, uffr_last_line(r), "dataset %d (line %ld): file ends before %s", ds,
                         start, what);
    if (uffr_is_delim(ln))
        return uffr_fail(r, ln->no, "dataset %d (line %ld): closing -1 before %s", ds, start, what);
    return EMA_OK;
}

/* After a dataset's last record: blank lines, then its closing -1. */
ema_status uffr_expect_end(reader *r, int ds, long start)
{
    line_t ln;
    while (uffr_next_line(r, &ln)) {
        if (uffr_is_delim(&ln))
            return EMA_OK;
        if (uffr_is_blank(&ln))
            continue;
        char tmp[64];
        return uffr_fail(r, ln.no, "dataset %d (line %ld): expected the closing -1, found '%s'", ds,
                         start, uffr_show(uffr_trim(uffr_whole(&ln)), tmp, sizeof tmp));
    }
    return uffr_fail(r, uffr_last_line(r), "dataset %d (line %ld): missing closing -1", ds, start);
}

/* After a binary block ending at offset t: optional white space and a -1
 * line.  Returns the offset after that line, or 0 when absent. */
size_t uffr_trailer(const reader *r, size_t t)
{
    const unsigned char *b = r->buf;
    while (t < r->size && (uffr_is_space(b[t]) || b[t] == '\n'))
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
size_t uffr_find_block(const reader *r, size_t e, size_t len, size_t *after)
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
        size_t t = uffr_trailer(r, s + len);
        if (t) {
            *after = t;
            return s;
        }
    }
    return 0;
}

/* Move the reader to offset `to`, counting the lines passed. */
void uffr_skip_to(reader *r, size_t to)
{
    for (size_t q = r->pos; q < to; q++)
        r->line += r->buf[q] == '\n';
    r->pos = to;
}

/* The raw end (first CR or LF) of the line starting at the reader's position. */
size_t uffr_raw_line_end(const reader *r)
{
    size_t e = r->pos;
    while (e < r->size && r->buf[e] != '\r' && r->buf[e] != '\n')
        e++;
    return e;
}

/* The 58b fields after "58b": byte order, float format, ASCII lines, bytes. */
int uffr_parse_bin_header(span rest, bin_header *h)
{
    span tok[11];
    int nt = uffr_tokens(rest, tok, 10);
    if (nt < 4 || nt > 10)
        return -1;
    long v[4];
    for (int k = 0; k < 4; k++)
        if (uffr_parse_int(tok[k], &v[k]) != 0)
            return -1;
    h->byte_order = v[0];
    h->fp_format = v[1];
    h->nlines = v[2];
    h->nbytes = v[3];
    return 0;
}

/* One record of integers ('i') and reals ('r'): the fixed columns of the
 * given widths, or failing that exactly as many blank-separated fields.
 * Returns 0, or -1 when neither reading works. */
int uffr_parse_record(const line_t *ln, const char *kinds, const int *w, long *iv, double *dv)
{
    int n = (int)strlen(kinds), ni = 0, nr = 0, ok = 1;
    size_t col = 0;
    for (int k = 0; k < n; k++) {
        span f = uffr_columns(ln, col, col + (size_t)w[k]);
        col += (size_t)w[k];
        if (kinds[k] == 'i')
            ok &= uffr_parse_int(f, &iv[ni++]) >= 0;
        else
            ok &= uffr_parse_real(f, &dv[nr++]) >= 0;
    }
    if (ok && uffr_trim(uffr_columns(ln, col, SIZE_MAX)).len == 0)
        return 0;
    span tok[17];
    if (uffr_tokens(uffr_whole(ln), tok, 16) != n)
        return -1;
    ni = nr = 0;
    for (int k = 0; k < n; k++) {
        if (kinds[k] == 'i' ? uffr_parse_int(tok[k], &iv[ni++]) != 0
                            : uffr_parse_real(tok[k], &dv[nr++]) != 0)
            return -1;
    }
    return 0;
}

ema_status uffr_bad_record(reader *r, int ds, const line_t *ln, const char *what)
{
    char tmp[64];
    return uffr_fail(r, ln->no, "dataset %d: cannot read %s from '%s'", ds, what,
                     uffr_show(uffr_trim(uffr_whole(ln)), tmp, sizeof tmp));
}

/* Grow an array of n elements of `size` bytes to hold one more. */
int uffr_grow(void **p, size_t *cap, size_t n, size_t size)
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

/* Skip to the closing -1 of a dataset this reader does not keep. */
ema_status uffr_skip_text(reader *r, int ds, long start)
{
    line_t ln;
    while (uffr_next_line(r, &ln))
        if (uffr_is_delim(&ln))
            return EMA_OK;
    return uffr_fail(r, uffr_last_line(r), "dataset %d (line %ld): missing closing -1", ds, start);
}
