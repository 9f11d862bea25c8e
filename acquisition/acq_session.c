/* acq_session.c - a session folder: points.csv through a small
 * line-counting CSV reader, records through libsndfile; session.ini is read
 * in acq_manifest.c.
 */
#include "acq_session.h"

#include <assert.h>
#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <sndfile.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "atomic_file.h"
#include "ema_input.h"

#include "acq_session_impl.h"


static const char *const reason_names[ACQ_NREASONS] = {
    "ok",      "missing", "unreadable", "wrong-rate", "too-few-channels", "short",
    "long",    "nan",     "inf",        "clipped",    "dropout",          "moved",
    "no-pulse", "flat",
};

const char *acq_reason_name(acq_reason r)
{
    return (r >= 0 && r < ACQ_NREASONS) ? reason_names[r] : "unknown";
}

/* ---- points.csv -------------------------------------------------------- */

/* Split a CSV line in place: fields separated by commas, blanks trimmed,
 * optional double quotes removed.  Returns the field count (at most max). */
static int split_csv(char *line, char **field, int max)
{
    int n = 0;
    char *p = line;
    for (;;) {
        while (*p == ' ' || *p == '\t')
            p++;
        char *start = p, *end;
        if (*p == '"') {
            start = ++p;
            while (*p && *p != '"')
                p++;
            end = p;
            if (*p == '"')
                p++;
            while (*p && *p != ',')
                p++;
        } else {
            while (*p && *p != ',')
                p++;
            end = p;
            while (end > start && (end[-1] == ' ' || end[-1] == '\t'))
                end--;
        }
        char sep = *p;
        *end = '\0';
        if (n < max)
            field[n] = start;
        n++;
        if (sep != ',')
            break;
        p++;
    }
    return n;
}

enum { CSV_MAX_FIELDS = 64 };

static ema_status read_points(acq_session *s, ema_error *err)
{
    const char *path = s->csv_path;
    FILE *fp;
    ema_status st = ema_fopen_regular(path, &fp, err);
    if (st)
        return st;
    char line[ACQ_LINE_MAX];
    char *field[CSV_MAX_FIELDS];
    int col[5] = {-1, -1, -1, -1, -1}; /* point, part, x_mm, y_mm, z_mm */
    static const char *const col_name[5] = {"point", "part", "x_mm", "y_mm", "z_mm"};
    int nheader = 0;
    long lineno = 0;
    int cap = 0;
    while (fgets(line, sizeof line, fp)) {
        lineno++;
        size_t len = strlen(line);
        if (len == sizeof line - 1 && line[len - 1] != '\n') {
            st = ema_error_set(err, EMA_EFORMAT, path, lineno, "line longer than %d bytes",
                               ACQ_LINE_MAX - 2);
            break;
        }
        while (len && (line[len - 1] == '\n' || line[len - 1] == '\r'))
            line[--len] = '\0';
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p || *p == '#')
            continue;
        int n = split_csv(line, field, CSV_MAX_FIELDS);
        if (n > CSV_MAX_FIELDS) {
            st = ema_error_set(err, EMA_EFORMAT, path, lineno, "more than %d columns",
                               CSV_MAX_FIELDS);
            break;
        }
        if (!nheader) {
            nheader = n;
            for (int i = 0; i < n; i++)
                for (int c = 0; c < 5; c++)
                    if (!strcmp(field[i], col_name[c]))
                        col[c] = i;
            for (int c = 0; c < 5 && !st; c++)
                if (col[c] < 0)
                    st = ema_error_set(err, EMA_EMISSING, path, lineno,
                                       "header lacks the column '%s'", col_name[c]);
            if (st)
                break;
            continue;
        }
        if (n != nheader) {
            st = ema_error_set(err, EMA_EFORMAT, path, lineno, "%d fields, the header has %d",
                               n, nheader);
            break;
        }
        if (s->npoint == ACQ_MAX_POINTS) {
            st = ema_error_set(err, EMA_ERANGE, path, lineno, "more than %d points",
                               ACQ_MAX_POINTS);
            break;
        }
        if (s->npoint == cap) {
            cap = cap ? 2 * cap : 64;
            acq_point *np = realloc(s->point, (size_t)cap * sizeof *np);
            if (!np) {
                st = ema_error_set(err, EMA_ENOMEM, path, lineno, "out of memory");
                break;
            }
            s->point = np;
        }
        acq_point *pt = &s->point[s->npoint];
        memset(pt, 0, sizeof *pt);
        pt->line = lineno;
        const char *name = field[col[0]];
        if ((st = ema_point_name_check(name, path, lineno, err)))
            break;
        for (int i = 0; i < s->npoint && !st; i++)
            if (!strcmp(s->point[i].name, name))
                st = ema_error_set(err, EMA_EFORMAT, path, lineno,
                                   "point '%s' already on line %ld", name, s->point[i].line);
        if (st)
            break;
        strcpy(pt->name, name);
        snprintf(pt->part, sizeof pt->part, "%s", field[col[1]]);
        for (int c = 0; c < 3 && !st; c++) {
            double mm;
            if (!acq_parse_real(field[col[2 + c]], &mm))
                st = ema_error_set(err, EMA_EFORMAT, path, lineno, "%s = '%s' is not a number",
                                   col_name[2 + c], field[col[2 + c]]);
            else if (fabs(mm) > ACQ_MAX_COORD_MM)
                st = ema_error_set(err, EMA_ERANGE, path, lineno,
                                   "%s = %g is outside [-%g, %g] mm", col_name[2 + c], mm,
                                   ACQ_MAX_COORD_MM, ACQ_MAX_COORD_MM);
            else
                pt->xyz_m[c] = mm * 1e-3;
        }
        if (st)
            break;
        pt->measured = strcmp(pt->part, "claw") != 0;
        if (pt->measured)
            pt->row = ++s->nmeasured;
        s->npoint++;
    }
    if (!st && ferror(fp))
        st = ema_error_set(err, EMA_EIO, path, lineno, "read error");
    fclose(fp);
    if (!st && !nheader)
        st = ema_error_set(err, EMA_EFORMAT, path, 0, "empty file");
    if (!st && !s->nmeasured)
        st = ema_error_set(err, EMA_EMISSING, path, 0, "no measured points");
    return st;
}

/* ---- records ------------------------------------------------------------- */

static ema_status add_note(acq_session *s, const char *file, long line, ema_error *err,
                           const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

static ema_status add_note(acq_session *s, const char *file, long line, ema_error *err,
                           const char *fmt, ...)
{
    if (s->nnote == ACQ_MAX_NOTES)
        return ema_error_set(err, EMA_ERANGE, file, line, "more than %d notes about the session",
                             ACQ_MAX_NOTES);
    if (s->nnote == s->note_cap) {
        int cap = s->note_cap ? 2 * s->note_cap : 8;
        acq_note *n = realloc(s->note, (size_t)cap * sizeof *n);
        if (!n)
            return ema_error_set(err, EMA_ENOMEM, file, line, "out of memory");
        s->note = n;
        s->note_cap = cap;
    }
    acq_note *n = &s->note[s->nnote++];
    snprintf(n->file, sizeof n->file, "%s", file);
    n->line = line;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(n->message, sizeof n->message, fmt, ap);
    va_end(ap);
    return EMA_OK;
}

/* Expand the pattern for a point name and repeat. */
static int expand_pattern(const char *pat, const char *point, int repeat, char *out, size_t n)
{
    size_t o = 0;
    for (const char *p = pat; *p;) {
        char piece[ACQ_NAME_MAX];
        const char *add;
        size_t skip;
        if (!strncmp(p, "{point}", 7)) {
            add = point;
            skip = 7;
        } else if (!strncmp(p, "{repeat}", 8)) {
            snprintf(piece, sizeof piece, "%d", repeat);
            add = piece;
            skip = 8;
        } else {
            piece[0] = *p;
            piece[1] = '\0';
            add = piece;
            skip = 1;
        }
        size_t len = strlen(add);
        if (o + len >= n)
            return 0;
        memcpy(out + o, add, len);
        o += len;
        p += skip;
    }
    out[o] = '\0';
    return 1;
}

/* Match a file name against the pattern's file-name part; on success the
 * point name and repeat number are filled.  {point} takes one or more
 * characters, {repeat} one or more digits; the shortest match wins, which
 * is unambiguous for names separated by a literal. */
static int match_name(const char *pat, const char *name, char *point, size_t npoint,
                      long *repeat)
{
    if (!*pat)
        return !*name;
    if (!strncmp(pat, "{point}", 7)) {
        size_t len = strlen(name);
        for (size_t k = 1; k <= len && k < npoint; k++) {
            if (match_name(pat + 7, name + k, point, npoint, repeat)) {
                memcpy(point, name, k);
                point[k] = '\0';
                return 1;
            }
        }
        return 0;
    }
    if (!strncmp(pat, "{repeat}", 8)) {
        size_t k = 0;
        long r = 0;
        while (isdigit((unsigned char)name[k]) && k < 6) {
            r = 10 * r + (name[k] - '0');
            k++;
            if (match_name(pat + 8, name + k, point, npoint, repeat)) {
                *repeat = r;
                return 1;
            }
        }
        return 0;
    }
    return *pat == *name && match_name(pat + 1, name + 1, point, npoint, repeat);
}

static int find_point(const acq_session *s, const char *name)
{
    for (int i = 0; i < s->npoint; i++)
        if (!strcmp(s->point[i].name, name))
            return i;
    return -1;
}

static int cmp_int(const void *a, const void *b)
{
    int x = *(const int *)a, y = *(const int *)b;
    return x < y ? -1 : x > y;
}

static void note_unusable(acq_session *s, const char *path, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static void note_unusable(acq_session *s, const char *path, const char *fmt, ...)
{
    if (s->first_unusable[0])
        return;
    snprintf(s->first_unusable, sizeof s->first_unusable, "%s", path);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(s->first_unusable_why, sizeof s->first_unusable_why, fmt, ap);
    va_end(ap);
}

/* Why the file at path cannot be a record (NULL when it can be): only a
 * regular file inside the session folder is read as one, so a FIFO cannot
 * hang the reader and a link cannot read another folder's data. */
static const char *record_problem(const acq_session *s, const char *path)
{
    struct stat sb;
    if (stat(path, &sb) != 0)
        return "cannot inspect the record";
    if (S_ISFIFO(sb.st_mode))
        return "not a regular file (a FIFO)";
    if (S_ISDIR(sb.st_mode))
        return "not a regular file (a folder)";
    if (!S_ISREG(sb.st_mode))
        return "not a regular file (a device or socket)";
    if (ema_path_resolves_inside(s->dir, path) != 1)
        return "a link to a file outside the session folder";
    return NULL;
}

/* Open a record that passed record_problem through a descriptor that
 * cannot block; NULL with errno set when it cannot be opened.  The
 * descriptor is libsndfile's: sf_close closes it, and so does a failed
 * sf_open_fd (closing it here as well could close another file). */
static SNDFILE *record_open(const char *path, SF_INFO *info)
{
    int fd;
    if (ema_open_regular(path, &fd, NULL))
        return NULL;
    return sf_open_fd(fd, SFM_READ, info, 1);
}

/* List the records folder against the pattern, note strays and points
 * without records, and find the session's record length. */
static ema_status scan_records(acq_session *s, ema_error *err)
{
    const char *pat = s->m.records;
    const char *slash = strrchr(pat, '/');
    char sub[ACQ_TEXT_MAX] = "";
    if (slash)
        snprintf(sub, sizeof sub, "%.*s", (int)(slash - pat), pat);
    const char *name_pat = slash ? slash + 1 : pat;
    char dirpath[EMA_PATH_MAX];
    ema_status st = ema_path_join(dirpath, sizeof dirpath, s->dir, sub[0] ? sub : ".", err);
    if (st)
        return st;
    if (ema_path_resolves_inside(s->dir, dirpath) == 0)
        return ema_error_set(err, EMA_EFORMAT, s->ini_path, 0,
                             "the records folder %s is a link leaving the session folder",
                             dirpath);
    DIR *d = opendir(dirpath);
    if (!d)
        return ema_error_set(err, errno == ENOMEM ? EMA_ENOMEM : EMA_EIO, dirpath, 0,
                             "cannot list the records folder: %s", strerror(errno));
    struct dirent *e;
    while ((e = readdir(d)) && !st) {
        char point[ACQ_NAME_MAX];
        long repeat = 0;
        if (e->d_name[0] == '.' || !match_name(name_pat, e->d_name, point, sizeof point, &repeat))
            continue;
        char path[EMA_PATH_MAX];
        if ((st = ema_path_join(path, sizeof path, dirpath, e->d_name, err)))
            break;
        int i = find_point(s, point);
        if (i < 0)
            st = add_note(s, path, 0, err, "record for point '%s', which %s lacks; ignored",
                          point, s->m.points);
        else if (!s->point[i].measured)
            st = add_note(s, path, 0, err, "record for '%s', a %s row (%s line %ld); ignored",
                          point, s->point[i].part, s->m.points, s->point[i].line);
        else if (repeat < 1 || repeat > s->m.repeats)
            st = add_note(s, path, 0, err, "repeat %ld outside 1..%d; ignored", repeat,
                          s->m.repeats);
    }
    closedir(d);
    if (st)
        return st;

    /* at most ACQ_MAX_POINTS x ACQ_MAX_REPEATS records */
    int nrec = s->nmeasured * s->m.repeats, nfr = 0;
    int *frames = malloc((size_t)(nrec ? nrec : 1) * sizeof *frames);
    if (!frames)
        return ema_error_set(err, EMA_ENOMEM, s->dir, 0, "out of memory");
    for (int i = 0; i < s->npoint && !st; i++) {
        if (!s->point[i].measured)
            continue;
        int found = 0;
        for (int r = 1; r <= s->m.repeats && !st; r++) {
            char path[EMA_PATH_MAX];
            if ((st = acq_session_record_path(s, i, r, path, sizeof path, err)))
                break;
            SF_INFO info;
            memset(&info, 0, sizeof info);
            struct stat sb;
            if (lstat(path, &sb) != 0)
                continue;
            found = 1;
            const char *why = record_problem(s, path);
            if (why) {
                note_unusable(s, path, "%s", why);
                continue;
            }
            errno = 0;
            SNDFILE *f = record_open(path, &info);
            if (!f && errno == ENOMEM) { /* not an unreadable record (acq_record_read) */
                st = ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory opening the record");
                break;
            }
            if (!f) {
                note_unusable(s, path, "unreadable record: %s", sf_strerror(NULL));
                continue;
            }
            sf_close(f);
            if (info.channels > s->chunk_channels)
                s->chunk_channels = info.channels;
            int need = s->m.reference.channel > s->m.response.channel ? s->m.reference.channel
                                                                      : s->m.response.channel;
            if (info.samplerate != (int)lround(s->m.sample_rate_hz))
                note_unusable(s, path, "sample rate %d Hz, the manifest says %g Hz",
                              info.samplerate, s->m.sample_rate_hz);
            else if (info.channels < need)
                note_unusable(s, path, "%d channel(s), the manifest needs channel %d",
                              info.channels, need);
            else if (info.frames < ACQ_MIN_FRAMES)
                note_unusable(s, path, "%lld frames, fewer than %d", (long long)info.frames,
                              ACQ_MIN_FRAMES);
            else if (info.frames > ACQ_MAX_FRAMES)
                note_unusable(s, path, "%lld frames, more than %d", (long long)info.frames,
                              ACQ_MAX_FRAMES);
            else
                frames[nfr++] = (int)info.frames;
        }
        if (!found && !st) {
            char path[EMA_PATH_MAX];
            expand_pattern(pat, s->point[i].name, 1, path, sizeof path);
            st = add_note(s, s->csv_path, s->point[i].line, err,
                          "point '%s' has no records (%s ...); excluded", s->point[i].name, path);
        }
    }
    if (!st && s->chunk_channels) {
        /* sized here so reading records does not allocate */
        s->chunk = malloc((size_t)ACQ_CHUNK_FRAMES * (size_t)s->chunk_channels * sizeof *s->chunk);
        if (!s->chunk)
            st = ema_error_set(err, EMA_ENOMEM, s->dir, 0, "out of memory");
    }
    if (!st && nfr) {
        /* the most common length, so a few short records do not set it */
        qsort(frames, (size_t)nfr, sizeof *frames, cmp_int);
        int best = frames[0], best_n = 0;
        for (int a = 0; a < nfr;) {
            int b = a;
            while (b < nfr && frames[b] == frames[a])
                b++;
            if (b - a > best_n) {
                best_n = b - a;
                best = frames[a];
            }
            a = b;
        }
        s->nframes = best;
    }
    free(frames);
    return st;
}

ema_status acq_session_record_path(const acq_session *s, int i, int repeat, char *buf,
                                   size_t n, ema_error *err)
{
    char rel[EMA_PATH_MAX];
    if (!expand_pattern(s->m.records, s->point[i].name, repeat, rel, sizeof rel))
        return ema_error_set(err, EMA_ERANGE, s->ini_path, 0, "record path too long");
    return ema_path_join(buf, n, s->dir, rel, err);
}

/* FNV-1a, 64 bits: a fingerprint, not a defence against forgery. */
static uint64_t fnv(uint64_t h, const void *data, size_t n)
{
    const unsigned char *p = data;
    for (size_t k = 0; k < n; k++)
        h = (h ^ p[k]) * 0x100000001b3ULL;
    return h;
}

static uint64_t fnv_file(uint64_t h, const char *path)
{
    FILE *fp;
    if (ema_fopen_regular(path, &fp, NULL))
        return fnv(h, path, strlen(path));
    unsigned char buf[4096];
    size_t got;
    while ((got = fread(buf, 1, sizeof buf, fp)) > 0)
        h = fnv(h, buf, got);
    fclose(fp);
    return h;
}

static ema_status make_id(acq_session *s, ema_error *err)
{
    uint64_t h = fnv_file(fnv_file(0xcbf29ce484222325ULL, s->ini_path), s->csv_path);
    for (int i = 0; i < s->npoint; i++) {
        if (!s->point[i].measured)
            continue;
        for (int r = 1; r <= s->m.repeats; r++) {
            char path[EMA_PATH_MAX];
            ema_status st = acq_session_record_path(s, i, r, path, sizeof path, err);
            if (st)
                return st;
            struct stat sb;
            long long f[3] = {0, 0, 0};
            if (stat(path, &sb) == 0)
                f[0] = (long long)sb.st_size, f[1] = (long long)sb.st_mtim.tv_sec,
                f[2] = (long long)sb.st_mtim.tv_nsec;
            h = fnv(fnv(h, path + strlen(s->dir), strlen(path + strlen(s->dir))), f, sizeof f);
        }
    }
    snprintf(s->id, sizeof s->id, "%016llx", (unsigned long long)h);
    return EMA_OK;
}

ema_status acq_session_open(const char *dir, acq_session **out, ema_error *err)
{
    *out = NULL;
    acq_session *s = calloc(1, sizeof *s);
    if (!s)
        return ema_error_set(err, EMA_ENOMEM, dir, 0, "out of memory");
    ema_status st = EMA_OK;
    if (snprintf(s->dir, sizeof s->dir, "%s", dir) >= (int)sizeof s->dir)
        st = ema_error_set(err, EMA_ERANGE, dir, 0, "path too long");
    struct stat sb;
    if (!st && (stat(dir, &sb) != 0 || !S_ISDIR(sb.st_mode)))
        st = ema_error_set(err, EMA_EIO, dir, 0, "not a session folder");
    if (!st)
        st = ema_path_join(s->ini_path, sizeof s->ini_path, dir, "session.ini", err);
    if (!st)
        st = acq_read_manifest(s, err);
    if (!st)
        st = ema_path_join(s->csv_path, sizeof s->csv_path, dir, s->m.points, err);
    if (!st && ema_path_resolves_inside(dir, s->csv_path) == 0)
        st = ema_error_set(err, EMA_EFORMAT, s->csv_path, 0,
                           "a link to a file outside the session folder");
    if (!st)
        st = read_points(s, err);
    if (!st)
        st = scan_records(s, err);
    if (!st)
        st = make_id(s, err);
    if (st) {
        acq_session_free(s);
        return st;
    }
    *out = s;
    return EMA_OK;
}

void acq_session_free(acq_session *s)
{
    if (!s)
        return;
    free(s->point);
    free(s->extra);
    free(s->note);
    free(s->chunk);
    free(s);
}

const acq_manifest *acq_session_manifest(const acq_session *s) { return &s->m; }
const char *acq_session_dir(const acq_session *s) { return s->dir; }
const char *acq_session_id(const acq_session *s) { return s->id; }
int acq_session_npoint(const acq_session *s) { return s->npoint; }
const acq_point *acq_session_point(const acq_session *s, int i) { return &s->point[i]; }
int acq_session_nmeasured(const acq_session *s) { return s->nmeasured; }
int acq_session_nextra(const acq_session *s) { return s->nextra; }
const acq_extra *acq_session_extra(const acq_session *s, int i) { return &s->extra[i]; }
int acq_session_nnote(const acq_session *s) { return s->nnote; }
const acq_note *acq_session_note(const acq_session *s, int i) { return &s->note[i]; }
int acq_session_nframes(const acq_session *s) { return s->nframes; }

const char *acq_session_first_unusable(const acq_session *s, const char **why)
{
    if (why)
        *why = s->first_unusable_why;
    return s->first_unusable[0] ? s->first_unusable : NULL;
}

static void set_issue(acq_issue *is, acq_reason r, double stat, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static void set_issue(acq_issue *is, acq_reason r, double stat, const char *fmt, ...)
{
    is->reason = r;
    is->statistic = stat;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(is->message, sizeof is->message, fmt, ap);
    va_end(ap);
}

/* Per-channel scan state: non-finite counts, clipping runs, and the range
 * and moments of the finite samples (flat channel, crest factor). */
typedef struct {
    long nan, inf, first_bad;
    long run, clipped, first_clip;
    double lo, hi, sum, sum2;
} chan_scan;

static void scan_sample(chan_scan *c, double v, long frame)
{
    if (isnan(v) || isinf(v)) {
        if (isnan(v))
            c->nan++;
        else
            c->inf++;
        if (c->first_bad < 0)
            c->first_bad = frame;
        c->run = 0;
        return;
    }
    c->lo = fmin(c->lo, v);
    c->hi = fmax(c->hi, v);
    c->sum += v;
    c->sum2 += v * v;
    if (fabs(v) >= ACQ_CLIP_LEVEL) {
        if (++c->run == ACQ_CLIP_RUN) {
            c->clipped += ACQ_CLIP_RUN;
            if (c->first_clip < 0)
                c->first_clip = frame - ACQ_CLIP_RUN + 1;
        } else if (c->run > ACQ_CLIP_RUN) {
            c->clipped++;
        }
    } else {
        c->run = 0;
    }
}

ema_status acq_record_read(acq_session *s, int i, int repeat, double *ref, double *resp,
                           acq_issue *issue, ema_error *err)
{
    memset(issue, 0, sizeof *issue);
    char path[EMA_PATH_MAX];
    ema_status st = acq_session_record_path(s, i, repeat, path, sizeof path, err);
    if (st)
        return st;
    struct stat sb;
    if (lstat(path, &sb) != 0) {
        set_issue(issue, ACQ_MISSING, 0, "record missing");
        return EMA_OK;
    }
    const char *why = record_problem(s, path);
    if (why) {
        set_issue(issue, ACQ_UNREADABLE, 0, "%s", why);
        return EMA_OK;
    }
    SF_INFO info;
    memset(&info, 0, sizeof info);
    errno = 0;
    SNDFILE *f = record_open(path, &info);
    if (!f) {
        /* running out of memory is not a bad record: skipping the repeat
         * would give other results without saying why */
        if (errno == ENOMEM)
            return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory opening the record");
        set_issue(issue, ACQ_UNREADABLE, 0, "unreadable record: %s", sf_strerror(NULL));
        return EMA_OK;
    }
    const acq_manifest *m = &s->m;
    int need = m->reference.channel > m->response.channel ? m->reference.channel
                                                          : m->response.channel;
    if (info.samplerate != (int)lround(m->sample_rate_hz)) {
        set_issue(issue, ACQ_WRONG_RATE, info.samplerate,
                  "sample rate %d Hz, the manifest says %g Hz", info.samplerate,
                  m->sample_rate_hz);
    } else if (info.channels < need) {
        set_issue(issue, ACQ_FEW_CHANNELS, info.channels,
                  "%d channel(s), the manifest needs channel %d", info.channels, need);
    } else if (s->nframes == 0 || info.frames < s->nframes) {
        set_issue(issue, ACQ_SHORT, (double)info.frames, "%lld frames, the session's records have %d",
                  (long long)info.frames, s->nframes);
    } else if (info.frames > s->nframes) {
        set_issue(issue, ACQ_LONG, (double)info.frames, "%lld frames, the session's records have %d",
                  (long long)info.frames, s->nframes);
    }
    if (issue->reason) {
        sf_close(f);
        return EMA_OK;
    }
    if (info.channels > s->chunk_channels) {
        double *c = realloc(s->chunk, (size_t)ACQ_CHUNK_FRAMES * (size_t)info.channels * sizeof *c);
        if (!c) {
            sf_close(f);
            return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
        }
        s->chunk = c;
        s->chunk_channels = info.channels;
    }
    int rc = m->reference.channel - 1, vc = m->response.channel - 1;
    double gref = m->reference.full_scale / m->reference.sensitivity;
    double gresp = m->response.full_scale / m->response.sensitivity;
    chan_scan cs[2] = {{0, 0, -1, 0, 0, -1, INFINITY, -INFINITY, 0, 0},
                       {0, 0, -1, 0, 0, -1, INFINITY, -INFINITY, 0, 0}};
    int done = 0;
    while (done < s->nframes) {
        int want = s->nframes - done < ACQ_CHUNK_FRAMES ? s->nframes - done : ACQ_CHUNK_FRAMES;
        sf_count_t got = sf_readf_double(f, s->chunk, (sf_count_t)want);
        if (got <= 0)
            break;
        for (sf_count_t k = 0; k < got; k++) {
            const double *fr = s->chunk + (size_t)k * (size_t)info.channels;
            long frame = done + (long)k;
            scan_sample(&cs[0], fr[rc], frame);
            scan_sample(&cs[1], fr[vc], frame);
            ref[frame] = fr[rc] * gref;
            resp[frame] = fr[vc] * gresp;
        }
        done += (int)got; /* got <= want */
    }
    int read_err = sf_error(f);
    sf_close(f);
    static const char *const chan_name[2] = {"reference", "response"};
    if (done < s->nframes || read_err) {
        set_issue(issue, ACQ_UNREADABLE, (double)done,
                  "unreadable record: read %d of %d frames", done, s->nframes);
        return EMA_OK;
    }
    for (int c = 0; c < 2; c++) {
        int ch = c ? vc + 1 : rc + 1;
        if (cs[c].nan)
            set_issue(issue, ACQ_NAN, (double)cs[c].nan,
                      "%ld NaN sample(s) in channel %d (%s), first at frame %ld", cs[c].nan, ch,
                      chan_name[c], cs[c].first_bad);
        else if (cs[c].inf)
            set_issue(issue, ACQ_INF, (double)cs[c].inf,
                      "%ld infinite sample(s) in channel %d (%s), first at frame %ld", cs[c].inf,
                      ch, chan_name[c], cs[c].first_bad);
        else if (cs[c].clipped)
            set_issue(issue, ACQ_CLIPPED, (double)cs[c].clipped,
                      "channel %d (%s) clipped: %ld sample(s) at full scale in runs of %d or "
                      "more, first at frame %ld",
                      ch, chan_name[c], cs[c].clipped, ACQ_CLIP_RUN, cs[c].first_clip);
        if (issue->reason)
            return EMA_OK;
    }
    for (int c = 0; c < 2; c++)
        if (cs[c].hi - cs[c].lo < ACQ_FLAT_RANGE) {
            set_issue(issue, ACQ_FLAT, cs[c].hi - cs[c].lo,
                      "channel %d (%s) never moves: constant at %g of full scale",
                      c ? vc + 1 : rc + 1, chan_name[c], cs[c].lo);
            return EMA_OK;
        }
    /* a trigger without a shaker pulse leaves noise on the plate channel */
    double nfr = (double)s->nframes, mean = cs[0].sum / nfr;
    double rms = sqrt(fmax(cs[0].sum2 / nfr - mean * mean, 0.0));
    double peak = fmax(cs[0].hi - mean, mean - cs[0].lo);
    if (peak < ACQ_MIN_CREST * rms)
        set_issue(issue, ACQ_NO_PULSE, peak / rms,
                  "no pulse in channel %d (reference): peak / RMS = %.1f, below %g", rc + 1,
                  peak / rms, ACQ_MIN_CREST);
    return EMA_OK;
}
