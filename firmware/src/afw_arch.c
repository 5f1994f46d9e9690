/* The architectures (controllers/architectures.py): monolithic, vectorial, hierarchical
 * and switch (tinbergen's cycle is in afw_tinbergen.c), with the onboard nearest-direction
 * rule (nearest_direction_exact) and contract.motor_vector. */
#include "afw_internal.h"

#define STAY 0u
#define SQ 0.7071067811865476
#define TAN_22_5 0.41421356237309503

static const double DIR_X[8] = {0.0, SQ, 1.0, SQ, 0.0, -SQ, -1.0, -SQ};
static const double DIR_Y[8] = {1.0, SQ, 0.0, -SQ, -1.0, -SQ, 0.0, SQ};
static const char *const MOD_NAMES[AFW_N_MODALITIES] = {
    "us", "ir", "touch", "light", "light_dist", "light_b", "light_b_dist", "heat", "food",
    "predator"};
static const uint8_t MOD_WIDTHS[AFW_N_MODALITIES] = {4, 4, 4, 4, 6, 4, 6, 4, 4, 4};

size_t afw_runtime_size(void) { return sizeof(afw_runtime); }

unsigned afw_modality_width(unsigned code)
{
    return code < AFW_N_MODALITIES ? MOD_WIDTHS[code] : 0u;
}

const char *afw_modality_name(unsigned code)
{
    return code < AFW_N_MODALITIES ? MOD_NAMES[code] : NULL;
}

const char *afw_reason_name(int reason)
{
    static const char *const names[] = {
        "ok", "truncated", "bad_magic", "unsupported_version", "bad_size", "crc_mismatch",
        "bad_layout", "invalid_ruleset", "unsupported_architecture"};
    if (reason < 0 || reason > AFW_UNSUPPORTED_ARCHITECTURE)
        return "unknown";
    return names[reason];
}

void afw_seed(afw_runtime *rt, uint64_t seed)
{
    unsigned k;
    rt->rng_state = seed;
    for (k = 0; k < AFW_MAX_MODULES; k++) {
        rt->modules[k].block_base = 0;
        rt->modules[k].block_cur = 0;
        rt->modules[k].block_end = 0;
        rt->modules[k].weight = 0.0;
        rt->modules[k].n_pend = 0; /* an empty message list */
    }
    for (k = 0; k < AFW_MAX_LAYOUT; k++)
        rt->last_motor[k] = AFW_NO_PROPOSAL;
    rt->acted = 0;
    rt->n_order = 0;
    rt->overruled = 0;
    afw_tinbergen_reset(rt);
    afw_learn_fresh(rt);
}

uint64_t afw_rng_state(const afw_runtime *rt) { return rt->rng_state; }

int afw_last_proposals(const afw_runtime *rt, uint8_t motors[AFW_MAX_LAYOUT], uint8_t *n)
{
    unsigned k;
    int count = 0;
    for (k = 0; k < AFW_MAX_LAYOUT; k++) {
        motors[k] = k < rt->n_layout ? rt->last_motor[k] : AFW_NO_PROPOSAL;
        if (motors[k] != AFW_NO_PROPOSAL)
            count++;
    }
    if (n)
        *n = rt->n_layout;
    return count;
}

int afw_last_table_proposals(const afw_runtime *rt, uint8_t motors[AFW_MAX_MODULES])
{
    unsigned k;
    int count = 0;
    if (!rt->loaded)
        return -1;
    for (k = 0; k < AFW_MAX_MODULES; k++)
        motors[k] = AFW_NO_PROPOSAL;
    for (k = 0; k < rt->n_layout; k++)
        motors[rt->layout[k].table] = rt->last_motor[k];
    if (rt->arch == AFW_ARCH_TINBERGEN)
        for (k = 0; k < rt->tb.n_centers; k++)
            motors[rt->tb.centers[k].table] = rt->tb.center_motor[k];
    for (k = 0; k < AFW_MAX_MODULES; k++)
        if (motors[k] != AFW_NO_PROPOSAL)
            count++;
    return count;
}

uint32_t afw_last_acted(const afw_runtime *rt) { return rt->loaded ? rt->acted : 0u; }

int afw_in_control(const afw_runtime *rt)
{
    return rt->loaded && rt->arch == AFW_ARCH_TINBERGEN ? rt->tb.in_control : -1;
}

uint32_t afw_step(afw_runtime *rt, unsigned table, uint64_t msg)
{
    afw_module *m = &rt->modules[table];
    rt->acted = (uint16_t)(rt->acted | 1u << table); /* Decision.acted */
    rt->order[rt->n_order++] = (uint8_t)table;
    return m->kind == 0 ? afw_strength_step(rt, m, msg) : afw_accuracy_step(rt, m, msg);
}

/* nearest_direction_exact */
uint8_t afw_nearest(double vx, double vy, double stay_below)
{
    double a, b;
    unsigned d;
    if (vx * vx + vy * vy < stay_below * stay_below)
        return STAY;
    a = vx < 0.0 ? -vx : vx;
    b = vy < 0.0 ? -vy : vy;
    if (a <= TAN_22_5 * b)
        d = vy > 0.0 ? 0u : 4u;
    else if (b <= TAN_22_5 * a)
        d = vx > 0.0 ? 2u : 6u;
    else if (vx > 0.0)
        d = vy > 0.0 ? 1u : 3u;
    else
        d = vy > 0.0 ? 7u : 5u;
    return (uint8_t)(d << 1 | 1u);
}

double afw_vec_x(unsigned motor) { return (motor & 1u) ? DIR_X[(motor >> 1) & 7u] : 0.0; }
double afw_vec_y(unsigned motor) { return (motor & 1u) ? DIR_Y[(motor >> 1) & 7u] : 0.0; }

int afw_decide(afw_runtime *rt, const uint32_t values[AFW_N_MODALITIES], uint32_t present,
               uint8_t *motor)
{
    return afw_decide_ext(rt, values, present, NULL, 0u, motor);
}

int afw_decide_ext(afw_runtime *rt, const uint32_t values[AFW_N_MODALITIES], uint32_t present,
                   const uint32_t *internal, uint32_t internal_present, uint8_t *motor)
{
    uint64_t msgs[AFW_MAX_LAYOUT];
    uint8_t active[AFW_MAX_LAYOUT];
    unsigned k, j, L, n_prop = 0;
    *motor = STAY;
    if (!rt->loaded)
        return -1;
    L = rt->n_layout;
    /* every module's message (architectures._message), checked before anything steps */
    for (k = 0; k < L; k++) {
        const afw_layout_module *lm = &rt->layout[k];
        uint64_t msg = 0;
        for (j = 0; j < lm->n_inputs; j++) {
            unsigned c = lm->modality[j], w = lm->width[j];
            if (!(present >> c & 1u))
                return AFW_DECIDE_MISSING;
            if (values[c] >= (1u << w))
                return AFW_DECIDE_RANGE;
            msg = msg << w | values[c];
        }
        msgs[k] = msg;
        /* active: its first input (the stimulus) is not zero; monolithic always acts */
        active[k] = (uint8_t)(rt->arch == AFW_ARCH_MONOLITHIC || values[lm->modality[0]] != 0);
    }
    if (rt->arch == AFW_ARCH_TINBERGEN)
        return afw_tinbergen_decide(rt, msgs, active, internal, internal_present, motor);
    (void)internal;
    (void)internal_present;
    for (k = 0; k < AFW_MAX_LAYOUT; k++)
        rt->last_motor[k] = AFW_NO_PROPOSAL;
    rt->acted = 0;
    rt->n_order = 0;
    rt->overruled = 0;
    for (k = 0; k < L; k++) {
        if (!active[k])
            continue;
        rt->last_motor[k] = (uint8_t)afw_step(rt, rt->layout[k].table, msgs[k]);
        n_prop++;
    }
    switch (rt->arch) {
    case AFW_ARCH_MONOLITHIC:
        *motor = rt->last_motor[0];
        break;
    case AFW_ARCH_VECTORIAL: {
        double vx = 0.0, vy = 0.0;
        for (k = 0; k < L; k++) {
            if (rt->last_motor[k] == AFW_NO_PROPOSAL)
                continue;
            vx += afw_vec_x(rt->last_motor[k]);
            vy += afw_vec_y(rt->last_motor[k]);
        }
        *motor = afw_nearest(vx, vy, rt->stay_below);
        break;
    }
    case AFW_ARCH_HIERARCHICAL: {
        uint64_t cmsg = 0;
        uint32_t code;
        double vx = 0.0, vy = 0.0, wsum = 0.0;
        if (n_prop < 2) {
            *motor = STAY;
            for (k = 0; k < L; k++)
                if (rt->last_motor[k] != AFW_NO_PROPOSAL)
                    *motor = rt->last_motor[k];
            break;
        }
        for (k = 0; k < L; k++) {
            uint8_t mm = rt->last_motor[k];
            cmsg = cmsg << 4 | (mm == AFW_NO_PROPOSAL ? 0u : mm);
        }
        code = afw_step(rt, rt->coordinator, cmsg);
        for (k = 0; k < L; k++) {
            uint8_t mm = rt->last_motor[k];
            double level = rt->levels[(code >> (2u * (L - 1u - k))) & 3u], w;
            if (mm == AFW_NO_PROPOSAL)
                continue;
            w = rt->modules[rt->layout[k].table].weight * level;
            vx += w * afw_vec_x(mm);
            vy += w * afw_vec_y(mm);
            wsum += w;
        }
        *motor = wsum <= 0.0 ? (uint8_t)STAY : afw_nearest(vx / wsum, vy / wsum, rt->stay_below);
        break;
    }
    case AFW_ARCH_SWITCH: {
        uint32_t activity = 0, choice;
        long best = -1;
        double bestw = 0.0;
        if (n_prop == 0) {
            *motor = STAY;
            break;
        }
        if (n_prop == 1) {
            for (k = 0; k < L; k++)
                if (rt->last_motor[k] != AFW_NO_PROPOSAL)
                    *motor = rt->last_motor[k];
            break;
        }
        for (k = 0; k < L; k++)
            if (rt->last_motor[k] != AFW_NO_PROPOSAL)
                activity |= 1u << (L - 1u - k);
        choice = afw_step(rt, rt->coordinator, activity) & activity;
        if (choice == 0)
            choice = activity; /* none chosen: every proposing module */
        /* the largest weight; a tie goes to the earlier module */
        for (k = 0; k < L; k++) {
            double w;
            if (!(choice >> (L - 1u - k) & 1u))
                continue;
            w = rt->modules[rt->layout[k].table].weight;
            if (best < 0 || w > bestw) {
                best = (long)k;
                bestw = w;
            }
        }
        *motor = rt->last_motor[best];
        for (k = 0; k < L; k++) /* Decision.overruled: the proposals not in control */
            if ((long)k != best && rt->last_motor[k] != AFW_NO_PROPOSAL)
                rt->overruled = (uint16_t)(rt->overruled | 1u << rt->layout[k].table);
        break;
    }
    default:
        break;
    }
    return AFW_DECIDE_OK;
}
