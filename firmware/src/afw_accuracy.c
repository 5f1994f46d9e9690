/* The accuracy kind's frozen step (controllers/xcs.py XCSClassifierSystem.step,
 * controllers/_xcs_kernels.py step_loops with I_LEARN 0): the match set in table order,
 * the prediction array sum(p F) / sum(F) per action summed in match-set order, the best
 * action (ties: the larger fitness sum, then the lower action); a message nothing matches
 * takes a uniform action in use, drawn from the module's block of uniforms.
 *
 * The prediction array is one slot per distinct action of the match set (in order of
 * first appearance); each action's sums still run in match-set order, and
 * _choose_action's scan in ascending action order is reproduced by its tie rule. */
#include "afw_internal.h"

uint32_t afw_accuracy_step(afw_runtime *rt, afw_module *m, uint64_t msg)
{
    uint32_t i, s, n_slots = 0, nm = 0;
    const uint8_t *p;
    long best = -1;
    double bestv = 0.0, bestf = 0.0;
#if AFW_LEARNING
    if (AFW_XCL(m)) /* the state is in RAM (afw_xcs.c): learning or frozen */
        return afw_xcs_step(rt, m, msg);
#endif
    for (i = 0, p = m->table; i < m->population; i++, p += m->record) {
        uint64_t care, val;
        int extra;
        uint32_t act = 0;
        const uint8_t *q;
        unsigned k;
        double pred, fit;
        afw_masks(p, m->cond_bytes, m->cb, &care, &val, &extra);
        if ((msg & care) != val)
            continue;
        for (k = 0; k < m->act_bytes; k++)
            act |= (uint32_t)p[m->cond_bytes + k] << (8u * k);
        q = p + m->cond_bytes + m->act_bytes;
        pred = (double)(int32_t)afw_u32(q) * (1.0 / 65536.0);
        fit = (double)afw_u32(q + 8) * (1.0 / 2147483648.0);
        for (s = 0; s < n_slots && rt->pa_act[s] != act; s++)
            ;
        if (s == n_slots) {
            rt->pa_act[s] = act;
            rt->pa_val[s] = 0.0;
            rt->pa_fsum[s] = 0.0;
            n_slots++;
        }
        rt->pa_val[s] += pred * fit;
        rt->pa_fsum[s] += fit;
        nm++;
    }
    if (nm == 0) {
        double u;
        uint32_t k;
        afw_block_need(&rt->rng_state, m, 1u);
        m->weight = 0.0;
        u = afw_block_draw(m);
        k = (uint32_t)(u * (double)m->n_actions);
        return k < m->n_actions - 1u ? k : m->n_actions - 1u;
    }
    for (s = 0; s < n_slots; s++) {
        double v, f = rt->pa_fsum[s];
        if (f != 0.0)
            rt->pa_val[s] = rt->pa_val[s] / f;
        v = rt->pa_val[s];
        if (best < 0 || v > bestv || (v == bestv && f > bestf) ||
            (v == bestv && f == bestf && rt->pa_act[s] < (uint32_t)best)) {
            best = (long)rt->pa_act[s];
            bestv = v;
            bestf = f;
        }
    }
    m->weight = bestv > 0.0 ? bestv : 0.0; /* weight(): PA value, clipped at 0 */
    return (uint32_t)best;
}
