"""The LCS hot loop: matching, auction and bucket brigade, in numba and in plain numpy.

Two backends compute exactly the same numbers (bit for bit): ``numba`` (the loops below,
compiled with ``cache=True`` on first use) and ``numpy`` (vectorised equivalents). Every
floating-point expression is written in the same order in both, sums are sequential
(``np.cumsum`` in numpy, a running sum in numba) and ties are broken towards the lower
index, so the two produce the same action sequence and strengths. Randomness never enters
here: the caller draws it from its ``numpy.random.Generator`` and passes it in.

Set ``ANIMAT_NO_NUMBA=1`` in the environment to force the numpy backend everywhere; numba is
imported lazily, the first time a numba backend is asked for, so ``import controllers`` stays
numpy-only.

Array layout (N classifiers, C conditions, M messages on the list):
    care, val: int64 (N, C) condition masks; neg: uint8 (N, C) not-match flags;
    act_care, act_val: int64 (N,) action masks (care bit clear = pass-through);
    internal: uint8 (N,) 1 for an internal classifier; strength, bidf: float64 (N,);
    msgs: int64 (M,); posters: int64 (M,) the posting classifier, ENV (-1) for a detector
    message, GONE (-2) for a poster that has been replaced since.

Parameters packed as ``fp = [bid_coef, bid_tax, life_tax, bid_noise, min_strength,
max_strength, u_roulette]`` and ``ip = [internal_slots, payment (0 winner, 1 action set),
effector (0 max bid, 1 roulette), env_chain, learning, action_mask]``.
"""

from __future__ import annotations

import os

import numpy as np

ENV = -1
GONE = -2

# fp / ip indices
F_BID, F_BIDTAX, F_LIFETAX, F_NOISE, F_MIN, F_MAX, F_U = range(7)
I_SLOTS, I_PAYMENT, I_EFFECTOR, I_CHAIN, I_LEARN, I_AMASK = range(6)


def numba_disabled() -> bool:
    """True when the environment variable ``ANIMAT_NO_NUMBA`` is set to a true value."""
    return os.environ.get("ANIMAT_NO_NUMBA", "").strip().lower() not in ("", "0", "false", "no")


# ----------------------------------------------------------------------------------------
# Loop kernels (compiled by numba; also valid, slow, Python)
# ----------------------------------------------------------------------------------------


def match_loops(care, val, neg, internal, strength, msgs, n_msgs, active, pmsg, stats):
    """Match every classifier against the list.

    Writes the indices of the satisfied classifiers (ascending) to ``active[:n]``, for each the
    list position of the message satisfying its first non-negated condition (or -1) to
    ``pmsg[:n]``, and ``stats = [n_external_active, external_strength_sum, population_sum]``.

    Returns:
        n, the number of satisfied classifiers.
    """
    n_cls, n_cond = care.shape
    n = 0
    n_ext = 0
    ext_sum = 0.0
    pop_sum = 0.0
    for i in range(n_cls):
        pop_sum += strength[i]
        ok = True
        pm = -1
        for j in range(n_cond):
            c = care[i, j]
            v = val[i, j]
            found = -1
            for m in range(n_msgs):
                if (msgs[m] & c) == v:
                    found = m
                    break
            if neg[i, j]:
                if found >= 0:
                    ok = False
                    break
            else:
                if found < 0:
                    ok = False
                    break
                if pm < 0:
                    pm = found
        if ok:
            active[n] = i
            pmsg[n] = pm
            n += 1
            if internal[i] == 0:
                n_ext += 1
                ext_sum += strength[i]
    stats[0] = n_ext
    stats[1] = ext_sum
    stats[2] = pop_sum
    return n


def auction_loops(
    care, val, neg, act_care, act_val, internal, strength, bidf,
    msgs, posters, n_msgs, active, pmsg, n_active, noise, prev_as, n_prev,
    fp, ip, out_as, out_iw, out_imsg, recv, isp, pay, eb, acts, res,
):  # fmt: skip
    """Auction, effector choice, internal winners and (when learning) the bucket brigade.

    Writes ``res = [action or -1, n_action_set, n_internal_winners]``, the action set to
    ``out_as``, internal winners (by rank) and their messages to ``out_iw``/``out_imsg``, and
    updates ``strength`` in place when ``ip[I_LEARN]`` is set.
    """
    n_cls, n_cond = care.shape
    bid_coef = fp[F_BID]
    noise_sd = fp[F_NOISE]
    amask = ip[I_AMASK]
    # bids, noisy bids, proposed actions/messages of the active classifiers
    best = -1
    best_eb = 0.0
    for k in range(n_active):
        i = active[k]
        b = bid_coef * strength[i] * bidf[i]
        if noise_sd > 0.0:
            e = b * (1.0 + noise_sd * noise[k])
        else:
            e = b
        pay[k] = b
        eb[k] = e
        base = 0
        if pmsg[k] >= 0:
            base = msgs[pmsg[k]]
        acts[k] = (act_val[i] | (base & ~act_care[i])) & amask
        if internal[i] == 0 and ip[I_EFFECTOR] == 0:
            if best < 0 or e > best_eb:
                best = k
                best_eb = e
    if ip[I_EFFECTOR] == 1:
        total = 0.0
        for k in range(n_active):
            if internal[active[k]] == 0:
                total += pay[k]
        target = fp[F_U] * total
        run = 0.0
        last = -1
        for k in range(n_active):
            if internal[active[k]] == 0:
                run += pay[k]
                last = k
                if run > target:
                    best = k
                    break
        if best < 0:
            best = last
    action = -1
    n_as = 0
    if best >= 0:
        action = acts[best]
        if ip[I_PAYMENT] == 0:
            out_as[0] = best
            n_as = 1
        else:
            for k in range(n_active):
                if internal[active[k]] == 0 and acts[k] == action:
                    out_as[n_as] = k
                    n_as += 1
    # internal winners: the highest noisy bids among active internal classifiers
    n_iw = 0
    slots = ip[I_SLOTS]
    while n_iw < slots:
        pick = -1
        pick_eb = 0.0
        for k in range(n_active):
            i = active[k]
            if internal[i] == 1:
                taken = False
                for t in range(n_iw):
                    if out_iw[t] == k:
                        taken = True
                        break
                if not taken and (pick < 0 or eb[k] > pick_eb):
                    pick = k
                    pick_eb = eb[k]
        if pick < 0:
            break
        out_iw[n_iw] = pick
        n_iw += 1
    # positions (in `active`) -> classifier indices; messages of internal winners
    for t in range(n_as):
        out_as[t] = active[out_as[t]]
    for t in range(n_iw):
        k = out_iw[t]
        out_imsg[t] = acts[k]
        out_iw[t] = active[k]
    res[0] = action
    res[1] = n_as
    res[2] = n_iw
    if ip[I_LEARN] == 0:
        return
    # bucket brigade: every payer pays its bid to the suppliers of the messages it matched
    for i in range(n_cls):
        recv[i] = 0.0
        isp[i] = 0
    n_pay = n_as + n_iw
    for t in range(n_pay):
        if t < n_as:
            p = out_as[t]
        else:
            p = out_iw[t - n_as]
        isp[p] = 1
        # bid of p (recomputed exactly as above)
        b = bid_coef * strength[p] * bidf[p]
        n_sat = 0
        for m in range(n_msgs):
            for j in range(n_cond):
                if neg[p, j] == 0 and (msgs[m] & care[p, j]) == val[p, j]:
                    n_sat += 1
                    break
        if n_sat == 0:
            continue
        share = b / n_sat
        for m in range(n_msgs):
            sat = False
            for j in range(n_cond):
                if neg[p, j] == 0 and (msgs[m] & care[p, j]) == val[p, j]:
                    sat = True
                    break
            if not sat:
                continue
            q = posters[m]
            if q >= 0:
                recv[q] += share
            elif q == ENV and ip[I_CHAIN] != 0 and n_prev > 0:
                s2 = share / n_prev
                for r in range(n_prev):
                    recv[prev_as[r]] += s2
    # strength update: life tax, bid tax, payments out, receipts in, clip
    life_tax = fp[F_LIFETAX]
    bid_tax = fp[F_BIDTAX]
    lo = fp[F_MIN]
    hi = fp[F_MAX]
    k = 0  # walks the (ascending) active list alongside i
    for i in range(n_cls):
        s = strength[i]
        new = s
        if life_tax > 0.0:
            new = new - life_tax * s
        is_active = False
        if k < n_active and active[k] == i:
            is_active = True
            k += 1
        if bid_tax > 0.0 and is_active:
            new = new - bid_tax * s
        if isp[i]:
            new = new - bid_coef * s * bidf[i]
        new = new + recv[i]
        if new < lo:
            new = lo
        elif new > hi:
            new = hi
        strength[i] = new


# ----------------------------------------------------------------------------------------
# numpy backend: the same computations, vectorised
# ----------------------------------------------------------------------------------------


def _seqsum(x: np.ndarray) -> float:
    """Sequential (left to right) sum, as a running-sum loop computes it."""
    return float(np.cumsum(x)[-1]) if x.size else 0.0


def match_numpy(care, val, neg, internal, strength, msgs, n_msgs, active, pmsg, stats):
    """numpy twin of :func:`match_loops` (same outputs, same return value)."""
    m = msgs[:n_msgs]
    hit = (m[None, None, :] & care[:, :, None]) == val[:, :, None]  # (N, C, M)
    anyhit = hit.any(axis=2)
    negb = neg.astype(bool)
    sat = np.where(negb, ~anyhit, anyhit).all(axis=1)
    idx = np.flatnonzero(sat)
    n = idx.size
    active[:n] = idx
    if n:
        pos = ~negb[idx]  # non-negated conditions of the active ones
        has = pos.any(axis=1)
        jfirst = pos.argmax(axis=1)
        first = hit[idx, jfirst].argmax(axis=1)  # first matching message of that condition
        pmsg[:n] = np.where(has, first, -1)
    ext = idx[internal[idx] == 0]
    stats[0] = ext.size
    stats[1] = _seqsum(strength[ext])
    stats[2] = _seqsum(strength)
    return n


def auction_numpy(
    care, val, neg, act_care, act_val, internal, strength, bidf,
    msgs, posters, n_msgs, active, pmsg, n_active, noise, prev_as, n_prev,
    fp, ip, out_as, out_iw, out_imsg, recv, isp, pay, eb, acts, res,
):  # fmt: skip
    """numpy twin of :func:`auction_loops` (same outputs, same strength updates)."""
    bid_coef = fp[F_BID]
    noise_sd = fp[F_NOISE]
    amask = ip[I_AMASK]
    act = active[:n_active]
    pm = pmsg[:n_active]
    b = bid_coef * strength[act] * bidf[act]
    e = b * (1.0 + noise_sd * noise[:n_active]) if noise_sd > 0.0 else b
    base = np.where(pm >= 0, msgs[np.maximum(pm, 0)], 0)
    a = (act_val[act] | (base & ~act_care[act])) & amask
    is_ext = internal[act] == 0
    ext_pos = np.flatnonzero(is_ext)
    best = -1
    if ext_pos.size:
        if ip[I_EFFECTOR] == 0:
            best = int(ext_pos[np.argmax(e[ext_pos])])
        else:
            cum = np.cumsum(b[ext_pos])
            target = fp[F_U] * cum[-1]
            j = int(np.searchsorted(cum, target, side="right"))
            best = int(ext_pos[min(j, ext_pos.size - 1)])
    action = -1
    n_as = 0
    if best >= 0:
        action = int(a[best])
        if ip[I_PAYMENT] == 0:
            as_pos = np.array([best])
        else:
            as_pos = np.flatnonzero(is_ext & (a == action))
        n_as = as_pos.size
        out_as[:n_as] = act[as_pos]
    int_pos = np.flatnonzero(~is_ext)
    n_iw = 0
    slots = int(ip[I_SLOTS])
    if slots > 0 and int_pos.size:
        order = int_pos[np.argsort(-e[int_pos], kind="stable")][:slots]
        n_iw = order.size
        out_iw[:n_iw] = act[order]
        out_imsg[:n_iw] = a[order]
    res[0] = action
    res[1] = n_as
    res[2] = n_iw
    if ip[I_LEARN] == 0:
        return
    payers = np.concatenate((out_as[:n_as], out_iw[:n_iw]))
    r = np.zeros(strength.shape[0])
    m = msgs[:n_msgs]
    chain = ip[I_CHAIN] != 0 and n_prev > 0
    for p in payers:
        bp = bid_coef * strength[p] * bidf[p]
        ok = ((m[None, :] & care[p][:, None]) == val[p][:, None]) & (neg[p] == 0)[:, None]
        sat = np.flatnonzero(ok.any(axis=0))
        if sat.size == 0:
            continue
        share = bp / sat.size
        for mi in sat:
            q = posters[mi]
            if q >= 0:
                r[q] += share
            elif q == ENV and chain:
                s2 = share / n_prev
                for t in range(n_prev):
                    r[prev_as[t]] += s2
    s = strength
    new = s.copy()
    if fp[F_LIFETAX] > 0.0:
        new = new - fp[F_LIFETAX] * s
    if fp[F_BIDTAX] > 0.0:
        new[act] = new[act] - fp[F_BIDTAX] * s[act]
    if payers.size:
        new[payers] = new[payers] - bid_coef * s[payers] * bidf[payers]
    new = new + r
    np.clip(new, fp[F_MIN], fp[F_MAX], out=strength)


# ----------------------------------------------------------------------------------------
# backend registry (numba imported lazily)
# ----------------------------------------------------------------------------------------

_COMPILED: dict[str, tuple] = {}


def numba_available() -> bool:
    """Whether numba can be imported (and is not disabled by ``ANIMAT_NO_NUMBA``)."""
    if numba_disabled():
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def check_backend(name: str) -> str:
    """``name`` when it is a usable backend: ``"numpy"``, or ``"numba"`` when numba is
    importable and not disabled (checked every time: ``ANIMAT_NO_NUMBA`` may be set later).

    Raises:
        ValueError: For an unknown name, or ``"numba"`` when numba is missing or disabled.
    """
    if name not in ("numba", "numpy"):
        raise ValueError(f"backend must be 'numba' or 'numpy' (or None for auto), got {name!r}")
    if name == "numba" and not numba_available():
        raise ValueError(
            "backend 'numba' asked for, but numba is not importable or ANIMAT_NO_NUMBA is "
            "set; install numba (pip install numba) or use backend='numpy'"
        )
    return name


def get_backend(name: str) -> tuple:
    """Return ``(match, auction)`` for backend ``"numba"`` or ``"numpy"``.

    Raises:
        ValueError: For an unknown name, or ``"numba"`` when numba is missing or disabled.
    """
    if check_backend(name) == "numpy":
        return match_numpy, auction_numpy
    if name not in _COMPILED:
        import numba

        _COMPILED[name] = (
            numba.njit(cache=True, nogil=True)(match_loops),
            numba.njit(cache=True, nogil=True)(auction_loops),
        )
    return _COMPILED[name]


def default_backend() -> str:
    """``"numba"`` when available and not disabled, else ``"numpy"``."""
    return "numba" if numba_available() else "numpy"
