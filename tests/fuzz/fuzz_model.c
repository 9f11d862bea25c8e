/* fuzz_model.c - libFuzzer target for model JSON files (mdl_from_json, the
 * reader of `ema study --model` files and of the model inside fit.json).
 *
 * Every input must either be refused (jansson's parse error, or
 * mdl_from_json failing with a code and a message naming the file) or give
 * a model whose modes and transmissibilities are computed without fault:
 * finite, or refused with an error.  A model read is written back through
 * mdl_to_json and must read again with the same parameters.
 */
#include <complex.h>
#include <math.h>

#include "model_json.h"
#include "fuzz_common.h"
#include "model.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

enum { FZMD_MAX_DOF = 40 };

/* Modes and a few transmissibility lines: finite or an error. */
static void fzmd_solve(mdl_model *m)
{
    int nd = mdl_ndof(m);
    if (nd < 1 || nd > FZMD_MAX_DOF)
        return;
    mdl_mode modes[FZMD_MAX_DOF];
    int nmode = 0;
    ema_error err;
    ema_status st = mdl_modes(m, &nmode, modes, NULL, NULL, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 0);
    } else {
        if (nmode < 0 || nmode > nd)
            abort();
        for (int r = 0; r < nmode; r++)
            if (!isfinite(modes[r].f_hz) || !isfinite(modes[r].zeta))
                abort();
    }
    static const double f[3] = {5.0, 60.0, 400.0};
    double complex t[FZMD_MAX_DOF * 3];
    mdl_input in;
    mdl_input_default(&in);
    st = mdl_transmissibility(m, &in, 3, f, t, NULL, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 0);
        return;
    }
    for (int k = 0; k < 3 * nd; k++)
        if (!isfinite(creal(t[k])) || !isfinite(cimag(t[k])))
            abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    json_error_t jerr;
    json_t *root = json_loadb((const char *)data, size, 0, &jerr);
    if (!root)
        return 0;
    ema_error err;
    ema_error_clear(&err);
    mdl_model *m = mdl_from_json(root, "fuzz.json", &err);
    json_decref(root);
    if (!m) {
        fz_check_failure(err.code, &err, 1);
        return 0;
    }
    fzmd_solve(m);
    ema_json_guard g = {0};
    json_t *again = mdl_to_json(m, &g);
    if (!again)
        abort();
    if (!g.nonfinite) {
        mdl_model *m2 = mdl_from_json(again, "rewritten.json", &err);
        if (!m2 || mdl_nparam(m2) != mdl_nparam(m))
            abort();
        for (int i = 0; i < mdl_nparam(m); i++)
            if (mdl_param_get(m2, i) != mdl_param_get(m, i))
                abort();
        mdl_free(m2);
    }
    json_decref(again);
    mdl_free(m);
    return 0;
}
