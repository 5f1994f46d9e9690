/* The strength kind's frozen step (controllers/lcs.py ClassifierSystem.step with learning
 * off, controllers/_kernels.py match_loops and auction_loops): one detector message, no
 * internal messages (refused at load), no covering, no strength update.
 *
 * Nothing is stored per classifier: the records are read in place, and a strength and its
 * bid factor are recomputed exactly as ClassifierSystem.from_dict computes them. */
#include "afw_internal.h"

typedef struct {
    int match;     /* satisfied by the message */
    int has_pos;   /* it has a non-negated condition (pmsg >= 0) */
    int internal;  /* an internal classifier: it matches and draws noise, never acts */
    uint64_t cared; /* care bits of all its conditions */
    uint64_t act_care, act_val;
    double strength; /* clamped into [min_strength, max_strength] */
} srec;

static void decode(const afw_module *m, const uint8_t *p, uint64_t msg, srec *r)
{
    unsigned j, k;
    uint64_t care, val;
    int extra;
    uint32_t flags = 0;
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
    s = (double)afw_u32(fp + m->flag_bytes) * (1.0 / 65536.0);
    /* min(max(value, lo), hi), as _strength_classifiers clamps it */
    if (m->min_strength > s)
        s = m->min_strength;
    if (m->max_strength < s)
        s = m->max_strength;
    r->strength = s;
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

uint32_t afw_strength_step(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    uint32_t i;
    const uint8_t *p;
    srec r;
    int noisy = m->bid_noise > 0.0;
    long best = -1;
    double best_eb = 0.0, total = 0.0;
    uint64_t action;
    /* pass 1: match, draw the noise in matched order, the max-bid winner */
    for (i = 0, p = m->table; i < m->population; i++, p += m->record) {
        double b, e;
        decode(m, p, msg, &r);
        if (!r.match)
            continue;
        b = bid(m, &r);
        if (noisy) {
            double z = afw_normal(&rt->rng_state);
            e = b * (1.0 + m->bid_noise * z);
        } else {
            e = b;
        }
        if (r.internal)
            continue;
        if (m->roulette) {
            total += b;
        } else if (best < 0 || e > best_eb) {
            best = (long)i;
            best_eb = e;
        }
    }
    if (m->roulette) {
        double u = afw_uniform(&rt->rng_state); /* drawn even when nothing matched */
        double target = u * total, run = 0.0;
        long last = -1;
        for (i = 0, p = m->table; i < m->population; i++, p += m->record) {
            decode(m, p, msg, &r);
            if (!r.match || r.internal)
                continue;
            run += bid(m, &r);
            last = (long)i;
            if (run > target) {
                best = (long)i;
                break;
            }
        }
        if (best < 0)
            best = last;
    }
    if (best < 0) { /* nothing matched: a uniform action, no action set */
        m->weight = 0.0;
        return afw_below(&rt->rng_state, (uint32_t)1u << m->ab);
    }
    decode(m, m->table + (size_t)best * m->record, msg, &r);
    action = action_of(m, &r, msg);
    m->weight = r.strength;
    if (m->payment_action_set) { /* the action set: every matched one advocating it */
        double wmax = 0.0;
        int any = 0;
        for (i = 0, p = m->table; i < m->population; i++, p += m->record) {
            decode(m, p, msg, &r);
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
