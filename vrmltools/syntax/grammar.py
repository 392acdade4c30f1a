"""Loading the grammar file into an LALR parser with the raw-model transformer inside it."""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files

from lark import Lark

from vrmltools.syntax.transform import Builder


def grammar_text() -> str:
    return files("vrmltools.grammars").joinpath("vrml97.lark").read_text("utf-8")


@lru_cache(maxsize=1)
def vrml97_parser() -> Lark:
    """The compiled grammar, reading UTF-8 bytes.  Its transformer is stateless, so sharing
    it is safe.

    ``cache=True`` is Lark's own cache of the LALR tables (a file in the temporary folder,
    keyed by the grammar text, the options and Lark's version): it saves about 0.2 s a run.
    """
    return Lark(
        grammar_text(),
        parser="lalr",
        lexer="contextual",
        start=["start", "value_start"],
        transformer=Builder(),
        propagate_positions=False,
        maybe_placeholders=False,
        # The reader passes the UTF-8 bytes decoded as Latin-1: one character a byte, so the
        # text costs no more than the bytes (a UTF-8 decode takes 2-4x once a character
        # beyond Latin-1 appears), columns count bytes, and tokens are cheap str slices
        # (with use_bytes, Lark makes each token's str from its bytes' repr).
        use_bytes=False,
        cache=True,
    )
