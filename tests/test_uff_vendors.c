/* test_uff_vendors.c - UFF files as other tools write them.
 *
 * Each file in tests/data/uff/ is written by hand to show one way a
 * vendor's export departs from the dataset descriptions (see
 * docs/uff-vendors.md); the expected values below are read off the file
 * text, not from the reader.  The reader must take each of them, and
 * still refuse a truncated dataset or a count that no writer's
 * convention explains, naming the file and the line.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "harness.h"
#include "uff.h"

#define DATA "tests/data/uff/"

static uff_file *load(const char *name, ema_error *err)
{
    uff_file *f = NULL;
    ema_error_clear(err);
    if (uff_read_file(name, &f, err) != EMA_OK)
        printf("      %s: %s (line %ld)\n", name, err->message, err->line);
    return f;
}

static const uff_82 *first_82(const uff_file *f)
{
    long i = f ? uff_next(f, 82, -1) : -1;
    return i >= 0 ? uff_get_82(f, (size_t)i) : NULL;
}

static int nodes_are(const uff_82 *t, const int *want, long n)
{
    if (!t || t->nnode != n)
        return 0;
    for (long k = 0; k < n; k++)
        if (t->node[k] != want[k])
            return 0;
    return 1;
}

static void test_trace_lines(void)
{
    ema_error err;
    /* Testlab: 9 nodes, the second 8I10 line padded with seven zeros; CR LF
     * and every line padded with blanks to 80 columns. */
    uff_file *f = load(DATA "testlab_82_zero_padded.unv", &err);
    static const int leg[9] = {1, 2, 3, 4, 5, 6, 7, 8, 9};
    const uff_82 *t = first_82(f);
    CHECK(nodes_are(t, leg, 9) && t->trace == 1 && t->color == 2 && !strcmp(t->id, "Leg L1"),
          "Testlab trace line over two zero-padded 8I10 lines: the 9 nodes announced");
    long n15 = f ? uff_next(f, 15, -1) : -1;
    const uff_nodes *ns = n15 >= 0 ? uff_get_nodes(f, (size_t)n15) : NULL;
    CHECK(ns && ns->nnode == 9 && ns->node[8].label == 9 && fabs(ns->node[8].z + 0.0045) < 1e-12 &&
              uff_count(f) == 4,
          "the same file's 151, 164 and 15 (9 nodes, last z = -0.0045)");
    uff_file_free(f);

    /* pyuff counts one plus the changes of node: "0 0" counts once. */
    f = load(DATA "pyuff_82_change_count.unv", &err);
    static const int py[7] = {1, 2, 3, 0, 0, 4, 5};
    CHECK(nodes_are(first_82(f), py, 7),
          "pyuff's trace line count (6 for 7 nodes with two pen lifts in a row): all 7 kept");
    uff_file_free(f);

    /* A count of the drawn nodes only. */
    f = load(DATA "82_drawn_count.unv", &err);
    static const int drawn[7] = {1, 2, 3, 0, 4, 5, 6};
    CHECK(nodes_are(first_82(f), drawn, 7),
          "a count that leaves the pen lift out (6 for 7 entries): all 7 kept");
    uff_file_free(f);
}

/* The file is refused with EMA_EFORMAT at `line`, naming the file, the
 * message holding `words`. */
static void expect_refusal(const char *name, long line, const char *words, const char *what)
{
    uff_file *f = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = uff_read_file(name, &f, &err);
    CHECK(st == EMA_EFORMAT && !f && !strcmp(err.file, name) && err.line == line &&
              strstr(err.message, words),
          "%s: refused at %s:%ld ('%s')", what, name, line, err.message);
    uff_file_free(f);
}

static void test_refusals(void)
{
    expect_refusal(DATA "82_truncated.unv", 6, "after 5 of the 9 nodes announced at line 3",
                   "a trace line cut short (5 of 9 nodes, then -1)");
    expect_refusal(DATA "82_too_many.unv", 5, "5 nodes listed, more than the 3 announced",
                   "5 nodes where 3 are announced and no convention explains it");
    expect_refusal(DATA "58_cut_in_data.unv", 20, "after 6 of the 16 values announced at line 15",
                   "a Testlab-style file cut inside its data block");
}

static void test_functions(void)
{
    ema_error err;
    /* Record 6 in a free layout whose reference fields are blank. */
    uff_file *f = load(DATA "58_rec6_blank_reference.unv", &err);
    const uff_58 *r = f ? uff_get_58(f, 0) : NULL;
    CHECK(r && r->func_type == 1 && r->load_case == 0 && r->rsp_node == 7 && r->rsp_dir == 3 &&
              !strcmp(r->rsp_entity, "AP") && r->ref_node == 0 && r->ref_dir == 0 &&
              !strcmp(r->ref_entity, "NONE") && r->num_pts == 4 && creal(r->y[3]) == 4.0,
          "record 6 in a free layout with blank reference fields (response AP node 7 +Z)");
    uff_file_free(f);

    /* Time data, 4 values per line, lowercase e, 3-digit exponents, CR LF,
     * Latin-1 unit, no newline after the last -1. */
    f = load(DATA "58_short_lines_lower_e.unv", &err);
    r = f ? uff_get_58(f, 0) : NULL;
    CHECK(r && r->num_pts == 6 && !r->is_complex && creal(r->y[5]) == -4.0 &&
              creal(r->y[0]) == 0.125 && fabs(r->abscissa_inc - 3.90625e-5) < 1e-18 &&
              !strcmp(r->numerator.unit, "m/s\xc2\xb2") && !strcmp(r->rsp_entity, "PLATE"),
          "time data on short lines, 3-digit lowercase exponents, CR LF, Latin-1 unit");
    uff_file_free(f);

    /* Record 7 in E20.12 columns without the z value; data in D form. */
    f = load(DATA "58_wide_rec7_blank_z.unv", &err);
    r = f ? uff_get_58(f, 0) : NULL;
    CHECK(r && r->num_pts == 2 && r->is_complex && r->abscissa_min == 2.0 &&
              r->abscissa_inc == 0.25 && r->z_value == 0.0 && r->x[1] == 2.25 &&
              r->y[1] == 0.35 + 4.0 * I && !strcmp(r->ref_entity, "plate"),
          "record 7 in wider columns with a blank z value; D exponents in the data");
    uff_file_free(f);
}

static void test_geometry_and_modes(void)
{
    ema_error err;
    /* NX: 151 with versions in record 4, 164 in mm, 2411 with D25.16, 2412. */
    uff_file *f = load(DATA "nx_2411_d_exponents.unv", &err);
    long i = f ? uff_next(f, 2411, -1) : -1;
    const uff_nodes *ns = i >= 0 ? uff_get_nodes(f, (size_t)i) : NULL;
    long u = f ? uff_next(f, 164, -1) : -1;
    const uff_164 *un = u >= 0 ? uff_get_164(f, (size_t)u) : NULL;
    CHECK(ns && ns->nnode == 3 && ns->node[2].label == 3 && ns->node[2].x == 3.0 &&
              ns->node[2].y == 6.0 && ns->node[2].z == -1.5 && ns->node[0].color == 11 &&
              un && un->code == 5 && un->length == 1000.0 && uff_skipped(f) == 1 &&
              !strcmp(uff_get_151(f, 0)->program, "Simcenter 3D 2306"),
          "NX model file: 2411 in D25.16, units in mm, 151 with versions, 2412 skipped");
    uff_file_free(f);

    /* Complex mode, record 7 with only its four integers, six DOF per node
     * over two lines, the second node written with tabs and blanks. */
    f = load(DATA "55_six_dof_two_lines_tabs.unv", &err);
    const uff_55 *m = f ? uff_get_55(f, 0) : NULL;
    CHECK(m && m->nnode == 2 && m->ndv == 6 && m->mode_number == 1 && m->load_case == 1 &&
              m->node[1] == 2 && m->value[5] == 0.6 - 0.1 * I && m->value[11] == 1.2 + 0.2 * I &&
              m->eigenvalue == -1.0 + 62.8 * I,
          "dataset 55: six DOF per node over two lines, short record 7, tab-separated values");
    uff_file_free(f);
}

int main(void)
{
    th_seed("test_uff_vendors", 1);
    test_trace_lines();
    test_refusals();
    test_functions();
    test_geometry_and_modes();
    return th_done();
}
