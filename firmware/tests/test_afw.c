/* Unit tests of the runtime's parts that need no image: the generator (values from
 * controllers.onboard_random.OnboardRandom), CRC-32 (zlib's check value), the JSON syntax
 * check, the load's first checks. Run: make -C firmware test */
#include <stdio.h>
#include <string.h>

#include "afw_internal.h"

static int failures;
#define CHECK(cond)                                                                        \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                         \
            failures++;                                                                    \
        }                                                                                  \
    } while (0)

static int json(const char *s, unsigned depth)
{
    return afw_json_valid((const uint8_t *)s, (uint32_t)strlen(s), depth);
}

static afw_runtime rt;

int main(void)
{
    uint64_t st = 0;
    uint32_t detail = 0;
    uint8_t img[64];
    /* splitmix64 from 0 (OnboardRandom(0).next_u64() three times) */
    st += AFW_GAMMA;
    CHECK(afw_mix(st) == UINT64_C(0xe220a8397b1dcdaf));
    st += AFW_GAMMA;
    CHECK(afw_mix(st) == UINT64_C(0x6e789e6aa1b965f4));
    st += AFW_GAMMA;
    CHECK(afw_mix(st) == UINT64_C(0x06c45d188009454f));
    /* OnboardRandom(0): uniform, normal, below(16) in that order */
    st = 0;
    CHECK(afw_uniform(&st) == 0.8833108082136426);
    CHECK(afw_normal(&st) == -0.31289674600912676);
    CHECK(afw_below(&st, 16) == 8u);
    CHECK(afw_uniform_at(0, 0) == 0.8833108082136426);
    /* CRC-32 check value, and in pieces */
    CHECK(afw_crc32(0, (const uint8_t *)"123456789", 9) == 0xCBF43926u);
    CHECK(afw_crc32(afw_crc32(0, (const uint8_t *)"1234", 4), (const uint8_t *)"56789", 5) ==
          0xCBF43926u);
    /* JSON */
    CHECK(json("{\"configs\":[{\"a\":1.5e-3,\"b\":true}],\"extra\":{}}", 32));
    CHECK(json(" [1, -0, 2.5, NaN, Infinity, -Infinity, null, \"\\u00e9\\n\"] ", 32));
    CHECK(json("\"caf\xc3\xa9\"", 32));
    CHECK(!json("", 32));
    CHECK(!json("{\"a\":1,}", 32));
    CHECK(!json("[1 2]", 32));
    CHECK(!json("01", 32));
    CHECK(!json("1.", 32));
    CHECK(!json("{1:2}", 32));
    CHECK(!json("\"a\x01\"", 32));
    CHECK(!json("\"\xed\xa0\x80\"", 32)); /* a UTF-8 surrogate */
    CHECK(!json("\xef\xbb\xbf{}", 32));   /* a BOM */
    CHECK(!json("{} {}", 32));
    CHECK(json("[[[[]]]]", 4));
    CHECK(!json("[[[[[]]]]]", 4));
    /* the load's first checks */
    CHECK(afw_load(&rt, img, 10, &detail) == AFW_TRUNCATED && detail == 10);
    memset(img, 0, sizeof img);
    CHECK(afw_load(&rt, img, sizeof img, &detail) == AFW_BAD_MAGIC);
    memcpy(img, "ANRS", 4);
    img[4] = 7;
    CHECK(afw_load(&rt, img, sizeof img, &detail) == AFW_UNSUPPORTED_VERSION && detail == 7);
    img[4] = 3;
    img[6] = 41;
    CHECK(afw_load(&rt, img, sizeof img, &detail) == AFW_BAD_SIZE && detail == 41);
    img[6] = 40;
    img[8] = 100;
    CHECK(afw_load(&rt, img, sizeof img, &detail) == AFW_TRUNCATED && detail == 64);
    img[8] = 64;
    CHECK(afw_load(&rt, img, sizeof img, &detail) == AFW_CRC_MISMATCH);
    CHECK(strcmp(afw_reason_name(8), "unsupported_architecture") == 0);
    CHECK(strcmp(afw_reason_name(99), "unknown") == 0);
    {
        uint8_t motor = 9;
        uint32_t v[AFW_N_MODALITIES] = {0};
        CHECK(afw_decide(&rt, v, 0, &motor) == AFW_DECIDE_NOT_LOADED && motor == 0);
    }
    { /* the learning API on a runtime that holds no rule set */
        double out[4];
        uint8_t rules[16];
        CHECK(afw_set_learning(&rt, 1) == AFW_DECIDE_NOT_LOADED && afw_learning(&rt) == 0);
        CHECK(afw_learning_refusal(&rt) != NULL);
        CHECK(afw_reward(&rt, 1.0) == AFW_DECIDE_NOT_LOADED);
        CHECK(afw_reward_module(&rt, 0, 1.0) == AFW_DECIDE_NOT_LOADED);
        CHECK(afw_strengths(&rt, 0, out, 4) == -1 && afw_rules(&rt, 0, rules, 16) == -1);
        CHECK(afw_covered(&rt, 0) == -1 && afw_ga_runs(&rt, 0) == -1);
        afw_reset(&rt); /* nothing to forget, no crash */
    }
    if (failures)
        printf("%d failure(s)\n", failures);
    else
        printf("test_afw: all passed\n");
    return failures != 0;
}
