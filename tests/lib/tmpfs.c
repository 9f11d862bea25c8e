/* tmpfs.c - see tmpfs.h. */
#include "tmpfs.h"

#include <ftw.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>

#include "session_gen.h"
#include "tmpdir.h"
#include "uff.h"

enum { PAGE = 4096 };

static char mounted[1024];

static void on_stop(int sig)
{
    if (mounted[0])
        umount2(mounted, MNT_DETACH);
    signal(sig, SIG_DFL);
    raise(sig);
}

int tmpfs_mount(const char *dir, const char *opts)
{
    char cmd[2200];
    snprintf(cmd, sizeof cmd, "mount -t tmpfs -o %s ema-diskfull %s 2>/dev/null", opts, dir);
    if (run_status(cmd) != 0)
        return -1;
    snprintf(mounted, sizeof mounted, "%s", dir);
    signal(SIGTERM, on_stop);
    signal(SIGINT, on_stop);
    return 0;
}

int tmpfs_unmount(const char *dir)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "umount %s", dir);
    if (run_status(cmd) != 0)
        return -1;
    mounted[0] = '\0';
    return 0;
}

static long long tree_bytes;
static int add_size(const char *p, const struct stat *sb, int flag, struct FTW *f)
{
    (void)p;
    (void)f;
    if (flag == FTW_F)
        tree_bytes += (sb->st_size + PAGE - 1) / PAGE * PAGE;
    return 0;
}

long long tmpfs_tree_bytes(const char *dir)
{
    tree_bytes = 0;
    nftw(dir, add_size, 16, FTW_PHYS);
    return tree_bytes;
}

static int nfiles, nbad;
static char *first_bad;
static int bad_size;

static int ends_with(const char *s, const char *end)
{
    size_t a = strlen(s), b = strlen(end);
    return a > b && !strcmp(s + a - b, end);
}

static int check_file(const char *p, const struct stat *sb, int flag, struct FTW *f)
{
    (void)sb;
    if (flag != FTW_F)
        return 0;
    const char *base = p + f->base;
    nfiles++;
    int bad = 0;
    if (strstr(base, ".tmp.")) {
        bad = 1;
    } else if (ends_with(base, ".json")) {
        json_t *j = json_load_file(p, 0, NULL);
        bad = !j;
        json_decref(j);
    } else if (ends_with(base, ".uff")) {
        uff_file *u = NULL;
        ema_error err;
        bad = uff_read_file(p, &u, &err) != EMA_OK;
        uff_file_free(u);
    } else if (ends_with(base, ".html")) {
        char *t = tmpdir_slurp(p);
        bad = !t || !strstr(t, "</html>");
        free(t);
    }
    if (bad && !nbad++ && first_bad)
        snprintf(first_bad, (size_t)bad_size, "%s", p);
    return 0;
}

int tmpfs_tree_whole(const char *dir, int *files, char *bad, int n)
{
    nfiles = nbad = 0;
    first_bad = bad;
    bad_size = n;
    if (bad && n > 0)
        snprintf(bad, (size_t)n, "none");
    nftw(dir, check_file, 16, FTW_PHYS);
    *files = nfiles;
    return nbad;
}
