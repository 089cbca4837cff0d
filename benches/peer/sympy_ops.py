#!/usr/bin/env python3
"""Peer comparison: operation counts of flebot's generated code against SymPy's CSE.

The same quantities that `codegen/src/derive.rs` derives (p, J, M, K22, g, h, dU/dq, the
potentials, the body positions and the fused per-tick `control_terms`) are built here
independently in SymPy from the same spec TOML, with every parameter folded to its numeric
value (flebot's "folded" mode) and with plain construction and `sympy.diff` only: no
simplify, expand or trigsimp. Each generated function's expressions go through one
`sympy.cse(..., optimizations='basic')` call, and the result (replacements plus reduced
expressions) is counted with flebot's rules (`Graph::op_count_nodes` in codegen/src/ir.rs:
the code is binary operations) mapped onto SymPy's n-ary trees. flebot's own counts come from
`cargo run --release -q -- codegen --stats --spec SPEC` (the "folded" column).

    python3 benches/peer/sympy_ops.py [--spec models/flebot2.toml] [--json out.json] [--check]
    python3 benches/peer/sympy_ops.py --selftest

`--check` evaluates the SymPy build (its CSE output, i.e. exactly what was counted) at one
configuration and compares it with `flebot eval --json` (p, J, M, K22, g, h, R, K1, K2, ...).
Not run in CI; see README.md next to this file.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import sympy as sp
from sympy.core.cache import clear_cache

REPO = Path(__file__).resolve().parents[2]

# The generated functions compared, in the order of the table.
FUNCTIONS = [
    "tip_position",
    "jacobians",
    "mass_matrix",
    "stiffness",
    "gravity",
    "coriolis",
    "elastic_force",
    "potential",
    "body_positions",
    "control_terms",
]

# Relative size below which an LDLᵀ pivot counts as zero (codegen/src/linalg.rs PIVOT_TOL).
PIVOT_TOL = 1e-12

ZERO = sp.S.Zero


# ---------------------------------------------------------------------------------------------
# Expression parser: the spec grammar (model-spec/src/expr.rs), straight to SymPy.
# ---------------------------------------------------------------------------------------------

_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>[-+*/(),\[\]]))"
)

_FUNCS = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "sqrt": sp.sqrt, "exp": sp.exp, "ln": sp.log}


class ParseError(ValueError):
    pass


class ExprParser:
    """Recursive descent over the spec's expression grammar:

        expr  := term (('+' | '-') term)*
        term  := unary (('*' | '/') unary)*
        unary := '-' unary | atom
        atom  := number | name | name '[' int ']' | f '(' expr ')'
               | ('pow' | 'powi') '(' expr ',' ['-'] int ')' | '(' expr ')'

    Numbers become SymPy Floats (flebot's constants are f64), the exponent of pow an Integer.
    `resolve(name)` gives a name's value: a SymPy scalar, or a list for a vector.
    """

    def __init__(self, text, resolve):
        self.text = text
        self.resolve = resolve
        self.toks = self._tokenize(text)
        self.i = 0

    @staticmethod
    def _tokenize(text):
        toks, pos, text = [], 0, text.strip()
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if not m:
                raise ParseError(f"unexpected character at {pos} in {text!r}")
            kind = m.lastgroup
            toks.append((kind, m.group(kind)))
            pos = m.end()
        return toks

    def parse(self):
        e = self._expr()
        if self.i != len(self.toks):
            raise ParseError(f"trailing input {self.toks[self.i][1]!r} in {self.text!r}")
        return e

    def _peek(self):
        return self.toks[self.i][1] if self.i < len(self.toks) else None

    def _next(self):
        if self.i >= len(self.toks):
            raise ParseError(f"unexpected end of {self.text!r}")
        t = self.toks[self.i]
        self.i += 1
        return t

    def _expect(self, s):
        kind, v = self._next()
        if v != s:
            raise ParseError(f"expected {s!r}, found {v!r} in {self.text!r}")

    def _expr(self):
        e = self._term()
        while self._peek() in ("+", "-"):
            op = self._next()[1]
            r = self._term()
            e = e + r if op == "+" else e - r
        return e

    def _term(self):
        e = self._unary()
        while self._peek() in ("*", "/"):
            op = self._next()[1]
            r = self._unary()
            e = e * r if op == "*" else e / r
        return e

    def _unary(self):
        if self._peek() == "-":
            self._next()
            return -self._unary()
        return self._atom()

    def _int(self):
        neg = self._peek() == "-"
        if neg:
            self._next()
        kind, v = self._next()
        if kind != "num" or not v.isdigit():
            raise ParseError(f"expected an integer literal, found {v!r} in {self.text!r}")
        return -int(v) if neg else int(v)

    def _atom(self):
        kind, v = self._next()
        if kind == "num":
            return sp.Float(float(v))
        if v == "(":
            e = self._expr()
            self._expect(")")
            return e
        if kind != "name":
            raise ParseError(f"unexpected {v!r} in {self.text!r}")
        if v in ("pow", "powi") and self._peek() == "(":
            self._next()
            base = self._expr()
            self._expect(",")
            n = self._int()
            self._expect(")")
            return base ** sp.Integer(n)
        if v in _FUNCS and self._peek() == "(":
            self._next()
            arg = self._expr()
            self._expect(")")
            return _FUNCS[v](arg)
        if self._peek() == "[":
            self._next()
            idx = self._int()
            self._expect("]")
            vec = self.resolve(v)
            if not isinstance(vec, list) or not 0 <= idx < len(vec):
                raise ParseError(f"`{v}[{idx}]`: not an element of a vector in {self.text!r}")
            return vec[idx]
        val = self.resolve(v)
        if isinstance(val, list):
            raise ParseError(f"`{v}` is a vector, used as a scalar in {self.text!r}")
        return val


# ---------------------------------------------------------------------------------------------
# The spec, its names resolved lazily (definitions in any order, cycles refused).
# ---------------------------------------------------------------------------------------------


def _number(v, what):
    """A number, or a table { value = ... }."""
    if isinstance(v, dict):
        v = v["value"]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{what}: expected a number, found {v!r}")
    return float(v)


class Spec:
    def __init__(self, path):
        self.path = Path(path)
        with open(self.path, "rb") as f:
            data = tomllib.load(f)
        self.name = data.get("model", {}).get("name", self.path.stem)
        coords = data["coordinates"]
        self.joints = list(coords.get("joints", []))
        self.deflections = list(coords.get("deflections", []))
        self.theta = [sp.Symbol(n) for n in self.joints]
        self.e = [sp.Symbol(n) for n in self.deflections]
        self.theta_dot = [sp.Symbol(f"{n}_dot") for n in self.joints]
        self.e_dot = [sp.Symbol(f"{n}_dot") for n in self.deflections]
        # Folded mode: every parameter is its numeric value.
        self.params = {
            k: sp.Float(_number(v, f"parameters.{k}"))
            for k, v in data.get("parameters", {}).items()
        }
        self._raw_defs = dict(data.get("definitions", {}))
        self._raw_tip = list(data["kinematics"]["tip"])
        self._resolved = {}
        self._resolving = []
        self.bodies_raw = list(data.get("bodies", []))
        self.rotors_raw = list(data.get("rotors", {}).get("inertia", []))
        energy = data.get("energy", {})
        self.elastic_raw = energy.get("elastic", "0")
        self.gravity_raw = list(energy.get("gravity", ["0"] * len(self._raw_tip)))
        ctrl = data.get("controller", {})
        self.ts = _number(ctrl["Ts"], "controller.Ts") if "Ts" in ctrl else None
        # The loader defaults k to 1 for a rigid arm without one.
        self.scale_raw = ctrl.get("scale", "1")
        self.poles = [(float(re_), float(im)) for re_, im in ctrl.get("poles", [])]

    @property
    def n_r(self):
        return len(self.joints)

    @property
    def n_f(self):
        return len(self.deflections)

    @property
    def m(self):
        return len(self._raw_tip)

    def resolve(self, name):
        """The value of a name: coordinate, parameter, definition or `tip`."""
        for names, syms in ((self.joints, self.theta), (self.deflections, self.e)):
            if name in names:
                return syms[names.index(name)]
        if name in self.params:
            return self.params[name]
        if name in self._resolved:
            return self._resolved[name]
        if name in self._raw_defs or name == "tip":
            if name in self._resolving:
                raise ParseError("definition cycle: " + " -> ".join(self._resolving + [name]))
            self._resolving.append(name)
            raw = self._raw_tip if name == "tip" else self._raw_defs[name]
            if isinstance(raw, list):
                if raw and isinstance(raw[0], list):
                    # A matrix definition: the grammar cannot index it (only v[i]).
                    val = [[self.expr(x) for x in row] for row in raw]
                else:
                    val = [self.expr(x) for x in raw]
            else:
                val = self.expr(raw)
            self._resolving.pop()
            self._resolved[name] = val
            return val
        raise ParseError(f"unknown name `{name}`")

    def expr(self, text):
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            return sp.Float(float(text))
        return ExprParser(text, self.resolve).parse()

    def exprs(self, texts):
        return [self.expr(t) for t in texts]


# ---------------------------------------------------------------------------------------------
# Derivation: the quantities of codegen/src/derive.rs, built lazily, plain SymPy.
# ---------------------------------------------------------------------------------------------


def _sum(terms):
    return sp.Add(*terms) if terms else ZERO


def ldlt_solve(a, b):
    """X = A⁻¹ B for a symmetric A (lower triangle read), LDLᵀ without pivoting, as
    codegen/src/linalg.rs `ldlt_solve` does it: the same three loops and forward/diagonal/back
    substitution. Returns (X, guards): one pivot check d_j - tol A_jj per pivot that is not a
    constant (flebot's generated code computes these too)."""
    n = len(a)
    cols = len(b[0]) if b else 0
    lo = [[ZERO] * n for _ in range(n)]
    d = [ZERO] * n
    guards = []
    for j in range(n):
        s = a[j][j] - _sum([lo[j][k] * lo[j][k] * d[k] for k in range(j)])
        d[j] = s
        if s.is_Number:
            if not s > 0:
                raise ValueError(f"LDLᵀ pivot {j + 1} is the constant {s}: singular everywhere")
        else:
            guards.append(s - sp.Float(PIVOT_TOL) * a[j][j])
        for i in range(j + 1, n):
            s = a[i][j] - _sum([lo[i][k] * lo[j][k] * d[k] for k in range(j)])
            lo[i][j] = s / d[j]
    x = [[ZERO] * cols for _ in range(n)]
    for c in range(cols):
        y = []
        for i in range(n):  # L y = b
            y.append(b[i][c] - _sum([lo[i][k] * y[k] for k in range(i)]))
        z = [y[i] / d[i] for i in range(n)]  # D z = y
        xs = [ZERO] * n
        for i in reversed(range(n)):  # Lᵀ x = z
            xs[i] = z[i] - _sum([lo[k][i] * xs[k] for k in range(i + 1, n)])
        for i in range(n):
            x[i][c] = xs[i]
    return x, guards


def _t(mat):
    return [list(r) for r in zip(*mat)] if mat else []


def _matmul(a, b):
    inner = len(b)
    return [[_sum([a[r][k] * b[k][c] for k in range(inner)]) for c in range(len(b[0]))]
            for r in range(len(a))]


def _flat(mat):
    return [x for row in mat for x in row]


@dataclass
class Output:
    """One output of a generated function, row-major. `upper`: only the upper triangle
    (incl. diagonal) of a symmetric matrix is listed."""
    name: str
    rows: int
    cols: int
    exprs: list
    upper: bool = False


class Derivation:
    """Every quantity, built on first use. With q = [theta | e], qd = [theta_dot | e_dot]."""

    def __init__(self, spec: Spec):
        self.s = spec
        self.q = spec.theta + spec.e
        self.qd = spec.theta_dot + spec.e_dot
        self.n_r, self.n_f, self.n_q = spec.n_r, spec.n_f, spec.n_r + spec.n_f
        self.e_zero = {x: ZERO for x in spec.e}
        self.e_ed_zero = {x: ZERO for x in spec.e + spec.e_dot}

    def jac(self, f, vars_):
        return [[sp.diff(fi, v) for v in vars_] for fi in f]

    @cached_property
    def p(self):
        return self.s.resolve("tip")

    @cached_property
    def J(self):
        return self.jac(self.p, self.q)

    @cached_property
    def J_theta(self):
        return [row[: self.n_r] for row in self.J]

    @cached_property
    def bodies(self):
        """(mass, position) per body."""
        return [(self.s.expr(b["mass"]), self.s.exprs(b["position"])) for b in self.s.bodies_raw]

    @cached_property
    def M(self):
        """M = sum_b m_b J_bᵀ J_b + diag(rotor inertias, 0). Symmetric by construction: the
        lower triangle is the same expressions as the upper one."""
        n = self.n_q
        M = [[ZERO] * n for _ in range(n)]
        for mb, r in self.bodies:
            jb = self.jac(r, self.q)
            for i in range(n):
                for j in range(i, n):
                    M[i][j] = M[i][j] + mb * _sum([jb[k][i] * jb[k][j] for k in range(len(r))])
        for i, im in enumerate(self.s.exprs(self.s.rotors_raw)):
            M[i][i] = M[i][i] + im
        for i in range(n):
            for j in range(i):
                M[i][j] = M[j][i]
        return M

    @cached_property
    def U(self):
        return self.s.expr(self.s.elastic_raw)

    @cached_property
    def V_g(self):
        """V_g = -sum_b m_b (gravity . r_b)."""
        gvec = self.s.exprs(self.s.gravity_raw)
        return -_sum([mb * _sum([gi * ri for gi, ri in zip(gvec, r)]) for mb, r in self.bodies])

    @cached_property
    def dU(self):
        return [sp.diff(self.U, v) for v in self.q]

    @cached_property
    def g(self):
        return [sp.diff(self.V_g, v) for v in self.q]

    @cached_property
    def K22(self):
        """d²U/de²: row i = d(dU/de_i)/de_j."""
        du2 = self.dU[self.n_r:]
        return [[sp.diff(du2[i], ej) for ej in self.s.e] for i in range(self.n_f)]

    @cached_property
    def k(self):
        return self.s.expr(self.s.scale_raw)

    @cached_property
    def K22_tilde(self):
        return [[x / self.k for x in row] for row in self.K22]

    @cached_property
    def h(self):
        """h = Mdot qd - dT/dq, T = 1/2 qdᵀ M qd, (Mdot qd)_i = sum_k d(M qd)_i/dq_k qd_k."""
        n, qd = self.n_q, self.qd
        mqd = [_sum([self.M[i][j] * qd[j] for j in range(n)]) for i in range(n)]
        kin = sp.Float(0.5) * _sum([qd[i] * mqd[i] for i in range(n)])
        return [
            _sum([sp.diff(mqd[i], self.q[k]) * qd[k] for k in range(n)]) - sp.diff(kin, self.q[i])
            for i in range(n)
        ]

    # --- control_terms: quantities at (theta, e = 0), the gains, M21⁺ -------------------------

    def at0(self, mat):
        return [[x.xreplace(self.e_zero) for x in row] for row in mat]

    @cached_property
    def M21_0(self):
        return self.at0([row[: self.n_r] for row in self.M[self.n_r:]])

    @cached_property
    def M22_0(self):
        return self.at0([row[self.n_r:] for row in self.M[self.n_r:]])

    @cached_property
    def K22_0(self):
        return self.at0(self.K22)

    @cached_property
    def g2_0(self):
        return [x.xreplace(self.e_zero) for x in self.g[self.n_r:]]

    @cached_property
    def pinv(self):
        """(M21⁺, guards) at e = 0, eq (48): (M21ᵀM21)⁻¹ M21ᵀ when n_f >= n_r, else
        M21ᵀ (M21 M21ᵀ)⁻¹ (by solving (M21 M21ᵀ) X = M21 and transposing, as flebot)."""
        m21 = self.M21_0
        m21t = _t(m21)
        if self.n_f >= self.n_r:
            return ldlt_solve(_matmul(m21t, m21), m21t)
        x, guards = ldlt_solve(_matmul(m21, m21t), m21)
        return _t(x), guards

    @cached_property
    def gains(self):
        """K1, K1_paper, K2 of eq (46) with the spec's Ts and poles folded in."""
        ts = self.s.ts
        c1 = [1.0 - 2.0 * re_ + re_ * re_ + im * im for re_, im in self.s.poles]
        c2 = [2.0 - 2.0 * re_ for re_, _ in self.s.poles]
        inv_ts2, inv_ts = sp.Float(1.0 / (ts * ts)), sp.Float(1.0 / ts)
        m22, nf = self.M22_0, self.n_f
        dm = [[inv_ts2 * (sp.Float(c1[i]) * m22[i][j]) for j in range(nf)] for i in range(nf)]
        k22t_0 = self.at0(self.K22_tilde)
        k1 = [[dm[i][j] - self.K22_0[i][j] for j in range(nf)] for i in range(nf)]
        k1p = [[dm[i][j] - k22t_0[i][j] for j in range(nf)] for i in range(nf)]
        k2 = [[inv_ts * (sp.Float(c2[i]) * m22[i][j]) for j in range(nf)] for i in range(nf)]
        return k1, k1p, k2

    @cached_property
    def h2_0(self):
        return [x.xreplace(self.e_ed_zero) for x in self.h[self.n_r:]]

    @cached_property
    def jdot_theta_dot(self):
        """Jdot_theta theta_dot at e = 0: sum_k d(J_theta theta_dot)_i/dtheta_k theta_dot_k."""
        td = self.s.theta_dot
        jtd = [_sum([row[k] * td[k] for k in range(self.n_r)]) for row in self.J_theta]
        return [
            _sum([sp.diff(x, self.s.theta[k]) * td[k] for k in range(self.n_r)]).xreplace(
                self.e_zero
            )
            for x in jtd
        ]

    # --- the generated functions ---------------------------------------------------------------

    def outputs(self, fname):
        n_r, n_f, n_q, m = self.n_r, self.n_f, self.n_q, self.s.m
        if fname == "tip_position":
            return [Output("p", m, 1, list(self.p))]
        if fname == "jacobians":
            return [
                Output("J_theta", m, n_r, _flat(self.J_theta)),
                Output("J_e", m, n_f, _flat([row[n_r:] for row in self.J])),
            ]
        if fname == "mass_matrix":
            up = [self.M[i][j] for i in range(n_q) for j in range(i, n_q)]
            return [Output("M", n_q, n_q, up, upper=True)]
        if fname == "stiffness":
            return [
                Output("K22", n_f, n_f, _flat(self.K22)),
                Output("K22_tilde", n_f, n_f, _flat(self.K22_tilde)),
            ]
        if fname == "gravity":
            return [Output("g", n_q, 1, list(self.g))]
        if fname == "coriolis":
            return [Output("h", n_q, 1, list(self.h))]
        if fname == "elastic_force":
            return [Output("dU", n_q, 1, list(self.dU))]
        if fname == "potential":
            return [Output("U", 1, 1, [self.U]), Output("V_g", 1, 1, [self.V_g])]
        if fname == "body_positions":
            return [Output("r", m, 1, list(r)) for _, r in self.bodies]
        if fname == "control_terms":
            pinv, guards = self.pinv
            k1, k1p, k2 = self.gains
            return [
                Output("p", m, 1, list(self.p)),
                Output("J_theta", m, n_r, _flat(self.J_theta)),
                Output("M21_pinv", n_r, n_f, _flat(pinv)),
                Output("K1", n_f, n_f, _flat(k1)),
                Output("K1_paper", n_f, n_f, _flat(k1p)),
                Output("K2", n_f, n_f, _flat(k2)),
                Output("M21_0", n_f, n_r, _flat(self.M21_0)),
                Output("M22_0", n_f, n_f, _flat(self.M22_0)),
                Output("K22_0", n_f, n_f, _flat(self.K22_0)),
                Output("g2_0", n_f, 1, list(self.g2_0)),
                Output("h2_0", n_f, 1, list(self.h2_0)),
                Output("Jdot_theta_dot", m, 1, list(self.jdot_theta_dot)),
                # The pivot checks of the M21⁺ solve are roots of flebot's control_terms too.
                Output("pivot_guards", len(guards), 1, list(guards)),
            ]
        raise KeyError(fname)


# ---------------------------------------------------------------------------------------------
# Operation counts with flebot's rules (codegen/src/ir.rs `op_count_nodes`), on SymPy trees.
# ---------------------------------------------------------------------------------------------

_TRANSCENDENTAL = (sp.sin, sp.cos, sp.tan, sp.exp, sp.log)


@dataclass
class OpCount:
    add: int = 0
    mul: int = 0
    div: int = 0
    neg: int = 0
    transcendental: int = 0
    sqrt: int = 0

    def total(self):
        return self.add + self.mul + self.div + self.neg + self.transcendental + self.sqrt

    def __iadd__(self, o):
        self.add += o.add
        self.mul += o.mul
        self.div += o.div
        self.neg += o.neg
        self.transcendental += o.transcendental
        self.sqrt += o.sqrt
        return self

    def as_dict(self):
        return {
            "total": self.total(), "add": self.add, "mul": self.mul, "div": self.div,
            "neg": self.neg, "transcendental": self.transcendental, "sqrt": self.sqrt,
        }

    def short(self):
        """add/mul/div/neg/trans/sqrt"""
        return (f"{self.add}/{self.mul}/{self.div}/{self.neg}/"
                f"{self.transcendental}/{self.sqrt}")


def _is_unit(c):
    # By value: since SymPy 1.13 Float(1.0) == Integer(1) is False.
    return abs(float(c)) == 1.0


def _coeff_factors(t):
    """(numeric coefficient, other factors) of a term. Not `as_coeff_mul`: for a Float
    coefficient it returns (1, (1.0, x)) or (-1, (2.0, x)). SymPy keeps at most one Number in
    a Mul, as its first argument."""
    if t.is_Mul:
        if t.args[0].is_Number:
            return t.args[0], t.args[1:]
        return sp.S.One, t.args
    if t.is_Number:
        return t, ()
    return sp.S.One, (t,)


def _pow_cost(base, n, c):
    """Cost of base**n for |n| (the sign is the caller's: a division), added to c.
    Integer n: |n| - 1 multiplies. Half-integer n = k + 1/2: sqrt(base) times base^k, i.e.
    1 sqrt and k multiplies."""
    n = abs(n)
    _cost(base, c)
    if n.is_Integer:
        c.mul += int(n) - 1
    elif n.is_Rational and n.q == 2:
        c.sqrt += 1
        c.mul += (int(n.p) - 1) // 2
    else:
        raise ValueError(f"unsupported exponent {n} in {base}**{n}")


def _mul_cost(coeff, factors, c):
    """Cost of |coeff| * prod(factors), the sign left to the caller. A coefficient other than
    ±1 is a factor (a constant multiply); factors with a negative exponent form a denominator:
    its factors are multiplied together, then 1 division (1/x alone is 1 division)."""
    n_num = 0 if _is_unit(coeff) else 1
    n_den = 0
    for f in factors:
        if f.is_Pow and f.exp.is_Number and f.exp < 0:
            n_den += 1
            _pow_cost(f.base, f.exp, c)
        else:
            n_num += 1
            _cost(f, c)
    c.mul += max(n_num - 1, 0) + max(n_den - 1, 0)
    if n_den:
        c.div += 1


def _cost(e, c):
    """Add the operations of the tree e (each appearance counted) to c."""
    if e.is_Atom:  # Float, Integer, Rational, Symbol
        return
    if e.is_Add:
        c.add += len(e.args) - 1
        negative = 0
        for t in e.args:
            coeff, factors = _coeff_factors(t)
            if coeff < 0:  # a subtraction: the sign is free
                negative += 1
            _mul_cost(abs(coeff), factors, c)
        if negative == len(e.args):  # -a - b = -(a + b)
            c.neg += 1
        return
    if e.is_Mul:
        coeff, factors = _coeff_factors(e)
        if float(coeff) == -1.0:  # -x: a negation (any other negative constant is just a factor)
            c.neg += 1
        _mul_cost(abs(coeff), factors, c)
        return
    if e.is_Pow:
        if not e.exp.is_Number:
            raise ValueError(f"unsupported power {e}")
        _pow_cost(e.base, e.exp, c)
        if e.exp < 0:
            c.div += 1
        return
    if isinstance(e, _TRANSCENDENTAL):
        c.transcendental += 1
        _cost(e.args[0], c)
        return
    raise ValueError(f"no op-count rule for {type(e).__name__}: {e}")


def op_count(exprs) -> OpCount:
    c = OpCount()
    for e in exprs:
        _cost(sp.sympify(e), c)
    return c


@dataclass
class CseResult:
    replacements: list
    reduced: list
    flebot_rules: OpCount
    count_ops: int
    build_s: float
    cse_s: float
    outputs: list = field(default_factory=list)


def build_and_cse(spec_path, fname) -> CseResult:
    """Build one function's expressions from the spec (SymPy's cache cleared first, so that the
    time is that of this function alone), run one cse call, count."""
    clear_cache()
    t0 = time.perf_counter()
    outs = Derivation(Spec(spec_path)).outputs(fname)
    exprs = [x for o in outs for x in o.exprs]
    t1 = time.perf_counter()
    repl, red = sp.cse(exprs, symbols=sp.numbered_symbols("_x"), optimizations="basic")
    t2 = time.perf_counter()
    everything = [r for _, r in repl] + list(red)
    return CseResult(
        replacements=repl,
        reduced=list(red),
        flebot_rules=op_count(everything),
        count_ops=sum(int(sp.count_ops(x, visual=False)) for x in everything),
        build_s=t1 - t0,
        cse_s=t2 - t1,
        outputs=outs,
    )


# ---------------------------------------------------------------------------------------------
# flebot's own counts.
# ---------------------------------------------------------------------------------------------

_BREAKDOWN = (r"(\d+) ops \((\d+) add/sub, (\d+) mul, (\d+) div, (\d+) neg, "
              r"(\d+) sin/cos/tan/exp/ln, (\d+) sqrt\)")
_LINE_TWO_MODES = re.compile(r"^(\w+)\s+(\d+)\s+(\d+|-)\s+" + _BREAKDOWN + r"\s*$")
_LINE_ONE_MODE = re.compile(r"^(\w+)\s+" + _BREAKDOWN + r"\s*$")


def _run_stats(spec_path, flebot_dir):
    cmd = ["cargo", "run", "--release", "-q", "--", "codegen", "--stats", "--spec", str(spec_path)]
    r = subprocess.run(cmd, cwd=flebot_dir, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed in {flebot_dir}:\n{r.stderr}")
    return r.stderr


def _breakdown(groups):
    a, m, d, n, t, s = (int(x) for x in groups)
    return OpCount(add=a, mul=m, div=d, neg=n, transcendental=t, sqrt=s)


def _parse_stats(text):
    """{function: (folded total, folded OpCount or None)}, and whether the table had the
    two-mode layout (then the breakdown printed is the run-time mode's and is not kept)."""
    out, two_modes = {}, False
    for line in text.splitlines():
        if m := _LINE_TWO_MODES.match(line):
            two_modes = True
            if m.group(3) != "-":  # set_params exists in the run-time mode only
                out[m.group(1)] = (int(m.group(3)), None)
        elif m := _LINE_ONE_MODE.match(line):
            out[m.group(1)] = (int(m.group(2)), _breakdown(m.groups()[2:]))
    if not out:
        raise RuntimeError(f"no op counts found in the output of codegen --stats:\n{text}")
    return out, two_modes


def flebot_stats(spec_path, flebot_dir):
    """{function: (folded total, folded OpCount or None)} from `flebot codegen --stats`.

    With run-time parameters the table has the columns `function run-time folded <breakdown>`
    and the breakdown is the run-time mode's. The folded breakdown then comes from a second
    run on a temporary copy of the spec with `runtime = true` turned off (every parameter
    folded: the same derivation as the folded column), kept only where its total equals the
    folded column. Without run-time parameters each line is `function <breakdown>`, folded."""
    out, two_modes = _parse_stats(_run_stats(spec_path, flebot_dir))
    if two_modes:
        src = Path(spec_path).read_text()
        with tempfile.TemporaryDirectory() as tmp:
            copy = Path(tmp) / Path(spec_path).name
            copy.write_text(re.sub(r"\bruntime\s*=\s*true\b", "runtime = false", src))
            folded, still_two = _parse_stats(_run_stats(copy, flebot_dir))
        if not still_two:
            for name, (total, _) in out.items():
                if name in folded and folded[name][0] == total:
                    out[name] = (total, folded[name][1])
    return out


# ---------------------------------------------------------------------------------------------
# --check: the SymPy build against `flebot eval --json` at one configuration.
# ---------------------------------------------------------------------------------------------

_MATH = {sp.sin: math.sin, sp.cos: math.cos, sp.tan: math.tan, sp.exp: math.exp, sp.log: math.log}


def _evalf(e, env, memo):
    """Evaluate a SymPy tree in double precision (env: Symbol -> float)."""
    if e in memo:
        return memo[e]
    if e.is_Symbol:
        v = env[e]
    elif e.is_Number:
        v = float(e)
    elif e.is_Add:
        v = math.fsum(_evalf(a, env, memo) for a in e.args)
    elif e.is_Mul:
        v = 1.0
        for a in e.args:
            v *= _evalf(a, env, memo)
    elif e.is_Pow:
        b, x = _evalf(e.base, env, memo), e.exp
        v = b ** int(x) if x.is_Integer else b ** float(x)
    elif type(e) in _MATH:
        v = _MATH[type(e)](_evalf(e.args[0], env, memo))
    else:
        raise ValueError(f"cannot evaluate {e}")
    memo[e] = v
    return v


def evaluate_cse(res: CseResult, env):
    """Values of a function's outputs, evaluated through its CSE output (what was counted)."""
    env = dict(env)
    for sym, ex in res.replacements:
        env[sym] = _evalf(ex, env, {})
    vals = [_evalf(x, env, {}) for x in res.reduced]
    out, i = {}, 0
    for o in res.outputs:
        n = len(o.exprs)
        flat = vals[i:i + n]
        i += n
        if o.upper:  # rebuild the symmetric matrix
            full = [[0.0] * o.cols for _ in range(o.rows)]
            it = iter(flat)
            for r in range(o.rows):
                for c in range(r, o.cols):
                    full[r][c] = full[c][r] = next(it)
            out[o.name] = full
        else:
            out[o.name] = [flat[r * o.cols:(r + 1) * o.cols] for r in range(o.rows)]
    return out


def _config(spec):
    """A generic configuration away from singularities (deterministic)."""
    th = [round((0.35 + 0.3 * i) * (-1) ** i, 6) for i in range(spec.n_r)]
    e = [round(0.01 * (i + 1) * (-1) ** (i + 1), 6) for i in range(spec.n_f)]
    thd = [round(0.2 + 0.15 * i, 6) for i in range(spec.n_r)]
    ed = [round(0.05 * (i + 1) * (-1) ** i, 6) for i in range(spec.n_f)]
    return th, e, thd, ed


def _flebot_eval(spec_path, cfg, flebot_dir, interpreter=True):
    th, e, thd, ed = cfg
    fmt = lambda v: ",".join(repr(x) for x in v)
    cmd = ["cargo", "run", "--release", "-q", "--", "eval", "--json", "--theta", fmt(th)]
    for flag, v in (("--e", e), ("--theta-dot", thd), ("--e-dot", ed)):
        if v:
            cmd += [flag, fmt(v)]
    if interpreter:
        cmd += ["--spec", str(spec_path)]
    r = subprocess.run(cmd, cwd=flebot_dir, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed in {flebot_dir}:\n{r.stderr}")
    return json.loads(r.stdout), " ".join(cmd)


def _as_mat(v):
    """JSON vector / matrix / scalar -> list of rows."""
    if not isinstance(v, list):
        return [[v]]
    return [row if isinstance(row, list) else [row] for row in v]


def _rel_err(a, b):
    """max |a - b| / max |b| over a quantity (normwise relative; absolute if b == 0)."""
    fa, fb = _flat(a), _flat(b)
    if len(fa) != len(fb):
        return math.inf
    scale = max((abs(x) for x in fb), default=0.0)
    err = max((abs(x - y) for x, y in zip(fa, fb)), default=0.0)
    return err / scale if scale > 0 else err


def check(spec_path, results, flebot_dir, tol=1e-9):
    """Compare the SymPy quantities with flebot's at one configuration. Returns rows of
    (source, quantity, relative error, ok)."""
    spec = Spec(spec_path)
    cfg = _config(spec)
    th, e, thd, ed = cfg
    env = dict(zip(spec.theta + spec.e + spec.theta_dot + spec.e_dot, th + e + thd + ed))
    v = {f: evaluate_cse(results[f], env) for f in results}
    n_r, n_f = spec.n_r, spec.n_f
    ours = {}
    if "tip_position" in v:
        ours["p"] = v["tip_position"]["p"]
    if "jacobians" in v:
        ours["J_theta"] = v["jacobians"]["J_theta"]
        ours["J_e"] = v["jacobians"]["J_e"]
    if "mass_matrix" in v:
        M = v["mass_matrix"]["M"]
        ours["M11"] = [r[:n_r] for r in M[:n_r]]
        ours["M12"] = [r[n_r:] for r in M[:n_r]]
        ours["M21"] = [r[:n_r] for r in M[n_r:]]
        ours["M22"] = [r[n_r:] for r in M[n_r:]]
    if "stiffness" in v:
        ours["K22"] = v["stiffness"]["K22"]
        ours["K22_tilde"] = v["stiffness"]["K22_tilde"]
    if "gravity" in v:
        ours["g1"], ours["g2"] = v["gravity"]["g"][:n_r], v["gravity"]["g"][n_r:]
    if "coriolis" in v:
        ours["h1"], ours["h2"] = v["coriolis"]["h"][:n_r], v["coriolis"]["h"][n_r:]
    if "control_terms" in v and n_f:
        ct = v["control_terms"]
        ours["K1"], ours["K2"] = ct["K1"], ct["K2"]
        pinv, m22 = ct["M21_pinv"], ct["M22_0"]
        ours["R"] = [[sum(pinv[i][k] * m22[k][j] for k in range(n_f)) for j in range(n_f)]
                     for i in range(n_r)]
        # e_bar = -K22(theta, 0)⁻¹ g2(theta, 0)
        eb = sp.Matrix(ct["K22_0"]).LUsolve(-sp.Matrix(ct["g2_0"]))
        ours["e_bar_gravity"] = [[float(x)] for x in eb]
    ours["k"] = [[float(Derivation(spec).k)]]

    # `flebot eval` without --spec runs the compiled-in FLEBOT II code: compare with it too
    # when the spec is that one.
    sources = [("interpreter (eval --spec)", True)]
    embedded = Path(flebot_dir) / "models" / "flebot2.toml"
    if embedded.is_file() and embedded.read_bytes() == Path(spec_path).read_bytes():
        sources.append(("generated code (eval)", False))
    rows, cmds = [], []
    for label, interp in sources:
        theirs, cmd = _flebot_eval(spec_path, cfg, flebot_dir, interp)
        cmds.append(cmd)
        for name, val in ours.items():
            if name not in theirs or theirs[name] is None:
                continue
            err = _rel_err(_as_mat(val), _as_mat(theirs[name]))
            rows.append((label, name, err, err <= tol))
    return rows, cmds, cfg


# ---------------------------------------------------------------------------------------------
# --selftest
# ---------------------------------------------------------------------------------------------


def selftest():
    a, b, c, d, x, y = sp.symbols("a b c d x y")

    def oc(**kw):
        return OpCount(**kw)

    cases = [
        (a * b + a * c, oc(add=1, mul=2)),
        (-a, oc(neg=1)),
        (x**3, oc(mul=2)),
        (a - 2 * b, oc(add=1, mul=1)),
        (a / (b * c), oc(mul=1, div=1)),
        (1 / x, oc(div=1)),
        (x**-2, oc(mul=1, div=1)),
        (-a - b, oc(add=1, neg=1)),
        (-2 * a, oc(mul=1)),
        (sp.Float(0.5) * x * y, oc(mul=2)),
        (x - sp.Float(1.5), oc(add=1)),
        (a * (b + c), oc(add=1, mul=1)),
        (c - a * b, oc(add=1, mul=1)),
        (sp.sqrt(x), oc(sqrt=1)),
        (1 / sp.sqrt(x), oc(sqrt=1, div=1)),
        (x**sp.Rational(3, 2), oc(sqrt=1, mul=1)),
        (sp.sin(x) * sp.cos(y), oc(mul=1, transcendental=2)),
        (a * b / (c * d**2), oc(mul=3, div=1)),
        (-a / b, oc(neg=1, div=1)),
        (sp.Float(3.0) / x, oc(div=1)),
        (sp.Float(1.0) * x, oc()),
        (sp.log(x + 1) + sp.exp(-x), oc(add=2, neg=1, transcendental=2)),
    ]
    fails = 0
    for e, want in cases:
        got = op_count([e])
        ok = got == want
        fails += not ok
        print(f"{'ok  ' if ok else 'FAIL'} count {str(e):<28} {got.short():<14} "
              f"want {want.short()}")

    # Parser: the grammar against SymPy built directly.
    vec = [a + 1, b]
    names = {"a": a, "b": b, "x": x, "v": vec}
    pcases = [
        ("-a * b + 2", -a * b + 2),
        ("a - b - x", a - b - x),
        ("a / b / x", a / b / x),
        ("-(a + b) * x", -(a + b) * x),
        ("pow(a, 3) - pow(x, -2)", a**3 - x**-2),
        ("v[0] * v[1]", (a + 1) * b),
        ("sin(a) + cos(b) + tan(x) + sqrt(a) + exp(b) + ln(x)",
         sp.sin(a) + sp.cos(b) + sp.tan(x) + sp.sqrt(a) + sp.exp(b) + sp.log(x)),
        ("1.5e-1 * a", sp.Float(0.15) * a),
    ]
    for text, want in pcases:
        got = ExprParser(text, names.__getitem__).parse()
        ok = sp.simplify(got - want) == 0
        fails += not ok
        print(f"{'ok  ' if ok else 'FAIL'} parse {text!r} -> {got}")

    # LDLᵀ solve against SymPy's exact inverse on a symmetric positive definite matrix.
    A = [[sp.Integer(4), sp.Integer(2), sp.Integer(1)],
         [sp.Integer(2), sp.Integer(5), sp.Integer(3)],
         [sp.Integer(1), sp.Integer(3), sp.Integer(6)]]
    B = [[sp.Integer(1), sp.Integer(0)], [sp.Integer(2), sp.Integer(1)], [sp.Integer(3), a]]
    X, guards = ldlt_solve(A, B)
    ok = sp.simplify(sp.Matrix(X) - sp.Matrix(A).inv() * sp.Matrix(B)) == sp.zeros(3, 2)
    ok = ok and not guards  # constant positive pivots need no guard
    fails += not ok
    print(f"{'ok  ' if ok else 'FAIL'} ldlt_solve 3x3 SPD")

    # The evaluator, through a CSE round trip.
    e = sp.sin(a) * b + sp.sin(a) ** 2 / (b + 1)
    repl, red = sp.cse([e], symbols=sp.numbered_symbols("_x"))
    res = CseResult(repl, red, OpCount(), 0, 0, 0, [Output("e", 1, 1, [e])])
    got = evaluate_cse(res, {a: 0.3, b: 0.7})["e"][0][0]
    want = math.sin(0.3) * 0.7 + math.sin(0.3) ** 2 / 1.7
    ok = abs(got - want) <= 1e-15
    fails += not ok
    print(f"{'ok  ' if ok else 'FAIL'} evaluate_cse {got!r} vs {want!r}")

    print(f"selftest: {'all passed' if not fails else f'{fails} FAILED'}")
    return fails == 0


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------


def compare(spec_path, flebot_dir, wanted):
    """flebot's counts and the SymPy build, function by function: (rows, results, skipped)."""
    spec = Spec(spec_path)
    flebot = flebot_stats(spec_path, flebot_dir)
    rows, results, skipped = [], {}, []
    for f in wanted:
        if f not in flebot:
            skipped.append(f"{f} (flebot does not generate it for this spec)")
            continue
        if spec.n_f == 0 and f in ("stiffness", "control_terms"):
            skipped.append(f"{f} (no deflections)")
            continue
        res = build_and_cse(spec_path, f)
        results[f] = res
        fl_total, fl_break = flebot[f]
        sy = res.flebot_rules.total()
        rows.append({
            "function": f,
            "flebot_ops": fl_total,
            "flebot_breakdown": fl_break.as_dict() if fl_break else None,
            "sympy_ops": sy,
            "sympy_breakdown": res.flebot_rules.as_dict(),
            "ratio": fl_total / sy if sy else None,
            "sympy_count_ops": res.count_ops,
            "expressions": sum(len(o.exprs) for o in res.outputs),
            "cse_replacements": len(res.replacements),
            "build_s": res.build_s,
            "cse_s": res.cse_s,
        })
        print(f"  {f}: built in {res.build_s:.2f} s, cse {res.cse_s:.2f} s", file=sys.stderr)
    return rows, results, skipped


def _ratio(a, b):
    return f"{a / b:.2f}" if b else "-"


def print_tables(rows, results, skipped):
    print("| function | flebot ops (folded) | SymPy cse ops (flebot rules) | flebot/SymPy "
          "| SymPy count_ops | SymPy build s | SymPy cse s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['function']} | {r['flebot_ops']} | {r['sympy_ops']} "
              f"| {_ratio(r['flebot_ops'], r['sympy_ops'])} | {r['sympy_count_ops']} "
              f"| {r['build_s']:.2f} | {r['cse_s']:.2f} |")
    tot = {k: sum(r[k] for r in rows) for k in
           ("flebot_ops", "sympy_ops", "sympy_count_ops", "build_s", "cse_s")}
    print(f"| **total** | {tot['flebot_ops']} | {tot['sympy_ops']} "
          f"| {_ratio(tot['flebot_ops'], tot['sympy_ops'])} | {tot['sympy_count_ops']} "
          f"| {tot['build_s']:.2f} | {tot['cse_s']:.2f} |")

    print("\nBy op class, add/mul/div/neg/transcendental/sqrt (flebot folded; "
          "SymPy cse output counted with flebot's rules):\n")
    print("| function | flebot | SymPy | SymPy expressions -> cse replacements |")
    print("|---|---|---|---|")
    keys = ("add", "mul", "div", "neg", "transcendental", "sqrt")
    for r in rows:
        fb = r["flebot_breakdown"]
        fbs = "/".join(str(fb[k]) for k in keys) if fb else "-"
        print(f"| {r['function']} | {fbs} | {results[r['function']].flebot_rules.short()} "
              f"| {r['expressions']} -> {r['cse_replacements']} |")
    for s in skipped:
        print(f"\nskipped: {s}")


def print_check(rows, cfg):
    th, e, thd, ed = cfg
    print(f"\nCheck against `flebot eval --json` at theta = {th}, e = {e}, "
          f"theta_dot = {thd}, e_dot = {ed} (normwise relative error, tolerance 1e-9):\n")
    print("| flebot side | quantity | rel. error | ok |")
    print("|---|---|---:|---|")
    for src, name, err, ok in rows:
        print(f"| {src} | {name} | {err:.1e} | {'yes' if ok else 'NO'} |")
    bad = sum(not r[3] for r in rows)
    print(f"\ncheck: {len(rows) - bad}/{len(rows)} quantities agree")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(REPO / "models" / "flebot2.toml"),
                    help="spec TOML (default: models/flebot2.toml)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    ap.add_argument("--check", action="store_true",
                    help="compare the SymPy quantities with `flebot eval --json`")
    ap.add_argument("--only", metavar="F1,F2", help="only these functions")
    ap.add_argument("--flebot-dir", default=str(REPO), metavar="DIR",
                    help="the flebot checkout whose `cargo run` gives flebot's side "
                         "(default: this repository)")
    ap.add_argument("--selftest", action="store_true", help="check the op counter and exit")
    args = ap.parse_args(argv)
    if args.selftest:
        return 0 if selftest() else 1

    sys.setrecursionlimit(100_000)
    t_start = time.perf_counter()
    spec_path = Path(args.spec).resolve()
    flebot_dir = Path(args.flebot_dir).resolve()
    spec = Spec(spec_path)
    wanted = args.only.split(",") if args.only else FUNCTIONS

    rows, results, skipped = compare(spec_path, flebot_dir, wanted)
    print(f"## {spec.name} ({spec_path}): n_r = {spec.n_r}, n_f = {spec.n_f}, m = {spec.m}; "
          f"flebot from {flebot_dir}; sympy {sp.__version__}, "
          f"Python {sys.version.split()[0]}\n")
    print_tables(rows, results, skipped)

    check_rows, check_cmds, cfg = [], [], None
    if args.check:
        check_rows, check_cmds, cfg = check(spec_path, results, flebot_dir)
        print_check(check_rows, cfg)

    total_s = time.perf_counter() - t_start
    print(f"\nwhole run: {total_s:.1f} s")

    if args.json:
        data = {
            "spec": str(spec_path), "model": spec.name, "flebot_dir": str(flebot_dir),
            "n_r": spec.n_r, "n_f": spec.n_f, "m": spec.m,
            "sympy": sp.__version__, "python": sys.version.split()[0],
            "functions": rows, "skipped": skipped, "total_s": total_s,
        }
        if args.check:
            data["check"] = {
                "configuration": dict(zip(("theta", "e", "theta_dot", "e_dot"), cfg)),
                "commands": check_cmds,
                "tolerance": 1e-9,
                "rows": [{"source": s, "quantity": n, "rel_err": e, "ok": o}
                         for s, n, e, o in check_rows],
            }
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")
    return 1 if any(not r[3] for r in check_rows) else 0


if __name__ == "__main__":
    sys.exit(main())
