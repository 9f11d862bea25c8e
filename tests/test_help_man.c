/* test_help_man.c - `ema --help`, each `ema COMMAND --help` and the man
 * page docs/ema.1 agree: the page has an entry for every command the
 * program lists, names every long option of that command's help in it, and
 * names no option the help does not have.  --help, --quiet and the --out
 * spelling of --output are described once for all commands, in the page's
 * opening paragraph of COMMANDS, which must say so. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

enum { MAX_OPTS = 64, OPT_LEN = 40 };

typedef struct {
    char name[MAX_OPTS][OPT_LEN];
    int n;
} optset;

static int has(const optset *s, const char *name)
{
    for (int i = 0; i < s->n; i++)
        if (!strcmp(s->name[i], name))
            return 1;
    return 0;
}

/* Every "--word" of text (roff's "\-\-word" read as "--word") into s. */
static void long_options(const char *text, optset *s)
{
    s->n = 0;
    for (const char *p = text; *p; p++) {
        int roff = !strncmp(p, "\\-\\-", 4);
        if (!roff && strncmp(p, "--", 2))
            continue;
        if (p > text && !roff && (p[-1] == '-' || p[-1] == '\\'))
            continue;
        const char *w = p + (roff ? 4 : 2);
        char name[OPT_LEN];
        size_t n = 0;
        while (n + 1 < sizeof name &&
               ((*w >= 'a' && *w <= 'z') || (*w >= '0' && *w <= '9') || *w == '-' ||
                (w[0] == '\\' && w[1] == '-'))) {
            if (*w == '\\')
                w++;
            name[n++] = *w++;
        }
        name[n] = '\0';
        if (n >= 1 && name[0] != '-' && !has(s, name) && s->n < MAX_OPTS)
            snprintf(s->name[s->n++], OPT_LEN, "%s", name);
        p = w - 1;
    }
}

/* The man page's entry for cmd: from its ".BI \"cmd ..." tag to the next
 * .TP, .PP or .SH; NULL when there is none.  Caller frees. */
static char *man_entry(const char *man, const char *cmd)
{
    char tag[64];
    snprintf(tag, sizeof tag, "\n.BI \"%s", cmd);
    size_t tl = strlen(tag);
    for (const char *p = strstr(man, tag); p; p = strstr(p + 1, tag)) {
        if (p[tl] != ' ' && p[tl] != '"')
            continue;
        const char *end = p + tl, *q;
        size_t len = strlen(end);
        static const char *const stops[] = {"\n.TP", "\n.PP", "\n.SH"};
        for (size_t i = 0; i < 3; i++)
            if ((q = strstr(end, stops[i])) && (size_t)(q - end) < len)
                len = (size_t)(q - end);
        char *out = malloc((size_t)(end - p) + len + 1);
        if (out)
            snprintf(out, (size_t)(end - p) + len + 1, "%s", p);
        return out;
    }
    return NULL;
}

int main(void)
{
    th_seed("test_help_man", 1);
    char dir[256], out[512], cmd[1024];
    CHECK(tmpdir_make("ema_helpman", dir, sizeof dir) == 0, "scratch folder");
    snprintf(out, sizeof out, "%s/help.txt", dir);
    char *man = tmpdir_slurp("docs/ema.1");
    CHECK(man != NULL, "docs/ema.1 can be read");
    snprintf(cmd, sizeof cmd, "%s --help >%s 2>&1", th_ema_bin(), out);
    char *top = run_status(cmd) == 0 ? tmpdir_slurp(out) : NULL;
    CHECK(top && strstr(top, "\ncommands:\n"), "ema --help lists the commands");
    if (!man || !top) {
        free(man), free(top);
        return th_done();
    }
    const char *sec = strstr(man, "\n.SH COMMANDS\n");
    const char *first = sec ? strstr(sec, "\n.TP") : NULL;
    size_t open_len = sec && first ? (size_t)(first - sec) : 0;
    char *opening = strndup(sec ? sec : "", open_len);
    optset all;
    long_options(opening ? opening : "", &all);
    static const char *const shared[] = {"help", "quiet", "output", "out"};
    for (size_t i = 0; i < sizeof shared / sizeof shared[0]; i++)
        CHECK(has(&all, shared[i]), "the opening of COMMANDS in the man page describes --%s",
              shared[i]);
    int ncmd = 0;
    for (char *line = strstr(top, "\ncommands:\n") + 11, *nl; (nl = strchr(line, '\n'));
         line = nl + 1) {
        char name[32];
        if (strncmp(line, "  ", 2) || sscanf(line, "%31s", name) != 1)
            break;
        ncmd++;
        char *entry = man_entry(man, name);
        CHECK(entry != NULL, "the man page has an entry for 'ema %s'", name);
        snprintf(cmd, sizeof cmd, "%s %s --help >%s 2>&1", th_ema_bin(), name, out);
        char *help = run_status(cmd) == 0 ? tmpdir_slurp(out) : NULL;
        CHECK(help != NULL, "ema %s --help exits 0", name);
        if (entry && help) {
            optset h, m;
            long_options(help, &h);
            long_options(entry, &m);
            int missing = 0, extra = 0;
            for (int i = 0; i < h.n; i++) {
                const char *o = h.name[i];
                int ok = has(&m, o) || has(&all, o) ||
                         (!strcmp(o, "output") && strstr(entry, "\\-o"));
                if (!ok)
                    printf("#   ema %s --%s: in --help, not in the man page\n", name, o), missing++;
            }
            for (int i = 0; i < m.n; i++)
                if (!has(&h, m.name[i]))
                    printf("#   ema %s --%s: in the man page, not in --help\n", name, m.name[i]),
                        extra++;
            CHECK(missing == 0, "the man page names every option of 'ema %s --help' (%d of %d "
                  "missing)", name, missing, h.n);
            CHECK(extra == 0, "the man page names no option 'ema %s' lacks (%d)", name, extra);
        }
        free(entry), free(help);
    }
    CHECK(ncmd >= 12, "ema --help lists %d commands", ncmd);
    free(opening), free(man), free(top);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
