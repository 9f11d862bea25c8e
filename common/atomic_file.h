/* atomic_file.h - outputs appear whole or not at all.
 *
 * A writer opens a temporary file beside the final name, writes, and
 * commits: flush, fsync, close (each checked), then rename onto the final
 * name.  An interrupted run leaves at most a hidden ".NAME.tmp.PID" file,
 * never a half-written file under the final name; the next open of the same
 * name removes such files whose process is gone.
 */
#ifndef EMA_ATOMIC_FILE_H
#define EMA_ATOMIC_FILE_H

#include <stdio.h>

#include "ema_error.h"

enum { EMA_PATH_MAX = 4096 };

typedef struct {
    FILE *fp;                      /* write here between open and commit/abort */
    char final_path[EMA_PATH_MAX]; /* name the file gets on commit */
    char tmp_path[EMA_PATH_MAX];   /* temporary name while writing */
} ema_atomic_file;

/* Open a temporary file for final_path.  Returns EMA_OK or EMA_EIO. */
ema_status ema_atomic_open(ema_atomic_file *af, const char *final_path, ema_error *err);

/* Flush, sync, close and rename onto the final name.  On any failure the
 * temporary file is removed, the final name is untouched, and EMA_EIO is
 * returned naming the file. */
ema_status ema_atomic_commit(ema_atomic_file *af, ema_error *err);

/* Close and remove the temporary file; the final name is untouched.
 * Safe to call on a file that was never opened or already finished. */
void ema_atomic_abort(ema_atomic_file *af);

/* Group commit for a stage that writes several files: all temporaries are
 * written first, then renamed one after another only when every write
 * succeeded.  Returns EMA_OK, or EMA_EIO after aborting all of them. */
ema_status ema_atomic_commit_all(ema_atomic_file *files, int n, ema_error *err);

/* mkdir -p; EMA_EIO naming the path on failure. */
ema_status ema_mkdir_p(const char *path, ema_error *err);

/* Join dir and name into out (size n); EMA_ERANGE when it does not fit. */
ema_status ema_path_join(char *out, size_t n, const char *dir, const char *name, ema_error *err);

#endif
