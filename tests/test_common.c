/* test_common.c - the shared error type, atomic outputs, MAC, HTML escaping
 * and the growing text of the stdout tables. */
#include <complex.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <wchar.h>

#include "atomic_file.h"
#include "ema_error.h"
#include "ema_html.h"
#include "ema_mac.h"
#include "ema_text.h"
#include "harness.h"
#include "json_out.h"

static int exists(const char *p)
{
    struct stat sb;
    return stat(p, &sb) == 0;
}

/* MAC by the definition, in real arithmetic on separate parts: the slow,
 * obvious reference for ema_wmac. */
static double mac_reference(const double complex *a, const double complex *b, const double *w,
                            int n)
{
    double re = 0, im = 0, aa = 0, bb = 0;
    for (int i = 0; i < n; i++) {
        double wi = w ? w[i] : 1, ar = creal(a[i]), ai = cimag(a[i]), br = creal(b[i]),
               bi = cimag(b[i]);
        re += wi * (ar * br + ai * bi); /* conj(a) b */
        im += wi * (ar * bi - ai * br);
        aa += wi * (ar * ar + ai * ai);
        bb += wi * (br * br + bi * bi);
    }
    return (re * re + im * im) / (aa * bb);
}

static void test_mac(uint64_t *rng)
{
    enum { N = 17 };
    double complex a[N], b[N], c[N];
    double w[N];
    for (int trial = 0; trial < 20; trial++) {
        double complex s = th_rand_normal(rng) + I * th_rand_normal(rng);
        for (int i = 0; i < N; i++) {
            a[i] = th_rand_normal(rng) + I * th_rand_normal(rng);
            b[i] = th_rand_normal(rng) + I * th_rand_normal(rng);
            c[i] = s * a[i];
            w[i] = th_rand_uniform(rng);
        }
        CHECK_CLOSE(ema_mac(a, b, N), mac_reference(a, b, NULL, N), 1e-13,
                    "MAC against the definition (trial %d)", trial);
        CHECK_CLOSE(ema_wmac(a, b, w, N), mac_reference(a, b, w, N), 1e-13,
                    "weighted MAC against the definition (trial %d)", trial);
        CHECK_CLOSE(ema_mac(a, c, N), 1.0, 1e-13, "MAC of a complex multiple is 1 (trial %d)",
                    trial);
        CHECK(ema_wmac(a, c, w, N) <= 1.0, "weighted MAC never above 1 (trial %d)", trial);
        double re = 0, im = 0;
        for (int i = 0; i < N; i++) {
            re += w[i] * (creal(a[i]) * creal(b[i]) + cimag(a[i]) * cimag(b[i]));
            im += w[i] * (creal(a[i]) * cimag(b[i]) - cimag(a[i]) * creal(b[i]));
        }
        double complex d = ema_wdot(a, b, w, N);
        CHECK(fabs(creal(d) - re) < 1e-12 && fabs(cimag(d) - im) < 1e-12,
              "weighted inner product a^H W b against real arithmetic (trial %d)", trial);
        CHECK(ema_mac(a, b, N) == ema_mac(b, a, N) || fabs(ema_mac(a, b, N) - ema_mac(b, a, N)) < 1e-15,
              "MAC is symmetric (trial %d)", trial);
    }
    double complex z[N] = {0};
    CHECK(ema_mac(a, z, N) == 0 && ema_mac(z, z, N) == 0, "MAC with a zero vector is 0, not NaN");
}

static void test_html(void)
{
    char buf[256] = {0};
    FILE *fp = fmemopen(buf, sizeof buf - 1, "w");
    CHECK(fp && ema_html_escape(fp, "a<b> & \"c\" 'd'") == 0, "escape writes");
    CHECK(fp && ema_html_escape(fp, NULL) == 0, "NULL text writes nothing");
    if (fp)
        fclose(fp);
    CHECK(!strcmp(buf, "a&lt;b&gt; &amp; &quot;c&quot; 'd'"), "escaped: %s", buf);
    FILE *full = fopen("/dev/full", "w");
    if (full) {
        setvbuf(full, NULL, _IONBF, 0);
        CHECK(ema_html_escape(full, "x&y") == EOF, "a failed write is reported");
        fclose(full);
    } else {
        TH_SKIP("/dev/full is not available");
    }
}

/* ema_text against the same pieces written into a fixed buffer with
 * snprintf, across many reallocations; an empty text; a failed append. */
static void test_text(void)
{
    static char want[16384];
    size_t n = 0;
    ema_text t = {0};
    for (int i = 0; i < 2000; i++) {
        ema_text_add(&t, "%d:%s,", i, i % 7 ? "x" : "seven");
        n += (size_t)snprintf(want + n, sizeof want - n, "%d:%s,", i, i % 7 ? "x" : "seven");
    }
    char *got = NULL;
    ema_error err;
    CHECK(ema_text_finish(&t, &got, "the test", &err) == EMA_OK && got && strlen(got) == n &&
              !strcmp(got, want) && !t.s,
          "2000 appends give the text snprintf gives (%zu bytes)", n);
    free(got);
    CHECK(ema_text_finish(&t, &got, "the test", &err) == EMA_OK && got && !*got,
          "a text with nothing appended is \"\", not NULL");
    free(got);
    /* a wide character the C locale cannot write: the C library refuses the
       conversion, which must mark the text */
    char probe[8];
    if (snprintf(probe, sizeof probe, "%lc", (wint_t)0x20ac) >= 0) {
        TH_SKIP("this C library writes U+20AC in the C locale: no failing append to try");
        return;
    }
    ema_text_add(&t, "before ");
    ema_text_add(&t, "%lc", (wint_t)0x20ac);
    ema_text_add(&t, "after");
    got = (char *)1;
    ema_status st = ema_text_finish(&t, &got, "the test", &err);
    CHECK(st == EMA_ENOMEM && !got && strstr(err.message, "the test") && !t.s && !t.failed,
          "a failed append fails the text, named (%s), and leaves it empty", err.message);
}

int main(void)
{
    uint64_t rng = th_seed("test_common", 1);
    test_mac(&rng);
    test_html();
    test_text();
    for (int c = 0; c < EMA_NCODES; c++)
        CHECK(strcmp(ema_strerror((ema_status)c), "unknown error code") != 0,
              "code %d has a message: %s", c, ema_strerror((ema_status)c));
    CHECK(!strcmp(ema_strerror((ema_status)999), "unknown error code"), "out-of-range code");

    ema_error err;
    char buf[512];
    ema_error_set(&err, EMA_EFORMAT, "a.ini", 7, "missing key '%s'", "rate");
    CHECK(!strcmp(ema_error_format(&err, buf, sizeof buf), "a.ini:7: missing key 'rate'"),
          "file:line: message format (%s)", buf);
    ema_error_set(&err, EMA_EIO, "b.flac", 0, "cannot open");
    CHECK(!strcmp(ema_error_format(&err, buf, sizeof buf), "b.flac: cannot open"),
          "file: message format without line");
    CHECK(ema_error_set(NULL, EMA_EDATA, NULL, 0, "x") == EMA_EDATA, "NULL error is allowed");
    ema_error local;
    ema_error_set(&local, EMA_EIO, "old", 3, "stale");
    ema_error *e = ema_error_use(NULL, &local);
    CHECK(e == &local && local.code == EMA_OK && !local.file[0] && !local.message[0],
          "ema_error_use without an error gives the local one, cleared");
    e = ema_error_use(&err, &local);
    CHECK(e == &err && err.code == EMA_OK && !err.message[0], "... and the caller's, cleared");
    int obj;
    CHECK(ema_created(&obj, e) == EMA_OK, "a constructor that gave an object: EMA_OK");
    ema_error_set(e, EMA_EFORMAT, "m.json", 0, "bad key");
    CHECK(ema_created(NULL, e) == EMA_EFORMAT && !strcmp(e->message, "bad key"),
          "a constructor that failed saying why: its code and message kept");
    ema_error_clear(e);
    CHECK(ema_created(NULL, e) == EMA_ENOMEM && e->code == EMA_ENOMEM &&
              strstr(e->message, "out of memory"),
          "a constructor that failed silently: out of memory, set in the error");

    char dir[] = "/tmp/ema_test_common_XXXXXX";
    CHECK(mkdtemp(dir) != NULL, "temporary folder");
    char path[EMA_PATH_MAX], sub[EMA_PATH_MAX];
    ema_path_join(path, sizeof path, dir, "out.txt", &err);
    ema_path_join(sub, sizeof sub, dir, "a/b/c", &err);
    CHECK(ema_mkdir_p(sub, &err) == EMA_OK && exists(sub), "mkdir -p");

    ema_atomic_file af;
    CHECK(ema_atomic_open(&af, path, &err) == EMA_OK, "atomic open");
    fputs("half", af.fp);
    CHECK(!exists(path), "nothing under the final name before commit");
    ema_atomic_abort(&af);
    CHECK(!exists(path) && !exists(af.tmp_path), "abort leaves nothing");

    /* a temporary left by a killed writer (a pid that cannot be alive) goes */
    char stale[EMA_PATH_MAX];
    snprintf(stale, sizeof stale, "%s/.out.txt.tmp.999999999", dir);
    FILE *sf = fopen(stale, "w");
    if (sf)
        fclose(sf);
    CHECK(ema_atomic_open(&af, path, &err) == EMA_OK, "atomic open again");
    CHECK(!exists(stale), "a dead writer's temporary is removed");
    fputs("whole\n", af.fp);
    CHECK(ema_atomic_commit(&af, &err) == EMA_OK && exists(path), "commit renames into place");

    ema_atomic_file two[2];
    char p1[EMA_PATH_MAX], p2[EMA_PATH_MAX];
    ema_path_join(p1, sizeof p1, dir, "one.txt", &err);
    ema_path_join(p2, sizeof p2, dir, "two.txt", &err);
    ema_atomic_open(&two[0], p1, &err);
    ema_atomic_open(&two[1], p2, &err);
    fputs("1", two[0].fp);
    fputs("2", two[1].fp);
    CHECK(ema_atomic_commit_all(two, 2, &err) == EMA_OK && exists(p1) && exists(p2),
          "group commit writes all");

    char ro[EMA_PATH_MAX], rofile[EMA_PATH_MAX];
    ema_path_join(ro, sizeof ro, dir, "ro", &err);
    mkdir(ro, 0555);
    ema_path_join(rofile, sizeof rofile, ro, "x.json", &err);
    if (geteuid() != 0) {
        CHECK(ema_atomic_open(&af, rofile, &err) == EMA_EIO && strstr(err.file, "x.json"),
              "read-only folder is an I/O error naming the file");
    }

    ema_json_guard g = {0};
    json_t *root = json_object();
    json_object_set_new(root, "ok", ema_jreal(&g, "ok", 1.5));
    json_object_set_new(root, "bad", ema_jreal(&g, "modes[0].damping", NAN));
    char jpath[EMA_PATH_MAX];
    ema_path_join(jpath, sizeof jpath, dir, "x.json", &err);
    CHECK(ema_json_write(root, &g, jpath, &err) == EMA_ENUMERIC && !exists(jpath) &&
              strstr(err.message, "modes[0].damping"),
          "non-finite JSON value refused, named, nothing written (%s)", err.message);
    json_decref(root);
    root = json_pack("{s:f}", "x", 2.0);
    ema_json_guard g2 = {0};
    CHECK(ema_json_write(root, &g2, jpath, &err) == EMA_OK, "finite JSON written");
    json_decref(root);
    json_t *back = ema_json_read(jpath, &err);
    CHECK(back && json_real_value(json_object_get(back, "x")) == 2.0, "JSON reads back");
    json_decref(back);

    /* a value that could not be built (NULL, as a failed allocation gives)
     * or added is remembered, and the file is refused, not written short */
    char jpath2[EMA_PATH_MAX];
    ema_path_join(jpath2, sizeof jpath2, dir, "y.json", &err);
    ema_json_guard g3 = {0};
    root = json_object();
    json_t *arr = json_array();
    ema_jset(&g3, root, "fine", json_integer(1));
    ema_jappend(&g3, arr, "points", json_integer(2));
    ema_jset(&g3, root, "points", arr);
    CHECK(g3.unbuilt == 0 && json_array_size(json_object_get(root, "points")) == 1,
          "ema_jset / ema_jappend add what they are given");
    ema_jset(&g3, root, "modes", NULL);
    ema_jappend(&g3, arr, "points", NULL);
    ema_jset(&g3, NULL, "orphan", json_string("released, not leaked"));
    CHECK(g3.unbuilt == 3 && !strcmp(g3.first_unbuilt, "modes"),
          "every failed insertion is counted, the first key kept (%d, %s)", g3.unbuilt,
          g3.first_unbuilt);
    CHECK(ema_json_write(root, &g3, jpath2, &err) == EMA_ENOMEM && !exists(jpath2) &&
              strstr(err.message, "modes") && strstr(err.file, "y.json"),
          "a tree missing a value is refused naming file and key, nothing written (%s)",
          err.message);
    json_decref(root);
    ema_json_guard g4 = {0};
    CHECK(ema_json_write(NULL, &g4, jpath2, &err) == EMA_ENOMEM && !exists(jpath2),
          "a NULL root (json_object failed) is refused");
    FILE *fp = fopen(jpath, "w");
    fputs("{\n \"x\": [1,\n", fp);
    fclose(fp);
    CHECK(!ema_json_read(jpath, &err) && err.code == EMA_EFORMAT && err.line > 0,
          "truncated JSON reported with a line (%ld)", err.line);

    char cmd[EMA_PATH_MAX + 16];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    CHECK(system(cmd) == 0, "clean up");
    return th_done();
}
