"""Oja's rule and the error rule as Lava literals (:func:`literal`, :class:`Rule`), and the threshold of a
neuron with plastic connections onto it (:func:`fit_rules`).

A ``Loihi2FLearningRule`` of the form ``dw = A y0 x1 - B y0 (y1 - 1) w`` acts on the
8-bit integer weight ``W``; with the jump ``w = W 2^e / (beta' vth)`` (``e`` the
connection's weight exponent, ``beta' = (4096 - dv) / 4096``) it is the circuit's spike
form ``dw = eta (x1 - (y1 - 1) w)`` when::

    B = eta_eff 2^5        (the y1 W product is shifted right by 5 bits: eta_eff = m_b 2^(e_b - 5))
    A = eta_eff beta' vth / 2^e

``B`` is the literal nearest ``2^5 eta``; ``A`` a literal too, so ``vth / 2^e = A /
(eta_eff beta')`` fixes the neuron's threshold up to a power of two.  One ``LIF`` process
has one ``vth``; several plastic connections onto it share it, each with its own ``e``,
when their ratios ``A / eta_eff`` agree up to a power of two: the odd parts of ``m_a /
m_b`` must be the same fraction ``rho``.  :func:`fit_rules` picks the ``rho`` that lets
every connection use the most of its 8 bits (``A`` as near as it can get below ``A_top =
255 eta_eff / w_max``, where ``W(w_max)`` is 255), then the largest ``vth`` under its cap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction

WEIGHT_BITS = 8           # Dense weights: 8-bit magnitude (excitatory: 0..255)
MIN_LITERAL_EXP = -7      # Lava refuses a literal m 2^e with e < -7 ...
MAX_LITERAL_EXP = 8       # ... or e > 8
MAX_LITERAL_MANT = 7      # ... or |m| > 7 (an even one it halves first, raising e)
B_SHIFT = 5               # the y1 w product's right shift (7 + 9 + 4 bits into the 15-bit accumulator)
C_SHIFT = 5               # the error rule's y3 w product: the same widths, the same shift


@dataclass(frozen=True)
class Rule:
    """Oja's rule of one plastic connection as a ``Loihi2FLearningRule``."""

    a_mant: int
    a_exp: int
    b_mant: int
    b_exp: int
    x_tau: int            # steps
    y_tau: int
    eta: float            # the circuit's
    eta_eff: float        # what the literal B makes of it
    kind: str = "oja"     # or "error": a Loihi3FLearningRule (:func:`fit_error_rules`)
    teacher_tau: int = 0  # the error rule's teacher trace (steps)
    gain_eff: float = 1.0  # the error rule's A / B
    c_mant: int = 0       # the error rule's decay term C x0 y3 w (0: none) ...
    c_exp: int = 0
    y3: int = 0           # ... y3 the constant its post neuron sends
    decay_eff: float = 0.0  # what C y3 makes of the circuit's decay

    @property
    def dw(self) -> str:
        """The rule as Lava's ``dw`` string."""
        if self.kind == "error":
            decay = f" - {self.c_mant}*2^{self.c_exp} * x0 * y3 * w" if self.c_mant else ""
            return f"{self.a_mant}*2^{self.a_exp} * x0 * y2 - {self.b_mant}*2^{self.b_exp} * x0 * y1{decay}"
        return (f"{self.a_mant}*2^{self.a_exp} * y0 * x1 - "
                f"{self.b_mant}*2^{self.b_exp} * y0 * (y1 - 1) * w")


def literal(value: float) -> tuple[int, int]:
    """``value > 0`` as a Lava literal ``m 2^e`` (``1 <= m <= 7``, ``-7 <= e <= 8``, the
    scaling constants Lava's ``ProductSeries`` accepts unchanged), nearest in ratio;
    refuses a value below half the smallest, ``2^-7``."""
    best = None
    for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1):
        m = int(round(value / 2.0 ** e))
        if 1 <= m <= MAX_LITERAL_MANT:
            err = abs(math.log(m * 2.0 ** e / value))
            if best is None or err < best[0] - 1e-12:
                best = (err, m, e)
    if best is None:
        raise ValueError(f"{value:g} is below Lava's smallest learning-rule literal 2^{MIN_LITERAL_EXP} "
                         f"(Lava refuses a smaller exponent)")
    return best[1], best[2]


def _odd(m: int) -> int:
    while m % 2 == 0:
        m //= 2
    return m


def _a_literals(b_mant: int, a_top: float) -> dict[Fraction, tuple[float, int, int]]:
    """Per class ``rho = odd(m_a) / odd(m_b)``, the largest literal ``A <= a_top`` in it
    (``(value, m, e)``; of equal values the larger mantissa)."""
    best: dict[Fraction, tuple[float, int, int]] = {}
    for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1):
        for m in range(1, MAX_LITERAL_MANT + 1):
            if m * 2.0 ** e <= a_top:
                rho = Fraction(_odd(m), _odd(b_mant))
                best[rho] = max(best.get(rho, (0.0, 0, 0)), (m * 2.0 ** e, m, e))
    return best


def fit_rules(process: str, plastic: list[tuple[str, dict]], beta: float, vth_cap: int,
              dt_s: float) -> tuple[int, dict[str, tuple[int, Rule]]]:
    """The ``vth`` of LIF process ``process`` and, per plastic connection onto it
    (``(name, rule)``, the rule a dict with ``eta``, ``tau_pre_s``, ``tau_post_s``,
    ``w_max``), its weight exponent and :class:`Rule`.

    ``vth = round(A_0 2^e_0 / (eta_eff_0 beta'))`` with the largest ``e_0`` that keeps it
    within ``vth_cap``; connection ``i`` then has ``e_i = e_0 + log2((A_0 / eta_eff_0) /
    (A_i / eta_eff_i))``, an integer by the choice of ``rho``, so every ``A_i`` is exact to
    the rounding of ``vth``.  With one connection this is the largest literal below
    ``A_top``.  Refuses connections that share no ``rho`` (say which and why)."""
    fits = []
    for name, p in plastic:
        b_mant, b_exp = literal(p["eta"] * 2.0 ** B_SHIFT)
        eta_eff = b_mant * 2.0 ** (b_exp - B_SHIFT)
        a_top = ((1 << WEIGHT_BITS) - 1) * eta_eff / p["w_max"]
        cands = _a_literals(b_mant, a_top)
        if not cands:
            raise ValueError(f"plastic connection {name}: no learning-rule literal fits w_max = {p['w_max']} in "
                             f"8-bit weights")
        fits.append((name, p, b_mant, b_exp, eta_eff, a_top, cands))
    common = set.intersection(*(set(f[6]) for f in fits))
    if not common:
        listed = "; ".join(f"{f[0]} (eta {f[1]['eta']:g} -> B = {f[2]}*2^{f[3]}, w_max {f[1]['w_max']:g}: "
                           f"A/B in {sorted(str(r) for r in f[6])} up to powers of two)" for f in fits)
        raise ValueError(f"LIF process {process}: its plastic connections cannot share one vth: Lava gives a LIF "
                         f"process one threshold, and each connection's rule literal A = eta_eff beta' vth / 2^e "
                         f"needs A / eta_eff to be the same up to a power of two, but no literal A under each "
                         f"one's 8-bit w_max gives that: {listed}")
    # the class whose worst-placed connection uses the most of its 8 bits (then the sum)
    rho = max(common, key=lambda r: (min(f[6][r][0] / f[5] for f in fits),
                                     sum(math.log(f[6][r][0] / f[5]) for f in fits), -r))
    chosen = [(f[0], f[1], f[2], f[3], f[4]) + f[6][rho] for f in fits]
    _, _, b_m0, b_e0, eta0, a_val0, a_m0, a_e0 = chosen[0]
    ratio = a_val0 / (eta0 * beta)               # vth / 2^e of the first connection
    e0 = int(math.floor(math.log2(vth_cap / ratio)))
    vth = int(round(ratio * 2.0 ** e0))
    out = {}
    for name, p, b_mant, b_exp, eta_eff, _, a_mant, a_exp in chosen:
        q = Fraction(a_m0 * b_mant, b_m0 * a_mant) * Fraction(2) ** (a_e0 - b_e0 - a_exp + b_exp)
        k = q.numerator.bit_length() - q.denominator.bit_length()
        assert q == Fraction(2) ** k, q              # a power of two, by the choice of rho
        rule = Rule(a_mant=a_mant, a_exp=a_exp, b_mant=b_mant, b_exp=b_exp,
                    x_tau=int(round(p["tau_pre_s"] / dt_s)), y_tau=int(round(p["tau_post_s"] / dt_s)),
                    eta=float(p["eta"]), eta_eff=eta_eff)
        out[name] = (e0 + k, rule)
    return vth, out


def _mantissa_class(value: float) -> float:
    """``value`` divided by the power of two that brings it into [1, 2), rounded: the class
    of values equal up to a power of two."""
    return round(value / 2.0 ** math.floor(math.log2(value)), 9)


def fit_error_rules(process: str, plastic: list[tuple[str, dict]], beta: float, vth_cap: int,
                    dt_s: float) -> tuple[int, dict[str, tuple[int, Rule]]]:
    """The ``vth`` of LIF process ``process`` and, per error-rule connection onto it
    (``(name, rule)``, the rule a dict with ``eta``, ``gain``, ``tau_post_s``,
    ``tau_teacher_s``, ``w_max``), its weight exponent and :class:`Rule`.

    At a pre spike the integer weight moves by ``A y2 - B y1`` (``y2`` the teacher's trace,
    ``y1`` the post trace, in spikes); with ``W = w beta' vth / 2^e`` that is the circuit's
    ``eta (gain r - y)`` when ``B = eta beta' vth / 2^e`` and ``A = gain B``.  ``B`` is the
    largest literal below ``B_top = 255 eta / w_max`` (``W(w_max)`` within 8 bits) whose
    ``B / eta`` is shared, up to a power of two, by every connection onto the process (one
    ``vth``); ``A`` the literal nearest ``gain B``.  Refuses connections that share none."""
    cands = []
    for name, p in plastic:
        b_top = ((1 << WEIGHT_BITS) - 1) * p["eta"] / p["w_max"]
        best: dict[float, tuple[float, int, int]] = {}
        for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1):
            for m in range(1, MAX_LITERAL_MANT + 1):
                if m * 2.0 ** e <= b_top:
                    key = _mantissa_class(m * 2.0 ** e / p["eta"])
                    best[key] = max(best.get(key, (0.0, 0, 0)), (m * 2.0 ** e, m, e))
        if not best:
            raise ValueError(f"plastic connection {name}: no learning-rule literal B = eta beta' vth / 2^e fits "
                             f"eta {p['eta']:g} with w_max {p['w_max']:g} in 8-bit weights")
        cands.append((name, p, b_top, best))
    common = set.intersection(*(set(c[3]) for c in cands))
    if not common:
        listed = ", ".join(f"{c[0]}: eta {c[1]['eta']:g}, w_max {c[1]['w_max']:g}" for c in cands)
        raise ValueError(f"LIF process {process}: its error-rule connections cannot share one vth: each one's "
                         f"literal B over its eta must agree up to a power of two ({listed})")
    key = max(common, key=lambda k: (min(c[3][k][0] / c[2] for c in cands), -k))
    b_val0 = cands[0][3][key][0]
    ratio = b_val0 / (cands[0][1]["eta"] * beta)          # vth / 2^e of the first connection
    e0 = int(math.floor(math.log2(vth_cap / ratio)))
    vth = int(round(ratio * 2.0 ** e0))
    out = {}
    for name, p, _, best in cands:
        b_val, b_mant, b_exp = best[key]
        k = int(round(math.log2((b_val0 / cands[0][1]["eta"]) / (b_val / p["eta"]))))
        a_mant, a_exp = literal(p["gain"] * b_val)
        eta_eff = b_val * 2.0 ** (e0 + k) / (beta * vth)     # B over the weight's scale
        rule = Rule(a_mant=a_mant, a_exp=a_exp, b_mant=b_mant, b_exp=b_exp, x_tau=0,
                    y_tau=int(round(p["tau_post_s"] / dt_s)), eta=float(p["eta"]),
                    eta_eff=eta_eff, kind="error", teacher_tau=int(round(p["tau_teacher_s"] / dt_s)),
                    gain_eff=a_mant * 2.0 ** a_exp / b_val)
        out[name] = (e0 + k, rule)
    _fit_decays(process, plastic, out)
    return vth, out


def decay_literal(value: float, y3: int | None = None) -> tuple[int, int, int]:
    """The error rule's decay per pre spike, ``value = eta decay`` (the integer weight
    moves by ``-value W``), as ``C x0 y3 w``: ``(m, e, y3)`` with ``m 2^e`` a literal and
    ``y3`` (1..127) the constant the post neuron sends, so that ``m y3 2^(e - 5)`` is
    nearest ``value`` (the ``y3 w`` product is shifted right by 5 bits).  A literal alone
    cannot carry it: its smallest, ``2^-7``, would take 0.8% of the weight at every pre
    spike.  ``y3`` given: the nearest with that ``y3`` (one post neuron sends one)."""
    best = None
    for e in range(MIN_LITERAL_EXP, MAX_LITERAL_EXP + 1):
        for m in range(1, MAX_LITERAL_MANT + 1):
            unit = m * 2.0 ** (e - C_SHIFT)
            y = y3 if y3 is not None else min(max(int(round(value / unit)), 1), (1 << 7) - 1)
            err = abs(math.log(y * unit / value))
            if best is None or err < best[0] - 1e-12:
                best = (err, m, e, y)
    return best[1], best[2], best[3]


def _fit_decays(process: str, plastic: list[tuple[str, dict]], out: dict[str, tuple[int, Rule]]) -> None:
    """The decay term of each error-rule connection onto ``process`` (in place): one
    ``y3`` for all (the first's), each its own literal; refuses one more than 8% off (a
    literal's 3-bit mantissa alone is up to 7% off)."""
    y3 = None
    for name, p in plastic:
        value = p["eta"] * p.get("decay", 0.0)
        if value <= 0:
            continue
        m, e, y = decay_literal(value, y3)
        y3 = y
        got = m * y * 2.0 ** (e - C_SHIFT)
        if abs(got / value - 1) > 0.08:
            raise ValueError(f"plastic connection {name}: its decay (eta decay = {value:g} per pre spike) has no "
                             f"learning-rule form C y3 w within 8% with the y3 = {y3} of the other connections "
                             f"onto LIF process {process} (nearest {got:g})")
        exp, rule = out[name]
        out[name] = (exp, replace(rule, c_mant=m, c_exp=e, y3=y, decay_eff=got / p["eta"]))
