/* The tinbergen architecture (controllers/tinbergen.py, Tinbergen._decide) for a loaded
 * rule set: the instinct centers' stimulus, excitation (stimulus, motivation, the parents'
 * signals), inhibition by the same level's released centers (or, with settle rounds, its
 * stimulated ones within the cycle), release with hysteresis,
 * the higher centers' 2-bit codes to their children and the activation-weighted average
 * of the released leaves' moves (nearest_direction_exact). A loaded rule set does not grow
 * (no Growth: Tinbergen built by from_dict), so neither does this. The order of the
 * learners' steps is Python's (the higher centers from the top level down, each level in
 * layout order, then the stimulated leaves in layout order), so that their draws from the
 * shared stream line up; the arithmetic is Python's, in its order, in binary64. */
#include "afw_internal.h"

#define STAY 0u

void afw_tinbergen_reset(afw_runtime *rt)
{
    unsigned k;
    afw_tinbergen *tb = &rt->tb;
    for (k = 0; k < AFW_MAX_MODULES; k++) {
        tb->act[k] = 0.0;
        tb->rel[k] = 0;
        tb->center_motor[k] = AFW_NO_PROPOSAL;
    }
    tb->in_control = -1;
}

/* Tinbergen._below: a center's field and the leaves split off its leaves (they stand in
 * their sources' place). */
static uint32_t below(const afw_tinbergen *tb, uint32_t field, unsigned L)
{
    unsigned k;
    for (k = 0; k < L && k < AFW_MAX_LAYOUT; k++)
        if (tb->split_from[k] != 0xFFu && (field >> tb->split_from[k] & 1u))
            field |= 1u << k;
    return field;
}

/* Tinbergen._average: the released ones of the leaves in `field` (a mask, leaf order). */
static uint8_t average(const afw_runtime *rt, uint32_t field, const double *act,
                       const uint8_t *rel)
{
    double vx = 0.0, vy = 0.0, wsum = 0.0;
    unsigned k;
    for (k = 0; k < rt->n_layout; k++) {
        uint8_t mm = rt->last_motor[k];
        double w;
        if (!(field >> k & 1u) || mm == AFW_NO_PROPOSAL || !rel[k])
            continue;
        w = act[k];
        vx += w * afw_vec_x(mm);
        vy += w * afw_vec_y(mm);
        wsum += w;
    }
    return wsum <= 0.0 ? (uint8_t)STAY : afw_nearest(vx / wsum, vy / wsum, rt->stay_below);
}

/* Tinbergen._excitation: E of node n, from its stimulus, motivation and parents' signals. */
static double excitation(const afw_tinbergen *tb, unsigned n, const uint8_t *stim,
                         const double *motiv, const double *signal)
{
    return tb->stimulus_gain * (double)stim[n] + tb->motivation_gain * motiv[n] + signal[n];
}

/* Tinbergen._settle: the competition within the cycle on level `lv` (tb->settle rounds from
 * A = E, each from the previous round's values; the inhibitors are the level's other
 * stimulated nodes). Leaves each node's last A in set_a and I in set_i. */
static void settle(const afw_tinbergen *tb, unsigned lv, unsigned N, const uint8_t *stim,
                   const double *motiv, const double *signal, double *set_a, double *set_i)
{
    double exc[AFW_MAX_MODULES], cur[AFW_MAX_MODULES];
    unsigned n, o, t;
    for (n = 0; n < N; n++) {
        if (tb->level[n] != lv)
            continue;
        exc[n] = excitation(tb, n, stim, motiv, signal);
        cur[n] = exc[n];
        set_i[n] = 0.0;
    }
    for (t = 0; t < tb->settle; t++) {
        for (n = 0; n < N; n++) {
            double s = 0.0;
            if (tb->level[n] != lv)
                continue;
            for (o = 0; o < N; o++) {
                double p;
                if (o == n || tb->level[o] != lv || !stim[o])
                    continue;
                p = cur[o];
                s += p < 0.0 ? 0.0 : p; /* max(A, 0.0), as Python's keeps -0.0 */
            }
            set_i[n] = tb->inhibition * s;
        }
        for (n = 0; n < N; n++)
            if (tb->level[n] == lv)
                cur[n] = exc[n] - set_i[n];
    }
    for (n = 0; n < N; n++)
        if (tb->level[n] == lv)
            set_a[n] = cur[n];
}

int afw_tinbergen_decide(afw_runtime *rt, const uint64_t *msgs, const uint8_t *active,
                         const uint32_t *internal, uint32_t internal_present, uint8_t *motor)
{
    afw_tinbergen *tb = &rt->tb;
    unsigned L = rt->n_layout, C = tb->n_centers, N = L + C, k, j, n, o, lv;
    uint8_t stim[AFW_MAX_MODULES], rel[AFW_MAX_MODULES], acted[AFW_MAX_MODULES];
    double motiv[AFW_MAX_MODULES], act[AFW_MAX_MODULES], signal[AFW_MAX_MODULES];
    double set_a[AFW_MAX_MODULES], set_i[AFW_MAX_MODULES];
    uint32_t stim_mask = 0, slot_mask;
    unsigned n_acted = 0;
    double best_w = -1.0;
    int best = -1;
    /* the motivations (Python reads them after every leaf's message) */
    for (k = 0; k < AFW_MAX_MODULES; k++)
        motiv[k] = 0.0;
    for (k = 0; k < tb->n_motivations; k++) {
        unsigned c = tb->mot_code[k], bits = tb->mot_bits[k];
        uint32_t v;
        if (!(internal_present >> c & 1u) || internal == NULL)
            return AFW_DECIDE_MISSING;
        v = internal[c];
        if (v >= (1u << bits))
            return AFW_DECIDE_RANGE;
        motiv[tb->mot_leaf[k]] = (double)v / (double)((1u << bits) - 1u);
    }
    for (k = 0; k < AFW_MAX_LAYOUT; k++)
        rt->last_motor[k] = AFW_NO_PROPOSAL;
    for (k = 0; k < AFW_MAX_MODULES; k++)
        tb->center_motor[k] = AFW_NO_PROPOSAL;
    rt->acted = 0;
    rt->n_order = 0;
    rt->overruled = 0;
    /* stimulus: a leaf's first input is not zero (and, for a leaf with a domain, one of its
     * values); a center's, any leaf below it */
    for (k = 0; k < L && k < AFW_MAX_LAYOUT; k++) {
        stim[k] = active[k];
        if (stim[k] && tb->dom_mask[k] != 0u) { /* its stimulus field: below 2**4 */
            const afw_layout_module *lm = &rt->layout[k];
            uint64_t v = msgs[k] >> (unsigned)(lm->bits - lm->width[0]);
            uint32_t mask = tb->dom_mask[k];
            stim[k] = (uint8_t)(v < 16u && (mask >> v & 1u));
        }
        if (stim[k])
            stim_mask |= 1u << k;
    }
    /* a center reads a leaf's bit as "it or a leaf split off it is stimulated" */
    slot_mask = stim_mask;
    for (k = 0; k < L && k < AFW_MAX_LAYOUT; k++)
        if (tb->split_from[k] != 0xFFu && stim[k])
            slot_mask |= 1u << tb->split_from[k];
    for (k = 0; k < C; k++)
        stim[L + k] = (uint8_t)((below(tb, tb->centers[k].field, L) & stim_mask) != 0u);
    for (k = 0; k < AFW_MAX_MODULES; k++) {
        act[k] = tb->act[k];
        rel[k] = tb->rel[k];
        signal[k] = 0.0;
    }
    for (lv = tb->top; lv >= 1u; lv--) {
        if (lv == 1u) /* a split leaf gets what its parents send its source */
            for (k = 0; k < L && k < AFW_MAX_LAYOUT; k++)
                if (tb->split_from[k] != 0xFFu)
                    signal[k] = signal[tb->split_from[k]];
        if (tb->settle)
            settle(tb, lv, N, stim, motiv, signal, set_a, set_i);
        for (n = 0; n < N; n++) {
            double e, s = 0.0, i, a;
            if (tb->level[n] != lv)
                continue;
            if (tb->settle) {
                a = set_a[n];
                i = set_i[n];
            } else {
                e = excitation(tb, n, stim, motiv, signal);
                for (o = 0; o < N; o++) {
                    double p;
                    if (o == n || tb->level[o] != lv || !tb->rel[o] || !stim[o])
                        continue;
                    p = tb->act[o];
                    s += p < 0.0 ? 0.0 : p; /* max(A', 0.0): Python's max keeps -0.0 */
                }
                i = tb->inhibition * s;
                a = e - i;
            }
            act[n] = a;
            if (!stim[n])
                rel[n] = 0;
            else if (tb->threshold == 0.0)
                rel[n] = (uint8_t)(a > 0.0);
            else {
                double low = tb->rel[n] ? tb->threshold - tb->hysteresis : tb->threshold;
                rel[n] = (uint8_t)(a >= low);
            }
        }
        for (n = L; n < N; n++) {
            const afw_tb_center *c = &tb->centers[n - L];
            uint64_t msg = 0;
            uint32_t code;
            unsigned kc = c->n_children;
            if (tb->level[n] != lv || !rel[n] ||
                afw_popcount(below(tb, c->field, L) & stim_mask) < 2u)
                continue; /* released, and a conflict below it: two stimulated leaves */
            for (k = 0; k < L; k++)
                if (c->field >> k & 1u)
                    msg = msg << 1 | (slot_mask >> k & 1u);
            code = afw_step(rt, c->table, msg);
            for (j = 0; j < kc; j++) {
                double x = tb->parent_gain * tb->parent_levels[(code >> (2u * (kc - 1u - j))) & 3u];
                signal[c->child[j]] += x;
            }
            acted[n_acted++] = (uint8_t)(n - L);
        }
        if (lv == 1u)
            break;
    }
    for (k = 0; k < L; k++) {
        if (!stim[k])
            continue;
        rt->last_motor[k] = (uint8_t)afw_step(rt, rt->layout[k].table, msgs[k]);
        if (rel[k] && act[k] > best_w) {
            best = (int)k;
            best_w = act[k];
        }
    }
    *motor = average(rt, (1u << L) - 1u, act, rel); /* every leaf (L <= 8) */
    for (k = 0; k < n_acted; k++) {
        const afw_tb_center *c = &tb->centers[acted[k]];
        tb->center_motor[acted[k]] = average(rt, below(tb, c->field, L), act, rel);
    }
    for (k = 0; k < N; k++) {
        tb->act[k] = act[k];
        tb->rel[k] = rel[k];
    }
    tb->in_control = best < 0 ? -1 : (int)rt->layout[best].table;
    /* Decision.acted: the stepped leaves (layout order), then the centers in their order;
     * overruled: the stimulated leaves not released */
    rt->n_order = 0;
    for (k = 0; k < L; k++) {
        if (!stim[k])
            continue;
        rt->order[rt->n_order++] = rt->layout[k].table;
        if (!rel[k])
            rt->overruled = (uint16_t)(rt->overruled | 1u << rt->layout[k].table);
    }
    for (k = 0; k < n_acted; k++)
        rt->order[rt->n_order++] = tb->centers[acted[k]].table;
    return AFW_DECIDE_OK;
}
