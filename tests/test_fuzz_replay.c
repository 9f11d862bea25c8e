/* test_fuzz_replay.c - every file of every fuzz corpus (tests/fuzz/corpus_NAME/,
 * crash inputs included) through the same entry points as the libFuzzer
 * targets, built with the normal compiler so `make check` needs no clang.
 *
 * Each target file defines LLVMFuzzerTestOneInput; it is included here
 * under a distinct name.  A target signals a broken contract by abort(), so
 * each input runs in a child process: a crash, a non-zero exit or a hang
 * (alarm) fails that file and names it, and the other files still run.
 * EMA_SRC points at the source tree (default: the current folder).
 */
#include <dirent.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"

#define LLVMFuzzerTestOneInput replay_manifest
#include "fuzz/fuzz_manifest.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_points
#include "fuzz/fuzz_points.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_record
#include "fuzz/fuzz_record.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_model
#include "fuzz/fuzz_model.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_uff
#include "fuzz/fuzz_uff.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_modes_json
#include "fuzz/fuzz_modes_json.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_fit_json
#include "fuzz/fuzz_fit_json.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_diag_json
#include "fuzz/fuzz_diag_json.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput replay_acq_json
#include "fuzz/fuzz_acq_json.c"
#undef LLVMFuzzerTestOneInput

typedef int (*entry_fn)(const uint8_t *data, size_t size);

/* Under `make asan` each child's exit runs LeakSanitizer.  The one leak
 * known outside ema, libvorbis on a damaged Ogg header (finding R6, kept as
 * corpus_record/crash-leak-*), is suppressed the way tests/fuzz/lsan.supp
 * does for make fuzz; any leak in ema's own code still fails the file.
 * Without ASan nothing calls this hook. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:vorbis_info_init\nleak:libvorbis.so\n";
}

const char *__lsan_default_options(void);
const char *__lsan_default_options(void)
{
    return "print_suppressions=0";
}

typedef struct {
    const char *corpus; /* folder under tests/fuzz */
    entry_fn entry;
    int min_files;      /* the seeds committed with the target */
} target;

static const target targets[] = {
    {"corpus_manifest", replay_manifest, 10},
    {"corpus_points", replay_points, 8},
    {"corpus_record", replay_record, 10},
    {"corpus_model", replay_model, 8},
    {"corpus_uff_ds", replay_uff, 5},
    {"corpus_uff", replay_uff, 10},
    {"corpus_modes_json", replay_modes_json, 6},
    {"corpus_fit_json", replay_fit_json, 7},
    {"corpus_diag_json", replay_diag_json, 6},
    {"corpus_acq_json", replay_acq_json, 6},
};

enum { REPLAY_ALARM_S = 60, REPLAY_MAX_BYTES = 1 << 22 };

static uint8_t *slurp(const char *path, size_t *n)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NULL;
    uint8_t *buf = malloc(REPLAY_MAX_BYTES);
    *n = buf ? fread(buf, 1, REPLAY_MAX_BYTES, fp) : 0;
    fclose(fp);
    return buf;
}

/* Run one input in a child; 1 when it returned normally. */
static int replay_one(entry_fn entry, const char *path, char *why, size_t nwhy)
{
    size_t n = 0;
    uint8_t *data = slurp(path, &n);
    if (!data) {
        snprintf(why, nwhy, "cannot read");
        return 0;
    }
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
        alarm(REPLAY_ALARM_S);
        entry(data, n);
        /* the targets' scratch folders are removed by their atexit hooks */
        exit(0);
    }
    free(data);
    int st = 0;
    if (pid < 0 || waitpid(pid, &st, 0) != pid) {
        snprintf(why, nwhy, "fork/wait failed");
        return 0;
    }
    if (WIFSIGNALED(st)) {
        snprintf(why, nwhy, "killed by signal %d%s", WTERMSIG(st),
                 WTERMSIG(st) == SIGALRM ? " (hang)" : "");
        return 0;
    }
    if (WEXITSTATUS(st) != 0) {
        snprintf(why, nwhy, "exit %d", WEXITSTATUS(st));
        return 0;
    }
    return 1;
}

static void replay_corpus(const char *src, const target *t)
{
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/tests/fuzz/%s", src, t->corpus);
    DIR *d = opendir(dir);
    CHECK(d != NULL, "%s: corpus folder %s exists", t->corpus, dir);
    if (!d)
        return;
    int nfile = 0, nbad = 0, ncrash = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        char path[8200], why[128];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        nfile++;
        ncrash += !strncmp(e->d_name, "crash-", 6) || !strncmp(e->d_name, "timeout-", 8) ||
                  !strncmp(e->d_name, "leak-", 5);
        if (!replay_one(t->entry, path, why, sizeof why)) {
            nbad++;
            CHECK(0, "%s: %s: %s", t->corpus, e->d_name, why);
        }
    }
    closedir(d);
    CHECK(nfile >= t->min_files, "%s: %d files (at least the %d seeds)", t->corpus, nfile,
          t->min_files);
    CHECK(nbad == 0, "%s: all %d files replay cleanly (%d crash inputs among them)",
          t->corpus, nfile, ncrash);
}

/* The replay must be able to fail: an input that breaks a contract is
 * caught, in a child, without stopping the program. */
static int always_aborts(const uint8_t *data, size_t size)
{
    (void)data;
    (void)size;
    abort();
}

static void replay_can_fail(const char *src)
{
    char path[4200], why[128];
    snprintf(path, sizeof path, "%s/tests/fuzz/corpus_points/fixed.csv", src);
    CHECK(!replay_one(always_aborts, path, why, sizeof why) && strstr(why, "signal"),
          "an aborting entry is reported as a failure (%s)", why);
}

int main(void)
{
    th_seed("test_fuzz_replay", 0);
    const char *src = getenv("EMA_SRC");
    if (!src || !*src)
        src = ".";
    replay_can_fail(src);
    for (size_t i = 0; i < sizeof targets / sizeof targets[0]; i++)
        replay_corpus(src, &targets[i]);
    return th_done();
}
