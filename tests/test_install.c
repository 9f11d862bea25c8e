/* test_install.c - `make install` into a staging folder: the program, the
 * library with its headers, the man page and a pkg-config file with which
 * another C program can call the stages; every public header compiles on
 * its own as C99. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

int main(void)
{
    th_seed("test_install", 1);
    char dir[256], cmd[4096], path[1024];
    CHECK(tmpdir_make("ema_install", dir, sizeof dir) == 0, "scratch folder");
    snprintf(cmd, sizeof cmd, "make -s install DESTDIR=%s/stage PREFIX=/opt/ema >%s/make.log 2>&1",
             dir, dir);
    CHECK(run_status(cmd) == 0, "make install DESTDIR=... PREFIX=/opt/ema");
    const char *files[] = {"bin/ema", "lib/libema.a", "lib/pkgconfig/ema.pc",
                           "share/man/man1/ema.1", "include/ema/identify.h",
                           "include/ema/acq_stage.h", "include/ema/model.h",
                           "include/ema/ema_error.h"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(path, sizeof path, "%s/stage/opt/ema/%s", dir, files[i]);
        CHECK(access(path, R_OK) == 0, "installed %s", files[i]);
    }
    snprintf(path, sizeof path, "%s/stage/opt/ema/lib/pkgconfig/ema.pc", dir);
    char *pc = tmpdir_slurp(path);
    CHECK(pc && strstr(pc, "prefix=${pcfiledir}/../..") && strstr(pc, "Libs: -L${libdir} -lema"),
          "ema.pc is relocatable (DESTDIR, moved trees) and names the library");
    free(pc);

    /* another program calling a stage library through pkg-config */
    snprintf(path, sizeof path, "%s/client.c", dir);
    tmpdir_write(path, "#include <stdio.h>\n#include \"identify.h\"\n#include \"model.h\"\n"
                       "int main(void) {\n"
                       "    idf_params p = idf_default_params();\n"
                       "    mdl_spider_params sp; mdl_spider_options so; ema_error err;\n"
                       "    mdl_spider_default_params(&sp); mdl_spider_default_options(&so);\n"
                       "    mdl_model *m = NULL;\n"
                       "    mdl_spider_create(&sp, &so, &m, &err);\n"
                       "    int ok = m && mdl_ndof(m) == 11 && p.f_hi_hz > p.f_lo_hz;\n"
                       "    mdl_free(m);\n"
                       "    printf(\"%s\\n\", ema_strerror(EMA_EDATA));\n"
                       "    return ok ? 0 : 1;\n}\n");
    snprintf(cmd, sizeof cmd,
             "PKG_CONFIG_PATH=%s/stage/opt/ema/lib/pkgconfig cc -std=c99 -o %s/client %s/client.c "
             "$(PKG_CONFIG_PATH=%s/stage/opt/ema/lib/pkgconfig pkg-config "
             "--define-variable=prefix=%s/stage/opt/ema --cflags --libs ema) "
             ">%s/cc.log 2>&1 && %s/client >%s/client.out",
             dir, dir, dir, dir, dir, dir, dir, dir);
    CHECK(run_status(cmd) == 0, "a C program builds against the installed library and runs");

    /* the installed headers alone: each compiles with only the installed
     * folder on the include path, and no internal header is there */
    snprintf(cmd, sizeof cmd,
             "cd %s/stage/opt/ema/include/ema && for h in *.h; do "
             "printf '#include \"%%s\"\\n' $h | cc -std=c99 -pedantic -Wall -Wextra -Werror "
             "-I. $(pkg-config --cflags fftw3 sndfile inih jansson gsl lapacke) -x c "
             "-fsyntax-only - || exit 1; done >%s/inst_headers.log 2>&1",
             dir, dir);
    CHECK(run_status(cmd) == 0, "every installed header compiles against the installed "
          "headers alone");
    snprintf(cmd, sizeof cmd,
             "ls %s/stage/opt/ema/include/ema | grep -E '_impl\\.h$|^uff_lex\\.h$|^idf_(lscf|mle|refine)\\.h$' "
             ">/dev/null",
             dir);
    CHECK(run_status(cmd) != 0, "no internal header (*_impl.h, uff_lex.h, idf_lscf/mle/refine.h) installed");
    snprintf(path, sizeof path, "%s/stage/opt/ema/include/ema/model.h", dir);
    char *mh = tmpdir_slurp(path);
    CHECK(mh && !strstr(mh, "jansson"), "model.h does not need jansson");
    free(mh);

    snprintf(cmd, sizeof cmd, "make -s headers >%s/headers.log 2>&1", dir);
    CHECK(run_status(cmd) == 0, "every public header compiles alone as C99 -pedantic");

    snprintf(cmd, sizeof cmd, "make -s uninstall DESTDIR=%s/stage PREFIX=/opt/ema >/dev/null 2>&1",
             dir);
    CHECK(run_status(cmd) == 0, "make uninstall");
    snprintf(path, sizeof path, "%s/stage/opt/ema/bin/ema", dir);
    CHECK(access(path, F_OK) != 0, "uninstall removes the program");
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
