/* A JSON syntax check without recursion: the grammar of Python's json.loads (strict
 * strings, NaN, Infinity and -Infinity accepted), on bytes that must be valid UTF-8 as
 * Python's decoder takes them, with a limit on how deeply containers nest. */
#include "afw_internal.h"

#define JSON_MAX_STACK ((unsigned)AFW_JSON_MAX_DEPTH)

static int utf8_valid(const uint8_t *p, uint32_t len)
{
    uint32_t i = 0;
    while (i < len) {
        uint8_t c = p[i];
        uint32_t n, k;
        uint8_t lo = 0x80, hi = 0xBF;
        if (c < 0x80) {
            i++;
            continue;
        }
        if (c >= 0xC2 && c <= 0xDF)
            n = 1;
        else if (c >= 0xE0 && c <= 0xEF) {
            n = 2;
            if (c == 0xE0)
                lo = 0xA0;
            else if (c == 0xED)
                hi = 0x9F;
        } else if (c >= 0xF0 && c <= 0xF4) {
            n = 3;
            if (c == 0xF0)
                lo = 0x90;
            else if (c == 0xF4)
                hi = 0x8F;
        } else
            return 0;
        if (len - i - 1u < n)
            return 0;
        for (k = 1; k <= n; k++) {
            uint8_t d = p[i + k];
            if (k == 1 ? (d < lo || d > hi) : (d < 0x80 || d > 0xBF))
                return 0;
        }
        i += n + 1u;
    }
    return 1;
}

static uint32_t skip_ws(const uint8_t *p, uint32_t len, uint32_t i)
{
    while (i < len && (p[i] == ' ' || p[i] == '\t' || p[i] == '\n' || p[i] == '\r'))
        i++;
    return i;
}

static int is_digit(uint8_t c) { return c >= '0' && c <= '9'; }
static int is_hex(uint8_t c)
{
    return is_digit(c) || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

/* A string starting at p[i] == '"'; returns the index after it, or 0 on error. */
static uint32_t scan_string(const uint8_t *p, uint32_t len, uint32_t i)
{
    i++;
    while (i < len) {
        uint8_t c = p[i];
        if (c == '"')
            return i + 1u;
        if (c < 0x20)
            return 0;
        if (c == '\\') {
            uint8_t e;
            if (i + 1u >= len)
                return 0;
            e = p[i + 1u];
            if (e == 'u') {
                uint32_t k;
                if (len - i < 6u)
                    return 0;
                for (k = 2; k < 6; k++)
                    if (!is_hex(p[i + k]))
                        return 0;
                i += 6u;
                continue;
            }
            if (e != '"' && e != '\\' && e != '/' && e != 'b' && e != 'f' && e != 'n' &&
                e != 'r' && e != 't')
                return 0;
            i += 2u;
            continue;
        }
        i++;
    }
    return 0;
}

/* An object member's key and its colon at i: the index after the colon, or 0. */
static uint32_t scan_key(const uint8_t *p, uint32_t len, uint32_t i)
{
    if (i >= len || p[i] != '"' || (i = scan_string(p, len, i)) == 0)
        return 0;
    i = skip_ws(p, len, i);
    if (i >= len || p[i] != ':')
        return 0;
    return i + 1u;
}

static int lit(const uint8_t *p, uint32_t len, uint32_t i, const char *w, uint32_t *end)
{
    uint32_t n = 0;
    while (w[n])
        n++;
    if (len - i < n || memcmp(p + i, w, n) != 0)
        return 0;
    *end = i + n;
    return 1;
}

/* A scalar (number or literal) at p[i]; returns the index after it, or 0. */
static uint32_t scan_scalar(const uint8_t *p, uint32_t len, uint32_t i)
{
    uint32_t end, j = i;
    if (lit(p, len, i, "true", &end) || lit(p, len, i, "false", &end) ||
        lit(p, len, i, "null", &end) || lit(p, len, i, "NaN", &end) ||
        lit(p, len, i, "Infinity", &end) || lit(p, len, i, "-Infinity", &end))
        return end;
    if (j < len && p[j] == '-')
        j++;
    if (j >= len || !is_digit(p[j]))
        return 0;
    if (p[j] == '0')
        j++;
    else
        while (j < len && is_digit(p[j]))
            j++;
    if (j + 1u < len && p[j] == '.' && is_digit(p[j + 1u])) {
        j += 2u;
        while (j < len && is_digit(p[j]))
            j++;
    }
    if (j < len && (p[j] == 'e' || p[j] == 'E')) {
        uint32_t k = j + 1u;
        if (k < len && (p[k] == '+' || p[k] == '-'))
            k++;
        if (k < len && is_digit(p[k])) {
            while (k < len && is_digit(p[k]))
                k++;
            j = k;
        }
    }
    return j;
}

int afw_json_valid(const uint8_t *p, uint32_t len, unsigned max_depth)
{
    uint8_t stack[JSON_MAX_STACK];
    unsigned depth = 0;
    uint32_t i = 0;
    if (max_depth > JSON_MAX_STACK)
        max_depth = JSON_MAX_STACK;
    if (!utf8_valid(p, len))
        return 0;
    for (;;) {
        /* a value is expected at i */
        i = skip_ws(p, len, i);
        if (i >= len)
            return 0;
        if (p[i] == '{' || p[i] == '[') {
            uint8_t open = p[i];
            if (depth >= max_depth)
                return 0;
            stack[depth++] = open;
            i = skip_ws(p, len, i + 1u);
            if (i < len && p[i] == (open == '{' ? '}' : ']')) {
                depth--;
                i++;
            } else if (open == '{') {
                if ((i = scan_key(p, len, i)) == 0)
                    return 0;
                continue;
            } else {
                continue;
            }
        } else if (p[i] == '"') {
            if ((i = scan_string(p, len, i)) == 0)
                return 0;
        } else {
            if ((i = scan_scalar(p, len, i)) == 0)
                return 0;
        }
        /* after a value: close containers, or a separator */
        for (;;) {
            i = skip_ws(p, len, i);
            if (depth == 0)
                return i == len;
            if (i >= len)
                return 0;
            if (p[i] == ',') {
                i = skip_ws(p, len, i + 1u);
                if (stack[depth - 1u] == '{' && (i = scan_key(p, len, i)) == 0)
                    return 0;
                break; /* a value follows */
            }
            if (p[i] == (stack[depth - 1u] == '{' ? '}' : ']')) {
                depth--;
                i++;
                continue;
            }
            return 0;
        }
    }
}
