"""Output files written whole or not at all."""
from __future__ import annotations

import errno
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator

# what a full disk or a size limit answers a write: no space, file too large, quota
_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


class WriteFailed(OSError):
    """An output file that could not be written (a full disk, a file-size limit...): the
    message names the file, how much it took when it failed and what its disk has free."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


def _free_bytes(folder: Path) -> str:
    try:
        return f'{shutil.disk_usage(folder).free} bytes free there'
    except OSError:
        return 'free space unknown'


@contextmanager
def replaced_atomically(path: Path, mode: str = 'w', **open_args: Any) -> Iterator[IO]:
    """A stream to write ``path`` through: a temporary file beside it, renamed over ``path``
    once the block ends without an error. A reader, an interruption or a full disk never
    leaves half a file: ``path`` holds the old content or the new, and the temporary file is
    removed on failure (a write the disk has no room for: WriteFailed, naming ``path``)."""
    path = Path(path)
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.partial')
    try:
        with open(temporary, mode, **open_args) as stream:
            yield stream
        os.replace(temporary, path)
    except OSError as error:
        written = temporary.stat().st_size if temporary.exists() else 0
        temporary.unlink(missing_ok=True)
        if isinstance(error, WriteFailed) or error.errno not in _FULL:
            raise  # (a missing folder, a refused permission: the error says which file)
        why = error.strerror or errno.errorcode.get(error.errno or 0, str(error))
        raise WriteFailed(error.errno, f'cannot write {path}: {why} (it needed more than '
                          f'{written} bytes; {_free_bytes(path.parent)})') from error
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def written_since(folder: Path, started: float) -> list[str]:
    """The names of the files in ``folder`` written since ``started`` (time.time()): what a
    tool that failed part-way has kept."""
    try:
        return sorted(p.name for p in Path(folder).iterdir()
                      if p.is_file() and not p.name.startswith('.')
                      and p.stat().st_mtime >= started)
    except OSError:
        return []


def write_text_atomically(path: Path, text: str) -> None:
    """``path.write_text(text)``, whole or not at all (replaced_atomically)."""
    with replaced_atomically(path) as stream:
        stream.write(text)


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (figures to files, no display needed), imported
    on first use: the tools that draw import it only when they draw."""
    import matplotlib  # noqa: PLC0415 (heavy: on first use only)
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415
    return plt


def save_figure_atomically(figure: Any, path: Path) -> None:
    """``figure.savefig(path)``, whole or not at all; the format from the suffix."""
    with replaced_atomically(path, 'wb') as stream:
        figure.savefig(stream, format=Path(path).suffix.lstrip('.'))
