"""Bounded inputs under hostile values.

Each test counts the hostile inputs it tries (``TRIED``) and checks it tried as many as it
claims: the fixed lists below, and ``N`` examples per Hypothesis property (derandomized, so
the inputs and the counts are the same on every run).
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
import unicodedata
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from patience import patience
from quadmpc.argcheck import bounded_float, bounded_int, real_array, sanitize_name, truncate
from quadmpc.errors import ConfigError
from quadmpc.runtime.safeio import (
    MAX_CONFIG_BYTES,
    MAX_TOML_DEPTH,
    parse_toml_bounded,
    read_text_bounded,
    table_depth,
    toml_nesting_depth,
)

TRIED: Counter[str] = Counter()
N = 250  # Hypothesis examples per property test
HYP = settings(max_examples=N, derandomize=True, database=None, deadline=None,
               suppress_health_check=[HealthCheck.too_slow])

BAD_CHARS = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}


def _printable(s: str) -> bool:
    return "\x1b" not in s and not any(unicodedata.category(c) in BAD_CHARS for c in s)


def _bounded_call(fn: Any, *args: Any, timeout: float = 10.0) -> BaseException | object:
    """Run ``fn`` in a thread; fail (instead of hanging the suite) if it blocks."""
    box: list[Any] = []

    def target() -> None:
        try:
            box.append(fn(*args))
        except BaseException as exc:  # handed back to the test
            box.append(exc)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(patience(timeout))
    assert not th.is_alive(), f"{fn.__name__}{args} blocked for {patience(timeout):.0f} s"
    return box[0]


# ----------------------------------------------------------------------------- files
def _hostile_files(tmp: Path) -> list[tuple[str, str]]:
    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp / "big.toml"
    with big.open("wb") as fh:
        fh.truncate(MAX_CONFIG_BYTES + 1)  # sparse: costs no disk
    huge = tmp / "huge.toml"
    with huge.open("wb") as fh:
        fh.truncate(1 << 40)
    binary = tmp / "bin.toml"
    binary.write_bytes(b"a = 1\n\xff\xfe\x00")
    sock = tmp / "s.sock"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    (tmp / "zero-link.toml").symlink_to("/dev/zero")
    (tmp / "dangling.toml").symlink_to(tmp / "nowhere")
    return [("/dev/zero", "character device"), ("/dev/urandom", "character device"),
            ("/dev/null", "character device"), (str(fifo), "FIFO"),
            (str(tmp / "zero-link.toml"), "character device"), (str(sock), "socket"),
            (str(tmp), "folder"), (str(big), "the limit"), (str(huge), "the limit"),
            (str(binary), "not UTF-8"), (str(tmp / "missing.toml"), "cannot read"),
            (str(tmp / "dangling.toml"), "cannot read"), ("", "cannot read")]


def test_hostile_files_refused_without_hanging(tmp_path: Path) -> None:
    cases = _hostile_files(tmp_path)
    for path, why in cases:
        res = _bounded_call(read_text_bounded, path)
        assert isinstance(res, ConfigError), (path, res)
        assert why in str(res), (path, str(res))
        TRIED["files"] += 1
    assert TRIED["files"] == len(cases) == 13


def test_regular_file_up_to_the_limit_is_read(tmp_path: Path) -> None:
    p = tmp_path / "ok.toml"
    p.write_text("é" * 10)
    assert read_text_bounded(p) == "é" * 10
    p.write_bytes(b"a" * 64)
    assert read_text_bounded(p, limit=64) == "a" * 64
    with pytest.raises(ConfigError, match="65 bytes; the limit is 64"):
        p.write_bytes(b"a" * 65)
        read_text_bounded(p, limit=64)


def test_file_names_with_escapes_are_sanitized_in_messages(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as ei:
        read_text_bounded(tmp_path / "\x1b[2Jevil\nname.toml")
    assert _printable(str(ei.value))


# ------------------------------------------------------------------------------ TOML
def _nested(kind: str, d: int) -> str:
    """A document whose tables/arrays nest exactly ``d`` levels deep."""
    if kind == "header":  # d - 1 header parts and the key inside
        return ("[" + ".".join(["a"] * (d - 1)) + "]\n" if d > 1 else "") + "v = 1\n"
    if kind == "dotted":
        return ".".join(["a"] * d) + " = 1\n"
    if kind == "inline":
        return "a = " + "{b = " * (d - 1) + "1" + "}" * (d - 1) + "\n"
    if kind == "array":
        return "a = " + "[" * (d - 1) + "1" + "]" * (d - 1) + "\n"
    raise AssertionError(kind)


KINDS = ("header", "dotted", "inline", "array")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("depth", [5000, 100_000])
def test_deep_nesting_is_a_clear_error(kind: str, depth: int) -> None:
    with pytest.raises(ConfigError, match=f"more than {MAX_TOML_DEPTH} levels deep"):
        parse_toml_bounded(_nested(kind, depth), origin="file deep.toml")


def test_nesting_accepted_exactly_up_to_the_limit() -> None:
    for kind in KINDS:  # every kind and depth up to three times the limit: 4 x 48 documents
        for depth in range(1, 3 * MAX_TOML_DEPTH + 1):
            TRIED["toml_depth"] += 1
            text = _nested(kind, depth)
            if depth <= MAX_TOML_DEPTH:
                assert table_depth(parse_toml_bounded(text)) == depth
            else:
                with pytest.raises(ConfigError, match="levels deep"):
                    parse_toml_bounded(text)
    assert TRIED["toml_depth"] == len(KINDS) * 3 * MAX_TOML_DEPTH


TOML_BITS = st.sampled_from(["[", "]", "{", "}", "=", ".", "a", "b", "1", " ", "\n", "#",
                             '"', "'", '"""', "'''", "\\", ",", "[[", "]]", "\x00", "é"])


def test_arbitrary_text_parses_or_gives_a_config_error() -> None:
    @HYP
    @given(st.one_of(st.text(max_size=400), st.lists(TOML_BITS, max_size=400).map("".join)))
    def prop(text: str) -> None:
        TRIED["toml_text"] += 1
        try:
            data = parse_toml_bounded(text)
        except ConfigError:
            return
        assert isinstance(data, dict) and table_depth(data) <= MAX_TOML_DEPTH

    prop()
    assert TRIED["toml_text"] == N  # every example ran (and passed)


def test_nesting_depth_scan_skips_strings_comments_and_values() -> None:
    cases = {"": 0, "a = 1": 1, "a.b.c = 1": 3, "[a.b]\nc.d = 2": 2, "[[x.y]]": 2,
             "a = [[1], [2]]": 2, "a = {b.c = 1, d.e.f = 2}": 3, "a = [1.5, 2.5, 3.5]": 1,
             'a = "x.y.z.w"': 1, '"a.b.c".d = 1': 2, "a = 1.5 # x.y.z.q.r": 1,
             "x = 1979-05-27T07:32:00.999": 1, 'a = """\n[[[\n"""': 1, "a = '''[[['''": 1,
             'a = "[[[[" # {{{{\nb = \'[[[\'\n[t]\n': 1, 'a = "\\"[[["\n': 1}
    for text, depth in cases.items():
        assert toml_nesting_depth(text) == depth, text
        TRIED["toml_scan"] += 1
    assert parse_toml_bounded('a = "' + "[" * 5000 + '"\n') == {"a": "[" * 5000}


def test_hostile_documents_are_fast() -> None:
    # a whole 1 MiB of hostile structure is refused in well under a second on an idle core
    for text in ("[" * MAX_CONFIG_BYTES, "a." * (MAX_CONFIG_BYTES // 2) + "b = 1",
                 "[" + "a." * (MAX_CONFIG_BYTES // 2) + "b]", "a = " + "{b = " * 200_000,
                 '"' + "\\" * MAX_CONFIG_BYTES):
        t0 = time.perf_counter()
        with pytest.raises(ConfigError):
            parse_toml_bounded(text)
        TRIED["toml_big"] += 1
        assert time.perf_counter() - t0 < patience(60)  # a hang guard, not a speed claim


# ------------------------------------------------------------------ truncate and names
ANSI_ALPHABET = st.sampled_from(["\x1b", "[", "]", "3", "1", ";", "m", "H", "J", "\x07",
                                 "\\", "P", "\n", "\r", "\t", "\x00", "\x9b", "\u202e",
                                 "\u200b", "\ud800", "a", "é", "名", " "])
HOSTILE_TEXT = st.one_of(st.text(max_size=300),
                         st.lists(ANSI_ALPHABET, max_size=300).map("".join))


def test_sanitize_name_leaves_nothing_unprintable() -> None:
    @HYP
    @given(HOSTILE_TEXT, st.integers(1, 80))
    def prop(s: str, n: int) -> None:
        TRIED["sanitize"] += 1
        out = sanitize_name(s, n)
        assert _printable(out) and "\n" not in out
        assert len(out) <= n
        assert sanitize_name(out, n) == out  # idempotent

    prop()
    assert TRIED["sanitize"] == N  # every example ran (and passed)


def test_sanitize_name_examples() -> None:
    assert sanitize_name("circle") == "circle"
    assert sanitize_name("\x1b[31mred\x1b[0m\nname") == "red name"
    assert sanitize_name("\x1b]0;title\x07x") == "x"
    assert sanitize_name("a\u202eb") == "a?b"
    assert sanitize_name("x" * 300) == "x" * 199 + "…"


HOSTILE_VALUES = st.one_of(
    HOSTILE_TEXT, st.binary(max_size=300), st.floats(), st.integers(),
    st.complex_numbers(), st.none(),
    st.lists(st.one_of(st.integers(), HOSTILE_TEXT), max_size=50),
    st.dictionaries(HOSTILE_TEXT, st.integers(), max_size=20),
    st.lists(st.floats(), max_size=100).map(np.array))


def test_truncate_is_short_and_printable() -> None:
    @HYP
    @given(HOSTILE_VALUES, st.integers(8, 200))
    def prop(value: object, n: int) -> None:
        TRIED["truncate"] += 1
        out = truncate(value, n)
        assert len(out) <= n and _printable(out) and "\n" not in out

    prop()
    assert TRIED["truncate"] == N  # every example ran (and passed)


def test_truncate_of_huge_inputs_is_short() -> None:
    for value in ("x" * 10_000_000, list(range(1_000_000)), np.zeros((1000, 1000)),
                  {i: i for i in range(100_000)}, b"\x00" * 1_000_000):
        assert len(truncate(value)) <= 120
        TRIED["truncate_huge"] += 1

    class Hostile:
        def __repr__(self) -> str:
            raise RuntimeError("no")

    assert truncate(Hostile()).startswith("<Hostile")
    assert truncate("short") == "'short'"


# ------------------------------------------------------------------------------ bounds
NUMBERISH = st.one_of(st.integers(), st.floats(), st.booleans(), st.text(max_size=10),
                      st.none(), st.complex_numbers(), st.just(np.int64(7)),
                      st.just(np.float64("nan")), st.just(1e300), st.just(-1e308))


def test_bounded_int_accepts_only_integers_in_range() -> None:
    @HYP
    @given(NUMBERISH)
    def prop(value: object) -> None:
        TRIED["bounded_int"] += 1
        try:
            got = bounded_int("--horizon", value, 1, 200)
        except (TypeError, ValueError) as exc:
            assert "--horizon" in str(exc) and len(str(exc)) < 300
            return
        assert isinstance(got, int) and 1 <= got <= 200
        assert not isinstance(value, bool) and got == value

    prop()
    assert TRIED["bounded_int"] == N  # every example ran (and passed)


def test_bounded_float_accepts_only_finite_reals_in_range() -> None:
    @HYP
    @given(NUMBERISH)
    def prop(value: object) -> None:
        TRIED["bounded_float"] += 1
        try:
            got = bounded_float("mass_scale", value, 0.0, 10.0, lo_open=True)
        except (TypeError, ValueError) as exc:
            assert "mass_scale" in str(exc) and len(str(exc)) < 300
            return
        assert isinstance(got, float) and 0.0 < got <= 10.0 and math.isfinite(got)

    prop()
    assert TRIED["bounded_float"] == N  # every example ran (and passed)


def test_bounded_examples() -> None:
    assert bounded_int("n", 20.0, 1, 30) == 20
    for bad, err in ((True, TypeError), ("3", TypeError), (None, TypeError), (2.5, ValueError),
                     (0, ValueError), (100_000, ValueError), (float("inf"), ValueError)):
        with pytest.raises(err, match="horizon must be an integer in \\[1, 200\\]"):
            bounded_int("horizon", bad, 1, 200)
    with pytest.raises(ValueError, match=r"must be a finite number in \(0.0, inf\]"):
        bounded_float("mass_scale", 1e-300 * 0, 0.0, None, lo_open=True)
    assert bounded_float("d", 3) == 3.0


ARRAYISH = st.one_of(
    st.lists(st.floats(), min_size=12, max_size=12),
    st.lists(st.complex_numbers(), min_size=12, max_size=12),
    st.lists(st.integers(-10**20, 10**20), min_size=0, max_size=14),
    st.none(), st.text(max_size=5), st.just([[1.0] * 12]),
    st.lists(st.floats(-1e6, 1e6), min_size=12, max_size=12))


def test_real_array_refuses_complex_nonfinite_huge() -> None:
    @HYP
    @given(ARRAYISH)
    def prop(value: object) -> None:
        TRIED["real_array"] += 1
        try:
            out = real_array("x", value, (12,), max_abs=1e6)
        except (TypeError, ValueError) as exc:
            assert str(exc).startswith("x ")
            return
        assert out.shape == (12,) and out.dtype == np.float64
        assert np.all(np.isfinite(out)) and np.max(np.abs(out)) <= 1e6

    prop()
    assert TRIED["real_array"] == N  # every example ran (and passed)


def test_real_array_examples() -> None:
    with pytest.raises(TypeError, match="must be real"):
        real_array("x", np.zeros(12) + 0j)  # zero imaginary parts: still refused
    with pytest.raises(ValueError, match="magnitude 1e\\+308"):
        real_array("reference position", [1e308, 0, 0], (3,), max_abs=1e6)
    with pytest.raises(TypeError, match="got None"):
        real_array("reference", None)
