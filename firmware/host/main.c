/* animat_fw_host: run a rule-set image on the host with the onboard runtime.
 *
 *   animat_fw_host [--seed S] [--learn] RULESET.bin  < lines
 *
 * Each stdin line is "MODALITY=BITS ..." (names as in contract.MODALITY_WIDTHS, BITS a
 * binary string of the modality's width, any order), optionally followed by a last token
 * "r=PAYOFF" or "r=MODULE:PAYOFF,MODULE:PAYOFF" (parsed and checked, ignored while not
 * learning). For each line one line goes to stdout: the 4-bit motor message ("0101").
 * Exit status: 0; 2 for a usage error, --learn, or a bad input line (one stderr line
 * naming the line number and the problem); 3 for an image the runtime refuses
 * ("animat_fw_host: FILE: <reason> (detail N)") or cannot read. */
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

static int parse_payoff(const char *s, size_t n)
{
    char buf[64];
    char *end;
    double v;
    if (n == 0 || n >= sizeof buf)
        return 0;
    memcpy(buf, s, n);
    buf[n] = '\0';
    v = strtod(buf, &end);
    return *end == '\0' && isfinite(v);
}

/* 1 when name[0..n) names a table of the image */
static int is_module(const uint8_t *image, size_t n, const char *name)
{
    unsigned k, count = (unsigned)image[32] | (unsigned)image[33] << 8;
    if (n == 0 || n > 16)
        return 0;
    for (k = 0; k < count; k++) {
        const uint8_t *d = image + 40 + 40 * k;
        if (memcmp(d, name, n) == 0 && (n == 16 || d[n] == 0))
            return 1;
    }
    return 0;
}

/* "r=..." after "r=": a number, or MODULE:PAYOFF[,MODULE:PAYOFF...]; NULL when fine */
static const char *check_reward(const uint8_t *image, const char *s)
{
    if (!strchr(s, ':'))
        return parse_payoff(s, strlen(s)) ? NULL : "the reward is not a finite number";
    while (*s) {
        const char *colon = strchr(s, ':'), *comma;
        size_t n;
        if (!colon)
            return "a per-module reward needs MODULE:PAYOFF";
        if (!is_module(image, (size_t)(colon - s), s))
            return "a reward names a module the rule set does not have";
        comma = strchr(colon + 1, ',');
        n = comma ? (size_t)(comma - colon - 1) : strlen(colon + 1);
        if (!parse_payoff(colon + 1, n))
            return "a module's reward is not a finite number";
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
            fprintf(stderr, PROG ": onboard learning is not in this build\n");
            return 2;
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

    while (fgets(line, sizeof line, stdin)) {
        uint32_t values[AFW_N_MODALITIES] = {0}, present = 0;
        char *tok, *save = NULL;
        size_t n = strlen(line);
        uint8_t motor;
        int saw_reward = 0;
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
                const char *problem = check_reward(image, eq + 1);
                if (problem)
                    return bad_line(lineno, problem, NULL);
                saw_reward = 1;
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
        r = afw_decide(&rt, values, present, &motor);
        if (r == AFW_DECIDE_MISSING) {
            unsigned c;
            for (c = 0; c < AFW_N_MODALITIES; c++)
                if ((rt.reads >> c & 1u) && !(present >> c & 1u))
                    break;
            return bad_line(lineno, "lacks a modality the rule set reads:",
                            c < AFW_N_MODALITIES ? afw_modality_name(c) : "?");
        }
        if (r != AFW_DECIDE_OK)
            return bad_line(lineno, "cannot be decided", NULL);
        printf("%u%u%u%u\n", (unsigned)(motor >> 3 & 1u), (unsigned)(motor >> 2 & 1u),
               (unsigned)(motor >> 1 & 1u), (unsigned)(motor & 1u));
        fflush(stdout);
    }
    free(image);
    return 0;
}
