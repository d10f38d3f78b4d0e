"""``exp``, ``expm1`` and ``log`` emitted as straight-line LLVM code, so that LLVM can
vectorise the core's loops over the cars of a batch (a call into libm stops the
vectoriser) and numba has nothing to re-type where they are used.

Accurate to a few units in the last place over the whole double range (tested against
numpy); special values follow IEEE: ``exp(-inf) = 0``, ``exp(+inf) = inf``, ``log(0) =
-inf``, ``log(x < 0) = nan``, NaN in gives NaN out. Subnormal results of ``exp`` are
flushed to 0 and subnormal arguments of ``log`` are not handled (the core never meets
them: its smallest argument is a slip of 1e-9).

Method (Cody and Waite): ``exp(x) = 2^k * exp(r)`` with ``k = round(x/ln 2)``, ``|r| <=
ln(2)/2`` and a degree-13 Taylor polynomial (truncation below 1e-17); ``log(x) = e*ln 2 +
2*atanh(f)`` with ``x = m*2^e``, ``m`` in ``[sqrt(1/2), sqrt(2))``, ``f = (m-1)/(m+1)``
and the odd series of ``atanh`` to ``f^23``. ``2^k``, ``m`` and ``e`` come from the bits.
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
