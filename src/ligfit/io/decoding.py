"""Decoding a testing-machine export's bytes to text, and naming its encoding.

Exports come in UTF-8 (with or without a byte-order mark), UTF-16, or a legacy code page
(Shift-JIS, GB18030, cp949, the Cyrillic cp1251, KOI8-R and cp866, cp1252).
:func:`decode_detected` picks the encoding and says how; :func:`mojibake_hint` names the
likely encoding when column names read garbled.
This module knows bytes and scripts, not tables (the table finder is :mod:`ligfit.io.text`).
"""

from __future__ import annotations

import re
from pathlib import Path

from ..core.errors import InputFileError
from .units import nfkc

#: Control characters other than tab, line feed, vertical tab, form feed and carriage return.
CONTROL = re.compile(r"[\x00-\x08\x0e-\x1f]")


def decode(raw: bytes, path: Path | str, encoding: str | None = None) -> str:
    """Decode an export's bytes: BOM, then UTF-8, then Shift-JIS (if Japanese), then cp1252.

    Raises
    ------
    InputFileError
        For an empty file, a binary file, or an encoding that does not fit.
    """
    return decode_detected(raw, path, encoding)[0]


def decode_detected(raw: bytes, path: Path | str, encoding: str | None = None
                    ) -> tuple[str, str]:
    """:func:`decode`, also returning the encoding used (and how it was chosen).

    Detection: a byte-order mark (UTF-8, UTF-16), UTF-16 without one (every other byte
    NUL), strict UTF-8, then the candidates of :data:`LEGACY_ENCODINGS` (Shift-JIS,
    GB18030, cp949, cp1252) judged by :func:`_plausibility`; latin-1 as the last resort.
    NUL and other control bytes up to 1 % of the text are kept here (the table finder
    removes them with a note); more is a binary file.
    """
    if not raw.strip():
        raise InputFileError(path, "the file is empty", "export the test data again")
    if encoding:
        try:
            return raw.decode(encoding), f"{encoding} (as asked)"
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputFileError(
                path, f"cannot be decoded as {encoding} ({exc.__class__.__name__})",
                "set the right [import] encoding in the manifest (or --encoding) or remove "
                "it to detect it",
            ) from None
    if raw.startswith(b"\xef\xbb\xbf"):
        text, enc = raw[3:].decode("utf-8", errors="replace"), "utf-8 (byte-order mark)"
    elif raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        text, enc = raw.decode("utf-16", errors="replace"), "utf-16 (byte-order mark)"
    elif (bom_less := _utf16_without_bom(raw)) is not None:
        text, enc = raw.decode(bom_less, errors="replace"), f"{bom_less} (no byte-order mark)"
    else:
        try:
            text, enc = raw.decode("utf-8"), "utf-8"
        except UnicodeDecodeError:
            text, enc = _decode_legacy(raw)
    sample = text[:65536]
    controls = len(CONTROL.findall(sample))
    if controls > 0.01 * len(sample):
        raise InputFileError(path, "is a binary file, not a text export",
                             "export the curve as CSV or text from the testing software")
    return text, enc


#: Legacy (non-UTF) encodings tried when a file is not UTF-8, in order of preference on a tie.
LEGACY_ENCODINGS = ("shift_jis", "gb18030", "cp949", "cp1251", "koi8_r", "cp866", "cp1252")
#: The Cyrillic code pages (Russian, Ukrainian, Bulgarian ... exports).
CYRILLIC_ENCODINGS = ("cp1251", "koi8_r", "cp866")
#: Channel names and units whose presence in a decoding is strong evidence for it
#: (Japanese, Chinese and Korean exports), after NFKC normalisation.
CJK_WORDS = ("試験力", "荷重", "ストローク", "変位", "時間", "経過時間", "ひずみ", "応力", "伸び",
             "时间", "位移", "变形", "负荷", "应变", "应力", "试验力", "伸长", "力",
             "시간", "변위", "하중", "응력", "변형률", "秒",
             # Cyrillic (Russian) channel names, compared case-folded
             "время", "сила", "нагрузка", "усилие", "удлинение", "перемещение",
             "деформация", "напряжение", "мм", "сек")
_CYRILLIC = re.compile(r"[\u0400-\u04ff]")
_HAN = re.compile(r"[\u4e00-\u9fff]")
_KANA = re.compile(r"[\u3040-\u30ff]")
_HALF_KANA = re.compile(r"[\uff66-\uff9f]")
_HALF_KANA_WORD = re.compile(r"[\uff66-\uff9f]{2,}")
#: symbols of Western exports that stand alone (``± 0.5``, ``23 °C``)
_WESTERN_SYMBOLS = frozenset("°±µ²³·×÷§")
_ENC_NAMES = {"shift_jis": "shift_jis (Japanese)", "gb18030": "gb18030 (Chinese, GBK)",
              "cp949": "cp949 (Korean)", "cp1251": "cp1251 (Cyrillic, Windows)",
              "koi8_r": "koi8_r (Cyrillic, KOI8-R)", "cp866": "cp866 (Cyrillic, DOS)",
              "cp1252": "cp1252 (Western European)"}


def _utf16_without_bom(raw: bytes) -> str | None:
    """``utf-16-le``/``-be`` when nearly every other byte of the head is NUL, else None."""
    head = raw[:4096]
    if len(head) < 8:
        return None
    even, odd = head[0::2], head[1::2]
    if odd.count(0) > 0.6 * len(odd) and even.count(0) < 0.1 * len(even):
        return "utf-16-le"
    if even.count(0) > 0.6 * len(even) and odd.count(0) < 0.1 * len(odd):
        return "utf-16-be"
    return None


def _beside_latin(left: str, right: str) -> bool:
    """Whether an ASCII letter is on either side."""
    return (left.isascii() and left.isalpha()) or (right.isascii() and right.isalpha())


def _char_fits(ch: str, left: str, right: str, encoding: str) -> bool:
    """Whether the non-ASCII character ``ch`` between ``left`` and ``right`` looks like real
    text in ``encoding`` (see :func:`_plausibility`)."""
    if encoding in CYRILLIC_ENCODINGS:
        if not _CYRILLIC.match(ch):
            return ch in "№°±µ" and left.isascii() and right.isascii()
        # a letter of a Cyrillic word: no Latin letter beside it, and a capital only at
        # the start of a word or inside a word of capitals (KOI8-R read as cp1251 mixes
        # the case inside words: 'вРЕНЯ')
        upper_inside = ch.isupper() and left.isalpha() and left.islower()
        return not _beside_latin(left, right) and not upper_inside
    if encoding == "cp1252":
        if ch in _WESTERN_SYMBOLS:  # '± 0.5', '23 °C', 'µm': not beside other bytes
            return left.isascii() and right.isascii()
        return _beside_latin(left, right)  # a letter of a word: 'Prüfzeit', 'Länge'
    mixed = bool(_HALF_KANA.match(ch)) and bool(
        _HAN.match(left) or _HAN.match(right)) or bool(_HAN.match(ch)) and bool(
        _HALF_KANA.match(left) or _HALF_KANA.match(right))
    return not _beside_latin(left, right) and not mixed and not 0x80 <= ord(ch) < 0x100


def _plausibility(text: str, encoding: str) -> float:
    """How much ``text`` looks like real text in ``encoding`` (0 .. 1).

    Mojibake mixes scripts inside one word: a Chinese character between Latin letters
    (cp1252 ``Prüfzeit`` read as GB18030), half-width katakana beside kanji (GBK read as
    Shift-JIS), accented capitals and symbols with no Latin letter beside them (GBK read as
    cp1252, ``Ê±¼ä``).  The score is the fraction of non-ASCII characters that sit in a
    word of one script (CJK decodings), or next to an ASCII letter (cp1252; a symbol such as
    ``°`` or ``±`` between ASCII characters).
    """
    chars = [(i, ch) for i, ch in enumerate(text[:65536]) if ord(ch) > 127]
    if not chars:
        return 1.0
    good = 0
    for i, ch in chars:
        left = text[i - 1] if i > 0 else " "
        right = text[i + 1] if i + 1 < len(text) else " "
        good += _char_fits(ch, left, right, encoding)
    return good / len(chars)


def _decode_legacy(raw: bytes) -> tuple[str, str]:
    """Pick the legacy encoding of a non-UTF-8 export (see :func:`decode_detected`).

    The choice is made on the head of the file (256 kB, cut at a line end); the whole file
    is then decoded once with it (or, should a later byte not fit, the next that does).
    """
    head = raw[:262144]
    if len(raw) > len(head) and b"\n" in head:
        head = head[:head.rindex(b"\n") + 1]
    text, enc, name = _choose_legacy(head)
    if len(head) == len(raw):
        return text, name
    order = [enc, *(e for e in LEGACY_ENCODINGS if e != enc), "latin-1"]
    for e in order:
        try:
            full = raw.decode(e)
        except UnicodeDecodeError:
            continue
        return full, name if e == enc else f"{e} (not UTF-8; {enc} fits the head only)"
    return raw.decode("latin-1"), "latin-1 (not UTF-8 or cp1252)"  # pragma: no cover


def _choose_legacy(raw: bytes) -> tuple[str, str, str]:
    """(text, codec, description) of the best legacy decoding of ``raw``."""
    decoded: dict[str, str] = {}
    for enc in LEGACY_ENCODINGS:
        try:
            decoded[enc] = raw.decode(enc)
        except UnicodeDecodeError:
            continue
    if not decoded:
        return raw.decode("latin-1"), "latin-1", "latin-1 (not UTF-8 or cp1252)"
    return _by_channel_words(decoded) or _by_plausibility(decoded) or (
        raw.decode("latin-1"), "latin-1", "latin-1 (not UTF-8 or cp1252)")


def _by_channel_words(decoded: dict[str, str]) -> tuple[str, str, str] | None:
    """The CJK decoding in which most known channel names (:data:`CJK_WORDS`) appear (the
    more plausible on a tie); None when none appears."""
    words = {e: sum(nfkc(t[:65536]).casefold().count(w) for w in CJK_WORDS)
             for e, t in decoded.items() if e != "cp1252"}
    if not words or max(words.values()) == 0:
        return None
    best = max(words, key=lambda e: (words[e], _plausibility(decoded[e], e)))
    return decoded[best], best, f"{_ENC_NAMES[best]}, not UTF-8: its channel names decode"


def _by_plausibility(decoded: dict[str, str]) -> tuple[str, str, str] | None:
    """The decoding that reads as real text (:func:`_plausibility`): cp1252 from 0.5, a
    CJK one from 0.8 with kana (Shift-JIS) or two Han characters (GB18030), or Shift-JIS
    with a half-width katakana word; else cp1252 if it decodes at all; else None."""
    score = {e: _plausibility(t, e) for e, t in decoded.items()}
    if "cp1252" in score and score["cp1252"] >= 0.5:
        return decoded["cp1252"], "cp1252", "cp1252 (not UTF-8)"
    cyr = [e for e in CYRILLIC_ENCODINGS if e in score and score[e] >= 0.8
           and len(_CYRILLIC.findall(decoded[e])) >= 2]
    if cyr:
        best = max(cyr, key=lambda e: (score[e], -CYRILLIC_ENCODINGS.index(e)))
        return decoded[best], best, f"{_ENC_NAMES[best]}, not UTF-8"
    cjk = [e for e in ("shift_jis", "gb18030") if e in score and score[e] >= 0.8 and (
        _KANA.search(decoded[e]) if e == "shift_jis" else len(_HAN.findall(decoded[e])) >= 2)]
    if not cjk and "shift_jis" in score and score["shift_jis"] >= 0.8 and _HALF_KANA_WORD.search(
            decoded["shift_jis"]):
        cjk = ["shift_jis"]
    if cjk:
        return decoded[cjk[0]], cjk[0], f"{_ENC_NAMES[cjk[0]]}, not UTF-8"
    if "cp1252" in decoded:
        return decoded["cp1252"], "cp1252", "cp1252 (not UTF-8)"
    return None


def mojibake_hint(raw: bytes, names: list[str], encoding_used: str) -> str:
    """When ``names`` look like mojibake, the encoding they probably are in, in words.

    Returns ``""`` when the names do not look garbled or no other encoding explains them.
    """
    joined = " ".join(names)
    non_ascii = [c for c in joined if ord(c) > 127]
    if not non_ascii or _plausibility(joined, "cp1252" if "cp1252" in encoding_used
                                      or "latin" in encoding_used else "gb18030") >= 0.5:
        if "\ufffd" not in joined:
            return ""
    hits: dict[str, tuple[int, float]] = {}
    for enc in ("utf-8", *LEGACY_ENCODINGS):
        if encoding_used.startswith(enc):
            continue
        try:
            t = raw[:65536].decode(enc)
        except UnicodeDecodeError:
            continue
        n = sum(nfkc(t).casefold().count(w) for w in CJK_WORDS)
        if n:
            hits[enc] = (n, _plausibility(t, enc))
    if hits:
        enc = max(hits, key=lambda e: hits[e])
        return (f"the column names look garbled (mojibake of another encoding): the file "
                f"is probably {_ENC_NAMES.get(enc, enc)}; set [import] encoding = "
                f"\"{enc}\" in the manifest (or --encoding {enc})")
    return ("the column names look garbled (mojibake): set the file's encoding with "
            "[import] encoding in the manifest (or --encoding), e.g. gb18030, shift_jis, cp1251, "
            "cp1252")
