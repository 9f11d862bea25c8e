/* rpt_html.c - small writers shared by the report's sections: escaping,
 * numbers for people, JSON as tables (for the collapsed "files" part),
 * figures from gnuplot and PNG files inlined into the page.
 */
#include <math.h>
#include <string.h>

#include "ema_html.h"
#include "rpt_int.h"

void rpt_esc(FILE *fp, const char *s) { ema_html_escape(fp, s); }

void rpt_fmt_thousands(char *out, size_t n, double v, int decimals)
{
    char raw[64];
    snprintf(raw, sizeof raw, "%.*f", decimals, fabs(v));
    size_t intlen = strcspn(raw, ".");
    size_t o = 0;
    if (v < 0 && o + 1 < n)
        out[o++] = '-';
    for (size_t i = 0; raw[i] && o + 2 < n; i++) {
        /* a thin group space every three digits, only for five or more
           digits (so "1000 Hz" stays as written by people) */
        if (i < intlen && i > 0 && intlen > 4 && (intlen - i) % 3 == 0)
            out[o++] = ' ';
        out[o++] = raw[i];
    }
    out[o] = '\0';
}

static const struct {
    const char *cause, *phrase;
} causes[] = {
    {"body-split", "a split body at the pedicel"},
    {"bilateral-asymmetry", "a left/right asymmetry"},
    {"frequency-dependent-damping", "frequency-dependent damping"},
    {"leg-flexibility", "flexible legs"},
    {"non-uniform-input", "a non-uniform plate input"},
    {"none", "no extension"},
    {"unexplained", "nothing the candidates explain"},
};

const char *rpt_cause_phrase(const char *cause)
{
    for (size_t i = 0; cause && i < sizeof causes / sizeof causes[0]; i++)
        if (!strcmp(cause, causes[i].cause))
            return causes[i].phrase;
    return cause ? cause : "an extension";
}

static void json_table(FILE *fp, const json_t *v, int depth)
{
    const char *key;
    json_t *val;
    size_t i;
    if (json_is_object(v)) {
        fputs("<table class=\"kv\">", fp);
        json_object_foreach((json_t *)v, key, val)
        {
            fputs("<tr><th>", fp);
            rpt_esc(fp, key);
            fputs("</th><td>", fp);
            rpt_json_html(fp, val, depth + 1);
            fputs("</td></tr>", fp);
        }
        fputs("</table>", fp);
        return;
    }
    /* an array of objects with the same keys reads best as one table */
    json_t *first = json_array_get(v, 0);
    if (json_is_object(first)) {
        fputs("<table class=\"grid\"><tr>", fp);
        json_object_foreach(first, key, val)
        {
            fputs("<th>", fp);
            rpt_esc(fp, key);
            fputs("</th>", fp);
        }
        fputs("</tr>", fp);
        json_array_foreach((json_t *)v, i, val)
        {
            fputs("<tr>", fp);
            const char *k2;
            json_t *cell;
            json_object_foreach(first, k2, cell)
            {
                fputs("<td>", fp);
                rpt_json_html(fp, json_object_get(val, k2), depth + 1);
                fputs("</td>", fp);
            }
            fputs("</tr>", fp);
        }
        fputs("</table>", fp);
        return;
    }
    json_array_foreach((json_t *)v, i, val)
    {
        if (i)
            fputs(", ", fp);
        rpt_json_html(fp, val, depth + 1);
    }
}

void rpt_json_html(FILE *fp, const json_t *v, int depth)
{
    if (!v || json_is_null(v))
        fputs("&ndash;", fp);
    else if (json_is_string(v))
        rpt_esc(fp, json_string_value(v));
    else if (json_is_integer(v))
        fprintf(fp, "%lld", (long long)json_integer_value(v));
    else if (json_is_real(v))
        fprintf(fp, "%.4g", json_real_value(v));
    else if (json_is_boolean(v))
        fputs(json_is_true(v) ? "yes" : "no", fp);
    else if (depth > 4)
        fputs("&hellip;", fp);
    else
        json_table(fp, v, depth);
}

/* Render a gnuplot figure into the page; a failed figure is an error,
 * since a report with a silently missing plot misleads. */
ema_status rpt_embed_plot(rpt_ctx *c, rpt_plot *pl, const char *caption, ema_error *err)
{
    const char *svg;
    size_t len;
    ema_status st = rpt_plot_render(pl, &svg, &len, err);
    if (st) {
        /* name the output and the figure, keeping gnuplot's own words */
        char why[EMA_ERROR_TEXT_MAX];
        snprintf(why, sizeof why, "%s", err->message);
        char path[EMA_PATH_MAX];
        ema_path_join(path, sizeof path, c->out_dir, "report.html", NULL);
        return ema_error_set(err, st, path, 0, "plot \"%.60s...\": %s", caption, why);
    }
    const char *start = strstr(svg, "<svg");
    if (!start)
        return ema_error_set(err, EMA_EDATA, rpt_gnuplot_program(), 0, "no SVG in the output");
    fputs("<figure>", c->html);
    fwrite(start, 1, len - (size_t)(start - svg), c->html);
    fputs("<figcaption>", c->html);
    rpt_esc(c->html, caption);
    fputs("</figcaption></figure>\n", c->html);
    return EMA_OK;
}

/* PNG bytes as base64 into the page, so the study plots stay inside the
 * one file. */
int rpt_embed_png(FILE *h, const char *path)
{
    static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    FILE *in = fopen(path, "rb");
    if (!in)
        return -1;
    unsigned char buf[3];
    size_t n;
    fputs("<img alt=\"study plot\" style=\"max-width:100%\" src=\"data:image/png;base64,", h);
    while ((n = fread(buf, 1, 3, in)) > 0) {
        unsigned v = (unsigned)buf[0] << 16 | (n > 1 ? (unsigned)buf[1] << 8 : 0) |
                     (n > 2 ? buf[2] : 0);
        fputc(b64[v >> 18 & 63], h);
        fputc(b64[v >> 12 & 63], h);
        fputc(n > 1 ? b64[v >> 6 & 63] : '=', h);
        fputc(n > 2 ? b64[v & 63] : '=', h);
    }
    fputs("\">\n", h);
    int bad = ferror(in);
    fclose(in);
    return bad ? -1 : 0;
}
