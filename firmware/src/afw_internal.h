/* Internal interfaces of the runtime's translation units (not part of the public API). */
#ifndef AFW_INTERNAL_H
#define AFW_INTERNAL_H

#include <string.h>

#include "animat_fw.h"

/* ---- afw_random.c: the onboard generator (controllers.onboard_random) ---------------- */

#define AFW_GAMMA UINT64_C(0x9E3779B97F4A7C15)

uint64_t afw_mix(uint64_t z);                     /* splitmix64's output function */
double afw_uniform(uint64_t *state);              /* next uniform in [0, 1) */
double afw_uniform_at(uint64_t base, uint32_t k); /* k-th uniform (0-based) after base */
double afw_normal(uint64_t *state);               /* twelve uniforms summed, minus 6 */
uint32_t afw_below(uint64_t *state, uint32_t n);  /* min((int)(u * n), n - 1) */
/* The accuracy kind's block of uniforms: a fresh block of max(512, need) from the shared
 * stream when fewer than need are left (the rest of the old one discarded). */
void afw_block_need(uint64_t *state, afw_module *m, uint32_t need);
double afw_block_draw(afw_module *m);

/* ---- afw_pow.c: x ** y as the host's C library computes it (the accuracy kind's kappa) --- */

double afw_pow(double x, double y);

/* ---- little-endian reads, masks ------------------------------------------------------ */

static inline uint32_t afw_u16(const uint8_t *p) { return (uint32_t)p[0] | (uint32_t)p[1] << 8; }
static inline uint32_t afw_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static inline uint64_t afw_u64(const uint8_t *p)
{
    return (uint64_t)afw_u32(p) | (uint64_t)afw_u32(p + 4) << 32;
}
static inline uint64_t afw_low_mask(unsigned bits) /* bits 1..63 */
{
    return (UINT64_C(1) << bits) - 1u;
}
/* A packed condition ``care << bits | value`` of nbytes (<= 16) little-endian bytes:
 * *care and *value (bits <= 62), *extra = whether any bit lies beyond 2 * bits. */
void afw_masks(const uint8_t *p, unsigned nbytes, unsigned bits, uint64_t *care,
               uint64_t *value, int *extra);
unsigned afw_popcount(uint64_t x);

/* ---- afw_strength.c / afw_accuracy.c: one step ----------------------------------------- */

/* The action of one step on message msg (frozen, or the strength kind's whole cycle when
 * its state is in RAM); sets m->weight. */
uint32_t afw_strength_step(afw_runtime *rt, afw_module *m, uint64_t msg);
uint32_t afw_accuracy_step(afw_runtime *rt, afw_module *m, uint64_t msg);
/* A strength record's strength, Q16.16 clamped into [min_strength, max_strength]. */
double afw_record_strength(const afw_module *m, const uint8_t *record);
#if AFW_LEARNING
/* afw_strength.c: the whole cycle with the state in RAM (learning on or off), and
 * ClassifierSystem.reward. */
uint32_t afw_strength_cycle(afw_runtime *rt, afw_module *m, uint64_t msg);
void afw_strength_reward(afw_module *m, double payoff);
/* An accuracy table's classifiers in RAM, or NULL (frozen from the image). */
#define AFW_XCL(m) ((m)->x ? (m)->x->xcl : NULL)
/* afw_xcs.c: the accuracy kind with its state in RAM (step_loops learning or frozen,
 * XCSClassifierSystem.reward with the action executed, reset), and a fresh start from the
 * image's records. */
uint32_t afw_xcs_step(afw_runtime *rt, afw_module *m, uint64_t msg);
void afw_xcs_reward(afw_runtime *rt, afw_module *m, double payoff);
void afw_xcs_reset(afw_runtime *rt, afw_module *m);
void afw_xcs_fresh(afw_module *m);
#endif
/* afw_learn.c: a fresh start of the learning state (the image's rules and strengths). */
void afw_learn_fresh(afw_runtime *rt);

/* ---- afw_arch.c / afw_tinbergen.c: the architectures ------------------------------------ */

/* One learner's step (table t; marks it in rt->acted): its action. */
uint32_t afw_step(afw_runtime *rt, unsigned table, uint64_t msg);
/* nearest_direction_exact, and contract.motor_vector's components. */
uint8_t afw_nearest(double vx, double vy, double stay_below);
double afw_vec_x(unsigned motor);
double afw_vec_y(unsigned motor);
/* The tinbergen cycle on the checked messages (msgs, active: by layout module), after the
 * motivations are checked here; returns afw_decide's code. */
int afw_tinbergen_decide(afw_runtime *rt, const uint64_t *msgs, const uint8_t *active,
                         const uint32_t *internal, uint32_t internal_present, uint8_t *motor);
/* A fresh episode of the tinbergen state (no activation, nothing released). */
void afw_tinbergen_reset(afw_runtime *rt);

/* ---- afw_json.c ------------------------------------------------------------------------ */

/* 1 when p[0..len) is valid UTF-8 holding one JSON value (Python json.loads' grammar,
 * NaN/Infinity included), nested at most max_depth containers deep. */
int afw_json_valid(const uint8_t *p, uint32_t len, unsigned max_depth);

#endif
