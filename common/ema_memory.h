/* ema_memory.h - refuse a stage the address space it needs before it starts.
 *
 * OpenBLAS does not fail an allocation: when its buffer cannot be mapped
 * it tries again, for ever, at full speed (a run under `ulimit -v 400000`
 * spun for ten minutes inside the fit).  So a stage whose need exceeds the
 * process's limit (RLIMIT_AS, ulimit -v; RLIMIT_DATA, ulimit -d) is refused
 * up front with both figures.
 */
#ifndef EMA_MEMORY_H
#define EMA_MEMORY_H

#include "ema_error.h"

/* The smaller of RLIMIT_AS and RLIMIT_DATA in MB, or 0 when neither is set. */
double ema_memory_limit_mb(void);

/* EMA_ENOMEM naming file when the limit is below need_mb: "<what> needs
 * about N MB of memory (address space); the limit (ulimit -v / -d) is M MB". */
ema_status ema_memory_check(double need_mb, const char *what, const char *file,
                            ema_error *err);

#endif
