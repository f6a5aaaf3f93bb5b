import itertools

import pytest

from bayes_intent.network import (
    GrammarError,
    WordNetwork,
    bigram_network,
    free_network,
    linear_network,
    parse,
)
from bayes_intent.network.grammar import Alt, Opt, Rep, Seq, Unit


def language(grammar, alphabet, max_len):
    """All sequences up to max_len accepted by the direct recognizer (oracle 1)."""
    out = set()
    for n in range(max_len + 1):
        for seq in itertools.product(alphabet, repeat=n):
            if grammar.accepts(list(seq)):
                out.add(seq)
    return out


GRAMMARS = [
    "sil (PLACE POSITION (INSERT WITHDRAW)+ REMOVE) sil",
    "A | B C | [D] E",
    "{A B} C",
    "<A | B> [C]",
    "A* B+ C?",
    "$x = A B; $y = $x | C; <$y> D",
    "(A [B])+ C",
    "sil <A | B | sil> sil",
]


@pytest.mark.parametrize("text", GRAMMARS)
def test_network_language_equals_recognizer(text):
    g = parse(text)
    net = g.to_network()
    net.validate()
    alphabet = g.units
    max_len = 5 if len(alphabet) <= 4 else 4
    paths = set(net.paths(max_len))  # oracle 2: graph search over the compiled word network
    assert paths == language(g, alphabet, max_len)


def test_example_parse_tree():
    g = parse("sil (PLACE POSITION (INSERT WITHDRAW)+ REMOVE) sil")
    assert g.expr == Seq(
        (
            Unit("sil"),
            Seq(
                (
                    Unit("PLACE"),
                    Unit("POSITION"),
                    Rep(Seq((Unit("INSERT"), Unit("WITHDRAW"))), 1),
                    Unit("REMOVE"),
                )
            ),
            Unit("sil"),
        )
    )
    assert g.accepts("sil PLACE POSITION INSERT WITHDRAW INSERT WITHDRAW REMOVE sil".split())
    assert not g.accepts("sil PLACE POSITION REMOVE sil".split())


def test_precedence_and_forms():
    assert parse("A B | C").expr == Alt((Seq((Unit("A"), Unit("B"))), Unit("C")))
    assert parse("[A]").expr == Opt(Unit("A"))
    assert parse("{A}").expr == parse("A*").expr == Rep(Unit("A"), 0)
    assert parse("<A>").expr == parse("A+").expr == Rep(Unit("A"), 1)
    assert parse("A # comment\n B;").units == ["A", "B"]


def test_hand_counted_languages():
    assert set(parse("A [B] C").to_network().paths(4)) == {("A", "C"), ("A", "B", "C")}
    assert set(parse("<A> B").to_network().paths(3)) == {("A", "B"), ("A", "A", "B")}
    assert set(parse("A|B").to_network().paths(3)) == {("A",), ("B",)}


@pytest.mark.parametrize(
    ("text", "match", "line", "column"),
    [
        ("", "empty", 1, 1),
        ("A (B C", r"expected `\)` to close the `\(` opened at line 1, column 3", 1, 7),
        ("A [B C)", r"expected `\]`", 1, 7),
        ("A | | B", "expected a unit name", 1, 5),
        ("A ()", r"empty group `\(\)`", 1, 3),
        ("A\n  B ) C", r"unexpected '\)' after the main expression", 2, 5),
        ("A $missing", r"`\$missing` is not defined", 1, 3),
        ("$a = A $a; $a", "refers to itself", 1, 8),
        ("$a = A; $a = B; $a", "defined twice", 1, 9),
        ("$a = A", "expected `;` to end the definition", 1, 7),
        ("$a = A;", "no main expression", 1, 8),
        ("A; $a = B; $a", "definitions must come before", 1, 4),
        ("A & B", "unexpected character '&'", 1, 3),
        ("A $ B", r"a `\$` must be followed by a name", 1, 3),
        ("[A]+ B", "must not match the empty sequence", 1, 4),
        ("{[A] [B]}", "must not match the empty sequence", 1, 1),
        ("A = B", "unexpected '='", 1, 3),
    ],
)
def test_syntax_errors_have_positions(text, match, line, column):
    with pytest.raises(GrammarError, match=match) as info:
        parse(text)
    assert (info.value.line, info.value.column) == (line, column)
    assert f"line {line}, column {column}" in str(info.value)


def test_parse_type_error():
    with pytest.raises(TypeError, match="`text` must be a grammar string"):
        parse(3)


def test_linear_and_free_networks():
    assert linear_network(["A", "B", "A"]).paths(5) == [("A", "B", "A")]
    free = free_network(["A", "B"], silence="sil")
    paths = set(free.paths(3))
    assert ("sil", "A", "sil") in paths and ("B", "A") in paths and ("A",) in paths
    assert ("sil",) not in paths and ("sil", "sil") not in paths
    with pytest.raises(ValueError, match="at least one unit"):
        free_network([])
    with pytest.raises(TypeError, match="list of unit names"):
        linear_network("AB")


def test_bigram_probabilities_hand_counted():
    import numpy as np

    net = bigram_network([["A", "B"], ["A", "A", "B"]], smoothing=0.0)
    w = {
        (net.labels[s] or ("<s>" if s == net.start else "</s>"), net.labels[d] or "</s>"): lw
        for s, d, lw in net.arcs
    }
    # counts: <s>->A 2; A->B 2, A->A 1; B-></s> 2
    assert np.isclose(w[("<s>", "A")], 0.0)
    assert np.isclose(w[("A", "B")], np.log(2 / 3))
    assert np.isclose(w[("A", "A")], np.log(1 / 3))
    assert np.isclose(w[("B", "</s>")], 0.0)
    assert ("B", "A") not in w
    smooth = bigram_network([["A", "B"]], smoothing=1.0)
    ws = {(smooth.labels[s], smooth.labels[d]): lw for s, d, lw in smooth.arcs}
    assert np.isclose(ws[("A", "B")], np.log(2 / 4))  # (1 + 1) / (1 + 3 outcomes)
    with pytest.raises(ValueError, match="`smoothing` must be a finite number"):
        bigram_network([["A"]], smoothing=-1)
    with pytest.raises(ValueError, match="not among `units`"):
        bigram_network([["A", "C"]], units=["A"])


def test_word_network_validation():
    net = WordNetwork(["A", None, None], [(1, 2, 0.0), (2, 1, 0.0), (1, 0, 0.0)], start=1, end=2)
    with pytest.raises(ValueError, match="form a cycle that emits nothing"):
        net.validate()
    bad = WordNetwork(["A", None], [(1, 0, 0.0)], start=0, end=1)
    with pytest.raises(ValueError, match="start node must be a null node"):
        bad.validate()
    bad2 = WordNetwork([None, None], [(0, 5, 0.0)], start=0, end=1)
    with pytest.raises(ValueError, match="outside"):
        bad2.validate()
