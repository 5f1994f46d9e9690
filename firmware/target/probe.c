/* A minimal Cortex-M4 program around the runtime, linked only to measure what a firmware
 * needs: flash (the runtime's code, the soft-float routines it pulls in from libgcc, and
 * the rule-set image, which stays in flash and is read in place) and RAM (the runtime's
 * state, afw_rt, and the C library's few bytes). `make cortex-m4-size IMAGE=rules.bin`
 * builds it (see the Makefile); the inputs are read from a stand-in address so that
 * nothing is folded away. It is not meant to run. With DEFS=-DAFW_LEARNING=1 it learns
 * (payoffs from the stand-in inputs too), so that the learning code is counted. */
#include "animat_fw.h"

extern const uint8_t afw_image[];
extern const uint32_t afw_image_len;

afw_runtime afw_rt;

int main(void)
{
    uint32_t detail = 0, values[AFW_N_MODALITIES];
    uint8_t motor = 0;
    volatile const uint32_t *in = (volatile const uint32_t *)0x20001000u;
    volatile uint8_t *out = (volatile uint8_t *)0x20002000u;
    unsigned k;
    if (afw_load(&afw_rt, afw_image, afw_image_len, &detail) != AFW_OK)
        return 1;
    afw_seed(&afw_rt, 0u);
#if AFW_LEARNING
    /* learning: the step's learning path, the payoffs and the episode's end are linked */
    if (afw_set_learning(&afw_rt, 1) != AFW_OK)
        return 2;
#endif
    for (;;) {
        for (k = 0; k < AFW_N_MODALITIES; k++)
            values[k] = in[k] & 0xFu;
        if (afw_decide(&afw_rt, values, 0x3FFu, &motor) == AFW_DECIDE_OK)
            *out = motor;
#if AFW_LEARNING
        afw_reward(&afw_rt, (double)(int32_t)in[10] * 1e-6);
        afw_reward_module(&afw_rt, in[11] & 7u, (double)(int32_t)in[12] * 1e-6);
        if (in[13])
            afw_reset(&afw_rt);
#endif
    }
}
