/* The strength kind (controllers/lcs.py ClassifierSystem, controllers/_kernels.py
 * match_numpy / auction_numpy, the same as match_loops / auction_loops): one detector
 * message a step and, with internal messages on (message_list_size > 1, internal_messages,
 * condition_bits == action_bits), the message list: the detector message first, then the
 * internal messages the internal classifiers with the highest noisy bids posted on the
 * previous step (m->pend_msg, up to message_list_size - 1 = m->slots), frozen or learning.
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

/* The message list of one step (ClassifierSystem._fill_list): position 0 the detector
 * message (poster -1, the environment), 1.. the pending internal messages by rank, each
 * with the classifier that posted it (-2: replaced since, by the GA). */
typedef struct {
    uint32_t n;
    uint64_t msg[AFW_MAX_MESSAGES];
    int32_t poster[AFW_MAX_MESSAGES];
} mlist;

/* The internal winners of one step (auction_loops' out_iw / out_imsg): the matched
 * internal classifiers of the highest noisy bids, at most m->slots, by rank (a tie keeps
 * the earlier classifier first), with the messages they post. */
#define N_PEND (AFW_MAX_MESSAGES > 1 ? AFW_MAX_MESSAGES - 1 : 1)
typedef struct {
    uint32_t n;
    uint32_t cls[N_PEND];
    double eb[N_PEND];
    uint64_t msg[N_PEND];
} winners;

typedef struct {
    int match;     /* satisfied by the list (match_loops) */
    int pmsg;      /* the list position satisfying its first non-negated condition, or -1 */
    uint32_t sat;  /* bit k: list message k satisfies one of its non-negated conditions */
    int internal;  /* an internal classifier: it matches and draws noise, never acts */
    uint64_t cared; /* care bits of all its conditions */
    uint64_t act_care, act_val;
    double strength; /* clamped into [min_strength, max_strength] */
} srec;

/* ClassifierSystem._fill_list: the detector message, then the pending internal messages
 * (all of them: at most message_list_size - 1 were posted). */
static void fill_list(const afw_module *m, uint64_t msg, mlist *L)
{
    L->n = 1u;
    L->msg[0] = msg;
    L->poster[0] = -1;
#if AFW_MAX_MESSAGES > 1
    uint32_t k;
    L->n = 1u + m->n_pend;
    for (k = 0; k < m->n_pend && k < AFW_MAX_MESSAGES - 1u; k++) {
        L->msg[1u + k] = m->pend_msg[k];
#if AFW_LEARNING
        L->poster[1u + k] = m->pend_poster[k];
#else
        L->poster[1u + k] = -2; /* frozen: nobody is paid */
#endif
    }
#else
    (void)m;
#endif
}

/* Classifier i's rule (the image's record, or its copy in RAM while learning) decoded
 * against the message list, with its strength (match_loops): a plain condition is
 * satisfied by the detector message, an "@" one by some internal message, a negated one
 * by none of its source. */
static void decode(const afw_module *m, uint32_t i, const mlist *L, srec *r)
{
    unsigned j, k;
    uint64_t care, val;
    int extra, seen = 0;
    uint32_t flags = 0;
    const uint8_t *p = m->rules + (size_t)i * m->stride;
    const uint8_t *fp = p + (size_t)m->n_cond * m->cond_bytes + m->act_bytes;
    double s;
    for (k = 0; k < m->flag_bytes; k++)
        flags |= (uint32_t)fp[k] << (8u * k);
    r->match = 1;
    r->pmsg = -1;
    r->sat = 0;
    r->internal = (int)(flags >> (2u * m->n_cond) & 1u);
    r->cared = 0;
    for (j = 0; j < m->n_cond; j++) {
        uint32_t hits = 0, lo = 0, hi = 1;
        afw_masks(p + (size_t)j * m->cond_bytes, m->cond_bytes, m->cb, &care, &val, &extra);
        r->cared += afw_popcount(care);
        if (flags >> (m->n_cond + j) & 1u) { /* "@": the internal messages */
            lo = 1;
            hi = L->n;
        }
        for (k = lo; k < hi; k++)
            if ((L->msg[k] & care) == val)
                hits |= UINT32_C(1) << k;
        if (flags >> j & 1u) { /* negated */
            if (hits)
                r->match = 0;
        } else {
            if (!hits)
                r->match = 0;
            r->sat |= hits;
            if (!seen) { /* pmsg: the first message satisfying the first such condition */
                seen = 1;
                for (k = 0; hits && !(hits >> k & 1u); k++)
                    ;
                r->pmsg = hits ? (int)k : -1;
            }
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

/* Its action (or, internal, the message it posts): pass-through '*' bits copy the message
 * satisfying its first non-negated condition (none: 0). */
static uint64_t action_of(const afw_module *m, const srec *r, const mlist *L)
{
    uint64_t base = r->pmsg >= 0 ? L->msg[r->pmsg] : 0u;
    return (r->act_val | (base & ~r->act_care)) & afw_low_mask(m->ab);
}

/* An internal classifier of noisy bid e into the winners (at most slots): after every one
 * of a higher or equal bid (auction_loops picks the first highest, rank by rank). */
static void enter(winners *w, uint32_t slots, uint32_t i, double e, uint64_t msg)
{
    uint32_t p = w->n, k;
    if (slots > N_PEND) /* not reached: a longer list is refused at load */
        slots = N_PEND;
    while (p > 0 && w->eb[p - 1u] < e)
        p--;
    if (p >= slots)
        return;
    for (k = w->n < slots ? w->n : slots - 1u; k > p; k--) {
        w->cls[k] = w->cls[k - 1u];
        w->eb[k] = w->eb[k - 1u];
        w->msg[k] = w->msg[k - 1u];
    }
    w->cls[p] = i;
    w->eb[p] = e;
    w->msg[p] = msg;
    if (w->n < slots)
        w->n++;
}

/* The internal winners' messages become the next step's (ClassifierSystem._pend_msgs and
 * _pend_posters). */
static void post(afw_module *m, const winners *w)
{
#if AFW_MAX_MESSAGES > 1
    uint32_t k;
    m->n_pend = (uint8_t)w->n;
    for (k = 0; k < w->n && k < N_PEND; k++) {
        m->pend_msg[k] = w->msg[k];
#if AFW_LEARNING
        m->pend_poster[k] = (int32_t)w->cls[k];
#endif
    }
#else
    (void)w;
    m->n_pend = 0;
#endif
}

/* One matched classifier in the auction (_kernels.py auction_loops): its bid, its noise
 * normal (drawn for internal classifiers too, which never act), then the roulette's total or
 * the max-bid winner so far (a tie keeps the earlier one); an internal one competes for
 * the list's slots. */
static void offer(afw_runtime *rt, const afw_module *m, const srec *r, uint32_t i, int noisy,
                  double *total, long *best, double *best_eb, winners *w, const mlist *L)
{
    double b = bid(m, r), e = b;
    if (noisy) {
        double z = afw_normal(&rt->rng_state);
        e = b * (1.0 + m->bid_noise * z);
    }
    if (r->internal) {
        if (m->slots)
            enter(w, m->slots, i, e, action_of(m, r, L));
        return;
    }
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
static long roulette(afw_runtime *rt, const afw_module *m, uint32_t n, const mlist *L,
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
        decode(m, i, L, &r);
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
    mlist L;
    winners w;
    /* pass 1: match, draw the noise in matched order, the max-bid winner */
#if AFW_LEARNING
    if (m->strength) /* the state is in RAM: the whole cycle, learning or not */
        return afw_strength_cycle(rt, m, msg);
#endif
    fill_list(m, msg, &L);
    memset(&w, 0, sizeof w);
    for (i = 0; i < m->population; i++) {
        decode(m, i, &L, &r);
        if (!r.match)
            continue;
        offer(rt, m, &r, i, noisy, &total, &best, &best_eb, &w, &L);
    }
    if (m->roulette)
        best = roulette(rt, m, m->population, &L, total, 0);
    post(m, &w); /* the next step's internal messages */
    if (best < 0) { /* nothing matched: a uniform action, no action set */
        m->weight = 0.0;
        return afw_below(&rt->rng_state, (uint32_t)1u << m->ab);
    }
    decode(m, (uint32_t)best, &L, &r);
    action = action_of(m, &r, &L);
    m->weight = r.strength;
    if (m->payment_action_set) { /* the action set: every matched one advocating it */
        double wmax = 0.0;
        int any = 0;
        for (i = 0; i < m->population; i++) {
            decode(m, i, &L, &r);
            if (r.match && !r.internal && action_of(m, &r, &L) == action) {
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
/* ---- the GA: ClassifierSystem._ga, the conditions' sources ('@') and the internal tags
 * ('=>') carried with the genes ------------------------------------------------------------ */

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
 *     from the point on, the negation and source flags of the conditions starting there
 *     or later, and the internal tags (they travel with the action, always in the tail);
 *   mutation: parents x genes uniforms (mutated when below p_mutation), then parents x
 *     genes shifts 1 + below(2): a symbol becomes (sym + shift) % 3, an action bit 1 - sym
 *     without pass-through; then, when p_negation > 0, parents x conditions uniforms
 *     flipping negation flags (below p_mutation); then, with internal messages on,
 *     parents x conditions uniforms flipping the source flags and parents uniforms
 *     flipping the internal tags (below p_mutation);
 *   offspring strength: the pair's mean strength (s_a + s_b) / 2.0 * offspring_strength,
 *     clipped; the first ga_replace offspring replace the victims (victims()), which leave
 *     the last action set, and a pending message a victim posted is paid to nobody. */
static void ga(afw_runtime *rt, afw_module *m)
{
    uint32_t N = m->population, n_off = m->ga_replace, n_par = n_off + (n_off & 1u);
    uint32_t n_pairs = n_par / 2u, c = m->n_cond, cb = m->cb;
    uint32_t genes = c * cb + m->ab, i, k, g, j;
    uint8_t *sym = rt->ga_sym, *neg = rt->ga_neg, *tag = rt->ga_tag;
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
        for (j = 0; j < c; j++) /* bit 0 negated, bit 1 the source */
            neg[k * c + j] = (uint8_t)((flags >> j & 1u) | (flags >> (c + j) & 1u) << 1);
        tag[k] = (uint8_t)(flags >> (2u * c) & 1u);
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
        tmp = tag[2u * k];
        tag[2u * k] = tag[2u * k + 1u];
        tag[2u * k + 1u] = tmp;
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
                neg[k] = (uint8_t)(neg[k] ^ 1u);
    if (m->slots) { /* internal messages on: the sources, then the tags */
        for (k = 0; k < n_par * c; k++)
            if (afw_uniform(&rt->rng_state) < m->p_mutation)
                neg[k] = (uint8_t)(neg[k] ^ 2u);
        for (k = 0; k < n_par; k++)
            if (afw_uniform(&rt->rng_state) < m->p_mutation)
                tag[k] = (uint8_t)(tag[k] ^ 1u);
    }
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
            flags |= (uint32_t)(neg[k * c + j] & 1u) << j;
            flags |= (uint32_t)(neg[k * c + j] >> 1) << (c + j);
        }
        flags |= (uint32_t)tag[k] << (2u * c);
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
#if AFW_MAX_MESSAGES > 1
        for (j = 0; j < m->n_pend && j < AFW_MAX_MESSAGES - 1u; j++) /* _forget: its pending */
            if (m->pend_poster[j] == (int32_t)v) /* message is paid to nobody */
                m->pend_poster[j] = -2;
#endif
    }
    m->n_ga++;
}
#endif

/* A payer's bid (auction_loops' bucket brigade), split equally over the list messages that
 * satisfy its non-negated conditions: an internal message's share to its poster (acc, by
 * list position; -2, replaced: to nobody), the detector message's, with env_chain, share /
 * n_prev to each of the last action set (the same sum for each: chain), else lost. */
static void pay(const afw_module *m, const srec *r, const mlist *L, double *acc, double *chain)
{
    uint32_t n_sat = afw_popcount(r->sat), k;
    double share;
    if (n_sat == 0)
        return;
    share = bid(m, r) / (double)n_sat;
    for (k = 0; k < L->n; k++) {
        if (!(r->sat >> k & 1u))
            continue;
        if (L->poster[k] >= 0)
            acc[k] += share;
        else if (L->poster[k] == -1 && m->env_chain && m->n_prev > 0)
            *chain += share / (double)m->n_prev;
    }
}

/* One ClassifierSystem.step on the detector message msg, in the kernels' order
 * (match_numpy / auction_numpy, the same as match_loops / auction_loops):
 *   0. (learning, AFW_GA, ga_replace > 0) the GA when ga_period learning cycles have
 *      passed since the last (ga()); a pending message whose poster it replaced is paid
 *      to nobody;
 *   1. the message list: msg (poster: the environment), then the internal messages posted
 *      on the last step (fill_list);
 *   2. (learning) match_loops' statistics: the external matches' count and strength sum,
 *      the population's sum, sequential in population order; covering when no external
 *      classifier matches or their sum is below cover_threshold * (pop_sum / N), then the
 *      match again (the list's posters are kept: a covered poster's new classifier is paid
 *      its share, as in Python, where _forget changes only the pending list);
 *   3. the bids, bid_coef * strength * bidf, of the matched, ascending; bid_noise: one
 *      normal per matched classifier drawn in that order (internal ones included), noisy
 *      bid b * (1 + noise * z); roulette: one uniform drawn next (always);
 *   4. effector: the first highest noisy external bid (max), or the first external
 *      classifier whose running sum of bids exceeds u * total (roulette, else the last);
 *      the action set: the winner, or (action_set) every matched external classifier
 *      advocating its action; nothing external matched: a uniform action (drawn now) and
 *      an empty action set; the internal winners: the matched internal classifiers of the
 *      highest noisy bids (the first of equal ones), at most message_list_size - 1;
 *   5. (learning) the bucket brigade: each payer, the action set ascending then the
 *      internal winners by rank, pays its bid (pay()); then per classifier, ascending:
 *      s - life_tax * s (life_tax > 0), - bid_tax * s (bid_tax > 0, matched), - bid_coef
 *      * s * bidf (payers), + receipts, clipped to [min_strength, max_strength];
 *   6. the action set becomes the last one (it gets the next reward); weight() = the
 *      largest strength in it, after the update; the internal winners' messages are the
 *      next step's. */
uint32_t afw_strength_cycle(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    const int learn = rt->learning != 0;
    uint32_t i, k, N = m->population, n_as = 0;
    srec r;
    int noisy = m->bid_noise > 0.0;
    long best = -1;
    double best_eb = 0.0, total = 0.0, chain = 0.0, wmax = 0.0;
    double acc[AFW_MAX_MESSAGES];
    uint64_t action = 0;
    mlist L;
    winners w;
#if AFW_GA
    /* 0. every ga_period learning cycles the GA runs first */
    if (learn && m->ga_replace > 0u && m->ga_clock >= m->ga_period) {
        ga(rt, m);
        m->ga_clock = 0;
    }
#endif
    fill_list(m, msg, &L); /* 1. */
    memset(&w, 0, sizeof w);
    if (learn) { /* 2. match_loops' stats, covering */
        uint32_t n_ext = 0;
        uint64_t n_adv = 0;
        double ext_sum = 0.0, pop_sum = 0.0;
        int tracked = m->ab <= 12u;
        if (tracked)
            memset(rt->l_adv, 0, sizeof(uint64_t) * ((((size_t)1 << m->ab) + 63u) / 64u));
        for (i = 0; i < N; i++) {
            decode(m, i, &L, &r);
            pop_sum += r.strength;
            if (!r.match || r.internal)
                continue;
            n_ext++;
            ext_sum += r.strength;
            if (tracked) {
                uint64_t a = action_of(m, &r, &L);
                if (!(rt->l_adv[a >> 6] >> (a & 63u) & 1u)) {
                    rt->l_adv[a >> 6] |= UINT64_C(1) << (a & 63u);
                    n_adv++;
                }
            }
        }
        if (n_ext == 0 || ext_sum < m->cover_threshold * (pop_sum / (double)N))
            cover(rt, m, msg, pop_sum, rt->l_adv, tracked, n_adv);
    }
    /* 3., 4. bids, noise, the effector's winner, the internal winners; flags bit 1 marks
     * the matched (the rules do not change again in this step, so the passes below decode
     * only those) */
    for (i = 0; i < N; i++) {
        decode(m, i, &L, &r);
        m->flags[i] = (uint8_t)((m->flags[i] & 1u) | (r.match ? 2u : 0u));
        if (!r.match)
            continue;
        offer(rt, m, &r, i, noisy, &total, &best, &best_eb, &w, &L);
    }
    if (m->roulette)
        best = roulette(rt, m, N, &L, total, 1);
    if (best < 0) {
        action = afw_below(&rt->rng_state, (uint32_t)1u << m->ab); /* no action set */
    } else {
        decode(m, (uint32_t)best, &L, &r);
        action = action_of(m, &r, &L);
    }
    /* 5. the payers' receipts: by list position (internal posters), and along the chain
     * (the same sum for each of the last action set) */
    for (k = 0; k < L.n; k++)
        acc[k] = 0.0;
    if (learn) {
        for (i = 0; best >= 0 && i < N; i++) { /* the action set, ascending */
            if (!(m->flags[i] & 2u))
                continue;
            decode(m, i, &L, &r);
            if (r.internal)
                continue;
            if (m->payment_action_set ? action_of(m, &r, &L) != action : (long)i != best)
                continue;
            pay(m, &r, &L, acc, &chain);
        }
        for (k = 0; k < w.n; k++) { /* the internal winners, by rank */
            decode(m, w.cls[k], &L, &r);
            pay(m, &r, &L, acc, &chain);
        }
    }
    /* 5., 6. the strength update, the new action set and its weight */
    for (i = 0; i < N; i++) {
        int in_as = 0, is_iw = 0, matched = (m->flags[i] & 2u) != 0;
        if (matched) {
            decode(m, i, &L, &r);
            in_as = best >= 0 && !r.internal &&
                    (m->payment_action_set ? action_of(m, &r, &L) == action : (long)i == best);
            for (k = 0; k < w.n; k++)
                if (w.cls[k] == i)
                    is_iw = 1;
        }
        if (learn) {
            double s = m->strength[i], x = s, recv = (m->flags[i] & 1u) ? chain : 0.0;
            for (k = 1; k < L.n; k++) /* what it posted on the last step was paid for */
                if (L.poster[k] == (int32_t)i)
                    recv = recv + acc[k];
            if (m->life_tax > 0.0)
                x = x - m->life_tax * s;
            if (m->bid_tax > 0.0 && matched)
                x = x - m->bid_tax * s;
            if (in_as || is_iw)
                x = x - m->bid_coefficient * s * bid_factor(m, &r);
            x = x + recv;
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
    post(m, &w); /* the internal winners' messages: the next step's list */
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
