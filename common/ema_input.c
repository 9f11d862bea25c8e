/* ema_input.c - checks on inputs shared by every reader; see ema_input.h. */
#include "ema_input.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

const char *ema_point_name_problem(const char *name)
{
    size_t n = strlen(name);
    if (n == 0)
        return "empty";
    if (n > EMA_POINT_NAME_MAX)
        return "longer than 7 characters";
    if (!((name[0] >= 'A' && name[0] <= 'Z') || (name[0] >= 'a' && name[0] <= 'z') ||
          (name[0] >= '0' && name[0] <= '9')))
        return "does not start with a letter or digit";
    for (size_t k = 0; k < n; k++) {
        char ch = name[k];
        int ok = (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
                 ch == '_' || ch == '-' || ch == '.';
        if (!ok)
            return "holds a character other than A-Z a-z 0-9 _ - .";
    }
    return NULL;
}

ema_status ema_point_name_check(const char *name, const char *file, long line, ema_error *err)
{
    const char *why = ema_point_name_problem(name);
    if (!why)
        return EMA_OK;
    char shown[4 * EMA_POINT_NAME_MAX];
    size_t k = 0;
    for (; name[k] && k + 1 < sizeof shown; k++)
        shown[k] = name[k] >= ' ' && name[k] <= '~' ? name[k] : '?';
    shown[k] = '\0';
    return ema_error_set(err, EMA_EFORMAT, file, line, "bad point name '%s%s': %s", shown,
                         name[k] ? "..." : "", why);
}

ema_status ema_point_name_of_id(const char *id, char *out, const char *file, long line,
                                ema_error *err)
{
    char word[4 * EMA_POINT_NAME_MAX];
    while (*id == ' ' || *id == '\t')
        id++;
    size_t k = strcspn(id, " \t");
    /* a word longer than the buffer is too long a name either way */
    snprintf(word, sizeof word, "%.*s", (int)(k < sizeof word - 1 ? k : sizeof word - 1), id);
    ema_status st = ema_point_name_check(word, file, line, err);
    if (!st)
        memcpy(out, word, strlen(word) + 1);
    else
        out[0] = '\0';
    return st;
}

static const char *kind(mode_t m)
{
    return S_ISDIR(m) ? "a folder" : S_ISFIFO(m) ? "a FIFO" : S_ISCHR(m) ? "a character device"
           : S_ISBLK(m) ? "a block device" : S_ISSOCK(m) ? "a socket" : "not a plain file";
}

ema_status ema_open_regular(const char *path, int *fd_out, ema_error *err)
{
    /* O_NONBLOCK: opening a FIFO for reading would wait for a writer */
    *fd_out = -1;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0)
        return ema_error_set(err, errno == ENOMEM ? EMA_ENOMEM : EMA_EIO, path, 0,
                             "cannot open: %s", strerror(errno));
    struct stat sb;
    int fl = -1;
    ema_status st = EMA_OK;
    if (fstat(fd, &sb) != 0)
        st = ema_error_set(err, EMA_EIO, path, 0, "cannot inspect: %s", strerror(errno));
    else if (!S_ISREG(sb.st_mode))
        st = ema_error_set(err, EMA_EIO, path, 0, "not a regular file (%s)", kind(sb.st_mode));
    else if ((fl = fcntl(fd, F_GETFL)) < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) != 0)
        st = ema_error_set(err, EMA_EIO, path, 0, "cannot open: %s", strerror(errno));
    if (st)
        close(fd);
    else
        *fd_out = fd;
    return st;
}

ema_status ema_fopen_regular(const char *path, FILE **fp, ema_error *err)
{
    int fd;
    ema_status st = ema_open_regular(path, &fd, err);
    *fp = st ? NULL : fdopen(fd, "rb");
    if (!st && !*fp) {
        st = ema_error_set(err, errno == ENOMEM ? EMA_ENOMEM : EMA_EIO, path, 0,
                           "cannot open: %s", strerror(errno));
        close(fd);
    }
    return st;
}

ema_status ema_path_relative_inside(const char *rel, const char *what, const char *file,
                                    long line, ema_error *err)
{
    if (rel[0] == '/')
        return ema_error_set(err, EMA_EFORMAT, file, line,
                             "%s = '%s': an absolute path; paths are relative to the session "
                             "folder and stay inside it",
                             what, rel);
    for (const char *p = rel; *p;) {
        size_t k = strcspn(p, "/");
        if (k == 2 && p[0] == '.' && p[1] == '.')
            return ema_error_set(err, EMA_EFORMAT, file, line,
                                 "%s = '%s': '..' leaves the session folder; paths stay inside it",
                                 what, rel);
        p += k;
        p += *p == '/';
    }
    return EMA_OK;
}

int ema_path_resolves_inside(const char *dir, const char *path)
{
    char *d = realpath(dir, NULL), *p = realpath(path, NULL);
    int r = -1;
    if (d && p) {
        size_t n = strlen(d);
        r = !strcmp(d, "/") || (!strncmp(p, d, n) && (p[n] == '/' || p[n] == '\0'));
    }
    free(d);
    free(p);
    return r;
}

int ema_session_id_valid(const char *id)
{
    size_t n = 0;
    for (; id[n]; n++)
        if (!((id[n] >= '0' && id[n] <= '9') || (id[n] >= 'a' && id[n] <= 'f')))
            return 0;
    return n == EMA_SESSION_ID_LEN;
}

ema_status ema_session_id_agree(const char *a_file, const char *a_id, const char *b_file,
                                const char *b_id, ema_error *err)
{
    if (!a_id[0] || !b_id[0] || !strcmp(a_id, b_id))
        return EMA_OK;
    return ema_error_set(err, EMA_EDATA, b_file, 0,
                         "belongs to session %s, but %s to session %s: the folder mixes the outputs "
                         "of two runs (run ema run again)",
                         b_id, a_file, a_id);
}
