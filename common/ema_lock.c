/* ema_lock.c - the output folder's lock; see ema_lock.h. */
#include "ema_lock.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

/* The holder's process id as its lock file says, 0 when unreadable. */
static long holder_pid(int fd)
{
    char buf[32];
    ssize_t n = pread(fd, buf, sizeof buf - 1, 0);
    if (n <= 0)
        return 0;
    buf[n] = '\0';
    return strtol(buf, NULL, 10);
}

ema_status ema_out_lock_take(ema_out_lock *l, const char *out_dir, ema_error *err)
{
    l->fd = -1;
    ema_status st = ema_path_join(l->path, sizeof l->path, out_dir, ".lock", err);
    if (st)
        return st;
    /* A holder removes the file before it lets go, so a lock won on a file
       that is no longer under the name is stale: open the name again. */
    for (int tries = 0; tries < 100; tries++) {
        int fd = open(l->path, O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
        if (fd < 0)
            return ema_error_set(err, EMA_EIO, l->path, 0, "cannot make the lock file: %s",
                                 strerror(errno));
        if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
            int e = errno;
            long pid = e == EWOULDBLOCK ? holder_pid(fd) : 0;
            close(fd);
            if (e != EWOULDBLOCK)
                return ema_error_set(err, EMA_EIO, l->path, 0, "cannot lock: %s", strerror(e));
            if (pid > 0)
                return ema_error_set(err, EMA_EIO, out_dir, 0,
                                     "in use by another ema (process %ld); one run at a time "
                                     "writes an output folder",
                                     pid);
            return ema_error_set(err, EMA_EIO, out_dir, 0,
                                 "in use by another ema; one run at a time writes an output "
                                 "folder");
        }
        struct stat held, named;
        if (fstat(fd, &held) == 0 && stat(l->path, &named) == 0 && held.st_ino == named.st_ino &&
            held.st_dev == named.st_dev) {
            /* the pid is for the other process's message only: on a full
               disk the lock holds without it */
            char buf[32];
            int n = snprintf(buf, sizeof buf, "%ld\n", (long)getpid());
            int wrote = ftruncate(fd, 0) == 0 && pwrite(fd, buf, (size_t)n, 0) == n;
            (void)wrote;
            l->fd = fd;
            return EMA_OK;
        }
        close(fd);
    }
    return ema_error_set(err, EMA_EIO, l->path, 0, "cannot lock: the lock file keeps changing");
}

void ema_out_lock_release(ema_out_lock *l)
{
    if (l->fd < 0)
        return;
    unlink(l->path);
    close(l->fd);
    l->fd = -1;
}
