/* Small helpers: condition masks, popcount, CRC-32 (zlib/IEEE). */
#include "afw_internal.h"

unsigned afw_popcount(uint64_t x)
{
    unsigned n = 0;
    while (x) {
        x &= x - 1u;
        n++;
    }
    return n;
}

void afw_masks(const uint8_t *p, unsigned nbytes, unsigned bits, uint64_t *care,
               uint64_t *value, int *extra)
{
    /* the word is at most 16 bytes: lo = bits 0..63, hi = bits 64..127 */
    uint64_t lo = 0, hi = 0, full = afw_low_mask(bits), c;
    unsigned k;
    for (k = 0; k < nbytes && k < 8u; k++)
        lo |= (uint64_t)p[k] << (8u * k);
    for (k = 8; k < nbytes; k++)
        hi |= (uint64_t)p[k] << (8u * (k - 8u));
    *value = lo & full;
    /* care = word >> bits (bits is 1..62, so 64 - bits is 2..63) */
    c = (lo >> bits) | (hi << (64u - bits));
    *care = c & full;
    *extra = (c & ~full) != 0 || (hi >> bits) != 0;
}

static const uint32_t crc_nibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
};

uint32_t afw_crc32(uint32_t crc, const uint8_t *data, size_t len)
{
    size_t i;
    crc = ~crc;
    for (i = 0; i < len; i++) {
        crc ^= data[i];
        crc = (crc >> 4) ^ crc_nibble[crc & 15u];
        crc = (crc >> 4) ^ crc_nibble[crc & 15u];
    }
    return ~crc;
}
