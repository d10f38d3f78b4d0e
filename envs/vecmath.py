"""``exp``, ``expm1``, ``log``, ``atan``, ``sin`` and ``cos`` emitted as straight-line
LLVM code, so that LLVM can vectorise the core's loops over the cars of a batch (a call
into libm stops the vectoriser) and numba has nothing to re-type where they are used.

Accurate to a few units in the last place (tested against numpy): ``exp``, ``expm1``,
``log`` and ``atan`` over the whole double range, ``sin`` and ``cos`` for ``|x| <
2^50`` (NaN beyond, and for infinities). Special values follow IEEE: ``exp(-inf) = 0``,
``exp(+inf) = inf``, ``log(0) = -inf``, ``log(x < 0) = nan``, ``atan(+-inf) = +-pi/2``,
NaN in gives NaN out. Subnormal results of ``exp`` are flushed to 0 and subnormal
arguments of ``log`` are not handled (the core never meets them: its smallest argument
is a slip of 1e-9).

Method (Cody and Waite): ``exp(x) = 2^k * exp(r)`` with ``k = round(x/ln 2)``, ``|r| <=
ln(2)/2`` and a degree-13 Taylor polynomial (truncation below 1e-17); ``log(x) = e*ln 2 +
2*atanh(f)`` with ``x = m*2^e``, ``m`` in ``[sqrt(1/2), sqrt(2))``, ``f = (m-1)/(m+1)``
and the odd series of ``atanh`` to ``f^23``. ``2^k``, ``m`` and ``e`` come from the bits.
``atan`` and ``sin``/``cos`` use the minimax polynomials of fdlibm (Sun Microsystems,
1993; ``s_atan.c``, ``k_sin.c``, ``k_cos.c``), with branches replaced by selects:
``atan(|x|) = c + atan(t)`` with ``(c, t) = (0, |x|)``, ``(pi/4, (|x| - 1)/(|x| + 1))`` or
``(pi/2, -1/|x|)`` by the range of ``|x|`` (Cephes' three ranges: fewer selects than
fdlibm's five, one division either way, ``|t| <= tan(pi/8)``), and ``sin``/``cos`` of ``x
= k*pi/2 + r`` (``pi/2`` in three parts, fused multiply-adds) from both kernels on ``|r|
<= pi/4``, selected by ``k mod 4``.
The series are evaluated by Estrin's scheme with fused multiply-adds: a single car's
sub-step is a chain of dependent operations, and a Horner polynomial of degree 13 with
separate multiply and add made each ``exp`` about 100 cycles long.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

_D = ir.DoubleType()
_I64 = ir.IntType(64)
_LN2_HI = 0.6931471803691238  # ln 2 split in two: k*_LN2_HI is exact for |k| < 2^20
_LN2_LO = 1.9082149292705877e-10
_LOG2E = 1.4426950408889634
_EXP_MAX = 709.782712893384  # exp overflows above
_EXP_MIN = -708.3964185322641  # below: the result would be subnormal; flushed to 0
_SQRT2 = 1.4142135623730951
_SHIFTER = 6755399441055744.0  # 1.5*2^52: x + _SHIFTER - _SHIFTER rounds x to an integer


def _c(value: float) -> ir.Constant:
    return ir.Constant(_D, value)


def _fma(b: ir.IRBuilder, x, y, z):
    """``x*y + z``, fused where the processor has FMA (``llvm.fmuladd``)."""
    fmuladd = b.module.declare_intrinsic("llvm.fmuladd", [_D], ir.FunctionType(_D, [_D] * 3))
    return b.call(fmuladd, [x, y, z])


def _estrin(b: ir.IRBuilder, x, coefficients):
    """``sum(c_i * x^i)`` for ``coefficients`` from the lowest power up, by Estrin's
    scheme: pairs ``c_2i + c_2i+1*x``, then pairs of those with ``x^2``, ``x^4``, ...
    The dependency chain is ``log2(degree)`` fused steps long instead of ``degree``
    (Horner), which is what a single car's sub-step waits on."""
    terms = [_c(c) for c in coefficients]
    power = x
    while len(terms) > 1:
        pairs = [_fma(b, terms[i + 1], power, terms[i]) for i in range(0, len(terms) - 1, 2)]
        terms = pairs + ([terms[-1]] if len(terms) % 2 else [])
        power = b.fmul(power, power)
    return terms[0]


def _emit_expm1_series(b: ir.IRBuilder, r):
    """``exp(r) - 1`` for ``|r| <= ln(2)/2``: ``r + r^2*(1/2 + r/6 + ... + r^11/13!)``."""
    p = _estrin(b, r, [1.0 / math.factorial(n) for n in range(2, 14)])
    return _fma(b, b.fmul(r, r), p, r)


def _emit_exp_parts(b: ir.IRBuilder, x):
    """``(above, below, scale, top, expm1(r))`` with ``e^x = 2^k*(1 + expm1(r))`` and
    ``2^k = scale*(2 if top else 1)``."""
    above = b.fcmp_ordered(">", x, _c(_EXP_MAX))
    below = b.fcmp_ordered("<", x, _c(_EXP_MIN))
    xc = b.select(above, _c(_EXP_MAX), b.select(below, _c(_EXP_MIN), x))  # NaN passes
    # k = round(x/ln 2): adding 1.5*2^52 rounds to an integer (one fused step, no floor)
    k = b.fsub(_fma(b, xc, _c(_LOG2E), _c(_SHIFTER)), _c(_SHIFTER))
    minus_k = b.fneg(k)
    r = _fma(b, minus_k, _c(_LN2_LO), _fma(b, minus_k, _c(_LN2_HI), xc))
    top = b.fcmp_ordered(">", k, _c(0.0))  # 2^k as 2^(k-1)*2 there: k = 1024 stays finite
    ki = b.fptosi(b.select(top, b.fsub(k, _c(1.0)), k), _I64)
    scale = b.bitcast(b.shl(b.add(ki, ir.Constant(_I64, 1023)), ir.Constant(_I64, 52)), _D)
    scale = b.select(b.fcmp_unordered("uno", x, x), x, scale)
    return above, below, scale, top, _emit_expm1_series(b, r)


def _emit_exp(b: ir.IRBuilder, x):
    above, below, scale, top, em = _emit_exp_parts(b, x)
    y = b.fmul(_fma(b, em, scale, scale), b.select(top, _c(2.0), _c(1.0)))  # (1 + em)*2^k
    return b.select(above, _c(math.inf), b.select(below, _c(0.0), y))


def _emit_log(b: ir.IRBuilder, x):
    bits = b.bitcast(x, _I64)
    e = b.sub(
        b.lshr(b.and_(bits, ir.Constant(_I64, 0x7FF0000000000000)), ir.Constant(_I64, 52)),
        ir.Constant(_I64, 1023),
    )
    mantissa = b.and_(bits, ir.Constant(_I64, 0x000FFFFFFFFFFFFF))
    m = b.bitcast(b.or_(mantissa, ir.Constant(_I64, 0x3FF0000000000000)), _D)  # in [1, 2)
    high = b.fcmp_ordered(">", m, _c(_SQRT2))
    m = b.select(high, b.fmul(m, _c(0.5)), m)
    ef = b.sitofp(b.select(high, b.add(e, ir.Constant(_I64, 1)), e), _D)
    f = b.fdiv(b.fsub(m, _c(1.0)), b.fadd(m, _c(1.0)))
    f2 = b.fmul(f, f)
    p = _estrin(b, f2, [2.0 / n for n in range(3, 24, 2)])
    tail = _fma(b, b.fmul(f, f2), p, b.fmul(ef, _c(_LN2_LO)))
    y = b.fadd(b.fmul(ef, _c(_LN2_HI)), b.fadd(b.fmul(_c(2.0), f), tail))
    y = b.select(b.fcmp_ordered("==", x, _c(0.0)), _c(-math.inf), y)
    y = b.select(b.fcmp_ordered("<", x, _c(0.0)), _c(math.nan), y)
    passes = b.or_(b.fcmp_ordered("==", x, _c(math.inf)), b.fcmp_unordered("uno", x, x))
    return b.select(passes, x, y)


def _emit_expm1(b: ir.IRBuilder, x):
    """``2^k*expm1(r) + (2^k - 1)``: the series alone where ``k = 0`` (``|x| <= ln(2)/2``),
    so one series serves both ranges."""
    above, below, scale, top, em = _emit_exp_parts(b, x)
    # (scale*em + scale - c)*f with f*scale = 2^k and c*f = 1: finite up to k = 1024
    offset = b.fsub(scale, b.select(top, _c(0.5), _c(1.0)))
    y = b.fmul(_fma(b, scale, em, offset), b.select(top, _c(2.0), _c(1.0)))
    return b.select(above, _c(math.inf), b.select(below, _c(-1.0), y))


# atan's reduction: t = |x| up to tan(pi/8), (|x| - 1)/(|x| + 1) up to tan(3*pi/8), -1/|x|
# beyond, and atan(|x|) = c + atan(t) with c = 0, pi/4, pi/2 (each in two parts).
_TAN_PI_8 = 0.41421356237309503
_TAN_3PI_8 = 2.414213562373095
_PI_4 = (7.85398163397448278999e-01, 3.06161699786838301793e-17)
_PI_2 = (1.57079632679489655800e00, 6.12323399573676603587e-17)
_ATAN_POLY = (
    3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
    -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
    6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
    -3.65315727442169155270e-02, 1.62858201153657823623e-02,
)
_SIN_POLY = (
    -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
    2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10,
)
_COS_POLY = (
    4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
    -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11,
)
_PIO2 = (1.5707963267948966, 6.123233995736766e-17, -1.4973849048591698e-33)  # pi/2 in 3
_TWO_OVER_PI = 0.6366197723675814
_TRIG_MAX = 2.0**50  # |x| beyond: NaN (k*pi/2 no longer exact enough)


def _unary_intrinsic(b: ir.IRBuilder, name: str, x):
    fn = b.module.declare_intrinsic(name, [_D], ir.FunctionType(_D, [_D]))
    return b.call(fn, [x])


def _emit_atan(b: ir.IRBuilder, x):
    a = _unary_intrinsic(b, "llvm.fabs", x)
    low = b.fcmp_ordered("<=", a, _c(_TAN_PI_8))
    high = b.fcmp_unordered(">", a, _c(_TAN_3PI_8))  # NaN goes here: -1/NaN
    num = b.select(low, a, b.select(high, _c(-1.0), b.fsub(a, _c(1.0))))
    den = b.select(low, _c(1.0), b.select(high, a, b.fadd(a, _c(1.0))))
    hi = b.select(low, _c(0.0), b.select(high, _c(_PI_2[0]), _c(_PI_4[0])))
    lo = b.select(low, _c(0.0), b.select(high, _c(_PI_2[1]), _c(_PI_4[1])))
    t = b.fdiv(num, den)  # |t| <= tan(pi/8), inside fdlibm's 7/16
    z = b.fmul(t, t)
    u = _fma(b, b.fmul(t, z), _estrin(b, z, _ATAN_POLY), b.fneg(lo))
    y = b.fsub(hi, b.fsub(u, t))  # c + atan(t), as fdlibm: hi - ((t*z*P(z) - lo) - t)
    fn = b.module.declare_intrinsic("llvm.copysign", [_D], ir.FunctionType(_D, [_D, _D]))
    return b.call(fn, [y, x])


def _emit_sincos(b: ir.IRBuilder, x):
    """``(sin(x), cos(x))`` from one reduction and both kernels (LLVM merges the shared
    work where a function uses both)."""
    a = _unary_intrinsic(b, "llvm.fabs", x)
    ok = b.fcmp_ordered("<", a, _c(_TRIG_MAX))  # False for NaN and infinities
    xc = b.select(ok, x, _c(0.0))
    k = b.fsub(_fma(b, xc, _c(_TWO_OVER_PI), _c(_SHIFTER)), _c(_SHIFTER))  # round(x*2/pi)
    minus_k = b.fneg(k)
    r = _fma(b, minus_k, _c(_PIO2[0]), xc)  # exact: both are multiples of 2^-52 or finer
    r = _fma(b, minus_k, _c(_PIO2[1]), r)
    r = _fma(b, minus_k, _c(_PIO2[2]), r)
    z = b.fmul(r, r)
    sin_r = _fma(b, b.fmul(r, z), _estrin(b, z, _SIN_POLY), r)
    half_z = b.fmul(z, _c(0.5))
    w = b.fsub(_c(1.0), half_z)
    tail = _fma(b, b.fmul(z, z), _estrin(b, z, _COS_POLY), b.fsub(b.fsub(_c(1.0), w), half_z))
    cos_r = b.fadd(w, tail)  # 1 - z/2 + z^2*C(z), the rounding of 1 - z/2 carried in tail
    q = b.fptosi(k, _I64)
    odd = b.icmp_signed("!=", b.and_(q, ir.Constant(_I64, 1)), ir.Constant(_I64, 0))
    sin_neg = b.icmp_signed("!=", b.and_(q, ir.Constant(_I64, 2)), ir.Constant(_I64, 0))
    q1 = b.add(q, ir.Constant(_I64, 1))
    cos_neg = b.icmp_signed("!=", b.and_(q1, ir.Constant(_I64, 2)), ir.Constant(_I64, 0))
    sin_x = b.select(odd, cos_r, sin_r)
    cos_x = b.select(odd, sin_r, cos_r)
    sin_x = b.select(sin_neg, b.fneg(sin_x), sin_x)
    cos_x = b.select(cos_neg, b.fneg(cos_x), cos_x)
    sin_x = b.select(b.fcmp_ordered("==", x, _c(0.0)), x, sin_x)  # sin(-0) = -0
    nan = _c(math.nan)
    return b.select(ok, sin_x, nan), b.select(ok, cos_x, nan)


def _emit_sin(b: ir.IRBuilder, x):
    return _emit_sincos(b, x)[0]


def _emit_cos(b: ir.IRBuilder, x):
    return _emit_sincos(b, x)[1]


def _unary(emit):
    def typer(typingctx, x):
        def codegen(context, builder, signature, args):
            return emit(builder, args[0])

        return types.float64(types.float64), codegen

    typer.__name__ = emit.__name__.replace("_emit_", "v")
    return intrinsic(typer)


vexp = _unary(_emit_exp)
vexp.__doc__ = "``e^x`` (float64, compiled code only)."
vexpm1 = _unary(_emit_expm1)
vexpm1.__doc__ = "``e^x - 1`` without cancellation for small ``x`` (compiled code only)."
vlog = _unary(_emit_log)
vlog.__doc__ = "Natural logarithm (compiled code only)."
vatan = _unary(_emit_atan)
vatan.__doc__ = "Arctangent in (-pi/2, pi/2) (compiled code only)."
vsin = _unary(_emit_sin)
vsin.__doc__ = "Sine, for ``|x| < 2^50`` (NaN beyond; compiled code only)."
vcos = _unary(_emit_cos)
vcos.__doc__ = "Cosine, for ``|x| < 2^50`` (NaN beyond; compiled code only)."
