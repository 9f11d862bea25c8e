/* test_roles.c - parameter roles: every parameter of the baseline and of
 * every candidate of the diagnosis has a role, no two share one, roles
 * survive the model file, and a model lacking a role a candidate maps is
 * refused naming it (so renaming a parameter in the builder fails here
 * instead of quietly weakening the diagnosis). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_json.h"
#include "diag.h"
#include "harness.h"

/* Each role names one parameter of m, and none is MDL_ROLE_OTHER. */
static void check_roles(const mdl_model *m, const char *what)
{
    int other = 0, unique = 1;
    for (int j = 0; j < mdl_nparam(m); j++) {
        const mdl_param *p = mdl_param_info(m, j);
        if (p->role.part == MDL_ROLE_OTHER || p->role.quantity == MDL_Q_OTHER) {
            if (!other)
                printf("      %s: %s has no role\n", what, p->name);
            other++;
        }
        if (mdl_param_find_role(m, &p->role) != j)
            unique = 0;
    }
    CHECK(other == 0, "%s: all %d parameters have a role", what, mdl_nparam(m));
    CHECK(unique, "%s: each role names one parameter", what);
}

int main(void)
{
    th_seed("test_roles", 1);
    ema_error err;
    mdl_spider_params sp;
    mdl_spider_default_params(&sp);
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    mdl_model *base = NULL;
    mdl_spider_create(&sp, &o, &base, &err);
    CHECK(base != NULL, "baseline (%s)", err.message);
    if (!base)
        return th_done();
    check_roles(base, "baseline");

    /* spot checks against the builder's documented names (model.h) */
    mdl_role r = mdl_role_make(MDL_ROLE_JOINT, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE, MDL_PAIR_F2, -1);
    int j = mdl_param_find_role(base, &r);
    CHECK(j >= 0 && !strcmp(mdl_param_info(base, j)->name, "k_leg_f2"),
          "joint stiffness of pair f2 is k_leg_f2");
    r = mdl_role_make(MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_ROLL, -1, -1);
    j = mdl_param_find_role(base, &r);
    CHECK(j >= 0 && !strcmp(mdl_param_info(base, j)->name, "i_roll"), "body roll inertia");

    for (int c = 0; c < DIAG_NCANDIDATES; c++) {
        const char *name = diag_candidate_name((diag_candidate)c);
        diag_candidate_options((diag_candidate)c, &o);
        mdl_model *m = NULL;
        mdl_spider_create(&sp, &o, &m, &err);
        CHECK(m != NULL, "%s builds (%s)", name, err.message);
        if (!m)
            continue;
        check_roles(m, name);
        CHECK(diag_check_roles((diag_candidate)c, m, base, &err) == EMA_OK,
              "%s: every role its start maps is there (%s)", name, err.message);
        /* through the model file */
        ema_json_guard g = {0};
        json_t *jm = mdl_to_json(m, &g);
        mdl_model *back = jm ? mdl_from_json(jm, "test", &err) : NULL;
        int same = back && mdl_nparam(back) == mdl_nparam(m);
        for (int k = 0; same && k < mdl_nparam(m); k++)
            same = !memcmp(&mdl_param_info(back, k)->role, &mdl_param_info(m, k)->role,
                           sizeof(mdl_role));
        CHECK(same, "%s: roles survive the model file", name);
        /* the baseline lacks every extension's own roles: as a candidate it is
         * refused, naming the first missing role */
        ema_status st = diag_check_roles((diag_candidate)c, base, base, &err);
        CHECK(st == EMA_EARG && strstr(err.message, name) && strstr(err.message, "candidate"),
              "%s: a model without its roles is refused: %s", name, err.message);
        json_decref(jm);
        mdl_free(back);
        mdl_free(m);
    }
    mdl_free(base);
    return th_done();
}
