"""Limits on model files, and the scan that enforces them before TOML is parsed.

The limits are checked by one linear scan of the text before :mod:`tomllib`
reads it (tomllib's time grows with the square of a dotted key's length, and
its recursion with nesting), each refusal one
:class:`~bondgraph.exceptions.ModelFileError` naming the file and the line.
A model of a thousand-cell ladder (5,000 elements, 5,000 bonds) is 460 kB,
46,000 lines, 150,000 tokens and 10,000 tables.  :class:`_LineMap` also
records the line of every table and key, for the reader's messages.

Examples
--------
>>> MAX_FILE_SIZE, MAX_ELEMENTS
(2000000, 20000)
"""

import re

from .exceptions import ModelFileError
from .expressions import quote

__all__ = [
    "MAX_FILE_SIZE", "MAX_LINES", "MAX_TOKENS", "MAX_KEY_PARTS", "MAX_NESTING", "MAX_TABLES",
    "MAX_ELEMENTS", "MAX_BONDS", "MAX_NUMBER_DIGITS",
]

#: Largest model file accepted, in bytes (tomllib reads about 1 MB a second).
MAX_FILE_SIZE = 2_000_000
#: Most lines in a model file.
MAX_LINES = 200_000
#: Most tokens (keys, values, brackets, punctuation) in a model file.
MAX_TOKENS = 400_000
#: Most parts of a dotted key or table header (``rates.P`` has 2).
MAX_KEY_PARTS = 8
#: Deepest nesting of arrays and inline tables in a value.
MAX_NESTING = 32
#: Most table headers (``[...]`` and ``[[...]]``) in a model file.
MAX_TABLES = 50_000
#: Most ``[[element]]`` tables (or elements, however written).
MAX_ELEMENTS = 20_000
#: Most ``[[bond]]`` tables (or bonds, however written).
MAX_BONDS = 40_000
#: Most digits in a row in a number written outside quotes; Python refuses
#: integers of more than 4,300 digits, and none this long is a useful model
#: number.  A larger number is written with an exponent.
MAX_NUMBER_DIGITS = 100


class _LineMap:
    """Line numbers of tables and keys, from one linear scan of the raw text.

    ``arrays["element"][k]`` maps ``""`` to the line of the k-th
    ``[[element]]`` header and each key (``"law"``, ``"rates.P"``) to its
    line.  The scan is a tokenizer, not a TOML parser: it reads strings,
    comments, keys, table headers and brackets, and leaves the syntax to
    :mod:`tomllib`.  It also enforces the structural limits (lines, tokens,
    dotted key parts, nesting, tables, elements, bonds, digits of a number)
    before tomllib sees the text, raising :class:`ModelFileError` naming the
    file and the line.  When its count of tables differs from the parsed
    data's, the lines of that array are not used.
    """

    # Every alternative starts with a distinct character and every repetition
    # is possessive, so each token is matched in time linear in its length.
    _TOKEN = re.compile(r"""
        [ \t\r]*+
        (?:
          (?P<newline>\n)
        | (?P<comment>\#[^\n]*+)
        | (?P<multiline>\"\"\"(?:[^"\\]++|\\[\s\S]|"(?!""))*+\"\"\"\"{0,2}
                       |'''(?:[^']++|'(?!''))*+'''\'{0,2})
        | (?P<unclosed>\"\"\"|''')
        | (?P<string>"(?:[^"\\\n]++|\\[^\n])*+"|'[^'\n]*+')
        | (?P<bare>[A-Za-z0-9_:+\-]++)
        | (?P<punctuation>[\[\]{}=,.])
        | (?P<end>\Z)
        | (?P<other>[\s\S])
        )""", re.X)
    _DIGITS = re.compile(r"[0-9_]{%d,}" % (MAX_NUMBER_DIGITS + 1))
    _SCALAR = r"""(?:"(?:[^"\\\n]++|\\[^\n])*+"|'[^'\n]*+'|[A-Za-z0-9_:+\-.]++)"""
    # fast paths, for speed only: a whole ``key = scalar`` line, and a run of
    # scalar array items each followed by a comma
    _SIMPLE = re.compile(r"[ \t\r]*+(?P<key>[A-Za-z0-9_\-]++)[ \t]*+=[ \t]*+(?P<value>%s)"
                         r"[ \t\r]*+(?:\#[^\n]*+)?(?=\n|\Z)" % _SCALAR)
    _ITEMS = re.compile(r"(?:[ \t\r]*+%s?[ \t\r]*+,){2,}+" % _SCALAR)

    def __init__(self, text, source="<string>"):
        self.source = source
        self.top = {}
        self.sections = {}
        self.arrays = {"element": [], "bond": [], "component": [], "port": []}
        self.usable = {"element": True, "bond": True, "component": True, "port": True}
        self._current, self._prefix, self._where = self.top, "", ""
        self._tables = 0
        lines = text.count("\n") + 1
        if lines > MAX_LINES:
            raise ModelFileError(f"{source}: the file has {lines} lines (model files are limited "
                                 f"to {MAX_LINES})")
        self._scan(text)

    # -- the scan -----------------------------------------------------------
    def _scan(self, text):
        match = self._TOKEN.match
        pos, line, tokens = 0, 1, 0
        depth = 0           # brackets open in the current value
        state = "start"     # start (of a statement), key, header, value, skip
        parts, chain, key, closing = [], 0, None, 0
        simple, items = self._SIMPLE.match, self._ITEMS.match
        while True:
            if state == "skip":  # not TOML: the rest of the line is left to tomllib
                pos = text.find("\n", pos)
                if pos < 0:
                    return
            elif state == "start":
                found = simple(text, pos)
                if found:
                    tokens += 3
                    key, value = found.group("key"), found.group("value")
                    self._key([key], line)
                    self._check_scalar(key, value, line)
                    pos = found.end()
                    continue
            elif state == "value" and depth:
                found = items(text, pos)
                if found and not self._DIGITS.search(found.group()):
                    tokens += 2 * found.group().count(",")
                    if tokens > MAX_TOKENS:
                        self._fail(line, f"the file has more than {MAX_TOKENS} tokens (keys, "
                                         "values, brackets and punctuation)")
                    pos = found.end()
                    line += found.group().count("\n")
                    continue
            found = match(text, pos)
            kind, value = found.lastgroup, found.group(found.lastgroup)
            pos = found.end()
            if kind == "end":
                return
            tokens += 1
            if tokens > MAX_TOKENS:
                self._fail(line, f"the file has more than {MAX_TOKENS} tokens (keys, values, "
                                 "brackets and punctuation)")
            if kind == "newline":
                line += 1
                chain = 0
                if state in ("key", "header", "skip"):
                    # a key or header cut by the line end, or a line that is not
                    # TOML: tomllib reports it; a new statement starts
                    state, depth = "start", 0
                elif depth == 0:
                    state = "start"
                continue
            if kind == "comment":
                continue
            if kind == "unclosed":
                return  # the rest of the file is an unterminated string: tomllib reports it
            if kind == "multiline":
                line += value.count("\n")
            if kind == "other":
                if value in "\"'":  # a quote that opens no string closed on its line
                    self._fail(line, "TOML syntax error: unterminated string")
                state = "skip"
                continue
            if state == "start":
                if value == "[":
                    state, parts, closing = "header", [], 1
                    if text.startswith("[", pos):
                        pos, closing = pos + 1, 2
                    continue
                if kind in ("bare", "string"):
                    state, parts = "key", [self._part(value)]
                    continue
                state = "skip"
                continue
            if state in ("key", "header"):
                expect_part = len(parts) == 0 or parts[-1] is None
                if kind in ("bare", "string") and expect_part:
                    if parts:
                        parts[-1] = self._part(value)
                    else:
                        parts.append(self._part(value))
                    continue
                if value == "." and not expect_part:
                    parts.append(None)
                    if len(parts) > MAX_KEY_PARTS:
                        self._fail(line, f"a dotted key has more than {MAX_KEY_PARTS} parts")
                    continue
                if state == "key" and value == "=" and not expect_part:
                    key = ".".join(parts)
                    self._key(parts, line)
                    state = "value"
                    continue
                if state == "header" and value == "]" and not expect_part:
                    if closing == 2 and not text.startswith("]", pos):
                        state = "skip"
                        continue
                    pos += closing - 1
                    self._header(parts, closing == 2, line)
                    state = "after"
                    continue
                state = "skip"
                continue
            if state == "after":
                state = "skip"  # anything after a header but a comment is an error
                continue
            # state == "value"
            if value in ("[", "{"):
                depth += 1
                if depth > MAX_NESTING:
                    self._fail(line, f"{self._who(key)}: arrays and inline tables are nested more "
                                     f"than {MAX_NESTING} levels deep")
            elif value in ("]", "}"):
                depth = max(depth - 1, 0)
            elif kind == "bare":
                self._check_scalar(key, value, line)
            if value == ".":
                chain += 1
                if chain >= MAX_KEY_PARTS:
                    self._fail(line, f"{self._who(key)}: a dotted key has more than "
                                     f"{MAX_KEY_PARTS} parts")
            elif kind not in ("bare", "string"):
                chain = 0
            elif kind == "string" and depth == 0:
                self._check_scalar(key, value, line)

    def _check_scalar(self, key, value, line):
        """Check a value written outside brackets (and note an element's name)."""
        if value[:1] in "\"'":
            if key == "name" and self._current is not self.top and None not in self._current:
                self._current[None] = value[1:-1]  # TOML keys are strings: no clash
        elif len(value) > MAX_NUMBER_DIGITS and self._DIGITS.search(value):
            self._fail(line, f"{self._who(key)}: a number has more than {MAX_NUMBER_DIGITS} "
                             "digits (write large numbers with an exponent, e.g. 1.5e120)")

    @staticmethod
    def _part(token):
        return token[1:-1] if token[:1] in "\"'" else token

    def _fail(self, line, what):
        raise ModelFileError(f"{self.source}, line {line}: {what}")

    def _who(self, key):
        """Who a value belongs to, for messages: parameter 'r', element 'R1' key 'law'."""
        named = quote(key or "?", 60)
        if self._where == "parameters":
            return f"parameter {named}"
        if self._where in self.arrays:
            entry = self._current
            label = (quote(entry[None], 60) if None in entry
                     else str(len(self.arrays[self._where])))
            return f"{self._where} {label} key {named}"
        return f"key {named}"

    def _header(self, parts, is_array, line):
        self._tables += 1
        if self._tables > MAX_TABLES:
            self._fail(line, f"the file has more than {MAX_TABLES} tables")
        if is_array:
            name = parts[0] if len(parts) == 1 else ".".join(parts)
            self._current, self._prefix, self._where = {"": line}, "", name
            if name in self.arrays:
                self.arrays[name].append(self._current)
                limit = MAX_BONDS if name == "bond" else MAX_ELEMENTS
                if len(self.arrays[name]) > limit:
                    self._fail(line, f"the file has more than {limit} [[{name}]] tables")
            return
        if len(parts) > 1 and parts[0] in self.arrays and self.arrays[parts[0]]:
            self._current = self.arrays[parts[0]][-1]
            self._prefix = ".".join(parts[1:]) + "."
            self._current.setdefault(self._prefix[:-1], line)
            self._where = parts[0]
        else:
            name = ".".join(parts)
            self._current = self.sections.setdefault(name, {"": line})
            self._prefix, self._where = "", name

    def _key(self, parts, line):
        self._current.setdefault(self._prefix + parts[0], line)
        self._current.setdefault(self._prefix + ".".join(parts), line)

    # -- queries ------------------------------------------------------------
    def check(self, kind, count):
        self.usable[kind] = len(self.arrays[kind]) == count

    def table(self, kind, index, key=""):
        """Line of key *key* of the index-th table (0-based), else of the table."""
        if not self.usable[kind] or index >= len(self.arrays[kind]):
            return None
        entry = self.arrays[kind][index]
        return entry.get(key, entry[""])

    def section(self, name, key=""):
        entry = self.sections.get(name)
        if entry is None:
            return self.top.get(name)
        return entry.get(key, entry[""])
