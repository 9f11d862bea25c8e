/* atomic_file.c - temporary file + rename, with every step checked. */
#include "atomic_file.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

ema_status ema_path_join(char *out, size_t n, const char *dir, const char *name, ema_error *err)
{
    int len;
    if (!dir || !dir[0] || name[0] == '/')
        len = snprintf(out, n, "%s", name);
    else if (dir[strlen(dir) - 1] == '/')
        len = snprintf(out, n, "%s%s", dir, name);
    else
        len = snprintf(out, n, "%s/%s", dir, name);
    if (len < 0 || (size_t)len >= n)
        return ema_error_set(err, EMA_ERANGE, dir, 0, "path too long for '%s'", name);
    return EMA_OK;
}

/* Temporaries of the same final name left by a run that was killed
 * (SIGKILL gives it no chance to clean up): remove those whose writer is
 * gone, so reruns of a killed batch do not pile up hidden files.  A live
 * writer's temporary is left alone. */
static void remove_stale_temporaries(const char *dir, const char *base)
{
    char prefix[EMA_PATH_MAX];
    int plen = snprintf(prefix, sizeof prefix, ".%s.tmp.", base);
    if (plen < 0 || plen >= (int)sizeof prefix)
        return;
    DIR *d = opendir(dir[0] ? dir : ".");
    if (!d)
        return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (strncmp(e->d_name, prefix, (size_t)plen) != 0)
            continue;
        char *end;
        long pid = strtol(e->d_name + plen, &end, 10);
        if (*end || pid <= 0 || pid == (long)getpid())
            continue;
        if (kill((pid_t)pid, 0) == 0 || errno != ESRCH)
            continue;
        char path[EMA_PATH_MAX];
        if (snprintf(path, sizeof path, "%s%s", dir, e->d_name) < (int)sizeof path)
            unlink(path);
    }
    closedir(d);
}

ema_status ema_atomic_open(ema_atomic_file *af, const char *final_path, ema_error *err)
{
    af->fp = NULL;
    af->tmp_path[0] = '\0';
    if (snprintf(af->final_path, sizeof af->final_path, "%s", final_path) >=
        (int)sizeof af->final_path)
        return ema_error_set(err, EMA_ERANGE, final_path, 0, "path too long");
    const char *slash = strrchr(final_path, '/');
    int dirlen = slash ? (int)(slash - final_path + 1) : 0;
    const char *base = final_path + dirlen;
    if (snprintf(af->tmp_path, sizeof af->tmp_path, "%.*s.%s.tmp.%ld", dirlen, final_path, base,
                 (long)getpid()) >= (int)sizeof af->tmp_path)
        return ema_error_set(err, EMA_ERANGE, final_path, 0, "path too long");
    char dir[EMA_PATH_MAX];
    snprintf(dir, sizeof dir, "%.*s", dirlen, final_path);
    remove_stale_temporaries(dir, base);
    /* the temporary is a new file of ours: a link planted under its name
       must not send the output outside the folder (O_EXCL | O_NOFOLLOW) */
    unlink(af->tmp_path);
    int fd = open(af->tmp_path, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    af->fp = fd >= 0 ? fdopen(fd, "wb") : NULL;
    if (!af->fp && fd >= 0) {
        int e = errno;
        close(fd);
        unlink(af->tmp_path);
        errno = e;
    }
    if (!af->fp) {
        af->tmp_path[0] = '\0';
        return ema_error_set(err, EMA_EIO, final_path, 0, "cannot create: %s", strerror(errno));
    }
    return EMA_OK;
}

/* Flush and close the temporary file, keeping it on disk for the rename. */
static ema_status finish_tmp(ema_atomic_file *af, ema_error *err)
{
    int failed = 0, saved = 0;
    if (fflush(af->fp) != 0 || ferror(af->fp)) {
        failed = 1;
        saved = errno;
    }
    if (!failed && fsync(fileno(af->fp)) != 0 && errno != EINVAL && errno != EROFS) {
        failed = 1;
        saved = errno;
    }
    if (fclose(af->fp) != 0 && !failed) {
        failed = 1;
        saved = errno;
    }
    af->fp = NULL;
    if (failed) {
        unlink(af->tmp_path);
        af->tmp_path[0] = '\0';
        return ema_error_set(err, EMA_EIO, af->final_path, 0, "write failed: %s",
                             strerror(saved ? saved : EIO));
    }
    return EMA_OK;
}

static ema_status rename_tmp(ema_atomic_file *af, ema_error *err)
{
    if (rename(af->tmp_path, af->final_path) != 0) {
        int saved = errno;
        unlink(af->tmp_path);
        af->tmp_path[0] = '\0';
        return ema_error_set(err, EMA_EIO, af->final_path, 0, "cannot rename into place: %s",
                             strerror(saved));
    }
    af->tmp_path[0] = '\0';
    return EMA_OK;
}

ema_status ema_atomic_commit(ema_atomic_file *af, ema_error *err)
{
    if (!af->fp)
        return ema_error_set(err, EMA_EIO, af->final_path, 0, "file was not open");
    ema_status st = finish_tmp(af, err);
    return st ? st : rename_tmp(af, err);
}

void ema_atomic_abort(ema_atomic_file *af)
{
    if (af->fp) {
        fclose(af->fp);
        af->fp = NULL;
    }
    if (af->tmp_path[0]) {
        unlink(af->tmp_path);
        af->tmp_path[0] = '\0';
    }
}

ema_status ema_atomic_commit_all(ema_atomic_file *files, int n, ema_error *err)
{
    for (int i = 0; i < n; i++) {
        ema_status st = finish_tmp(&files[i], err);
        if (st) {
            for (int j = 0; j < n; j++)
                ema_atomic_abort(&files[j]);
            return st;
        }
    }
    for (int i = 0; i < n; i++) {
        ema_status st = rename_tmp(&files[i], err);
        if (st) {
            for (int j = i + 1; j < n; j++)
                ema_atomic_abort(&files[j]);
            return st;
        }
    }
    return EMA_OK;
}

ema_status ema_mkdir_p(const char *path, ema_error *err)
{
    char buf[EMA_PATH_MAX];
    if (snprintf(buf, sizeof buf, "%s", path) >= (int)sizeof buf)
        return ema_error_set(err, EMA_ERANGE, path, 0, "path too long");
    for (char *p = buf + 1;; p++) {
        if (*p == '/' || *p == '\0') {
            char saved = *p;
            *p = '\0';
            if (mkdir(buf, 0777) != 0 && errno != EEXIST)
                return ema_error_set(err, EMA_EIO, buf, 0, "cannot create folder: %s",
                                     strerror(errno));
            *p = saved;
            if (!saved)
                break;
        }
    }
    struct stat sb;
    if (stat(path, &sb) != 0 || !S_ISDIR(sb.st_mode))
        return ema_error_set(err, EMA_EIO, path, 0, "not a folder");
    return EMA_OK;
}
