/* tmpdir.h - scratch folders for tests: made with mkdtemp, removed with
 * everything in them afterwards. */
#ifndef EMA_TEST_TMPDIR_H
#define EMA_TEST_TMPDIR_H

#include <stddef.h>

/* Make a fresh folder /tmp/<tag>.XXXXXX into buf (size n); 0 on success. */
int tmpdir_make(const char *tag, char *buf, size_t n);

/* Remove path and everything below it; 0 on success. */
int tmpdir_remove(const char *path);

/* Number of entries in a folder other than . and ..; -1 if it cannot be
 * listed. */
int tmpdir_count(const char *path);

/* Read a whole (small) file into a NUL-terminated malloc'd buffer; NULL on
 * failure. */
char *tmpdir_slurp(const char *path);

/* 1 when both files can be read and hold the same text. */
int tmpdir_same_text(const char *a, const char *b);

/* Write text to a file; 0 on success. */
int tmpdir_write(const char *path, const char *text);

/* Run a shell command with stdout discarded and stderr into errpath, then
 * copy that text (trailing newlines cut) into err (size n) and remove the
 * file.  Returns the exit status, -1 when the command did not exit. */
int tmpdir_run(const char *cmd, const char *errpath, char *err, size_t n);

#endif
