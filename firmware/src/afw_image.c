/* The image parser: sim2real/packing.py's checks of a version-3 binary, in its order and
 * with its reason codes (check_header, the architecture name, _tables/_descriptor, the
 * runtime block, the metadata, _strength_classifiers/_accuracy_classifiers and what
 * the controllers' from_dict refuses), then what this build cannot run. */
#include "afw_internal.h"

#define HEADER_SIZE 40u
#define DESC_SIZE 40u
#define CRC_OFFSET 12u
#define BLOCK_FIXED 48u
#define N_STRENGTH_FIELDS 30u
#define N_ACCURACY_FIELDS 27u
#define TWO53 9007199254740992.0

#define TB_HEAD 96u   /* the tinbergen section's head: size, counts, 11 x f64 */
#define TB_CENTER 16u /* a center's record */
#define TB_MOTIVATION 8u
#define TB_DOMAIN 8u     /* a leaf's domain record */
#define TB_DOMAIN_BITS 4u /* the widest stimulus field a domain restricts */

static const char *const ARCH_NAMES[5] = {"monolithic", "vectorial", "hierarchical", "switch",
                                          "tinbergen"};
static const uint8_t WIDTHS[AFW_N_MODALITIES] = {4, 4, 4, 4, 6, 4, 6, 4, 4, 4};

/* strength (kind 0) config fields: 1 integer, 2/3 a choice of 2 (0/1), 4 a bool */
static const uint8_t STRENGTH_INT[N_STRENGTH_FIELDS] = {
    1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 2, 2, 4, 4, 4, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0, 0};
static const uint8_t ACCURACY_INT[N_ACCURACY_FIELDS] = {
    1, 1, 1, 0, 0, 0, 0, 0, 0, 1, 0, 2, 0, 1, 0, 1, 0, 0, 1, 4, 4, 0, 0, 0, 2, 0, 1};

enum { S_CB = 0, S_AB = 1, S_POP = 2, S_MLS = 3, S_NCOND = 4, S_GA_REPLACE = 6,
       S_BIDC = 8, S_BIDSPEC = 9, S_NOISE = 10, S_BIDTAX = 11, S_LIFETAX = 12,
       S_PAYMENT = 13, S_EFFECTOR = 14, S_CHAIN = 15, S_INTERNAL = 16, S_PASS = 17,
       S_NEGATION = 19, S_COVER_WILD = 21, S_COVER_THRESHOLD = 22, S_CROSSOVER = 23,
       S_MUTATION = 24, S_OFFSPRING = 25, S_CROWDING = 26, S_SUBPOP = 27, S_MIN = 28,
       S_MAX = 29, S_GA_PERIOD = 5 };
enum { A_CB = 0, A_AB = 1, A_POP = 2, A_NACT = 26 };

static double f64_at(const uint8_t *p)
{
    uint64_t u = afw_u64(p);
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

static int finite(double d) { return d == d && d - d == 0.0; }

static int integral(double d)
{
    return finite(d) && d >= 0.0 && d < TWO53 && (double)(uint64_t)d == d;
}

static unsigned nbytes(unsigned bits) { return (bits + 7u) / 8u; }

/* packing._text: NUL-padded, non-empty, ASCII */
static int text_ok(const uint8_t *p)
{
    unsigned n = 16, k;
    while (n > 0 && p[n - 1u] == 0)
        n--;
    if (n == 0)
        return 0;
    for (k = 0; k < n; k++)
        if (p[k] == 0 || p[k] >= 0x80)
            return 0;
    return 1;
}

static int name_is(const uint8_t *p, const char *name)
{
    unsigned k = 0;
    for (; k < 16u && name[k]; k++)
        if (p[k] != (uint8_t)name[k])
            return 0;
    return k == 16u || p[k] == 0;
}

static void learning_ram(afw_runtime *rt);

#define FAIL(code, what)                                                                   \
    do {                                                                                   \
        rt->error = (what);                                                                \
        return (code);                                                                     \
    } while (0)

/* The descriptors (packing._tables with _descriptor): stores the first AFW_MAX_MODULES;
 * *end = where the tables end. */
static int read_tables_v1(afw_runtime *rt, const uint8_t *img, uint32_t len, uint32_t n_mod,
                          uint64_t *end)
{
    uint64_t expect = HEADER_SIZE + 32u * (uint64_t)n_mod;
    uint32_t k;
    if (expect > len)
        FAIL(AFW_BAD_LAYOUT, "module descriptors do not fit the binary");
    for (k = 0; k < n_mod; k++) {
        const uint8_t *d = img + HEADER_SIZE + 32u * k;
        uint32_t pop = afw_u16(d + 16), n = d[18], cb = d[19], ab = d[20];
        uint32_t off = afw_u32(d + 24), size = afw_u32(d + 28), rec;
        if (!text_ok(d))
            FAIL(AFW_BAD_LAYOUT, "a module name is empty, not NUL-padded or not ASCII");
        if (!(n >= 1u && n <= 8u && cb >= 1u && cb <= 62u && ab >= 1u && ab <= 62u))
            FAIL(AFW_BAD_LAYOUT, "strength table: bad sizes");
        rec = n * nbytes(2u * cb) + nbytes(2u * ab) + nbytes(2u * n + 1u) + 4u;
        if (d[21] != nbytes(2u * cb) || d[22] != nbytes(2u * ab) || d[23] != rec)
            FAIL(AFW_BAD_LAYOUT, "record layout does not match sizes");
        if (pop < 1u)
            FAIL(AFW_BAD_LAYOUT, "a strength table has no classifiers");
        if ((uint64_t)off != expect || (uint64_t)size != (uint64_t)pop * rec ||
            (uint64_t)off + size > len)
            FAIL(AFW_BAD_LAYOUT, "a table does not fit the binary");
        expect = (uint64_t)off + size;
    }
    *end = expect;
    return AFW_OK;
}

static int read_tables(afw_runtime *rt, const uint8_t *img, uint32_t len, uint32_t n_mod,
                       uint64_t *end)
{
    uint64_t expect = HEADER_SIZE + (uint64_t)DESC_SIZE * n_mod;
    uint32_t k;
    if (expect > len)
        FAIL(AFW_BAD_LAYOUT, "module descriptors do not fit the binary");
    for (k = 0; k < n_mod; k++) {
        const uint8_t *d = img + HEADER_SIZE + DESC_SIZE * k;
        const uint8_t *sh = d + 24;
        uint8_t code = d[16];
        uint32_t record = afw_u16(d + 18), pop = afw_u32(d + 20);
        uint32_t off = afw_u32(d + 32), size = afw_u32(d + 36);
        uint8_t want[8];
        unsigned n = 1, cb, ab, condb, actb, flagb = 0, rec;
        if (!text_ok(d))
            FAIL(AFW_BAD_LAYOUT, "a module name is empty, not NUL-padded or not ASCII");
        if (code > 1u)
            FAIL(AFW_BAD_LAYOUT, "a learner kind code this runtime does not read");
        if (code == 0) {
            n = sh[0];
            cb = sh[1];
            ab = sh[2];
            if (!(n >= 1u && n <= 8u && cb >= 1u && cb <= 62u && ab >= 1u && ab <= 62u))
                FAIL(AFW_BAD_LAYOUT, "strength table: bad sizes");
            condb = nbytes(2u * cb);
            actb = nbytes(2u * ab);
            flagb = nbytes(2u * n + 1u);
            rec = n * condb + actb + flagb + 4u;
            want[0] = (uint8_t)n;
            want[1] = (uint8_t)cb;
            want[2] = (uint8_t)ab;
            want[3] = (uint8_t)condb;
            want[4] = (uint8_t)actb;
            want[5] = (uint8_t)flagb;
            want[6] = 0;
            want[7] = 0;
        } else {
            cb = sh[0];
            ab = sh[1];
            if (!(cb >= 1u && cb <= 62u && ab >= 1u && ab <= 12u))
                FAIL(AFW_BAD_LAYOUT, "accuracy table: bad sizes");
            condb = nbytes(2u * cb);
            actb = nbytes(ab);
            rec = condb + actb + 28u;
            want[0] = (uint8_t)cb;
            want[1] = (uint8_t)ab;
            want[2] = (uint8_t)condb;
            want[3] = (uint8_t)actb;
            want[4] = 16;
            want[5] = 31;
            want[6] = 12;
            want[7] = 0;
        }
        if (d[17] != 0 || memcmp(sh, want, 8) != 0 || record != rec)
            FAIL(AFW_BAD_LAYOUT, "record layout does not match sizes");
        if (code == 0 && pop < 1u)
            FAIL(AFW_BAD_LAYOUT, "a strength table has no classifiers");
        if ((uint64_t)off != expect || (uint64_t)size != (uint64_t)pop * rec ||
            (uint64_t)off + size > len)
            FAIL(AFW_BAD_LAYOUT, "a table does not fit the binary");
        expect = (uint64_t)off + size;
        if (k < AFW_MAX_MODULES) {
            afw_module *m = &rt->modules[k];
            m->table = img + off;
            m->population = pop;
            m->record = rec;
            m->kind = code;
            m->n_cond = (uint8_t)n;
            m->cb = (uint8_t)cb;
            m->ab = (uint8_t)ab;
            m->cond_bytes = (uint8_t)condb;
            m->act_bytes = (uint8_t)actb;
            m->flag_bytes = (uint8_t)flagb;
        }
    }
    *end = expect;
    return AFW_OK;
}

/* What the load keeps per table beyond afw_module. */
typedef struct {
    const uint8_t *params; /* its parameter record's fields (F x f64) */
    uint32_t population_size;
    uint8_t pass_through;  /* strength: '*' allowed in actions */
    uint8_t internal_on;   /* strength: internal messages enabled */
    double list_size;      /* strength: message_list_size */
} table_extra;

/* The runtime block's size (packing._block_size): it lies between the tables and the
 * metadata, which must end the image. */
static int block_size(afw_runtime *rt, uint32_t len, uint64_t at, uint32_t meta_size,
                      const uint8_t *img, uint32_t *B)
{
    if (at + 4u > len)
        FAIL(AFW_BAD_LAYOUT, "no runtime block after the tables");
    *B = afw_u32(img + at);
    if (*B < BLOCK_FIXED || *B % 8u != 0 || at + *B + meta_size != len)
        FAIL(AFW_BAD_LAYOUT, "the runtime block does not fit the binary");
    return AFW_OK;
}

/* The parameter records (one per table, descriptor order): located and checked, and the
 * fields the runtime uses taken. */
static int block_params(afw_runtime *rt, const uint8_t *b, uint32_t B, uint32_t n_mod,
                        table_extra *ex)
{
    uint32_t L = b[6], pos, t;
    uint8_t arch = b[4];
#if AFW_LEARNING
    uint32_t n_xs = 0; /* accuracy tables given their parameters' place */
#endif
    if (n_mod > AFW_MAX_MODULES)
        FAIL(AFW_BAD_LAYOUT, "more tables than a layout and a coordinator use");
    if ((arch == 0xFFu) ? L != 0u : (L < 1u || L > AFW_MAX_LAYOUT))
        FAIL(AFW_BAD_LAYOUT, "runtime block: layout modules outside 1..8");
    if (B < BLOCK_FIXED + 16u * L)
        FAIL(AFW_BAD_LAYOUT, "runtime block too small for its layout");
    pos = BLOCK_FIXED + 16u * L;
    for (t = 0; t < n_mod; t++) {
        afw_module *m = &rt->modules[t];
        uint32_t F = m->kind == 0 ? N_STRENGTH_FIELDS : N_ACCURACY_FIELDS, j;
        const uint8_t *kinds = m->kind == 0 ? STRENGTH_INT : ACCURACY_INT;
        const uint8_t *r;
        double v[N_STRENGTH_FIELDS];
        if (B - pos < 8u)
            FAIL(AFW_BAD_LAYOUT, "parameter records do not fit the runtime block");
        r = b + pos;
        if (r[0] != m->kind)
            FAIL(AFW_BAD_LAYOUT, "parameter record: kind differs from the descriptor's");
        if (r[1] != F)
            FAIL(AFW_BAD_LAYOUT, "parameter record: wrong number of fields");
        for (j = 2; j < 8u; j++)
            if (r[j] != 0)
                FAIL(AFW_BAD_LAYOUT, "parameter record: reserved bytes are not zero");
        if ((B - pos - 8u) / 8u < F)
            FAIL(AFW_BAD_LAYOUT, "parameter records do not fit the runtime block");
        for (j = 0; j < F; j++) {
            v[j] = f64_at(r + 8 + 8 * j);
            if (!finite(v[j]))
                FAIL(AFW_BAD_LAYOUT, "parameter record: a field is not finite");
            if (kinds[j] && !integral(v[j]))
                FAIL(AFW_BAD_LAYOUT, "parameter record: an integer field is not integral");
            if (kinds[j] >= 2u && v[j] > 1.0)
                FAIL(AFW_BAD_LAYOUT, "parameter record: a choice or flag out of range");
            if (v[j] > 4294967295.0 && (j == S_POP || j == S_CB || j == S_AB || j == S_NCOND))
                FAIL(AFW_BAD_LAYOUT, "parameter record: a size out of range");
        }
        ex[t].params = r + 8;
        pos += 8u + 8u * F;
        if (m->kind == 0) {
            m->bid_coefficient = v[S_BIDC];
            m->bid_specificity = v[S_BIDSPEC];
            m->bid_noise = v[S_NOISE];
            m->payment_action_set = (uint8_t)(v[S_PAYMENT] != 0.0);
            m->roulette = (uint8_t)(v[S_EFFECTOR] != 0.0);
            m->min_strength = v[S_MIN];
            m->max_strength = v[S_MAX];
#if AFW_LEARNING
            m->bid_tax = v[S_BIDTAX];
            m->life_tax = v[S_LIFETAX];
            m->env_chain = (uint8_t)(v[S_CHAIN] != 0.0);
            m->cover_wildcard = v[S_COVER_WILD];
            m->cover_threshold = v[S_COVER_THRESHOLD];
            m->ga_replace = v[S_GA_REPLACE] > 4294967295.0 ? 0xFFFFFFFFu
                                                           : (uint32_t)v[S_GA_REPLACE];
            m->ga_period = v[S_GA_PERIOD] > 4294967295.0 ? 0xFFFFFFFFu
                                                         : (uint32_t)v[S_GA_PERIOD];
            m->crowding_factor = v[S_CROWDING] > 1000.0 ? 1001u : (uint32_t)v[S_CROWDING];
            m->crowding_subpop = v[S_SUBPOP] > 1000.0 ? 1001u : (uint32_t)v[S_SUBPOP];
            m->p_crossover = v[S_CROSSOVER];
            m->p_mutation = v[S_MUTATION];
            m->p_negation = v[S_NEGATION];
            m->offspring_strength = v[S_OFFSPRING];
            m->pass_through = (uint8_t)(v[S_PASS] != 0.0 && v[S_AB] == v[S_CB]);
#endif
            ex[t].pass_through = (uint8_t)(v[S_PASS] != 0.0 && v[S_AB] == v[S_CB]);
            ex[t].internal_on =
                (uint8_t)(v[S_INTERNAL] != 0.0 && v[S_AB] == v[S_CB] && v[S_MLS] > 1.0);
            ex[t].list_size = v[S_MLS];
            ex[t].population_size = (uint32_t)v[S_POP];
            m->n_actions = 0; /* unused by the strength kind */
            /* the message list's internal slots (message_list_size - 1 detector message) */
            m->slots = (uint8_t)(ex[t].internal_on && v[S_MLS] <= (double)AFW_MAX_MESSAGES
                                     ? (uint32_t)v[S_MLS] - 1u
                                     : 0u);
        } else {
            ex[t].population_size = (uint32_t)v[A_POP];
            m->slots = 0; /* no message list */
            if (v[A_NACT] > 4096.0)
                FAIL(AFW_BAD_LAYOUT, "parameter record: n_actions out of range");
            m->n_actions = (uint32_t)v[A_NACT];
#if AFW_LEARNING
#if AFW_LEARN_XCS > 0
            m->x = n_xs + 1u <= (uint32_t)AFW_XCS_TABLES ? &rt->l_xs[n_xs++] : NULL;
#else
            m->x = NULL; /* no XCS learning in this build */
            (void)n_xs;
#endif
            if (m->x) {
                afw_xcs *x = m->x;
                x->x_N = (uint64_t)v[A_POP];
                x->x_beta = v[3];
                x->x_invbeta = 1.0 / v[3];
                x->x_alpha = v[4];
                x->x_eps0 = v[5] * v[6]; /* XCSConfig.error_threshold */
                x->x_nu = v[7];
                x->x_gamma = v[8];
                x->x_multi = (uint8_t)(v[8] > 0.0);
                x->x_thga = v[9];
                x->x_chi = v[10];
                x->x_two_point = (uint8_t)(v[11] != 0.0);
                x->x_mu = v[12];
                x->x_thdel = (uint64_t)v[13];
                x->x_delta = v[14];
                x->x_thsub = (uint64_t)v[15];
                x->x_phash = v[16];
                x->x_pexplr = v[17];
                x->x_theta_mna = v[18] > 4096.0 ? 4097u : (uint32_t)v[18];
                x->x_gasub = (uint8_t)(v[19] != 0.0);
                x->x_assub = (uint8_t)(v[20] != 0.0);
                x->x_pinit = v[21];
                x->x_einit = v[22];
                x->x_finit = v[23];
                x->x_roulette = (uint8_t)(v[24] != 0.0);
                x->x_tau = v[25];
            }
#endif
        }
    }
    if (arch == AFW_ARCH_TINBERGEN) { /* its section follows the parameter records */
        uint32_t S;
        if (B - pos < 8u)
            FAIL(AFW_BAD_LAYOUT, "runtime block: no tinbergen section");
        S = afw_u32(b + pos);
        if (S < TB_HEAD || S % 8u != 0 || S > B - pos)
            FAIL(AFW_BAD_LAYOUT, "runtime block: the tinbergen section does not fit");
        pos += S;
    }
    for (; pos < B; pos++)
        if (b[pos] != 0)
            FAIL(AFW_BAD_LAYOUT, "runtime block: padding is not zero");
    return AFW_OK;
}

/* Where the parameter records end (block_params checked that they fit). */
static uint32_t params_end(const afw_runtime *rt, uint32_t L, uint32_t n_mod)
{
    uint32_t pos = BLOCK_FIXED + 16u * L, t;
    for (t = 0; t < n_mod; t++)
        pos += 8u + 8u * (rt->modules[t].kind == 0 ? N_STRENGTH_FIELDS : N_ACCURACY_FIELDS);
    return pos;
}

static int in_range(double v, double lo, double hi) { return finite(v) && v >= lo && v <= hi; }

/* The tinbergen section (packing.tinbergen_section): parameters as Tinbergen checks them,
 * centers (each after its children, levels and fields as they follow from them, every
 * table once) and motivations (leaf order, hunger, 1..8 bits). */
static int block_tinbergen(afw_runtime *rt, const uint8_t *s, uint32_t n_mod, uint8_t *used)
{
    afw_tinbergen *tb = &rt->tb;
    uint32_t L = rt->n_layout, C = s[4], M = s[5], D, k, j, top = 1;
    uint32_t fixed = TB_HEAD + TB_CENTER * C + TB_MOTIVATION * M;
    double v[11];
    /* the domains' count follows from the size (packing.py: no count byte) */
    if (afw_u32(s) < fixed || (afw_u32(s) - fixed) % TB_DOMAIN != 0u ||
        (afw_u32(s) - fixed) / TB_DOMAIN > L)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: its size does not fit its counts");
    D = (afw_u32(s) - fixed) / TB_DOMAIN;
    if (s[7] > AFW_TB_MAX_SETTLE)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: more rounds of competition than 20");
    if (L + C != n_mod)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: the leaves and centers are not the tables");
    if (M > L)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: more motivations than leaves");
    for (k = 0; k < 11u; k++)
        v[k] = f64_at(s + 8 + 8 * k);
    if (!in_range(v[0], 0.0, 100.0) || !in_range(v[1], 0.0, 100.0) ||
        !in_range(v[2], 0.0, 100.0) || !in_range(v[3], 0.0, 100.0) ||
        !in_range(v[4], -100.0, 100.0) || !in_range(v[5], 0.0, 100.0) ||
        !in_range(v[10], 0.0, 2.0) || (v[0] > 0.0 && v[1] > v[0]))
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: a parameter out of its range");
    for (k = 6; k < 10u; k++)
        if (!in_range(v[k], -1.0, 1.0))
            FAIL(AFW_BAD_LAYOUT, "tinbergen section: a parent level is not in [-1, 1]");
    if (v[10] != rt->stay_below)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: stay_below differs from the block's");
    for (k = 0; k < 4u; k++)
        if (rt->levels[k] != 0.0)
            FAIL(AFW_BAD_LAYOUT, "runtime block: tinbergen has no excitation levels (0)");
    tb->settle = s[7];
    tb->threshold = v[0];
    tb->hysteresis = v[1];
    tb->inhibition = v[2];
    tb->stimulus_gain = v[3];
    tb->motivation_gain = v[4];
    tb->parent_gain = v[5];
    for (k = 0; k < 4u; k++)
        tb->parent_levels[k] = v[6 + k];
    tb->n_centers = (uint8_t)C;
    tb->n_motivations = (uint8_t)M;
    for (k = 0; k < L; k++)
        tb->level[k] = 1;
    for (k = 0; k < C; k++) {
        const uint8_t *r = s + TB_HEAD + TB_CENTER * k;
        afw_tb_center *c = &tb->centers[k];
        uint32_t n = r[2], field = 0, lv = 0, seen = 0;
        if (r[0] >= n_mod || used[r[0]])
            FAIL(AFW_BAD_LAYOUT, "tinbergen center: a table that is not one, or used twice");
        used[r[0]] = 1;
        if (n < 2u || n > AFW_TB_MAX_CHILDREN || r[3] != 0)
            FAIL(AFW_BAD_LAYOUT, "tinbergen center: children outside 2..8");
        for (j = 0; j < n; j++) {
            uint32_t ch = r[8 + j];
            if (ch >= L + k || (seen >> ch & 1u))
                FAIL(AFW_BAD_LAYOUT, "tinbergen center: a child that is not an earlier one");
            seen |= 1u << ch;
            c->child[j] = (uint8_t)ch;
            field |= ch < L ? 1u << ch : tb->centers[ch - L].field;
            if (tb->level[ch] > lv)
                lv = tb->level[ch];
        }
        for (j = 8 + n; j < TB_CENTER; j++)
            if (r[j] != 0)
                FAIL(AFW_BAD_LAYOUT, "tinbergen center: padding is not zero");
        lv += 1u;
        if (r[1] != lv || afw_u32(r + 4) != field)
            FAIL(AFW_BAD_LAYOUT, "tinbergen center: level or field does not follow");
        c->table = r[0];
        c->level = (uint8_t)lv;
        c->n_children = (uint8_t)n;
        c->field = field;
        tb->level[L + k] = (uint8_t)lv;
        if (lv > top)
            top = lv;
        if (rt->modules[c->table].cb != afw_popcount(field) || rt->modules[c->table].ab != 2u * n)
            FAIL(AFW_BAD_LAYOUT, "tinbergen center: its learner's condition/action bits do not "
                                 "fit its field and children");
    }
    if (s[6] != top)
        FAIL(AFW_BAD_LAYOUT, "tinbergen section: the top level is not the highest center's");
    tb->top = (uint8_t)top;
    rt->reads_internal = 0;
    for (k = 0; k < M; k++) {
        const uint8_t *r = s + TB_HEAD + TB_CENTER * C + TB_MOTIVATION * k;
        if (r[0] >= L || (k > 0 && r[0] <= tb->mot_leaf[k - 1]))
            FAIL(AFW_BAD_LAYOUT, "tinbergen motivation: not a leaf, or out of leaf order");
        if (r[1] >= AFW_N_INTERNAL || r[2] < 1u || r[2] > 8u)
            FAIL(AFW_BAD_LAYOUT, "tinbergen motivation: unknown message or bits outside 1..8");
        for (j = 3; j < TB_MOTIVATION; j++)
            if (r[j] != 0)
                FAIL(AFW_BAD_LAYOUT, "tinbergen motivation: padding is not zero");
        tb->mot_leaf[k] = r[0];
        tb->mot_code[k] = r[1];
        tb->mot_bits[k] = r[2];
        rt->reads_internal |= 1u << r[1];
    }
    for (k = 0; k < AFW_MAX_LAYOUT; k++) {
        tb->dom_mask[k] = 0;
        tb->split_from[k] = 0xFFu;
    }
    for (k = 0; k < D; k++) {
        const uint8_t *r = s + fixed + TB_DOMAIN * k;
        const afw_layout_module *lm;
        uint32_t mask = afw_u32(r + 4), w;
        for (j = r[0]; j < L && j < AFW_MAX_LAYOUT; j++) /* leaf order: none at or after it */
            if (tb->dom_mask[j] != 0u)
                FAIL(AFW_BAD_LAYOUT, "tinbergen domain: not a leaf, or out of leaf order");
        if (r[0] >= L)
            FAIL(AFW_BAD_LAYOUT, "tinbergen domain: not a leaf, or out of leaf order");
        lm = &rt->layout[r[0]];
        w = lm->width[0];
        if (r[1] != w || w > TB_DOMAIN_BITS || r[3] != 0)
            FAIL(AFW_BAD_LAYOUT, "tinbergen domain: bits are not its stimulus field's (1..4)");
        if (r[2] != 0xFFu) { /* split off an earlier leaf: same inputs, disjoint domains */
            const afw_layout_module *src;
            int same;
            if (r[2] >= r[0] || tb->dom_mask[r[2]] == 0u || tb->split_from[r[2]] != 0xFFu)
                FAIL(AFW_BAD_LAYOUT, "tinbergen domain: split off a leaf that is not an earlier "
                                     "leaf with a domain of its own");
            for (j = 0; j < r[0]; j++) /* a leaf splits once */
                if (tb->split_from[j] == r[2])
                    FAIL(AFW_BAD_LAYOUT, "tinbergen domain: a second leaf split off one leaf");
            src = &rt->layout[r[2]];
            same = src->n_inputs == lm->n_inputs && (tb->dom_mask[r[2]] & mask) == 0u;
            for (j = 0; same && j < lm->n_inputs; j++)
                same = src->modality[j] == lm->modality[j];
            if (!same)
                FAIL(AFW_BAD_LAYOUT, "tinbergen domain: a split leaf reads other inputs than "
                                     "its source, or shares a value with it");
            for (j = 0; j < C; j++) /* it stands in its source's place, under no center */
                if (tb->centers[j].field >> r[0] & 1u)
                    FAIL(AFW_BAD_LAYOUT, "tinbergen domain: a split leaf is a center's child");
        }
        if (mask == 0u || (mask & 1u) || (mask >> (1u << w)) != 0u)
            FAIL(AFW_BAD_LAYOUT, "tinbergen domain: a mask of no stimulus value, of 0, or "
                                 "of values wider than its field");
        tb->dom_mask[r[0]] = (uint16_t)mask;
        tb->split_from[r[0]] = r[2];
    }
    return AFW_OK;
}

/* The rest of the runtime block: architecture, coordinator, layout, excitation. */
static int block_layout(afw_runtime *rt, const uint8_t *img, const uint8_t *b, uint32_t n_mod)
{
    uint32_t L = b[6], k, t;
    uint8_t arch = b[4], coord = b[5];
    uint8_t used[AFW_MAX_MODULES];
    if (b[7] != 0)
        FAIL(AFW_BAD_LAYOUT, "runtime block: reserved byte 7 is not 0");
    rt->stay_below = f64_at(b + 8);
    if (!finite(rt->stay_below) || !(rt->stay_below >= 0.0 && rt->stay_below <= 2.0))
        FAIL(AFW_BAD_LAYOUT, "runtime block: stay_below is not a number in [0, 2]");
    for (k = 0; k < 4; k++) {
        rt->levels[k] = f64_at(b + 16 + 8 * k);
        if (!finite(rt->levels[k]) || !(rt->levels[k] >= 0.0 && rt->levels[k] <= 1.0))
            FAIL(AFW_BAD_LAYOUT, "runtime block: an excitation level is not in [0, 1]");
    }
    if (arch == 0xFFu) { /* learners of no architecture: valid, but nothing to run */
        if (coord != 0xFFu)
            FAIL(AFW_BAD_LAYOUT, "runtime block: no architecture, but a coordinator");
        rt->arch = arch;
        return AFW_OK;
    }
    if (arch > AFW_ARCH_TINBERGEN)
        FAIL(AFW_BAD_LAYOUT, "runtime block: unknown architecture code");
    if (!name_is(img + 16, ARCH_NAMES[arch]))
        FAIL(AFW_BAD_LAYOUT, "runtime block: architecture differs from the header's name");
    memset(used, 0, sizeof used);
    if (arch == AFW_ARCH_MONOLITHIC || arch == AFW_ARCH_VECTORIAL ||
        arch == AFW_ARCH_TINBERGEN) {
        if (coord != 0xFFu)
            FAIL(AFW_BAD_LAYOUT, "runtime block: this architecture has no coordinator");
    } else {
        if (coord >= n_mod)
            FAIL(AFW_BAD_LAYOUT, "runtime block: the coordinator is not a table");
        used[coord] = 1;
    }
    if (arch == AFW_ARCH_MONOLITHIC && L != 1u)
        FAIL(AFW_BAD_LAYOUT, "runtime block: a monolithic layout has one module");
    rt->arch = arch;
    rt->coordinator = coord;
    rt->n_layout = (uint8_t)L;
    rt->reads = 0;
    rt->reads_internal = 0;
    rt->tb.n_centers = 0;
    rt->tb.n_motivations = 0;
    for (k = 0; k < L; k++) {
        const uint8_t *r = b + BLOCK_FIXED + 16u * k;
        afw_layout_module *lm = &rt->layout[k];
        uint32_t n = r[1], j, bits = 0;
        if (r[0] >= n_mod || used[r[0]])
            FAIL(AFW_BAD_LAYOUT, "layout: a table that is not one, or used twice");
        used[r[0]] = 1;
        if (n < 1u || n > AFW_MAX_INPUTS)
            FAIL(AFW_BAD_LAYOUT, "layout: inputs outside 1..7");
        for (j = 0; j < n; j++) {
            uint8_t c = r[2 + 2 * j], w = r[3 + 2 * j];
            if (c >= AFW_N_MODALITIES || w != WIDTHS[c])
                FAIL(AFW_BAD_LAYOUT, "layout: unknown modality or wrong width");
            lm->modality[j] = c;
            lm->width[j] = w;
            bits += w;
            rt->reads |= 1u << c;
        }
        for (j = 2 + 2 * n; j < 16u; j++)
            if (r[j] != 0)
                FAIL(AFW_BAD_LAYOUT, "layout: padding is not zero");
        lm->table = r[0];
        lm->n_inputs = (uint8_t)n;
        lm->bits = (uint8_t)bits;
        if (rt->modules[r[0]].cb != bits || rt->modules[r[0]].ab != 4u)
            FAIL(AFW_BAD_LAYOUT, "layout: a module's condition/action bits do not fit");
    }
    if (arch == AFW_ARCH_TINBERGEN) {
        int r = block_tinbergen(rt, b + params_end(rt, L, n_mod), n_mod, used);
        if (r != AFW_OK)
            return r;
    }
    for (t = 0; t < n_mod; t++)
        if (!used[t])
            FAIL(AFW_BAD_LAYOUT, "a table is neither a layout module nor the coordinator");
    if (coord != 0xFFu) {
        const afw_module *m = &rt->modules[coord];
        unsigned cb = arch == AFW_ARCH_HIERARCHICAL ? 4u * L : L;
        unsigned ab = arch == AFW_ARCH_HIERARCHICAL ? 2u * L : L;
        if (m->cb != cb || m->ab != ab)
            FAIL(AFW_BAD_LAYOUT, "the coordinator's condition/action bits do not fit");
    }
    return AFW_OK;
}

/* 1 when the metadata's text holds "KEY":"NAME" (the compact JSON packing writes), NAME
 * the NUL-padded 16-byte field at name. */
static int meta_has(const uint8_t *meta, uint32_t size, const char *key, const uint8_t *name)
{
    uint8_t pat[48];
    uint32_t n = 0, k, i;
    pat[n++] = '"';
    for (k = 0; key[k]; k++)
        pat[n++] = (uint8_t)key[k];
    pat[n++] = '"';
    pat[n++] = ':';
    pat[n++] = '"';
    for (k = 0; k < 16u && name[k]; k++)
        pat[n++] = name[k];
    pat[n++] = '"';
    for (i = 0; i + n <= size; i++)
        if (meta[i] == '"' && memcmp(meta + i, pat, n) == 0)
            return 1;
    return 0;
}

/* What the controllers' loader refuses of the tables' names (Python: invalid_ruleset): a
 * table the layout does not name. (A changed architecture name is Python's bad_layout:
 * the runtime block it recomputes differs; block_layout checks it.) */
static int names_known(afw_runtime *rt, const uint8_t *img, const uint8_t *b, uint32_t n_mod,
                       const uint8_t *meta, uint32_t meta_size)
{
    uint32_t L = b[6], k, t;
    uint8_t arch = b[4], coord = b[5];
    (void)img;
    if (arch == 0xFFu)
        return AFW_OK;
    for (t = 0; t < n_mod; t++) {
        const uint8_t *name = img + HEADER_SIZE + DESC_SIZE * t;
        int named = 0;
        if (t == coord) {
            named = meta_has(meta, meta_size, "coordinator", name);
        } else if (arch == AFW_ARCH_TINBERGEN) { /* a leaf's or a center's "name" */
            named = meta_has(meta, meta_size, "name", name);
        } else {
            for (k = 0; k < L && k < AFW_MAX_LAYOUT; k++)
                if (b[BLOCK_FIXED + 16u * k] == t)
                    named = 1;
            if (named)
                named = meta_has(meta, meta_size, "name", name);
            else
                named = 1; /* a table of no role: the block checks refuse it */
        }
        if (!named)
            FAIL(AFW_INVALID_RULESET, "modules: a table the layout does not name");
    }
    return AFW_OK;
}

/* A strength table's records (_strength_classifiers, then what from_dict refuses). */
static int strength_records(afw_runtime *rt, const afw_module *m, const table_extra *ex)
{
    uint32_t i, j;
    const uint8_t *p = m->table;
    uint64_t full_a = afw_low_mask(m->ab);
    if (f64_at(ex->params + 8 * S_POP) != (double)m->population ||
        f64_at(ex->params + 8 * S_NCOND) != (double)m->n_cond ||
        f64_at(ex->params + 8 * S_CB) != (double)m->cb ||
        f64_at(ex->params + 8 * S_AB) != (double)m->ab)
        FAIL(AFW_INVALID_RULESET, "strength module: config sizes differ from the table's");
    for (i = 0; i < m->population; i++, p += m->record) {
        uint64_t care, val;
        int extra;
        uint32_t flags = 0, n = m->n_cond;
        const uint8_t *fp = p + n * m->cond_bytes + m->act_bytes;
        for (j = 0; j < n; j++) {
            afw_masks(p + j * m->cond_bytes, m->cond_bytes, m->cb, &care, &val, &extra);
            if (extra || (val & ~care))
                FAIL(AFW_INVALID_RULESET, "strength rule: bad condition masks");
        }
        afw_masks(p + n * m->cond_bytes, m->act_bytes, m->ab, &care, &val, &extra);
        if (extra || (val & ~care))
            FAIL(AFW_INVALID_RULESET, "strength rule: bad action masks");
        for (j = 0; j < m->flag_bytes; j++)
            flags |= (uint32_t)fp[j] << (8u * j);
        if (flags >> (2u * n + 1u))
            FAIL(AFW_INVALID_RULESET, "strength rule: bad flag bits");
        if (!ex->internal_on && (flags >> n) != 0)
            FAIL(AFW_INVALID_RULESET, "strength rule: internal messages are off ('@', '=>')");
        if (!ex->pass_through && care != full_a)
            FAIL(AFW_INVALID_RULESET, "strength rule: pass-through '*' in the action is off");
    }
    return AFW_OK;
}

/* An accuracy table's records (_accuracy_classifiers, then what from_dict refuses). */
static int accuracy_records(afw_runtime *rt, afw_module *m, const table_extra *ex)
{
    uint32_t i, k;
    const uint8_t *p = m->table;
    uint64_t total = 0, size = ex->population_size;
    uint32_t top = (uint32_t)1u << m->ab;
    if (f64_at(ex->params + 8 * A_CB) != (double)m->cb ||
        f64_at(ex->params + 8 * A_AB) != (double)m->ab)
        FAIL(AFW_INVALID_RULESET, "accuracy module: config sizes differ from the table's");
    if (m->n_actions > top)
        FAIL(AFW_INVALID_RULESET, "accuracy module: n_actions above 2**action_bits");
    if (m->n_actions == 0)
        m->n_actions = top;
    if (m->population > size)
        FAIL(AFW_INVALID_RULESET, "accuracy module: more classifiers than population_size");
    for (i = 0; i < m->population; i++, p += m->record) {
        uint64_t care, val;
        int extra;
        uint32_t act = 0;
        const uint8_t *q = p + m->cond_bytes + m->act_bytes;
        uint32_t fit = afw_u32(q + 8), asz = afw_u32(q + 12), num = afw_u32(q + 16);
        afw_masks(p, m->cond_bytes, m->cb, &care, &val, &extra);
        if (extra || (val & ~care))
            FAIL(AFW_INVALID_RULESET, "accuracy rule: bad condition masks");
        for (k = 0; k < m->act_bytes; k++)
            act |= (uint32_t)p[m->cond_bytes + k] << (8u * k);
        if (act >= m->n_actions)
            FAIL(AFW_INVALID_RULESET, "accuracy rule: action not in use");
        {
            const uint8_t *o = m->table;
            uint32_t r;
            for (r = 0; r < i; r++, o += m->record)
                if (memcmp(o, p, (size_t)m->cond_bytes + m->act_bytes) == 0)
                    FAIL(AFW_INVALID_RULESET, "accuracy rule: repeats an earlier rule");
        }
        if (fit > 0x80000000u)
            FAIL(AFW_INVALID_RULESET, "accuracy rule: fitness above 1");
        if (asz < 4096u)
            FAIL(AFW_INVALID_RULESET, "accuracy rule: action-set size below 1");
        if (num < 1u || num > size)
            FAIL(AFW_INVALID_RULESET, "accuracy rule: numerosity outside 1..population_size");
        total += num;
    }
    if (total > size)
        FAIL(AFW_INVALID_RULESET, "accuracy module: numerosities sum above population_size");
    for (i = 0, p = m->table; i < m->population; i++, p += m->record)
        if (afw_u32(p + m->cond_bytes + m->act_bytes + 8) == 0)
            FAIL(AFW_INVALID_RULESET, "accuracy rule: fitness 0 (XCS fitness lies in (0, 1])");
    return AFW_OK;
}

int afw_load(afw_runtime *rt, const uint8_t *img, uint32_t len, uint32_t *detail)
{
    static const uint8_t zeros[4] = {0, 0, 0, 0};
    uint32_t dummy, version, hsize, total, crc, n_mod, meta_size, t, u, B = 0;
    uint64_t tables_end = 0;
    table_extra ex[AFW_MAX_MODULES];
    int r;
    if (!detail)
        detail = &dummy;
    *detail = 0;
    memset(rt, 0, sizeof *rt);
    memset(ex, 0, sizeof ex);
    rt->coordinator = 0xFFu;
    rt->error = "";
    if (!img)
        len = 0;
    if (len < HEADER_SIZE) {
        *detail = len;
        FAIL(AFW_TRUNCATED, "shorter than the 40-byte header");
    }
    if (memcmp(img, "ANRS", 4) != 0)
        FAIL(AFW_BAD_MAGIC, "bad magic: not an animat rule-set binary");
    version = afw_u16(img + 4);
    if (version < 1u || version > AFW_FORMAT_VERSION) {
        *detail = version;
        FAIL(AFW_UNSUPPORTED_VERSION, "not a format version of rule-set binaries");
    }
    hsize = afw_u16(img + 6);
    if (hsize != HEADER_SIZE) {
        *detail = hsize;
        FAIL(AFW_BAD_SIZE, "header size is not 40");
    }
    total = afw_u32(img + 8);
    if (total > len) {
        *detail = len < 0xFFFFu ? len : 0xFFFFu;
        FAIL(AFW_TRUNCATED, "shorter than the header's total size");
    }
    if (total < len) {
        *detail = len < 0xFFFFu ? len : 0xFFFFu;
        FAIL(AFW_BAD_SIZE, "longer than the header's total size");
    }
    crc = afw_crc32(0, img, CRC_OFFSET);
    crc = afw_crc32(crc, zeros, 4);
    crc = afw_crc32(crc, img + CRC_OFFSET + 4, len - CRC_OFFSET - 4);
    if (crc != afw_u32(img + CRC_OFFSET))
        FAIL(AFW_CRC_MISMATCH, "CRC-32 mismatch");
    n_mod = afw_u16(img + 32);
    meta_size = afw_u32(img + 36);
    if (img[34] != 16u || img[35] != 0 || n_mod < 1u)
        FAIL(AFW_BAD_LAYOUT, "bad header fields (modules, fraction bits, flags)");
    if (!text_ok(img + 16))
        FAIL(AFW_BAD_LAYOUT, "architecture name is empty, not NUL-padded or not ASCII");
    if (version == 2u) { /* no runtime block: refused once the header checks pass */
        *detail = version;
        FAIL(AFW_UNSUPPORTED_VERSION, "version 2 carries no runtime block");
    }
    if (version == 1u) {
        /* version 1 (32-byte descriptors, no runtime block): Python's checks of its
         * layout, then refused by version (a valid one loads in Python, not here) */
        r = read_tables_v1(rt, img, len, n_mod, &tables_end);
        memset(rt, 0, sizeof *rt);
        rt->coordinator = 0xFFu;
        if (r != AFW_OK)
            FAIL(r, "version 1: the descriptors do not fit the binary");
        if (tables_end + meta_size != len)
            FAIL(AFW_BAD_LAYOUT, "version 1: the metadata does not end the binary");
        *detail = version;
        FAIL(AFW_UNSUPPORTED_VERSION, "version 1 carries no runtime block");
    }
    if ((r = read_tables(rt, img, len, n_mod, &tables_end)) != AFW_OK)
        return r;
    if ((r = block_size(rt, len, tables_end, meta_size, img, &B)) != AFW_OK)
        return r;
    if (!afw_json_valid(img + (len - meta_size), meta_size, AFW_JSON_MAX_DEPTH))
        FAIL(AFW_INVALID_RULESET, "metadata is not valid JSON (UTF-8, nesting limited)");
    for (t = 0; t < n_mod; t++)
        for (u = 0; u < t; u++)
            if (memcmp(img + HEADER_SIZE + DESC_SIZE * t, img + HEADER_SIZE + DESC_SIZE * u,
                       16) == 0)
                FAIL(AFW_INVALID_RULESET, "module names repeat");
    /* the records, against the runtime block's copy of each config */
    if ((r = block_params(rt, img + tables_end, B, n_mod, ex)) != AFW_OK)
        return r;
    rt->n_tables = (uint8_t)n_mod;
    for (t = 0; t < n_mod; t++) {
        afw_module *m = &rt->modules[t];
        r = m->kind == 0 ? strength_records(rt, m, &ex[t]) : accuracy_records(rt, m, &ex[t]);
        if (r != AFW_OK)
            return r;
    }
    if ((r = names_known(rt, img, img + tables_end, n_mod, img + (len - meta_size),
                         meta_size)) != AFW_OK)
        return r;
    if ((r = block_layout(rt, img, img + tables_end, n_mod)) != AFW_OK)
        return r;
    /* what this build cannot run */
    if (rt->arch == 0xFFu)
        FAIL(AFW_UNSUPPORTED_ARCHITECTURE, "the learners form no architecture");
    for (t = 0; t < n_mod; t++) {
        const afw_module *m = &rt->modules[t];
        if (m->kind == 0 && ex[t].internal_on && ex[t].list_size > (double)AFW_MAX_MESSAGES)
            FAIL(AFW_UNSUPPORTED_ARCHITECTURE,
                 "a strength module's message list exceeds AFW_MAX_MESSAGES (build with a "
                 "larger -DAFW_MAX_MESSAGES)");
        if (m->population > AFW_MAX_CLASSIFIERS)
            FAIL(AFW_UNSUPPORTED_ARCHITECTURE, "a table exceeds AFW_MAX_CLASSIFIERS");
        if (m->kind == AFW_KIND_ACCURACY && m->population > AFW_MAX_PA_SLOTS &&
            m->n_actions > AFW_MAX_PA_SLOTS)
            FAIL(AFW_UNSUPPORTED_ARCHITECTURE, "an accuracy table exceeds AFW_MAX_PA_SLOTS");
    }
    rt->image = img;
    rt->image_len = len;
    rt->loaded = 1;
    rt->error = "";
    rt->learning = 0;
    rt->acted = 0;
    for (t = 0; t < n_mod; t++) {
        rt->modules[t].rules = rt->modules[t].table;
        rt->modules[t].stride = rt->modules[t].record;
    }
    learning_ram(rt);
    afw_seed(rt, 0);
    return AFW_OK;
}

/* Where each strength table's state lives while learning (AFW_LEARNING): its rules and
 * strengths in the shared pools, in table order; and why learning is refused, if it is.
 * The copies are filled by afw_seed (afw_learn.c). */
static void learning_ram(afw_runtime *rt)
{
#if AFW_LEARNING
    unsigned t;
    uint32_t n_cls = 0, n_bytes = 0;
    uint32_t n_x = 0;
    rt->in_ram = 0;
    rt->learn_refusal = NULL;
    for (t = 0; t < rt->n_tables; t++) {
        afw_module *m = &rt->modules[t];
        m->ram_rules = NULL;
        m->strength = NULL;
        m->flags = NULL;
        if (m->x) {
            m->x->xcl = NULL;
            m->x->x_aset = NULL;
        }
        if (m->kind != AFW_KIND_STRENGTH) {
            /* XCS: population_size + 2 slots (covering and the GA's two children add before
             * they delete); covering puts min_actions in every match set */
            uint64_t cap;
            if (!m->x)
                goto too_large;
            cap = m->x->x_N + 2u;
            m->x->x_mna = m->x->x_theta_mna ? m->x->x_theta_mna : m->n_actions;
            if (cap > AFW_LEARN_XCS - n_x || cap > AFW_XCS_MAX_SET ||
                (cap > AFW_MAX_PA_SLOTS && m->n_actions > AFW_MAX_PA_SLOTS))
                goto too_large;
            m->x->x_cap = (uint32_t)cap;
#if AFW_LEARN_XCS > 0
            m->x->xcl = rt->l_xcl + n_x;
            m->x->x_aset = rt->l_xaset + n_x;
#endif
            n_x += (uint32_t)cap;
            continue;
        }
        if (m->population > AFW_LEARN_CLASSIFIERS - n_cls ||
            (uint64_t)m->population * (m->record - 4u) > AFW_LEARN_RULE_BYTES - n_bytes)
            goto too_large;
        m->ram_rules = rt->l_rules + n_bytes;
        m->strength = rt->l_strength + n_cls;
        m->flags = rt->l_flags + n_cls;
        n_cls += m->population;
        n_bytes += m->population * (m->record - 4u);
    }
    rt->in_ram = 1;
    for (t = 0; t < rt->n_tables; t++) {
        const afw_module *m = &rt->modules[t];
        if (m->kind != AFW_KIND_STRENGTH || m->ga_replace == 0u)
            continue;
#if AFW_GA
        {
            uint64_t n_par = (uint64_t)m->ga_replace + (m->ga_replace & 1u);
            uint64_t genes = (uint64_t)m->n_cond * m->cb + m->ab;
            if (n_par > AFW_GA_MAX_PARENTS || (n_par + 1u) * genes > AFW_GA_SCRATCH ||
                m->crowding_factor > 1000u || m->crowding_subpop > 1000u) {
                rt->learn_refusal = "a strength module's GA (ga_replace) exceeds the GA's "
                                    "scratch (build with larger -DAFW_GA_MAX_PARENTS / "
                                    "-DAFW_GA_SCRATCH)";
                return;
            }
        }
#else
        rt->learn_refusal = "a strength module's config has ga_replace > 0 and this build has "
                            "no GA (deploy with --set lcs.ga_replace=0, which disables the "
                            "GA, or build with -DAFW_GA=1)";
        return;
#endif
    }
#if !AFW_GA
    for (t = 0; t < rt->n_tables; t++) {
        const afw_module *m = &rt->modules[t];
        if (m->kind != AFW_KIND_STRENGTH && m->x && m->x->x_thga < 4503599627370496.0) {
            rt->learn_refusal = "an accuracy module's GA can run (theta_ga below 2**52) and this "
                                "build has no GA (deploy with --set lcs.theta_ga=4503599627370496, "
                                "which keeps the GA off, or build with -DAFW_GA=1)";
            return;
        }
    }
#endif
    return;
too_large:
    rt->learn_refusal = "the rule set does not fit the learning RAM (build with larger "
                        "-DAFW_LEARN_CLASSIFIERS / -DAFW_LEARN_RULE_BYTES / -DAFW_LEARN_XCS / "
                        "-DAFW_XCS_MAX_SET)";
    for (t = 0; t < rt->n_tables; t++) { /* frozen from the image, all of it */
        rt->modules[t].ram_rules = NULL;
        rt->modules[t].strength = NULL;
        rt->modules[t].flags = NULL;
        if (rt->modules[t].x) {
            rt->modules[t].x->xcl = NULL;
            rt->modules[t].x->x_aset = NULL;
        }
    }
#else
    (void)rt;
#endif
}

const char *afw_load_error(const afw_runtime *rt) { return rt->error ? rt->error : ""; }

int afw_architecture(const afw_runtime *rt) { return rt->loaded ? (int)rt->arch : -1; }

int afw_n_tables(const afw_runtime *rt) { return rt->loaded ? (int)rt->n_tables : -1; }

const char *afw_table_name(const afw_runtime *rt, unsigned k, char buf[17])
{
    if (!rt->loaded || k >= rt->n_tables)
        return NULL;
    memcpy(buf, rt->image + HEADER_SIZE + DESC_SIZE * k, 16);
    buf[16] = '\0';
    return buf;
}
