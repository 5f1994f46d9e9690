"""The XCS hot loop: one call per step and one per reward, in numba and in numpy.

Two backends compute exactly the same numbers (bit for bit): ``numba`` (the loop functions
below, compiled with ``cache=True`` on first use) and ``numpy`` (twins that vectorise the
population-wide work: matching, deletion votes, the search for an identical classifier,
and the updates of a set). Every floating-point expression is written in the same order in
both, sums are sequential (``np.cumsum`` in numpy, a running sum in numba), powers are
``pow`` of two floats in both, and ties go to the lower index. The small, branchy parts
(parent selection, crossover, mutation, the subsumption test) are scalar functions shared
by both backends: numba compiles them (``register_jitable``), numpy calls them as Python.

Randomness never originates here. The caller keeps a block of uniforms ``U`` drawn from its
``numpy.random.Generator``; a kernel consumes them from ``iv[I_UCUR]`` on. Before a phase
that draws, it checks that enough are left (a bound computed from the sets' sizes); when
they are not, it records the bound in ``iv[I_NEED]`` and returns :data:`NEED` *before
changing anything that a repeated call would change twice*; the caller refills ``U`` and
calls again. Covering is progress (a repeated call sees the covered classifiers and
covers no more), and the step's clock is committed only at the end, so a repeated call
continues exactly where the first one stopped.

Set ``ANIMAT_NO_NUMBA=1`` to force the numpy backend; numba is imported lazily, the first
time the numba backend is asked for, so ``import controllers`` stays numpy-only.

Array layout (``cap = population_size + 2`` macro-classifier slots; slots
``0..iv[I_NMAC]-1`` are live, a deleted one is replaced by the last, so the order is
insertion order up to those moves):
    ci: int64 (cap, 7) columns ``C_CARE, C_VAL`` (condition: a message m matches when
        ``m & care == val``), ``C_ACT``, ``C_NUM`` (numerosity), ``C_EXP`` (experience),
        ``C_TS`` (time stamp), ``C_SPEC`` (specified positions = popcount of care).
    cf: float64 (cap, 5) columns ``F_P`` (prediction), ``F_E`` (error), ``F_F`` (fitness),
        ``F_AS`` (action-set size estimate), ``F_K`` (scratch: accuracy times numerosity).
    sets: int64 (4, cap) rows ``S_M`` (match set), ``S_A`` (action set), ``S_P`` (the
        previous action set during a multi-step step), ``S_X`` (scratch); their lengths are
        ``iv[I_NM]``, ``iv[I_NA]``, ``iv[I_NP]``. Deletions keep them valid (a removed
        classifier leaves every set, a moved one is renamed).
    iv: int64 config (``I_CB`` .. ``I_MULTI``) and state (``I_LEARN`` ..).
    fv: float64 config (``V_BETA`` .. ``V_TAU``) and state (``V_RACC``).
    pa: float64 (3, 2**action_bits) rows ``P_VAL`` (prediction array, NaN for an action
        absent from [M]), ``P_FSUM`` (fitness sums), ``P_CNT`` (classifiers per action).
    U: float64 uniforms in [0, 1); ``iv[I_UCUR]`` .. ``iv[I_UEND]`` are unused.
"""

from __future__ import annotations

import numpy as np

# the backend switch is the strength kernels' (one environment variable, one numba probe)
from controllers._kernels import check_backend
from controllers._kernels import default_backend as default_backend
from controllers._kernels import numba_available as numba_available

# ci columns
C_CARE, C_VAL, C_ACT, C_NUM, C_EXP, C_TS, C_SPEC = range(7)
N_CI = 7
# cf columns
F_P, F_E, F_F, F_AS, F_K = range(5)
N_CF = 5
# set rows (their lengths are iv[I_NM + row])
S_M, S_A, S_P, S_X = range(4)
N_SETS = 4
# pa rows
P_VAL, P_FSUM, P_CNT = range(3)

# iv: config
I_CB = 0  # condition bits
I_NACT = 1  # actions in use
I_NPA = 2  # prediction-array length (2**action_bits)
I_MNA = 3  # distinct actions covering guarantees
I_N = 4  # population size (micro-classifiers)
I_THGA = 5
I_THDEL = 6
I_THSUB = 7
I_SEL = 8  # 0 tournament, 1 roulette
I_XO = 9  # 0 uniform, 1 two-point
I_GASUB = 10
I_ASSUB = 11
I_MULTI = 12  # gamma > 0
# iv: state
I_LEARN = 13
I_NMAC = 14  # live macro-classifiers
I_NSUM = 15  # sum of numerosities
I_TIME = 16  # learning steps so far
I_NM = 17  # |[M]|  (I_NM + S_A = |[A]|, I_NM + S_P = |[A]-1|)
I_NA = 18
I_NP = 19
I_ACTION = 20  # last action, -1 before the first step
I_EXPLORED = 21
I_MSG = 22  # message of the last step (the situation of [A]), -1 before the first step
I_PENDING = 23  # multi-step: [A] waits for the next step's prediction array
I_UCUR = 24
I_UEND = 25
I_NEED = 26  # uniforms the last NEED return asked for
I_NCOV = 27  # covering classifiers created
I_NGA = 28  # GA invocations
I_NSUB = 29  # micro-classifiers subsumed (GA and action-set subsumption)
I_NDEL = 30  # micro-classifiers deleted
I_MATCHED = 31  # |[M]| when the last action was chosen
N_IV = 32

# fv: config
V_BETA, V_INVBETA, V_ALPHA, V_EPS0, V_NU, V_GAMMA, V_CHI, V_MU = range(8)
V_DELTA, V_PHASH, V_PEXPLR, V_PINIT, V_EINIT, V_FINIT, V_TAU = range(8, 15)
# fv: state
V_RACC = 15  # multi-step: payoff received for the pending [A]
N_FV = 16

#: Kernel return value: refill the uniforms (at least ``iv[I_NEED]``) and call again.
NEED = -1
#: Floor of a fitness per micro-classifier in the deletion vote's division.
TINY = 1e-300


# ----------------------------------------------------------------------------------------
# shared scalar helpers (compiled for numba by register_jitable, plain Python for numpy)
# ----------------------------------------------------------------------------------------


def _draw(U, iv):
    """The next uniform of the block."""
    k = iv[I_UCUR]
    iv[I_UCUR] = k + 1
    return U[k]


def _short(iv, need):
    """Whether fewer than ``need`` uniforms are left; records ``need`` when so."""
    if iv[I_UEND] - iv[I_UCUR] < need:
        iv[I_NEED] = need
        return True
    return False


def _ga_need(iv, n):
    """Uniforms one reinforcement of an ``n``-classifier set may draw (GA included):
    two selections (at most n each), the crossover decision and points, two mutations
    (a draw per position and two for the action) and two deletions."""
    cb = iv[I_CB]
    return 2 * n + 1 + max(cb, 2) + 2 * (cb + 2) + 2


def _popcount(x):
    c = 0
    while x:
        x &= x - 1
        c += 1
    return c


def _more_general(gc, gv, gspec, sc, sv, sspec):
    """Butz & Wilson's IS MORE GENERAL: ``g`` has more ``#`` and agrees wherever it cares."""
    return gspec < sspec and (gc & ~sc) == 0 and (sv & gc) == gv


def _could_subsume(ci, cf, iv, fv, i):
    return ci[i, C_EXP] > iv[I_THSUB] and cf[i, F_E] < fv[V_EPS0]


def _select(ci, cf, sets, iv, fv, U, r):
    """One GA parent from set ``r`` (a population index); draws at most ``|set|`` uniforms.

    Roulette: the first classifier whose running fitness sum exceeds ``u * sum``.
    Tournament (Butz, Sastry & Goldberg 2003): each micro-classifier enters with probability
    tau, so a macro-classifier of numerosity n with ``1 - (1 - tau)**n``; the winner is the
    entrant with the highest fitness per micro-classifier (ties: the first in the set).
    The tournament is drawn conditioned on having an entrant: the first entrant from its
    exact conditional distribution (one uniform), then each later classifier that would
    beat the current best enters with its probability (one uniform each).
    """
    n = iv[I_NM + r]
    if iv[I_SEL] == 1:
        total = 0.0
        for k in range(n):
            total += cf[sets[r, k], F_F]
        point = _draw(U, iv) * total
        acc = 0.0
        for k in range(n):
            i = sets[r, k]
            acc += cf[i, F_F]
            if acc > point:
                return i
        return sets[r, n - 1]
    q = 1.0 - fv[V_TAU]
    none = 1.0
    for k in range(n):
        none = none * q ** float(ci[sets[r, k], C_NUM])
    point = _draw(U, iv) * (1.0 - none)
    none = 1.0
    first = n - 1
    for k in range(n):
        none = none * q ** float(ci[sets[r, k], C_NUM])
        if 1.0 - none > point:
            first = k
            break
    best = sets[r, first]
    bestf = cf[best, F_F] / ci[best, C_NUM]
    for k in range(first + 1, n):
        i = sets[r, k]
        f = cf[i, F_F] / ci[i, C_NUM]
        if f > bestf and _draw(U, iv) < 1.0 - q ** float(ci[i, C_NUM]):
            best = i
            bestf = f
    return best


def _swap_bit(a, b, bit):
    """Exchange one bit between two ints; returns the new pair."""
    x = (a ^ b) & bit
    return a ^ x, b ^ x


def _crossover(c1, v1, c2, v2, iv, fv, U):
    """Crossover of two conditions (positions MSB first); returns them and whether it
    happened. Two-point: cut points ``x, y = floor(u * (L + 1))``, sorted, positions
    ``x..y-1`` exchanged. Uniform: each position exchanged when its uniform < 1/2."""
    if not _draw(U, iv) < fv[V_CHI]:
        return c1, v1, c2, v2, False
    cb = iv[I_CB]
    if iv[I_XO] == 0:
        for j in range(cb):
            if _draw(U, iv) < 0.5:
                bit = 1 << (cb - 1 - j)
                c1, c2 = _swap_bit(c1, c2, bit)
                v1, v2 = _swap_bit(v1, v2, bit)
    else:
        x = min(int(_draw(U, iv) * (cb + 1)), cb)
        y = min(int(_draw(U, iv) * (cb + 1)), cb)
        if x > y:
            x, y = y, x
        for j in range(x, y):
            bit = 1 << (cb - 1 - j)
            c1, c2 = _swap_bit(c1, c2, bit)
            v1, v2 = _swap_bit(v1, v2, bit)
    return c1, v1, c2, v2, True


def _mutate(care, val, act, sigma, iv, fv, U):
    """Niche mutation: each position (MSB first) with probability mu turns ``#`` into the
    bit of ``sigma`` or a 0/1 into ``#``; then with probability mu the action becomes one of
    the other actions in use, uniformly (one uniform for the decision, one for the action)."""
    cb = iv[I_CB]
    mu = fv[V_MU]
    for j in range(cb):
        if _draw(U, iv) < mu:
            bit = 1 << (cb - 1 - j)
            if care & bit:
                care &= ~bit
                val &= ~bit
            else:
                care |= bit
                val |= sigma & bit
    nact = iv[I_NACT]
    if _draw(U, iv) < mu and nact > 1:
        k = min(int(_draw(U, iv) * (nact - 1)), nact - 2)
        act = k if k < act else k + 1
    return care, val, act


def _subsumes(ci, cf, iv, fv, s, care, val, spec, act):
    """Butz & Wilson's DOES SUBSUME of classifier ``s`` over a child."""
    return (
        ci[s, C_ACT] == act
        and _could_subsume(ci, cf, iv, fv, s)
        and _more_general(ci[s, C_CARE], ci[s, C_VAL], ci[s, C_SPEC], care, val, spec)
    )


def _append(ci, cf, iv, care, val, act, p, e, f, a, t):
    """A new macro-classifier of numerosity 1 at the end; returns its index."""
    n = iv[I_NMAC]
    ci[n, C_CARE] = care
    ci[n, C_VAL] = val
    ci[n, C_ACT] = act
    ci[n, C_NUM] = 1
    ci[n, C_EXP] = 0
    ci[n, C_TS] = t
    ci[n, C_SPEC] = _popcount(care)
    cf[n, F_P] = p
    cf[n, F_E] = e
    cf[n, F_F] = f
    cf[n, F_AS] = a
    cf[n, F_K] = 0.0
    iv[I_NMAC] = n + 1
    iv[I_NSUM] += 1
    return n


def _cover_condition(msg, iv, fv, U):
    """A condition matching ``msg``: each position (MSB first) ``#`` with probability p_hash."""
    cb = iv[I_CB]
    care = 0
    for j in range(cb):
        if not _draw(U, iv) < fv[V_PHASH]:
            care |= 1 << (cb - 1 - j)
    return care, msg & care


def _missing_action(pa, iv, U, missing):
    """A uniformly drawn action in use that no classifier of [M] advocates."""
    k = min(int(_draw(U, iv) * missing), missing - 1)
    for a in range(iv[I_NACT]):
        if pa[P_CNT, a] == 0.0:
            if k == 0:
                return a
            k -= 1
    return iv[I_NACT] - 1  # not reached: there are `missing` such actions


def _offspring_params(ci, cf, p1, p2, crossed):
    """Prediction, error, fitness of the two children: the parents' means after crossover,
    else each parent's own; error times 0.25 and fitness (per micro-classifier) times 0.1."""
    f1 = cf[p1, F_F] / ci[p1, C_NUM]
    f2 = cf[p2, F_F] / ci[p2, C_NUM]
    if crossed:
        p = (cf[p1, F_P] + cf[p2, F_P]) / 2.0
        e = 0.25 * ((cf[p1, F_E] + cf[p2, F_E]) / 2.0)
        f = 0.1 * ((f1 + f2) / 2.0)
        return p, e, f, p, e, f
    return cf[p1, F_P], 0.25 * cf[p1, F_E], 0.1 * f1, cf[p2, F_P], 0.25 * cf[p2, F_E], 0.1 * f2


def _choose_action(pa, iv, fv, U, nm, present, learning):
    """The step's action and whether it explored (B&W's action selection).

    Nothing matched (frozen): a uniformly random action in use (one uniform). Learning: one
    uniform u; the step explores when ``u < p_explr`` and then takes a uniformly random
    action among those present in [M] (a second uniform). Otherwise the best action of the
    prediction array; on a tie the one with the larger fitness sum behind it (more, and more
    accurate, evidence: a rarely tried action whose few payoffs happen to equal a proven
    action's does not win), then the lowest action index.
    """
    nact = iv[I_NACT]
    if nm == 0:
        return min(int(_draw(U, iv) * nact), nact - 1), 0
    if learning and _draw(U, iv) < fv[V_PEXPLR]:
        k = min(int(_draw(U, iv) * present), present - 1)
        for a in range(iv[I_NPA]):
            if pa[P_CNT, a] > 0.0:
                if k == 0:
                    return a, 1
                k -= 1
    best = -1
    bestv = 0.0
    bestf = 0.0
    for a in range(iv[I_NPA]):
        if pa[P_CNT, a] > 0.0:
            v = pa[P_VAL, a]
            if best < 0 or v > bestv or (v == bestv and pa[P_FSUM, a] > bestf):
                best = a
                bestv = v
                bestf = pa[P_FSUM, a]
    return best, 0


def _best_value(pa, iv):
    """max(PA) over the actions present (0.0 when none is)."""
    best = -1
    bestv = 0.0
    for a in range(iv[I_NPA]):
        if pa[P_CNT, a] > 0.0 and (best < 0 or pa[P_VAL, a] > bestv):
            best = a
            bestv = pa[P_VAL, a]
    return bestv


def _accuracy(e, fv):
    """Butz & Wilson's kappa: 1 below the error threshold, else ``alpha (e/eps0)^-nu``."""
    if e < fv[V_EPS0]:
        return 1.0
    return fv[V_ALPHA] * (e / fv[V_EPS0]) ** (-fv[V_NU])


def _ga_due(ci, sets, iv, r):
    """Whether the numerosity-weighted mean time stamp of set r is older than theta_ga."""
    n = iv[I_NM + r]
    tsn = 0
    num = 0
    for k in range(n):
        i = sets[r, k]
        tsn += ci[i, C_TS] * ci[i, C_NUM]
        num += ci[i, C_NUM]
    return n > 0 and iv[I_TIME] - float(tsn) / float(num) > iv[I_THGA]


_SHARED = (
    _draw,
    _short,
    _ga_need,
    _popcount,
    _more_general,
    _could_subsume,
    _select,
    _swap_bit,
    _crossover,
    _mutate,
    _subsumes,
    _append,
    _cover_condition,
    _missing_action,
    _offspring_params,
    _choose_action,
    _best_value,
    _accuracy,
    _ga_due,
)


# ----------------------------------------------------------------------------------------
# loop kernels (compiled by numba; also valid, slow, Python)
# ----------------------------------------------------------------------------------------


def _match_loops(ci, sets, iv, msg):
    n = iv[I_NMAC]
    k = 0
    for i in range(n):
        if (msg & ci[i, C_CARE]) == ci[i, C_VAL]:
            sets[S_M, k] = i
            k += 1
    iv[I_NM] = k
    return k


def _count_actions_loops(ci, sets, iv, pa, nm):
    """Classifiers per action in [M] into ``pa[P_CNT]``; returns the distinct actions."""
    for a in range(iv[I_NPA]):
        pa[P_CNT, a] = 0.0
    present = 0
    for k in range(nm):
        a = ci[sets[S_M, k], C_ACT]
        if pa[P_CNT, a] == 0.0:
            present += 1
        pa[P_CNT, a] += 1.0
    return present


def _prediction_array_loops(ci, cf, sets, iv, pa, nm):
    for a in range(iv[I_NPA]):
        pa[P_VAL, a] = 0.0
        pa[P_FSUM, a] = 0.0
    for k in range(nm):
        i = sets[S_M, k]
        a = ci[i, C_ACT]
        pa[P_VAL, a] += cf[i, F_P] * cf[i, F_F]
        pa[P_FSUM, a] += cf[i, F_F]
    for a in range(iv[I_NPA]):
        if pa[P_CNT, a] == 0.0:
            pa[P_VAL, a] = np.nan
        elif pa[P_FSUM, a] != 0.0:
            pa[P_VAL, a] = pa[P_VAL, a] / pa[P_FSUM, a]


def _remove_loops(ci, cf, sets, iv, i):
    """Remove macro-classifier i: the last one moves into its slot; sets follow."""
    last = iv[I_NMAC] - 1
    if i != last:
        for c in range(N_CI):
            ci[i, c] = ci[last, c]
        for c in range(N_CF):
            cf[i, c] = cf[last, c]
    iv[I_NMAC] = last
    for r in range(3):
        n = iv[I_NM + r]
        k = 0
        for j in range(n):
            x = sets[r, j]
            if x == i:
                continue
            if x == last:
                x = i
            sets[r, k] = x
            k += 1
        iv[I_NM + r] = k


def _vote(ci, cf, i, mean, iv, fv):
    num = ci[i, C_NUM]
    v = cf[i, F_AS] * num
    fm = cf[i, F_F] / num
    if ci[i, C_EXP] > iv[I_THDEL] and fm < fv[V_DELTA] * mean:
        v = v * mean / max(fm, TINY)
    return v


def _delete_loops(ci, cf, sets, iv, fv, U):
    """Butz & Wilson's DELETE FROM POPULATION, one micro-classifier (one uniform)."""
    n = iv[I_NMAC]
    fsum = 0.0
    for i in range(n):
        fsum += cf[i, F_F]
    mean = fsum / iv[I_NSUM]
    vsum = 0.0
    for i in range(n):
        vsum += _vote(ci, cf, i, mean, iv, fv)
    point = _draw(U, iv) * vsum
    acc = 0.0
    pick = n - 1
    for i in range(n):
        acc += _vote(ci, cf, i, mean, iv, fv)
        if acc > point:
            pick = i
            break
    if ci[pick, C_NUM] > 1:
        ci[pick, C_NUM] -= 1
    else:
        _remove_loops(ci, cf, sets, iv, pick)
    iv[I_NSUM] -= 1
    iv[I_NDEL] += 1


def _insert_loops(ci, cf, iv, care, val, act, p, e, f, a, t):
    """Butz & Wilson's INSERT IN POPULATION: an identical classifier gains numerosity."""
    for i in range(iv[I_NMAC]):
        if ci[i, C_CARE] == care and ci[i, C_VAL] == val and ci[i, C_ACT] == act:
            ci[i, C_NUM] += 1
            iv[I_NSUM] += 1
            return
    _append(ci, cf, iv, care, val, act, p, e, f, a, t)


def _purge_loops(ci, cf, sets, iv):
    """Remove every classifier of numerosity 0 (highest index first: the last one moved
    into a freed slot has been checked already)."""
    for i in range(iv[I_NMAC] - 1, -1, -1):
        if ci[i, C_NUM] == 0:
            _remove_loops(ci, cf, sets, iv, i)


def _update_set_loops(ci, cf, sets, iv, fv, r, payoff):
    """Experience, error, prediction, action-set size (MAM while exp < 1/beta), then
    fitness from relative accuracy."""
    n = iv[I_NM + r]
    beta = fv[V_BETA]
    nsum = 0
    for k in range(n):
        nsum += ci[sets[r, k], C_NUM]
    for k in range(n):
        i = sets[r, k]
        x = ci[i, C_EXP] + 1
        ci[i, C_EXP] = x
        p = cf[i, F_P]
        if x < fv[V_INVBETA]:
            cf[i, F_E] = cf[i, F_E] + (abs(payoff - p) - cf[i, F_E]) / x
            cf[i, F_P] = p + (payoff - p) / x
            cf[i, F_AS] = cf[i, F_AS] + (nsum - cf[i, F_AS]) / x
        else:
            cf[i, F_E] = cf[i, F_E] + beta * (abs(payoff - p) - cf[i, F_E])
            cf[i, F_P] = p + beta * (payoff - p)
            cf[i, F_AS] = cf[i, F_AS] + beta * (nsum - cf[i, F_AS])
    accsum = 0.0
    for k in range(n):
        i = sets[r, k]
        cf[i, F_K] = _accuracy(cf[i, F_E], fv) * ci[i, C_NUM]
        accsum += cf[i, F_K]
    for k in range(n):
        i = sets[r, k]
        cf[i, F_F] = cf[i, F_F] + beta * (cf[i, F_K] / accsum - cf[i, F_F])


def _as_subsume_loops(ci, cf, sets, iv, fv, r):
    """Butz & Wilson's DO ACTION SET SUBSUMPTION (ties: the first most general in [A])."""
    n = iv[I_NM + r]
    best = -1
    for k in range(n):
        i = sets[r, k]
        if _could_subsume(ci, cf, iv, fv, i) and (best < 0 or ci[i, C_SPEC] < ci[best, C_SPEC]):
            best = i
    if best < 0:
        return
    moved = False
    gc = ci[best, C_CARE]
    gv = ci[best, C_VAL]
    gs = ci[best, C_SPEC]
    for k in range(n):
        i = sets[r, k]
        if _more_general(gc, gv, gs, ci[i, C_CARE], ci[i, C_VAL], ci[i, C_SPEC]):
            ci[best, C_NUM] += ci[i, C_NUM]
            iv[I_NSUB] += ci[i, C_NUM]
            ci[i, C_NUM] = 0
            moved = True
    if moved:
        _purge_loops(ci, cf, sets, iv)


def _ga_loops(ci, cf, sets, iv, fv, U, r, sigma):
    """Butz & Wilson's RUN GA in set r for situation sigma (both children are inserted or
    subsumed before the deletions, so a parent is alive when a child's subsumption is
    tested)."""
    n = iv[I_NM + r]
    t = iv[I_TIME]
    for k in range(n):
        ci[sets[r, k], C_TS] = t
    p1 = _select(ci, cf, sets, iv, fv, U, r)
    p2 = _select(ci, cf, sets, iv, fv, U, r)
    c1, v1, c2, v2, crossed = _crossover(
        ci[p1, C_CARE], ci[p1, C_VAL], ci[p2, C_CARE], ci[p2, C_VAL], iv, fv, U
    )
    q1, e1, f1, q2, e2, f2 = _offspring_params(ci, cf, p1, p2, crossed)
    as1 = cf[p1, F_AS]
    as2 = cf[p2, F_AS]
    c1, v1, a1 = _mutate(c1, v1, ci[p1, C_ACT], sigma, iv, fv, U)
    c2, v2, a2 = _mutate(c2, v2, ci[p2, C_ACT], sigma, iv, fv, U)
    for child in range(2):
        if child == 0:
            c, v, a, q, e, f, s = c1, v1, a1, q1, e1, f1, as1
        else:
            c, v, a, q, e, f, s = c2, v2, a2, q2, e2, f2, as2
        spec = _popcount(c)
        if iv[I_GASUB] and _subsumes(ci, cf, iv, fv, p1, c, v, spec, a):
            ci[p1, C_NUM] += 1
            iv[I_NSUM] += 1
            iv[I_NSUB] += 1
        elif iv[I_GASUB] and _subsumes(ci, cf, iv, fv, p2, c, v, spec, a):
            ci[p2, C_NUM] += 1
            iv[I_NSUM] += 1
            iv[I_NSUB] += 1
        else:
            _insert_loops(ci, cf, iv, c, v, a, q, e, f, s, t)
    while iv[I_NSUM] > iv[I_N]:
        _delete_loops(ci, cf, sets, iv, fv, U)
    iv[I_NGA] += 1


def _reinforce_loops(ci, cf, sets, iv, fv, U, r, payoff, sigma):
    """UPDATE SET, action-set subsumption, and the GA when due."""
    if iv[I_NM + r] == 0:
        return
    _update_set_loops(ci, cf, sets, iv, fv, r, payoff)
    if iv[I_ASSUB]:
        _as_subsume_loops(ci, cf, sets, iv, fv, r)
    if _ga_due(ci, sets, iv, r):
        _ga_loops(ci, cf, sets, iv, fv, U, r, sigma)


def step_loops(ci, cf, sets, iv, fv, pa, U, msg):
    """One step on message ``msg``: [M] with covering, the prediction array, the action,
    [A]; multi-step: the previous [A] is paid ``r + gamma * max PA`` (and its GA runs).

    Returns:
        The action, or :data:`NEED` (refill ``U`` with at least ``iv[I_NEED]`` uniforms and
        call again).
    """
    learning = iv[I_LEARN] != 0
    t = iv[I_TIME] + 1
    while True:
        nm = _match_loops(ci, sets, iv, msg)
        present = _count_actions_loops(ci, sets, iv, pa, nm)
        if not learning or present >= iv[I_MNA]:
            break
        if _short(iv, iv[I_CB] + 2):
            return NEED
        care, val = _cover_condition(msg, iv, fv, U)
        act = _missing_action(pa, iv, U, iv[I_NACT] - present)
        _append(ci, cf, iv, care, val, act, fv[V_PINIT], fv[V_EINIT], fv[V_FINIT], 1.0, t)
        iv[I_NCOV] += 1
        if iv[I_NSUM] > iv[I_N]:
            _delete_loops(ci, cf, sets, iv, fv, U)
    _prediction_array_loops(ci, cf, sets, iv, pa, nm)
    chain = learning and iv[I_MULTI] != 0 and iv[I_PENDING] != 0 and iv[I_NA] > 0
    need = 2 if learning else (1 if nm == 0 else 0)
    if chain:
        need += _ga_need(iv, iv[I_NA])
    if need > 0 and _short(iv, need):
        return NEED
    action, explored = _choose_action(pa, iv, fv, U, nm, present, learning)
    sigma_prev = iv[I_MSG]
    if chain:
        for k in range(iv[I_NA]):
            sets[S_P, k] = sets[S_A, k]
        iv[I_NP] = iv[I_NA]
    na = 0
    for k in range(nm):
        i = sets[S_M, k]
        if ci[i, C_ACT] == action:
            sets[S_A, na] = i
            na += 1
    iv[I_NA] = na
    iv[I_ACTION] = action
    iv[I_EXPLORED] = explored
    iv[I_MSG] = msg
    iv[I_MATCHED] = nm
    if learning:
        iv[I_TIME] = t
        if chain:
            payoff = fv[V_RACC] + fv[V_GAMMA] * _best_value(pa, iv)
            _reinforce_loops(ci, cf, sets, iv, fv, U, S_P, payoff, sigma_prev)
            iv[I_NP] = 0
        if iv[I_MULTI] != 0:
            iv[I_PENDING] = 1
            fv[V_RACC] = 0.0
    else:
        iv[I_PENDING] = 0
    return action


def reward_loops(ci, cf, sets, iv, fv, pa, U, payoff):
    """Reinforce [A] with ``payoff`` (and run its GA when due); nothing while frozen or
    with an empty [A].

    Returns:
        0, or :data:`NEED` (refill and call again; nothing has changed).
    """
    n = iv[I_NA]
    if iv[I_LEARN] == 0 or n == 0:
        return 0
    if _short(iv, _ga_need(iv, n)):
        return NEED
    _reinforce_loops(ci, cf, sets, iv, fv, U, S_A, payoff, iv[I_MSG])
    return 0


# ----------------------------------------------------------------------------------------
# numpy backend: the same computations, population-wide work vectorised
# ----------------------------------------------------------------------------------------


def _seqsum(x: np.ndarray) -> float:
    """Sequential (left to right) sum, as a running-sum loop from 0.0 computes it (the
    ``0.0 +`` gives an all-zero sum the loop's sign)."""
    return 0.0 + float(x.cumsum()[-1]) if x.size else 0.0


def _match_numpy(ci, sets, iv, msg):
    n = iv[I_NMAC]
    idx = np.flatnonzero((ci[:n, C_CARE] & msg) == ci[:n, C_VAL])
    k = idx.size
    sets[S_M, :k] = idx
    iv[I_NM] = k
    return k


def _count_actions_numpy(ci, sets, iv, pa, nm):
    cnt = np.bincount(ci[sets[S_M, :nm], C_ACT], minlength=iv[I_NPA])
    pa[P_CNT] = cnt
    return int(np.count_nonzero(cnt))


def _prediction_array_numpy(ci, cf, sets, iv, pa, nm):
    m = sets[S_M, :nm]
    acts = ci[m, C_ACT]
    f = cf[m, F_F]
    npa = iv[I_NPA]
    # bincount adds the weights in index order into zeros: the loop's running sums
    num = np.bincount(acts, weights=cf[m, F_P] * f, minlength=npa)
    den = np.bincount(acts, weights=f, minlength=npa)
    pa[P_FSUM] = den
    present = pa[P_CNT] != 0.0
    safe = np.where(den != 0.0, den, 1.0)
    pa[P_VAL] = np.where(present, np.where(den != 0.0, num / safe, num), np.nan)


def _remove_numpy(ci, cf, sets, iv, i):
    last = iv[I_NMAC] - 1
    if i != last:
        ci[i] = ci[last]
        cf[i] = cf[last]
    iv[I_NMAC] = last
    for r in range(3):
        n = iv[I_NM + r]
        s = sets[r, :n]
        s = s[s != i]
        s[s == last] = i
        sets[r, : s.size] = s
        iv[I_NM + r] = s.size


def _votes_numpy(ci, cf, iv, fv):
    n = iv[I_NMAC]
    num = ci[:n, C_NUM]
    fit = cf[:n, F_F]
    mean = _seqsum(fit) / iv[I_NSUM]
    v = cf[:n, F_AS] * num
    fm = fit / num
    low = (ci[:n, C_EXP] > iv[I_THDEL]) & (fm < fv[V_DELTA] * mean)
    return np.where(low, v * mean / np.maximum(fm, TINY), v)


def _delete_numpy(ci, cf, sets, iv, fv, U):
    cum = _votes_numpy(ci, cf, iv, fv).cumsum()
    point = _draw(U, iv) * cum[-1]
    pick = min(int(np.searchsorted(cum, point, side="right")), cum.size - 1)
    if ci[pick, C_NUM] > 1:
        ci[pick, C_NUM] -= 1
    else:
        _remove_numpy(ci, cf, sets, iv, pick)
    iv[I_NSUM] -= 1
    iv[I_NDEL] += 1


def _insert_numpy(ci, cf, iv, care, val, act, p, e, f, a, t):
    n = iv[I_NMAC]
    same = np.flatnonzero(
        (ci[:n, C_CARE] == care) & (ci[:n, C_VAL] == val) & (ci[:n, C_ACT] == act)
    )
    if same.size:
        ci[same[0], C_NUM] += 1
        iv[I_NSUM] += 1
    else:
        _append(ci, cf, iv, care, val, act, p, e, f, a, t)


def _purge_numpy(ci, cf, sets, iv):
    for i in np.flatnonzero(ci[: iv[I_NMAC], C_NUM] == 0)[::-1]:
        _remove_numpy(ci, cf, sets, iv, int(i))


def _update_set_numpy(ci, cf, sets, iv, fv, r, payoff):
    idx = sets[r, : iv[I_NM + r]]
    rows = cf[idx]  # one gather and one scatter per array: the set is small
    beta = float(fv[V_BETA])
    num = ci[idx, C_NUM]
    x = ci[idx, C_EXP] + 1
    ci[idx, C_EXP] = x
    p, e, a = rows[:, F_P], rows[:, F_E], rows[:, F_AS]
    nsum = float(num.sum())
    d = np.abs(payoff - p)
    mam = x < fv[V_INVBETA]
    e_new = np.where(mam, e + (d - e) / x, e + beta * (d - e))
    rows[:, F_P] = np.where(mam, p + (payoff - p) / x, p + beta * (payoff - p))
    rows[:, F_AS] = np.where(mam, a + (nsum - a) / x, a + beta * (nsum - a))
    rows[:, F_E] = e_new
    eps0, alpha, nu = float(fv[V_EPS0]), float(fv[V_ALPHA]), float(fv[V_NU])
    kappa = [1.0 if v < eps0 else alpha * (v / eps0) ** -nu for v in e_new.tolist()]
    kn = np.array(kappa) * num
    rows[:, F_K] = kn
    fit = rows[:, F_F]
    rows[:, F_F] = fit + beta * (kn / _seqsum(kn) - fit)
    cf[idx] = rows


def _as_subsume_numpy(ci, cf, sets, iv, fv, r):
    idx = sets[r, : iv[I_NM + r]]
    ok = (ci[idx, C_EXP] > iv[I_THSUB]) & (cf[idx, F_E] < fv[V_EPS0])
    if not ok.any():
        return
    cand = idx[ok]
    best = int(cand[np.argmin(ci[cand, C_SPEC])])  # argmin: the first of the most general
    gc, gv, gs = ci[best, C_CARE], ci[best, C_VAL], ci[best, C_SPEC]
    sc, sv = ci[idx, C_CARE], ci[idx, C_VAL]
    spec = (gs < ci[idx, C_SPEC]) & ((gc & ~sc) == 0) & ((sv & gc) == gv)
    victims = idx[spec]
    if victims.size == 0:
        return
    absorbed = int(ci[victims, C_NUM].sum())
    ci[best, C_NUM] += absorbed
    iv[I_NSUB] += absorbed
    ci[victims, C_NUM] = 0
    _purge_numpy(ci, cf, sets, iv)


def _ga_numpy(ci, cf, sets, iv, fv, U, r, sigma):
    n = iv[I_NM + r]
    t = iv[I_TIME]
    ci[sets[r, :n], C_TS] = t
    p1 = int(_select(ci, cf, sets, iv, fv, U, r))
    p2 = int(_select(ci, cf, sets, iv, fv, U, r))
    c1, v1, c2, v2, crossed = _crossover(
        int(ci[p1, C_CARE]), int(ci[p1, C_VAL]), int(ci[p2, C_CARE]), int(ci[p2, C_VAL]),
        iv, fv, U,
    )  # fmt: skip
    q1, e1, f1, q2, e2, f2 = _offspring_params(ci, cf, p1, p2, crossed)
    as1 = float(cf[p1, F_AS])
    as2 = float(cf[p2, F_AS])
    sigma = int(sigma)
    c1, v1, a1 = _mutate(c1, v1, int(ci[p1, C_ACT]), sigma, iv, fv, U)
    c2, v2, a2 = _mutate(c2, v2, int(ci[p2, C_ACT]), sigma, iv, fv, U)
    for c, v, a, q, e, f, s in ((c1, v1, a1, q1, e1, f1, as1), (c2, v2, a2, q2, e2, f2, as2)):
        spec = c.bit_count()
        if iv[I_GASUB] and _subsumes(ci, cf, iv, fv, p1, c, v, spec, a):
            ci[p1, C_NUM] += 1
            iv[I_NSUM] += 1
            iv[I_NSUB] += 1
        elif iv[I_GASUB] and _subsumes(ci, cf, iv, fv, p2, c, v, spec, a):
            ci[p2, C_NUM] += 1
            iv[I_NSUM] += 1
            iv[I_NSUB] += 1
        else:
            _insert_numpy(ci, cf, iv, c, v, a, q, e, f, s, t)
    while iv[I_NSUM] > iv[I_N]:
        _delete_numpy(ci, cf, sets, iv, fv, U)
    iv[I_NGA] += 1


def _ga_due_numpy(ci, sets, iv, r):
    idx = sets[r, : iv[I_NM + r]]
    num = ci[idx, C_NUM]
    tsn = int((ci[idx, C_TS] * num).sum())  # integer sums: exact in any order
    return idx.size > 0 and iv[I_TIME] - float(tsn) / float(num.sum()) > iv[I_THGA]


def _reinforce_numpy(ci, cf, sets, iv, fv, U, r, payoff, sigma):
    if iv[I_NM + r] == 0:
        return
    _update_set_numpy(ci, cf, sets, iv, fv, r, payoff)
    if iv[I_ASSUB]:
        _as_subsume_numpy(ci, cf, sets, iv, fv, r)
    if _ga_due_numpy(ci, sets, iv, r):
        _ga_numpy(ci, cf, sets, iv, fv, U, r, sigma)


def step_numpy(ci, cf, sets, iv, fv, pa, U, msg):
    """numpy twin of :func:`step_loops` (same outputs, same state changes)."""
    learning = iv[I_LEARN] != 0
    t = int(iv[I_TIME]) + 1
    while True:
        nm = _match_numpy(ci, sets, iv, msg)
        present = _count_actions_numpy(ci, sets, iv, pa, nm)
        if not learning or present >= iv[I_MNA]:
            break
        if _short(iv, iv[I_CB] + 2):
            return NEED
        care, val = _cover_condition(msg, iv, fv, U)
        act = _missing_action(pa, iv, U, int(iv[I_NACT]) - present)
        _append(ci, cf, iv, care, val, act, fv[V_PINIT], fv[V_EINIT], fv[V_FINIT], 1.0, t)
        iv[I_NCOV] += 1
        if iv[I_NSUM] > iv[I_N]:
            _delete_numpy(ci, cf, sets, iv, fv, U)
    _prediction_array_numpy(ci, cf, sets, iv, pa, nm)
    chain = learning and iv[I_MULTI] != 0 and iv[I_PENDING] != 0 and iv[I_NA] > 0
    need = 2 if learning else (1 if nm == 0 else 0)
    if chain:
        need += _ga_need(iv, int(iv[I_NA]))
    if need > 0 and _short(iv, need):
        return NEED
    action, explored = _choose_action(pa, iv, fv, U, nm, present, learning)
    sigma_prev = int(iv[I_MSG])
    if chain:
        na_prev = int(iv[I_NA])
        sets[S_P, :na_prev] = sets[S_A, :na_prev]
        iv[I_NP] = na_prev
    m = sets[S_M, :nm]
    a_set = m[ci[m, C_ACT] == action]
    sets[S_A, : a_set.size] = a_set
    iv[I_NA] = a_set.size
    iv[I_ACTION] = action
    iv[I_EXPLORED] = explored
    iv[I_MSG] = msg
    iv[I_MATCHED] = nm
    if learning:
        iv[I_TIME] = t
        if chain:
            payoff = fv[V_RACC] + fv[V_GAMMA] * _best_value(pa, iv)
            _reinforce_numpy(ci, cf, sets, iv, fv, U, S_P, payoff, sigma_prev)
            iv[I_NP] = 0
        if iv[I_MULTI] != 0:
            iv[I_PENDING] = 1
            fv[V_RACC] = 0.0
    else:
        iv[I_PENDING] = 0
    return int(action)


def reward_numpy(ci, cf, sets, iv, fv, pa, U, payoff):
    """numpy twin of :func:`reward_loops`."""
    n = int(iv[I_NA])
    if iv[I_LEARN] == 0 or n == 0:
        return 0
    if _short(iv, _ga_need(iv, n)):
        return NEED
    _reinforce_numpy(ci, cf, sets, iv, fv, U, S_A, payoff, iv[I_MSG])
    return 0


# ----------------------------------------------------------------------------------------
# backend registry (numba imported lazily)
# ----------------------------------------------------------------------------------------

_COMPILED: dict[str, tuple] = {}


def get_backend(name: str) -> tuple:
    """Return ``(step, reward)`` for backend ``"numba"`` or ``"numpy"``.

    Raises:
        ValueError: For an unknown name, or ``"numba"`` when numba is missing or disabled.
    """
    if check_backend(name) == "numpy":
        return step_numpy, reward_numpy
    if name not in _COMPILED:
        import numba
        from numba.extending import register_jitable

        for fn in _SHARED:
            register_jitable(fn)
        jit = numba.njit(cache=True, nogil=True)
        g = globals()
        for fname in (
            "_match_loops",
            "_count_actions_loops",
            "_prediction_array_loops",
            "_remove_loops",
            "_vote",
            "_delete_loops",
            "_insert_loops",
            "_purge_loops",
            "_update_set_loops",
            "_as_subsume_loops",
            "_ga_loops",
            "_reinforce_loops",
        ):
            register_jitable(g[fname])
        _COMPILED[name] = (jit(step_loops), jit(reward_loops))
    return _COMPILED[name]
