/* uff.c - the UFF file container: datasets in file order, typed access,
 * defaults for new records, and the UTF-8 helpers both directions use. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "uff_impl.h"

int uff_file_append(uff_file *f, int type, long line, void *data)
{
    if (f->count == f->cap) {
        size_t cap = f->cap ? 2 * f->cap : 16;
        uff_entry *e = realloc(f->entry, cap * sizeof *e);
        if (!e) {
            uff_entry_free(type, data);
            return -1;
        }
        f->entry = e;
        f->cap = cap;
    }
    f->entry[f->count].type = type;
    f->entry[f->count].line = line;
    f->entry[f->count].data = data;
    f->count++;
    return 0;
}

void uff_entry_free(int type, void *data)
{
    if (!data)
        return;
    switch (type) {
    case 58: {
        uff_58 *r = data;
        free(r->x);
        free(r->y);
        break;
    }
    case 15:
    case 2411:
        free(((uff_nodes *)data)->node);
        break;
    case 55: {
        uff_55 *m = data;
        free(m->node);
        free(m->value);
        break;
    }
    case 82:
        free(((uff_82 *)data)->node);
        break;
    default:
        break;
    }
    free(data);
}

void uff_file_free(uff_file *f)
{
    if (!f)
        return;
    for (size_t i = 0; i < f->count; i++)
        uff_entry_free(f->entry[i].type, f->entry[i].data);
    free(f->entry);
    free(f);
}

size_t uff_count(const uff_file *f)
{
    return f ? f->count : 0;
}

int uff_type(const uff_file *f, size_t i)
{
    return f && i < f->count ? f->entry[i].type : 0;
}

long uff_line(const uff_file *f, size_t i)
{
    return f && i < f->count ? f->entry[i].line : 0;
}

long uff_next(const uff_file *f, int type, long after)
{
    if (!f)
        return -1;
    for (size_t i = after < 0 ? 0 : (size_t)after + 1; i < f->count; i++)
        if (f->entry[i].type == type)
            return (long)i;
    return -1;
}

size_t uff_count_type(const uff_file *f, int type)
{
    size_t n = 0;
    for (size_t i = 0; f && i < f->count; i++)
        n += f->entry[i].type == type;
    return n;
}

size_t uff_skipped(const uff_file *f)
{
    return f ? f->skipped : 0;
}

/* The payload of entry i when its dataset number is one of a, b. */
static const void *get(const uff_file *f, size_t i, int a, int b)
{
    if (!f || i >= f->count || (f->entry[i].type != a && f->entry[i].type != b))
        return NULL;
    return f->entry[i].data;
}

const uff_58 *uff_get_58(const uff_file *f, size_t i)
{
    return get(f, i, 58, 58);
}

const uff_nodes *uff_get_nodes(const uff_file *f, size_t i)
{
    return get(f, i, 15, 2411);
}

const uff_55 *uff_get_55(const uff_file *f, size_t i)
{
    return get(f, i, 55, 55);
}

const uff_82 *uff_get_82(const uff_file *f, size_t i)
{
    return get(f, i, 82, 82);
}

const uff_151 *uff_get_151(const uff_file *f, size_t i)
{
    return get(f, i, 151, 151);
}

const uff_164 *uff_get_164(const uff_file *f, size_t i)
{
    return get(f, i, 164, 164);
}

static void default_axis(uff_axis *a, int data_type, const char *label, const char *unit)
{
    a->data_type = data_type;
    a->length_exp = a->force_exp = a->temp_exp = 0;
    strcpy(a->label, label);
    strcpy(a->unit, unit);
}

void uff_58_init(uff_58 *r)
{
    memset(r, 0, sizeof *r);
    for (int k = 0; k < 5; k++)
        strcpy(r->id[k], "NONE");
    r->func_type = UFF_FUNC_TRANSMISSIBILITY;
    strcpy(r->rsp_entity, "NONE");
    strcpy(r->ref_entity, "NONE");
    r->ord_data_type = UFF_COMPLEX_DOUBLE;
    r->is_complex = 1;
    r->even = 1;
    default_axis(&r->abscissa, UFF_DATA_FREQUENCY, "Frequency", "Hz");
    default_axis(&r->numerator, UFF_DATA_UNKNOWN, "NONE", "NONE");
    default_axis(&r->denominator, UFF_DATA_UNKNOWN, "NONE", "NONE");
    default_axis(&r->zaxis, UFF_DATA_UNKNOWN, "NONE", "NONE");
    r->byte_order = UFF_LITTLE_ENDIAN;
    r->float_format = 2;
}

void uff_55_init(uff_55 *m)
{
    memset(m, 0, sizeof *m);
    for (int k = 0; k < 5; k++)
        strcpy(m->id[k], "NONE");
    m->model_type = 1;
    m->analysis_type = UFF_ANALYSIS_COMPLEX_MODE;
    m->data_char = 2;
    m->spec_data_type = UFF_DATA_DISPLACEMENT;
    m->data_type = 5;
    m->ndv = 3;
    m->load_case = 1;
    m->mode_number = 1;
}

void uff_55_set_pole(uff_55 *m, double frequency_hz, double damping_ratio)
{
    double w = 2.0 * M_PI * frequency_hz;
    double z = damping_ratio;
    /* Above critical damping the pole pair is real; keep the same modulus
     * convention (|lambda| = w) so the conversion stays invertible. */
    double wd = z < 1.0 ? w * sqrt(1.0 - z * z) : 0.0;
    m->eigenvalue = -z * w + I * wd;
    m->frequency_hz = frequency_hz;
    m->damping_ratio = damping_ratio;
}

size_t uff_utf8_seq(const unsigned char *s, size_t n)
{
    if (n == 0)
        return 0;
    unsigned c = s[0];
    size_t len;
    unsigned min;
    if (c < 0x80)
        return 1;
    if (c >= 0xC2 && c <= 0xDF) {
        len = 2;
        min = 0x80;
    } else if (c >= 0xE0 && c <= 0xEF) {
        len = 3;
        min = 0x800;
    } else if (c >= 0xF0 && c <= 0xF4) {
        len = 4;
        min = 0x10000;
    } else {
        return 0;
    }
    if (n < len)
        return 0;
    unsigned cp = c & (0x3F >> (len - 1));
    for (size_t k = 1; k < len; k++) {
        if ((s[k] & 0xC0) != 0x80)
            return 0;
        cp = (cp << 6) | (s[k] & 0x3F);
    }
    /* Overlong forms, surrogates and code points past U+10FFFF are not UTF-8. */
    if (cp < min || (cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF)
        return 0;
    return len;
}

size_t uff_utf8_chars(const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t n = strlen(s), i = 0, chars = 0;
    while (i < n) {
        size_t len = uff_utf8_seq(p + i, n - i);
        i += len ? len : 1;
        chars++;
    }
    return chars;
}
