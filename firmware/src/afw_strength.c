/* The strength kind (controllers/lcs.py ClassifierSystem, controllers/_kernels.py
 * match_numpy / auction_numpy, the same as match_loops / auction_loops): one detector
 * message a step, no internal messages (refused at load).
 *
 * afw_strength_step, frozen from the image: nothing is stored per classifier, the records
 * are read in place, and a strength and its bid factor are recomputed exactly as
 * ClassifierSystem.from_dict computes them.
 *
 * With AFW_LEARNING and the rule set's state in RAM (afw_learn.c): afw_strength_cycle,
 * the whole step, learning or not (covering, the bucket brigade, the taxes, the action
 * set kept for the next reward), afw_strength_reward, and with AFW_GA the GA (ga()). The
 * rules are read from their copy in RAM (covering and the GA rewrite them), the strengths
 * are doubles in RAM. */
#include "afw_internal.h"

typedef struct {
    int match;     /* satisfied by the message */
    int has_pos;   /* it has a non-negated condition (pmsg >= 0) */
    int internal;  /* an internal classifier: it matches and draws noise, never acts */
    uint64_t cared; /* care bits of all its conditions */
    uint64_t act_care, act_val;
    double strength; /* clamped into [min_strength, max_strength] */
} srec;

/* Classifier i's rule (the image's record, or its copy in RAM while learning) decoded
 * against message msg, with its strength. */
static void decode(const afw_module *m, uint32_t i, uint64_t msg, srec *r)
{
    unsigned j, k;
    uint64_t care, val;
    int extra;
    uint32_t flags = 0;
    const uint8_t *p = m->rules + (size_t)i * m->stride;
    const uint8_t *fp = p + (size_t)m->n_cond * m->cond_bytes + m->act_bytes;
    double s;
    for (k = 0; k < m->flag_bytes; k++)
        flags |= (uint32_t)fp[k] << (8u * k);
    r->match = 1;
    r->has_pos = 0;
    r->internal = (int)(flags >> (2u * m->n_cond) & 1u);
    r->cared = 0;
    for (j = 0; j < m->n_cond; j++) {
        int found;
        afw_masks(p + (size_t)j * m->cond_bytes, m->cond_bytes, m->cb, &care, &val, &extra);
        r->cared += afw_popcount(care);
        /* an "@" condition reads internal messages, of which there are none onboard */
        found = (flags >> (m->n_cond + j) & 1u) ? 0 : (msg & care) == val;
        if (flags >> j & 1u) { /* negated */
            if (found)
                r->match = 0;
        } else {
            if (!found)
                r->match = 0;
            r->has_pos = 1;
        }
    }
    afw_masks(p + (size_t)m->n_cond * m->cond_bytes, m->act_bytes, m->ab, &r->act_care,
              &r->act_val, &extra);
#if AFW_LEARNING
    if (m->strength) {
        r->strength = m->strength[i];
        return;
    }
#endif
    s = afw_record_strength(m, p);
    r->strength = s;
}

double afw_record_strength(const afw_module *m, const uint8_t *record)
{
    const uint8_t *fp = record + (size_t)m->n_cond * m->cond_bytes + m->act_bytes;
    double s = (double)afw_u32(fp + m->flag_bytes) * (1.0 / 65536.0);
    /* min(max(value, lo), hi), as _strength_classifiers clamps it */
    if (m->min_strength > s)
        s = m->min_strength;
    if (m->max_strength < s)
        s = m->max_strength;
    return s;
}

/* bid = bid_coef * strength * bidf, bidf = (1.0 - w) + w * spec */
static double bid(const afw_module *m, const srec *r)
{
    double spec = (double)r->cared / (double)((uint32_t)m->n_cond * m->cb);
    double w = m->bid_specificity;
    double bidf = (1.0 - w) + w * spec;
    return m->bid_coefficient * r->strength * bidf;
}

static uint64_t action_of(const afw_module *m, const srec *r, uint64_t msg)
{
    uint64_t base = r->has_pos ? msg : 0u;
    return (r->act_val | (base & ~r->act_care)) & afw_low_mask(m->ab);
}

/* One matched classifier in the auction (_kernels.py auction_loops): its bid, its noise
 * normal (drawn for internal classifiers too, which never act), then the roulette's total or
 * the max-bid winner so far (a tie keeps the earlier one). */
static void offer(afw_runtime *rt, const afw_module *m, const srec *r, uint32_t i, int noisy,
                  double *total, long *best, double *best_eb)
{
    double b = bid(m, r), e = b;
    if (noisy) {
        double z = afw_normal(&rt->rng_state);
        e = b * (1.0 + m->bid_noise * z);
    }
    if (r->internal)
        return;
    if (m->roulette) {
        *total += b;
    } else if (*best < 0 || e > *best_eb) {
        *best = (long)i;
        *best_eb = e;
    }
}

/* The roulette's pick (_kernels.py auction_loops): its uniform, drawn even when nothing
 * matched, times the bids' total; the first matched external classifier at which the
 * running sum of bids exceeds it, else the last one (-1: none). ``flagged``: the learning
 * cycle has marked the matched in m->flags (bit 1), so only those are decoded. */
static long roulette(afw_runtime *rt, const afw_module *m, uint32_t n, uint64_t msg,
                     double total, int flagged)
{
    double target = afw_uniform(&rt->rng_state) * total, run = 0.0;
    long last = -1;
    uint32_t i;
    srec r;
    for (i = 0; i < n; i++) {
#if AFW_LEARNING
        if (flagged && !(m->flags[i] & 2u))
            continue;
#else
        (void)flagged; /* only the learning cycle marks the matched */
#endif
        decode(m, i, msg, &r);
        if (!r.match || r.internal)
            continue;
        run += bid(m, &r);
        last = (long)i;
        if (run > target)
            return (long)i;
    }
    return last;
}

uint32_t afw_strength_step(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    uint32_t i;
    srec r;
    int noisy = m->bid_noise > 0.0;
    long best = -1;
    double best_eb = 0.0, total = 0.0;
    uint64_t action;
    /* pass 1: match, draw the noise in matched order, the max-bid winner */
#if AFW_LEARNING
    if (m->strength) /* the state is in RAM: the whole cycle, learning or not */
        return afw_strength_cycle(rt, m, msg);
#endif
    for (i = 0; i < m->population; i++) {
        decode(m, i, msg, &r);
        if (!r.match)
            continue;
        offer(rt, m, &r, i, noisy, &total, &best, &best_eb);
    }
    if (m->roulette)
        best = roulette(rt, m, m->population, msg, total, 0);
    if (best < 0) { /* nothing matched: a uniform action, no action set */
        m->weight = 0.0;
        return afw_below(&rt->rng_state, (uint32_t)1u << m->ab);
    }
    decode(m, (uint32_t)best, msg, &r);
    action = action_of(m, &r, msg);
    m->weight = r.strength;
    if (m->payment_action_set) { /* the action set: every matched one advocating it */
        double wmax = 0.0;
        int any = 0;
        for (i = 0; i < m->population; i++) {
            decode(m, i, msg, &r);
            if (r.match && !r.internal && action_of(m, &r, msg) == action) {
                if (!any || r.strength > wmax)
                    wmax = r.strength;
                any = 1;
            }
        }
        m->weight = wmax;
    }
    return (uint32_t)action;
}

#if AFW_LEARNING
/* ---- the cycle with the state in RAM: ClassifierSystem.step, learning on or off -------- */

/* Write a packed condition or action ``care << bits | value`` (nbytes <= 16, bits 1..62). */
static void put_masks(uint8_t *p, unsigned nbytes, unsigned bits, uint64_t care, uint64_t val)
{
    uint64_t lo = val | (care << bits), hi = care >> (64u - bits);
    unsigned k;
    for (k = 0; k < nbytes; k++)
        p[k] = (uint8_t)(k < 8u ? lo >> (8u * k) : hi >> (8u * (k - 8u)));
}

/* OnboardRandom.integers(n) for n up to 2**62 (a power of two, or at most 4096 choices:
 * (double)n is exact): min(int(u * n), n - 1). */
static uint64_t below64(uint64_t *state, uint64_t n)
{
    double u = afw_uniform(state);
    uint64_t k = (uint64_t)(u * (double)n);
    return k < n - 1u ? k : n - 1u;
}

static double bid_factor(const afw_module *m, const srec *r)
{
    double spec = (double)r->cared / (double)((uint32_t)m->n_cond * m->cb);
    double w = m->bid_specificity;
    return (1.0 - w) + w * spec;
}

/* ClassifierSystem._cover: the weakest classifier (the first of equal ones) becomes an
 * external one matching msg. Each condition: the detector message drawn
 * (rng.integers(len(env)), one draw for the one message), then condition_bits uniforms,
 * MSB first, each bit '*' when below cover_wildcard. The action: drawn among those no
 * matching external classifier advocated (adv, n_adv: the first match's, before
 * covering), ascending; from all 2**action_bits when action_bits > 12 or every action is
 * advocated. Strength: the population's mean (pop_sum / N), clipped. _forget: it leaves
 * the last action set. */
static void cover(afw_runtime *rt, afw_module *m, uint64_t msg, double pop_sum,
                  const uint64_t *adv, int tracked, uint64_t n_adv)
{
    uint32_t i, victim = 0, N = m->population;
    uint64_t cmask = afw_low_mask(m->cb), amask = afw_low_mask(m->ab), action;
    double weakest = m->strength[0], mean, s;
    uint8_t *p;
    unsigned j, b;
    for (i = 1; i < N; i++) { /* np.argmin */
        if (m->strength[i] < weakest) {
            weakest = m->strength[i];
            victim = i;
        }
    }
    mean = pop_sum / (double)N;
    p = m->ram_rules + (size_t)victim * m->stride;
    for (j = 0; j < m->n_cond; j++) {
        uint64_t wild = 0, care;
        (void)afw_below(&rt->rng_state, 1u); /* env[rng.integers(len(env))], len(env) = 1 */
        for (b = 0; b < m->cb; b++)
            if (afw_uniform(&rt->rng_state) < m->cover_wildcard)
                wild |= UINT64_C(1) << (m->cb - 1u - b);
        care = cmask & ~wild;
        put_masks(p + (size_t)j * m->cond_bytes, m->cond_bytes, m->cb, care, msg & care);
    }
    if (tracked && n_adv <= amask) {
        uint64_t k = below64(&rt->rng_state, amask + 1u - n_adv), a;
        for (a = 0;; a++) { /* the k-th action nobody advocated, ascending */
            if (adv[a >> 6] >> (a & 63u) & 1u)
                continue;
            if (k == 0)
                break;
            k--;
        }
        action = a;
    } else {
        action = below64(&rt->rng_state, amask + 1u);
    }
    put_masks(p + (size_t)m->n_cond * m->cond_bytes, m->act_bytes, m->ab, amask, action);
    /* flags: not negated, detector sources, not internal */
    memset(p + (size_t)m->n_cond * m->cond_bytes + m->act_bytes, 0, m->flag_bytes);
    s = mean; /* min(max(mean, min_strength), max_strength) */
    if (m->min_strength > s)
        s = m->min_strength;
    if (m->max_strength < s)
        s = m->max_strength;
    m->strength[victim] = s;
    if (m->flags[victim] & 1u) { /* _forget: out of the last action set */
        m->flags[victim] = 0;
        m->n_prev--;
    }
    m->n_covered++;
}


#if AFW_GA
/* ---- the GA: ClassifierSystem._ga (internal messages are off onboard: no sources or
 * tags to carry) -------------------------------------------------------------------------- */

#define GA_CHOSEN 4u /* flags bit 2: already a victim of this invocation */

/* ClassifierSystem._genomes of one classifier: per gene 0, 1 or 2 (*), each condition's
 * bits MSB first, then the action's. */
static void genome(const afw_module *m, uint32_t i, uint8_t *sym)
{
    const uint8_t *p = m->rules + (size_t)i * m->stride;
    uint64_t care, val;
    int extra;
    unsigned j, k;
    for (j = 0; j < m->n_cond; j++) {
        afw_masks(p + (size_t)j * m->cond_bytes, m->cond_bytes, m->cb, &care, &val, &extra);
        for (k = 0; k < m->cb; k++) {
            uint64_t bit = UINT64_C(1) << (m->cb - 1u - k);
            *sym++ = (uint8_t)((care & bit) ? ((val & bit) ? 1u : 0u) : 2u);
        }
    }
    afw_masks(p + (size_t)m->n_cond * m->cond_bytes, m->act_bytes, m->ab, &care, &val, &extra);
    for (k = 0; k < m->ab; k++) {
        uint64_t bit = UINT64_C(1) << (m->ab - 1u - k);
        *sym++ = (uint8_t)((care & bit) ? ((val & bit) ? 1u : 0u) : 2u);
    }
}

static uint32_t rule_flags(const afw_module *m, uint32_t i)
{
    const uint8_t *fp = m->rules + (size_t)i * m->stride + (size_t)m->n_cond * m->cond_bytes +
                        m->act_bytes;
    uint32_t flags = 0;
    unsigned k;
    for (k = 0; k < m->flag_bytes; k++)
        flags |= (uint32_t)fp[k] << (8u * k);
    return flags;
}

/* np.argmin over the strengths with this invocation's victims at +inf: is a before b? */
static int weaker(const afw_module *m, uint32_t a, uint32_t b)
{
    if (m->flags[a] & GA_CHOSEN)
        return 0;
    return (m->flags[b] & GA_CHOSEN) || m->strength[a] < m->strength[b];
}

/* ClassifierSystem._victims: the n_off weakest (np.argsort, stable), or De Jong crowding:
 * per offspring crowding_factor rows of crowding_subpop draws (rng.integers(N), row by
 * row), each row's weakest, of those the most similar to the offspring (genes equal; the
 * first of equal ones); one already chosen gives way to the weakest not chosen. */
static void victims(afw_runtime *rt, afw_module *m, uint32_t n_off, uint32_t genes)
{
    uint32_t o, t, u, i, N = m->population;
    uint8_t *other = rt->ga_sym + (size_t)n_off * genes; /* scratch after the offspring */
    for (o = 0; o < n_off; o++) {
        uint32_t pick = 0;
        if (m->crowding_factor == 0) {
            for (i = 1; i < N; i++)
                if (weaker(m, i, pick))
                    pick = i;
        } else {
            long best_sim = -1;
            for (t = 0; t < m->crowding_factor; t++) {
                uint32_t worst = afw_below(&rt->rng_state, N), g;
                long sim = 0;
                for (u = 1; u < m->crowding_subpop; u++) {
                    uint32_t d = afw_below(&rt->rng_state, N);
                    if (weaker(m, d, worst))
                        worst = d;
                }
                genome(m, worst, other);
                for (g = 0; g < genes; g++)
                    sim += other[g] == rt->ga_sym[(size_t)o * genes + g];
                if (sim > best_sim) {
                    best_sim = sim;
                    pick = worst;
                }
            }
            if (m->flags[pick] & GA_CHOSEN) { /* every draw already chosen */
                uint32_t w = 0;
                for (i = 1; i < N; i++)
                    if (weaker(m, i, w))
                        w = i;
                pick = w;
            }
        }
        rt->ga_par[o] = pick; /* the parents are no longer needed */
        m->flags[pick] |= GA_CHOSEN;
    }
}

/* One GA invocation (ClassifierSystem._ga), its draws in the Python order:
 *   parents: n_par = ga_replace rounded up to even uniforms u, each parent the first
 *     classifier whose running strength sum exceeds u * total (np.searchsorted right);
 *   crossover: n_pairs uniforms (crossed when below p_crossover), then n_pairs points
 *     1 + below(genes - 1) (none when there is one gene); a crossed pair swaps the genes
 *     from the point on, and the negation flags of the conditions starting there or later;
 *   mutation: parents x genes uniforms (mutated when below p_mutation), then parents x
 *     genes shifts 1 + below(2): a symbol becomes (sym + shift) % 3, an action bit 1 - sym
 *     without pass-through; then, when p_negation > 0, parents x conditions uniforms
 *     flipping negation flags (below p_mutation);
 *   offspring strength: the pair's mean strength (s_a + s_b) / 2.0 * offspring_strength,
 *     clipped; the first ga_replace offspring replace the victims (victims()), which leave
 *     the last action set. */
static void ga(afw_runtime *rt, afw_module *m)
{
    uint32_t N = m->population, n_off = m->ga_replace, n_par = n_off + (n_off & 1u);
    uint32_t n_pairs = n_par / 2u, c = m->n_cond, cb = m->cb;
    uint32_t genes = c * cb + m->ab, i, k, g, j;
    uint8_t *sym = rt->ga_sym, *neg = rt->ga_neg;
    double total = 0.0;
    for (i = 0; i < N; i++) /* np.cumsum(s)[-1] */
        total += m->strength[i];
    for (k = 0; k < n_par; k++) {
        double u = afw_uniform(&rt->rng_state) * total, run = 0.0;
        for (i = 0; i < N; i++) {
            run += m->strength[i];
            if (run > u)
                break;
        }
        rt->ga_par[k] = i < N ? i : N - 1u;
    }
    for (k = 0; k < n_par; k++) {
        uint32_t flags = rule_flags(m, rt->ga_par[k]);
        genome(m, rt->ga_par[k], sym + (size_t)k * genes);
        for (j = 0; j < c; j++)
            neg[k * c + j] = (uint8_t)(flags >> j & 1u);
    }
    for (k = 0; k < n_pairs; k++)
        rt->ga_cross[k] = (uint8_t)(afw_uniform(&rt->rng_state) < m->p_crossover);
    for (k = 0; k < n_pairs; k++)
        rt->ga_point[k] = genes > 1u ? 1u + afw_below(&rt->rng_state, genes - 1u) : 1u;
    for (k = 0; k < n_pairs; k++) {
        uint8_t *a = sym + (size_t)(2u * k) * genes, *b = a + genes, tmp;
        uint32_t pt = rt->ga_point[k];
        if (!rt->ga_cross[k])
            continue;
        for (g = pt; g < genes; g++) {
            tmp = a[g];
            a[g] = b[g];
            b[g] = tmp;
        }
        for (j = 0; j < c; j++) {
            if (j * cb >= pt) {
                tmp = neg[2u * k * c + j];
                neg[2u * k * c + j] = neg[(2u * k + 1u) * c + j];
                neg[(2u * k + 1u) * c + j] = tmp;
            }
        }
    }
    for (k = 0; k < n_par * genes; k++) /* bit 7: to be mutated */
        if (afw_uniform(&rt->rng_state) < m->p_mutation)
            sym[k] |= 0x80u;
    for (k = 0; k < n_par * genes; k++) {
        uint32_t shift = 1u + afw_below(&rt->rng_state, 2u), s0 = sym[k] & 3u, mutated;
        mutated = (s0 + shift) % 3u;
        if (!m->pass_through && k % genes >= c * cb)
            mutated = 1u - s0;
        sym[k] = (uint8_t)((sym[k] & 0x80u) ? mutated : s0);
    }
    if (m->p_negation > 0.0)
        for (k = 0; k < n_par * c; k++)
            if (afw_uniform(&rt->rng_state) < m->p_mutation)
                neg[k] = (uint8_t)(1u - neg[k]);
    for (k = 0; k < n_off; k++) {
        double mean = (m->strength[rt->ga_par[k & ~1u]] + m->strength[rt->ga_par[k | 1u]]) / 2.0;
        rt->ga_off[k] = mean * m->offspring_strength;
    }
    victims(rt, m, n_off, genes);
    for (k = 0; k < n_off; k++) { /* _set_genomes */
        uint32_t v = rt->ga_par[k], flags = 0;
        uint8_t *p = m->ram_rules + (size_t)v * m->stride, *fp;
        const uint8_t *gs = sym + (size_t)k * genes;
        uint64_t care, val;
        double x = rt->ga_off[k];
        for (j = 0; j < c; j++) {
            care = val = 0;
            for (g = 0; g < cb; g++) {
                uint64_t bit = UINT64_C(1) << (cb - 1u - g);
                if (gs[j * cb + g] != 2u)
                    care |= bit;
                if (gs[j * cb + g] == 1u)
                    val |= bit;
            }
            put_masks(p + (size_t)j * m->cond_bytes, m->cond_bytes, cb, care, val);
            flags |= (uint32_t)neg[k * c + j] << j;
        }
        care = val = 0;
        for (g = 0; g < m->ab; g++) {
            uint64_t bit = UINT64_C(1) << (m->ab - 1u - g);
            if (gs[c * cb + g] != 2u)
                care |= bit;
            if (gs[c * cb + g] == 1u)
                val |= bit;
        }
        put_masks(p + (size_t)c * m->cond_bytes, m->act_bytes, m->ab, care, val);
        fp = p + (size_t)c * m->cond_bytes + m->act_bytes;
        for (j = 0; j < m->flag_bytes; j++)
            fp[j] = (uint8_t)(flags >> (8u * j));
        if (x < m->min_strength) /* np.clip */
            x = m->min_strength;
        else if (x > m->max_strength)
            x = m->max_strength;
        m->strength[v] = x;
        if (m->flags[v] & 1u) /* _forget */
            m->n_prev--;
        m->flags[v] = 0;
    }
    m->n_ga++;
}
#endif

/* One ClassifierSystem.step on the one detector message msg (no internal messages: the
 * list is msg alone, its poster the environment), in the kernels' order (match_numpy /
 * auction_numpy, the same as match_loops / auction_loops):
 *   0. (learning, AFW_GA, ga_replace > 0) the GA when ga_period learning cycles have
 *      passed since the last (ga());
 *   1. (learning) match_loops' statistics: the external matches' count and strength sum,
 *      the population's sum, sequential in population order; covering when no external
 *      classifier matches or their sum is below cover_threshold * (pop_sum / N), then the
 *      match again;
 *   2. the bids, bid_coef * strength * bidf, of the matched, ascending; bid_noise: one
 *      normal per matched classifier drawn in that order, noisy bid b * (1 + noise * z);
 *      roulette: one uniform drawn next (always);
 *   3. effector: the first highest noisy external bid (max), or the first external
 *      classifier whose running sum of bids exceeds u * total (roulette, else the last);
 *      the action set: the winner, or (action_set) every matched external classifier
 *      advocating its action; nothing external matched: a uniform action (drawn now) and
 *      an empty action set;
 *   4. (learning) the bucket brigade: each payer's bid goes to the list's poster, here
 *      the environment: with env_chain, bid / n_prev to each of the last action set (the
 *      receipts summed in payer order), else it is lost; then per classifier, ascending:
 *      s - life_tax * s (life_tax > 0), - bid_tax * s (bid_tax > 0, matched), - bid_coef
 *      * s * bidf (payers), + receipts, clipped to [min_strength, max_strength];
 *   5. the action set becomes the last one (it gets the next reward); weight() = the
 *      largest strength in it, after the update. */
uint32_t afw_strength_cycle(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    const int learn = rt->learning != 0;
    uint32_t i, N = m->population, n_as = 0;
    srec r;
    int noisy = m->bid_noise > 0.0;
    long best = -1;
    double best_eb = 0.0, total = 0.0, chain = 0.0, wmax = 0.0;
    uint64_t action = 0;
#if AFW_GA
    /* 0. every ga_period learning cycles the GA runs first */
    if (learn && m->ga_replace > 0u && m->ga_clock >= m->ga_period) {
        ga(rt, m);
        m->ga_clock = 0;
    }
#endif
    if (learn) { /* 1. match_loops' stats, covering */
        uint32_t n_ext = 0;
        uint64_t n_adv = 0;
        double ext_sum = 0.0, pop_sum = 0.0;
        int tracked = m->ab <= 12u;
        if (tracked)
            memset(rt->l_adv, 0, sizeof(uint64_t) * ((((size_t)1 << m->ab) + 63u) / 64u));
        for (i = 0; i < N; i++) {
            decode(m, i, msg, &r);
            pop_sum += r.strength;
            if (!r.match || r.internal)
                continue;
            n_ext++;
            ext_sum += r.strength;
            if (tracked) {
                uint64_t a = action_of(m, &r, msg);
                if (!(rt->l_adv[a >> 6] >> (a & 63u) & 1u)) {
                    rt->l_adv[a >> 6] |= UINT64_C(1) << (a & 63u);
                    n_adv++;
                }
            }
        }
        if (n_ext == 0 || ext_sum < m->cover_threshold * (pop_sum / (double)N))
            cover(rt, m, msg, pop_sum, rt->l_adv, tracked, n_adv);
    }
    /* 2., 3. bids, noise, the effector's winner; flags bit 1 marks the matched (the rules
     * do not change again in this step, so the passes below decode only those) */
    for (i = 0; i < N; i++) {
        decode(m, i, msg, &r);
        m->flags[i] = (uint8_t)((m->flags[i] & 1u) | (r.match ? 2u : 0u));
        if (!r.match)
            continue;
        offer(rt, m, &r, i, noisy, &total, &best, &best_eb);
    }
    if (m->roulette)
        best = roulette(rt, m, N, msg, total, 1);
    if (best < 0) {
        action = afw_below(&rt->rng_state, (uint32_t)1u << m->ab); /* no action set */
    } else {
        decode(m, (uint32_t)best, msg, &r);
        action = action_of(m, &r, msg);
    }
    /* 4. the payers' receipts along the chain: the same sum for each of the last set */
    if (learn && best >= 0 && m->env_chain && m->n_prev > 0) {
        for (i = 0; i < N; i++) {
            if (!(m->flags[i] & 2u))
                continue;
            decode(m, i, msg, &r);
            if (r.internal)
                continue;
            if (m->payment_action_set ? action_of(m, &r, msg) != action : (long)i != best)
                continue;
            if (!r.has_pos)
                continue; /* no condition satisfied by a message: paid to nobody */
            chain += bid(m, &r) / 1.0 / (double)m->n_prev; /* share = bid / n_sat */
        }
    }
    /* 4., 5. the strength update, the new action set and its weight */
    for (i = 0; i < N; i++) {
        int in_as = 0, matched = (m->flags[i] & 2u) != 0;
        if (matched) {
            decode(m, i, msg, &r);
            in_as = best >= 0 && !r.internal &&
                    (m->payment_action_set ? action_of(m, &r, msg) == action : (long)i == best);
        }
        if (learn) {
            double s = m->strength[i], x = s;
            if (m->life_tax > 0.0)
                x = x - m->life_tax * s;
            if (m->bid_tax > 0.0 && matched)
                x = x - m->bid_tax * s;
            if (in_as)
                x = x - m->bid_coefficient * s * bid_factor(m, &r);
            x = x + ((m->flags[i] & 1u) ? chain : 0.0);
            if (x < m->min_strength) /* np.clip */
                x = m->min_strength;
            else if (x > m->max_strength)
                x = m->max_strength;
            m->strength[i] = x;
        }
        m->flags[i] = (uint8_t)in_as;
        if (in_as) {
            if (n_as == 0 || m->strength[i] > wmax)
                wmax = m->strength[i];
            n_as++;
        }
    }
    m->n_prev = n_as;
    m->weight = n_as ? wmax : 0.0;
    if (learn)
        m->ga_clock++;
    return (uint32_t)action;
}

/* ClassifierSystem.reward: the payoff split equally over the last action set, each
 * strength min(max(s + share, lo), hi); nothing when the set is empty. */
void afw_strength_reward(afw_module *m, double payoff)
{
    uint32_t i;
    double share;
    if (!m->strength || m->n_prev == 0)
        return;
    share = payoff / (double)m->n_prev;
    for (i = 0; i < m->population; i++) {
        double x;
        if (!(m->flags[i] & 1u))
            continue;
        x = m->strength[i] + share;
        if (m->min_strength > x)
            x = m->min_strength;
        if (m->max_strength < x)
            x = m->max_strength;
        m->strength[i] = x;
    }
}
#endif
