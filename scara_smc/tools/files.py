"""Output files written whole or not at all."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator


@contextmanager
def replaced_atomically(path: Path, mode: str = 'w', **open_args: Any) -> Iterator[IO]:
    """A stream to write ``path`` through: a temporary file beside it, renamed over ``path``
    once the block ends without an error. A reader, an interruption or a full disk never
    leaves half a file: ``path`` holds the old content or the new, and the temporary file is
    removed on failure."""
    path = Path(path)
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.partial')
    try:
        with open(temporary, mode, **open_args) as stream:
            yield stream
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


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
