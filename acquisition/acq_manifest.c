/* acq_manifest.c - session.ini through libinih.
 *
 * Debian's inih calls the handler without a line number, so the manifest is
 * fed through ini_parse_stream with a reader that counts the lines it hands
 * out: when the handler runs, the counter is the line of the key.
 */
#include "acq_session_impl.h"
#include "ema_input.h"

#include <assert.h>
#include <ctype.h>
#include <errno.h>
#include <ini.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- manifest ---------------------------------------------------------- */

/* Which keys the reader knows; "have" marks the ones seen. */
typedef enum { K_TEXT, K_REAL, K_INT, K_QUANTITY } key_kind;

typedef struct {
    const char *section, *key;
    key_kind kind;
    int required;
    double lo, hi;       /* allowed range for K_REAL / K_INT */
} key_spec;

static const key_spec keys[] = {
    {"session", "specimen", K_TEXT, 1, 0, 0},
    {"session", "species", K_TEXT, 0, 0, 0},
    {"session", "date", K_TEXT, 0, 0, 0},
    /* an arthropod on a plate: 1 mg to 1 kg (the heaviest spiders weigh
       about 200 g); 0 or a tonne is a typo, not a spider */
    {"session", "mass_g", K_REAL, 0, 1.0e-3, 1.0e3},
    {"session", "sample_rate", K_REAL, 1, 1.0, ACQ_MAX_SAMPLE_RATE_HZ},
    {"session", "repeats", K_INT, 1, 1, ACQ_MAX_REPEATS},
    {"session", "records", K_TEXT, 1, 0, 0},
    {"session", "points", K_TEXT, 1, 0, 0},
    {"reference", "channel", K_INT, 1, 1, ACQ_MAX_CHANNEL},
    {"reference", "quantity", K_QUANTITY, 1, 0, 0},
    {"reference", "unit", K_TEXT, 0, 0, 0},
    {"reference", "sensitivity", K_REAL, 1, 1e-12, 1e12},
    {"reference", "full_scale", K_REAL, 1, 1e-12, 1e12},
    {"response", "channel", K_INT, 1, 1, ACQ_MAX_CHANNEL},
    {"response", "quantity", K_QUANTITY, 1, 0, 0},
    {"response", "unit", K_TEXT, 0, 0, 0},
    {"response", "sensitivity", K_REAL, 1, 1e-12, 1e12},
    {"response", "full_scale", K_REAL, 1, 1e-12, 1e12},
    {"response", "delay_us", K_REAL, 0, -ACQ_MAX_DELAY_US, ACQ_MAX_DELAY_US},
};
enum { NKEYS = sizeof keys / sizeof keys[0] };

typedef struct {
    FILE *fp;
    long line;         /* line of the text most recently handed to inih */
    int at_line_start;
    long section_line[3];  /* line of [session], [reference], [response]; 0 when absent */
    acq_session *s;
    long key_line[NKEYS];
    ema_status st;     /* first error met in the handler */
    ema_error *err;
    int extra_cap;
} ini_ctx;

/* fgets that counts lines, for ini_parse_stream. */
static char *counting_reader(char *str, int num, void *stream)
{
    ini_ctx *c = stream;
    char *r = fgets(str, num, c->fp);
    if (!r)
        return NULL;
    if (c->at_line_start) {
        c->line++;
        /* inih reports no section headers, so note the known ones here */
        static const char *const hdr[3] = {"[session]", "[reference]", "[response]"};
        const char *p = r;
        while (*p == ' ' || *p == '\t')
            p++;
        for (int k = 0; k < 3; k++)
            if (!strncmp(p, hdr[k], strlen(hdr[k])) && !c->section_line[k])
                c->section_line[k] = c->line;
    }
    size_t len = strlen(r);
    c->at_line_start = len > 0 && r[len - 1] == '\n';
    return r;
}

/* Parse a whole number or real; trailing blanks allowed, nothing else. */
int acq_parse_real(const char *v, double *out)
{
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    if (end == v || errno == ERANGE || !isfinite(x))
        return 0;
    while (isspace((unsigned char)*end))
        end++;
    if (*end)
        return 0;
    *out = x;
    return 1;
}

static int parse_quantity(const char *v, acq_quantity *q)
{
    if (!strcmp(v, "displacement"))
        *q = ACQ_DISPLACEMENT;
    else if (!strcmp(v, "velocity"))
        *q = ACQ_VELOCITY;
    else if (!strcmp(v, "acceleration"))
        *q = ACQ_ACCELERATION;
    else
        return 0;
    return 1;
}

static acq_channel *channel_of(acq_manifest *m, const char *section)
{
    return !strcmp(section, "reference") ? &m->reference : &m->response;
}

static int copy_text(char *dst, size_t n, const char *src)
{
    return snprintf(dst, n, "%s", src) < (int)n;
}

static ema_status store_value(ini_ctx *c, int k, const char *value)
{
    acq_manifest *m = &c->s->m;
    const key_spec *ks = &keys[k];
    const char *file = c->s->ini_path;
    double x = 0;
    acq_quantity q = ACQ_VELOCITY;
    switch (ks->kind) {
    case K_TEXT:
        break;
    case K_REAL:
    case K_INT:
        if (!acq_parse_real(value, &x))
            return ema_error_set(c->err, EMA_EFORMAT, file, c->line,
                                 "[%s] %s = '%s' is not a number", ks->section, ks->key, value);
        if (ks->kind == K_INT && x != floor(x))
            return ema_error_set(c->err, EMA_EFORMAT, file, c->line,
                                 "[%s] %s = '%s' is not a whole number", ks->section, ks->key,
                                 value);
        if (x < ks->lo || x > ks->hi)
            return ema_error_set(c->err, EMA_ERANGE, file, c->line,
                                 "[%s] %s = %g is outside [%g, %g]", ks->section, ks->key, x,
                                 ks->lo, ks->hi);
        break;
    case K_QUANTITY:
        if (!parse_quantity(value, &q))
            return ema_error_set(c->err, EMA_EFORMAT, file, c->line,
                                 "[%s] quantity = '%s': expected displacement, velocity or "
                                 "acceleration",
                                 ks->section, value);
        break;
    }
    int ok = 1;
    const char *sec = ks->section, *key = ks->key;
    if (!strcmp(sec, "session")) {
        if (!strcmp(key, "specimen"))
            ok = copy_text(m->specimen, sizeof m->specimen, value);
        else if (!strcmp(key, "species"))
            ok = copy_text(m->species, sizeof m->species, value);
        else if (!strcmp(key, "date"))
            ok = copy_text(m->date, sizeof m->date, value);
        else if (!strcmp(key, "mass_g"))
            m->mass_kg = x * 1e-3;
        else if (!strcmp(key, "sample_rate"))
            m->sample_rate_hz = x;
        else if (!strcmp(key, "repeats"))
            m->repeats = (int)x;
        else if (!strcmp(key, "records"))
            ok = copy_text(m->records, sizeof m->records, value);
        else if (!strcmp(key, "points"))
            ok = copy_text(m->points, sizeof m->points, value);
    } else {
        acq_channel *ch = channel_of(m, sec);
        if (!strcmp(key, "channel"))
            ch->channel = (int)x;
        else if (!strcmp(key, "quantity"))
            ch->quantity = q;
        else if (!strcmp(key, "unit"))
            ok = copy_text(ch->unit, sizeof ch->unit, value);
        else if (!strcmp(key, "sensitivity"))
            ch->sensitivity = x;
        else if (!strcmp(key, "full_scale"))
            ch->full_scale = x;
        else if (!strcmp(key, "delay_us"))
            ch->delay_s = x * 1e-6;
    }
    if (!ok)
        return ema_error_set(c->err, EMA_ERANGE, file, c->line, "[%s] %s: value too long", sec,
                             key);
    return EMA_OK;
}

static int key_index(const char *section, const char *key)
{
    for (int k = 0; k < NKEYS; k++)
        if (!strcmp(keys[k].section, section) && !strcmp(keys[k].key, key))
            return k;
    assert(0 && "unknown key_spec");
    return 0;
}

static int manifest_handler(void *user, const char *section, const char *name, const char *value)
{
    ini_ctx *c = user;
    if (c->st)
        return 0;
    for (int k = 0; k < NKEYS; k++) {
        if (strcmp(keys[k].section, section) || strcmp(keys[k].key, name))
            continue;
        if (c->key_line[k]) {
            c->st = ema_error_set(c->err, EMA_EFORMAT, c->s->ini_path, c->line,
                                  "[%s] %s given twice (first on line %ld)", section, name,
                                  c->key_line[k]);
            return 0;
        }
        c->key_line[k] = c->line;
        c->st = store_value(c, k, value);
        return c->st == EMA_OK;
    }
    acq_session *s = c->s;
    if (s->nextra == ACQ_MAX_EXTRA) {
        c->st = ema_error_set(c->err, EMA_ERANGE, s->ini_path, c->line,
                              "more than %d keys the reader does not know", ACQ_MAX_EXTRA);
        return 0;
    }
    if (s->nextra == c->extra_cap) {
        int cap = c->extra_cap ? 2 * c->extra_cap : 8;
        acq_extra *e = realloc(s->extra, (size_t)cap * sizeof *e);
        if (!e) {
            c->st = ema_error_set(c->err, EMA_ENOMEM, s->ini_path, c->line, "out of memory");
            return 0;
        }
        s->extra = e;
        c->extra_cap = cap;
    }
    acq_extra *e = &s->extra[s->nextra++];
    snprintf(e->section, sizeof e->section, "%s", section);
    snprintf(e->key, sizeof e->key, "%s", name);
    snprintf(e->value, sizeof e->value, "%s", value);
    e->line = c->line;
    return 1;
}

ema_status acq_read_manifest(acq_session *s, ema_error *err)
{
    ini_ctx c;
    memset(&c, 0, sizeof c);
    c.s = s;
    c.err = err;
    c.at_line_start = 1;
    s->m.mass_kg = -1;
    ema_status st = ema_fopen_regular(s->ini_path, &c.fp, err);
    if (st)
        return st;
    int r = ini_parse_stream(counting_reader, &c, manifest_handler, &c);
    fclose(c.fp);
    if (c.st)
        return c.st;
    if (r != 0)
        return ema_error_set(err, EMA_EFORMAT, s->ini_path, r > 0 ? r : 0,
                             r > 0 ? "not a 'key = value' line or [section]" : "cannot read");
    for (int k = 0; k < NKEYS; k++) {
        if (!keys[k].required || c.key_line[k])
            continue;
        int sec = !strcmp(keys[k].section, "session") ? 0
                  : !strcmp(keys[k].section, "reference") ? 1 : 2;
        if (!c.section_line[sec]) {
            /* a section the reader does not know, holding the keys, is most
               likely the missing one misspelt: point at it */
            for (int e = 0; e < s->nextra; e++)
                if (strcmp(s->extra[e].section, "session") && strcmp(s->extra[e].section, "reference") &&
                    strcmp(s->extra[e].section, "response"))
                    return ema_error_set(err, EMA_EMISSING, s->ini_path, s->extra[e].line,
                                         "missing section [%s] (key '%s'); is [%s] a typo?",
                                         keys[k].section, keys[k].key, s->extra[e].section);
            return ema_error_set(err, EMA_EMISSING, s->ini_path, 0,
                                 "missing section [%s] (key '%s')", keys[k].section, keys[k].key);
        }
        /* the line of the section that lacks the key */
        return ema_error_set(err, EMA_EMISSING, s->ini_path, c.section_line[sec],
                             "missing key '%s' in section [%s]", keys[k].key, keys[k].section);
    }
    if (s->m.reference.quantity != ACQ_ACCELERATION)
        return ema_error_set(err, EMA_EFORMAT, s->ini_path, c.key_line[key_index("reference", "quantity")],
                             "[reference] quantity must be acceleration (plate accelerometer)");
    if (s->m.reference.channel == s->m.response.channel)
        return ema_error_set(err, EMA_EFORMAT, s->ini_path, c.key_line[key_index("response", "channel")],
                             "[response] channel is the reference channel");
    const char *pat = s->m.records;
    const char *slash = strrchr(pat, '/');
    const char *pp = strstr(pat, "{point}"), *rp = strstr(pat, "{repeat}");
    if (!pp || !rp || strstr(pp + 1, "{point}") || strstr(rp + 1, "{repeat}") ||
        (slash && (pp < slash || rp < slash)) || pat[0] == '/')
        return ema_error_set(err, EMA_EFORMAT, s->ini_path, c.key_line[key_index("session", "records")],
                             "[session] records = '%s': need one {point} and one {repeat} in "
                             "the file name, relative to the session folder",
                             pat);
    st = ema_path_relative_inside(pat, "[session] records", s->ini_path,
                                  c.key_line[key_index("session", "records")], err);
    if (!st)
        st = ema_path_relative_inside(s->m.points, "[session] points", s->ini_path,
                                      c.key_line[key_index("session", "points")], err);
    return st;
}

