/* ema_memory.c - the up-front memory check; see ema_memory.h. */
#include "ema_memory.h"

#include <sys/resource.h>

static double limit_mb(int resource)
{
    struct rlimit rl;
    if (getrlimit(resource, &rl) != 0 || rl.rlim_cur == RLIM_INFINITY)
        return 0;
    return (double)rl.rlim_cur / (1024.0 * 1024.0);
}

double ema_memory_limit_mb(void)
{
    double as = limit_mb(RLIMIT_AS), data = limit_mb(RLIMIT_DATA);
    if (!as || (data && data < as))
        return data;
    return as;
}

ema_status ema_memory_check(double need_mb, const char *what, const char *file,
                            ema_error *err)
{
    double lim = ema_memory_limit_mb();
    if (!lim || lim >= need_mb)
        return EMA_OK;
    return ema_error_set(err, EMA_ENOMEM, file, 0,
                         "%s needs about %.0f MB of memory (address space); the limit "
                         "(ulimit -v / -d) is %.0f MB",
                         what, need_mb, lim);
}
