/* uff_read_58.h - the dataset 58/58b parser of the UFF reader.  Internal. */
#ifndef EMA_UFF_READ_58_H
#define EMA_UFF_READ_58_H

#include "uff_lex.h"

/* Dataset 58 or 58b opened at line `start`; num is its number line and
 * rest what follows the number there ("b 1 2 11 ..." for 58b).  Appends
 * the record to f. */
ema_status uffr_read_58(reader *r, long start, const line_t *num, span rest, uff_file *f);

#endif
