/* The node loop skeleton (afw_node.h); frames packed by build/gen/robot.c, which cantools
 * generates from sim2real/robot.dbc. */
#include "afw_node.h"

#include <string.h>

#include "robot.h"

#define DBC_NODE_ID 1u

static uint32_t frame_id(const afw_node *n, uint32_t dbc_id)
{
    return ((uint32_t)n->node_id << 5) | (dbc_id - (DBC_NODE_ID << 5));
}

size_t afw_node_size(void) { return sizeof(afw_node); }

void afw_node_init(afw_node *n, afw_runtime *rt, uint8_t node_id, int has_ruleset)
{
    memset(n, 0, sizeof *n);
    n->rt = rt;
    n->node_id = node_id;
    n->has_ruleset = (uint8_t)(has_ruleset != 0);
    if (n->has_ruleset)
        afw_seed(rt, 0u);
}

void afw_node_sense(afw_node *n, const uint32_t values[AFW_N_MODALITIES], uint32_t present)
{
    memcpy(n->values, values, sizeof n->values);
    n->present = present;
}

void afw_node_sense_internal(afw_node *n, const uint32_t internal[AFW_N_INTERNAL],
                             uint32_t present)
{
    memcpy(n->internal, internal, sizeof n->internal);
    n->internal_present = present;
}

int afw_node_sensor_frame(const afw_node *n, uint32_t cycle, afw_frame *out)
{
    struct robot_sensor_msgs_t m;
    const uint32_t *v = n->values;
    int size;
    robot_sensor_msgs_init(&m);
    m.us = (uint8_t)v[AFW_MOD_US];
    m.ir = (uint8_t)v[AFW_MOD_IR];
    m.touch = (uint8_t)v[AFW_MOD_TOUCH];
    m.light = (uint8_t)v[AFW_MOD_LIGHT];
    m.light_dist = (uint8_t)v[AFW_MOD_LIGHT_DIST];
    m.light_b = (uint8_t)v[AFW_MOD_LIGHT_B];
    m.light_b_dist = (uint8_t)v[AFW_MOD_LIGHT_B_DIST];
    m.heat = (uint8_t)v[AFW_MOD_HEAT];
    m.food = (uint8_t)v[AFW_MOD_FOOD];
    m.predator = (uint8_t)v[AFW_MOD_PREDATOR];
    m.present = (uint16_t)(n->present & 0x3FFu);
    m.cycle8 = (uint8_t)(cycle & 0xFFu);
    if (!robot_sensor_msgs_us_is_in_range(m.us) || !robot_sensor_msgs_ir_is_in_range(m.ir) ||
        !robot_sensor_msgs_touch_is_in_range(m.touch) ||
        !robot_sensor_msgs_light_is_in_range(m.light) ||
        !robot_sensor_msgs_light_dist_is_in_range(m.light_dist) ||
        !robot_sensor_msgs_light_b_is_in_range(m.light_b) ||
        !robot_sensor_msgs_light_b_dist_is_in_range(m.light_b_dist) ||
        !robot_sensor_msgs_heat_is_in_range(m.heat) ||
        !robot_sensor_msgs_food_is_in_range(m.food) ||
        !robot_sensor_msgs_predator_is_in_range(m.predator))
        return -1;
    size = robot_sensor_msgs_pack(out->data, &m, sizeof out->data);
    if (size < 0)
        return -1;
    out->len = (uint8_t)size;
    out->id = frame_id(n, ROBOT_SENSOR_MSGS_FRAME_ID);
    return 0;
}

/* OnboardRuntime.reward: one Reward frame of cycle seq. */
static void reward(afw_node *n, uint8_t seq, uint8_t module, uint8_t count, double payoff)
{
    unsigned k, slot, have = 0, n_tables;
    afw_reward_parts *p = NULL;
    for (k = 0; k < n->n_rewarded; k++)
        if (n->rewarded[k] == seq)
            return; /* REPEATED */
    if (!n->has_ruleset || !n->enabled) {
        n->garbage++; /* RewardRefused: onboard execution is off */
        return;
    }
    n_tables = (unsigned)afw_n_tables(n->rt);
    if (module != AFW_ALL_MODULES && module >= n_tables) {
        n->garbage++; /* RewardRefused: Reward.Module out of range */
        return;
    }
    slot = module == AFW_ALL_MODULES ? AFW_MAX_MODULES : module;
    for (k = 0; k < AFW_NODE_PENDING; k++)
        if (n->parts[k].used && n->parts[k].seq == seq)
            p = &n->parts[k];
    if (!p) { /* a new cycle: a free entry, else the first (oldest) is dropped */
        for (k = 0; k < AFW_NODE_PENDING && n->parts[k].used; k++)
            ;
        if (k == AFW_NODE_PENDING) {
            memmove(&n->parts[0], &n->parts[1], sizeof n->parts[0] * (AFW_NODE_PENDING - 1u));
            k = AFW_NODE_PENDING - 1u;
        }
        p = &n->parts[k];
        memset(p, 0, sizeof *p);
        p->used = 1;
        p->seq = seq;
    }
    p->payoff[slot] = payoff;
    if (!(p->given >> slot & 1u))
        p->order[p->n_order++] = (uint8_t)slot;
    p->given = (uint16_t)(p->given | 1u << slot);
    for (k = 0; k <= AFW_MAX_MODULES; k++)
        have += (unsigned)(p->given >> k & 1u);
    if (have < count)
        return; /* PENDING */
    /* GIVEN: every pending cycle's parts go; the whole controller's payoff, else each
     * module's in the order their frames came (Architecture.reward with a float, or with a
     * mapping in that order: an XCS's GA draws from the stream, so the order counts) */
    if (p->given >> AFW_MAX_MODULES & 1u) {
        afw_reward(n->rt, p->payoff[AFW_MAX_MODULES]);
    } else {
        for (k = 0; k < p->n_order; k++)
            afw_reward_module(n->rt, p->order[k], p->payoff[p->order[k]]);
    }
    memset(n->parts, 0, sizeof n->parts);
    n->rewarded[n->rewarded_at] = seq;
    n->rewarded_at = (uint8_t)((n->rewarded_at + 1u) % AFW_NODE_REWARDED);
    if (n->n_rewarded < AFW_NODE_REWARDED)
        n->n_rewarded++;
    n->rewards++;
}

static uint8_t decide(afw_node *n, uint8_t *motor)
{
    *motor = 0u;
    if (!n->has_ruleset)
        return AFW_STATUS_NO_RULESET;
    if (!n->enabled)
        return AFW_STATUS_ONBOARD_OFF;
    if (n->learning && !n->learn_ok) /* a rule set the runtime cannot learn with */
        return AFW_STATUS_ERROR;
    return afw_decide_ext(n->rt, n->values, n->present, n->internal, n->internal_present,
                          motor) == AFW_DECIDE_OK ? AFW_STATUS_OK
                                                                            : AFW_STATUS_ERROR;
}

static int decision_frame(const afw_node *n, uint8_t seq, uint8_t motor, uint8_t status,
                          afw_frame *out)
{
    struct robot_decision_t d;
    int size;
    robot_decision_init(&d);
    d.seq = seq;
    d.motor = motor;
    d.status = status;
    size = robot_decision_pack(out->data, &d, sizeof out->data);
    if (size < 0)
        return -1;
    out->len = (uint8_t)size;
    out->id = frame_id(n, ROBOT_DECISION_FRAME_ID);
    return 1;
}

int afw_node_tick(afw_node *n, afw_frame *decision, uint8_t *motor)
{
    uint8_t m, status;
    *motor = 0u;
    if (!n->autonomous)
        return 0;
    n->auto_seq = (uint8_t)(n->auto_seq + 1u);
    n->autonomous_periods++;
    status = decide(n, &m);
    n->auto_decided = (uint8_t)(status == AFW_STATUS_OK);
    if (status == AFW_STATUS_OK)
        *motor = m;
    else
        m = 0u; /* no decision: the motors stay stopped this period */
    return decision_frame(n, n->auto_seq, m, status, decision);
}

uint32_t afw_node_count(const afw_node *n, int which)
{
    switch (which) {
    case 0: return n->rewards;
    case 1: return n->garbage;
    case 2: return n->late_rewards;
    case 3: return n->autonomous_periods;
    default: return 0u;
    }
}

int afw_node_receive(afw_node *n, const afw_frame *in, afw_frame *reply)
{
    if (in->id == frame_id(n, ROBOT_AUTONOMOUS_CONTROL_FRAME_ID)) {
        struct robot_autonomous_control_t c;
        struct robot_autonomous_result_t r;
        int size;
        if (in->len != ROBOT_AUTONOMOUS_CONTROL_LENGTH ||
            robot_autonomous_control_unpack(&c, in->data, in->len) != 0)
            return -1;
        if (c.enable && !n->autonomous) { /* OnboardRuntime.restart_numbering */
            n->autonomous = 1;
            n->auto_seq = 0;
            n->auto_decided = 0;
            memset(n->parts, 0, sizeof n->parts);
            n->n_rewarded = 0;
            n->rewarded_at = 0;
        } else if (!c.enable) {
            n->autonomous = 0;
        }
        robot_autonomous_result_init(&r);
        r.autonomous = n->autonomous;
        r.reason = ROBOT_AUTONOMOUS_RESULT_REASON_OK_CHOICE;
        r.seq = n->auto_seq;
        size = robot_autonomous_result_pack(reply->data, &r, sizeof reply->data);
        if (size < 0)
            return -1;
        reply->len = (uint8_t)size;
        reply->id = frame_id(n, ROBOT_AUTONOMOUS_RESULT_FRAME_ID);
        return 1;
    }
    if (in->id == frame_id(n, ROBOT_ONBOARD_CONTROL_FRAME_ID)) {
        struct robot_onboard_control_t c;
        if (in->len != ROBOT_ONBOARD_CONTROL_LENGTH ||
            robot_onboard_control_unpack(&c, in->data, in->len) != 0)
            return -1;
        /* execution turned on, or a new seed while on: a fresh start of the rule set */
        if (c.enable && (!n->enabled || c.seed != n->seed) && n->has_ruleset) {
            afw_seed(n->rt, c.seed); /* with what was learned forgotten */
            memset(n->parts, 0, sizeof n->parts);
            n->n_rewarded = 0;
            n->rewarded_at = 0;
        }
        n->enabled = c.enable;
        n->learning = c.learning;
        n->seed = c.seed;
        n->learn_ok = 0;
        if (n->has_ruleset) /* Architecture.learning = Learning */
            n->learn_ok = (uint8_t)(afw_set_learning(n->rt, c.learning) == AFW_OK);
        if (n->has_ruleset && c.learning && !n->learn_ok)
            afw_set_learning(n->rt, 0);
        return 0;
    }
    if (in->id == frame_id(n, ROBOT_REWARD_FRAME_ID)) {
        struct robot_reward_t w;
        if (in->len != ROBOT_REWARD_LENGTH || robot_reward_unpack(&w, in->data, in->len) != 0)
            return -1;
        if (n->autonomous && (!n->auto_decided || w.seq != n->auto_seq)) {
            n->late_rewards++; /* not the latest decision: the node has decided since */
            return 0;
        }
        reward(n, w.seq, w.module, w.count, robot_reward_payoff_decode(w.payoff));
        return 0;
    }
    if (in->id == frame_id(n, ROBOT_RESET_FRAME_ID)) {
        struct robot_reset_t r;
        if (in->len != ROBOT_RESET_LENGTH || robot_reset_unpack(&r, in->data, in->len) != 0)
            return -1;
        if (n->reset_seen && r.seq == n->last_reset_seq)
            return 0; /* a retransmission */
        n->reset_seen = 1;
        n->last_reset_seq = r.seq;
        memset(n->parts, 0, sizeof n->parts); /* OnboardRuntime.reset: _forget, then reset */
        if (n->has_ruleset)
            afw_reset(n->rt);
        return 0;
    }
    if (in->id == frame_id(n, ROBOT_DECIDE_FRAME_ID)) {
        struct robot_decide_t d;
        uint8_t motor, status;
        if (in->len != ROBOT_DECIDE_LENGTH || robot_decide_unpack(&d, in->data, in->len) != 0)
            return -1;
        if (n->autonomous) /* a decision here would come between the node's own */
            return decision_frame(n, d.seq, 0u, AFW_STATUS_AUTONOMOUS, reply);
        status = decide(n, &motor);
        return decision_frame(n, d.seq, motor, status, reply);
    }
    return 0;
}
