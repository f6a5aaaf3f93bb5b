"""A small grammar language for task networks (in the spirit of HTK's HParse).

A grammar names the order in which units may follow each other::

    $insert = INSERT WITHDRAW;            # a named sub-network
    sil (PLACE POSITION <$insert> REMOVE) sil

Syntax
------
``A B``          sequence
``A | B``        alternatives (lowest precedence)
``( ... )``      grouping
``[ ... ]``      optional (zero or one time)
``{ ... }``      zero or more times; the postfix ``*`` is the same
``< ... >``      one or more times; the postfix ``+`` is the same
``X?``           optional (postfix form of ``[X]``)
``$name = ...;`` a named sub-network, used later as ``$name``
``# ...``        a comment to the end of the line

Unit names are made of letters, digits and ``_ - . '``. The last statement is the main
expression (a trailing ``;`` is allowed). Every syntax error raises :class:`GrammarError`
with its line and column.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

__all__ = [
    "Alt",
    "Expr",
    "Grammar",
    "GrammarError",
    "Opt",
    "Ref",
    "Rep",
    "Seq",
    "Unit",
    "parse",
]


class GrammarError(ValueError):
    """A grammar could not be parsed; ``position`` is the 0-based character offset.

    Attributes
    ----------
    position : int
        Offset of the offending character in the grammar text.
    line, column : int
        1-based line and column of ``position``.
    """

    def __init__(self, message: str, text: str, position: int) -> None:
        position = max(0, min(position, len(text)))
        line = text.count("\n", 0, position) + 1
        line_start = text.rfind("\n", 0, position) + 1
        line_end = text.find("\n", position)
        src = text[line_start : len(text) if line_end < 0 else line_end]
        column = position - line_start + 1
        self.position = position
        self.line = line
        self.column = column
        super().__init__(
            f"grammar error at line {line}, column {column}: {message}\n  {src}\n  "
            f"{' ' * (column - 1)}^"
        )


# ---------------------------------------------------------------------------------- syntax tree
@dataclass(frozen=True)
class Unit:
    """A unit (gesteme) name."""

    name: str
    pos: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Ref:
    """A reference ``$name`` to a named sub-network."""

    name: str
    pos: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Seq:
    """A sequence of expressions."""

    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Alt:
    """Alternatives: exactly one of the items."""

    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Opt:
    """The item zero or one time."""

    item: Expr


@dataclass(frozen=True)
class Rep:
    """The item ``min_count`` (0 or 1) or more times."""

    item: Expr
    min_count: int = 1
    pos: int = field(default=0, compare=False)


Expr = Unit | Ref | Seq | Alt | Opt | Rep

# ---------------------------------------------------------------------------------- tokenizer
_TOKEN = re.compile(
    r"(?P<ws>\s+)|(?P<comment>\#[^\n]*)|(?P<var>\$[A-Za-z0-9_][A-Za-z0-9_.'\-]*)"
    r"|(?P<name>[A-Za-z0-9_][A-Za-z0-9_.'\-]*)|(?P<op>[=;()\[\]{}<>|+*?])"
)
_CLOSE = {"(": ")", "[": "]", "{": "}", "<": ">"}
_WHAT = {"(": "group", "[": "optional", "{": "zero-or-more", "<": "one-or-more"}


@dataclass(frozen=True)
class _Tok:
    kind: str  # "var", "name", "op", "eof"
    value: str
    pos: int


def _tokenize(text: str) -> list[_Tok]:
    toks: list[_Tok] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            ch = text[pos]
            hint = " (a `$` must be followed by a name)" if ch == "$" else ""
            raise GrammarError(f"unexpected character {ch!r}{hint}", text, pos)
        kind = m.lastgroup
        assert kind is not None
        if kind not in ("ws", "comment"):
            toks.append(_Tok(kind, m.group(), pos))
        pos = m.end()
    toks.append(_Tok("eof", "", len(text)))
    return toks


# ---------------------------------------------------------------------------------- parser
class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0

    def peek(self, k: int = 0) -> _Tok:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def take(self) -> _Tok:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def fail(self, message: str, tok: _Tok | None = None) -> GrammarError:
        tok = tok or self.peek()
        return GrammarError(message, self.text, tok.pos)

    @staticmethod
    def describe(tok: _Tok) -> str:
        return "the end of the grammar" if tok.kind == "eof" else repr(tok.value)

    def program(self) -> tuple[dict[str, Expr], dict[str, int], Expr]:
        defs: dict[str, Expr] = {}
        def_pos: dict[str, int] = {}
        if self.peek().kind == "eof":
            raise self.fail("the grammar is empty; write at least one unit name")
        while self.peek().kind == "var" and self.peek(1).value == "=":
            name_tok = self.take()
            name = name_tok.value[1:]
            if name in defs:
                raise self.fail(f"sub-network `${name}` is defined twice", name_tok)
            self.take()  # '='
            defs[name] = self.expr()
            def_pos[name] = name_tok.pos
            if self.peek().value != ";":
                raise self.fail(
                    f"expected `;` to end the definition of `${name}`; found "
                    f"{self.describe(self.peek())}"
                )
            self.take()
            if self.peek().kind == "eof":
                raise self.fail(
                    "the grammar has definitions but no main expression after them; add one"
                )
        main = self.expr()
        if self.peek().value == ";":
            self.take()
        tok = self.peek()
        if tok.kind != "eof":
            if tok.kind == "var" and self.peek(1).value == "=":
                raise self.fail("definitions must come before the main expression", tok)
            raise self.fail(f"unexpected {self.describe(tok)} after the main expression", tok)
        return defs, def_pos, main

    def expr(self) -> Expr:
        items = [self.seq()]
        while self.peek().value == "|":
            self.take()
            items.append(self.seq())
        return items[0] if len(items) == 1 else Alt(tuple(items))

    def seq(self) -> Expr:
        items: list[Expr] = []
        while True:
            tok = self.peek()
            if tok.kind in ("name", "var") or tok.value in _CLOSE:
                items.append(self.postfix())
            else:
                break
        if not items:
            tok = self.peek()
            raise self.fail(f"expected a unit name, `$name` or `(`; found {self.describe(tok)}")
        return items[0] if len(items) == 1 else Seq(tuple(items))

    def postfix(self) -> Expr:
        node = self.primary()
        while self.peek().value in ("+", "*", "?"):
            op = self.take()
            if op.value == "?":
                node = Opt(node)
            else:
                node = Rep(node, 1 if op.value == "+" else 0, op.pos)
        return node

    def primary(self) -> Expr:
        tok = self.take()
        if tok.kind == "name":
            return Unit(tok.value, tok.pos)
        if tok.kind == "var":
            return Ref(tok.value[1:], tok.pos)
        if tok.value in _CLOSE:
            close = _CLOSE[tok.value]
            if self.peek().value == close:
                raise self.fail(f"empty {_WHAT[tok.value]} `{tok.value}{close}`", tok)
            inner = self.expr()
            end = self.peek()
            if end.value != close:
                where = f"line {self._line(tok.pos)}, column {self._col(tok.pos)}"
                raise self.fail(
                    f"expected `{close}` to close the `{tok.value}` opened at {where}; found "
                    f"{self.describe(end)}"
                )
            self.take()
            if tok.value == "[":
                return Opt(inner)
            if tok.value in "{<":
                return Rep(inner, 0 if tok.value == "{" else 1, tok.pos)
            return inner
        raise self.fail(f"expected a unit name, `$name` or `(`; found {self.describe(tok)}", tok)

    def _line(self, pos: int) -> int:
        return self.text.count("\n", 0, pos) + 1

    def _col(self, pos: int) -> int:
        return pos - (self.text.rfind("\n", 0, pos) + 1) + 1


# ---------------------------------------------------------------------------------- semantics
def _nullable(expr: Expr) -> bool:
    if isinstance(expr, Unit):
        return False
    if isinstance(expr, Seq):
        return all(_nullable(e) for e in expr.items)
    if isinstance(expr, Alt):
        return any(_nullable(e) for e in expr.items)
    if isinstance(expr, Opt):
        return True
    if isinstance(expr, Rep):
        return expr.min_count == 0 or _nullable(expr.item)
    raise TypeError(f"unresolved expression {expr!r}")


def _resolve(
    expr: Expr, defs: dict[str, Expr], text: str, stack: tuple[str, ...], done: dict[str, Expr]
) -> Expr:
    if isinstance(expr, Unit):
        return expr
    if isinstance(expr, Ref):
        if expr.name not in defs:
            known = ", ".join(f"${n}" for n in defs) or "none"
            raise GrammarError(
                f"`${expr.name}` is not defined (defined: {known}); define it with "
                f"`${expr.name} = ...;` before the main expression",
                text,
                expr.pos,
            )
        if expr.name in stack:
            raise GrammarError(
                f"sub-network `${expr.name}` refers to itself "
                f"({' -> '.join('$' + s for s in (*stack, expr.name))}); use `< >` or `+` "
                "for repetition instead",
                text,
                expr.pos,
            )
        if expr.name not in done:
            done[expr.name] = _resolve(defs[expr.name], defs, text, (*stack, expr.name), done)
        return done[expr.name]
    if isinstance(expr, Seq):
        return Seq(tuple(_resolve(e, defs, text, stack, done) for e in expr.items))
    if isinstance(expr, Alt):
        return Alt(tuple(_resolve(e, defs, text, stack, done) for e in expr.items))
    if isinstance(expr, Opt):
        return Opt(_resolve(expr.item, defs, text, stack, done))
    item = _resolve(expr.item, defs, text, stack, done)
    if _nullable(item):
        raise GrammarError(
            "a repeated expression must not match the empty sequence (it holds only optional "
            "parts); make one of its units required",
            text,
            expr.pos,
        )
    return Rep(item, expr.min_count, expr.pos)


def _units(expr: Expr, out: dict[str, None]) -> None:
    if isinstance(expr, Unit):
        out.setdefault(expr.name, None)
    elif isinstance(expr, Seq | Alt):
        for e in expr.items:
            _units(e, out)
    elif isinstance(expr, Opt | Rep):
        _units(expr.item, out)


@dataclass(frozen=True)
class Grammar:
    """A parsed grammar: its main expression with every ``$name`` substituted.

    Attributes
    ----------
    source : str
        The grammar text.
    definitions : dict of str to Expr
        The named sub-networks as written.
    expr : Expr
        The main expression, references resolved.
    """

    source: str
    definitions: dict[str, Expr]
    expr: Expr

    @property
    def units(self) -> list[str]:
        """Unit names in order of first appearance."""
        out: dict[str, None] = {}
        _units(self.expr, out)
        return list(out)

    def accepts(self, sequence: list[str] | tuple[str, ...]) -> bool:
        """Whether the grammar generates exactly this unit sequence.

        Parameters
        ----------
        sequence : list of str

        Returns
        -------
        bool
        """
        return len(sequence) in _match(self.expr, tuple(sequence), 0)

    def to_network(self):  # noqa: ANN201 (avoids an import cycle in the annotation)
        """Compile into a :class:`~bayes_intent.network.graph.WordNetwork`."""
        from bayes_intent.network.graph import WordNetwork

        return WordNetwork.from_expr(self.expr)


def _match(expr: Expr, seq: tuple[str, ...], i: int) -> set[int]:
    """End positions reachable by matching ``expr`` from position ``i`` (a direct recognizer)."""
    if isinstance(expr, Unit):
        return {i + 1} if i < len(seq) and seq[i] == expr.name else set()
    if isinstance(expr, Seq):
        pos = {i}
        for e in expr.items:
            pos = set().union(*(_match(e, seq, p) for p in pos)) if pos else set()
        return pos
    if isinstance(expr, Alt):
        return set().union(*(_match(e, seq, i) for e in expr.items))
    if isinstance(expr, Opt):
        return {i} | _match(expr.item, seq, i)
    if isinstance(expr, Rep):
        reached: set[int] = {i} if expr.min_count == 0 else set()
        frontier = _match(expr.item, seq, i)
        while frontier - reached:
            new = frontier - reached
            reached |= new
            frontier = set().union(*(_match(expr.item, seq, p) for p in new))
        return reached
    raise TypeError(f"unresolved expression {expr!r}")


def parse(text: str) -> Grammar:
    """Parse a grammar.

    Parameters
    ----------
    text : str
        Grammar source (see the module documentation for the syntax).

    Returns
    -------
    Grammar

    Raises
    ------
    GrammarError
        With the line and column of the first problem.

    Examples
    --------
    >>> g = parse("sil (PLACE POSITION (INSERT WITHDRAW)+ REMOVE) sil")
    >>> g.units
    ['sil', 'PLACE', 'POSITION', 'INSERT', 'WITHDRAW', 'REMOVE']
    >>> g.accepts("sil PLACE POSITION INSERT WITHDRAW INSERT WITHDRAW REMOVE sil".split())
    True
    """
    if not isinstance(text, str):
        raise TypeError(f"`text` must be a grammar string; got {type(text).__name__}")
    parser = _Parser(text)
    defs, _, main = parser.program()
    done: dict[str, Expr] = {}
    for name in defs:
        done[name] = _resolve(Ref(name), defs, text, (), done)
    expr = _resolve(main, defs, text, (), done)
    return Grammar(text, defs, expr)
