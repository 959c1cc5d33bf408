"""Where a verb may write: checked before any work starts, so an output never destroys an input.

    out = outputs.output_file(args.out, inputs=[args.params, terrain_path], flag="--out")
    plots = outputs.output_dir(args.plot, inputs=[args.log], files=plots.FILES, flag="--plot")
    case_dir = outputs.child(out_root, spec.name, what="sweep.name")

`output_file` and `output_dir` refuse, each in one line (OutputError, exit 1):

- a path that resolves to one of the command's inputs (symlinks followed, and hard links
  seen through os.path.samefile), or a folder whose files would be one of them;
- a path whose parent is a file, not a folder;
- a file path that is a folder, or a folder path that is a file;
- a file that exists, unless the verb was given --overwrite (`replace`): a file the user had is
  never replaced by accident. A folder output (--plot DIR, --out DIR) holds the verb's own
  named figures and reports, which each run writes again: a marker file, OUTPUT_MARKER, says
  they are forksim's and lists their names, and a folder holding one of those names that its
  marker does not list (or without a marker) is refused;
- a folder named like a file (x.png, as a user meaning a file would give it), whether or not
  such a file exists: usage, exit 2;
- a folder that cannot be written (probed by creating and removing a temporary file,
  which also catches read-only mounts and /proc, where permission bits say nothing for root).

They create the missing parent folders (an output folder is made the moment it is checked).
`child` keeps a name taken from a spec (a sweep's name, a scenario's) inside its output root.

Writing, every verb the same way: an output appears whole or not at all, so a full disk or a
kill mid-write leaves the file that was there before intact (`replacing`, `write_text`,
`save_figure`: a temporary file beside it, renamed over it when complete).

    outputs.write_text(path, text)
    outputs.save_figure(fig, path, dpi=110)
    with outputs.replacing(path) as tmp:
        np.savetxt(tmp, table, delimiter=",")
"""

from __future__ import annotations

import contextlib
import errno
import os
import pathlib
import re
import tempfile
from collections.abc import Iterable, Iterator

from forksim.errors import OutputError, UsageError

#: A name that becomes a file or folder name: letters, digits, dot, dash, underscore; not
#: starting with a dot (no hidden files, no "..").
SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")

#: The flag that lets output_file replace an existing file.
OVERWRITE_FLAG = "--overwrite"


def _same(a: pathlib.Path, b: pathlib.Path) -> bool:
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


#: What an empty path is told (here and as every text flag's argparse type, forksim.cli.common).
EMPTY_VALUE = "an empty path or name; give one, or leave the flag out"


def _inputs(inputs: Iterable[str | os.PathLike | None]) -> list[pathlib.Path]:
    return [pathlib.Path(p) for p in inputs if p is not None and str(p) != ""]


def _writable_folder(folder: pathlib.Path, shown: str, create: bool = True) -> None:
    """Create `folder` (and its parents) and prove a file can be made in it. Not `create` (a dry
    run, or a check before the work that may yet be refused): the same proof, with the same line
    when it fails, and the folders it had to make removed again: nothing stays."""
    for parent in (folder, *folder.parents):
        if parent.exists() and not parent.is_dir():
            raise OutputError(shown, f"{parent} is a file, not a folder")
        if parent.exists():
            break
    made = [] if folder.exists() else [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:      # the OS names the folder it refused: `folder` or one of its parents
            raise OutputError(shown, f"cannot create the folder {exc.filename or folder}: "
                                     f"{exc.strerror or exc}") from None
        try:
            fd, probe = tempfile.mkstemp(prefix=".forksim-probe-", dir=folder)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:      # the probe's own name means nothing to the user: its folder does
            raise OutputError(shown, f"cannot create a file in {folder}: {exc.strerror or exc}") from None
    finally:
        if not create:
            for p in made:          # innermost first; each still empty (only the probe was in it)
                with contextlib.suppress(OSError):
                    p.rmdir()


def output_file(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (),
                flag: str | None = None, replace: bool = False, suffixes: Iterable[str] = (),
                what: str = "file", ends_in: str | None = None) -> pathlib.Path:
    """A file the verb is about to write, checked (module docstring); its folder exists after.
    An existing file is refused unless `replace` (the verb's --overwrite). `suffixes`: the names
    the file's format is known by (".toml"); another is refused as usage (UsageError, exit 2: a
    params file named .json would hold TOML) after the path's own checks but before the file's
    existence is looked at (--overwrite would not make the name right), as is a name that is only
    the suffix; an empty path is usage before anything. `ends_in`: what that refusal says the name
    ends in, where the suffixes alone would not say all (export's ".SST (Sufni lists only upper
    case; .sst is written with a warning)")."""
    if str(path) == "":
        raise UsageError(EMPTY_VALUE, flag)
    p = pathlib.Path(path)
    shown = f"{flag} {p}" if flag else str(p)
    for src in _inputs(inputs):
        if _same(p, src):
            raise OutputError(shown, f"is the input {src}; writing there would destroy it, choose another path")
    if p.is_dir():
        raise OutputError(shown, "is a folder; give a file path")
    _writable_folder(p.parent if str(p.parent) else pathlib.Path("."), shown)
    known = tuple(suffixes)
    if known and p.name.lower() in known:     # ".mcap": pathlib reads it as a hidden name, suffix ""
        raise UsageError(f"'{path}' is only the suffix: a {what} needs a name before {p.name} "
                         f"(e.g. ride{p.name})", flag)
    if known and p.suffix.lower() not in known:
        raise UsageError(f"'{path}': a {what}'s name ends in {ends_in or _one_of(known)}", flag)
    if _symlink_loop(p):
        raise OutputError(shown, "is a symlink loop (it links, through other links, to itself); "
                                 "remove it or choose another path")
    if not replace and (p.exists() or p.is_symlink()):
        raise OutputError(shown, f"exists; give {OVERWRITE_FLAG} to replace it, or choose another path")
    return p


def _symlink_loop(p: pathlib.Path) -> bool:
    try:
        os.stat(p)
    except OSError as exc:
        return exc.errno == errno.ELOOP
    return False


def _one_of(suffixes: tuple[str, ...]) -> str:
    return suffixes[0] if len(suffixes) == 1 else f"one of {', '.join(suffixes)}"


#: The suffixes of the files forksim writes or reads (besides the figure types matplotlib writes,
#: `figure_formats`): a folder output named with one (--plot x.png) is a file meant, and refused.
FILE_SUFFIXES = (".mcap", ".csv", ".json", ".toml", ".sst", ".mp4", ".html", ".md", ".xml", ".mjb",
                 ".npz", ".txt", ".py")


def file_suffix(name: str | os.PathLike) -> str | None:
    """The suffix of `name` (case kept) when it is one of a file forksim writes or reads, else None."""
    suffix = pathlib.Path(name).suffix
    if not suffix:          # most folders: no need to ask matplotlib
        return None
    known = FILE_SUFFIXES + tuple("." + f for f in figure_formats())
    return suffix if suffix.lower() in known else None


#: Left in every output folder a verb writes named files into, listing those names (one a line,
#: after MARKER_HEADER): those files are then forksim's to write again. A folder holding one of a
#: verb's names that its marker does not list (the user's own cases.csv, or their report.md in a
#: folder `paper --out` marked) is refused. A marker without names (before the list) covers all.
OUTPUT_MARKER = ".forksim-output"
MARKER_HEADER = "forksim writes its outputs in this folder; each run replaces its own files, these:"


def marked_names(folder: str | os.PathLike) -> frozenset[str] | None:
    """The names folder's marker lists as forksim's: None without a (readable) marker, the empty
    set for a marker that lists none (one written before markers listed their names: it covers
    every name, `covers`)."""
    try:
        lines = (pathlib.Path(folder) / OUTPUT_MARKER).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:          # none, or unreadable: as without one
        return None
    return frozenset(line.strip() for line in lines[1:] if line.strip())


def covers(listed: frozenset[str] | None, name: str) -> bool:
    """Whether a marker that lists `listed` (marked_names) makes `name` forksim's file."""
    return listed is not None and (not listed or name in listed)


def output_dir(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (),
               files: Iterable[str] = (), flag: str | None = None, create: bool = True) -> pathlib.Path:
    """A folder the verb writes `files` into, checked (module docstring); it exists after, unless
    not `create` (a dry run: checked the same way, nothing made). A folder named like a file
    (`file_suffix`: --plot x.png) is usage (UsageError, exit 2), a file of that name there or
    not, before anything is made."""
    files = tuple(files)
    if str(path) == "":
        raise UsageError(EMPTY_VALUE, flag)
    d = pathlib.Path(path)
    shown = f"{flag} {d}" if flag else str(d)
    srcs = _inputs(inputs)
    for src in srcs:
        if _same(d, src):
            raise OutputError(shown, f"is the input {src}; choose another folder")
        for name in files:
            if _same(d / name, src):
                raise OutputError(shown, f"would overwrite the input {src} with its {name}; "
                                         f"choose another folder")
    suffix = file_suffix(d)
    if suffix:          # the name alone says it: usage, whether a file of that name exists or not
        stem = d.name[:-len(suffix)] or "out"
        there = "is a file, not a folder, and " if d.is_file() else ""
        raise UsageError(f"'{path}': {there}a folder's name does not end in a file's suffix ({suffix}); "
                         f"give a folder (e.g. {d.with_name(stem)})", flag)
    if d.exists() and not d.is_dir():
        raise OutputError(shown, "is a file, not a folder")
    theirs = [name for name in files if (d / name).exists()] if d.is_dir() else []
    listed = marked_names(d) if theirs else None
    foreign = [name for name in theirs if not covers(listed, name)]
    if foreign:
        why = (f"no {OUTPUT_MARKER} file beside it" if listed is None
               else f"the {OUTPUT_MARKER} file beside it does not list it")
        raise OutputError(shown, f"holds {foreign[0]}, which forksim did not write there ({why}): "
                                 f"choose another folder, or move it")
    _writable_folder(d, shown, create)
    if create and files:            # marked when the first output lands (`replacing`), not before
        _MARKS.setdefault(d.resolve(), set()).update(files)
    return d


#: The output folders this process checked, with the names its verb writes there, to mark as
#: forksim's when an output is written there.
_MARKS: dict[pathlib.Path, set[str]] = {}


def _mark(path: pathlib.Path) -> None:
    """An output `path` has landed: list the names the verb declared for its folder, or for the
    output folder its own folder is one of (a report's figures/), in that folder's marker (with
    those listed already)."""
    folder = path.parent
    names = _MARKS.get(folder.resolve())
    if not names and folder.name in _MARKS.get(folder.parent.resolve(), ()):
        folder = folder.parent              # figures/x.png: the declared `figures` of its parent
        names = _MARKS[folder.resolve()]
    if not names:
        return
    listed = marked_names(folder)
    if all(covers(listed, name) for name in names):
        return
    text = "\n".join([MARKER_HEADER, *sorted(names | (listed or set()))]) + "\n"
    marker = folder / OUTPUT_MARKER
    tmp = folder / f"{OUTPUT_MARKER}.part"
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, marker)
    except OSError:                      # the output itself is written; a run after asks again
        with contextlib.suppress(OSError):
            tmp.unlink()


def safe_name(name: str, *, what: str) -> str:
    """`name` if it can be a file name inside an output folder; else OutputError naming `what`."""
    if not isinstance(name, str) or not SAFE_NAME.fullmatch(name):
        raise OutputError(what, f"must be a plain name (letters, digits, '.', '_', '-'; no path "
                                f"separators, no leading '.'), got {name!r}")
    return name


def child(root: str | os.PathLike, name: str, *, what: str) -> pathlib.Path:
    """root/name, for a name from a spec: refused unless it stays directly inside root."""
    return pathlib.Path(root) / safe_name(name, what=what)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def replacing(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """A temporary path beside `path` to write the output to (same suffix, for writers that go by
    it); renamed over `path` when the block completes (atomic on POSIX), removed if it raised. An
    OSError while writing (a full disk) names `path`, not the temporary file."""
    p = pathlib.Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=f".part{p.suffix}", dir=p.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())   # as a plainly created file would be, not mkstemp's 0600
        yield pathlib.Path(tmp)
        os.replace(tmp, p)
        _mark(p)
    except BaseException as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(exc, OSError) and (exc.filename is None or str(exc.filename) == str(tmp)):
            raise OSError(exc.errno, exc.strerror or str(exc), str(p)) from None
        raise


def write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
    """Write UTF-8 text to `path`, whole or not at all (`replacing`)."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return pathlib.Path(path)


def figure_formats() -> tuple[str, ...]:
    """The file types matplotlib can write (its canvas's public list), sorted."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def figure_file(path: str | os.PathLike, *, inputs: Iterable[str | os.PathLike | None] = (),
                flag: str | None = None, replace: bool = False) -> pathlib.Path:
    """`output_file` for a figure, whose name must end in a type matplotlib writes (checked before
    any work: the type is the name's suffix)."""
    return output_file(path, inputs=inputs, flag=flag, replace=replace, what="figure",
                       suffixes=tuple("." + f for f in figure_formats()))


def add_overwrite_flag(parser) -> None:
    """The one --overwrite of every verb that writes a named file (output_file's `replace`). Not given,
    it is None, not False: a verb whose named outputs are optional refuses it without them
    (forksim.cli.common.only_with, which then sets it False)."""
    parser.add_argument(OVERWRITE_FLAG, action="store_true", default=None,
                        help="replace an output file that exists (without it, an existing file is refused)")


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> pathlib.Path:
    """A matplotlib figure saved to `path`, whole or not at all (`replacing`); its type is the
    name's suffix (the temporary file's own suffix must not choose it), PNG without one."""
    kind = pathlib.Path(path).suffix.lstrip(".").lower() or "png"
    with replacing(path) as tmp:
        fig.savefig(tmp, **{"format": kind, **savefig_kwargs})
    return pathlib.Path(path)
