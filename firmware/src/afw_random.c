/* The onboard random generator: splitmix64, uniforms, normals, integers below n, and the
 * accuracy kind's blocks of uniforms (controllers/onboard_random.py, controllers/xcs.py). */
#include "afw_internal.h"

#define AFW_M1 UINT64_C(0xBF58476D1CE4E5B9)
#define AFW_M2 UINT64_C(0x94D049BB133111EB)
#define AFW_BLOCK 512u

uint64_t afw_mix(uint64_t z)
{
    z = (z ^ (z >> 30)) * AFW_M1;
    z = (z ^ (z >> 27)) * AFW_M2;
    return z ^ (z >> 31);
}

static double to_unit(uint64_t x) { return (double)(x >> 11) * (1.0 / 9007199254740992.0); }

double afw_uniform(uint64_t *state)
{
    *state += AFW_GAMMA;
    return to_unit(afw_mix(*state));
}

double afw_uniform_at(uint64_t base, uint32_t k)
{
    return to_unit(afw_mix(base + AFW_GAMMA * ((uint64_t)k + 1u)));
}

double afw_normal(uint64_t *state)
{
    double s = 0.0;
    int i;
    for (i = 0; i < 12; i++)
        s += afw_uniform(state);
    return s - 6.0;
}

uint32_t afw_below(uint64_t *state, uint32_t n)
{
    double u = afw_uniform(state);
    uint32_t k = (uint32_t)(u * (double)n); /* u * n < n <= 2**32: defined */
    return k < n - 1u ? k : n - 1u;
}

void afw_block_need(uint64_t *state, afw_module *m, uint32_t need)
{
    if (m->block_end - m->block_cur < need) {
        uint32_t n = need > AFW_BLOCK ? need : AFW_BLOCK;
        m->block_base = *state;
        *state += AFW_GAMMA * (uint64_t)n;
        m->block_cur = 0;
        m->block_end = n;
    }
}

double afw_block_draw(afw_module *m)
{
    double u = afw_uniform_at(m->block_base, m->block_cur);
    m->block_cur++;
    return u;
}
