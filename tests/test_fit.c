/* test_fit.c - the fit library's numeric parts: MAC and its smooth
 * residual, mode pairing, bounded multistart LM, identifiability. */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "fit_ident.h"
#include "fit_lsq.h"
#include "fit_modal.h"
#include "harness.h"

static uint64_t rng;

static void rand_shape(double complex *v, int n)
{
    for (int i = 0; i < n; i++)
        v[i] = th_rand_normal(&rng) + I * th_rand_normal(&rng);
}

/* Slow reference: the cheapest one-to-one assignment by trying every
 * injective map of ne rows into na columns. */
static double brute(const double *cost, int ne, int na, int row, unsigned used)
{
    if (row == ne)
        return 0;
    double best = INFINITY;
    for (int j = 0; j < na; j++)
        if (!(used & (1u << j))) {
            double c = cost[row * na + j] + brute(cost, ne, na, row + 1, used | (1u << j));
            if (c < best)
                best = c;
        }
    return best;
}

static void test_mac(void)
{
    enum { N = 12 };
    double complex a[N], b[N], r[N];
    double w[N];
    for (int trial = 0; trial < 20; trial++) {
        rand_shape(a, N);
        rand_shape(b, N);
        for (int i = 0; i < N; i++)
            w[i] = 0.1 + th_rand_uniform(&rng);
        double m = ema_mac(a, b, N);
        fit_mac_residual(a, b, NULL, N, r);
        double s = 0;
        for (int i = 0; i < N; i++)
            s += creal(r[i] * conj(r[i]));
        CHECK_CLOSE(s, 1 - m, 1e-12, "|e^ - alpha a^|^2 = 1 - MAC (trial %d, MAC %.3f)", trial, m);
        double mw = ema_wmac(a, b, w, N);
        fit_mac_residual(a, b, w, N, r);
        s = 0;
        for (int i = 0; i < N; i++)
            s += creal(r[i] * conj(r[i]));
        CHECK_CLOSE(s, 1 - mw, 1e-12, "weighted: |r|_W^2 = 1 - WMAC (trial %d)", trial);
        /* scale invariance: MAC(c a, b) = MAC(a, b) */
        double complex c = th_rand_normal(&rng) + I * th_rand_normal(&rng), ca[N];
        for (int i = 0; i < N; i++)
            ca[i] = c * a[i];
        CHECK_CLOSE(ema_mac(ca, b, N), m, 1e-12, "MAC is scale free (trial %d)", trial);
    }
    rand_shape(a, N);
    CHECK_CLOSE(ema_mac(a, a, N), 1.0, 1e-14, "MAC(a, a) = 1");
    memset(b, 0, sizeof b);
    CHECK(ema_mac(a, b, N) == 0, "MAC with a zero vector is 0, not NaN");
    fit_mac_residual(a, b, NULL, N, r);
    int finite = 1;
    for (int i = 0; i < N; i++)
        finite &= isfinite(creal(r[i])) && isfinite(cimag(r[i]));
    CHECK(finite, "residual against a zero vector is finite");
}

static void test_pairing(void)
{
    enum { N = 20, NE = 4, NA = 6 };
    fit_pair_params pp = fit_pair_default_params();
    double complex pe[NE * N], pa[NA * N];
    double fe[NE], fa[NA];
    int assign[NE], acc[NE];
    double mac[NE];
    for (int trial = 0; trial < 30; trial++) {
        rand_shape(pa, NA * N);
        for (int j = 0; j < NA; j++)
            fa[j] = 20 + 180 * th_rand_uniform(&rng);
        /* identified modes: noisy copies of a random injective choice of model modes */
        int perm[NA];
        for (int j = 0; j < NA; j++)
            perm[j] = j;
        for (int j = NA - 1; j > 0; j--) {
            int k = (int)(th_rand_uniform(&rng) * (j + 1));
            int t = perm[j];
            perm[j] = perm[k], perm[k] = t;
        }
        for (int i = 0; i < NE; i++) {
            for (int k = 0; k < N; k++)
                pe[i * N + k] = pa[perm[i] * N + k] * (1.3 - 0.7 * I) +
                                0.05 * (th_rand_normal(&rng) + I * th_rand_normal(&rng));
            fe[i] = fa[perm[i]] * (1 + 0.02 * th_rand_normal(&rng));
        }
        int n = fit_pair_modes(&pp, NE, fe, pe, NA, fa, pa, N, assign, mac, acc);
        int ok = n == NE;
        for (int i = 0; i < NE; i++)
            ok &= assign[i] == perm[i] && acc[i];
        CHECK(ok, "pairing recovers the hidden assignment (trial %d, %d accepted)", trial, n);

        /* optimality against brute force on arbitrary shapes */
        rand_shape(pe, NE * N);
        for (int i = 0; i < NE; i++)
            fe[i] = 20 + 180 * th_rand_uniform(&rng);
        double cost[NE * NA];
        for (int i = 0; i < NE; i++)
            for (int j = 0; j < NA; j++)
                cost[i * NA + j] = 1 - ema_mac(pe + i * N, pa + j * N, N) +
                                   pp.freq_weight * fabs(fa[j] - fe[i]) / fe[i];
        fit_pair_modes(&pp, NE, fe, pe, NA, fa, pa, N, assign, mac, acc);
        double got = 0;
        unsigned used = 0;
        int inj = 1;
        for (int i = 0; i < NE; i++) {
            inj &= assign[i] >= 0 && !(used & (1u << assign[i]));
            used |= 1u << assign[i];
            got += cost[i * NA + assign[i]];
        }
        CHECK(inj, "assignment is one-to-one (trial %d)", trial);
        CHECK_CLOSE(got, brute(cost, NE, NA, 0, 0), 1e-12,
                    "Hungarian cost equals the brute-force minimum (trial %d)", trial);
        /* more identified than model modes: each model mode used once, rest -1 */
        fit_pair_modes(&pp, NA, fa, pa, NE, fe, pe, N, (int[NA]){0}, (double[NA]){0}, NULL);
    }
    /* unrelated shapes are reported unpaired, not forced */
    rand_shape(pe, N);
    rand_shape(pa, N);
    fe[0] = 50, fa[0] = 50;
    int n = fit_pair_modes(&pp, 1, fe, pe, 1, fa, pa, N, assign, mac, acc);
    CHECK(n == 0 && !acc[0] && assign[0] == 0 && mac[0] < pp.mac_accept,
          "a pair with MAC %.2f < %.2f is not accepted", mac[0], pp.mac_accept);
    int big[NA];
    double bmac[NA];
    int bn = fit_pair_modes(&pp, NA, fa, pa, 2, fe, pe, N, big, bmac, NULL);
    int cnt = 0;
    for (int i = 0; i < NA; i++)
        cnt += big[i] >= 0;
    CHECK(bn >= 0 && cnt == 2, "6 identified vs 2 model modes: exactly 2 assigned");
}

/* y = a exp(-b t) + c, positive a, b, c. */
typedef struct {
    int n;
    double t[40], y[40];
} expo;

static ema_status expo_res(const double *p, double *r, void *ctx, ema_error *err)
{
    (void)err;
    const expo *e = ctx;
    for (int i = 0; i < e->n; i++)
        r[i] = p[0] * exp(-p[1] * e->t[i]) + p[2] - e->y[i];
    return EMA_OK;
}

/* Linear in ln p: r_i = (ln p0 + x_i ln p1 - y_i) / sigma. */
typedef struct {
    int n;
    double x[50], y[50], sigma;
} linear;

static ema_status lin_res(const double *p, double *r, void *ctx, ema_error *err)
{
    (void)err;
    const linear *l = ctx;
    for (int i = 0; i < l->n; i++)
        r[i] = (log(p[0]) + l->x[i] * log(p[1]) - l->y[i]) / l->sigma;
    return EMA_OK;
}

static ema_status fail_res(const double *p, double *r, void *ctx, ema_error *err)
{
    (void)p, (void)r, (void)ctx;
    return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "model refuses");
}

/* Two basins in x = ln p: cost (x^2 - 1)^2 + 0.3 (x - 1)^2 has a local
 * minimum near x = -1 (cost ~1.2) and the global one at x = 1 (cost 0). */
static ema_status two_basins(const double *p, double *r, void *ctx, ema_error *err)
{
    (void)ctx, (void)err;
    double x = log(p[0]);
    r[0] = x * x - 1;
    r[1] = sqrt(0.3) * (x - 1);
    return EMA_OK;
}

static int progress_lines;
static void count_progress(const char *line, void *user)
{
    (void)user;
    progress_lines += line[0] != 0;
}

static void test_lsq(void)
{
    ema_error err;
    expo e = {.n = 40};
    const double truth[3] = {2.5, 7.0, 0.3};
    for (int i = 0; i < e.n; i++) {
        e.t[i] = i * 0.02;
        e.y[i] = truth[0] * exp(-truth[1] * e.t[i]) + truth[2];
    }
    fit_lsq_params lp = fit_lsq_default_params();
    lp.n_starts = 6;
    lp.progress = count_progress;
    fit_lsq *w = NULL;
    fit_lsq_create(3, e.n, &lp, &w, &err);
    CHECK(w != NULL, "create a 40 x 3 least-squares workspace");
    double p0[3] = {1, 1, 1}, lo[3] = {1e-2, 1e-2, 1e-2}, hi[3] = {100, 100, 100}, p[3];
    fit_lsq_result res;
    ema_status st = fit_lsq_run(w, expo_res, &e, p0, lo, hi, NULL, p, &res, &err);
    CHECK(st == EMA_OK, "LM converges on a noise-free exponential");
    for (int j = 0; j < 3; j++)
        CHECK_CLOSE(p[j], truth[j], 1e-6 * truth[j], "parameter %d recovered", j);
    CHECK(res.cost < 1e-16, "cost at the known optimum is ~0 (%.3g)", res.cost);
    CHECK(res.n_starts == 6 && res.n_at_best >= 2, "%d of %d starts reach the best",
          res.n_at_best, res.n_starts);
    CHECK(progress_lines == 7, "one progress line per start and the best (%d)", progress_lines);

    /* a bound that excludes the optimum: the answer sits on the bound */
    double hi2[3] = {100, 5.0, 100};
    st = fit_lsq_run(w, expo_res, &e, p0, lo, hi2, NULL, p, &res, &err);
    CHECK(st == EMA_OK && p[1] <= 5.0 && p[1] > 4.99 && res.at_bound[1],
          "bounded optimum on the upper bound (b = %.6g)", p[1]);
    /* a signed parameter searched linearly: offset c = -0.3 */
    for (int i = 0; i < e.n; i++)
        e.y[i] = truth[0] * exp(-truth[1] * e.t[i]) - 0.3;
    double lo3[3] = {1e-2, 1e-2, -2}, hi3[3] = {100, 100, 2};
    int islog[3] = {1, 1, 0};
    st = fit_lsq_run(w, expo_res, &e, p0, lo3, hi3, islog, p, &res, &err);
    CHECK(st == EMA_OK && fabs(p[2] + 0.3) < 1e-6 && fabs(p[1] - 7) < 1e-5,
          "linear-scale parameter reaches a negative optimum (c = %.8f)", p[2]);
    CHECK(fit_lsq_run(w, fail_res, &e, p0, lo, hi, NULL, p, &res, &err) == EMA_ENUMERIC &&
              strstr(err.message, "model refuses") && res.n_failed == 6,
          "every start failing is an error carrying the model's message");
    double badlo[3] = {0, 1e-2, 1e-2};
    CHECK(fit_lsq_run(w, expo_res, &e, p0, badlo, hi, NULL, p, &res, &err) == EMA_EARG,
          "a zero lower bound is refused");
    fit_lsq_free(w);
    CHECK(fit_lsq_create(3, 2, NULL, &w, &err) == EMA_EARG && !w && err.code == EMA_EARG,
          "fewer residuals than parameters is refused");
}

/* Screening: many short starts, the best few to the end.  From a start
 * in the wrong basin one start stays there; screened starts find the
 * global minimum and only n_polish of them run to the end. */
static void test_lsq_screen(void)
{
    ema_error err;
    double p0[1] = {exp(-1.2)}, lo[1] = {exp(-5.0)}, hi[1] = {exp(5.0)}, p[1];
    fit_lsq_params lp = fit_lsq_default_params();
    lp.n_starts = 1;
    fit_lsq *w = NULL;
    fit_lsq_create(1, 2, &lp, &w, &err);
    fit_lsq_result one, scr, full;
    CHECK(w && fit_lsq_run(w, two_basins, NULL, p0, lo, hi, NULL, p, &one, &err) == EMA_OK &&
              fabs(log(p[0]) + 1) < 0.2 && one.cost > 1,
          "one start stays in the local basin (x = %.4f, cost %.4g)", log(p[0]), one.cost);
    fit_lsq_free(w);

    lp.n_starts = 12;
    lp.start_spread = 40; /* starts over x in [-4.9, 2.5] */
    lp.n_polish = 2;
    lp.screen_iter = 3;
    lp.progress = count_progress;
    progress_lines = 0;
    fit_lsq_create(1, 2, &lp, &w, &err);
    CHECK(w && fit_lsq_run(w, two_basins, NULL, p0, lo, hi, NULL, p, &scr, &err) == EMA_OK &&
              fabs(log(p[0]) - 1) < 1e-6 && scr.cost < 1e-12,
          "screened starts find the global minimum (x = %.8f, cost %.3g)", log(p[0]), scr.cost);
    CHECK(scr.n_starts == 12 && scr.n_polished == 2 && scr.n_failed == 0,
          "12 starts screened, 2 run to the end (%d, %d)", scr.n_starts, scr.n_polished);
    CHECK(progress_lines >= 13 && progress_lines <= 15,
          "a line per screened start, per polished start and the best (%d)", progress_lines);
    fit_lsq_free(w);

    lp.n_polish = 0;
    fit_lsq_create(1, 2, &lp, &w, &err);
    CHECK(w && fit_lsq_run(w, two_basins, NULL, p0, lo, hi, NULL, p, &full, &err) == EMA_OK &&
              full.n_polished == 12 && fabs(full.cost - scr.cost) < 1e-12 &&
              scr.n_evals < full.n_evals,
          "without screening all 12 run to the same optimum with more evaluations (%ld > %ld)",
          full.n_evals, scr.n_evals);
    fit_lsq_free(w);

    /* n_polish at or above n_starts, or a screen as long as a run: no screening */
    lp.n_polish = 12;
    fit_lsq_create(1, 2, &lp, &w, &err);
    CHECK(w && fit_lsq_run(w, two_basins, NULL, p0, lo, hi, NULL, p, &scr, &err) == EMA_OK &&
              scr.n_evals == full.n_evals,
          "n_polish = n_starts is the unscreened search (%ld evaluations)", scr.n_evals);
    fit_lsq_free(w);
}

static void test_ident(void)
{
    ema_error err;
    linear l = {.n = 50, .sigma = 0.1};
    double a = log(3.0), b = log(0.5);
    for (int i = 0; i < l.n; i++) {
        l.x[i] = -1 + 2.0 * i / (l.n - 1);
        l.y[i] = a + b * l.x[i] + l.sigma * th_rand_normal(&rng);
    }
    /* closed form OLS: X = [1 x] */
    double sx = 0, sxx = 0, sy = 0, sxy = 0;
    for (int i = 0; i < l.n; i++)
        sx += l.x[i], sxx += l.x[i] * l.x[i], sy += l.y[i], sxy += l.x[i] * l.y[i];
    double det = l.n * sxx - sx * sx;
    double ahat = (sxx * sy - sx * sxy) / det, bhat = (l.n * sxy - sx * sy) / det;
    double rss = 0;
    for (int i = 0; i < l.n; i++) {
        double d = l.y[i] - ahat - bhat * l.x[i];
        rss += d * d;
    }
    double s2 = rss / (l.n - 2);
    double var_a = s2 * sxx / det, var_b = s2 * l.n / det, cov_ab = -s2 * sx / det;

    fit_lsq *w = NULL;
    fit_lsq_create(2, l.n, NULL, &w, &err);
    double p0[2] = {1, 1}, lo[2] = {1e-3, 1e-3}, hi[2] = {1e3, 1e3}, p[2];
    fit_lsq_result res;
    CHECK(fit_lsq_run(w, lin_res, &l, p0, lo, hi, NULL, p, &res, &err) == EMA_OK, "linear fit runs");
    CHECK_CLOSE(log(p[0]), ahat, 1e-7, "LM reaches the OLS estimate of ln p0");
    CHECK_CLOSE(log(p[1]), bhat, 1e-7, "LM reaches the OLS estimate of ln p1");
    fit_lsq_free(w);

    double J[50 * 2], r[50];
    CHECK(fit_lsq_jacobian_log(2, l.n, lin_res, &l, p, NULL, J, r, &err) == EMA_OK, "Jacobian");
    CHECK_CLOSE(J[7 * 2 + 1], l.x[7] / l.sigma, 1e-6, "central-difference Jacobian entry");
    fit_ident id;
    fit_ident_params ip = fit_ident_default_params();
    const char *names[2] = {"a", "b"};
    CHECK(fit_ident_compute(&ip, 2, l.n, J, r, names, &id, &err) == EMA_OK, "identifiability");
    /* the residuals are scaled by sigma; s^2 rescales back to the closed form */
    CHECK_CLOSE(id.cov[0], var_a, 1e-5 * var_a, "var(ln p0) equals s^2 (X^T X)^-1");
    CHECK_CLOSE(id.cov[3], var_b, 1e-5 * var_b, "var(ln p1) equals s^2 (X^T X)^-1");
    CHECK_CLOSE(id.cov[1], cov_ab, 1e-5 * fabs(cov_ab) + 1e-12, "cov(ln p0, ln p1)");
    CHECK_CLOSE(id.corr[1], cov_ab / sqrt(var_a * var_b), 1e-6, "correlation");
    double tq = id.t_quant, clo, chi;
    CHECK(tq > 2.0 && tq < 2.02, "t quantile for 48 degrees of freedom (%.4f)", tq);
    fit_ident_interval(&id, 0, p[0], 1, &clo, &chi);
    CHECK_CLOSE(log(chi / p[0]), tq * sqrt(var_a), 1e-6, "multiplicative CI upper factor");
    CHECK_CLOSE(log(p[0] / clo), tq * sqrt(var_a), 1e-6, "multiplicative CI lower factor");
    fit_ident_interval(&id, 1, 0.25, 0, &clo, &chi);
    CHECK_CLOSE(chi - 0.25, tq * sqrt(var_b), 1e-9, "additive CI for a linear-scale parameter");
    CHECK(id.n_weak == 0, "no weak direction in a well-posed fit");
    fit_ident_free(&id);

    /* singular: two columns identical (the data see only ln p0 + ln p1) */
    for (int i = 0; i < l.n; i++)
        J[i * 2 + 1] = J[i * 2 + 0];
    ema_status st = fit_ident_compute(&ip, 2, l.n, J, r, names, &id, &err);
    CHECK(st == EMA_ENUMERIC && strstr(err.message, "singular") && strstr(err.message, "a") &&
              strstr(err.message, "b"),
          "a singular fit is an error naming the parameters: %s", err.message);
    /* nearly singular: a weak direction, reported, not an error */
    for (int i = 0; i < l.n; i++)
        J[i * 2 + 1] = J[i * 2 + 0] * (1 + 1e-6 * l.x[i]);
    st = fit_ident_compute(&ip, 2, l.n, J, r, names, &id, &err);
    CHECK(st == EMA_OK && id.n_weak == 1, "a weak direction is counted (%d)", id.n_weak);
    fit_ident_free(&id);
    /* a column the data do not see: left out, the other parameter's figures
     * are those of the one-column analysis */
    {
        double J1[512], J3[3 * 256];
        fit_ident one, three;
        CHECK(l.n <= 256, "%d residuals fit the buffers", l.n);
        for (int i = 0; i < l.n && l.n <= 256; i++) {
            J1[i] = J[i * 2 + 0];
            J3[i * 3 + 0] = 1e-15 * J[i * 2 + 0];
            J3[i * 3 + 1] = J[i * 2 + 0];
            J3[i * 3 + 2] = 0;
        }
        const char *n3[3] = {"x", "a", "z"};
        ema_status s1 = fit_ident_compute(&ip, 1, l.n, J1, r, names, &one, &err);
        ema_status s3 = fit_ident_compute_seen(&ip, 3, l.n, J3, r, n3, &three, &err);
        CHECK(s1 == EMA_OK && s3 == EMA_OK, "both analyses run (%s)", err.message);
        if (s1 == EMA_OK && s3 == EMA_OK) {
            CHECK(three.npar == 3 && isinf(three.sd[0]) && isinf(three.sd[2]) &&
                      fabs(three.sd[1] - one.sd[0]) <= 1e-12 * one.sd[0] &&
                      fabs(three.sv[0] - one.sv[0]) <= 1e-12 * one.sv[0] && three.sv[1] == 0 &&
                      three.sv[2] == 0 && three.n_weak == one.n_weak + 2,
                  "unseen columns: infinite sd, zero singular values, the seen one as alone "
                  "(sd %.6g vs %.6g)", three.sd[1], one.sd[0]);
            CHECK(three.V[0 * 3 + 1] == 1 && three.V[2 * 3 + 2] == 1 && three.V[1 * 3 + 0] != 0 &&
                      three.corr[0 * 3 + 1] == 0 && fabs(three.corr[1 * 3 + 1] - 1) < 1e-12,
                  "each unseen parameter carries its own zero direction, uncorrelated");
        }
        fit_ident_free(&one);
        fit_ident_free(&three);
    }
    for (int i = 0; i < l.n * 2; i++)
        J[i] = 0;
    CHECK(fit_ident_compute(&ip, 2, l.n, J, r, names, &id, &err) == EMA_ENUMERIC,
          "an all-zero Jacobian is a singular fit");
    J[0] = NAN;
    CHECK(fit_ident_compute(&ip, 2, l.n, J, r, names, &id, &err) == EMA_ENUMERIC,
          "a NaN in the Jacobian is refused");
}

/* fit_mac_normed (norms made beforehand) is ema_mac to the bit, a zero
 * shape included; fit_mac_residual_deriv by several changes at once is
 * each change's alone, and the difference quotient of fit_mac_residual. */
static void test_mac_shared(void)
{
    enum { N = 23, K = 4 };
    double complex a[N], b[N], da[K][N + 3], dr[K * N], one[N], rp[N], rm[N];
    double w[N];
    int bad_mac = 0, bad_deriv = 0;
    double worst = 0;
    for (int t = 0; t < 200; t++) {
        rand_shape(a, N);
        rand_shape(b, N);
        if (t % 10 == 0)
            memset(b, 0, sizeof b);
        double aa = creal(ema_wdot(a, a, NULL, N)), bb = creal(ema_wdot(b, b, NULL, N));
        double m1 = ema_mac(a, b, N), m2 = fit_mac_normed(a, aa, b, bb, N);
        bad_mac += memcmp(&m1, &m2, sizeof m1) != 0;
        for (int k = 0; k < K; k++)
            rand_shape(da[k], N + 3);
        for (int i = 0; i < N; i++)
            w[i] = 0.2 + th_rand_uniform(&rng);
        const double *wt = t % 2 ? w : NULL;
        fit_mac_residual_deriv(b, a, K, da[0], N + 3, wt, N, dr);
        for (int k = 0; k < K; k++) {
            fit_mac_residual_deriv(b, a, 1, da[k], N + 3, wt, N, one);
            bad_deriv += memcmp(one, dr + k * N, sizeof one) != 0;
            if (t % 10 == 0)
                continue;
            double complex ap[N], am[N];
            double h = 1e-6;
            for (int i = 0; i < N; i++)
                ap[i] = a[i] + h * da[k][i], am[i] = a[i] - h * da[k][i];
            fit_mac_residual(b, ap, wt, N, rp);
            fit_mac_residual(b, am, wt, N, rm);
            for (int i = 0; i < N; i++)
                worst = fmax(worst, cabs((rp[i] - rm[i]) / (2 * h) - dr[k * N + i]));
        }
    }
    CHECK(bad_mac == 0, "the MAC from norms made beforehand is ema_mac bit for bit (%d of 200 "
                        "differ)", bad_mac);
    CHECK(bad_deriv == 0 && worst < 1e-7,
          "MAC residual derivatives by %d changes at once: each one's alone bit for bit (%d "
          "differ), central differences within %.2g", K, bad_deriv, worst);
}

int main(void)
{
    rng = th_seed("test_fit", 20261213);
    test_mac();
    test_pairing();
    test_lsq();
    test_lsq_screen();
    test_mac_shared();
    test_ident();
    return th_done();
}
