/* uff.h - Universal File Format (UFF / UNV) reading and writing.
 *
 * The one file format every modal tool speaks.  This library writes the
 * datasets the pipeline produces (58 functions, 58b binary functions, 15
 * and 2411 nodes, 55 mode shapes, 82 trace lines, 151 header) and reads
 * what the lab's other tools write (58, 58b, 15, 2411, 55, 82, 151, 164),
 * skipping unknown datasets by their -1 framing.
 *
 * Conventions
 *  - Text fields are UTF-8, trailing blanks removed.  Fixed-width text
 *    fields are counted in characters (code points), so `m/s²` fills 4
 *    columns; writers pad by characters too.
 *  - Numbers are stored as the file has them (UFF carries units, not SI by
 *    itself); the pipeline's own outputs are SI: node coordinates in
 *    metres, frequencies in Hz, eigenvalues in rad/s.
 *  - Writers take an open FILE* (wrap it in common/atomic_file.h), check
 *    every write, and refuse non-finite values with EMA_ENUMERIC.  `name`
 *    is the file name used in error messages (may be NULL).
 *  - Readers never crash on any input, never read past the buffer and never
 *    allocate more than the remaining bytes could hold.  Every format error
 *    returns EMA_EFORMAT naming the file and the 1-based line.  Integer
 *    fields (point and byte counts included) are limited to INT_MAX.
 *  - Numbers are read by their Fortran columns (touching fields are fine)
 *    and by blanks when the columns do not fit; D exponents, 3-digit and
 *    letterless exponents (1.0-100), CRLF, padded lines, a UTF-8 byte
 *    order mark and Latin-1 label bytes are accepted.
 */
#ifndef EMA_UFF_H
#define EMA_UFF_H

#include <complex.h>
#include <stddef.h>
#include <stdio.h>

#include "ema_error.h"

enum {
    UFF_ID_MAX = 4 * 80 + 1,    /* an 80-column ID line in UTF-8, with its NUL */
    UFF_NAME_MAX = 4 * 10 + 1,  /* a 10-column entity name */
    UFF_LABEL_MAX = 4 * 20 + 1  /* a 20-column axis or unit label */
};

/* Dataset 58 function types (record 6 field 1). */
enum {
    UFF_FUNC_GENERAL = 0,
    UFF_FUNC_TIME = 1,
    UFF_FUNC_AUTO = 2,
    UFF_FUNC_CROSS = 3,
    UFF_FUNC_FRF = 4,
    UFF_FUNC_TRANSMISSIBILITY = 5,
    UFF_FUNC_COHERENCE = 6
};

/* Dataset 58 ordinate data types (record 7 field 1). */
enum {
    UFF_REAL_SINGLE = 2,     /* ASCII 6E13.5 */
    UFF_REAL_DOUBLE = 4,     /* ASCII 4E20.12 (uneven: 2(E13.5,E20.12)) */
    UFF_COMPLEX_SINGLE = 5,  /* ASCII 6E13.5, re/im pairs */
    UFF_COMPLEX_DOUBLE = 6   /* ASCII 4E20.12, re/im pairs (uneven: E13.5,2E20.12) */
};

/* Specific data types (records 8-11 field 1, dataset 55 record 6 field 4). */
enum {
    UFF_DATA_UNKNOWN = 0,
    UFF_DATA_GENERAL = 1,
    UFF_DATA_DISPLACEMENT = 8,
    UFF_DATA_VELOCITY = 11,
    UFF_DATA_ACCELERATION = 12,
    UFF_DATA_FORCE = 13,
    UFF_DATA_TIME = 17,
    UFF_DATA_FREQUENCY = 18
};

/* 58b byte order (record 1 field 3). */
enum { UFF_LITTLE_ENDIAN = 1, UFF_BIG_ENDIAN = 2 };

/* One axis description: dataset 58 records 8-11 (I10,3I5,2(1X,20A1)). */
typedef struct {
    int data_type;                /* specific data type, UFF_DATA_* */
    int length_exp;               /* unit exponents: length, force, temperature */
    int force_exp;
    int temp_exp;
    char label[UFF_LABEL_MAX];    /* axis label, e.g. "Frequency"; "NONE" when empty */
    char unit[UFF_LABEL_MAX];     /* unit label, e.g. "Hz", "m/s²"; "NONE" when empty */
} uff_axis;

/* Dataset 58 (ASCII) or 58b (binary): a function at a nodal DOF. */
typedef struct {
    char id[5][UFF_ID_MAX];       /* ID lines 1-5 (3 is the date); "NONE" when empty */
    int func_type;                /* UFF_FUNC_* */
    int func_id;                  /* function identification number */
    int version;                  /* version or sequence number */
    int load_case;                /* 0 = single point excitation */
    char rsp_entity[UFF_NAME_MAX];/* response entity name; "NONE" when empty */
    int rsp_node;                 /* response node */
    int rsp_dir;                  /* response direction: +-1/2/3 = +-X/Y/Z, +-4/5/6 rotations */
    char ref_entity[UFF_NAME_MAX];/* reference entity name */
    int ref_node;                 /* reference node */
    int ref_dir;                  /* reference direction */
    int ord_data_type;            /* UFF_REAL_* / UFF_COMPLEX_*; precision of the values */
    long num_pts;                 /* number of points */
    int even;                     /* 1 even abscissa spacing, 0 uneven */
    double abscissa_min;          /* first abscissa (even spacing), axis unit (Hz, s) */
    double abscissa_inc;          /* abscissa increment (even spacing); written E13.5 */
    double z_value;               /* z-axis value */
    uff_axis abscissa, numerator, denominator, zaxis;  /* records 8, 9, 10, 11 */
    int is_complex;               /* 1 when ord_data_type is 5 or 6 */
    double *x;                    /* x: [num_pts] abscissa, axis unit; the reader always
                                     fills it (min + k*inc for even spacing); writers use
                                     it only for uneven spacing */
    double complex *y;            /* y: [num_pts] ordinate, numerator/denominator units;
                                     real data have zero imaginary part */
    /* 58b only (reader fills them; uff_write_58b takes the byte order) */
    int binary;                   /* 1 when read from a 58b dataset */
    int byte_order;               /* UFF_LITTLE_ENDIAN / UFF_BIG_ENDIAN */
    int float_format;             /* 2 = IEEE 754 (the only one read) */
    long nbytes;                  /* byte count of the binary block as read */
} uff_58;

/* A node: dataset 15 (single precision) or 2411 (double precision). */
typedef struct {
    int label;                    /* node label */
    int def_cs;                   /* definition / export coordinate system */
    int disp_cs;                  /* displacement coordinate system */
    int color;
    double x, y, z;               /* coordinates, file length unit (our outputs: metres) */
} uff_node;

/* A set of nodes as one dataset holds them. */
typedef struct {
    int dataset;                  /* 15 or 2411 */
    long nnode;
    uff_node *node;               /* node: [nnode] */
} uff_nodes;

/* Dataset 55: data at nodes, here mode shapes. */
enum { UFF_ANALYSIS_NORMAL_MODE = 2, UFF_ANALYSIS_COMPLEX_MODE = 3 };
enum { UFF_55_MAX_NDV = 6 };
typedef struct {
    char id[5][UFF_ID_MAX];       /* ID lines 1-5; "NONE" when empty */
    int model_type;               /* 1 structural */
    int analysis_type;            /* UFF_ANALYSIS_NORMAL_MODE or UFF_ANALYSIS_COMPLEX_MODE */
    int data_char;                /* 1 scalar, 2 three translations, 3 six DOF */
    int spec_data_type;           /* UFF_DATA_* (8 displacement, 11 velocity, 12 acc.) */
    int data_type;                /* 2 real or 5 complex: standard 6E13.5 layout (what
                                     pyuff and I-DEAS read, ~6 digits); 4 real or 6 complex:
                                     the same records in E20.12 (full double precision) */
    int ndv;                      /* values per node: 3 (data_char 2) or 6 (data_char 3) */
    int load_case;
    int mode_number;
    /* analysis type 3 (record 8: eigenvalue, modal A, modal B) */
    double complex eigenvalue;    /* rad/s: lambda = -zeta*w + i*w*sqrt(1-zeta^2), w = 2 pi f */
    double complex modal_a;
    double complex modal_b;
    /* analysis type 2 (record 8: frequency, modal mass, viscous and hysteretic damping);
       for type 3 the reader derives frequency_hz and damping_ratio from the eigenvalue */
    double frequency_hz;          /* undamped natural frequency, Hz */
    double modal_mass;
    double damping_ratio;         /* viscous damping ratio, 1 */
    double hysteretic_damping;    /* hysteretic damping ratio, 1 (type 2 only) */
    long nnode;
    int *node;                    /* node: [nnode] labels */
    double complex *value;        /* value: [nnode][ndv] complex (x, y, z, ...); real
                                     data have zero imaginary part */
} uff_55;

/* Dataset 82: a trace line (wireframe) through nodes; node 0 = pen up. */
typedef struct {
    int trace;                    /* trace line number */
    int color;
    char id[UFF_ID_MAX];          /* identification line */
    long nnode;
    int *node;                    /* node: [nnode] labels, 0 lifts the pen */
} uff_82;

/* Dataset 151: header. */
typedef struct {
    char model_name[UFF_ID_MAX];
    char description[UFF_ID_MAX];
    char db_program[UFF_ID_MAX];  /* program which created the database */
    char db_created[UFF_ID_MAX];  /* record 4 as text: date, time, version fields */
    char db_saved[UFF_ID_MAX];    /* record 5 as text */
    char program[UFF_ID_MAX];     /* program which wrote the universal file */
    char written[UFF_ID_MAX];     /* record 7 as text: date and time written */
} uff_151;

/* Dataset 164: units. */
typedef struct {
    int code;                     /* units code: 1 SI (m, N, degC), ... */
    char description[UFF_LABEL_MAX];
    int temp_mode;                /* 1 absolute, 2 relative */
    double length, force, temperature;  /* factors: file unit -> SI (divide a file
                                           value by the factor to get SI, per UFF) */
    double temperature_offset;
} uff_164;

/* Everything uff_read_* found in one file, in file order.  Opaque. */
typedef struct uff_file uff_file;

/* Read a whole file.  On success *out owns every dataset; free it with
 * uff_file_free().  Errors: EMA_EIO (cannot open/read), EMA_EFORMAT (file
 * and 1-based line named), EMA_ENOMEM.  *out is NULL on failure. */
ema_status uff_read_file(const char *path, uff_file **out, ema_error *err);

/* The same for a memory buffer of size bytes (need not be NUL-terminated);
 * name is used in error messages. */
ema_status uff_read_buffer(const char *name, const void *data, size_t size, uff_file **out,
                           ema_error *err);

void uff_file_free(uff_file *f);

/* Datasets read, in file order; unknown datasets are not counted. */
size_t uff_count(const uff_file *f);
/* Dataset number of dataset i: 58 (also for 58b), 15, 2411, 55, 82, 151, 164. */
int uff_type(const uff_file *f, size_t i);
/* 1-based line of dataset i's opening -1. */
long uff_line(const uff_file *f, size_t i);
/* Index of the next dataset of the given number after index `after` (pass
 * -1 to start), or -1 when none:
 *   for (long i = uff_next(f, 58, -1); i >= 0; i = uff_next(f, 58, i)) ... */
long uff_next(const uff_file *f, int type, long after);
/* Number of datasets of the given number. */
size_t uff_count_type(const uff_file *f, int type);
/* Unknown datasets skipped. */
size_t uff_skipped(const uff_file *f);

/* Typed access to dataset i; NULL when it is another kind.  Pointers stay
 * valid until uff_file_free(). */
const uff_58 *uff_get_58(const uff_file *f, size_t i);
const uff_nodes *uff_get_nodes(const uff_file *f, size_t i); /* 15 or 2411 */
const uff_55 *uff_get_55(const uff_file *f, size_t i);
const uff_82 *uff_get_82(const uff_file *f, size_t i);
const uff_151 *uff_get_151(const uff_file *f, size_t i);
const uff_164 *uff_get_164(const uff_file *f, size_t i);

/* Fill r with defaults: ID lines and names "NONE", transmissibility of
 * complex double data, even spacing, no data (x = y = NULL, num_pts 0),
 * abscissa frequency in Hz. */
void uff_58_init(uff_58 *r);
/* Fill m with defaults: ID lines "NONE", structural model, complex mode
 * (analysis 3), three translations, displacement, complex single (5),
 * ndv 3, no nodes. */
void uff_55_init(uff_55 *m);
/* Set the first-order pole of a mode: eigenvalue from frequency (Hz) and
 * viscous damping ratio, and the frequency_hz / damping_ratio fields. */
void uff_55_set_pole(uff_55 *m, double frequency_hz, double damping_ratio);

/* ASCII dataset 58.  Precision and layout follow r->ord_data_type (must
 * agree with r->is_complex); even spacing writes r->y only, uneven writes
 * x interleaved.  EMA_EARG for inconsistent fields, EMA_ENUMERIC for a
 * non-finite value, EMA_EIO for a failed write. */
ema_status uff_write_58(FILE *fp, const char *name, const uff_58 *r, ema_error *err);

/* Binary dataset 58b in the given byte order (IEEE 754), values in the
 * precision of r->ord_data_type; the header's byte count is the number of
 * bytes written in the block.  Same errors as uff_write_58. */
ema_status uff_write_58b(FILE *fp, const char *name, const uff_58 *r, int byte_order,
                         ema_error *err);

/* Dataset 15 (4I10,1P3E13.5: ~6 significant digits) for n nodes. */
ema_status uff_write_15(FILE *fp, const char *name, const uff_node *node, size_t n,
                        ema_error *err);

/* Dataset 2411 (4I10 / 1P3D25.16: full double precision) for n nodes. */
ema_status uff_write_2411(FILE *fp, const char *name, const uff_node *node, size_t n,
                          ema_error *err);

/* Dataset 55, analysis type 2 or 3, data type 2/5 (E13.5) or 4/6 (E20.12). */
ema_status uff_write_55(FILE *fp, const char *name, const uff_55 *m, ema_error *err);

/* Dataset 82 trace line. */
ema_status uff_write_82(FILE *fp, const char *name, const uff_82 *t, ema_error *err);

/* Dataset 151 header. */
ema_status uff_write_151(FILE *fp, const char *name, const uff_151 *h, ema_error *err);

/* Dataset 164 units (I10,20A1,I10 / 3D25.17 / D25.17); uff_164_si()
 * fills the SI system (code 1, factors 1, offset 273.15). */
ema_status uff_write_164(FILE *fp, const char *name, const uff_164 *u, ema_error *err);
void uff_164_si(uff_164 *u);

#endif
