/* tmpdir.c - scratch folders for tests. */
#include "tmpdir.h"

#include <dirent.h>
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

int tmpdir_make(const char *tag, char *buf, size_t n)
{
    if (snprintf(buf, n, "/tmp/%s.XXXXXX", tag) >= (int)n)
        return -1;
    return mkdtemp(buf) ? 0 : -1;
}

static int remove_one(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    return remove(path);
}

int tmpdir_remove(const char *path)
{
    return nftw(path, remove_one, 16, FTW_DEPTH | FTW_PHYS);
}

int tmpdir_count(const char *path)
{
    DIR *d = opendir(path);
    if (!d)
        return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
            n++;
    closedir(d);
    return n;
}

char *tmpdir_slurp(const char *path)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return NULL;
    size_t cap = 4096, len = 0;
    char *buf = malloc(cap);
    size_t got;
    while (buf && (got = fread(buf + len, 1, cap - len - 1, fp)) > 0) {
        len += got;
        if (cap - len - 1 == 0) {
            char *nb = realloc(buf, cap *= 2);
            if (!nb) {
                free(buf);
                buf = NULL;
            }
            buf = nb;
        }
    }
    fclose(fp);
    if (buf)
        buf[len] = '\0';
    return buf;
}

int tmpdir_write(const char *path, const char *text)
{
    FILE *fp = fopen(path, "wb");
    if (!fp)
        return -1;
    int bad = fputs(text, fp) == EOF;
    bad |= fclose(fp) != 0;
    return bad ? -1 : 0;
}

int tmpdir_run(const char *cmd, const char *errpath, char *err, size_t n)
{
    size_t len = strlen(cmd) + strlen(errpath) + 32;
    char *full = malloc(len);
    if (!full)
        return -1;
    snprintf(full, len, "%s 2>'%s' >/dev/null", cmd, errpath);
    int st = system(full);
    free(full);
    char *txt = tmpdir_slurp(errpath);
    snprintf(err, n, "%s", txt ? txt : "");
    size_t k = strlen(err);
    while (k && err[k - 1] == '\n')
        err[--k] = '\0';
    free(txt);
    remove(errpath);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

int tmpdir_same_text(const char *a, const char *b)
{
    char *x = tmpdir_slurp(a), *y = tmpdir_slurp(b);
    int same = x && y && !strcmp(x, y);
    free(x);
    free(y);
    return same;
}
