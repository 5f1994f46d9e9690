/*
 * afw_node.h - a node loop skeleton around the runtime: the CAN frames a robot's
 * microcontroller exchanges with the host for onboard decisions, packed and unpacked by the
 * code that cantools generates from sim2real/robot.dbc (make -C firmware node), so that the
 * DBC stays the one source of the protocol.
 *
 * What it covers: the robot's SensorMsgs publication (from its own sensors' messages),
 * OnboardControl (execution on or off, learning, the seed) and Decide -> Decision (the
 * motor message of the latest sensor messages, with the Decision.Status codes). A robot's
 * firmware calls afw_node_sense with each new reading and hands every received frame to
 * afw_node_receive, sending the reply it returns. With a runtime built with AFW_LEARNING,
 * OnboardControl's Learning turns onboard learning on (afw_set_learning; a rule set the
 * runtime cannot learn with answers Decide with status error, as before), Reward frames
 * are assembled into one cycle's payoff as sim2real.onboard.OnboardRuntime.reward does
 * (Count frames of one Seq, Module 255 for the whole controller, else the module's index;
 * a Seq among the last 8 rewarded is a retransmission) and given to the runtime, and Reset
 * ends the runtime's episode (afw_reset; a repeated Seq is ignored).
 *
 * Autonomous execution (AutonomousControl, answered by AutonomousResult), as the Python node
 * twin's (sim2real/node.py): the robot's firmware calls afw_node_tick every control period
 * on its own clock; while autonomous is on, the rule set decides from the latest sensor
 * messages, the node numbers the decision itself (Seq 1, 2, ... from the switch on, modulo
 * 256), and the tick returns the Decision frame to send and the motor message to apply for
 * the period ("stay" when the status is not ok). Meanwhile Decide is answered with status
 * autonomous, and a Reward is taken only for the latest ok decision's Seq (an older one
 * came too late: counted in late_rewards). The skeleton has no lockstep mode and no e-stop,
 * so AutonomousControl is never refused here.
 *
 * Not covered yet: motor commands and the watchdog, heartbeats, the robot's publication
 * after Reset, the deploy transfer (ISO-TP). Frame ids are the DBC's for the node id given
 * (node_id << 5 | command id).
 */
#ifndef ANIMAT_FW_NODE_H
#define ANIMAT_FW_NODE_H

#include <stddef.h>
#include <stdint.h>

#include "animat_fw.h"

/* Decision.Status (the DBC's value table). */
#define AFW_STATUS_OK 0u
#define AFW_STATUS_NO_RULESET 1u
#define AFW_STATUS_ONBOARD_OFF 2u
#define AFW_STATUS_ERROR 3u
#define AFW_STATUS_AUTONOMOUS 5u

/* Reward.Module of a payoff for the whole controller (sim2real.protocol.ALL_MODULES). */
#define AFW_ALL_MODULES 255u
/* Cycles whose Reward frames are assembled at once; an older incomplete one is dropped. */
#define AFW_NODE_PENDING 4u
/* Completed cycles remembered to recognise a retransmitted frame (REWARDED_MEMORY). */
#define AFW_NODE_REWARDED 8u

/* The Reward frames of one cycle so far: payoff by module index (AFW_MAX_MODULES: the
 * whole controller's). */
typedef struct afw_reward_parts {
    uint8_t used;
    uint8_t seq;
    uint16_t given; /* bit k: slot k has a frame */
    uint8_t n_order; /* slots in the order their first frame came (OnboardRuntime's dict) */
    uint8_t order[AFW_MAX_MODULES + 1];
    double payoff[AFW_MAX_MODULES + 1];
} afw_reward_parts;

typedef struct afw_node {
    afw_runtime *rt;      /* the runtime, loaded (or not: has_ruleset 0) */
    uint8_t node_id;      /* 0..62 */
    uint8_t has_ruleset;
    uint8_t enabled;      /* OnboardControl.Enable */
    uint8_t learning;     /* OnboardControl.Learning (afw_set_learning) */
    uint8_t learn_ok;     /* the runtime accepted learning */
    uint8_t reset_seen;   /* a Reset came: last_reset_seq holds its Seq */
    uint8_t last_reset_seq;
    uint8_t n_rewarded;   /* entries of rewarded[] in use (a ring of the newest) */
    uint8_t rewarded_at;
    uint8_t rewarded[AFW_NODE_REWARDED];
    afw_reward_parts parts[AFW_NODE_PENDING];
    uint8_t autonomous;   /* AutonomousControl.Enable: the node decides by itself */
    uint8_t auto_seq;     /* the Seq of its last own decision (0: none since the switch on) */
    uint8_t auto_decided; /* 1: auto_seq's decision was ok (a Reward for it is taken) */
    uint32_t garbage;     /* Reward frames refused (execution off, module out of range) */
    uint32_t rewards;     /* cycles rewarded */
    uint32_t late_rewards; /* autonomous: Reward frames for an older Seq, dropped */
    uint32_t autonomous_periods; /* autonomous: control periods decided */
    uint32_t seed;        /* OnboardControl.Seed */
    uint32_t values[AFW_N_MODALITIES]; /* the latest sensor messages, by modality code */
    uint32_t present;     /* bit c: modality c was read */
    uint32_t internal[AFW_N_INTERNAL]; /* the robot's internal state (AFW_INT_HUNGER) */
    uint32_t internal_present;         /* bit c: internal message c was read */
} afw_node;

/* One CAN frame: a standard 11-bit id and up to 8 data bytes. */
typedef struct afw_frame {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} afw_frame;

/* sizeof(afw_node), for bindings (ctypes). */
size_t afw_node_size(void);

/* A node over rt (has_ruleset: afw_load succeeded on it); execution off, seed 0. */
void afw_node_init(afw_node *n, afw_runtime *rt, uint8_t node_id, int has_ruleset);

/* The robot's newest sensor messages (values by modality code, present bits). */
void afw_node_sense(afw_node *n, const uint32_t values[AFW_N_MODALITIES], uint32_t present);

/* The robot's newest internal-state messages (a tinbergen rule set's motivation: the
 * hunger level, as CycleStatus' HungerLevel carries it), by AFW_INT_* code. */
void afw_node_sense_internal(afw_node *n, const uint32_t internal[AFW_N_INTERNAL],
                             uint32_t present);

/* The SensorMsgs frame of the newest messages (cycle: its low 8 bits go in Cycle8);
 * returns 0, or -1 when a value does not fit its signal. */
int afw_node_sensor_frame(const afw_node *n, uint32_t cycle, afw_frame *out);

/* A frame from the host: 1 when `reply` is to be sent, 0 when none is due (a frame of no
 * interest, OnboardControl, Reward, Reset), -1 for a frame of this node that does not
 * unpack. */
int afw_node_receive(afw_node *n, const afw_frame *in, afw_frame *reply);
/* One control period on the node's own clock: while autonomous, the node's own Decision
 * frame in `decision` and the motor message to apply for the period in `motor`, returning 1;
 * 0 when autonomous execution is off (nothing to send; the motor is "stay"), -1 when the
 * frame does not pack. */
int afw_node_tick(afw_node *n, afw_frame *decision, uint8_t *motor);
/* The node's counters: 0 rewards, 1 garbage, 2 late_rewards, 3 autonomous_periods (for
 * bindings; 0 for any other). */
uint32_t afw_node_count(const afw_node *n, int which);

#endif /* ANIMAT_FW_NODE_H */
