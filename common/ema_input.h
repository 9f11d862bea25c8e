/* ema_input.h - what every reader checks before it trusts an input.
 *
 * Hostile or careless folders hold FIFOs, devices and folders under the
 * names of records and files, paths that leave the session, and point names
 * that would be code in a plot script.  The rules live here once so that the
 * session reader, the UFF and JSON readers and the report apply the same ones.
 */
#ifndef EMA_INPUT_H
#define EMA_INPUT_H

#include <stdio.h>

#include "ema_error.h"

/* The longest point name (characters), the limit of every stage: the model
 * keeps a point's name in 8 bytes, UFF 58 ID lines and node labels hold
 * more.  A name is 1..EMA_POINT_NAME_MAX of A-Z a-z 0-9 '_' '-' '.',
 * starting with a letter or digit. */
enum { EMA_POINT_NAME_MAX = 7 };

/* NULL when name is a valid point name, else why not (a fixed text). */
const char *ema_point_name_problem(const char *name);

/* EMA_OK when name is a valid point name, else EMA_EFORMAT naming file and
 * line, the name (its printable ASCII only, so the message is safe on a
 * terminal and in a page) and what is wrong. */
ema_status ema_point_name_check(const char *name, const char *file, long line, ema_error *err);

/* The point a UFF dataset is of: the first word of its ID line 1 (id),
 * checked by the rule above, into out (EMA_POINT_NAME_MAX + 1 bytes). */
ema_status ema_point_name_of_id(const char *id, char *out, const char *file, long line,
                                ema_error *err);

/* Open path for reading only when it is a regular file: a FIFO, device or
 * folder is refused (EMA_EIO naming path, "not a regular file (a FIFO)")
 * without blocking on it.  *fd gets the descriptor (the caller closes it),
 * -1 on failure. */
ema_status ema_open_regular(const char *path, int *fd, ema_error *err);

/* The same as a stdio stream opened "rb"; *fp NULL on failure. */
ema_status ema_fopen_regular(const char *path, FILE **fp, ema_error *err);

/* A path written in a session file (rel, for the key `what`) stays inside
 * the session folder: not absolute, no ".." component.  EMA_EFORMAT naming
 * file and line otherwise. */
ema_status ema_path_relative_inside(const char *rel, const char *what, const char *file,
                                    long line, ema_error *err);

/* path, with every symbolic link resolved, lies inside dir (resolved the
 * same way).  1 inside, 0 outside, -1 when either cannot be resolved. */
int ema_path_resolves_inside(const char *dir, const char *path);

/* A session id: a fingerprint acquire computes from the session folder
 * (its manifest, points and records) and every later stage copies into
 * its outputs, so files of two runs in one folder are told apart.
 * EMA_SESSION_ID_LEN lowercase hex digits; "" when a file has none. */
enum { EMA_SESSION_ID_LEN = 16, EMA_SESSION_ID_MAX = EMA_SESSION_ID_LEN + 1 };

/* 1 when id is EMA_SESSION_ID_LEN lowercase hex digits. */
int ema_session_id_valid(const char *id);

/* EMA_OK when file b (id b_id) belongs to the session of file a (a_id):
 * the ids are equal or either is "" (no id to compare).  Otherwise
 * EMA_EDATA naming b: "session X, but A is of session Y". */
ema_status ema_session_id_agree(const char *a_file, const char *a_id, const char *b_file,
                                const char *b_id, ema_error *err);

#endif
