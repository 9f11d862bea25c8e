/* test_uff.c - the UFF library: round trips, real-world quirks, bad
 * inputs (each its own file, checked for file and line), a seeded random
 * round trip, and a replay of the fuzz corpus. */
#include <complex.h>
#include <dirent.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "atomic_file.h"
#include "ema_error.h"
#include "harness.h"
#include "uff.h"
#include "uff_impl.h"

static char tmpdir[] = "/tmp/ema_test_uff_XXXXXX";

/* Relative closeness with an absolute floor for values near zero. */
static int close_rel(double a, double b, double rel)
{
    double s = fmax(fabs(a), fabs(b));
    return fabs(a - b) <= rel * (s > 1e-300 ? s : 1e-300);
}

/* With EMA_UFF_SEED_DIR set, every fixture and written file is also kept
 * there as a seed for the fuzz corpus (tests/fuzz/corpus_uff). */
static void keep_seed(const char *name, const void *data, size_t n)
{
    const char *dir = getenv("EMA_UFF_SEED_DIR");
    char path[EMA_PATH_MAX];
    ema_error err;
    if (!dir || !*dir || ema_path_join(path, sizeof path, dir, name, &err))
        return;
    FILE *fp = fopen(path, "wb");
    if (fp) {
        fwrite(data, 1, n, fp);
        fclose(fp);
    }
}

/* Write n bytes as tmpdir/name; the full path goes to path. */
static void put_file(const char *name, const void *data, size_t n, char *path, size_t size)
{
    keep_seed(name, data, n);
    ema_error err;
    ema_path_join(path, size, tmpdir, name, &err);
    FILE *fp = fopen(path, "wb");
    if (!fp || fwrite(data, 1, n, fp) != n || fclose(fp) != 0) {
        printf("cannot write fixture %s\n", path);
        exit(1);
    }
}

/* An in-memory stream; text and len valid after close_mem. */
typedef struct {
    FILE *fp;
    char *text;
    size_t len;
} mem;

static void open_mem(mem *m)
{
    m->text = NULL;
    m->len = 0;
    m->fp = open_memstream(&m->text, &m->len);
}

static void close_mem(mem *m)
{
    fclose(m->fp);
    m->fp = NULL;
}

/* A deterministic test record of n points. */
static void make_58(uff_58 *r, long n, int ord_type, int even, double *x, double complex *y,
                    uint64_t *rng)
{
    uff_58_init(r);
    snprintf(r->id[0], sizeof r->id[0], "A%d transmissibility point/plate", (int)(n % 7) + 1);
    strcpy(r->id[1], "GP-001 test");
    strcpy(r->id[2], "13-Dec-26 14:30:00");
    strcpy(r->id[3], "");
    strcpy(r->id[4], "fifth line");
    r->func_type = UFF_FUNC_TRANSMISSIBILITY;
    r->func_id = 7;
    r->version = 2;
    r->load_case = 0;
    strcpy(r->rsp_entity, "A1");
    r->rsp_node = 12;
    r->rsp_dir = 3;
    strcpy(r->ref_entity, "plate");
    r->ref_node = 0;
    r->ref_dir = -3;
    r->ord_data_type = ord_type;
    r->is_complex = ord_type >= 5;
    r->num_pts = n;
    r->even = even;
    r->abscissa_min = even ? 1.5 : 0.0;
    r->abscissa_inc = even ? 0.78125 : 0.0;
    r->z_value = 0.25;
    r->numerator.data_type = UFF_DATA_ACCELERATION;
    strcpy(r->numerator.label, "Acceleration");
    strcpy(r->numerator.unit, "m/s^2");
    r->numerator.length_exp = 1;
    r->numerator.force_exp = 0;
    r->numerator.temp_exp = -1;
    r->denominator = r->numerator;
    strcpy(r->denominator.label, "Plate acc.");
    for (long k = 0; k < n; k++) {
        double scale = pow(10.0, 8.0 * th_rand_uniform(rng) - 4.0);
        double re = scale * th_rand_normal(rng), im = r->is_complex ? scale * th_rand_normal(rng) : 0.0;
        y[k] = re + I * im;
        x[k] = 0.5 + 3.0 * (double)k + th_rand_uniform(rng);
    }
    r->x = x;
    r->y = y;
}

/* Every header field and value of b matches a; values within rel, the
 * abscissa within xrel. */
static void check_58_equal(const uff_58 *a, const uff_58 *b, double rel, double xrel,
                           const char *what)
{
    int same = 1;
    for (int k = 0; k < 5; k++) {
        const char *want = a->id[k][0] ? a->id[k] : "NONE";
        same &= !strcmp(want, b->id[k]);
    }
    CHECK(same, "%s: ID lines (line 1 '%s')", what, b->id[0]);
    CHECK(a->func_type == b->func_type && a->func_id == b->func_id && a->version == b->version &&
              a->load_case == b->load_case,
          "%s: function type %d, id %d, version %d, load case %d", what, b->func_type, b->func_id,
          b->version, b->load_case);
    CHECK(!strcmp(a->rsp_entity, b->rsp_entity) && a->rsp_node == b->rsp_node &&
              a->rsp_dir == b->rsp_dir && !strcmp(a->ref_entity, b->ref_entity) &&
              a->ref_node == b->ref_node && a->ref_dir == b->ref_dir,
          "%s: response %s %d %d, reference %s %d %d", what, b->rsp_entity, b->rsp_node,
          b->rsp_dir, b->ref_entity, b->ref_node, b->ref_dir);
    CHECK(a->ord_data_type == b->ord_data_type && a->num_pts == b->num_pts &&
              a->even == b->even && !!a->is_complex == !!b->is_complex,
          "%s: data type %d, %ld points, even %d", what, b->ord_data_type, b->num_pts, b->even);
    CHECK(close_rel(a->abscissa_min, b->abscissa_min, 1e-5) &&
              close_rel(a->abscissa_inc, b->abscissa_inc, 1e-5) &&
              close_rel(a->z_value, b->z_value, 1e-5),
          "%s: abscissa min %g, increment %g, z %g", what, b->abscissa_min, b->abscissa_inc,
          b->z_value);
    const uff_axis *ax[4] = {&a->abscissa, &a->numerator, &a->denominator, &a->zaxis};
    const uff_axis *bx[4] = {&b->abscissa, &b->numerator, &b->denominator, &b->zaxis};
    same = 1;
    for (int k = 0; k < 4; k++)
        same &= ax[k]->data_type == bx[k]->data_type && ax[k]->length_exp == bx[k]->length_exp &&
                ax[k]->force_exp == bx[k]->force_exp && ax[k]->temp_exp == bx[k]->temp_exp &&
                !strcmp(ax[k]->label, bx[k]->label) && !strcmp(ax[k]->unit, bx[k]->unit);
    CHECK(same, "%s: axes (numerator %d '%s' '%s')", what, b->numerator.data_type,
          b->numerator.label, b->numerator.unit);
    if (a->num_pts != b->num_pts || !b->x || !b->y)
        return;
    long bad = -1;
    double worst = 0.0;
    for (long k = 0; k < a->num_pts; k++) {
        double xa = a->even ? a->abscissa_min + (double)k * a->abscissa_inc : a->x[k];
        int ok = close_rel(creal(a->y[k]), creal(b->y[k]), rel) &&
                 close_rel(cimag(a->y[k]), cimag(b->y[k]), rel) && close_rel(xa, b->x[k], xrel);
        double e = fabs(creal(a->y[k]) - creal(b->y[k])) / fmax(fabs(creal(a->y[k])), 1e-300);
        worst = fmax(worst, e);
        if (!ok && bad < 0)
            bad = k;
    }
    CHECK(bad < 0, "%s: %ld values within %.0e relative (worst real part %.2e)%s", what,
          a->num_pts, rel, worst, bad >= 0 ? " - first mismatch below" : "");
    if (bad >= 0)
        printf("      point %ld: wrote %.17g%+.17gi at %.17g, read %.17g%+.17gi at %.17g\n", bad,
               creal(a->y[bad]), cimag(a->y[bad]), a->x[bad], creal(b->y[bad]), cimag(b->y[bad]),
               b->x[bad]);
}

/* Write one 58 (ASCII or binary) to memory, read it back, compare. */
static void roundtrip_58(int ord_type, int even, int binary, int byte_order, uint64_t *rng,
                         const char *what)
{
    enum { N = 203 };
    static double x[N];
    static double complex y[N];
    uff_58 r;
    make_58(&r, N, ord_type, even, x, y, rng);
    mem m;
    open_mem(&m);
    ema_error err;
    ema_status st = binary ? uff_write_58b(m.fp, "mem", &r, byte_order, &err)
                           : uff_write_58(m.fp, "mem", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_OK, "%s: written (%s)", what, st ? err.message : "ok");
    char seed[64];
    snprintf(seed, sizeof seed, "rt_%d_%d_%d_%d.uff", ord_type, even, binary, byte_order);
    keep_seed(seed, m.text, m.len);
    uff_file *f = NULL;
    st = uff_read_buffer("mem", m.text, m.len, &f, &err);
    CHECK(st == EMA_OK && uff_count(f) == 1 && uff_type(f, 0) == 58, "%s: read back (%s)", what,
          st ? err.message : "ok");
    const uff_58 *b = uff_get_58(f, 0);
    if (b) {
        int single = ord_type == 2 || ord_type == 5;
        double rel = binary ? (single ? FLT_EPSILON : 0.0) : (single ? 5e-6 : 1e-12);
        double xrel = even ? 1e-12 : (binary ? (single ? FLT_EPSILON : 0.0) : 5e-6);
        check_58_equal(&r, b, rel, xrel, what);
        if (binary)
            CHECK(b->binary == 1 && b->byte_order == byte_order &&
                      b->nbytes == (long)N * (r.is_complex + 1 + !even) * (single ? 4 : 8),
                  "%s: 58b byte order %d, byte count %ld", what, b->byte_order, b->nbytes);
    }
    uff_file_free(f);
    free(m.text);
}

/* Text written, read, written as 58b, read, written as text again: the
 * same bytes, so nothing is lost or altered through either form. */
static void test_ascii_binary_ascii(uint64_t *rng)
{
    enum { N = 129 };
    static double x[N];
    static double complex y[N];
    static const int types[4] = {2, 4, 5, 6};
    int same = 0;
    for (int k = 0; k < 8; k++) {
        uff_58 r;
        make_58(&r, N, types[k % 4], k / 4, x, y, rng);
        mem a, b, c;
        ema_error err;
        uff_file *f1 = NULL, *f2 = NULL;
        open_mem(&a);
        uff_write_58(a.fp, "a", &r, &err);
        close_mem(&a);
        open_mem(&b);
        if (!uff_read_buffer("a", a.text, a.len, &f1, &err))
            uff_write_58b(b.fp, "b", uff_get_58(f1, 0), 2 - k % 2, &err);
        close_mem(&b);
        open_mem(&c);
        if (!uff_read_buffer("b", b.text, b.len, &f2, &err))
            uff_write_58(c.fp, "c", uff_get_58(f2, 0), &err);
        close_mem(&c);
        same += a.len > 0 && a.len == c.len && !memcmp(a.text, c.text, a.len);
        uff_file_free(f1);
        uff_file_free(f2);
        free(a.text);
        free(b.text);
        free(c.text);
    }
    CHECK(same == 8, "58 text -> 58b -> 58 text gives the same bytes (%d of 8 data types and "
                     "spacings)", same);
}

static void test_roundtrips(uint64_t *rng)
{
    roundtrip_58(UFF_COMPLEX_DOUBLE, 1, 0, 0, rng, "58 complex double even");
    roundtrip_58(UFF_REAL_DOUBLE, 1, 0, 0, rng, "58 real double even");
    roundtrip_58(UFF_COMPLEX_DOUBLE, 0, 0, 0, rng, "58 complex double uneven");
    roundtrip_58(UFF_REAL_DOUBLE, 0, 0, 0, rng, "58 real double uneven");
    roundtrip_58(UFF_COMPLEX_SINGLE, 1, 0, 0, rng, "58 complex single even");
    roundtrip_58(UFF_REAL_SINGLE, 0, 0, 0, rng, "58 real single uneven");
    roundtrip_58(UFF_COMPLEX_DOUBLE, 1, 1, UFF_LITTLE_ENDIAN, rng, "58b complex double LE");
    roundtrip_58(UFF_COMPLEX_DOUBLE, 1, 1, UFF_BIG_ENDIAN, rng, "58b complex double BE");
    roundtrip_58(UFF_REAL_DOUBLE, 0, 1, UFF_BIG_ENDIAN, rng, "58b real double uneven BE");
    roundtrip_58(UFF_COMPLEX_SINGLE, 0, 1, UFF_LITTLE_ENDIAN, rng, "58b complex single uneven LE");
}

/* Nodes and mode shapes, through a real file. */
static void test_roundtrip_geometry(uint64_t *rng)
{
    enum { NN = 50 };
    uff_node node[NN];
    for (int k = 0; k < NN; k++) {
        node[k].label = k + 1;
        node[k].def_cs = k % 3;
        node[k].disp_cs = 1;
        node[k].color = 8 + k % 4;
        node[k].x = 0.03 * th_rand_normal(rng);
        node[k].y = 0.03 * th_rand_normal(rng);
        node[k].z = k % 5 ? 1e-3 * th_rand_normal(rng) : 0.0;
    }
    uff_55 m[3];
    int lab[NN];
    double complex val[3][NN * 3];
    for (int k = 0; k < NN; k++)
        lab[k] = k + 1;
    static const int types[3] = {6, 5, 2};
    for (int j = 0; j < 3; j++) {
        uff_55_init(&m[j]);
        snprintf(m[j].id[0], sizeof m[j].id[0], "mode %d", j + 1);
        m[j].mode_number = j + 1;
        m[j].data_type = types[j];
        m[j].analysis_type = types[j] == 2 ? UFF_ANALYSIS_NORMAL_MODE : UFF_ANALYSIS_COMPLEX_MODE;
        uff_55_set_pole(&m[j], 30.0 + 17.3 * j + th_rand_uniform(rng), 0.05 + 0.1 * j);
        m[j].modal_a = th_rand_normal(rng) + I * th_rand_normal(rng);
        m[j].modal_b = th_rand_normal(rng) - I * th_rand_normal(rng);
        m[j].modal_mass = 0.5 + th_rand_uniform(rng);
        m[j].hysteretic_damping = 0.01;
        m[j].nnode = NN;
        m[j].node = lab;
        for (int k = 0; k < NN * 3; k++)
            val[j][k] = k % 3 == 2 ? th_rand_normal(rng) + (types[j] != 2) * I * th_rand_normal(rng)
                                   : 0.0;
        m[j].value = val[j];
    }
    int trace_nodes[7] = {1, 2, 3, 0, 4, 5, 6};
    uff_82 tr = {3, 7, "leg A", 7, trace_nodes};
    uff_151 hdr = {"GP-001", "modal test of a spider", "ema", "13-Dec-26 14:00:00",
                   "13-Dec-26 14:00:01", "ema 0.1.0", "13-Dec-26 14:00:02"};
    uff_164 units;
    uff_164_si(&units);
    units.length = 1000.0; /* millimetres: 1000 file units per metre */

    char path[EMA_PATH_MAX];
    ema_error err;
    ema_path_join(path, sizeof path, tmpdir, "geometry.uff", &err);
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, path, &err);
    if (!st)
        st = uff_write_151(af.fp, path, &hdr, &err);
    if (!st)
        st = uff_write_2411(af.fp, path, node, NN, &err);
    if (!st)
        st = uff_write_15(af.fp, path, node, NN, &err);
    for (int j = 0; !st && j < 3; j++)
        st = uff_write_55(af.fp, path, &m[j], &err);
    if (!st)
        st = uff_write_82(af.fp, path, &tr, &err);
    if (!st)
        st = uff_write_164(af.fp, path, &units, &err);
    st = st ? (ema_atomic_abort(&af), st) : ema_atomic_commit(&af, &err);
    CHECK(st == EMA_OK, "geometry file written (%s)", st ? err.message : "ok");

    FILE *fp = fopen(path, "rb");
    if (fp) {
        static char seed[1 << 16];
        keep_seed("geometry.uff", seed, fread(seed, 1, sizeof seed, fp));
        fclose(fp);
    }
    uff_file *f = NULL;
    st = uff_read_file(path, &f, &err);
    CHECK(st == EMA_OK && uff_count(f) == 8, "geometry file read: %zu datasets (%s)", uff_count(f),
          st ? err.message : "ok");
    if (st) {
        uff_file_free(f);
        return;
    }
    const uff_151 *h = uff_get_151(f, 0);
    CHECK(h && !strcmp(h->model_name, "GP-001") && !strcmp(h->description, hdr.description) &&
              !strcmp(h->written, hdr.written) && !strcmp(h->program, hdr.program),
          "151 header fields come back");
    for (int pass = 0; pass < 2; pass++) {
        const uff_nodes *ns = uff_get_nodes(f, 1 + (size_t)pass);
        int want = pass ? 15 : 2411;
        double rel = pass ? 5e-6 : 0.0;
        int ok = ns && ns->dataset == want && ns->nnode == NN;
        for (int k = 0; ok && k < NN; k++)
            ok = ns->node[k].label == node[k].label && ns->node[k].def_cs == node[k].def_cs &&
                 ns->node[k].disp_cs == node[k].disp_cs && ns->node[k].color == node[k].color &&
                 close_rel(ns->node[k].x, node[k].x, rel) &&
                 close_rel(ns->node[k].y, node[k].y, rel) &&
                 close_rel(ns->node[k].z, node[k].z, rel);
        CHECK(ok, "dataset %d: %d nodes come back (coordinates within %.0e)", want, NN, rel);
    }
    for (int j = 0; j < 3; j++) {
        const uff_55 *b = uff_get_55(f, 3 + (size_t)j);
        double rel = types[j] == 6 ? 1e-12 : 5e-6;
        int ok = b && b->analysis_type == m[j].analysis_type && b->data_type == types[j] &&
                 b->ndv == 3 && b->nnode == NN && b->mode_number == j + 1 &&
                 b->load_case == m[j].load_case && b->model_type == 1 && b->data_char == 2 &&
                 b->spec_data_type == m[j].spec_data_type && !strcmp(b->id[0], m[j].id[0]) &&
                 !strcmp(b->id[1], "NONE");
        CHECK(ok, "55 data type %d: header fields come back", types[j]);
        if (!ok)
            continue;
        int okv = 1;
        for (int k = 0; k < NN * 3; k++)
            okv &= close_rel(creal(b->value[k]), creal(val[j][k]), rel) &&
                   close_rel(cimag(b->value[k]), cimag(val[j][k]), rel) &&
                   b->node[k / 3] == lab[k / 3];
        CHECK(okv, "55 data type %d: %d node values within %.0e", types[j], NN * 3, rel);
        double drel = types[j] == 6 ? 4e-12 : 2e-5; /* derived from two rounded parts */
        CHECK(close_rel(b->frequency_hz, m[j].frequency_hz, drel) &&
                  close_rel(b->damping_ratio, m[j].damping_ratio, drel),
              "55 data type %d: frequency %.9g Hz, damping %.9g come back", types[j],
              b->frequency_hz, b->damping_ratio);
        if (types[j] != 2)
            CHECK(close_rel(creal(b->eigenvalue), creal(m[j].eigenvalue), rel) &&
                      close_rel(cimag(b->eigenvalue), cimag(m[j].eigenvalue), rel) &&
                      close_rel(creal(b->modal_a), creal(m[j].modal_a), rel) &&
                      close_rel(cimag(b->modal_b), cimag(m[j].modal_b), rel),
                  "55 data type %d: eigenvalue and modal A, B come back", types[j]);
        else
            CHECK(close_rel(b->modal_mass, m[j].modal_mass, rel) &&
                      close_rel(b->hysteretic_damping, 0.01, rel),
                  "55 normal mode: modal mass and hysteretic damping come back");
    }
    const uff_82 *t = uff_get_82(f, 6);
    CHECK(t && t->trace == 3 && t->color == 7 && t->nnode == 7 && !strcmp(t->id, "leg A") &&
              !memcmp(t->node, trace_nodes, sizeof trace_nodes),
          "82 trace line comes back with its pen-up 0");
    const uff_164 *u = uff_get_164(f, 7);
    CHECK(u && u->code == 1 && u->temp_mode == 2 && !strcmp(u->description, units.description) &&
              u->length == 1000.0 && u->force == 1.0 && u->temperature == 1.0 &&
              u->temperature_offset == 273.15,
          "164 units come back exactly");
    CHECK(uff_next(f, 55, -1) == 3 && uff_next(f, 55, 3) == 4 && uff_next(f, 55, 5) == -1 &&
              uff_count_type(f, 55) == 3 && uff_get_58(f, 3) == NULL && uff_line(f, 0) == 1,
          "iteration: uff_next, uff_count_type, typed access refuses other kinds");
    uff_file_free(f);
    unlink(path);
}

/* ---- fixtures with real-world quirks ---- */

/* A hand-written single precision complex dataset with n points whose
 * values are re = k + 0.5, im = -k / 4. */
static const char *fixture_single_head =
    "    -1\n"
    "    58\n"
    "Point A1\n"
    "\n"
    "30-Nov-26 12:00:00\n"
    "\n"
    "\n"
    "    5         1    1         0 A1                 1   3 PLATE              0   3\n"
    "         5         4         1  0.00000E+00  2.50000E+00  0.00000E+00\n"
    "        18    0    0    0 Frequency            Hz                  \n"
    "        12    1    0   -2 Acceleration         m/s^2\n"
    "        12    1    0   -2 Acceleration         m/s^2\n"
    "         0    0    0    0 NONE                 NONE\n";

static uff_file *read_fixture(const char *name, const char *text, size_t len, ema_error *err,
                              ema_status *st)
{
    char path[EMA_PATH_MAX];
    put_file(name, text, len, path, sizeof path);
    uff_file *f = NULL;
    *st = uff_read_file(path, &f, err);
    unlink(path);
    return f;
}

/* The four points of fixture_single_head with the given data lines. */
static void check_single_fixture(const char *name, const char *data, const char *what)
{
    char text[4096];
    snprintf(text, sizeof text, "%s%s    -1\n", fixture_single_head, data);
    ema_error err;
    ema_status st;
    uff_file *f = read_fixture(name, text, strlen(text), &err, &st);
    const uff_58 *r = uff_get_58(f, 0);
    int ok = st == EMA_OK && r && r->num_pts == 4 && r->is_complex;
    for (int k = 0; ok && k < 4; k++)
        ok = fabs(creal(r->y[k]) - (k + 0.5)) < 1e-12 && fabs(cimag(r->y[k]) + k / 4.0) < 1e-12 &&
             fabs(r->x[k] - 2.5 * k) < 1e-12;
    CHECK(ok, "%s (%s)", what, st ? err.message : "values match");
    uff_file_free(f);
}

/* Replace every "\n" with "\r\n", or pad every line to 80 columns. */
static char *transform(const char *s, int crlf, int pad)
{
    size_t n = strlen(s);
    char *out = malloc(n * 3 + 81 * (n + 1));
    size_t k = 0, col = 0;
    for (size_t i = 0; i < n; i++) {
        if (s[i] == '\n') {
            for (; pad && col < 80; col++)
                out[k++] = ' ';
            if (crlf)
                out[k++] = '\r';
            col = 0;
        } else {
            col++;
        }
        out[k++] = s[i];
    }
    out[k] = '\0';
    return out;
}

static void test_fixtures(uint64_t *rng)
{
    const char *plain = "  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                        "  3.50000E+00 -7.50000E-01\n";
    check_single_fixture("plain.uff", plain, "single precision 6E13.5 reads, empty ID lines");
    {
        char text[4096];
        snprintf(text, sizeof text, "%s%s    -1\n", fixture_single_head, plain);
        ema_error err;
        ema_status st;
        uff_file *f = read_fixture("ids.uff", text, strlen(text), &err, &st);
        const uff_58 *r = uff_get_58(f, 0);
        CHECK(r && !strcmp(r->id[0], "Point A1") && !strcmp(r->id[1], "NONE") &&
                  !strcmp(r->id[4], "NONE") && !strcmp(r->ref_entity, "PLATE") &&
                  r->func_type == 5 && r->abscissa.data_type == 18 &&
                  !strcmp(r->abscissa.unit, "Hz") && r->numerator.temp_exp == -2,
              "empty ID lines read NONE, header fields parsed by column");
        uff_file_free(f);
    }
    /* Negative values fill all 13 columns: no blank between fields. */
    check_single_fixture("packed.uff",
                         "5.0000000E-01-0.000000E+001.5000000E+00-2.500000E-012.5000000E+00-5.000000E-01\n"
                         "3.5000000E+00-7.500000E-01\n",
                         "fields that touch (no blanks between E13.5 numbers)");
    check_single_fixture("exp3.uff",
                         " 5.00000E-001 0.00000E+000 1.50000E+000-2.50000E-001 2.50000E+000-5.00000E-001\n"
                         " 3.50000E+000-7.50000E-001\n",
                         "3-digit exponents (0.00000E+000)");
    check_single_fixture("dexp.uff",
                         "  5.00000D-01  0.00000D+00  1.50000D+00 -2.50000d-01  2.50000D+00 -5.00000D-01\n"
                         "  3.50000D+00 -7.50000D-01\n",
                         "Fortran D exponents");
    check_single_fixture("noexp.uff",
                         "  5.00000-001  0.00000+000  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                         "  3.50000E+00 -7.50000E-01\n",
                         "Fortran exponents without the letter (5.00000-001)");
    check_single_fixture("free.uff", "0.5 0 1.5 -0.25 2.5 -0.5\n3.5   -0.75\n",
                         "whitespace-separated values of other widths");
    {
        char data[1024];
        snprintf(data, sizeof data, "%s", plain);
        char *crlf = transform(fixture_single_head, 1, 0), *dcrlf = transform(data, 1, 0);
        char text[8192];
        snprintf(text, sizeof text, "%s%s    -1\r\n", crlf, dcrlf);
        ema_error err;
        ema_status st;
        uff_file *f = read_fixture("crlf.uff", text, strlen(text), &err, &st);
        const uff_58 *r = uff_get_58(f, 0);
        CHECK(st == EMA_OK && r && r->num_pts == 4 && fabs(creal(r->y[3]) - 3.5) < 1e-12 &&
                  !strcmp(r->id[0], "Point A1") && !strcmp(r->numerator.unit, "m/s^2"),
              "CRLF line endings (%s)", st ? err.message : "ok");
        uff_file_free(f);
        free(crlf);
        free(dcrlf);
    }
    {
        /* A written double precision file, every line padded to 80 columns. */
        enum { N = 37 };
        double x[N];
        double complex y[N];
        uff_58 r;
        make_58(&r, N, UFF_COMPLEX_DOUBLE, 1, x, y, rng);
        mem m;
        open_mem(&m);
        ema_error err;
        uff_write_58(m.fp, "mem", &r, &err);
        close_mem(&m);
        char *padded = transform(m.text, 0, 1), *both = transform(m.text, 1, 1);
        ema_status st;
        uff_file *f = read_fixture("padded.uff", padded, strlen(padded), &err, &st);
        CHECK(st == EMA_OK && uff_get_58(f, 0), "lines padded to 80 columns (%s)",
              st ? err.message : "ok");
        if (uff_get_58(f, 0))
            check_58_equal(&r, uff_get_58(f, 0), 1e-12, 1e-12, "padded lines");
        uff_file_free(f);
        f = read_fixture("padded_crlf.uff", both, strlen(both), &err, &st);
        CHECK(st == EMA_OK && uff_get_58(f, 0), "padded CRLF lines (%s)", st ? err.message : "ok");
        if (uff_get_58(f, 0))
            check_58_equal(&r, uff_get_58(f, 0), 1e-12, 1e-12, "padded CRLF lines");
        uff_file_free(f);
        free(padded);
        free(both);
        free(m.text);
    }
    {
        /* Uneven abscissa, real single: x, y pairs. */
        const char *text =
            "    -1\n    58\nuneven\nNONE\nNONE\nNONE\nNONE\n"
            "    1         0    0         0 NONE               1   3 NONE               0   3\n"
            "         2         3         0  0.00000E+00  0.00000E+00  0.00000E+00\n"
            "        17    0    0    0 Time                 s\n"
            "        11    1    0   -1 Velocity             m/s\n"
            "         0    0    0    0 NONE                 NONE\n"
            "         0    0    0    0 NONE                 NONE\n"
            "  1.00000E-03  2.00000E+00  4.00000E-03 -1.00000E+00  9.00000E-03  5.00000E-01\n"
            "    -1\n";
        ema_error err;
        ema_status st;
        uff_file *f = read_fixture("uneven.uff", text, strlen(text), &err, &st);
        const uff_58 *r = uff_get_58(f, 0);
        CHECK(st == EMA_OK && r && !r->even && !r->is_complex && r->num_pts == 3 &&
                  r->x[1] == 4e-3 && r->x[2] == 9e-3 && creal(r->y[1]) == -1.0 &&
                  cimag(r->y[1]) == 0.0 && r->func_type == 1,
              "uneven abscissa interleaves x (%s)", st ? err.message : "ok");
        uff_file_free(f);
    }
    {
        /* 58b built by hand, both byte orders, CR/LF around the block. */
        for (int bo = 1; bo <= 2; bo++) {
            char text[4096];
            const double vals[6] = {1.0, -2.0, 0.125, 3e-7, -4.5e6, 0.0};
            int n = snprintf(text, sizeof text,
                             "    -1\r\n    58b%6d%6d%12d%12d%6d%6d%12d%12d\r\n"
                             "bin\r\nNONE\r\nNONE\r\nNONE\r\nNONE\r\n"
                             "    4         1    1         0 NONE               2   3 NONE               0   3\r\n"
                             "         6         3         1  1.00000E+01  5.00000E-01  0.00000E+00\r\n"
                             "        18    0    0    0 Frequency            Hz\r\n"
                             "        12    1    0   -2 Acc                  m/s²\r\n"
                             "        13    0    1    0 Force                N\r\n"
                             "         0    0    0    0 NONE                 NONE\r\n%s",
                             bo, 2, 11, 48, 0, 0, 0, 0, bo == 2 ? "\n" : "");
            for (int k = 0; k < 6; k++) {
                uint64_t u;
                memcpy(&u, &vals[k], 8);
                for (int b = 0; b < 8; b++)
                    text[n++] = (char)(u >> (8 * (bo == 1 ? b : 7 - b)));
            }
            n += snprintf(text + n, sizeof text - (size_t)n, "\r\n    -1\r\n");
            ema_error err;
            ema_status st;
            uff_file *f = read_fixture("bin.uff", text, (size_t)n, &err, &st);
            const uff_58 *r = uff_get_58(f, 0);
            int ok = st == EMA_OK && r && r->binary && r->byte_order == bo && r->num_pts == 3 &&
                     r->nbytes == 48 && r->x[2] == 11.0 && !strcmp(r->numerator.unit, "m/s²");
            for (int k = 0; ok && k < 3; k++)
                ok = creal(r->y[k]) == vals[2 * k] && cimag(r->y[k]) == vals[2 * k + 1];
            CHECK(ok, "58b %s endian with CR/LF around the block%s (%s)",
                  bo == 1 ? "little" : "big", bo == 2 ? " and an extra LF" : "",
                  st ? err.message : "ok");
            uff_file_free(f);
        }
    }
    {
        /* pyuff counts 8 bytes per complex value: a byte count short by half. */
        enum { N = 16 };
        double x[N];
        double complex y[N];
        uff_58 r;
        make_58(&r, N, UFF_COMPLEX_DOUBLE, 1, x, y, rng);
        mem m;
        open_mem(&m);
        ema_error err;
        uff_write_58b(m.fp, "mem", &r, UFF_BIG_ENDIAN, &err);
        close_mem(&m);
        char *p = strstr(m.text, "         256");
        if (p)
            memcpy(p, "         128", 12);
        ema_status st;
        uff_file *f = read_fixture("pyuff58b.uff", m.text, m.len, &err, &st);
        CHECK(p && st == EMA_OK && uff_get_58(f, 0) && uff_get_58(f, 0)->y[N - 1] == y[N - 1],
              "58b with pyuff's short byte count (half the block) still reads (%s)",
              st ? err.message : "ok");
        uff_file_free(f);
        free(m.text);
    }
    {
        /* Unknown datasets (text and binary) between known ones. */
        char text[8192];
        int n = snprintf(text, sizeof text,
                         "    -1\n    15\n         1         0         0         0  1.00000E-02  2.00000E-02  0.00000E+00\n"
                         "    -1\n"
                         "    -1\n  2412\n         1        11         2         1         7         2\n"
                         "         0         1         1\n         1         2\n    -1\n"
                         "    -1\n  2414b     1     2          2           5\n"
                         "one\ntwo\n");
        memcpy(text + n, "\n-1\n\r", 5); /* binary bytes that look like framing */
        n += 5;
        n += snprintf(text + n, sizeof text - (size_t)n, "\n    -1\n%s", fixture_single_head);
        n += snprintf(text + n, sizeof text - (size_t)n, "%s    -1\n", plain);
        ema_error err;
        ema_status st;
        uff_file *f = read_fixture("unknown.uff", text, (size_t)n, &err, &st);
        CHECK(st == EMA_OK && uff_count(f) == 2 && uff_type(f, 0) == 15 && uff_type(f, 1) == 58 &&
                  uff_skipped(f) == 2 && uff_line(f, 1) == 19 &&
                  uff_get_nodes(f, 0)->node[0].y == 0.02,
              "unknown datasets 2412 and 2414b between known ones are skipped (%s)",
              st ? err.message : "ok");
        uff_file_free(f);
    }
    {
        /* UTF-8 unit labels, and a Latin-1 superscript two turned into UTF-8. */
        char text[4096];
        snprintf(text, sizeof text, "%s", fixture_single_head);
        char *u = strstr(text, "m/s^2");
        memcpy(u, "m/s\xc2\xb2", 5);
        u = strstr(text, "m/s^2");
        memcpy(u, "m/s\xb2 ", 5);
        strcat(text, plain);
        strcat(text, "    -1\n");
        ema_error err;
        ema_status st;
        uff_file *f = read_fixture("utf8.uff", text, strlen(text), &err, &st);
        const uff_58 *r = uff_get_58(f, 0);
        CHECK(st == EMA_OK && r && !strcmp(r->numerator.unit, "m/s²") &&
                  !strcmp(r->denominator.unit, "m/s²") && !strcmp(r->numerator.label, "Acceleration"),
              "non-ASCII unit labels: UTF-8 kept, Latin-1 converted ('%s', '%s')",
              r ? r->numerator.unit : "", r ? r->denominator.unit : "");
        uff_file_free(f);

        /* And written: a UTF-8 label is padded by characters. */
        enum { N = 3 };
        double x[N];
        double complex y[N];
        uff_58 w;
        make_58(&w, N, UFF_COMPLEX_DOUBLE, 1, x, y, rng);
        strcpy(w.numerator.label, "Beschleunigung µ");
        strcpy(w.numerator.unit, "m/s²");
        mem m;
        open_mem(&m);
        st = uff_write_58(m.fp, "mem", &w, &err);
        close_mem(&m);
        f = NULL;
        if (!st)
            st = uff_read_buffer("mem", m.text, m.len, &f, &err);
        r = uff_get_58(f, 0);
        CHECK(st == EMA_OK && r && !strcmp(r->numerator.unit, "m/s²") &&
                  !strcmp(r->numerator.label, "Beschleunigung µ"),
              "UTF-8 labels round-trip through the writer");
        uff_file_free(f);
        free(m.text);
    }
    {
        ema_error err;
        uff_file *f = NULL;
        ema_status st = uff_read_buffer("empty", "", 0, &f, &err);
        CHECK(st == EMA_OK && uff_count(f) == 0, "an empty buffer holds no datasets");
        uff_file_free(f);
        const char *minus = "    -1\n   151\nmodel\n                  -1\n    -1\n";
        st = uff_read_buffer("minus", minus, strlen(minus), &f, &err);
        CHECK(st == EMA_OK && uff_get_151(f, 0) &&
                  !strcmp(uff_get_151(f, 0)->description, "                  -1"),
              "a -1 beyond column 6 is text, not the end of the dataset (%s)",
              st ? err.message : "ok");
        uff_file_free(f);
        const char *bom = "\xEF\xBB\xBF    -1\n    15\n         7         0         0         0"
                          "  1.00000E-02  2.00000E-02  0.00000E+00\n    -1\n";
        st = uff_read_buffer("bom", bom, strlen(bom), &f, &err);
        CHECK(st == EMA_OK && uff_get_nodes(f, 0) && uff_get_nodes(f, 0)->node[0].label == 7,
              "a UTF-8 byte order mark before the first -1 (%s)", st ? err.message : "ok");
        uff_file_free(f);
        const char *units = "    -1\n   164\n         1SI - mks (Newton)     2\n"
                            "    1.00000000000000000D+00    1.0000000000000000D+00    1.00000000000000000D+00\n"
                            "    2.73150000000000000D+02\n    -1\n";
        st = uff_read_buffer("units", units, strlen(units), &f, &err);
        const uff_164 *u = uff_get_164(f, 0);
        CHECK(st == EMA_OK && u && u->code == 1 && u->temp_mode == 2 &&
                  !strcmp(u->description, "SI - mks (Newton)") && u->temperature_offset == 273.15,
              "dataset 164 units read (%s)", st ? err.message : "ok");
        uff_file_free(f);
    }
}

/* ---- bad inputs: each its own file; the error names it and the line ---- */

static void expect_error(const char *name, const char *text, size_t len, long line,
                         const char *what)
{
    if (!len)
        len = strlen(text);
    char path[EMA_PATH_MAX];
    put_file(name, text, len, path, sizeof path);
    uff_file *f = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = uff_read_file(path, &f, &err);
    char buf[2048];
    CHECK(st == EMA_EFORMAT && f == NULL && !strcmp(err.file, path) && err.line == line,
          "%s: EMA_EFORMAT at line %ld (%s)", what, line, ema_error_format(&err, buf, sizeof buf));
    uff_file_free(f);
    unlink(path);
}

static void test_bad_inputs(void)
{
    char text[4096];
    /* Header ends at line 13; data lines are 14 and 15. */
    snprintf(text, sizeof text, "%s  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01\n",
             fixture_single_head);
    expect_error("truncated.uff", text, strlen(text), 14, "truncated data block");

    snprintf(text, sizeof text, "%s  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                                "  3.50000E+00  -7.5x00E-01\n    -1\n",
             fixture_single_head);
    expect_error("notnumber.uff", text, strlen(text), 15, "a non-number in a value field");

    snprintf(text, sizeof text, "%s  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                                "  3.50000E+00 -7.50000E-01\n",
             fixture_single_head);
    expect_error("noend.uff", text, strlen(text), 15, "missing closing -1");

    snprintf(text, sizeof text, "%s  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                                "    -1\n",
             fixture_single_head);
    expect_error("fewer.uff", text, strlen(text), 15, "point count larger than the values");

    snprintf(text, sizeof text, "%s  5.00000E-01  0.00000E+00  1.50000E+00 -2.50000E-01  2.50000E+00 -5.00000E-01\n"
                                "  3.50000E+00 -7.50000E-01\n  1.00000E+00\n    -1\n",
             fixture_single_head);
    expect_error("more.uff", text, strlen(text), 16, "point count smaller than the values");

    {
        char *p = text;
        p += sprintf(p, "    -1\n    58b     1     2          11        9999     0     0           0           0\n");
        const char *h = strchr(fixture_single_head + 12, '\n') + 1; /* after "    58\n" */
        p += sprintf(p, "%s", h);
        memset(p, 0, 64);
        p += 64;
        p += sprintf(p, "\n    -1\n");
        expect_error("bytecount.uff", text, (size_t)(p - text), 2,
                     "58b byte count larger than the file");
    }
    {
        /* A point count that would need terabytes: refused, not allocated. */
        snprintf(text, sizeof text, "%s", fixture_single_head);
        char *p = strstr(text, "         5         4         1");
        memcpy(p + 10, "2000000000", 10);
        strcat(text, "  5.00000E-01\n    -1\n");
        expect_error("hugecount.uff", text, strlen(text), 9, "a point count the file cannot hold");
    }
    {
        snprintf(text, sizeof text, "%s", fixture_single_head);
        char *p = strstr(text, "         5         4         1");
        memcpy(p, "         3", 10);
        expect_error("ordtype.uff", text, strlen(text), 9, "ordinate data type 3");
    }
    expect_error("garbage.uff", "\n\nhello\n", 0, 3, "text before the first -1");
    expect_error("dsnum.uff", "    -1\n  58x\n    -1\n", 0, 2, "a bad dataset number");
    expect_error("header.uff", "    -1\n    58\nid1\nid2\n", 0, 4, "file ends inside the header");
    expect_error("nodes.uff", "    -1\n  2411\n         1         0         0         1\n    -1\n",
                 0, 4, "a 2411 node without its coordinates");
    expect_error("node15.uff", "    -1\n    15\n         1         0         0         0  1.0E+00  abc\n    -1\n",
                 0, 3, "a dataset 15 node with a bad coordinate");
    expect_error("unknown_open.uff", "    -1\n  2412\n         1\n", 0, 3,
                 "an unknown dataset without its closing -1");
}

/* ---- writers refuse bad records ---- */

static void test_writer_refusals(uint64_t *rng)
{
    enum { N = 8 };
    double x[N];
    double complex y[N];
    uff_58 r;
    make_58(&r, N, UFF_COMPLEX_DOUBLE, 1, x, y, rng);
    ema_error err;
    mem m;
    y[3] = NAN;
    open_mem(&m);
    ema_status st = uff_write_58(m.fp, "nan.uff", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_ENUMERIC && m.len == 0 && !strcmp(err.file, "nan.uff"),
          "58 with a NaN value: EMA_ENUMERIC, nothing written (%s)", err.message);
    free(m.text);
    y[3] = 1.0;
    r.abscissa_inc = INFINITY;
    open_mem(&m);
    st = uff_write_58b(m.fp, "inf.uff", &r, UFF_LITTLE_ENDIAN, &err);
    close_mem(&m);
    CHECK(st == EMA_ENUMERIC && m.len == 0, "58b with an infinite increment: EMA_ENUMERIC");
    free(m.text);
    r.abscissa_inc = 1.0;
    r.is_complex = 0;
    open_mem(&m);
    st = uff_write_58(m.fp, "x", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_EARG, "58 with is_complex disagreeing with the data type: EMA_EARG");
    free(m.text);
    r.is_complex = 1;
    strcpy(r.rsp_entity, "much too long name");
    open_mem(&m);
    st = uff_write_58(m.fp, "x", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_EARG, "58 with an entity name over 10 characters: EMA_EARG (%s)", err.message);
    free(m.text);
    strcpy(r.rsp_entity, "A1");
    strcpy(r.id[0], "two\nlines");
    open_mem(&m);
    st = uff_write_58(m.fp, "x", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_EARG, "58 with a line break in an ID line: EMA_EARG");
    free(m.text);
    strcpy(r.id[0], "    -1");
    open_mem(&m);
    st = uff_write_58(m.fp, "x", &r, &err);
    close_mem(&m);
    CHECK(st == EMA_EARG && m.len == 0,
          "58 with an ID line that reads as the closing -1: EMA_EARG (%s)", err.message);
    free(m.text);
    strcpy(r.id[0], "ok");

    uff_node nd = {1, 0, 0, 0, 0.0, NAN, 0.0};
    open_mem(&m);
    CHECK(uff_write_2411(m.fp, "x", &nd, 1, &err) == EMA_ENUMERIC &&
              uff_write_15(m.fp, "x", &nd, 1, &err) == EMA_ENUMERIC,
          "nodes with a NaN coordinate: EMA_ENUMERIC");
    close_mem(&m);
    free(m.text);
    uff_55 md;
    uff_55_init(&md);
    int lab = 1;
    double complex v[3] = {0, 0, NAN};
    md.nnode = 1;
    md.node = &lab;
    md.value = v;
    open_mem(&m);
    CHECK(uff_write_55(m.fp, "x", &md, &err) == EMA_ENUMERIC, "55 with a NaN shape value: EMA_ENUMERIC");
    close_mem(&m);
    free(m.text);

    FILE *full = fopen("/dev/full", "w");
    if (full) {
        setvbuf(full, NULL, _IONBF, 0);
        st = uff_write_58(full, "/dev/full", &r, &err);
        CHECK(st == EMA_EIO && !strcmp(err.file, "/dev/full"), "58 to /dev/full: EMA_EIO (%s)",
              err.message);
        st = uff_write_58b(full, "/dev/full", &r, UFF_BIG_ENDIAN, &err);
        CHECK(st == EMA_EIO, "58b to /dev/full: EMA_EIO");
        fclose(full);
    }
}

/* ---- property: random sets of records round-trip ---- */

static void test_random_sets(uint64_t *rng)
{
    enum { SETS = 40, MAXPTS = 300, MAXREC = 6 };
    static double x[MAXREC][MAXPTS];
    static double complex y[MAXREC][MAXPTS];
    static const int types[4] = {2, 4, 5, 6};
    int failures = 0;
    for (int s = 0; s < SETS; s++) {
        int nrec = 1 + (int)(th_rand_u64(rng) % MAXREC);
        uff_58 r[MAXREC];
        int bin[MAXREC], bo[MAXREC];
        mem m;
        open_mem(&m);
        ema_error err;
        ema_status st = EMA_OK;
        for (int k = 0; k < nrec && !st; k++) {
            long n = 1 + (long)(th_rand_u64(rng) % MAXPTS);
            make_58(&r[k], n, types[th_rand_u64(rng) % 4], (int)(th_rand_u64(rng) % 2), x[k], y[k],
                    rng);
            r[k].rsp_node = (int)(th_rand_u64(rng) % 100000);
            r[k].func_type = (int)(th_rand_u64(rng) % 7);
            bin[k] = (int)(th_rand_u64(rng) % 3 == 0);
            bo[k] = 1 + (int)(th_rand_u64(rng) % 2);
            st = bin[k] ? uff_write_58b(m.fp, "mem", &r[k], bo[k], &err)
                        : uff_write_58(m.fp, "mem", &r[k], &err);
        }
        close_mem(&m);
        uff_file *f = NULL;
        if (!st)
            st = uff_read_buffer("mem", m.text, m.len, &f, &err);
        int ok = st == EMA_OK && uff_count(f) == (size_t)nrec;
        for (int k = 0; ok && k < nrec; k++) {
            const uff_58 *b = uff_get_58(f, (size_t)k);
            int single = r[k].ord_data_type <= 2 || r[k].ord_data_type == 5;
            double rel = bin[k] ? (single ? FLT_EPSILON : 0.0) : (single ? 5e-6 : 1e-12);
            double xrel = r[k].even ? 1e-12 : (bin[k] ? rel : 5e-6);
            ok = b && b->num_pts == r[k].num_pts && b->rsp_node == r[k].rsp_node &&
                 b->func_type == r[k].func_type && b->ord_data_type == r[k].ord_data_type &&
                 b->binary == bin[k];
            for (long p = 0; ok && p < b->num_pts; p++) {
                double xa = r[k].even ? r[k].abscissa_min + (double)p * r[k].abscissa_inc : x[k][p];
                ok = close_rel(creal(b->y[p]), creal(y[k][p]), rel) &&
                     close_rel(cimag(b->y[p]), cimag(y[k][p]), rel) && close_rel(b->x[p], xa, xrel);
            }
        }
        if (!ok) {
            failures++;
            printf("      set %d of %d records: %s\n", s, nrec, st ? err.message : "mismatch");
        }
        uff_file_free(f);
        free(m.text);
    }
    CHECK(failures == 0, "%d random sets of 58/58b records (all data types, even and uneven, "
                         "both byte orders) round-trip: %d failed", SETS, failures);
}

/* Random files mixing node sets and mode shapes of random sizes and data types. */
static void test_random_geometry(uint64_t *rng)
{
    enum { SETS = 30, MAXN = 80, MAXREC = 5 };
    static uff_node node[MAXREC][MAXN];
    static int lab[MAXREC][MAXN];
    static double complex val[MAXREC][MAXN * UFF_55_MAX_NDV];
    int failures = 0;
    for (int s = 0; s < SETS; s++) {
        int nrec = 1 + (int)(th_rand_u64(rng) % MAXREC), kind[MAXREC];
        size_t nn[MAXREC];
        uff_55 m[MAXREC];
        mem mm;
        open_mem(&mm);
        ema_error err;
        ema_status st = EMA_OK;
        for (int k = 0; k < nrec && !st; k++) {
            kind[k] = (int)(th_rand_u64(rng) % 3); /* 0: 2411, 1: 15, 2: 55 */
            nn[k] = 1 + th_rand_u64(rng) % MAXN;
            for (size_t j = 0; j < nn[k]; j++) {
                uff_node *n = &node[k][j];
                n->label = (int)(th_rand_u64(rng) % 1000000);
                n->def_cs = (int)(th_rand_u64(rng) % 3);
                n->disp_cs = (int)(th_rand_u64(rng) % 3);
                n->color = (int)(th_rand_u64(rng) % 16);
                n->x = th_rand_normal(rng) * pow(10.0, -(double)(th_rand_u64(rng) % 6));
                n->y = th_rand_normal(rng);
                n->z = -th_rand_uniform(rng);
                lab[k][j] = n->label;
            }
            if (kind[k] == 0)
                st = uff_write_2411(mm.fp, "mem", node[k], nn[k], &err);
            else if (kind[k] == 1)
                st = uff_write_15(mm.fp, "mem", node[k], nn[k], &err);
            else {
                static const int types[4] = {2, 4, 5, 6};
                uff_55_init(&m[k]);
                m[k].data_type = types[th_rand_u64(rng) % 4];
                m[k].analysis_type = m[k].data_type == 2 || m[k].data_type == 4
                                         ? UFF_ANALYSIS_NORMAL_MODE
                                         : UFF_ANALYSIS_COMPLEX_MODE;
                m[k].ndv = 1 + (int)(th_rand_u64(rng) % UFF_55_MAX_NDV);
                m[k].data_char = m[k].ndv == 6 ? 3 : 2;
                m[k].mode_number = (int)(th_rand_u64(rng) % 50);
                uff_55_set_pole(&m[k], 1.0 + 500.0 * th_rand_uniform(rng), th_rand_uniform(rng));
                m[k].modal_mass = th_rand_uniform(rng);
                m[k].nnode = (long)nn[k];
                m[k].node = lab[k];
                int cplx = m[k].analysis_type == UFF_ANALYSIS_COMPLEX_MODE;
                for (size_t j = 0; j < nn[k] * (size_t)m[k].ndv; j++)
                    val[k][j] = th_rand_normal(rng) + (cplx ? I * th_rand_normal(rng) : 0.0);
                m[k].value = val[k];
                st = uff_write_55(mm.fp, "mem", &m[k], &err);
            }
        }
        close_mem(&mm);
        uff_file *f = NULL;
        if (!st)
            st = uff_read_buffer("mem", mm.text, mm.len, &f, &err);
        int ok = st == EMA_OK && uff_count(f) == (size_t)nrec;
        for (int k = 0; ok && k < nrec; k++) {
            if (kind[k] < 2) {
                const uff_nodes *ns = uff_get_nodes(f, (size_t)k);
                double rel = kind[k] == 0 ? 0.0 : 5e-6;
                ok = ns && ns->dataset == (kind[k] ? 15 : 2411) && (size_t)ns->nnode == nn[k];
                for (size_t j = 0; ok && j < nn[k]; j++) {
                    const uff_node *a = &node[k][j], *b = &ns->node[j];
                    ok = a->label == b->label && a->def_cs == b->def_cs &&
                         a->disp_cs == b->disp_cs && a->color == b->color &&
                         close_rel(a->x, b->x, rel) && close_rel(a->y, b->y, rel) &&
                         close_rel(a->z, b->z, rel);
                }
            } else {
                const uff_55 *b = uff_get_55(f, (size_t)k);
                double rel = m[k].data_type == 4 || m[k].data_type == 6 ? 1e-12 : 5e-6;
                ok = b && b->data_type == m[k].data_type && b->ndv == m[k].ndv &&
                     b->nnode == m[k].nnode && b->mode_number == m[k].mode_number &&
                     b->analysis_type == m[k].analysis_type;
                for (long j = 0; ok && j < b->nnode * b->ndv; j++)
                    ok = b->node[j / b->ndv] == lab[k][j / b->ndv] &&
                         close_rel(creal(b->value[j]), creal(val[k][j]), rel) &&
                         close_rel(cimag(b->value[j]), cimag(val[k][j]), rel);
                if (ok && b->analysis_type == UFF_ANALYSIS_COMPLEX_MODE)
                    ok = close_rel(creal(b->eigenvalue), creal(m[k].eigenvalue), rel) &&
                         close_rel(cimag(b->eigenvalue), cimag(m[k].eigenvalue), rel);
                else if (ok)
                    ok = close_rel(b->frequency_hz, m[k].frequency_hz, rel) &&
                         close_rel(b->damping_ratio, m[k].damping_ratio, rel) &&
                         close_rel(b->modal_mass, m[k].modal_mass, rel);
            }
        }
        if (!ok) {
            failures++;
            printf("      set %d of %d datasets: %s\n", s, nrec, st ? err.message : "mismatch");
        }
        uff_file_free(f);
        free(mm.text);
    }
    CHECK(failures == 0, "%d random files of 2411, 15 and 55 datasets (1-6 values per node, all "
                         "data types) round-trip: %d failed", SETS, failures);
}

/* ---- property: Fortran number spellings read as strtod reads the C form ---- */

static void test_number_spellings(uint64_t *rng)
{
    enum { N = 3000 };
    static char text[N * 26 + 2048];
    static double want[N];
    int n = snprintf(text, sizeof text,
                     "    -1\n    58\nspellings\nNONE\nNONE\nNONE\nNONE\n"
                     "    1         0    0         0 NONE               1   3 NONE               0   3\n"
                     "         4%10d         1  0.00000E+00  1.00000E+00  0.00000E+00\n"
                     "        17    0    0    0 NONE                 NONE\n"
                     "         0    0    0    0 NONE                 NONE\n"
                     "         0    0    0    0 NONE                 NONE\n"
                     "         0    0    0    0 NONE                 NONE\n",
                     N);
    static const char letters[] = "EeDd";
    int col = 0;
    for (int k = 0; k < N; k++) {
        /* Half the exponents where the reader's fast path applies, half anywhere. */
        int ex10 = th_rand_u64(rng) % 2 ? (int)(th_rand_u64(rng) % 51) - 25
                                         : (int)(th_rand_u64(rng) % 601) - 300;
        double v = th_rand_normal(rng) * pow(10.0, ex10);
        /* 5 to 13 significant digits fit E20 columns (touching at 13 with a
         * sign and a 3-digit exponent); 17 digits do not and go on a line
         * of their own. */
        int longform = th_rand_u64(rng) % 5 == 0;
        int prec = longform ? 16 : 4 + (int)(th_rand_u64(rng) % 9);
        char canon[40], mant[24], spelled[80];
        snprintf(canon, sizeof canon, "%.*E", prec, v);
        want[k] = strtod(canon, NULL); /* the reference: C's own reading */
        char *e = strchr(canon, 'E');
        int ex = atoi(e + 1);
        snprintf(mant, sizeof mant, "%.*s", (int)(e - canon), canon);
        int style = (int)(th_rand_u64(rng) % 4);
        if (style == 3 && abs(ex) >= 100) /* Fortran drops the letter for 3-digit exponents */
            snprintf(spelled, sizeof spelled, "%s%+04d", mant, ex);
        else if (style >= 2)
            snprintf(spelled, sizeof spelled, "%s%c%+04d", mant, letters[th_rand_u64(rng) % 4], ex);
        else
            snprintf(spelled, sizeof spelled, "%s%c%+03d", mant, letters[th_rand_u64(rng) % 4], ex);
        if (longform) {
            n += snprintf(text + n, sizeof text - (size_t)n, "%s%s\n", col ? "\n" : "", spelled);
            col = 0;
        } else {
            n += snprintf(text + n, sizeof text - (size_t)n, "%20s%s", spelled, col == 3 ? "\n" : "");
            col = (col + 1) % 4;
        }
    }
    n += snprintf(text + n, sizeof text - (size_t)n, "\n    -1\n");
    uff_file *f = NULL;
    ema_error err;
    ema_status st = uff_read_buffer("spellings", text, (size_t)n, &f, &err);
    const uff_58 *r = uff_get_58(f, 0);
    int bad = -1;
    for (int k = 0; r && k < N && bad < 0; k++)
        if (creal(r->y[k]) != want[k])
            bad = k;
    CHECK(st == EMA_OK && r && r->num_pts == N && bad < 0,
          "%d random values, 5-13 and 17 digits, E/e/D/d, 2- and 3-digit exponents, Fortran's letterless "
          "form, 1e-300..1e300: read exactly as strtod reads the C form (%s)",
          N, st ? err.message : bad < 0 ? "ok" : "mismatch");
    if (r && bad >= 0)
        printf("      value %d: expected %.17g, read %.17g\n", bad, want[bad], creal(r->y[bad]));
    uff_file_free(f);
}

/* ---- the UTF-8 validator against a reference encoder ---- */

/* The obvious encoder of one code point; returns its length. */
static int ref_utf8(unsigned cp, unsigned char *b)
{
    if (cp < 0x80) {
        b[0] = (unsigned char)cp;
        return 1;
    }
    if (cp < 0x800) {
        b[0] = (unsigned char)(0xC0 | cp >> 6);
        b[1] = (unsigned char)(0x80 | (cp & 0x3F));
        return 2;
    }
    if (cp < 0x10000) {
        b[0] = (unsigned char)(0xE0 | cp >> 12);
        b[1] = (unsigned char)(0x80 | ((cp >> 6) & 0x3F));
        b[2] = (unsigned char)(0x80 | (cp & 0x3F));
        return 3;
    }
    b[0] = (unsigned char)(0xF0 | cp >> 18);
    b[1] = (unsigned char)(0x80 | ((cp >> 12) & 0x3F));
    b[2] = (unsigned char)(0x80 | ((cp >> 6) & 0x3F));
    b[3] = (unsigned char)(0x80 | (cp & 0x3F));
    return 4;
}

static void test_utf8(uint64_t *rng)
{
    int bad = 0;
    unsigned char b[4];
    for (unsigned cp = 0; cp <= 0x10FFFF; cp++) {
        if (cp >= 0xD800 && cp <= 0xDFFF)
            continue;
        int n = ref_utf8(cp, b);
        bad += uff_utf8_seq(b, (size_t)n) != (size_t)n || (n > 1 && uff_utf8_seq(b, (size_t)n - 1));
    }
    CHECK(bad == 0, "every code point's encoding is accepted whole, and refused cut short (%d bad)",
          bad);
    /* Random bytes: accepted exactly when they are some code point's encoding. */
    bad = 0;
    for (int k = 0; k < 200000; k++) {
        uint64_t u = th_rand_u64(rng);
        unsigned char r[4] = {(unsigned char)(0x80 | u), (unsigned char)(u >> 8),
                              (unsigned char)(u >> 16), (unsigned char)(u >> 24)};
        if (k % 2)
            for (int q = 1; q < 4; q++)
                r[q] = (unsigned char)(0x80 | (r[q] & 0x3F)); /* mostly continuation bytes */
        size_t len = uff_utf8_seq(r, 4);
        int is_code = 0;
        for (int n = 2; n <= 4 && !is_code; n++) {
            /* Decode n bytes the naive way and see whether encoding gives them back. */
            unsigned cp = r[0] & (0x7F >> n);
            for (int q = 1; q < n; q++)
                cp = cp << 6 | (r[q] & 0x3F);
            unsigned char e[4];
            if (cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF) && ref_utf8(cp, e) == n &&
                !memcmp(e, r, (size_t)n))
                is_code = n;
        }
        bad += len != (size_t)is_code;
    }
    CHECK(bad == 0, "200000 random byte strings: accepted exactly when they encode a code point "
                    "(%d disagree)", bad);
}

/* ---- the fuzz corpus, replayed ---- */

static void test_corpus(void)
{
    const char *dir = "tests/fuzz/corpus_uff";
    DIR *d = opendir(dir);
    CHECK(d != NULL, "fuzz corpus folder %s exists (run from the repository root)", dir);
    if (!d)
        return;
    int files = 0, bad = 0, parsed = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char path[EMA_PATH_MAX];
        ema_error err;
        if (ema_path_join(path, sizeof path, dir, e->d_name, &err))
            continue;
        FILE *fp = fopen(path, "rb");
        if (!fp)
            continue;
        static unsigned char buf[1 << 20];
        size_t n = fread(buf, 1, sizeof buf, fp);
        fclose(fp);
        /* An exact-size copy, so a read past the end shows under ASan. */
        unsigned char *copy = malloc(n ? n : 1);
        memcpy(copy, buf, n);
        uff_file *f = NULL;
        ema_status st = uff_read_buffer(path, copy, n, &f, &err);
        files++;
        if (st == EMA_OK)
            parsed++;
        else if (st != EMA_EFORMAT || err.line < 1 || strcmp(err.file, path) || f != NULL) {
            bad++;
            printf("      %s: status %d, line %ld\n", path, st, err.line);
        }
        uff_file_free(f);
        free(copy);
    }
    closedir(d);
    CHECK(files > 0 && bad == 0,
          "fuzz corpus replayed: %d files, %d parsed, the rest EMA_EFORMAT with file and line", files,
          parsed);
}

int main(void)
{
    uint64_t rng = th_seed("test_uff", 20261213);
    if (!mkdtemp(tmpdir)) {
        printf("cannot create %s\n", tmpdir);
        return 1;
    }
    test_roundtrips(&rng);
    test_ascii_binary_ascii(&rng);
    test_roundtrip_geometry(&rng);
    test_fixtures(&rng);
    test_bad_inputs();
    test_writer_refusals(&rng);
    test_random_sets(&rng);
    test_random_geometry(&rng);
    test_number_spellings(&rng);
    test_utf8(&rng);
    {
        uff_file *f = NULL;
        ema_error err;
        char path[EMA_PATH_MAX];
        ema_path_join(path, sizeof path, tmpdir, "absent.uff", &err);
        ema_status st = uff_read_file(path, &f, &err);
        CHECK(st == EMA_EIO && f == NULL && !strcmp(err.file, path),
              "a missing file: EMA_EIO naming it (%s)", err.message);
    }
    test_corpus();
    rmdir(tmpdir);
    return th_done();
}
