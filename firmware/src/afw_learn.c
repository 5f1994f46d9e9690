/* Onboard learning at the architecture's level (controllers/architectures.py): the
 * learning flag (Architecture.learning), the payoffs routed to the learners that acted
 * (Architecture.reward: a float to every learner of Decision.acted, a mapping to each
 * named one that acted), the end of an episode (Architecture.reset), and a fresh start of
 * the state in RAM (the rule set as deployed). The strength kind's own step and reward are
 * in afw_strength.c. */
#include "afw_internal.h"

void afw_learn_fresh(afw_runtime *rt)
{
#if AFW_LEARNING
    unsigned t;
    uint32_t i;
    if (!rt->loaded || !rt->in_ram)
        return;
    for (t = 0; t < rt->n_tables; t++) {
        afw_module *m = &rt->modules[t];
        uint32_t stride = m->record - 4u; /* the record without its Q16.16 strength */
        if (AFW_XCL(m)) { /* an accuracy table (afw_xcs.c) */
            afw_xcs_fresh(m);
            continue;
        }
        if (!m->strength)
            continue;
        for (i = 0; i < m->population; i++) {
            const uint8_t *rec = m->table + (size_t)i * m->record;
            memcpy(m->ram_rules + (size_t)i * stride, rec, stride);
            m->strength[i] = afw_record_strength(m, rec);
            m->flags[i] = 0;
        }
        m->rules = m->ram_rules;
        m->stride = stride;
        m->n_prev = 0;
        m->n_covered = 0;
        m->ga_clock = 0;
        m->n_ga = 0;
    }
#else
    (void)rt;
#endif
}

int afw_set_learning(afw_runtime *rt, int on)
{
    if (!rt->loaded)
        return AFW_DECIDE_NOT_LOADED;
    if (on && afw_learning_refusal(rt) != NULL)
        return AFW_UNSUPPORTED_ARCHITECTURE;
    rt->learning = (uint8_t)(on != 0);
    return AFW_OK;
}

int afw_learning(const afw_runtime *rt) { return rt->loaded && rt->learning; }

const char *afw_learning_refusal(const afw_runtime *rt)
{
    if (!rt->loaded)
        return "no rule set is loaded";
#if AFW_LEARNING
    return rt->learn_refusal;
#else
    return "this build of the runtime has no onboard learning (compile it with "
           "-DAFW_LEARNING=1)";
#endif
}

/* Learner.reward(payoff, executed=...) of table t, if it acted; ignored while frozen. The
 * accuracy kind ignores a payoff for an action not executed (an overruled proposal); the
 * strength kind does not look at it. */
static void reward_one(afw_runtime *rt, unsigned t, double payoff, int executed)
{
#if AFW_LEARNING
    afw_module *m = &rt->modules[t];
    if (!rt->learning || !((unsigned)rt->acted >> t & 1u))
        return;
    if (m->kind == AFW_KIND_STRENGTH)
        afw_strength_reward(m, payoff);
    else if (AFW_XCL(m) && executed)
        afw_xcs_reward(rt, m, payoff);
#else
    (void)rt;
    (void)t;
    (void)payoff;
    (void)executed;
#endif
}

int afw_reward_module(afw_runtime *rt, unsigned t, double payoff)
{
    if (!rt->loaded || t >= rt->n_tables)
        return AFW_DECIDE_NOT_LOADED;
    reward_one(rt, t, payoff, 1); /* a payoff by name: executed (Architecture.reward) */
    return AFW_OK;
}

int afw_reward(afw_runtime *rt, double payoff)
{
    unsigned k;
    if (!rt->loaded)
        return AFW_DECIDE_NOT_LOADED;
    /* in Decision.acted's order (an accuracy learner may draw a block of uniforms), each
     * overruled one told its move was not performed */
    for (k = 0; k < rt->n_order; k++)
        reward_one(rt, rt->order[k], payoff, !((unsigned)rt->overruled >> rt->order[k] & 1u));
    return AFW_OK;
}

void afw_reset(afw_runtime *rt)
{
    unsigned t;
#if AFW_LEARNING
    uint32_t i;
#endif
    if (!rt->loaded)
        return;
    if (rt->arch == AFW_ARCH_TINBERGEN) /* Tinbergen.reset_state: a fresh episode */
        afw_tinbergen_reset(rt);
    for (t = 0; t < rt->n_tables; t++) /* ClassifierSystem.reset: an empty message list */
        rt->modules[t].n_pend = 0;
#if AFW_LEARNING
    for (t = 0; t < rt->n_tables; t++) { /* each learner's reset, in order */
        afw_module *m = &rt->modules[t];
        if (AFW_XCL(m)) { /* XCSClassifierSystem.reset: a pending multi-step [A] is paid */
            afw_xcs_reset(rt, m);
            continue;
        }
        if (!m->strength) /* ClassifierSystem.reset: no last action set */
            continue;
        for (i = 0; i < m->population; i++)
            m->flags[i] = 0;
        m->n_prev = 0;
    }
#endif
}

long afw_strengths(const afw_runtime *rt, unsigned t, double *out, uint32_t n)
{
    const afw_module *m;
    uint32_t i, k;
    if (!rt->loaded || t >= rt->n_tables || rt->modules[t].kind != AFW_KIND_STRENGTH)
        return -1;
    m = &rt->modules[t];
    k = n < m->population ? n : m->population;
    for (i = 0; i < k; i++) {
#if AFW_LEARNING
        if (m->strength) {
            out[i] = m->strength[i];
            continue;
        }
#endif
        out[i] = afw_record_strength(m, m->table + (size_t)i * m->record);
    }
    return (long)k;
}

long afw_covered(const afw_runtime *rt, unsigned t)
{
    if (!rt->loaded || t >= rt->n_tables)
        return -1;
#if AFW_LEARNING
    return (long)rt->modules[t].n_covered;
#else
    return 0;
#endif
}

long afw_ga_runs(const afw_runtime *rt, unsigned t)
{
    if (!rt->loaded || t >= rt->n_tables)
        return -1;
#if AFW_LEARNING
    return (long)rt->modules[t].n_ga;
#else
    return 0;
#endif
}

long afw_rules(const afw_runtime *rt, unsigned t, uint8_t *out, uint32_t n)
{
    const afw_module *m;
    uint32_t i, rule;
    if (!rt->loaded || t >= rt->n_tables || rt->modules[t].kind != AFW_KIND_STRENGTH)
        return -1;
    m = &rt->modules[t];
    rule = m->record - 4u;
    for (i = 0; i < m->population && (uint64_t)(i + 1u) * rule <= n; i++)
        memcpy(out + (size_t)i * rule, m->rules + (size_t)i * m->stride, rule);
    return (long)i * (long)rule;
}

long afw_messages(const afw_runtime *rt, unsigned t, uint64_t *msgs, int32_t *posters,
                  uint32_t n)
{
    const afw_module *m;
    uint32_t k;
    if (!rt->loaded || t >= rt->n_tables || rt->modules[t].kind != AFW_KIND_STRENGTH)
        return -1;
    m = &rt->modules[t];
#if AFW_MAX_MESSAGES > 1
    for (k = 0; k < m->n_pend && k < n && k < AFW_MAX_MESSAGES - 1u; k++) {
        msgs[k] = m->pend_msg[k];
        if (posters)
#if AFW_LEARNING
            posters[k] = m->pend_poster[k];
#else
            posters[k] = -2;
#endif
    }
#else
    (void)k;
    (void)msgs;
    (void)posters;
    (void)n;
#endif
    return (long)m->n_pend;
}
