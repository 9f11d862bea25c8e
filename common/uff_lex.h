/* uff_lex.h - the line and field layer the UFF reader's dataset parsers
 * share (uff_lex.c): lines, Fortran fields, number streams, framing.
 * Not part of the public API.
 *
 * Every function that reads from the buffer stays inside it: fields are
 * clipped to their line, lines to the buffer.  Functions returning
 * ema_status set the reader's error (EMA_EFORMAT with file and 1-based
 * line, or EMA_ENOMEM) and leave the caller to free what it built.
 */
#ifndef EMA_UFF_LEX_H
#define EMA_UFF_LEX_H

#include <stddef.h>

#include "ema_error.h"
#include "uff_impl.h"

/* Longest number field accepted (D25.17 plus slack). */
enum { UFFR_NUM_MAX = 64 };
/* Most header integers or reals a record may announce (dataset 55 record 7/8). */
enum { UFFR_HDR_MAX = 64 };

typedef struct {
    const char *name;           /* file name for messages */
    const unsigned char *buf;   /* buf: [size] the whole file */
    size_t size;
    size_t pos;                 /* offset of the next unread line */
    long line;                  /* 1-based number of the next unread line */
    ema_error *err;
} reader;

typedef struct {
    const unsigned char *s;     /* line text without its terminator */
    size_t len;
    long no;                    /* 1-based line number */
} line_t;

typedef struct {
    const unsigned char *s;
    size_t len;
} span;

/* The 58b fields after "58b": byte order, float format, ASCII lines, bytes. */
typedef struct {
    long byte_order, fp_format, nlines, nbytes;
} bin_header;

/* Where read values go: value j of a stream into its destination. */
typedef void (*sink_fn)(void *ctx, long j, double v);

/* ---- errors ---- */
ema_status uffr_fail(reader *r, long line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
ema_status uffr_oom(reader *r);
/* The last line that exists, for errors at the end of the file. */
long uffr_last_line(const reader *r);
/* A printable excerpt of s (at most ~40 characters) for messages. */
const char *uffr_show(span s, char *out, size_t n);

/* ---- lines and spans ---- */
/* Next line (LF or CR LF); 0 at the end of the buffer. */
int uffr_next_line(reader *r, line_t *ln);
int uffr_is_space(unsigned c);
span uffr_trim(span s);
span uffr_whole(const line_t *ln);
int uffr_is_blank(const line_t *ln);
/* The -1 that opens and closes a dataset: right-justified in columns 1-6. */
int uffr_is_delim(const line_t *ln);
/* Characters [c0, c1) of the line, a UTF-8 sequence or an invalid byte
 * counting as one column. */
span uffr_columns(const line_t *ln, size_t c0, size_t c1);
/* Text into out[n] as valid UTF-8 (invalid bytes read as Latin-1),
 * trailing blanks removed; empty text becomes "NONE" when none_if_empty. */
void uffr_copy_text(span s, char *out, size_t n, int none_if_empty);

/* ---- fields ---- */
/* Integer field: 0 ok, 1 blank (value 0), -1 not an integer (or > INT_MAX). */
int uffr_parse_int(span s, long *out);
/* Real field in Fortran E/D/F form: 0 ok, 1 blank (value 0), -1 bad. */
int uffr_parse_real(span s, double *out);
/* Whitespace-separated tokens of s into tok[max]; max + 1 when there are more. */
int uffr_tokens(span s, span *tok, int max);
/* One record of integers ('i') and reals ('r') in kinds: the fixed columns
 * of widths w, or failing that exactly as many blank-separated fields.
 * 0, or -1 when neither reading works. */
int uffr_parse_record(const line_t *ln, const char *kinds, const int *w, long *iv, double *dv);
/* "dataset DS: cannot read WHAT from '...'" at the line. */
ema_status uffr_bad_record(reader *r, int ds, const line_t *ln, const char *what);
/* Integers of one header line: fixed columns of width w, else tokens.
 * Blank fields read 0; n fields are wanted, fewer on the line read 0. */
ema_status uffr_header_ints(reader *r, int ds, const line_t *ln, int w, long *out, int n,
                            const char *what);

/* ---- number streams across lines ---- */
void uffr_sink_array(void *ctx, long j, double v); /* ctx: double[need] */
/* Read exactly `need` numbers from the following lines into put(), blank
 * lines passed over; `what` names them and hdr_line is the line that
 * announced the count, for messages.  Stops at the line of the last one. */
ema_status uffr_read_numbers(reader *r, int ds, const char *what, long hdr_line, const int *w,
                             int nw, sink_fn put, void *ctx, long need);

/* ---- framing ---- */
/* Next line of a dataset's header, which must exist and not be the -1. */
ema_status uffr_header_line(reader *r, int ds, long start, const char *what, line_t *ln);
/* After a dataset's last record: blank lines, then its closing -1. */
ema_status uffr_expect_end(reader *r, int ds, long start);
/* Skip to the closing -1 of a dataset this reader does not keep. */
ema_status uffr_skip_text(reader *r, int ds, long start);
/* Grow *p (n elements of size bytes, capacity *cap) to hold one more: 0, or -1. */
int uffr_grow(void **p, size_t *cap, size_t n, size_t size);

/* ---- binary blocks (58b and unknown NNNNb datasets) ---- */
/* After a block ending at offset t: optional white space and a -1 line;
 * the offset after that line, or 0 when absent. */
size_t uffr_trailer(const reader *r, size_t t);
/* A block of len bytes after the header line ending at offset e (its
 * first CR or LF): the block's start, *after past its closing -1; or 0. */
size_t uffr_find_block(const reader *r, size_t e, size_t len, size_t *after);
/* Move the reader to offset `to`, counting the lines passed. */
void uffr_skip_to(reader *r, size_t to);
/* The raw end (first CR or LF) of the line at the reader's position. */
size_t uffr_raw_line_end(const reader *r);
/* "byte order, float format, ASCII lines, bytes" after "NNNNb": 0, or -1. */
int uffr_parse_bin_header(span rest, bin_header *h);

#endif
