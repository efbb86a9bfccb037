"""The memory transport's key matching is zenoh's: a key expression (wildcards and all) against
a concrete key gives what ``zenoh.KeyExpr.intersects`` gives, whatever the chunks."""

from __future__ import annotations

import zenoh
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hsi.transport.memory import _matches

LITERAL = st.sampled_from(["hsi", "robot", "3", "30", "state", "odom", "a", "ab"])
EXPR_CHUNK = st.one_of(LITERAL, st.sampled_from(["*", "**", "a$*", "3$*", "$*b"]))


def canonical(chunks: list[str]) -> str | None:
    """The expression, or None when zenoh would refuse it (``**/**``, ``**/*``: not canonical)."""
    expr = "/".join(chunks)
    try:
        return str(zenoh.KeyExpr(expr)) if str(zenoh.KeyExpr.autocanonize(expr)) == expr else None
    except zenoh.ZError:
        return None


@settings(max_examples=400, deadline=None)
@given(st.lists(EXPR_CHUNK, min_size=1, max_size=5), st.lists(LITERAL, min_size=1, max_size=5))
def test_a_key_expression_matches_a_key_as_zenoh_says(expr_chunks, key_chunks):
    expr, key = canonical(expr_chunks), "/".join(key_chunks)
    assume(expr is not None)
    assert _matches(expr, key) == zenoh.KeyExpr(expr).intersects(zenoh.KeyExpr(key))


def test_the_prefix_test_answers_without_zenoh_only_for_a_different_literal_start():
    assert not _matches("hsi/robot/*/state", "hsi/world/status")
    assert _matches("hsi/robot/*/state", "hsi/robot/7/state")
    assert _matches("hsi/robot/**", "hsi/robot")  # (** is also no chunk at all)
    assert not _matches("hsi/robot/**", "hsi/robots")
    assert _matches("**", "anything/at/all")


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(LITERAL, min_size=1, max_size=4), min_size=1, max_size=8, unique_by=tuple),
       st.lists(EXPR_CHUNK, min_size=1, max_size=4))
def test_a_query_reaches_every_queryable_zenoh_would_and_only_those(served, expr_chunks):
    """The hub looks only at the served keys that end in a query's last chunk when that chunk has
    no wildcard: the replies are those of every key zenoh says the query meets, in the order served."""
    from hsi.transport.memory import MemoryHub

    expr = canonical(expr_chunks)
    assume(expr is not None)
    hub, keys = MemoryHub(), ["/".join(chunks) for chunks in served]
    for key in keys:
        hub.serve(key, lambda key=key: key.encode())
    hub.serve("hsi/silent", lambda: None)  # (says nothing)
    want = [key.encode() for key in keys if zenoh.KeyExpr(expr).intersects(zenoh.KeyExpr(key))]
    assert hub.query(expr) == want
