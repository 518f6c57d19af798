"""What a job file may name: filled-in templates, job names, globs, and where outputs may go.

A job file is data, possibly from somebody else: nothing in it may run code, use
unbounded memory or time, or make the batch write outside its output folder.

- Templates (``name``, paths, ``after``) fill only the documented fields, by
  name: ``{stem}``, not ``{stem.__class__}``, ``{stem[0]}`` or ``{stem:>9999}``
  (`fill_template`). ``{{`` and ``}}`` are literal braces.
- A job's name is one file name (`check_name`): it names a folder of outputs.
- A glob walks the folders under its fixed prefix without following symbolic
  links to folders, and stops once it has looked at `MAX_GLOB_ENTRIES` entries
  or matched `MAX_GLOB_MATCHES` files (`glob_files`).
- Every output resolves (symbolic links included) inside the batch output
  folder (`check_inside`); inputs may be anywhere.
"""

from __future__ import annotations

import fnmatch
import os
import string
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = [
    "TemplateError",
    "fill_template",
    "check_name",
    "check_inside",
    "glob_files",
    "GlobError",
    "MAX_GLOB_ENTRIES",
    "MAX_GLOB_MATCHES",
    "NAME_MAX_BYTES",
]

# a glob stops after looking at this many directory entries: `**` from / or through a large tree
MAX_GLOB_ENTRIES = 200_000
# ... or matching this many files: one job each
MAX_GLOB_MATCHES = 10_000
# the longest file name most file systems take (ext4, APFS, NTFS: 255 bytes or UTF-16 units)
NAME_MAX_BYTES = 255
_PATH_MAX_BYTES = 4096
_GLOB_CHARS = frozenset("*?[")
_FORMATTER = string.Formatter()


class TemplateError(ValueError):
    """A template that uses something other than the allowed fields, plainly."""


class GlobError(ValueError):
    """A glob that would look at or match more than its limits."""


def fill_template(template: str, fields: Mapping[str, str]) -> str:
    """``template`` with each ``{field}`` replaced by ``fields[field]``.

    Parameters
    ----------
    template : str
        Text with ``{field}`` placeholders; ``{{`` and ``}}`` are braces.
    fields : mapping of str to str
        The fields it may use.

    Returns
    -------
    str

    Raises
    ------
    TemplateError
        An unknown field, a positional ``{}``, attribute or index access
        (``{stem.x}``, ``{stem[0]}``), a conversion (``{stem!r}``) or a format
        spec (``{stem:>20}``), or unbalanced braces. `str.format` would run the
        first kinds and build strings of any size from the last.
    """
    out = []
    try:
        parts = list(_FORMATTER.parse(template))
    except ValueError as exc:  # "Single '}' encountered", "unmatched '{'"
        raise TemplateError(f"{exc}; write {{{{ and }}}} for literal braces") from None
    for literal, field, spec, conversion in parts:
        out.append(literal)
        if field is None:
            continue
        if field not in fields or spec or conversion:
            shown = "{" + field + (f"!{conversion}" if conversion else "") + (f":{spec}" if spec else "") + "}"
            raise TemplateError(
                f"{shown} is not a field: use {', '.join('{' + f + '}' for f in fields)} as they are, "
                "with no format, attribute or index"
            )
        out.append(fields[field])
    return "".join(out)


def check_name(name: str) -> str | None:
    """Why ``name`` cannot be a job name (one file name, it names a folder), or None if it can."""
    if not name.strip():
        return "it is empty"
    if name in (".", ".."):
        return f"{name!r} is not a file name"
    bad = sorted({c for c in name if c in "/\\\0" or ord(c) < 32})
    if bad:
        return f"it contains {', '.join(repr(c) for c in bad)}; a job name is one file name (no folders)"
    if len(name.encode("utf-8", "surrogateescape")) > NAME_MAX_BYTES:
        return (
            f"it is {len(name.encode('utf-8', 'surrogateescape'))} bytes long; file names hold at most {NAME_MAX_BYTES}"
        )
    return None


def check_inside(path: Path, folder: Path) -> str | None:
    """Why output ``path`` (absolute, resolved) may not be written for batch ``folder``, or None.

    It must lie inside ``folder`` (resolved), and each of its names must fit a file system.
    """
    if path != folder and folder not in path.parents:
        return f"{path} is outside the batch output folder {folder}; outputs go inside it (give a relative path)"
    relative = path.relative_to(folder)
    for part in relative.parts:
        if len(part.encode("utf-8", "surrogateescape")) > NAME_MAX_BYTES:
            return f"a name in {path} is longer than {NAME_MAX_BYTES} bytes"
    if len(str(path).encode("utf-8", "surrogateescape")) > _PATH_MAX_BYTES:
        return f"{path} is longer than {_PATH_MAX_BYTES} bytes"
    return None


def is_glob(value: str) -> bool:
    """Whether ``value`` has glob characters (``*``, ``?``, ``[``)."""
    return bool(_GLOB_CHARS & set(value))


def glob_files(
    pattern: str, base: Path, *, max_entries: int = MAX_GLOB_ENTRIES, max_matches: int = MAX_GLOB_MATCHES
) -> list[str]:
    """The files ``pattern`` matches, sorted, as `glob.glob` with ``recursive=True`` would, but bounded.

    Parameters
    ----------
    pattern : str
        Relative to ``base`` or absolute; ``*``, ``?`` and ``[...]`` match within a
        name, ``**`` (a whole component) any number of folders. As in `glob`,
        wildcards do not match names starting with a dot unless the pattern's
        component does.
    base : Path
        Folder a relative pattern starts from.
    max_entries, max_matches : int
        Limits on the directory entries looked at and the files matched.

    Returns
    -------
    list of str
        Absolute paths of matching files (symbolic links to files included).

    Raises
    ------
    GlobError
        Over either limit.

    Notes
    -----
    Symbolic links to folders are not followed, so a link loop cannot make the
    walk endless; a folder linked from the fixed part of the pattern (before its
    first wildcard) is used as it is.
    """
    path = Path(pattern)
    full = path if path.is_absolute() else base / path
    parts = full.parts
    fixed = next((i for i, p in enumerate(parts) if is_glob(p)), len(parts))
    root = Path(*parts[:fixed]) if fixed else Path(full.anchor)
    rest = parts[fixed:]
    walker = _Walk(max_entries=max_entries, max_matches=max_matches, pattern=pattern)
    if not rest:
        return [str(root)] if root.is_file() else []
    walker.match(root, rest)
    return sorted(walker.found)


class _Walk:
    """One bounded walk of a glob's components below its fixed prefix."""

    def __init__(self, *, max_entries: int, max_matches: int, pattern: str) -> None:
        self.max_entries, self.max_matches, self.pattern = max_entries, max_matches, pattern
        self.entries = 0
        self.found: set[str] = set()

    def _children(self, folder: Path) -> Iterable[os.DirEntry]:
        try:
            with os.scandir(folder) as it:
                children = list(it)
        except OSError:  # unreadable or gone: matches nothing, as in glob
            return []
        self.entries += len(children)
        if self.entries > self.max_entries:
            raise GlobError(
                f"the glob {self.pattern!r} looked at more than {self.max_entries:,} files and folders "
                "without finishing; start it in a narrower folder or use fewer '**'"
            )
        return children

    def _add(self, path: str) -> None:
        self.found.add(path)
        if len(self.found) > self.max_matches:
            raise GlobError(
                f"the glob {self.pattern!r} matches more than {self.max_matches:,} files (one job each); "
                "narrow it or split the job file"
            )

    def match(self, folder: Path, rest: tuple[str, ...]) -> None:
        head, tail = rest[0], rest[1:]
        if head == "**":
            # zero folders, then each real (not linked) subfolder in turn
            if tail:
                self.match(folder, tail)
            for child in self._children(folder):
                if child.name.startswith("."):
                    continue
                if not tail and _is_file(child):
                    self._add(child.path)
                if child.is_dir(follow_symlinks=False):
                    self.match(Path(child.path), rest)
            return
        if not is_glob(head):
            target = folder / head
            if not tail:
                if target.is_file():
                    self._add(str(target))
            elif target.is_dir():  # named in the pattern: followed, and it cannot loop
                self.match(target, tail)
            return
        for child in self._children(folder):
            if child.name.startswith(".") and not head.startswith("."):
                continue
            if not fnmatch.fnmatchcase(child.name, head):
                continue
            if not tail:
                if _is_file(child):
                    self._add(child.path)
            elif child.is_dir(follow_symlinks=False):
                self.match(Path(child.path), tail)


def _is_file(entry: os.DirEntry) -> bool:
    try:
        return entry.is_file()  # a link to a file counts, as in glob
    except OSError:
        return False
