/* The accuracy kind learning onboard (AFW_LEARNING): controllers/xcs.py
 * XCSClassifierSystem.step / reward / reset and controllers/_xcs_kernels.py step_loops,
 * reward_loops and their helpers (the numba kernels; the numpy twin computes the same),
 * operation for operation, in IEEE double, with every uniform drawn from the module's block
 * (afw_block_need / afw_block_draw: max(512, need) uniforms of the shared stream when fewer
 * than a phase may need are left, the rest discarded, as XCSClassifierSystem._refill).
 *
 * The state lives in RAM (afw_learn.c copies the image's records at afw_seed): per table
 * up to population_size + 2 macro-classifiers (afw_xcl, in population order: a deleted one
 * is replaced by the last, as _remove_loops does), its action set [A]; the match set [M]
 * and the previous action set [P] are scratch shared by the tables (they live within one
 * step). The prediction array is the frozen step's slots (one per distinct action of
 * [M]); presence by action is a bitmap (rt->l_adv), so ascending scans are exact.
 *
 * With the state in RAM, a frozen step (learning off) runs here too (step_loops with
 * I_LEARN 0: it reads the learned population and forms [A], nothing else changes). */
#include "afw_internal.h"

#if AFW_LEARNING && AFW_LEARN_XCS > 0

#define TINY 1e-300
#define X_NONE UINT64_MAX /* no last message (I_MSG -1) */

static double dabs(double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    u &= ~(UINT64_C(1) << 63);
    memcpy(&d, &u, sizeof d);
    return d;
}

static int present_at(const afw_runtime *rt, uint32_t a)
{
    return (int)(rt->l_adv[a >> 6] >> (a & 63u) & 1u);
}

/* min(int(u * n), n - 1) */
static uint32_t pick_below(double u, uint32_t n)
{
    uint32_t k = (uint32_t)(u * (double)n);
    return k < n - 1u ? k : n - 1u;
}

/* ---- the population: append, remove, insert, purge, delete ---------------------------- */

static void x_append(afw_module *m, uint64_t care, uint64_t val, uint32_t act, double p, double e,
                     double f, double as, uint64_t t)
{
    afw_xcl *c = &m->x->xcl[m->x->x_nmac];
    c->care = care;
    c->val = val;
    c->act = (uint16_t)act;
    c->num = 1;
    c->exp = 0;
    c->ts = t;
    c->spec = (uint8_t)afw_popcount(care);
    c->p = p;
    c->e = e;
    c->f = f;
    c->as = as;
    c->k = 0.0;
    m->x->x_nmac++;
    m->x->x_nsum++;
}

static void filter_set(uint32_t *set, uint32_t *n, uint32_t i, uint32_t last)
{
    uint32_t j, k = 0;
    for (j = 0; j < *n; j++) {
        uint32_t x = set[j];
        if (x == i)
            continue;
        if (x == last)
            x = i;
        set[k++] = x;
    }
    *n = k;
}

/* _remove_loops: the last classifier moves into slot i; [M], [A] and [P] follow */
static void x_remove(afw_runtime *rt, afw_module *m, uint32_t i)
{
    uint32_t last = m->x->x_nmac - 1u;
    if (i != last)
        m->x->xcl[i] = m->x->xcl[last];
    m->x->x_nmac = last;
    filter_set(rt->x_m, &rt->x_nm, i, last);
    filter_set(m->x->x_aset, &m->x->x_na, i, last);
    filter_set(rt->x_p, &rt->x_np, i, last);
}

static double vote(const afw_module *m, uint32_t i, double mean)
{
    const afw_xcl *c = &m->x->xcl[i];
    double v = c->as * (double)c->num, fm = c->f / (double)c->num;
    if (c->exp > m->x->x_thdel && fm < m->x->x_delta * mean)
        v = v * mean / (TINY > fm ? TINY : fm);
    return v;
}

/* _delete_loops: one micro-classifier, by roulette over the deletion votes (one uniform) */
static void x_delete(afw_runtime *rt, afw_module *m)
{
    uint32_t i, n = m->x->x_nmac, pick = n - 1u;
    double fsum = 0.0, mean, vsum = 0.0, point, acc = 0.0;
    for (i = 0; i < n; i++)
        fsum += m->x->xcl[i].f;
    mean = fsum / (double)m->x->x_nsum;
    for (i = 0; i < n; i++)
        vsum += vote(m, i, mean);
    point = afw_block_draw(m) * vsum;
    for (i = 0; i < n; i++) {
        acc += vote(m, i, mean);
        if (acc > point) {
            pick = i;
            break;
        }
    }
    if (m->x->xcl[pick].num > 1u)
        m->x->xcl[pick].num--;
    else
        x_remove(rt, m, pick);
    m->x->x_nsum--;
    m->x->x_ndel++;
}

static void x_purge(afw_runtime *rt, afw_module *m)
{
    uint32_t i;
    for (i = m->x->x_nmac; i-- > 0;)
        if (m->x->xcl[i].num == 0)
            x_remove(rt, m, i);
}

/* ---- one step ---------------------------------------------------------------------------- */

static uint32_t x_match(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    uint32_t i, k = 0;
    for (i = 0; i < m->x->x_nmac; i++)
        if ((msg & m->x->xcl[i].care) == m->x->xcl[i].val)
            rt->x_m[k++] = i;
    rt->x_nm = k;
    return k;
}

/* the distinct actions of [M] (a bitmap in rt->l_adv) */
static uint32_t x_count_actions(afw_runtime *rt, const afw_module *m)
{
    uint32_t k, present = 0, npa = (uint32_t)1u << m->ab;
    memset(rt->l_adv, 0, sizeof(uint64_t) * ((npa + 63u) / 64u));
    for (k = 0; k < rt->x_nm; k++) {
        uint32_t a = m->x->xcl[rt->x_m[k]].act;
        if (!present_at(rt, a)) {
            rt->l_adv[a >> 6] |= UINT64_C(1) << (a & 63u);
            present++;
        }
    }
    return present;
}

/* _prediction_array_loops into the slots; returns their number */
static uint32_t x_prediction_array(afw_runtime *rt, const afw_module *m)
{
    uint32_t k, s, n_slots = 0;
    for (k = 0; k < rt->x_nm; k++) {
        const afw_xcl *c = &m->x->xcl[rt->x_m[k]];
        for (s = 0; s < n_slots && rt->pa_act[s] != c->act; s++)
            ;
        if (s == n_slots) {
            rt->pa_act[s] = c->act;
            rt->pa_val[s] = 0.0;
            rt->pa_fsum[s] = 0.0;
            n_slots++;
        }
        rt->pa_val[s] += c->p * c->f;
        rt->pa_fsum[s] += c->f;
    }
    for (s = 0; s < n_slots; s++)
        if (rt->pa_fsum[s] != 0.0)
            rt->pa_val[s] = rt->pa_val[s] / rt->pa_fsum[s];
    return n_slots;
}

static uint32_t slot_of(const afw_runtime *rt, uint32_t n_slots, uint32_t a)
{
    uint32_t s;
    for (s = 0; s < n_slots && rt->pa_act[s] != a; s++)
        ;
    return s;
}

/* _choose_action; *explored = 1 when it explored */
static uint32_t x_choose(afw_runtime *rt, afw_module *m, uint32_t nm, uint32_t present,
                         uint32_t n_slots, int learning, uint8_t *explored)
{
    uint32_t a, npa = (uint32_t)1u << m->ab;
    long best = -1;
    double bestv = 0.0, bestf = 0.0;
    *explored = 0;
    if (nm == 0)
        return pick_below(afw_block_draw(m), m->n_actions);
    if (learning && afw_block_draw(m) < m->x->x_pexplr) {
        uint32_t k = pick_below(afw_block_draw(m), present);
        for (a = 0; a < npa; a++) {
            if (!present_at(rt, a))
                continue;
            if (k == 0) {
                *explored = 1;
                return a;
            }
            k--;
        }
    }
    for (a = 0; a < npa; a++) {
        uint32_t s;
        double v, f;
        if (!present_at(rt, a))
            continue;
        s = slot_of(rt, n_slots, a);
        v = rt->pa_val[s];
        f = rt->pa_fsum[s];
        if (best < 0 || v > bestv || (v == bestv && f > bestf)) {
            best = (long)a;
            bestv = v;
            bestf = f;
        }
    }
    return (uint32_t)best;
}

/* _best_value: max PA over the actions present, ascending */
static double x_best_value(const afw_runtime *rt, const afw_module *m, uint32_t n_slots)
{
    uint32_t a, npa = (uint32_t)1u << m->ab;
    long best = -1;
    double bestv = 0.0;
    for (a = 0; a < npa; a++) {
        double v;
        if (!present_at(rt, a))
            continue;
        v = rt->pa_val[slot_of(rt, n_slots, a)];
        if (best < 0 || v > bestv) {
            best = (long)a;
            bestv = v;
        }
    }
    return bestv;
}

/* ---- reinforcement: UPDATE SET, action-set subsumption, the GA ------------------------- */

/* the set r: 0 [A] (m->x->x_aset), 1 [P] (rt->x_p) */
static uint32_t *set_of(afw_runtime *rt, afw_module *m, int r, uint32_t **n)
{
    if (r == 0) {
        *n = &m->x->x_na;
        return m->x->x_aset;
    }
    *n = &rt->x_np;
    return rt->x_p;
}

static double accuracy(const afw_module *m, double e)
{
    if (e < m->x->x_eps0)
        return 1.0;
    return m->x->x_alpha * afw_pow(e / m->x->x_eps0, -m->x->x_nu);
}

/* _update_set_loops */
static void x_update_set(const uint32_t *set, uint32_t n, afw_module *m, double payoff)
{
    uint32_t k;
    uint64_t nsum = 0;
    double beta = m->x->x_beta, accsum = 0.0;
    for (k = 0; k < n; k++)
        nsum += m->x->xcl[set[k]].num;
    for (k = 0; k < n; k++) {
        afw_xcl *c = &m->x->xcl[set[k]];
        uint64_t x = c->exp + 1u;
        double p = c->p, dx = (double)x;
        c->exp = x;
        if (dx < m->x->x_invbeta) {
            c->e = c->e + (dabs(payoff - p) - c->e) / dx;
            c->p = p + (payoff - p) / dx;
            c->as = c->as + ((double)nsum - c->as) / dx;
        } else {
            c->e = c->e + beta * (dabs(payoff - p) - c->e);
            c->p = p + beta * (payoff - p);
            c->as = c->as + beta * ((double)nsum - c->as);
        }
    }
    for (k = 0; k < n; k++) {
        afw_xcl *c = &m->x->xcl[set[k]];
        c->k = accuracy(m, c->e) * (double)c->num;
        accsum += c->k;
    }
    for (k = 0; k < n; k++) {
        afw_xcl *c = &m->x->xcl[set[k]];
        c->f = c->f + beta * (c->k / accsum - c->f);
    }
}

static int more_general(const afw_xcl *g, uint64_t sc, uint64_t sv, unsigned sspec)
{
    return g->spec < sspec && (g->care & ~sc) == 0 && (sv & g->care) == g->val;
}

static int could_subsume(const afw_module *m, const afw_xcl *c)
{
    return c->exp > m->x->x_thsub && c->e < m->x->x_eps0;
}

/* _as_subsume_loops */
static void x_as_subsume(afw_runtime *rt, afw_module *m, int r)
{
    uint32_t *n, *set = set_of(rt, m, r, &n), k;
    long best = -1;
    int moved = 0;
    afw_xcl *g;
    for (k = 0; k < *n; k++) {
        const afw_xcl *c = &m->x->xcl[set[k]];
        if (could_subsume(m, c) && (best < 0 || c->spec < m->x->xcl[best].spec))
            best = (long)set[k];
    }
    if (best < 0)
        return;
    g = &m->x->xcl[best];
    for (k = 0; k < *n; k++) {
        afw_xcl *c = &m->x->xcl[set[k]];
        if (more_general(g, c->care, c->val, c->spec)) {
            g->num += c->num;
            m->x->x_nsub += c->num;
            c->num = 0;
            moved = 1;
        }
    }
    if (moved)
        x_purge(rt, m);
}

/* _ga_due: the set's numerosity-weighted mean time stamp older than theta_ga */
static int x_ga_due(afw_runtime *rt, afw_module *m, int r)
{
    uint32_t *n, *set = set_of(rt, m, r, &n), k;
    uint64_t tsn = 0, num = 0;
    for (k = 0; k < *n; k++) {
        const afw_xcl *c = &m->x->xcl[set[k]];
        tsn += c->ts * c->num;
        num += c->num;
    }
    return *n > 0 && (double)m->x->x_time - (double)tsn / (double)num > m->x->x_thga;
}

#if AFW_GA
/* _select: one parent from the set (tournament or roulette) */
static uint32_t x_select(afw_module *m, const uint32_t *set, uint32_t n)
{
    uint32_t k, first = n - 1u, best;
    double q, none = 1.0, point, bestf;
    if (m->x->x_roulette) {
        double total = 0.0, acc = 0.0;
        for (k = 0; k < n; k++)
            total += m->x->xcl[set[k]].f;
        point = afw_block_draw(m) * total;
        for (k = 0; k < n; k++) {
            acc += m->x->xcl[set[k]].f;
            if (acc > point)
                return set[k];
        }
        return set[n - 1u];
    }
    q = 1.0 - m->x->x_tau;
    for (k = 0; k < n; k++)
        none = none * afw_pow(q, (double)m->x->xcl[set[k]].num);
    point = afw_block_draw(m) * (1.0 - none);
    none = 1.0;
    for (k = 0; k < n; k++) {
        none = none * afw_pow(q, (double)m->x->xcl[set[k]].num);
        if (1.0 - none > point) {
            first = k;
            break;
        }
    }
    best = set[first];
    bestf = m->x->xcl[best].f / (double)m->x->xcl[best].num;
    for (k = first + 1u; k < n; k++) {
        const afw_xcl *c = &m->x->xcl[set[k]];
        double f = c->f / (double)c->num;
        if (f > bestf && afw_block_draw(m) < 1.0 - afw_pow(q, (double)c->num)) {
            best = set[k];
            bestf = f;
        }
    }
    return best;
}

static void swap_bit(uint64_t *a, uint64_t *b, uint64_t bit)
{
    uint64_t x = (*a ^ *b) & bit;
    *a ^= x;
    *b ^= x;
}

/* _crossover; returns whether it happened */
static int x_crossover(afw_module *m, uint64_t *c1, uint64_t *v1, uint64_t *c2, uint64_t *v2)
{
    uint32_t cb = m->cb, j;
    if (!(afw_block_draw(m) < m->x->x_chi))
        return 0;
    if (!m->x->x_two_point) {
        for (j = 0; j < cb; j++) {
            if (afw_block_draw(m) < 0.5) {
                uint64_t bit = UINT64_C(1) << (cb - 1u - j);
                swap_bit(c1, c2, bit);
                swap_bit(v1, v2, bit);
            }
        }
    } else {
        uint32_t x = (uint32_t)(afw_block_draw(m) * (double)(cb + 1u));
        uint32_t y = (uint32_t)(afw_block_draw(m) * (double)(cb + 1u));
        if (x > cb)
            x = cb;
        if (y > cb)
            y = cb;
        if (x > y) {
            uint32_t t = x;
            x = y;
            y = t;
        }
        for (j = x; j < y; j++) {
            uint64_t bit = UINT64_C(1) << (cb - 1u - j);
            swap_bit(c1, c2, bit);
            swap_bit(v1, v2, bit);
        }
    }
    return 1;
}

/* _mutate: niche mutation of the condition, then the action */
static void x_mutate(afw_module *m, uint64_t *care, uint64_t *val, uint32_t *act, uint64_t sigma)
{
    uint32_t cb = m->cb, j, nact = m->n_actions;
    for (j = 0; j < cb; j++) {
        if (afw_block_draw(m) < m->x->x_mu) {
            uint64_t bit = UINT64_C(1) << (cb - 1u - j);
            if (*care & bit) {
                *care &= ~bit;
                *val &= ~bit;
            } else {
                *care |= bit;
                *val |= sigma & bit;
            }
        }
    }
    if (afw_block_draw(m) < m->x->x_mu && nact > 1u) {
        uint32_t k = pick_below(afw_block_draw(m), nact - 1u);
        *act = k < *act ? k : k + 1u;
    }
}

static int subsumes(const afw_module *m, const afw_xcl *s, uint64_t care, uint64_t val,
                    unsigned spec, uint32_t act)
{
    return s->act == act && could_subsume(m, s) && more_general(s, care, val, spec);
}

/* _insert_loops */
static void x_insert(afw_module *m, uint64_t care, uint64_t val, uint32_t act, double p, double e,
                     double f, double as, uint64_t t)
{
    uint32_t i;
    for (i = 0; i < m->x->x_nmac; i++) {
        afw_xcl *c = &m->x->xcl[i];
        if (c->care == care && c->val == val && c->act == act) {
            c->num++;
            m->x->x_nsum++;
            return;
        }
    }
    x_append(m, care, val, act, p, e, f, as, t);
}

/* _ga_loops in set r for situation sigma */
static void x_ga(afw_runtime *rt, afw_module *m, int r, uint64_t sigma)
{
    uint32_t *n, *set = set_of(rt, m, r, &n), k, p1, p2, a[2];
    uint64_t t = m->x->x_time, c[2], v[2];
    double q[2], e[2], f[2], as[2], f1, f2;
    int crossed, child;
    for (k = 0; k < *n; k++)
        m->x->xcl[set[k]].ts = t;
    p1 = x_select(m, set, *n);
    p2 = x_select(m, set, *n);
    c[0] = m->x->xcl[p1].care;
    v[0] = m->x->xcl[p1].val;
    c[1] = m->x->xcl[p2].care;
    v[1] = m->x->xcl[p2].val;
    crossed = x_crossover(m, &c[0], &v[0], &c[1], &v[1]);
    f1 = m->x->xcl[p1].f / (double)m->x->xcl[p1].num;
    f2 = m->x->xcl[p2].f / (double)m->x->xcl[p2].num;
    if (crossed) {
        q[0] = q[1] = (m->x->xcl[p1].p + m->x->xcl[p2].p) / 2.0;
        e[0] = e[1] = 0.25 * ((m->x->xcl[p1].e + m->x->xcl[p2].e) / 2.0);
        f[0] = f[1] = 0.1 * ((f1 + f2) / 2.0);
    } else {
        q[0] = m->x->xcl[p1].p;
        e[0] = 0.25 * m->x->xcl[p1].e;
        f[0] = 0.1 * f1;
        q[1] = m->x->xcl[p2].p;
        e[1] = 0.25 * m->x->xcl[p2].e;
        f[1] = 0.1 * f2;
    }
    as[0] = m->x->xcl[p1].as;
    as[1] = m->x->xcl[p2].as;
    a[0] = m->x->xcl[p1].act;
    a[1] = m->x->xcl[p2].act;
    x_mutate(m, &c[0], &v[0], &a[0], sigma);
    x_mutate(m, &c[1], &v[1], &a[1], sigma);
    for (child = 0; child < 2; child++) {
        unsigned spec = afw_popcount(c[child]);
        if (m->x->x_gasub && subsumes(m, &m->x->xcl[p1], c[child], v[child], spec, a[child])) {
            m->x->xcl[p1].num++;
            m->x->x_nsum++;
            m->x->x_nsub++;
        } else if (m->x->x_gasub &&
                   subsumes(m, &m->x->xcl[p2], c[child], v[child], spec, a[child])) {
            m->x->xcl[p2].num++;
            m->x->x_nsum++;
            m->x->x_nsub++;
        } else {
            x_insert(m, c[child], v[child], a[child], q[child], e[child], f[child], as[child], t);
        }
    }
    while (m->x->x_nsum > m->x->x_N)
        x_delete(rt, m);
    m->x->x_nga++;
}
#endif

/* _reinforce_loops */
static void x_reinforce(afw_runtime *rt, afw_module *m, int r, double payoff, uint64_t sigma)
{
    uint32_t *n, *set = set_of(rt, m, r, &n);
    if (*n == 0)
        return;
    x_update_set(set, *n, m, payoff);
    if (m->x->x_assub)
        x_as_subsume(rt, m, r);
    if (x_ga_due(rt, m, r)) {
#if AFW_GA
        x_ga(rt, m, r, sigma);
#else
        /* not reached: learning is refused without the GA unless theta_ga >= 2**62, which
         * no clock below 2**62 steps passes */
        (void)sigma;
#endif
    }
}

/* _ga_need */
static uint32_t ga_need(const afw_module *m, uint32_t n)
{
    uint32_t cb = m->cb;
    return 2u * n + 1u + (cb > 2u ? cb : 2u) + 2u * (cb + 2u) + 2u;
}

/* step_loops: one step on message msg (learning or frozen), with the state in RAM */
uint32_t afw_xcs_step(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    const int learning = rt->learning != 0;
    uint64_t t = m->x->x_time + 1u, sigma_prev;
    uint32_t nm, present, n_slots, need, action, k, na = 0;
    uint8_t explored;
    int chain;
    for (;;) {
        uint64_t care = 0;
        uint32_t j, missing, a, kk, act = 0;
        nm = x_match(rt, m, msg);
        present = x_count_actions(rt, m);
        if (!learning || present >= m->x->x_mna)
            break;
        afw_block_need(&rt->rng_state, m, m->cb + 2u);
        for (j = 0; j < m->cb; j++) /* _cover_condition */
            if (!(afw_block_draw(m) < m->x->x_phash))
                care |= UINT64_C(1) << (m->cb - 1u - j);
        missing = m->n_actions - present; /* _missing_action */
        kk = pick_below(afw_block_draw(m), missing);
        act = m->n_actions - 1u;
        for (a = 0; a < m->n_actions; a++) {
            if (present_at(rt, a))
                continue;
            if (kk == 0) {
                act = a;
                break;
            }
            kk--;
        }
        x_append(m, care, msg & care, act, m->x->x_pinit, m->x->x_einit, m->x->x_finit, 1.0, t);
        m->n_covered++;
        if (m->x->x_nsum > m->x->x_N)
            x_delete(rt, m);
    }
    n_slots = x_prediction_array(rt, m);
    chain = learning && m->x->x_multi && m->x->x_pending && m->x->x_na > 0u;
    need = learning ? 2u : (nm == 0 ? 1u : 0u);
    if (chain)
        need += ga_need(m, m->x->x_na);
    if (need > 0)
        afw_block_need(&rt->rng_state, m, need);
    action = x_choose(rt, m, nm, present, n_slots, learning, &explored);
    sigma_prev = m->x->x_msg;
    if (chain) {
        for (k = 0; k < m->x->x_na; k++)
            rt->x_p[k] = m->x->x_aset[k];
        rt->x_np = m->x->x_na;
    }
    for (k = 0; k < nm; k++)
        if (m->x->xcl[rt->x_m[k]].act == action)
            m->x->x_aset[na++] = rt->x_m[k];
    m->x->x_na = na;
    m->x->x_action = action;
    m->x->x_explored = explored;
    m->x->x_msg = msg;
    m->x->x_matched = nm;
    /* weight(): the PA value of the action, clipped at 0 (0 when nothing matched) */
    m->weight = 0.0;
    if (nm > 0) {
        double v = rt->pa_val[slot_of(rt, n_slots, action)];
        m->weight = v > 0.0 ? v : 0.0;
    }
    if (learning) {
        m->x->x_time = t;
        if (chain) {
            double payoff = m->x->x_racc + m->x->x_gamma * x_best_value(rt, m, n_slots);
            x_reinforce(rt, m, 1, payoff, sigma_prev);
            rt->x_np = 0;
        }
        if (m->x->x_multi) {
            m->x->x_pending = 1;
            m->x->x_racc = 0.0;
        }
    } else {
        m->x->x_pending = 0;
    }
    return action;
}

/* XCSClassifierSystem.reward (learning on, the action executed) */
void afw_xcs_reward(afw_runtime *rt, afw_module *m, double payoff)
{
    if (payoff - payoff != 0.0)
        return; /* not finite: Python raises */
    if (m->x->x_multi) {
        if (m->x->x_pending)
            m->x->x_racc += payoff;
        return;
    }
    if (m->x->x_na == 0)
        return;
    afw_block_need(&rt->rng_state, m, ga_need(m, m->x->x_na));
    x_reinforce(rt, m, 0, payoff, m->x->x_msg);
}

/* XCSClassifierSystem.reset: a pending multi-step [A] is paid its last reward alone */
void afw_xcs_reset(afw_runtime *rt, afw_module *m)
{
    if (m->x->x_multi && rt->learning && m->x->x_pending && m->x->x_na > 0) {
        afw_block_need(&rt->rng_state, m, ga_need(m, m->x->x_na));
        x_reinforce(rt, m, 0, m->x->x_racc, m->x->x_msg);
    }
    m->x->x_pending = 0;
    m->x->x_na = 0;
    m->x->x_racc = 0.0;
}

/* XCSClassifierSystem.from_dict without a state: the image's records, the clock at the
 * newest time stamp, no last step */
void afw_xcs_fresh(afw_module *m)
{
    uint32_t i;
    const uint8_t *p = m->table;
    m->x->x_nmac = 0;
    m->x->x_nsum = 0;
    m->x->x_time = 0;
    for (i = 0; i < m->population; i++, p += m->record) {
        afw_xcl *c = &m->x->xcl[i];
        const uint8_t *q = p + m->cond_bytes + m->act_bytes;
        uint32_t k, act = 0;
        int extra;
        afw_masks(p, m->cond_bytes, m->cb, &c->care, &c->val, &extra);
        for (k = 0; k < m->act_bytes; k++)
            act |= (uint32_t)p[m->cond_bytes + k] << (8u * k);
        c->act = (uint16_t)act;
        c->p = (double)(int32_t)afw_u32(q) * (1.0 / 65536.0);
        c->e = (double)afw_u32(q + 4) * (1.0 / 65536.0);
        c->f = (double)afw_u32(q + 8) * (1.0 / 2147483648.0);
        c->as = (double)afw_u32(q + 12) * (1.0 / 4096.0);
        c->num = afw_u32(q + 16);
        c->exp = afw_u32(q + 20);
        c->ts = afw_u32(q + 24);
        c->spec = (uint8_t)afw_popcount(c->care);
        c->k = 0.0;
        if (c->ts > m->x->x_time)
            m->x->x_time = c->ts;
        m->x->x_nsum += c->num;
        m->x->x_nmac++;
    }
    m->x->x_na = 0;
    m->x->x_action = UINT32_MAX;
    m->x->x_explored = 0;
    m->x->x_msg = X_NONE;
    m->x->x_matched = 0;
    m->x->x_pending = 0;
    m->x->x_racc = 0.0;
    m->n_covered = 0;
    m->x->x_nga = 0;
    m->x->x_nsub = 0;
    m->x->x_ndel = 0;
}

#elif AFW_LEARNING /* AFW_LEARN_XCS 0: no accuracy table ever has its state in RAM */

uint32_t afw_xcs_step(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    (void)rt;
    (void)m;
    (void)msg;
    return 0;
}

void afw_xcs_reward(afw_runtime *rt, afw_module *m, double payoff)
{
    (void)rt;
    (void)m;
    (void)payoff;
}

void afw_xcs_reset(afw_runtime *rt, afw_module *m)
{
    (void)rt;
    (void)m;
}

void afw_xcs_fresh(afw_module *m) { (void)m; }

#endif /* AFW_LEARNING */

long afw_accuracy_table(const afw_runtime *rt, unsigned t, double *nums, uint64_t *ints,
                        uint32_t n)
{
    const afw_module *m;
    uint32_t i, count;
    if (!rt->loaded || t >= rt->n_tables || rt->modules[t].kind != AFW_KIND_ACCURACY)
        return -1;
    m = &rt->modules[t];
#if AFW_LEARNING
    if (AFW_XCL(m)) {
        count = m->x->x_nmac < n ? m->x->x_nmac : n;
        for (i = 0; i < count; i++) {
            const afw_xcl *c = &m->x->xcl[i];
            nums[4 * i] = c->p;
            nums[4 * i + 1] = c->e;
            nums[4 * i + 2] = c->f;
            nums[4 * i + 3] = c->as;
            ints[6 * i] = c->care;
            ints[6 * i + 1] = c->val;
            ints[6 * i + 2] = c->act;
            ints[6 * i + 3] = c->num;
            ints[6 * i + 4] = c->exp;
            ints[6 * i + 5] = c->ts;
        }
        return (long)m->x->x_nmac;
    }
#endif
    count = m->population < n ? m->population : n;
    for (i = 0; i < count; i++) {
        const uint8_t *p = m->table + (size_t)i * m->record, *q = p + m->cond_bytes + m->act_bytes;
        uint64_t care, val;
        uint32_t k, act = 0;
        int extra;
        afw_masks(p, m->cond_bytes, m->cb, &care, &val, &extra);
        for (k = 0; k < m->act_bytes; k++)
            act |= (uint32_t)p[m->cond_bytes + k] << (8u * k);
        nums[4 * i] = (double)(int32_t)afw_u32(q) * (1.0 / 65536.0);
        nums[4 * i + 1] = (double)afw_u32(q + 4) * (1.0 / 65536.0);
        nums[4 * i + 2] = (double)afw_u32(q + 8) * (1.0 / 2147483648.0);
        nums[4 * i + 3] = (double)afw_u32(q + 12) * (1.0 / 4096.0);
        ints[6 * i] = care;
        ints[6 * i + 1] = val;
        ints[6 * i + 2] = act;
        ints[6 * i + 3] = afw_u32(q + 16);
        ints[6 * i + 4] = afw_u32(q + 20);
        ints[6 * i + 5] = afw_u32(q + 24);
    }
    return (long)m->population;
}

long afw_accuracy_stats(const afw_runtime *rt, unsigned t, uint64_t out[10])
{
    const afw_module *m;
    if (!rt->loaded || t >= rt->n_tables || rt->modules[t].kind != AFW_KIND_ACCURACY)
        return -1;
    m = &rt->modules[t];
    memset(out, 0, 10 * sizeof out[0]);
#if AFW_LEARNING
    if (AFW_XCL(m)) {
        out[0] = m->x->x_time;
        out[1] = m->x->x_nsum;
        out[2] = m->n_covered;
        out[3] = m->x->x_nga;
        out[4] = m->x->x_nsub;
        out[5] = m->x->x_ndel;
        out[6] = m->x->x_explored;
        out[7] = m->x->x_matched;
        out[8] = m->x->x_na;
        out[9] = m->x->x_pending;
        return 10;
    }
#else
    (void)m;
#endif
    return 0;
}
