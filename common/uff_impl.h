/* uff_impl.h - internals shared by uff.c, uff_read.c and uff_write.c.
 * Not part of the public API. */
#ifndef EMA_UFF_IMPL_H
#define EMA_UFF_IMPL_H

#include <stddef.h>

#include "uff.h"

/* One dataset as read: its number, where it starts, and its typed payload. */
typedef struct {
    int type;    /* 58, 15, 2411, 55, 82, 151, 164 */
    long line;   /* 1-based line of the opening -1 */
    void *data;  /* uff_58 / uff_nodes / uff_55 / uff_82 / uff_151 / uff_164 */
} uff_entry;

struct uff_file {
    uff_entry *entry; /* entry: [count] in file order */
    size_t count, cap;
    size_t skipped;   /* unknown datasets passed over */
};

/* Append an entry; takes ownership of data (freed on failure too).
 * Returns 0, or -1 when out of memory. */
int uff_file_append(uff_file *f, int type, long line, void *data);

/* Free one typed payload. */
void uff_entry_free(int type, void *data);

/* Length in bytes of the well-formed UTF-8 sequence starting at s (at most
 * n bytes), or 0 when the bytes there are not valid UTF-8. */
size_t uff_utf8_seq(const unsigned char *s, size_t n);

/* Number of characters (code points) in the NUL-terminated UTF-8 text s;
 * an invalid byte counts as one character. */
size_t uff_utf8_chars(const char *s);

#endif
