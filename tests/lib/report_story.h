/* report_story.h - one story across a run's outputs: the verdict that
 * diagnosis.json holds, told the same way by the CLI's table, the report's
 * first screen, its calibrated-model section and its diagnosis section. */
#ifndef EMA_TEST_REPORT_STORY_H
#define EMA_TEST_REPORT_STORY_H

#include <stddef.h>

/* Check out_dir's diagnosis.json against out_dir/report.html and the
 * text cli printed (the tables of `ema run` or `ema diagnose`; NULL: not
 * checked).  0 when they agree; else 1 with why (size n) naming the first
 * disagreement. */
int report_story_check(const char *out_dir, const char *cli, char *why, size_t n);

#endif
