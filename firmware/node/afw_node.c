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

static uint8_t decide(afw_node *n, uint8_t *motor)
{
    *motor = 0u;
    if (!n->has_ruleset)
        return AFW_STATUS_NO_RULESET;
    if (!n->enabled)
        return AFW_STATUS_ONBOARD_OFF;
    if (n->learning) /* onboard learning is not in the firmware yet */
        return AFW_STATUS_ERROR;
    return afw_decide(n->rt, n->values, n->present, motor) == AFW_DECIDE_OK ? AFW_STATUS_OK
                                                                            : AFW_STATUS_ERROR;
}

int afw_node_receive(afw_node *n, const afw_frame *in, afw_frame *reply)
{
    if (in->id == frame_id(n, ROBOT_ONBOARD_CONTROL_FRAME_ID)) {
        struct robot_onboard_control_t c;
        if (in->len != ROBOT_ONBOARD_CONTROL_LENGTH ||
            robot_onboard_control_unpack(&c, in->data, in->len) != 0)
            return -1;
        /* execution turned on, or a new seed while on: a fresh start of the rule set */
        if (c.enable && (!n->enabled || c.seed != n->seed) && n->has_ruleset)
            afw_seed(n->rt, c.seed);
        n->enabled = c.enable;
        n->learning = c.learning;
        n->seed = c.seed;
        return 0;
    }
    if (in->id == frame_id(n, ROBOT_DECIDE_FRAME_ID)) {
        struct robot_decide_t d;
        struct robot_decision_t out;
        int size;
        if (in->len != ROBOT_DECIDE_LENGTH || robot_decide_unpack(&d, in->data, in->len) != 0)
            return -1;
        robot_decision_init(&out);
        out.seq = d.seq;
        out.status = decide(n, &out.motor);
        size = robot_decision_pack(reply->data, &out, sizeof reply->data);
        if (size < 0)
            return -1;
        reply->len = (uint8_t)size;
        reply->id = frame_id(n, ROBOT_DECISION_FRAME_ID);
        return 1;
    }
    return 0;
}
