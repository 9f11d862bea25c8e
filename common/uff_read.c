/* uff_read.c - a tolerant, bounded reader for UFF files.
 *
 * Design.  The whole file is held in memory and walked line by line
 * (LF or CR LF; a stray CR at a line's end is dropped).  A dataset is
 * framed by a line holding only -1 (columns 1-6) and its number on the
 * next line; known datasets are parsed record by record, unknown ones are
 * skipped to their closing -1 (binary ones, "NNNNb", by their byte count).
 *
 * Fields, lines and number streams are read by uff_lex.c; datasets 58
 * and 58b by uff_read_58.c; the other datasets here.  What other tools
 * write that the standard does not say (docs/uff-vendors.md) is accepted
 * where the reading stays unambiguous, and nothing else.
 *
 * Bounds.  No read goes past the buffer: every field is clipped to its
 * line.  No allocation follows a count from the file unchecked: a point
 * count is capped by what the remaining bytes could hold (2 bytes per
 * ASCII value, the exact width for binary), and open-ended lists (nodes)
 * grow with what is actually read.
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
#include "uff_lex.h"
#include "uff_read_58.h"
#include "ema_input.h"

static ema_status read_nodes(reader *r, int ds, long start, uff_file *f)
{
    uff_nodes *ns = calloc(1, sizeof *ns);
    if (!ns)
        return uffr_oom(r);
    ns->dataset = ds;
    size_t cap = 0;
    ema_status st = EMA_OK;
    line_t ln;
    for (;;) {
        if (!uffr_next_line(r, &ln)) {
            st = uffr_fail(r, uffr_last_line(r), "dataset %d (line %ld): missing closing -1", ds,
                           start);
            break;
        }
        if (uffr_is_delim(&ln))
            break;
        if (uffr_is_blank(&ln))
            continue;
        long iv[4];
        double dv[3];
        if (ds == 15) {
            static const int w15[7] = {10, 10, 10, 10, 13, 13, 13};
            if (uffr_parse_record(&ln, "iiiirrr", w15, iv, dv)) {
                st = uffr_bad_record(r, ds, &ln, "a node (4I10,3E13.5)");
                break;
            }
        } else {
            static const int w1[4] = {10, 10, 10, 10}, w2[3] = {25, 25, 25};
            if (uffr_parse_record(&ln, "iiii", w1, iv, dv)) {
                st = uffr_bad_record(r, ds, &ln, "record 1 of a node (4I10)");
                break;
            }
            st = uffr_header_line(r, ds, start, "the coordinates of a node", &ln);
            if (st)
                break;
            if (uffr_parse_record(&ln, "rrr", w2, iv, dv)) {
                st = uffr_bad_record(r, ds, &ln, "node coordinates (3D25.16)");
                break;
            }
        }
        if (uffr_grow((void **)&ns->node, &cap, (size_t)ns->nnode, sizeof *ns->node)) {
            st = uffr_oom(r);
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
    return uff_file_append(f, ds, start, ns) ? uffr_oom(r) : EMA_OK;
}

/* Dataset 55 records 9 and 10, node after node to the closing -1: the
 * node label, then its ndv values (re, im pairs when complex), which may
 * spread over several lines. */
static ema_status read_55_nodes(reader *r, long start, uff_55 *m)
{
    ema_status st = EMA_OK;
    line_t ln;
    double dv[1];
    int wide = m->data_type == 4 || m->data_type == 6;
    const int w13[1] = {13}, w20[1] = {20};
    int cplx = m->data_type == 5 || m->data_type == 6;
    long nval = m->ndv * (cplx ? 2 : 1);
    size_t cap = 0;
    while (!st) {
        if (!uffr_next_line(r, &ln)) {
            st =
                uffr_fail(r, uffr_last_line(r), "dataset 55 (line %ld): missing closing -1", start);
            break;
        }
        if (uffr_is_delim(&ln))
            break;
        if (uffr_is_blank(&ln))
            continue;
        static const int w9[1] = {10};
        long node;
        double vals[2 * UFF_55_MAX_NDV];
        if (uffr_parse_record(&ln, "i", w9, &node, dv)) {
            st = uffr_bad_record(r, 55, &ln, "a node number (record 9, I10)");
            break;
        }
        st = uffr_read_numbers(r, 55, "values of a node", ln.no, wide ? w20 : w13, 1,
                               uffr_sink_array, vals, nval);
        if (st)
            break;
        size_t c0 = cap;
        if (uffr_grow((void **)&m->node, &c0, (size_t)m->nnode, sizeof *m->node) ||
            uffr_grow((void **)&m->value, &cap, (size_t)m->nnode,
                      (size_t)m->ndv * sizeof *m->value)) {
            st = uffr_oom(r);
            break;
        }
        m->node[m->nnode] = (int)node;
        for (int k = 0; k < m->ndv; k++)
            m->value[m->nnode * m->ndv + k] = cplx ? vals[2 * k] + I * vals[2 * k + 1] : vals[k];
        m->nnode++;
    }
    return st;
}

static ema_status read_55(reader *r, long start, uff_file *f)
{
    uff_55 *m = calloc(1, sizeof *m);
    if (!m)
        return uffr_oom(r);
    uff_55_init(m);
    ema_status st = EMA_OK;
    line_t ln;
    for (int k = 0; !st && k < 5; k++) {
        char what[32];
        snprintf(what, sizeof what, "ID line %d", k + 1);
        st = uffr_header_line(r, 55, start, what, &ln);
        if (!st)
            uffr_copy_text(uffr_columns(&ln, 0, 80), m->id[k], sizeof m->id[k], 1);
    }
    long iv[8];
    double dv[1];
    if (!st)
        st = uffr_header_line(r, 55, start, "record 6", &ln);
    if (!st) {
        static const int w6[6] = {10, 10, 10, 10, 10, 10};
        if (uffr_parse_record(&ln, "iiiiii", w6, iv, dv))
            st = uffr_bad_record(r, 55, &ln, "record 6 (6I10)");
        else if (iv[4] != 2 && iv[4] != 4 && iv[4] != 5 && iv[4] != 6)
            st = uffr_fail(r, ln.no,
                           "dataset 55: data type %ld is not 2, 4 (real) or 5, 6 (complex)", iv[4]);
        else if (iv[5] < 1 || iv[5] > UFF_55_MAX_NDV)
            st = uffr_fail(r, ln.no, "dataset 55: %ld values per node, expected 1 to %d", iv[5],
                           UFF_55_MAX_NDV);
    }
    if (!st) {
        m->model_type = (int)iv[0];
        m->analysis_type = (int)iv[1];
        m->data_char = (int)iv[2];
        m->spec_data_type = (int)iv[3];
        m->data_type = (int)iv[4];
        m->ndv = (int)iv[5];
        st = uffr_header_line(r, 55, start, "record 7", &ln);
    }
    long rec7 = 0;
    if (!st) {
        rec7 = ln.no;
        st = uffr_header_ints(r, 55, &ln, 10, iv, 8, "record 7");
    }
    if (!st && (iv[1] < 1 || iv[1] > UFFR_HDR_MAX))
        st = uffr_fail(r, ln.no, "dataset 55: %ld real parameters, expected 1 to %d", iv[1],
                       UFFR_HDR_MAX);
    double par[UFFR_HDR_MAX];
    int wide = m->data_type == 4 || m->data_type == 6;
    const int w13[1] = {13}, w20[1] = {20};
    if (!st) {
        m->load_case = (int)iv[2];
        m->mode_number = (int)iv[3];
        st = uffr_read_numbers(r, 55, "real parameters", rec7, wide ? w20 : w13, 1, uffr_sink_array,
                               par, iv[1]);
    }
    if (!st && m->analysis_type == UFF_ANALYSIS_NORMAL_MODE) {
        if (iv[1] < 3)
            st = uffr_fail(r, rec7, "dataset 55: normal mode with %ld real parameters, expected 4",
                           iv[1]);
        else {
            m->frequency_hz = par[0];
            m->modal_mass = par[1];
            m->damping_ratio = par[2];
            m->hysteretic_damping = iv[1] > 3 ? par[3] : 0.0;
        }
    } else if (!st && (m->analysis_type == UFF_ANALYSIS_COMPLEX_MODE || m->analysis_type == 7)) {
        if (iv[1] < 6)
            st = uffr_fail(r, rec7, "dataset 55: complex mode with %ld real parameters, expected 6",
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
        st = uffr_skip_text(r, 55, start);
        if (!st)
            f->skipped++;
        return st;
    }
    if (!st)
        st = read_55_nodes(r, start, m);
    if (st) {
        uff_entry_free(55, m);
        return st;
    }
    return uff_file_append(f, 55, start, m) ? uffr_oom(r) : EMA_OK;
}

/* The integers of one line of a node list: I10 columns when every field
 * reads as an integer, else blank-separated.  Appends to *v (capacity
 * *cap, count *n); 0, -1 for a field that is no integer, -2 out of memory. */
static int line_ints(const line_t *ln, int **v, size_t *cap, long *n, span *bad)
{
    span tok[UFFR_HDR_MAX];
    long tmp[UFFR_HDR_MAX];
    int nt = 0, fixed = 1;
    for (size_t c = 0; fixed && uffr_trim(uffr_columns(ln, c, SIZE_MAX)).len; c += 10) {
        span f = uffr_columns(ln, c, c + 10);
        fixed = nt < UFFR_HDR_MAX && uffr_parse_int(f, &tmp[nt]) == 0;
        tok[nt++] = f;
    }
    if (!fixed) {
        nt = uffr_tokens(uffr_whole(ln), tok, UFFR_HDR_MAX);
        if (nt > UFFR_HDR_MAX) {
            *bad = uffr_trim(uffr_whole(ln));
            return -1;
        }
        for (int k = 0; k < nt; k++)
            if (uffr_parse_int(tok[k], &tmp[k]) != 0) {
                *bad = tok[k];
                return -1;
            }
    }
    for (int k = 0; k < nt; k++) {
        if (uffr_grow((void **)v, cap, (size_t)*n, sizeof **v))
            return -2;
        (*v)[(*n)++] = (int)tmp[k];
    }
    return 0;
}

/* Whether a list of m > n nodes is what a known writer means by n:
 * the list padded with zeros (pen lifts, which draw nothing) to fill its
 * last 8I10 line; a count of the drawn nodes only, leaving the pen lifts
 * out; or, as pyuff writes it, one plus the number of times the node
 * changes along the list.  Sets *keep to the nodes to keep. */
static int count_explained(const int *v, long m, long n, long *keep)
{
    long tail = n;
    while (tail < m && v[tail] == 0)
        tail++;
    if (tail == m) {
        *keep = n;
        return 1;
    }
    long drawn = 0, changes = 1;
    for (long k = 0; k < m; k++) {
        drawn += v[k] != 0;
        changes += k > 0 && v[k] != v[k - 1];
    }
    *keep = m;
    return drawn == n || changes == n;
}

/* Record 1 (3I10: trace, node count, colour), record 2 (ID), record 3
 * (8I10 nodes, as many lines as they need).  The list is read to the
 * closing -1, then checked against the count (count_explained()). */
static ema_status read_82(reader *r, long start, uff_file *f)
{
    uff_82 *t = calloc(1, sizeof *t);
    if (!t)
        return uffr_oom(r);
    line_t ln;
    long iv[3];
    double dv[1];
    static const int w1[3] = {10, 10, 10};
    ema_status st = uffr_header_line(r, 82, start, "record 1", &ln);
    long rec1 = st ? 0 : ln.no;
    if (!st && uffr_parse_record(&ln, "iii", w1, iv, dv))
        st = uffr_bad_record(r, 82, &ln, "record 1 (3I10)");
    if (!st && iv[1] < 0)
        st = uffr_fail(r, ln.no, "dataset 82: negative node count %ld", iv[1]);
    if (!st && (size_t)iv[1] > (r->size - r->pos) / 2)
        st = uffr_fail(r, ln.no, "dataset 82: %ld nodes cannot fit in the rest of the file", iv[1]);
    if (!st) {
        t->trace = (int)iv[0];
        t->color = (int)iv[2];
        st = uffr_header_line(r, 82, start, "the ID line", &ln);
    }
    if (!st)
        uffr_copy_text(uffr_columns(&ln, 0, 80), t->id, sizeof t->id, 1);
    long n = st ? 0 : iv[1], m = 0, over_line = 0;
    size_t cap = 0;
    while (!st) {
        if (!uffr_next_line(r, &ln)) {
            st = uffr_fail(r, uffr_last_line(r),
                           "dataset 82: file ends after %ld of the %ld nodes announced at line "
                           "%ld, without the closing -1",
                           m, n, rec1);
            break;
        }
        if (uffr_is_delim(&ln))
            break;
        span bad;
        int rc = line_ints(&ln, &t->node, &cap, &m, &bad);
        if (rc == -2) {
            st = uffr_oom(r);
        } else if (rc < 0) {
            char tmp[64];
            st = uffr_fail(r, ln.no, "dataset 82: node '%s' of the trace line is not an integer",
                           uffr_show(bad, tmp, sizeof tmp));
        }
        if (!over_line && m > n)
            over_line = ln.no;
    }
    long keep = m;
    if (!st && m < n)
        st = uffr_fail(r, ln.no,
                       "dataset 82: closing -1 after %ld of the %ld nodes announced at line %ld "
                       "(a truncated trace line)",
                       m, n, rec1);
    if (!st && m > n && !count_explained(t->node, m, n, &keep))
        st = uffr_fail(r, over_line,
                       "dataset 82: %ld nodes listed, more than the %ld announced at line %ld", m,
                       n, rec1);
    if (st) {
        uff_entry_free(82, t);
        return st;
    }
    t->nnode = keep;
    return uff_file_append(f, 82, start, t) ? uffr_oom(r) : EMA_OK;
}

static ema_status read_151(reader *r, long start, uff_file *f)
{
    uff_151 *h = calloc(1, sizeof *h);
    if (!h)
        return uffr_oom(r);
    char *field[7] = {h->model_name, h->description, h->db_program, h->db_created,
                      h->db_saved,   h->program,     h->written};
    for (int k = 0; k < 7; k++)
        strcpy(field[k], "NONE");
    line_t ln;
    int k = 0;
    for (;;) {
        if (!uffr_next_line(r, &ln)) {
            uff_entry_free(151, h);
            return uffr_fail(r, uffr_last_line(r), "dataset 151 (line %ld): missing closing -1",
                             start);
        }
        if (uffr_is_delim(&ln))
            break;
        if (k < 7)
            uffr_copy_text(uffr_columns(&ln, 0, 80), field[k], UFF_ID_MAX, 1);
        k++; /* later I-DEAS versions add records; they are not kept */
    }
    return uff_file_append(f, 151, start, h) ? uffr_oom(r) : EMA_OK;
}

static ema_status read_164(reader *r, long start, uff_file *f)
{
    uff_164 *u = calloc(1, sizeof *u);
    if (!u)
        return uffr_oom(r);
    line_t ln;
    long iv[2];
    double dv[3];
    static const int w2[3] = {25, 25, 25}, w3[1] = {25};
    ema_status st = uffr_header_line(r, 164, start, "record 1", &ln);
    if (!st) {
        span desc = uffr_columns(&ln, 10, 30);
        int ok = uffr_parse_int(uffr_columns(&ln, 0, 10), &iv[0]) >= 0 &&
                 uffr_parse_int(uffr_columns(&ln, 30, 40), &iv[1]) >= 0 &&
                 uffr_trim(uffr_columns(&ln, 40, SIZE_MAX)).len == 0;
        if (!ok) {
            /* code, description words, temperature mode */
            span tok[17];
            int nt = uffr_tokens(uffr_whole(&ln), tok, 16);
            ok = nt >= 2 && nt <= 16 && uffr_parse_int(tok[0], &iv[0]) == 0 &&
                 uffr_parse_int(tok[nt - 1], &iv[1]) == 0;
            if (ok) {
                desc.s = tok[0].s + tok[0].len;
                desc.len = (size_t)(tok[nt - 1].s - desc.s);
            }
        }
        if (!ok)
            st = uffr_bad_record(r, 164, &ln, "record 1 (I10,20A1,I10)");
        else {
            u->code = (int)iv[0];
            u->temp_mode = (int)iv[1];
            uffr_copy_text(uffr_trim(desc), u->description, sizeof u->description, 1);
        }
    }
    if (!st)
        st = uffr_header_line(r, 164, start, "record 2", &ln);
    if (!st && uffr_parse_record(&ln, "rrr", w2, iv, dv))
        st = uffr_bad_record(r, 164, &ln, "the unit factors (3D25.17)");
    if (!st) {
        u->length = dv[0];
        u->force = dv[1];
        u->temperature = dv[2];
        st = uffr_header_line(r, 164, start, "record 3", &ln);
    }
    if (!st && uffr_parse_record(&ln, "r", w3, iv, dv))
        st = uffr_bad_record(r, 164, &ln, "the temperature offset (D25.17)");
    if (!st) {
        u->temperature_offset = dv[0];
        st = uffr_expect_end(r, 164, start);
    }
    if (st) {
        uff_entry_free(164, u);
        return st;
    }
    return uff_file_append(f, 164, start, u) ? uffr_oom(r) : EMA_OK;
}

/* An unknown "NNNNb" dataset: skip its ASCII lines and its block by the
 * byte count; when the header does not parse, scan for the -1. */
static ema_status skip_binary(reader *r, int ds, long start, const line_t *num, span rest)
{
    bin_header h;
    if (uffr_parse_bin_header(rest, &h) == 0 && h.nlines >= 0 && h.nbytes >= 0) {
        size_t keep_pos = r->pos;
        long keep_line = r->line;
        size_t last = (size_t)(num->s - r->buf);
        line_t ln;
        long k = 0;
        for (; k < h.nlines; k++) {
            last = r->pos;
            if (!uffr_next_line(r, &ln) || uffr_is_delim(&ln))
                break;
        }
        if (k == h.nlines) {
            r->pos = last;
            size_t e = uffr_raw_line_end(r), after;
            r->pos = keep_pos;
            r->line = keep_line;
            if (e < r->size && uffr_find_block(r, e, (size_t)h.nbytes, &after)) {
                uffr_skip_to(r, after);
                return EMA_OK;
            }
        }
        r->pos = keep_pos;
        r->line = keep_line;
    }
    return uffr_skip_text(r, ds, start);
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
    while (!st && uffr_next_line(&r, &ln)) {
        if (uffr_is_blank(&ln))
            continue;
        if (!uffr_is_delim(&ln)) {
            st = uffr_fail(&r, ln.no, "expected the -1 that opens a dataset, found '%s'",
                           uffr_show(uffr_trim(uffr_whole(&ln)), tmp, sizeof tmp));
            break;
        }
        long start = ln.no;
        if (!uffr_next_line(&r, &num)) {
            st = uffr_fail(&r, uffr_last_line(&r), "file ends after the -1 at line %ld", start);
            break;
        }
        span t = uffr_trim(uffr_whole(&num));
        size_t i = 0;
        long ds = 0;
        while (i < t.len && i < 7 && t.s[i] >= '0' && t.s[i] <= '9')
            ds = ds * 10 + (t.s[i++] - '0');
        span rest = {t.s + i, t.len - i};
        int bin = rest.len && (rest.s[0] == 'b' || rest.s[0] == 'B');
        if (i == 0 || i == 7 || (rest.len && !bin && !uffr_is_space(rest.s[0]))) {
            st = uffr_fail(&r, num.no, "'%s' is not a dataset number",
                           uffr_show(t, tmp, sizeof tmp));
            break;
        }
        switch (bin && ds != 58 ? -1 : ds) {
        case 58:
            st = uffr_read_58(&r, start, &num, rest, f);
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
                st = uffr_skip_text(&r, (int)ds, start);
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
    FILE *fp;
    ema_status st0 = ema_fopen_regular(path, &fp, err);
    if (st0)
        return st0;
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
