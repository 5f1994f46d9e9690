/*
 * animat_fw.h - the onboard rule-set runtime of the animat robot (C99, no heap, no libc
 * beyond <stdint.h>, <stddef.h> and <string.h>).
 *
 * The runtime checks a deployed rule-set binary ("image", format version 3: version 2 of
 * sim2real/packing.py plus the runtime block) and executes it, frozen (learning off) or,
 * built with AFW_LEARNING, learning onboard (both kinds, the strength LCS and XCS:
 * afw_set_learning, afw_reward): it makes bit for bit the decisions (and, learning, the
 * strengths, rules and XCS classifiers) of the Python learners with
 * controllers.onboard_random.OnboardRandom seeded alike (one splitmix64 stream shared by
 * all learners, consumed in call order: the layout's modules in order, then the
 * coordinator or switch; tinbergen: the released higher centers from the top level down,
 * then the stimulated leaves) and controllers.architectures.nearest_direction_exact.
 * Architectures: monolithic, vectorial, hierarchical, switch and tinbergen (a loaded rule
 * set: it does not grow; its motivation, the robot's hunger level, comes in through
 * afw_decide_ext).
 *
 * Usage:
 *     static afw_runtime rt;                       // static storage, no heap
 *     uint32_t detail;
 *     int r = afw_load(&rt, image, image_len, &detail);   // image must stay alive
 *     if (r != AFW_OK) { ... afw_reason_name(r) ... }
 *     afw_seed(&rt, seed);
 *     uint32_t values[AFW_N_MODALITIES] = {0};  // by modality code
 *     values[AFW_MOD_LIGHT] = 0xC; present = 1u << AFW_MOD_LIGHT;
 *     uint8_t motor; afw_decide(&rt, values, present, &motor);
 *
 * Storage is static and sized at compile time (override with -D):
 *   AFW_MAX_CLASSIFIERS  records per module table (default 4096); it also sizes the
 *                        accuracy kind's prediction-array scratch (one slot per distinct
 *                        action of a match set: at most one per classifier) unless
 *   AFW_MAX_PA_SLOTS     sets that apart (an accuracy table whose classifiers or actions
 *                        in use both exceed it is refused, unsupported_architecture).
 *   AFW_JSON_MAX_DEPTH   deepest nesting of objects/arrays the metadata may have (32).
 *   AFW_MAX_MESSAGES     the strength kind's longest message list (message_list_size of a
 *                        module with internal messages; default 8, 1..32): a longer one is
 *                        refused with AFW_UNSUPPORTED_ARCHITECTURE.
 * An image beyond AFW_MAX_CLASSIFIERS is refused with AFW_UNSUPPORTED_ARCHITECTURE (after
 * every check of the image passed); one of more than AFW_MAX_MODULES tables or
 * AFW_MAX_LAYOUT layout modules with AFW_BAD_LAYOUT (tinbergen: leaves + centers <= 9,
 * leaves <= 8, a center's children <= AFW_TB_MAX_CHILDREN, as Python's MAX_CHILDREN).
 * The runtime keeps no copy of the tables: it reads the records in place on every
 * decision.
 *
 * Compile with -ffp-contract=off (no fused multiply-add): the arithmetic follows the
 * Python code's order of operations exactly, in IEEE-754 binary64.
 */
#ifndef ANIMAT_FW_H
#define ANIMAT_FW_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- limits ------------------------------------------------------------------------- */

#define AFW_MAX_MODULES 9 /* tables: 8 modules + a coordinator; tinbergen: leaves + centers */
#ifndef AFW_MAX_CLASSIFIERS
#define AFW_MAX_CLASSIFIERS 4096 /* records per module table */
#endif
#ifndef AFW_MAX_PA_SLOTS
/* the accuracy kind's prediction-array slots (distinct actions of a match set); a
 * strength-only firmware can set 1 to save 20 bytes per classifier of RAM */
#define AFW_MAX_PA_SLOTS AFW_MAX_CLASSIFIERS
#endif
#ifndef AFW_MAX_MESSAGES
/* the strength kind's message list (ClassifierSystem: the detector message and the
 * internal messages posted on the previous cycle): the largest message_list_size of a
 * module whose internal messages are on (1..32; a larger one is refused at load,
 * unsupported_architecture); each of the AFW_MAX_MODULES modules keeps
 * AFW_MAX_MESSAGES - 1 pending messages, 8 bytes each (and 4 more for their posters with
 * AFW_LEARNING); 1 builds a firmware without message lists (no RAM for them) */
#define AFW_MAX_MESSAGES 8
#endif
#if AFW_MAX_MESSAGES < 1 || AFW_MAX_MESSAGES > 32
#error "AFW_MAX_MESSAGES must lie in 1..32"
#endif
#ifndef AFW_JSON_MAX_DEPTH
#define AFW_JSON_MAX_DEPTH 32 /* nesting of the metadata's objects and arrays */
#endif
#define AFW_MAX_LAYOUT 8   /* layout modules */
#define AFW_MAX_INPUTS 7   /* inputs per layout module */
#define AFW_N_MODALITIES 10
#define AFW_FORMAT_VERSION 3
#define AFW_STRENGTH_FIELDS 30 /* fields of a strength module's parameter record */

/* Onboard learning: compiled in with -DAFW_LEARNING=1 (the host build's default; the
 * Cortex-M4 targets build frozen unless DEFS asks for it). The strength kind's RAM (the
 * accuracy kind's: below), shared by every table of a rule set and sized at compile time:
 *   AFW_LEARN_CLASSIFIERS  classifiers of all tables together (a double strength and a
 *                          flag byte each; default AFW_MAX_MODULES * AFW_MAX_CLASSIFIERS)
 *   AFW_LEARN_RULE_BYTES   the rules' bytes of all tables together (each record without
 *                          its Q16.16 strength; default 24 per classifier)
 * A rule set beyond them still runs frozen (from the image); learning is then refused.
 * The GA (ClassifierSystem._ga, crowding included) is a further option, -DAFW_GA=1 (the
 * host build's default; it needs AFW_LEARNING): without it learning is refused for a
 * strength module whose config has ga_replace > 0 (ga_replace = 0 disables the GA). */
#ifndef AFW_LEARNING
#define AFW_LEARNING 0
#endif
#ifndef AFW_GA
#define AFW_GA 0
#endif
#if AFW_GA && !AFW_LEARNING
#error "AFW_GA needs AFW_LEARNING"
#endif
#if AFW_GA
/* the GA's scratch: parents per invocation (ga_replace rounded up to even) and their
 * genomes' symbols (parents x genes bytes); a config beyond them is refused for learning */
#ifndef AFW_GA_MAX_PARENTS
#define AFW_GA_MAX_PARENTS 1024
#endif
#ifndef AFW_GA_SCRATCH
#define AFW_GA_SCRATCH 65536
#endif
#endif
#if AFW_LEARNING
#ifndef AFW_LEARN_CLASSIFIERS
#define AFW_LEARN_CLASSIFIERS (AFW_MAX_MODULES * AFW_MAX_CLASSIFIERS)
#endif
#ifndef AFW_LEARN_RULE_BYTES
#define AFW_LEARN_RULE_BYTES (24 * AFW_LEARN_CLASSIFIERS)
#endif
#endif
#define AFW_ACCURACY_FIELDS 27 /* fields of an accuracy module's parameter record */
#if AFW_LEARNING
/* The accuracy kind learning onboard (XCS, afw_xcs.c), with AFW_LEARNING: its RAM, sized
 * at compile time:
 *   AFW_LEARN_XCS     macro-classifier slots of all accuracy tables together; a table takes
 *                     population_size + 2 (80 bytes each, and 4 for its action set;
 *                     default AFW_MAX_MODULES * (AFW_MAX_CLASSIFIERS + 2))
 *   AFW_XCS_MAX_SET   the largest population_size + 2 of one table (the match set's and
 *                     the previous action set's scratch, 8 bytes a slot; default
 *                     AFW_MAX_CLASSIFIERS + 2)
 *   AFW_XCS_TABLES    accuracy tables (their parameters and state, 272 bytes each on a
 *                     Cortex-M4; default AFW_MAX_MODULES, 0 when AFW_LEARN_XCS is 0)
 * -DAFW_LEARN_XCS=0 is a strength-only learning firmware (no XCS state, no XCS learning
 * code: an accuracy table runs frozen and refuses learning).
 * A rule set beyond them runs frozen (from the image); learning is then refused. The
 * accuracy kind's GA needs AFW_GA too: without it learning is refused for an accuracy
 * module whose GA could run (theta_ga below 2**52; theta_ga = 2**52 = 4503599627370496
 * keeps the GA off for longer than any clock runs). */
#ifndef AFW_LEARN_XCS
#define AFW_LEARN_XCS (AFW_MAX_MODULES * (AFW_MAX_CLASSIFIERS + 2))
#endif
#ifndef AFW_XCS_MAX_SET
#define AFW_XCS_MAX_SET (AFW_LEARN_XCS > 0 ? AFW_MAX_CLASSIFIERS + 2 : 0)
#endif
#ifndef AFW_XCS_TABLES
#define AFW_XCS_TABLES (AFW_LEARN_XCS > 0 ? AFW_MAX_MODULES : 0)
#endif
#endif

/* ---- reason codes (the DBC's deploy reasons) ------------------------------------------ */

#define AFW_OK 0
#define AFW_TRUNCATED 1
#define AFW_BAD_MAGIC 2
#define AFW_UNSUPPORTED_VERSION 3
#define AFW_BAD_SIZE 4
#define AFW_CRC_MISMATCH 5
#define AFW_BAD_LAYOUT 6
#define AFW_INVALID_RULESET 7
#define AFW_UNSUPPORTED_ARCHITECTURE 8

/* ---- modality codes (contract.MODALITY_WIDTHS order) ----------------------------------- */

#define AFW_MOD_US 0           /* 4 bits */
#define AFW_MOD_IR 1           /* 4 */
#define AFW_MOD_TOUCH 2        /* 4 */
#define AFW_MOD_LIGHT 3        /* 4 */
#define AFW_MOD_LIGHT_DIST 4   /* 6 */
#define AFW_MOD_LIGHT_B 5      /* 4 */
#define AFW_MOD_LIGHT_B_DIST 6 /* 6 */
#define AFW_MOD_HEAT 7         /* 4 */
#define AFW_MOD_FOOD 8         /* 4 */
#define AFW_MOD_PREDATOR 9     /* 4 */

/* architecture codes of the runtime block */
#define AFW_ARCH_MONOLITHIC 0
#define AFW_ARCH_VECTORIAL 1
#define AFW_ARCH_HIERARCHICAL 2
#define AFW_ARCH_SWITCH 3
#define AFW_ARCH_TINBERGEN 4 /* instinct centers (controllers/tinbergen.py), afw_tinbergen.c */

/* Internal-state (motivation) messages, afw_decide_ext's internal[] (sim2real.packing
 * INTERNAL_CODES): the robot's hunger level, 1..8 bits wide (sensors.hunger_bits; the
 * width is the rule set's, from its tinbergen section; CycleStatus's HungerLevel). */
#define AFW_N_INTERNAL 1
#define AFW_INT_HUNGER 0
#define AFW_TB_MAX_CHILDREN 8 /* children of a tinbergen center (2 action bits each) */
#define AFW_TB_MAX_SETTLE 20  /* rounds of competition within a cycle (Python's MAX_SETTLE) */

/* learner kinds (descriptor kind byte) */
#define AFW_KIND_STRENGTH 0
#define AFW_KIND_ACCURACY 1

/* afw_decide's results */
#define AFW_DECIDE_OK 0
#define AFW_DECIDE_MISSING 1 /* a modality the rule set reads is not present */
#define AFW_DECIDE_RANGE 2   /* a value does not fit its modality's width */
#define AFW_DECIDE_NOT_LOADED (-1)

/* No proposal from a layout module (afw_last_proposals). */
#define AFW_NO_PROPOSAL 0xFFu

/* ---- the runtime (all state; put it in static storage) --------------------------------- */

/* A tinbergen center above the leaves (the block's tinbergen section). Nodes are numbered
 * leaves first (layout order, 0..L-1), then the centers in layout order (L..). */
typedef struct afw_tb_center {
    uint8_t table;      /* its learner's table index */
    uint8_t level;      /* 2.. (the leaves lie on 1) */
    uint8_t n_children; /* 2..AFW_TB_MAX_CHILDREN */
    uint8_t child[AFW_TB_MAX_CHILDREN]; /* node numbers, earlier than it */
    uint32_t field;     /* bit k: leaf k lies below it (its receptive field, leaf order) */
} afw_tb_center;

/* The tinbergen architecture's parameters and state (AFW_ARCH_TINBERGEN only). At most
 * AFW_MAX_MODULES nodes (leaves + centers: every table is one). */
typedef struct afw_tinbergen {
    uint8_t n_centers, n_motivations, top;
    uint8_t settle; /* rounds of competition within a cycle (0: the previous cycle's) */
    double threshold, hysteresis, inhibition, stimulus_gain, motivation_gain, parent_gain;
    double parent_levels[4];
    afw_tb_center centers[AFW_MAX_MODULES];
    uint8_t level[AFW_MAX_MODULES]; /* by node */
    uint8_t mot_leaf[AFW_MAX_LAYOUT], mot_code[AFW_MAX_LAYOUT], mot_bits[AFW_MAX_LAYOUT];
    /* domains (24 bytes: the RAM of a 16 KiB learning build is tight): a leaf with
     * dom_mask[k] != 0 is stimulated only by the values v of its stimulus field (its first
     * input, at most 4 bits) with bit v set; split_from[k]: the leaf it was split off, in
     * whose place it stands (0xFF: none) */
    uint16_t dom_mask[AFW_MAX_LAYOUT];
    uint8_t split_from[AFW_MAX_LAYOUT];
    /* the previous cycle's activations and releases, by node (a fresh episode: 0) */
    double act[AFW_MAX_MODULES];
    uint8_t rel[AFW_MAX_MODULES];
    /* the last decision: the leaf in control (table index, -1: none), each acted center's
     * proposal (its subtree's move; AFW_NO_PROPOSAL when it did not act), by center */
    int in_control;
    uint8_t center_motor[AFW_MAX_MODULES];
} afw_tinbergen;

#if AFW_LEARNING
/* One macro-classifier of an accuracy table in RAM (controllers/_xcs_kernels.py ci, cf). */
typedef struct afw_xcl {
    uint64_t care, val; /* a message m matches when m & care == val */
    double p, e, f, as; /* prediction, error, fitness, action-set size estimate */
    double k;           /* scratch: accuracy times numerosity (F_K) */
    uint64_t exp, ts;   /* experience, time stamp */
    uint32_t num;       /* numerosity */
    uint16_t act;
    uint8_t spec;       /* specified positions (popcount of care) */
} afw_xcl;
#endif

#if AFW_LEARNING
/* An accuracy learner's XCSConfig and state while it learns (afw_xcs.c). */
typedef struct afw_xcs {
    afw_xcl *xcl;     /* the classifiers in RAM, x_cap slots, x_nmac live (NULL: frozen
                       * from the image) */
    uint32_t *x_aset; /* [A] */
    uint32_t x_cap, x_nmac, x_na, x_mna, x_theta_mna, x_matched, x_action;
    uint64_t x_N, x_nsum, x_time, x_msg, x_thdel, x_thsub, x_nga, x_nsub, x_ndel;
    double x_thga, x_beta, x_invbeta, x_alpha, x_eps0, x_nu, x_gamma, x_chi, x_mu, x_delta;
    double x_phash, x_pexplr, x_pinit, x_einit, x_finit, x_tau, x_racc;
    uint8_t x_roulette, x_two_point, x_gasub, x_assub, x_multi, x_pending, x_explored;
} afw_xcs;
#endif

/* One learner (a table of the image), as the runtime reads it. */
typedef struct afw_module {
    const uint8_t *table; /* its records, inside the image */
    uint32_t population;  /* records */
    uint32_t record;      /* bytes per record */
    uint8_t kind;         /* AFW_KIND_* */
    uint8_t n_cond;       /* strength: conditions per rule (accuracy: 1) */
    uint8_t cb;           /* condition bits */
    uint8_t ab;           /* action bits */
    uint8_t cond_bytes;
    uint8_t act_bytes;
    uint8_t flag_bytes;   /* strength only */
    /* strength parameters */
    uint8_t payment_action_set; /* payment == "action_set" */
    uint8_t roulette;           /* effector_choice == "roulette" */
    /* the message list: slots = message_list_size - 1 with internal messages on (else 0);
     * n_pend internal messages posted on the last step (pend_msg), read after the next
     * detector message */
    uint8_t slots;
    uint8_t n_pend;
    double bid_coefficient;
    double bid_specificity;
    double bid_noise;
    double min_strength;
    double max_strength;
    /* accuracy parameters and state */
    uint32_t n_actions;  /* actions in use (n_actions, or 2**action_bits) */
    uint64_t block_base; /* stream state just before the first uniform of its block */
    uint32_t block_cur;  /* uniforms of the block used */
    uint32_t block_end;  /* uniforms in the block (0: empty) */
    /* the last step */
    double weight;       /* Learner.weight() after its last step */
#if AFW_MAX_MESSAGES > 1
    /* the internal messages posted on the last step, by rank (ClassifierSystem._pend_msgs) */
    uint64_t pend_msg[AFW_MAX_MESSAGES - 1];
#endif
    /* where the rules are read: the image's table (frozen build, or a rule set beyond the
     * learning RAM) or their copy in RAM; `stride` bytes per classifier */
    const uint8_t *rules;
    uint32_t stride;
#if AFW_LEARNING
    /* strength learning parameters (LCSConfig) */
    double bid_tax, life_tax, cover_wildcard, cover_threshold;
    uint8_t env_chain;
    uint32_t ga_replace;
    /* the state in RAM (NULL when the rule set did not fit: frozen from the image) */
    uint8_t *ram_rules;  /* records without their strength, stride bytes each */
    double *strength;    /* ClassifierSystem.strength */
    uint8_t *flags;      /* bit 0: in the last action set (ClassifierSystem._last_as) */
#if AFW_MAX_MESSAGES > 1
    /* the pending messages' posters (ClassifierSystem._pend_posters; -2: replaced since) */
    int32_t pend_poster[AFW_MAX_MESSAGES - 1];
#endif
    uint32_t n_prev;     /* size of the last action set */
    uint32_t n_covered;  /* covering events since afw_seed (diagnostics) */
    /* the GA's parameters and clock (LCSConfig; ClassifierSystem._ga_clock, n_ga) */
    uint32_t ga_period, crowding_factor, crowding_subpop;
    double p_crossover, p_mutation, p_negation, offspring_strength;
    uint8_t pass_through;
    uint32_t ga_clock, n_ga;
    /* accuracy learning: its XCSConfig and state (NULL beyond AFW_XCS_TABLES) */
    struct afw_xcs *x;
#endif
} afw_module;

/* One module of the layout: the table it steps and the inputs it reads, MSB first. */
typedef struct afw_layout_module {
    uint8_t table;    /* index of its table (descriptor order) */
    uint8_t n_inputs; /* 1..AFW_MAX_INPUTS */
    uint8_t bits;     /* sum of its inputs' widths (its condition bits) */
    uint8_t modality[AFW_MAX_INPUTS];
    uint8_t width[AFW_MAX_INPUTS];
} afw_layout_module;

typedef struct afw_runtime {
    const uint8_t *image; /* the loaded image (not copied) */
    uint32_t image_len;
    uint8_t loaded;       /* 1 after a successful afw_load */
    uint8_t arch;         /* AFW_ARCH_* */
    uint8_t coordinator;  /* its table index, 0xFF when none */
    uint8_t n_layout;     /* layout modules */
    uint8_t n_tables;
    uint32_t reads;       /* bit c set when the rule set reads modality c */
    double stay_below;
    double levels[4];     /* hierarchical excitation levels of codes 00, 01, 10, 11 */
    afw_layout_module layout[AFW_MAX_LAYOUT];
    afw_module modules[AFW_MAX_MODULES];
    uint64_t rng_state;   /* the shared splitmix64 stream */
    uint8_t last_motor[AFW_MAX_LAYOUT]; /* the last decision's proposals, by layout module */
    const char *error;    /* after a failed afw_load: the check that failed (static text) */
    /* scratch of the accuracy kind's prediction array: one slot per distinct action of
     * the match set, in order of first appearance */
    uint32_t pa_act[AFW_MAX_PA_SLOTS];
    double pa_val[AFW_MAX_PA_SLOTS];
    double pa_fsum[AFW_MAX_PA_SLOTS];
    uint16_t acted;       /* bit t: table t stepped in the last decision (Decision.acted) */
    uint16_t overruled;   /* bit t: table t acted, its proposal not performed (overruled) */
    uint8_t order[AFW_MAX_MODULES]; /* the tables of Decision.acted, in its order */
    uint8_t n_order;
    uint8_t learning;     /* learning on (afw_set_learning) */
    uint32_t reads_internal; /* bit c set when the rule set reads internal message c */
    afw_tinbergen tb;     /* AFW_ARCH_TINBERGEN's parameters and state */
#if AFW_LEARNING
    uint8_t in_ram;       /* the rule set's state lives in RAM (it fits the pools) */
    const char *learn_refusal; /* why learning is refused for this rule set, or NULL */
    uint64_t l_adv[64];   /* covering's advocated actions (action_bits <= 12): a bitmap */
    double l_strength[AFW_LEARN_CLASSIFIERS];
    uint8_t l_flags[AFW_LEARN_CLASSIFIERS];
    uint8_t l_rules[AFW_LEARN_RULE_BYTES];
#if AFW_LEARN_XCS > 0
    afw_xcs l_xs[AFW_XCS_TABLES];     /* the XCS tables' parameters and state */
    afw_xcl l_xcl[AFW_LEARN_XCS];     /* their classifiers */
    uint32_t l_xaset[AFW_LEARN_XCS];  /* their action sets */
    uint32_t x_m[AFW_XCS_MAX_SET];    /* [M] of the step running */
    uint32_t x_p[AFW_XCS_MAX_SET];    /* [P], the previous [A] (multi-step) */
    uint32_t x_nm, x_np;
#endif
#endif
#if AFW_GA
    uint32_t ga_par[AFW_GA_MAX_PARENTS];    /* parents, then the victims */
    double ga_off[AFW_GA_MAX_PARENTS];      /* offspring strengths */
    uint8_t ga_cross[AFW_GA_MAX_PARENTS];   /* per pair: crossed */
    uint32_t ga_point[AFW_GA_MAX_PARENTS];  /* per pair: the crossing point */
    /* per parent and condition: bit 0 negated, bit 1 reads internal messages ('@') */
    uint8_t ga_neg[8 * AFW_GA_MAX_PARENTS];
    uint8_t ga_tag[AFW_GA_MAX_PARENTS];     /* per parent: an internal classifier ('=>') */
    uint8_t ga_sym[AFW_GA_SCRATCH];         /* symbols 0, 1, 2 (*), parents x genes */
#endif
} afw_runtime;

/* ---- API ------------------------------------------------------------------------------ */

/* sizeof(afw_runtime), for callers (ctypes) that allocate it themselves. */
size_t afw_runtime_size(void);

/* Check an image and prepare the runtime to run it. Returns AFW_OK or the reason code of
 * the first failed check. The checks and their order are sim2real.packing's
 * (unpack_ruleset):
 *   1. the header (check_header): length, magic, version, header size, total size, CRC,
 *      fields; then the architecture name (NUL-padded ASCII). Version 2 is refused here
 *      (AFW_UNSUPPORTED_VERSION: no runtime block); version 1 after Python's checks of its
 *      32-byte descriptors and of the metadata's place (AFW_BAD_LAYOUT where Python says
 *      so, else AFW_UNSUPPORTED_VERSION);
 *   2. the descriptors and tables (_tables, _descriptor): AFW_BAD_LAYOUT;
 *   3. the runtime block's size (_block_size): AFW_BAD_LAYOUT;
 *   4. the metadata: valid UTF-8, syntactically valid JSON (json.loads' grammar), nested at
 *      most AFW_JSON_MAX_DEPTH deep (AFW_INVALID_RULESET); not interpreted;
 *   5. repeated module names (AFW_INVALID_RULESET);
 *   6. the block's parameter records located and read (AFW_BAD_LAYOUT when they cannot
 *      be), then the records against each config (_strength_classifiers,
 *      _accuracy_classifiers) and what the controllers' loader refuses that the binary
 *      can express: pass-through or internal flags where off, a zero fitness, a table
 *      the layout does not name (the name must appear in the metadata as
 *      "name":"NAME", or "coordinator":"NAME" for the coordinator) (AFW_INVALID_RULESET);
 *   7. the rest of the runtime block (Python recomputes it and compares): architecture
 *      code and name, coordinator, layout records, widths, every table used once,
 *      stay_below in [0, 2], levels in [0, 1]; tinbergen's section (its size and counts,
 *      the parameters in Tinbergen's ranges, each center after its children with the
 *      level and receptive field that follow from them and a learner of those widths,
 *      the motivations in leaf order, hunger, 1..8 bits) (AFW_BAD_LAYOUT);
 *   8. what this build cannot run (AFW_UNSUPPORTED_ARCHITECTURE): learners of no
 *      architecture (block code 0xFF), a strength module with internal messages, a table
 *      above AFW_MAX_CLASSIFIERS.
 * *detail (may be NULL) gets a number: the version for AFW_UNSUPPORTED_VERSION, the bytes
 * present (or the header size) for AFW_TRUNCATED and AFW_BAD_SIZE as check_header gives
 * them, else 0. The image must stay alive and unchanged while the runtime is used (the
 * tables are read in place). After a successful afw_load the runtime is seeded with 0.
 * On failure rt->error names the check and the runtime holds no rule set (afw_decide
 * refuses). */
int afw_load(afw_runtime *rt, const uint8_t *image, uint32_t len, uint32_t *detail);
/* After a failed afw_load: the check that failed (rt->error, static text; "" after a
 * successful one). */
const char *afw_load_error(const afw_runtime *rt);

/* Seed the shared generator (splitmix64 state = seed) and reset the per-episode state:
 * every accuracy module's block of uniforms is emptied, the last steps forgotten (as a
 * freshly deployed Python controller). With AFW_LEARNING it is a fresh start of the rule
 * set: the rules and strengths in RAM are the image's again (what was learned is
 * forgotten); the learning flag is kept. */
void afw_seed(afw_runtime *rt, uint64_t seed);

/* One decision. values[c] is modality c's message (c = AFW_MOD_*), present has bit c set
 * when modality c was given. Writes the 4-bit motor message (direction << 1 | move).
 * Returns AFW_DECIDE_OK; AFW_DECIDE_MISSING when a modality the rule set reads is absent,
 * AFW_DECIDE_RANGE when a value read does not fit its width (the first such input in
 * layout order decides which), and then nothing is stepped or drawn and *motor is 0
 * (stay). Returns AFW_DECIDE_NOT_LOADED (-1) when no rule set is loaded. */
int afw_decide(afw_runtime *rt, const uint32_t values[AFW_N_MODALITIES], uint32_t present,
               uint8_t *motor);

/* afw_decide with the robot's internal-state messages too (a tinbergen rule set's
 * motivations): internal[c] is internal message c's value (c = AFW_INT_*; the hunger
 * level), internal_present has bit c set when it was given (internal may be NULL when
 * internal_present is 0). A motivation is checked after every layout input, in the
 * block's order: absent gives AFW_DECIDE_MISSING, a value of more bits than the rule set's
 * motivation has gives AFW_DECIDE_RANGE (Python's _message). afw_decide(...) is
 * afw_decide_ext(..., NULL, 0, motor). */
int afw_decide_ext(afw_runtime *rt, const uint32_t values[AFW_N_MODALITIES], uint32_t present,
                   const uint32_t *internal, uint32_t internal_present, uint8_t *motor);

/* ---- onboard learning (both kinds) ------------------------------------------------------ */

/* Learning on (1) or off (0), as Architecture.learning's setter sets every learner. Turning
 * it on returns AFW_OK, or AFW_UNSUPPORTED_ARCHITECTURE (learning stays off) when this
 * build or rule set cannot learn: built without AFW_LEARNING, a rule set beyond the
 * learning RAM, or, built without AFW_GA, a strength module with ga_replace > 0 or an
 * accuracy module with theta_ga below 2**52; afw_learning_refusal says which. Turning it
 * off always succeeds (and keeps what was learned). Returns AFW_DECIDE_NOT_LOADED (-1)
 * when nothing is loaded. */
int afw_set_learning(afw_runtime *rt, int on);
int afw_learning(const afw_runtime *rt);

/* Why learning is refused for the loaded rule set (static text), or NULL when it can learn. */
const char *afw_learning_refusal(const afw_runtime *rt);

/* The payoff of the decision just made (Architecture.reward with a float): each learner
 * that acted in it (stepped: Decision.acted), in that order, gets Learner.reward(payoff,
 * executed=not overruled): a strength learner always, an XCS unless it was overruled (a
 * switch's module not in control, a tinbergen leaf not released). Ignored while learning
 * is off. Returns AFW_OK, -1 when nothing is loaded. */
int afw_reward(afw_runtime *rt, double payoff);

/* One learner's payoff (Architecture.reward with a mapping, one entry; call them in the
 * mapping's order, an XCS may draw uniforms): table t's learner gets it when it acted in
 * the last decision. Returns AFW_OK, -1 when nothing is loaded or
 * t is out of range. */
int afw_reward_module(afw_runtime *rt, unsigned t, double payoff);

/* End an episode (Architecture.reset), the learners in table order: every learner forgets
 * its last action set (the population is kept; a multi-step XCS first pays a pending one
 * its last reward, XCSClassifierSystem.reset); a tinbergen rule set forgets its centers'
 * activations and releases (Tinbergen.reset_state), in every build. */
void afw_reset(afw_runtime *rt);

/* Table t's strengths in population order (ClassifierSystem.strengths), as doubles, into
 * out[0..n): returns how many were written (min(n, population)), or -1 when t is out of
 * range, nothing is loaded or t is not of the strength kind. Without the state in RAM
 * they are the image's (frozen). */
long afw_strengths(const afw_runtime *rt, unsigned t, double *out, uint32_t n);

/* Table t's rules as they are now (covering and the GA change them), in population order:
 * each strength record of the image without its Q16.16 strength (record - 4 bytes: the
 * conditions, the action, the flags), into out[0..n). Returns the bytes written (whole
 * records only), or -1 as afw_strengths. */
long afw_rules(const afw_runtime *rt, unsigned t, uint8_t *out, uint32_t n);

/* Table t's message list as the next step reads it (strength kind): the internal
 * messages its internal classifiers posted on the last step (ClassifierSystem._pend_msgs,
 * by rank; the detector message comes first in the list, these after it) into msgs[0..n),
 * and their posters (_pend_posters: the classifier's index, -2 when the GA replaced it
 * since; -2 for every one in a build without AFW_LEARNING) into posters (may be NULL).
 * Returns how many are pending (may exceed n; 0 after afw_reset or afw_seed), -1 as
 * afw_strengths. */
long afw_messages(const afw_runtime *rt, unsigned t, uint64_t *msgs, int32_t *posters,
                  uint32_t n);
/* Covering events and GA invocations of table t since afw_seed (0 without learning, or
 * without the GA, in this build); -1 out of range. */
long afw_covered(const afw_runtime *rt, unsigned t);
long afw_ga_runs(const afw_runtime *rt, unsigned t);

/* Table t's accuracy classifiers in population order as they are now (learning changes
 * them; without the state in RAM, the image's): per classifier 4 doubles into nums
 * (prediction, error, fitness, action-set size) and 6 integers into ints (care, value,
 * action, numerosity, experience, time stamp), for at most n classifiers. Returns how
 * many classifiers the table holds (may exceed n), -1 when t is out of range, nothing is
 * loaded or t is not of the accuracy kind. */
long afw_accuracy_table(const afw_runtime *rt, unsigned t, double *nums, uint64_t *ints,
                        uint32_t n);

/* Table t's accuracy learner's counters (with its state in RAM): out[0..9] = time (the GA's
 * clock), the numerosities' sum, covering events, GA invocations, micro-classifiers
 * subsumed, deleted, whether the last step explored, |[M]| of the last step, |[A]|, a
 * multi-step [A] pending. Returns 10, 0 without the state in RAM (out all 0), -1 as
 * afw_accuracy_table. */
long afw_accuracy_stats(const afw_runtime *rt, unsigned t, uint64_t out[10]);

/* "ok", "truncated", ... as the DBC's value table names the reason; "unknown" otherwise. */
const char *afw_reason_name(int reason);

/* The last decision's proposals: motors[k] for layout module k (AFW_NO_PROPOSAL when it
 * did not propose), *n = the layout modules. Returns how many proposed. */
int afw_last_proposals(const afw_runtime *rt, uint8_t motors[AFW_MAX_LAYOUT], uint8_t *n);

/* The last decision's proposals by table index: every layout module's that proposed, and
 * (tinbergen) every center's that acted (its subtree's move); AFW_NO_PROPOSAL elsewhere.
 * Returns how many proposed, -1 when nothing is loaded. */
int afw_last_table_proposals(const afw_runtime *rt, uint8_t motors[AFW_MAX_MODULES]);

/* The tables that stepped in the last decision (Decision.acted): bit t for table t. */
uint32_t afw_last_acted(const afw_runtime *rt);

/* The table index of the module in control in the last decision (tinbergen: the released
 * leaf of the largest activation, Decision.in_control), -1 when none or for the other
 * architectures (not tracked). */
int afw_in_control(const afw_runtime *rt);

/* The shared generator's state (for tests: how many numbers a decision drew). */
uint64_t afw_rng_state(const afw_runtime *rt);

/* Modality c's width in bits (0 for an unknown code) and name ("us", ...; NULL if unknown). */
unsigned afw_modality_width(unsigned code);
const char *afw_modality_name(unsigned code);

/* The architecture of the loaded rule set (AFW_ARCH_*), and the name of a module table
 * (its descriptor's name, NUL-terminated copy into buf of at least 17 bytes); for the
 * host program. Return -1 / NULL when out of range or nothing is loaded. */
int afw_architecture(const afw_runtime *rt);
int afw_n_tables(const afw_runtime *rt);
const char *afw_table_name(const afw_runtime *rt, unsigned k, char buf[17]);

/* The CRC-32 (zlib/IEEE) of a buffer; crc starts at 0. */
uint32_t afw_crc32(uint32_t crc, const uint8_t *data, size_t len);

#ifdef __cplusplus
}
#endif

#endif /* ANIMAT_FW_H */
