/* animat_fw_host: run a rule-set image on the host with the onboard runtime.
 *
 *   animat_fw_host [--seed S] [--learn] RULESET.bin  < lines
 *
 * Each stdin line is "MODALITY=BITS ..." (names as in contract.MODALITY_WIDTHS, BITS a
 * binary string of the modality's width, any order; "hunger=BITS", 1 to 8 digits, the
 * internal-state message a tinbergen rule set's motivation reads), optionally followed by
 * a last token
 * "r=PAYOFF" or "r=MODULE:PAYOFF,MODULE:PAYOFF" (parsed and checked): the payoff of the
 * decision of that line, given after it (afw_reward / afw_reward_module; ignored without
 * --learn). For each line one line goes to stdout: the 4-bit motor message ("0101").
 * --learn turns onboard learning on (afw_set_learning).
 * Exit status: 0; 2 for a usage error or a bad input line (one stderr line naming the line
 * number and the problem); 3 for an image the runtime refuses ("animat_fw_host: FILE:
 * <reason> (detail N)") or cannot read, or --learn for a rule set it cannot learn with
 * ("animat_fw_host: FILE: unsupported_architecture: onboard learning refused: <why>"). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "animat_fw.h"

#define PROG "animat_fw_host"
#ifndef MAX_IMAGE
#define MAX_IMAGE (16u << 20)
#endif
#define MAX_LINE 8192

static afw_runtime rt;

static int usage(void)
{
    fprintf(stderr, "usage: " PROG " [--seed S] [--learn] RULESET.bin\n");
    return 2;
}

static int parse_u64(const char *s, unsigned long long *out)
{
    char *end;
    if (!*s || *s == '-' || *s == '+')
        return 0;
    errno = 0;
    *out = strtoull(s, &end, 0);
    return errno == 0 && *end == '\0';
}

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* Digits with single underscores between them (PEP 515), copied without the underscores;
 * the characters consumed, 0 for none. */
static size_t digitpart(const char *s, size_t n, char *out, size_t *k)
{
    size_t i = 0;
    if (i >= n || !is_digit(s[i]))
        return 0;
    out[(*k)++] = s[i++];
    while (i < n) {
        if (s[i] == '_' && i + 1 < n && is_digit(s[i + 1]))
            i++;
        else if (!is_digit(s[i]))
            break;
        out[(*k)++] = s[i++];
    }
    return i;
}

/* A finite number as Python's float() reads a decimal literal ([+-] digits [. digits]
 * [e [+-] digits], or .digits, underscores between digits); strtod, which also reads hex
 * and would differ from the Python reference, sees only that. */
static int parse_payoff(const char *s, size_t n, double *out)
{
    char buf[512];
    char *end;
    size_t i = 0, k = 0, d;
    double v;
    if (n == 0 || n >= sizeof buf)
        return 0;
    if (s[i] == '+' || s[i] == '-')
        buf[k++] = s[i++];
    d = digitpart(s + i, n - i, buf, &k);
    i += d;
    if (i < n && s[i] == '.') {
        size_t f;
        buf[k++] = s[i++];
        f = digitpart(s + i, n - i, buf, &k);
        if (d == 0 && f == 0)
            return 0;
        i += f;
    } else if (d == 0) {
        return 0;
    }
    if (i < n && (s[i] == 'e' || s[i] == 'E')) {
        buf[k++] = s[i++];
        if (i < n && (s[i] == '+' || s[i] == '-'))
            buf[k++] = s[i++];
        d = digitpart(s + i, n - i, buf, &k);
        if (d == 0)
            return 0;
        i += d;
    }
    if (i != n)
        return 0;
    buf[k] = '\0';
    v = strtod(buf, &end);
    *out = v;
    return *end == '\0' && isfinite(v);
}

/* The index of the table name[0..n) names, or -1 */
static int module_index(const uint8_t *image, size_t n, const char *name)
{
    unsigned k, count = (unsigned)image[32] | (unsigned)image[33] << 8;
    if (n == 0 || n > 16)
        return -1;
    for (k = 0; k < count; k++) {
        const uint8_t *d = image + 40 + 40 * k;
        if (memcmp(d, name, n) == 0 && (n == 16 || d[n] == 0))
            return (int)k;
    }
    return -1;
}

/* One line's payoff: none, one for the whole controller, or one per named table (the
 * last given for a name counts, at its first place, as the Python reference's dict keeps
 * it: the order matters to accuracy learners, whose payoffs may draw uniforms). */
typedef struct {
    int kind; /* 0 none, 1 a float, 2 per module */
    double all;
    double per[AFW_MAX_MODULES];
    uint8_t given[AFW_MAX_MODULES];
    uint8_t order[AFW_MAX_MODULES]; /* the tables named, in order of first appearance */
    unsigned n_order;
} payoff_t;

/* "r=..." after "r=": a number, or MODULE:PAYOFF[,MODULE:PAYOFF...]; NULL when fine */
static const char *check_reward(const uint8_t *image, const char *s, payoff_t *pay)
{
    if (!strchr(s, ':')) {
        pay->kind = 1;
        return parse_payoff(s, strlen(s), &pay->all) ? NULL : "the reward is not a finite number";
    }
    pay->kind = 2;
    while (*s) {
        const char *colon = strchr(s, ':'), *comma;
        size_t n;
        int t;
        if (!colon)
            return "a per-module reward needs MODULE:PAYOFF";
        t = module_index(image, (size_t)(colon - s), s);
        if (t < 0)
            return "a reward names a module the rule set does not have";
        comma = strchr(colon + 1, ',');
        n = comma ? (size_t)(comma - colon - 1) : strlen(colon + 1);
        if (t >= AFW_MAX_MODULES || !parse_payoff(colon + 1, n, &pay->per[t]))
            return "a module's reward is not a finite number";
        if (!pay->given[t])
            pay->order[pay->n_order++] = (uint8_t)t;
        pay->given[t] = 1;
        if (!comma)
            break;
        s = comma + 1;
        if (!*s)
            return "a trailing comma in the rewards";
    }
    return NULL;
}

static int bad_line(unsigned long line, const char *what, const char *arg)
{
    if (arg)
        fprintf(stderr, PROG ": line %lu: %s %s\n", line, what, arg);
    else
        fprintf(stderr, PROG ": line %lu: %s\n", line, what);
    return 2;
}

int main(int argc, char **argv)
{
    unsigned long long seed = 0;
    const char *path = NULL;
    int i, r;
    FILE *f;
    uint8_t *image;
    size_t len = 0;
    uint32_t detail = 0;
    char line[MAX_LINE];
    unsigned long lineno = 0;
    int learn = 0;

    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--seed") == 0) {
            if (i + 1 >= argc || !parse_u64(argv[i + 1], &seed)) {
                fprintf(stderr, PROG ": --seed takes a whole number 0 .. 2**64-1\n");
                return 2;
            }
            i++;
        } else if (strncmp(argv[i], "--seed=", 7) == 0) {
            if (!parse_u64(argv[i] + 7, &seed)) {
                fprintf(stderr, PROG ": --seed takes a whole number 0 .. 2**64-1\n");
                return 2;
            }
        } else if (strcmp(argv[i], "--learn") == 0) {
            learn = 1;
        } else if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            usage();
            return 0;
        } else if (argv[i][0] == '-' && argv[i][1] != '\0') {
            fprintf(stderr, PROG ": unknown option %s\n", argv[i]);
            return 2;
        } else if (path) {
            return usage();
        } else {
            path = argv[i];
        }
    }
    if (!path)
        return usage();

    f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, PROG ": %s: cannot open (%s)\n", path, strerror(errno));
        return 3;
    }
    image = malloc(MAX_IMAGE + 1);
    if (!image) {
        fclose(f);
        fprintf(stderr, PROG ": out of memory\n");
        return 3;
    }
    len = fread(image, 1, MAX_IMAGE + 1, f);
    if (ferror(f) || len > MAX_IMAGE) {
        fclose(f);
        fprintf(stderr, PROG ": %s: %s\n", path,
                len > MAX_IMAGE ? "too large for an image" : "cannot read");
        return 3;
    }
    fclose(f);
    r = afw_load(&rt, image, (uint32_t)len, &detail);
    if (r != AFW_OK) {
        fprintf(stderr, PROG ": %s: %s (detail %lu)\n", path, afw_reason_name(r),
                (unsigned long)detail);
        return 3;
    }
    afw_seed(&rt, (uint64_t)seed);
    if (learn && afw_set_learning(&rt, 1) != AFW_OK) {
        fprintf(stderr, PROG ": %s: unsupported_architecture: onboard learning refused: %s\n",
                path, afw_learning_refusal(&rt));
        return 3;
    }

    while (fgets(line, sizeof line, stdin)) {
        uint32_t values[AFW_N_MODALITIES] = {0}, present = 0;
        uint32_t internal[AFW_N_INTERNAL] = {0}, internal_present = 0;
        char *tok, *save = NULL;
        size_t n = strlen(line);
        uint8_t motor;
        int saw_reward = 0;
        payoff_t pay;
        memset(&pay, 0, sizeof pay);
        lineno++;
        if (n == sizeof line - 1 && line[n - 1] != '\n')
            return bad_line(lineno, "is too long", NULL);
        for (tok = strtok_r(line, " \t\r\n", &save); tok; tok = strtok_r(NULL, " \t\r\n", &save)) {
            char *eq = strchr(tok, '=');
            unsigned c, w, k;
            uint32_t v = 0;
            if (saw_reward)
                return bad_line(lineno, "has tokens after the reward:", tok);
            if (!eq)
                return bad_line(lineno, "has a token that is not NAME=VALUE:", tok);
            *eq = '\0';
            if (strcmp(tok, "r") == 0) {
                const char *problem = check_reward(image, eq + 1, &pay);
                if (problem)
                    return bad_line(lineno, problem, NULL);
                saw_reward = 1;
                continue;
            }
            if (strcmp(tok, "hunger") == 0) { /* AFW_INT_HUNGER: 1 to 8 binary digits */
                size_t len = strlen(eq + 1);
                if (internal_present & 1u)
                    return bad_line(lineno, "gives a modality twice:", tok);
                if (len < 1u || len > 8u)
                    return bad_line(lineno, "has a message of the wrong width for", tok);
                for (k = 0; k < len; k++) {
                    char ch = eq[1 + k];
                    if (ch != '0' && ch != '1')
                        return bad_line(lineno, "has a message that is not binary for", tok);
                    v = v << 1 | (uint32_t)(ch - '0');
                }
                internal[AFW_INT_HUNGER] = v;
                internal_present |= 1u << AFW_INT_HUNGER;
                continue;
            }
            for (c = 0; c < AFW_N_MODALITIES; c++)
                if (strcmp(tok, afw_modality_name(c)) == 0)
                    break;
            if (c == AFW_N_MODALITIES)
                return bad_line(lineno, "names an unknown modality", tok);
            if (present >> c & 1u)
                return bad_line(lineno, "gives a modality twice:", tok);
            w = afw_modality_width(c);
            if (strlen(eq + 1) != w)
                return bad_line(lineno, "has a message of the wrong width for", tok);
            for (k = 0; k < w; k++) {
                char ch = eq[1 + k];
                if (ch != '0' && ch != '1')
                    return bad_line(lineno, "has a message that is not binary for", tok);
                v = v << 1 | (uint32_t)(ch - '0');
            }
            values[c] = v;
            present |= 1u << c;
        }
        r = afw_decide_ext(&rt, values, present, internal, internal_present, &motor);
        if (r == AFW_DECIDE_MISSING) {
            unsigned c;
            for (c = 0; c < AFW_N_MODALITIES; c++)
                if ((rt.reads >> c & 1u) && !(present >> c & 1u))
                    break;
            return bad_line(lineno, "lacks a modality the rule set reads:",
                            c < AFW_N_MODALITIES ? afw_modality_name(c)
                            : (rt.reads_internal & 1u) && !(internal_present & 1u) ? "hunger"
                                                                                    : "?");
        }
        if (r != AFW_DECIDE_OK)
            return bad_line(lineno, "cannot be decided", NULL);
        /* the payoff of the decision just made (Architecture.reward; ignored frozen) */
        if (pay.kind == 1) {
            afw_reward(&rt, pay.all);
        } else if (pay.kind == 2) {
            unsigned k;
            for (k = 0; k < pay.n_order; k++)
                afw_reward_module(&rt, pay.order[k], pay.per[pay.order[k]]);
        }
        printf("%u%u%u%u\n", (unsigned)(motor >> 3 & 1u), (unsigned)(motor >> 2 & 1u),
               (unsigned)(motor >> 1 & 1u), (unsigned)(motor & 1u));
        fflush(stdout);
    }
    free(image);
    return 0;
}
