/* report_story.c - see report_story.h.  The report is read as a reader
 * reads it: its text with the tags taken out, section by section. */
#include "report_story.h"

#include <ctype.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tmpdir.h"

/* Words each cause is told in on the page (what a reader looks for). */
static const struct {
    const char *cause, *words;
} told[] = {
    {"body-split", "split body"},
    {"bilateral-asymmetry", "left/right asymmetry"},
    {"frequency-dependent-damping", "frequency-dependent damping"},
    {"leg-flexibility", "flexible legs"},
    {"non-uniform-input", "non-uniform plate input"},
};

static const char *words_of(const char *cause)
{
    for (size_t i = 0; i < sizeof told / sizeof *told; i++)
        if (!strcmp(told[i].cause, cause))
            return told[i].words;
    return NULL;
}

/* The text of html[a, b) with tags removed, entities for spaces and a few
 * signs decoded, runs of white space folded; malloc'd. */
static char *text_of(const char *a, const char *b)
{
    char *t = malloc((size_t)(b - a) + 1);
    size_t o = 0;
    int in_tag = 0;
    if (!t)
        return NULL;
    for (const char *p = a; p < b; p++) {
        if (*p == '<') {
            in_tag = 1;
            continue;
        }
        if (*p == '>' && in_tag) {
            in_tag = 0;
            t[o++] = ' ';
            continue;
        }
        if (in_tag)
            continue;
        if (*p == '&') {
            const char *semi = memchr(p, ';', (size_t)(b - p) < 10 ? (size_t)(b - p) : 10);
            if (semi) {
                t[o++] = !strncmp(p, "&lt;", 4) ? '<' : !strncmp(p, "&gt;", 4) ? '>'
                         : !strncmp(p, "&amp;", 5) ? '&' : ' ';
                p = semi;
                continue;
            }
        }
        t[o++] = isspace((unsigned char)*p) ? ' ' : *p;
    }
    t[o] = 0;
    size_t w = 0;
    for (size_t r = 0; r < o; r++)
        if (!(t[r] == ' ' && w > 0 && t[w - 1] == ' '))
            t[w++] = t[r];
    t[w] = 0;
    return t;
}

/* The section of html that starts at the element with id `id` and ends
 * before the next <h2 (or at end, the </header> for the first screen). */
static char *section(const char *html, const char *id, const char *end_tag)
{
    char key[64];
    snprintf(key, sizeof key, "id=\"%s\"", id);
    const char *a = strstr(html, key);
    if (!a)
        return NULL;
    const char *b = strstr(a + strlen(key), end_tag);
    return text_of(a, b ? b : a + strlen(a));
}

static int has_ci(const char *text, const char *word)
{
    size_t n = strlen(word);
    for (const char *p = text; *p; p++)
        if (!strncasecmp(p, word, n))
            return 1;
    return 0;
}

#define FAIL(...) (snprintf(why, n, __VA_ARGS__), 1)

/* The text after "Adopted:" up to the first " — " (the words in bold). */
static void adopted_words(const char *diag, char *out, size_t n)
{
    const char *a = strstr(diag, "Adopted:");
    out[0] = 0;
    if (!a)
        return;
    a += strlen("Adopted:");
    const char *b = strstr(a, "\xe2\x80\x94");
    size_t len = b ? (size_t)(b - a) : strlen(a);
    snprintf(out, n, "%.*s", (int)(len < n ? len : n - 1), a);
}

static int check_causes(const json_t *causes, const char *verdict, const char *diag,
                        const char *cli, char *why, size_t n)
{
    char adopted[512];
    adopted_words(diag, adopted, sizeof adopted);
    size_t i;
    json_t *c;
    int listed = 0;
    char cli_list[512] = "causes: ";
    json_array_foreach((json_t *)causes, i, c) {
        const char *name = json_string_value(c);
        const char *w = name ? words_of(name) : NULL;
        if (!w)
            continue;
        listed++;
        if (!has_ci(verdict, w))
            return FAIL("the first screen does not tell %s (\"%s\"): %.300s", name, w, verdict);
        if (!has_ci(adopted, w))
            return FAIL("the diagnosis section's adopted model lacks %s: %s", name, adopted);
        snprintf(cli_list + strlen(cli_list), sizeof cli_list - strlen(cli_list), "%s%s",
                 i ? ", then " : "", name);
    }
    if (listed > 1 && cli && !strstr(cli, cli_list))
        return FAIL("the CLI does not list \"%s\"", cli_list);
    if (listed && (has_ci(verdict, "cannot name") || has_ci(verdict, "calibration failed")))
        return FAIL("a cause is named but the first screen says it cannot be: %.300s", verdict);
    /* a verdict that names nothing claims no extension on the page */
    if (!listed) {
        for (size_t k = 0; k < sizeof told / sizeof *told; k++)
            if (has_ci(adopted, told[k].words))
                return FAIL("no cause in diagnosis.json, but the page adopts %s", told[k].words);
        if (has_ci(verdict, "on top of it"))
            return FAIL("no cause in diagnosis.json, but the first screen adds one on top");
    }
    return 0;
}

int report_story_check(const char *out_dir, const char *cli, char *why, size_t n)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/diagnosis.json", out_dir);
    json_error_t je;
    json_t *d = json_load_file(path, 0, &je);
    snprintf(path, sizeof path, "%.4000s/report.html", out_dir);
    char *html = tmpdir_slurp(path);
    char *verdict = html ? section(html, "verdict", "</p>") : NULL;
    char *model = html ? section(html, "model", "<h2") : NULL;
    char *diag = html ? section(html, "diagnosis", "<h2") : NULL;
    int bad = 0;
    const char *cause = d ? json_string_value(json_object_get(d, "cause")) : NULL;
    const json_t *causes = d ? json_object_get(d, "causes") : NULL;
    char line[128];
    if (!d || !cause || !json_is_array(causes))
        bad = FAIL("%s/diagnosis.json: no cause and causes", out_dir);
    else if (!html || !verdict || !model || !diag)
        bad = FAIL("%s/report.html: no first screen, model or diagnosis section", out_dir);
    else {
        const char *first = json_string_value(json_array_get(causes, 0));
        snprintf(line, sizeof line, "cause: %s ", cause);
        if (cli && !strstr(cli, line))
            bad = FAIL("the CLI's table does not say \"%s\"", line);
        else if (!first || strcmp(first, cause))
            bad = FAIL("diagnosis.json: causes[0] is not cause");
        else
            bad = check_causes(causes, verdict, diag, cli, why, n);
    }
    if (!bad && json_is_true(json_object_get(d, "calibration_failed")) &&
        has_ci(model, "calibration on all repeats: ok") && !has_ci(model, "refit on the training"))
        bad = FAIL("the model section says the calibration is fine without naming the diagnosis's "
                   "refit, which ended on a bound");
    free(verdict), free(model), free(diag), free(html);
    json_decref(d);
    return bad;
}
