"""Output files are written whole or not at all (scara_smc.records.files)."""
import errno

import matplotlib
import pytest
from PIL import Image

from scara_smc.records.files import (
    replaced_atomically,
    save_figure_atomically,
    write_text_atomically,
)

matplotlib.use('Agg')


def test_a_write_that_fails_leaves_the_old_file_and_nothing_else(tmp_path):
    path = tmp_path / 'metrics.json'
    write_text_atomically(path, '{"old": true}\n')
    with pytest.raises(OSError):
        with replaced_atomically(path) as stream:
            stream.write('{"new": ')
            raise OSError(errno.ENOSPC, 'No space left on device')  # the disk filled
    assert path.read_text() == '{"old": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ['metrics.json']


def test_an_interrupted_write_leaves_no_file(tmp_path):
    path = tmp_path / 'sweep.csv'
    with pytest.raises(KeyboardInterrupt):
        with replaced_atomically(path, newline='') as stream:
            stream.write('law,rms\n')
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_figure_is_saved_whole_in_the_format_of_its_suffix(tmp_path):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(2, 2), dpi=50)
    ax.plot([0, 1], [1, 0])
    save_figure_atomically(fig, tmp_path / 'fig.png')
    plt.close(fig)
    with Image.open(tmp_path / 'fig.png') as image:
        assert image.format == 'PNG' and image.size == (100, 100)
    assert [p.name for p in tmp_path.iterdir()] == ['fig.png']
