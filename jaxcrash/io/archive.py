"""I/O layer: where a test's files are — the one opener of every reader.

A test comes as a folder, as a ``.zip`` of one (its members are read in memory, nothing is
extracted) or as its header file (whose folder then holds the other files). :func:`open_archive`
takes any of the three and a reader's :class:`Layout` (which files are its header, which
subfolders hold the others) and returns an :class:`Archive` and the header's reference; the
reader then finds, lists and reads files through the archive alone. A reference is a path, or
``archive.zip!member`` inside a zip. Every problem raises :class:`~jaxcrash.io.errors.DataError`.
"""

from __future__ import annotations

import contextlib
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .errors import DataError, DataKind

__all__ = ["Archive", "Layout", "display_name", "locate", "open_archive"]


def display_name(path: Path) -> str:
    """A path's name for a message.

    Args:
        path: the path.

    Returns:
        Its base name, shortened in the middle when it is longer than any real file name (a
        name the file system refuses is still named, on one line).
    """
    name = path.name or str(path)
    return name if len(name) <= 100 else f"{name[:60]}…{name[-30:]}"


def locate(path: str | Path) -> tuple[Path, str]:
    """What is at a path.

    Args:
        path: a file or folder.

    Returns:
        ``(path, kind)``, kind ``"dir"``, ``"file"`` or ``"missing"``.

    Raises:
        DataError: an OSError while looking (a name longer than the file system allows, a
            parent that cannot be searched), which ``Path.is_dir`` lets through.
    """
    p = Path(path)
    try:
        if p.is_dir():
            return p, "dir"
        if p.is_file():
            return p, "file"
    except OSError as exc:
        raise DataError(
            display_name(p), f"cannot open: {exc.strerror or exc}", kind=DataKind.UNREADABLE
        ) from None
    return p, "missing"


class Archive:
    """The files of one test, found by case-insensitive base name.

    A folder's archive holds the files directly inside it and, for each name in
    ``subfolders``, those of the subfolder of that name (case-insensitive); it is listed when
    first searched. A zip's holds every member, at any depth (the first of equal base names
    wins). Build one with :meth:`folder` or :meth:`zip`, or let :func:`open_archive` choose.
    """

    def __init__(self, path: Path, *, is_zip: bool, subfolders: tuple[str, ...] = ()) -> None:
        self.path = path
        self.is_zip = is_zip
        self._subfolders = tuple(s.lower() for s in subfolders)
        self._top: dict[str, str] | None = None
        self._under: dict[str, dict[str, str]] = {}

    @classmethod
    def folder(cls, folder: Path, subfolders: tuple[str, ...] = ()) -> Archive:
        """The archive of a folder.

        Args:
            folder: the folder.
            subfolders: names of subfolders whose files belong to the test too.

        Returns:
            The archive (listed when first searched).
        """
        return cls(folder, is_zip=False, subfolders=subfolders)

    @classmethod
    def zip(cls, path: Path) -> Archive:
        """The archive of a ``.zip``.

        Args:
            path: the zip file.

        Returns:
            The archive.

        Raises:
            DataError: the zip cannot be opened.
        """
        archive = cls(path, is_zip=True)
        archive._index()
        return archive

    # ------------------------------------------------------------------ listing

    def _index(self) -> dict[str, str]:
        if self._top is not None:
            return self._top
        if self.is_zip:
            try:
                with zipfile.ZipFile(self.path) as zf:
                    members = [i.filename for i in zf.infolist() if not i.is_dir()]
            except (OSError, zipfile.BadZipFile) as exc:
                raise DataError(
                    display_name(self.path), f"cannot open zip archive: {exc}", kind=DataKind.UNREADABLE
                ) from None
            top: dict[str, str] = {}
            for m in members:
                top.setdefault(m.rsplit("/", 1)[-1].lower(), f"{self.path}!{m}")
            self._top = top
            return top
        top = self._list(self.path)
        subs: list[Path] = []
        if self._subfolders:
            with contextlib.suppress(OSError):  # the folder listed a moment ago: no subfolders then
                subs = [p for p in self.path.iterdir() if p.is_dir() and p.name.lower() in self._subfolders]
        for sub in sorted(subs):
            self._under.setdefault(sub.name.lower(), self._list(sub))
        self._top = top
        return top

    @staticmethod
    def _list(folder: Path) -> dict[str, str]:
        try:
            return {p.name.lower(): str(p) for p in folder.iterdir() if p.is_file()}
        except OSError as exc:
            raise DataError(
                display_name(folder), f"cannot list folder: {exc.strerror}", kind=DataKind.UNREADABLE
            ) from None

    def find(self, name: str, *, under: str | None = None) -> str | None:
        """A file by base name (case-insensitive).

        Args:
            name: the file's base name.
            under: a subfolder (of ``subfolders``) to look in first; a zip ignores it.

        Returns:
            The file's reference, ``None`` if there is none.
        """
        top = self._index()
        if under is not None:
            ref = self._under.get(under.lower(), {}).get(name.lower())
            if ref is not None:
                return ref
        return top.get(name.lower())

    def files(self, suffix: str = "", *, under: str | None = None) -> list[str]:
        """The files whose name ends in ``suffix`` (case-insensitive, e.g. ``".ev5"``).

        Args:
            suffix: the end of the name; ``""`` for all.
            under: also list this subfolder (of ``subfolders``), before the folder's own files;
                a zip lists every member anyway.

        Returns:
            Their references, sorted (the subfolder's first).
        """
        top = self._index()
        low = suffix.lower()
        out = []
        if under is not None and under.lower() in self._under:
            out = sorted(r for n, r in self._under[under.lower()].items() if n.endswith(low))
        return out + sorted(r for n, r in top.items() if n.endswith(low))

    # ------------------------------------------------------------------ reading

    def _member(self, ref: str) -> str:
        return ref.rsplit("!", 1)[1]

    def read(self, ref: str) -> bytes:
        """A file's bytes.

        Args:
            ref: its reference.

        Returns:
            Its content.

        Raises:
            DataError: it cannot be read.
        """
        if not self.is_zip:
            try:
                return Path(ref).read_bytes()
            except OSError as exc:
                raise DataError(
                    self.display(ref), f"cannot read file: {exc.strerror}", kind=DataKind.UNREADABLE
                ) from None
        try:
            with zipfile.ZipFile(self.path) as zf:
                return zf.read(self._member(ref))
        except (OSError, KeyError, zipfile.BadZipFile) as exc:
            raise DataError(
                self.display(ref), f"cannot read zip member: {exc}", kind=DataKind.UNREADABLE
            ) from None

    @contextlib.contextmanager
    def lines(self, ref: str) -> Iterator[Iterator[bytes]]:
        """A file's lines (bytes, line ends kept), read lazily: for peeking at a header.

        Args:
            ref: its reference.

        Returns:
            A context manager giving an iterator over the lines.

        Raises:
            DataError: it cannot be read.
        """
        if not self.is_zip:
            try:
                with open(ref, "rb") as fh:
                    yield iter(fh)
            except OSError as exc:
                raise DataError(
                    self.display(ref), f"cannot read file: {exc.strerror}", kind=DataKind.UNREADABLE
                ) from None
            return
        try:
            with zipfile.ZipFile(self.path) as zf, zf.open(self._member(ref)) as fh:
                yield iter(fh)
        except (OSError, KeyError, zipfile.BadZipFile) as exc:
            raise DataError(
                self.display(ref), f"cannot read zip member: {exc}", kind=DataKind.UNREADABLE
            ) from None

    def display(self, ref: str) -> str:
        """A file's name for a message.

        Args:
            ref: its reference.

        Returns:
            Its base name, ``archive.zip!name`` inside a zip (as :func:`display_name` shortens
            a name).
        """
        if not self.is_zip:
            return display_name(Path(ref))
        return f"{display_name(self.path)}!{self._member(ref).rsplit('/', 1)[-1]}"


@dataclass(frozen=True)
class Layout:
    """How a format lays out a test, for :func:`open_archive`.

    Attributes:
        suffixes: the header files' suffixes (lower case, e.g. ``(".ev5",)``).
        what: the header, in "not {what}, a folder or a .zip".
        header: one header, in "no {header} found".
        headers: several, in "several {headers} (…)".
        subfolders: subfolders whose files belong to the test (ISO-MME's ``Channel``).
        any_file: whether a single file of any suffix is taken as the header (text files).
    """

    suffixes: tuple[str, ...]
    what: str
    header: str
    headers: str
    subfolders: tuple[str, ...] = ()
    any_file: bool = False


def open_archive(path: str | Path, layout: Layout) -> tuple[Archive, str]:
    """Open a test given as a folder, a ``.zip`` or its header file.

    Args:
        path: the folder, zip or header file.
        layout: the format's :class:`Layout`.

    Returns:
        ``(archive, header)``: the test's files and the reference of its one header.

    Raises:
        DataError: nothing at ``path`` (MISSING), a file that is not a header (UNSUPPORTED), no
            header (MISSING) or several (AMBIGUOUS) in the folder or zip, an unreadable one.
    """
    p, kind = locate(path)
    if kind == "dir":
        archive = Archive.folder(p, layout.subfolders)
    elif kind == "file" and zipfile.is_zipfile(p):
        archive = Archive.zip(p)
    elif kind == "file":
        if not layout.any_file and p.suffix.lower() not in layout.suffixes:
            raise DataError(
                display_name(p), f"not {layout.what}, a folder or a .zip", kind=DataKind.UNSUPPORTED
            )
        return Archive.folder(p.parent, layout.subfolders), str(p)
    else:
        raise DataError(display_name(p), "no such file or folder", kind=DataKind.MISSING)
    found = sorted({ref for suffix in layout.suffixes for ref in archive.files(suffix)})
    if not found:
        raise DataError(display_name(p), f"no {layout.header} found", kind=DataKind.MISSING)
    if len(found) > 1:
        names = ", ".join(archive.display(ref) for ref in found)
        raise DataError(
            display_name(p),
            f"several {layout.headers} ({names}); pass the one to read",
            kind=DataKind.AMBIGUOUS,
        )
    return archive, found[0]
