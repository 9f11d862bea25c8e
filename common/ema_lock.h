/* ema_lock.h - one process at a time writes an output folder.
 *
 * Two runs into one OUT interleave their files (run.json of one session,
 * the data of another).  A writer takes OUT/.lock (flock, exclusive, never
 * waiting) before it writes and holds it until it ends; a second writer is
 * refused with the first one's process id.  The lock is released by the
 * kernel when its holder dies, so a killed run never leaves OUT locked.
 */
#ifndef EMA_LOCK_H
#define EMA_LOCK_H

#include "atomic_file.h"
#include "ema_error.h"

typedef struct {
    int fd;                  /* the locked file, -1 when not held */
    char path[EMA_PATH_MAX]; /* OUT/.lock */
} ema_out_lock;

/* Take the lock of out_dir (which must exist).  EMA_EIO naming out_dir and
 * the holder's process id when another process holds it, or naming the
 * lock file when it cannot be made. */
ema_status ema_out_lock_take(ema_out_lock *l, const char *out_dir, ema_error *err);

/* Remove the lock file and release the lock; nothing when not held. */
void ema_out_lock_release(ema_out_lock *l);

#endif
