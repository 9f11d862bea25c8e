/* rpt_cues.c - the report's "Direction sensing" section, drawn from
 * cues.json when `ema cues` (or `ema run --cues`) wrote one: each model's
 * acuity against the propagation reference, a polar plot and the acuity
 * line by line (docs/cues.md). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "cues_stage.h"
#include "rpt_int.h"

/* The model's band acuity at azimuth az_deg (a multiple of 5). */
static double at_az(const cues_model *m, double az_deg)
{
    return m->acuity_deg[(int)lround(az_deg / 5.0) % CUES_NAZ];
}

static void table(FILE *h, const cues_file *f)
{
    int ref = cues_file_find(f, "propagation");
    fputs("<table><tr><th>model</th><th>from</th><th>mean acuity (&deg;)</th>"
          "<th>ahead (0&deg;)</th><th>right (90&deg;)</th><th>behind (180&deg;)</th>"
          "<th>left (270&deg;)</th><th>best &ndash; worst</th><th>mean vs propagation</th></tr>\n",
          h);
    for (int i = 0; i < f->nmodel; i++) {
        const cues_model *m = &f->model[i];
        double lo = HUGE_VAL, hi = 0;
        for (int a = 0; a < CUES_NAZ; a++) {
            lo = fmin(lo, m->acuity_deg[a]);
            hi = fmax(hi, m->acuity_deg[a]);
        }
        fputs("<tr><td>", h);
        rpt_esc(h, m->name);
        fputs("</td><td>", h);
        rpt_esc(h, m->source);
        fprintf(h, "</td><td>%.3g</td><td>%.3g</td><td>%.3g</td><td>%.3g</td><td>%.3g</td>"
                   "<td>%.3g &ndash; %.3g</td><td>",
                m->mean_acuity_deg, at_az(m, 0), at_az(m, 90), at_az(m, 180), at_az(m, 270), lo,
                hi);
        if (ref >= 0 && ref != i)
            fprintf(h, "%+.0f %%", 100 * (m->mean_acuity_deg / f->model[ref].mean_acuity_deg - 1));
        fputs("</td></tr>\n", h);
    }
    fputs("</table>\n", h);
}

/* Names go into the script only through plain characters. */
static void title(FILE *s, const char *name)
{
    for (; *name; name++)
        fputc(strchr(" .,+-_:", *name) || (*name >= '0' && *name <= '9') ||
                      (*name >= 'a' && *name <= 'z') || (*name >= 'A' && *name <= 'Z')
                  ? *name
                  : '_',
              s);
}

static ema_status polar(rpt_ctx *c, const cues_file *f, ema_error *err)
{
    rpt_plot *pl = rpt_plot_create(560, 560);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fputs("$A << EOD\n", s);
    for (int a = 0; a <= CUES_NAZ; a++) {
        fprintf(s, "%g", 5.0 * a);
        for (int i = 0; i < f->nmodel; i++)
            fprintf(s, " %.5g", f->model[i].acuity_deg[a % CUES_NAZ]);
        fputc('\n', s);
    }
    fputs("EOD\nset polar\nset angles degrees\nset theta top clockwise\nset grid polar 30\n"
          "set ttics 0,30\nunset border\nunset xtics\nunset ytics\nset rtics\nset size square\n"
          "set key outside bottom center\nplot ", s);
    for (int i = 0; i < f->nmodel; i++) {
        fprintf(s, "%s$A using 1:%d with lines lw 2 title '", i ? ", " : "", i + 2);
        title(s, f->model[i].name);
        fputs("'", s);
    }
    fputc('\n', s);
    ema_status st = rpt_embed_plot(c, pl, "Acuity (degrees, the Cramer-Rao bound on the "
                                          "source's azimuth) by azimuth: 0 ahead, the spider's "
                                          "right clockwise, seen from above", err);
    rpt_plot_free(pl);
    return st;
}

static ema_status by_line(rpt_ctx *c, const cues_file *f, ema_error *err)
{
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 380);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    static const int az[2] = {0, 18}; /* 0 and 90 degrees */
    fputs("$L << EOD\n", s);
    for (int k = 0; k < f->nf; k++) {
        fprintf(s, "%g", f->freq_hz[k]);
        for (int q = 0; q < 2; q++)
            for (int i = 0; i < f->nmodel; i++)
                fprintf(s, " %.5g", f->model[i].acuity_line_deg[(size_t)az[q] * f->nf + k]);
        fputc('\n', s);
    }
    fprintf(s, "EOD\nset multiplot layout 1,2\nset logscale y\nset xlabel 'f (Hz)'\n"
               "set ylabel 'acuity from this line alone (deg)'\nset yrange [:%g]\n"
               "set key top right\n", f->cap_deg);
    for (int q = 0; q < 2; q++) {
        fprintf(s, "set title 'source %s'\nplot ", q ? "to the right (90 deg)" : "ahead (0 deg)");
        for (int i = 0; i < f->nmodel; i++) {
            fprintf(s, "%s$L using 1:%d with linespoints title '", i ? ", " : "",
                    2 + q * f->nmodel + i);
            title(s, f->model[i].name);
            fputs("'", s);
        }
        fputc('\n', s);
    }
    fputs("unset multiplot\n", s);
    ema_status st = rpt_embed_plot(c, pl, "Acuity line by line: which frequencies carry the "
                                          "direction", err);
    rpt_plot_free(pl);
    return st;
}

ema_status rpt_cues_section(rpt_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    struct stat sb;
    if (ema_path_join(path, sizeof path, c->out_dir, CUES_JSON, err))
        return err->code;
    if (stat(path, &sb) != 0)
        return EMA_OK;
    cues_file *f = NULL;
    ema_status st = cues_file_read(path, &f, err);
    if (st)
        return st;
    FILE *h = c->html;
    /* `ema run` without --cues refits the models and leaves an older
       cues.json behind: say so rather than show it as these models' */
    const char *newer = NULL;
    static const char *const models[2] = {"fit.json", "diagnosis.json"};
    for (int i = 0; i < 2 && !newer; i++) {
        char mp[EMA_PATH_MAX];
        struct stat mb;
        if (!ema_path_join(mp, sizeof mp, c->out_dir, models[i], NULL) && stat(mp, &mb) == 0 &&
            (mb.st_mtim.tv_sec > sb.st_mtim.tv_sec ||
             (mb.st_mtim.tv_sec == sb.st_mtim.tv_sec && mb.st_mtim.tv_nsec > sb.st_mtim.tv_nsec)))
            newer = models[i];
    }
    fprintf(h, "<h2 id=\"cues\">Direction sensing</h2>\n<p>A point source on the substrate "
               "%.3g m from the body's centre at every azimuth; a wave of %.4g m/s, "
               "attenuation %.4g 1/m%s; each leg senses its joint's deformation, with noise "
               "%.3g (the wave's motion at the centre, per leg and 1-Hz line) over "
               "%g&ndash;%g Hz. The acuity is the Cram&eacute;r&ndash;Rao bound on the "
               "azimuth from all eight legs (<code>ema cues</code>, docs/cues.md). "
               "<em>propagation</em> is a frame of sensors the body does not move: the "
               "difference is what the spider's own dynamics do to its sense of "
               "direction.</p>\n",
            f->wave.distance_m, f->wave.speed_m_s, f->wave.attenuation_per_m,
            f->wave.q > 0 ? ", with a quality factor" : "", f->wave.noise, f->wave.band_hz[0],
            f->wave.band_hz[1]);
    if (newer)
        fprintf(h, "<p class=\"failed\">cues.json is older than %s: these cues are of models "
                   "fitted before; <code>ema cues</code> makes them again.</p>\n",
                newer);
    if (f->wave.q > 0)
        fprintf(h, "<p class=\"note\">Quality factor %.3g.</p>\n", f->wave.q);
    table(h, f);
    st = polar(c, f, err);
    if (!st)
        st = by_line(c, f, err);
    cues_file_free(f);
    return st;
}
