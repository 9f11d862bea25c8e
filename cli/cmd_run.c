/* cmd_run.c - `ema run SESSION -o OUT`: every stage in process, in order.
 *
 * Each stage writes its own outputs atomically, so a failure part-way
 * leaves the earlier stages' files whole and no file of the failed stage.
 * run.json is written last, only when every stage succeeded: `ema batch`
 * takes its presence (newer than the inputs) as "this session is done".
 */
#include <errno.h>
#include <getopt.h>
#include <jansson.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "acq_file.h"
#include "acq_stage.h"
#include "atomic_file.h"
#include "cli.h"
#include "cli_progress.h"
#include "diag.h"
#include "fit_stage.h"
#include "identify.h"
#include "json_out.h"
#include "report.h"

static void usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema run SESSION_DIR -o OUT_DIR [--pick F,...] [--drop F,...] [--cues] [-j N]\n"
            "               [--quiet]\n\n"
            "Runs every stage on one recording session: acquire (transmissibilities),\n"
            "identify (modes), fit (calibrated model), diagnose (what the model gets wrong,\n"
            "the cause, the gain), report (report.html), each writing\n"
            "into OUT_DIR as docs/outputs.md describes, then OUT_DIR/run.json with the\n"
            "time each stage took.  Prints identified vs model modes (Table 2) and the\n"
            "diagnosis on stdout.\n"
            "  -o, --output DIR  where the results go (created if missing)\n"
            "      --pick F,...  identify: force a mode within 10 %% of each frequency (Hz)\n"
            "      --drop F,...  identify: drop the modes within 10 %% of each frequency (Hz)\n"
            "      --json        print a JSON summary on stdout (stage times, modes, cause)\n"
            "      --cues        also what the legs sense of a substrate wave and their\n"
            "                    acuity of direction (ema cues, its defaults), in the report\n"
            "  -j, --threads N   threads for independent fits (default: EMA_THREADS, else\n"
            "                    the machine's cores); results do not depend on it\n"
            "  -q, --quiet       no progress or notes on stderr\n");
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The stage running now, for the progress line. */
enum { NSTAGE = 5 };
typedef struct {
    cli_progress bar;
    int index;          /* 1..NSTAGE */
    const char *name;
    double started_s;
} run_progress;

/* A stage begins: on a terminal the progress line names it; elsewhere a
 * plain line does (`what` adds the session for acquire). */
static void stage_begin(run_progress *rp, int index, const char *name, const char *what)
{
    rp->index = index;
    rp->name = name;
    rp->started_s = now_s();
    if (rp->bar.on)
        cli_progress_show(&rp->bar, "run: [%d/%d] %s%s%s", index, NSTAGE, name, what ? " " : "",
                          what ? what : "");
    else
        cli_note("run: %s%s%s", name, what ? " " : "", what ? what : "");
}

/* A progress line from a slow stage (fit, diagnose): redrawn in place on
 * a terminal with the stage's elapsed time, a plain line elsewhere. */
static void note_progress(const char *line, void *user)
{
    run_progress *rp = user;
    if (!rp->bar.on) {
        cli_note("%s", line);
        return;
    }
    char el[32];
    cli_duration(now_s() - rp->started_s, el, sizeof el);
    cli_progress_show(&rp->bar, "run: [%d/%d] %s %s: %s", rp->index, NSTAGE, rp->name, el, line);
}

/* A note that must stay on screen (dropped repeats, mode count). */
static void note_dropped(void *user, const char *file, long line, const char *message)
{
    run_progress *rp = user;
    cli_progress_clear(&rp->bar);
    if (line > 0)
        cli_note("ema: %s:%ld: %s", file, line, message);
    else
        cli_note("ema: %s: %s", file, message);
}

/* A stage failed: the progress line gives way to the message. */
static int stage_fail(run_progress *rp, const ema_error *err)
{
    cli_progress_clear(&rp->bar);
    return cli_fail(err);
}

typedef struct {
    const char *name;
    double seconds;
} stage_time;

static ema_status write_run_json(const char *session, const char *out_dir,
                                 const stage_time *t, int n, ema_error *err)
{
    ema_json_guard g = {0};
    json_t *root = json_object();
    json_t *stages = json_array();
    ema_jset(&g, root, "ema_version", json_string(EMA_VERSION));
    ema_jset(&g, root, "session", json_string(session));
    /* the id of the session the stages read, which the other files carry */
    char path[EMA_PATH_MAX];
    acq_file *af = NULL;
    ema_status st = ema_path_join(path, sizeof path, out_dir, "acquire.json", err);
    if (!st)
        st = acq_file_read(path, &af, err);
    if (!st && af->session_id[0])
        ema_jset(&g, root, "session_id", json_string(af->session_id));
    acq_file_free(af);
    ema_jset(&g, root, "status", json_string("ok"));
    double total = 0;
    for (int i = 0; i < n; i++) {
        json_t *s = json_object();
        ema_jset(&g, s, "stage", json_string(t[i].name));
        ema_jset(&g, s, "seconds", ema_jreal(&g, "seconds", t[i].seconds));
        ema_jappend(&g, stages, "stages", s);
        total += t[i].seconds;
    }
    ema_jset(&g, root, "stages", stages);
    ema_jset(&g, root, "total_seconds", ema_jreal(&g, "total_seconds", total));
    if (!st)
        st = ema_path_join(path, sizeof path, out_dir, "run.json", err);
    if (!st)
        st = ema_json_write(root, &g, path, err);
    json_decref(root);
    return st;
}

/* The --json summary: run.json plus the modes and the diagnosis' verdict,
 * for scripts that drive ema. */
static ema_status print_summary(const char *out_dir, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, out_dir, "run.json", err);
    json_t *run = st ? NULL : ema_json_read(path, err);
    if (!run)
        return err->code;
    ema_json_guard g = {0};
    json_t *modes = json_array();
    idf_modes_file *mf = NULL;
    if (!(st = ema_path_join(path, sizeof path, out_dir, "modes.json", err)))
        st = idf_modes_read(path, &mf, err);
    for (int i = 0; !st && i < mf->res.nmode; i++)
        ema_jappend(&g, modes, "modes",
                    json_pack("{s:f,s:f}", "frequency_hz", mf->res.modes[i].freq_hz,
                              "damping_ratio", mf->res.modes[i].zeta));
    idf_modes_free(mf);
    ema_jset(&g, run, "modes", modes);
    diag_result *d = NULL;
    if (!st && !(st = ema_path_join(path, sizeof path, out_dir, "diagnosis.json", err)))
        st = diag_result_read(path, &d, err);
    if (!st) {
        /* the gain object as diagnosis.json has it */
        ema_json_guard dg = {0};
        json_t *dj = diag_result_json(d, &dg);
        ema_jset(&g, run, "cause", json_string(diag_verdict_name(d->verdict)));
        ema_jset(&g, run, "causes", dj ? json_incref(json_object_get(dj, "causes")) : NULL);
        ema_jset(&g, run, "gain", dj ? json_incref(json_object_get(dj, "gain")) : NULL);
        json_decref(dj);
    }
    diag_result_free(d);
    if (st) {
        json_decref(run);
        return st;
    }
    ema_jset(&g, run, "out_dir", json_string(out_dir));
    if (g.unbuilt) {
        json_decref(run);
        return ema_error_set(err, EMA_ENOMEM, "stdout", 0,
                             "out of memory building the summary (first value lost: %s)",
                             g.first_unbuilt);
    }
    int bad = json_dumpf(run, stdout, JSON_INDENT(2) | JSON_PRESERVE_ORDER) != 0 ||
              fputc('\n', stdout) == EOF;
    json_decref(run);
    return bad ? ema_error_set(err, EMA_EIO, "stdout", 0, "cannot write") : EMA_OK;
}

/* Every file a run writes (docs/outputs.md), removed before it starts: a
 * run that stops part-way must not leave a later stage's file of an
 * earlier run beside its own (acquire of one session, the diagnosis of
 * another).  0, or EMA_EXIT_FAIL after printing which file stayed. */
static int remove_outputs(const char *out_dir)
{
    static const char *const names[] = {
        "run.json",         "report.html",   "diagnosis.json",  "fit.json",
        "modes.json",       "modes.uff",     "stabilisation.csv", "acquire.json",
        "frf.uff",          "coherence.uff", "frf_repeats.uff", "frf_h2.uff",
        "frf_sigma.uff",    CUES_JSON,       CUES_CSV,          CUES_ACUITY_GP,
        CUES_LEGS_GP,       "cues_acuity.png", "cues_legs.png"};
    ema_error err;
    ema_error_clear(&err);
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        char path[EMA_PATH_MAX];
        if (ema_path_join(path, sizeof path, out_dir, names[i], &err))
            return cli_fail(&err);
        if (unlink(path) != 0 && errno != ENOENT) {
            ema_error_set(&err, EMA_EIO, path, 0, "cannot remove the earlier run's file: %s",
                          strerror(errno));
            return cli_fail(&err);
        }
    }
    return 0;
}

int ema_cmd_run(int argc, char **argv)
{
    static const struct option opts[] = {{"output", required_argument, NULL, 'o'},
                                          {"pick", required_argument, NULL, 'p'},
                                          {"drop", required_argument, NULL, 'd'},
                                          {"quiet", no_argument, NULL, 'q'},
                                          {"json", no_argument, NULL, 'J'},
                                          {"cues", no_argument, NULL, 'C'},
                                          {"threads", required_argument, NULL, 'j'},
                                          {"help", no_argument, NULL, 'h'},
                                          {NULL, 0, NULL, 0}};
    const char *out_dir = NULL;
    int json_out = 0, cues = 0;
    idf_params idp = idf_default_params();
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:j:qh", opts, NULL)) != -1) {
        switch (c) {
        case 'o': out_dir = optarg; break;
        case 'p':
            if ((idp.npick = cli_parse_doubles(optarg, idp.pick_hz, IDF_MAX_LIST)) < 1)
                return cli_usage_error("run", "--pick '%s' is not a list of frequencies",
                                       optarg);
            break;
        case 'd':
            if ((idp.ndrop = cli_parse_doubles(optarg, idp.drop_hz, IDF_MAX_LIST)) < 1)
                return cli_usage_error("run", "--drop '%s' is not a list of frequencies",
                                       optarg);
            break;
        case 'q': cli_quiet = 1; break;
        case 'J': json_out = 1; break;
        case 'C': cues = 1; break;
        case 'j':
            if (cli_threads_option("run", optarg))
                return EMA_EXIT_USAGE;
            break;
        case 'h': usage(stdout); return EMA_EXIT_OK;
        default: return cli_usage_error("run", "unknown option");
        }
    }
    if (optind != argc - 1 || !out_dir)
        return cli_usage_error("run", "needs SESSION_DIR and -o OUT_DIR");
    const char *session = argv[optind];
    if (cli_check_picks("run", &idp))
        return EMA_EXIT_USAGE;
    if (cli_need_folder("run", session))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    stage_time t[6];
    int n = 0;
    double t0;

    /* every stage's memory first: a run refused at the fit would have
       spent the acquisition and identification for nothing */
    static const char *const stages[NSTAGE] = {"acquire", "identify", "fit", "diagnose", "report"};
    for (int i = 0; i < NSTAGE; i++)
        if (cli_memory_check(stages[i], out_dir))
            return EMA_EXIT_FAIL;
    if (cli_lock_out(out_dir, 1) || remove_outputs(out_dir))
        return EMA_EXIT_FAIL;

    run_progress rp;
    cli_progress_init(&rp.bar);

    stage_begin(&rp, 1, "acquire", session);
    acq_params ap = acq_default_params();
    t0 = now_s();
    if (acq_stage_run(session, out_dir, &ap, note_dropped, &rp, &err))
        return stage_fail(&rp, &err);
    t[n++] = (stage_time){"acquire", now_s() - t0};

    stage_begin(&rp, 2, "identify", NULL);
    int nmode = 0;
    t0 = now_s();
    if (idf_stage_run(out_dir, &idp, &nmode, &err))
        return stage_fail(&rp, &err);
    t[n++] = (stage_time){"identify", now_s() - t0};
    cli_progress_clear(&rp.bar);
    cli_note("run: %d modes identified", nmode);

    stage_begin(&rp, 3, "fit", NULL);
    fit_stage_params fp = fit_stage_default_params();
    fp.progress = note_progress;
    fp.progress_user = &rp;
    t0 = now_s();
    if (fit_stage_run(out_dir, session, &fp, &err))
        return stage_fail(&rp, &err);
    t[n++] = (stage_time){"fit", now_s() - t0};

    stage_begin(&rp, 4, "diagnose", NULL);
    diag_params dp = diag_default_params();
    dp.progress = note_progress;
    dp.progress_user = &rp;
    t0 = now_s();
    if (diag_stage_run(out_dir, session, &dp, &err))
        return stage_fail(&rp, &err);
    t[n++] = (stage_time){"diagnose", now_s() - t0};

    if (cues) {
        cli_progress_clear(&rp.bar);
        cli_note("run: cues");
        cues_params cp;
        cues_default_params(&cp);
        t0 = now_s();
        int rc = cli_cues_stage(out_dir, &cp, 0);
        if (rc != EMA_EXIT_OK)
            return rc;
        t[n++] = (stage_time){"cues", now_s() - t0};
    }

    stage_begin(&rp, 5, "report", NULL);
    rpt_params rp_params = rpt_default_params();
    t0 = now_s();
    if (rpt_stage_run(out_dir, &rp_params, &err))
        return stage_fail(&rp, &err);
    t[n++] = (stage_time){"report", now_s() - t0};
    cli_progress_clear(&rp.bar);

    if (write_run_json(session, out_dir, t, n, &err))
        return cli_fail(&err);
    if (json_out) {
        if (print_summary(out_dir, &err))
            return cli_fail(&err);
    } else {
        /* the two tables a technician reads first: Table 2 and the diagnosis */
        int rc = cli_print_table(fit_stage_table, out_dir);
        if (rc != EMA_EXIT_OK)
            return rc;
        fputs("\n", stdout);
        rc = cli_print_table(diag_stage_table, out_dir);
        if (rc != EMA_EXIT_OK)
            return rc;
    }
    double total = 0;
    for (int i = 0; i < n; i++)
        total += t[i].seconds;
    cli_note("run: done in %.1f s; results in %s/ (report.html, modes.json, fit.json, "
             "diagnosis.json)",
             total,
             out_dir);
    return EMA_EXIT_OK;
}
