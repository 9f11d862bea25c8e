/* session_gen.h - small synthetic sessions for front-end tests: the default
 * spider model seen at a subset of the GP-001 points, written in the real
 * format by the synth library. */
#ifndef EMA_TEST_SESSION_GEN_H
#define EMA_TEST_SESSION_GEN_H

#include <stdint.h>

/* Write a session with the body points, the proximal leg points and the
 * claws into dir; 0 on success, else prints why and returns -1. */
int session_gen_small(const char *dir, const char *specimen, uint64_t seed);

/* Run a shell command line; returns its exit status (or -1). */
int run_status(const char *cmdline);

#endif
