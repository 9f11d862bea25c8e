/* rpt_files.c - the last parts of the page: the plots of parametric
 * studies run into OUT_DIR, and the collapsed "files" part that shows what
 * each input file holds under its own keys, for whoever needs the raw
 * figures the rest of the page turns into sentences and tables.
 */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "idf_modes_json.h"
#include "rpt_int.h"

static int cmp_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Plots of `ema study NAME -o OUT_DIR/study...` when they were run. */
ema_status rpt_study_section(rpt_ctx *c, ema_error *err)
{
    DIR *top = opendir(c->out_dir);
    if (!top)
        return ema_error_set(err, EMA_EIO, c->out_dir, 0, "cannot list the folder");
    char *names[256];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(top)) && n < 256) {
        if (strncmp(e->d_name, "study", 5) != 0)
            continue;
        char dir[EMA_PATH_MAX];
        if (ema_path_join(dir, sizeof dir, c->out_dir, e->d_name, NULL))
            continue;
        DIR *sd = opendir(dir);
        if (!sd)
            continue;
        struct dirent *f;
        while ((f = readdir(sd)) && n < 256) {
            size_t len = strlen(f->d_name);
            if (len < 5 || strcmp(f->d_name + len - 4, ".png") != 0)
                continue;
            char path[EMA_PATH_MAX];
            if (ema_path_join(path, sizeof path, dir, f->d_name, NULL))
                continue;
            names[n] = strdup(path);
            if (names[n])
                n++;
        }
        closedir(sd);
    }
    closedir(top);
    if (!n)
        return EMA_OK;
    qsort(names, (size_t)n, sizeof names[0], cmp_name);
    fputs("<h2>Parametric studies</h2>\n", c->html);
    ema_status st = EMA_OK;
    for (int i = 0; i < n; i++) {
        if (!st) {
            fputs("<figure>", c->html);
            if (rpt_embed_png(c->html, names[i]))
                st = ema_error_set(err, EMA_EIO, names[i], 0, "cannot read the plot");
            fputs("<figcaption>", c->html);
            rpt_esc(c->html, strrchr(names[i], '/') + 1);
            fputs("</figcaption></figure>\n", c->html);
        }
        free(names[i]);
    }
    return st;
}

static void raw_file(FILE *h, const char *name, const json_t *j, const char *const *skip)
{
    if (!j)
        return;
    fprintf(h, "<details><summary>%s</summary>\n<table class=\"kv\">", name);
    const char *key;
    json_t *v;
    json_object_foreach((json_t *)j, key, v)
    {
        int skipped = 0;
        for (int k = 0; skip && skip[k]; k++)
            skipped |= !strcmp(key, skip[k]);
        fputs("<tr><th>", h);
        rpt_esc(h, key);
        fputs("</th><td>", h);
        if (skipped)
            fputs("<i>(shown above)</i>", h);
        else
            rpt_json_html(h, v, 1);
        fputs("</td></tr>", h);
    }
    fputs("</table></details>\n", h);
}

/* The JSON files are shown as their writers put the typed results (write -> read -> write is
 * byte-identical, so this is the file). */
ema_status rpt_files_section(rpt_ctx *c, ema_error *err)
{
    FILE *h = c->html;
    static const char *const acq_skip[] = {"points", NULL};
    static const char *const modes_skip[] = {"points", NULL};
    static const char *const fit_skip[] = {"model", "parameters", NULL};
    fputs("<details id=\"files\"><summary>Files: what the stages wrote, under their own "
          "keys</summary>\n",
          h);
    ema_json_guard g = {0};
    json_t *acq = c->acq ? acq_file_json(c->acq, &g) : NULL;
    json_t *modes = c->mf ? idf_modes_json(c->mf, &g) : NULL;
    json_t *fit = c->fit ? fit_result_json(c->fit, NULL) : NULL;
    json_t *diag = c->diag ? diag_result_json(c->diag, NULL) : NULL;
    if ((c->acq && !acq) || (c->mf && !modes) || g.unbuilt || (c->fit && !fit) ||
        (c->diag && !diag)) {
        json_decref(acq), json_decref(modes), json_decref(fit), json_decref(diag);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the files part");
    }
    raw_file(h, "acquire.json", acq, acq_skip);
    json_decref(acq);
    raw_file(h, "modes.json", modes, modes_skip);
    json_decref(modes);
    raw_file(h, "fit.json", fit, fit_skip);
    json_decref(fit);
    if (diag) {
        const char *parts[] = {"decision", "gain", "baseline_failures", "patterns"};
        fputs("<details><summary>diagnosis.json</summary>\n", h);
        for (int k = 0; k < 4; k++) {
            json_t *v = json_object_get(diag, parts[k]);
            if (!v)
                continue;
            fprintf(h, "<details><summary>%s</summary>\n", parts[k]);
            rpt_json_html(h, v, 0);
            fputs("</details>\n", h);
        }
        fputs("</details>\n", h);
    }
    json_decref(diag);
    fputs("</details>\n", h);
    return EMA_OK;
}
