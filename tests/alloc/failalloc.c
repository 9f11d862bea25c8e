/* failalloc.c - allocation-failure injection for a test build of ema.
 *
 * Linked into build-asan/ema-failalloc with -Wl,--wrap=SYMBOL for every allocating
 * call ema's own code makes (the C allocator, strdup, fopen, opendir,
 * open_memstream, fftw's allocator and planners, GSL's allocators,
 * libsndfile's sf_open), and installed as jansson's allocator, so each of
 * them goes through one counter.  EMA_FAIL_ALLOC=n makes the n-th call fail
 * the way the real one reports running out of memory (NULL, errno ENOMEM);
 * every other call goes through.  EMA_ALLOC_COUNT=FILE writes the number of
 * calls made to FILE at exit, which is how tests/alloc/run.sh learns how
 * many failure points a stage has.
 *
 * A call is also known by its call stack (the innermost EMA_ALLOC_DEPTH,
 * default 4, return addresses inside the ema binary, linked without PIE so
 * they are the same in every run): the
 * count file lists every distinct stack after the total, in the order met,
 * and EMA_FAIL_STACK=HASH fails the first call made from that stack.  A
 * stage that allocates in loops makes tens of thousands of calls from a few
 * hundred stacks; failing each stack once reaches every error path its
 * allocations have, in the time failing every call would take for a few.
 * EMA_ALLOC_TRACE=1 prints the stack of the failed call on stderr.  Allocations inside the libraries
 * themselves (fftw's and GSL's internals, libsndfile's decoders, LAPACK)
 * are out of reach of --wrap and are not counted.
 */
#include <dirent.h>
#include <errno.h>
#include <execinfo.h>
#include <stdint.h>
#include <fftw3.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_qrng.h>
#include <gsl/gsl_rng.h>
#include <gsl/gsl_vector.h>
#include <jansson.h>
#include <pthread.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static long fail_at = -1;      /* the call to fail, 1-based; -1: none */
static long calls;             /* calls counted so far */
static const char *count_file; /* where the count goes at exit */
static uint64_t fail_stack;    /* the stack to fail once; 0: none */
static int depth = 4;          /* executable frames that make a stack (EMA_ALLOC_DEPTH) */
static int stack_failed;

/* the distinct stacks met, for the count file */
enum { MAX_STACKS = 1 << 16 };
static uint64_t stacks[MAX_STACKS];
static int nstack;
static pthread_mutex_t stack_lock = PTHREAD_MUTEX_INITIALIZER;
extern char __executable_start, etext;

/* FNV-1a over the return addresses inside the executable. */
static uint64_t stack_hash(void)
{
    void *bt[48];
    int n = backtrace(bt, 48);
    uint64_t h = 1469598103934665603ULL;
    for (int i = 2, used = 0; i < n && used < depth; i++) {
        uintptr_t a = (uintptr_t)bt[i];
        if (a < (uintptr_t)&__executable_start || a >= (uintptr_t)&etext)
            continue;
        used++;
        for (int b = 0; b < 8; b++) {
            h ^= (a >> (8 * b)) & 0xff;
            h *= 1099511628211ULL;
        }
    }
    return h ? h : 1;
}

static void note_stack(uint64_t h)
{
    for (int i = nstack - 1; i >= 0; i--)
        if (stacks[i] == h)
            return;
    if (nstack < MAX_STACKS)
        stacks[nstack++] = h;
}

/* 1 when this call is the one to fail. */
static int fail_now(void)
{
    long n = __atomic_add_fetch(&calls, 1, __ATOMIC_RELAXED);
    if (n == fail_at) {
        errno = ENOMEM;
        return 1;
    }
    if (count_file || fail_stack) {
        uint64_t h = stack_hash();
        int fail = 0;
        pthread_mutex_lock(&stack_lock);
        if (count_file)
            note_stack(h);
        if (fail_stack && h == fail_stack && !stack_failed)
            fail = stack_failed = 1;
        pthread_mutex_unlock(&stack_lock);
        if (fail) {
            if (getenv("EMA_ALLOC_TRACE")) {
                /* where it failed, for a person replaying one case */
                void *bt[48];
                backtrace_symbols_fd(bt, backtrace(bt, 48), 2);
            }
            errno = ENOMEM;
            return 1;
        }
    }
    return 0;
}

void *__real_malloc(size_t n);
void *__real_calloc(size_t k, size_t n);
void *__real_realloc(void *p, size_t n);
char *__real_strdup(const char *s);
FILE *__real_fopen(const char *path, const char *mode);
DIR *__real_opendir(const char *path);
FILE *__real_open_memstream(char **buf, size_t *n);
void *__real_fftw_malloc(size_t n);
fftw_plan __real_fftw_plan_dft_r2c_1d(int n, double *in, fftw_complex *out, unsigned flags);
fftw_plan __real_fftw_plan_dft_c2r_1d(int n, fftw_complex *in, double *out, unsigned flags);
gsl_vector *__real_gsl_vector_alloc(size_t n);
gsl_matrix *__real_gsl_matrix_alloc(size_t n1, size_t n2);
gsl_multifit_nlinear_workspace *
__real_gsl_multifit_nlinear_alloc(const gsl_multifit_nlinear_type *T,
                                  const gsl_multifit_nlinear_parameters *params, size_t n,
                                  size_t p);
gsl_qrng *__real_gsl_qrng_alloc(const gsl_qrng_type *T, unsigned int d);
gsl_rng *__real_gsl_rng_alloc(const gsl_rng_type *T);
SNDFILE *__real_sf_open(const char *path, int mode, SF_INFO *info);

/* The prototypes the wrappers need (-Wmissing-prototypes). */
void *__wrap_malloc(size_t n);
void *__wrap_calloc(size_t k, size_t n);
void *__wrap_realloc(void *p, size_t n);
char *__wrap_strdup(const char *s);
FILE *__wrap_fopen(const char *path, const char *mode);
DIR *__wrap_opendir(const char *path);
FILE *__wrap_open_memstream(char **buf, size_t *n);
void *__wrap_fftw_malloc(size_t n);
fftw_plan __wrap_fftw_plan_dft_r2c_1d(int n, double *in, fftw_complex *out, unsigned flags);
fftw_plan __wrap_fftw_plan_dft_c2r_1d(int n, fftw_complex *in, double *out, unsigned flags);
gsl_vector *__wrap_gsl_vector_alloc(size_t n);
gsl_matrix *__wrap_gsl_matrix_alloc(size_t n1, size_t n2);
gsl_multifit_nlinear_workspace *
__wrap_gsl_multifit_nlinear_alloc(const gsl_multifit_nlinear_type *T,
                                  const gsl_multifit_nlinear_parameters *params, size_t n,
                                  size_t p);
gsl_qrng *__wrap_gsl_qrng_alloc(const gsl_qrng_type *T, unsigned int d);
gsl_rng *__wrap_gsl_rng_alloc(const gsl_rng_type *T);
SNDFILE *__wrap_sf_open(const char *path, int mode, SF_INFO *info);

void *__wrap_malloc(size_t n) { return fail_now() ? NULL : __real_malloc(n); }
void *__wrap_calloc(size_t k, size_t n) { return fail_now() ? NULL : __real_calloc(k, n); }
void *__wrap_realloc(void *p, size_t n) { return fail_now() ? NULL : __real_realloc(p, n); }
char *__wrap_strdup(const char *s) { return fail_now() ? NULL : __real_strdup(s); }
FILE *__wrap_fopen(const char *path, const char *mode)
{
    return fail_now() ? NULL : __real_fopen(path, mode);
}
DIR *__wrap_opendir(const char *path) { return fail_now() ? NULL : __real_opendir(path); }
FILE *__wrap_open_memstream(char **buf, size_t *n)
{
    return fail_now() ? NULL : __real_open_memstream(buf, n);
}
void *__wrap_fftw_malloc(size_t n) { return fail_now() ? NULL : __real_fftw_malloc(n); }
fftw_plan __wrap_fftw_plan_dft_r2c_1d(int n, double *in, fftw_complex *out, unsigned flags)
{
    return fail_now() ? NULL : __real_fftw_plan_dft_r2c_1d(n, in, out, flags);
}
fftw_plan __wrap_fftw_plan_dft_c2r_1d(int n, fftw_complex *in, double *out, unsigned flags)
{
    return fail_now() ? NULL : __real_fftw_plan_dft_c2r_1d(n, in, out, flags);
}
gsl_vector *__wrap_gsl_vector_alloc(size_t n)
{
    return fail_now() ? NULL : __real_gsl_vector_alloc(n);
}
gsl_matrix *__wrap_gsl_matrix_alloc(size_t n1, size_t n2)
{
    return fail_now() ? NULL : __real_gsl_matrix_alloc(n1, n2);
}
gsl_multifit_nlinear_workspace *
__wrap_gsl_multifit_nlinear_alloc(const gsl_multifit_nlinear_type *T,
                                  const gsl_multifit_nlinear_parameters *params, size_t n,
                                  size_t p)
{
    return fail_now() ? NULL : __real_gsl_multifit_nlinear_alloc(T, params, n, p);
}
gsl_qrng *__wrap_gsl_qrng_alloc(const gsl_qrng_type *T, unsigned int d)
{
    return fail_now() ? NULL : __real_gsl_qrng_alloc(T, d);
}
gsl_rng *__wrap_gsl_rng_alloc(const gsl_rng_type *T)
{
    return fail_now() ? NULL : __real_gsl_rng_alloc(T);
}
SNDFILE *__wrap_sf_open(const char *path, int mode, SF_INFO *info)
{
    return fail_now() ? NULL : __real_sf_open(path, mode, info);
}

/* jansson's allocator: the same counter */
static void *json_counted_malloc(size_t n) { return fail_now() ? NULL : __real_malloc(n); }

static void write_count(void)
{
    if (!count_file)
        return;
    FILE *fp = __real_fopen(count_file, "w");
    if (fp) {
        fprintf(fp, "%ld\n", __atomic_load_n(&calls, __ATOMIC_RELAXED));
        for (int i = 0; i < nstack; i++)
            fprintf(fp, "%016llx\n", (unsigned long long)stacks[i]);
        fclose(fp);
    }
}

__attribute__((constructor)) static void failalloc_init(void)
{
    const char *e = getenv("EMA_FAIL_ALLOC");
    if (e && *e)
        fail_at = strtol(e, NULL, 10);
    count_file = getenv("EMA_ALLOC_COUNT");
    e = getenv("EMA_ALLOC_DEPTH");
    if (e && *e)
        depth = atoi(e);
    e = getenv("EMA_FAIL_STACK");
    if (e && *e)
        fail_stack = strtoull(e, NULL, 16);
    void *bt[4];
    backtrace(bt, 4); /* loads libgcc's unwinder now, not inside a failing call */
    json_set_alloc_funcs(json_counted_malloc, free);
    atexit(write_count);
}
